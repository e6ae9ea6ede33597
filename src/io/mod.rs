// SPDX-License-Identifier: MIT OR Apache-2.0
//! Every on-disk format, typed both ways, and atomic output. A new format gets a module here.
//!
//! | module | files |
//! |---|---|
//! | [`lens_file`] | lens TOML (`--lens`) |
//! | [`view_file`] | view TOML (`--view`): a lens file plus an orientation |
//! | [`corners`] | corner JSON (`pose`, `rectify-quad`, `focal`), schema `schemas/corners.schema.json` |
//! | [`poses`] | pose JSON (`pose` output, `face_marker`), schema `schemas/poses.schema.json` |
//! | [`marker_file`] | markers placed in the room scenes (`render --markers`, TOML) |
//! | [`scene_truth`] | ground-truth sidecars of `visphere render` (JSON) |
//! | [`vector_map`] | perspective vector maps (EXR, 16-bit PNG) |
//! | [`remap_maps`] | lens-to-view maps for other tools (ST map EXR, OpenCV .npy, ffmpeg PGM) |
//! | [`lut`] | LUT textures for engines (forward and inverse, EXR f32/f16, 16-bit PNG) |
//! | [`picture`], [`jpeg`], `tiff` | pictures at their own depth (`tiff`: TIFFs the `image` crate refuses) |
//! | [`exr`] | what every EXR file shares: encodings, the RGBA reader, exr's threads |
//! | [`atomic`] | the one way every output is written |
//! | `bounded` | whole files read with a bound on their size, pipes and devices too |

pub mod atomic;
pub(crate) mod bounded;
pub mod calibration;
pub mod corners;
pub mod exr;
pub mod jpeg;
pub mod lens_file;
pub mod lut;
pub mod marker_file;
pub mod picture;
pub mod poses;
pub mod remap_maps;
pub mod scene_truth;
pub(crate) mod tiff;
pub mod vector_map;
pub mod view_file;

/// Checks that `path` names a regular file (links followed): the binary readers read a header,
/// then seek or read what it announces. A FIFO blocked them until a writer came (a vector map
/// named `map.exr` that is a pipe hung `bake`), and a device fed them without end. `what` names
/// the kind of file in the message ("a picture").
pub(crate) fn require_file(path: &std::path::Path, what: &str) -> crate::error::Result<()> {
    let metadata = std::fs::metadata(path).map_err(|e| crate::error::Error::io(path, e))?;
    if metadata.is_file() {
        Ok(())
    } else {
        Err(crate::error::Error::format(
            path,
            format!("not a file (a folder, a pipe or a device): {what} is read from a file"),
        ))
    }
}

#[cfg(test)]
mod tests {
    /// The binary readers refuse a FIFO (which blocked them until a writer came), a folder and
    /// a device, naming the path, and a missing file in the system's words.
    #[cfg(unix)]
    #[test]
    fn binary_readers_take_regular_files_only() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("map.exr");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let folder = dir.path().join("folder.png");
        std::fs::create_dir(&folder).unwrap();
        let device = std::path::Path::new("/dev/zero");
        for path in [fifo.as_path(), folder.as_path(), device] {
            for error in [
                super::vector_map::read_vector_map(path).unwrap_err(),
                super::remap_maps::read_st_map(path, 8, 8).unwrap_err(),
                super::picture::read_picture(path).unwrap_err(),
            ] {
                let message = error.to_string();
                assert!(
                    message.starts_with(&path.display().to_string())
                        && message.contains("not a file (a folder, a pipe or a device)"),
                    "{message}"
                );
            }
        }
        let missing = super::vector_map::read_vector_map(&dir.path().join("none.exr"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("No such file or directory"), "{missing}");
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Atomic, crash-safe output: every file visphere writes is filled in a new temporary file beside
//! its target (a unique name, `.NAME.XXXXXX.visphere-tmp`, NAME cut short where the whole would
//! pass 255 bytes), flushed and `fsync`ed, then moved into place, and the directory `fsync`ed.
//! Without permission to overwrite, the move is a no-clobber link (`tempfile`'s
//! `persist_noclobber`): if the target appeared since it was checked (another process, a
//! re-queued shard), this writer reports it and the other's output stands. So a reader never
//! sees half a file, a run killed at any moment (SIGKILL included) leaves no partial file
//! under a final name (at most a hidden temporary one), and a failed write leaves nothing.
//! An output's mode is an ordinary new file's (0666 less the umask), not a temporary file's 0600.
//!
//! The temporary files being written are listed ([`remove_temporary_files`]): the command line
//! removes them when it is interrupted (Ctrl-C, SIGTERM, SIGHUP) before it exits, so an
//! interrupted batch leaves only whole outputs, which `--skip-existing` then keeps. Each is
//! created and listed under one lock, which the removal holds to the end: none is made after it.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use crate::error::{Error, Result};

/// The temporary files being written now (module docs).
static IN_FLIGHT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// The list, whatever a thread that panicked while holding it left (a path or two too many is
/// harmless: removing a file that is gone does nothing).
fn in_flight() -> MutexGuard<'static, Vec<PathBuf>> {
    IN_FLIGHT
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A listed temporary file, taken off the list when dropped (moved into place or removed).
struct Listed(PathBuf);

impl Drop for Listed {
    fn drop(&mut self) {
        let mut list = in_flight();
        if let Some(at) = list.iter().position(|p| *p == self.0) {
            list.swap_remove(at);
        }
    }
}

/// Removes every temporary file being written, and blocks any new one from being made: for a
/// handler of an interrupt that then ends the process (the command line's). Returns how many
/// were removed. The lock it takes is never released, so call it only on the way out.
pub fn remove_temporary_files() -> usize {
    let list = in_flight();
    let removed = list
        .iter()
        .filter(|path| std::fs::remove_file(path).is_ok())
        .count();
    std::mem::forget(list);
    removed
}

/// Whether an existing output may be replaced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Overwrite {
    /// Refuse to replace an existing file.
    #[default]
    Refuse,
    /// Replace an existing file.
    Allow,
}

impl Overwrite {
    /// `Allow` when `--overwrite` was given, else `Refuse`.
    #[must_use]
    pub fn from_flag(overwrite: bool) -> Overwrite {
        if overwrite {
            Overwrite::Allow
        } else {
            Overwrite::Refuse
        }
    }
}

/// Checks that `output` may be written: it is none of `inputs` and, unless allowed, does not
/// exist yet.
pub fn check_output(output: &Path, inputs: &[&Path], overwrite: Overwrite) -> Result<()> {
    check_not_standard_output(output)?;
    let canonical_output = canonical_or_joined(output);
    for input in inputs {
        if canonical_or_joined(input) == canonical_output {
            return Err(Error::RefusedOverwrite {
                path: output.to_path_buf(),
                reason: "the output is also an input; inputs are never overwritten".into(),
            });
        }
    }
    if output.is_dir() {
        return Err(Error::RefusedOverwrite {
            path: output.to_path_buf(),
            reason: "is a folder; an output is a file (name one inside it)".into(),
        });
    }
    if overwrite == Overwrite::Refuse && output.exists() {
        return Err(Error::RefusedOverwrite {
            path: output.to_path_buf(),
            reason: "already exists (pass --overwrite to replace it)".into(),
        });
    }
    Ok(())
}

/// `-` names the standard output (as it names the standard input for an input), never a file
/// of that name: a front end that writes an output to stdout takes it before the output comes
/// here (`pose -o -`); any other output named `-` is refused, not written as a file `-` (a
/// file of that name is still `./-`).
fn check_not_standard_output(output: &Path) -> Result<()> {
    if output == Path::new("-") {
        return Err(Error::RefusedOverwrite {
            path: output.to_path_buf(),
            reason: "the standard output takes no file here: this output is written to a file, \
                     name one"
                .into(),
        });
    }
    Ok(())
}

/// Checks that one run's `outputs` name different files: two on one file would leave only the
/// one written last (a picture replaced by its own sidecar). Names are compared as
/// [`check_output`] compares an output with the inputs (canonical where they exist).
pub fn check_distinct_outputs(outputs: &[&Path]) -> Result<()> {
    let canonical: Vec<PathBuf> = outputs.iter().map(|p| canonical_or_joined(p)).collect();
    for (later, path) in canonical.iter().enumerate() {
        if let Some(first) = canonical[..later].iter().position(|p| p == path) {
            let also = if outputs[first] == outputs[later] {
                String::new()
            } else {
                format!(" (also named {})", outputs[first].display())
            };
            return Err(Error::RefusedOverwrite {
                path: outputs[later].to_path_buf(),
                reason: format!(
                    "named for two outputs of one run{also}; each output needs its own file"
                ),
            });
        }
    }
    Ok(())
}

fn canonical_or_joined(path: &Path) -> PathBuf {
    if let Ok(canonical) = path.canonicalize() {
        return canonical;
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match (parent.canonicalize(), path.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => path.to_path_buf(),
    }
}

/// Writes `path` atomically and crash-safely (see the module docs): `write` fills a new
/// temporary file beside it, which is synced and moved into place only if `write` succeeds;
/// with [`Overwrite::Refuse`] an existing `path` is never replaced, even one that appeared while
/// `write` ran.
pub fn write_atomically<F>(path: &Path, overwrite: Overwrite, write: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<()>,
{
    check_not_standard_output(path)?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| Error::format(path, "an output path needs a file name"))?;
    check_folder(path, dir)?;
    // Made and listed under the list's lock (module docs).
    let (temp, _listed) = {
        let mut list = in_flight();
        let prefix = format!(".{}.", temporary_stem(&name.to_string_lossy()));
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(TEMPORARY_SUFFIX);
        // An output is an ordinary file, made as `File::create` makes one: mode 0666 less the
        // umask (tempfile's default, 0600, is for files private to their process; outputs
        // in a shared folder were unreadable to the group).
        #[cfg(unix)]
        builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
        let temp = builder.tempfile_in(dir).map_err(|e| Error::io(dir, e))?;
        list.push(temp.path().to_path_buf());
        let listed = Listed(temp.path().to_path_buf());
        (temp, listed)
    };
    // Errors name the output, not its temporary file ("out/x.png: No space left on device").
    let handle = temp.as_file().try_clone().map_err(|e| Error::io(path, e))?;
    let mut writer = BufWriter::with_capacity(1 << 20, handle);
    // On any error `temp` is dropped, which removes the temporary file.
    write(&mut writer)?;
    writer.flush().map_err(|e| Error::io(path, e))?;
    drop(writer);
    temp.as_file().sync_all().map_err(|e| Error::io(path, e))?;
    let moved = match overwrite {
        Overwrite::Allow => temp.persist(path),
        Overwrite::Refuse => temp.persist_noclobber(path),
    };
    match moved {
        Ok(_) => {}
        Err(error) if error.error.kind() == std::io::ErrorKind::AlreadyExists => {
            return Err(Error::OutputAppeared {
                path: path.to_path_buf(),
            });
        }
        Err(error) => return Err(Error::io(path, error.error)),
    }
    // The rename is durable once the directory is: sync it (where the platform can).
    if let Ok(handle) = File::open(dir) {
        let _ = handle.sync_all();
    }
    Ok(())
}

/// The longest file name most file systems take (ext4, XFS, btrfs, APFS, NTFS: 255 bytes).
const NAME_MAX_BYTES: usize = 255;

/// Bytes a temporary file's name adds to the output's stem: the leading and the following dot,
/// tempfile's six random characters and [`TEMPORARY_SUFFIX`].
const TEMPORARY_NAME_OVERHEAD: usize = 1 + 1 + 6 + TEMPORARY_SUFFIX.len();

/// The end of every temporary file's name.
const TEMPORARY_SUFFIX: &str = ".visphere-tmp";

/// The output's name as its temporary file's name holds it: whole where the temporary name then
/// fits [`NAME_MAX_BYTES`], else its first bytes (at a character's boundary), so an output whose
/// own name is legal, up to 255 bytes, can be written ("File name too long" for the temporary
/// file, once).
fn temporary_stem(name: &str) -> &str {
    let budget = NAME_MAX_BYTES - TEMPORARY_NAME_OVERHEAD;
    if name.len() <= budget {
        return name;
    }
    let end = (0..=budget)
        .rev()
        .find(|&i| name.is_char_boundary(i))
        .unwrap_or(0);
    &name[..end]
}

/// The folder `dir` that `output` is to be written in exists and is a folder: said in those
/// words, not as the temporary file's "No such file or directory".
fn check_folder(output: &Path, dir: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(metadata) if metadata.is_dir() => Ok(()),
        Ok(_) => Err(Error::format(
            output,
            format!("cannot be written: {} is not a folder", dir.display()),
        )),
        Err(error) if error.kind() == std::io::ErrorKind::NotFound => Err(Error::format(
            output,
            format!(
                "cannot be written: its folder {} does not exist",
                dir.display()
            ),
        )),
        Err(error) => Err(Error::io(dir, error)),
    }
}

/// Creates the folder `dir` for outputs, and its parents, as `mkdir -p` does; a file in the
/// way is named as such ("not a folder"), not as `mkdir`'s "File exists".
pub fn create_output_dir(dir: &Path) -> Result<()> {
    if let Ok(metadata) = std::fs::metadata(dir)
        && !metadata.is_dir()
    {
        return Err(Error::format(
            dir,
            "cannot hold the outputs: it is a file, not a folder",
        ));
    }
    std::fs::create_dir_all(dir).map_err(|error| {
        // A file in the way higher up: name the part of the path that is one.
        let blocking = dir
            .ancestors()
            .skip(1)
            .find(|a| !a.as_os_str().is_empty() && a.is_file());
        match blocking {
            Some(file) => Error::format(
                dir,
                format!(
                    "cannot hold the outputs: {} is a file, not a folder",
                    file.display()
                ),
            ),
            None => Error::io(dir, error),
        }
    })
}

/// Writes `text` to `path` atomically.
pub fn write_text(path: &Path, text: &str, overwrite: Overwrite) -> Result<()> {
    write_atomically(path, overwrite, |w| {
        w.write_all(text.as_bytes()).map_err(|e| Error::io(path, e))
    })
}

pub use crate::io::jpeg::JPEG_QUALITY;

/// Writes a picture atomically in the format its extension names (PNG, JPEG, TIFF, EXR: any
/// other is refused, [`crate::io::picture::check_picture_output`]); JPEG drops the alpha
/// channel and goes through [`write_jpeg_rgba8`], EXR holds the channels as floats.
pub fn write_picture(
    path: &Path,
    picture: &image::DynamicImage,
    overwrite: Overwrite,
) -> Result<()> {
    crate::io::picture::check_picture_output(path)?;
    let format = image::ImageFormat::from_path(path)
        .map_err(|e| Error::format(path, format!("unknown picture format: {e}")))?;
    if format == image::ImageFormat::OpenExr {
        // Through visphere's own EXR writer (the `image` crate's is not built in), as floats.
        let rgba = picture.to_rgba32f();
        let float = crate::picture::FloatImage {
            width: rgba.width(),
            height: rgba.height(),
            pixels: rgba.pixels().map(|p| p.0).collect(),
            unit_range: true,
        };
        return crate::io::picture::write_exr(path, &float, overwrite);
    }
    if format == image::ImageFormat::Jpeg {
        let rgba = picture.to_rgba8();
        return write_jpeg_rgba8(path, rgba.width(), rgba.height(), rgba.as_raw(), overwrite);
    }
    write_atomically(path, overwrite, |w| {
        picture
            .write_to(w, format)
            .map_err(|e| Error::format(path, format!("writing the picture: {e}")))
    })
}

/// Writes interleaved RGBA8 rows (`width * height * 4` bytes, alpha dropped) atomically as a
/// baseline JPEG at [`JPEG_QUALITY`], chroma 4:2:0, through libjpeg-turbo's code
/// ([`crate::io::jpeg`]). The file is encoded in memory first, so only I/O can fail mid-write.
pub fn write_jpeg_rgba8(
    path: &Path,
    width: u32,
    height: u32,
    rgba: &[u8],
    overwrite: Overwrite,
) -> Result<()> {
    let bytes =
        crate::io::jpeg::encode_rgba8(width, height, rgba).map_err(|e| Error::format(path, e))?;
    write_bytes_atomically(path, &bytes, overwrite)
}

/// [`write_jpeg_rgba8`] of grey rows (`width * height` bytes): a one-channel JPEG.
pub fn write_jpeg_grey8(
    path: &Path,
    width: u32,
    height: u32,
    grey: &[u8],
    overwrite: Overwrite,
) -> Result<()> {
    let bytes =
        crate::io::jpeg::encode_grey8(width, height, grey).map_err(|e| Error::format(path, e))?;
    write_bytes_atomically(path, &bytes, overwrite)
}

/// `bytes` written atomically to `path` ([`write_atomically`]).
fn write_bytes_atomically(path: &Path, bytes: &[u8], overwrite: Overwrite) -> Result<()> {
    write_atomically(path, overwrite, |w| {
        w.write_all(bytes).map_err(|e| Error::io(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two outputs of one run on one file, however spelled, are refused before anything is
    /// written; different files pass.
    #[test]
    fn two_outputs_on_one_file_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let picture = dir.path().join("out.png");
        let spelled = dir.path().join(".").join("out.png");
        let sidecar = dir.path().join("out.truth.json");
        assert!(check_distinct_outputs(&[&picture, &sidecar]).is_ok());
        assert!(check_distinct_outputs(&[&picture]).is_ok());
        for (a, b) in [(&picture, &picture), (&picture, &spelled)] {
            let Err(Error::RefusedOverwrite { path, reason }) =
                check_distinct_outputs(&[a, &sidecar, b])
            else {
                panic!(
                    "{} and {} were taken as two files",
                    a.display(),
                    b.display()
                );
            };
            assert_eq!(&path, b);
            assert!(
                reason.contains("named for two outputs of one run"),
                "{reason}"
            );
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.bin");
        let result = write_atomically(&target, Overwrite::Refuse, |w| {
            w.write_all(b"partial").unwrap();
            Err(Error::Degenerate("stop".into()))
        });
        assert!(result.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    /// An output gets the mode any program's new file gets (0666 less the umask), as
    /// `File::create` makes one beside it: not tempfile's private 0600, which left outputs in a
    /// shared folder unreadable to the group.
    #[cfg(unix)]
    #[test]
    fn an_output_gets_an_ordinary_files_mode() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let ordinary = dir.path().join("ordinary");
        File::create(&ordinary).unwrap();
        let expected = ordinary.metadata().unwrap().permissions().mode() & 0o777;
        assert_ne!(
            expected, 0o600,
            "this test needs a umask that leaves more than 0600"
        );
        for overwrite in [Overwrite::Refuse, Overwrite::Allow] {
            let target = dir.path().join("out.txt");
            write_text(&target, "text", overwrite).unwrap();
            let mode = target.metadata().unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, expected, "{mode:o} against {expected:o}");
        }
    }

    /// An output whose name is as long as a file name may be (255 bytes, multi-byte characters
    /// at the cut included) is written: its temporary file's name holds only the name's first
    /// bytes, so it is not too long itself.
    #[test]
    fn an_output_of_the_longest_name_is_written() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            format!("{}.png", "a".repeat(NAME_MAX_BYTES - 4)),
            format!("{}.txt", "é".repeat((NAME_MAX_BYTES - 4) / 2)),
        ] {
            assert!(name.len() <= NAME_MAX_BYTES);
            let target = dir.path().join(&name);
            write_text(&target, "text", Overwrite::Refuse).unwrap();
            assert_eq!(std::fs::read_to_string(&target).unwrap(), "text");
        }
        assert_eq!(temporary_stem("short.png"), "short.png");
        let accents = "é".repeat(200);
        let stem = temporary_stem(&accents);
        assert!(stem.len() + TEMPORARY_NAME_OVERHEAD <= NAME_MAX_BYTES);
        assert!(stem.len() + TEMPORARY_NAME_OVERHEAD >= NAME_MAX_BYTES - 1);
    }

    #[test]
    fn jpeg_round_trip_is_faithful_and_drops_alpha() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("ramp.jpg");
        let (width, height) = (96u32, 64u32);
        let rgba: Vec<u8> = (0..width * height)
            .flat_map(|i| {
                let (x, y) = (i % width, i / width);
                [(x * 2) as u8, (y * 3) as u8, 128, (i % 7) as u8]
            })
            .collect();
        write_jpeg_rgba8(&target, width, height, &rgba, Overwrite::Refuse).unwrap();
        let read = image::open(&target).unwrap();
        assert_eq!(read.color(), image::ColorType::Rgb8, "JPEG keeps no alpha");
        let read = read.to_rgb8();
        assert_eq!(read.dimensions(), (width, height));
        let squared: f64 = read
            .pixels()
            .zip(rgba.chunks_exact(4))
            .flat_map(|(p, q)| (0..3).map(move |c| f64::from(p.0[c]) - f64::from(q[c])))
            .map(|d| d * d)
            .sum();
        let psnr = 10.0 * (255.0f64.powi(2) * f64::from(width * height * 3) / squared).log10();
        assert!(
            psnr > 40.0,
            "quality {JPEG_QUALITY} gave {psnr:.1} dB on a smooth ramp"
        );
    }

    #[test]
    fn jpeg_beyond_its_size_limit_is_refused_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("wide.jpg");
        let error =
            write_jpeg_rgba8(&target, 70_000, 1, &[0; 280_000], Overwrite::Refuse).unwrap_err();
        assert!(error.to_string().contains("65535"), "{error}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn an_output_that_appears_meanwhile_is_kept_unless_overwriting() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.txt");
        let result = write_atomically(&target, Overwrite::Refuse, |w| {
            // Another writer finishes first.
            std::fs::write(&target, b"theirs").unwrap();
            w.write_all(b"ours").map_err(|e| Error::io(&target, e))
        });
        assert!(
            matches!(result, Err(Error::OutputAppeared { .. })),
            "{result:?}"
        );
        assert_eq!(std::fs::read(&target).unwrap(), b"theirs");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary file left"
        );
        write_text(&target, "ours", Overwrite::Allow).unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"ours");
    }

    #[test]
    fn refuses_existing_and_input_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.png");
        std::fs::write(&file, b"x").unwrap();
        assert!(check_output(&file, &[], Overwrite::Refuse).is_err());
        assert!(check_output(&file, &[], Overwrite::Allow).is_ok());
        assert!(check_output(&file, &[&file], Overwrite::Allow).is_err());
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! View files: the output view of a reprojection, `--view FILE`. A view is a lens plus an
//! orientation, and the file says so literally: any lens file verbatim (its `model` line
//! included), or `lens = "path/to/lens.toml"`, or an equirectangular projection, plus at most
//! one orientation.
//!
//! ```toml
//! model = "universal"        # a whole lens file, as for --lens ...
//! k = 1.0
//! width = 1920
//! height = 1080
//! fov_deg = 100.0
//! # ... or instead: lens = "rectilinear.toml" (relative to this file)
//! # ... or instead: projection = "equirectangular" with width and height only
//! yaw_deg = 30.0             # look right; pitch_deg looks up, roll_deg turns clockwise
//! # or instead of yaw/pitch/roll: rotation = [[...], [...], [...]]  (rows; view ray -> input ray)
//! # or: face_marker = { poses = "poses.json", id = "m7" }   (a `visphere pose` result)
//! ```
//!
//! Frames and angles: [`crate::view`]. Keys that are not orientation keys are the lens file's
//! and are checked by [`crate::io::lens_file`], so a misspelt key is named in the error.

use std::path::{Path, PathBuf};

use glam::DMat3;
use serde::Deserialize;

use crate::error::{Error, Result};
use crate::io::lens_file::{LensFile, load_lens, parse_toml, read_text};
use crate::lens::Lens;
use crate::view::{Projection, View, facing_rotation};

/// The keys a view file has beside its lens.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Orientation {
    /// "lens" (default; "universal" is read the same) or "equirectangular".
    projection: Option<String>,
    /// A lens file to use, relative to the view file, instead of the lens's own keys.
    lens: Option<PathBuf>,
    /// Yaw, degrees (positive looks right).
    yaw_deg: Option<f64>,
    /// Pitch, degrees (positive looks up).
    pitch_deg: Option<f64>,
    /// Roll, degrees (positive turns the view clockwise).
    roll_deg: Option<f64>,
    /// Rotation rows (view ray → input-camera ray), instead of yaw, pitch and roll.
    rotation: Option<[[f64; 3]; 3]>,
    /// Face a marker solved by `visphere pose`.
    face_marker: Option<FaceMarker>,
}

/// The orientation keys, split from the lens's.
const ORIENTATION_KEYS: [&str; 7] = [
    "projection",
    "lens",
    "yaw_deg",
    "pitch_deg",
    "roll_deg",
    "rotation",
    "face_marker",
];

/// A marker of a `visphere pose` output to face: the view looks at the marker's centre with the
/// marker upright.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaceMarker {
    /// The pose command's JSON output, relative to the view file.
    pub poses: PathBuf,
    /// The quad's id in it.
    pub id: String,
}

/// A view file to write: a lens (or the whole sphere, equirectangular) and yaw, pitch and roll.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewFile {
    /// The view's projection.
    pub projection: ViewProjection,
    /// Yaw, pitch and roll in degrees (see [`crate::view`]).
    pub yaw_pitch_roll_deg: [f64; 3],
}

/// The projection of a [`ViewFile`].
#[derive(Clone, Debug, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "one a view file, read once a run: its size does not matter, and a box would not help"
)]
pub enum ViewProjection {
    /// A lens file's keys, verbatim.
    Lens(LensFile),
    /// Longitude across `width`, latitude down `height`.
    Equirectangular {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
}

impl ViewFile {
    /// The file's TOML text, after `comment` (one `# ` line each); zero angles are left out.
    pub fn to_toml(&self, comment: &str) -> Result<String> {
        let mut text: String = comment.lines().map(|l| format!("# {l}\n")).collect();
        match &self.projection {
            ViewProjection::Lens(lens) => text.push_str(
                &toml::to_string(lens)
                    .map_err(|e| Error::Internal(format!("view file to TOML: {e}")))?,
            ),
            ViewProjection::Equirectangular { width, height } => text.push_str(&format!(
                "projection = \"equirectangular\"\nwidth = {width}\nheight = {height}\n"
            )),
        }
        for (key, angle) in ["yaw_deg", "pitch_deg", "roll_deg"]
            .into_iter()
            .zip(self.yaw_pitch_roll_deg)
        {
            if angle != 0.0 {
                text.push_str(&format!("{key} = {}\n", toml::Value::Float(angle)));
            }
        }
        Ok(text)
    }
}

/// Reads a view file (see the module docs).
pub fn load_view(path: &Path) -> Result<View> {
    // A vector map was read as TOML ("not UTF-8 text (at byte 210)").
    if crate::io::lens_file::is_vector_map_path(path) {
        return Err(Error::InvalidLens {
            source_name: path.display().to_string(),
            field: "model",
            reason: "a vector map cannot be a view yet (a view is a TOML view or lens file of a \
                     parametric lens)"
                .into(),
        });
    }
    let text = read_text(path)?;
    let mut table: toml::Table = parse_toml(path, &text)?;
    let mut keys = toml::Table::new();
    for key in ORIENTATION_KEYS {
        if let Some(value) = table.remove(key) {
            keys.insert(key.to_string(), value);
        }
    }
    let orientation: Orientation = toml::Value::Table(keys)
        .try_into()
        .map_err(|e: toml::de::Error| syntax(path, &e))?;
    let invalid = |field: &'static str, reason: &str| Error::InvalidLens {
        source_name: path.display().to_string(),
        field,
        reason: reason.to_string(),
    };
    let here = path.parent().unwrap_or(Path::new("."));
    let projection = match orientation.projection.as_deref().unwrap_or("lens") {
        "lens" | "universal" => {
            let lens = match &orientation.lens {
                Some(lens_path) => {
                    if let Some(key) = table.keys().next() {
                        return Err(invalid(
                            "lens",
                            &format!(
                                "give either `lens = \"file\"` or the lens's own keys, not both (found `{key}`)"
                            ),
                        ));
                    }
                    load_lens(&here.join(lens_path))?
                }
                None => {
                    let file: LensFile = toml::Value::Table(table)
                        .try_into()
                        .map_err(|e: toml::de::Error| syntax(path, &e))?;
                    file.resolve(path)?
                }
            };
            match lens {
                Lens::Universal(l) => Projection::Universal(l),
                Lens::Calibrated(l) => Projection::Calibrated(l),
                Lens::VectorMap(_) => {
                    return Err(invalid(
                        "model",
                        "a vector-map lens cannot be a view yet; use a parametric lens",
                    ));
                }
            }
        }
        "equirectangular" => {
            if orientation.lens.is_some() {
                return Err(invalid("lens", "does not apply to an equirectangular view"));
            }
            let mut size = |field: &'static str| -> Result<u32> {
                let value = table
                    .remove(field)
                    .ok_or_else(|| invalid(field, "missing"))?;
                value
                    .as_integer()
                    .and_then(|v| u32::try_from(v).ok())
                    .filter(|v| *v > 0)
                    .ok_or_else(|| invalid(field, "must be a whole number of pixels, at least 1"))
            };
            let (width, height) = (size("width")?, size("height")?);
            let pixels = u64::from(width) * u64::from(height);
            if pixels > crate::lens::MAX_LENS_PIXELS {
                return Err(invalid(
                    "width",
                    &format!(
                        "{width}x{height} is {pixels} pixels, above visphere's limit of {} (2^28)",
                        crate::lens::MAX_LENS_PIXELS
                    ),
                ));
            }
            if let Some(key) = table.keys().next() {
                return Err(Error::InvalidLens {
                    source_name: path.display().to_string(),
                    field: "projection",
                    reason: format!("`{key}` does not apply to an equirectangular view"),
                });
            }
            Projection::Equirectangular { width, height }
        }
        other => {
            return Err(invalid(
                "projection",
                &format!("unknown projection \"{other}\"; known: \"lens\", \"equirectangular\""),
            ));
        }
    };
    let rotation = rotation(path, here, &orientation)?;
    Ok(View {
        projection,
        rotation,
    })
}

fn syntax(path: &Path, error: &toml::de::Error) -> Error {
    Error::LensFileSyntax {
        path: path.to_path_buf(),
        reason: error.to_string().trim_end().replace('\n', " | "),
    }
}

/// The view's rotation from its one orientation (identity when none is given).
fn rotation(path: &Path, here: &Path, o: &Orientation) -> Result<DMat3> {
    let invalid = |field: &'static str, reason: &str| Error::InvalidLens {
        source_name: path.display().to_string(),
        field,
        reason: reason.to_string(),
    };
    let angles = [o.yaw_deg, o.pitch_deg, o.roll_deg];
    let has_angles = angles.iter().any(Option::is_some);
    if let Some(face) = &o.face_marker {
        if o.rotation.is_some() || has_angles {
            return Err(invalid(
                "face_marker",
                "give one orientation: face_marker, rotation or yaw/pitch/roll",
            ));
        }
        return face_marker_rotation(&here.join(&face.poses), &face.id);
    }
    match (o.rotation, has_angles) {
        (Some(_), true) => Err(invalid(
            "rotation",
            "give either rotation or yaw/pitch/roll, not both",
        )),
        (Some(rows), false) => {
            let m = DMat3::from_cols_array_2d(&rows).transpose();
            let orthogonal = (m.transpose() * m - DMat3::IDENTITY)
                .to_cols_array()
                .iter()
                .all(|v| v.abs() < 1e-6)
                && m.determinant() > 0.0;
            if orthogonal {
                Ok(m)
            } else {
                Err(invalid(
                    "rotation",
                    "is not a rotation matrix (orthonormal, determinant +1)",
                ))
            }
        }
        (None, _) => {
            let [yaw, pitch, roll] = angles.map(|a| a.unwrap_or(0.0));
            if ![yaw, pitch, roll].iter().all(|a| a.is_finite()) {
                return Err(invalid("yaw_deg", "angles must be finite numbers"));
            }
            Ok(View::yaw_pitch_roll(yaw, pitch, roll))
        }
    }
}

/// The rotation that faces quad `id` of the pose file at `poses`.
fn face_marker_rotation(poses: &Path, id: &str) -> Result<DMat3> {
    let file = crate::io::poses::read_pose_file(poses)?;
    let record = file
        .quads
        .iter()
        .find(|q| q.id == id)
        .ok_or_else(|| Error::format(poses, format!("no quad with id \"{id}\"")))?;
    let pose = record.pose().ok_or_else(|| {
        Error::format(
            poses,
            format!("quad \"{id}\" has no pose: {}", record.status),
        )
    })?;
    // The rotation's first column is the marker's x axis in the camera frame.
    facing_rotation(pose.translation, pose.rotation.x_axis)
        .ok_or_else(|| Error::format(poses, format!("quad \"{id}\" is at the camera's centre")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lens::{FovAxis, UniversalLens};

    #[test]
    fn written_view_files_read_back_as_the_view() {
        let dir = tempfile::tempdir().unwrap();
        let lens = UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 96, 72).unwrap();
        for (file, projection) in [
            (
                ViewProjection::Lens(LensFile::of_universal(&lens)),
                Projection::Universal(lens),
            ),
            (
                ViewProjection::Equirectangular {
                    width: 64,
                    height: 32,
                },
                Projection::Equirectangular {
                    width: 64,
                    height: 32,
                },
            ),
        ] {
            let path = dir.path().join("view.toml");
            let _ = std::fs::remove_file(&path);
            let view_file = ViewFile {
                projection: file,
                yaw_pitch_roll_deg: [30.0, -10.0, 0.0],
            };
            let text = view_file.to_toml("a test view").unwrap();
            crate::io::atomic::write_text(&path, &text, crate::io::atomic::Overwrite::Refuse)
                .unwrap();
            let view = load_view(&path).unwrap();
            assert_eq!(view.projection, projection);
            let expected = View::yaw_pitch_roll(30.0, -10.0, 0.0);
            assert!((view.rotation - expected).abs_diff_eq(DMat3::ZERO, 1e-12));
        }
    }
}

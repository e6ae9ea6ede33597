// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker files (`visphere render --markers`): markers of any dictionary placed in the room
//! scenes, one `[[marker]]` table each.
//!
//! ```toml
//! [[marker]]
//! family = "aruco:4x4_50"   # any dictionary `visphere detect --markers` reads
//! id = 7
//! side = 0.12               # the black square, metres
//! centre = [0.5, -0.2, 2.0] # room frame (OpenCV's: x right, y down, z forward), metres
//! roll_deg = 15             # facing the camera, turned about its normal; or instead
//! # rvec = [0.1, 2.9, 0.0]  # the marker-to-room rotation as OpenCV's Rodrigues vector
//! ```

use std::path::Path;

use glam::{DMat3, DVec3};

use super::lens_file::{parse_toml, read_text};
use crate::error::{Error, Result};
use crate::markers::Dictionary;
use crate::pose::Pose;
use crate::scene::SceneMarker;

/// A marker file.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerFile {
    #[serde(default)]
    marker: Vec<MarkerEntry>,
}

/// One `[[marker]]` table.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerEntry {
    family: String,
    id: usize,
    side: f64,
    centre: [f64; 3],
    #[serde(default)]
    roll_deg: f64,
    rvec: Option<[f64; 3]>,
}

/// The markers of the file at `path`, each facing a camera at `camera` (room frame) unless its
/// `rvec` is given. A file that is not one, an unknown family, an id the dictionary lacks, or a
/// side, centre or rotation that is not finite and non-degenerate is an error naming the file and
/// the marker's index.
pub fn load_markers(path: &Path, camera: DVec3) -> Result<Vec<SceneMarker>> {
    let text = read_text(path)?;
    let file: MarkerFile = parse_toml(path, &text)?;
    file.marker
        .iter()
        .enumerate()
        .map(|(index, entry)| {
            place(entry, camera).map_err(|reason| {
                Error::format(path, format!("marker {index} ({}): {reason}", entry.family))
            })
        })
        .collect()
}

fn place(entry: &MarkerEntry, camera: DVec3) -> std::result::Result<SceneMarker, String> {
    let dictionary: Dictionary = entry.family.parse().map_err(|e| format!("{e}"))?;
    let centre = DVec3::from_array(entry.centre);
    if !centre.is_finite() {
        return Err(format!("`centre` {:?} is not finite", entry.centre));
    }
    let placed = match entry.rvec {
        Some(rvec) => {
            let v = DVec3::from_array(rvec);
            if !v.is_finite() {
                return Err(format!("`rvec` {rvec:?} is not finite"));
            }
            let angle = v.length();
            let rotation = if angle > 0.0 {
                DMat3::from_axis_angle(v / angle, angle)
            } else {
                DMat3::IDENTITY
            };
            SceneMarker::from_dictionary(
                dictionary,
                entry.id,
                entry.side,
                Pose {
                    rotation,
                    translation: centre,
                },
            )
        }
        None => {
            if !entry.roll_deg.is_finite() {
                return Err(format!("`roll_deg` {} is not finite", entry.roll_deg));
            }
            if centre == camera {
                return Err("`centre` is the camera's position: the marker cannot face it".into());
            }
            SceneMarker::facing(
                dictionary,
                entry.id,
                entry.side,
                centre,
                camera,
                entry.roll_deg,
            )
        }
    };
    placed.map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Vec<SceneMarker>> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("markers.toml");
        std::fs::write(&path, text).unwrap();
        load_markers(&path, DVec3::ZERO)
    }

    #[test]
    fn facing_and_rotated_markers_load() {
        let markers = load(
            "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 3\nside = 0.1\ncentre = [0, 0, 2]\nroll_deg = 30\n\
             [[marker]]\nfamily = \"apriltag:36h11\"\nid = 586\nside = 0.2\ncentre = [1, 0, 2]\nrvec = [0, 3.14159, 0]\n",
        )
        .unwrap();
        assert_eq!(markers.len(), 2);
        assert_eq!(markers[0].marker_id, Some(3));
        // Facing the camera at the origin: its z axis (out of its face) points back at it.
        assert!(markers[0].pose.rotation.z_axis.dot(DVec3::NEG_Z) > 1.0 - 1e-12);
        assert_eq!(markers[1].side, 0.2);
    }

    #[test]
    fn bad_markers_name_the_marker_and_the_fault() {
        for (text, expected) in [
            (
                "[[marker]]\nfamily = \"aruco:9x9\"\nid = 0\nside = 0.1\ncentre = [0, 0, 2]\n",
                "marker 0",
            ),
            (
                "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 50\nside = 0.1\ncentre = [0, 0, 2]\n",
                "no marker 50",
            ),
            (
                "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 1\nside = 0.1\ncentre = [0, 0, 0]\n",
                "camera's position",
            ),
            (
                "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 1\nside = 0.1\ncentre = [0, 0, inf]\n",
                "not finite",
            ),
            (
                "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 1\nside = 0.1\ncentre = [0, 0, 1]\nrvec = [nan, 0, 0]\n",
                "not finite",
            ),
            (
                "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 1\nside = 0.0\ncentre = [0, 0, 1]\n",
                "positive",
            ),
            (
                "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 1\nside = 0.1\ncentre = [0, 0, 1]\nroll_deg = nan\n",
                "roll_deg",
            ),
            ("[[marker]]\nfamily = 3\n", "line"),
            (
                "[[marker]]\nfamily = \"aruco:4x4_50\"\nid = 1\nside = 0.1\ncentre = [0, 0, 1]\nsize = 2\n",
                "size",
            ),
        ] {
            let error = load(text).unwrap_err().to_string();
            assert!(error.contains(expected), "{text:?}: {error}");
            assert!(error.contains("markers.toml"), "{error}");
        }
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Pose files: what `visphere pose` writes, and what a view's `face_marker` reads back.
//!
//! One record per input quad, in input order: `status` is `"ok"` or why the quad has no pose.
//! A solved quad has the marker-to-camera rotation (rows; marker x right, y down, z into the
//! marker, as OpenCV's `solvePnP`), the translation of its centre, both as OpenCV's rvec/tvec,
//! its corners in the camera frame, the camera's position in the marker's frame, the RMS
//! reprojection error, and, from the refined solver, the planar flip as `second`. The JSON
//! Schema of [`PoseFile`] is `schemas/poses.schema.json` (`tests/schemas.rs` checks it against
//! these types).

use std::path::Path;

use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::pose::batch::BatchPose;
use crate::pose::{MarkerSize, Pose};

/// The `status` of a solved quad.
pub const STATUS_OK: &str = "ok";

/// A pose file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PoseFile {
    /// The lens the corners were seen through (one line, as `visphere info` describes it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lens: Option<String>,
    /// "refined" or "closed-form".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Marker width and height, in the unit of the translations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marker_size: Option<[f64; 2]>,
    /// One record per input quad, in input order.
    pub quads: Vec<PoseRecord>,
}

/// One quad's outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PoseRecord {
    /// The quad's id from the corner file.
    pub id: String,
    /// "ok", or why the quad has no pose.
    pub status: String,
    /// The best pose, where solved.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub solution: Option<SolutionRecord>,
    /// The paper's pose matrix (eq. 9) as written, from the f64 solver.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_matrix: Option<[[f64; 3]; 3]>,
    /// Angle between the two vanishing directions, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vanishing_angle_deg: Option<f64>,
    /// Levenberg-Marquardt iterations of the best solution (0 for the closed form).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
    /// Whether the pose and its flip fit the corners too alike to tell apart.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ambiguous: Option<bool>,
    /// The refined planar flip, where it ends in a minimum other than the best's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second: Option<SolutionRecord>,
}

/// One pose of a marker.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SolutionRecord {
    /// Marker-to-camera rotation, rows (its columns are the marker's axes in the camera frame).
    pub rotation: [[f64; 3]; 3],
    /// The marker's centre in the camera frame.
    pub translation: [f64; 3],
    /// The rotation as OpenCV's Rodrigues vector.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rvec: Option<[f64; 3]>,
    /// The translation, as OpenCV's tvec.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tvec: Option<[f64; 3]>,
    /// Corners A, B, C, D in the camera frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corners_camera: Option<[[f64; 3]; 4]>,
    /// The camera's centre in the marker's frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_position: Option<[f64; 3]>,
    /// RMS reprojection error, pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reprojection_rms_px: Option<f64>,
}

fn rows(m: DMat3) -> [[f64; 3]; 3] {
    m.transpose().to_cols_array_2d()
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl SolutionRecord {
    /// The record of `pose` of a marker of `size`, fitting its corners to `rms_px`.
    #[must_use]
    pub fn new(pose: &Pose, rms_px: f64, size: MarkerSize) -> SolutionRecord {
        SolutionRecord {
            rotation: rows(pose.rotation),
            translation: pose.translation.to_array(),
            rvec: Some(pose.rvec().to_array()),
            tvec: Some(pose.translation.to_array()),
            corners_camera: Some(
                size.object_points()
                    .map(|p| (pose.rotation * p + pose.translation).to_array()),
            ),
            camera_position: Some(pose.camera_position().to_array()),
            reprojection_rms_px: finite(rms_px),
        }
    }

    /// The pose this record holds.
    #[must_use]
    pub fn pose(&self) -> Pose {
        Pose {
            rotation: DMat3::from_cols_array_2d(&self.rotation).transpose(),
            translation: DVec3::from_array(self.translation),
        }
    }
}

impl PoseRecord {
    /// A solved quad.
    #[must_use]
    pub fn solved(id: impl Into<String>, solved: &BatchPose, size: MarkerSize) -> PoseRecord {
        PoseRecord {
            id: id.into(),
            status: STATUS_OK.into(),
            solution: Some(SolutionRecord::new(&solved.best, solved.best_rms_px, size)),
            pose_matrix: solved.paper_pose_matrix.map(rows),
            vanishing_angle_deg: finite(solved.vanishing_angle_deg),
            iterations: Some(solved.iterations),
            ambiguous: Some(solved.ambiguous),
            second: solved
                .second
                .map(|(pose, rms)| SolutionRecord::new(&pose, rms, size)),
        }
    }

    /// A quad with no pose, and why.
    #[must_use]
    pub fn failed(id: impl Into<String>, reason: impl Into<String>) -> PoseRecord {
        PoseRecord {
            id: id.into(),
            status: reason.into(),
            solution: None,
            pose_matrix: None,
            vanishing_angle_deg: None,
            iterations: None,
            ambiguous: None,
            second: None,
        }
    }

    /// The best pose, where the quad was solved.
    #[must_use]
    pub fn pose(&self) -> Option<Pose> {
        (self.status == STATUS_OK)
            .then(|| self.solution.as_ref().map(SolutionRecord::pose))
            .flatten()
    }
}

impl PoseFile {
    /// The text of the file: pretty JSON and a final newline. A batch's file is written as it
    /// is made, record by record ([`StreamedPoseFile`], the same bytes).
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map(|text| text + "\n")
            .map_err(|e| Error::Internal(format!("pose file to JSON: {e}")))
    }
}

/// A pose file written as it is made, [`PoseFile::to_json`]'s bytes without the records
/// held: `record(i)` makes quad i's record as the writer reaches it. A batch's records are
/// about 0.8 KB a quad in memory (their fields and two strings), which the results they are
/// made from do not need (`visphere pose` of 2 million quads held them all: 1.77 KB a quad).
pub struct StreamedPoseFile<F> {
    /// [`PoseFile::lens`].
    pub lens: Option<String>,
    /// [`PoseFile::method`].
    pub method: Option<String>,
    /// [`PoseFile::marker_size`].
    pub marker_size: Option<[f64; 2]>,
    /// How many records.
    pub count: usize,
    /// Quad i's record, i < `count`.
    pub record: F,
}

impl<F: Fn(usize) -> PoseRecord> StreamedPoseFile<F> {
    /// The file's text written to `writer`, as [`PoseFile::to_json`] makes it: a batch's file
    /// is about 3.4 KB a quad, 6.8 GB for the 2 million quads of a 100 MB corner file, which as
    /// one string was more than the process could allocate.
    pub fn write_json<W: std::io::Write + ?Sized>(&self, writer: &mut W) -> std::io::Result<()> {
        serde_json::to_writer_pretty(&mut *writer, self)?;
        writer.write_all(b"\n")
    }

    /// Writes the file to `path` atomically ([`crate::io::atomic::write_atomically`]).
    pub fn write(&self, path: &Path, overwrite: crate::io::atomic::Overwrite) -> Result<()> {
        crate::io::atomic::write_atomically(path, overwrite, |w| {
            self.write_json(w).map_err(|e| Error::io(path, e))
        })
    }
}

/// [`PoseFile`]'s fields in its order, its `quads` made one at a time.
impl<F: Fn(usize) -> PoseRecord> Serialize for StreamedPoseFile<F> {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        /// The records as a sequence made as it is written.
        struct Records<'a, F>(&'a StreamedPoseFile<F>);
        impl<F: Fn(usize) -> PoseRecord> Serialize for Records<'_, F> {
            fn serialize<S: serde::Serializer>(
                &self,
                serializer: S,
            ) -> std::result::Result<S::Ok, S::Error> {
                serializer.collect_seq((0..self.0.count).map(|i| (self.0.record)(i)))
            }
        }
        let mut file = serializer.serialize_struct("PoseFile", 4)?;
        match &self.lens {
            Some(lens) => file.serialize_field("lens", lens)?,
            None => file.skip_field("lens")?,
        }
        match &self.method {
            Some(method) => file.serialize_field("method", method)?,
            None => file.skip_field("method")?,
        }
        match &self.marker_size {
            Some(size) => file.serialize_field("marker_size", size)?,
            None => file.skip_field("marker_size")?,
        }
        file.serialize_field("quads", &Records(self))?;
        file.end()
    }
}

/// Reads a pose file.
pub fn read_pose_file(path: &Path) -> Result<PoseFile> {
    let text = crate::io::lens_file::read_text(path)?;
    serde_json::from_str(&text).map_err(|e| Error::format(path, format!("not a pose file: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_pose_reads_back_as_the_same_pose() {
        let pose = Pose {
            rotation: DMat3::from_rotation_y(0.4) * DMat3::from_rotation_x(2.9),
            translation: DVec3::new(0.1, -0.2, 0.8),
        };
        let solved = BatchPose {
            best: pose,
            best_rms_px: 0.25,
            second: None,
            ambiguous: false,
            vanishing_angle_deg: 88.0,
            iterations: 3,
            paper_pose_matrix: None,
        };
        let file = PoseFile {
            lens: Some("universal k=1".into()),
            method: Some("refined".into()),
            marker_size: Some([0.1, 0.1]),
            quads: vec![
                PoseRecord::solved("m7", &solved, MarkerSize::square(0.1)),
                PoseRecord::failed("bad", "the quad is mirrored"),
            ],
        };
        let back: PoseFile = serde_json::from_str(&file.to_json().unwrap()).unwrap();
        assert_eq!(back, file);
        // Streamed, record by record: the same bytes, with and without the header's fields
        // and records.
        for (header, count) in [
            (file.clone(), 2),
            (PoseFile::default(), 2),
            (file.clone(), 0),
        ] {
            let streamed = StreamedPoseFile {
                lens: header.lens.clone(),
                method: header.method.clone(),
                marker_size: header.marker_size,
                count,
                record: |i: usize| file.quads[i].clone(),
            };
            let whole = PoseFile {
                quads: file.quads[..count].to_vec(),
                ..header
            };
            let mut bytes = Vec::new();
            streamed.write_json(&mut bytes).unwrap();
            assert_eq!(String::from_utf8(bytes).unwrap(), whole.to_json().unwrap());
        }
        let read = back.quads[0].pose().unwrap();
        assert!(read.rotation_angle_to(&pose) < 1e-9);
        assert!(back.quads[1].pose().is_none());
    }
}

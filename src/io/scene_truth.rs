// SPDX-License-Identifier: MIT OR Apache-2.0
//! Ground-truth sidecars of `visphere render`: what was drawn, from where, and each marker's pose
//! and corners as the view sees it (the frame and conventions of a `visphere pose` result, so a
//! rendering test can compare a detector's or solver's output with it field by field).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::poses::SolutionRecord;
use crate::scene::MarkerTruth;

/// A truth sidecar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneTruth {
    /// "room", "markers", "checker", or the environment picture's path.
    pub scene: String,
    /// The camera's position in the room, metres (room scenes).
    pub camera_position: [f64; 3],
    /// Output width and height, pixels.
    pub size: [u32; 2],
    /// The view's rotation rows (view ray → room ray).
    pub view_rotation: [[f64; 3]; 3],
    /// Rays a pixel, N x N.
    pub supersample: u32,
    /// Where it was rendered ("gpu", "cpu").
    pub rendered_on: String,
    /// The markers in the scene, seen through the view.
    pub markers: Vec<TruthMarker>,
}

/// One marker of a truth sidecar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthMarker {
    /// The marker's name: its wall, or `dictionary/id`.
    pub id: String,
    /// A wall marker's 4 x 4 code, row-major from the top-left, 1 = white.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub code: Option<u32>,
    /// A dictionary marker's dictionary (`aruco:4x4_50`, `apriltag:36h11`, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dictionary: Option<String>,
    /// Its id in that dictionary.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marker_id: Option<usize>,
    /// Width and height, metres.
    pub marker_size: [f64; 2],
    /// Its pose in the view's frame.
    #[serde(flatten)]
    pub pose: SolutionRecord,
    /// Corners A, B, C, D in the picture's pixels, `null` where outside the view's domain.
    pub corners_px: [Option<[f64; 2]>; 4],
}

impl From<&MarkerTruth> for TruthMarker {
    fn from(truth: &MarkerTruth) -> Self {
        TruthMarker {
            id: truth.marker.label.clone(),
            code: truth.marker.code,
            dictionary: truth.marker.dictionary.map(|d| d.to_string()),
            marker_id: truth.marker.marker_id,
            marker_size: [truth.size.width, truth.size.height],
            pose: SolutionRecord::new(&truth.pose, f64::NAN, truth.size),
            corners_px: truth.corners_px.map(|c| c.map(|p| [p.x, p.y])),
        }
    }
}

impl SceneTruth {
    /// Writes the sidecar atomically, as pretty JSON.
    pub fn write(&self, path: &Path, overwrite: crate::io::atomic::Overwrite) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| Error::Internal(format!("truth to JSON: {e}")))?;
        crate::io::atomic::write_text(path, &(text + "\n"), overwrite)
    }

    /// Reads a sidecar.
    pub fn read(path: &Path) -> Result<SceneTruth> {
        let text = crate::io::lens_file::read_text(path)?;
        serde_json::from_str(&text)
            .map_err(|e| Error::format(path, format!("not a truth sidecar: {e}")))
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The result of solving many quads at once: what the GPU pose kernel returns per quad, and what
//! its CPU twin returns, so the two compare field by field.

use glam::DMat3;

use super::{Pose, PoseError, PoseEstimate};

/// One quad of a batch, solved by the refined method.
#[derive(Clone, Copy, Debug)]
pub struct BatchPose {
    /// The better solution.
    pub best: Pose,
    /// Its RMS reprojection error, pixels.
    pub best_rms_px: f64,
    /// The refined flip and its RMS error, where it ends in a minimum other than the best's.
    pub second: Option<(Pose, f64)>,
    /// Whether the two fit too alike to tell apart (see [`PoseEstimate::ambiguous`]).
    pub ambiguous: bool,
    /// Angle between the vanishing directions, degrees.
    pub vanishing_angle_deg: f64,
    /// LM iterations of the best solution.
    pub iterations: usize,
    /// The paper's pose matrix (eq. 9) as written, where the solver computed it (the f64 CPU
    /// solver does; the f32 kernel does not).
    pub paper_pose_matrix: Option<DMat3>,
}

/// One quad's outcome in a batch.
pub type BatchResult = Result<BatchPose, PoseError>;

impl From<&PoseEstimate> for BatchPose {
    fn from(e: &PoseEstimate) -> Self {
        BatchPose {
            best: e.best.pose,
            best_rms_px: e.best.rms_px,
            second: e.second.map(|s| (s.pose, s.rms_px)),
            ambiguous: e.ambiguous,
            vanishing_angle_deg: e.vanishing_angle_deg(),
            iterations: e.iterations,
            paper_pose_matrix: Some(e.paper_pose_matrix()),
        }
    }
}

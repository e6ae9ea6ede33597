// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/pose.wgsl`: the pose of each quad of a batch through any lens (the kernel takes the universal one), by
//! the refined method or the paper's closed form, in f64, quads in parallel. It runs the
//! library's solver ([`crate::pose::solve`]), whose steps and constants the kernel mirrors.

use glam::DVec2;
use rayon::prelude::*;

use crate::lens::Lens;
use crate::pose::batch::{BatchPose, BatchResult};
use crate::pose::{MarkerSize, PoseMethod, solve};

/// Batches below this many quads are solved on the calling thread: handing work to the thread
/// pool costs tens of microseconds (waking its threads), a refined pose a few.
pub const PARALLEL_MIN_QUADS: usize = 64;

/// The pose of every quad (corners A, B, C, D in OpenCV pixels) by `method`, in input order.
#[must_use]
pub fn pose(
    lens: &Lens,
    quads: &[[DVec2; 4]],
    size: MarkerSize,
    method: PoseMethod,
) -> Vec<BatchResult> {
    let one =
        |corners: &[DVec2; 4]| solve(lens, corners, size, method).map(|e| BatchPose::from(&e));
    if quads.len() < PARALLEL_MIN_QUADS {
        quads.iter().map(one).collect()
    } else {
        quads.par_iter().map(one).collect()
    }
}

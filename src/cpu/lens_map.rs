// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/lens_map.wgsl`: a lens's unprojection (pixels to unit directions) or
//! projection (directions to pixels) over a batch of points, in f64, `None` outside the
//! model's domain. Points in parallel.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::lens::Lens;

/// The unit direction of every pixel, `None` outside the lens's domain.
#[must_use]
pub fn unproject(lens: &Lens, pixels: &[DVec2]) -> Vec<Option<DVec3>> {
    pixels
        .par_iter()
        .map(|p| lens.pixel_to_direction(*p))
        .collect()
}

/// The pixel of every direction, `None` outside the lens's domain.
#[must_use]
pub fn project(lens: &Lens, directions: &[DVec3]) -> Vec<Option<DVec2>> {
    directions
        .par_iter()
        .map(|d| lens.direction_to_pixel(*d))
        .collect()
}

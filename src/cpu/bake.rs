// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/bake.wgsl`: texel (i, j) = (direction of pixel (i, j), 1), or 0 outside
//! the lens's domain. Computed in f64 (the oracle), stored as f32; rows in parallel.

use glam::{DVec2, Vec4};
use rayon::prelude::*;

use crate::error::Result;
use crate::lens::{Lens, VectorMap};

/// The perspective vector map of `lens`, one texel per pixel centre.
pub fn bake(lens: &Lens) -> Result<VectorMap> {
    let (width, height) = (lens.width(), lens.height());
    let mut texels = crate::memory::filled(Vec4::ZERO, width as usize * height as usize, || {
        format!("the {width}x{height} vector map")
    })?;
    texels
        .par_chunks_mut(width as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, texel) in row.iter_mut().enumerate() {
                let pixel = DVec2::new(x as f64, y as f64);
                if let Some(direction) = lens.pixel_to_direction(pixel) {
                    *texel = direction.as_vec3().extend(1.0);
                }
            }
        });
    VectorMap::new(width, height, texels)
}

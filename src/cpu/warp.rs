// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/warp.wgsl`: output pixel (x, y) samples the source at H·(x, y, 1),
//! perspective-divided, in f32 as the kernel does; background beyond the horizon (q.z <= 0) or
//! off the source. Rows in parallel. The production path for 8-bit pictures is
//! [`crate::fast::warp`], which takes its positions from `source_position` here.

use glam::DMat3;
use rayon::prelude::*;

use super::sampling::{pack, sample};
use crate::picture::PackedImage;
use crate::sampling::{Background, Filter};
use crate::view::REPROJECT_INVALID;

/// The homography's rows in f32, as the kernel's uniform holds them.
#[must_use]
pub(crate) fn homography_rows(homography: &DMat3) -> [[f32; 3]; 3] {
    homography
        .transpose()
        .to_cols_array_2d()
        .map(|row| row.map(|v| v as f32))
}

/// The source position of output pixel (u, v), or [`REPROJECT_INVALID`] beyond the horizon:
/// q = H·(u, v, 1), p = (q.x, q.y) / q.z where q.z > 0, in the kernel's f32 arithmetic.
#[inline]
#[must_use]
pub(crate) fn source_position(rows: &[[f32; 3]; 3], u: f32, v: f32) -> [f32; 2] {
    let q = [0, 1, 2].map(|r| rows[r][0] * u + rows[r][1] * v + rows[r][2]);
    if q[2] > 0.0 {
        [q[0] / q[2], q[1] / q[2]]
    } else {
        [REPROJECT_INVALID; 2]
    }
}

/// Warps `source` into a `width` x `height` picture; `homography` maps output pixels to source
/// pixels.
#[must_use]
pub fn warp(
    source: &PackedImage,
    homography: &DMat3,
    width: u32,
    height: u32,
    filter: Filter,
    background: Background,
) -> PackedImage {
    let rows = homography_rows(homography);
    let background = pack(background.0);
    let (sw, sh) = (source.width as f32 - 0.5, source.height as f32 - 0.5);
    let mut pixels = vec![background; width as usize * height as usize];
    if !source.pixels.is_empty() {
        pixels
            .par_chunks_mut(width.max(1) as usize)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, out) in row.iter_mut().enumerate() {
                    let p = source_position(&rows, x as f32, y as f32);
                    if p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= sw && p[1] <= sh {
                        *out = pack(sample(source, p, filter));
                    }
                }
            });
    }
    PackedImage {
        width,
        height,
        pixels,
    }
}

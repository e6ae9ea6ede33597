// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/warp.wgsl`: output pixel (x, y) samples the source at H·(x, y, 1),
//! perspective-divided, in f32 as the kernel does; background beyond the horizon or off the
//! source. Rows in parallel.

use glam::DMat3;
use rayon::prelude::*;

use super::sampling::{PackedImage, pack, sample};
use crate::sampling::{Background, Filter};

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
    let h = homography
        .transpose()
        .to_cols_array_2d()
        .map(|row| row.map(|v| v as f32));
    let background = pack(background.0);
    let (sw, sh) = (source.width as f32 - 0.5, source.height as f32 - 0.5);
    let mut pixels = vec![0u32; width as usize * height as usize];
    pixels
        .par_chunks_mut(width as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let (u, v) = (x as f32, y as f32);
                let q = [0, 1, 2].map(|r| h[r][0] * u + h[r][1] * v + h[r][2]);
                *out = background;
                if q[2] > 0.0 {
                    let p = [q[0] / q[2], q[1] / q[2]];
                    if p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= sw && p[1] <= sh {
                        *out = pack(sample(source, p, filter));
                    }
                }
            }
        });
    PackedImage {
        width,
        height,
        pixels,
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/warp.wgsl`: output pixel (x, y) samples the source at H·(x, y, 1),
//! perspective-divided, in f32 as the kernel does; background beyond the horizon or off the
//! source. Rows in parallel, through the remap's fast path (`remap_rgba8/`, within 1 LSB of the
//! shared filters, tested below).

use glam::DMat3;
use rayon::prelude::*;

use super::sampling::{PackedImage, pack, sample};
use crate::sampling::{Background, Filter};
use crate::view::REPROJECT_INVALID;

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
    // The source position of output pixel (u, v), or REPROJECT_INVALID beyond the horizon: the
    // same f32 arithmetic as below and in the kernel.
    let position = |u: f32, v: f32| {
        let q = [0, 1, 2].map(|r| h[r][0] * u + h[r][1] * v + h[r][2]);
        if q[2] > 0.0 {
            [q[0] / q[2], q[1] / q[2]]
        } else {
            [REPROJECT_INVALID; 2]
        }
    };
    // The remap's fast path (within 1 LSB of the shared filters below, tested here), positions
    // computed a block of rows at a time.
    let fast = super::remap_rgba8::sample_rgba8_at(
        source,
        (width, height),
        filter,
        background,
        |y0, out| {
            for (r, row) in out.chunks_mut(width as usize).enumerate() {
                let v = (y0 + r) as f32;
                for (x, p) in row.iter_mut().enumerate() {
                    *p = position(x as f32, v);
                }
            }
        },
    );
    let pixels = fast.unwrap_or_else(|| {
        with_shared_filters(source, &position, (width, height), filter, background)
    });
    PackedImage {
        width,
        height,
        pixels,
    }
}

/// The warp through the twin's shared filters (`sampling.rs`), from output pixel positions to
/// source positions by `position`.
fn with_shared_filters(
    source: &PackedImage,
    position: &(impl Fn(f32, f32) -> [f32; 2] + Sync),
    (width, height): (u32, u32),
    filter: Filter,
    background: u32,
) -> Vec<u32> {
    let (sw, sh) = (source.width as f32 - 0.5, source.height as f32 - 0.5);
    let mut pixels = vec![0u32; width as usize * height as usize];
    pixels
        .par_chunks_mut(width as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let p = position(x as f32, y as f32);
                *out = background;
                if p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= sw && p[1] <= sh {
                    *out = pack(sample(source, p, filter));
                }
            }
        });
    pixels
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn fast_path_agrees_with_the_shared_filters_within_one_lsb() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let source = PackedImage {
            width: 64,
            height: 48,
            pixels: (0..64 * 48).map(|_| rng.random()).collect(),
        };
        // A perspective warp whose horizon crosses the output (q.z <= 0 on part of it).
        let homography =
            DMat3::from_cols_array_2d(&[[0.9, 0.05, 0.004], [-0.1, 1.1, -0.012], [3.0, -2.0, 1.0]]);
        let h = homography
            .transpose()
            .to_cols_array_2d()
            .map(|row| row.map(|v| v as f32));
        let position = |u: f32, v: f32| {
            let q = [0, 1, 2].map(|r| h[r][0] * u + h[r][1] * v + h[r][2]);
            if q[2] > 0.0 {
                [q[0] / q[2], q[1] / q[2]]
            } else {
                [REPROJECT_INVALID; 2]
            }
        };
        for filter in [
            Filter::Nearest,
            Filter::Bilinear,
            Filter::Bicubic,
            Filter::Lanczos3,
        ] {
            let fast = warp(&source, &homography, 80, 60, filter, Background::default());
            let shared = with_shared_filters(&source, &position, (80, 60), filter, 0);
            let worst = fast
                .pixels
                .iter()
                .zip(&shared)
                .flat_map(|(a, b)| {
                    a.to_le_bytes()
                        .into_iter()
                        .zip(b.to_le_bytes())
                        .map(|(x, y)| x.abs_diff(y))
                })
                .max()
                .unwrap_or(0);
            assert!(worst <= 1, "{filter:?}: {worst} LSB");
            let background = fast.pixels.iter().filter(|&&p| p == 0).count();
            assert!(
                background > 0 && background < fast.pixels.len(),
                "{filter:?}"
            );
        }
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The production CPU warp for 8-bit pictures: the spec's positions
//! (`crate::cpu::warp::source_position`, f32 as the kernel) computed a block of rows at a time
//! and sampled by the remap's fast path (`remap_rgba8/`), within 1 LSB of the spec
//! ([`crate::cpu::warp::warp`], tested below).

use glam::DMat3;

use crate::cpu::sampling::pack;
use crate::cpu::warp::{homography_rows, source_position};
use crate::picture::{PackedImage, PackedRef};
use crate::sampling::{Background, Filter};

/// Warps `source` into a `width` x `height` picture; `homography` maps output pixels to source
/// pixels.
#[must_use]
pub fn warp<'s>(
    source: impl Into<PackedRef<'s>>,
    homography: &DMat3,
    width: u32,
    height: u32,
    filter: Filter,
    background: Background,
) -> PackedImage {
    let source = source.into();
    let rows = homography_rows(homography);
    let packed_background = pack(background.0);
    let fast = super::remap_rgba8::sample_rgba8_at(
        source,
        (width, height),
        filter,
        packed_background,
        |y0, out| {
            for (r, row) in out.chunks_mut(width as usize).enumerate() {
                let v = (y0 + r) as f32;
                for (x, p) in row.iter_mut().enumerate() {
                    *p = source_position(&rows, x as f32, v);
                }
            }
        },
    );
    match fast {
        Some(pixels) => PackedImage {
            width,
            height,
            pixels,
        },
        // An empty source: the spec fills the background.
        None => crate::cpu::warp::warp(
            &source.to_owned_image(),
            homography,
            width,
            height,
            filter,
            background,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn agrees_with_the_spec_within_one_lsb() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let source = PackedImage {
            width: 64,
            height: 48,
            pixels: (0..64 * 48).map(|_| rng.random()).collect(),
        };
        // A perspective warp whose horizon crosses the output (q.z <= 0 on part of it).
        let homography =
            DMat3::from_cols_array_2d(&[[0.9, 0.05, 0.004], [-0.1, 1.1, -0.012], [3.0, -2.0, 1.0]]);
        for filter in Filter::ALL {
            let fast = warp(&source, &homography, 80, 60, filter, Background::default());
            let spec =
                crate::cpu::warp::warp(&source, &homography, 80, 60, filter, Background::default());
            assert!(fast.max_lsb_difference(&spec) <= 1, "{filter:?}");
            let background = fast.pixels.iter().filter(|&&p| p == 0).count();
            assert!(
                background > 0 && background < fast.pixels.len(),
                "{filter:?}"
            );
        }
    }
}

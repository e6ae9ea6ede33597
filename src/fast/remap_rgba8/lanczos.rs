// SPDX-License-Identifier: MIT OR Apache-2.0
//! Lanczos-3 for the 8-bit fast path: the twin's filter (`shaders/shared/sampling.wgsl`,
//! [`crate::cpu::sampling::sample`]) with its weights from six trigonometric calls a pixel
//! instead of twenty-four, and texels read as bytes.
//!
//! The taps sit at offsets i - 2 - f (i = 0..5) from the position p = floor(p) + f, with weights
//! L(x) = 3 sin(πx) sin(πx/3) / (πx)² (1 at x = 0, 0 for |x| >= 3). For x = k - f, k = i - 2:
//!
//! ```text
//! sin(πx)   = (-1)^(k+1) sin(πf)
//! sin(πx/3) = sin(kπ/3) cos(πf/3) - cos(kπ/3) sin(πf/3)
//! ```
//!
//! The separable weights are normalised to sum 1, the sum clamped to [0, 255] (the filter
//! overshoots near edges) and stored as floor(v + 0.5), as the twin does in unorm units; the two
//! agree within 1 LSB (f32 rounding in the weights' last bits).

use std::f32::consts::PI;

use super::Source;
use super::separable::separable;

/// sin(kπ/3) and cos(kπ/3) for k = -2..=3.
const SIN_THIRDS: [f32; 6] = [
    -0.866_025_4,
    -0.866_025_4,
    0.0,
    0.866_025_4,
    0.866_025_4,
    0.0,
];
const COS_THIRDS: [f32; 6] = [-0.5, 0.5, 1.0, 0.5, -0.5, -1.0];

/// sin t for t in [0, π/2], Taylor series to t^11 (remainder below 6e-8; the arguments here
/// never leave that range, and libm's sinf, a call each, was most of the filter's time).
#[inline(always)]
fn sin_quadrant(t: f32) -> f32 {
    let t2 = t * t;
    let series = 1.0
        - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (1.0 - t2 / 110.0))));
    t * series
}

/// cos t for t in [0, π/2], Taylor series to t^12 (remainder below 5e-9 on [0, π/3]).
#[inline(always)]
fn cos_quadrant(t: f32) -> f32 {
    let t2 = t * t;
    1.0 - t2 / 2.0
        * (1.0
            - t2 / 12.0
                * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0 * (1.0 - t2 / 90.0 * (1.0 - t2 / 132.0)))))
}

/// The six Lanczos-3 weights of fraction `f` in [0, 1], for the taps at offsets -2..=3. Below
/// f = 1e-6 the twin's weights are 1 at offset 0 and within 1e-6 of 0 elsewhere: exactly that
/// here; above 1 - 1e-6 likewise at offset 1. Between, no tap sits at x = 0 or |x| >= 3, so the
/// six need no branch. f = p - floor(p) is 1 itself in f32 where p is negative and within
/// 3e-8 of 0 (floor(p) = -1, and 1 - |p| rounds to 1): there sin(πf) is 0, and every weight
/// had been 0, the pixel 0/0, transparent black (a fuzzed map entry at y = -1.3e-27).
#[inline(always)]
fn weights(f: f32) -> [f32; 6] {
    if f < 1e-6 {
        return [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    }
    if f > 1.0 - 1e-6 {
        return [0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    }
    // sin(πf) = sin(π(1 - f)): the argument stays within [0, π/2].
    let s1 = sin_quadrant(PI * f.min(1.0 - f));
    let (s3, c3) = (sin_quadrant(PI * f / 3.0), cos_quadrant(PI * f / 3.0));
    // At k = 1 the identity is a difference of near-equal terms as f -> 1, where that tap's
    // weight is near 1: computed directly.
    let s3_next = sin_quadrant(PI * (1.0 - f) / 3.0);
    std::array::from_fn(|i| {
        let x = i as f32 - 2.0 - f;
        // (-1)^(k+1) sin(πf) for k = i - 2.
        let sin_x = if i % 2 == 0 { -s1 } else { s1 };
        let sin_x3 = if i == 3 {
            s3_next
        } else {
            SIN_THIRDS[i] * c3 - COS_THIRDS[i] * s3
        };
        let px = PI * x;
        3.0 * sin_x * sin_x3 / (px * px)
    })
}

/// The source at (x, y), inside the picture's domain, through Lanczos-3, packed RGBA8: six
/// taps a side from offset -2, normalised by the weights' sum.
#[inline(always)]
pub(super) fn lanczos3<const AVX2: bool>(source: Source<'_>, x: f32, y: f32) -> u32 {
    let (bx, by) = (x.floor(), y.floor());
    let (wx, wy) = (weights(x - bx), weights(y - by));
    let total = wx.iter().sum::<f32>() * wy.iter().sum::<f32>();
    separable::<6, AVX2>(source, (bx as i32 - 2, by as i32 - 2), (&wx, &wy), total)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::cpu::sampling::lanczos3_weight as direct;

    #[test]
    fn weights_from_the_identities_match_the_direct_formula() {
        // Every thousandth, then the fractions within 1e-6 of 1, 1 itself among them.
        let near_one = (0..12).map(|i| 1.0 - i as f32 * f32::EPSILON / 2.0);
        for f in (0..1000).map(|step| step as f32 / 1000.0).chain(near_one) {
            for (i, w) in weights(f).into_iter().enumerate() {
                let expected = direct(i as f32 - 2.0 - f);
                // 2e-6 of a weight is 0.0005 of an 8-bit step.
                assert!(
                    (w - expected).abs() < 2e-6,
                    "f {f}, tap {i}: {w} vs {expected}"
                );
            }
        }
    }
}

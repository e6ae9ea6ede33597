// SPDX-License-Identifier: MIT OR Apache-2.0
//! Bicubic (Catmull-Rom) for the 8-bit fast path: the twin's filter
//! (`shaders/shared/sampling.wgsl`, [`crate::cpu::sampling::sample`]), 4 x 4 taps at offsets
//! -1..=2 from floor(p) with, for fraction t,
//!
//! ```text
//! w = ½ (-t³ + 2t² - t,  3t³ - 5t² + 2,  -3t³ + 4t² + t,  t³ - t²)
//! ```
//!
//! (summing to 1, so no normalisation, as in the twin), through `separable.rs`; within 1 LSB of
//! the twin (f32 rounding in another order).

use super::Source;
use super::separable::separable;

/// The Catmull-Rom weights of the taps at offsets -1, 0, 1, 2 for fraction `t`.
#[inline(always)]
fn weights(t: f32) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// The source at (x, y), inside the picture's domain, through Catmull-Rom, packed RGBA8.
#[inline(always)]
pub(super) fn bicubic<const AVX2: bool>(source: Source<'_>, x: f32, y: f32) -> u32 {
    let (bx, by) = (x.floor(), y.floor());
    let (wx, wy) = (weights(x - bx), weights(y - by));
    separable::<4, AVX2>(source, (bx as i32 - 1, by as i32 - 1), (&wx, &wy), 1.0)
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Bicubic (Catmull-Rom) for the 8-bit fast path: the twin's filter
//! (`shaders/shared/sampling.wgsl`, [`crate::cpu::sampling::sample`]), 4 x 4 taps at offsets
//! -1..=2 from floor(p) with, for fraction t,
//!
//! ```text
//! w = ½ (-t³ + 2t² - t,  3t³ - 5t² + 2,  -3t³ + 4t² + t,  t³ - t²)
//! ```
//!
//! (summing to 1, so no normalisation, as in the twin; the weights are the spec's own function),
//! through `separable.rs`; within 1 LSB of the twin (f32 rounding in another order).

use super::Source;
use super::separable::separable;
use crate::cpu::sampling::catmull_rom_weights as weights;

/// The source at (x, y), inside the picture's domain, through Catmull-Rom, packed RGBA8.
#[inline(always)]
pub(super) fn bicubic<const AVX2: bool>(source: Source<'_>, x: f32, y: f32) -> u32 {
    let (bx, by) = (x.floor(), y.floor());
    let (wx, wy) = (weights(x - bx), weights(y - by));
    separable::<4, AVX2>(source, (bx as i32 - 1, by as i32 - 1), (&wx, &wy), 1.0)
}

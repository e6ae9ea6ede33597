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
//! through `separable.rs`; within 1 LSB of the twin (f32 rounding in another order). Where all
//! 16 taps lie inside the picture, the AVX2 copy takes them with no clamping, four rows of four
//! texels in registers ([`interior_avx2`]), in exactly `separable`'s order of operations, so
//! both give the same bytes.

use super::Source;
use super::separable::separable;
use crate::cpu::sampling::catmull_rom_weights as weights;

/// The source at (x, y), inside the picture's domain, through Catmull-Rom, packed RGBA8.
#[inline(always)]
pub(super) fn bicubic<const AVX2: bool>(source: Source<'_>, x: f32, y: f32) -> u32 {
    let (bx, by) = (x.floor(), y.floor());
    let (wx, wy) = (weights(x - bx), weights(y - by));
    let (x0, y0) = (bx as i32 - 1, by as i32 - 1);
    #[cfg(target_arch = "x86_64")]
    if AVX2 && x0 >= 0 && y0 >= 0 && x0 + 4 <= source.width as i32 && y0 + 4 <= source.height as i32
    {
        let start = y0 as usize * source.width + x0 as usize;
        // SAFETY: `AVX2` is true only in code compiled for AVX2 and FMA, which runs only where
        // the CPU has them; the 4 x 4 taps from `start` lie inside the picture (checked above).
        return unsafe { interior_avx2(source, start, &wx, &wy) };
    }
    separable::<4, AVX2>(source, (x0, y0), (&wx, &wy), 1.0)
}

/// The 4 x 4 taps from texel `start` (rows `source.width` apart), weighted by `wx` across and
/// `wy` down, packed RGBA8: per row (t0 w0 + t2 w2) + (t1 w1 + t3 w3) per channel, then
/// Σ_j row_j · `wy[j]` from zero, clamped to \[0, 255\] and stored as floor(v + 0.5), the same
/// IEEE operations in the same order as `separable::<4, true>`.
///
/// # Safety
/// The CPU must have AVX2; texels `start + j·width + i` for i, j in 0..4 must be in the picture.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn interior_avx2(source: Source<'_>, start: usize, wx: &[f32; 4], wy: &[f32; 4]) -> u32 {
    use std::arch::x86_64::{
        _mm_add_ps, _mm_cvtsi128_si32, _mm_cvttps_epi32, _mm_loadl_epi64, _mm_max_ps, _mm_min_ps,
        _mm_mul_ps, _mm_packs_epi32, _mm_packus_epi16, _mm_set1_ps, _mm_setzero_ps, _mm256_add_ps,
        _mm256_castps256_ps128, _mm256_cvtepi32_ps, _mm256_cvtepu8_epi32, _mm256_extractf128_ps,
        _mm256_mul_ps, _mm256_setr_ps, _mm256_setzero_ps,
    };
    let w01 = _mm256_setr_ps(wx[0], wx[0], wx[0], wx[0], wx[1], wx[1], wx[1], wx[1]);
    let w23 = _mm256_setr_ps(wx[2], wx[2], wx[2], wx[2], wx[3], wx[3], wx[3], wx[3]);
    let texels = source.texels.as_ptr();
    let mut sum = _mm_setzero_ps();
    for (j, &w_row) in wy.iter().enumerate() {
        // SAFETY: the row's four texels are inside the picture (the caller's word).
        let (a, b) = unsafe {
            let row = texels.add(start + j * source.width);
            (
                _mm_loadl_epi64(row.cast()),
                _mm_loadl_epi64(row.add(2).cast()),
            )
        };
        let (lo, hi) = (
            _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(a)),
            _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(b)),
        );
        let acc = _mm256_add_ps(_mm256_setzero_ps(), _mm256_mul_ps(lo, w01));
        let acc = _mm256_add_ps(acc, _mm256_mul_ps(hi, w23));
        let across = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps::<1>(acc));
        sum = _mm_add_ps(sum, _mm_mul_ps(across, _mm_set1_ps(w_row)));
    }
    let v = _mm_min_ps(_mm_max_ps(sum, _mm_setzero_ps()), _mm_set1_ps(255.0));
    let bytes = _mm_cvttps_epi32(_mm_add_ps(v, _mm_set1_ps(0.5)));
    let packed = _mm_packus_epi16(_mm_packs_epi32(bytes, bytes), _mm_packs_epi32(bytes, bytes));
    _mm_cvtsi128_si32(packed) as u32
}

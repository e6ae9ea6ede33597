// SPDX-License-Identifier: MIT OR Apache-2.0
//! Separable filters for the 8-bit fast path (Catmull-Rom, Lanczos-3): N x N taps from (x0, y0),
//! clamped to the edge, weighted by wx across and wy down, in 0..255 units:
//!
//! ```text
//! v = Σ_j wy[j] · row_j / total,   row_j = (t0 w0 + t2 w2 + ...) + (t1 w1 + t3 w3 + ...)
//! ```
//!
//! clamped to [0, 255] (both filters overshoot near edges) and stored as floor(v + 0.5). Plain
//! multiplies and adds in that order (`mul_add` is a library call where the CPU has no FMA): with
//! `AVX2` (only inside `scalar_span`'s AVX2 copy) a row whose N texels are contiguous goes
//! through [`row_avx2`], two texels a register, in the same order, so both give the same bytes.

use super::{Source, clamped_index};

/// The N x N filter at taps x0.., y0.. with weights (wx, wy), divided by `total` (1 for weights
/// that sum to 1), packed RGBA8.
#[inline(always)]
pub(super) fn separable<const N: usize, const AVX2: bool>(
    source: Source<'_>,
    (x0, y0): (i32, i32),
    (wx, wy): (&[f32; N], &[f32; N]),
    total: f32,
) -> u32 {
    let contiguous = x0 >= 0 && x0 + (N as i32) <= source.width as i32;
    let columns: [usize; N] = std::array::from_fn(|i| clamped_index(source, x0 + i as i32, 0));
    let mut sum = [0.0f32; 4];
    for (j, &w_row) in wy.iter().enumerate() {
        let start = clamped_index(source, 0, y0 + j as i32);
        let across = if AVX2 && contiguous {
            let texels = &source.texels[start + columns[0]..start + columns[0] + N];
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `AVX2` is true only in code compiled for AVX2 and FMA, which runs only
            // where the CPU has them.
            let across = unsafe { row_avx2(texels, wx) };
            #[cfg(not(target_arch = "x86_64"))]
            let across = row(std::array::from_fn(|i| texels[i]), wx);
            across
        } else {
            row(columns.map(|c| source.texels[start + c]), wx)
        };
        for (s, a) in sum.iter_mut().zip(across) {
            *s += a * w_row;
        }
    }
    let mut packed = 0;
    for (shift, s) in [0, 8, 16, 24].into_iter().zip(sum) {
        let v = (s / total).clamp(0.0, 255.0);
        packed |= ((v + 0.5) as u32) << shift;
    }
    packed
}

/// One row of N taps (N even): (t0 w0 + t2 w2 + ...) + (t1 w1 + t3 w3 + ...) per channel.
#[inline(always)]
fn row<const N: usize>(texels: [u32; N], w: &[f32; N]) -> [f32; 4] {
    let channels = |t: u32| t.to_le_bytes().map(f32::from);
    let mut even = [0.0f32; 4];
    let mut odd = [0.0f32; 4];
    for pair in 0..N / 2 {
        let (a, b) = (channels(texels[2 * pair]), channels(texels[2 * pair + 1]));
        for c in 0..4 {
            even[c] += a[c] * w[2 * pair];
            odd[c] += b[c] * w[2 * pair + 1];
        }
    }
    std::array::from_fn(|c| even[c] + odd[c])
}

/// [`row`] for N contiguous texels with AVX2: texels 2i and 2i + 1 widened into one register
/// (channels of the even tap in the low half, of the odd one in the high half), the products
/// summed in `row`'s order, the halves added.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn row_avx2<const N: usize>(texels: &[u32], w: &[f32; N]) -> [f32; 4] {
    use std::arch::x86_64::{
        _mm_add_ps, _mm_loadl_epi64, _mm_storeu_ps, _mm256_add_ps, _mm256_castps256_ps128,
        _mm256_cvtepi32_ps, _mm256_cvtepu8_epi32, _mm256_extractf128_ps, _mm256_mul_ps,
        _mm256_setr_ps, _mm256_setzero_ps,
    };
    assert!(texels.len() >= N, "{N} texels");
    let mut acc = _mm256_setzero_ps();
    for pair in 0..N / 2 {
        // SAFETY: texels[2 pair..2 pair + 2] are in the slice (8 bytes).
        let bytes = unsafe { _mm_loadl_epi64(texels.as_ptr().add(2 * pair).cast()) };
        let values = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(bytes));
        let (we, wo) = (w[2 * pair], w[2 * pair + 1]);
        let weights = _mm256_setr_ps(we, we, we, we, wo, wo, wo, wo);
        acc = _mm256_add_ps(acc, _mm256_mul_ps(values, weights));
    }
    let sum = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps::<1>(acc));
    let mut out = [0.0f32; 4];
    // SAFETY: `out` holds four f32.
    unsafe { _mm_storeu_ps(out.as_mut_ptr(), sum) };
    out
}

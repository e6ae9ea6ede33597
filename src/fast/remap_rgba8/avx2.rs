// SPDX-License-Identifier: MIT OR Apache-2.0
//! The fast path with AVX2 and FMA, eight pixels at a time: map entries (prefetched ahead, and
//! the source texels they will read) de-interleaved into x and y lanes, texel indices clamped
//! (so every gather reads inside the picture, also for pixels that then take the background),
//! the four taps gathered (as two texel pairs a pixel where no tap is clamped in x, else one by
//! one), channels blended in f32, packed, blended with the background.

use std::arch::x86_64::{
    __m256, __m256i, _CMP_GE_OQ, _CMP_LE_OQ, _mm256_add_epi32, _mm256_add_ps, _mm256_and_ps,
    _mm256_and_si256, _mm256_blendv_epi8, _mm256_castpd_ps, _mm256_castps_pd, _mm256_castps_si256,
    _mm256_castsi256_ps, _mm256_castsi256_si128, _mm256_cmp_ps, _mm256_cmpgt_epi32,
    _mm256_cvtepi32_ps, _mm256_cvttps_epi32, _mm256_extracti128_si256, _mm256_floor_ps,
    _mm256_fmadd_ps, _mm256_i32gather_epi32, _mm256_i32gather_epi64, _mm256_loadu_ps,
    _mm256_max_epi32, _mm256_min_epi32, _mm256_movemask_epi8, _mm256_movemask_ps, _mm256_mul_ps,
    _mm256_mullo_epi32, _mm256_or_si256, _mm256_permute4x64_pd, _mm256_set1_epi32, _mm256_set1_ps,
    _mm256_setzero_si256, _mm256_shuffle_ps, _mm256_slli_epi32, _mm256_srli_epi32,
    _mm256_storeu_si256, _mm256_sub_ps,
};
use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};

use std::mem::MaybeUninit;

use super::Source;
use crate::sampling::Filter;

/// How far ahead (in f32: 1 KiB, 32 iterations) the map is prefetched. The hardware
/// prefetcher alone left the loop waiting on the map (a one-off profile on the 2-core
/// development machine: 29 ms for a 4K bilinear frame without the prefetch, 19 ms with it;
/// `cargo bench --bench reproject` measures the result).
const PREFETCH_AHEAD: usize = 256;

/// Whether this path may run: AVX2 present and texel indices within i32.
pub(super) fn usable(source: Source<'_>) -> bool {
    crate::fast::has_avx2_fma()
        && i32::try_from(source.texels.len()).is_ok()
        && source.texels.len() == source.width * source.height
}

/// Remaps (writes) the longest multiple of eight pixels of `coords` into `out`; returns how many.
///
/// # Safety
/// AVX2 must be available and `source.texels.len()` must fit in an i32.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn remap_span(
    source: Source<'_>,
    coords: &[[f32; 2]],
    out: &mut [MaybeUninit<u32>],
    filter: Filter,
    background: u32,
) -> usize {
    let n = coords.len().min(out.len()) / 8 * 8;
    let lo = _mm256_set1_ps(-0.5);
    let max_x = _mm256_set1_ps(source.width as f32 - 0.5);
    let max_y = _mm256_set1_ps(source.height as f32 - 0.5);
    let last_x = _mm256_set1_epi32(source.width as i32 - 1);
    let last_y = _mm256_set1_epi32(source.height as i32 - 1);
    let stride = _mm256_set1_epi32(source.width as i32);
    let bg = _mm256_set1_epi32(background as i32);
    let texels = source.texels.as_ptr().cast::<i32>();
    let clamp = |v: __m256i, last: __m256i| {
        _mm256_min_epi32(_mm256_max_epi32(v, _mm256_setzero_si256()), last)
    };
    // The highest first column of a pair of texels side by side.
    let last_pair_x = _mm256_set1_epi32(source.width as i32 - 2);
    for i in (0..n).step_by(8) {
        super::prefetch_source_ahead(source, coords, i);
        // SAFETY: i + 8 <= n <= coords.len(), and [f32; 2] is two packed f32.
        let (m0, m1) = unsafe {
            let p = coords.as_ptr().add(i).cast::<f32>();
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(PREFETCH_AHEAD).cast::<i8>());
            (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)))
        };
        // Lanes come out as pixels 0 1 4 5 | 2 3 6 7; the permute restores 0..7.
        let order =
            |v: __m256| _mm256_castpd_ps(_mm256_permute4x64_pd::<0xD8>(_mm256_castps_pd(v)));
        let x = order(_mm256_shuffle_ps::<0x88>(m0, m1));
        let y = order(_mm256_shuffle_ps::<0xDD>(m0, m1));
        let inside = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(x, lo),
                _mm256_cmp_ps::<_CMP_GE_OQ>(y, lo),
            ),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_LE_OQ>(x, max_x),
                _mm256_cmp_ps::<_CMP_LE_OQ>(y, max_y),
            ),
        );
        let colour = if _mm256_movemask_ps(inside) == 0 {
            bg
        } else {
            let gather = |ix: __m256i, iy: __m256i| {
                let index = _mm256_add_epi32(_mm256_mullo_epi32(iy, stride), ix);
                // SAFETY: indices are clamped into the picture, whose texel count fits i32.
                unsafe { _mm256_i32gather_epi32::<4>(texels, index) }
            };
            let packed = if filter == Filter::Nearest {
                let half = _mm256_set1_ps(0.5);
                let nx = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_add_ps(x, half)));
                let ny = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_add_ps(y, half)));
                gather(clamp(nx, last_x), clamp(ny, last_y))
            } else {
                let (bx, by) = (_mm256_floor_ps(x), _mm256_floor_ps(y));
                let (fx, fy) = (_mm256_sub_ps(x, bx), _mm256_sub_ps(y, by));
                let (ix, iy) = (_mm256_cvttps_epi32(bx), _mm256_cvttps_epi32(by));
                let one = _mm256_set1_epi32(1);
                let (x0, x1) = (clamp(ix, last_x), clamp(_mm256_add_epi32(ix, one), last_x));
                let (y0, y1) = (clamp(iy, last_y), clamp(_mm256_add_epi32(iy, one), last_y));
                // Where no lane's x is clamped (0 <= ix <= width - 2), a row's two taps are
                // side by side in memory: one 64-bit gather a pixel takes both (half the
                // gathered elements; 38.6 -> 29.3-31.7 ms with the source prefetch, single
                // thread, in the profile `SOURCE_AHEAD` cites). The same texels, the same bytes.
                let clamped_x = _mm256_or_si256(
                    _mm256_cmpgt_epi32(_mm256_setzero_si256(), ix),
                    _mm256_cmpgt_epi32(ix, last_pair_x),
                );
                let taps = if _mm256_movemask_epi8(clamped_x) == 0 {
                    let row = |iy: __m256i| _mm256_add_epi32(_mm256_mullo_epi32(iy, stride), ix);
                    // SAFETY: 0 <= ix <= width - 2 in every lane and the rows are clamped, so
                    // both texels of each pair are in the picture.
                    let ((t00, t10), (t01, t11)) =
                        unsafe { (gather_pairs(texels, row(y0)), gather_pairs(texels, row(y1))) };
                    [t00, t10, t01, t11]
                } else {
                    [
                        gather(x0, y0),
                        gather(x1, y0),
                        gather(x0, y1),
                        gather(x1, y1),
                    ]
                };
                blend(taps, fx, fy)
            };
            _mm256_blendv_epi8(bg, packed, _mm256_castps_si256(inside))
        };
        // SAFETY: i + 8 <= n <= out.len().
        unsafe { _mm256_storeu_si256(out.as_mut_ptr().add(i).cast::<__m256i>(), colour) };
    }
    n
}

/// The texels at `index` and `index + 1` of eight pixels, as two vectors of eight, by two
/// 64-bit gathers of four pairs each.
///
/// # Safety
/// Every lane's `index + 1` must be a texel of the picture at `texels`.
#[target_feature(enable = "avx2,fma")]
unsafe fn gather_pairs(texels: *const i32, index: __m256i) -> (__m256i, __m256i) {
    let pairs = texels.cast::<i64>();
    // SAFETY: the caller's word: both texels of every pair are in the picture.
    let (low, high) = unsafe {
        (
            _mm256_i32gather_epi64::<4>(pairs, _mm256_castsi256_si128(index)),
            _mm256_i32gather_epi64::<4>(pairs, _mm256_extracti128_si256::<1>(index)),
        )
    };
    let (low, high) = (_mm256_castsi256_ps(low), _mm256_castsi256_ps(high));
    // Even 32-bit lanes are the first texels, odd the second; the shuffles give pixels
    // 0 1 4 5 | 2 3 6 7 and the permute restores 0..7, as for the map entries.
    let order = |v: __m256| {
        _mm256_castps_si256(_mm256_castpd_ps(_mm256_permute4x64_pd::<0xD8>(
            _mm256_castps_pd(v),
        )))
    };
    (
        order(_mm256_shuffle_ps::<0x88>(low, high)),
        order(_mm256_shuffle_ps::<0xDD>(low, high)),
    )
}

/// The bilinear blend of four gathered texels (t00, t10, t01, t11), channel by channel in
/// 0..255 units with the weights and fused multiply-adds of `mod.rs`'s scalar code, rounded as
/// floor(v + 0.5) and packed.
#[target_feature(enable = "avx2,fma")]
fn blend(taps: [__m256i; 4], fx: __m256, fy: __m256) -> __m256i {
    let byte = _mm256_set1_epi32(0xff);
    let half = _mm256_set1_ps(0.5);
    // As `weights` in mod.rs.
    let w11 = _mm256_mul_ps(fx, fy);
    let w01 = _mm256_sub_ps(fy, w11);
    let w10 = _mm256_sub_ps(fx, w11);
    let w00 = _mm256_sub_ps(_mm256_sub_ps(_mm256_set1_ps(1.0), fx), w01);
    let mut packed = _mm256_setzero_si256();
    macro_rules! channel {
        ($shift:literal) => {{
            let c = |t: __m256i| {
                _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32::<$shift>(t), byte))
            };
            let v = _mm256_mul_ps(c(taps[0]), w00);
            let v = _mm256_fmadd_ps(c(taps[1]), w10, v);
            let v = _mm256_fmadd_ps(c(taps[2]), w01, v);
            let v = _mm256_fmadd_ps(c(taps[3]), w11, v);
            let v = _mm256_cvttps_epi32(_mm256_add_ps(v, half));
            packed = _mm256_or_si256(packed, _mm256_slli_epi32::<$shift>(v));
        }};
    }
    channel!(0);
    channel!(8);
    channel!(16);
    channel!(24);
    packed
}

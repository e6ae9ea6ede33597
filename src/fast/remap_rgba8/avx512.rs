// SPDX-License-Identifier: MIT OR Apache-2.0
//! The fast path with AVX-512F, sixteen pixels at a time, as `avx2.rs` does eight: map entries
//! (prefetched ahead, and the source texels they will read) de-interleaved by one two-source
//! permute each, masks for the domain test, gathers of sixteen texels, channels blended in f32,
//! packed, merged with the background by mask. (Its taps are gathered one by one: the paired
//! gathers of `avx2.rs` are not here, as no machine with AVX-512 was at hand to test them.)

use std::arch::x86_64::{
    __m512, __m512i, _CMP_GE_OQ, _CMP_LE_OQ, _MM_HINT_T0, _mm_prefetch, _mm512_add_epi32,
    _mm512_add_ps, _mm512_and_si512, _mm512_cmp_ps_mask, _mm512_cvtepi32_ps, _mm512_cvttps_epi32,
    _mm512_fmadd_ps, _mm512_i32gather_epi32, _mm512_loadu_ps, _mm512_mask_blend_epi32,
    _mm512_max_epi32, _mm512_min_epi32, _mm512_mul_ps, _mm512_mullo_epi32, _mm512_or_si512,
    _mm512_permutex2var_ps, _mm512_roundscale_ps, _mm512_set1_epi32, _mm512_set1_ps,
    _mm512_setr_epi32, _mm512_setzero_si512, _mm512_slli_epi32, _mm512_srli_epi32,
    _mm512_storeu_si512, _mm512_sub_ps,
};

use std::mem::MaybeUninit;

use super::Source;
use crate::sampling::Filter;

/// As in `avx2.rs`: 1 KiB of map ahead.
const PREFETCH_AHEAD: usize = 256;
/// `roundscale` to an integer towards minus infinity, exceptions suppressed: floor.
const FLOOR: i32 = 0x09;

/// Whether this path may run: AVX-512F present and texel indices within i32.
pub(super) fn usable(source: Source<'_>) -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && i32::try_from(source.texels.len()).is_ok()
        && source.texels.len() == source.width * source.height
}

/// Remaps (writes) the longest multiple of sixteen pixels of `coords` into `out`; returns how many.
///
/// # Safety
/// AVX-512F must be available and `source.texels.len()` must fit in an i32.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn remap_span(
    source: Source<'_>,
    coords: &[[f32; 2]],
    out: &mut [MaybeUninit<u32>],
    filter: Filter,
    background: u32,
) -> usize {
    let n = coords.len().min(out.len()) / 16 * 16;
    let lo = _mm512_set1_ps(-0.5);
    let max_x = _mm512_set1_ps(source.width as f32 - 0.5);
    let max_y = _mm512_set1_ps(source.height as f32 - 0.5);
    let last_x = _mm512_set1_epi32(source.width as i32 - 1);
    let last_y = _mm512_set1_epi32(source.height as i32 - 1);
    let stride = _mm512_set1_epi32(source.width as i32);
    let bg = _mm512_set1_epi32(background as i32);
    let evens = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
    let odds = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
    let texels = source.texels.as_ptr().cast::<i32>();
    let clamp = |v: __m512i, last: __m512i| {
        _mm512_min_epi32(_mm512_max_epi32(v, _mm512_setzero_si512()), last)
    };
    for i in (0..n).step_by(16) {
        // One source prefetch every eight pixels, as `avx2.rs` does.
        super::prefetch_source_ahead(source, coords, i);
        super::prefetch_source_ahead(source, coords, i + 8);
        // SAFETY: i + 16 <= n <= coords.len(), and [f32; 2] is two packed f32.
        let (m0, m1) = unsafe {
            let p = coords.as_ptr().add(i).cast::<f32>();
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(PREFETCH_AHEAD).cast::<i8>());
            (_mm512_loadu_ps(p), _mm512_loadu_ps(p.add(16)))
        };
        let x = _mm512_permutex2var_ps(m0, evens, m1);
        let y = _mm512_permutex2var_ps(m0, odds, m1);
        let inside = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(x, lo)
            & _mm512_cmp_ps_mask::<_CMP_GE_OQ>(y, lo)
            & _mm512_cmp_ps_mask::<_CMP_LE_OQ>(x, max_x)
            & _mm512_cmp_ps_mask::<_CMP_LE_OQ>(y, max_y);
        let colour = if inside == 0 {
            bg
        } else {
            let gather = |ix: __m512i, iy: __m512i| {
                let index = _mm512_add_epi32(_mm512_mullo_epi32(iy, stride), ix);
                // SAFETY: indices are clamped into the picture, whose texel count fits i32.
                unsafe { _mm512_i32gather_epi32::<4>(index, texels) }
            };
            let packed = if filter == Filter::Nearest {
                let half = _mm512_set1_ps(0.5);
                let nx = _mm512_cvttps_epi32(_mm512_roundscale_ps::<FLOOR>(_mm512_add_ps(x, half)));
                let ny = _mm512_cvttps_epi32(_mm512_roundscale_ps::<FLOOR>(_mm512_add_ps(y, half)));
                gather(clamp(nx, last_x), clamp(ny, last_y))
            } else {
                let (bx, by) = (
                    _mm512_roundscale_ps::<FLOOR>(x),
                    _mm512_roundscale_ps::<FLOOR>(y),
                );
                let (fx, fy) = (_mm512_sub_ps(x, bx), _mm512_sub_ps(y, by));
                let (ix, iy) = (_mm512_cvttps_epi32(bx), _mm512_cvttps_epi32(by));
                let one = _mm512_set1_epi32(1);
                let (x0, x1) = (clamp(ix, last_x), clamp(_mm512_add_epi32(ix, one), last_x));
                let (y0, y1) = (clamp(iy, last_y), clamp(_mm512_add_epi32(iy, one), last_y));
                let taps = [
                    gather(x0, y0),
                    gather(x1, y0),
                    gather(x0, y1),
                    gather(x1, y1),
                ];
                blend(taps, fx, fy)
            };
            _mm512_mask_blend_epi32(inside, bg, packed)
        };
        // SAFETY: i + 16 <= n <= out.len().
        unsafe { _mm512_storeu_si512(out.as_mut_ptr().add(i).cast::<__m512i>(), colour) };
    }
    n
}

/// As `avx2.rs`'s `blend`, sixteen lanes.
#[target_feature(enable = "avx512f")]
fn blend(taps: [__m512i; 4], fx: __m512, fy: __m512) -> __m512i {
    let byte = _mm512_set1_epi32(0xff);
    let half = _mm512_set1_ps(0.5);
    // As `weights` in mod.rs.
    let w11 = _mm512_mul_ps(fx, fy);
    let w01 = _mm512_sub_ps(fy, w11);
    let w10 = _mm512_sub_ps(fx, w11);
    let w00 = _mm512_sub_ps(_mm512_sub_ps(_mm512_set1_ps(1.0), fx), w01);
    let mut packed = _mm512_setzero_si512();
    macro_rules! channel {
        ($shift:literal) => {{
            let c = |t: __m512i| {
                _mm512_cvtepi32_ps(_mm512_and_si512(_mm512_srli_epi32::<$shift>(t), byte))
            };
            let v = _mm512_mul_ps(c(taps[0]), w00);
            let v = _mm512_fmadd_ps(c(taps[1]), w10, v);
            let v = _mm512_fmadd_ps(c(taps[2]), w01, v);
            let v = _mm512_fmadd_ps(c(taps[3]), w11, v);
            let v = _mm512_cvttps_epi32(_mm512_add_ps(v, half));
            packed = _mm512_or_si512(packed, _mm512_slli_epi32::<$shift>(v));
        }};
    }
    channel!(0);
    channel!(8);
    channel!(16);
    channel!(24);
    packed
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The CPU remap's fast path for packed RGBA8 pictures with one nearest or bilinear sample a
//! pixel: the batch job's common case, where the generic twin in `remap.rs` (f32 texels through
//! a trait, libm floor and round) spends most of its time outside the arithmetic.
//!
//! Same sampling as `shaders/shared/sampling.wgsl` and [`super::sampling::sample`], in f32 with
//! no coordinate quantisation: a map entry p = (x, y) outside [-0.5, w - 0.5] x [-0.5, h - 0.5]
//! (or NaN) takes the background; nearest takes the texel at floor(p + 0.5); bilinear blends
//! the four texels around floor(p), clamped to the edge, with f = p - floor(p):
//!
//! ```text
//! top = t00 + (t10 - t00) fx,   bottom = t01 + (t11 - t01) fx,   v = top + (bottom - top) fy
//! ```
//!
//! per channel in 0..255 units, stored as floor(v + 0.5). The twin works in unorm units
//! (v / 255) and rounds the same way, so the two agree within 1 LSB (rounding of the last bit
//! at exact halves); nearest is identical. On x86-64 with AVX2 and FMA (detected at run time) eight
//! pixels go through at a time with gathered texels; the scalar code below is the same
//! arithmetic, operation for operation (each lerp one fused multiply-add), so both give
//! identical bytes.

use rayon::prelude::*;

use super::sampling::PackedImage;
use crate::sampling::Filter;
use crate::view::ReprojectionMap;

/// Rows per parallel task: large enough to amortise scheduling, small enough to balance.
const ROWS_PER_TASK: usize = 16;

/// The source and the shape of the work, as both paths read them.
#[derive(Clone, Copy)]
struct Source<'a> {
    texels: &'a [u32],
    width: usize,
    height: usize,
}

/// `source` sampled through `map` by `filter` (nearest or bilinear; anything else is `None`),
/// pixels outside the source set to the packed `background`.
pub(super) fn remap_rgba8(
    source: &PackedImage,
    map: &ReprojectionMap,
    filter: Filter,
    background: u32,
) -> Option<Vec<u32>> {
    if !matches!(filter, Filter::Nearest | Filter::Bilinear) || source.pixels.is_empty() {
        return None;
    }
    let source = Source {
        texels: &source.pixels,
        width: source.width as usize,
        height: source.height as usize,
    };
    let width = map.width as usize;
    // Every pixel is written below; zeroed memory comes from the allocator without a pass.
    let mut pixels = vec![0u32; map.coords.len()];
    if width == 0 {
        return Some(pixels);
    }
    pixels
        .par_chunks_mut(width * ROWS_PER_TASK)
        .zip(map.coords.par_chunks(width * ROWS_PER_TASK))
        .for_each(|(out, coords)| remap_span(source, coords, out, filter, background));
    Some(pixels)
}

/// One contiguous span of output pixels and their map entries.
fn remap_span(source: Source<'_>, coords: &[[f32; 2]], out: &mut [u32], filter: Filter, bg: u32) {
    #[cfg(target_arch = "x86_64")]
    if avx2::usable(source) {
        // SAFETY: AVX2 is present (checked by `usable`), and the source's texel count fits
        // the gathers' i32 indices.
        let done = unsafe { avx2::remap_span(source, coords, out, filter, bg) };
        scalar_span(source, &coords[done..], &mut out[done..], filter, bg);
        return;
    }
    scalar_span(source, coords, out, filter, bg);
}

fn scalar_span(source: Source<'_>, coords: &[[f32; 2]], out: &mut [u32], filter: Filter, bg: u32) {
    let (max_x, max_y) = (source.width as f32 - 0.5, source.height as f32 - 0.5);
    for (o, &[x, y]) in out.iter_mut().zip(coords) {
        let inside = x >= -0.5 && y >= -0.5 && x <= max_x && y <= max_y;
        *o = if !inside {
            bg
        } else if filter == Filter::Nearest {
            let (nx, ny) = ((x + 0.5).floor(), (y + 0.5).floor());
            source.texels[clamped_index(source, nx as i32, ny as i32)]
        } else {
            bilinear(source, x, y)
        };
    }
}

fn clamped_index(source: Source<'_>, x: i32, y: i32) -> usize {
    let cx = x.clamp(0, source.width as i32 - 1) as usize;
    let cy = y.clamp(0, source.height as i32 - 1) as usize;
    cy * source.width + cx
}

fn bilinear(source: Source<'_>, x: f32, y: f32) -> u32 {
    let (bx, by) = (x.floor(), y.floor());
    let (fx, fy) = (x - bx, y - by);
    let (x0, y0) = (bx as i32, by as i32);
    let t00 = source.texels[clamped_index(source, x0, y0)];
    let t10 = source.texels[clamped_index(source, x0 + 1, y0)];
    let t01 = source.texels[clamped_index(source, x0, y0 + 1)];
    let t11 = source.texels[clamped_index(source, x0 + 1, y0 + 1)];
    let mut packed = 0u32;
    for shift in [0, 8, 16, 24] {
        let channel = |t: u32| ((t >> shift) & 0xff) as f32;
        let (a, b, c, d) = (channel(t00), channel(t10), channel(t01), channel(t11));
        let top = (b - a).mul_add(fx, a);
        let bottom = (d - c).mul_add(fx, c);
        let v = (bottom - top).mul_add(fy, top);
        packed |= (((v + 0.5) as i32 as u32) & 0xff) << shift;
    }
    packed
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! Eight pixels at a time: map entries (prefetched ahead) de-interleaved into x and y lanes, texel indices
    //! clamped (so every gather reads inside the picture, also for pixels that then take the
    //! background), four gathers, channels blended in f32, packed, blended with the background.

    use std::arch::x86_64::{
        __m256, __m256i, _CMP_GE_OQ, _CMP_LE_OQ, _mm256_add_epi32, _mm256_add_ps, _mm256_and_ps,
        _mm256_and_si256, _mm256_blendv_epi8, _mm256_castpd_ps, _mm256_castps_pd,
        _mm256_castps_si256, _mm256_cmp_ps, _mm256_cvtepi32_ps, _mm256_cvttps_epi32,
        _mm256_floor_ps, _mm256_fmadd_ps, _mm256_i32gather_epi32, _mm256_loadu_ps,
        _mm256_max_epi32, _mm256_min_epi32, _mm256_movemask_ps, _mm256_mullo_epi32,
        _mm256_or_si256, _mm256_permute4x64_pd, _mm256_set1_epi32, _mm256_set1_ps,
        _mm256_setzero_si256, _mm256_shuffle_ps, _mm256_slli_epi32, _mm256_srli_epi32,
        _mm256_storeu_si256, _mm256_sub_ps,
    };
    use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};

    use super::Source;
    use crate::sampling::Filter;

    /// How far ahead (in f32: 1 KiB, 32 iterations) the map is prefetched. The hardware
    /// prefetcher alone leaves the loop waiting on the map: 29 ms for a 4K frame on this
    /// machine without it, 19 ms with it.
    const PREFETCH_AHEAD: usize = 256;

    /// Whether this path may run: AVX2 present and texel indices within i32.
    pub(super) fn usable(source: Source<'_>) -> bool {
        std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && i32::try_from(source.texels.len()).is_ok()
            && source.texels.len() == source.width * source.height
    }

    /// Remaps the longest multiple of eight pixels of `coords` into `out`; returns how many.
    ///
    /// # Safety
    /// AVX2 must be available and `source.texels.len()` must fit in an i32.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn remap_span(
        source: Source<'_>,
        coords: &[[f32; 2]],
        out: &mut [u32],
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
        for i in (0..n).step_by(8) {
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
                    let taps = [
                        gather(x0, y0),
                        gather(x1, y0),
                        gather(x0, y1),
                        gather(x1, y1),
                    ];
                    blend(taps, fx, fy)
                };
                _mm256_blendv_epi8(bg, packed, _mm256_castps_si256(inside))
            };
            // SAFETY: i + 8 <= n <= out.len().
            unsafe { _mm256_storeu_si256(out.as_mut_ptr().add(i).cast::<__m256i>(), colour) };
        }
        n
    }

    /// The bilinear blend of four gathered texels (t00, t10, t01, t11), channel by channel in
    /// 0..255 units, rounded as floor(v + 0.5) and packed.
    #[target_feature(enable = "avx2,fma")]
    fn blend(taps: [__m256i; 4], fx: __m256, fy: __m256) -> __m256i {
        let byte = _mm256_set1_epi32(0xff);
        let half = _mm256_set1_ps(0.5);
        let lerp = |a: __m256, b: __m256, t: __m256| _mm256_fmadd_ps(_mm256_sub_ps(b, a), t, a);
        let mut packed = _mm256_setzero_si256();
        macro_rules! channel {
            ($shift:literal) => {{
                let c = |t: __m256i| {
                    _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32::<$shift>(t), byte))
                };
                let top = lerp(c(taps[0]), c(taps[1]), fx);
                let bottom = lerp(c(taps[2]), c(taps[3]), fx);
                let v = _mm256_cvttps_epi32(_mm256_add_ps(lerp(top, bottom, fy), half));
                let v = _mm256_and_si256(v, byte);
                packed = _mm256_or_si256(packed, _mm256_slli_epi32::<$shift>(v));
            }};
        }
        channel!(0);
        channel!(8);
        channel!(16);
        channel!(24);
        packed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::remap::remap_with;
    use crate::cpu::sampling::pack;
    use crate::view::REPROJECT_INVALID;
    use rand::{Rng, SeedableRng};

    /// A 37 x 23 picture of random texels and a map of 61 x 29 entries: random positions over
    /// and past the picture, exact texel centres and halves, the domain's edges, invalid
    /// entries and NaN.
    fn case(seed: u64) -> (PackedImage, ReprojectionMap) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let (w, h) = (37u32, 23u32);
        let source = PackedImage {
            width: w,
            height: h,
            pixels: (0..w * h).map(|_| rng.random()).collect(),
        };
        let special = [
            -0.5,
            -0.500_001,
            0.0,
            0.5,
            w as f32 - 0.5,
            h as f32 - 0.5,
            w as f32 - 1.0,
            12.5,
            REPROJECT_INVALID,
            f32::NAN,
            1.0e9,
        ];
        let coords = (0..61 * 29)
            .map(|i| {
                let mut c = |extent: u32| match i % 5 {
                    0 => special[rng.random_range(0..special.len())],
                    1 => rng.random_range(0..extent) as f32 + 0.5,
                    _ => rng.random_range(-3.0..extent as f32 + 3.0),
                };
                [c(w), c(h)]
            })
            .collect();
        let map = ReprojectionMap {
            width: 61,
            height: 29,
            source_width: w,
            source_height: h,
            coords,
        };
        (source, map)
    }

    #[test]
    fn vector_and_scalar_paths_give_identical_pixels() {
        for filter in [Filter::Nearest, Filter::Bilinear] {
            let (source, map) = case(7);
            let src = Source {
                texels: &source.pixels,
                width: 37,
                height: 23,
            };
            let mut scalar = vec![0; map.coords.len()];
            scalar_span(src, &map.coords, &mut scalar, filter, 0x1234_5678);
            let mut fast = vec![0; map.coords.len()];
            remap_span(src, &map.coords, &mut fast, filter, 0x1234_5678);
            assert_eq!(scalar, fast, "{filter:?}");
        }
    }

    #[test]
    fn agrees_with_the_generic_twin_within_one_lsb() {
        for seed in 0..4 {
            for filter in [Filter::Nearest, Filter::Bilinear] {
                let (source, map) = case(seed);
                let background = 0x8040_20ff;
                let fast = remap_rgba8(&source, &map, filter, background).expect("fast path");
                let twin = remap_with(&source, &map, filter, 1, background, pack);
                let mut differing = 0;
                for (i, (a, b)) in fast.iter().zip(&twin).enumerate() {
                    let worst = a
                        .to_le_bytes()
                        .iter()
                        .zip(b.to_le_bytes())
                        .map(|(&x, y)| x.abs_diff(y))
                        .max()
                        .unwrap_or(0);
                    assert!(worst <= 1, "{filter:?} pixel {i}: {a:08x} vs {b:08x}");
                    differing += usize::from(worst > 0);
                }
                if filter == Filter::Nearest {
                    assert_eq!(differing, 0, "nearest copies texels");
                }
                // Halves rounded apart by the last bit are rare.
                assert!(
                    differing * 50 < fast.len(),
                    "{filter:?}: {differing} differ"
                );
            }
        }
    }
}

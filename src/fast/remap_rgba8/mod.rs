// SPDX-License-Identifier: MIT OR Apache-2.0
//! The CPU remap's fast path for packed RGBA8 pictures with one sample a pixel, every filter:
//! the batch job's common case, where the spec in `cpu/remap.rs` (f32 texels through a
//! trait, libm floor and round, 24 sines a Lanczos pixel) spends most of its time outside the
//! arithmetic. Bicubic and Lanczos-3 are in `bicubic.rs` and `lanczos.rs` (their shared
//! separable loop in `separable.rs`); the rest of this text is about nearest and bilinear.
//!
//! Same sampling as `shaders/shared/sampling.wgsl` and [`crate::cpu::sampling::sample`], in f32 with
//! no coordinate quantisation: a map entry p = (x, y) outside [-0.5, w - 0.5] x [-0.5, h - 0.5]
//! (or NaN) takes the background; nearest takes the texel at floor(p + 0.5); bilinear blends
//! the four texels around floor(p), clamped to the edge, with f = p - floor(p):
//!
//! ```text
//! v = t00 (1 - fx)(1 - fy) + t10 fx (1 - fy) + t01 (1 - fx) fy + t11 fx fy
//! ```
//!
//! per channel in 0..255 units (weights as [`weights`] computes them, the sum as a chain of
//! fused multiply-adds), stored as floor(v + 0.5). The twin works in unorm units
//! (v / 255) and rounds the same way, so the two agree within 1 LSB (rounding of the last bit
//! at exact halves); nearest is identical. On x86-64 the widest extension the CPU has (detected
//! at run time) takes sixteen pixels at a time (AVX-512F, `avx512.rs`) or eight (AVX2 and FMA,
//! `avx2.rs`) with gathered texels; the scalar code below is the same arithmetic, operation for
//! operation, so every path gives identical bytes.

use std::mem::MaybeUninit;

use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod bicubic;
mod lanczos;
mod separable;

#[cfg(test)]
use crate::picture::PackedImage;
use crate::picture::PackedRef;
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

impl<'a> Source<'a> {
    /// `picture` as the fast path reads it; `None` if it has no pixels.
    fn of(picture: PackedRef<'a>) -> Option<Source<'a>> {
        (!picture.pixels.is_empty()).then_some(Source {
            texels: picture.pixels,
            width: picture.width as usize,
            height: picture.height as usize,
        })
    }
}

/// `source` sampled through `map` by `filter`, pixels outside the source set to the packed
/// `background`; `None` for an empty source (the twin handles it).
pub(crate) fn remap_rgba8(
    source: PackedRef<'_>,
    map: &ReprojectionMap,
    filter: Filter,
    background: u32,
    buffer: Vec<u32>,
) -> Option<Vec<u32>> {
    let source = Source::of(source)?;
    Some(remap_through(
        Path::for_filter(source, filter),
        source,
        map,
        filter,
        background,
        buffer,
    ))
}

/// The code nearest and bilinear sampling run on this CPU, for a person: "AVX-512F", "AVX2 and
/// FMA" or "scalar".
pub(crate) fn widest_path_name() -> &'static str {
    let one = [0u32];
    let source = Source {
        texels: &one,
        width: 1,
        height: 1,
    };
    match Path::available(source)[0] {
        #[cfg(target_arch = "x86_64")]
        Path::Avx512 => "AVX-512F",
        #[cfg(target_arch = "x86_64")]
        Path::Avx2 => "AVX2 and FMA",
        Path::Scalar => "scalar",
    }
}

/// `source` sampled into a `width` x `height` picture at source positions made on the fly:
/// `positions(y0, out)` fills `out` with the positions of output rows y0, y0 + 1, ... (row-major,
/// as many rows as `out` holds; a negative or NaN entry takes the background). The warp's fast
/// path: a homography's positions cost less to compute than a stored map costs to read. `None`
/// for an empty source.
pub(in crate::fast) fn sample_rgba8_at(
    source: PackedRef<'_>,
    (width, height): (u32, u32),
    filter: Filter,
    background: u32,
    positions: impl Fn(usize, &mut [[f32; 2]]) + Sync,
) -> Option<Vec<u32>> {
    let source = Source::of(source)?;
    let path = Path::for_filter(source, filter);
    let count = width as usize * height as usize;
    // SAFETY: `remap_span` writes every element of its block.
    let pixels = unsafe {
        in_row_blocks(
            count,
            width as usize,
            |y0, out| {
                let mut coords = vec![[0.0f32; 2]; out.len()];
                positions(y0, &mut coords);
                remap_span(path, source, &coords, out, filter, background);
            },
            Vec::new(),
        )
    };
    Some(pixels)
}

/// The whole remap through `path`, into `buffer`'s memory where it holds enough.
fn remap_through(
    path: Path,
    source: Source<'_>,
    map: &ReprojectionMap,
    filter: Filter,
    background: u32,
    buffer: Vec<u32>,
) -> Vec<u32> {
    let width = map.width as usize;
    // SAFETY: `remap_span` writes every element of its block (the vector code a prefix, the
    // scalar code the rest).
    unsafe {
        in_row_blocks(
            map.coords.len(),
            width,
            |y0, out| {
                let coords = &map.coords[y0 * width..y0 * width + out.len()];
                remap_span(path, source, coords, out, filter, background);
            },
            buffer,
        )
    }
}

/// An output of `count` pixels, rows of `width`, filled in parallel blocks of [`ROWS_PER_TASK`]
/// rows by `fill(first row, block)`, in `buffer`'s memory where it holds enough (its contents
/// are dropped unread). It is written once, never zeroed first (in a one-off profile of a
/// batch, the memset of each frame took 5% of the time, and each new 33 MB frame's page faults
/// about as much again).
///
/// # Safety
/// `fill` must write every element of the block it is given.
unsafe fn in_row_blocks(
    count: usize,
    width: usize,
    fill: impl Fn(usize, &mut [MaybeUninit<u32>]) + Sync,
    buffer: Vec<u32>,
) -> Vec<u32> {
    let task = (width * ROWS_PER_TASK).max(1);
    let mut pixels = buffer;
    pixels.clear();
    pixels.reserve_exact(count);
    crate::fast::huge_pages::advise(&mut pixels.spare_capacity_mut()[..count]);
    pixels.spare_capacity_mut()[..count]
        .par_chunks_mut(task)
        .enumerate()
        .for_each(|(i, block)| fill(i * ROWS_PER_TASK, block));
    // SAFETY: the blocks cover 0..count and `fill` writes each whole (the caller's word).
    unsafe { pixels.set_len(count) };
    pixels
}

/// How many pixels ahead the vector paths ask the cache for the source texels a pixel will
/// blend. The map is read in order and the hardware prefetcher follows it, but the source is
/// read along the curve the map traces through it, row after row, which no prefetcher guesses:
/// the gathers then wait on memory. One prefetch a row a vector, for the pixel this far ahead,
/// brings in the lines its neighbours share (in a one-off single-thread profile of the 4K
/// fisheye frame of `cargo bench --bench reproject` on the 2-core development machine: 38.6 ms
/// without, 32.6-33.0 with 32-128 pixels ahead, as fast as an identity map whose reads the
/// hardware prefetcher does follow).
#[cfg(target_arch = "x86_64")]
const SOURCE_AHEAD: usize = 64;

/// Asks the cache for the two source rows' texels pixel `i` + [`SOURCE_AHEAD`] of `coords`
/// blends (nothing where that pixel is past the span or outside the source). A prefetch is a
/// hint: it never faults and changes no result.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn prefetch_source_ahead(source: Source<'_>, coords: &[[f32; 2]], i: usize) {
    use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
    let Some(&[x, y]) = coords.get(i + SOURCE_AHEAD) else {
        return;
    };
    // NaN fails both comparisons.
    if x >= 0.0 && y >= 0.0 && x < source.width as f32 && y < (source.height - 1) as f32 {
        let at = y as usize * source.width + x as usize;
        let texels = source.texels.as_ptr();
        // SAFETY: prefetching reads nothing the program sees and cannot fault; `wrapping_add`
        // makes the addresses without claiming they are in bounds (they are: `at` and the texel
        // below it lie in the picture).
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(texels.wrapping_add(at).cast::<i8>());
            _mm_prefetch::<_MM_HINT_T0>(texels.wrapping_add(at + source.width).cast::<i8>());
        }
    }
}

/// The code that runs the spans: the widest vector extension the CPU has, else scalar code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Path {
    /// Sixteen pixels at a time (`avx512.rs`).
    #[cfg(target_arch = "x86_64")]
    Avx512,
    /// Eight pixels at a time (`avx2.rs`).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// One pixel at a time, on any CPU.
    Scalar,
}

impl Path {
    /// The path for `filter`: bicubic and Lanczos-3 on the scalar code (their taps are
    /// arithmetic, not memory), nearest and bilinear on the widest the CPU has.
    fn for_filter(source: Source<'_>, filter: Filter) -> Path {
        if matches!(filter, Filter::Bicubic | Filter::Lanczos3) {
            Path::Scalar
        } else {
            Path::available(source)[0]
        }
    }

    /// Every path this CPU can run for `source`, widest first (the last is `Scalar`).
    fn available(source: Source<'_>) -> Vec<Path> {
        let mut paths = Vec::new();
        #[cfg(target_arch = "x86_64")]
        {
            if avx512::usable(source) {
                paths.push(Path::Avx512);
            }
            if avx2::usable(source) {
                paths.push(Path::Avx2);
            }
        }
        paths.push(Path::Scalar);
        paths
    }
}

/// One contiguous span of output pixels and their map entries, through `path` (one of
/// [`Path::available`]), the vector code's remainder through the scalar code.
fn remap_span(
    path: Path,
    source: Source<'_>,
    coords: &[[f32; 2]],
    out: &mut [MaybeUninit<u32>],
    filter: Filter,
    bg: u32,
) {
    let done = match path {
        // SAFETY: `Path::available` checked AVX-512F and that the texel count fits the
        // gathers' i32 indices.
        #[cfg(target_arch = "x86_64")]
        Path::Avx512 => unsafe { avx512::remap_span(source, coords, out, filter, bg) },
        // SAFETY: as above, for AVX2 and FMA.
        #[cfg(target_arch = "x86_64")]
        Path::Avx2 => unsafe { avx2::remap_span(source, coords, out, filter, bg) },
        Path::Scalar => 0,
    };
    scalar_span(source, &coords[done..], &mut out[done..], filter, bg);
}

/// Writes every element of `out` (as many as `coords` has), one pixel at a time. The same code
/// is compiled a second time for AVX2 and FMA and that copy runs where the CPU has them: the
/// compiler then vectorises a pixel's channels (Lanczos-3's 36 taps most of all) and `mul_add`
/// is one instruction instead of a library call. Both copies compute the same IEEE operations,
/// so they give the same bytes.
fn scalar_span(
    source: Source<'_>,
    coords: &[[f32; 2]],
    out: &mut [MaybeUninit<u32>],
    filter: Filter,
    bg: u32,
) {
    #[cfg(target_arch = "x86_64")]
    if crate::fast::has_avx2_fma() {
        // SAFETY: AVX2 and FMA are present.
        unsafe { scalar_span_avx2(source, coords, out, filter, bg) };
        return;
    }
    scalar_span_body::<false>(source, coords, out, filter, bg);
}

/// [`scalar_span`] compiled for AVX2 and FMA.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn scalar_span_avx2(
    source: Source<'_>,
    coords: &[[f32; 2]],
    out: &mut [MaybeUninit<u32>],
    filter: Filter,
    bg: u32,
) {
    scalar_span_body::<true>(source, coords, out, filter, bg);
}

/// `scalar_span`'s code; `AVX2` says whether it is being compiled into the AVX2 copy.
#[inline(always)]
fn scalar_span_body<const AVX2: bool>(
    source: Source<'_>,
    coords: &[[f32; 2]],
    out: &mut [MaybeUninit<u32>],
    filter: Filter,
    bg: u32,
) {
    let (max_x, max_y) = (source.width as f32 - 0.5, source.height as f32 - 0.5);
    for (o, &[x, y]) in out.iter_mut().zip(coords) {
        let inside = x >= -0.5 && y >= -0.5 && x <= max_x && y <= max_y;
        o.write(if !inside {
            bg
        } else if filter == Filter::Nearest {
            let (nx, ny) = ((x + 0.5).floor(), (y + 0.5).floor());
            source.texels[clamped_index(source, nx as i32, ny as i32)]
        } else if filter == Filter::Lanczos3 {
            lanczos::lanczos3::<AVX2>(source, x, y)
        } else if filter == Filter::Bicubic {
            bicubic::bicubic::<AVX2>(source, x, y)
        } else {
            bilinear(source, x, y)
        });
    }
}

#[inline(always)]
fn clamped_index(source: Source<'_>, x: i32, y: i32) -> usize {
    let cx = x.clamp(0, source.width as i32 - 1) as usize;
    let cy = y.clamp(0, source.height as i32 - 1) as usize;
    cy * source.width + cx
}

#[inline(always)]
fn bilinear(source: Source<'_>, x: f32, y: f32) -> u32 {
    let (bx, by) = (x.floor(), y.floor());
    let (fx, fy) = (x - bx, y - by);
    let (x0, y0) = (bx as i32, by as i32);
    let t00 = source.texels[clamped_index(source, x0, y0)];
    let t10 = source.texels[clamped_index(source, x0 + 1, y0)];
    let t01 = source.texels[clamped_index(source, x0, y0 + 1)];
    let t11 = source.texels[clamped_index(source, x0 + 1, y0 + 1)];
    let w = weights(fx, fy);
    let mut packed = 0u32;
    for shift in [0, 8, 16, 24] {
        let channel = |t: u32| ((t >> shift) & 0xff) as f32;
        let v = channel(t11).mul_add(
            w[3],
            channel(t01).mul_add(w[2], channel(t10).mul_add(w[1], channel(t00) * w[0])),
        );
        packed |= ((v + 0.5) as i32 as u32) << shift;
    }
    packed
}

/// The bilinear weights of t00, t10, t01, t11 for fractions (fx, fy), as every path computes
/// them: w11 = fx fy, w10 = fx - w11, w01 = fy - w11, w00 = (1 - fx) - w01. All are >= 0 and
/// sum to 1 within rounding, so a blend of bytes stays within [0, 255] to a few ulps and
/// floor(v + 0.5) needs no clamp.
#[inline(always)]
fn weights(fx: f32, fy: f32) -> [f32; 4] {
    let w11 = fx * fy;
    let w01 = fy - w11;
    [(1.0 - fx) - w01, fx - w11, w01, w11]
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
            // p - floor(p) is 1 in f32 (Lanczos-3's weights had all been 0 there).
            -1.3e-27,
            -2.9e-8,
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
    fn every_vector_path_gives_the_scalar_paths_pixels() {
        for filter in [Filter::Nearest, Filter::Bilinear] {
            let (source, map) = case(7);
            let src = Source {
                texels: &source.pixels,
                width: 37,
                height: 23,
            };
            let scalar = remap_through(Path::Scalar, src, &map, filter, 0x1234_5678, Vec::new());
            for path in Path::available(src) {
                // Into a used buffer: its old texels must not show.
                let used = vec![0xdead_beef; map.coords.len() + 7];
                let fast = remap_through(path, src, &map, filter, 0x1234_5678, used);
                assert_eq!(scalar, fast, "{filter:?} through {path:?}");
            }
        }
    }

    /// Every vector path against the scalar code on maps whose groups of pixels all take the
    /// paired gathers (x in [0, width - 1), the last pair's column width - 2 included), all
    /// take the single gathers (an x clamped in one lane), or change from one to the other
    /// within a row.
    #[test]
    fn paired_and_single_gathers_give_the_scalar_paths_pixels() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let (w, h) = (37u32, 23u32);
        let source = PackedImage {
            width: w,
            height: h,
            pixels: (0..w * h).map(|_| rng.random()).collect(),
        };
        let src = Source {
            texels: &source.pixels,
            width: w as usize,
            height: h as usize,
        };
        let (mw, mh) = (64u32, 12u32);
        let coords = (0..mw * mh)
            .map(|i| {
                let y = rng.random_range(-0.5..h as f32 - 0.5);
                let x = match (i / mw) % 4 {
                    // Interior: every group pairs.
                    0 => rng.random_range(0.0..w as f32 - 1.0),
                    // The last pair's column.
                    1 => w as f32 - 2.0 + rng.random_range(0.0..0.999),
                    // One lane of every group clamped at the right edge.
                    2 if i % 8 == 3 => w as f32 - 0.75,
                    // Groups alternating between the left edge and the interior.
                    _ if (i / 8) % 2 == 0 => rng.random_range(-0.5..0.0),
                    _ => rng.random_range(0.0..w as f32 - 1.0),
                };
                [x, y]
            })
            .collect();
        let map = ReprojectionMap {
            width: mw,
            height: mh,
            source_width: w,
            source_height: h,
            coords,
        };
        let scalar = remap_through(Path::Scalar, src, &map, Filter::Bilinear, 7, Vec::new());
        for path in Path::available(src) {
            let fast = remap_through(path, src, &map, Filter::Bilinear, 7, Vec::new());
            assert_eq!(scalar, fast, "through {path:?}");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn both_copies_of_the_scalar_code_give_identical_pixels() {
        let avx2 = crate::fast::has_avx2_fma();
        if !avx2 {
            eprintln!("notice: no AVX2 and FMA here; only the baseline copy runs");
            return;
        }
        for filter in [
            Filter::Nearest,
            Filter::Bilinear,
            Filter::Bicubic,
            Filter::Lanczos3,
        ] {
            let (source, map) = case(11);
            let src = Source {
                texels: &source.pixels,
                width: 37,
                height: 23,
            };
            let mut baseline = vec![MaybeUninit::new(0u32); map.coords.len()];
            let mut vector = baseline.clone();
            scalar_span_body::<false>(src, &map.coords, &mut baseline, filter, 0x1234_5678);
            // SAFETY: AVX2 and FMA are present (checked above).
            unsafe { scalar_span_avx2(src, &map.coords, &mut vector, filter, 0x1234_5678) };
            // SAFETY: every element was initialised (to 0, then written).
            let read = |v: &[MaybeUninit<u32>]| -> Vec<u32> {
                v.iter().map(|m| unsafe { m.assume_init() }).collect()
            };
            assert_eq!(read(&baseline), read(&vector), "{filter:?}");
        }
    }

    #[test]
    fn agrees_with_the_generic_twin_within_one_lsb() {
        for seed in 0..4 {
            for filter in [
                Filter::Nearest,
                Filter::Bilinear,
                Filter::Bicubic,
                Filter::Lanczos3,
            ] {
                let (source, map) = case(seed);
                let background = 0x8040_20ff;
                let fast = remap_rgba8((&source).into(), &map, filter, background, Vec::new())
                    .expect("fast path");
                let twin = remap_with(&source, &map, filter, 1, background, pack);
                let mut differing = 0;
                for (i, (&a, &b)) in fast.iter().zip(&twin).enumerate() {
                    let worst = crate::picture::lsb_difference(a, b);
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

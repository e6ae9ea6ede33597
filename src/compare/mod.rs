// SPDX-License-Identifier: MIT OR Apache-2.0
//! Picture comparison for rendering tests (`visphere compare`): the figures such tests use,
//! computed over the colour channels (R, G, B) of two pictures of one size, optionally inside a
//! mask.
//!
//! * Values are read in [0, 1] (8-bit v/255, 16-bit v/65535 from the 16-bit value itself,
//!   float as it is). One LSB is a step of the finer integer depth of the two (1/65535 if both
//!   are 16-bit, else 1/255; 1/255 for float pictures).
//! * PSNR = 10·log10(1 / MSE), the MSE over every compared channel value (as `cv2.PSNR` computes
//!   it for R = the peak), +∞ for identical pictures.
//! * Max and mean absolute difference, in LSB; the share of pixels whose largest channel
//!   difference is beyond a tolerance in LSB, or whose alpha differs by more than it (a pixel
//!   drawn in one picture and missing in the other counts).
//! * SSIM (Wang, Bovik, Sheikh and Simoncelli 2004): an 11 x 11 Gaussian window of σ = 1.5,
//!   C1 = (0.01)², C2 = (0.03)² for values in [0, 1], population (co)variances, averaged over the
//!   window centres whose whole window lies inside the picture, and over the three channels
//!   (what `skimage.metrics.structural_similarity(..., gaussian_weights=True, sigma=1.5,
//!   use_sample_covariance=False)` computes). With a mask, the centres inside it.
//! * Values that are not numbers (NaN, ±∞, in float pictures): one that is the same in both
//!   pictures (NaN and NaN, +∞ and +∞) agrees; one that is not makes its pixel a
//!   [`Comparison::non_finite`] pixel, an outlier at any tolerance, left out of the PSNR and
//!   the differences (which it would make NaN, and every test against them pass), and read as
//!   0 by SSIM. A rendering test fails on such pixels whatever its tolerances (`visphere
//!   compare`).
//!
//! Both pictures are streamed, a span of pixels at a time, on every core: beside the pictures
//! the figures need a few MiB whatever their size (`ssim` for the window's filtering). Each
//! task's sums are added in the tasks' order, so the figures are the same bytes on any number of
//! threads. The Python package's `visphere.compare` is this function on numpy arrays.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::picture::{PackedImage, Picture};

mod ssim;

/// The figures of one comparison.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// Width and height.
    pub size: [u32; 2],
    /// Pixels compared (all, or those inside the mask).
    pub pixels: usize,
    /// The LSB figures are in steps of 1/`lsb_scale`.
    pub lsb_scale: u32,
    /// PSNR, dB, over R, G, B (`None` for identical pictures: infinite; or where every value
    /// differs by being NaN or infinite in one picture only, [`Comparison::non_finite`]).
    pub psnr_db: Option<f64>,
    /// Largest channel difference, LSB.
    pub max_abs_lsb: f64,
    /// Largest alpha difference, LSB (alpha counts toward the outliers, not the colour figures:
    /// a picture drawn opaque against one left transparent differs here only).
    pub max_alpha_lsb: f64,
    /// Mean channel difference, LSB.
    pub mean_abs_lsb: f64,
    /// Pixels whose largest difference (colour or alpha) is beyond `tolerance_lsb`.
    pub outliers: usize,
    /// `outliers` over `pixels`.
    pub outlier_share: f64,
    /// The tolerance the outliers were counted against, LSB.
    pub tolerance_lsb: f64,
    /// Pixels with a channel (or alpha) that is NaN or infinite in one picture and not the same
    /// in the other (module docs); each is an outlier too.
    pub non_finite: usize,
    /// Mean SSIM over R, G, B (`None` where the picture is smaller than the 11 x 11 window).
    pub ssim: Option<f64>,
}

/// Pixels a task of the per-pixel figures covers; the tasks' sums are added in their order,
/// so the figures are the same bytes whatever the number of threads.
const PIXELS_PER_TASK: usize = 1 << 16;
/// Pixels converted at a time (a few KiB a picture, whatever the picture's width).
const SPAN: usize = 1024;
/// The LSB scale of a picture's depth (module docs).
fn lsb_scale_of(picture: &Picture) -> u32 {
    match picture {
        Picture::Rgba16(_) => 65535,
        Picture::Rgba8(_) | Picture::Float(_) => 255,
    }
}

/// Pixels `first ..` (row-major) of `picture` as RGBA in [0, 1], as many as `out` holds.
fn unit_pixels(picture: &Picture, first: usize, out: &mut [[f64; 4]]) {
    let end = first + out.len();
    match picture {
        Picture::Rgba8(p) => {
            for (o, v) in out.iter_mut().zip(&p.pixels[first..end]) {
                *o = v.to_le_bytes().map(|b| f64::from(b) / 255.0);
            }
        }
        // The 16-bit value itself, from the f32 that holds v/65535 (a step of 1 LSB read
        // 0.99998 or 1.004 LSB from the f32s, an outlier at `--max-lsb 1`).
        Picture::Rgba16(f) => {
            for (o, v) in out.iter_mut().zip(&f.pixels[first..end]) {
                *o = v.map(|c| (f64::from(c) * 65535.0).round() / 65535.0);
            }
        }
        Picture::Float(f) => {
            for (o, v) in out.iter_mut().zip(&f.pixels[first..end]) {
                *o = v.map(f64::from);
            }
        }
    }
}

/// Whether each of pixels `first ..` lies inside `mask` (red at least one half), or `true`
/// for each without a mask.
fn inside_mask(mask: Option<&Picture>, first: usize, scratch: &mut [[f64; 4]], out: &mut [bool]) {
    match mask {
        Some(m) => {
            let scratch = &mut scratch[..out.len()];
            unit_pixels(m, first, scratch);
            for (o, p) in out.iter_mut().zip(scratch.iter()) {
                *o = p[0] >= 0.5;
            }
        }
        None => out.fill(true),
    }
}

/// Compares `a` with `b` (same size); `mask`, of the same size, selects the pixels where its red
/// channel is at least one half; `tolerance_lsb` is the outlier threshold.
///
/// Streams both pictures (their own pixels aside, a few MiB however large they are) on every
/// core; the figures do not depend on the number of threads.
pub fn compare(
    a: &Picture,
    b: &Picture,
    mask: Option<&Picture>,
    tolerance_lsb: f64,
) -> Result<Comparison> {
    let (width, height) = a.size();
    if b.size() != (width, height) {
        return Err(Error::InvalidInput(format!(
            "the pictures differ in size: {width}x{height} and {}x{}",
            b.size().0,
            b.size().1
        )));
    }
    if let Some(m) = mask
        && m.size() != (width, height)
    {
        return Err(Error::InvalidInput(format!(
            "the mask is {}x{} but the pictures are {width}x{height}",
            m.size().0,
            m.size().1
        )));
    }
    let lsb_scale = lsb_scale_of(a).min(lsb_scale_of(b));
    let pictures = Pair { a, b, mask };
    let sums = pictures.pixel_sums(f64::from(lsb_scale), tolerance_lsb);
    let values = (3 * sums.pixels).max(1) as f64;
    let mse = sums.squared / values;
    Ok(Comparison {
        size: [width, height],
        pixels: sums.pixels,
        lsb_scale,
        psnr_db: (mse > 0.0).then(|| 10.0 * (1.0 / mse).log10()),
        max_abs_lsb: sums.max_abs,
        max_alpha_lsb: sums.max_alpha,
        mean_abs_lsb: sums.absolute / values,
        outliers: sums.outliers,
        outlier_share: sums.outliers as f64 / sums.pixels.max(1) as f64,
        tolerance_lsb,
        non_finite: sums.non_finite,
        ssim: pictures.ssim(),
    })
}

/// The two pictures under comparison and the mask, of one size.
#[derive(Clone, Copy)]
struct Pair<'a> {
    a: &'a Picture,
    b: &'a Picture,
    mask: Option<&'a Picture>,
}

/// The per-pixel figures' sums over some pixels.
#[derive(Clone, Copy, Default)]
struct PixelSums {
    squared: f64,
    absolute: f64,
    max_abs: f64,
    max_alpha: f64,
    pixels: usize,
    outliers: usize,
    non_finite: usize,
}

impl PixelSums {
    /// Adds pixel `p` of one picture against `q` of the other.
    fn add(&mut self, p: &[f64; 4], q: &[f64; 4], lsb: f64, tolerance_lsb: f64) {
        self.pixels += 1;
        // Differences in LSB, rounded to 1e-9 LSB so that whole steps count as whole.
        let in_lsb = |d: f64| (d.abs() * lsb * 1e9).round() / 1e9;
        let alpha = difference(p[3], q[3]);
        let mut mismatched = alpha.is_none();
        let mut worst = alpha.map_or(0.0, in_lsb);
        self.max_alpha = self.max_alpha.max(worst);
        for k in 0..3 {
            let Some(d) = difference(p[k], q[k]) else {
                mismatched = true;
                continue;
            };
            self.squared += d * d;
            self.absolute += in_lsb(d);
            self.max_abs = self.max_abs.max(in_lsb(d));
            worst = worst.max(in_lsb(d));
        }
        self.non_finite += usize::from(mismatched);
        self.outliers += usize::from(mismatched || worst > tolerance_lsb);
    }

    fn merged(self, o: PixelSums) -> PixelSums {
        PixelSums {
            squared: self.squared + o.squared,
            absolute: self.absolute + o.absolute,
            max_abs: self.max_abs.max(o.max_abs),
            max_alpha: self.max_alpha.max(o.max_alpha),
            pixels: self.pixels + o.pixels,
            outliers: self.outliers + o.outliers,
            non_finite: self.non_finite + o.non_finite,
        }
    }
}

impl Pair<'_> {
    fn pixel_count(&self) -> usize {
        let (w, h) = self.a.size();
        w as usize * h as usize
    }

    /// The per-pixel figures' sums, task by task in parallel, added in the tasks' order.
    fn pixel_sums(&self, lsb: f64, tolerance_lsb: f64) -> PixelSums {
        let count = self.pixel_count();
        let tasks: Vec<PixelSums> = (0..count.div_ceil(PIXELS_PER_TASK))
            .into_par_iter()
            .map(|task| {
                let end = ((task + 1) * PIXELS_PER_TASK).min(count);
                let (mut pa, mut pb, mut pm) =
                    ([[0.0; 4]; SPAN], [[0.0; 4]; SPAN], [[0.0; 4]; SPAN]);
                let mut inside = [false; SPAN];
                let mut sums = PixelSums::default();
                for first in (task * PIXELS_PER_TASK..end).step_by(SPAN) {
                    let n = SPAN.min(end - first);
                    unit_pixels(self.a, first, &mut pa[..n]);
                    unit_pixels(self.b, first, &mut pb[..n]);
                    inside_mask(self.mask, first, &mut pm, &mut inside[..n]);
                    for i in (0..n).filter(|&i| inside[i]) {
                        sums.add(&pa[i], &pb[i], lsb, tolerance_lsb);
                    }
                }
                sums
            })
            .collect();
        tasks
            .into_iter()
            .fold(PixelSums::default(), PixelSums::merged)
    }
}

/// `p − q` where both are finite, 0 where both are the same non-finite value (NaN and NaN,
/// +∞ and +∞), `None` where only one is a number or they are different non-finite values.
fn difference(p: f64, q: f64) -> Option<f64> {
    if p.is_finite() && q.is_finite() {
        Some(p - q)
    } else if p == q || (p.is_nan() && q.is_nan()) {
        Some(0.0)
    } else {
        None
    }
}

/// A picture of where `a` and `b` (same size) differ: each pixel's largest difference (colour
/// or alpha), amplified by `gain` and shown in grey; opaque. [`Error::OutOfMemory`] where its
/// pixels cannot be had.
pub fn difference_picture(a: &Picture, b: &Picture, gain: f64) -> Result<PackedImage> {
    let (width, height) = a.size();
    let count = width as usize * height as usize;
    let mut pixels = crate::memory::filled(0u32, count, || {
        format!("the {width}x{height} difference picture")
    })?;
    pixels
        .par_chunks_mut(PIXELS_PER_TASK)
        .enumerate()
        .for_each(|(task, chunk)| {
            let (mut pa, mut pb) = ([[0.0; 4]; SPAN], [[0.0; 4]; SPAN]);
            for (s, shown) in chunk.chunks_mut(SPAN).enumerate() {
                let first = task * PIXELS_PER_TASK + s * SPAN;
                let n = shown.len();
                unit_pixels(a, first, &mut pa[..n]);
                unit_pixels(b, first, &mut pb[..n]);
                for ((o, p), q) in shown.iter_mut().zip(&pa).zip(&pb) {
                    // A value that is a number in one picture only shows at full white.
                    let d = (0..4)
                        .map(|k| difference(p[k], q[k]).map_or(f64::INFINITY, f64::abs))
                        .fold(0.0, f64::max);
                    let v = (d * gain * 255.0).round().clamp(0.0, 255.0) as u8;
                    *o = u32::from_le_bytes([v, v, v, 255]);
                }
            }
        });
    Ok(PackedImage {
        width,
        height,
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn picture(width: u32, height: u32, f: impl Fn(u32, u32) -> [u8; 4]) -> Picture {
        Picture::Rgba8(PackedImage {
            width,
            height,
            pixels: (0..height)
                .flat_map(|y| (0..width).map(move |x| (x, y)))
                .map(|(x, y)| u32::from_le_bytes(f(x, y)))
                .collect(),
        })
    }

    #[test]
    fn figures_match_hand_computed_values() {
        let a = picture(4, 2, |_, _| [100, 50, 0, 255]);
        let same = compare(&a, &a, None, 0.0).unwrap();
        assert_eq!(
            (same.psnr_db, same.max_abs_lsb, same.outliers),
            (None, 0.0, 0)
        );
        // One pixel off by 3 LSB in red, one by 1 in green: MSE = (9 + 1) / (8 · 3) / 255².
        let b = picture(4, 2, |x, y| match (x, y) {
            (0, 0) => [103, 50, 0, 255],
            (1, 1) => [100, 51, 0, 255],
            _ => [100, 50, 0, 255],
        });
        let c = compare(&a, &b, None, 1.0).unwrap();
        let mse: f64 = 10.0 / 24.0 / (255.0 * 255.0);
        assert!((c.psnr_db.unwrap() - 10.0 * (1.0 / mse).log10()).abs() < 1e-12);
        assert_eq!((c.max_abs_lsb, c.outliers, c.pixels), (3.0, 1, 8));
        assert!((c.mean_abs_lsb - 4.0 / 24.0).abs() < 1e-12);
        // A pixel missing in one picture is an outlier even where its colour agrees.
        let d = picture(4, 2, |x, y| {
            if (x, y) == (2, 0) {
                [100, 50, 0, 0]
            } else {
                [100, 50, 0, 255]
            }
        });
        let missing = compare(&a, &d, None, 1.0).unwrap();
        // The colour figures do not see it; the alpha figure does.
        assert_eq!(
            (missing.outliers, missing.max_abs_lsb, missing.max_alpha_lsb),
            (1, 0.0, 255.0)
        );
        assert_eq!(c.max_alpha_lsb, 0.0);
        // A mask keeps only its white pixels.
        let mask = picture(4, 2, |x, _| if x == 0 { [255; 4] } else { [0, 0, 0, 255] });
        let masked = compare(&a, &b, Some(&mask), 1.0).unwrap();
        assert_eq!(
            (masked.pixels, masked.outliers, masked.max_abs_lsb),
            (2, 1, 3.0)
        );
        assert!(compare(&a, &picture(2, 2, |_, _| [0; 4]), None, 1.0).is_err());
    }

    /// NaN and infinities: the same in both agree; one in one picture only is a non-finite
    /// pixel and an outlier, out of the PSNR and the differences (an all-NaN picture against a
    /// grey one made every figure NaN or null, and `visphere compare` passed it).
    #[test]
    fn values_that_are_not_numbers_are_outliers_unless_both_pictures_hold_them() {
        use crate::picture::FloatImage;
        let float = |pixels: Vec<[f32; 4]>| {
            Picture::Float(FloatImage {
                width: 16,
                height: 16,
                pixels,
                unit_range: false,
            })
        };
        let grey = float(vec![[0.5; 4]; 256]);
        let all_nan = float(vec![[f32::NAN; 4]; 256]);
        let c = compare(&grey, &all_nan, None, 1.0).unwrap();
        assert_eq!((c.non_finite, c.outliers, c.psnr_db), (256, 256, None));
        assert!(c.max_abs_lsb == 0.0 && c.mean_abs_lsb == 0.0);
        assert!(c.ssim.unwrap() < 0.1, "{:?}", c.ssim);
        let mut odd = vec![[0.5f32; 4]; 256];
        odd[3] = [f32::NAN, 0.5, 0.5, 0.5];
        odd[4] = [0.5, f32::INFINITY, 0.5, 0.5];
        odd[5] = [0.5, 0.5, 0.5, f32::NEG_INFINITY];
        odd[6] = [0.5, 0.5, 0.51, 0.5];
        let odd = float(odd);
        let c = compare(&grey, &odd, None, 1.0).unwrap();
        assert_eq!((c.non_finite, c.outliers), (3, 4));
        assert!(c.max_abs_lsb.is_finite() && c.psnr_db.is_some_and(f64::is_finite));
        let same = compare(&odd, &odd, None, 0.0).unwrap();
        assert_eq!((same.non_finite, same.outliers, same.psnr_db), (0, 0, None));
        assert!((same.ssim.unwrap() - 1.0).abs() < 1e-12);
        let shown = difference_picture(&grey, &odd, 16.0).unwrap();
        assert_eq!(shown.pixels[3] & 0xff, 255);
        assert_eq!(shown.pixels[0] & 0xff, 0);
    }

    #[test]
    fn ssim_is_one_for_identical_pictures_and_falls_with_noise() {
        let a = picture(32, 24, |x, y| {
            [(x * 8) as u8, (y * 10) as u8, ((x * y) % 256) as u8, 255]
        });
        let same = compare(&a, &a, None, 0.0).unwrap();
        assert!((same.ssim.unwrap() - 1.0).abs() < 1e-12);
        let noisy = picture(32, 24, |x, y| {
            let n = if (x * 7 + y * 13) % 3 == 0 { 20 } else { 0 };
            [
                ((x * 8) as u8).saturating_add(n),
                (y * 10) as u8,
                ((x * y) % 256) as u8,
                255,
            ]
        });
        let s = compare(&a, &noisy, None, 0.0).unwrap().ssim.unwrap();
        assert!(s < 0.99 && s > 0.5, "{s}");
        assert!(
            compare(
                &picture(8, 8, |_, _| [0; 4]),
                &picture(8, 8, |_, _| [0; 4]),
                None,
                0.0
            )
            .unwrap()
            .ssim
            .is_none()
        );
    }

    /// A 16-bit pair one LSB apart at every level reads exactly 1 LSB apart: the values come
    /// from the 16-bit levels, not from the f32s that hold them (0.99998 LSB here before).
    #[test]
    fn sixteen_bit_steps_are_whole_lsb() {
        use crate::picture::FloatImage;
        let levels = |offset: u32| {
            Picture::Rgba16(FloatImage {
                width: 256,
                height: 256,
                pixels: (0..65535u32)
                    .chain([65534])
                    .map(|v| [v + offset, v, 65535 - v - offset, 65535].map(|c| c as f32 / 65535.0))
                    .collect(),
                unit_range: true,
            })
        };
        let c = compare(&levels(0), &levels(1), None, 1.0).unwrap();
        assert_eq!((c.lsb_scale, c.max_abs_lsb, c.outliers), (65535, 1.0, 0));
        assert_eq!(c.mean_abs_lsb, 2.0 / 3.0);
    }

    /// A picture of `width` x `height` values from a small generator (xorshift), float (with a
    /// NaN and an infinity in a few pixels where `odd_values`) or 8-bit.
    fn random_picture(width: u32, height: u32, seed: u64, float: bool) -> Picture {
        use crate::picture::FloatImage;
        let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let n = (width * height) as usize;
        if float {
            let mut pixels: Vec<[f32; 4]> = (0..n)
                .map(|i| {
                    let smooth = ((i % width as usize) as f32 * 0.01).sin() * 0.4 + 0.5;
                    [0, 1, 2, 3].map(|_| smooth + (next() % 1000) as f32 * 1e-4)
                })
                .collect();
            pixels[17][0] = f32::NAN;
            pixels[n / 2][1] = f32::INFINITY;
            Picture::Float(FloatImage {
                width,
                height,
                pixels,
                unit_range: false,
            })
        } else {
            Picture::Rgba8(PackedImage {
                width,
                height,
                pixels: (0..n).map(|_| next() as u32).collect(),
            })
        }
    }

    /// The tiled, streamed figures against the definitions, on pictures that cross the tiles'
    /// edges both ways (700 x 300: 690 x 290 centres in 2 x 3 tiles), 8-bit and float, with and
    /// without a mask; and the same bytes on one thread as on three.
    #[test]
    fn streamed_figures_match_their_definitions_on_any_number_of_threads() {
        let (w, h) = (700, 300);
        let mask = random_picture(w, h, 7, false);
        for float in [false, true] {
            let (a, b) = (
                random_picture(w, h, 1, float),
                random_picture(w, h, 2, float),
            );
            for m in [None, Some(&mask)] {
                let got = compare(&a, &b, m, 40.0).unwrap();
                // The per-pixel figures, pixel by pixel in one pass.
                let mut serial = PixelSums::default();
                let (mut pa, mut pb) = (
                    vec![[0.0; 4]; (w * h) as usize],
                    vec![[0.0; 4]; (w * h) as usize],
                );
                unit_pixels(&a, 0, &mut pa);
                unit_pixels(&b, 0, &mut pb);
                let mut pm = vec![[1.0; 4]; (w * h) as usize];
                if let Some(m) = m {
                    unit_pixels(m, 0, &mut pm);
                }
                for i in (0..pa.len()).filter(|&i| pm[i][0] >= 0.5) {
                    serial.add(&pa[i], &pb[i], f64::from(got.lsb_scale), 40.0);
                }
                assert_eq!(
                    (
                        got.pixels,
                        got.outliers,
                        got.non_finite,
                        got.max_abs_lsb,
                        got.max_alpha_lsb
                    ),
                    (
                        serial.pixels,
                        serial.outliers,
                        serial.non_finite,
                        serial.max_abs,
                        serial.max_alpha
                    )
                );
                let values = 3.0 * serial.pixels as f64;
                let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs();
                assert!(close(got.mean_abs_lsb, serial.absolute / values), "{got:?}");
                let psnr = 10.0 * (values / serial.squared).log10();
                assert!(close(got.psnr_db.unwrap(), psnr), "{got:?} against {psnr}");
                let defined = ssim::ssim_by_definition(&a, &b, m).unwrap();
                assert!(
                    close(got.ssim.unwrap(), defined),
                    "{got:?} against {defined}"
                );
                for threads in [1, 3] {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap();
                    assert_eq!(pool.install(|| compare(&a, &b, m, 40.0).unwrap()), got);
                }
            }
            // Identical pictures: every window's SSIM is exactly 1, and so is the mean.
            let same = compare(&a, &a, None, 0.0).unwrap();
            assert_eq!(
                (same.ssim, same.psnr_db, same.outliers),
                (Some(1.0), None, 0)
            );
        }
    }

    /// The figures of two 3000 x 2000 pictures need a few MiB beside the pictures: the whole
    /// pictures as f64 RGBA and SSIM's filtered planes took about 140 bytes a pixel (840 MB
    /// here, 11.9 GB for a 72 Mpx pair). Resident memory is the whole process's: three tries.
    #[test]
    fn comparing_large_pictures_needs_little_memory_beside_them() {
        let (a, b) = (
            random_picture(3000, 2000, 3, false),
            random_picture(3000, 2000, 4, false),
        );
        crate::memory::assert_resident_rise_below(64 << 20, "comparing 6 Mpx pictures", || {
            let c = compare(&a, &b, Some(&a), 1.0).unwrap();
            assert!(c.ssim.is_some());
        });
    }
}

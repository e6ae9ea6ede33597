// SPDX-License-Identifier: MIT OR Apache-2.0
//! Picture comparison for rendering tests (`visphere compare`): the figures such tests use,
//! computed over the colour channels (R, G, B) of two pictures of one size, optionally inside a
//! mask.
//!
//! * Values are read in [0, 1] (8-bit v/255, 16-bit v/65535, float as it is). One LSB is a step
//!   of the finer integer depth of the two (1/65535 if both are 16-bit, else 1/255; 1/255 for
//!   float pictures).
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

use crate::error::{Error, Result};
use crate::picture::{PackedImage, Picture};

/// SSIM's window: Gaussian of σ = 1.5 pixels, 11 taps (radius 5).
const SSIM_SIGMA: f64 = 1.5;
const SSIM_RADIUS: usize = 5;
const SSIM_C1: f64 = 0.01 * 0.01;
const SSIM_C2: f64 = 0.03 * 0.03;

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

/// A picture's pixels as RGBA in [0, 1], with the LSB scale of its depth.
fn unit_rgba(picture: &Picture) -> (Vec<[f64; 4]>, u32) {
    match picture {
        Picture::Rgba8(p) => (
            p.pixels
                .iter()
                .map(|v| v.to_le_bytes().map(|b| f64::from(b) / 255.0))
                .collect(),
            255,
        ),
        Picture::Rgba16(f) => (f.pixels.iter().map(|p| p.map(f64::from)).collect(), 65535),
        Picture::Float(f) => (f.pixels.iter().map(|p| p.map(f64::from)).collect(), 255),
    }
}

/// Compares `a` with `b` (same size); `mask`, of the same size, selects the pixels where its red
/// channel is at least one half; `tolerance_lsb` is the outlier threshold.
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
    let (pa, scale_a) = unit_rgba(a);
    let (pb, scale_b) = unit_rgba(b);
    let lsb_scale = scale_a.min(scale_b);
    let lsb = f64::from(lsb_scale);
    let inside: Vec<bool> = match mask {
        Some(m) => unit_rgba(m).0.iter().map(|p| p[0] >= 0.5).collect(),
        None => vec![true; pa.len()],
    };
    let (mut squared, mut absolute, mut max_abs, mut max_alpha) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut pixels, mut outliers, mut non_finite) = (0usize, 0usize, 0usize);
    for ((p, q), &keep) in pa.iter().zip(&pb).zip(&inside) {
        if !keep {
            continue;
        }
        pixels += 1;
        // Differences in LSB, rounded to 1e-9 LSB so that whole steps count as whole.
        let in_lsb = |d: f64| (d.abs() * lsb * 1e9).round() / 1e9;
        let alpha = difference(p[3], q[3]);
        let mut mismatched = alpha.is_none();
        let mut worst = alpha.map_or(0.0, in_lsb);
        max_alpha = max_alpha.max(worst);
        for k in 0..3 {
            let Some(d) = difference(p[k], q[k]) else {
                mismatched = true;
                continue;
            };
            squared += d * d;
            absolute += in_lsb(d);
            max_abs = max_abs.max(in_lsb(d));
            worst = worst.max(in_lsb(d));
        }
        non_finite += usize::from(mismatched);
        outliers += usize::from(mismatched || worst > tolerance_lsb);
    }
    let values = (3 * pixels).max(1) as f64;
    let mse = squared / values;
    Ok(Comparison {
        size: [width, height],
        pixels,
        lsb_scale,
        psnr_db: (mse > 0.0).then(|| 10.0 * (1.0 / mse).log10()),
        max_abs_lsb: max_abs,
        max_alpha_lsb: max_alpha,
        mean_abs_lsb: absolute / values,
        outliers,
        outlier_share: outliers as f64 / pixels.max(1) as f64,
        tolerance_lsb,
        non_finite,
        ssim: ssim(&pa, &pb, &inside, (width as usize, height as usize)),
    })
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

/// A value as SSIM reads it: non-finite values as 0 (module docs).
fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// The normalised Gaussian window's taps, `SSIM_RADIUS` each side.
fn gaussian_taps() -> [f64; 2 * SSIM_RADIUS + 1] {
    let mut taps = [0.0; 2 * SSIM_RADIUS + 1];
    for (i, t) in taps.iter_mut().enumerate() {
        let x = i as f64 - SSIM_RADIUS as f64;
        *t = (-x * x / (2.0 * SSIM_SIGMA * SSIM_SIGMA)).exp();
    }
    let sum: f64 = taps.iter().sum();
    taps.map(|t| t / sum)
}

/// One pass of the separable window: `out[o] = Σ_i taps[i] · values[start(o) + i·stride]` for
/// the `count` outputs, `start` giving each output's first tap.
fn convolve(
    values: &[f64],
    taps: &[f64],
    count: usize,
    stride: usize,
    start: impl Fn(usize) -> usize,
) -> Vec<f64> {
    (0..count)
        .map(|o| {
            let s = start(o);
            taps.iter()
                .enumerate()
                .map(|(i, t)| t * values[s + i * stride])
                .sum()
        })
        .collect()
}

/// Gaussian-weighted means of `values` (w x h) at every centre whose window fits: the output is
/// (w − 10) x (h − 10), across then down.
fn filtered(values: &[f64], (w, h): (usize, usize), taps: &[f64]) -> Vec<f64> {
    let (ow, oh) = (w - 2 * SSIM_RADIUS, h - 2 * SSIM_RADIUS);
    let across = convolve(values, taps, ow * h, 1, |o| (o / ow) * w + o % ow);
    convolve(&across, taps, ow * oh, ow, |o| o)
}

fn ssim(a: &[[f64; 4]], b: &[[f64; 4]], inside: &[bool], (w, h): (usize, usize)) -> Option<f64> {
    let r = SSIM_RADIUS;
    if w <= 2 * r || h <= 2 * r {
        return None;
    }
    let taps = gaussian_taps();
    let (ow, oh) = (w - 2 * r, h - 2 * r);
    let mut total = 0.0;
    let mut count = 0usize;
    for k in 0..3 {
        let x: Vec<f64> = a.iter().map(|p| finite_or_zero(p[k])).collect();
        let y: Vec<f64> = b.iter().map(|p| finite_or_zero(p[k])).collect();
        let product =
            |u: &[f64], v: &[f64]| -> Vec<f64> { u.iter().zip(v).map(|(p, q)| p * q).collect() };
        let mx = filtered(&x, (w, h), &taps);
        let my = filtered(&y, (w, h), &taps);
        let mxx = filtered(&product(&x, &x), (w, h), &taps);
        let myy = filtered(&product(&y, &y), (w, h), &taps);
        let mxy = filtered(&product(&x, &y), (w, h), &taps);
        for j in 0..oh {
            for i in 0..ow {
                if !inside[(j + r) * w + i + r] {
                    continue;
                }
                let o = j * ow + i;
                let (ux, uy) = (mx[o], my[o]);
                let (vx, vy, cxy) = (mxx[o] - ux * ux, myy[o] - uy * uy, mxy[o] - ux * uy);
                total += ((2.0 * ux * uy + SSIM_C1) * (2.0 * cxy + SSIM_C2))
                    / ((ux * ux + uy * uy + SSIM_C1) * (vx + vy + SSIM_C2));
                count += 1;
            }
        }
    }
    (count > 0).then(|| total / count as f64)
}

/// A picture of where `a` and `b` differ: each pixel's largest colour difference, amplified
/// by `gain` and shown in grey; opaque.
#[must_use]
pub fn difference_picture(a: &Picture, b: &Picture, gain: f64) -> PackedImage {
    let (width, height) = a.size();
    let (pa, _) = unit_rgba(a);
    let (pb, _) = unit_rgba(b);
    let pixels = pa
        .iter()
        .zip(&pb)
        .map(|(p, q)| {
            // A value that is a number in one picture only shows at full white.
            let d = (0..4)
                .map(|k| difference(p[k], q[k]).map_or(f64::INFINITY, f64::abs))
                .fold(0.0, f64::max);
            let v = (d * gain * 255.0).round().clamp(0.0, 255.0) as u8;
            u32::from_le_bytes([v, v, v, 255])
        })
        .collect();
    PackedImage {
        width,
        height,
        pixels,
    }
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
        let shown = difference_picture(&grey, &odd, 16.0);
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
}

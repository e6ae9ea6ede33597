// SPDX-License-Identifier: MIT OR Apache-2.0
//! The best lens of one model for another lens (`visphere lens fit`): least squares on the
//! pixel error, over a grid of the source lens's valid pixels.
//!
//! For each sample pixel p_i with ray d_i = source⁻¹(p_i), minimise Σ |target(d_i) − p_i|² over
//! the target model's parameters (its intrinsics and coefficients; the universal model keeps
//! one focal length, as the paper's lens does) by Levenberg–Marquardt with central-difference
//! Jacobians, from a few starts. A ray the target cannot map costs a fixed 1000 px, so a fit
//! never wins by shrinking its domain; the reported errors are over the rays it maps, and the
//! rest are counted.

use glam::{DVec2, DVec3};
use rayon::prelude::*;
use serde::Serialize;

use super::models::{BrownConrady, CameraModel, DoubleSphere, Eucm, Fov, Kb4, Mei, Ucm};
use super::{CalibratedLens, Intrinsics, Lens, UniversalLens};
use crate::error::{Error, Result};

/// Samples along the frame's longer side (and proportionally along the other, at least 2): at
/// most 65 x 65 points, whatever the lens's shape. (Taken across only, a lens 4 pixels wide and
/// 16,000 tall had 16.6 million samples, and its fit took 24 s where a 4000 x 3000 lens's takes
/// 0.04 s; a fit that runs its 200 iterations a start takes far longer.)
const SAMPLES_ALONG: u32 = 64;
/// Residual of a ray the fitted model cannot map, pixels.
const UNMAPPED_PENALTY_PX: f64 = 1000.0;
/// Levenberg–Marquardt iterations per start, at most.
const ITERATIONS: usize = 200;

/// The models `lens fit` can fit.
pub const FIT_MODELS: [&str; 8] = [
    "universal",
    "kb4",
    "opencv",
    "mei",
    "ucm",
    "eucm",
    "double-sphere",
    "fov",
];

/// A fitted lens and how well it matches.
#[derive(Clone, Debug)]
pub struct LensFit {
    /// The fitted lens.
    pub lens: Lens,
    /// The errors.
    pub report: FitReport,
}

/// How well a fitted lens matches the source lens.
#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    /// The fitted model.
    pub model: String,
    /// RMS pixel error over the mapped samples.
    pub rms_px: f64,
    /// Largest pixel error.
    pub max_px: f64,
    /// The source pixel of the largest error.
    pub worst_pixel: [f64; 2],
    /// Samples (source pixels with a direction).
    pub samples: usize,
    /// Samples the fitted lens cannot map at all.
    pub unmapped: usize,
    /// The fitted lens, one line.
    pub description: String,
}

/// The grid of source pixels with their rays.
fn samples(source: &Lens) -> Vec<(DVec2, DVec3)> {
    let (w, h) = (f64::from(source.width()), f64::from(source.height()));
    let shorter = |ratio: f64| ((f64::from(SAMPLES_ALONG) * ratio).round() as u32).max(2);
    let (across, down) = if w >= h {
        (SAMPLES_ALONG, shorter(h / w))
    } else {
        (shorter(w / h), SAMPLES_ALONG)
    };
    let mut out = Vec::new();
    for j in 0..=down {
        for i in 0..=across {
            let pixel = DVec2::new(
                -0.5 + w * f64::from(i) / f64::from(across),
                -0.5 + h * f64::from(j) / f64::from(down),
            );
            if let Some(ray) = source.pixel_to_direction(pixel) {
                out.push((pixel, ray));
            }
        }
    }
    out
}

/// The lens of `model` with parameter vector `p` (layout in [`initial`]), or `None` where `p`
/// is outside the model's parameter space.
fn lens_of(model: &str, p: &[f64], width: u32, height: u32) -> Option<Lens> {
    if model == "universal" {
        return UniversalLens::new(p[0], p[1], p[2], p[3], width, height)
            .ok()
            .map(Lens::Universal);
    }
    let intrinsics = Intrinsics {
        fx: p[0],
        fy: p[1],
        cx: p[2],
        cy: p[3],
        skew: 0.0,
        width,
        height,
    };
    let q = &p[4..];
    let camera = match model {
        "kb4" => CameraModel::Kb4(Kb4::new([q[0], q[1], q[2], q[3]]).ok()?),
        "opencv" => CameraModel::OpenCv(BrownConrady::new(&q[..5]).ok()?),
        "mei" => CameraModel::Mei(Mei::new(q[0], [q[1], q[2], q[3], q[4]]).ok()?),
        "ucm" => CameraModel::Ucm(Ucm::new(q[0]).ok()?),
        "eucm" => CameraModel::Eucm(Eucm::new(q[0], q[1]).ok()?),
        "double-sphere" => CameraModel::DoubleSphere(DoubleSphere::new(q[0], q[1]).ok()?),
        "fov" => CameraModel::Fov(Fov::new(q[0]).ok()?),
        _ => return None,
    };
    CalibratedLens::new(camera, intrinsics)
        .ok()
        .map(Lens::Calibrated)
}

/// Starting parameter vectors for `model`: the universal model is (k, f, cx, cy), the others
/// (fx, fy, cx, cy, coefficients...).
fn initial(model: &str, focal: DVec2, centre: DVec2) -> Vec<Vec<f64>> {
    let base = [focal.x, focal.y, centre.x, centre.y];
    let with = |extra: &[f64]| base.iter().chain(extra).copied().collect::<Vec<f64>>();
    match model {
        "universal" => [1.0, 0.5, 0.0, -0.5]
            .iter()
            .map(|k| vec![*k, 0.5 * (focal.x + focal.y), centre.x, centre.y])
            .collect(),
        "kb4" => vec![with(&[0.0; 4])],
        "opencv" => vec![with(&[0.0; 5])],
        // Mei's paraxial focal length is γ/(1 + ξ): start at ξ = 1, γ = 2f.
        "mei" => vec![vec![
            2.0 * focal.x,
            2.0 * focal.y,
            centre.x,
            centre.y,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ]],
        // The unified models' paraxial focal length is fx itself.
        "ucm" => vec![with(&[0.5])],
        "eucm" => vec![with(&[0.5, 1.0])],
        "double-sphere" => vec![with(&[0.0, 0.5])],
        "fov" => vec![with(&[1.0])],
        _ => Vec::new(),
    }
}

/// The paraxial focal lengths and principal point of `lens` (exact for parametric lenses,
/// estimated from the central rays of a vector map).
fn paraxial(lens: &Lens) -> (DVec2, DVec2) {
    match lens {
        Lens::Universal(l) => (DVec2::splat(l.focal_px), DVec2::new(l.cx, l.cy)),
        Lens::Calibrated(l) => (
            DVec2::new(l.intrinsics.fx, l.intrinsics.fy),
            DVec2::new(l.intrinsics.cx, l.intrinsics.cy),
        ),
        Lens::VectorMap(_) => {
            let centre = DVec2::new(
                f64::from(lens.width()) - 1.0,
                f64::from(lens.height()) - 1.0,
            ) / 2.0;
            let focal = (|| {
                let c = lens.pixel_to_direction(centre)?;
                let x = lens.pixel_to_direction(centre + DVec2::new(8.0, 0.0))?;
                let y = lens.pixel_to_direction(centre + DVec2::new(0.0, 8.0))?;
                Some(DVec2::new(
                    8.0 / c.angle_between(x),
                    8.0 / c.angle_between(y),
                ))
            })()
            .unwrap_or(DVec2::splat(f64::from(lens.width()) / 3.0));
            (focal, centre)
        }
    }
}

fn residuals(
    model: &str,
    p: &[f64],
    samples: &[(DVec2, DVec3)],
    width: u32,
    height: u32,
) -> Option<Vec<f64>> {
    let lens = lens_of(model, p, width, height)?;
    Some(
        samples
            .par_iter()
            .flat_map_iter(|(pixel, ray)| {
                let e = lens
                    .direction_to_pixel(*ray)
                    .map_or(DVec2::splat(UNMAPPED_PENALTY_PX), |q| q - *pixel);
                [e.x, e.y]
            })
            .collect(),
    )
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Solves the n×n system `a x = b` (row-major) by Gaussian elimination with partial pivoting.
fn solve(mut a: Vec<f64>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let pivot =
            (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        if a[pivot * n + col].abs() < 1e-300 {
            return None;
        }
        for k in 0..n {
            a.swap(col * n + k, pivot * n + k);
        }
        b.swap(col, pivot);
        for row in col + 1..n {
            let factor = a[row * n + col] / a[col * n + col];
            for k in col..n {
                a[row * n + k] -= factor * a[col * n + k];
            }
            b[row] -= factor * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let sum: f64 = (row + 1..n).map(|k| a[row * n + k] * x[k]).sum();
        x[row] = (b[row] - sum) / a[row * n + row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Levenberg–Marquardt from `start`; the best parameters and their cost.
fn minimise(
    model: &str,
    start: Vec<f64>,
    samples: &[(DVec2, DVec3)],
    width: u32,
    height: u32,
) -> Option<(Vec<f64>, f64)> {
    let mut p = start;
    let mut r = residuals(model, &p, samples, width, height)?;
    let mut current = cost(&r);
    let mut lambda = 1e-3;
    let n = p.len();
    for _ in 0..ITERATIONS {
        // Jacobian columns by central differences (one-sided at a parameter-space edge).
        let mut jacobian = vec![vec![0.0; r.len()]; n];
        for (j, column) in jacobian.iter_mut().enumerate() {
            let h = 1e-6 * p[j].abs().max(1e-3);
            let mut plus = p.clone();
            plus[j] += h;
            let mut minus = p.clone();
            minus[j] -= h;
            let (rp, rm) = (
                residuals(model, &plus, samples, width, height),
                residuals(model, &minus, samples, width, height),
            );
            *column = match (rp, rm) {
                (Some(a), Some(b)) => a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * h)).collect(),
                (Some(a), None) => a.iter().zip(&r).map(|(x, y)| (x - y) / h).collect(),
                (None, Some(b)) => r.iter().zip(&b).map(|(x, y)| (x - y) / h).collect(),
                (None, None) => vec![0.0; r.len()],
            };
        }
        let mut normal = vec![0.0; n * n];
        let mut gradient = vec![0.0; n];
        for a in 0..n {
            gradient[a] = jacobian[a].iter().zip(&r).map(|(x, y)| x * y).sum();
            for b in a..n {
                let v: f64 = jacobian[a]
                    .iter()
                    .zip(&jacobian[b])
                    .map(|(x, y)| x * y)
                    .sum();
                normal[a * n + b] = v;
                normal[b * n + a] = v;
            }
        }
        let mut improved = false;
        while lambda < 1e12 {
            let mut damped = normal.clone();
            for a in 0..n {
                damped[a * n + a] += lambda * normal[a * n + a].max(1e-12);
            }
            let step = solve(damped, gradient.iter().map(|g| -g).collect());
            if let Some(step) = step {
                let candidate: Vec<f64> = p.iter().zip(&step).map(|(a, b)| a + b).collect();
                if let Some(rc) = residuals(model, &candidate, samples, width, height) {
                    let c = cost(&rc);
                    if c < current {
                        let relative = (current - c) / current.max(1e-300);
                        (p, r, current) = (candidate, rc, c);
                        lambda = (lambda / 3.0).max(1e-12);
                        improved = relative > 1e-14;
                        break;
                    }
                }
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    Some((p, current))
}

/// The best lens of `model` for `source`, and how well it matches.
pub fn fit_lens(source: &Lens, model: &str) -> Result<LensFit> {
    if !FIT_MODELS.contains(&model) {
        return Err(Error::InvalidInput(format!(
            "cannot fit model `{model}`; models: {}",
            FIT_MODELS.join(", ")
        )));
    }
    let samples = samples(source);
    if samples.len() < 16 {
        return Err(Error::Degenerate(format!(
            "only {} pixels of the source lens have a direction; nothing to fit",
            samples.len()
        )));
    }
    let (width, height) = (source.width(), source.height());
    let (focal, centre) = paraxial(source);
    let best = initial(model, focal, centre)
        .into_iter()
        .filter_map(|start| minimise(model, start, &samples, width, height))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or_else(|| {
            Error::Degenerate(format!("no {model} lens near this one to start a fit from"))
        })?;
    let lens = lens_of(model, &best.0, width, height)
        .ok_or_else(|| Error::Internal("a fitted parameter vector left the model".into()))?;
    let (mut sum, mut mapped, mut max_px, mut worst_pixel) = (0.0, 0usize, 0.0f64, DVec2::ZERO);
    for (pixel, ray) in &samples {
        if let Some(q) = lens.direction_to_pixel(*ray) {
            let e = (q - *pixel).length();
            sum += e * e;
            mapped += 1;
            if e > max_px {
                (max_px, worst_pixel) = (e, *pixel);
            }
        }
    }
    let report = FitReport {
        model: model.to_string(),
        rms_px: (sum / mapped.max(1) as f64).sqrt(),
        max_px,
        worst_pixel: worst_pixel.to_array(),
        samples: samples.len(),
        unmapped: samples.len() - mapped,
        description: lens.describe(),
    };
    Ok(LensFit { lens, report })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sample grid has 65 points along the longer side, whatever the lens's shape: a 4:3
    /// lens 65 x 49, as before; its portrait twin 49 x 65; a lens 4 pixels wide and 16,000 tall
    /// 3 x 65 (it had 65 x 256,001). (A focal length of 10,000 px: every sample has a ray.)
    #[test]
    fn the_sample_grid_is_bounded_by_the_longer_side() {
        let count = |width, height| {
            let lens = UniversalLens::new(
                0.0,
                10_000.0,
                f64::from(width) / 2.0,
                f64::from(height) / 2.0,
                width,
                height,
            )
            .unwrap();
            samples(&Lens::Universal(lens)).len()
        };
        assert_eq!(count(4000, 3000), 65 * 49);
        assert_eq!(count(3000, 4000), 49 * 65);
        assert_eq!(count(4, 16_000), 3 * 65);
        assert_eq!(count(16_000, 1), 65 * 3);
    }
}

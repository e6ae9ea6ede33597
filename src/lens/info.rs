// SPDX-License-Identifier: MIT OR Apache-2.0
//! What a lens covers (`visphere lens info`): its fields of view through the principal point,
//! the largest incidence angle it reaches on the picture, the share of pixels with a direction,
//! and where its model's domain ends inside the frame.
//!
//! Fields of view are θ(left edge) + θ(right edge) along the principal point's row (and alike
//! down its column, and corner to corner), with θ the incidence angle from the optical axis
//! (+z) of the edge's outer boundary (x = −0.5 or W − 0.5); null where an edge has no ray.
//! Coverage is sampled on a grid of at most about a million pixel centres.

use glam::DVec2;
use rayon::prelude::*;
use serde::Serialize;

use super::Lens;

/// Samples of the coverage grid, at most.
const COVERAGE_SAMPLES: f64 = 1.0e6;

/// A lens's coverage, as `visphere lens info` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct LensInfo {
    /// `universal`, `kb4`, ... or `vector-map`.
    pub model: String,
    /// Picture width, pixels.
    pub width: u32,
    /// Picture height, pixels.
    pub height: u32,
    /// Principal point (cx, cy), pixels (null for a vector map).
    pub principal_point: Option<[f64; 2]>,
    /// (fx, fy), pixels (null for a vector map).
    pub focal_px: Option<[f64; 2]>,
    /// The one-line description of the lens.
    pub description: String,
    /// Field of view across, through the principal point, degrees.
    pub fov_horizontal_deg: Option<f64>,
    /// Field of view down, degrees.
    pub fov_vertical_deg: Option<f64>,
    /// Field of view corner to corner (top-left to bottom-right), degrees.
    pub fov_diagonal_deg: Option<f64>,
    /// The largest incidence angle of any sampled pixel, degrees.
    pub max_incidence_deg: f64,
    /// The model's own bound on the incidence angle (its domain), degrees.
    pub model_limit_deg: Option<f64>,
    /// Share of sampled pixel centres that have a direction.
    pub valid_share: f64,
    /// Share of the frame lost to the end of the model's domain (1 − `valid_share`).
    pub lost_share: f64,
    /// Distance from the principal point (or the centre) to the nearest sampled pixel with no
    /// direction, pixels; null where every sampled pixel has one.
    pub domain_radius_px: Option<f64>,
    /// Whether each corner (top-left, top-right, bottom-right, bottom-left) has a direction.
    pub corners_valid: [bool; 4],
    /// Spacing of the coverage grid, pixels.
    pub sample_step_px: u32,
}

/// The incidence angle of a pixel's ray, degrees.
fn incidence_deg(lens: &Lens, pixel: DVec2) -> Option<f64> {
    lens.pixel_to_direction(pixel)
        .map(|d| d.z.clamp(-1.0, 1.0).acos().to_degrees())
}

/// The coverage of `lens`.
#[must_use]
pub fn lens_info(lens: &Lens) -> LensInfo {
    let (w, h) = (lens.width(), lens.height());
    let (wf, hf) = (f64::from(w), f64::from(h));
    let (model, centre, focal, limit) = match lens {
        Lens::Universal(l) => (
            "universal".to_string(),
            Some([l.cx, l.cy]),
            Some([l.focal_px, l.focal_px]),
            Some(l.theta_max().angle.to_degrees()),
        ),
        Lens::Calibrated(l) => (
            l.model.name().to_string(),
            Some([l.intrinsics.cx, l.intrinsics.cy]),
            Some([l.intrinsics.fx, l.intrinsics.fy]),
            Some(l.model.theta_bound().to_degrees()),
        ),
        Lens::VectorMap(_) => ("vector-map".to_string(), None, None, None),
    };
    let [cx, cy] = centre.unwrap_or([(wf - 1.0) / 2.0, (hf - 1.0) / 2.0]);
    let pair = |a: DVec2, b: DVec2| Some(incidence_deg(lens, a)? + incidence_deg(lens, b)?);
    let step = ((wf * hf / COVERAGE_SAMPLES).sqrt().ceil() as u32).max(1);
    let rows: Vec<u32> = (0..h).step_by(step as usize).collect();
    let per_row: Vec<(usize, usize, f64, f64)> = rows
        .par_iter()
        .map(|&y| {
            let (mut valid, mut total, mut max_angle, mut nearest) = (0, 0, 0.0f64, f64::INFINITY);
            for x in (0..w).step_by(step as usize) {
                let pixel = DVec2::new(f64::from(x), f64::from(y));
                total += 1;
                match incidence_deg(lens, pixel) {
                    Some(angle) => {
                        valid += 1;
                        max_angle = max_angle.max(angle);
                    }
                    None => nearest = nearest.min((pixel - DVec2::new(cx, cy)).length()),
                }
            }
            (valid, total, max_angle, nearest)
        })
        .collect();
    let valid: usize = per_row.iter().map(|r| r.0).sum();
    let total: usize = per_row.iter().map(|r| r.1).sum();
    let max_incidence_deg = per_row.iter().map(|r| r.2).fold(0.0, f64::max);
    let nearest = per_row.iter().map(|r| r.3).fold(f64::INFINITY, f64::min);
    let valid_share = valid as f64 / total.max(1) as f64;
    let corner = |x: f64, y: f64| lens.pixel_to_direction(DVec2::new(x, y)).is_some();
    LensInfo {
        model,
        width: w,
        height: h,
        principal_point: centre,
        focal_px: focal,
        description: lens.describe(),
        fov_horizontal_deg: pair(DVec2::new(-0.5, cy), DVec2::new(wf - 0.5, cy)),
        fov_vertical_deg: pair(DVec2::new(cx, -0.5), DVec2::new(cx, hf - 0.5)),
        fov_diagonal_deg: pair(DVec2::new(-0.5, -0.5), DVec2::new(wf - 0.5, hf - 0.5)),
        max_incidence_deg,
        model_limit_deg: limit,
        valid_share,
        lost_share: 1.0 - valid_share,
        domain_radius_px: nearest.is_finite().then_some(nearest),
        corners_valid: [
            corner(-0.5, -0.5),
            corner(wf - 0.5, -0.5),
            corner(wf - 0.5, hf - 0.5),
            corner(-0.5, hf - 0.5),
        ],
        sample_step_px: step,
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The virtual views marker detection looks through: rectilinear views that cover a lens's whole
//! domain with overlap.
//!
//! # Layout
//!
//! A marker's edges are straight only in a rectilinear (pinhole) picture, and a detector finds
//! quads by their straight edges; a pinhole view is bearable only up to some 45° off its axis
//! (its scale grows as 1/cos²). So the sphere is seen through square rectilinear views of
//! half-angle [`HALF_FOV_DEG`] (90° across), their axes on rings of constant angle θ from the
//! lens axis, [`RING_STEP_DEG`] apart (θ = 0, 35°, 70°, ... up to the lens's largest angle, the
//! last ring clamped to it), each ring with ⌈360° · sin θ / step⌉ views evenly spread, every other
//! ring turned by half a step. Any direction of the domain then lies at least
//! [`MARGIN_DEG`] inside some view's square (`tests` check it on a dense sample of the sphere),
//! so a marker up to 2 x [`MARGIN_DEG`] across is wholly inside one view. Each view's scale is the
//! lens's own at the view's axis (its smaller singular value, so a marker keeps the pixels it has
//! in the picture, times `scale`), its side at most [`MAX_VIEW_SIDE`] pixels; views with no part in
//! the domain are left out.
//!
//! The lens's domain is measured, not assumed: along 72 azimuths, the largest angle whose ray
//! lands on the picture (so a circular fisheye in a frame, or a frame cropping a circle, both
//! work); the layout takes the largest.

use glam::{DMat3, DVec2, DVec3};

use crate::error::Result;
use crate::lens::{Lens, UniversalLens};
use crate::view::{Projection, View};

/// Half the angle across each view, degrees.
pub const HALF_FOV_DEG: f64 = 45.0;
/// Angle between the rings of views, degrees.
pub const RING_STEP_DEG: f64 = 35.0;
/// Every direction of the domain lies at least this far inside some view's square, degrees.
pub const MARGIN_DEG: f64 = 12.0;
/// The largest side of a view, pixels.
pub const MAX_VIEW_SIDE: u32 = 2048;
/// The smallest side of a view, pixels.
const MIN_VIEW_SIDE: u32 = 64;

/// One view of a layout: the view (its rotation takes its rays to the lens's) and its axis.
#[derive(Clone, Debug)]
pub struct DetectionView {
    /// The rectilinear view.
    pub view: View,
    /// Its axis in the lens's frame (unit).
    pub axis: DVec3,
}

/// The largest angle from the lens axis (+z) whose ray lands on the picture along azimuth `phi`,
/// radians (0 when not even the axis does).
fn largest_angle_along(lens: &Lens, phi: f64) -> f64 {
    let on_picture = |theta: f64| {
        let d = DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        lens.direction_to_pixel(d)
            .is_some_and(|p| lens.contains_pixel(p))
    };
    let step = 1f64.to_radians();
    let mut last = None;
    let mut theta = 0.0;
    while theta <= std::f64::consts::PI {
        if on_picture(theta) {
            last = Some(theta);
        } else if last.is_some() {
            break;
        }
        theta += step;
    }
    let Some(inside) = last else {
        return 0.0;
    };
    let (mut lo, mut hi) = (inside, (inside + step).min(std::f64::consts::PI));
    if on_picture(hi) {
        return hi;
    }
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if on_picture(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The largest angle off the axis the lens sees, radians (module docs).
#[must_use]
pub fn lens_reach(lens: &Lens) -> f64 {
    let mut azimuths: Vec<f64> = (0..72).map(|i| f64::from(i) * 5f64.to_radians()).collect();
    // And towards the picture's corners, where a frame's reach is largest.
    if let Some(axis) = lens.direction_to_pixel(DVec3::Z) {
        let (w, h) = (
            f64::from(lens.width()) - 0.5,
            f64::from(lens.height()) - 0.5,
        );
        for corner in [
            DVec2::new(-0.5, -0.5),
            DVec2::new(w, -0.5),
            DVec2::new(w, h),
            DVec2::new(-0.5, h),
        ] {
            let towards = corner - axis;
            azimuths.push(towards.y.atan2(towards.x));
        }
    }
    azimuths
        .into_iter()
        .map(|phi| largest_angle_along(lens, phi))
        .fold(0.0, f64::max)
}

/// A rotation taking +z to `axis` (unit), its x axis as near the lens's x as that allows.
fn looking_along(axis: DVec3) -> DMat3 {
    crate::view::facing_rotation(axis, DVec3::X).unwrap_or(DMat3::IDENTITY)
}

/// The axes of the layout for a lens reaching `reach` radians off its axis.
#[must_use]
pub fn layout_axes(reach: f64) -> Vec<DVec3> {
    let step = RING_STEP_DEG.to_radians();
    let rings = (reach / step).ceil().max(0.0) as usize;
    let mut axes = vec![DVec3::Z];
    for ring in 1..=rings {
        let theta = (ring as f64 * step).min(reach);
        let count = ((std::f64::consts::TAU * theta.sin() / step).ceil() as usize).max(1);
        let turn = if ring % 2 == 1 { 0.0 } else { 0.5 };
        for i in 0..count {
            let phi = (i as f64 + turn) / count as f64 * std::f64::consts::TAU;
            axes.push(DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ));
        }
    }
    axes
}

/// The lens's scale at direction `axis`, pixels a radian: the smaller singular value of its
/// projection's Jacobian across the direction.
fn scale_at(lens: &Lens, axis: DVec3) -> Option<f64> {
    let (_, jacobian) = lens.direction_to_pixel_with_jacobian(axis)?;
    let frame = looking_along(axis);
    let (u, v) = (frame.x_axis, frame.y_axis);
    let column = |t: DVec3| DVec2::new(jacobian[0].dot(t), jacobian[1].dot(t));
    let (a, b) = (column(u), column(v));
    // Singular values of the 2 x 2 matrix [a b].
    let (p, q, r) = (a.length_squared(), b.length_squared(), a.dot(b));
    let mean = 0.5 * (p + q);
    let spread = (0.25 * (p - q) * (p - q) + r * r).sqrt();
    let smaller = (mean - spread).max(0.0).sqrt();
    (smaller.is_finite() && smaller > 0.0).then_some(smaller)
}

/// Whether any of a coarse grid of a view's rays lands on the picture.
fn sees_the_picture(lens: &Lens, view: &View) -> bool {
    let (w, h) = (f64::from(view.width()), f64::from(view.height()));
    (0..9).any(|j| {
        (0..9).any(|i| {
            let pixel = DVec2::new(w * f64::from(i) / 8.0 - 0.5, h * f64::from(j) / 8.0 - 0.5);
            view.input_ray(pixel)
                .and_then(|ray| lens.direction_to_pixel(ray))
                .is_some_and(|p| lens.contains_pixel(p))
        })
    })
}

/// The detection views of `lens` (module docs), `scale` view pixels to the picture's.
pub fn detection_views(lens: &Lens, scale: f64) -> Result<Vec<DetectionView>> {
    let reach = lens_reach(lens);
    let tan_half = HALF_FOV_DEG.to_radians().tan();
    let mut views = Vec::new();
    for axis in layout_axes(reach) {
        // Scale at the axis, or (at the rim, where the axis may be just off the picture) a
        // little inside it.
        let Some(focal) = scale_at(lens, axis).or_else(|| {
            let inward = (axis - DVec3::Z * axis.z).normalize_or_zero();
            let back = (axis * 0.999 - inward * 0.04).normalize();
            scale_at(lens, back)
        }) else {
            continue;
        };
        let focal = focal * scale;
        let side = ((2.0 * focal * tan_half).ceil() as u32).clamp(MIN_VIEW_SIDE, MAX_VIEW_SIDE);
        let focal = f64::from(side) / (2.0 * tan_half);
        let centre = (f64::from(side) - 1.0) / 2.0;
        let projection =
            Projection::Universal(UniversalLens::new(1.0, focal, centre, centre, side, side)?);
        let view = View {
            projection,
            rotation: looking_along(axis),
        };
        if sees_the_picture(lens, &view) {
            views.push(DetectionView { view, axis });
        }
    }
    Ok(views)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// How far inside a square rectilinear view of half-angle α a direction lies, degrees: the
    /// smaller of its two angular distances to the square's sides (negative outside).
    fn depth_inside(frame: DMat3, d: DVec3) -> f64 {
        let local = frame.transpose() * d;
        if local.z <= 0.0 {
            return -90.0;
        }
        let half = HALF_FOV_DEG;
        // The angle to a side plane x/z = tan α is the angle of d to that plane.
        let side = |u: f64| {
            let t = half.to_radians().tan();
            // Plane through the origin with normal (cos α, 0, −sin α) for the +x side.
            let n = DVec2::new(1.0, -t).normalize();
            -(n.x * u + n.y * local.z).asin().to_degrees()
        };
        let sides = [side(local.x), side(-local.x), side(local.y), side(-local.y)];
        sides.into_iter().fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn every_direction_lies_a_margin_inside_some_view() {
        for reach_deg in [45.0f64, 100.0, 140.0, 180.0] {
            let reach = reach_deg.to_radians();
            let frames: Vec<DMat3> = layout_axes(reach).into_iter().map(looking_along).collect();
            let mut worst = f64::INFINITY;
            for i in 0..4000 {
                // A spiral of directions up to `reach`.
                let z = 1.0 - (1.0 - reach.cos()) * (f64::from(i) + 0.5) / 4000.0;
                let phi = f64::from(i) * 2.399_963;
                let s = (1.0 - z * z).sqrt();
                let d = DVec3::new(s * phi.cos(), s * phi.sin(), z);
                let best = frames
                    .iter()
                    .map(|&f| depth_inside(f, d))
                    .fold(f64::NEG_INFINITY, f64::max);
                worst = worst.min(best);
            }
            assert!(
                worst >= MARGIN_DEG,
                "reach {reach_deg}°: worst depth {worst:.2}°"
            );
        }
    }

    #[test]
    fn reach_is_the_lens_field() {
        let fisheye = Lens::Universal(
            UniversalLens::from_fov(0.0, 200.0, crate::lens::FovAxis::Diagonal, 800, 600).unwrap(),
        );
        let reach = lens_reach(&fisheye).to_degrees();
        assert!((reach - 100.0).abs() < 0.1, "reach {reach}");
        let views = detection_views(&fisheye, 1.0).unwrap();
        assert!(views.len() > 10, "{} views", views.len());
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Focal length from a rectangle (pose paper §5, eq. 17–22), the line-line intersection
//! formula (eq. 23–25), and the rectangle's true aspect ratio once the focal length is known.
//!
//! With screen positions relative to the principal point lifted to z = 1, the rectification
//! matrix's X̂ and Ŷ point at the two vanishing points V = (X̂_x, X̂_y)/X̂_z (eq. 20–21), in
//! pixels. The rectangle's sides are perpendicular, so (V_X, f)·(V_Y, f) = 0 and
//! f = √(−V_X·V_Y). The paper takes √|V_X·V_Y| (eq. 22); visphere reports a positive V_X·V_Y as
//! undefined instead, since no real focal length fits it.

use glam::{DVec2, DVec3};

use super::{RectificationMatrix, lift};
use crate::pose::MarkerSize;
use crate::pose::closed_form::{VanishingAxes, rectify_to_plane};
use crate::pose::principled_closed_form;

/// Why the focal length cannot be had from the quad.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FocalUndefined {
    /// Sides AB and DC are parallel in the picture: their vanishing point is at infinity.
    #[error(
        "sides AB and DC are parallel in the picture (vanishing point at infinity), so the focal length is undefined"
    )]
    HorizontalSidesParallel,
    /// Sides AD and BC are parallel in the picture.
    #[error(
        "sides AD and BC are parallel in the picture (vanishing point at infinity), so the focal length is undefined"
    )]
    VerticalSidesParallel,
    /// Both pairs are parallel: the rectangle faces the camera squarely, without perspective.
    #[error(
        "the quad shows no perspective (both pairs of sides are parallel), so the focal length is undefined"
    )]
    NoPerspective,
    /// V_X·V_Y > 0: the vanishing points fit no real focal length for this principal point.
    #[error(
        "the vanishing points fit no real focal length (V_X·V_Y = {0:.3e} px² > 0): not a rectangle, or a different principal point"
    )]
    Imaginary(f64),
}

/// A vanishing point counts as at infinity when |X̂_z| is below this (unit X̂).
const AT_INFINITY: f64 = 1e-12;

/// The focal length estimate and what it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FocalEstimate {
    /// Focal length in pixels, or why there is none.
    pub focal_px: Result<f64, FocalUndefined>,
    /// The vanishing point of AB and DC, in picture pixels (`None` at infinity).
    pub vanishing_x: Option<DVec2>,
    /// The vanishing point of AD and BC, in picture pixels (`None` at infinity).
    pub vanishing_y: Option<DVec2>,
}

/// Eq. (17–22) for corners A, B, C, D (picture pixels) with the given principal point.
#[must_use]
pub fn estimate_focal(corners: &[DVec2; 4], principal_point: DVec2) -> FocalEstimate {
    let r = RectificationMatrix::from_lifted(&corners.map(|c| lift(c, principal_point, 1.0)));
    let vanishing = |v: DVec3| (v.z.abs() > AT_INFINITY).then(|| DVec2::new(v.x, v.y) / v.z);
    let (vx, vy) = (vanishing(r.x), vanishing(r.y));
    let focal_px = match (vx, vy) {
        (None, None) => Err(FocalUndefined::NoPerspective),
        (None, Some(_)) => Err(FocalUndefined::HorizontalSidesParallel),
        (Some(_), None) => Err(FocalUndefined::VerticalSidesParallel),
        (Some(a), Some(b)) => {
            let product = a.dot(b);
            if product < 0.0 {
                Ok((-product).sqrt())
            } else {
                Err(FocalUndefined::Imaginary(product))
            }
        }
    };
    FocalEstimate {
        focal_px,
        vanishing_x: vx.map(|v| v + principal_point),
        vanishing_y: vy.map(|v| v + principal_point),
    }
}

/// Eq. (23–25): the intersection of line AB with line CD, `None` where they are parallel.
#[must_use]
pub fn line_intersection(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> Option<DVec2> {
    let lift1 = |p: DVec2| p.extend(1.0);
    let x = lift1(a).cross(lift1(b)).cross(lift1(c).cross(lift1(d)));
    let scale = (a.length() + b.length() + c.length() + d.length()).max(1.0);
    (x.z.abs() > 1e-12 * scale * scale * scale).then(|| DVec2::new(x.x, x.y) / x.z)
}

/// The rectangle's true aspect ratio (width AB over height DA) from its corners, for a pinhole
/// camera of focal length `focal_px` at `principal_point`: the corners' rays meet the plane
/// found by the pose closed form, and opposite sides are averaged.
#[must_use]
pub fn true_aspect(corners: &[DVec2; 4], principal_point: DVec2, focal_px: f64) -> Option<f64> {
    let rays = corners.map(|c| lift(c, principal_point, focal_px).normalize());
    let axes = VanishingAxes::from_rays(&rays).ok()?;
    let pose = principled_closed_form(&rays, &axes, MarkerSize::square(1.0)).ok()?;
    let points = rectify_to_plane(&rays, pose.rotation.z_axis).ok()?;
    let side = |i: usize| (points[(i + 1) % 4] - points[i]).length();
    Some((side(0) + side(2)) / (side(1) + side(3)))
}

/// The aspect ratio of a quad seen without perspective (a parallelogram), from its own sides.
#[must_use]
pub fn affine_aspect(corners: &[DVec2; 4]) -> f64 {
    let side = |i: usize| (corners[(i + 1) % 4] - corners[i]).length();
    (side(0) + side(2)) / (side(1) + side(3))
}

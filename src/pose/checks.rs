// SPDX-License-Identifier: MIT OR Apache-2.0
//! Checks on a quad before it is solved: finite, distinct, big enough, inside the lens, not
//! collinear, convex and front-facing. The geometric tests run on the sphere, so they hold at
//! any field of view.
//!
//! A planar convex quad seen from a point off its plane is a convex spherical quad. With the
//! corners clockwise in the picture (A top-left, B top-right, C bottom-right, D bottom-left) and
//! the OpenCV frame (y down), every triple product det(Vᵢ, Vᵢ₊₁, Vᵢ₊₂) is positive for a marker
//! facing the camera; all negative means the quad is mirrored (its back faces the camera); mixed
//! signs mean it crosses itself or is not convex.

use glam::{DVec2, DVec3};

use super::PoseError;
use super::projection::Projection;
use crate::lens::Lens;

/// Corners closer than this (pixels) are the same corner.
pub const REPEATED_CORNER_PX: f64 = 1e-6;
/// A quad with a side shorter than this (pixels) is too small to solve.
pub const MIN_SIDE_PX: f64 = 2.0;
/// Three corners are collinear when the sine of the spherical angle at the middle one is below
/// this.
pub const COLLINEAR_SINE: f64 = 1e-6;

/// A quad's corner rays and the normals of its sides' great circles.
#[derive(Clone, Copy, Debug)]
pub struct SphericalQuad {
    /// Rays of A, B, C, D: unit from [`spherical_quad`]; the solver's own
    /// (`spherical_quad_through`) are the projection's raw rays, of any positive length.
    pub rays: [DVec3; 4],
    /// Vᵢ × Vᵢ₊₁ for the sides AB, BC, CD, DA (not normalised).
    pub side_normals: [DVec3; 4],
}

/// Vᵢ × Vᵢ₊₁ for the sides AB, BC, CD, DA.
#[must_use]
#[inline(always)]
pub fn side_normals(rays: &[DVec3; 4]) -> [DVec3; 4] {
    [
        rays[0].cross(rays[1]),
        rays[1].cross(rays[2]),
        rays[2].cross(rays[3]),
        rays[3].cross(rays[0]),
    ]
}

/// Checks the pixel corners and returns their rays.
pub fn corner_rays(lens: &Lens, corners: &[DVec2; 4]) -> Result<[DVec3; 4], PoseError> {
    spherical_quad(lens, corners).map(|quad| quad.rays)
}

/// Checks the pixel corners and returns their rays and side normals.
pub fn spherical_quad(lens: &Lens, corners: &[DVec2; 4]) -> Result<SphericalQuad, PoseError> {
    spherical_quad_through(lens, corners)
}

/// [`spherical_quad`] through a projection already picked, with its raw rays
/// ([`Projection::raw_ray`]: the tests below hold for rays of any positive length), inline: the
/// result is written where the solver keeps it, not copied there.
#[inline(always)]
pub(crate) fn spherical_quad_through(
    projection: &impl Projection,
    corners: &[DVec2; 4],
) -> Result<SphericalQuad, PoseError> {
    if corners.iter().any(|c| !c.is_finite()) {
        return Err(PoseError::NonFinite);
    }
    check_pixel_distances(corners)?;
    let mut rays = [DVec3::ZERO; 4];
    for (i, (ray, corner)) in rays.iter_mut().zip(corners).enumerate() {
        *ray = projection
            .raw_ray(*corner)
            .ok_or(PoseError::OutsideDomain {
                corner: i,
                pixel: *corner,
            })?;
    }
    let side_normals = side_normals(&rays);
    check_shape_with(&rays, &side_normals)?;
    Ok(SphericalQuad { rays, side_normals })
}

/// No two corners the same, no side too short. Squared distances: no square root on valid
/// input. Sides at least [`MIN_SIDE_PX`] long are not repeated corners, so on valid input only the
/// diagonals need the repetition test; otherwise every pair is tested in order, so that a
/// repeated corner is reported as such before a short side.
#[inline(always)]
fn check_pixel_distances(corners: &[DVec2; 4]) -> Result<(), PoseError> {
    let side = |i: usize| corners[i].distance_squared(corners[(i + 1) % 4]);
    let sides = [side(0), side(1), side(2), side(3)];
    let repeated = REPEATED_CORNER_PX * REPEATED_CORNER_PX;
    let diagonals_apart = corners[0].distance_squared(corners[2]) >= repeated
        && corners[1].distance_squared(corners[3]) >= repeated;
    if diagonals_apart && sides.iter().all(|&side| side >= MIN_SIDE_PX * MIN_SIDE_PX) {
        return Ok(());
    }
    for i in 0..4 {
        for j in i + 1..4 {
            if corners[i].distance_squared(corners[j]) < repeated {
                return Err(PoseError::RepeatedCorners {
                    first: i,
                    second: j,
                });
            }
        }
    }
    match sides.iter().find(|&&side| side < MIN_SIDE_PX * MIN_SIDE_PX) {
        Some(&side_squared) => Err(PoseError::TooSmall {
            side_px: side_squared.sqrt(),
        }),
        // Unreachable: the quick test above failed on a diagonal or a side, tested again here.
        None => Ok(()),
    }
}

/// Collinearity, convexity and facing of four rays.
pub fn check_shape(rays: &[DVec3; 4]) -> Result<(), PoseError> {
    check_shape_with(rays, &side_normals(rays))
}

/// [`check_shape`] with the side normals nᵢ = Vᵢ × Vᵢ₊₁ already at hand: the triple product at
/// corner i is det(Vᵢ₋₁, Vᵢ, Vᵢ₊₁) = Vᵢ₋₁·nᵢ, and |Vᵢ × Vᵢ₋₁| = |nᵢ₋₁|. The rays may have any
/// positive lengths: the sine of the spherical angle at q between p and r is
/// |(q × p) × (q × r)| / (|q × p| |q × r|), and (q × p) × (q × r) = det(q, p, r)·q, so the sine
/// is |det|·|q| / (|q × p| |q × r|), which the rays' lengths leave unchanged.
#[inline(always)]
fn check_shape_with(rays: &[DVec3; 4], normals: &[DVec3; 4]) -> Result<(), PoseError> {
    let lengths_squared = [
        normals[0].length_squared(),
        normals[1].length_squared(),
        normals[2].length_squared(),
        normals[3].length_squared(),
    ];
    // Bit i set where corner i turns clockwise (det > 0; the test below has ruled out 0 and NaN).
    let mut clockwise = 0u8;
    for i in 0..4 {
        let previous = (i + 3) % 4;
        let det = rays[previous].dot(normals[i]);
        // sine = |det|·|q| / (|q × p| |q × r|) < COLLINEAR_SINE, squared: no root or division
        // on valid input; NaN fails the comparison and counts as collinear.
        let bound =
            COLLINEAR_SINE * COLLINEAR_SINE * lengths_squared[previous] * lengths_squared[i];
        if !(det * det * rays[i].length_squared() >= bound) || bound == 0.0 {
            return Err(PoseError::Collinear { corner: i });
        }
        clockwise |= u8::from(det > 0.0) << i;
    }
    match clockwise {
        0b1111 => Ok(()),
        0 => Err(PoseError::BackFacing),
        _ => Err(PoseError::SelfIntersecting),
    }
}

/// Index of the side (0 = AB, 1 = BC, 2 = CD, 3 = DA) whose great circle passes closest to
/// `point`'s ray, by the triple product (pose paper, appendix A.1: V̂ᵢ × V̂ᵢ₊₁ · P̂ = 0 on the
/// circle), and the sine of that distance.
#[must_use]
pub fn side_through(rays: &[DVec3; 4], point: DVec3) -> (usize, f64) {
    (0..4)
        .map(|i| {
            let normal = rays[i].cross(rays[(i + 1) % 4]).normalize();
            // Also require the point to lie between the side's ends, not on the far arc.
            let between = rays[i].cross(point).dot(normal) >= 0.0
                && point.cross(rays[(i + 1) % 4]).dot(normal) >= 0.0;
            let distance = if between {
                normal.dot(point).abs()
            } else {
                f64::INFINITY
            };
            (i, distance)
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, f64::INFINITY))
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The pose paper's closed form (eq. 2–9): vanishing points on the visual sphere give the pose
//! matrix directly, from any lens, beyond 180° too.
//!
//! # Frames and signs
//!
//! Rays are unit incidence vectors in the OpenCV camera frame (x right, y down, z forward).
//! Corners are A top-left, B top-right, C bottom-right, D bottom-left as the picture shows them
//! (clockwise). The marker frame is OpenCV IPPE_SQUARE's: x from A to B, y from D to A (up),
//! z = x × y out of the marker towards the camera.
//!
//! The paper's cross products fix each vanishing direction up to sign (its frame is
//! left-handed). visphere orients them from the rays themselves, which works at any field of
//! view: X lies in the plane of rays A and B, and B − A = λX with λ > 0 holds exactly when the
//! coefficient of B̂ in X = αÂ + βB̂ is positive, i.e. (Â × X)·(Â × B̂) > 0; likewise
//! (D̂ × Y)·(D̂ × Â) > 0 for A − D ∝ Y.

use glam::{DMat3, DVec3};

use super::PoseError;
use super::checks::side_normals;
use crate::fast::finite::is_positive_finite;

/// The vanishing directions of the marker's two pairs of sides, oriented as the marker's x and y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VanishingAxes {
    /// X̂ = ‖(Â × B̂) × (Ĉ × D̂)‖ (eq. 2a): the direction of sides AB and DC.
    pub x: DVec3,
    /// Ŷ = ‖(Â × D̂) × (Ĉ × B̂)‖ (eq. 2b): the direction of sides DA and CB.
    pub y: DVec3,
}

/// Below this, a cross product of unit vectors counts as zero (the marker is seen edge-on).
const EDGE_ON_EPSILON: f64 = 1e-12;

impl VanishingAxes {
    /// Eq. (2) from the corner rays [A, B, C, D], oriented as described in the module docs.
    pub fn from_rays(rays: &[DVec3; 4]) -> Result<VanishingAxes, PoseError> {
        VanishingAxes::from_side_normals(rays, &side_normals(rays))
    }

    /// [`VanishingAxes::from_rays`] with the side normals nᵢ = Vᵢ × Vᵢ₊₁ (AB, BC, CD, DA) at
    /// hand: Â × B̂ = n₀, Ĉ × D̂ = n₂, Â × D̂ = −n₃ and Ĉ × B̂ = −n₁, so X ∝ n₀ × n₂ and
    /// Y ∝ n₃ × n₁.
    #[inline(always)]
    pub fn from_side_normals(
        rays: &[DVec3; 4],
        normals: &[DVec3; 4],
    ) -> Result<VanishingAxes, PoseError> {
        let [a, _, _, d] = *rays;
        let [ab, bc, cd, da] = *normals;
        let x = ab.cross(cd);
        let y = da.cross(bc);
        // |a×b|·|c×d| + |a×d|·|c×b|, with one root a product; the lengths of X and Y compared
        // squared, and their roots reused to normalise.
        let scale = (ab.length_squared() * cd.length_squared()).sqrt()
            + (da.length_squared() * bc.length_squared()).sqrt();
        let (x_squared, y_squared) = (x.length_squared(), y.length_squared());
        let floor = EDGE_ON_EPSILON * scale;
        if !(x_squared > floor * floor && y_squared > floor * floor) {
            return Err(PoseError::EdgeOn);
        }
        let mut x = x / x_squared.sqrt();
        let mut y = y / y_squared.sqrt();
        if a.cross(x).dot(ab) < 0.0 {
            x = -x;
        }
        // D̂ × Â = n₃.
        if d.cross(y).dot(da) < 0.0 {
            y = -y;
        }
        Ok(VanishingAxes { x, y })
    }

    /// The angle between X̂ and Ŷ in degrees: 90 for a rectangle (Theorem 1), so its distance
    /// from 90 measures how well the corners fit one.
    #[must_use]
    pub fn angle_deg(&self) -> f64 {
        self.x
            .cross(self.y)
            .length()
            .atan2(self.x.dot(self.y))
            .to_degrees()
    }

    /// The paper's pose matrix P (eq. 3–4, listing 2): rows X̂, Ŷ, Ẑ = ‖X̂ × Ŷ‖, not orthogonal
    /// under noise.
    #[must_use]
    pub fn paper_pose_matrix(&self) -> DMat3 {
        DMat3::from_cols(self.x, self.y, self.paper_normal()).transpose()
    }

    /// Ẑ = ‖X̂ × Ŷ‖, the paper's marker normal (P's third row).
    #[must_use]
    pub fn paper_normal(&self) -> DVec3 {
        self.x.cross(self.y).normalize()
    }

    /// The rotation nearest to [X̂ Ŷ] (marker → camera, columns x, y, z): the polar factor of the
    /// 3×2 matrix [X̂ Ŷ], which splits the deviation from 90° evenly between the two axes
    /// around their bisector: x′ = (e₊ + e₋)/√2, y′ = (e₊ − e₋)/√2 with e± = ‖X̂ ± Ŷ‖.
    #[must_use]
    #[inline(always)]
    pub fn nearest_rotation(&self) -> DMat3 {
        let plus = (self.x + self.y).normalize();
        let minus = (self.x - self.y).normalize();
        let x = (plus + minus) * std::f64::consts::FRAC_1_SQRT_2;
        let y = (plus - minus) * std::f64::consts::FRAC_1_SQRT_2;
        DMat3::from_cols(x, y, x.cross(y))
    }
}

/// Eq. (5): the rays extended to the marker's plane, whose normal is `normal`, taking Ĉ itself
/// as the point on the plane (so C′ = Ĉ and the others scale by (Ĉ·N)/(V̂·N)).
#[inline(always)]
pub fn rectify_to_plane(rays: &[DVec3; 4], normal: DVec3) -> Result<[DVec3; 4], PoseError> {
    let numerator = rays[2].dot(normal);
    let mut out = [DVec3::ZERO; 4];
    for (point, ray) in out.iter_mut().zip(rays) {
        let denominator = ray.dot(normal);
        let ratio = numerator / denominator;
        if !is_positive_finite(ratio) {
            return Err(PoseError::EdgeOn);
        }
        *point = *ray * ratio;
    }
    Ok(out)
}

/// Eq. (7) as the paper writes it: the scale that gives side AB its true length `width`.
#[must_use]
pub fn scale_from_width(points: &[DVec3; 4], width: f64) -> f64 {
    width / (points[1] - points[0]).length()
}

/// Eq. (7) with all four sides: the least-squares scale u minimising Σ (u·ℓᵢ − Lᵢ)², with ℓᵢ the
/// rectified side lengths (AB, BC, CD, DA) and Lᵢ the true ones (width, height, width, height):
/// u = Σ Lᵢℓᵢ / Σ ℓᵢ².
#[must_use]
pub fn scale_from_all_sides(points: &[DVec3; 4], width: f64, height: f64) -> f64 {
    let truth = [width, height, width, height];
    let mut numerator = 0.0;
    let mut denominator = 0.0;
    for (i, true_length) in truth.iter().enumerate() {
        let side = (points[(i + 1) % 4] - points[i]).length();
        numerator += true_length * side;
        denominator += side * side;
    }
    numerator / denominator
}

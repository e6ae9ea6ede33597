// SPDX-License-Identifier: MIT OR Apache-2.0
//! The pose paper's closed form (eq. 2–9): vanishing points on the visual sphere give the pose
//! matrix directly, from any lens, beyond 180° too.
//!
//! # Frames and signs
//!
//! Rays are incidence vectors in the OpenCV camera frame (x right, y down, z forward), unit or
//! of any positive lengths (the solver passes the pinhole's (d, f) as they are): every step
//! below meets a ray's length only as a positive factor, which the orientation tests, the
//! normalised vanishing directions and the rectified plane's shape do not see.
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

/// The vanishing directions X and Y as eq. (2)'s cross products give them, before the
/// normalisation, oriented as the marker's x and y (module docs). The closed form works from
/// these: the marker's plane and its rotation need no unit X̂ and Ŷ, so the roots that make them
/// are off the solver's longest chain of dependent operations. The fields are private: the
/// lengths and the normal are derived from X and Y once, and stay theirs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VanishingDirections {
    /// X ∝ (Â × B̂) × (Ĉ × D̂), the direction of sides AB and DC.
    x: DVec3,
    /// Y ∝ (Â × D̂) × (Ĉ × B̂), the direction of sides DA and CB.
    y: DVec3,
    /// |X|² and |Y|², computed once for the edge-on test, the axes and the rotation.
    lengths_squared: [f64; 2],
    /// X × Y before X and Y are oriented (the plane's normal up to sign).
    normal: DVec3,
}

impl VanishingDirections {
    /// X and Y as given.
    #[must_use]
    pub fn new(x: DVec3, y: DVec3) -> VanishingDirections {
        VanishingDirections {
            x,
            y,
            lengths_squared: [x.length_squared(), y.length_squared()],
            normal: x.cross(y),
        }
    }

    /// The directions from the corner rays [A, B, C, D] (of any positive lengths) and their side
    /// normals nᵢ = Vᵢ × Vᵢ₊₁ (AB, BC, CD, DA): Â × B̂ = n₀, Ĉ × D̂ = n₂, Â × D̂ = −n₃ and
    /// Ĉ × B̂ = −n₁, so X ∝ n₀ × n₂ and Y ∝ n₃ × n₁. [`PoseError::EdgeOn`] where either is
    /// zero against the size of its factors.
    #[inline(always)]
    pub fn from_side_normals(
        rays: &[DVec3; 4],
        normals: &[DVec3; 4],
    ) -> Result<VanishingDirections, PoseError> {
        let [a, _, _, d] = *rays;
        let [ab, bc, cd, da] = *normals;
        let mut x = ab.cross(cd);
        let mut y = da.cross(bc);
        // |X| and |Y| against ε·(|a×b|·|c×d| + |a×d|·|c×b|), squared without its roots: the
        // square of that sum is at most twice the sum of the squares, which the test uses (a
        // floor at most √2 higher, for no root).
        let (x_squared, y_squared) = (x.length_squared(), y.length_squared());
        // The normal from X and Y as they come: the orientation tests below change its sign
        // only, which the rectification does not see, so it need not wait for them.
        let normal = x.cross(y);
        let floor_squared = 2.0
            * EDGE_ON_EPSILON
            * EDGE_ON_EPSILON
            * (ab.length_squared() * cd.length_squared()
                + da.length_squared() * bc.length_squared());
        if !(x_squared > floor_squared && y_squared > floor_squared) {
            return Err(PoseError::EdgeOn);
        }
        if a.cross(x).dot(ab) < 0.0 {
            x = -x;
        }
        // D̂ × Â = n₃.
        if d.cross(y).dot(da) < 0.0 {
            y = -y;
        }
        Ok(VanishingDirections {
            x,
            y,
            lengths_squared: [x_squared, y_squared],
            normal,
        })
    }

    /// X̂ and Ŷ (eq. 2): the directions normalised, one division each.
    #[must_use]
    #[inline(always)]
    pub fn axes(&self) -> VanishingAxes {
        let [x_squared, y_squared] = self.lengths_squared;
        VanishingAxes {
            x: self.x * x_squared.sqrt().recip(),
            y: self.y * y_squared.sqrt().recip(),
        }
    }

    /// ±X × Y, the marker plane's normal: parallel to the paper's Ẑ = ‖X̂ × Ŷ‖ and to
    /// [`VanishingDirections::nearest_rotation`]'s z axis, without a root or a division, and
    /// of either sign (X and Y before their orientation).
    #[must_use]
    #[inline(always)]
    pub fn plane_normal(&self) -> DVec3 {
        self.normal
    }

    /// The rotation nearest to [X̂ Ŷ] (marker → camera, columns x, y, z): the polar factor of
    /// the 3×2 matrix [X̂ Ŷ], which splits the deviation from 90° evenly between the two axes
    /// around their bisector: x′ = (e₊ + e₋)/√2, y′ = (e₊ − e₋)/√2 with e± = ‖X̂ ± Ŷ‖.
    ///
    /// From X and Y as they are: with L = |X||Y|, X̂ ± Ŷ ∝ b± = |Y|·X ± |X|·Y, whose squared
    /// lengths are 2L(L ± X·Y), so e±/√2 = b±/√(4L(L ± X·Y)). Two levels of roots (|X| and |Y|,
    /// shared with [`VanishingDirections::axes`], then the two lengths), not four.
    #[must_use]
    #[inline(always)]
    pub fn nearest_rotation(&self) -> DMat3 {
        let (x, y) = (self.x, self.y);
        let [x_squared, y_squared] = self.lengths_squared;
        let (x_length, y_length) = (x_squared.sqrt(), y_squared.sqrt());
        let product = x_length * y_length;
        let dot = x.dot(y);
        let plus = (x * y_length + y * x_length) * inverse_root(4.0 * product * (product + dot));
        let minus = (x * y_length - y * x_length) * inverse_root(4.0 * product * (product - dot));
        let x = plus + minus;
        let y = plus - minus;
        DMat3::from_cols(x, y, x.cross(y))
    }
}

impl VanishingAxes {
    /// Eq. (2) from the corner rays [A, B, C, D], oriented as described in the module docs.
    pub fn from_rays(rays: &[DVec3; 4]) -> Result<VanishingAxes, PoseError> {
        VanishingAxes::from_side_normals(rays, &side_normals(rays))
    }

    /// [`VanishingAxes::from_rays`] with the side normals at hand
    /// ([`VanishingDirections::from_side_normals`], normalised).
    #[inline(always)]
    pub fn from_side_normals(
        rays: &[DVec3; 4],
        normals: &[DVec3; 4],
    ) -> Result<VanishingAxes, PoseError> {
        VanishingDirections::from_side_normals(rays, normals).map(|d| d.axes())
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

    /// The rotation nearest to [X̂ Ŷ]: [`VanishingDirections::nearest_rotation`] of the unit
    /// directions.
    #[must_use]
    #[inline(always)]
    pub fn nearest_rotation(&self) -> DMat3 {
        VanishingDirections::new(self.x, self.y).nearest_rotation()
    }
}

/// Eq. (5): the rays extended to the marker's plane, whose normal is `normal` (of any length and
/// either sign), taking Ĉ itself as the point on the plane (so C′ = Ĉ and the others scale by
/// (Ĉ·N)/(V̂·N)). With rays of other lengths the plane is the one through the ray C as given,
/// the same plane scaled.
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

/// 1/√v as √v/v: the root and the division side by side, not one after the other (a root's
/// latency and a multiplication, against a root's and a division's), within an ulp or two of
/// 1/√v.
#[inline(always)]
fn inverse_root(v: f64) -> f64 {
    v.sqrt() * v.recip()
}

/// Eq. (5) and (7) composed: the corners in the camera frame, the rays extended to the plane
/// with normal `normal` (any length, either sign) and scaled so that side AB is `width` long,
/// and their centre. With dᵢ = Vᵢ·N, eq. 5 puts corner i at Vᵢ·(C·N)/dᵢ, and eq. 7 scales by
/// width/|B′ − A′| with B′ − A′ = (C·N)·(B·d_A − A·d_B)/(d_A·d_B); together corner i is
/// Vᵢ·k/|dᵢ| with k = width·|d_A·d_B|/|B·d_A − A·d_B|, where every dᵢ has C·N's sign (each ray
/// meets the plane in front of the camera; [`PoseError::EdgeOn`] otherwise). The 1/|dᵢ| are
/// formed beside k's root, so only k's division waits on it, and the centre is
/// k·Σ Vᵢ/|dᵢ| / 4, summed before k is known. The rays may have any positive lengths.
#[inline(always)]
pub fn placed_corners(
    rays: &[DVec3; 4],
    normal: DVec3,
    width: f64,
) -> Result<([DVec3; 4], DVec3), PoseError> {
    let [a, b, c, d] = *rays;
    let depths = [a.dot(normal), b.dot(normal), c.dot(normal), d.dot(normal)];
    let reference = depths[2];
    let in_front = (depths[0] * reference > 0.0)
        & (depths[1] * reference > 0.0)
        & (reference * reference > 0.0)
        & (depths[3] * reference > 0.0);
    let weights = [
        depths[0].abs().recip(),
        depths[1].abs().recip(),
        depths[2].abs().recip(),
        depths[3].abs().recip(),
    ];
    let side = b * depths[0] - a * depths[1];
    let k = width * (depths[0] * depths[1]).abs() * inverse_root(side.length_squared());
    let factors = [
        k * weights[0],
        k * weights[1],
        k * weights[2],
        k * weights[3],
    ];
    let placed = is_positive_finite(factors[0])
        & is_positive_finite(factors[1])
        & is_positive_finite(factors[2])
        & is_positive_finite(factors[3]);
    if !(in_front & placed) {
        return Err(PoseError::EdgeOn);
    }
    let sum = (a * weights[0] + b * weights[1]) + (c * weights[2] + d * weights[3]);
    Ok((
        [
            a * factors[0],
            b * factors[1],
            c * factors[2],
            d * factors[3],
        ],
        sum * (0.25 * k),
    ))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::MarkerSize;
    use crate::pose::checks::side_normals;

    /// Corner rays of 200 markers turned and placed about the view, as unit rays and as rays
    /// of other positive lengths (the pinhole's raw rays are about f long).
    fn marker_rays() -> Vec<([DVec3; 4], [DVec3; 4])> {
        let size = MarkerSize {
            width: 0.2,
            height: 0.12,
        };
        (0..200u32)
            .map(|n| {
                let t = f64::from(n);
                let axis = DVec3::new((t * 0.7).sin(), (t * 1.3).cos(), 0.4).normalize();
                let facing = DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z);
                let rotation = DMat3::from_axis_angle(axis, 0.9 * (t * 0.37).sin()) * facing;
                let translation = DVec3::new(
                    0.3 * (t * 0.11).sin(),
                    0.2 * (t * 0.23).cos(),
                    0.5 + t / 100.0,
                );
                let points = size.object_points();
                let unit: [DVec3; 4] =
                    std::array::from_fn(|i| (rotation * points[i] + translation).normalize());
                let raw =
                    std::array::from_fn(|i| unit[i] * (1.0 + 700.0 * (t + i as f64).cos().abs()));
                (unit, raw)
            })
            .collect()
    }

    /// Eq. 5 and 7 composed ([`placed_corners`]) give the corners of eq. 5 then eq. 7 as the
    /// paper writes them ([`rectify_to_plane`], [`scale_from_width`]) to 1e-12 of their size,
    /// from unit rays and from rays of other lengths, and their centre is the corners' mean.
    #[test]
    fn the_composed_placement_gives_the_papers_corners() {
        for (unit, raw) in marker_rays() {
            let normal = VanishingAxes::from_rays(&unit).unwrap().paper_normal();
            let on_plane = rectify_to_plane(&unit, normal).unwrap();
            let scale = scale_from_width(&on_plane, 0.2);
            for rays in [unit, raw] {
                let directions =
                    VanishingDirections::from_side_normals(&rays, &side_normals(&rays)).unwrap();
                let (corners, centre) =
                    placed_corners(&rays, directions.plane_normal(), 0.2).unwrap();
                for (corner, point) in corners.iter().zip(on_plane) {
                    let paper = point * scale;
                    assert!(
                        (*corner - paper).length() < 1e-12 * paper.length(),
                        "{corner} {paper}"
                    );
                }
                let mean = corners.iter().sum::<DVec3>() / 4.0;
                assert!((centre - mean).length() < 1e-12 * mean.length());
            }
        }
    }

    /// [`VanishingDirections::nearest_rotation`] from X and Y as they are is the polar factor of
    /// [X̂ Ŷ] as the textbook forms it (e± = ‖X̂ ± Ŷ‖, x′ = (e₊ + e₋)/√2, y′ = (e₊ − e₋)/√2)
    /// to 1e-14, orthonormal and right-handed.
    #[test]
    fn the_rotation_from_unnormalised_directions_is_the_polar_factor() {
        for (unit, raw) in marker_rays() {
            for rays in [unit, raw] {
                let directions =
                    VanishingDirections::from_side_normals(&rays, &side_normals(&rays)).unwrap();
                let axes = directions.axes();
                let plus = (axes.x + axes.y).normalize();
                let minus = (axes.x - axes.y).normalize();
                let x = (plus + minus) * std::f64::consts::FRAC_1_SQRT_2;
                let y = (plus - minus) * std::f64::consts::FRAC_1_SQRT_2;
                let rotation = directions.nearest_rotation();
                assert!((rotation.x_axis - x).length() < 1e-14, "{rotation} {x}");
                assert!((rotation.y_axis - y).length() < 1e-14);
                assert!((rotation.z_axis - x.cross(y)).length() < 1e-14);
                assert!(
                    (rotation.transpose() * rotation - DMat3::IDENTITY)
                        .abs_diff_eq(DMat3::ZERO, 1e-14)
                );
                // Its z axis is the plane's normal, X × Y normalised.
                assert!((rotation.z_axis - directions.plane_normal().normalize()).length() < 1e-13);
            }
        }
    }

    /// A marker's back faces the camera or its rays miss its plane: the composed placement says
    /// edge-on, as the paper's rectification does.
    #[test]
    fn rays_that_miss_the_plane_are_edge_on() {
        let rays = [
            DVec3::new(-0.1, -0.1, 1.0),
            DVec3::new(0.1, -0.1, 1.0),
            DVec3::new(0.1, 0.1, 1.0),
            DVec3::new(-0.1, 0.1, 1.0),
        ];
        // A plane through the camera's centre that the fourth ray meets behind it.
        let normal = DVec3::new(1.0, 1.0, 0.15);
        assert_eq!(rectify_to_plane(&rays, normal), Err(PoseError::EdgeOn));
        assert_eq!(placed_corners(&rays, normal, 0.1), Err(PoseError::EdgeOn));
        // Parallel to one ray.
        let normal = DVec3::new(1.0, 0.0, 0.1);
        assert_eq!(placed_corners(&rays, normal, 0.1), Err(PoseError::EdgeOn));
        assert!(placed_corners(&rays, DVec3::Z, 0.1).is_ok());
        assert!(placed_corners(&rays, -DVec3::Z, 0.1).is_ok());
    }
}

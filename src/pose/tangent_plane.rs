// SPDX-License-Identifier: MIT OR Apache-2.0
//! Both planar poses of a marker in one step, from the homography of its corners in the tangent
//! plane of its centre's ray: infinitesimal plane-based pose estimation (IPPE, Collins and
//! Bartoli 2014) carried to the visual sphere, so it works through any lens and at any field of
//! view. It is the refined solver's start ([`super::solve`]): each of the two poses lies near its
//! own optimum, so Levenberg–Marquardt needs a step or two for each.
//!
//! # The centre's tangent plane
//!
//! The diagonals of a planar quad meet at its centre, and a straight line is a great circle on
//! the sphere whatever the lens, so the centre's ray is ĉ = ‖(Â × Ĉ) × (B̂ × D̂)‖ (the sign that
//! faces the corners). With (ê₁, ê₂) orthonormal to ĉ, the frame W with rows ê₁, ê₂, ĉ is a
//! virtual pinhole camera looking at the centre; a corner's ray V̂ has the virtual image
//! uᵢ = (ê₁·V̂, ê₂·V̂)/(ĉ·V̂) (every corner within 90° of ĉ, i.e. a marker narrower than 180°).
//!
//! # The pose from the homography's Jacobian
//!
//! The marker's points (x, y) map to u by a homography H, fitted exactly to the four corners
//! (the unit square to a quad, in closed form). A projective map keeps the diagonals' crossing,
//! so H takes the marker's centre to u = 0, the virtual axis. In the virtual frame the pose is
//! (R′, T′) with T′ = (0, 0, τ), and u = (R′P + T′)ₓᵧ/(R′P + T′)_z has, at the centre, the
//! Jacobian J = ∂u/∂(x, y) = R′ₜₒₚ/τ, with R′ₜₒₚ the upper 2×2 block of R′. R′'s first two
//! columns are orthonormal: R′ₜₒₚᵀR′ₜₒₚ + qqᵀ = I for q = (R′₃₁, R′₃₂). So I − τ²JᵀJ must have
//! rank 1, which fixes τ = 1/σ₁(J) (σ₁ the larger singular value), and qqᵀ = I − JᵀJ/σ₁² fixes q
//! up to its sign: the two signs are the marker's two planar flips. R′ = [r₁ r₂ r₁ × r₂] with
//! r₁ = (τJ₁₁, τJ₂₁, q₁), r₂ = (τJ₁₂, τJ₂₂, q₂), and R = WᵀR′ in the camera frame.
//!
//! # The translation
//!
//! With R fixed, T minimises Σ |V̂ᵢ × (R·Pᵢ + T)|², the distance of each corner from its ray,
//! which is linear in T: (Σ (I − V̂ᵢV̂ᵢᵀ))·T = −Σ (I − V̂ᵢV̂ᵢᵀ)·R·Pᵢ, one 3 × 3 system shared by
//! both flips.
//!
//! The pose kernel (`shaders/pose.wgsl`, f32) starts from the closed form and its planar flip
//! instead: ported there, this start made the kernel 1.4x slower on lavapipe (100,000 quads: 0.87
//! against 0.63 s refined, 0.43 against 0.19 s in closed form, where it is not even run: the
//! longer kernel compiles worse), for the same optimum, which the twin test checks.

use glam::{DMat2, DMat3, DVec2, DVec3};

use super::symmetric::Symmetric3;
use super::{MarkerSize, Pose};
use crate::fast::finite::is_finite3;
use crate::fast::vex::with_avx;

/// A corner closer than this to 90° from the centre's ray (cosine) has no tangent-plane image.
const MIN_COSINE: f64 = 1e-6;

/// The two planar poses of the marker whose corner rays are `rays` (A, B, C, D, clockwise in the
/// picture), the second the first's flip; `None` where the construction fails (a marker
/// 180° wide or more, the corners not a front-facing quad, rounding at an edge-on view); the
/// caller then starts from the closed form.
///
/// Compiled twice, as built and for AVX ([`with_avx`]), like the solver that calls it (an AVX
/// build does not carry into a call that is not inlined).
#[must_use]
pub fn planar_poses(rays: &[DVec3; 4], size: MarkerSize) -> Option<[Pose; 2]> {
    with_avx(planar_poses_of, (rays, size))
}

/// [`planar_poses`] as built where it is inlined: into the pose solver's own AVX build
/// ([`super::solve`]), which needs no second dispatch.
#[inline(always)]
pub(crate) fn planar_poses_inlined(rays: &[DVec3; 4], size: MarkerSize) -> Option<[Pose; 2]> {
    planar_poses_of((rays, size))
}

/// [`planar_poses`] with its arguments in one tuple, for [`with_avx`].
#[inline(always)]
fn planar_poses_of((rays, size): (&[DVec3; 4], MarkerSize)) -> Option<[Pose; 2]> {
    let [a, b, c, d] = *rays;
    let mut centre = a.cross(c).cross(b.cross(d)).try_normalize()?;
    if centre.dot(a + b + c + d) < 0.0 {
        centre = -centre;
    }
    let (e1, e2) = centre.any_orthonormal_pair();
    let mut image = [DVec2::ZERO; 4];
    for (u, ray) in image.iter_mut().zip(rays) {
        let depth = centre.dot(*ray);
        if !(depth > MIN_COSINE) {
            return None;
        }
        *u = DVec2::new(e1.dot(*ray), e2.dot(*ray)) / depth;
    }
    let jacobian = centre_jacobian(&image, size)?;
    // Front-facing (z out of the marker towards the camera): det R′ₜₒₚ = r₃_z < 0.
    if !(jacobian.determinant() < 0.0) {
        return None;
    }
    let (top, q) = orthonormal_columns(jacobian)?;
    let (c1, c2) = (top.x_axis, top.y_axis);
    let frame = DMat3::from_cols(e1, e2, centre);
    let rotations = [
        lifted_rotation(&frame, c1, c2, q),
        lifted_rotation(&frame, c1, c2, -q),
    ];
    // Σ (I − V̂V̂ᵀ) = 4I − Σ V̂V̂ᵀ, and its inverse, shared by both flips. The corners sum to 0,
    // so the right-hand side −Σ (I − V̂ᵢV̂ᵢᵀ)·R·Pᵢ is Σ V̂ᵢV̂ᵢᵀ·(xᵢ·r₁ + yᵢ·r₂) for the corners
    // Pᵢ = (xᵢ, yᵢ, 0) and R's first two columns r₁, r₂: M_x·r₁ + M_y·r₂ with
    // M_x = Σ xᵢ·V̂ᵢV̂ᵢᵀ and M_y = Σ yᵢ·V̂ᵢV̂ᵢᵀ, also shared.
    let [a, b, c, d] = rays.map(Symmetric3::outer);
    let spread = Symmetric3::scaled_identity(4.0)
        .minus(&a)
        .minus(&b)
        .minus(&c)
        .minus(&d);
    // Positive definite unless every ray is the same.
    let spread_inverse = spread.inverse_spd()?;
    // Corners A (−w, h), B (w, h), C (w, −h), D (−w, −h), halves of the marker's sides.
    let along_x = b.plus(&c).minus(&a).minus(&d).scaled(0.5 * size.width);
    let along_y = a.plus(&b).minus(&c).minus(&d).scaled(0.5 * size.height);
    // Written out, not a closure: LLVM leaves a closure out of line, out of the AVX build.
    let [first, second] = rotations;
    let poses = [
        Pose {
            rotation: first,
            translation: spread_inverse
                .mul_vec(along_x.mul_vec(first.x_axis) + along_y.mul_vec(first.y_axis)),
        },
        Pose {
            rotation: second,
            translation: spread_inverse
                .mul_vec(along_x.mul_vec(second.x_axis) + along_y.mul_vec(second.y_axis)),
        },
    ];
    (is_finite_pose(&poses[0]) & is_finite_pose(&poses[1])).then_some(poses)
}

/// The rotation whose first two columns are `c1` and `c2` lifted out of the tangent plane by
/// `q` (r₁ = (c₁, q_x), r₂ = (c₂, q_y), r₃ = r₁ × r₂), taken from the plane's `frame` to the
/// camera's.
#[inline(always)]
fn lifted_rotation(frame: &DMat3, c1: DVec2, c2: DVec2, q: DVec2) -> DMat3 {
    let r1 = DVec3::new(c1.x, c1.y, q.x);
    let r2 = DVec3::new(c2.x, c2.y, q.y);
    *frame * DMat3::from_cols(r1, r2, r1.cross(r2))
}

/// Every entry of the pose's rotation and translation finite.
#[inline(always)]
fn is_finite_pose(pose: &Pose) -> bool {
    let [x, y, z] = [
        pose.rotation.x_axis,
        pose.rotation.y_axis,
        pose.rotation.z_axis,
    ];
    is_finite3(x * 0.0 + y * 0.0 + z * 0.0 + pose.translation * 0.0)
}

/// ∂u/∂(x, y) at the marker's centre of the homography taking the marker's corners (x, y) to
/// `image`: the unit square's homography s, t ↦ u (Heckbert's closed form, (0, 0), (1, 0),
/// (1, 1), (0, 1) to A, B, C, D) composed with s = x/w + ½, t = ½ − y/h.
#[inline(always)]
fn centre_jacobian(image: &[DVec2; 4], size: MarkerSize) -> Option<DMat2> {
    let [p0, p1, p2, p3] = *image;
    let sum = p0 - p1 + p2 - p3;
    let d1 = p1 - p2;
    let d2 = p3 - p2;
    let denominator = d1.perp_dot(d2);
    if !(denominator.abs() > f64::MIN_POSITIVE) {
        return None;
    }
    // u(s, t) = (a·s + b·t + p₀)/(g·s + h·t + 1), per coordinate.
    let inverse_denominator = 1.0 / denominator;
    let g = sum.perp_dot(d2) * inverse_denominator;
    let h = d1.perp_dot(sum) * inverse_denominator;
    let a = p1 - p0 + p1 * g;
    let b = p3 - p0 + p3 * h;
    let inverse_weight = 1.0 / (0.5 * (g + h) + 1.0);
    let centre = (0.5 * (a + b) + p0) * inverse_weight;
    let du_ds = (a - centre * g) * (inverse_weight / size.width);
    let du_dt = (b - centre * h) * (inverse_weight / size.height);
    let jacobian = DMat2::from_cols(du_ds, -du_dt);
    jacobian.is_finite().then_some(jacobian)
}

/// R′ₜₒₚ = J/σ₁ and q with R′ₜₒₚᵀR′ₜₒₚ + qqᵀ = I (one of q's two signs), computed without
/// cancellation. With JᵀJ's eigenvalues σ₁² ≥ σ₂² and unit eigenvectors v₁ ⟂ v₂,
/// I − JᵀJ/σ₁² = (1 − σ₂²/σ₁²)·v₂v₂ᵀ, so q = (√(σ₁² − σ₂²)/σ₁)·v₂. For J = [[a, b], [c, d]],
/// ‖J‖²_F ± 2 det J are the sums of squares (a ± d)² + (b ∓ c)², so
/// σ₁² − σ₂² = √((‖J‖²_F)² − 4 det²J) = √(((a + d)² + (b − c)²)·((a − d)² + (b + c)²)), and v₁
/// comes from JᵀJ − σ₁²I's row with no cancellation. `None` for a zero or non-finite J.
#[inline(always)]
fn orthonormal_columns(jacobian: DMat2) -> Option<(DMat2, DVec2)> {
    let (a, b) = (jacobian.x_axis.x, jacobian.y_axis.x);
    let (c, d) = (jacobian.x_axis.y, jacobian.y_axis.y);
    let gap = (((a + d).powi(2) + (b - c).powi(2)) * ((a - d).powi(2) + (b + c).powi(2))).sqrt();
    let frobenius = a * a + b * b + c * c + d * d;
    let sigma1 = (0.5 * (frobenius + gap)).sqrt();
    if !(sigma1 > 0.0 && sigma1.is_finite()) {
        return None;
    }
    // JᵀJ = [[p, r], [r, s]]; v₁ ∝ (r, σ₁² − p) = (r, (s − p + gap)/2) or
    // (σ₁² − s, r) = ((p − s + gap)/2, r), the one whose sum has no cancellation.
    let (p, r, s) = (a * a + c * c, a * b + c * d, b * b + d * d);
    let v1 = if s >= p {
        DVec2::new(r, 0.5 * (s - p + gap))
    } else {
        DVec2::new(0.5 * (p - s + gap), r)
    };
    let q = match v1.try_normalize() {
        Some(v1) => v1.perp() * (gap.sqrt() / sigma1),
        // A scaled rotation or reflection: the marker faces the camera squarely, q = 0.
        None => DVec2::ZERO,
    };
    Some((jacobian * (1.0 / sigma1), q))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rays_of(pose: &Pose, size: MarkerSize) -> [DVec3; 4] {
        size.object_points()
            .map(|p| (pose.rotation * p + pose.translation).normalize())
    }

    fn pose(axis: DVec3, angle: f64, translation: DVec3) -> Pose {
        // A marker facing the camera (x right, y up, z towards the camera), then turned.
        let facing = DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z);
        Pose {
            rotation: DMat3::from_axis_angle(axis.normalize(), angle) * facing,
            translation,
        }
    }

    #[test]
    fn one_of_the_two_poses_is_the_truth_without_noise() {
        let size = MarkerSize {
            width: 0.2,
            height: 0.1,
        };
        let cases = [
            pose(DVec3::new(1.0, 0.3, 0.0), 0.6, DVec3::new(0.1, -0.05, 1.0)),
            pose(DVec3::new(0.2, 1.0, 0.1), -0.9, DVec3::new(-0.4, 0.2, 0.8)),
            // 100° off-axis, behind the camera's image plane: a fisheye's rim.
            pose(DVec3::new(0.0, 1.0, 0.0), 1.9, DVec3::new(1.0, 0.1, -0.18)),
            pose(DVec3::new(0.3, 0.1, 1.0), 2.5, DVec3::new(0.0, 0.0, 0.5)),
        ];
        for truth in cases {
            let rays = rays_of(&truth, size);
            let poses = planar_poses(&rays, size).expect("both poses");
            let nearest = poses
                .iter()
                .map(|p| {
                    (
                        p.rotation_angle_to(&truth),
                        (p.translation - truth.translation).length(),
                    )
                })
                .min_by(|x, y| x.0.total_cmp(&y.0))
                .unwrap();
            assert!(nearest.0 < 1e-7, "rotation off by {} deg", nearest.0);
            assert!(nearest.1 < 1e-9, "translation off by {}", nearest.1);
        }
    }

    /// The AVX build ([`planar_poses`]) gives the bits of the baseline build
    /// ([`planar_poses_of`] called directly), at poses spread over the sphere, `None`s included.
    #[test]
    fn the_avx_build_gives_the_baseline_builds_bits() {
        let size = MarkerSize {
            width: 0.2,
            height: 0.1,
        };
        let mut some = 0;
        for n in 0..400u32 {
            let t = f64::from(n);
            let axis = DVec3::new((t * 0.7).sin(), (t * 1.3).cos(), (t * 0.3).sin() + 0.2);
            let angle = (t * 0.91) % std::f64::consts::PI;
            let translation = DVec3::new(
                (t * 0.37).sin(),
                (t * 0.53).cos() * 0.5,
                (t * 0.11).cos() + 0.3,
            );
            let rays = rays_of(&pose(axis, angle, translation), size);
            let vex = planar_poses(&rays, size);
            let baseline = planar_poses_of((&rays, size));
            assert_eq!(format!("{vex:?}"), format!("{baseline:?}"), "{rays:?}");
            some += usize::from(vex.is_some());
        }
        assert!((100..400).contains(&some), "{some} of 400 with poses");
    }

    #[test]
    fn the_two_poses_are_planar_flips_about_the_line_of_sight() {
        let size = MarkerSize::square(0.1);
        let truth = pose(DVec3::new(1.0, 0.5, 0.0), 0.7, DVec3::new(0.05, 0.02, 0.6));
        let [first, second] = planar_poses(&rays_of(&truth, size), size).unwrap();
        let sight = truth.translation.normalize();
        // The one that is the truth puts the centre on its ray; both normals make the same
        // angle with the virtual camera's axis, the centre's ray: mirror images about it.
        let truthful = if first.rotation_angle_to(&truth) < second.rotation_angle_to(&truth) {
            first
        } else {
            second
        };
        assert!(truthful.translation.normalize().dot(sight) > 1.0 - 1e-12);
        let (n1, n2) = (first.rotation.z_axis, second.rotation.z_axis);
        assert!((n1.dot(sight) - n2.dot(sight)).abs() < 1e-9);
        assert!(first.rotation_angle_to(&second) > 10.0);
        for p in [first, second] {
            let r = p.rotation;
            assert!(
                (r.transpose() * r - DMat3::IDENTITY)
                    .to_cols_array()
                    .iter()
                    .all(|e| e.abs() < 1e-12)
            );
            assert!((r.determinant() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn the_square_homography_takes_the_corners_to_the_picture() {
        // The Jacobian at the centre against finite differences of the pinhole projection.
        let size = MarkerSize::square(0.3);
        let truth = pose(DVec3::new(0.4, 1.0, 0.2), 0.8, DVec3::new(0.0, 0.0, 1.2));
        let project = |x: f64, y: f64| {
            let q = truth.rotation * DVec3::new(x, y, 0.0) + truth.translation;
            DVec2::new(q.x, q.y) / q.z
        };
        let image = size.object_points().map(|p| project(p.x, p.y));
        let jacobian = centre_jacobian(&image, size).unwrap();
        let step = 1e-6;
        let dx = (project(step, 0.0) - project(-step, 0.0)) / (2.0 * step);
        let dy = (project(0.0, step) - project(0.0, -step)) / (2.0 * step);
        assert!(
            (jacobian.x_axis - dx).length() < 1e-7,
            "{jacobian:?} vs {dx:?}"
        );
        assert!(
            (jacobian.y_axis - dy).length() < 1e-7,
            "{jacobian:?} vs {dy:?}"
        );
    }

    #[test]
    fn degenerate_quads_have_no_tangent_plane_poses() {
        let size = MarkerSize::square(0.1);
        let back_facing = [
            DVec3::Z,
            DVec3::new(0.0, 0.1, 1.0),
            DVec3::new(0.1, 0.1, 1.0),
            DVec3::new(0.1, 0.0, 1.0),
        ]
        .map(DVec3::normalize);
        assert!(planar_poses(&back_facing, size).is_none());
        let flat = [DVec3::Z; 4];
        assert!(planar_poses(&flat, size).is_none());
    }
}

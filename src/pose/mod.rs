// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker pose on the visual sphere (pose paper §2–3 and appendix).
//!
//! # Conventions
//!
//! * Corners: A top-left, B top-right, C bottom-right, D bottom-left, clockwise in the picture,
//!   as ArUco detectors and OpenCV's IPPE_SQUARE order them, in OpenCV pixel coordinates.
//! * Marker frame (IPPE_SQUARE's): origin at the marker's centre, x right (A → B), y up
//!   (D → A), z = x × y out of the marker towards the camera. A rectangle of width w (AB) and
//!   height h (DA) has corners A = (−w/2, h/2, 0), B = (w/2, h/2, 0), C = (w/2, −h/2, 0),
//!   D = (−w/2, −h/2, 0).
//! * Pose: camera point = R·marker point + t, so R's columns are the marker's axes in the
//!   camera frame and t is the marker's centre (OpenCV's rvec/tvec for those object points).
//!
//! # Methods
//!
//! * [`PoseMethod::ClosedForm`]: the paper as written. P from eq. 2–4, rectification eq. 5 with
//!   Ĉ as reference, scale eq. 7 from side AB alone, corners eq. 8. The rotation reported is the
//!   rotation nearest to P (under noise P is not orthogonal); P itself is kept as
//!   `paper_pose_matrix`. The rectification's normal is X × Y, the vanishing directions before
//!   they are normalised, parallel to P's third row Ẑ = ‖X̂ × Ŷ‖ and to that rotation's z axis.
//! * [`PoseMethod::Refined`] (default): both planar poses from the tangent plane of the marker's
//!   centre ([`tangent_plane`], IPPE on the sphere), each refined by Levenberg–Marquardt on the
//!   pixel reprojection error through the lens ([`refine`]), both reported, the better first.
//!   Where the tangent plane fails, the start is the closed form made principled under noise — X̂
//!   and Ŷ turned into the nearest rotation (polar factor, deviation split evenly), scale fitted
//!   to all four sides — and its planar flip (the normal reflected about the line of sight to the
//!   marker's centre).
//!
//! The lens is picked once a quad (`projection.rs`), and the solver runs in its AVX build where
//! the CPU has one ([`crate::fast::vex`]).

// The solvers' guards are written `!(x > bound)`, which is true for NaN as well: a NaN input or
// intermediate is refused by the same test as an out-of-range one.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > bound)` refuses NaN too, on purpose"
)]

pub mod batch;
pub mod checks;
pub mod closed_form;
mod projection;
pub mod refine;
mod symmetric;
pub mod tangent_plane;

use glam::{DMat3, DQuat, DVec2, DVec3};

use crate::fast::finite::is_positive_finite;
use crate::fast::vex::with_avx;
use projection::{Projection, ThroughProjection, with_projection};

use crate::lens::Lens;
use closed_form::{VanishingAxes, VanishingDirections, rectify_to_plane, scale_from_all_sides};

/// Why a quad has no pose.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PoseError {
    /// A corner coordinate is NaN or infinite.
    #[error("a corner coordinate is not finite")]
    NonFinite,
    /// Two corners coincide.
    #[error("corners {} and {} are the same point", corner_name(*first), corner_name(*second))]
    RepeatedCorners {
        /// First corner index.
        first: usize,
        /// Second corner index.
        second: usize,
    },
    /// A side is too short to solve.
    #[error(
        "the quad is too small to solve: a side is {side_px:.3} px (at least {} px needed)",
        checks::MIN_SIDE_PX
    )]
    TooSmall {
        /// The short side's length, pixels.
        side_px: f64,
    },
    /// A corner lies outside the lens's domain.
    #[error("corner {} at ({:.3}, {:.3}) is outside the lens's domain", corner_name(*corner), pixel.x, pixel.y)]
    OutsideDomain {
        /// Corner index.
        corner: usize,
        /// Its pixel.
        pixel: DVec2,
    },
    /// Three corners lie on one line (one great circle).
    #[error("three corners are collinear (at corner {})", corner_name(*corner))]
    Collinear {
        /// The middle corner of the collinear three.
        corner: usize,
    },
    /// The quad crosses itself or is not convex.
    #[error("the quad is self-intersecting (a bow-tie) or not convex")]
    SelfIntersecting,
    /// The corners run counter-clockwise: the marker's back faces the camera.
    #[error(
        "the quad is mirrored: its corners run counter-clockwise, so the marker's back faces the camera (corners in the AprilTag library's order? `--corner-order apriltag`; `corner_order=\"apriltag\"` in Python)"
    )]
    BackFacing,
    /// The marker is seen edge-on: its plane passes through the camera.
    #[error("the marker is seen edge-on (its plane passes through the camera)")]
    EdgeOn,
    /// The marker size is not positive and finite.
    #[error(
        "the marker size must be positive, got {} x {}",
        crate::Compact(*width),
        crate::Compact(*height)
    )]
    BadMarkerSize {
        /// Width.
        width: f64,
        /// Height.
        height: f64,
    },
    /// A fifth point lies on no side of the quad.
    #[error("the fifth point lies on no side of the quad (nearest side off by {sine:.2e})")]
    FifthPointOffSides {
        /// Sine of its angular distance from the nearest side's great circle.
        sine: f64,
    },
    /// Refinement could not project the pose through the lens.
    #[error("the pose leaves the lens's domain during refinement")]
    RefinementFailed,
}

fn corner_name(index: usize) -> char {
    ['A', 'B', 'C', 'D'].get(index).copied().unwrap_or('?')
}

/// Width (side AB) and height (side DA) of a rectangular marker, in any unit; translations come
/// out in the same unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerSize {
    /// Length of AB and DC.
    pub width: f64,
    /// Length of DA and CB.
    pub height: f64,
}

impl MarkerSize {
    /// A square marker.
    #[must_use]
    pub fn square(side: f64) -> MarkerSize {
        MarkerSize {
            width: side,
            height: side,
        }
    }

    /// Parses "0.1" (square) or "0.2x0.1" (width x height).
    pub fn parse(text: &str) -> Result<MarkerSize, PoseError> {
        let numbers: Vec<f64> = text
            .split(['x', 'X'])
            .map(|p| p.trim().parse().unwrap_or(f64::NAN))
            .collect();
        let size = match numbers.as_slice() {
            [side] => MarkerSize::square(*side),
            [width, height] => MarkerSize {
                width: *width,
                height: *height,
            },
            _ => MarkerSize {
                width: f64::NAN,
                height: f64::NAN,
            },
        };
        size.validate()?;
        Ok(size)
    }

    fn validate(&self) -> Result<(), PoseError> {
        if is_positive_finite(self.width) & is_positive_finite(self.height) {
            Ok(())
        } else {
            Err(PoseError::BadMarkerSize {
                width: self.width,
                height: self.height,
            })
        }
    }

    /// Corners A, B, C, D in the marker frame.
    #[must_use]
    pub fn object_points(&self) -> [DVec3; 4] {
        let (w, h) = (self.width / 2.0, self.height / 2.0);
        [
            DVec3::new(-w, h, 0.0),
            DVec3::new(w, h, 0.0),
            DVec3::new(w, -h, 0.0),
            DVec3::new(-w, -h, 0.0),
        ]
    }
}

/// A rigid pose, marker → camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation; its columns are the marker's x, y, z axes in the camera frame.
    pub rotation: DMat3,
    /// The marker's centre in the camera frame.
    pub translation: DVec3,
}

impl Pose {
    /// OpenCV's rvec: the rotation's axis times its angle (Rodrigues).
    #[must_use]
    pub fn rvec(&self) -> DVec3 {
        let (axis, angle) = DQuat::from_mat3(&self.rotation).normalize().to_axis_angle();
        let angle = if angle > std::f64::consts::PI {
            angle - std::f64::consts::TAU
        } else {
            angle
        };
        axis * angle
    }

    /// The camera's position in the marker frame (origin at the centre): −Rᵀt. The paper's
    /// eq. 9 is the same with the origin at corner D.
    #[must_use]
    pub fn camera_position(&self) -> DVec3 {
        -(self.rotation.transpose() * self.translation)
    }

    /// Angle in degrees between this pose's rotation and `other`'s.
    #[must_use]
    pub fn rotation_angle_to(&self, other: &Pose) -> f64 {
        let relative = DQuat::from_mat3(&(self.rotation.transpose() * other.rotation)).normalize();
        (2.0 * relative.w.abs().min(1.0).acos()).to_degrees()
    }
}

/// How to solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PoseMethod {
    /// The paper's eq. 2–9 as written.
    ClosedForm,
    /// Closed form made principled, then LM on pixel reprojection error, both flips.
    #[default]
    Refined,
}

/// One pose solution with its fit.
#[derive(Clone, Copy, Debug)]
pub struct PoseSolution {
    /// The pose.
    pub pose: Pose,
    /// Root-mean-square reprojection error over the four corners, pixels (NaN where a corner
    /// does not project).
    pub rms_px: f64,
    /// The corners A, B, C, D in the camera frame.
    pub corners_camera: [DVec3; 4],
}

/// A solved quad.
#[derive(Clone, Copy, Debug)]
pub struct PoseEstimate {
    /// The better solution.
    pub best: PoseSolution,
    /// The planar flip, refined (refined method only; `None` where its refinement ends in the
    /// best's minimum: `refine::one_minimum`).
    pub second: Option<PoseSolution>,
    /// Whether the two fit too alike to tell apart: the second's RMS error is within
    /// [`AMBIGUITY_RATIO`] × the best's + [`AMBIGUITY_FLOOR_PX`].
    pub ambiguous: bool,
    /// The vanishing directions X̂ and Ŷ (eq. 2), from which [`PoseEstimate::vanishing_angle_deg`]
    /// and [`PoseEstimate::paper_pose_matrix`] are made when asked.
    pub vanishing_axes: VanishingAxes,
    /// LM iterations of the best solution (0 for the closed form).
    pub iterations: usize,
}

impl PoseEstimate {
    /// Angle between the vanishing directions X̂ and Ŷ, degrees (90 for a perfect rectangle).
    #[must_use]
    pub fn vanishing_angle_deg(&self) -> f64 {
        self.vanishing_axes.angle_deg()
    }

    /// The paper's pose matrix P (rows X̂, Ŷ, Ẑ), from the closed form.
    #[must_use]
    pub fn paper_pose_matrix(&self) -> DMat3 {
        self.vanishing_axes.paper_pose_matrix()
    }
}

/// See [`PoseEstimate::ambiguous`].
pub const AMBIGUITY_RATIO: f64 = 1.5;
/// See [`PoseEstimate::ambiguous`].
pub const AMBIGUITY_FLOOR_PX: f64 = 0.05;
/// Flips whose rotations differ by less than this (degrees) are the same solution.
const SAME_SOLUTION_DEG: f64 = 0.01;

/// Whether rotations `a` and `b` differ by less than [`SAME_SOLUTION_DEG`]: the angle φ of
/// aᵀb has trace(aᵀb) = 1 + 2 cos φ, and trace(aᵀb) = Σᵢⱼ aᵢⱼbᵢⱼ (no trigonometry).
#[inline(always)]
fn same_rotation(a: &DMat3, b: &DMat3) -> bool {
    let trace = a.x_axis.dot(b.x_axis) + a.y_axis.dot(b.y_axis) + a.z_axis.dot(b.z_axis);
    trace > 1.0 + 2.0 * SAME_SOLUTION_DEG.to_radians().cos()
}

/// Solves one quad.
///
/// The solver is compiled twice, as built and for AVX ([`with_avx`]: the same operations, so
/// the same results, in fewer instructions), and runs the AVX build where the CPU has it.
pub fn solve(
    lens: &Lens,
    corners: &[DVec2; 4],
    size: MarkerSize,
    method: PoseMethod,
) -> Result<PoseEstimate, PoseError> {
    with_avx(solve_of, (lens, corners, size, method))
}

/// [`solve_in_order`] with its arguments in one tuple, for [`with_avx`], through the lens's
/// projection, picked once ([`with_projection`]).
#[inline(always)]
fn solve_of(
    (lens, corners, size, method): (&Lens, &[DVec2; 4], MarkerSize, PoseMethod),
) -> Result<PoseEstimate, PoseError> {
    with_projection(
        lens,
        Solve {
            corners,
            size,
            method,
        },
    )
}

/// One quad to solve, to run through a lens's projection.
struct Solve<'a> {
    corners: &'a [DVec2; 4],
    size: MarkerSize,
    method: PoseMethod,
}

impl ThroughProjection for Solve<'_> {
    type Output = Result<PoseEstimate, PoseError>;

    #[inline(always)]
    fn run(self, projection: &impl Projection) -> Self::Output {
        solve_in_order(projection, self.corners, self.size, self.method)
    }
}

/// [`solve`] through `projection`: the checks, the vanishing axes, then the method's pose.
#[inline(always)]
fn solve_in_order(
    projection: &impl Projection,
    corners: &[DVec2; 4],
    size: MarkerSize,
    method: PoseMethod,
) -> Result<PoseEstimate, PoseError> {
    size.validate()?;
    // The projection's raw rays: the checks, the vanishing axes and the closed form need no
    // unit rays (they meet their lengths only as positive factors); the refinement does.
    let quad = checks::spherical_quad_through(projection, corners)?;
    let rays = quad.rays;
    let directions = VanishingDirections::from_side_normals(&rays, &quad.side_normals)?;
    let axes = directions.axes();
    match method {
        PoseMethod::ClosedForm => {
            let rotation = directions.nearest_rotation();
            // The plane's normal is the rotation's z axis, the paper's ‖X̂ × Ŷ‖ (x′ × y′ ∝
            // (X̂ − Ŷ) × (X̂ + Ŷ) = 2 X̂ × Ŷ), but taken as X × Y, before the roots that make the
            // rotation: the rectification, the scale and the translation do not wait for them
            // (the two chains run side by side).
            let (corners_camera, centre) =
                closed_form::placed_corners(&rays, directions.plane_normal(), size.width)?;
            let pose = Pose {
                rotation,
                translation: centre,
            };
            Ok(PoseEstimate {
                best: PoseSolution {
                    pose,
                    rms_px: rms_error(projection, &pose, size, corners),
                    corners_camera,
                },
                second: None,
                ambiguous: false,
                vanishing_axes: axes,
                iterations: 0,
            })
        }
        PoseMethod::Refined => {
            let rays = [
                projection.unit(rays[0]),
                projection.unit(rays[1]),
                projection.unit(rays[2]),
                projection.unit(rays[3]),
            ];
            let rectangle = refine::Rectangle::of(size);
            // Both flips from the tangent plane, each near its own optimum; or the closed form,
            // refined, then its flip. (One call site for each refinement: each is inlined.)
            let (start, other_start) = match tangent_plane::planar_poses_inlined(&rays, size) {
                Some([one, other]) => (one, Some(other)),
                None => (principled_closed_form(&rays, &axes, size)?, None),
            };
            let scratch = &mut refine::Scratch::new();
            let first = refine::refine_through(projection, &rectangle, corners, start, scratch);
            let last = match other_start.or_else(|| first.and_then(|f| flip(&f.pose))) {
                Some(start) => {
                    refine::refine_through(projection, &rectangle, corners, start, scratch)
                }
                None => None,
            };
            // Two starts that converged to one pose, or to one minimum along its flat
            // directions ([`refine::one_minimum`]), are one solution.
            let one = match (&first, &last) {
                (Some(f), Some(l)) => {
                    same_rotation(&f.pose.rotation, &l.pose.rotation)
                        || refine::one_minimum(f, l, scratch)
                }
                _ => false,
            };
            let (better, other) = match (first, last) {
                (Some(a), Some(b)) if b.squared_error < a.squared_error => (b, Some(a)),
                (Some(a), b) => (a, b),
                (None, Some(b)) => (b, None),
                (None, None) => return Err(PoseError::RefinementFailed),
            };
            let best = solution_of(&better, &rectangle);
            let second = match other {
                Some(o) if !one => Some(solution_of(&o, &rectangle)),
                _ => None,
            };
            let ambiguous = second
                .is_some_and(|s| s.rms_px <= AMBIGUITY_RATIO * best.rms_px + AMBIGUITY_FLOOR_PX);
            Ok(PoseEstimate {
                best,
                second,
                ambiguous,
                vanishing_axes: axes,
                iterations: better.iterations,
            })
        }
    }
}

/// A refined pose as a solution: its RMS error and the corners of the marker `rectangle` placed by it.
#[inline(always)]
fn solution_of(refined: &refine::Refined, rectangle: &refine::Rectangle) -> PoseSolution {
    use refine::Corners;
    let pose = &refined.pose;
    let [a, b, c, d] = rectangle.turned(&pose.rotation);
    let t = pose.translation;
    PoseSolution {
        pose: *pose,
        rms_px: (refined.squared_error / 4.0).sqrt(),
        corners_camera: [a + t, b + t, c + t, d + t],
    }
}

/// The closed form made principled: nearest rotation to [X̂ Ŷ], rectification on its normal,
/// scale from all four sides.
pub fn principled_closed_form(
    rays: &[DVec3; 4],
    axes: &VanishingAxes,
    size: MarkerSize,
) -> Result<Pose, PoseError> {
    let rotation = axes.nearest_rotation();
    let on_plane = rectify_to_plane(rays, rotation.z_axis)?;
    let scale = scale_from_all_sides(&on_plane, size.width, size.height);
    Ok(Pose {
        rotation,
        translation: on_plane.iter().sum::<DVec3>() * (scale / 4.0),
    })
}

/// The planar flip of `pose`: its normal reflected about the line of sight to the marker's
/// centre, n′ = 2(n·v)v − n, by the rotation that takes n to n′, about the centre. `None` when
/// the marker faces the camera squarely (the flip is the pose itself).
#[must_use]
pub fn flip(pose: &Pose) -> Option<Pose> {
    let sight = pose.translation.try_normalize()?;
    let normal = pose.rotation.z_axis;
    let reflected = 2.0 * normal.dot(sight) * sight - normal;
    if normal.cross(reflected).length() < 1e-9 {
        return None;
    }
    let turn = DMat3::from_quat(DQuat::from_rotation_arc(normal, reflected.normalize()));
    Some(Pose {
        rotation: turn * pose.rotation,
        translation: pose.translation,
    })
}

/// Root-mean-square reprojection error of `pose` over the four corners of a marker of `size`,
/// pixels (NaN where a corner does not project). The corners (∓w/2, ±h/2, 0) land at t ∓ a ± b
/// with a = (w/2)·x̂ and b = (h/2)·ŷ, the rotation's first two columns: two products, not four.
#[inline(always)]
fn rms_error(
    projection: &impl Projection,
    pose: &Pose,
    size: MarkerSize,
    pixels: &[DVec2; 4],
) -> f64 {
    let across = pose.rotation.x_axis * (size.width / 2.0);
    let up = pose.rotation.y_axis * (size.height / 2.0);
    let centre = pose.translation;
    let corners = [
        centre - across + up,
        centre + across + up,
        centre + across - up,
        centre - across - up,
    ];
    match projection.pixels(&corners) {
        Some(projected) => {
            // Summed as a tree, two additions deep, not three (written out: no closure, which
            // LLVM may leave out of the AVX build).
            let near =
                projected[0].distance_squared(pixels[0]) + projected[1].distance_squared(pixels[1]);
            let far =
                projected[2].distance_squared(pixels[2]) + projected[3].distance_squared(pixels[3]);
            ((near + far) * 0.25).sqrt()
        }
        None => f64::NAN,
    }
}

/// Reorders corners given in any clockwise order so that side AB is the one through `fifth`, a
/// fifth point on the marker's top side (appendix A.1, P5P).
pub fn order_by_fifth_point(
    lens: &Lens,
    corners: &[DVec2; 4],
    fifth: DVec2,
) -> Result<[DVec2; 4], PoseError> {
    let rays = checks::corner_rays(lens, corners)?;
    let point = lens
        .pixel_to_direction(fifth)
        .ok_or(PoseError::OutsideDomain {
            corner: 4,
            pixel: fifth,
        })?;
    let (side, sine) = checks::side_through(&rays, point);
    if sine.is_nan() || sine >= FIFTH_POINT_MAX_SINE {
        return Err(PoseError::FifthPointOffSides { sine });
    }
    Ok(std::array::from_fn(|i| corners[(side + i) % 4]))
}

/// A fifth point farther than this (sine of the angle) from every side's great circle is on none.
pub const FIFTH_POINT_MAX_SINE: f64 = 0.01;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lens::{FovAxis, UniversalLens};

    /// `solve` runs its AVX build where the CPU has AVX ([`with_avx`]); the baseline build
    /// (`solve_of` called directly) gives the same bits, by both methods, error or pose.
    #[test]
    fn the_avx_build_of_the_solver_gives_the_baseline_builds_bits() {
        let size = MarkerSize::square(0.1);
        let mut solved = 0;
        for (k, fov) in [(1.0, 90.0), (0.0, 200.0), (-0.5, 280.0)] {
            let lens = Lens::Universal(
                UniversalLens::from_fov(k, fov, FovAxis::Horizontal, 1024, 1024).unwrap(),
            );
            for n in 0..300u32 {
                // A quad around a point spread over the picture, sides and skew varied, some
                // degenerate (the same errors must come back too).
                let t = f64::from(n);
                let centre = DVec2::new(60.0 + (t * 97.0) % 900.0, 60.0 + (t * 61.0) % 900.0);
                let (a, b) = (10.0 + (t * 7.0) % 50.0, (t * 0.37).sin() * 15.0);
                let corners = [
                    centre + DVec2::new(-a, -a + b),
                    centre + DVec2::new(a + b, -a),
                    centre + DVec2::new(a, a - 0.5 * b),
                    centre + DVec2::new(-a - b, a),
                ];
                for method in [PoseMethod::ClosedForm, PoseMethod::Refined] {
                    let vex = solve(&lens, &corners, size, method);
                    let baseline = solve_of((&lens, &corners, size, method));
                    assert_eq!(format!("{vex:?}"), format!("{baseline:?}"), "{corners:?}");
                    solved += usize::from(vex.is_ok());
                }
            }
        }
        assert!(solved > 1000, "{solved} solved");
    }

    /// The constants `shaders/pose.wgsl` shares with the solver are the solver's.
    #[test]
    fn the_kernel_shares_the_solvers_constants() {
        let kernel = include_str!("../../shaders/pose.wgsl");
        let value = |name: &str| -> f64 {
            let line = kernel
                .lines()
                .find(|l| l.starts_with(&format!("const {name}:")))
                .unwrap_or_else(|| panic!("{name} is not in pose.wgsl"));
            let text = line.split('=').nth(1).unwrap().trim().trim_end_matches(';');
            text.trim_end_matches('u').parse().unwrap()
        };
        for (name, solver) in [
            ("MAX_ITERATIONS", refine::MAX_ITERATIONS as f64),
            ("INITIAL_LAMBDA", refine::INITIAL_LAMBDA),
            ("MAX_DAMPING_TRIES", refine::MAX_DAMPING_TRIES as f64),
            ("AMBIGUITY_RATIO", AMBIGUITY_RATIO),
            ("AMBIGUITY_FLOOR_PX", AMBIGUITY_FLOOR_PX),
            ("SAME_SOLUTION_DEG", SAME_SOLUTION_DEG),
            ("ONE_MINIMUM_MAX_DEG", refine::ONE_MINIMUM_MAX_DEG),
            ("REPEATED_CORNER_PX", checks::REPEATED_CORNER_PX),
            ("MIN_SIDE_PX", checks::MIN_SIDE_PX),
            ("COLLINEAR_SINE", checks::COLLINEAR_SINE),
        ] {
            assert_eq!(value(name), solver, "{name}");
        }
    }
}

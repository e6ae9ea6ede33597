// SPDX-License-Identifier: MIT OR Apache-2.0
//! Levenberg–Marquardt on the reprojection error in pixels, through the lens model: the
//! maximum-likelihood pose for Gaussian pixel noise at any field of view.
//!
//! Parameters: a rotation increment ω applied on the left, R ← Q(ω)·R with Q the rotation of the
//! unit quaternion ‖(ω/2, 1)‖ (the Cayley map, equal to exp(\[ω\]×) to first order and free of
//! trigonometry), and the translation t. R is carried as its matrix: Q(ω) is orthonormal to
//! rounding, so each product moves R from orthonormal by an ulp or so, a few in all over at
//! most [`MAX_ITERATIONS`] steps, with no clean-up and no conversion of the start's matrix to
//! a quaternion (whose case analysis branches on the rotation). For object point Pᵢ the
//! camera-frame point is dᵢ = R·Pᵢ + t, its pixel π(dᵢ), and
//! ∂π/∂(ω, t) = J_π(dᵢ)·[−[R·Pᵢ]× | I]. Each step solves (JᵀJ + λ·diag(JᵀJ))·δ = −Jᵀr; a
//! step that lowers the squared error is kept and λ shrinks, otherwise λ grows. The iteration
//! ends with a last step taken without an evaluation once steps are negligible (see
//! [`STEP_STOP`] and [`PREDICTED_DECREASE_STOP`]).
//!
//! The GPU kernel `shaders/pose.wgsl` runs the same iteration with the same damping constants;
//! if changing them, also change it there. Its stopping rule is its own (f32: it evaluates every
//! step and stops when none lowers the error or a step is below 1e-6).

use glam::{DMat3, DVec2, DVec3};

use super::projection::{Projection, ThroughProjection, with_projection};
use super::symmetric::Symmetric3;
use super::{MarkerSize, Pose};
#[cfg(test)]
use crate::fast::gram::gram_scalar_into;
use crate::fast::gram::{Gram, Rows, gram_into};
use crate::fast::vex::with_avx;
use crate::lens::Lens;

/// Most LM iterations.
pub const MAX_ITERATIONS: usize = 20;
/// Starting damping.
pub const INITIAL_LAMBDA: f64 = 1e-3;
/// Stop when a kept step lowers the squared error by less than this share (f64 only: the f32
/// kernel stops when no step lowers the error).
pub const RELATIVE_DECREASE_STOP: f64 = 1e-10;
/// A step that moves the rotation by less than this (radians) and the translation by less than
/// this share of its length is taken without an evaluation and ends the iteration: the pose is
/// then within about 1e-6 rad (6e-5 degrees, 1e-4 px for a marker filling a tenth of a 90-degree
/// picture) of the optimum, far below what pixel noise moves it. (The f32 kernel evaluates
/// every step and stops at 1e-6, its own precision.)
pub const STEP_STOP: f64 = 1e-5;
/// A near-Gauss–Newton step (damping at most [`INITIAL_LAMBDA`]) whose predicted decrease of
/// the squared error, −δ·Jᵀr, is below this share of the error is taken without an evaluation
/// and ends the iteration. At the optimum the error is about 2σ² for pixel noise σ (8 residuals,
/// 6 parameters), so such a step is at most √(2·1e-3) ≈ 0.045 standard deviations of the pose's
/// noise long (Mahalanobis distance under σ²(JᵀJ)⁻¹), and after it the pose is within 0.1–0.4
/// of that of the optimum (Gauss–Newton's rate here, measured on the pose benchmark's markers:
/// the square root of successive predicted decreases' ratio), about 0.02 σ: it adds 0.04 % to
/// the variance of the pose's error, statistically invisible. That holds for the typical
/// marker, not for every one: where Gauss–Newton converges more slowly than that rate, this
/// stop comes too early. Against an independent optimum
/// (`cargo bench --bench pose_optimum`: 1,500 markers at 0.5 px, pinhole and 280° fisheye) the best pose's
/// corners were p99 0.018–0.024 σ from the optimum's but 0.12–0.26 σ at worst, along flat
/// directions (up to 0.7° and 7° of rotation there). Without noise the error falls towards 0
/// as fast as the prediction, so this never fires and [`STEP_STOP`] ends the iteration.
pub const PREDICTED_DECREASE_STOP: f64 = 1e-3;
/// Damping increases (×10 each) tried per iteration before giving up.
pub const MAX_DAMPING_TRIES: usize = 10;
/// Two refined solutions at most this far apart (degrees) may be one minimum (`one_minimum`);
/// further apart, the linear model of `one_minimum` is not trusted and they are two.
pub const ONE_MINIMUM_MAX_DEG: f64 = 10.0;

/// A refined pose and its squared reprojection error (px²) summed over the corners.
#[derive(Clone, Copy, Debug)]
pub struct Refined {
    /// The pose.
    pub pose: Pose,
    /// Σ |π(R·Pᵢ + t) − pᵢ|² (where the last step was taken without an evaluation, the
    /// Gauss–Newton model's value after it).
    pub squared_error: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Which of the scratch's two systems holds the refinement's last linearisation (JᵀJ at the
    /// pose, or one step before it), until the scratch is used again ([`one_minimum`]).
    last_system: usize,
}

/// The Gauss–Newton system at a pose, as the Gram matrix of [J | r] ([`crate::fast::gram`]),
/// with r the reprojection residuals π(R·Pᵢ + t) − pᵢ (x and y of corners A to D) and J their
/// Jacobian in (ω, t): entry (a, b), a ≤ b < 6, is (JᵀJ)_ab, entry (a, 6) is (Jᵀr)_a and
/// entry (6, 6) is Σ|r|².
#[derive(Clone, Copy)]
struct Normal {
    gram: Gram,
}

impl Normal {
    const EMPTY: Normal = Normal {
        gram: [[0.0; 8]; 7],
    };

    /// Σ|r|², the squared reprojection error.
    #[inline(always)]
    fn error(&self) -> f64 {
        self.gram[6][6]
    }

    /// Jᵀr, the gradient of half the squared error.
    #[inline(always)]
    fn gradient(&self) -> [f64; 6] {
        std::array::from_fn(|a| self.gram[a][6])
    }
}

/// The memory a refinement works in: its two systems and its rows, written whole before each
/// read. One for both refinements of a marker, so that Rust's zeroing of it happens once.
pub(crate) struct Scratch {
    systems: [Normal; 2],
    rows: Rows,
}

impl Scratch {
    /// Zeroed scratch.
    #[inline(always)]
    pub(crate) fn new() -> Self {
        Scratch {
            systems: [Normal::EMPTY, Normal::EMPTY],
            rows: [[0.0; 8]; 8],
        }
    }
}

/// A marker's four corners as the refinement places them: R·Pᵢ for corners A to D.
pub(crate) trait Corners {
    /// The corners turned by `rotation`.
    fn turned(&self, rotation: &DMat3) -> [DVec3; 4];
}

/// Any four corners, each turned by the whole product.
impl Corners for [DVec3; 4] {
    #[inline(always)]
    fn turned(&self, rotation: &DMat3) -> [DVec3; 4] {
        [
            *rotation * self[0],
            *rotation * self[1],
            *rotation * self[2],
            *rotation * self[3],
        ]
    }
}

/// The corners of a `width` × `height` marker in its plane ([`MarkerSize::object_points`]:
/// A (−w, h, 0), B (w, h, 0), C (w, −h, 0), D (−w, −h, 0) for the half sides w and h), turned
/// as ±a ± b with a = w·r₁ and b = h·r₂ (R's first two columns): six products for the four,
/// not 36. The bits of the whole product R·P = r₁·x + r₂·y + r₃·0, whose last term adds a
/// zero, and whose negated terms are the same products negated (a zero's sign aside).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Rectangle {
    half_width: f64,
    half_height: f64,
}

impl Rectangle {
    /// The corners of a marker of `size`.
    pub(crate) fn of(size: MarkerSize) -> Self {
        Rectangle {
            half_width: size.width / 2.0,
            half_height: size.height / 2.0,
        }
    }
}

impl Corners for Rectangle {
    #[inline(always)]
    fn turned(&self, rotation: &DMat3) -> [DVec3; 4] {
        let a = rotation.x_axis * self.half_width;
        let b = rotation.y_axis * self.half_height;
        [b - a, a + b, a - b, -a - b]
    }
}

/// The system at `pose` written into `normal`, or `None` where a corner leaves the lens's
/// domain; `project` is the lens's [`Projection`], `gram` the Gram
/// product ([`gram_into`]; its scalar twin in the tests).
#[inline(always)]
fn linearise(
    project: &impl Projection,
    gram: &impl Fn(&Rows, &mut Gram),
    pose: &Pose,
    object: &impl Corners,
    pixels: &[DVec2; 4],
    rows: &mut Rows,
    normal: &mut Normal,
) -> Option<()> {
    // One row [J | r | 0] a residual, x and y of each corner; JᵀJ, Jᵀr and |r|² are then one
    // Gram product. (The block is built whole, not written into a scratch: no zeroing.)
    let turned = object.turned(&pose.rotation);
    for i in 0..4 {
        let [x, y] = corner_rows(project, turned[i], pose.translation, pixels[i])?;
        rows[2 * i] = x;
        rows[2 * i + 1] = y;
    }
    gram(rows, &mut normal.gram);
    Some(())
}

/// The rows [J | r | 0] of a corner's x and y residuals: its camera-frame point is
/// `turned + translation`, its observed pixel `pixel`. (A function, not a closure: a closure
/// stays out of the AVX build, [`with_avx`].)
#[inline(always)]
fn corner_rows(
    project: &impl Projection,
    turned: DVec3,
    translation: DVec3,
    pixel: DVec2,
) -> Option<[[f64; 8]; 2]> {
    let (projected, [jx, jy]) = project.pixel_with_pose_jacobian(turned, translation)?;
    let r = projected - pixel;
    Some([
        [jx[0], jx[1], jx[2], jx[3], jx[4], jx[5], r.x, 0.0],
        [jy[0], jy[1], jy[2], jy[3], jy[4], jy[5], r.y, 0.0],
    ])
}

/// Refines `start` by LM; `None` if the start itself cannot be projected.
///
/// The projection is chosen once here, not per corner (`projection::with_projection`), and the
/// iteration runs in its AVX build where the CPU has it ([`with_avx`]).
#[must_use]
pub fn refine(
    lens: &Lens,
    object: &[DVec3; 4],
    pixels: &[DVec2; 4],
    start: Pose,
) -> Option<Refined> {
    with_avx(refine_of, (lens, object, pixels, start))
}

/// [`refine`] with its arguments in one tuple, for [`with_avx`].
#[inline(always)]
fn refine_of(
    (lens, object, pixels, start): (&Lens, &[DVec3; 4], &[DVec2; 4], Pose),
) -> Option<Refined> {
    with_projection(
        lens,
        Refinement {
            object,
            pixels,
            start,
        },
    )
}

/// A refinement's inputs, to run through a lens's projection.
struct Refinement<'a> {
    object: &'a [DVec3; 4],
    pixels: &'a [DVec2; 4],
    start: Pose,
}

impl ThroughProjection for Refinement<'_> {
    type Output = Option<Refined>;

    #[inline(always)]
    fn run(self, projection: &impl Projection) -> Option<Refined> {
        refine_through(
            projection,
            self.object,
            self.pixels,
            self.start,
            &mut Scratch::new(),
        )
    }
}

/// [`refine`] through a projection already picked, inlined into the caller (the pose solver,
/// which picks it once for both flips).
#[inline(always)]
pub(crate) fn refine_through(
    projection: &impl Projection,
    object: &impl Corners,
    pixels: &[DVec2; 4],
    start: Pose,
    scratch: &mut Scratch,
) -> Option<Refined> {
    refine_with(projection, &gram_into, object, pixels, start, scratch)
}

/// The pose `step` (ω, δt) moves to from `pose`: R ← Q(ω)·R, t ← t + δt.
#[inline(always)]
fn advance(pose: &Pose, step: &[f64; 6]) -> Pose {
    let omega = DVec3::new(step[0], step[1], step[2]);
    Pose {
        rotation: cayley(omega) * pose.rotation,
        translation: pose.translation + DVec3::new(step[3], step[4], step[5]),
    }
}

/// −δ·Jᵀr: the decrease of the squared error the Gauss–Newton model predicts for step δ.
#[inline(always)]
fn predicted_decrease(step: &[f64; 6], gradient: &[f64; 6]) -> f64 {
    -(0..6).map(|a| step[a] * gradient[a]).sum::<f64>()
}

/// Whether `step` from `pose` ends the iteration, taken without an evaluation: it is tiny
/// ([`STEP_STOP`]), or near Gauss–Newton (damping at most [`INITIAL_LAMBDA`]) and predicted to
/// change the fit by a negligible share of the noise ([`PREDICTED_DECREASE_STOP`]).
#[inline(always)]
fn is_last_step(step: &[f64; 6], pose: &Pose, predicted: f64, lambda: f64, error: f64) -> bool {
    let omega = DVec3::new(step[0], step[1], step[2]);
    let shift = DVec3::new(step[3], step[4], step[5]);
    let tiny = omega.length_squared() < STEP_STOP * STEP_STOP
        && shift.length_squared() < (STEP_STOP * (1.0 + pose.translation.length())).powi(2);
    tiny || (lambda <= INITIAL_LAMBDA && predicted < PREDICTED_DECREASE_STOP * error)
}

/// [`refine_with`] with its arguments in one tuple, for [`with_avx`] (the tests' AVX build of
/// one refinement with a given Gram product).
#[cfg(test)]
#[inline(always)]
fn refine_with_of<P, G>(
    (project, gram, object, pixels, start): (&P, &G, &[DVec3; 4], &[DVec2; 4], Pose),
) -> Option<Refined>
where
    P: Projection,
    G: Fn(&Rows, &mut Gram),
{
    refine_with(project, gram, object, pixels, start, &mut Scratch::new())
}

/// [`refine`] through `project`, the lens's [`Projection`], with
/// `gram` for the normal equations.
#[inline(always)]
fn refine_with(
    project: &impl Projection,
    gram: &impl Fn(&Rows, &mut Gram),
    object: &impl Corners,
    pixels: &[DVec2; 4],
    start: Pose,
    scratch: &mut Scratch,
) -> Option<Refined> {
    let mut pose = start;
    // Two systems, the current one and the candidate's, written in place (no copies), and the
    // rows of each linearisation.
    let Scratch { systems, rows } = scratch;
    let mut current = 0;
    linearise(project, gram, &pose, object, pixels, rows, &mut systems[0])?;
    let mut lambda = INITIAL_LAMBDA;
    let mut iterations = 0;
    let mut final_error = f64::NAN;
    while iterations < MAX_ITERATIONS && systems[current].error() > 0.0 {
        iterations += 1;
        let mut improved = false;
        for _ in 0..MAX_DAMPING_TRIES {
            let (error, gradient) = (systems[current].error(), systems[current].gradient());
            let Some(step) = damped_step(&systems[current].gram, lambda, &gradient) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = advance(&pose, &step);
            let predicted = predicted_decrease(&step, &gradient);
            // Converged: the step is taken without an evaluation, and is the last. Under noise
            // Gauss–Newton converges linearly (about tenfold a step), so the pose is then within
            // a tenth of that step of the optimum; without noise it converges quadratically, and
            // this last step lands on it.
            if is_last_step(&step, &pose, predicted, lambda, error) {
                pose = candidate;
                // The Gauss–Newton model's error after the step, |r + Jδ|² = |r|² + δ·Jᵀr
                // (exact to second order in δ, which is negligible here).
                final_error = (error - predicted.max(0.0)).max(0.0);
                break;
            }
            let next = 1 - current;
            let trial = &mut systems[next];
            if linearise(project, gram, &candidate, object, pixels, rows, trial).is_none()
                || trial.error().is_nan()
                || trial.error() >= error
            {
                lambda *= 10.0;
                continue;
            }
            let decrease = (error - trial.error()) / error;
            pose = candidate;
            current = next;
            lambda = (lambda * 0.1).max(1e-12);
            improved = decrease > RELATIVE_DECREASE_STOP;
            break;
        }
        if !improved {
            break;
        }
    }
    // A loop left by a stopping rule has `pose` one step past the last evaluation; its error is
    // then the model's. Otherwise it is the last evaluation's.
    if final_error.is_nan() {
        final_error = systems[current].error();
    }
    Some(Refined {
        pose,
        squared_error: final_error,
        iterations,
        last_system: current,
    })
}

/// Whether two refinements of one marker ended in one minimum, reached twice: `first`, refined
/// before `last`, lies within `last`'s noise ellipsoid, d² = Δᵀ·JᵀJ·Δ at most the smaller of
/// their squared errors, with JᵀJ the Gauss–Newton matrix of `last`'s last linearisation (still
/// in `scratch`: no evaluation) and Δ = (ω, δt) the increment that takes `last` to `first`
/// (Q(ω)·R_l = R_f, t_l + δt = t_f; ω from the skew part of R_f·R_lᵀ, sin φ times the axis, φ
/// at most [`ONE_MINIMUM_MAX_DEG`]).
///
/// d² is, to first order, the squared pixel distance between the two poses' corners. The two
/// flips' refinements end in one minimum for about a twentieth of noisy markers, each stopped
/// where its remaining step is negligible against the noise ([`PREDICTED_DECREASE_STOP`]), so
/// they end apart along the minimum's flat directions: 0.01-3.4° of rotation for the pose
/// benchmark's markers at 0.5 px, d² at most a fifth of the error. A second minimum inside the
/// ellipsoid (the error at the optimum is about 2σ² for pixel noise σ, so d ≤ √2·σ) is one the
/// data cannot tell from the first either.
#[inline(always)]
pub(crate) fn one_minimum(first: &Refined, last: &Refined, scratch: &Scratch) -> bool {
    let (f, l) = (&first.pose, &last.pose);
    // trace(R_f·R_lᵀ) = 1 + 2 cos φ.
    let trace = f.rotation.x_axis.dot(l.rotation.x_axis)
        + f.rotation.y_axis.dot(l.rotation.y_axis)
        + f.rotation.z_axis.dot(l.rotation.z_axis);
    if !(trace > 1.0 + 2.0 * ONE_MINIMUM_MAX_DEG.to_radians().cos()) {
        return false;
    }
    // Q = R_f·R_lᵀ; its skew part (Q − Qᵀ)/2 is [sin φ · axis]×.
    let q = f.rotation * l.rotation.transpose();
    let omega = DVec3::new(
        q.y_axis.z - q.z_axis.y,
        q.z_axis.x - q.x_axis.z,
        q.x_axis.y - q.y_axis.x,
    ) * 0.5;
    let shift = f.translation - l.translation;
    let delta = [omega.x, omega.y, omega.z, shift.x, shift.y, shift.z];
    let a = &scratch.systems[last.last_system].gram;
    let mut d2 = 0.0;
    for i in 0..6 {
        d2 += a[i][i] * delta[i] * delta[i];
        for j in i + 1..6 {
            d2 += 2.0 * a[i][j] * delta[i] * delta[j];
        }
    }
    d2 <= first.squared_error.min(last.squared_error)
}

/// The rotation increment of step ω: the rotation of the quaternion q = (h, 1), h = ω/2, the
/// Cayley transform Q = I + (2/(1 + |h|²))·(\[h\]× + \[h\]×²). Written as the unit quaternion's
/// matrix with its doubled entries 2·qᵢ taken as s·qᵢ, s = 2/|q|²: the rotation of ‖q‖ without
/// the root and the division that normalise it.
#[inline(always)]
fn cayley(omega: DVec3) -> DMat3 {
    let h = omega * 0.5;
    let s = 2.0 / (1.0 + h.length_squared());
    let (x2, y2, z2) = (h.x * s, h.y * s, h.z * s);
    let (xx, xy, xz) = (h.x * x2, h.x * y2, h.x * z2);
    let (yy, yz, zz) = (h.y * y2, h.y * z2, h.z * z2);
    // w = 1: w·2qᵢ is s·qᵢ itself.
    DMat3::from_cols(
        DVec3::new(1.0 - (yy + zz), xy + z2, xz - y2),
        DVec3::new(xy - z2, 1.0 - (xx + zz), yz + x2),
        DVec3::new(xz + y2, yz - x2, 1.0 - (xx + yy)),
    )
}

/// The step δ = −(A + λ·diag(A))⁻¹·g for A = JᵀJ (`a`: the Gram matrix, read at i ≤ j; the damped
/// diagonal entries at least λ·1e-12) and gradient g = Jᵀr, by the Schur complement of the
/// translation block, as `shaders/pose.wgsl` solves it: with the damped
/// A = [[A_ωω, C], [Cᵀ, A_tt]] (C = A_ωt) and K = C·A_tt⁻¹, the complement S = A_ωω − K·Cᵀ
/// gives δω = S⁻¹(b_ω − K·b_t) and δt = A_tt⁻¹(b_t − Cᵀ·δω) with b = −g. A_tt, S and their
/// inverses are symmetric, so each is formed from its six distinct entries ([`Symmetric3`]): two
/// inverses by their adjugates, two divisions in all. The damped matrix is positive definite
/// exactly when A_tt and S are, which [`Symmetric3::inverse_spd`] checks by their leading
/// minors: `None` otherwise (NaN included).
#[inline(always)]
fn damped_step(a: &Gram, lambda: f64, gradient: &[f64; 6]) -> Option<[f64; 6]> {
    let damped = |i: usize| {
        let entry = a[i][i];
        entry + lambda * entry.max(1e-12)
    };
    let translation = Symmetric3 {
        xx: damped(3),
        xy: a[3][4],
        xz: a[3][5],
        yy: damped(4),
        yz: a[4][5],
        zz: damped(5),
    };
    let translation_inverse = translation.inverse_spd()?;
    // C's rows, one a rotation parameter; K's rows are A_tt⁻¹ times them (A_tt⁻¹ is symmetric).
    // Written out: an array's `map` runs its closure out of line, in the baseline build.
    let coupling = [
        DVec3::new(a[0][3], a[0][4], a[0][5]),
        DVec3::new(a[1][3], a[1][4], a[1][5]),
        DVec3::new(a[2][3], a[2][4], a[2][5]),
    ];
    let k = [
        translation_inverse.mul_vec(coupling[0]),
        translation_inverse.mul_vec(coupling[1]),
        translation_inverse.mul_vec(coupling[2]),
    ];
    let schur = Symmetric3 {
        xx: damped(0) - k[0].dot(coupling[0]),
        xy: a[0][1] - k[0].dot(coupling[1]),
        xz: a[0][2] - k[0].dot(coupling[2]),
        yy: damped(1) - k[1].dot(coupling[1]),
        yz: a[1][2] - k[1].dot(coupling[2]),
        zz: damped(2) - k[2].dot(coupling[2]),
    };
    let b_w = -DVec3::new(gradient[0], gradient[1], gradient[2]);
    let b_t = -DVec3::new(gradient[3], gradient[4], gradient[5]);
    let reduced = b_w - DVec3::new(k[0].dot(b_t), k[1].dot(b_t), k[2].dot(b_t));
    let dw = schur.inverse_spd()?.mul_vec(reduced);
    let coupled = coupling[0] * dw.x + coupling[1] * dw.y + coupling[2] * dw.z;
    let dt = translation_inverse.mul_vec(b_t - coupled);
    Some([dw.x, dw.y, dw.z, dt.x, dt.y, dt.z])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lens::{FovAxis, UniversalLens};
    use crate::pose::{MarkerSize, tangent_plane};

    /// A marker `distance` along the unit ray `sight`, facing the camera tilted by `tilt`
    /// radians, rolled by a direction drawn from `t`.
    fn marker_pose(sight: DVec3, tilt: f64, t: f64, distance: f64) -> Pose {
        let z = DMat3::from_axis_angle(sight.any_orthonormal_vector(), tilt) * -sight;
        let x = z
            .cross(DVec3::new((t * 0.71).sin(), (t * 0.53).cos(), 0.3))
            .normalize();
        Pose {
            rotation: DMat3::from_cols(x, z.cross(x), z),
            translation: sight * distance,
        }
    }

    /// A refinement's every bit: rotation, translation, error, iterations.
    fn bits(refined: &Option<Refined>) -> Option<(Vec<u64>, usize)> {
        refined.map(|r| {
            let mut all: Vec<u64> = r.pose.rotation.to_cols_array().map(f64::to_bits).to_vec();
            all.extend(r.pose.translation.to_array().map(f64::to_bits));
            all.push(r.squared_error.to_bits());
            (all, r.iterations)
        })
    }

    /// The fused (AVX2/FMA) and the scalar Gram products give the same refined poses: both
    /// sums are exact to a few units in the last place, so the iterations differ only where a
    /// stopping test falls on the other side of its threshold, within the stopping tolerance.
    /// The AVX build of the whole iteration ([`with_avx`]) gives the baseline build's bits.
    #[test]
    fn the_fused_and_the_scalar_gram_product_refine_to_the_same_pose() {
        let size = MarkerSize::square(0.1);
        let object = size.object_points();
        // Largest difference of a rotation entry, of a translation (m), of the RMS error (px).
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        let mut compared = 0;
        for (k, fov) in [(1.0, 90.0), (0.0, 200.0), (-0.5, 280.0)] {
            let lens = UniversalLens::from_fov(k, fov, FovAxis::Horizontal, 1024, 1024).unwrap();
            let project = &lens;
            for n in 0..400u32 {
                // A marker 0.3-1.3 m along a ray spread over the picture, tilted and rolled,
                // its corners moved by a deterministic ±0.5 px pattern.
                let t = f64::from(n);
                let pixel = DVec2::new(80.0 + (t * 97.0) % 864.0, 80.0 + (t * 61.0) % 864.0);
                let Some(sight) = lens.pixel_to_direction(pixel) else {
                    continue;
                };
                let truth = marker_pose(sight, (t * 0.37) % 1.0, t, 0.3 + (t * 0.29) % 1.0);
                let Some(corners) = object
                    .iter()
                    .map(|p| lens.direction_to_pixel(truth.rotation * *p + truth.translation))
                    .collect::<Option<Vec<_>>>()
                else {
                    continue;
                };
                let pixels: [DVec2; 4] = std::array::from_fn(|i| {
                    let j = f64::from(n) * 4.0 + i as f64;
                    corners[i] + 0.5 * DVec2::new((j * 1.3).sin(), (j * 2.1).cos())
                });
                let Some(rays) = pixels
                    .iter()
                    .map(|p| lens.pixel_to_direction(*p))
                    .collect::<Option<Vec<_>>>()
                else {
                    continue;
                };
                let Some(starts) =
                    tangent_plane::planar_poses(&[rays[0], rays[1], rays[2], rays[3]], size)
                else {
                    continue;
                };
                for start in starts {
                    let fused = refine_with(
                        project,
                        &gram_into,
                        &object,
                        &pixels,
                        start,
                        &mut Scratch::new(),
                    );
                    let scalar = refine_with(
                        project,
                        &gram_scalar_into,
                        &object,
                        &pixels,
                        start,
                        &mut Scratch::new(),
                    );
                    // The AVX build of the iteration runs the same operations: the same bits.
                    let vex = with_avx(
                        refine_with_of,
                        (project, &gram_into, &object, &pixels, start),
                    );
                    assert_eq!(bits(&fused), bits(&vex), "AVX build against the baseline");
                    let (Some(fused), Some(scalar)) = (fused, scalar) else {
                        assert!(fused.is_none() && scalar.is_none());
                        continue;
                    };
                    let entries = (fused.pose.rotation - scalar.pose.rotation).to_cols_array();
                    worst.0 = entries.iter().fold(worst.0, |w, e| w.max(e.abs()));
                    worst.1 = worst
                        .1
                        .max((fused.pose.translation - scalar.pose.translation).length());
                    worst.2 = worst
                        .2
                        .max((fused.squared_error.sqrt() - scalar.squared_error.sqrt()).abs());
                    compared += 1;
                }
            }
        }
        eprintln!(
            "fused against scalar, {compared} refinements: rotation entries {:.1e}, translation {:.1e} m, error {:.1e} px",
            worst.0, worst.1, worst.2
        );
        assert!(compared > 1500, "{compared} refinements compared");
        // 1e-9 of a rotation entry is 6e-8 degrees; 1e-9 m is a nanometre.
        assert!(
            worst.0 < 1e-9 && worst.1 < 1e-9 && worst.2 < 1e-9,
            "{worst:?}"
        );
    }

    /// A rectangle's corners turned as ±a ± b are the whole products R·P of its corners
    /// (compared with `==`, which takes −0 for +0), for rotations of every kind.
    #[test]
    fn a_rectangles_turned_corners_are_the_whole_products() {
        for (n, size) in [
            MarkerSize::square(0.1),
            MarkerSize {
                width: 0.3,
                height: 0.07,
            },
        ]
        .into_iter()
        .enumerate()
        {
            let object = size.object_points();
            for m in 0..500u32 {
                let t = f64::from(m) + 1000.0 * n as f64;
                let axis = DVec3::new((t * 0.7).sin(), (t * 1.3).cos(), (t * 0.3).sin() + 0.1);
                let rotation = DMat3::from_axis_angle(axis.normalize(), t * 0.37);
                let rotation = if m % 50 == 0 {
                    DMat3::IDENTITY
                } else {
                    rotation
                };
                assert_eq!(
                    Rectangle::of(size).turned(&rotation),
                    object.turned(&rotation),
                    "{rotation:?}"
                );
            }
        }
    }

    /// R is carried as a matrix, turned by Q(ω) each kept step: from starts far from the
    /// optimum (a turn of 0.3 rad and a tenth of the distance off), refinements of many steps
    /// end orthonormal to a few ulp, and at the truth where there is no noise.
    #[test]
    fn the_rotation_stays_orthonormal_over_many_steps() {
        let size = MarkerSize::square(0.1);
        let object = size.object_points();
        let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 1024, 1024).unwrap();
        let (mut long, mut worst) = (0, 0.0f64);
        for n in 0..200u32 {
            let t = f64::from(n);
            let sight = DVec3::new((t * 0.3).sin() * 0.8, (t * 0.7).cos() * 0.5, 0.6).normalize();
            let truth = marker_pose(sight, 0.5 * (t * 0.37).sin(), t, 0.4 + (t * 0.29) % 1.0);
            let pixels: [DVec2; 4] = std::array::from_fn(|i| {
                lens.direction_to_pixel(truth.rotation * object[i] + truth.translation)
                    .unwrap()
            });
            let axis = DVec3::new((t * 1.1).cos(), (t * 0.9).sin(), 0.5).normalize();
            let start = Pose {
                rotation: DMat3::from_axis_angle(axis, 0.3) * truth.rotation,
                translation: truth.translation * 1.1,
            };
            let refined = refine(&Lens::Universal(lens), &object, &pixels, start).unwrap();
            let r = refined.pose.rotation;
            let off = (r.transpose() * r - DMat3::IDENTITY).to_cols_array();
            worst = off.iter().fold(worst, |w, e| w.max(e.abs()));
            long += usize::from(refined.iterations >= 4);
            assert!(
                refined.pose.rotation_angle_to(&truth) < 1e-6,
                "{n}: {refined:?}"
            );
            assert!((refined.pose.translation - truth.translation).length() < 1e-9);
        }
        assert!(long > 100, "{long} refinements of 4 steps or more");
        assert!(worst < 1e-14, "{worst:e} from orthonormal");
    }
}

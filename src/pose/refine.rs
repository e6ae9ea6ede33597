// SPDX-License-Identifier: MIT OR Apache-2.0
//! Levenberg–Marquardt on the reprojection error in pixels, through the lens model: the
//! maximum-likelihood pose for Gaussian pixel noise at any field of view.
//!
//! Parameters: a rotation increment ω applied on the left, R ← Q(ω)·R with Q the rotation of the
//! unit quaternion ‖(ω/2, 1)‖ (the Cayley map, equal to exp([ω]×) to first order and free of
//! trigonometry), and the translation t. For object point Pᵢ the camera-frame point is dᵢ = R·Pᵢ + t, its pixel π(dᵢ), and
//! ∂π/∂(ω, t) = J_π(dᵢ)·[−[R·Pᵢ]× | I]. Each step solves (JᵀJ + λ·diag(JᵀJ))·δ = −Jᵀr; a
//! step that lowers the squared error is kept and λ shrinks, otherwise λ grows. The iteration
//! ends with a last step taken without an evaluation once steps are negligible (see
//! [`STEP_STOP`] and [`PREDICTED_DECREASE_STOP`]).
//!
//! The GPU kernel `shaders/pose.wgsl` runs the same iteration with the same damping constants;
//! if changing them, also change it there. Its stopping rule is its own (f32: it evaluates every
//! step and stops when none lowers the error or a step is below 1e-6).

#![expect(
    clippy::needless_range_loop,
    reason = "keeps the loops comparable with shaders/pose.wgsl"
)]

use glam::{DMat3, DQuat, DVec2, DVec3};

use super::Pose;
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
/// the square root of successive predicted decreases' ratio), at most about 0.02 σ: it adds
/// 0.04 % to the variance of the pose's error, statistically invisible. Without noise the
/// error falls towards 0 as fast as the prediction, so this never fires and [`STEP_STOP`] ends
/// the iteration.
pub const PREDICTED_DECREASE_STOP: f64 = 1e-3;
/// Damping increases (×10 each) tried per iteration before giving up.
pub const MAX_DAMPING_TRIES: usize = 10;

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
}

/// The Gauss–Newton system at a pose: JᵀJ (upper triangle, row by row), Jᵀr and Σ|r|², with r
/// the reprojection residuals π(R·Pᵢ + t) − pᵢ and J their Jacobian in (ω, t), accumulated corner
/// by corner (no 8 × 6 Jacobian is stored).
#[derive(Clone, Copy)]
struct Normal {
    jtj: [f64; 21],
    jtr: [f64; 6],
    error: f64,
}

/// Index of entry (a, b), a ≤ b, of the packed upper triangle.
const fn packed(a: usize, b: usize) -> usize {
    a * 6 - a * (a + 1) / 2 + b
}

/// The packed upper triangle's entries (a, b), in order: a fixed-length loop the compiler
/// unrolls.
const UPPER_TRIANGLE: [(usize, usize); 21] = {
    let mut pairs = [(0, 0); 21];
    let mut a = 0;
    while a < 6 {
        let mut b = a;
        while b < 6 {
            pairs[packed(a, b)] = (a, b);
            b += 1;
        }
        a += 1;
    }
    pairs
};

/// The system at `pose`, or `None` where a corner leaves the lens's domain.
fn linearise(lens: &Lens, pose: &Pose, object: &[DVec3; 4], pixels: &[DVec2; 4]) -> Option<Normal> {
    let mut normal = Normal {
        jtj: [0.0; 21],
        jtr: [0.0; 6],
        error: 0.0,
    };
    for i in 0..4 {
        let rotated = pose.rotation * object[i];
        let (pixel, jp) = lens.direction_to_pixel_with_jacobian(rotated + pose.translation)?;
        let r = pixel - pixels[i];
        normal.error += r.length_squared();
        for (row, residual) in [(0, r.x), (1, r.y)] {
            // ∂π/∂ω = J_π · (−[R·P]×), i.e. row · (−[R·P]×) = (R·P) × row.
            let dw = rotated.cross(jp[row]);
            let j = [dw.x, dw.y, dw.z, jp[row].x, jp[row].y, jp[row].z];
            for a in 0..6 {
                normal.jtr[a] += j[a] * residual;
            }
            for (entry, &(a, b)) in normal.jtj.iter_mut().zip(&UPPER_TRIANGLE) {
                *entry += j[a] * j[b];
            }
        }
    }
    Some(normal)
}

/// Refines `start` by LM; `None` if the start itself cannot be projected.
#[must_use]
pub fn refine(
    lens: &Lens,
    object: &[DVec3; 4],
    pixels: &[DVec2; 4],
    start: Pose,
) -> Option<Refined> {
    let mut pose = start;
    let mut system = linearise(lens, &pose, object, pixels)?;
    let mut lambda = INITIAL_LAMBDA;
    let mut iterations = 0;
    let mut final_error = f64::NAN;
    while iterations < MAX_ITERATIONS && system.error > 0.0 {
        iterations += 1;
        let mut improved = false;
        for _ in 0..MAX_DAMPING_TRIES {
            let mut damped = system.jtj;
            for a in 0..6 {
                damped[packed(a, a)] += lambda * system.jtj[packed(a, a)].max(1e-12);
            }
            let Some(step) = solve6(&damped, system.jtr.map(|g| -g)) else {
                lambda *= 10.0;
                continue;
            };
            let omega = DVec3::new(step[0], step[1], step[2]);
            let shift = DVec3::new(step[3], step[4], step[5]);
            let candidate = Pose {
                rotation: DMat3::from_quat(cayley(omega)) * pose.rotation,
                translation: pose.translation + shift,
            };
            // Converged: a step this small ([`STEP_STOP`]), or one that would change the fit
            // by a negligible share of the noise ([`PREDICTED_DECREASE_STOP`]), is taken without
            // an evaluation, and is the last. Under noise Gauss–Newton converges linearly (about
            // tenfold a step), so the pose is then within a tenth of that step of the optimum;
            // without noise it converges quadratically, and this last step lands on it.
            let tiny = omega.length_squared() < STEP_STOP * STEP_STOP
                && shift.length_squared() < (STEP_STOP * (1.0 + pose.translation.length())).powi(2);
            let predicted: f64 = -(0..6).map(|a| step[a] * system.jtr[a]).sum::<f64>();
            let negligible =
                lambda <= INITIAL_LAMBDA && predicted < PREDICTED_DECREASE_STOP * system.error;
            if tiny || negligible {
                pose = candidate;
                // The Gauss–Newton model's error after the step, |r + Jδ|² = |r|² + δ·Jᵀr
                // (exact to second order in δ, which is negligible here).
                final_error = (system.error - predicted.max(0.0)).max(0.0);
                break;
            }
            match linearise(lens, &candidate, object, pixels) {
                Some(next) if next.error < system.error => {
                    let decrease = (system.error - next.error) / system.error;
                    pose = candidate;
                    system = next;
                    lambda = (lambda * 0.1).max(1e-12);
                    improved = decrease > RELATIVE_DECREASE_STOP;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    // A loop left by a stopping rule has `pose` one step past the last evaluation; its error is
    // then the model's. Otherwise it is the last evaluation's.
    if final_error.is_nan() {
        final_error = system.error;
    }
    Some(Refined {
        pose: Pose {
            rotation: orthonormalize(pose.rotation),
            translation: pose.translation,
        },
        squared_error: final_error,
        iterations,
    })
}

/// The rotation increment of step ω: the unit quaternion ‖(ω/2, 1)‖.
fn cayley(omega: DVec3) -> DQuat {
    let half = omega * 0.5;
    DQuat::from_xyzw(half.x, half.y, half.z, 1.0).normalize()
}

/// Removes the rounding drift of repeated rotation products.
fn orthonormalize(r: DMat3) -> DMat3 {
    DMat3::from_quat(DQuat::from_mat3(&r).normalize())
}

/// Solves the symmetric positive-definite 6×6 system a·x = b (a as its packed upper triangle)
/// by the Schur complement of its translation block, as `shaders/pose.wgsl` does: with
/// a = [[A_ωω, A_ωt], [A_ωtᵀ, A_tt]] and K = A_ωt·A_tt⁻¹, the complement S = A_ωω − K·A_ωtᵀ gives
/// δω = S⁻¹(b_ω − K·b_t) and δt = A_tt⁻¹(b_t − A_ωtᵀ·δω). Two 3×3 inverses by their adjugates,
/// two divisions in all. a is positive definite exactly when A_tt and S are, which
/// [`inverse_spd3`] checks by their leading minors; `None` otherwise (NaN included).
fn solve6(a: &[f64; 21], b: [f64; 6]) -> Option<[f64; 6]> {
    let entry = |i: usize, j: usize| a[packed(i.min(j), i.max(j))];
    let block = |rows: usize, cols: usize| {
        DMat3::from_cols_array_2d(&std::array::from_fn(|c| {
            std::array::from_fn(|r| entry(rows + r, cols + c))
        }))
    };
    let (ww, wt, tt) = (block(0, 0), block(0, 3), block(3, 3));
    let b_w = DVec3::new(b[0], b[1], b[2]);
    let b_t = DVec3::new(b[3], b[4], b[5]);
    let tt_inverse = inverse_spd3(&tt)?;
    let k = wt * tt_inverse;
    let schur = ww - k * wt.transpose();
    let dw = inverse_spd3(&schur)? * (b_w - k * b_t);
    let dt = tt_inverse * (b_t - wt.transpose() * dw);
    Some([dw.x, dw.y, dw.z, dt.x, dt.y, dt.z])
}

/// The inverse of a symmetric 3×3 matrix by its adjugate, `None` unless it is positive definite
/// (every leading minor above 0, as Cholesky would require).
pub(crate) fn inverse_spd3(m: &DMat3) -> Option<DMat3> {
    let (c0, c1, c2) = (
        m.y_axis.cross(m.z_axis),
        m.z_axis.cross(m.x_axis),
        m.x_axis.cross(m.y_axis),
    );
    let det = m.x_axis.dot(c0);
    let minor2 = m.x_axis.x * m.y_axis.y - m.y_axis.x * m.x_axis.y;
    if !(m.x_axis.x > 0.0 && minor2 > 0.0 && det > 0.0) {
        return None;
    }
    // The adjugate's rows are c0, c1, c2; m is symmetric, so its columns are too.
    Some(DMat3::from_cols(c0, c1, c2) * (1.0 / det))
}

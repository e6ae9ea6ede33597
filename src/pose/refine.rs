// SPDX-License-Identifier: MIT OR Apache-2.0
//! Levenberg–Marquardt on the reprojection error in pixels, through the lens model: the
//! maximum-likelihood pose for Gaussian pixel noise at any field of view.
//!
//! Parameters: a rotation increment ω applied on the left, R ← Q(ω)·R with Q the rotation of the
//! unit quaternion ‖(ω/2, 1)‖ (the Cayley map, equal to exp([ω]×) to first order and free of
//! trigonometry), and the translation t. For object point Pᵢ the camera-frame point is dᵢ = R·Pᵢ + t, its pixel π(dᵢ), and
//! ∂π/∂(ω, t) = J_π(dᵢ)·[−[R·Pᵢ]× | I]. Each step solves (JᵀJ + λ·diag(JᵀJ))·δ = −Jᵀr; a
//! step that lowers the squared error is kept and λ shrinks, otherwise λ grows.
//!
//! The GPU kernel `shaders/pose.wgsl` runs the same iteration with the same constants; if
//! changing them, also change it there.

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
/// Stop when a kept step moves the rotation by less than this (radians) and the translation by
/// less than this share of its length: converged to f64 precision, so further steps would only
/// fail and cost evaluations.
pub const STEP_STOP: f64 = 1e-8;
/// Damping increases (×10 each) tried per iteration before giving up.
pub const MAX_DAMPING_TRIES: usize = 10;

/// A refined pose and its squared reprojection error (px²) summed over the corners.
#[derive(Clone, Copy, Debug)]
pub struct Refined {
    /// The pose.
    pub pose: Pose,
    /// Σ |π(R·Pᵢ + t) − pᵢ|².
    pub squared_error: f64,
    /// Iterations run.
    pub iterations: usize,
}

/// Residuals per corner and their 2×6 Jacobians (rows x, y; columns ω, t).
type Linearisation = ([DVec2; 4], [[[f64; 6]; 2]; 4]);

/// Reprojection residuals π(R·Pᵢ + t) − pᵢ and their Jacobians, or `None` where a point leaves
/// the lens's domain.
fn residuals(
    lens: &Lens,
    pose: &Pose,
    object: &[DVec3; 4],
    pixels: &[DVec2; 4],
) -> Option<Linearisation> {
    let mut r = [DVec2::ZERO; 4];
    let mut jac = [[[0.0; 6]; 2]; 4];
    for i in 0..4 {
        let rotated = pose.rotation * object[i];
        let point = rotated + pose.translation;
        let (pixel, jp) = lens.direction_to_pixel_with_jacobian(point)?;
        r[i] = pixel - pixels[i];
        for row in 0..2 {
            // ∂π/∂ω = J_π · (−[R·P]×), i.e. row · (−[R·P]×) = (R·P) × row.
            let dw = rotated.cross(jp[row]);
            jac[i][row] = [dw.x, dw.y, dw.z, jp[row].x, jp[row].y, jp[row].z];
        }
    }
    Some((r, jac))
}

fn squared_error(r: &[DVec2; 4]) -> f64 {
    r.iter().map(|v| v.length_squared()).sum()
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
    let (mut r, mut jac) = residuals(lens, &pose, object, pixels)?;
    let mut error = squared_error(&r);
    let mut lambda = INITIAL_LAMBDA;
    let mut iterations = 0;
    while iterations < MAX_ITERATIONS && error > 0.0 {
        iterations += 1;
        let mut normal = [[0.0; 6]; 6];
        let mut gradient = [0.0; 6];
        for i in 0..4 {
            for row in 0..2 {
                let j = &jac[i][row];
                let residual = if row == 0 { r[i].x } else { r[i].y };
                for a in 0..6 {
                    gradient[a] += j[a] * residual;
                    for b in a..6 {
                        normal[a][b] += j[a] * j[b];
                    }
                }
            }
        }
        for a in 0..6 {
            for b in 0..a {
                normal[a][b] = normal[b][a];
            }
        }
        let mut improved = false;
        for _ in 0..MAX_DAMPING_TRIES {
            let mut damped = normal;
            for (a, row) in damped.iter_mut().enumerate() {
                row[a] += lambda * normal[a][a].max(1e-12);
            }
            let Some(step) = solve6(damped, gradient.map(|g| -g)) else {
                lambda *= 10.0;
                continue;
            };
            let omega = DVec3::new(step[0], step[1], step[2]);
            let shift = DVec3::new(step[3], step[4], step[5]);
            let candidate = Pose {
                rotation: DMat3::from_quat(cayley(omega)) * pose.rotation,
                translation: pose.translation + shift,
            };
            let tiny_step = omega.length() < STEP_STOP
                && shift.length() < STEP_STOP * (1.0 + pose.translation.length());
            match residuals(lens, &candidate, object, pixels) {
                Some((r2, jac2)) if squared_error(&r2) < error => {
                    let new_error = squared_error(&r2);
                    let decrease = (error - new_error) / error;
                    pose = candidate;
                    r = r2;
                    jac = jac2;
                    error = new_error;
                    lambda = (lambda * 0.1).max(1e-12);
                    improved = decrease > RELATIVE_DECREASE_STOP && !tiny_step;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    Some(Refined {
        pose: Pose {
            rotation: orthonormalize(pose.rotation),
            translation: pose.translation,
        },
        squared_error: error,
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

/// Solves the symmetric positive-definite 6×6 system a·x = b by Cholesky; `None` if it is not
/// positive definite.
fn solve6(a: [[f64; 6]; 6], b: [f64; 6]) -> Option<[f64; 6]> {
    let mut l = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let mut sum = a[i][j];
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                if sum.is_nan() || sum <= 0.0 {
                    return None;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    let mut y = [0.0; 6];
    for i in 0..6 {
        let mut sum = b[i];
        for k in 0..i {
            sum -= l[i][k] * y[k];
        }
        y[i] = sum / l[i][i];
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        let mut sum = y[i];
        for k in i + 1..6 {
            sum -= l[k][i] * x[k];
        }
        x[i] = sum / l[i][i];
    }
    Some(x)
}

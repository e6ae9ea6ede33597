// SPDX-License-Identifier: MIT OR Apache-2.0
//! Kannala–Brandt with four coefficients: OpenCV fisheye, Kalibr `equidistant`, Basalt `kb4`,
//! ROS `equidistant`, Gyroflow `opencv_fisheye`.
//!
//! θ = atan2(√(X² + Y²), Z) (beyond 90° where the lens reaches; OpenCV's atan(r) is the same for
//! Z > 0), θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸), m = θ_d · (X, Y)/√(X² + Y²).
//! Domain: θ up to the first angle where dθ_d/dθ ≤ 0, at most π (many real fits turn over inside
//! the frame's corners; those pixels have no ray). Inverse: θ from θ_d = |m| by safeguarded
//! Newton on that monotone branch.
//!
//! Mirrored in WGSL by `shaders/shared/kb4_lens.wgsl`; if changing one, also change the other.

use std::f64::consts::PI;

use glam::{DVec2, DVec3};

/// Samples of [0, π] searched for the turning point before bisection.
const DOMAIN_SEARCH_STEPS: usize = 4096;

/// A Kannala–Brandt distortion and its domain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kb4 {
    /// k1 k2 k3 k4.
    pub k: [f64; 4],
    /// The largest incidence angle in the domain, radians.
    pub theta_max: f64,
}

impl Kb4 {
    /// The model of `k`, or the reason it is not one.
    pub fn new(k: [f64; 4]) -> Result<Self, String> {
        if let Some(reason) = super::out_of_range_coefficient(&k) {
            return Err(reason);
        }
        let mut model = Kb4 { k, theta_max: PI };
        let mut previous = 0.0;
        for step in 1..=DOMAIN_SEARCH_STEPS {
            let theta = PI * step as f64 / DOMAIN_SEARCH_STEPS as f64;
            if model.slope(theta) <= 0.0 {
                let (mut lo, mut hi) = (previous, theta);
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if model.slope(mid) <= 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                model.theta_max = lo;
                break;
            }
            previous = theta;
        }
        if model.theta_max <= 0.0 {
            return Err("the polynomial turns over at the optical axis".into());
        }
        Ok(model)
    }

    /// θ_d(θ).
    #[must_use]
    pub fn distorted_angle(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        let [k1, k2, k3, k4] = self.k;
        theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    }

    /// dθ_d/dθ.
    #[must_use]
    pub fn slope(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        let [k1, k2, k3, k4] = self.k;
        1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
    }

    /// The normalised point of ray `d`, or `None` outside the domain.
    #[must_use]
    pub fn project(&self, d: DVec3) -> Option<DVec2> {
        super::radial_point(d, |rho, z| {
            let theta = rho.atan2(z);
            (theta <= self.theta_max).then(|| self.distorted_angle(theta))
        })
    }

    /// The unit ray of normalised point `m`, or `None` outside the domain.
    #[must_use]
    pub fn unproject(&self, m: DVec2) -> Option<DVec3> {
        let theta_d = m.length();
        if !theta_d.is_finite() || theta_d > self.distorted_angle(self.theta_max) {
            return None;
        }
        if theta_d == 0.0 {
            return Some(DVec3::Z);
        }
        let theta = super::monotone_root(
            |t| (self.distorted_angle(t) - theta_d, self.slope(t)),
            (0.0, self.theta_max),
            theta_d,
            1e-15 * theta_d.max(1.0),
        );
        let (sin, cos) = theta.sin_cos();
        let lateral = m * (sin / theta_d);
        Some(DVec3::new(lateral.x, lateral.y, cos))
    }
}

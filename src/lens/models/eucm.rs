// SPDX-License-Identifier: MIT OR Apache-2.0
//! The extended unified camera model (Khomenko et al. 2016; Basalt and Kalibr `eucm`; α, β):
//! d = √(β (X² + Y²) + Z²), m = (X, Y)/(α d + (1 − α) Z). β = 1 is the UCM.
//!
//! Domain (Basalt's `extended_camera.hpp`): Z > −w d with w = α/(1 − α) for α ≤ ½, else
//! (1 − α)/α; pixels with r² < 1/(β (2α − 1)) for α > ½. Inverse (closed form):
//! m_z = (1 − β α² r²)/(α √(1 − (2α − 1) β r²) + 1 − α), ray ∝ (m_x, m_y, m_z).
//!
//! Mirrored in WGSL by `shaders/shared/eucm_lens.wgsl`; if changing one, also change the other.

use crate::Compact;
use glam::{DVec2, DVec3};

use super::ucm::fold_parameter;

/// The extended unified camera model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eucm {
    /// α ∈ [0, 1].
    pub alpha: f64,
    /// β > 0.
    pub beta: f64,
}

impl Eucm {
    /// The model, or the field and reason it is not one.
    pub fn new(alpha: f64, beta: f64) -> Result<Self, (&'static str, String)> {
        if !(alpha.is_finite() && (0.0..=1.0).contains(&alpha)) {
            return Err(("alpha", format!("{} is outside [0, 1]", Compact(alpha))));
        }
        if !(beta.is_finite() && beta > 0.0) {
            return Err(("beta", format!("{} is not positive", Compact(beta))));
        }
        Ok(Eucm { alpha, beta })
    }

    /// The normalised point of ray `d`, or `None` outside the domain.
    #[must_use]
    pub fn project(&self, d: DVec3) -> Option<DVec2> {
        let rho = (self.beta * (d.x * d.x + d.y * d.y) + d.z * d.z).sqrt();
        if !rho.is_finite() || rho == 0.0 {
            return None;
        }
        let denominator = self.alpha * rho + (1.0 - self.alpha) * d.z;
        (d.z > -fold_parameter(self.alpha) * rho && denominator > 0.0)
            .then(|| DVec2::new(d.x, d.y) / denominator)
    }

    /// The unit ray of normalised point `m`, or `None` outside the domain.
    #[must_use]
    pub fn unproject(&self, m: DVec2) -> Option<DVec3> {
        let (alpha, beta) = (self.alpha, self.beta);
        let r2 = m.length_squared();
        if !r2.is_finite() || (alpha > 0.5 && r2 >= 1.0 / (beta * (2.0 * alpha - 1.0))) {
            return None;
        }
        let root = (1.0 - (2.0 * alpha - 1.0) * beta * r2).max(0.0).sqrt();
        let mz = (1.0 - beta * alpha * alpha * r2) / (alpha * root + 1.0 - alpha);
        let ray = DVec3::new(m.x, m.y, mz).try_normalize()?;
        // The closed form holds on the projection's domain only: check the round trip's branch.
        (ray.z
            > -fold_parameter(alpha)
                * (beta * (ray.x * ray.x + ray.y * ray.y) + ray.z * ray.z).sqrt())
        .then_some(ray)
    }
}

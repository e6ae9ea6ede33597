// SPDX-License-Identifier: MIT OR Apache-2.0
//! The double sphere model (Usenko, Demmel, Cremers 2018; Basalt and Kalibr `ds`; ξ, α):
//! d1 = |P|, d2 = √(X² + Y² + (ξ d1 + Z)²), m = (X, Y)/(α d2 + (1 − α)(ξ d1 + Z)).
//!
//! Domain: Z > −w2 d1, w2 = (w1 + ξ)/√(2 w1 ξ + ξ² + 1), w1 = α/(1 − α) for α ≤ ½, else
//! (1 − α)/α; pixels with r² ≤ 1/(2α − 1) for α > ½; and, since for extreme parameters that
//! set is not one to one, only rays the inverse gives back (checked in `project`). Inverse (closed form):
//! m_z = (1 − α² r²)/(α √(1 − (2α − 1) r²) + 1 − α),
//! ray ∝ ((m_z ξ + √(m_z² + (1 − ξ²) r²))/(m_z² + r²))·(m_x, m_y, m_z) − (0, 0, ξ).
//!
//! Mirrored in WGSL by `shaders/shared/double_sphere_lens.wgsl`; if changing one, also change
//! the other.

use crate::Compact;
use glam::{DVec2, DVec3};

use super::ucm::fold_parameter;

/// The double sphere model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoubleSphere {
    /// ξ ∈ (−1, 1).
    pub xi: f64,
    /// α ∈ [0, 1].
    pub alpha: f64,
}

impl DoubleSphere {
    /// The model, or the field and reason it is not one.
    pub fn new(xi: f64, alpha: f64) -> Result<Self, (&'static str, String)> {
        if !(xi.is_finite() && xi > -1.0 && xi < 1.0) {
            return Err(("xi", format!("{} is outside (-1, 1)", Compact(xi))));
        }
        if !(alpha.is_finite() && (0.0..=1.0).contains(&alpha)) {
            return Err(("alpha", format!("{} is outside [0, 1]", Compact(alpha))));
        }
        Ok(DoubleSphere { xi, alpha })
    }

    /// w2 of the projection's valid set, Z > −w2·d1.
    fn w2(&self) -> f64 {
        let w1 = fold_parameter(self.alpha);
        (w1 + self.xi) / (2.0 * w1 * self.xi + self.xi * self.xi + 1.0).sqrt()
    }

    /// The normalised point of ray `d`, or `None` outside the domain.
    #[must_use]
    pub fn project(&self, d: DVec3) -> Option<DVec2> {
        let d1 = d.length();
        if !d1.is_finite() || d1 == 0.0 {
            return None;
        }
        let shifted = self.xi * d1 + d.z;
        let d2 = (d.x * d.x + d.y * d.y + shifted * shifted).sqrt();
        let denominator = self.alpha * d2 + (1.0 - self.alpha) * shifted;
        if !(d.z > -self.w2() * d1 && denominator > 0.0) {
            return None;
        }
        let m = DVec2::new(d.x, d.y) / denominator;
        // For extreme parameters (ξ well below 0 with α near 1) Basalt's valid set is not one to
        // one: two rays share a pixel. Only the ray the closed-form inverse gives back is valid.
        let back = self.unproject(m)?;
        (back.cross(d / d1).length() < 1e-6 && back.dot(d) > 0.0).then_some(m)
    }

    /// The unit ray of normalised point `m`, or `None` outside the domain.
    #[must_use]
    pub fn unproject(&self, m: DVec2) -> Option<DVec3> {
        let (xi, alpha) = (self.xi, self.alpha);
        let r2 = m.length_squared();
        if !r2.is_finite() || (alpha > 0.5 && r2 > 1.0 / (2.0 * alpha - 1.0)) {
            return None;
        }
        let mz = (1.0 - alpha * alpha * r2)
            / (alpha * (1.0 - (2.0 * alpha - 1.0) * r2).max(0.0).sqrt() + 1.0 - alpha);
        let discriminant = mz * mz + (1.0 - xi * xi) * r2;
        if discriminant < 0.0 {
            return None;
        }
        let scale = (mz * xi + discriminant.sqrt()) / (mz * mz + r2);
        let ray = (DVec3::new(m.x, m.y, mz) * scale - DVec3::new(0.0, 0.0, xi)).try_normalize()?;
        (ray.z > -self.w2()).then_some(ray)
    }
}

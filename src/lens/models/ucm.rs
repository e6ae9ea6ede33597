// SPDX-License-Identifier: MIT OR Apache-2.0
//! The unified camera model in Basalt's form (`ucm`, α ∈ [0, 1)): with d = |P|,
//! m = (X, Y)/(α d + (1 − α) Z). It is Mei's model without distortion, ξ = α/(1 − α),
//! f_mei = f/(1 − α).
//!
//! Domain (Basalt): Z > −w d, w = α/(1 − α) for α ≤ ½, else (1 − α)/α; pixels with
//! r² < 1/(2α − 1) for α > ½ (r measured in (1 − α)·m). Inverse: Mei's lift with ξ.
//!
//! Mirrored in WGSL by `shaders/shared/ucm_lens.wgsl`; if changing one, also change the other.

use crate::Compact;
use glam::{DVec2, DVec3};

/// The unified camera model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ucm {
    /// α ∈ [0, 1).
    pub alpha: f64,
}

/// w of the projection's valid set, Z > −w·d (also the EUCM's and double sphere's).
pub(crate) fn fold_parameter(alpha: f64) -> f64 {
    if alpha > 0.5 {
        (1.0 - alpha) / alpha
    } else {
        alpha / (1.0 - alpha)
    }
}

impl Ucm {
    /// The model, or the reason it is not one.
    pub fn new(alpha: f64) -> Result<Self, String> {
        if !(alpha.is_finite() && (0.0..1.0).contains(&alpha)) {
            return Err(format!("{} is outside [0, 1)", Compact(alpha)));
        }
        Ok(Ucm { alpha })
    }

    /// The normalised point of ray `d`, or `None` outside the domain.
    #[must_use]
    pub fn project(&self, d: DVec3) -> Option<DVec2> {
        let norm = d.length();
        if !norm.is_finite() || norm == 0.0 {
            return None;
        }
        let denominator = self.alpha * norm + (1.0 - self.alpha) * d.z;
        (d.z > -fold_parameter(self.alpha) * norm && denominator > 0.0)
            .then(|| DVec2::new(d.x, d.y) / denominator)
    }

    /// The unit ray of normalised point `m`, or `None` outside the domain.
    #[must_use]
    pub fn unproject(&self, m: DVec2) -> Option<DVec3> {
        let alpha = self.alpha;
        let xi = alpha / (1.0 - alpha);
        let p = m * (1.0 - alpha);
        let r2 = p.length_squared();
        if !r2.is_finite() || (alpha > 0.5 && r2 >= 1.0 / (2.0 * alpha - 1.0)) {
            return None;
        }
        let discriminant = 1.0 + (1.0 - xi * xi) * r2;
        if discriminant < 0.0 {
            return None;
        }
        let factor = (xi + discriminant.sqrt()) / (1.0 + r2);
        DVec3::new(factor * p.x, factor * p.y, factor - xi).try_normalize()
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Mei's unified omnidirectional model (`cv2.omnidir`, Kalibr `omni`, camodocal `MEI`): the
//! unit ray s = P/|P| seen from a point ξ behind the sphere's centre,
//! (x, y) = (s_x, s_y)/(s_z + ξ), then Brown–Conrady distortion k1 k2 p1 p2.
//!
//! Domain: s_z + ξ > 0 and, for ξ > 1, 1 + ξ s_z > 0 (beyond it the image folds back), and the
//! distortion's own domain. Inverse: undistort, then lift to the sphere,
//! s = ((ξ + √(1 + (1 − ξ²) r²)) / (1 + r²))·(x, y, 1) − (0, 0, ξ).
//!
//! Mirrored in WGSL by `shaders/shared/mei_lens.wgsl`; if changing one, also change the other.

use crate::Compact;
use glam::{DVec2, DVec3};

use super::brown_conrady::BrownConrady;

/// Mei's model: mirror parameter ξ and its distortion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mei {
    /// ξ ≥ 0.
    pub xi: f64,
    /// k1 k2 p1 p2 (the rest zero).
    pub distortion: BrownConrady,
}

impl Mei {
    /// The model, or the field and reason it is not one.
    pub fn new(xi: f64, k1_k2_p1_p2: [f64; 4]) -> Result<Self, (&'static str, String)> {
        if !(xi.is_finite() && xi >= 0.0) {
            return Err((
                "xi",
                format!("{} is not a mirror parameter ≥ 0", Compact(xi)),
            ));
        }
        let distortion = BrownConrady::new(&k1_k2_p1_p2).map_err(|e| ("distortion", e))?;
        Ok(Mei { xi, distortion })
    }

    /// Whether unit ray `s` is in the projection's domain.
    fn admits(&self, s: DVec3) -> bool {
        s.z + self.xi > 0.0 && (self.xi <= 1.0 || 1.0 + self.xi * s.z > 0.0)
    }

    /// The normalised point of ray `d`, or `None` outside the domain.
    #[must_use]
    pub fn project(&self, d: DVec3) -> Option<DVec2> {
        let s = d.try_normalize()?;
        if !self.admits(s) {
            return None;
        }
        let denominator = s.z + self.xi;
        self.distortion.distort(DVec2::new(s.x, s.y) / denominator)
    }

    /// The unit ray of normalised point `m`, or `None` outside the domain.
    #[must_use]
    pub fn unproject(&self, m: DVec2) -> Option<DVec3> {
        let p = self.distortion.undistort(m)?;
        let r2 = p.length_squared();
        let discriminant = 1.0 + (1.0 - self.xi * self.xi) * r2;
        if discriminant < 0.0 {
            return None;
        }
        let factor = (self.xi + discriminant.sqrt()) / (1.0 + r2);
        let s = DVec3::new(factor * p.x, factor * p.y, factor - self.xi).try_normalize()?;
        self.admits(s).then_some(s)
    }
}

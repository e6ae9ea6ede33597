// SPDX-License-Identifier: MIT OR Apache-2.0
//! The FOV model (Devernay–Faugeras; Kalibr's `fov` distortion, Basalt `fov`; parameter w):
//! r_d = atan2(2 tan(w/2) ρ, Z)/w for ρ = √(X² + Y²), m = r_d·(X, Y)/ρ. For Z > 0 this is
//! Kalibr's r_d = atan(2 r_u tan(w/2))/w of the pinhole point; the atan2 carries it past 90°.
//!
//! Domain: every ray but the back pole; pixels with r_d·w < π. Inverse:
//! ray ∝ (m sin(r_d w)/(2 tan(w/2) r_d), cos(r_d w)) (Basalt's form).
//!
//! Mirrored in WGSL by `shaders/shared/fov_lens.wgsl`; if changing one, also change the other.

use crate::Compact;
use std::f64::consts::PI;

use glam::{DVec2, DVec3};

/// The FOV model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fov {
    /// w ∈ (0, π), radians.
    pub w: f64,
}

impl Fov {
    /// The model, or the reason it is not one.
    pub fn new(w: f64) -> Result<Self, String> {
        if !(w.is_finite() && w > 0.0 && w < PI) {
            return Err(format!("{} is outside (0, pi) radians", Compact(w)));
        }
        Ok(Fov { w })
    }

    fn twice_tan_half(&self) -> f64 {
        2.0 * (self.w / 2.0).tan()
    }

    /// The normalised point of ray `d`, or `None` outside the domain.
    #[must_use]
    pub fn project(&self, d: DVec3) -> Option<DVec2> {
        super::radial_point(d, |rho, z| {
            Some((self.twice_tan_half() * rho).atan2(z) / self.w)
        })
    }

    /// The unit ray of normalised point `m`, or `None` outside the domain.
    #[must_use]
    pub fn unproject(&self, m: DVec2) -> Option<DVec3> {
        let r_d = m.length();
        if !r_d.is_finite() || r_d * self.w >= PI {
            return None;
        }
        if r_d == 0.0 {
            return Some(DVec3::Z);
        }
        let (sin, cos) = (r_d * self.w).sin_cos();
        let lateral = m * (sin / (r_d * self.twice_tan_half()));
        DVec3::new(lateral.x, lateral.y, cos).try_normalize()
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The pose paper's rectilinear incidence vector, eq. (1) / listing 1, kept as written.
//!
//! It maps texture coordinates f ∈ [0, 1]² (u_tex = (x + 0.5)/W, v_tex = (y + 0.5)/H, y down)
//! to an unnormalised incidence vector G, for a picture of aspect a = W/H and angle of view Ω
//! measured horizontally, diagonally or vertically:
//!
//! ```text
//! horizontal:  G = (2f_s − 1,            (2f_t − 1)/a,        cot(Ω_h/2))
//! diagonal:    G = (a(2f_s − 1)/√(a²+1), (2f_t − 1)/√(a²+1),  cot(Ω_d/2))
//! vertical:    G = (a(2f_s − 1),         2f_t − 1,            cot(Ω_v/2))
//! ```
//!
//! Normalised, it is the k = 1 case of [`UniversalLens`](super::UniversalLens) with the same
//! field of view (tested in `tests/models.rs`). It is kept for that check and for users of the
//! paper's own formula; the library itself uses the universal model.

use glam::{DVec2, DVec3};

use super::universal::FovAxis;

/// Eq. (1): the unnormalised rectilinear incidence vector at texture coordinates `tex`.
#[must_use]
pub fn paper_rectilinear_incidence(tex: DVec2, aspect: f64, fov_deg: f64, axis: FovAxis) -> DVec3 {
    let centred = 2.0 * tex - DVec2::ONE;
    let z = 1.0 / (fov_deg.to_radians() / 2.0).tan();
    match axis {
        FovAxis::Horizontal => DVec3::new(centred.x, centred.y / aspect, z),
        FovAxis::Diagonal => {
            let diagonal = aspect.hypot(1.0);
            DVec3::new(aspect * centred.x / diagonal, centred.y / diagonal, z)
        }
        FovAxis::Vertical => DVec3::new(aspect * centred.x, centred.y, z),
    }
}

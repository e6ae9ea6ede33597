// SPDX-License-Identifier: MIT OR Apache-2.0
//! Symmetric 3×3 matrices stored as their six distinct entries, for the small positive-definite
//! systems of the pose solvers: the damped step's translation block and Schur complement
//! ([`super::refine`]) and the tangent-plane start's translation system
//! ([`super::tangent_plane`]). Symmetry halves the work of a product or an inverse: six
//! cofactors instead of nine, one division.

use glam::DVec3;

/// The symmetric matrix [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Symmetric3 {
    pub(super) xx: f64,
    pub(super) xy: f64,
    pub(super) xz: f64,
    pub(super) yy: f64,
    pub(super) yz: f64,
    pub(super) zz: f64,
}

impl Symmetric3 {
    /// The identity times `s`.
    pub(super) const fn scaled_identity(s: f64) -> Symmetric3 {
        Symmetric3 {
            xx: s,
            xy: 0.0,
            xz: 0.0,
            yy: s,
            yz: 0.0,
            zz: s,
        }
    }

    /// v·vᵀ.
    #[inline(always)]
    pub(super) fn outer(v: DVec3) -> Symmetric3 {
        Symmetric3 {
            xx: v.x * v.x,
            xy: v.x * v.y,
            xz: v.x * v.z,
            yy: v.y * v.y,
            yz: v.y * v.z,
            zz: v.z * v.z,
        }
    }

    /// `self − other`.
    #[inline(always)]
    #[must_use]
    pub(super) fn minus(&self, other: &Symmetric3) -> Symmetric3 {
        Symmetric3 {
            xx: self.xx - other.xx,
            xy: self.xy - other.xy,
            xz: self.xz - other.xz,
            yy: self.yy - other.yy,
            yz: self.yz - other.yz,
            zz: self.zz - other.zz,
        }
    }

    /// `self + other`.
    #[inline(always)]
    #[must_use]
    pub(super) fn plus(&self, other: &Symmetric3) -> Symmetric3 {
        Symmetric3 {
            xx: self.xx + other.xx,
            xy: self.xy + other.xy,
            xz: self.xz + other.xz,
            yy: self.yy + other.yy,
            yz: self.yz + other.yz,
            zz: self.zz + other.zz,
        }
    }

    /// `self` times `s`.
    #[inline(always)]
    #[must_use]
    pub(super) fn scaled(&self, s: f64) -> Symmetric3 {
        Symmetric3 {
            xx: self.xx * s,
            xy: self.xy * s,
            xz: self.xz * s,
            yy: self.yy * s,
            yz: self.yz * s,
            zz: self.zz * s,
        }
    }

    /// M·v.
    #[inline(always)]
    pub(super) fn mul_vec(&self, v: DVec3) -> DVec3 {
        DVec3::new(
            self.xx * v.x + self.xy * v.y + self.xz * v.z,
            self.xy * v.x + self.yy * v.y + self.yz * v.z,
            self.xz * v.x + self.yz * v.y + self.zz * v.z,
        )
    }

    /// The inverse by the adjugate (the matrix of cofactors, symmetric too), `None` unless the
    /// matrix is positive definite: every leading minor above 0, as Cholesky would require (NaN
    /// fails the test).
    #[inline(always)]
    pub(super) fn inverse_spd(&self) -> Option<Symmetric3> {
        let Symmetric3 {
            xx,
            xy,
            xz,
            yy,
            yz,
            zz,
        } = *self;
        let minor2 = xx * yy - xy * xy;
        let cofactor_xx = yy * zz - yz * yz;
        let cofactor_xy = xz * yz - xy * zz;
        let cofactor_xz = xy * yz - xz * yy;
        let det = xx * cofactor_xx + xy * cofactor_xy + xz * cofactor_xz;
        if !(xx > 0.0 && minor2 > 0.0 && det > 0.0) {
            return None;
        }
        let inverse_det = 1.0 / det;
        Some(Symmetric3 {
            xx: cofactor_xx * inverse_det,
            xy: cofactor_xy * inverse_det,
            xz: cofactor_xz * inverse_det,
            yy: (xx * zz - xz * xz) * inverse_det,
            yz: (xy * xz - xx * yz) * inverse_det,
            zz: minor2 * inverse_det,
        })
    }
}

#[cfg(test)]
mod tests {
    use glam::DMat3;

    use super::*;

    fn dense(m: &Symmetric3) -> DMat3 {
        DMat3::from_cols(
            DVec3::new(m.xx, m.xy, m.xz),
            DVec3::new(m.xy, m.yy, m.yz),
            DVec3::new(m.xz, m.yz, m.zz),
        )
    }

    #[test]
    fn the_inverse_of_a_positive_definite_matrix_is_its_inverse() {
        // B·Bᵀ + εI for a few fixed B: positive definite, condition numbers up to about 1e6.
        for (n, scale) in [(0u32, 1.0), (1, 1e-3), (2, 1e3), (3, 1.0)] {
            let t = f64::from(n);
            let b = DMat3::from_cols(
                DVec3::new(1.0 + t, 0.3, -0.2 * t),
                DVec3::new(0.1, 2.0 - 0.4 * t, 0.5),
                DVec3::new(-0.7, 0.2 * t, 0.9 + 1e-3 * t),
            ) * scale;
            let product = b * b.transpose() + DMat3::IDENTITY * (1e-6 * scale * scale);
            let m = Symmetric3 {
                xx: product.x_axis.x,
                xy: product.y_axis.x,
                xz: product.z_axis.x,
                yy: product.y_axis.y,
                yz: product.z_axis.y,
                zz: product.z_axis.z,
            };
            let inverse = dense(&m.inverse_spd().expect("positive definite"));
            let identity = inverse * dense(&m);
            for (column, unit) in [identity.x_axis, identity.y_axis, identity.z_axis]
                .into_iter()
                .zip([DVec3::X, DVec3::Y, DVec3::Z])
            {
                assert!((column - unit).abs().max_element() < 1e-8, "{identity}");
            }
            let v = DVec3::new(0.3, -1.2, 2.5);
            assert!((m.mul_vec(v) - dense(&m) * v).length() < 1e-12 * scale * scale * 10.0);
        }
    }

    #[test]
    fn matrices_that_are_not_positive_definite_have_no_inverse() {
        let indefinite = Symmetric3 {
            xx: 1.0,
            xy: 2.0,
            xz: 0.0,
            yy: 1.0,
            yz: 0.0,
            zz: 1.0,
        };
        let negative_last = Symmetric3 {
            zz: -1.0,
            ..Symmetric3::scaled_identity(1.0)
        };
        let singular = Symmetric3::outer(DVec3::new(1.0, 2.0, 3.0));
        let nan = Symmetric3 {
            yz: f64::NAN,
            ..Symmetric3::scaled_identity(1.0)
        };
        for m in [
            indefinite,
            negative_last,
            singular,
            nan,
            Symmetric3::scaled_identity(0.0),
        ] {
            assert_eq!(m.inverse_spd(), None, "{m:?}");
        }
        assert!(Symmetric3::scaled_identity(2.0).inverse_spd().is_some());
    }
}

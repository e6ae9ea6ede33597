// SPDX-License-Identifier: MIT OR Apache-2.0
//! Brown–Conrady distortion of a normalised point, with OpenCV's rational and thin-prism terms:
//! the distortion of the `opencv` model and (k1 k2 p1 p2 only) of the `mei` model.
//!
//! With p = (x, y), r² = x² + y²:
//!
//! ```text
//! radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
//! x_d = x·radial + 2 p1 x y + p2 (r² + 2x²) + s1 r² + s2 r⁴
//! y_d = y·radial + p1 (r² + 2y²) + 2 p2 x y + s3 r² + s4 r⁴
//! ```
//!
//! Domain: a disc of undistorted radii on which the map is one-to-one: it ends at the first
//! radius where d(r·radial)/dr ≤ 0, the denominator reaches 0, or (with tangential and prism
//! terms, in some direction) the 2-D map's Jacobian determinant or its outward growth reaches 0
//! (found once, at construction, over 48 directions).
//! Inversion: a monotone 1-D solve of the radial part, then Newton in 2-D on the full model to
//! 1e-12, refused where it does not converge inside the domain.
//!
//! Mirrored in WGSL by `shaders/shared/brown_conrady.wgsl`; if changing one, also change the other.

use glam::{DMat2, DVec2};

/// Largest undistorted radius searched for the domain's end: tan 89.4°.
const RADIUS_SEARCH_LIMIT: f64 = 100.0;
/// Samples of the domain search before bisection.
const DOMAIN_SEARCH_STEPS: usize = 2_000;
/// Azimuths at which the domain search checks the 2-D map (tangential and prism terms make the
/// fold depend on direction).
const DOMAIN_SEARCH_AZIMUTHS: usize = 48;
/// Newton iterations allowed for the inverse.
const INVERSE_ITERATIONS: usize = 60;
/// Convergence of the inverse, in normalised units (1e-12 of the focal length).
const INVERSE_TOLERANCE: f64 = 1e-12;

/// Distortion coefficients in OpenCV's order, k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 (zeros where
/// the file has fewer), with the domain bound they imply.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrownConrady {
    /// k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4.
    pub coefficients: [f64; 12],
    /// Largest undistorted radius in the domain (exclusive; ∞ where the search never ends it).
    pub radius_limit: f64,
}

impl BrownConrady {
    /// The distortion of `coefficients` (OpenCV's order, at most 12), or the reason it has no
    /// domain.
    pub fn new(coefficients: &[f64]) -> Result<Self, String> {
        if coefficients.len() > 12 {
            return Err(format!("{} coefficients, at most 12", coefficients.len()));
        }
        if let Some(reason) = super::out_of_range_coefficient(coefficients) {
            return Err(reason);
        }
        let mut all = [0.0; 12];
        all[..coefficients.len()].copy_from_slice(coefficients);
        let mut model = BrownConrady {
            coefficients: all,
            radius_limit: f64::INFINITY,
        };
        model.radius_limit = model.find_radius_limit();
        Ok(model)
    }

    /// (radial factor, its derivative in r²) at r² = s.
    fn radial(&self, s: f64) -> (f64, f64) {
        let c = &self.coefficients;
        let numerator = 1.0 + s * (c[0] + s * (c[1] + s * c[4]));
        let denominator = 1.0 + s * (c[5] + s * (c[6] + s * c[7]));
        let d_numerator = c[0] + s * (2.0 * c[1] + 3.0 * s * c[4]);
        let d_denominator = c[5] + s * (2.0 * c[6] + 3.0 * s * c[7]);
        (
            numerator / denominator,
            (d_numerator * denominator - numerator * d_denominator) / (denominator * denominator),
        )
    }

    fn denominator(&self, s: f64) -> f64 {
        let c = &self.coefficients;
        1.0 + s * (c[5] + s * (c[6] + s * c[7]))
    }

    /// d(r·radial(r²))/dr = radial + 2 r² radial′.
    fn radial_image_slope(&self, r: f64) -> f64 {
        let s = r * r;
        let (radial, d_radial) = self.radial(s);
        radial + 2.0 * s * d_radial
    }

    /// r·radial(r²), the radial part of the distorted radius.
    #[must_use]
    pub fn radial_image(&self, r: f64) -> f64 {
        r * self.radial(r * r).0
    }

    /// Whether radius r is past the domain's end: the denominator vanishes, the radial image
    /// stops growing, or, in some direction, the 2-D map folds (its Jacobian's determinant, or
    /// the growth of the distorted point along its own direction, reaches 0).
    fn fails(&self, r: f64) -> bool {
        if self.denominator(r * r) <= 0.0 || self.radial_image_slope(r) <= 0.0 {
            return true;
        }
        let has_off_radial_terms = self.coefficients[2..4]
            .iter()
            .chain(&self.coefficients[8..12])
            .any(|c| *c != 0.0);
        if !has_off_radial_terms || r == 0.0 {
            return false;
        }
        (0..DOMAIN_SEARCH_AZIMUTHS).any(|i| {
            let angle = std::f64::consts::TAU * i as f64 / DOMAIN_SEARCH_AZIMUTHS as f64;
            let u = DVec2::new(angle.cos(), angle.sin());
            let (distorted, jacobian) = self.distort_with_jacobian(u * r);
            jacobian.determinant() <= 0.0
                || (jacobian * u).dot(distorted.normalize_or_zero()) <= 0.0
        })
    }

    fn find_radius_limit(&self) -> f64 {
        let mut previous = 0.0;
        for step in 1..=DOMAIN_SEARCH_STEPS {
            // Finer steps near the axis, where real fits live: r grows quadratically.
            let t = step as f64 / DOMAIN_SEARCH_STEPS as f64;
            let r = RADIUS_SEARCH_LIMIT * t * t;
            if self.fails(r) {
                let (mut lo, mut hi) = (previous, r);
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if self.fails(mid) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return lo;
            }
            previous = r;
        }
        f64::INFINITY
    }

    /// The distorted point of undistorted `p`, with ∂(x_d, y_d)/∂(x, y) (columns ∂/∂x, ∂/∂y).
    #[must_use]
    pub fn distort_with_jacobian(&self, p: DVec2) -> (DVec2, DMat2) {
        let c = &self.coefficients;
        // No distortion (a pinhole calibrated with zeros): the identity.
        if *c == [0.0; 12] {
            return (p, DMat2::IDENTITY);
        }
        let (k_p1, k_p2, s1, s2, s3, s4) = (c[2], c[3], c[8], c[9], c[10], c[11]);
        let (x, y) = (p.x, p.y);
        let s = x * x + y * y;
        let (radial, d_radial) = self.radial(s);
        let distorted = DVec2::new(
            x * radial + 2.0 * k_p1 * x * y + k_p2 * (s + 2.0 * x * x) + s1 * s + s2 * s * s,
            y * radial + k_p1 * (s + 2.0 * y * y) + 2.0 * k_p2 * x * y + s3 * s + s4 * s * s,
        );
        // ∂s/∂x = 2x, ∂s/∂y = 2y.
        let prism_x = s1 + 2.0 * s2 * s;
        let prism_y = s3 + 2.0 * s4 * s;
        let dxd_dx =
            radial + x * d_radial * 2.0 * x + 2.0 * k_p1 * y + k_p2 * 6.0 * x + prism_x * 2.0 * x;
        let dxd_dy = x * d_radial * 2.0 * y + 2.0 * k_p1 * x + k_p2 * 2.0 * y + prism_x * 2.0 * y;
        let dyd_dx = y * d_radial * 2.0 * x + k_p1 * 2.0 * x + 2.0 * k_p2 * y + prism_y * 2.0 * x;
        let dyd_dy =
            radial + y * d_radial * 2.0 * y + k_p1 * 6.0 * y + 2.0 * k_p2 * x + prism_y * 2.0 * y;
        (
            distorted,
            DMat2::from_cols(DVec2::new(dxd_dx, dyd_dx), DVec2::new(dxd_dy, dyd_dy)),
        )
    }

    /// The distorted point of `p`, or `None` outside the domain.
    #[must_use]
    pub fn distort(&self, p: DVec2) -> Option<DVec2> {
        self.distort_in_domain(p).map(|(m, _)| m)
    }

    /// [`BrownConrady::distort_with_jacobian`] inside the domain, `None` outside.
    #[inline]
    #[must_use]
    pub fn distort_in_domain(&self, p: DVec2) -> Option<(DVec2, DMat2)> {
        // No distortion (a pinhole calibrated with zeros): the identity, everywhere.
        if self.coefficients == [0.0; 12] {
            return p.is_finite().then_some((p, DMat2::IDENTITY));
        }
        (p.length() < self.radius_limit).then(|| self.distort_with_jacobian(p))
    }

    /// The undistorted point whose image is `m`, or `None` where none lies in the domain or the
    /// solve does not converge to 1e-12.
    #[must_use]
    pub fn undistort(&self, m: DVec2) -> Option<DVec2> {
        if !(m.x.is_finite() && m.y.is_finite()) {
            return None;
        }
        let target = m.length();
        if target == 0.0 {
            return Some(DVec2::ZERO);
        }
        // No distortion (a plain pinhole from `cv2.calibrateCamera` with zeros): the identity.
        if self.coefficients == [0.0; 12] {
            return Some(m);
        }
        // Radial start: r with r·radial(r²) = |m| on the monotone branch, by safeguarded Newton.
        // (Beyond the fold's radial image the solve ends at the fold; the 2-D Newton decides.)
        let hi = if self.radius_limit.is_finite() {
            self.radius_limit
        } else {
            RADIUS_SEARCH_LIMIT * 1e3
        };
        let r = super::monotone_root(
            |r| (self.radial_image(r) - target, self.radial_image_slope(r)),
            (0.0, hi),
            target,
            INVERSE_TOLERANCE * target.max(1.0),
        );
        // Starts: the radial solution, then points inside the fold (where tangential terms push
        // the image beyond the radial maximum, the radial start sits on the fold itself).
        let direction = m / target;
        let inside_fold = [0.98, 0.9, 0.7].map(|f| direction * (f * self.radius_limit));
        let fold_starts: &[DVec2] = if self.radius_limit.is_finite() {
            &inside_fold
        } else {
            &[]
        };
        std::iter::once(direction * r)
            .chain(fold_starts.iter().copied())
            .find_map(|start| self.newton_inverse(start, m, target))
    }

    /// Newton from `start` towards the undistorted point of `m` (|m| = `target`), with a
    /// backtracking line search that keeps inside the domain; `None` where it stalls above 1e-12.
    fn newton_inverse(&self, start: DVec2, m: DVec2, target: f64) -> Option<DVec2> {
        let mut p = start;
        let scale = target.max(1.0);
        let (mut distorted, mut jacobian) = self.distort_with_jacobian(p);
        let mut error = (distorted - m).length();
        for _ in 0..INVERSE_ITERATIONS {
            if error <= 1e-3 * INVERSE_TOLERANCE * scale {
                break;
            }
            let determinant = jacobian.determinant();
            if determinant.abs() < 1e-300 || !determinant.is_finite() {
                break;
            }
            // Newton step, halved until it stays inside the domain and lowers the error (near
            // the fold the full step can leave the monotone branch).
            let step = jacobian.inverse() * (distorted - m);
            let mut fraction = 1.0;
            let mut improved = false;
            while fraction > 1e-6 {
                let candidate = p - step * fraction;
                if candidate.length() < self.radius_limit {
                    let (d, j) = self.distort_with_jacobian(candidate);
                    let e = (d - m).length();
                    if e < error {
                        (p, distorted, jacobian, error) = (candidate, d, j, e);
                        improved = true;
                        break;
                    }
                }
                fraction *= 0.5;
            }
            if !improved {
                break;
            }
        }
        (error <= INVERSE_TOLERANCE * scale && p.length() < self.radius_limit).then_some(p)
    }
}

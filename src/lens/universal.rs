// SPDX-License-Identifier: MIT OR Apache-2.0
//! Fober's universal perspective model: one parameter k from orthographic to rectilinear.
//!
//! # Model (paper convention, k = +1 rectilinear; universal-model.md §2.1)
//!
//! | | k > 0 | k = 0 | k < 0 |
//! |---|---|---|---|
//! | forward r(θ) | f·tan(kθ)/k | f·θ | f·sin(\|k\|θ)/\|k\| |
//! | inverse θ(r) | atan(k·r/f)/k | r/f | asin(\|k\|·r/f)/\|k\| |
//! | f from FOV, θ(r_Ω) = Ω/2 | k·r_Ω/tan(kΩ/2) | r_Ω/(Ω/2) | \|k\|·r_Ω/sin(\|k\|Ω/2) |
//!
//! Named cases: k = 1 rectilinear, 0.5 stereographic, 0 equidistant, −0.5 equisolid,
//! −1 orthographic.
//!
//! # Conventions (universal-model.md §4.1)
//!
//! * Camera frame: OpenCV, x right, y down, z forward.
//! * Pixels: OpenCV, the centre of the top-left pixel is (0, 0); the picture spans
//!   [−0.5, W − 0.5] × [−0.5, H − 0.5]; the centred principal point is ((W − 1)/2, (H − 1)/2).
//! * Radii and focal lengths are in pixels, so r/f is the same as in corner-normalised units.
//! * Incidence vector of a pixel at offset d = p − c from the principal point, r = |d|:
//!   v = (sin θ · d_x/r, sin θ · d_y/r, cos θ), v = (0, 0, 1) at r = 0.
//!
//! This module is mirrored in WGSL by `shaders/shared/universal_lens.wgsl`; if changing one,
//! also change the other.

use std::f64::consts::{FRAC_PI_2, PI};

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::Compact;
use crate::error::{Error, Result};
use crate::fast::finite::is_finite3;

/// Where a field of view is measured, centred on the principal point (universal-model.md §4.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FovAxis {
    /// From the left to the right edge: r_Ω = W/2.
    #[default]
    Horizontal,
    /// From the top to the bottom edge: r_Ω = H/2.
    Vertical,
    /// From corner to corner: r_Ω = √(W² + H²)/2.
    Diagonal,
}

impl FovAxis {
    /// The radius in pixels, from the centre, at which θ = Ω/2.
    #[must_use]
    pub fn reference_radius_px(self, width: u32, height: u32) -> f64 {
        let (w, h) = (f64::from(width), f64::from(height));
        match self {
            FovAxis::Horizontal => w / 2.0,
            FovAxis::Vertical => h / 2.0,
            FovAxis::Diagonal => w.hypot(h) / 2.0,
        }
    }
}

/// The largest incidence angle the model maps to a finite radius, for a given k (§3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThetaMax {
    /// The bound, in radians: min(π/(2|k|), π), π at k = 0.
    pub angle: f64,
    /// Whether θ = `angle` itself is in the domain (false where r → ∞, k ≥ 0.5).
    pub inclusive: bool,
}

impl ThetaMax {
    /// The domain bound for k.
    #[must_use]
    pub fn of(k: f64) -> ThetaMax {
        if k == 0.0 {
            return ThetaMax {
                angle: PI,
                inclusive: true,
            };
        }
        let pole = FRAC_PI_2 / k.abs();
        if pole > PI {
            ThetaMax {
                angle: PI,
                inclusive: true,
            }
        } else {
            // k > 0: tan(kθ) has its pole at θ = π/(2k), excluded. k < 0: sin(|k|θ) peaks there
            // and folds over beyond, so the peak itself is the last valid angle.
            ThetaMax {
                angle: pole,
                inclusive: k < 0.0,
            }
        }
    }

    /// Whether θ (radians, ≥ 0) lies in the domain.
    #[must_use]
    pub fn admits(self, theta: f64) -> bool {
        theta >= 0.0
            && if self.inclusive {
                theta <= self.angle
            } else {
                theta < self.angle
            }
    }
}

/// r/f for incidence angle θ, or `None` outside the model's domain (forward model, f = 1).
#[must_use]
pub fn radius_over_focal(theta: f64, k: f64) -> Option<f64> {
    if !ThetaMax::of(k).admits(theta) {
        return None;
    }
    Some(if k > 0.0 {
        (k * theta).tan() / k
    } else if k < 0.0 {
        (k.abs() * theta).sin() / k.abs()
    } else {
        theta
    })
}

/// θ for radius r/f, or `None` where the model has no incidence angle (inverse model, f = 1).
#[must_use]
pub fn theta_of_radius_over_focal(r: f64, k: f64) -> Option<f64> {
    if r.is_nan() || r < 0.0 {
        return None;
    }
    let theta = if k > 0.0 {
        (k * r).atan() / k
    } else if k < 0.0 {
        let s = k.abs() * r;
        if s > 1.0 {
            return None;
        }
        s.asin() / k.abs()
    } else {
        r
    };
    ThetaMax::of(k).admits(theta).then_some(theta)
}

/// Focal length such that θ(r_Ω) = half_fov, in the unit of r_Ω; `None` where the model cannot
/// reach that angle (for example 180° rectilinear).
#[must_use]
pub fn focal_from_half_fov(half_fov: f64, reference_radius: f64, k: f64) -> Option<f64> {
    if half_fov.is_nan() || half_fov <= 0.0 || reference_radius.is_nan() || reference_radius <= 0.0
    {
        return None;
    }
    radius_over_focal(half_fov, k).map(|r_over_f| reference_radius / r_over_f)
}

/// A camera described by the universal perspective model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UniversalLens {
    /// Model parameter in [−1, 1]: 1 rectilinear, 0.5 stereographic, 0 equidistant,
    /// −0.5 equisolid, −1 orthographic.
    pub k: f64,
    /// Paraxial focal length in pixels (dr/dθ at θ = 0).
    pub focal_px: f64,
    /// Principal point x, OpenCV pixel coordinates.
    pub cx: f64,
    /// Principal point y, OpenCV pixel coordinates.
    pub cy: f64,
    /// Picture width in pixels.
    pub width: u32,
    /// Picture height in pixels.
    pub height: u32,
}

/// An [`Error::InvalidLens`] for a lens built in code.
fn invalid(field: &'static str, reason: String) -> Error {
    Error::InvalidLens {
        source_name: "lens".into(),
        field,
        reason,
    }
}

/// k must lie in [−1, 1] (universal-model.md §2.3: |k| > 1 is undefined).
fn check_k(k: f64) -> Result<()> {
    if (-1.0..=1.0).contains(&k) {
        Ok(())
    } else {
        Err(invalid("k", format!("{} is outside [-1, 1]", Compact(k))))
    }
}

/// The most pixels (W·H) a lens may describe: 2^28, e.g. 16384 x 16384. Every map of such a
/// lens is held in memory (its f32 vector map takes 16 bytes a pixel, 4 GiB at the limit), so a
/// larger size is refused before anything is allocated.
pub const MAX_LENS_PIXELS: u64 = 1 << 28;

/// Checks a lens's picture size: each side at least 1 pixel, at most [`MAX_LENS_PIXELS`] in all.
pub(crate) fn check_size(width: u32, height: u32) -> Result<()> {
    if width == 0 {
        return Err(invalid("width", "must be at least 1 pixel".into()));
    }
    if height == 0 {
        return Err(invalid("height", "must be at least 1 pixel".into()));
    }
    let pixels = u64::from(width) * u64::from(height);
    if pixels > MAX_LENS_PIXELS {
        return Err(invalid(
            "width",
            format!(
                "{width}x{height} is {pixels} pixels, above visphere's limit of {MAX_LENS_PIXELS} (2^28)"
            ),
        ));
    }
    Ok(())
}

/// How far the principal point may lie off a lens's picture, in picture sizes: 64 (a picture
/// cropped from a sensor 64 times its size, at the sensor's edge). Beyond it no lens is a
/// camera's: `cx = 1e308` had been taken, a lens without one pixel that has a ray, baked to a
/// map of no valid texel, and printed in its description with 309 digits.
pub const MAX_PRINCIPAL_POINT_OFFSET: f64 = 64.0;

/// The longest focal length a given lens may have, pixels: 10¹², a pixel of 10⁻¹² rad (2·10⁻⁷
/// arcseconds; a telescope's camera has pixels of 10⁻⁶ to 10⁻⁷ rad). f64 directions resolve
/// about 10⁻¹⁶ rad, and narrower lenses came apart: a 28 x 13 universal lens of fx = 10²⁰ had a
/// marker-detection layout of 44 Mpx of views (of 10³⁰, 520 Mpx; of 10³⁰⁸, none), where one of
/// 10¹² has one view of 28 x 13 pixels (the `detection_views` fuzz target's find).
pub const MAX_FOCAL_PX: f64 = 1e12;

/// Checks a given lens's focal lengths (`(field, value)` pairs): at most [`MAX_FOCAL_PX`].
/// Lens files, the calibration importers and the Python package's constructors check the
/// lenses they are given so, beside [`check_principal_point`].
pub fn check_focal_lengths(focal_lengths: &[(&'static str, f64)]) -> Result<()> {
    for &(field, value) in focal_lengths {
        if value > MAX_FOCAL_PX {
            return Err(invalid(
                field,
                format!(
                    "{} px is above visphere's limit of 1e12 px (a pixel of 1e-12 rad)",
                    Compact(value)
                ),
            ));
        }
    }
    Ok(())
}

/// Checks a lens's principal point: finite, and at most [`MAX_PRINCIPAL_POINT_OFFSET`]
/// picture sizes off the picture along each axis. Lens files, the calibration importers and the
/// Python package's constructors check the lenses they are given so; visphere's own views (a cut
/// of a wide lens's face) may lie anywhere.
pub fn check_principal_point(cx: f64, cy: f64, width: u32, height: u32) -> Result<()> {
    for (field, value, side) in [("cx", cx, width), ("cy", cy, height)] {
        if !value.is_finite() {
            return Err(invalid(field, format!("{} is not finite", Compact(value))));
        }
        let side = f64::from(side);
        let reach = MAX_PRINCIPAL_POINT_OFFSET * side;
        if value < -0.5 - reach || value > side - 0.5 + reach {
            return Err(invalid(
                field,
                format!(
                    "{}: the principal point is more than {MAX_PRINCIPAL_POINT_OFFSET} picture \
                     sizes ({side} px) off the picture",
                    Compact(value)
                ),
            ));
        }
    }
    Ok(())
}

/// The first of the four pixels one step from the principal point `centre`, (cx ± 1, cy) and
/// (cx, cy ± 1), that lies on the `width` x `height` picture and has no ray (`has_ray` false):
/// parameters can be finite and in range and still map the whole sphere inside a pixel of the
/// centre, a lens that sees nothing. Only pixels of the picture count: a lens a pixel wide (1 x 1
/// at 200°, its focal length 0.29 px) sees its one pixel, and none beside it. The universal and
/// the calibrated lenses' constructors both refuse a lens that has one.
pub(crate) fn blind_pixel_beside_centre(
    centre: DVec2,
    (width, height): (u32, u32),
    has_ray: impl Fn(DVec2) -> bool,
) -> Option<DVec2> {
    let on_picture = |p: DVec2| {
        (-0.5..=f64::from(width) - 0.5).contains(&p.x)
            && (-0.5..=f64::from(height) - 0.5).contains(&p.y)
    };
    [DVec2::X, DVec2::NEG_X, DVec2::Y, DVec2::NEG_Y]
        .into_iter()
        .map(|step| centre + step)
        .find(|&pixel| on_picture(pixel) && !has_ray(pixel))
}

impl UniversalLens {
    /// A lens from its parameters, checked: |k| ≤ 1, focal length and size positive, principal
    /// point finite (a lens given by a user's file or call must also have it near its picture,
    /// [`check_principal_point`]; the detection's cut views have theirs far off), and a ray for
    /// each pixel beside the principal point (an orthographic lens of focal length under a pixel, an
    /// equidistant one of 1e-300 px, sees nothing).
    pub fn new(k: f64, focal_px: f64, cx: f64, cy: f64, width: u32, height: u32) -> Result<Self> {
        check_k(k)?;
        if !(focal_px.is_finite() && focal_px > 0.0) {
            return Err(invalid(
                "focal_px",
                format!("{} is not a positive focal length", Compact(focal_px)),
            ));
        }
        check_size(width, height)?;
        if !cx.is_finite() {
            return Err(invalid("cx", format!("{} is not finite", Compact(cx))));
        }
        if !cy.is_finite() {
            return Err(invalid("cy", format!("{} is not finite", Compact(cy))));
        }
        let lens = UniversalLens {
            k,
            focal_px,
            cx,
            cy,
            width,
            height,
        };
        if let Some(pixel) = blind_pixel_beside_centre(DVec2::new(cx, cy), (width, height), |p| {
            lens.pixel_to_direction(p).is_some()
        }) {
            return Err(invalid(
                "focal_px",
                format!(
                    "{} px: the pixel ({}, {}) beside the principal point has no ray: this lens \
                     (k = {k}) maps all it sees within a pixel of its centre",
                    Compact(focal_px),
                    Compact(pixel.x),
                    Compact(pixel.y)
                ),
            ));
        }
        Ok(lens)
    }

    /// A centred lens whose field of view along `axis` is `fov_deg` degrees (up to 360 where the
    /// model reaches it).
    pub fn from_fov(k: f64, fov_deg: f64, axis: FovAxis, width: u32, height: u32) -> Result<Self> {
        check_size(width, height)?;
        check_k(k)?;
        if !(fov_deg.is_finite() && fov_deg > 0.0 && fov_deg <= 360.0) {
            return Err(invalid(
                "fov_deg",
                format!("{} is not in (0, 360]", Compact(fov_deg)),
            ));
        }
        let limit = ThetaMax::of(k);
        let half = fov_deg.to_radians() / 2.0;
        let focal_px = focal_from_half_fov(half, axis.reference_radius_px(width, height), k)
            .ok_or_else(|| {
                let bound = 2.0 * limit.angle.to_degrees();
                let relation = if limit.inclusive { "at most" } else { "below" };
                invalid(
                    "fov_deg",
                    format!("{fov_deg} degrees is out of reach for k = {k}: the model needs {relation} {bound:.6} degrees"),
                )
            })?;
        let cx = (f64::from(width) - 1.0) / 2.0;
        let cy = (f64::from(height) - 1.0) / 2.0;
        UniversalLens::new(k, focal_px, cx, cy, width, height)
    }

    /// The domain bound of this lens's k.
    #[must_use]
    pub fn theta_max(&self) -> ThetaMax {
        ThetaMax::of(self.k)
    }

    /// Image radius in pixels of incidence angle θ, or `None` outside the domain.
    #[must_use]
    pub fn radius_of_theta(&self, theta: f64) -> Option<f64> {
        radius_over_focal(theta, self.k).map(|r| r * self.focal_px)
    }

    /// Incidence angle of image radius r (pixels), or `None` outside the domain.
    #[must_use]
    pub fn theta_of_radius(&self, radius_px: f64) -> Option<f64> {
        theta_of_radius_over_focal(radius_px / self.focal_px, self.k)
    }

    /// The field of view in degrees along `axis`, through the principal point, measured to the
    /// picture's edges; `None` where an edge lies outside the model's domain.
    #[must_use]
    pub fn fov_deg(&self, axis: FovAxis) -> Option<f64> {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        let (left, right, top, bottom) = (
            self.cx + 0.5,
            w - 0.5 - self.cx,
            self.cy + 0.5,
            h - 0.5 - self.cy,
        );
        let angle = |r: f64| self.theta_of_radius(r);
        match axis {
            FovAxis::Horizontal => Some((angle(left)? + angle(right)?).to_degrees()),
            FovAxis::Vertical => Some((angle(top)? + angle(bottom)?).to_degrees()),
            FovAxis::Diagonal => {
                Some((angle(left.hypot(top))? + angle(right.hypot(bottom))?).to_degrees())
            }
        }
    }

    /// Whether a pixel position lies on the picture, [−0.5, W − 0.5] × [−0.5, H − 0.5].
    #[must_use]
    pub fn contains_pixel(&self, pixel: DVec2) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x <= f64::from(self.width) - 0.5
            && pixel.y <= f64::from(self.height) - 0.5
    }

    /// Unit incidence vector of a pixel, or `None` where the model has no direction for it.
    ///
    /// The pixel need not lie on the picture: the model extends past its edges.
    #[must_use]
    #[inline]
    pub fn pixel_to_direction(&self, pixel: DVec2) -> Option<DVec3> {
        if self.k == 1.0 {
            return Rectilinear(self).pixel_to_direction(pixel);
        }
        self.curved_pixel_to_direction(pixel - DVec2::new(self.cx, self.cy))
    }

    /// [`UniversalLens::pixel_to_direction`] for k ≠ 1, from the offset from the principal point.
    fn curved_pixel_to_direction(&self, offset: DVec2) -> Option<DVec3> {
        let radius = offset.length();
        if !radius.is_finite() {
            return None;
        }
        let theta = self.theta_of_radius(radius)?;
        if radius == 0.0 {
            return Some(DVec3::Z);
        }
        let (sin_theta, cos_theta) = theta.sin_cos();
        let lateral = offset * (sin_theta / radius);
        Some(DVec3::new(lateral.x, lateral.y, cos_theta))
    }

    /// Pixel of a direction (any length > 0), or `None` outside the model's domain.
    ///
    /// The back pole (−z) has no azimuth; it maps to a pixel only where the model's image of it
    /// is a single point, which it is not for k ≥ 0 at 360°, so it is `None` unless it is the
    /// picture's own centre (never).
    #[must_use]
    #[inline]
    pub fn direction_to_pixel(&self, direction: DVec3) -> Option<DVec2> {
        if self.k == 1.0 {
            return Rectilinear(self).direction_to_pixel(direction);
        }
        self.curved_direction_to_pixel(direction)
    }

    /// [`UniversalLens::direction_to_pixel`] for k ≠ 1.
    fn curved_direction_to_pixel(&self, direction: DVec3) -> Option<DVec2> {
        let lateral = DVec2::new(direction.x, direction.y);
        let lateral_len = lateral.length();
        if !(lateral_len.is_finite() && direction.z.is_finite()) {
            return None;
        }
        if lateral_len == 0.0 {
            // On the axis: the front pole is the principal point, the back pole has no azimuth.
            return (direction.z > 0.0).then_some(DVec2::new(self.cx, self.cy));
        }
        let theta = lateral_len.atan2(direction.z);
        let radius = self.radius_of_theta(theta)?;
        Some(DVec2::new(self.cx, self.cy) + lateral * (radius / lateral_len))
    }

    /// Pixel of a direction with the 2×3 Jacobian ∂pixel/∂direction (rows x, y), or `None`
    /// outside the domain or on the optical axis's back pole.
    ///
    /// With ρ = |(d_x, d_y)|, θ = atan2(ρ, d_z), u = (d_x, d_y)/ρ and g(θ) = r(θ)/ρ, the pixel is
    /// c + g·(d_x, d_y), so ∂p/∂d = g·[I | 0] + (d_x, d_y)ᵀ ∇g, with
    /// ∇g = (r′(θ)∇θ − (r/ρ)∇ρ)/ρ, ∇θ = (d_z·u, −ρ)/|d|², ∇ρ = (u, 0).
    #[must_use]
    #[inline]
    pub fn direction_to_pixel_with_jacobian(&self, d: DVec3) -> Option<(DVec2, [DVec3; 2])> {
        if self.k == 1.0 {
            return Rectilinear(self).direction_to_pixel_with_jacobian(d);
        }
        self.curved_direction_to_pixel_with_jacobian(d)
    }

    /// The lens as the pinhole it is at k = 1, `None` for any other k: for callers that
    /// test k once for many points (the pose solver), not once a point.
    #[inline(always)]
    #[must_use]
    pub fn as_rectilinear(&self) -> Option<Rectilinear<'_>> {
        (self.k == 1.0).then_some(Rectilinear(self))
    }

    /// Rectilinear everywhere, and any lens near its front pole: p = c + f·(d_x, d_y)/d_z and
    /// its Jacobian, for d_z > 0.
    #[inline(always)]
    fn pinhole_with_jacobian(&self, d: DVec3) -> (DVec2, [DVec3; 2]) {
        let inverse_z = 1.0 / d.z;
        let scale = self.focal_px * inverse_z;
        let pixel = DVec2::new(self.cx + d.x * scale, self.cy + d.y * scale);
        let jx = DVec3::new(scale, 0.0, -scale * d.x * inverse_z);
        let jy = DVec3::new(0.0, scale, -scale * d.y * inverse_z);
        (pixel, [jx, jy])
    }

    /// [`UniversalLens::direction_to_pixel_with_jacobian`] for k ≠ 1.
    fn curved_direction_to_pixel_with_jacobian(&self, d: DVec3) -> Option<(DVec2, [DVec3; 2])> {
        let lateral = DVec2::new(d.x, d.y);
        let rho = lateral.length();
        let pixel = self.direction_to_pixel(d)?;
        let norm2 = d.length_squared();
        if rho < 1e-12 * norm2.sqrt() {
            let (_, jacobian) = self.pinhole_with_jacobian(d);
            return Some((pixel, jacobian));
        }
        let theta = rho.atan2(d.z);
        let radius = self.radius_of_theta(theta)?;
        let dr_dtheta = self.radius_derivative(theta);
        let unit = lateral / rho;
        let grad_theta = DVec3::new(d.z * unit.x, d.z * unit.y, -rho) / norm2;
        let grad_rho = DVec3::new(unit.x, unit.y, 0.0);
        let g = radius / rho;
        let grad_g = (grad_theta * dr_dtheta - grad_rho * g) / rho;
        let jx = DVec3::new(g, 0.0, 0.0) + grad_g * d.x;
        let jy = DVec3::new(0.0, g, 0.0) + grad_g * d.y;
        Some((pixel, [jx, jy]))
    }

    /// dr/dθ in pixels per radian: f/cos²(kθ), f, f·cos(|k|θ).
    #[must_use]
    pub fn radius_derivative(&self, theta: f64) -> f64 {
        let k = self.k;
        self.focal_px
            * if k > 0.0 {
                let c = (k * theta).cos();
                1.0 / (c * c)
            } else if k < 0.0 {
                (k.abs() * theta).cos()
            } else {
                1.0
            }
    }
}

/// A [`UniversalLens`] at k = 1, the rectilinear (pinhole) model r = f·tan θ, from
/// [`UniversalLens::as_rectilinear`]: its mappings without the test of k, which
/// [`UniversalLens`]'s own run first and then call these.
#[derive(Clone, Copy, Debug)]
pub struct Rectilinear<'a>(&'a UniversalLens);

impl Rectilinear<'_> {
    /// [`UniversalLens::pixel_to_direction`] at k = 1: (sin θ·d/r, cos θ) with tan θ = r/f is
    /// exactly ‖(d, f)‖ for the offset d from the principal point.
    #[inline(always)]
    #[must_use]
    pub fn pixel_to_direction(self, pixel: DVec2) -> Option<DVec3> {
        self.pixel_to_ray(pixel).map(DVec3::normalize)
    }

    /// The ray (d, f) of a pixel at offset d from the principal point, not normalised:
    /// [`Rectilinear::pixel_to_direction`] is its normalisation, bit for bit. For work that does
    /// not need unit rays (the pose's closed form: its cross products and its plane meet the
    /// rays' lengths only as positive factors), it spares a root and a division a ray.
    #[inline(always)]
    #[must_use]
    pub fn pixel_to_ray(self, pixel: DVec2) -> Option<DVec3> {
        let lens = self.0;
        let offset = pixel - DVec2::new(lens.cx, lens.cy);
        offset
            .is_finite()
            .then(|| DVec3::new(offset.x, offset.y, lens.focal_px))
    }

    /// [`UniversalLens::direction_to_pixel`] at k = 1: r = f·tan θ = f·ρ/z, defined in front of
    /// the camera only (θ < 90°).
    #[inline(always)]
    #[must_use]
    pub fn direction_to_pixel(self, direction: DVec3) -> Option<DVec2> {
        (is_finite3(direction) & (direction.z > 0.0)).then(|| self.pinhole_pixel(direction))
    }

    /// [`Rectilinear::direction_to_pixel`] of four directions, `None` where any has none, with
    /// one domain test for the four: every coordinate finite (the products d·0 summed stay 0)
    /// and every z positive. The pixels are the ones the four calls give.
    #[inline(always)]
    #[must_use]
    pub fn directions_to_pixels(self, directions: &[DVec3; 4]) -> Option<[DVec2; 4]> {
        let [a, b, c, d] = *directions;
        let finite = is_finite3(a * 0.0 + b * 0.0 + c * 0.0 + d * 0.0);
        let in_front = (a.z > 0.0) & (b.z > 0.0) & (c.z > 0.0) & (d.z > 0.0);
        if finite & in_front {
            Some([
                self.pinhole_pixel(a),
                self.pinhole_pixel(b),
                self.pinhole_pixel(c),
                self.pinhole_pixel(d),
            ])
        } else {
            None
        }
    }

    /// r = f·tan θ for a direction in the domain: c + (x, y)·f/z.
    #[inline(always)]
    fn pinhole_pixel(self, direction: DVec3) -> DVec2 {
        let lens = self.0;
        let lateral = DVec2::new(direction.x, direction.y);
        DVec2::new(lens.cx, lens.cy) + lateral * (lens.focal_px / direction.z)
    }

    /// [`UniversalLens::direction_to_pixel_with_jacobian`] at k = 1.
    #[inline(always)]
    #[must_use]
    pub fn direction_to_pixel_with_jacobian(self, d: DVec3) -> Option<(DVec2, [DVec3; 2])> {
        (is_finite3(d) & (d.z > 0.0)).then(|| self.0.pinhole_with_jacobian(d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The principal point may lie up to 64 picture sizes off the picture, not beyond; the
    /// lens's own constructor takes any finite one (the detection's cut views need it).
    #[test]
    fn the_principal_point_lies_near_its_picture() {
        assert!(check_principal_point(-0.5 - 64.0 * 640.0, 240.0, 640, 480).is_ok());
        assert!(
            check_principal_point(639.5 + 64.0 * 640.0, 479.5 + 64.0 * 480.0, 640, 480).is_ok()
        );
        let far = check_principal_point(639.5 + 64.0 * 640.0 + 1.0, 240.0, 640, 480).unwrap_err();
        assert!(
            far.to_string()
                .contains("field `cx`: 41600.5: the principal point"),
            "{far}"
        );
        let far = check_principal_point(320.0, -1e308, 640, 480).unwrap_err();
        assert!(far.to_string().contains("field `cy`: -1e308"), "{far}");
        assert!(UniversalLens::new(1.0, 300.0, 1e9, 240.0, 640, 480).is_ok());
        // A focal length that leaves the pixels beside the centre without a ray is refused.
        assert!(UniversalLens::new(-1.0, 0.9, 320.0, 240.0, 640, 480).is_err());
        assert!(UniversalLens::new(-1.0, 1.1, 320.0, 240.0, 640, 480).is_ok());
    }

    #[test]
    fn theta_max_matches_the_domain_table() {
        let cases = [
            (1.0, 90.0, false),
            (0.75, 120.0, false),
            (0.5, 180.0, false),
            (0.25, 180.0, true),
            (0.0, 180.0, true),
            (-0.25, 180.0, true),
            (-0.5, 180.0, true),
            (-0.75, 120.0, true),
            (-1.0, 90.0, true),
        ];
        for (k, deg, inclusive) in cases {
            let bound = ThetaMax::of(k);
            assert!((bound.angle.to_degrees() - deg).abs() < 1e-12, "k = {k}");
            assert_eq!(bound.inclusive, inclusive, "k = {k}");
        }
    }

    #[test]
    fn back_pole_has_no_pixel() {
        let lens = UniversalLens::from_fov(0.0, 360.0, FovAxis::Horizontal, 100, 100).unwrap();
        assert_eq!(lens.direction_to_pixel(DVec3::NEG_Z), None);
        assert_eq!(
            lens.direction_to_pixel(DVec3::Z),
            Some(DVec2::new(49.5, 49.5))
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for k in [1.0, 0.5, 0.0, -0.5, -1.0] {
            let lens = UniversalLens::from_fov(k, 170.0, FovAxis::Diagonal, 640, 480).unwrap();
            for d in [
                DVec3::new(0.3, -0.2, 0.9),
                DVec3::new(-0.5, 0.4, 0.2),
                DVec3::new(0.01, 0.0, 1.0),
            ] {
                let (_, jac) = lens.direction_to_pixel_with_jacobian(d).unwrap();
                for axis in 0..3 {
                    let mut step = DVec3::ZERO;
                    step[axis] = 1e-6;
                    let plus = lens.direction_to_pixel(d + step).unwrap();
                    let minus = lens.direction_to_pixel(d - step).unwrap();
                    let numeric = (plus - minus) / 2e-6;
                    assert!(
                        (numeric.x - jac[0][axis]).abs() < 1e-4 * (1.0 + numeric.x.abs()),
                        "k={k} d={d} axis={axis}"
                    );
                    assert!(
                        (numeric.y - jac[1][axis]).abs() < 1e-4 * (1.0 + numeric.y.abs()),
                        "k={k} d={d} axis={axis}"
                    );
                }
            }
        }
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Calibrated lenses: the camera models real calibration tools write (OpenCV, Kalibr, Basalt,
//! Gyroflow, camodocal), each as a map between a unit ray and a *normalised point* m, joined to
//! pixels by shared intrinsics (`camera-models.md` has the formulas and where each comes from):
//!
//! ```text
//! u = fx·m_x + skew·m_y + cx,   v = fy·m_y + cy
//! ```
//!
//! | model | parameters | domain | written by |
//! |---|---|---|---|
//! | `universal` | k | θ ≤ θ_max(k) | visphere (fx ≠ fy: anamorphic, non-square pixels) |
//! | `opencv` | k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [τx τy = 0]]]] | Z > 0, up to the radial fold | OpenCV, Kalibr `pinhole-radtan`, ROS `plumb_bob`/`rational_polynomial`, camodocal `PINHOLE` |
//! | `kb4` | k1 k2 k3 k4 | θ up to the polynomial's turning point, ≤ 180° | OpenCV fisheye, Kalibr `equidistant`, Basalt `kb4`, ROS `equidistant`, Gyroflow, camodocal `KANNALA_BRANDT` |
//! | `mei` | ξ, k1 k2 p1 p2 | s_z + ξ > 0 (and 1 + ξ s_z > 0 for ξ > 1) | `cv2.omnidir`, Kalibr `omni`, camodocal `MEI` |
//! | `ucm` | α | Z > −w·d | Basalt `ucm` |
//! | `eucm` | α, β | Z > −w·d_β | Basalt, Kalibr `eucm` |
//! | `double-sphere` | ξ, α | Z > −w2·d1 | Basalt, Kalibr `ds` |
//! | `fov` | w | all but the back pole | Kalibr `pinhole-fov`, Basalt `fov` |
//!
//! Every model's ray → m map and its inverse are f64 here, mirrored in WGSL by one shared module
//! per model in `shaders/shared/` and joined by `shaders/shared/lens.wgsl`; keep them in sync
//! (the GPU struct is [`crate::gpu::uniforms::LensGpu`]).

mod brown_conrady;
mod double_sphere;
mod eucm;
mod fov;
mod kb4;
mod mei;
mod ucm;

pub use brown_conrady::BrownConrady;
pub use double_sphere::DoubleSphere;
pub use eucm::Eucm;
pub use fov::Fov;
pub use kb4::Kb4;
pub use mei::Mei;
pub use ucm::Ucm;

use glam::{DVec2, DVec3};

/// The largest magnitude of a polynomial distortion coefficient (Brown–Conrady's k, p and s,
/// Kannala–Brandt's k): far past any calibration's (those of `tests/fixtures/calibrations` are
/// within ±0.36), and small enough that no term of a model or of its derivative overflows
/// inside the domain searched (r ≤ 100, θ ≤ π: |9 k θ⁸| and |3 k s³| stay below 10²⁸). A larger
/// one overflowed at the axis itself: 2·k2 = ∞ for k2 = 10³⁰⁸, times r² = 0, gave a NaN Jacobian
/// (the fuzzer's detection_views input, a lens with no detection view).
pub const MAX_DISTORTION_COEFFICIENT: f64 = 1e12;

/// The most `fx` and `fy` may differ, as a ratio either way: a pixel this many times taller than
/// wide (or wider than tall). Real sensors' pixels are square within a percent, and the widest
/// anamorphic squeeze is 2x; past this the picture is a line of the sphere (the
/// detection_views fuzz target's input had fy = 4.8·10⁹ fx: its 48 rows spanned 3·10⁻¹⁰ rad, and
/// no marker fits there).
pub const MAX_PIXEL_ASPECT: f64 = 100.0;

/// The first of `coefficients` that is not finite or is larger than
/// [`MAX_DISTORTION_COEFFICIENT`], as the reason the model is refused.
pub(crate) fn out_of_range_coefficient(coefficients: &[f64]) -> Option<String> {
    coefficients.iter().find_map(|&c| {
        if !c.is_finite() {
            Some(format!("coefficient {c} is not finite"))
        } else if c.abs() > MAX_DISTORTION_COEFFICIENT {
            Some(format!(
                "coefficient {c:e} is out of range: at most {MAX_DISTORTION_COEFFICIENT:e} in magnitude"
            ))
        } else {
            None
        }
    })
}

/// The root of a function increasing on [lo, hi] (`value(x)` returns (f(x), f′(x))), from
/// `start`: Newton steps, bisection wherever a step would leave the bracket, until |f| is below
/// `tolerance` or the bracket closes.
pub(crate) fn monotone_root(
    value: impl Fn(f64) -> (f64, f64),
    (mut lo, mut hi): (f64, f64),
    start: f64,
    tolerance: f64,
) -> f64 {
    let mut x = start.clamp(lo, hi);
    for _ in 0..100 {
        let (f, slope) = value(x);
        if f.abs() <= tolerance {
            break;
        }
        if f > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let next = x - f / slope;
        x = if next > lo && next < hi {
            next
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= f64::EPSILON * hi.abs() {
            break;
        }
    }
    x
}

/// The normalised point of a radially symmetric model: m = r_d·(X, Y)/ρ for a ray off the axis,
/// with `radius(ρ, Z)` giving r_d (`None` outside the domain); the origin on the front pole;
/// nothing on the back pole (no azimuth) or for a ray that is not finite.
pub(crate) fn radial_point(
    d: DVec3,
    radius: impl FnOnce(f64, f64) -> Option<f64>,
) -> Option<DVec2> {
    let lateral = DVec2::new(d.x, d.y);
    let rho = lateral.length();
    if !(rho.is_finite() && d.z.is_finite()) {
        return None;
    }
    if rho == 0.0 {
        return (d.z > 0.0).then_some(DVec2::ZERO);
    }
    radius(rho, d.z).map(|r_d| lateral * (r_d / rho))
}

use super::universal::{
    ThetaMax, blind_pixel_beside_centre, radius_over_focal, theta_of_radius_over_focal,
};
use crate::Compact;
use crate::error::{Error, Result};

/// Relative step of the numeric projection Jacobian (central differences in f64: about 1e-10
/// relative error, far below what a Gauss–Newton step needs).
const JACOBIAN_STEP: f64 = 1e-6;

/// A model's map between unit rays and normalised points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraModel {
    /// Fober's universal model, r/f = tan(kθ)/k, θ, sin(|k|θ)/|k|.
    Universal {
        /// k ∈ [−1, 1].
        k: f64,
    },
    /// OpenCV's pinhole with Brown–Conrady, rational and thin-prism distortion.
    OpenCv(BrownConrady),
    /// Kannala–Brandt.
    Kb4(Kb4),
    /// Mei's unified omnidirectional model.
    Mei(Mei),
    /// The unified camera model.
    Ucm(Ucm),
    /// The extended unified camera model.
    Eucm(Eucm),
    /// The double sphere model.
    DoubleSphere(DoubleSphere),
    /// The FOV model.
    Fov(Fov),
}

/// The model names a lens file may give (besides `vector-map`).
pub const MODEL_NAMES: [&str; 8] = [
    "universal",
    "opencv",
    "kb4",
    "mei",
    "ucm",
    "eucm",
    "double-sphere",
    "fov",
];

impl CameraModel {
    /// OpenCV's pinhole distortion from its `distCoeffs` (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3
    /// s4 [tx ty]]]]: 4, 5, 8, 12 or 14 numbers; the tilt terms only zero), or why not.
    pub fn opencv(coefficients: &[f64]) -> std::result::Result<CameraModel, String> {
        if ![4, 5, 8, 12, 14].contains(&coefficients.len()) {
            return Err(format!(
                "{} distortion coefficients, expected 4, 5, 8, 12 or 14",
                coefficients.len()
            ));
        }
        if coefficients.len() == 14 && (coefficients[12] != 0.0 || coefficients[13] != 0.0) {
            return Err(format!(
                "the tilted-sensor terms tx = {}, ty = {} are not supported (only zero)",
                coefficients[12], coefficients[13]
            ));
        }
        BrownConrady::new(&coefficients[..coefficients.len().min(12)]).map(CameraModel::OpenCv)
    }

    /// OpenCV's fisheye (`cv2.fisheye`) distortion from its `D` (k1 k2 k3 k4): Kannala–Brandt.
    pub fn opencv_fisheye(d: &[f64]) -> std::result::Result<CameraModel, String> {
        match d {
            [k1, k2, k3, k4] => Kb4::new([*k1, *k2, *k3, *k4]).map(CameraModel::Kb4),
            _ => Err(format!(
                "{} fisheye distortion coefficients, expected 4 (k1 k2 k3 k4)",
                d.len()
            )),
        }
    }

    /// The `model = "..."` name of this model in a lens file.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            CameraModel::Universal { .. } => "universal",
            CameraModel::OpenCv(_) => "opencv",
            CameraModel::Kb4(_) => "kb4",
            CameraModel::Mei(_) => "mei",
            CameraModel::Ucm(_) => "ucm",
            CameraModel::Eucm(_) => "eucm",
            CameraModel::DoubleSphere(_) => "double-sphere",
            CameraModel::Fov(_) => "fov",
        }
    }

    /// The normalised point of ray `d` (any length), or `None` outside the model's domain.
    #[must_use]
    pub fn project(&self, d: DVec3) -> Option<DVec2> {
        match self {
            CameraModel::Universal { k } => {
                let lateral = DVec2::new(d.x, d.y);
                let rho = lateral.length();
                if !(rho.is_finite() && d.z.is_finite()) {
                    return None;
                }
                if *k == 1.0 || rho == 0.0 {
                    return (d.z > 0.0).then(|| lateral / d.z);
                }
                radius_over_focal(rho.atan2(d.z), *k).map(|r| lateral * (r / rho))
            }
            CameraModel::OpenCv(distortion) => {
                if !(d.z > 0.0 && d.is_finite()) {
                    return None;
                }
                distortion.distort(DVec2::new(d.x, d.y) / d.z)
            }
            CameraModel::Kb4(model) => model.project(d),
            CameraModel::Mei(model) => model.project(d),
            CameraModel::Ucm(model) => model.project(d),
            CameraModel::Eucm(model) => model.project(d),
            CameraModel::DoubleSphere(model) => model.project(d),
            CameraModel::Fov(model) => model.project(d),
        }
    }

    /// The unit ray of normalised point `m`, or `None` outside the model's domain.
    #[must_use]
    pub fn unproject(&self, m: DVec2) -> Option<DVec3> {
        match self {
            CameraModel::Universal { k } => {
                if *k == 1.0 {
                    return m.is_finite().then(|| DVec3::new(m.x, m.y, 1.0).normalize());
                }
                let r = m.length();
                let theta = theta_of_radius_over_focal(r, *k)?;
                if r == 0.0 {
                    return Some(DVec3::Z);
                }
                let (sin, cos) = theta.sin_cos();
                let lateral = m * (sin / r);
                Some(DVec3::new(lateral.x, lateral.y, cos))
            }
            CameraModel::OpenCv(distortion) => {
                let p = distortion.undistort(m)?;
                Some(DVec3::new(p.x, p.y, 1.0).normalize())
            }
            CameraModel::Kb4(model) => model.unproject(m),
            CameraModel::Mei(model) => model.unproject(m),
            CameraModel::Ucm(model) => model.unproject(m),
            CameraModel::Eucm(model) => model.unproject(m),
            CameraModel::DoubleSphere(model) => model.unproject(m),
            CameraModel::Fov(model) => model.unproject(m),
        }
    }

    /// An upper bound on the incidence angle any ray of the model's domain has, radians.
    #[must_use]
    pub fn theta_bound(&self) -> f64 {
        use std::f64::consts::{FRAC_PI_2, PI};
        match self {
            CameraModel::Universal { k } => ThetaMax::of(*k).angle,
            CameraModel::OpenCv(_) => FRAC_PI_2,
            CameraModel::Kb4(model) => model.theta_max,
            _ => PI,
        }
    }
}

/// Focal lengths, principal point and skew of a calibrated lens, in pixels, and its picture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x (OpenCV pixels: the top-left pixel's centre is (0, 0)).
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
    /// K\[0\]\[1\], pixels: u gains skew·m_y (OpenCV fisheye's α is skew/fx).
    pub skew: f64,
    /// Picture width in pixels.
    pub width: u32,
    /// Picture height in pixels.
    pub height: u32,
}

impl Intrinsics {
    /// Checks intrinsics a user gave (a calibration file, the Python package's K): the
    /// principal point near the picture ([`crate::lens::check_principal_point`]) and the focal
    /// lengths at most [`crate::lens::MAX_FOCAL_PX`] ([`crate::lens::check_focal_lengths`]).
    /// visphere's own cut views are not checked so.
    pub fn check_given(&self) -> Result<()> {
        crate::lens::check_principal_point(self.cx, self.cy, self.width, self.height)?;
        crate::lens::check_focal_lengths(&[("fx", self.fx), ("fy", self.fy)])
    }

    /// The intrinsics of OpenCV's camera matrix K = [fx s cx; 0 fy cy; 0 0 1] (row-major) for
    /// `width` x `height` pictures, or why `k` is not one.
    pub fn from_camera_matrix(
        k: &[f64; 9],
        width: u32,
        height: u32,
    ) -> std::result::Result<Intrinsics, String> {
        if k.iter().any(|v| !v.is_finite()) {
            return Err("the camera matrix has a value that is not finite".into());
        }
        if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || (k[8] - 1.0).abs() > 1e-12 {
            return Err("not a camera matrix [fx s cx; 0 fy cy; 0 0 1]".into());
        }
        Ok(Intrinsics {
            fx: k[0],
            fy: k[4],
            cx: k[2],
            cy: k[5],
            skew: k[1],
            width,
            height,
        })
    }

    /// The pixel of normalised point m.
    #[must_use]
    pub fn pixel(&self, m: DVec2) -> DVec2 {
        DVec2::new(
            self.fx * m.x + self.skew * m.y + self.cx,
            self.fy * m.y + self.cy,
        )
    }

    /// The normalised point of a pixel.
    #[must_use]
    pub fn normalised(&self, pixel: DVec2) -> DVec2 {
        let my = (pixel.y - self.cy) / self.fy;
        DVec2::new((pixel.x - self.cx - self.skew * my) / self.fx, my)
    }

    /// The intrinsics of the same lens on pictures `width` x `height` of the same aspect
    /// ([`same_aspect`]): with sx = W′/W and sy = H′/H, f′x = sx·fx, c′x = sx·(cx + ½) − ½ (the
    /// pixel-centre-aware scaling), skew′ = sx·skew, and likewise in y.
    pub fn scaled(&self, width: u32, height: u32) -> Result<(Intrinsics, f64)> {
        let sx = f64::from(width) / f64::from(self.width);
        let sy = f64::from(height) / f64::from(self.height);
        if !same_aspect((self.width, self.height), (width, height)) {
            return Err(Error::InvalidInput(format!(
                "cannot scale a {}x{} calibration to {width}x{height}: the aspect ratio differs \
                 (x scale {sx}, y scale {sy}), by more than rounding each side to a pixel; crop \
                 the pictures to the calibration's aspect first",
                self.width, self.height
            )));
        }
        Ok((
            Intrinsics {
                fx: self.fx * sx,
                fy: self.fy * sy,
                cx: sx * (self.cx + 0.5) - 0.5,
                cy: sy * (self.cy + 0.5) - 0.5,
                skew: self.skew * sx,
                width,
                height,
            },
            sx,
        ))
    }
}

/// Whether pictures of `to` pixels can be pictures of `from` pixels resized: both scales,
/// sx = W′/W and sy = H′/H, are one scale s with each side rounded to a pixel,
/// |sx − sy| ≤ ½/W + ½/H (640x480 to 213x160, a third, sx = 0.3328, sy = 0.3333), or within
/// 0.1 % of each other (for large pictures, whose rounding is finer than a resizer's own
/// choices). A side of 0 is no picture.
#[must_use]
pub fn same_aspect(from: (u32, u32), to: (u32, u32)) -> bool {
    if from.0 == 0 || from.1 == 0 || to.0 == 0 || to.1 == 0 {
        return false;
    }
    let (w, h) = (f64::from(from.0), f64::from(from.1));
    let sx = f64::from(to.0) / w;
    let sy = f64::from(to.1) / h;
    let rounding = 0.5 / w + 0.5 / h;
    (sx - sy).abs() <= rounding.max(1e-3 * sx.max(sy))
}

/// A lens of any calibrated model: its model and its intrinsics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibratedLens {
    /// The model.
    pub model: CameraModel,
    /// Focal lengths, principal point, skew, picture size.
    pub intrinsics: Intrinsics,
}

/// An [`Error::InvalidLens`] for a lens built in code.
fn invalid(field: &'static str, reason: String) -> Error {
    Error::InvalidLens {
        source_name: "lens".into(),
        field,
        reason,
    }
}

impl CalibratedLens {
    /// A lens, checked: positive finite focal lengths, finite principal point and skew, a size
    /// within [`super::MAX_LENS_PIXELS`].
    pub fn new(model: CameraModel, intrinsics: Intrinsics) -> Result<Self> {
        let Intrinsics {
            fx,
            fy,
            cx,
            cy,
            skew,
            width,
            height,
        } = intrinsics;
        for (field, value) in [("fx", fx), ("fy", fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(
                    field,
                    format!("{} is not a positive focal length", Compact(value)),
                ));
            }
        }
        let aspect = fy / fx;
        if !(1.0 / MAX_PIXEL_ASPECT..=MAX_PIXEL_ASPECT).contains(&aspect) {
            return Err(invalid(
                "fy",
                format!(
                    "{} is {aspect:.3e} times fx ({}): fx and fy may differ at most \
                     {MAX_PIXEL_ASPECT} times (a pixel's aspect ratio)",
                    Compact(fy),
                    Compact(fx)
                ),
            ));
        }
        for (field, value) in [("cx", cx), ("cy", cy), ("skew", skew)] {
            if !value.is_finite() {
                return Err(invalid(field, format!("{} is not finite", Compact(value))));
            }
        }
        super::universal::check_size(width, height)?;
        if let CameraModel::Universal { k } = model
            && !(-1.0..=1.0).contains(&k)
        {
            return Err(invalid("k", format!("{} is outside [-1, 1]", Compact(k))));
        }
        let lens = CalibratedLens { model, intrinsics };
        lens.check_sees_beside_its_centre()?;
        Ok(lens)
    }

    /// An error where a pixel beside the principal point has no ray
    /// ([`super::universal::blind_pixel_beside_centre`]): an EUCM lens with β = 10¹² has an
    /// image of radius f/√(β(2α − 1)), a millionth of f. Such a lens sees nothing (no view of it
    /// can hold a marker, no picture through it shows more than its centre), so it is refused
    /// here.
    fn check_sees_beside_its_centre(&self) -> Result<()> {
        let i = &self.intrinsics;
        let Some(pixel) =
            blind_pixel_beside_centre(DVec2::new(i.cx, i.cy), (i.width, i.height), |p| {
                self.pixel_to_direction(p).is_some()
            })
        else {
            return Ok(());
        };
        // A focal length under a pixel shrinks any bounded image; otherwise the model's own
        // parameter does (β, the distortion's coefficients, α, w).
        let field = if i.fx.min(i.fy) < 1.0 {
            "fx"
        } else {
            match self.model {
                CameraModel::Universal { .. } => "k",
                CameraModel::OpenCv(_) | CameraModel::Kb4(_) | CameraModel::Mei(_) => "distortion",
                CameraModel::Ucm(_) | CameraModel::DoubleSphere(_) => "alpha",
                CameraModel::Eucm(_) => "beta",
                CameraModel::Fov(_) => "w",
            }
        };
        Err(invalid(
            field,
            format!(
                "the pixel ({}, {}) beside the principal point has no ray: this lens ({}) maps \
                 all it sees within a pixel of its centre",
                Compact(pixel.x),
                Compact(pixel.y),
                self.describe()
            ),
        ))
    }

    /// Picture width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.intrinsics.width
    }

    /// Picture height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.intrinsics.height
    }

    /// Whether a pixel position lies on the picture, [−0.5, W − 0.5] × [−0.5, H − 0.5].
    #[must_use]
    pub fn contains_pixel(&self, pixel: DVec2) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x <= f64::from(self.width()) - 0.5
            && pixel.y <= f64::from(self.height()) - 0.5
    }

    /// Unit incidence vector of a pixel, or `None` outside the model's domain.
    #[must_use]
    pub fn pixel_to_direction(&self, pixel: DVec2) -> Option<DVec3> {
        self.model.unproject(self.intrinsics.normalised(pixel))
    }

    /// Pixel of a direction (any length > 0), or `None` outside the model's domain.
    #[must_use]
    pub fn direction_to_pixel(&self, direction: DVec3) -> Option<DVec2> {
        self.model
            .project(direction)
            .map(|m| self.intrinsics.pixel(m))
            .filter(|p| p.is_finite())
    }

    /// Pixel of a direction with ∂pixel/∂direction (rows x, y): analytic for OpenCV's pinhole
    /// model, by the chain pixel = A·distort(p), p = (x, y)/z, with A = [fx skew; 0 fy] and
    /// ∂p/∂d = [1/z 0 −p_x/z; 0 1/z −p_y/z]; by central differences for the other models.
    #[must_use]
    pub fn direction_to_pixel_with_jacobian(&self, d: DVec3) -> Option<(DVec2, [DVec3; 2])> {
        match &self.model {
            CameraModel::OpenCv(distortion) => self.opencv_projection_with_jacobian(distortion, d),
            _ => {
                super::numeric_projection_jacobian(|d| self.direction_to_pixel(d), d, JACOBIAN_STEP)
            }
        }
    }

    /// [`CalibratedLens::direction_to_pixel_with_jacobian`] for OpenCV's model (`distortion`
    /// its own), inline: the pose solver's inner loop for OpenCV calibrations.
    #[inline(always)]
    pub(crate) fn opencv_projection_with_jacobian(
        &self,
        distortion: &BrownConrady,
        d: DVec3,
    ) -> Option<(DVec2, [DVec3; 2])> {
        if !(d.z > 0.0 && d.is_finite()) {
            return None;
        }
        let inv_z = 1.0 / d.z;
        let p = DVec2::new(d.x, d.y) * inv_z;
        let (m, jacobian) = distortion.distort_in_domain(p)?;
        let i = &self.intrinsics;
        let pixel = Some(i.pixel(m)).filter(|p| p.is_finite())?;
        let a = glam::DMat2::from_cols(DVec2::new(i.fx, 0.0), DVec2::new(i.skew, i.fy));
        let g = a * jacobian;
        let row = |r: usize| {
            let (gx, gy) = (g.x_axis[r], g.y_axis[r]);
            DVec3::new(gx * inv_z, gy * inv_z, -(gx * p.x + gy * p.y) * inv_z)
        };
        Some((pixel, [row(0), row(1)]))
    }

    /// The same lens on pictures `width` x `height` of the same aspect, and the scale applied.
    pub fn scaled(&self, width: u32, height: u32) -> Result<(CalibratedLens, f64)> {
        let (intrinsics, scale) = self.intrinsics.scaled(width, height)?;
        Ok((CalibratedLens::new(self.model, intrinsics)?, scale))
    }

    /// A one-line description for file headers and logs.
    #[must_use]
    pub fn describe(&self) -> String {
        let i = &self.intrinsics;
        let parameters = match &self.model {
            CameraModel::Universal { k } => format!("k={}", Compact(*k)),
            CameraModel::OpenCv(d) => format!("distortion={:?}", d.coefficients),
            CameraModel::Kb4(m) => format!("k={:?}", m.k),
            CameraModel::Mei(m) => format!(
                "xi={} distortion={:?}",
                Compact(m.xi),
                &m.distortion.coefficients[..4]
            ),
            CameraModel::Ucm(m) => format!("alpha={}", Compact(m.alpha)),
            CameraModel::Eucm(m) => {
                format!("alpha={} beta={}", Compact(m.alpha), Compact(m.beta))
            }
            CameraModel::DoubleSphere(m) => {
                format!("xi={} alpha={}", Compact(m.xi), Compact(m.alpha))
            }
            CameraModel::Fov(m) => format!("w={}", Compact(m.w)),
        };
        format!(
            "{} {parameters} fx={} fy={} cx={} cy={} skew={} width={} height={}",
            self.model.name(),
            Compact(i.fx),
            Compact(i.fy),
            Compact(i.cx),
            Compact(i.cy),
            Compact(i.skew),
            i.width,
            i.height
        )
    }
}

impl From<&super::UniversalLens> for CalibratedLens {
    /// The universal lens as a calibrated lens with fx = fy = its focal length.
    fn from(lens: &super::UniversalLens) -> Self {
        CalibratedLens {
            model: CameraModel::Universal { k: lens.k },
            intrinsics: Intrinsics {
                fx: lens.focal_px,
                fy: lens.focal_px,
                cx: lens.cx,
                cy: lens.cy,
                skew: 0.0,
                width: lens.width,
                height: lens.height,
            },
        }
    }
}

impl From<super::UniversalLens> for CalibratedLens {
    fn from(lens: super::UniversalLens) -> Self {
        CalibratedLens::from(&lens)
    }
}

impl From<&CalibratedLens> for CalibratedLens {
    fn from(lens: &CalibratedLens) -> Self {
        *lens
    }
}

#[cfg(test)]
mod tests {
    use super::same_aspect;

    /// A resize that rounds each side to a pixel keeps the aspect (a third of VGA, 213x160, was
    /// refused at 0.16 % by a bare 0.1 % rule); another aspect, a turned picture and no picture
    /// do not.
    #[test]
    fn the_same_aspect_is_the_same_to_a_pixels_rounding() {
        for (from, to) in [
            ((640, 480), (213, 160)),
            ((640, 480), (1280, 960)),
            ((752, 480), (376, 240)),
            ((4032, 3024), (1008, 756)),
            ((4056, 3040), (1352, 1013)),
            ((1920, 1080), (1919, 1080)),
        ] {
            assert!(same_aspect(from, to), "{from:?} -> {to:?}");
        }
        for (from, to) in [
            ((640, 480), (1920, 1080)),
            ((640, 480), (480, 640)),
            ((640, 480), (215, 160)),
            ((1920, 1080), (1900, 1080)),
            ((640, 480), (0, 0)),
            ((0, 480), (640, 480)),
        ] {
            assert!(!same_aspect(from, to), "{from:?} -> {to:?}");
        }
    }
}

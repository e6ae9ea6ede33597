// SPDX-License-Identifier: MIT OR Apache-2.0
//! The rules a quad rectification is planned by, given what the user knows: the principal
//! point's default, the aspect ratio (given, or recovered from the focal length the quad
//! implies), the output size, and the field of view a focal length means for the picture.

use glam::DVec2;

use super::{FocalUndefined, affine_aspect, true_aspect};

/// The principal point where none is given: the picture's centre, ((W − 1)/2, (H − 1)/2) in
/// OpenCV pixels.
#[must_use]
pub fn picture_centre((width, height): (u32, u32)) -> DVec2 {
    DVec2::new(
        (f64::from(width) - 1.0) / 2.0,
        (f64::from(height) - 1.0) / 2.0,
    )
}

/// How far off the picture a principal point may lie, in the picture's own width and height:
/// a crop moves it off the picture, but far beyond the vanishing points' geometry is lost to
/// rounding (at 10²⁰⁰ px a quad in perspective "showed no perspective").
pub const PRINCIPAL_POINT_REACH: f64 = 1.0;

/// Checks a principal point given for a `width` x `height` picture: finite, and within
/// [`PRINCIPAL_POINT_REACH`] picture sizes of the picture, x in [−W, 2W − 1], y in [−H, 2H − 1].
pub fn check_principal_point(point: DVec2, (width, height): (u32, u32)) -> Result<(), String> {
    let (w, h) = (f64::from(width), f64::from(height));
    let (r, k) = (PRINCIPAL_POINT_REACH, 1.0 + PRINCIPAL_POINT_REACH);
    let within = |v: f64, side: f64| (-r * side..=k * side - 1.0).contains(&v);
    if !point.is_finite() {
        return Err("the principal point must be finite".into());
    }
    if !(within(point.x, w) && within(point.y, h)) {
        return Err(format!(
            "the principal point ({:?}, {:?}) is more than the picture's size off the {width}x{height} picture (x from {} to {}, y from {} to {})",
            point.x,
            point.y,
            -r * w,
            k * w - 1.0,
            -r * h,
            k * h - 1.0
        ));
    }
    Ok(())
}

/// The rectangle's aspect ratio (width / height) that its corners and a focal length imply:
/// rays onto the plane with the true focal length; the affine aspect where the quad has no
/// perspective (both vanishing points at infinity); `None` where the focal length is undefined
/// for another reason.
#[must_use]
pub fn implied_aspect(
    corners: &[DVec2; 4],
    principal: DVec2,
    focal_px: Result<f64, FocalUndefined>,
) -> Option<f64> {
    match focal_px {
        Ok(f) => true_aspect(corners, principal, f),
        Err(FocalUndefined::NoPerspective) => Some(affine_aspect(corners)),
        Err(_) => None,
    }
}

/// Why `--aspect auto` cannot be served.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AspectUnknown {
    /// The focal length is undefined, so the aspect cannot be recovered.
    #[error(
        "the aspect ratio (`--aspect auto`) needs the focal length, but {0}; give the aspect \
         or the focal length (`--aspect`, `--focal-px`; `aspect=`, `focal_px=` in Python)"
    )]
    NoFocal(FocalUndefined),
    /// The rays do not reach the rectangle's plane with this focal length.
    #[error("the aspect ratio cannot be recovered with this focal length")]
    NotRecoverable,
}

/// The aspect to rectify to: `given`, or the one implied by `focal_px`.
pub fn choose_aspect(
    corners: &[DVec2; 4],
    principal: DVec2,
    given: Option<f64>,
    focal_px: Result<f64, FocalUndefined>,
) -> Result<f64, AspectUnknown> {
    if let Some(aspect) = given {
        return Ok(aspect);
    }
    if let Err(reason) = focal_px
        && reason != FocalUndefined::NoPerspective
    {
        return Err(AspectUnknown::NoFocal(reason));
    }
    implied_aspect(corners, principal, focal_px).ok_or(AspectUnknown::NotRecoverable)
}

/// How the output's size is asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OutputSize {
    /// As wide as the quad's longer horizontal side, the height from the aspect.
    FitQuad,
    /// This width, the height from the aspect.
    Width(u32),
    /// This height, the width from the aspect.
    Height(u32),
    /// Exactly this size (the aspect then only shapes the rectangle's content).
    Exact(u32, u32),
    /// A physical size times pixels per unit.
    PerUnit {
        /// Width in the user's unit.
        width: f64,
        /// Height in the user's unit.
        height: f64,
        /// Output pixels per unit.
        pixels_per_unit: f64,
    },
}

/// The output's size in pixels, at least 1 x 1.
#[must_use]
pub fn output_size(corners: &[DVec2; 4], aspect: f64, request: OutputSize) -> (u32, u32) {
    let px = |v: f64| v.round().clamp(1.0, f64::from(u32::MAX)) as u32;
    match request {
        OutputSize::Exact(w, h) => (w.max(1), h.max(1)),
        OutputSize::Width(w) => (w.max(1), px(f64::from(w) / aspect)),
        OutputSize::Height(h) => (px(f64::from(h) * aspect), h.max(1)),
        OutputSize::PerUnit {
            width,
            height,
            pixels_per_unit,
        } => (px(width * pixels_per_unit), px(height * pixels_per_unit)),
        OutputSize::FitQuad => {
            let longest = (corners[1] - corners[0])
                .length()
                .max((corners[2] - corners[3]).length());
            (px(longest), px(longest / aspect))
        }
    }
}

/// Fields of view of a pinhole picture, degrees.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FieldOfView {
    /// Between the left and right edges.
    pub horizontal: f64,
    /// Between the top and bottom edges.
    pub vertical: f64,
    /// Between the top-left and bottom-right corners.
    pub diagonal: f64,
}

/// The fields of view of a `width` x `height` rectilinear picture with focal length `f` pixels
/// and principal point `principal`: across [−0.5, W − 0.5] the angle is
/// atan((c − lo)/f) + atan((hi − c)/f), and likewise down and along the diagonal.
#[must_use]
pub fn pinhole_field_of_view(principal: DVec2, (width, height): (u32, u32), f: f64) -> FieldOfView {
    let span =
        |c: f64, lo: f64, hi: f64| (((c - lo) / f).atan() + ((hi - c) / f).atan()).to_degrees();
    let (fw, fh) = (f64::from(width), f64::from(height));
    let c = principal + DVec2::splat(0.5);
    let to_corner = |x: f64, y: f64| (DVec2::new(x, y) - c).length();
    FieldOfView {
        horizontal: span(principal.x, -0.5, fw - 0.5),
        vertical: span(principal.y, -0.5, fh - 0.5),
        diagonal: ((to_corner(0.0, 0.0) / f).atan() + (to_corner(fw, fh) / f).atan()).to_degrees(),
    }
}

/// What the user asks of a quad's rectification (`visphere rectify-quad`'s options, the Python
/// package's `rectify_quad` arguments).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RectifyRequest {
    /// The rectangle's aspect ratio (width / height); `None`: recovered from the focal length.
    pub aspect: Option<f64>,
    /// The principal point; `None`: the picture's centre.
    pub principal_point: Option<DVec2>,
    /// A known focal length in pixels, used instead of the estimate to recover the aspect.
    pub focal_px: Option<f64>,
    /// How the output's size is chosen.
    pub output: OutputSize,
    /// Keep the whole frame around the rectangle instead of the rectangle alone.
    pub keep_frame: bool,
}

impl Default for RectifyRequest {
    fn default() -> Self {
        RectifyRequest {
            aspect: None,
            principal_point: None,
            focal_px: None,
            output: OutputSize::FitQuad,
            keep_frame: false,
        }
    }
}

/// Why a rectification cannot be planned.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RectifyError {
    /// The quad itself.
    #[error(transparent)]
    Quad(#[from] super::QuadError),
    /// The aspect ratio can be neither given nor recovered.
    #[error(transparent)]
    Aspect(#[from] AspectUnknown),
    /// An option out of range, named.
    #[error("{0}")]
    Option(String),
}

/// A planned rectification: the warp and what it was chosen from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RectifyPlan {
    /// Maps output pixels to source pixels (what the warp samples through).
    pub output_to_source: glam::DMat3,
    /// Output width, pixels.
    pub width: u32,
    /// Output height, pixels.
    pub height: u32,
    /// The aspect ratio rectified to.
    pub aspect: f64,
    /// Whether it was given (else recovered).
    pub aspect_given: bool,
    /// The focal length the quad implies (or the one given), or why there is none.
    pub focal_px: Result<f64, FocalUndefined>,
    /// The principal point used.
    pub principal_point: DVec2,
}

/// The rectification of the quad `corners` (A top-left, B top-right, C bottom-right,
/// D bottom-left) in a `picture` (width, height) rectilinear picture, as `request` asks.
pub fn plan_rectification(
    corners: &[DVec2; 4],
    picture: (u32, u32),
    request: &RectifyRequest,
) -> Result<RectifyPlan, RectifyError> {
    super::check_quad(corners, Some(picture))?;
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if let Some(aspect) = request.aspect
        && !positive(aspect)
    {
        return Err(RectifyError::Option(format!(
            "the aspect ratio must be positive and finite, got {}",
            crate::Compact(aspect)
        )));
    }
    if let Some(f) = request.focal_px
        && !positive(f)
    {
        return Err(RectifyError::Option(format!(
            "the focal length must be positive and finite, got {} px",
            crate::Compact(f)
        )));
    }
    if let Some(p) = request.principal_point {
        check_principal_point(p, picture).map_err(RectifyError::Option)?;
    }
    match request.output {
        OutputSize::Exact(0, _)
        | OutputSize::Exact(_, 0)
        | OutputSize::Width(0)
        | OutputSize::Height(0) => {
            return Err(RectifyError::Option(
                "the output must be at least 1x1 pixel".into(),
            ));
        }
        OutputSize::PerUnit {
            width,
            height,
            pixels_per_unit,
        } if !(positive(width) && positive(height) && positive(pixels_per_unit)) => {
            return Err(RectifyError::Option(format!(
                "the physical size {}x{} and pixels per unit {} must be positive",
                crate::Compact(width),
                crate::Compact(height),
                crate::Compact(pixels_per_unit)
            )));
        }
        _ => {}
    }
    let principal = request
        .principal_point
        .unwrap_or_else(|| picture_centre(picture));
    let focal = request
        .focal_px
        .map(Ok)
        .unwrap_or_else(|| super::estimate_focal(corners, principal).focal_px);
    let aspect = choose_aspect(corners, principal, request.aspect, focal)?;
    let (width, height) = output_size(corners, aspect, request.output);
    let to_output =
        super::quad_to_rectangle(corners, principal, f64::from(width), f64::from(height));
    let (to_output, width, height) = if request.keep_frame {
        super::keep_frame_canvas(&to_output, picture, f64::from(width), f64::from(height))
    } else {
        (to_output, width, height)
    };
    let pixels = u64::from(width) * u64::from(height);
    if pixels > crate::lens::MAX_LENS_PIXELS {
        return Err(RectifyError::Option(format!(
            "the output would be {width}x{height}, {pixels} pixels, above visphere's limit of {} (2^28)",
            crate::lens::MAX_LENS_PIXELS
        )));
    }
    Ok(RectifyPlan {
        output_to_source: to_output.inverse(),
        width,
        height,
        aspect,
        aspect_given: request.aspect.is_some(),
        focal_px: focal,
        principal_point: principal,
    })
}

/// What a rectangle's corners tell of a rectilinear picture's lens (`visphere focal`, the Python
/// package's `focal`): the focal length, the fields of view it means, the rectangle's aspect and
/// the vanishing points.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FocalReport {
    /// Focal length in pixels, where defined.
    pub focal_px: Option<f64>,
    /// Why it is undefined, where it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub focal_undefined: Option<String>,
    /// Fields of view with that focal length.
    pub fov_deg: Option<FieldOfView>,
    /// The rectangle's aspect ratio (width / height).
    pub aspect: Option<f64>,
    /// Vanishing point of AB and DC, pixels (`None` at infinity).
    pub vanishing_x: Option<[f64; 2]>,
    /// Vanishing point of AD and BC, pixels (`None` at infinity).
    pub vanishing_y: Option<[f64; 2]>,
    /// The principal point used.
    pub principal_point: [f64; 2],
}

/// The [`FocalReport`] of a quad in a `picture` (width, height) picture, with `principal_point`
/// or the picture's centre; an error where the quad is not a valid one.
pub fn focal_report(
    corners: &[DVec2; 4],
    picture: (u32, u32),
    principal_point: Option<DVec2>,
) -> Result<FocalReport, super::QuadError> {
    super::check_quad(corners, Some(picture))?;
    if let Some(p) = principal_point {
        check_principal_point(p, picture).map_err(super::QuadError::PrincipalPoint)?;
    }
    let principal = principal_point.unwrap_or_else(|| picture_centre(picture));
    let estimate = super::estimate_focal(corners, principal);
    Ok(FocalReport {
        focal_px: estimate.focal_px.ok(),
        focal_undefined: estimate.focal_px.err().map(|e| e.to_string()),
        fov_deg: estimate
            .focal_px
            .ok()
            .map(|f| pinhole_field_of_view(principal, picture, f)),
        aspect: implied_aspect(corners, principal, estimate.focal_px),
        vanishing_x: estimate.vanishing_x.map(|v| v.to_array()),
        vanishing_y: estimate.vanishing_y.map(|v| v.to_array()),
        principal_point: principal.to_array(),
    })
}

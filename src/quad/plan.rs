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
    #[error("--aspect auto needs the focal length, but {0}; give --aspect or --focal-px")]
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

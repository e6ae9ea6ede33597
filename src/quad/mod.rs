// SPDX-License-Identifier: MIT OR Apache-2.0
//! Quad rectification (`visphere rectify-quad`): a quad seen in a rectilinear picture with unknown
//! lens parameters warped to an upright rectangle, and the focal length from a rectangle
//! (`visphere focal`; pose paper §4–5). The rules that plan it from what the user knows (aspect,
//! output size, principal point, fields of view) are in `plan.rs`. Full-frame reprojection
//! (`visphere rectify`) is [`crate::view`] and [`crate::engine::Engine::remapper`].
//!
//! # Frames
//!
//! Pixels are OpenCV's (the centre of the top-left pixel is (0, 0), y down). Screen positions
//! for the paper's formulas are taken relative to the principal point (the picture's centre
//! unless given), so that the origin lies on the lens's optical axis (eq. 10). Corners are
//! A top-left, B top-right, C bottom-right, D bottom-left, as the picture shows them.
//!
//! # From the paper to the warp
//!
//! [`RectificationMatrix`] is the paper's R (eq. 11–13), built like the pose matrix from the
//! vectors (x, y, 1). Its rotation (eq. 14) sends both vanishing points to infinity, so the quad
//! becomes a parallelogram; with the true focal length in place of 1 it is a rectangle of the
//! true aspect. A final affine map takes that parallelogram onto the output rectangle (eq. 15–16
//! generalised: eq. 16 alone assumes the parallelogram is axis-aligned). The composition is the
//! one homography that takes the quad's corners to the rectangle's, [`quad_to_rectangle`], which
//! the warp inverts for sampling: the paper's transposed R is R's inverse only when X̂ ⊥ Ŷ, which holds only when the
//! focal length happens to be 1.

mod focal;
mod plan;

pub use focal::{
    FocalEstimate, FocalUndefined, affine_aspect, estimate_focal, line_intersection, true_aspect,
};
pub use plan::{
    AspectUnknown, FieldOfView, FocalReport, OutputSize, PRINCIPAL_POINT_REACH, RectifyError,
    RectifyPlan, RectifyRequest, check_principal_point, choose_aspect, focal_report,
    implied_aspect, output_size, picture_centre, pinhole_field_of_view, plan_rectification,
};

use glam::{DMat3, DVec2, DVec3};

/// Why a quad cannot be rectified.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QuadError {
    /// A corner coordinate is NaN or infinite.
    #[error("a corner coordinate is not finite")]
    NonFinite,
    /// Two corners coincide.
    #[error("two corners are the same point")]
    RepeatedCorners,
    /// Three corners lie on one line.
    #[error("three corners are collinear (at corner {})", ['A', 'B', 'C', 'D'][*corner])]
    Collinear {
        /// The middle corner of the three.
        corner: usize,
    },
    /// The quad crosses itself or is not convex.
    #[error("the quad is self-intersecting (a bow-tie) or not convex")]
    SelfIntersecting,
    /// The corners run counter-clockwise.
    #[error(
        "the corners run counter-clockwise; list them A top-left, B top-right, C bottom-right, D bottom-left"
    )]
    CounterClockwise,
    /// A corner lies outside the picture.
    #[error("corner {} at ({:.2}, {:.2}) is outside the {width}x{height} picture", ['A', 'B', 'C', 'D'][*corner], pixel.x, pixel.y)]
    OutsidePicture {
        /// Corner index.
        corner: usize,
        /// Its pixel.
        pixel: DVec2,
        /// Picture width.
        width: u32,
        /// Picture height.
        height: u32,
    },
    /// The aspect ratio is not positive and finite.
    #[error("the aspect ratio must be positive, got {0}")]
    BadAspect(f64),
    /// The principal point given is not finite or lies far off the picture
    /// ([`check_principal_point`]).
    #[error("{0}")]
    PrincipalPoint(String),
}

/// Sine of a corner's turning angle below which three corners count as collinear.
const COLLINEAR_SINE: f64 = 1e-9;

/// Checks a quad's corners: finite, distinct, not collinear, convex and clockwise (y down), and,
/// when `picture` is given, inside it.
pub fn check_quad(corners: &[DVec2; 4], picture: Option<(u32, u32)>) -> Result<(), QuadError> {
    if corners.iter().any(|c| !c.is_finite()) {
        return Err(QuadError::NonFinite);
    }
    for i in 0..4 {
        for j in i + 1..4 {
            if corners[i].distance(corners[j]) < 1e-9 {
                return Err(QuadError::RepeatedCorners);
            }
        }
    }
    let mut positive = 0;
    for i in 0..4 {
        let incoming = corners[i] - corners[(i + 3) % 4];
        let outgoing = corners[(i + 1) % 4] - corners[i];
        let turn = incoming.perp_dot(outgoing);
        if turn.abs() <= COLLINEAR_SINE * incoming.length() * outgoing.length() {
            return Err(QuadError::Collinear { corner: i });
        }
        positive += i32::from(turn > 0.0);
    }
    match positive {
        4 => {}
        0 => return Err(QuadError::CounterClockwise),
        _ => return Err(QuadError::SelfIntersecting),
    }
    if let Some((width, height)) = picture {
        for (corner, pixel) in corners.iter().enumerate() {
            let inside = pixel.x >= -0.5
                && pixel.y >= -0.5
                && pixel.x <= f64::from(width) - 0.5
                && pixel.y <= f64::from(height) - 0.5;
            if !inside {
                return Err(QuadError::OutsidePicture {
                    corner,
                    pixel: *pixel,
                    width,
                    height,
                });
            }
        }
    }
    Ok(())
}

/// Eq. (10): a screen position relative to the principal point, lifted to z = `depth` (1 in the
/// paper's §4; the focal length in pixels where it is known).
#[must_use]
pub fn lift(pixel: DVec2, principal_point: DVec2, depth: f64) -> DVec3 {
    (pixel - principal_point).extend(depth)
}

/// The paper's rectification matrix R (eq. 11–13): rows X̂, Ŷ, Ẑ with
/// X̂ = ‖(A′ × B′) × (C′ × D′)‖, Ŷ = ‖(A′ × D′) × (C′ × B′)‖, Ẑ = ‖Ŷ × X̂‖.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RectificationMatrix {
    /// X̂: towards the vanishing point of AB and DC.
    pub x: DVec3,
    /// Ŷ: towards the vanishing point of AD and BC.
    pub y: DVec3,
    /// Ẑ = ‖Ŷ × X̂‖.
    pub z: DVec3,
}

impl RectificationMatrix {
    /// R from the lifted corners [A′, B′, C′, D′] (eq. 10).
    #[must_use]
    pub fn from_lifted(lifted: &[DVec3; 4]) -> RectificationMatrix {
        let [a, b, c, d] = *lifted;
        let x = a.cross(b).cross(c.cross(d)).normalize();
        let y = a.cross(d).cross(c.cross(b)).normalize();
        let z = y.cross(x).normalize();
        RectificationMatrix { x, y, z }
    }

    /// R as a matrix whose rows are X̂, Ŷ, Ẑ.
    #[must_use]
    pub fn matrix(&self) -> DMat3 {
        DMat3::from_cols(self.x, self.y, self.z).transpose()
    }

    /// Eq. (14): the rectification rotation of a lifted point, (V·X̂/V·Ẑ, V·Ŷ/V·Ẑ).
    #[must_use]
    pub fn rectify(&self, lifted: DVec3) -> DVec2 {
        DVec2::new(lifted.dot(self.x), lifted.dot(self.y)) / lifted.dot(self.z)
    }

    /// Eq. (15): the aspect-correction factor r·|D″ − A″|/|B″ − A″| applied to X̂, for a
    /// rectangle of known aspect r (width/height), given the rectified corners.
    #[must_use]
    pub fn aspect_correction(rectified: &[DVec2; 4], aspect: f64) -> f64 {
        aspect * (rectified[3] - rectified[0]).length() / (rectified[1] - rectified[0]).length()
    }
}

/// Eq. (16): normalisation of a rectified point by the opposite rectified corners D″ and B″,
/// (I − D″)/(B″ − D″), component-wise.
#[must_use]
pub fn normalize_rectified(point: DVec2, d: DVec2, b: DVec2) -> DVec2 {
    (point - d) / (b - d)
}

/// The homography from picture pixels to output pixels that takes the quad's corners A, B, C, D
/// to the corners of a `width` x `height` output, A at the top-left: R's rotation (eq. 10, 14),
/// then the affine map of the rectified parallelogram onto the output's outer corners
/// (−0.5, −0.5), (W − 0.5, −0.5), (W − 0.5, H − 0.5), (−0.5, H − 0.5).
#[must_use]
pub fn quad_to_rectangle(
    corners: &[DVec2; 4],
    principal_point: DVec2,
    width: f64,
    height: f64,
) -> DMat3 {
    let lifted = corners.map(|c| lift(c, principal_point, 1.0));
    let r = RectificationMatrix::from_lifted(&lifted);
    // Picture pixel -> lifted: (x - cx, y - cy, 1).
    let lift_matrix = DMat3::from_cols(DVec3::X, DVec3::Y, (-principal_point).extend(1.0));
    let rotation = r.matrix() * lift_matrix;
    let rectified = lifted.map(|l| r.rectify(l));
    // Affine map taking rectified A, B, D to the output's A, B, D corners.
    let (a, b, d) = (rectified[0], rectified[1], rectified[3]);
    let source = DMat3::from_cols((b - a).extend(0.0), (d - a).extend(0.0), a.extend(1.0));
    let target = DMat3::from_cols(
        DVec3::new(width, 0.0, 0.0),
        DVec3::new(0.0, height, 0.0),
        DVec3::new(-0.5, -0.5, 1.0),
    );
    let homography = target * source.inverse() * rotation;
    // Scale so that w = 1 at corner A: the quad's side of the horizon has w > 0.
    homography / (homography * corners[0].extend(1.0)).z
}

/// Applies a homography to a pixel; `None` at or beyond the line at infinity.
#[must_use]
pub fn apply_homography(h: &DMat3, p: DVec2) -> Option<DVec2> {
    let q = *h * p.extend(1.0);
    (q.z > 0.0).then(|| DVec2::new(q.x, q.y) / q.z)
}

/// Largest canvas side of a kept frame, in output rectangles: parts of the picture near the
/// horizon map arbitrarily far away, so the canvas stops this many rectangle sizes out.
const KEEP_FRAME_REACH: f64 = 3.0;
/// Largest canvas side of a kept frame, pixels.
const KEEP_FRAME_MAX_PX: f64 = 16384.0;

/// For `--keep-frame`: the canvas that holds the whole picture warped by `quad_to_output` (a
/// picture → output homography from [`quad_to_rectangle`] for a `width` x `height` rectangle),
/// within `KEEP_FRAME_REACH` (3) rectangle sizes of it. Returns the homography shifted onto the
/// canvas and the canvas size.
#[must_use]
pub fn keep_frame_canvas(
    quad_to_output: &DMat3,
    picture: (u32, u32),
    width: f64,
    height: f64,
) -> (DMat3, u32, u32) {
    let (pw, ph) = (f64::from(picture.0), f64::from(picture.1));
    let (mut lo, mut hi) = (
        DVec2::new(-0.5, -0.5),
        DVec2::new(width - 0.5, height - 0.5),
    );
    const STEPS: usize = 64;
    for i in 0..=STEPS {
        let t = i as f64 / STEPS as f64;
        for p in [
            DVec2::new(-0.5 + t * pw, -0.5),
            DVec2::new(-0.5 + t * pw, ph - 0.5),
            DVec2::new(-0.5, -0.5 + t * ph),
            DVec2::new(pw - 0.5, -0.5 + t * ph),
        ] {
            if let Some(q) = apply_homography(quad_to_output, p) {
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
    }
    let reach = DVec2::new(width, height) * KEEP_FRAME_REACH;
    lo = lo.max(DVec2::new(-0.5, -0.5) - reach).floor();
    hi = hi.min(DVec2::new(width - 0.5, height - 0.5) + reach).ceil();
    // Beyond KEEP_FRAME_MAX_PX a side, the frame about the rectangle is cut, each side in
    // proportion to what it holds; the rectangle stays whole (the canvas had been cut at the
    // limit from its far edge: a rectangle 20000 px wide came back 16384 wide, part of it
    // gone; one 6000 px wide could fall off the canvas). A rectangle larger than the limit is
    // then the canvas, which the plan's pixel limit refuses.
    let (rect_lo, rect_hi) = (
        DVec2::new(-0.5, -0.5).floor(),
        DVec2::new(width - 0.5, height - 0.5).ceil(),
    );
    for axis in 0..2 {
        let span = hi[axis] - lo[axis];
        if span > KEEP_FRAME_MAX_PX {
            let rectangle = rect_hi[axis] - rect_lo[axis];
            let room = (KEEP_FRAME_MAX_PX - rectangle).max(0.0);
            let (before, after) = (rect_lo[axis] - lo[axis], hi[axis] - rect_hi[axis]);
            let taken_before = (room * before / (before + after).max(1.0)).floor();
            lo[axis] = rect_lo[axis] - taken_before;
            hi[axis] = rect_hi[axis] + (room - taken_before);
        }
    }
    let size = (hi - lo).max(DVec2::ONE);
    let shift = DMat3::from_cols(DVec3::X, DVec3::Y, (-lo - DVec2::splat(0.5)).extend(1.0));
    (shift * *quad_to_output, size.x as u32, size.y as u32)
}

#[cfg(test)]
mod tests {
    use glam::{DMat3, DVec2, DVec3};

    use super::{KEEP_FRAME_MAX_PX, apply_homography, keep_frame_canvas};

    /// A kept frame larger than the canvas limit is cut about the rectangle, which stays whole
    /// on the canvas (it had been cut from the canvas's far edge, the rectangle with it).
    #[test]
    fn a_kept_frame_beyond_the_limit_keeps_its_rectangle_whole() {
        for side in [100.0, 6000.0, 15000.0] {
            // The picture's pixel (20, 20) to (21, 21) becomes the side x side rectangle.
            let scale = side;
            let to_output = DMat3::from_cols(
                DVec3::new(scale, 0.0, 0.0),
                DVec3::new(0.0, scale, 0.0),
                DVec3::new(-19.5 * scale - 0.5, -19.5 * scale - 0.5, 1.0),
            );
            let (shifted, w, h) = keep_frame_canvas(&to_output, (1024, 1024), side, side);
            assert!(
                f64::from(w) <= KEEP_FRAME_MAX_PX.max(side + 2.0),
                "{side}: {w}"
            );
            assert!(
                f64::from(h) <= KEEP_FRAME_MAX_PX.max(side + 2.0),
                "{side}: {h}"
            );
            for corner in [DVec2::new(19.5, 19.5), DVec2::new(20.5, 20.5)] {
                let on_canvas = apply_homography(&shifted, corner).unwrap();
                let inside =
                    |v: f64, n: u32| (-0.5 - 1e-6..=f64::from(n) - 0.5 + 1e-6).contains(&v);
                assert!(
                    inside(on_canvas.x, w) && inside(on_canvas.y, h),
                    "{side}: the rectangle's corner {corner} lands at {on_canvas} on a {w}x{h} canvas"
                );
            }
        }
    }
}

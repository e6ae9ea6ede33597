// SPDX-License-Identifier: MIT OR Apache-2.0
//! Lenses: maps between OpenCV pixel coordinates and unit incidence vectors in the OpenCV camera
//! frame (x right, y down, z forward). The models only: their files are read and written in
//! [`crate::io`] (`lens_file`, `vector_map`), which imports this module and not the reverse.
//!
//! A new lens model: a module here with its f64 project/unproject, a variant of [`Lens`], its
//! WGSL twin in `shaders/shared/`, and its fields in [`crate::io::lens_file`].

pub mod fit;
pub mod info;
pub mod models;
mod paper;
mod universal;
mod vector_map;

pub use models::{CalibratedLens, CameraModel, Intrinsics};
pub use paper::paper_rectilinear_incidence;
pub(crate) use universal::check_size;
pub use universal::{
    FovAxis, MAX_FOCAL_PX, MAX_LENS_PIXELS, MAX_PRINCIPAL_POINT_OFFSET, Rectilinear, ThetaMax,
    UniversalLens, check_focal_lengths, check_principal_point, focal_from_half_fov,
    radius_over_focal, theta_of_radius_over_focal,
};
pub use vector_map::{VectorMap, VectorMapLens};

use glam::{DVec2, DVec3};

use crate::Compact;

/// Relative step of the vector-map lens's numeric projection Jacobian.
const VECTOR_MAP_JACOBIAN_STEP: f64 = 1e-5;

/// A projection's pixel with its 2×3 Jacobian ∂pixel/∂direction (rows x, y) by central
/// differences of `project` with step `relative_step`·|d|, or `None` where any sample is
/// outside the domain.
pub(crate) fn numeric_projection_jacobian(
    project: impl Fn(DVec3) -> Option<DVec2>,
    direction: DVec3,
    relative_step: f64,
) -> Option<(DVec2, [DVec3; 2])> {
    let pixel = project(direction)?;
    let step = relative_step * direction.length();
    let mut columns = [DVec2::ZERO; 3];
    for (axis, column) in columns.iter_mut().enumerate() {
        let mut offset = DVec3::ZERO;
        offset[axis] = step;
        let plus = project(direction + offset)?;
        let minus = project(direction - offset)?;
        *column = (plus - minus) / (2.0 * step);
    }
    let row = |r: usize| DVec3::new(columns[0][r], columns[1][r], columns[2][r]);
    Some((pixel, [row(0), row(1)]))
}

/// Any lens visphere can use: the paper's model, a calibrated camera model, or a perspective
/// vector map.
#[derive(Clone, Debug)]
pub enum Lens {
    /// Fober's universal perspective model (one focal length).
    Universal(UniversalLens),
    /// A calibrated camera model ([`models`]): OpenCV, Kannala–Brandt, Mei, UCM, EUCM, double
    /// sphere, FOV, or the universal model with fx ≠ fy.
    Calibrated(CalibratedLens),
    /// A baked or measured perspective vector map.
    VectorMap(VectorMapLens),
}

impl Lens {
    /// Picture width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        match self {
            Lens::Universal(lens) => lens.width,
            Lens::Calibrated(lens) => lens.width(),
            Lens::VectorMap(lens) => lens.width(),
        }
    }

    /// Picture height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        match self {
            Lens::Universal(lens) => lens.height,
            Lens::Calibrated(lens) => lens.height(),
            Lens::VectorMap(lens) => lens.height(),
        }
    }

    /// Whether a pixel position lies on the picture, [−0.5, W − 0.5] × [−0.5, H − 0.5].
    #[must_use]
    pub fn contains_pixel(&self, pixel: DVec2) -> bool {
        match self {
            Lens::Universal(lens) => lens.contains_pixel(pixel),
            Lens::Calibrated(lens) => lens.contains_pixel(pixel),
            Lens::VectorMap(lens) => lens.contains_pixel(pixel),
        }
    }

    /// Unit incidence vector of a pixel, or `None` outside the lens's domain.
    #[inline]
    #[must_use]
    pub fn pixel_to_direction(&self, pixel: DVec2) -> Option<DVec3> {
        match self {
            Lens::Universal(lens) => lens.pixel_to_direction(pixel),
            _ => self.other_pixel_to_direction(pixel),
        }
    }

    /// [`Lens::pixel_to_direction`] for the models other than the universal one, out of line,
    /// so that the universal model's inlines into its callers' loops.
    #[inline(never)]
    fn other_pixel_to_direction(&self, pixel: DVec2) -> Option<DVec3> {
        match self {
            Lens::Universal(lens) => lens.pixel_to_direction(pixel),
            Lens::Calibrated(lens) => lens.pixel_to_direction(pixel),
            Lens::VectorMap(lens) => lens.pixel_to_direction(pixel),
        }
    }

    /// Pixel of a direction, or `None` outside the lens's domain.
    #[inline]
    #[must_use]
    pub fn direction_to_pixel(&self, direction: DVec3) -> Option<DVec2> {
        match self {
            Lens::Universal(lens) => lens.direction_to_pixel(direction),
            _ => self.other_direction_to_pixel(direction),
        }
    }

    /// [`Lens::direction_to_pixel`] for the models other than the universal one, out of line.
    #[inline(never)]
    fn other_direction_to_pixel(&self, direction: DVec3) -> Option<DVec2> {
        match self {
            Lens::Universal(lens) => lens.direction_to_pixel(direction),
            Lens::Calibrated(lens) => lens.direction_to_pixel(direction),
            Lens::VectorMap(lens) => lens.direction_to_pixel(direction),
        }
    }

    /// [`Lens::direction_to_pixel`] where a pixel `near` the answer is known (a neighbour's, an
    /// interpolated estimate): a vector map's inverse, which is iterative, starts there (and
    /// falls back to its own start if that fails); the closed-form models ignore it. Where a
    /// direction has one pixel the answer is the same; where it has several (a vector map of
    /// over 360°) it is the one the iteration reaches from `near`.
    #[inline]
    #[must_use]
    pub fn direction_to_pixel_near(&self, direction: DVec3, near: DVec2) -> Option<DVec2> {
        match self {
            Lens::VectorMap(lens) => lens.direction_to_pixel_near(direction, near),
            _ => self.direction_to_pixel(direction),
        }
    }

    /// Pixel of a direction with the 2×3 Jacobian ∂pixel/∂direction (rows x, y), or `None`
    /// outside the domain. Analytic for the universal model, OpenCV's model and, inside its
    /// texel cells, a vector map; central differences of [`Lens::direction_to_pixel`] for the
    /// other calibrated models and the rest of a vector map.
    #[inline]
    #[must_use]
    pub fn direction_to_pixel_with_jacobian(
        &self,
        direction: DVec3,
    ) -> Option<(DVec2, [DVec3; 2])> {
        match self {
            Lens::Universal(lens) => lens.direction_to_pixel_with_jacobian(direction),
            Lens::Calibrated(lens) => match &lens.model {
                models::CameraModel::OpenCv(distortion) => {
                    lens.opencv_projection_with_jacobian(distortion, direction)
                }
                _ => self.other_direction_to_pixel_with_jacobian(direction),
            },
            Lens::VectorMap(_) => self.other_direction_to_pixel_with_jacobian(direction),
        }
    }

    /// [`Lens::direction_to_pixel_with_jacobian`] for the models other than the universal one
    /// and OpenCV's, out of line, so that those two inline into the pose solver's inner loop.
    #[inline(never)]
    fn other_direction_to_pixel_with_jacobian(
        &self,
        direction: DVec3,
    ) -> Option<(DVec2, [DVec3; 2])> {
        match self {
            Lens::Universal(lens) => lens.direction_to_pixel_with_jacobian(direction),
            Lens::Calibrated(lens) => lens.direction_to_pixel_with_jacobian(direction),
            Lens::VectorMap(lens) => {
                lens.direction_to_pixel_with_jacobian(direction)
                    .or_else(|| {
                        numeric_projection_jacobian(
                            |d| lens.direction_to_pixel(d),
                            direction,
                            VECTOR_MAP_JACOBIAN_STEP,
                        )
                    })
            }
        }
    }

    /// The focal lengths, pixels, each with its field's name (none for a vector map).
    #[must_use]
    pub fn focal_lengths(&self) -> Vec<(&'static str, f64)> {
        match self {
            Lens::Universal(l) => vec![("focal_px", l.focal_px)],
            Lens::Calibrated(l) => vec![("fx", l.intrinsics.fx), ("fy", l.intrinsics.fy)],
            Lens::VectorMap(_) => Vec::new(),
        }
    }

    /// The principal point, pixels (`None` for a vector map).
    #[must_use]
    pub fn principal_point(&self) -> Option<DVec2> {
        match self {
            Lens::Universal(l) => Some(DVec2::new(l.cx, l.cy)),
            Lens::Calibrated(l) => Some(DVec2::new(l.intrinsics.cx, l.intrinsics.cy)),
            Lens::VectorMap(_) => None,
        }
    }

    /// A one-line description for file headers and logs.
    #[must_use]
    pub fn describe(&self) -> String {
        match self {
            Lens::Universal(l) => format!(
                "universal k={} focal_px={} cx={} cy={} width={} height={}",
                Compact(l.k),
                Compact(l.focal_px),
                Compact(l.cx),
                Compact(l.cy),
                l.width,
                l.height
            ),
            Lens::Calibrated(l) => l.describe(),
            Lens::VectorMap(l) => format!("vector-map {}x{}", l.width(), l.height()),
        }
    }
}

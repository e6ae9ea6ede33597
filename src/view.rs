// SPDX-License-Identifier: MIT OR Apache-2.0
//! Output views for reprojection: a projection (any parametric lens, or equirectangular)
//! and an orientation relative to the input camera. View files: [`crate::io::view_file`].
//!
//! # Frames
//!
//! Rays are in the OpenCV frame (x right, y down, z forward). A view's rotation R takes a ray of
//! the view's own frame to the input camera's: d_input = R·d_view. From yaw, pitch and roll in
//! degrees, R = R_y(yaw)·R_x(pitch)·R_z(roll): positive yaw looks right (+x), positive pitch
//! looks up (−y), positive roll turns the view clockwise about its forward axis.
//!
//! Equirectangular pixel (x, y) of a W x H view has longitude λ = ((x + 0.5)/W·2 − 1)·π and
//! latitude φ = (0.5 − (y + 0.5)/H)·π, and ray (cos φ sin λ, −sin φ, cos φ cos λ): the centre of
//! the picture looks forward, its top up.

use glam::{DMat3, DVec2, DVec3};

use crate::lens::{CalibratedLens, UniversalLens};

/// How a view maps its pixels to rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// A universal-model lens (k = 1 rectilinear, and every fisheye).
    Universal(UniversalLens),
    /// A calibrated lens of any model: a real camera's look (re-distortion).
    Calibrated(CalibratedLens),
    /// Longitude across, latitude down, the whole sphere.
    Equirectangular {
        /// Width in pixels (360° of longitude).
        width: u32,
        /// Height in pixels (180° of latitude).
        height: u32,
    },
}

impl Projection {
    /// An equirectangular projection `width` x `height`, checked as every picture size visphere
    /// takes: each side at least 1 pixel, at most [`crate::lens::MAX_LENS_PIXELS`] in all (the
    /// reprojection map holds 8 bytes a pixel).
    pub fn equirectangular(width: u32, height: u32) -> crate::Result<Projection> {
        crate::lens::check_size(width, height)?;
        Ok(Projection::Equirectangular { width, height })
    }

    /// The lens this projection is, `None` for the whole sphere (equirectangular).
    #[must_use]
    pub fn lens(&self) -> Option<crate::lens::Lens> {
        match *self {
            Projection::Universal(lens) => Some(crate::lens::Lens::Universal(lens)),
            Projection::Calibrated(lens) => Some(crate::lens::Lens::Calibrated(lens)),
            Projection::Equirectangular { .. } => None,
        }
    }
}

/// An output view: a projection and its orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// The projection.
    pub projection: Projection,
    /// Takes view rays to input-camera rays.
    pub rotation: DMat3,
}

impl View {
    /// A view turned by yaw, pitch and roll in degrees (see the module docs).
    #[must_use]
    pub fn from_yaw_pitch_roll(
        projection: Projection,
        yaw_deg: f64,
        pitch_deg: f64,
        roll_deg: f64,
    ) -> View {
        View {
            projection,
            rotation: View::yaw_pitch_roll(yaw_deg, pitch_deg, roll_deg),
        }
    }

    /// R = R_y(yaw)·R_x(pitch)·R_z(roll), angles in degrees (see the module docs).
    #[must_use]
    pub fn yaw_pitch_roll(yaw_deg: f64, pitch_deg: f64, roll_deg: f64) -> DMat3 {
        DMat3::from_rotation_y(yaw_deg.to_radians())
            * DMat3::from_rotation_x(pitch_deg.to_radians())
            * DMat3::from_rotation_z(roll_deg.to_radians())
    }

    /// Output width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        match self.projection {
            Projection::Universal(lens) => lens.width,
            Projection::Calibrated(lens) => lens.width(),
            Projection::Equirectangular { width, .. } => width,
        }
    }

    /// Output height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        match self.projection {
            Projection::Universal(lens) => lens.height,
            Projection::Calibrated(lens) => lens.height(),
            Projection::Equirectangular { height, .. } => height,
        }
    }

    /// The pixel where a ray of the view's own frame (not turned by its rotation) lands, or
    /// `None` outside its domain.
    #[must_use]
    pub fn pixel_of_view_ray(&self, ray: DVec3) -> Option<DVec2> {
        match self.projection {
            Projection::Universal(lens) => lens
                .direction_to_pixel(ray)
                .filter(|p| lens.contains_pixel(*p)),
            Projection::Calibrated(lens) => lens
                .direction_to_pixel(ray)
                .filter(|p| lens.contains_pixel(*p)),
            Projection::Equirectangular { width, height } => {
                (ray.length_squared() > 0.0).then(|| equirectangular_pixel(ray, width, height))
            }
        }
    }

    /// The input-camera ray of output pixel `pixel`, or `None` outside the view's domain.
    #[must_use]
    pub fn input_ray(&self, pixel: DVec2) -> Option<DVec3> {
        let ray = match self.projection {
            Projection::Universal(lens) => lens.pixel_to_direction(pixel)?,
            Projection::Calibrated(lens) => lens.pixel_to_direction(pixel)?,
            Projection::Equirectangular { width, height } => {
                equirectangular_ray(pixel, width, height)
            }
        };
        Some(self.rotation * ray)
    }
}

/// The ray of equirectangular pixel `pixel` of a `width` x `height` picture (module docs).
#[must_use]
pub fn equirectangular_ray(pixel: DVec2, width: u32, height: u32) -> DVec3 {
    let lon = ((pixel.x + 0.5) / f64::from(width) * 2.0 - 1.0) * std::f64::consts::PI;
    let lat = (0.5 - (pixel.y + 0.5) / f64::from(height)) * std::f64::consts::PI;
    DVec3::new(lat.cos() * lon.sin(), -lat.sin(), lat.cos() * lon.cos())
}

/// The pixel of `ray` (any length, not zero) in a `width` x `height` equirectangular picture:
/// the inverse of [`equirectangular_ray`], x = (λ/π + 1)/2·W − ½, y = (½ − φ/π)·H − ½.
#[must_use]
pub fn equirectangular_pixel(ray: DVec3, width: u32, height: u32) -> DVec2 {
    let d = ray.normalize_or_zero();
    let lon = d.x.atan2(d.z);
    let lat = (-d.y).clamp(-1.0, 1.0).asin();
    DVec2::new(
        (lon / std::f64::consts::PI + 1.0) / 2.0 * f64::from(width) - 0.5,
        (0.5 - lat / std::f64::consts::PI) * f64::from(height) - 0.5,
    )
}

/// Map entry of an output pixel with no source (`REPROJECT_INVALID` in the WGSL kernels).
pub const REPROJECT_INVALID: f32 = -1.0e30;

/// For every pixel of an output view, the source pixel position its ray lands on, or
/// [`REPROJECT_INVALID`]: the lens-to-view mapping, computed once per batch and exportable for
/// other tools.
#[derive(Clone, Debug, PartialEq)]
pub struct ReprojectionMap {
    /// Output width.
    pub width: u32,
    /// Output height.
    pub height: u32,
    /// Source width the positions refer to.
    pub source_width: u32,
    /// Source height.
    pub source_height: u32,
    /// Row-major source positions (OpenCV pixels), one per output pixel.
    pub coords: Vec<[f32; 2]>,
}

impl ReprojectionMap {
    /// A `width` x `height` map of `coords` into a picture of `source` size (width, height).
    #[must_use]
    pub fn new(
        (width, height): (u32, u32),
        (source_width, source_height): (u32, u32),
        coords: Vec<[f32; 2]>,
    ) -> ReprojectionMap {
        ReprojectionMap {
            width,
            height,
            source_width,
            source_height,
            coords,
        }
    }

    /// Whether entry `i` has a source.
    #[must_use]
    pub fn is_valid(&self, i: usize) -> bool {
        self.coords[i][0] > REPROJECT_INVALID * 0.5
    }
}

/// The view rotation that looks at a marker at `translation` (input-camera frame) with its x axis
/// `marker_x` to the right: view z towards the centre, view x the marker's x made perpendicular.
#[must_use]
pub fn facing_rotation(translation: DVec3, marker_x: DVec3) -> Option<DMat3> {
    let z = translation.try_normalize()?;
    let x = (marker_x - z * marker_x.dot(z))
        .try_normalize()
        .unwrap_or_else(|| z.any_orthonormal_vector());
    Some(DMat3::from_cols(x, z.cross(x), z))
}

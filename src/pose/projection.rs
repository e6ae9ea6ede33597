// SPDX-License-Identifier: MIT OR Apache-2.0
//! A lens as the pose solver uses it: the ray of a pixel, the pixel of a direction, with and
//! without its Jacobian. [`with_projection`] picks the implementation once a quad, not once a
//! point, so that the common ones (the universal model, its rectilinear case and OpenCV's
//! calibration) are inlined into the solver's AVX build ([`crate::fast::vex`]); the other models
//! are called out of line. A trait, not closures: LLVM inlines a function into a function built
//! for other target features, but not a closure.
//!
//! Every implementation is the lens's own method ([`Lens::pixel_to_direction`],
//! [`Lens::direction_to_pixel`], [`Lens::direction_to_pixel_with_jacobian`]), so each gives the
//! bits the [`Lens`] gives; only the dispatch moves.

use glam::{DVec2, DVec3};

use crate::lens::models::{BrownConrady, CalibratedLens, CameraModel};
use crate::lens::{Lens, Rectilinear, UniversalLens};

/// A lens's mappings, as the pose solver calls them.
pub(crate) trait Projection {
    /// [`Lens::pixel_to_direction`].
    fn ray(&self, pixel: DVec2) -> Option<DVec3>;
    /// [`Lens::direction_to_pixel`].
    fn pixel(&self, direction: DVec3) -> Option<DVec2>;
    /// [`Lens::direction_to_pixel_with_jacobian`].
    fn pixel_with_jacobian(&self, direction: DVec3) -> Option<(DVec2, [DVec3; 2])>;
}

/// Work to run through a lens's [`Projection`], once it is picked.
pub(crate) trait ThroughProjection {
    /// What the work gives.
    type Output;
    /// Runs the work through `projection`, the mappings of `lens`.
    fn run(self, lens: &Lens, projection: &impl Projection) -> Self::Output;
}

/// Runs `work` through the projection of `lens`: the universal model at k = 1
/// ([`Rectilinear`]) or any other k, OpenCV's calibration, inlined; every other model out of
/// line.
#[inline(always)]
pub(crate) fn with_projection<W: ThroughProjection>(lens: &Lens, work: W) -> W::Output {
    match lens {
        Lens::Universal(universal) => match universal.as_rectilinear() {
            Some(rectilinear) => work.run(lens, &rectilinear),
            None => work.run(lens, universal),
        },
        Lens::Calibrated(calibrated) => match &calibrated.model {
            CameraModel::OpenCv(distortion) => work.run(
                lens,
                &OpenCvProjection {
                    calibrated,
                    distortion,
                },
            ),
            _ => work.run(lens, lens),
        },
        Lens::VectorMap(_) => work.run(lens, lens),
    }
}

/// `Projection` for a type with the lens's three methods of the same names, each delegated to,
/// with `$attr` (the inlining) on each.
macro_rules! projection_by_methods {
    ($(#[$attr:meta])* $lens:ty) => {
        impl Projection for $lens {
            $(#[$attr])*
            fn ray(&self, pixel: DVec2) -> Option<DVec3> {
                self.pixel_to_direction(pixel)
            }

            $(#[$attr])*
            fn pixel(&self, direction: DVec3) -> Option<DVec2> {
                self.direction_to_pixel(direction)
            }

            $(#[$attr])*
            fn pixel_with_jacobian(&self, direction: DVec3) -> Option<(DVec2, [DVec3; 2])> {
                self.direction_to_pixel_with_jacobian(direction)
            }
        }
    };
}

projection_by_methods!(#[inline(always)] Rectilinear<'_>);
projection_by_methods!(
    #[inline(always)]
    UniversalLens
);
// Any lens, through its own dispatch, out of line.
projection_by_methods!(Lens);

/// An OpenCV (Brown–Conrady) calibration: its projection with its Jacobian inlined, as
/// [`Lens::direction_to_pixel_with_jacobian`] calls it; its other mappings out of line.
pub(crate) struct OpenCvProjection<'a> {
    pub(crate) calibrated: &'a CalibratedLens,
    pub(crate) distortion: &'a BrownConrady,
}

impl Projection for OpenCvProjection<'_> {
    fn ray(&self, pixel: DVec2) -> Option<DVec3> {
        self.calibrated.pixel_to_direction(pixel)
    }

    fn pixel(&self, direction: DVec3) -> Option<DVec2> {
        self.calibrated.direction_to_pixel(direction)
    }

    #[inline(always)]
    fn pixel_with_jacobian(&self, direction: DVec3) -> Option<(DVec2, [DVec3; 2])> {
        self.calibrated
            .opencv_projection_with_jacobian(self.distortion, direction)
    }
}

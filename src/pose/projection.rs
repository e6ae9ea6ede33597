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
//! bits the [`Lens`] gives; only the dispatch moves. The one addition is the raw ray, a ray not
//! yet normalised where that is cheaper (the pinhole's), which normalised gives the lens's ray.

use glam::{DVec2, DVec3};

use crate::lens::models::{BrownConrady, CalibratedLens, CameraModel};
use crate::lens::{Lens, Rectilinear, UniversalLens};

/// A lens's mappings, as the pose solver calls them.
pub(crate) trait Projection {
    /// [`Lens::pixel_to_direction`].
    fn ray(&self, pixel: DVec2) -> Option<DVec3>;
    /// A ray of `pixel` of some positive length, `None` exactly where [`Projection::ray`] is:
    /// the unit ray itself unless the projection has a cheaper one (the pinhole's (d, f)).
    /// [`Projection::unit`] of it is [`Projection::ray`]'s ray, bit for bit.
    #[inline(always)]
    fn raw_ray(&self, pixel: DVec2) -> Option<DVec3> {
        self.ray(pixel)
    }
    /// The unit ray of a [`Projection::raw_ray`] (the identity where that is unit already).
    #[inline(always)]
    fn unit(&self, raw: DVec3) -> DVec3 {
        raw
    }
    /// [`Lens::direction_to_pixel`].
    fn pixel(&self, direction: DVec3) -> Option<DVec2>;
    /// [`Lens::direction_to_pixel_with_jacobian`].
    fn pixel_with_jacobian(&self, direction: DVec3) -> Option<(DVec2, [DVec3; 2])>;
    /// [`Projection::pixel`] of four directions, `None` where any has none. A projection whose
    /// domain test is cheaper for four at once tests them together; the pixels are the same.
    #[inline(always)]
    fn pixels(&self, directions: &[DVec3; 4]) -> Option<[DVec2; 4]> {
        Some([
            self.pixel(directions[0])?,
            self.pixel(directions[1])?,
            self.pixel(directions[2])?,
            self.pixel(directions[3])?,
        ])
    }
}

/// Work to run through a lens's [`Projection`], once it is picked.
pub(crate) trait ThroughProjection {
    /// What the work gives.
    type Output;
    /// Runs the work through `projection`, the lens's mappings.
    fn run(self, projection: &impl Projection) -> Self::Output;
}

/// Runs `work` through the projection of `lens`: the universal model at k = 1
/// ([`Rectilinear`]) or any other k, OpenCV's calibration, inlined; every other model out of
/// line.
#[inline(always)]
pub(crate) fn with_projection<W: ThroughProjection>(lens: &Lens, work: W) -> W::Output {
    match lens {
        Lens::Universal(universal) => match universal.as_rectilinear() {
            Some(rectilinear) => work.run(&rectilinear),
            None => work.run(universal),
        },
        Lens::Calibrated(calibrated) => match &calibrated.model {
            CameraModel::OpenCv(distortion) => work.run(&OpenCvProjection {
                calibrated,
                distortion,
            }),
            _ => work.run(lens),
        },
        Lens::VectorMap(_) => work.run(lens),
    }
}

/// `Projection` for a type with the lens's three methods of the same names, each delegated to,
/// with `$attr` (the inlining) on each; any further methods (overrides of the trait's defaults)
/// after a `;`.
macro_rules! projection_by_methods {
    ($(#[$attr:meta])* $lens:ty $(; $($extra:tt)*)?) => {
        impl Projection for $lens {
            $($($extra)*)?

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

projection_by_methods!(
    #[inline(always)]
    Rectilinear<'_>;
    #[inline(always)]
    fn pixels(&self, directions: &[DVec3; 4]) -> Option<[DVec2; 4]> {
        self.directions_to_pixels(directions)
    }

    #[inline(always)]
    fn raw_ray(&self, pixel: DVec2) -> Option<DVec3> {
        self.pixel_to_ray(pixel)
    }

    #[inline(always)]
    fn unit(&self, raw: DVec3) -> DVec3 {
        raw.normalize()
    }
);

projection_by_methods!(
    #[inline(always)]
    UniversalLens
);
// Any lens, through its own dispatch, out of line.
projection_by_methods!(Lens);

/// An OpenCV (Brown–Conrady) calibration: its projection with its Jacobian inlined, as
/// [`Lens::direction_to_pixel_with_jacobian`] calls it; its other mappings out of line.
struct OpenCvProjection<'a> {
    calibrated: &'a CalibratedLens,
    distortion: &'a BrownConrady,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lens::FovAxis;
    use crate::lens::models::Intrinsics;

    /// Every mapping at a grid of pixels and directions, as bits (`None` as itself).
    struct Sample;

    type Bits = Vec<Option<Vec<u64>>>;

    impl ThroughProjection for Sample {
        type Output = Bits;

        fn run(self, projection: &impl Projection) -> Bits {
            let mut out = Vec::new();
            for i in 0..9 {
                for j in 0..9 {
                    let pixel =
                        DVec2::new(-200.0 + 180.0 * f64::from(i), -100.0 + 130.0 * f64::from(j));
                    out.push(
                        projection
                            .ray(pixel)
                            .map(|r| r.to_array().map(f64::to_bits).to_vec()),
                    );
                    // The raw ray made unit is the ray.
                    out.push(
                        projection
                            .raw_ray(pixel)
                            .map(|r| projection.unit(r).to_array().map(f64::to_bits).to_vec()),
                    );
                    let direction = DVec3::new(
                        f64::from(i) - 4.0,
                        f64::from(j) - 4.0,
                        2.5 - f64::from(i + j) * 0.4,
                    );
                    out.push(
                        projection
                            .pixel(direction)
                            .map(|p| p.to_array().map(f64::to_bits).to_vec()),
                    );
                    // Four directions at once: this one and three turned about the axes,
                    // so that one out of the domain makes all four none.
                    let turned = [
                        direction,
                        DVec3::new(direction.y, direction.x, direction.z),
                        DVec3::new(-direction.x, direction.y, direction.z + 1.0),
                        DVec3::new(direction.x, -direction.y, direction.z - 1.0),
                    ];
                    out.push(projection.pixels(&turned).map(|pixels| {
                        pixels
                            .iter()
                            .flat_map(|p| p.to_array().map(f64::to_bits))
                            .collect()
                    }));
                    out.push(
                        projection
                            .pixel_with_jacobian(direction)
                            .map(|(p, [jx, jy])| {
                                [p.x, p.y, jx.x, jx.y, jx.z, jy.x, jy.y, jy.z]
                                    .map(f64::to_bits)
                                    .to_vec()
                            }),
                    );
                }
            }
            out
        }
    }

    /// The projection [`with_projection`] picks gives the bits of the lens's own methods, for
    /// the pinhole, a fisheye and an OpenCV calibration (the cases it inlines), inside and
    /// outside each domain.
    #[test]
    fn the_picked_projection_gives_the_lens_methods_bits() {
        let pinhole = UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 1280, 720).unwrap();
        let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 1280, 720).unwrap();
        let intrinsics = Intrinsics {
            fx: 700.0,
            fy: 710.0,
            cx: 640.0,
            cy: 360.0,
            skew: 0.0,
            width: 1280,
            height: 720,
        };
        let distortion = BrownConrady::new(&[-0.28, 0.07, 1e-3, -5e-4, 0.0]).unwrap();
        let opencv = CalibratedLens::new(CameraModel::OpenCv(distortion), intrinsics).unwrap();
        let mut some = 0;
        for lens in [
            Lens::Universal(pinhole),
            Lens::Universal(fisheye),
            Lens::Calibrated(opencv),
        ] {
            let picked = with_projection(&lens, Sample);
            let own = Sample.run(&lens);
            assert_eq!(picked, own, "{lens:?}");
            some += picked.iter().filter(|b| b.is_some()).count();
        }
        assert!(some > 300, "{some} mappings in a domain");
    }
}

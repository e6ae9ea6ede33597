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
    /// The pixel of the camera-frame point `turned + translation` (`turned` = R·P, a marker
    /// corner P turned by the pose's rotation) and the Jacobian of its x and y in the pose's
    /// parameters (ω, t) ([`crate::pose::refine`]): row a is ((R·P) × j_a, j_a) for the
    /// projection's Jacobian row j_a, since ∂π/∂ω = J_π·(−[R·P]×). A projection whose Jacobian
    /// has entries known to be zero skips their products; the rows are the same.
    #[inline(always)]
    fn pixel_with_pose_jacobian(
        &self,
        turned: DVec3,
        translation: DVec3,
    ) -> Option<(DVec2, [[f64; 6]; 2])> {
        Some(pose_rows(
            turned,
            self.pixel_with_jacobian(turned + translation)?,
        ))
    }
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

/// A corner's pixel and its Jacobian rows in the pose's parameters, ((R·P) × j_a, j_a), from
/// `p` = R·P and the projection's pixel and Jacobian rows j_x, j_y at R·P + t.
#[inline(always)]
fn pose_rows(p: DVec3, (pixel, [jx, jy]): (DVec2, [DVec3; 2])) -> (DVec2, [[f64; 6]; 2]) {
    let (wx, wy) = (p.cross(jx), p.cross(jy));
    (
        pixel,
        [
            [wx.x, wx.y, wx.z, jx.x, jx.y, jx.z],
            [wy.x, wy.y, wy.z, jy.x, jy.y, jy.z],
        ],
    )
}

/// [`pose_rows`] for the pinhole's Jacobian rows j_x = (s, 0, z_x) and j_y = (0, s, z_y): the
/// same values without the products of the zeros (each of which only adds or subtracts a
/// zero: `glam`'s cross product is (a_y·b_z − b_y·a_z, a_z·b_x − b_z·a_x, a_x·b_y − b_x·a_y)).
#[inline(always)]
fn pinhole_pose_rows(p: DVec3, (pixel, [jx, jy]): (DVec2, [DVec3; 2])) -> (DVec2, [[f64; 6]; 2]) {
    let (s, zx, zy) = (jx.x, jx.z, jy.z);
    (
        pixel,
        [
            [p.y * zx, p.z * s - zx * p.x, -(s * p.y), s, 0.0, zx],
            [p.y * zy - s * p.z, -(zy * p.x), p.x * s, 0.0, s, zy],
        ],
    )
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

    /// The pinhole's Jacobian rows (s, 0, −s·x/z) and (0, s, −s·y/z)
    /// ([`Rectilinear::direction_to_pixel_with_jacobian`]) crossed with R·P without the
    /// products of their zeros ([`pinhole_pose_rows`]): a zero's sign aside, the same bits.
    #[inline(always)]
    fn pixel_with_pose_jacobian(
        &self,
        turned: DVec3,
        translation: DVec3,
    ) -> Option<(DVec2, [[f64; 6]; 2])> {
        let projected = self.direction_to_pixel_with_jacobian(turned + translation)?;
        Some(pinhole_pose_rows(turned, projected))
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
                    // A corner turned by the pose, 0.3 of the direction, and the translation
                    // the rest: its rows in (ω, t), a zero's sign aside (`+ 0.0` makes −0 +0).
                    let corner = DVec3::new(0.3 * direction.x, -0.2 * direction.z, 0.1);
                    out.push(
                        projection
                            .pixel_with_pose_jacobian(corner, direction - corner)
                            .map(|(p, [x, y])| {
                                [[p.x, p.y].as_slice(), &x, &y]
                                    .concat()
                                    .iter()
                                    .map(|v| (v + 0.0).to_bits())
                                    .collect()
                            }),
                    );
                }
            }
            out
        }
    }

    /// The projection [`with_projection`] picks gives the bits of the lens's own methods, for
    /// the pinhole, a fisheye and an OpenCV calibration (the cases it inlines), inside and
    /// outside each domain; the pinhole's rows in the pose's parameters, without the products
    /// of its Jacobian's zeros, are the general form's.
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

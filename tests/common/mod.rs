// SPDX-License-Identifier: MIT OR Apache-2.0
//! Shared test helpers: the process's one GPU context, and its skip/require policy.
#![allow(dead_code, reason = "each test binary uses a different subset")]

pub(crate) mod cli;
pub(crate) mod compare;

use std::sync::OnceLock;

use glam::{DMat3, DVec2, DVec3};
use rand::Rng;
use rand::rngs::StdRng;
use visphere::gpu::GpuContext;
use visphere::lens::Lens;
use visphere::pose::{MarkerSize, Pose};

/// The process's GPU context, or `None` (with a printed notice) where no adapter exists.
/// With `VISPHERE_REQUIRE_GPU=1` (as in CI) a missing adapter fails the test instead.
pub(crate) fn gpu() -> Option<&'static GpuContext> {
    static CONTEXT: OnceLock<Option<GpuContext>> = OnceLock::new();
    let context = CONTEXT.get_or_init(|| match GpuContext::new() {
        Ok(context) => Some(context),
        Err(error) => {
            if std::env::var("VISPHERE_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("VISPHERE_REQUIRE_GPU=1 but no GPU: {error}");
            }
            eprintln!("notice: skipping GPU test: {error}");
            None
        }
    });
    context.as_ref()
}

/// Angle in radians between two directions, accurate at small angles.
pub(crate) fn angle_between(a: glam::DVec3, b: glam::DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// A marker placed in front of the lens, and its corners' pixels.
pub(crate) struct Marker {
    pub(crate) truth: Pose,
    pub(crate) corners: [DVec2; 4],
}

pub(crate) fn random_unit(rng: &mut StdRng) -> DVec3 {
    loop {
        let v = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if let Some(u) = v.try_normalize().filter(|_| v.length() <= 1.0) {
            return u;
        }
    }
}

/// A random visible, front-facing marker: centre direction within `max_theta` of the axis,
/// 0.3–2 m away, tilted up to 60° from facing the camera, any roll.
pub(crate) fn random_marker(
    rng: &mut StdRng,
    lens: &Lens,
    size: MarkerSize,
    max_theta: f64,
) -> Marker {
    loop {
        let theta = rng.random_range(0.0..max_theta);
        let phi = rng.random_range(0.0..std::f64::consts::TAU);
        let direction = DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        let centre = direction * rng.random_range(0.3..2.0);
        let facing = -direction;
        let tilt_axis = facing.cross(random_unit(rng)).normalize();
        let tilt = rng.random_range(0.0..60f64.to_radians());
        let z = DMat3::from_axis_angle(tilt_axis, tilt) * facing;
        let x = z.cross(random_unit(rng)).normalize();
        let y = z.cross(x);
        let truth = Pose {
            rotation: DMat3::from_cols(x, y, z),
            translation: centre,
        };
        let object = size.object_points();
        let projected: Option<Vec<DVec2>> = object
            .iter()
            .map(|p| {
                lens.direction_to_pixel(truth.rotation * *p + truth.translation)
                    .filter(|q| lens.contains_pixel(*q))
            })
            .collect();
        if let Some(pixels) = projected {
            return Marker {
                truth,
                corners: [pixels[0], pixels[1], pixels[2], pixels[3]],
            };
        }
    }
}

/// Pixels of two packed RGBA8 pictures differing by more than 1 LSB in any channel.
pub(crate) fn pixels_beyond_1lsb(a: &[u32], b: &[u32]) -> usize {
    a.iter()
        .zip(b)
        .filter(|(x, y)| {
            x.to_le_bytes()
                .iter()
                .zip(y.to_le_bytes())
                .any(|(p, q)| p.abs_diff(q) > 1)
        })
        .count()
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Random markers for the pose benchmarks (`benches/pose.rs`, `benches/pose_optimum.rs`), pulled
//! in with `#[path]`: the same draws in the same order for both.

use std::ops::Range;

use glam::{DMat3, DVec2, DVec3};
use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use visphere::lens::Lens;
use visphere::pose::{MarkerSize, Pose};

/// One marker of `size` seen by `lens`: centred on the ray of a pixel drawn from `x` × `y`,
/// 0.3-2 m away, tilted up to 1 rad from facing the camera, any roll; its corners' pixels with
/// `noise` added to each coordinate. `None` where the centre or a corner leaves the lens (the
/// draws for the pose are taken all the same).
pub(crate) fn random_marker(
    rng: &mut StdRng,
    lens: &Lens,
    size: MarkerSize,
    (x, y): (Range<f64>, Range<f64>),
    noise: &Normal<f64>,
) -> Option<[DVec2; 4]> {
    let pixel = DVec2::new(rng.random_range(x), rng.random_range(y));
    let sight = lens.pixel_to_direction(pixel)?;
    let tilt = rng.random_range(0.0..1.0);
    let z = DMat3::from_axis_angle(sight.any_orthonormal_vector(), tilt) * -sight;
    let x = z
        .cross(DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            0.3,
        ))
        .normalize();
    let pose = Pose {
        rotation: DMat3::from_cols(x, z.cross(x), z),
        translation: sight * rng.random_range(0.3..2.0),
    };
    let corners: Option<Vec<DVec2>> = size
        .object_points()
        .iter()
        .map(|p| lens.direction_to_pixel(pose.rotation * *p + pose.translation))
        .collect();
    let c = corners?;
    let mut jitter = || DVec2::new(noise.sample(&mut *rng), noise.sample(&mut *rng));
    Some([
        c[0] + jitter(),
        c[1] + jitter(),
        c[2] + jitter(),
        c[3] + jitter(),
    ])
}

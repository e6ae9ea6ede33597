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
        .filter(|&(&x, &y)| visphere::picture::lsb_difference(x, y) > 1)
        .count()
}

/// A lens from lens-file TOML text, named `test.toml` in errors.
pub(crate) fn lens_from_toml(text: &str) -> visphere::Result<Lens> {
    let file: visphere::io::lens_file::LensFile =
        toml::from_str(text).expect("test lens files parse");
    file.resolve(std::path::Path::new("test.toml"))
}

/// One lens of every calibrated model, with realistic parameters (several reach beyond 90°).
pub(crate) fn every_calibrated_model() -> Vec<(&'static str, Lens)> {
    let lens = |text: &str| lens_from_toml(text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let size = "width = 1280\nheight = 960\nfx = 420.5\nfy = 419.25\ncx = 641.3\ncy = 478.9\n";
    let with = |model: &str, extra: &str| lens(&format!("model = \"{model}\"\n{size}{extra}"));
    let pinhole =
        "width = 1920\nheight = 1080\nfx = 1400.5\nfy = 1398.25\ncx = 965.3\ncy = 541.7\n";
    vec![
        (
            "universal-anamorphic",
            lens(
                "model = \"universal\"\nwidth = 1280\nheight = 960\nfx = 420.5\nfy = 350.0\ncx = 641.3\ncy = 478.9\nk = 0.25\n",
            ),
        ),
        (
            "opencv-rational",
            lens(&format!(
                "model = \"opencv\"\n{pinhole}distortion = [0.42, -0.11, 3e-4, -1e-4, 0.012, 0.71, -0.05, 0.025, 1.5e-3, -4e-4, -9e-4, 2e-4]\n"
            )),
        ),
        (
            "opencv-brown",
            lens(&format!(
                "model = \"opencv\"\n{pinhole}distortion = [-0.28, 0.071, 1.2e-4, -2.3e-4, -0.0081]\n"
            )),
        ),
        (
            "kb4",
            with(
                "kb4",
                "skew = 0.6\ndistortion = [0.0467, 0.0183, -0.0105, 0.0021]\n",
            ),
        ),
        (
            "mei",
            with(
                "mei",
                "skew = 0.35\nxi = 1.2\ndistortion = [-0.21, 0.043, 2e-4, -3e-4]\n",
            ),
        ),
        ("ucm", with("ucm", "alpha = 0.62\n")),
        ("eucm", with("eucm", "alpha = 0.63\nbeta = 1.04\n")),
        (
            "double-sphere",
            with("double-sphere", "xi = -0.24\nalpha = 0.567\n"),
        ),
        ("fov", with("fov", "w = 0.93\n")),
    ]
}

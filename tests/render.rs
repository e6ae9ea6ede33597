// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere render` against the scenes' analytic ground truth: the truth sidecar's corners are
//! where the picture shows them and solve back to its poses, an environment picture of the room
//! seen through a view matches the room rendered through it directly, and supersampling
//! converges. The real binary, in a temporary directory.

mod common;

use common::cli::{visphere, write};
use glam::{DMat3, DVec2, DVec3};
use visphere::engine::{DeviceChoice, Engine, RemapOptions};
use visphere::io::scene_truth::SceneTruth;
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::picture::{PackedImage, Picture};
use visphere::pose::{MarkerSize, PoseMethod, solve};
use visphere::scene::{SceneKind, marker_truth};
use visphere::view::{Projection, View};

fn luma(picture: &PackedImage, p: DVec2) -> f64 {
    let (x, y) = (p.x.round() as u32, p.y.round() as u32);
    let c = picture.pixels[(y * picture.width + x) as usize].to_le_bytes();
    (f64::from(c[0]) + f64::from(c[1]) + f64::from(c[2])) / 3.0
}

#[test]
fn truth_corners_are_where_the_picture_shows_them_and_solve_to_the_truth_poses() {
    let engine = Engine::open(DeviceChoice::Auto).unwrap();
    let fisheye = UniversalLens::from_fov(0.0, 240.0, FovAxis::Horizontal, 900, 900).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(fisheye), 10.0, -5.0, 4.0);
    let camera = DVec3::new(0.3, -0.2, 0.4);
    let picture = engine
        .render_scene(&view, SceneKind::Markers, camera, 1)
        .unwrap()
        .value;
    let truth = marker_truth(SceneKind::Markers, &[], &view, camera);
    assert_eq!(truth.len(), 6);
    let lens = Lens::Universal(fisheye);
    let mut solved = 0;
    for marker in &truth {
        let Some(corners) = marker
            .corners_px
            .iter()
            .copied()
            .collect::<Option<Vec<DVec2>>>()
        else {
            continue;
        };
        let centre = corners.iter().copied().sum::<DVec2>() / 4.0;
        for (i, corner) in corners.iter().enumerate() {
            // Just inside a corner is the black border; just outside, the wall.
            let inside = *corner + (centre - *corner) * 0.06;
            let outside = *corner - (centre - *corner) * 0.06;
            assert!(
                luma(&picture, inside) < 30.0,
                "{} corner {i} inside",
                marker.marker.label
            );
            assert!(
                luma(&picture, outside) > 40.0,
                "{} corner {i} outside",
                marker.marker.label
            );
        }
        let corners = [corners[0], corners[1], corners[2], corners[3]];
        let estimate = solve(
            &lens,
            &corners,
            MarkerSize::square(0.6),
            PoseMethod::Refined,
        )
        .unwrap_or_else(|e| panic!("{}: {e:?} at {corners:?}", marker.marker.label));
        let angle = estimate.best.pose.rotation_angle_to(&marker.pose);
        let offset = (estimate.best.pose.translation - marker.pose.translation).length();
        assert!(
            angle < 1e-6 && offset < 1e-9,
            "{}: {angle} deg, {offset} m",
            marker.marker.label
        );
        solved += 1;
    }
    // The 240-degree view sees five walls' markers whole.
    assert!(solved >= 5, "{solved}");
}

#[test]
fn an_environment_picture_seen_through_a_view_matches_the_direct_render() {
    let engine = Engine::open(DeviceChoice::Auto).unwrap();
    let camera = DVec3::new(0.2, -0.1, 0.3);
    let sphere = View {
        projection: Projection::Equirectangular {
            width: 2048,
            height: 1024,
        },
        rotation: DMat3::IDENTITY,
    };
    let environment = engine
        .render_scene(&sphere, SceneKind::Room, camera, 2)
        .unwrap()
        .value;
    let pinhole = UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 480, 360).unwrap();
    for yaw in [0.0, 100.0, 179.0] {
        let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), yaw, 20.0, 0.0);
        let direct = engine
            .render_scene(&view, SceneKind::Room, camera, 2)
            .unwrap()
            .value;
        let options = RemapOptions {
            filter: visphere::sampling::Filter::Bicubic,
            ..RemapOptions::default()
        };
        let Picture::Rgba8(through) = engine
            .render_environment(&Picture::Rgba8(environment.clone()), &view, options)
            .unwrap()
            .value
        else {
            panic!("an 8-bit environment renders 8-bit");
        };
        let db = direct.psnr_where_both_drawn(&through);
        eprintln!("environment vs direct render, yaw {yaw}: {db:.1} dB");
        assert!(db > 30.0, "yaw {yaw}: {db} dB");
    }
}

#[test]
fn supersampling_converges_on_the_checker_scene() {
    let engine = Engine::open(DeviceChoice::Auto).unwrap();
    let fisheye = UniversalLens::from_fov(0.5, 200.0, FovAxis::Horizontal, 400, 400).unwrap();
    let view = View {
        projection: Projection::Universal(fisheye),
        rotation: DMat3::IDENTITY,
    };
    let render = |n| {
        engine
            .render_scene(&view, SceneKind::Checker, DVec3::ZERO, n)
            .unwrap()
            .value
    };
    let reference = render(8);
    let (one, four) = (
        render(1).psnr_where_both_drawn(&reference),
        render(4).psnr_where_both_drawn(&reference),
    );
    eprintln!("checker against 8x8 rays: 1 ray {one:.1} dB, 4x4 rays {four:.1} dB");
    assert!(four > one + 6.0 && four > 30.0, "{one} {four}");
}

#[test]
fn render_command_writes_the_picture_and_its_truth_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "fisheye.toml",
        "model = \"universal\"\nk = 0.0\nwidth = 320\nheight = 320\nfov_deg = 200.0\n",
    );
    write(
        d,
        "pano.toml",
        "projection = \"equirectangular\"\nwidth = 256\nheight = 128\n",
    );
    for device in ["cpu", "auto"] {
        let out = format!("markers-{device}.png");
        let run = visphere(
            d,
            &[
                "--device",
                device,
                "render",
                "--view",
                "fisheye.toml",
                "--scene",
                "markers",
                "-o",
                &out,
            ],
        )
        .success();
        assert!(run.stdout().contains("6 markers"), "{}", run.stdout());
        let truth = SceneTruth::read(&d.join(format!("markers-{device}.truth.json"))).unwrap();
        assert_eq!(truth.markers.len(), 6);
        assert!(truth.markers[0].corners_px.iter().all(Option::is_some));
        assert_eq!(image::open(d.join(&out)).unwrap().width(), 320);
    }
    // An environment: the room as a panorama, then seen through the fisheye.
    visphere(d, &["render", "--view", "pano.toml", "-o", "pano.png"]).success();
    let env = visphere(
        d,
        &[
            "render",
            "--view",
            "fisheye.toml",
            "--scene",
            "pano.png",
            "--interpolation",
            "bicubic",
            "-o",
            "env.exr",
        ],
    )
    .success();
    assert!(d.join("env.exr").exists() && d.join("env.truth.json").exists());
    assert!(!env.stderr().contains("not 2:1"), "{}", env.stderr());
    // A panorama that is not 2:1 is sampled stretched, and said to be.
    write(
        d,
        "square.toml",
        "projection = \"equirectangular\"\nwidth = 128\nheight = 128\n",
    );
    visphere(d, &["render", "--view", "square.toml", "-o", "square.png"]).success();
    let stretched = visphere(
        d,
        &[
            "render",
            "--view",
            "fisheye.toml",
            "--scene",
            "square.png",
            "-o",
            "s.png",
        ],
    )
    .success();
    assert!(
        stretched
            .stderr()
            .contains("square.png is 128x128, not 2:1: an equirectangular picture"),
        "{}",
        stretched.stderr()
    );
    // Existing outputs are kept; a bad scene or camera is one line naming it.
    let again = visphere(d, &["render", "--view", "pano.toml", "-o", "pano.png"]);
    assert_eq!(again.code(), 1);
    for (args, word) in [
        (
            vec![
                "render",
                "--view",
                "pano.toml",
                "--scene",
                "nope",
                "-o",
                "x.png",
            ],
            "nope",
        ),
        (
            vec![
                "render",
                "--view",
                "pano.toml",
                "--camera",
                "1,2",
                "-o",
                "y.png",
            ],
            "--camera",
        ),
    ] {
        let run = visphere(d, &args);
        assert_eq!(run.code(), 1, "{}", run.stderr());
        assert!(run.stderr().contains(word), "{}", run.stderr());
        assert_eq!(
            run.stderr().trim_end().lines().count(),
            1,
            "{}",
            run.stderr()
        );
    }
}

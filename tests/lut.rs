// SPDX-License-Identifier: MIT OR Apache-2.0
//! LUT textures: written and read back in every format and v convention within each format's
//! precision, the inverse cube map's faces where its conventions put them, and the command.

mod common;

use common::cli::{visphere, write};
use glam::{DVec2, DVec3};
use visphere::io::lut::{
    CUBE_FACES, LutPrecision, VOrigin, cube_face_view, join_cube_faces, read_lut, write_lut,
};
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::view::{Projection, View};

fn fisheye() -> Lens {
    Lens::Universal(UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 1024, 768).unwrap())
}

#[test]
fn forward_luts_read_back_within_their_precision() {
    let dir = tempfile::tempdir().unwrap();
    let lens = fisheye();
    let pinhole = UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 320, 240).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 30.0, 10.0, 0.0);
    let map = visphere::cpu::reproject::reproject_map(&lens, &view);
    // Worst position error in source pixels: f32 rounding, f16's 11-bit mantissa (u near 1 is
    // 1/2048 of 1024 px), 16-bit PNG's 1/65535.
    for (name, precision, tolerance_px) in [
        ("f32.exr", LutPrecision::F32, 1e-3),
        ("f16.exr", LutPrecision::F16, 0.3),
        ("u16.png", LutPrecision::U16, 0.01),
    ] {
        for origin in [VOrigin::Bottom, VOrigin::Top] {
            let path = dir.path().join(format!("{origin:?}-{name}"));
            write_lut(
                &path,
                &map,
                precision,
                origin,
                visphere::io::atomic::Overwrite::Allow,
            )
            .unwrap();
            let back = read_lut(&path, (1024, 768), origin).unwrap();
            assert_eq!((back.width, back.height), (map.width, map.height));
            let mut worst = 0.0f32;
            for i in 0..map.coords.len() {
                assert_eq!(
                    map.is_valid(i),
                    back.is_valid(i),
                    "{name} {origin:?} texel {i}"
                );
                if map.is_valid(i) {
                    let (a, b) = (map.coords[i], back.coords[i]);
                    worst = worst.max((a[0] - b[0]).abs().max((a[1] - b[1]).abs()));
                }
            }
            eprintln!("{name} {origin:?}: worst {worst:.2e} px");
            assert!(worst < tolerance_px, "{name} {origin:?}: {worst} px");
        }
    }
    // An 8-bit PNG is no LUT visphere writes (a position to 1/255 of the picture).
    let eight = dir.path().join("eight.png");
    image::RgbaImage::from_pixel(4, 4, image::Rgba([10, 20, 30, 255]))
        .save(&eight)
        .unwrap();
    let refused = read_lut(&eight, (1024, 768), VOrigin::Top)
        .unwrap_err()
        .to_string();
    assert!(
        refused.contains("an 8-bit PNG: a LUT PNG is 16-bit RGBA"),
        "{refused}"
    );
    // The extension must name the format.
    assert!(
        write_lut(
            &dir.path().join("x.tif"),
            &map,
            LutPrecision::F32,
            VOrigin::Top,
            visphere::io::atomic::Overwrite::Allow
        )
        .is_err()
    );
}

#[test]
fn inverse_cube_map_faces_follow_their_conventions() {
    let lens = fisheye();
    let side = 16u32;
    let faces: Vec<_> = (0..6)
        .map(|f| visphere::cpu::reproject::reproject_map(&lens, &cube_face_view(f, side).unwrap()))
        .collect();
    let cube = join_cube_faces(&faces);
    assert_eq!((cube.width, cube.height), (6 * side, side));
    let centre = DVec2::splat((f64::from(side) - 1.0) / 2.0);
    let axes = [
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::Z,
        DVec3::NEG_Z,
    ];
    for (face, axis) in axes.iter().enumerate() {
        let view = cube_face_view(face, side).unwrap();
        let ray = view.input_ray(centre).unwrap();
        assert!(
            (ray - *axis).length() < 1e-12,
            "{}: {ray}",
            CUBE_FACES[face].0
        );
        // Every texel of the joined map is the face's own.
        for y in 0..side {
            for x in 0..side {
                let joined = cube.coords[(y * cube.width + face as u32 * side + x) as usize];
                assert_eq!(joined, faces[face].coords[(y * side + x) as usize]);
            }
        }
    }
    // The top of the downward face looks forward, of the upward face back.
    let top = DVec2::new(centre.x, 0.0);
    assert!(cube_face_view(2, side).unwrap().input_ray(top).unwrap().z > 0.5);
    assert!(cube_face_view(3, side).unwrap().input_ray(top).unwrap().z < -0.5);
    // The forward face sees the lens's centre at its centre.
    let forward = &faces[4];
    let i = (side / 2 * side + side / 2) as usize;
    assert!(forward.is_valid(i));
}

#[test]
fn lut_command_writes_forward_and_inverse_luts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "lens.toml",
        "k = 0.0\nwidth = 640\nheight = 480\nfov_deg = 200.0\n",
    );
    write(
        d,
        "view.toml",
        "k = 1.0\nwidth = 160\nheight = 120\nfov_deg = 90.0\nyaw_deg = 20.0\n",
    );
    for args in [
        vec![
            "lut",
            "--lens",
            "lens.toml",
            "--view",
            "view.toml",
            "-o",
            "fwd.exr",
        ],
        vec![
            "lut",
            "--lens",
            "lens.toml",
            "--view",
            "view.toml",
            "-o",
            "fwd.png",
            "--v-down",
        ],
        vec![
            "lut",
            "--lens",
            "lens.toml",
            "--inverse",
            "equirectangular",
            "--size",
            "256x128",
            "-o",
            "inv.exr",
            "--half",
        ],
        vec![
            "lut",
            "--lens",
            "lens.toml",
            "--inverse",
            "cubemap",
            "--size",
            "32",
            "-o",
            "cube.png",
        ],
    ] {
        let run = visphere(d, &args).success();
        assert!(run.stdout().contains("LUT"), "{}", run.stdout());
    }
    let cube = image::open(d.join("cube.png")).unwrap();
    assert_eq!((cube.width(), cube.height()), (192, 32));
    let inverse = read_lut(&d.join("inv.exr"), (640, 480), VOrigin::Bottom).unwrap();
    assert_eq!((inverse.width, inverse.height), (256, 128));
    let bad = visphere(
        d,
        &[
            "lut",
            "--lens",
            "lens.toml",
            "--view",
            "view.toml",
            "--half",
            "-o",
            "x.png",
        ],
    );
    assert_eq!(bad.code(), 1);
    assert!(bad.stderr().contains("--half"), "{}", bad.stderr());
}

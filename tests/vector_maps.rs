// SPDX-License-Identifier: MIT OR Apache-2.0
//! Vector maps: EXR and PNG round trips, and a baked map read back as a lens reproducing the
//! parametric lens it came from, both ways.

mod common;

use glam::{DVec2, Vec4};
use visphere::io::lens_file::load_lens;
use visphere::io::vector_map::{MapPrecision, read_vector_map, write_vector_map};
use visphere::lens::{FovAxis, Lens, UniversalLens, VectorMap, VectorMapLens};

/// PNG quantisation: 16-bit unorm of (v + 1)/2 is within 2^-16 per component, about 2.6e-5 rad
/// worst case after re-normalisation (universal-model.md §7 measured 0.0015°).
const PNG16_ANGLE_TOLERANCE_RAD: f64 = 3e-5;
/// f16 EXR: relative error 4.9e-4 per component (toolchain-notes §12).
const F16_ANGLE_TOLERANCE_RAD: f64 = 1e-3;

fn fisheye() -> UniversalLens {
    UniversalLens::from_fov(0.0, 280.0, FovAxis::Diagonal, 203, 151).unwrap()
}

fn baked(lens: &UniversalLens) -> VectorMap {
    visphere::cpu::bake::bake(&Lens::Universal(*lens)).unwrap()
}

fn worst_angle(a: &VectorMap, b: &VectorMap) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let mut worst: f64 = 0.0;
    for (x, y) in a.texels.iter().zip(&b.texels) {
        assert_eq!(x.w > 0.5, y.w > 0.5, "validity changed");
        if x.w > 0.5 {
            worst = worst.max(common::angle_between(
                x.truncate().as_dvec3(),
                y.truncate().as_dvec3(),
            ));
        }
    }
    worst
}

#[test]
fn exr_f32_round_trip_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    // A lens with invalid texels: orthographic, 180 degrees across the height, so the corners
    // lie outside its disc.
    let lens = UniversalLens::from_fov(-1.0, 180.0, FovAxis::Vertical, 120, 80).unwrap();
    let map = baked(&lens);
    assert!(map.valid_count() < map.texels.len());
    let path = dir.path().join("map.exr");
    write_vector_map(
        &path,
        &map,
        MapPrecision::F32,
        "test",
        visphere::io::atomic::Overwrite::Allow,
    )
    .unwrap();
    let back = read_vector_map(&path).unwrap();
    // Re-normalising an f32 unit vector may move its last bit or two (ulp at 1 is 1.2e-7).
    assert!(worst_angle(&map, &back) < 1e-7);
    assert!(
        back.texels
            .iter()
            .zip(&map.texels)
            .all(|(a, b)| (*a - *b).abs().max_element() < 2.5e-7)
    );
}

#[test]
fn exr_f16_and_png16_round_trips_stay_within_quantisation() {
    let dir = tempfile::tempdir().unwrap();
    let map = baked(&fisheye());
    let half = dir.path().join("half.exr");
    write_vector_map(
        &half,
        &map,
        MapPrecision::F16,
        "test",
        visphere::io::atomic::Overwrite::Allow,
    )
    .unwrap();
    let half_error = worst_angle(&map, &read_vector_map(&half).unwrap());
    let png = dir.path().join("map.png");
    write_vector_map(
        &png,
        &map,
        MapPrecision::F32,
        "test",
        visphere::io::atomic::Overwrite::Allow,
    )
    .unwrap();
    let png_error = worst_angle(&map, &read_vector_map(&png).unwrap());
    eprintln!("f16 EXR worst {half_error:.2e} rad, 16-bit PNG worst {png_error:.2e} rad");
    assert!(half_error < F16_ANGLE_TOLERANCE_RAD);
    assert!(png_error < PNG16_ANGLE_TOLERANCE_RAD);
}

#[test]
fn png_header_names_the_generator_and_the_lens() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.png");
    write_vector_map(
        &path,
        &baked(&fisheye()),
        MapPrecision::F32,
        "universal k=0 test-lens",
        visphere::io::atomic::Overwrite::Allow,
    )
    .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains("visphere 0."), "no Software chunk");
    assert!(text.contains("universal k=0 test-lens"), "no lens chunk");
}

/// The vector-map lens reproduces the parametric lens between texel centres, where bilinear
/// interpolation of unit vectors errs by about (angular pixel size)²/8.
#[test]
fn vector_map_lens_reproduces_the_parametric_lens() {
    let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 400, 300).unwrap();
    let map_lens = VectorMapLens::new(baked(&lens)).unwrap();
    let pixel_angle = 200f64.to_radians() / 400.0;
    let interpolation_bound = pixel_angle * pixel_angle / 8.0 + 1e-7;
    let mut worst: f64 = 0.0;
    for j in 0..150 {
        for i in 0..200 {
            let pixel = DVec2::new(i as f64 * 1.993 + 0.11, j as f64 * 1.997 + 0.37);
            let (Some(a), Some(b)) = (
                lens.pixel_to_direction(pixel),
                map_lens.pixel_to_direction(pixel),
            ) else {
                panic!("{pixel} lost");
            };
            worst = worst.max(common::angle_between(a, b));
        }
    }
    eprintln!("interpolated map vs model: worst {worst:.2e} rad (bound {interpolation_bound:.2e})");
    assert!(worst < interpolation_bound);
    // At texel centres the map is the model up to f32.
    for (x, y) in [(0.0, 0.0), (199.0, 149.0), (399.0, 299.0)] {
        let p = DVec2::new(x, y);
        assert!(
            common::angle_between(
                lens.pixel_to_direction(p).unwrap(),
                map_lens.pixel_to_direction(p).unwrap()
            ) < 1e-7
        );
    }
}

/// In the half pixel beyond the outermost texel centres the map is extrapolated, so it covers
/// the picture to its edge as its lens does: at the corners (−0.5, −0.5) and (W − 0.5, H − 0.5)
/// within the interpolation bound of the model (the edge texels' own directions there, half a
/// pixel off, made a 200° lens's map 199.8°), and those edge pixels invert to themselves.
#[test]
fn vector_map_lens_covers_the_picture_to_its_edge() {
    let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 400, 300).unwrap();
    let map_lens = VectorMapLens::new(baked(&lens)).unwrap();
    let pixel_angle = 200f64.to_radians() / 400.0;
    // Extrapolating a half pixel errs about as interpolating does, (3/8)·h²·|curvature|.
    let bound = 3.0 * pixel_angle * pixel_angle / 8.0 + 1e-7;
    for (x, y) in [
        (-0.5, -0.5),
        (399.5, 299.5),
        (-0.5, 150.2),
        (200.7, -0.5),
        (399.5, 0.0),
    ] {
        let p = DVec2::new(x, y);
        let (a, b) = (
            lens.pixel_to_direction(p).unwrap(),
            map_lens.pixel_to_direction(p).unwrap(),
        );
        let angle = common::angle_between(a, b);
        assert!(
            angle < bound,
            "{p}: {angle:.2e} rad from the model (bound {bound:.2e})"
        );
        let back = map_lens
            .direction_to_pixel(b)
            .unwrap_or_else(|| panic!("{p} has no way back"));
        assert!((back - p).length() < 1e-3, "{p} came back as {back}");
    }
    // The picture's left and right edges, 200° apart: 160° the short way round.
    let across = common::angle_between(
        map_lens
            .pixel_to_direction(DVec2::new(-0.5, 149.5))
            .unwrap(),
        map_lens
            .pixel_to_direction(DVec2::new(399.5, 149.5))
            .unwrap(),
    )
    .to_degrees();
    assert!((across - 160.0).abs() < 0.01, "{across}");
}

#[test]
fn vector_map_lens_inverts_to_the_same_pixel() {
    let lens = fisheye();
    let map_lens = VectorMapLens::new(baked(&lens)).unwrap();
    let mut worst: f64 = 0.0;
    for j in 0..15 {
        for i in 0..20 {
            let pixel = DVec2::new(i as f64 * 10.1 + 0.3, j as f64 * 10.0 + 0.6);
            let direction = map_lens.pixel_to_direction(pixel).unwrap();
            let back = map_lens
                .direction_to_pixel(direction)
                .unwrap_or_else(|| panic!("{pixel} has no way back"));
            worst = worst.max((back - pixel).length());
        }
    }
    assert!(worst < 1e-3, "worst inverse error {worst} px");
    // A direction the map does not cover (behind an orthographic lens) has no pixel.
    let ortho = UniversalLens::from_fov(-1.0, 150.0, FovAxis::Horizontal, 64, 64).unwrap();
    let ortho_map = VectorMapLens::new(baked(&ortho)).unwrap();
    assert_eq!(ortho_map.direction_to_pixel(glam::DVec3::NEG_Z), None);
}

#[test]
fn a_baked_map_is_a_lens_file() {
    let dir = tempfile::tempdir().unwrap();
    let lens = fisheye();
    let map_path = dir.path().join("fisheye.exr");
    write_vector_map(
        &map_path,
        &baked(&lens),
        MapPrecision::F32,
        "test",
        visphere::io::atomic::Overwrite::Allow,
    )
    .unwrap();
    std::fs::write(
        dir.path().join("lens.toml"),
        "model = \"vector-map\"\npath = \"fisheye.exr\"\n",
    )
    .unwrap();
    for source in [dir.path().join("lens.toml"), map_path] {
        let loaded = load_lens(&source).unwrap();
        assert!(matches!(loaded, Lens::VectorMap(_)));
        let p = DVec2::new(50.0, 60.0);
        assert!(
            common::angle_between(
                loaded.pixel_to_direction(p).unwrap(),
                lens.pixel_to_direction(p).unwrap()
            ) < 1e-7
        );
    }
}

#[test]
fn malformed_map_files_are_refused_with_their_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.exr");
    std::fs::write(&path, b"not an exr at all").unwrap();
    let message = read_vector_map(&path).unwrap_err().to_string();
    assert!(message.contains("broken.exr"), "{message}");
    let png = dir.path().join("broken.png");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\nshort").unwrap();
    let message = read_vector_map(&png).unwrap_err().to_string();
    assert!(message.contains("broken.png"), "{message}");
    assert!(VectorMap::new(2, 2, vec![Vec4::ZERO; 3]).is_err());
    assert!(VectorMapLens::new(VectorMap::new(2, 2, vec![Vec4::ZERO; 4]).unwrap()).is_err());
}

/// A view of the whole sphere through a 200° fisheye's map (most of its rays miss the lens,
/// and the map's inverse refuses them at its direction index, where it searched a coarse grid
/// of texels for each) agrees with the view through the lens itself: the same source positions
/// within the map's interpolation error wherever both have one, and a source for the same rays
/// but for those within a pixel of the picture's edge, where the two lenses end a hair apart.
#[test]
fn a_whole_sphere_view_through_a_map_agrees_with_its_lens() {
    let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 400, 300).unwrap();
    let map_lens = Lens::VectorMap(VectorMapLens::new(baked(&lens)).unwrap());
    let view = visphere::view::View::from_yaw_pitch_roll(
        visphere::view::Projection::Equirectangular {
            width: 720,
            height: 360,
        },
        0.0,
        0.0,
        0.0,
    );
    let engine = visphere::engine::Engine::open(visphere::engine::DeviceChoice::Cpu).unwrap();
    let through_lens = engine
        .reprojection_map(&Lens::Universal(lens), &view)
        .unwrap()
        .value;
    let through_map = engine.reprojection_map(&map_lens, &view).unwrap().value;
    let near_the_edge =
        |p: [f32; 2]| p[0] < 0.5 || p[1] < 0.5 || p[0] > 400.0 - 1.5 || p[1] > 300.0 - 1.5;
    let (mut both, mut worst, mut one_only): (usize, f64, usize) = (0, 0.0, 0);
    for i in 0..through_lens.coords.len() {
        match (through_lens.is_valid(i), through_map.is_valid(i)) {
            (true, true) => {
                let (a, b) = (through_lens.coords[i], through_map.coords[i]);
                worst = worst.max(f64::from((a[0] - b[0]).hypot(a[1] - b[1])));
                both += 1;
            }
            (true, false) => {
                assert!(
                    near_the_edge(through_lens.coords[i]),
                    "{i}: only the lens's"
                );
                one_only += 1;
            }
            (false, true) => {
                assert!(near_the_edge(through_map.coords[i]), "{i}: only the map's");
                one_only += 1;
            }
            (false, false) => {}
        }
    }
    eprintln!("{both} rays through both, {one_only} through one, worst {worst:.2e} px");
    let pixels = through_lens.coords.len();
    assert!(
        both > pixels / 3 && both < pixels * 2 / 3,
        "{both} of {pixels}"
    );
    assert!(one_only * 200 < both, "{one_only}");
    assert!(worst < 0.02, "{worst} px");
}

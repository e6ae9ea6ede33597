// SPDX-License-Identifier: MIT OR Apache-2.0
//! Full-frame reprojection: a rendered fisheye picture reprojected into a rectilinear view
//! matches rendering that view directly; GPU against CPU; view conventions.

mod common;

use glam::{DMat3, DVec2, DVec3};
use image::{Rgba, RgbaImage};
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::picture::PackedImage;
use visphere::pose::{MarkerSize, Pose};
use visphere::sampling::{Background, Filter};
use visphere::view::{Projection, View, equirectangular_ray};

/// A smooth texture, never black (black marks the background).
fn texture(u: f64, v: f64) -> Rgba<u8> {
    let tau = std::f64::consts::TAU;
    let c = |x: f64| (255.0 * (0.5 + 0.3 * x)).round() as u8;
    Rgba([
        c((tau * (1.2 * u + 0.3 * v)).sin()),
        c((tau * (0.4 * u - 0.9 * v)).cos()),
        c((tau * u * v).sin()),
        255,
    ])
}

const BLACK: Rgba<u8> = Rgba([0, 0, 0, 255]);
/// Largest difference between the GPU's (f32) and the CPU's (f64) map entries, pixels.
const MAP_TOLERANCE_PX: f32 = 2e-3;

/// A 2 x 1.5 m textured wall 1.5 m away, 60 degrees off the fisheye's axis.
fn scene() -> (Pose, MarkerSize) {
    let sight = DVec3::new(60f64.to_radians().sin(), 0.0, 60f64.to_radians().cos());
    let z = -sight;
    let x = DVec3::Y.cross(z).normalize();
    (
        Pose {
            rotation: DMat3::from_cols(x, z.cross(x), z),
            translation: sight * 1.5,
        },
        MarkerSize {
            width: 2.0,
            height: 1.5,
        },
    )
}

/// PSNR over pixels well inside the rectangle in `truth` (all 8 neighbours on it too).
fn psnr_inside(truth: &RgbaImage, test: &RgbaImage) -> (f64, usize) {
    let (mut sum, mut n) = (0.0, 0usize);
    for y in 1..truth.height() - 1 {
        for x in 1..truth.width() - 1 {
            let inside = (-1i32..=1).all(|dy| {
                (-1i32..=1).all(|dx| {
                    *truth.get_pixel((x as i32 + dx) as u32, (y as i32 + dy) as u32) != BLACK
                })
            });
            if !inside {
                continue;
            }
            let (a, b) = (truth.get_pixel(x, y), test.get_pixel(x, y));
            for k in 0..3 {
                let d = f64::from(a[k]) - f64::from(b[k]);
                sum += d * d;
            }
            n += 3;
        }
    }
    (10.0 * (255.0f64 * 255.0 / (sum / n as f64)).log10(), n / 3)
}

#[test]
fn fisheye_reprojected_to_rectilinear_matches_a_direct_render() {
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 1600, 1600).unwrap();
    let (pose, size) = scene();
    let picture =
        visphere::draw::render_rectangle(&Lens::Universal(fisheye), &pose, size, texture, BLACK);
    let pinhole = UniversalLens::from_fov(1.0, 70.0, FovAxis::Horizontal, 640, 480).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 60.0, 0.0, 0.0);
    // The direct render: the same scene seen by the turned pinhole, i.e. the pose in its frame.
    let in_view = Pose {
        rotation: view.rotation.transpose() * pose.rotation,
        translation: view.rotation.transpose() * pose.translation,
    };
    let truth =
        visphere::draw::render_rectangle(&Lens::Universal(pinhole), &in_view, size, texture, BLACK);
    let source = PackedImage::from_rgba(&picture);
    let black = Background([0.0, 0.0, 0.0, 1.0]);
    let cpu_map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    let gpu_remapper = common::gpu().map(|gpu| {
        let gpu_map = visphere::gpu::reproject::reproject_map(gpu, fisheye, &view).unwrap();
        let (mut worst, mut mismatched) = (0.0f32, 0usize);
        for i in 0..cpu_map.coords.len() {
            match (cpu_map.is_valid(i), gpu_map.is_valid(i)) {
                (true, true) => {
                    let (a, b) = (cpu_map.coords[i], gpu_map.coords[i]);
                    worst = worst.max((a[0] - b[0]).abs().max((a[1] - b[1]).abs()));
                }
                (false, false) => {}
                _ => mismatched += 1,
            }
        }
        eprintln!("GPU map vs CPU map: worst {worst:.2e} px, {mismatched} validity mismatches");
        // f32 rays and refined atan2 against f64; validity may differ only on the picture's edge.
        assert!(worst < MAP_TOLERANCE_PX, "{worst}");
        assert!(mismatched * 1000 < cpu_map.coords.len());
        visphere::gpu::remap::GpuRemapper::new(gpu, &gpu_map, black).unwrap()
    });
    for (filter, goal) in [
        (Filter::Nearest, 30.0),
        (Filter::Bilinear, 40.0),
        (Filter::Bicubic, 40.0),
        (Filter::Lanczos3, 40.0),
    ] {
        let cpu = visphere::cpu::remap::remap(&source, &cpu_map, filter, black);
        let (psnr, n) = psnr_inside(&truth, &cpu.to_rgba());
        eprintln!(
            "{filter:?}: CPU reprojection against direct render {psnr:.1} dB over {n} pixels"
        );
        assert!(n > 100_000 && psnr > goal, "{filter:?}: {psnr} dB");
        if let Some(remapper) = &gpu_remapper {
            let gpu_out = remapper.remap(&source, filter).unwrap();
            let off = common::pixels_beyond_1lsb(&gpu_out.pixels, &cpu.pixels);
            eprintln!("{filter:?}: GPU vs CPU: {off} pixels differ by more than 1 LSB");
            // f32 against f64 ray arithmetic moves sample positions by about 1e-4 px; only pixels
            // on the rectangle's edge or a nearest-neighbour boundary can differ by more.
            assert!(
                off * 200 < gpu_out.pixels.len(),
                "{filter:?}: {off} pixels off"
            );
            let (gpu_psnr, _) = psnr_inside(&truth, &gpu_out.to_rgba());
            assert!(gpu_psnr > goal, "{filter:?}: GPU {gpu_psnr} dB");
        }
    }
}

#[test]
fn equirectangular_views_cover_the_sphere_and_look_forward_at_their_centre() {
    let (w, h) = (720, 360);
    let centre = equirectangular_ray(DVec2::new(359.5, 179.5), w, h);
    assert!((centre - DVec3::Z).length() < 1e-12);
    let top = equirectangular_ray(DVec2::new(100.0, -0.5), w, h);
    assert!((top - DVec3::NEG_Y).length() < 1e-12);
    let right = equirectangular_ray(DVec2::new(539.5, 179.5), w, h);
    assert!((right - DVec3::X).length() < 1e-12);
    // A 280-degree fisheye reprojected to equirectangular keeps the back hemisphere's rim.
    let fisheye = UniversalLens::from_fov(0.0, 280.0, FovAxis::Horizontal, 400, 400).unwrap();
    let source =
        PackedImage::from_rgba(&RgbaImage::from_pixel(400, 400, Rgba([200, 100, 50, 255])));
    let view = View {
        projection: Projection::Equirectangular {
            width: w,
            height: h,
        },
        rotation: DMat3::IDENTITY,
    };
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    let out = visphere::cpu::remap::remap(&source, &map, Filter::Bilinear, Background::default());
    let covered = out.pixels.iter().filter(|p| **p != 0).count() as f64 / out.pixels.len() as f64;
    // The picture's inscribed circle spans 280 degrees: 1 - cos(140)/... of the sphere, about 88 %
    // of its solid angle, more of an equirectangular picture's area, which oversamples the poles.
    assert!(covered > 0.8 && covered < 1.0, "covered {covered}");
}

#[test]
fn yaw_pitch_roll_follow_the_documented_conventions() {
    let lens = UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 101, 101).unwrap();
    let centre = DVec2::new(50.0, 50.0);
    let yaw = View::from_yaw_pitch_roll(Projection::Universal(lens), 90.0, 0.0, 0.0);
    assert!((yaw.input_ray(centre).unwrap() - DVec3::X).length() < 1e-12);
    let pitch = View::from_yaw_pitch_roll(Projection::Universal(lens), 0.0, 90.0, 0.0);
    assert!((pitch.input_ray(centre).unwrap() - DVec3::NEG_Y).length() < 1e-12);
    // Roll 90 turns the view clockwise: its right-hand edge looks down.
    let roll = View::from_yaw_pitch_roll(Projection::Universal(lens), 0.0, 0.0, 90.0);
    let right_edge = roll.input_ray(DVec2::new(100.0, 50.0)).unwrap();
    assert!(
        right_edge.y > 0.5 && right_edge.x.abs() < 1e-9,
        "{right_edge}"
    );
}

/// The scene renderer on the GPU against its CPU twin, and the scene's fisheye picture
/// reprojected to a rectilinear view against the view rendered directly.
#[test]
fn scene_renders_alike_and_reprojects_to_the_direct_render() {
    let camera = DVec3::new(0.2, -0.1, 0.3);
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 1024, 1024).unwrap();
    let fisheye_view = View {
        projection: Projection::Universal(fisheye),
        rotation: DMat3::IDENTITY,
    };
    let cpu = visphere::cpu::scene::scene(&fisheye_view, camera);
    if let Some(gpu) = common::gpu() {
        let gpu_picture = visphere::gpu::scene::scene(gpu, &fisheye_view, camera).unwrap();
        let off = common::pixels_beyond_1lsb(&gpu_picture.pixels, &cpu.pixels);
        eprintln!(
            "scene: GPU vs CPU: {off} of {} pixels differ by more than 1 LSB",
            cpu.pixels.len()
        );
        // Only pixels whose ray grazes a wall corner or a marker cell's edge may differ.
        assert!(off * 1000 < cpu.pixels.len(), "{off}");
    }
    let pinhole = UniversalLens::from_fov(1.0, 80.0, FovAxis::Horizontal, 640, 480).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 0.0, 0.0, 0.0);
    let direct = visphere::cpu::scene::scene(&view, camera).to_rgba();
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    let reprojected =
        visphere::cpu::remap::remap(&cpu, &map, Filter::Bilinear, Background::default()).to_rgba();
    let (mut sum, mut n) = (0.0, 0usize);
    for (a, b) in direct.pixels().zip(reprojected.pixels()) {
        for k in 0..3 {
            let d = f64::from(a[k]) - f64::from(b[k]);
            sum += d * d;
            n += 1;
        }
    }
    let psnr = 10.0 * (255.0f64 * 255.0 / (sum / n as f64)).log10();
    eprintln!("scene: fisheye reprojected to rectilinear against the direct render: {psnr:.1} dB");
    // The marker's sharp cells and the room's corners limit this below the smooth-texture test.
    assert!(psnr > 32.0, "{psnr}");
}

#[test]
fn a_view_can_face_a_marker_from_a_pose_result() {
    let dir = tempfile::tempdir().unwrap();
    let marker_x = DVec3::new(0.0, 0.6, 0.8);
    let t = DVec3::new(1.0, -0.5, 0.4);
    let poses = serde_json::json!({"quads": [
        {"id": "other", "status": "the quad is mirrored"},
        {"id": "m7", "status": "ok", "rotation": [[marker_x.x, 0.0, 0.0], [marker_x.y, 0.0, 0.0], [marker_x.z, 0.0, 0.0]], "translation": [t.x, t.y, t.z]},
    ]});
    std::fs::write(dir.path().join("poses.json"), poses.to_string()).unwrap();
    let view_path = dir.path().join("view.toml");
    std::fs::write(&view_path, "k = 1.0\nwidth = 101\nheight = 101\nfov_deg = 60.0\nface_marker = { poses = \"poses.json\", id = \"m7\" }\n").unwrap();
    let view = visphere::io::view_file::load_view(&view_path).unwrap();
    let centre = view.input_ray(DVec2::new(50.0, 50.0)).unwrap();
    assert!((centre - t.normalize()).length() < 1e-12);
    let right = view.input_ray(DVec2::new(100.0, 50.0)).unwrap();
    assert!(
        (right - centre).dot(marker_x) > 0.0,
        "the marker's x axis should point right"
    );
    // A quad without a pose, or a missing id, is a clear error naming the file.
    for id in ["other", "nope"] {
        std::fs::write(&view_path, format!("k = 1.0\nwidth = 101\nheight = 101\nfov_deg = 60.0\nface_marker = {{ poses = \"poses.json\", id = \"{id}\" }}\n")).unwrap();
        let message = visphere::io::view_file::load_view(&view_path)
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("poses.json") && message.contains(id),
            "{message}"
        );
    }
}

/// 16-bit and float pictures keep their depth through the GPU remap and its CPU twin; float
/// values above 1 survive.
#[test]
fn sixteen_bit_and_float_pictures_round_trip() {
    use visphere::picture::FloatImage;
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 320, 240).unwrap();
    let pinhole = UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 200, 150).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 10.0, 5.0, 0.0);
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    let gradient = |scale: f32, unit_range: bool| FloatImage {
        width: 320,
        height: 240,
        pixels: (0..320 * 240)
            .map(|i| {
                let (x, y) = ((i % 320) as f32 / 319.0, (i / 320) as f32 / 239.0);
                [x * scale, y * scale, (x * y) * scale, 1.0]
            })
            .collect(),
        unit_range,
    };
    for (source, tolerance) in [
        (gradient(1.0, true), 1.5 / 65535.0),
        (gradient(4.0, false), 1e-5),
    ] {
        for filter in [Filter::Bilinear, Filter::Lanczos3] {
            let cpu =
                visphere::cpu::remap::remap_float(&source, &map, filter, Background::default());
            // 16-bit output resolves steps far finer than 8 bits: the gradient stays smooth.
            let distinct: std::collections::BTreeSet<u32> =
                cpu.pixels.iter().map(|p| p[0].to_bits()).collect();
            assert!(
                distinct.len() > 1000,
                "{filter:?}: {} levels",
                distinct.len()
            );
            if !source.unit_range {
                assert!(
                    cpu.pixels.iter().any(|p| p[0] > 2.0),
                    "float values above 1 must survive"
                );
            }
            if let Some(gpu) = common::gpu() {
                let remapper =
                    visphere::gpu::remap::GpuRemapper::new(gpu, &map, Background::default())
                        .unwrap();
                let out = remapper.remap_float(&source, filter).unwrap();
                let worst = out
                    .pixels
                    .iter()
                    .zip(&cpu.pixels)
                    .flat_map(|(a, b)| {
                        (0..4).map(move |k| (a[k] - b[k]).abs() / b[k].abs().max(1.0))
                    })
                    .fold(0.0f32, f32::max);
                eprintln!(
                    "{filter:?} unit_range={}: GPU vs CPU worst {worst:.2e}",
                    source.unit_range
                );
                assert!(worst <= tolerance, "{filter:?}: {worst}");
            }
        }
    }
}

/// Where the view squeezes many source pixels into one, supersampling averages them instead of
/// aliasing: a one-pixel checkerboard comes out close to its mean grey.
#[test]
fn supersampling_suppresses_aliasing() {
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 800, 800).unwrap();
    let pinhole = UniversalLens::from_fov(1.0, 120.0, FovAxis::Horizontal, 100, 100).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 0.0, 0.0, 0.0);
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    let checker = PackedImage::from_rgba(&RgbaImage::from_fn(800, 800, |x, y| {
        if (x + y) % 2 == 0 {
            Rgba([255, 255, 255, 255])
        } else {
            Rgba([0, 0, 0, 255])
        }
    }));
    let spread = |p: &PackedImage| {
        let values: Vec<f64> = p
            .pixels
            .iter()
            .map(|v| f64::from(v.to_le_bytes()[0]))
            .collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt()
    };
    let plain = visphere::cpu::remap::remap(&checker, &map, Filter::Nearest, Background::default());
    let smooth = visphere::cpu::remap::remap_supersampled(
        &checker,
        &map,
        Filter::Nearest,
        Background::default(),
        4,
    );
    eprintln!(
        "checker spread: {:.1} plain, {:.1} with 4x4 supersampling",
        spread(&plain),
        spread(&smooth)
    );
    assert!(spread(&smooth) < 0.4 * spread(&plain));
    if let Some(gpu) = common::gpu() {
        let remapper = visphere::gpu::remap::GpuRemapper::new(gpu, &map, Background::default())
            .unwrap()
            .with_supersample(4);
        let out = remapper.remap(&checker, Filter::Nearest).unwrap();
        let off = common::pixels_beyond_1lsb(&out.pixels, &smooth.pixels);
        // Nearest taps on a one-pixel checker flip at f32 rounding: allow a few.
        assert!(off * 20 < out.pixels.len(), "{off} pixels differ");
    }
}

/// A source processed in tiles (forced small here) gives the untiled result: no seams, for every
/// filter and with supersampling.
#[test]
fn tiled_sources_join_without_seams() {
    let Some(gpu) = common::gpu() else { return };
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 300, 200).unwrap();
    let pinhole = UniversalLens::from_fov(1.0, 110.0, FovAxis::Horizontal, 240, 160).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 10.0, -5.0, 3.0);
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    let picture = PackedImage::from_rgba(&RgbaImage::from_fn(300, 200, |x, y| {
        Rgba([
            (x * 255 / 299) as u8,
            (y * 255 / 199) as u8,
            ((x * 7 + y * 13) % 256) as u8,
            255,
        ])
    }));
    for (filter, supersample) in [
        (Filter::Nearest, 1),
        (Filter::Bilinear, 1),
        (Filter::Lanczos3, 1),
        (Filter::Bicubic, 2),
    ] {
        let cpu = visphere::cpu::remap::remap_supersampled(
            &picture,
            &map,
            filter,
            Background::default(),
            supersample,
        );
        let tiled = visphere::gpu::remap::GpuRemapper::new(gpu, &map, Background::default())
            .unwrap()
            .with_supersample(supersample)
            .with_max_tile(64, &map)
            .remap(&picture, filter)
            .unwrap();
        let off = common::pixels_beyond_1lsb(&tiled.pixels, &cpu.pixels);
        eprintln!("{filter:?} x{supersample}: tiled GPU vs CPU: {off} pixels beyond 1 LSB");
        assert!(
            off * 1000 <= tiled.pixels.len(),
            "{filter:?}: {off} pixels differ: a seam"
        );
    }
}

/// A map filled by hand whose supersamples could reach anywhere (an infinite position beside
/// one on the picture) cannot be tiled: the tiled remap answers `DeviceLimit` (the engine then
/// runs the CPU path), not a wrapped margin or, in a debug build, an overflow panic.
#[test]
fn a_map_with_an_unbounded_spread_is_beyond_the_tiles() {
    let Some(gpu) = common::gpu() else { return };
    let (w, h) = (100u32, 80u32);
    let mut coords: Vec<[f32; 2]> = (0..w * h)
        .map(|i| [(i % w) as f32, (i / w) as f32])
        .collect();
    coords[5] = [f32::INFINITY, 3.0];
    let map = visphere::view::ReprojectionMap::new((w, h), (w, h), coords);
    let picture = PackedImage::from_rgba(&RgbaImage::from_pixel(w, h, Rgba([9, 99, 199, 255])));
    let tiled = visphere::gpu::remap::GpuRemapper::new(gpu, &map, Background::default())
        .unwrap()
        .with_supersample(2)
        .with_max_tile(64, &map)
        .remap(&picture, Filter::Bilinear);
    match tiled {
        Err(visphere::Error::DeviceLimit { reason, .. }) => {
            assert!(reason.contains("cannot hold"), "{reason}");
        }
        other => panic!("expected DeviceLimit, got {other:?}"),
    }
}

/// The CPU path's map (`fast::reproject`, cells interpolated where exact enough) against the f64
/// spec, for every lens model and view kind, and each model's vector map: entries within 1/512
/// px (plus f32 rounding), and validity alike except for positions that close to the source
/// picture's edge.
#[test]
fn the_fast_cpu_map_is_within_its_tolerance_of_the_spec_for_every_model() {
    use visphere::fast::reproject::INTERPOLATION_TOLERANCE_PX;
    use visphere::lens::{FovAxis, Lens, UniversalLens};
    use visphere::view::{Projection, View};
    let pinhole = UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 640, 360).unwrap();
    let wide_pinhole = Lens::Universal(
        UniversalLens::from_fov(1.0, 150.0, FovAxis::Horizontal, 800, 600).unwrap(),
    );
    for (name, lens) in common::every_calibrated_model() {
        let Lens::Calibrated(calibrated) = lens else {
            unreachable!()
        };
        let (small, _) = calibrated
            .scaled(calibrated.width() / 2, calibrated.height() / 2)
            .unwrap();
        let cases = [
            (
                Lens::Calibrated(small),
                View::from_yaw_pitch_roll(Projection::Universal(pinhole), 25.0, -10.0, 3.0),
            ),
            (
                Lens::Calibrated(small),
                View::from_yaw_pitch_roll(
                    Projection::Equirectangular {
                        width: 720,
                        height: 360,
                    },
                    0.0,
                    0.0,
                    0.0,
                ),
            ),
            (
                wide_pinhole.clone(),
                View::from_yaw_pitch_roll(Projection::Calibrated(small), 0.0, 0.0, 0.0),
            ),
            // The lens as a measured lens comes: its vector map, inverted by the map's search.
            (
                Lens::VectorMap(
                    visphere::lens::VectorMapLens::new(
                        visphere::cpu::bake::bake(&Lens::Calibrated(small)).unwrap(),
                    )
                    .unwrap(),
                ),
                View::from_yaw_pitch_roll(Projection::Universal(pinhole), 25.0, -10.0, 3.0),
            ),
        ];
        for (lens, view) in cases {
            let name = format!(
                "{name}{}",
                if let Lens::VectorMap(_) = lens {
                    " (its vector map)"
                } else {
                    ""
                }
            );
            let spec = visphere::cpu::reproject::reproject_map(&lens, &view);
            let fast = visphere::fast::reproject::reproject_map(&lens, &view);
            let (mut worst, mut mismatched, mut valid) = (0.0f64, 0usize, 0usize);
            let (w, h) = (f64::from(lens.width()), f64::from(lens.height()));
            for i in 0..spec.coords.len() {
                match (spec.is_valid(i), fast.is_valid(i)) {
                    (true, true) => {
                        let (a, b) = (spec.coords[i], fast.coords[i]);
                        let d = f64::from((a[0] - b[0]).abs().max((a[1] - b[1]).abs()));
                        worst = worst.max(d);
                        valid += 1;
                    }
                    (false, false) => {}
                    (true, false) | (false, true) => {
                        let p = if spec.is_valid(i) {
                            spec.coords[i]
                        } else {
                            fast.coords[i]
                        };
                        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
                        let edge = (x + 0.5)
                            .min(w - 0.5 - x)
                            .min(y + 0.5)
                            .min(h - 0.5 - y)
                            .abs();
                        assert!(
                            edge < 0.01,
                            "{name}: validity differs {edge} px from the edge"
                        );
                        mismatched += 1;
                    }
                }
            }
            eprintln!(
                "{name} {:?}: worst {worst:.2e} px over {valid}, {mismatched} at the edge",
                view.projection.clone()
            );
            assert!(valid > 10_000, "{name}");
            assert!(
                worst <= INTERPOLATION_TOLERANCE_PX + 1e-3,
                "{name}: {worst}"
            );
        }
    }
}

#[test]
fn the_fast_cpu_map_keeps_a_coarser_tolerance_on_the_marker_detection_views() {
    use visphere::lens::{FovAxis, Lens, UniversalLens};
    use visphere::markers::detect::VIEW_MAP_TOLERANCE_PX;
    use visphere::markers::views::detection_views;
    let lens = Lens::Universal(
        UniversalLens::from_fov(0.0, 280.0, FovAxis::Horizontal, 900, 600).unwrap(),
    );
    let views = detection_views(&lens, 1.0, 7).unwrap();
    let (mut worst, mut valid) = (0.0f64, 0usize);
    for view in &views {
        let spec = visphere::cpu::reproject::reproject_map(&lens, &view.view);
        let fast = visphere::fast::reproject::reproject_map_within(
            &lens,
            &view.view,
            VIEW_MAP_TOLERANCE_PX,
        );
        for i in 0..spec.coords.len() {
            if spec.is_valid(i) && fast.is_valid(i) {
                let (a, b) = (spec.coords[i], fast.coords[i]);
                worst = worst.max(f64::from((a[0] - b[0]).abs().max((a[1] - b[1]).abs())));
                valid += 1;
            }
        }
    }
    eprintln!("{} views: worst {worst:.2e} px over {valid}", views.len());
    assert!(valid > 500_000);
    // The test points sample each cell, they do not bound it (module docs of fast::reproject):
    // between them the error passes the tolerance by a share of it (measured 1.09x here).
    assert!(worst <= 1.25 * VIEW_MAP_TOLERANCE_PX, "{worst}");
}

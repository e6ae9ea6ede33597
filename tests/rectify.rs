// SPDX-License-Identifier: MIT OR Apache-2.0
//! 2-D rectification and the focal length from a rectangle (pose paper §4–5) on synthetic
//! pinhole pictures with known focal length and rectangle.

mod common;

use glam::{DMat3, DVec2, DVec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use visphere::lens::{Lens, UniversalLens};
use visphere::picture::PackedImage;
use visphere::pose::{MarkerSize, Pose};
use visphere::quad::{
    FocalUndefined, QuadError, RectificationMatrix, apply_homography, check_quad, estimate_focal,
    lift, line_intersection, normalize_rectified, quad_to_rectangle, true_aspect,
};
use visphere::sampling::{Background, Filter};

const WIDTH: u32 = 1600;
const HEIGHT: u32 = 1200;

fn camera(focal_px: f64) -> UniversalLens {
    UniversalLens::new(1.0, focal_px, 799.5, 599.5, WIDTH, HEIGHT).unwrap()
}

/// A rectangle of `size` at 1.5-3 m, tilted 15-55 degrees, roughly centred in the picture.
fn random_rectangle(rng: &mut StdRng, lens: &Lens, size: MarkerSize) -> (Pose, [DVec2; 4]) {
    loop {
        let sight = DVec3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.15..0.15),
            1.0,
        )
        .normalize();
        let tilt_axis = sight.cross(common::random_unit(rng)).normalize();
        let z =
            DMat3::from_axis_angle(tilt_axis, rng.random_range(15f64..55.0).to_radians()) * -sight;
        let x = z
            .cross(DVec3::new(rng.random_range(-0.2..0.2), 1.0, 0.0))
            .normalize();
        let pose = Pose {
            rotation: DMat3::from_cols(x, z.cross(x), z),
            translation: sight * rng.random_range(1.5..3.0),
        };
        let corners: Option<Vec<DVec2>> = size
            .object_points()
            .iter()
            .map(|p| {
                lens.direction_to_pixel(pose.rotation * *p + pose.translation)
                    .filter(|q| lens.contains_pixel(*q))
            })
            .collect();
        if let Some(c) = corners {
            return (pose, [c[0], c[1], c[2], c[3]]);
        }
    }
}

#[test]
fn focal_length_and_aspect_are_recovered_exactly_without_noise() {
    let mut rng = StdRng::seed_from_u64(4);
    for (focal, aspect) in [(900.0, 1.6), (1400.0, 0.7), (650.0, 1.0), (2200.0, 1.414)] {
        let lens = Lens::Universal(camera(focal));
        let size = MarkerSize {
            width: 0.4 * aspect,
            height: 0.4,
        };
        for _ in 0..20 {
            let (_, corners) = random_rectangle(&mut rng, &lens, size);
            let estimate = estimate_focal(&corners, DVec2::new(799.5, 599.5));
            let f = estimate.focal_px.unwrap();
            assert!((f / focal - 1.0).abs() < 1e-6, "f = {f} vs {focal}");
            let a = true_aspect(&corners, DVec2::new(799.5, 599.5), f).unwrap();
            assert!((a / aspect - 1.0).abs() < 1e-6, "aspect {a} vs {aspect}");
            // The vanishing points are where the sides meet (eq. 23-25).
            let vx = line_intersection(corners[0], corners[1], corners[3], corners[2]).unwrap();
            assert!((vx - estimate.vanishing_x.unwrap()).length() < 1e-6 * vx.length().max(1.0));
        }
    }
}

#[test]
fn the_homography_maps_the_corners_onto_the_output_rectangle() {
    let mut rng = StdRng::seed_from_u64(2);
    let lens = Lens::Universal(camera(1000.0));
    for _ in 0..50 {
        let (_, corners) = random_rectangle(
            &mut rng,
            &lens,
            MarkerSize {
                width: 0.5,
                height: 0.3,
            },
        );
        let (w, h) = (500.0, 300.0);
        let homography = quad_to_rectangle(&corners, DVec2::new(799.5, 599.5), w, h);
        let expected = [
            DVec2::new(-0.5, -0.5),
            DVec2::new(w - 0.5, -0.5),
            DVec2::new(w - 0.5, h - 0.5),
            DVec2::new(-0.5, h - 0.5),
        ];
        for (c, e) in corners.iter().zip(expected) {
            let mapped = apply_homography(&homography, *c).unwrap();
            assert!((mapped - e).length() < 1e-9, "{mapped} vs {e}");
        }
    }
}

#[test]
fn the_paper_matrix_sends_both_vanishing_points_to_infinity() {
    let mut rng = StdRng::seed_from_u64(6);
    let focal = 1100.0;
    let lens = Lens::Universal(camera(focal));
    let principal = DVec2::new(799.5, 599.5);
    for _ in 0..20 {
        let (_, corners) = random_rectangle(
            &mut rng,
            &lens,
            MarkerSize {
                width: 0.6,
                height: 0.4,
            },
        );
        // Eq. 10-14 with z = 1: opposite sides come out parallel.
        let lifted = corners.map(|c| lift(c, principal, 1.0));
        let r = RectificationMatrix::from_lifted(&lifted);
        let q = lifted.map(|l| r.rectify(l));
        let parallel = |a: DVec2, b: DVec2| a.perp_dot(b).abs() / (a.length() * b.length());
        assert!(parallel(q[1] - q[0], q[2] - q[3]) < 1e-9);
        assert!(parallel(q[3] - q[0], q[2] - q[1]) < 1e-9);
        // With the true focal length instead of 1, the result is a rectangle of the true aspect,
        // and eq. 15's correction for aspect r = 1.5 is then exactly 1.
        let lifted = corners.map(|c| lift(c, principal, focal));
        let r = RectificationMatrix::from_lifted(&lifted);
        let q = lifted.map(|l| r.rectify(l));
        assert!((q[1] - q[0]).dot(q[3] - q[0]).abs() < 1e-9 * (q[1] - q[0]).length_squared());
        assert!((RectificationMatrix::aspect_correction(&q, 1.5) - 1.0).abs() < 1e-9);
        // Eq. 16 maps D'' to 0 and B'' to 1.
        assert!(normalize_rectified(q[3], q[3], q[1]).length() < 1e-12);
        assert!((normalize_rectified(q[1], q[3], q[1]) - DVec2::ONE).length() < 1e-12);
    }
}

#[test]
fn focal_length_is_undefined_without_perspective_and_bad_quads_are_refused() {
    let p = DVec2::new(799.5, 599.5);
    let square = [
        DVec2::new(600.0, 400.0),
        DVec2::new(1000.0, 400.0),
        DVec2::new(1000.0, 800.0),
        DVec2::new(600.0, 800.0),
    ];
    assert_eq!(
        estimate_focal(&square, p).focal_px,
        Err(FocalUndefined::NoPerspective)
    );
    let trapezoid = [
        DVec2::new(650.0, 400.0),
        DVec2::new(950.0, 400.0),
        DVec2::new(1000.0, 800.0),
        DVec2::new(600.0, 800.0),
    ];
    let error = estimate_focal(&trapezoid, p).focal_px.unwrap_err();
    assert_eq!(error, FocalUndefined::HorizontalSidesParallel);
    assert!(error.to_string().contains("parallel"));
    assert!(check_quad(&square, Some((WIDTH, HEIGHT))).is_ok());
    let collinear = [square[0], DVec2::new(800.0, 400.0), square[1], square[3]];
    assert!(matches!(
        check_quad(&collinear, None),
        Err(QuadError::Collinear { .. })
    ));
    let bowtie = [square[0], square[2], square[1], square[3]];
    assert_eq!(check_quad(&bowtie, None), Err(QuadError::SelfIntersecting));
    let reversed = [square[3], square[2], square[1], square[0]];
    assert_eq!(
        check_quad(&reversed, None),
        Err(QuadError::CounterClockwise)
    );
    let outside = [DVec2::new(-10.0, 400.0), square[1], square[2], square[3]];
    assert!(matches!(
        check_quad(&outside, Some((WIDTH, HEIGHT))),
        Err(QuadError::OutsidePicture { corner: 0, .. })
    ));
    assert_eq!(
        check_quad(&[square[0], square[0], square[2], square[3]], None),
        Err(QuadError::RepeatedCorners)
    );
    assert!(line_intersection(square[0], square[1], square[3], square[2]).is_none());
}

/// A smooth test texture on the unit square (u right, v down), RGB in [0, 1].
fn texture(u: f64, v: f64) -> [f64; 3] {
    let tau = std::f64::consts::TAU;
    [
        0.5 + 0.35 * (tau * (1.5 * u + 0.4 * v)).sin(),
        0.5 + 0.35 * (tau * (0.3 * u - 1.2 * v)).cos(),
        0.5 + 0.3 * (tau * (u * v * 1.5)).sin(),
    ]
}

/// Renders the textured rectangle through the pinhole camera (one ray per pixel).
fn render(lens: &UniversalLens, pose: &Pose, size: MarkerSize) -> image::RgbaImage {
    let colour = |u: f64, v: f64| {
        let c = texture(u, v);
        image::Rgba([
            (c[0] * 255.0).round() as u8,
            (c[1] * 255.0).round() as u8,
            (c[2] * 255.0).round() as u8,
            255,
        ])
    };
    visphere::draw::render_rectangle(
        &Lens::Universal(*lens),
        pose,
        size,
        colour,
        image::Rgba([0, 0, 0, 255]),
    )
}

fn psnr_against_texture(picture: &PackedImage, border: u32) -> f64 {
    let image = picture.to_rgba();
    let (mut sum, mut n) = (0.0, 0usize);
    for y in border..image.height() - border {
        for x in border..image.width() - border {
            let truth = texture(
                (f64::from(x) + 0.5) / f64::from(image.width()),
                (f64::from(y) + 0.5) / f64::from(image.height()),
            );
            let p = image.get_pixel(x, y);
            for k in 0..3 {
                let d = f64::from(p[k]) - truth[k] * 255.0;
                sum += d * d;
                n += 1;
            }
        }
    }
    10.0 * (255.0f64 * 255.0 / (sum / n as f64)).log10()
}

/// Rectifying a rendered picture reproduces the texture (PSNR per filter) on the GPU and the CPU,
/// and the two agree.
#[test]
fn rectified_pictures_match_the_ground_truth_texture() {
    let mut rng = StdRng::seed_from_u64(12);
    let focal = 1000.0;
    let universal = camera(focal);
    let lens = Lens::Universal(universal);
    let size = MarkerSize {
        width: 1.2,
        height: 0.8,
    };
    let (pose, corners) = loop {
        let (pose, corners) = random_rectangle(&mut rng, &lens, size);
        // Keep a large view so the picture has detail to rectify.
        if (corners[1] - corners[0]).length() > 500.0 {
            break (pose, corners);
        }
    };
    let picture = PackedImage::from_rgba(&render(&universal, &pose, size));
    let (w, h) = (480u32, 320u32);
    let to_rectangle = quad_to_rectangle(
        &corners,
        DVec2::new(799.5, 599.5),
        f64::from(w),
        f64::from(h),
    );
    let homography = to_rectangle.inverse();
    for (filter, goal_db) in [
        (Filter::Nearest, 30.0),
        (Filter::Bilinear, 35.0),
        (Filter::Bicubic, 35.0),
        (Filter::Lanczos3, 35.0),
    ] {
        let cpu =
            visphere::cpu::warp::warp(&picture, &homography, w, h, filter, Background::default());
        let psnr = psnr_against_texture(&cpu, 2);
        eprintln!("{filter:?}: CPU PSNR {psnr:.1} dB");
        assert!(psnr > goal_db, "{filter:?}: {psnr} dB");
        if let Some(gpu) = common::gpu() {
            let gpu_picture = visphere::gpu::warp::warp(
                gpu,
                &picture,
                &homography,
                w,
                h,
                filter,
                Background::default(),
            )
            .unwrap();
            let (mut worst, mut off) = (0u8, 0usize);
            for (&a, &b) in gpu_picture.pixels.iter().zip(&cpu.pixels) {
                let d = visphere::picture::lsb_difference(a, b);
                worst = worst.max(d);
                off += usize::from(d > 1);
            }
            eprintln!("{filter:?}: GPU vs CPU worst {worst} LSB, {off} pixels above 1 LSB");
            // Smooth input: within 1 LSB except where f32 rounding moves a nearest-neighbour tap.
            assert!(
                off * 1000 <= gpu_picture.pixels.len(),
                "{filter:?}: {off} pixels differ by more than 1 LSB"
            );
            assert!(psnr_against_texture(&gpu_picture, 2) > goal_db);
        }
    }
}

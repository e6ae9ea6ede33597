// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker pose on synthetic markers with known poses, generated through the lens model, across
//! lens models and fields of view up to 280 degrees, corners beyond 90 degrees off-axis included.

mod common;
// The pose benchmarks' markers (the same draws in the same order as `benches/pose.rs`).
#[path = "../benches/support/markers.rs"]
mod bench_markers;

use common::random_marker;
use glam::{DMat3, DVec2, DVec3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use visphere::lens::{FovAxis, Lens, UniversalLens, VectorMapLens};
use visphere::pose::{MarkerSize, Pose, PoseError, PoseMethod, flip, order_by_fifth_point, solve};

fn universal(k: f64, fov: f64) -> Lens {
    Lens::Universal(UniversalLens::from_fov(k, fov, FovAxis::Horizontal, 1200, 1200).unwrap())
}

/// Lenses of the issue: k in {1, 0.5, 0, -0.5, -1}, fields of view from 90 to 280 degrees
/// where each k reaches.
fn lenses() -> Vec<(f64, f64, Lens)> {
    let mut out = Vec::new();
    for (k, fovs) in [
        (1.0, vec![90.0, 120.0, 160.0]),
        (0.5, vec![90.0, 180.0, 280.0]),
        (0.0, vec![90.0, 180.0, 200.0, 280.0]),
        (-0.5, vec![90.0, 180.0, 280.0]),
        (-1.0, vec![90.0, 180.0]),
    ] {
        for fov in fovs {
            out.push((k, fov, universal(k, fov)));
        }
    }
    out
}

#[test]
fn noise_free_markers_are_solved_exactly_at_every_field_of_view() {
    let mut rng = StdRng::seed_from_u64(7);
    let size = MarkerSize {
        width: 0.1,
        height: 0.1,
    };
    let mut beyond_90 = 0;
    for (k, fov, lens) in lenses() {
        // Marker centres up to the half FOV less a margin, so every corner is on the picture.
        let max_theta = (fov / 2.0 - 8.0).to_radians();
        for _ in 0..60 {
            let marker = random_marker(&mut rng, &lens, size, max_theta);
            if size
                .object_points()
                .iter()
                .any(|p| (marker.truth.rotation * *p + marker.truth.translation).z < 0.0)
            {
                beyond_90 += 1;
            }
            for method in [PoseMethod::ClosedForm, PoseMethod::Refined] {
                let estimate = solve(&lens, &marker.corners, size, method)
                    .unwrap_or_else(|e| panic!("k={k} fov={fov} {method:?}: {e}"));
                let error = estimate.best.pose.rotation_angle_to(&marker.truth);
                let translation_error =
                    (estimate.best.pose.translation - marker.truth.translation).length();
                assert!(
                    error < 1e-6,
                    "k={k} fov={fov} {method:?}: rotation off by {error} deg"
                );
                assert!(
                    translation_error < 1e-9,
                    "k={k} fov={fov} {method:?}: translation off by {translation_error}"
                );
                assert!((estimate.vanishing_angle_deg() - 90.0).abs() < 1e-6);
            }
        }
    }
    assert!(
        beyond_90 > 20,
        "only {beyond_90} markers had a corner behind the camera plane"
    );
}

#[test]
fn rectangles_and_vector_map_lenses() {
    let mut rng = StdRng::seed_from_u64(11);
    let size = MarkerSize {
        width: 0.2,
        height: 0.08,
    };
    let lens = universal(0.0, 240.0);
    for _ in 0..40 {
        let marker = random_marker(&mut rng, &lens, size, 105f64.to_radians());
        let estimate = solve(&lens, &marker.corners, size, PoseMethod::Refined).unwrap();
        assert!(estimate.best.pose.rotation_angle_to(&marker.truth) < 1e-6);
        assert!((estimate.best.pose.translation - marker.truth.translation).length() < 1e-9);
    }
    // The same lens as a baked vector map: the map's bilinear interpolation limits accuracy.
    let small = UniversalLens::from_fov(0.0, 240.0, FovAxis::Horizontal, 600, 600).unwrap();
    let map_lens = Lens::VectorMap(
        VectorMapLens::new(visphere::cpu::bake::bake(&Lens::Universal(small)).unwrap()).unwrap(),
    );
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        let marker = random_marker(&mut rng, &Lens::Universal(small), size, 100f64.to_radians());
        let estimate = solve(&map_lens, &marker.corners, size, PoseMethod::Refined).unwrap();
        worst = worst.max(estimate.best.pose.rotation_angle_to(&marker.truth));
    }
    assert!(worst < 0.05, "vector-map lens pose off by {worst} deg");
}

fn add_noise(rng: &mut StdRng, corners: &[DVec2; 4], sigma: f64) -> [DVec2; 4] {
    let normal = Normal::new(0.0, sigma).unwrap();
    corners.map(|c| c + DVec2::new(normal.sample(rng), normal.sample(rng)))
}

#[test]
fn refinement_beats_the_closed_form_under_noise() {
    let mut rng = StdRng::seed_from_u64(3);
    let size = MarkerSize::square(0.1);
    for (lens, max_theta) in [
        (universal(1.0, 90.0), 35f64.to_radians()),
        (universal(0.0, 200.0), 95f64.to_radians()),
    ] {
        let (mut closed, mut refined, mut n) = (0.0, 0.0, 0);
        for _ in 0..300 {
            let marker = random_marker(&mut rng, &lens, size, max_theta);
            let noisy = add_noise(&mut rng, &marker.corners, 0.5);
            let (Ok(a), Ok(b)) = (
                solve(&lens, &noisy, size, PoseMethod::ClosedForm),
                solve(&lens, &noisy, size, PoseMethod::Refined),
            ) else {
                continue;
            };
            closed += a.best.pose.rotation_angle_to(&marker.truth);
            refined += b.best.pose.rotation_angle_to(&marker.truth);
            // The refined best fits the pixels at least as well as the closed form.
            assert!(b.best.rms_px <= a.best.rms_px + 1e-9);
            n += 1;
        }
        let (closed, refined) = (closed / n as f64, refined / n as f64);
        eprintln!(
            "mean rotation error over {n}: closed form {closed:.2} deg, refined {refined:.2} deg"
        );
        assert!(
            n > 250 && refined < closed,
            "refined {refined} vs closed {closed}"
        );
    }
}

#[test]
fn both_flips_are_reported_and_the_flip_is_a_reflection_about_the_line_of_sight() {
    let lens = universal(1.0, 90.0);
    let size = MarkerSize::square(0.1);
    let mut rng = StdRng::seed_from_u64(5);
    let marker = random_marker(&mut rng, &lens, size, 0.5);
    let flipped = flip(&marker.truth).unwrap();
    let sight = marker.truth.translation.normalize();
    // Reflection about the line of sight keeps the normal's angle to it.
    let angle = |p: &Pose| p.rotation.z_axis.dot(sight);
    assert!((angle(&flipped) - angle(&marker.truth)).abs() < 1e-12);
    let estimate = solve(&lens, &marker.corners, size, PoseMethod::Refined).unwrap();
    let second = estimate.second.expect("a second solution");
    assert!(second.rms_px > estimate.best.rms_px);
    // A distant, small marker (5 px across) is hard to tell from its flip.
    let far = Pose {
        rotation: DMat3::from_rotation_x(2.9),
        translation: DVec3::new(0.0, 0.0, 12.0),
    };
    let corners = size.object_points().map(|p| {
        lens.direction_to_pixel(far.rotation * p + far.translation)
            .unwrap()
    });
    let estimate = solve(&lens, &corners, size, PoseMethod::Refined).unwrap();
    assert!(
        estimate.ambiguous,
        "a 10 cm marker at 12 m should be ambiguous"
    );
}

#[test]
fn bad_quads_get_a_clear_error() {
    let lens = universal(1.0, 90.0);
    let size = MarkerSize::square(0.1);
    let good = [
        DVec2::new(500.0, 500.0),
        DVec2::new(700.0, 510.0),
        DVec2::new(690.0, 700.0),
        DVec2::new(505.0, 690.0),
    ];
    assert!(solve(&lens, &good, size, PoseMethod::Refined).is_ok());
    type Case = ([DVec2; 4], fn(&PoseError) -> bool);
    let cases: [Case; 7] = [
        (
            [DVec2::new(f64::NAN, 1.0), good[1], good[2], good[3]],
            |e| matches!(e, PoseError::NonFinite),
        ),
        ([good[0], good[0], good[2], good[3]], |e| {
            matches!(e, PoseError::RepeatedCorners { .. })
        }),
        ([good[0], DVec2::new(600.0, 505.0), good[1], good[3]], |e| {
            matches!(e, PoseError::Collinear { .. })
        }),
        ([good[0], good[2], good[1], good[3]], |e| {
            matches!(e, PoseError::SelfIntersecting)
        }),
        ([good[3], good[2], good[1], good[0]], |e| {
            matches!(e, PoseError::BackFacing)
        }),
        (
            [
                DVec2::new(500.0, 500.0),
                DVec2::new(501.0, 500.0),
                DVec2::new(501.0, 501.0),
                DVec2::new(500.0, 501.0),
            ],
            |e| matches!(e, PoseError::TooSmall { .. }),
        ),
        ([DVec2::new(-1e9, 500.0), good[1], good[2], good[3]], |e| {
            matches!(
                e,
                PoseError::Collinear { .. }
                    | PoseError::SelfIntersecting
                    | PoseError::OutsideDomain { .. }
            )
        }),
    ];
    for (corners, expected) in cases {
        let error = solve(&lens, &corners, size, PoseMethod::Refined).unwrap_err();
        assert!(expected(&error), "{corners:?}: {error}");
        assert!(!error.to_string().is_empty());
    }
    // Outside an orthographic lens's disc.
    let ortho = universal(-1.0, 120.0);
    let error = solve(
        &ortho,
        &[DVec2::new(0.0, 0.0), good[1], good[2], good[3]],
        size,
        PoseMethod::Refined,
    )
    .unwrap_err();
    assert!(
        matches!(error, PoseError::OutsideDomain { corner: 0, .. }),
        "{error}"
    );
    assert!(
        MarkerSize::parse("0.2x0.1").unwrap()
            == MarkerSize {
                width: 0.2,
                height: 0.1
            }
    );
    assert!(MarkerSize::parse("-1").is_err() && MarkerSize::parse("abc").is_err());
}

#[test]
fn a_fifth_point_on_the_top_side_orders_the_corners() {
    let lens = universal(0.0, 200.0);
    let size = MarkerSize::square(0.1);
    let mut rng = StdRng::seed_from_u64(9);
    let marker = random_marker(&mut rng, &lens, size, 1.2);
    let top_middle = lens
        .direction_to_pixel(
            marker.truth.translation + marker.truth.rotation * DVec3::new(0.01, 0.05, 0.0),
        )
        .unwrap();
    for shift in 0..4 {
        let rotated: [DVec2; 4] = std::array::from_fn(|i| marker.corners[(i + shift) % 4]);
        let ordered = order_by_fifth_point(&lens, &rotated, top_middle).unwrap();
        assert_eq!(ordered, marker.corners, "shift {shift}");
    }
    let off = lens.direction_to_pixel(marker.truth.translation).unwrap();
    assert!(matches!(
        order_by_fifth_point(&lens, &marker.corners, off),
        Err(PoseError::FifthPointOffSides { .. })
    ));
}

/// Where the two flips' refinements end in one minimum, stopped apart along its flat
/// directions (0.01-3.4 degrees for the pose benchmark's markers at 0.5 px), the estimate has
/// one solution, not a second one a hair from the best, flagged ambiguous. Before the solver's
/// one-minimum test (`refine::one_minimum`), 4.8 % of these markers through a pinhole had a
/// second within 0.5 degrees of the best. Seconds of other minima stay: most noisy markers have
/// one.
#[test]
fn flips_that_end_in_one_minimum_are_one_solution() {
    let size = MarkerSize::square(0.1);
    let noise = Normal::new(0.0, 0.5).unwrap();
    for (k, fov, w, h) in [(1.0, 90.0, 1280, 720), (0.0, 280.0, 1024, 1024)] {
        let lens =
            Lens::Universal(UniversalLens::from_fov(k, fov, FovAxis::Horizontal, w, h).unwrap());
        let (w, h) = (f64::from(w), f64::from(h));
        let mut rng = StdRng::seed_from_u64(5);
        let mut quads = Vec::new();
        while quads.len() < 2000 {
            let area = (0.1 * w..0.9 * w, 0.1 * h..0.9 * h);
            quads.extend(bench_markers::random_marker(
                &mut rng, &lens, size, area, &noise,
            ));
        }
        let (mut seconds, mut near) = (0, Vec::new());
        for quad in &quads {
            let estimate = solve(&lens, quad, size, PoseMethod::Refined).unwrap();
            if let Some(second) = estimate.second {
                seconds += 1;
                let angle = estimate.best.pose.rotation_angle_to(&second.pose);
                if angle < 1.0 {
                    near.push(angle);
                }
            }
        }
        assert!(
            near.is_empty(),
            "k={k}: seconds within 1 degree of the best: {near:?}"
        );
        assert!(
            seconds > quads.len() * 7 / 10,
            "k={k}: {seconds} seconds of {}",
            quads.len()
        );
    }
}

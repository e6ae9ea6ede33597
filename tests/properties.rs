// SPDX-License-Identifier: MIT OR Apache-2.0
//! Property tests (proptest): random valid lenses round-trip, random markers solve, and random
//! quads, corner files and lens files, however hostile, never panic.

mod common;

use glam::DVec2;
use proptest::prelude::*;
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::pose::{MarkerSize, PoseMethod, order_by_fifth_point, solve};

/// A valid universal lens: k in [-1, 1], a field of view within its reach, any size.
fn lens() -> impl Strategy<Value = UniversalLens> {
    (
        -1.0f64..=1.0,
        0.05f64..=0.98,
        16u32..2000,
        16u32..2000,
        0usize..3,
    )
        .prop_filter_map(
            "a field of view the model reaches",
            |(k, share, width, height, axis)| {
                let axis = [FovAxis::Horizontal, FovAxis::Vertical, FovAxis::Diagonal][axis];
                // Up to 98% of the widest field of view this k reaches (360 degrees at most).
                let reach = (2.0
                    * UniversalLens::new(k, 1.0, 0.0, 0.0, 1, 1)
                        .ok()?
                        .theta_max()
                        .angle)
                    .to_degrees()
                    .min(360.0);
                UniversalLens::from_fov(k, share * reach, axis, width, height).ok()
            },
        )
}

/// Any f64, NaN, infinities and huge values included.
fn any_coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -5000.0f64..5000.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => any::<f64>(),
    ]
}

fn any_quad() -> impl Strategy<Value = [DVec2; 4]> {
    proptest::array::uniform4(
        (any_coordinate(), any_coordinate()).prop_map(|(x, y)| DVec2::new(x, y)),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_lenses_round_trip_pixel_ray_pixel(lens in lens(), u in 0.0f64..1.0, v in 0.0f64..1.0) {
        let pixel = DVec2::new(
            u * f64::from(lens.width) - 0.5,
            v * f64::from(lens.height) - 0.5,
        );
        if let Some(ray) = lens.pixel_to_direction(pixel) {
            prop_assert!((ray.length() - 1.0).abs() < 1e-12);
            let back = lens.direction_to_pixel(ray);
            prop_assert!(back.is_some(), "{lens:?}: {pixel} -> {ray} has no pixel");
            // Near the rim of lenses whose slope vanishes there, f64 itself is ill conditioned.
            let theta = ray.z.clamp(-1.0, 1.0).acos();
            let slope = lens.radius_derivative(theta).abs() / lens.focal_px;
            if slope > 1e-3 {
                let error = (back.unwrap() - pixel).length();
                prop_assert!(error < 1e-6, "{lens:?}: {pixel} comes back {error} px off");
            }
        }
    }

    #[test]
    fn random_markers_solve_without_noise(
        seed in any::<u64>(),
        k in prop_oneof![Just(1.0), Just(0.5), Just(0.0), Just(-0.5)],
    ) {
        use rand::SeedableRng;
        let fov = if k == 1.0 { 100.0 } else { 220.0 };
        let universal = UniversalLens::from_fov(k, fov, FovAxis::Horizontal, 1200, 1000).unwrap();
        let lens = Lens::Universal(universal);
        let size = MarkerSize { width: 0.12, height: 0.08 };
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let marker = common::random_marker(&mut rng, &lens, size, (fov / 2.0 - 10.0f64).to_radians());
        let estimate = solve(&lens, &marker.corners, size, PoseMethod::Refined).unwrap();
        prop_assert!(estimate.best.pose.rotation_angle_to(&marker.truth) < 1e-5);
        prop_assert!((estimate.best.pose.translation - marker.truth.translation).length() < 1e-7);
    }

    #[test]
    fn random_quads_never_panic(quad in any_quad(), fifth in (any_coordinate(), any_coordinate())) {
        let lens = Lens::Universal(
            UniversalLens::from_fov(0.0, 240.0, FovAxis::Horizontal, 1000, 800).unwrap(),
        );
        let size = MarkerSize::square(0.1);
        for method in [PoseMethod::Refined, PoseMethod::ClosedForm] {
            if let Ok(estimate) = solve(&lens, &quad, size, method) {
                let p = estimate.best.pose;
                prop_assert!(p.translation.is_finite() && p.rotation.is_finite());
            }
        }
        let _ = order_by_fifth_point(&lens, &quad, DVec2::new(fifth.0, fifth.1));
        let principal = DVec2::new(499.5, 399.5);
        let _ = visphere::quad::check_quad(&quad, Some((1000, 800)));
        let estimate = visphere::quad::estimate_focal(&quad, principal);
        if let Ok(f) = estimate.focal_px {
            prop_assert!(f.is_finite() && f > 0.0);
        }
        let h = visphere::quad::quad_to_rectangle(&quad, principal, 300.0, 200.0);
        let _ = h.inverse();
    }

    #[test]
    fn random_corner_files_never_panic(text in "\\PC{0,200}") {
        let _ = visphere::io::corners::parse_corners(&text);
    }

    #[test]
    fn random_json_shaped_corner_files_never_panic(
        entries in proptest::collection::vec(
            prop_oneof![
                Just("[[0,0],[1,0],[1,1],[0,1]]".to_string()),
                Just("{\"id\": 7, \"corners\": [[0,0]]}".to_string()),
                Just("{\"corners\": null, \"fifth\": \"x\"}".to_string()),
                Just("[1e999]".to_string()),
                Just("{}".to_string()),
                "\\PC{0,20}",
            ],
            0..8,
        )
    ) {
        let text = format!("{{\"quads\": [{}]}}", entries.join(","));
        let _ = visphere::io::corners::parse_corners(&text);
    }

    #[test]
    fn random_lens_files_never_panic(
        k in any_coordinate(),
        width in any::<u32>(),
        height in any::<u32>(),
        fov in any_coordinate(),
        focal in proptest::option::of(any_coordinate()),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lens.toml");
        let number = |v: f64| if v.is_nan() { "nan".to_string() } else if v.is_infinite() {
            if v > 0.0 { "inf".to_string() } else { "-inf".to_string() }
        } else { format!("{v:?}") };
        let text = match focal {
            Some(f) => format!("k = {}\nwidth = {width}\nheight = {height}\nfocal_px = {}\n", number(k), number(f)),
            None => format!("k = {}\nwidth = {width}\nheight = {height}\nfov_deg = {}\n", number(k), number(fov)),
        };
        std::fs::write(&path, text).unwrap();
        if let Ok(Lens::Universal(lens)) = visphere::io::lens_file::load_lens(&path) {
            prop_assert!(u64::from(lens.width) * u64::from(lens.height) <= visphere::lens::MAX_LENS_PIXELS);
            prop_assert!(lens.focal_px.is_finite() && lens.focal_px > 0.0);
        }
    }
}

/// A random calibrated lens of any model, with parameters in each model's valid range.
fn calibrated_lens() -> impl Strategy<Value = Lens> {
    (
        0usize..8,
        proptest::array::uniform4(-0.3f64..0.3),
        0.0f64..1.0,
        0.2f64..2.0,
        100.0f64..900.0,
        0.9f64..1.1,
    )
        .prop_filter_map("a lens the model accepts", |(model, c, a, b, f, aspect)| {
            let extra = match model {
                0 => format!("model = \"opencv\"\ndistortion = [{:?}, {:?}, {:?}, {:?}, {:?}]\n", c[0], c[1] * 0.1, c[2] * 0.01, c[3] * 0.01, c[0] * c[1]),
                1 => format!("model = \"kb4\"\ndistortion = [{:?}, {:?}, {:?}, {:?}]\n", c[0], c[1] * 0.3, c[2] * 0.1, c[3] * 0.03),
                2 => format!("model = \"mei\"\nxi = {:?}\ndistortion = [{:?}, {:?}, {:?}, {:?}]\n", 2.0 * a, c[0], c[1] * 0.1, c[2] * 0.01, c[3] * 0.01),
                3 => format!("model = \"ucm\"\nalpha = {:?}\n", a * 0.99),
                4 => format!("model = \"eucm\"\nalpha = {a:?}\nbeta = {b:?}\n"),
                5 => format!("model = \"double-sphere\"\nxi = {:?}\nalpha = {a:?}\n", c[0] * 3.0),
                6 => format!("model = \"fov\"\nw = {:?}\n", 0.1 + 2.9 * a),
                _ => format!("model = \"universal\"\nk = {:?}\n", 2.0 * a - 1.0),
            };
            common::lens_from_toml(&format!(
                "{extra}width = 640\nheight = 480\nfx = {f:?}\nfy = {:?}\ncx = 321.0\ncy = 238.0\nskew = {:?}\n",
                f * aspect,
                c[3]
            ))
            .ok()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_calibrated_lenses_round_trip_and_never_give_nan(
        lens in calibrated_lens(),
        u in -0.2f64..1.2,
        v in -0.2f64..1.2,
        ray in proptest::array::uniform3(-1.0f64..1.0),
    ) {
        let pixel = DVec2::new(u * 640.0, v * 480.0);
        if let Some(direction) = lens.pixel_to_direction(pixel) {
            prop_assert!(direction.is_finite() && (direction.length() - 1.0).abs() < 1e-9);
            let back = lens.direction_to_pixel(direction);
            prop_assert!(back.is_some(), "{} has no pixel for its own ray", lens.describe());
            prop_assert!((back.unwrap() - pixel).length() < 1e-6, "{}: {pixel} -> {:?}", lens.describe(), back);
        }
        let ray = glam::DVec3::from_array(ray);
        if let Some(p) = lens.direction_to_pixel(ray) {
            prop_assert!(p.is_finite());
            if let Some(d) = lens.pixel_to_direction(p) {
                prop_assert!(common::angle_between(d, ray) < 1e-6, "{}: {ray} -> {p} -> {d}", lens.describe());
            }
        }
    }
}

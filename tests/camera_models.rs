// SPDX-License-Identifier: MIT OR Apache-2.0
//! The calibrated camera models (`src/lens/models/`): against OpenCV's own projections (a
//! committed fixture made by `tests/fixtures/camera_models/make_fixture.py`), round trips over
//! each model's whole domain, the exact bridges between models, domains, and lens files.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use glam::{DVec2, DVec3};
use rand::{Rng, SeedableRng, rngs::StdRng};
use visphere::io::lens_file::LensFile;
use visphere::lens::models::CameraModel;
use visphere::lens::{FovAxis, Lens, UniversalLens};

/// OpenCV's projections agree with ours to this, pixels.
const OPENCV_TOLERANCE_PX: f64 = 1e-6;
/// pixel -> ray -> pixel round trips, pixels.
const ROUND_TRIP_TOLERANCE_PX: f64 = 1e-9;

use common::lens_from_toml;

fn lens(text: &str) -> Lens {
    lens_from_toml(text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

#[derive(serde::Deserialize)]
struct Fixture {
    opencv: String,
    cases: Vec<FixtureCase>,
}

#[derive(serde::Deserialize)]
struct FixtureCase {
    name: String,
    model: String,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    skew: f64,
    width: u32,
    height: u32,
    distortion: Vec<f64>,
    xi: Option<f64>,
    rays: Vec<[f64; 3]>,
    pixels: Vec<[f64; 2]>,
}

impl FixtureCase {
    fn lens(&self) -> Lens {
        let file = LensFile {
            model: Some(self.model.clone()),
            width: Some(self.width),
            height: Some(self.height),
            fx: Some(self.fx),
            fy: Some(self.fy),
            cx: Some(self.cx),
            cy: Some(self.cy),
            skew: Some(self.skew),
            distortion: Some(self.distortion.clone()),
            xi: self.xi,
            ..LensFile::default()
        };
        file.resolve(Path::new(&self.name)).unwrap()
    }
}

#[test]
fn projections_match_opencv_to_a_micro_pixel() {
    let text = std::fs::read_to_string("tests/fixtures/camera_models/opencv_projections.json")
        .expect("fixture present");
    let fixture: Fixture = serde_json::from_str(&text).unwrap();
    assert_eq!(fixture.cases.len(), 10);
    for case in &fixture.cases {
        let lens = case.lens();
        let mut worst = 0.0f64;
        for (ray, expected) in case.rays.iter().zip(&case.pixels) {
            let ray = DVec3::from_array(*ray);
            let got = lens
                .direction_to_pixel(ray)
                .unwrap_or_else(|| panic!("{}: {ray} has no pixel", case.name));
            worst = worst.max((got - DVec2::from_array(*expected)).length());
            // And back: OpenCV's pixel unprojects to the ray.
            let back = lens
                .pixel_to_direction(DVec2::from_array(*expected))
                .unwrap();
            assert!(
                common::angle_between(back, ray) < 1e-9,
                "{}: {ray} back {back}",
                case.name
            );
        }
        eprintln!(
            "{} vs OpenCV {}: worst {worst:.2e} px over {} rays",
            case.name,
            fixture.opencv,
            case.rays.len()
        );
        assert!(worst < OPENCV_TOLERANCE_PX, "{}: {worst} px", case.name);
    }
}

fn every_model() -> Vec<(&'static str, Lens)> {
    common::every_calibrated_model()
}

/// The projection Jacobian the pose refinement uses (analytic for OpenCV's pinhole model) agrees
/// with central differences of the projection to 1e-6 of its size, over each model's picture.
#[test]
fn projection_jacobians_match_central_differences() {
    for (name, lens) in every_model() {
        let (w, h) = (f64::from(lens.width()), f64::from(lens.height()));
        let mut checked = 0;
        for j in 1..12 {
            for i in 1..12 {
                let pixel = DVec2::new(w * f64::from(i) / 12.0, h * f64::from(j) / 12.0);
                let Some(ray) = lens.pixel_to_direction(pixel) else {
                    continue;
                };
                let Some((at, rows)) = lens.direction_to_pixel_with_jacobian(ray) else {
                    continue;
                };
                assert!((at - pixel).length() < 1e-6, "{name}: {at} for {pixel}");
                let step = 1e-6;
                for axis in 0..3 {
                    let mut offset = DVec3::ZERO;
                    offset[axis] = step;
                    let (Some(plus), Some(minus)) = (
                        lens.direction_to_pixel(ray + offset),
                        lens.direction_to_pixel(ray - offset),
                    ) else {
                        continue;
                    };
                    let numeric = (plus - minus) / (2.0 * step);
                    let analytic = DVec2::new(rows[0][axis], rows[1][axis]);
                    let scale = rows[0].length().max(rows[1].length());
                    assert!(
                        (numeric - analytic).length() < 1e-6 * scale,
                        "{name}: axis {axis} at {pixel}: {analytic} against {numeric}"
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 50, "{name}: {checked} pixels");
    }
}

#[test]
fn pixel_ray_pixel_round_trips_to_a_nano_pixel_over_every_domain() {
    for (name, lens) in every_model() {
        let (w, h) = (f64::from(lens.width()), f64::from(lens.height()));
        let mut worst = 0.0f64;
        let mut valid = 0usize;
        let mut beyond_90 = 0usize;
        // The frame and a margin around it: the models extend past the picture.
        let steps = 120;
        for j in 0..=steps {
            for i in 0..=steps {
                let pixel = DVec2::new(
                    -0.25 * w + 1.5 * w * f64::from(i) / f64::from(steps),
                    -0.25 * h + 1.5 * h * f64::from(j) / f64::from(steps),
                );
                let Some(ray) = lens.pixel_to_direction(pixel) else {
                    continue;
                };
                assert!(
                    ray.is_finite() && (ray.length() - 1.0).abs() < 1e-12,
                    "{name}: {ray}"
                );
                let back = lens
                    .direction_to_pixel(ray)
                    .unwrap_or_else(|| panic!("{name}: the ray {ray} of {pixel} has no pixel"));
                worst = worst.max((back - pixel).length());
                valid += 1;
                beyond_90 += usize::from(ray.z < 0.0);
            }
        }
        eprintln!("{name}: {valid} pixels, {beyond_90} beyond 90°, worst {worst:.2e} px");
        assert!(valid > 1000, "{name}");
        assert!(worst < ROUND_TRIP_TOLERANCE_PX, "{name}: {worst} px");
    }
}

#[test]
fn rays_beyond_ninety_degrees_round_trip_where_the_model_reaches() {
    let mut rng = StdRng::seed_from_u64(7);
    for (name, lens) in every_model() {
        let mut reached = 0usize;
        for _ in 0..20_000 {
            let ray = common::random_unit(&mut rng);
            let Some(pixel) = lens.direction_to_pixel(ray) else {
                continue;
            };
            assert!(pixel.is_finite(), "{name}: {ray} -> {pixel}");
            let back = lens
                .pixel_to_direction(pixel)
                .unwrap_or_else(|| panic!("{name}: pixel {pixel} of {ray} has no ray"));
            assert!(
                common::angle_between(back, ray) < 1e-10,
                "{name}: {ray} -> {pixel} -> {back}"
            );
            reached += usize::from(ray.z < -0.05);
        }
        let opencv_pinhole = name.starts_with("opencv");
        assert_eq!(
            opencv_pinhole,
            reached == 0,
            "{name}: {reached} rays beyond 93°"
        );
    }
}

fn max_pixel_difference(a: &Lens, b: &Lens) -> f64 {
    let mut rng = StdRng::seed_from_u64(3);
    let mut worst = 0.0f64;
    let mut compared = 0;
    for _ in 0..5000 {
        let ray = common::random_unit(&mut rng);
        match (a.direction_to_pixel(ray), b.direction_to_pixel(ray)) {
            (Some(p), Some(q)) => {
                // Relative to the image radius beyond 1000 px (near a pole r grows without bound).
                let radius = (p - DVec2::new(500.5, 399.25)).length();
                worst = worst.max((p - q).length() / (radius / 1000.0).max(1.0));
                compared += 1;
            }
            (None, None) => {}
            (p, q) => panic!("domains differ at {ray}: {p:?} vs {q:?}"),
        }
    }
    assert!(compared > 1000);
    worst
}

#[test]
fn the_exact_bridges_between_models_hold() {
    let size = "width = 1000\nheight = 800\ncx = 500.5\ncy = 399.25\n";
    let universal = |k: f64, f: f64| {
        Lens::Universal(UniversalLens::new(k, f, 500.5, 399.25, 1000, 800).unwrap())
    };
    let cases = [
        // KB4 with zero coefficients is the equidistant universal lens.
        (
            "kb4 0 = universal k 0",
            lens(&format!(
                "model = \"kb4\"\n{size}fx = 300.0\ndistortion = [0.0, 0.0, 0.0, 0.0]\n"
            )),
            universal(0.0, 300.0),
        ),
        // UCM alpha = 0 is the pinhole.
        (
            "ucm 0 = universal k 1",
            lens(&format!("model = \"ucm\"\n{size}fx = 300.0\nalpha = 0.0\n")),
            universal(1.0, 300.0),
        ),
        // Mei xi = 1 without distortion is stereographic with f = gamma / 2.
        (
            "mei xi 1 = universal k 0.5",
            lens(&format!(
                "model = \"mei\"\n{size}fx = 600.0\nxi = 1.0\ndistortion = [0.0, 0.0, 0.0, 0.0]\n"
            )),
            universal(0.5, 300.0),
        ),
        // OpenCV with zero coefficients is the pinhole.
        (
            "opencv 0 = universal k 1",
            lens(&format!(
                "model = \"opencv\"\n{size}fx = 300.0\ndistortion = [0.0, 0.0, 0.0, 0.0, 0.0]\n"
            )),
            universal(1.0, 300.0),
        ),
        // Double sphere xi = 0 is the UCM with the same alpha.
        (
            "ds xi 0 = ucm",
            lens(&format!(
                "model = \"double-sphere\"\n{size}fx = 300.0\nxi = 0.0\nalpha = 0.6\n"
            )),
            lens(&format!("model = \"ucm\"\n{size}fx = 300.0\nalpha = 0.6\n")),
        ),
        // EUCM beta = 1 is the UCM.
        (
            "eucm beta 1 = ucm",
            lens(&format!(
                "model = \"eucm\"\n{size}fx = 300.0\nalpha = 0.45\nbeta = 1.0\n"
            )),
            lens(&format!(
                "model = \"ucm\"\n{size}fx = 300.0\nalpha = 0.45\n"
            )),
        ),
        // UCM alpha is Mei xi = alpha/(1 - alpha), f_mei = f/(1 - alpha).
        (
            "ucm = mei",
            lens(&format!("model = \"ucm\"\n{size}fx = 300.0\nalpha = 0.6\n")),
            lens(&format!(
                "model = \"mei\"\n{size}fx = 750.0\nxi = 1.5\ndistortion = [0.0, 0.0, 0.0, 0.0]\n"
            )),
        ),
    ];
    for (name, a, b) in cases {
        let worst = max_pixel_difference(&a, &b);
        eprintln!("{name}: {worst:.2e} px");
        assert!(worst < 1e-8, "{name}: {worst} px");
    }
}

#[test]
fn domains_end_cleanly_never_nan_never_wrapped() {
    // A KB4 fit that turns over at about 100 degrees: pixels beyond its image have no ray, and
    // rays beyond it no pixel.
    let folding = lens(
        "model = \"kb4\"\nwidth = 1000\nheight = 1000\nfx = 300.0\ndistortion = [0.05, -0.031, 0.0, 0.0]\n",
    );
    let Lens::Calibrated(calibrated) = &folding else {
        panic!("calibrated");
    };
    let CameraModel::Kb4(kb4) = calibrated.model else {
        panic!("kb4");
    };
    assert!(
        kb4.theta_max < 0.6 * PI && kb4.theta_max > 0.5 * PI,
        "{}",
        kb4.theta_max
    );
    let edge = kb4.distorted_angle(kb4.theta_max);
    assert!(kb4.slope(kb4.theta_max) >= 0.0 && kb4.slope(kb4.theta_max + 1e-6) <= 0.0);
    let centre = DVec2::new(499.5, 499.5);
    assert!(
        folding
            .pixel_to_direction(centre + DVec2::new(300.0 * edge * 0.999, 0.0))
            .is_some()
    );
    assert!(
        folding
            .pixel_to_direction(centre + DVec2::new(300.0 * edge * 1.001, 0.0))
            .is_none()
    );
    let beyond = DVec3::new(
        (kb4.theta_max + 0.01).sin(),
        0.0,
        (kb4.theta_max + 0.01).cos(),
    );
    assert!(folding.direction_to_pixel(beyond).is_none());
    // Every model on every ray and far pixel: None or finite.
    let mut rng = StdRng::seed_from_u64(5);
    for (name, lens) in every_model()
        .into_iter()
        .chain([("folding", folding.clone())])
    {
        for _ in 0..5000 {
            let ray = common::random_unit(&mut rng);
            if let Some(p) = lens.direction_to_pixel(ray) {
                assert!(p.is_finite(), "{name}");
            }
            let far = DVec2::new(rng.random_range(-1e5..1e5), rng.random_range(-1e5..1e5));
            if let Some(d) = lens.pixel_to_direction(far) {
                assert!(d.is_finite(), "{name}");
            }
        }
        for hostile in [
            DVec3::ZERO,
            DVec3::NEG_Z,
            DVec3::splat(f64::NAN),
            DVec3::new(f64::INFINITY, 0.0, 1.0),
        ] {
            if let Some(p) = lens.direction_to_pixel(hostile) {
                assert!(p.is_finite(), "{name}: {hostile} -> {p}");
            }
        }
        assert!(
            lens.pixel_to_direction(DVec2::splat(f64::NAN)).is_none(),
            "{name}"
        );
    }
    // The pinhole sees nothing behind it.
    let pinhole = &every_model()[2].1;
    assert!(
        pinhole
            .direction_to_pixel(DVec3::new(0.1, 0.0, -1.0))
            .is_none()
    );
}

#[test]
fn lens_files_name_the_field_at_fault() {
    let base = "width = 640\nheight = 480\nfx = 300.0\n";
    let cases = [
        (
            format!("model = \"kb4\"\n{base}distortion = [0.1, 0.2]\n"),
            "distortion",
            "2 coefficients",
        ),
        (
            format!("model = \"opencv\"\n{base}distortion = [0.1, 0.2, 0.0]\n"),
            "distortion",
            "4 or 5 or 8 or 12 or 14",
        ),
        (
            format!(
                "model = \"opencv\"\n{base}distortion = [0.1, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.0]\n"
            ),
            "distortion",
            "tilted-sensor",
        ),
        (format!("model = \"kb4\"\n{base}"), "distortion", "missing"),
        // The detection_views fuzz target's input: 2·k2 overflowed at the axis (below).
        (
            format!(
                "model = \"opencv\"\n{base}distortion = [0.1, 1e308, 0.002, 0.002, 0.01, 0.3, -0.02, 0.005, 0.001, -0.000, 0.0005, 0.0002, 0.0, 0.0]\n"
            ),
            "distortion",
            "coefficient 1e308 is out of range",
        ),
        (
            format!("model = \"kb4\"\n{base}distortion = [0.0, 0.0, 0.0, -2e12]\n"),
            "distortion",
            "out of range",
        ),
        (
            format!("model = \"mei\"\n{base}distortion = [0.0, 0.0, 0.0, 0.0]\n"),
            "xi",
            "missing",
        ),
        (
            format!("model = \"ucm\"\n{base}alpha = 1.5\n"),
            "alpha",
            "outside",
        ),
        (
            format!("model = \"double-sphere\"\n{base}xi = 2.0\nalpha = 0.5\n"),
            "xi",
            "outside",
        ),
        (
            format!("model = \"eucm\"\n{base}alpha = 0.5\nbeta = -1.0\n"),
            "beta",
            "not positive",
        ),
        // Parameters in range whose image of the sphere is smaller than a pixel: an EUCM lens
        // with beta = 1e12 (the detection_views fuzz target's) and a KB4 lens whose k1 = -1e12
        // folds its image back within a millionth of a radian.
        (
            format!("model = \"eucm\"\n{base}alpha = 0.6\nbeta = 1e12\n"),
            "beta",
            "beside the principal point has no ray",
        ),
        (
            format!("model = \"kb4\"\n{base}distortion = [-1e12, 0.0, 0.0, 0.0]\n"),
            "distortion",
            "within a pixel of its centre",
        ),
        // fy 4.8e9 times fx (the detection_views fuzz target's): its picture is a line of the
        // sphere, where no marker fits; and the bound's other side.
        (
            "model = \"eucm\"\nwidth = 64\nheight = 48\nfx = 30.0\nfy = 142949672951.5\ncy = 23.5\nalpha = 0.6\nbeta = 1.1\n".to_string(),
            "fy",
            "may differ at most 100 times",
        ),
        (
            format!("model = \"kb4\"\n{base}fy = 2.9\ndistortion = [0.0, 0.0, 0.0, 0.0]\n"),
            "fy",
            "may differ at most 100 times",
        ),
        (format!("model = \"fov\"\n{base}w = 4.0\n"), "w", "outside"),
        (
            format!("model = \"fov\"\n{base}w = 1.0\nalpha = 0.5\n"),
            "alpha",
            "does not apply",
        ),
        (
            format!("model = \"kb4\"\n{base}k = 0.5\ndistortion = [0.0, 0.0, 0.0, 0.0]\n"),
            "k",
            "does not apply",
        ),
        (
            "model = \"kb4\"\nwidth = 640\nheight = 480\ndistortion = [0.0, 0.0, 0.0, 0.0]\n".to_string(),
            "fx",
            "missing",
        ),
        (
            format!("model = \"kb4\"\n{base}fy = -3.0\ndistortion = [0.0, 0.0, 0.0, 0.0]\n"),
            "fy",
            "positive",
        ),
        (
            "model = \"kb4\"\nwidth = 0\nheight = 480\nfx = 300.0\ndistortion = [0.0, 0.0, 0.0, 0.0]\n".to_string(),
            "width",
            "at least 1",
        ),
        (
            format!("model = \"pinhole\"\n{base}"),
            "model",
            "unknown model",
        ),
    ];
    for (text, field, words) in cases {
        let message = lens_from_toml(&text).unwrap_err().to_string();
        assert!(
            message.contains("test.toml") && message.contains(field) && message.contains(words),
            "{text}\n-> {message}"
        );
    }
}

#[test]
fn coefficients_at_the_bound_keep_the_axis_finite_and_the_detection_views() {
    // The detection_views fuzz target found a lens (the opencv one here, with k2 = 1e308) whose
    // centre pixel round-trips but whose Jacobian at the axis was NaN (2·k2 = inf, times r² = 0),
    // so the layout had no view at all. Coefficients are now at most
    // MAX_DISTORTION_COEFFICIENT; at that bound the axis and the layout are whole.
    let bound = visphere::lens::models::MAX_DISTORTION_COEFFICIENT;
    let base = "width = 64\nheight = 48\nfx = 50.0\ncx = 31.5\ncy = 23.5\n";
    for text in [
        format!(
            "model = \"opencv\"\n{base}distortion = [0.1, {bound:e}, 0.002, 0.002, 0.01, 0.3, -0.02, 0.005, 0.001, -0.000, 0.0005, 0.0002, 0.0, 0.0]\n"
        ),
        format!("model = \"kb4\"\n{base}distortion = [0.1, 0.0, {bound:e}, -{bound:e}]\n"),
    ] {
        let lens = lens(&text);
        let (pixel, jacobian) = lens
            .direction_to_pixel_with_jacobian(DVec3::Z)
            .unwrap_or_else(|| panic!("no pixel on the axis\n{text}"));
        assert!(
            (pixel - DVec2::new(31.5, 23.5)).length() < 1e-9,
            "{pixel}\n{text}"
        );
        assert!(
            jacobian.iter().all(|row| row.is_finite()),
            "{jacobian:?}\n{text}"
        );
        let views = visphere::markers::views::detection_views(&lens, 1.0, 6).unwrap();
        assert!(!views.is_empty(), "no detection view\n{text}");
    }
}

#[test]
fn a_written_calibrated_lens_reads_back_exactly() {
    for (name, lens) in every_model() {
        let file = LensFile::of_lens(&lens).unwrap();
        let text = file.to_toml(name).unwrap();
        let back = lens_from_toml(
            &text
                .lines()
                .filter(|l| !l.starts_with('#'))
                .collect::<Vec<_>>()
                .join("\n"),
        )
        .unwrap();
        assert_eq!(format!("{lens:?}"), format!("{back:?}"), "{name}\n{text}");
    }
}

#[test]
fn scaling_keeps_every_ray_on_the_same_place_in_the_picture() {
    for (name, lens) in every_model() {
        let Lens::Calibrated(calibrated) = lens else {
            continue;
        };
        let (half, scale) = calibrated
            .scaled(calibrated.width() / 2, calibrated.height() / 2)
            .unwrap();
        assert_eq!(scale, 0.5);
        let mut rng = StdRng::seed_from_u64(9);
        for _ in 0..500 {
            let ray = common::random_unit(&mut rng);
            if let (Some(p), Some(q)) = (
                calibrated.direction_to_pixel(ray),
                half.direction_to_pixel(ray),
            ) {
                // Pixel centres: p' = s (p + 1/2) - 1/2.
                let expected = (p + DVec2::splat(0.5)) * scale - DVec2::splat(0.5);
                assert!((q - expected).length() < 1e-9, "{name}: {q} vs {expected}");
            }
        }
        assert!(
            calibrated
                .scaled(calibrated.width(), calibrated.height() / 3)
                .is_err(),
            "{name}"
        );
    }
}

#[test]
fn the_universal_model_with_square_pixels_stays_the_papers_lens() {
    let square =
        lens("model = \"universal\"\nk = 0.3\nwidth = 640\nheight = 480\nfx = 300.0\nfy = 300.0\n");
    assert!(matches!(square, Lens::Universal(_)));
    let paper = Lens::Universal(
        UniversalLens::from_fov(0.3, 180.0, FovAxis::Horizontal, 640, 480).unwrap(),
    );
    let anamorphic =
        lens("model = \"universal\"\nk = 0.3\nwidth = 640\nheight = 480\nfx = 300.0\nfy = 240.0\n");
    assert!(matches!(anamorphic, Lens::Calibrated(_)));
    // fy stretches only y: a ray in the horizontal plane lands where the square lens puts it.
    let square_f = lens("model = \"universal\"\nk = 0.3\nwidth = 640\nheight = 480\nfx = 300.0\n");
    let ray = DVec3::new(0.7, 0.0, 0.3);
    let d = anamorphic.direction_to_pixel(ray).unwrap() - square_f.direction_to_pixel(ray).unwrap();
    assert!(d.length() < 1e-12);
    let _ = paper;
}

#[derive(serde::Deserialize)]
struct BasaltFixture {
    cases: Vec<BasaltCase>,
}

#[derive(serde::Deserialize)]
struct BasaltCase {
    name: String,
    model: String,
    parameters: Vec<f64>,
    rays: Vec<[f64; 3]>,
    pixels: Vec<[f64; 2]>,
    valid: Vec<bool>,
}

/// The models OpenCV lacks against basalt-headers' own `project` formulas (an independent numpy
/// transcription, `make_fixture.py`): the same pixel within 1e-6 px, the same validity.
#[test]
fn ucm_eucm_double_sphere_and_fov_match_basalts_formulas() {
    let text = std::fs::read_to_string("tests/fixtures/camera_models/basalt_projections.json")
        .expect("fixture present");
    let fixture: BasaltFixture = serde_json::from_str(&text).unwrap();
    assert_eq!(fixture.cases.len(), 5);
    for case in &fixture.cases {
        let p = &case.parameters;
        let extra = match case.model.as_str() {
            "ucm" => format!("alpha = {:?}\n", p[4]),
            "eucm" => format!("alpha = {:?}\nbeta = {:?}\n", p[4], p[5]),
            "double-sphere" => format!("xi = {:?}\nalpha = {:?}\n", p[4], p[5]),
            "fov" => format!("w = {:?}\n", p[4]),
            other => panic!("{other}"),
        };
        let lens = lens(&format!(
            "model = \"{}\"\nwidth = 1280\nheight = 960\nfx = {:?}\nfy = {:?}\ncx = {:?}\ncy = {:?}\n{extra}",
            case.model, p[0], p[1], p[2], p[3]
        ));
        let (mut worst, mut valid) = (0.0f64, 0);
        for ((ray, expected), basalt_valid) in case.rays.iter().zip(&case.pixels).zip(&case.valid) {
            let got = lens.direction_to_pixel(DVec3::from_array(*ray));
            assert_eq!(
                got.is_some(),
                *basalt_valid,
                "{}: validity of {ray:?}",
                case.name
            );
            if let Some(got) = got {
                worst = worst.max((got - DVec2::from_array(*expected)).length());
                valid += 1;
            }
        }
        eprintln!(
            "{} vs basalt-headers: worst {worst:.2e} px over {valid} valid rays of {}",
            case.name,
            case.rays.len()
        );
        assert!(
            valid > 200 && worst < OPENCV_TOLERANCE_PX,
            "{}: {worst}",
            case.name
        );
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The universal lens model against the numeric tables of universal-model.md §10, round trips
//! over whole domains, and the pose paper's eq. (1).

#![allow(
    clippy::approx_constant,
    reason = "the reference tables are copied as printed"
)]

mod common;

use std::f64::consts::PI;

use glam::{DVec2, DVec3};
use visphere::lens::{
    FovAxis, ThetaMax, UniversalLens, focal_from_half_fov, paper_rectilinear_incidence,
    radius_over_focal, theta_of_radius_over_focal,
};

fn assert_close(actual: f64, expected: f64, tolerance: f64, what: &str) {
    assert!(
        (actual - expected).abs() <= tolerance * expected.abs().max(1.0),
        "{what}: {actual} vs {expected}"
    );
}

#[test]
fn forward_matches_table_a() {
    let rows: [(f64, [f64; 4]); 5] = [
        (1.0, [0.0, 0.57735026919, 1.73205080757, 57.2899616308]),
        (0.5, [0.0, 0.535898384862, 1.15470053838, 1.96539452623]),
        (0.0, [0.0, 0.523598775598, 1.0471975512, 1.55334303427]),
        (-0.5, [0.0, 0.517638090205, 1.0, 1.4018185286]),
        (-1.0, [0.0, 0.5, 0.866025403784, 0.999847695156]),
    ];
    for (k, values) in rows {
        for (deg, expected) in [0.0, 30.0, 60.0, 89.0].into_iter().zip(values) {
            let r = radius_over_focal(f64::to_radians(deg), k).unwrap();
            assert_close(r, expected, 1e-10, &format!("k={k} θ={deg}"));
        }
    }
}

#[test]
fn wide_angles_match_table_a2() {
    let angles = [90.0, 120.0, 150.0, 179.0, 180.0];
    let rows: [(f64, [Option<f64>; 5]); 9] = [
        (1.0, [None, None, None, None, None]),
        (0.75, [Some(3.2189514165), None, None, None, None]),
        (
            0.5,
            [
                Some(2.0),
                Some(3.46410161514),
                Some(7.46410161514),
                Some(229.177300259),
                None,
            ],
        ),
        (
            0.25,
            [
                Some(1.65685424949),
                Some(2.30940107676),
                Some(3.06930795192),
                Some(3.96524484238),
                Some(4.0),
            ],
        ),
        (
            0.0,
            [
                Some(1.57079632679),
                Some(2.09439510239),
                Some(2.61799387799),
                Some(3.12413936107),
                Some(3.14159265359),
            ],
        ),
        (
            -0.25,
            [
                Some(1.53073372946),
                Some(2.0),
                Some(2.43504571603),
                Some(2.81605889782),
                Some(2.82842712475),
            ],
        ),
        (
            -0.5,
            [
                Some(1.41421356237),
                Some(1.73205080757),
                Some(1.93185165258),
                Some(1.99992384613),
                Some(2.0),
            ],
        ),
        (
            -0.75,
            [Some(1.23183937668), Some(1.33333333333), None, None, None],
        ),
        (-1.0, [Some(1.0), None, None, None, None]),
    ];
    for (k, values) in rows {
        for (deg, expected) in angles.into_iter().zip(values) {
            let actual = radius_over_focal(f64::to_radians(deg), k);
            match (actual, expected) {
                (Some(a), Some(e)) => assert_close(a, e, 1e-10, &format!("k={k} θ={deg}")),
                (None, None) => {}
                _ => panic!("k={k} θ={deg}: {actual:?} vs {expected:?}"),
            }
        }
    }
}

#[test]
fn inverse_matches_table_a3() {
    let radii = [0.25, 0.5, 1.0, 1.5, 2.0, 3.0];
    let rows: [(f64, [Option<f64>; 6]); 5] = [
        (
            1.0,
            [
                Some(14.03624347),
                Some(26.56505118),
                Some(45.0),
                Some(56.30993247),
                Some(63.43494882),
                Some(71.56505118),
            ],
        ),
        (
            0.5,
            [
                Some(14.2500327),
                Some(28.07248694),
                Some(53.13010235),
                Some(73.73979529),
                Some(90.0),
                Some(112.6198649),
            ],
        ),
        (
            0.0,
            [
                Some(14.32394488),
                Some(28.64788976),
                Some(57.29577951),
                Some(85.94366927),
                Some(114.591559),
                Some(171.8873385),
            ],
        ),
        (
            -0.5,
            [
                Some(14.36151156),
                Some(28.95502437),
                Some(60.0),
                Some(97.18075578),
                Some(180.0),
                None,
            ],
        ),
        (
            -1.0,
            [Some(14.47751219), Some(30.0), Some(90.0), None, None, None],
        ),
    ];
    for (k, values) in rows {
        for (r, expected) in radii.into_iter().zip(values) {
            let actual = theta_of_radius_over_focal(r, k).map(f64::to_degrees);
            match (actual, expected) {
                (Some(a), Some(e)) => assert!((a - e).abs() < 1e-7, "k={k} r={r}: {a} vs {e}"),
                (None, None) => {}
                _ => panic!("k={k} r={r}: {actual:?} vs {expected:?}"),
            }
        }
    }
    // θ beyond 180° is masked; r just past the orthographic disc is invalid.
    assert_eq!(theta_of_radius_over_focal(5.0, 0.25), None);
    assert_eq!(theta_of_radius_over_focal(1.0000001, -1.0), None);
}

#[test]
fn k_to_zero_is_continuous_table_f() {
    for (k, expected) in [
        (1e-3, 1.047197934),
        (1e-6, 1.047197551),
        (0.0, 1.047197551),
        (-1e-6, 1.047197551),
        (-1e-3, 1.047197360),
    ] {
        assert_close(
            radius_over_focal(PI / 3.0, k).unwrap(),
            expected,
            1e-9,
            &format!("k={k}"),
        );
    }
    for (k, expected) in [
        (1.0, 45.0),
        (0.5, 53.130102354),
        (1e-6, 57.295779513),
        (-1e-6, 57.295779513),
        (0.0, 57.295779513),
        (-0.5, 60.0),
        (-1.0, 90.0),
    ] {
        let theta = theta_of_radius_over_focal(1.0, k).unwrap().to_degrees();
        assert!((theta - expected).abs() < 1e-8, "k={k}: {theta}");
    }
}

/// Table B: 1920x1080, focal length (normalised and pixels) and the angles at the edges.
#[test]
fn focal_and_edge_angles_match_table_b() {
    let d = 1920f64.hypot(1080.0);
    type Row = (
        f64,
        FovAxis,
        f64,
        f64,
        f64,
        Option<f64>,
        Option<f64>,
        Option<f64>,
    );
    let rows: [Row; 16] = [
        (
            1.0,
            FovAxis::Horizontal,
            90.0,
            0.871575537,
            960.0,
            Some(45.0),
            Some(29.357754),
            Some(48.925390),
        ),
        (
            1.0,
            FovAxis::Vertical,
            90.0,
            0.490261240,
            540.0,
            Some(60.642246),
            Some(45.0),
            Some(63.883077),
        ),
        (
            1.0,
            FovAxis::Diagonal,
            90.0,
            1.0,
            1101.453585,
            Some(41.074610),
            Some(26.116923),
            Some(45.0),
        ),
        (
            0.5,
            FovAxis::Horizontal,
            90.0,
            1.052084741,
            1158.822510,
            Some(45.0),
            Some(26.231288),
            Some(50.838517),
        ),
        (
            0.5,
            FovAxis::Horizontal,
            180.0,
            0.435787769,
            480.0,
            Some(90.0),
            Some(58.715507),
            Some(97.850780),
        ),
        (
            0.5,
            FovAxis::Vertical,
            90.0,
            0.591797667,
            651.837662,
            Some(72.734351),
            Some(45.0),
            Some(80.387821),
        ),
        (
            0.5,
            FovAxis::Diagonal,
            180.0,
            0.5,
            550.726793,
            Some(82.149220),
            Some(52.233845),
            Some(90.0),
        ),
        (
            0.0,
            FovAxis::Horizontal,
            90.0,
            1.109724440,
            1222.309963,
            Some(45.0),
            Some(25.3125),
            Some(51.630637),
        ),
        (
            0.0,
            FovAxis::Horizontal,
            180.0,
            0.554862220,
            611.154981,
            Some(90.0),
            Some(50.625),
            Some(103.261274),
        ),
        (
            0.0,
            FovAxis::Vertical,
            90.0,
            0.624219998,
            687.549354,
            Some(80.0),
            Some(45.0),
            Some(91.787799),
        ),
        (
            0.0,
            FovAxis::Diagonal,
            180.0,
            0.636619772,
            701.207131,
            Some(78.441798),
            Some(44.123512),
            Some(90.0),
        ),
        (
            -0.5,
            FovAxis::Horizontal,
            180.0,
            0.616296973,
            678.822510,
            Some(90.0),
            Some(46.874886),
            Some(108.445729),
        ),
        (
            -0.5,
            FovAxis::Diagonal,
            180.0,
            0.707106781,
            778.845299,
            Some(76.092442),
            Some(40.567184),
            Some(90.0),
        ),
        (
            -1.0,
            FovAxis::Horizontal,
            180.0,
            0.871575537,
            960.0,
            Some(90.0),
            Some(34.228866),
            None,
        ),
        (
            -1.0,
            FovAxis::Vertical,
            90.0,
            0.693334094,
            763.675324,
            None,
            Some(45.0),
            None,
        ),
        (
            -1.0,
            FovAxis::Diagonal,
            180.0,
            1.0,
            1101.453585,
            Some(60.642246),
            Some(29.357754),
            Some(90.0),
        ),
    ];
    for (k, axis, fov, f_norm, f_px, h_edge, v_edge, corner) in rows {
        let lens = UniversalLens::from_fov(k, fov, axis, 1920, 1080).unwrap();
        let what = format!("k={k} {axis:?} {fov}");
        assert!(
            (lens.focal_px - f_px).abs() < 1e-5,
            "{what}: f_px {}",
            lens.focal_px
        );
        assert!(
            (lens.focal_px / (d / 2.0) - f_norm).abs() < 1e-9,
            "{what}: f_norm"
        );
        for (radius, expected, name) in [
            (960.0, h_edge, "h-edge"),
            (540.0, v_edge, "v-edge"),
            (d / 2.0, corner, "corner"),
        ] {
            let theta = lens.theta_of_radius(radius).map(f64::to_degrees);
            match (theta, expected) {
                (Some(a), Some(e)) => assert!((a - e).abs() < 1e-6, "{what} {name}: {a} vs {e}"),
                (None, None) => {}
                _ => panic!("{what} {name}: {theta:?} vs {expected:?}"),
            }
        }
    }
    // 180 degrees rectilinear is out of reach.
    assert!(UniversalLens::from_fov(1.0, 180.0, FovAxis::Horizontal, 1920, 1080).is_err());
}

/// Table C: pixel -> unit incidence vector, 1920x1080, OpenCV pixel coordinates.
#[test]
fn incidence_vectors_match_table_c() {
    type Row = (f64, FovAxis, f64, [f64; 2], [f64; 3], f64);
    let rows: [Row; 21] = [
        (
            1.0,
            FovAxis::Horizontal,
            90.0,
            [959.5, 539.5],
            [0.0, 0.0, 1.0],
            0.0,
        ),
        (
            1.0,
            FovAxis::Horizontal,
            90.0,
            [1919.5, 539.5],
            [0.707106781, 0.0, 0.707106781],
            45.0,
        ),
        (
            1.0,
            FovAxis::Horizontal,
            90.0,
            [959.5, -0.5],
            [0.0, -0.490261240, 0.871575537],
            29.357754,
        ),
        (
            1.0,
            FovAxis::Horizontal,
            90.0,
            [1919.5, 1079.5],
            [0.657041250, 0.369585703, 0.657041250],
            48.925390,
        ),
        (
            1.0,
            FovAxis::Horizontal,
            90.0,
            [1439.5, 269.5],
            [0.433701496, -0.243957091, 0.867402992],
            29.841761,
        ),
        (
            0.5,
            FovAxis::Horizontal,
            180.0,
            [1919.5, 539.5],
            [1.0, 0.0, 0.0],
            90.0,
        ),
        (
            0.5,
            FovAxis::Horizontal,
            180.0,
            [959.5, -0.5],
            [0.0, -0.854599407, 0.519287834],
            58.715507,
        ),
        (
            0.5,
            FovAxis::Horizontal,
            180.0,
            [1919.5, 1079.5],
            [0.863406408, 0.485666105, -0.136593592],
            97.850780,
        ),
        (
            0.5,
            FovAxis::Horizontal,
            180.0,
            [1439.5, 269.5],
            [0.752387950, -0.423218222, 0.504775900],
            59.683523,
        ),
        (
            0.0,
            FovAxis::Horizontal,
            180.0,
            [1919.5, 539.5],
            [1.0, 0.0, 0.0],
            90.0,
        ),
        (
            0.0,
            FovAxis::Horizontal,
            180.0,
            [959.5, -0.5],
            [0.0, -0.773010453, 0.634393284],
            50.625,
        ),
        (
            0.0,
            FovAxis::Horizontal,
            180.0,
            [1919.5, 1079.5],
            [0.848334227, 0.477188003, -0.229391910],
            103.261274,
        ),
        (
            0.0,
            FovAxis::Horizontal,
            180.0,
            [-0.5, 1079.5],
            [-0.848334227, 0.477188003, -0.229391910],
            103.261274,
        ),
        (
            0.0,
            FovAxis::Diagonal,
            180.0,
            [1919.5, 539.5],
            [0.979721679, 0.0, 0.200363249],
            78.441798,
        ),
        (
            0.0,
            FovAxis::Diagonal,
            180.0,
            [1919.5, 1079.5],
            [0.871575537, 0.490261240, 0.0],
            90.0,
        ),
        (
            0.0,
            FovAxis::Diagonal,
            180.0,
            [1439.5, 269.5],
            [0.616296973, -0.346667047, 0.707106781],
            45.0,
        ),
        (
            -0.5,
            FovAxis::Diagonal,
            180.0,
            [1919.5, 539.5],
            [0.970684786, 0.0, 0.240356083],
            76.092442,
        ),
        (
            -0.5,
            FovAxis::Diagonal,
            180.0,
            [959.5, -0.5],
            [0.0, -0.650339234, 0.759643917],
            40.567184,
        ),
        (
            -0.5,
            FovAxis::Diagonal,
            180.0,
            [1439.5, 269.5],
            [0.576493030, -0.324277329, 0.75],
            41.409622,
        ),
        (
            -1.0,
            FovAxis::Diagonal,
            180.0,
            [1919.5, 539.5],
            [0.871575537, 0.0, 0.490261240],
            60.642246,
        ),
        (
            -1.0,
            FovAxis::Diagonal,
            180.0,
            [1439.5, 269.5],
            [0.435787769, -0.245130620, 0.866025404],
            30.0,
        ),
    ];
    for (k, axis, fov, pixel, expected, theta_deg) in rows {
        let lens = UniversalLens::from_fov(k, fov, axis, 1920, 1080).unwrap();
        let pixel = DVec2::from(pixel);
        let v = lens.pixel_to_direction(pixel).unwrap();
        let what = format!("k={k} {axis:?} {fov} at {pixel}");
        assert!(
            (v - DVec3::from(expected)).abs().max_element() < 1e-9,
            "{what}: {v}"
        );
        assert!(
            (v.z.clamp(-1.0, 1.0).acos().to_degrees() - theta_deg).abs() < 1e-6,
            "{what}: θ"
        );
        let back = lens.direction_to_pixel(v).unwrap();
        assert!((back - pixel).length() < 1e-9, "{what}: round trip {back}");
    }
}

/// Largest FOV each k reaches (degrees), with a margin where the bound is open.
fn fov_limit(k: f64) -> f64 {
    let bound = ThetaMax::of(k);
    let limit = 2.0 * bound.angle.to_degrees();
    if bound.inclusive { limit } else { limit - 1.0 }
}

/// pixel -> direction -> pixel below 1e-9 px over every pixel of the domain on a grid, for every
/// k of the issue and fields of view up to each k's limit (280 and 360 degrees included).
#[test]
fn round_trips_over_the_whole_domain() {
    let ks = [-1.0, -0.75, -0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0];
    let mut worst: f64 = 0.0;
    let mut checked = 0usize;
    for k in ks {
        let limit = fov_limit(k);
        let mut fovs: Vec<f64> = vec![60.0, 90.0, 120.0, 170.0, 200.0, 280.0, 360.0]
            .into_iter()
            .filter(|f| *f <= limit)
            .collect();
        fovs.push(limit);
        for fov in fovs {
            for axis in [FovAxis::Horizontal, FovAxis::Diagonal] {
                let lens = UniversalLens::from_fov(k, fov, axis, 640, 480).unwrap();
                for y in (0..480).step_by(3) {
                    for x in (0..640).step_by(3) {
                        let pixel = DVec2::new(x as f64 + 0.25, y as f64 + 0.5);
                        let Some(direction) = lens.pixel_to_direction(pixel) else {
                            continue;
                        };
                        assert!((direction.length() - 1.0).abs() < 1e-12);
                        let theta = lens
                            .theta_of_radius((pixel - DVec2::new(lens.cx, lens.cy)).length())
                            .unwrap();
                        // The back pole itself has no azimuth, so no pixel comes back from it.
                        if PI - theta < 1e-9 {
                            continue;
                        }
                        let back = lens.direction_to_pixel(direction).unwrap_or_else(|| {
                            panic!(
                                "k={k} fov={fov} {axis:?}: {pixel} has a direction but no way back"
                            )
                        });
                        worst = worst.max((back - pixel).length());
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 500_000, "checked {checked}");
    assert!(worst < 1e-9, "worst round trip {worst} px");
}

#[test]
fn directions_beyond_the_domain_have_no_pixel() {
    let fisheye = UniversalLens::from_fov(-0.75, 200.0, FovAxis::Horizontal, 800, 800).unwrap();
    // θ_max = 120° at k = -0.75: 121° folds over.
    let beyond = DVec3::new(121f64.to_radians().sin(), 0.0, 121f64.to_radians().cos());
    assert_eq!(fisheye.direction_to_pixel(beyond), None);
    let within = DVec3::new(119f64.to_radians().sin(), 0.0, 119f64.to_radians().cos());
    assert!(fisheye.direction_to_pixel(within).is_some());
    let pinhole = UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 800, 800).unwrap();
    assert_eq!(pinhole.direction_to_pixel(DVec3::new(1.0, 0.0, 0.0)), None);
    assert_eq!(
        pinhole.direction_to_pixel(DVec3::new(f64::NAN, 0.0, 1.0)),
        None
    );
}

#[test]
fn field_of_view_round_trips_through_the_focal_length() {
    for (k, fov) in [
        (1.0, 100.0),
        (0.5, 300.0),
        (0.0, 360.0),
        (-0.5, 280.0),
        (-1.0, 180.0),
    ] {
        let lens = UniversalLens::from_fov(k, fov, FovAxis::Horizontal, 1000, 700).unwrap();
        assert!(
            (lens.fov_deg(FovAxis::Horizontal).unwrap() - fov).abs() < 1e-9,
            "k={k}"
        );
        let f = focal_from_half_fov(fov.to_radians() / 2.0, 500.0, k).unwrap();
        assert!((f - lens.focal_px).abs() < 1e-12);
    }
}

/// The paper's eq. (1) / listing 1, normalised, is the k = 1 lens with the same FOV.
#[test]
fn paper_equation_1_equals_k_one() {
    let (w, h) = (1600u32, 900u32);
    for axis in [FovAxis::Horizontal, FovAxis::Vertical, FovAxis::Diagonal] {
        for fov in [40.0, 90.0, 150.0] {
            let lens = UniversalLens::from_fov(1.0, fov, axis, w, h).unwrap();
            for (x, y) in [
                (0.0, 0.0),
                (799.5, 449.5),
                (1599.0, 899.0),
                (123.0, 777.0),
                (1500.25, 10.75),
            ] {
                let tex = DVec2::new((x + 0.5) / f64::from(w), (y + 0.5) / f64::from(h));
                let paper =
                    paper_rectilinear_incidence(tex, f64::from(w) / f64::from(h), fov, axis)
                        .normalize();
                let model = lens.pixel_to_direction(DVec2::new(x, y)).unwrap();
                assert!(
                    common::angle_between(paper, model) < 1e-12,
                    "{axis:?} {fov} ({x}, {y})"
                );
            }
        }
    }
}

#[test]
fn invalid_parameters_are_refused_by_name() {
    let error = UniversalLens::from_fov(1.5, 90.0, FovAxis::Horizontal, 10, 10).unwrap_err();
    assert!(error.to_string().contains("`k`"), "{error}");
    let error = UniversalLens::from_fov(0.0, 361.0, FovAxis::Horizontal, 10, 10).unwrap_err();
    assert!(error.to_string().contains("`fov_deg`"), "{error}");
    let error = UniversalLens::new(0.0, -3.0, 0.0, 0.0, 10, 10).unwrap_err();
    assert!(error.to_string().contains("`focal_px`"), "{error}");
    let error = UniversalLens::new(0.0, 3.0, 0.0, 0.0, 0, 10).unwrap_err();
    assert!(error.to_string().contains("`width`"), "{error}");
}

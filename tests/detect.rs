// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker detection through any lens against rendered ground truth: fields of markers from the
//! axis to the lens's edge through a 90° rectilinear, a 200° and a 280° fisheye lens (and small
//! markers, from 20 px, through the rectilinear one), every marker of 20 px or more wholly on the
//! picture found with its id and nothing else, the corners within 0.1 px RMS (noise-free) and the
//! poses within the pose benchmark's accuracy, by the candidates' search and (280°) the exhaustive
//! one; no detection at all on marker-free noisy pictures; the exhaustive search's views sampled
//! on the GPU finding what the CPU path finds, the corners within 0.05 px; and `visphere detect` /
//! `visphere pose --image`, the real binary, on a batch with a bad picture in it.

mod common;

use common::cli::{visphere, write};
use glam::{DVec2, DVec3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use visphere::engine::{DeviceChoice, Engine};
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::markers::{DetectOptions, Dictionary, MarkerDetector, Search};
use visphere::picture::{PackedImage, Picture};
use visphere::pose::{PoseMethod, solve};
use visphere::scene::{SceneKind, SceneMarker, marker_field, marker_truth};
use visphere::view::{Projection, View};

/// The share of markers that must be found: all.
const MIN_FOUND: f64 = 1.0;
/// The noise-free corner goal, pixels RMS.
const CORNER_RMS_GOAL_PX: f64 = 0.1;
/// How near the corners found in views sampled on the GPU and on the CPU path agree, pixels:
/// half the noise-free corner goal.
const CORNERS_AGREE_PX: f64 = 0.05;
/// The median rotation error the pose benchmark's solver reaches at 0.5 px noise (README), deg.
const POSE_BENCH_MEDIAN_ROTATION_DEG: f64 = 1.3;

struct Outcome {
    markers: usize,
    /// The smallest side of the markers to find, pixels.
    smallest_px: f64,
    found: usize,
    rms_px: f64,
    median_rotation_deg: f64,
}

/// Renders `field` through `lens` (walls behind), detects `dictionary` in it and checks every
/// marker wholly on the picture with a side of 20 px or more is found with its id, nothing else.
fn detect_field(
    engine: &Engine,
    lens: UniversalLens,
    field: &[SceneMarker],
    dictionary: Dictionary,
    search: Search,
) -> Outcome {
    let view = View::from_yaw_pitch_roll(Projection::Universal(lens), 0.0, 0.0, 0.0);
    let picture = engine
        .render_scene_with(&view, SceneKind::Walls, field, DVec3::ZERO, 3)
        .unwrap()
        .value;
    let truth = marker_truth(SceneKind::Walls, field, &view, DVec3::ZERO);
    let lens = Lens::Universal(lens);
    let options = DetectOptions {
        search,
        ..DetectOptions::new(vec![dictionary])
    };
    let detector = MarkerDetector::new(engine, &lens, options).unwrap();
    let found = detector.detect(&Picture::Rgba8(picture)).unwrap();
    let mut squares = Vec::new();
    let mut rotation_errors = Vec::new();
    let mut expected = 0;
    let mut smallest_px = f64::INFINITY;
    for marker in &truth {
        let id = marker.marker.marker_id.unwrap();
        let Some(corners) = marker
            .corners_px
            .iter()
            .copied()
            .collect::<Option<Vec<DVec2>>>()
        else {
            continue;
        };
        let on_picture = corners.iter().all(|c| lens.contains_pixel(*c));
        let side = (0..4)
            .map(|i| corners[i].distance(corners[(i + 1) % 4]))
            .fold(f64::INFINITY, f64::min);
        let detection = found.iter().find(|d| d.id == id);
        if !on_picture || side < 20.0 {
            continue;
        }
        expected += 1;
        smallest_px = smallest_px.min(side);
        let Some(detection) = detection else {
            eprintln!(
                "{}: marker {id} ({side:.0} px, {:?}) missed",
                lens.describe(),
                corners[0]
            );
            continue;
        };
        assert_eq!(detection.dictionary, dictionary);
        for (d, t) in detection.corners_px.iter().zip(&corners) {
            squares.push(d.distance_squared(*t));
        }
        let solved = solve(
            &lens,
            &detection.corners_px,
            marker.size,
            PoseMethod::Refined,
        )
        .unwrap();
        let r = solved.best.pose.rotation.transpose() * marker.pose.rotation;
        let angle = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos();
        rotation_errors.push(angle.to_degrees());
    }
    for d in &found {
        assert!(
            truth.iter().any(|m| m.marker.marker_id == Some(d.id)),
            "{}: id {} detected but not in the picture",
            lens.describe(),
            d.id
        );
    }
    rotation_errors.sort_by(f64::total_cmp);
    Outcome {
        markers: expected,
        smallest_px,
        found: squares.len() / 4,
        rms_px: (squares.iter().sum::<f64>() / squares.len().max(1) as f64).sqrt(),
        median_rotation_deg: rotation_errors
            .get(rotation_errors.len() / 2)
            .copied()
            .unwrap_or(f64::NAN),
    }
}

#[test]
fn markers_are_found_with_their_ids_and_exact_corners_through_90_200_and_280_degree_lenses() {
    let engine = Engine::open(DeviceChoice::Auto).unwrap();
    let cases = [
        // name, k, fov, field reach and ring step (deg), marker side (m, at 1.2 m), family,
        // search, corner RMS and median rotation limits: the goals (0.1 px, the pose
        // benchmark's median; measured, candidates: 0.018, 0.035, 0.045 px and 0.15°, 0.68°,
        // 1.0°, the small markers 0.055 px; exhaustive 0.045 px, 0.91°).
        (
            "rectilinear 90°",
            1.0,
            90.0,
            40.0,
            10.0,
            0.16,
            "aruco:4x4_50",
            Search::Candidates,
            CORNER_RMS_GOAL_PX,
            POSE_BENCH_MEDIAN_ROTATION_DEG,
        ),
        (
            "fisheye 200°",
            0.0,
            200.0,
            95.0,
            19.0,
            0.16,
            "aruco:6x6_250",
            Search::Candidates,
            CORNER_RMS_GOAL_PX,
            POSE_BENCH_MEDIAN_ROTATION_DEG,
        ),
        (
            "fisheye 280°",
            0.0,
            280.0,
            135.0,
            27.0,
            0.16,
            "apriltag:36h11",
            Search::Candidates,
            CORNER_RMS_GOAL_PX,
            POSE_BENCH_MEDIAN_ROTATION_DEG,
        ),
        (
            "fisheye 280°, the exhaustive search",
            0.0,
            280.0,
            135.0,
            27.0,
            0.16,
            "apriltag:36h11",
            Search::Exhaustive,
            CORNER_RMS_GOAL_PX,
            POSE_BENCH_MEDIAN_ROTATION_DEG,
        ),
        // The smallest markers the goal names: 20 px a side and more (cells from 3 px), from the
        // axis to the corners of a rectilinear view (the pose of so small a marker is not
        // asked for: a tenth of a pixel turns it by degrees). A smaller picture, so fewer
        // markers to render.
        (
            "rectilinear 90° (600 px), markers from 20 px",
            1.0,
            90.0,
            50.0,
            8.0,
            0.08,
            "aruco:5x5_100",
            Search::Candidates,
            CORNER_RMS_GOAL_PX,
            f64::INFINITY,
        ),
    ];
    for (name, k, fov, reach, step, side, family, search, rms_limit, rotation_limit) in cases {
        let size = if name.contains("600 px") { 600 } else { 1000 };
        let lens = UniversalLens::from_fov(k, fov, FovAxis::Horizontal, size, size).unwrap();
        let dictionary: Dictionary = family.parse().unwrap();
        let field = marker_field(dictionary, reach, step, side, 1.2, DVec3::ZERO).unwrap();
        let outcome = detect_field(&engine, lens, &field, dictionary, search);
        eprintln!(
            "{name}, {family}: {} of {} markers ({:.0} px a side and more), corners {:.3} px RMS, \
             median rotation error {:.3}°",
            outcome.found,
            outcome.markers,
            outcome.smallest_px,
            outcome.rms_px,
            outcome.median_rotation_deg
        );
        assert!(
            outcome.markers >= 10,
            "{name}: only {} markers to find",
            outcome.markers
        );
        let share = outcome.found as f64 / outcome.markers as f64;
        assert!(
            share >= MIN_FOUND,
            "{name}: {} of {} found",
            outcome.found,
            outcome.markers
        );
        assert!(
            outcome.rms_px <= rms_limit,
            "{name}: corners {} px RMS",
            outcome.rms_px
        );
        assert!(
            outcome.median_rotation_deg < rotation_limit,
            "{name}: median rotation error {}°",
            outcome.median_rotation_deg
        );
    }
}

#[test]
fn a_marker_filling_most_of_the_view_is_found_by_both_searches() {
    // A 4x4 marker 1.6 m across at 1.2 m through a 90° lens: some 660 px, cells of 110 px, wider
    // than the candidates' threshold window (found on a coarser level), its corners from a view
    // at 5 px a cell (22 picture pixels a view pixel) refined in the picture.
    let engine = Engine::open(DeviceChoice::Cpu).unwrap();
    let lens = UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 1000, 1000).unwrap();
    let dictionary: Dictionary = "aruco:4x4_50".parse().unwrap();
    let field = marker_field(dictionary, 0.0, 10.0, 1.6, 1.2, DVec3::ZERO).unwrap();
    assert_eq!(field.len(), 1);
    for search in [Search::Candidates, Search::Exhaustive] {
        let outcome = detect_field(&engine, lens, &field, dictionary, search);
        eprintln!(
            "{search:?}: {} of {} ({:.0} px a side), corners {:.3} px RMS",
            outcome.found, outcome.markers, outcome.smallest_px, outcome.rms_px
        );
        assert_eq!((outcome.found, outcome.markers), (1, 1), "{search:?}");
        assert!(outcome.smallest_px > 600.0);
        assert!(
            outcome.rms_px <= CORNER_RMS_GOAL_PX,
            "{search:?}: {}",
            outcome.rms_px
        );
    }
}

#[test]
fn a_picture_of_thousands_of_ring_candidates_is_searched_within_the_view_budget() {
    // 2,500 dark rings with a light hole (each a candidate, none a marker): the views pass the
    // budget (4 Mpx here), the rest are skipped with a warning; nothing is found.
    let engine = Engine::open(DeviceChoice::Cpu).unwrap();
    let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 1000, 1000).unwrap();
    let picture = grey_picture(
        1000,
        1000,
        (0..1000u32 * 1000).map(|i| {
            let (x, y) = (i % 1000 % 20, i / 1000 % 20);
            let ring = (3..17).contains(&x) && (3..17).contains(&y);
            let hole = (7..13).contains(&x) && (7..13).contains(&y);
            if ring && !hole { 20 } else { 230 }
        }),
    );
    let candidates = {
        let grey = visphere::markers::detect::grey_of(&picture);
        let visphere::markers::GreyValues::Levels(levels) = &grey.values else {
            panic!("an 8-bit picture's grey levels")
        };
        visphere::markers::candidates::find_candidates(levels, 1000, 1000, 7).unwrap()
    };
    assert!(candidates.len() >= 2_000, "{} candidates", candidates.len());
    let detector = MarkerDetector::new(
        &engine,
        &Lens::Universal(lens),
        DetectOptions::new(vec!["aruco:5x5_1000".parse().unwrap()]),
    )
    .unwrap();
    assert!(detector.detect(&picture).unwrap().is_empty());
}

#[test]
fn the_fuzzed_periodic_picture_is_searched_without_error() {
    // The `candidates` fuzz target's slow unit (fuzz/fuzz_targets/candidates.rs reads it so):
    // 256 x 256, its 53 grey levels repeated, thousands of small candidates.
    let unit: [u8; 55] = [
        0xff, 0xff, 0xff, 0xff, 0xff, 0xfb, 0xff, 0xff, 0xfb, 0xff, 0xff, 0x21, 0xff, 0xff, 0xff,
        0x09, 0xb0, 0xff, 0x24, 0x14, 0xff, 0x03, 0x0c, 0x00, 0xff, 0xff, 0xff, 0xff, 0xff, 0x05,
        0x1a, 0xff, 0x21, 0xff, 0xff, 0xff, 0x09, 0xb0, 0xff, 0x24, 0x14, 0xff, 0x03, 0x0c, 0x00,
        0xff, 0xff, 0xff, 0xff, 0x1c, 0x05, 0x1a, 0x59, 0x40, 0x9c,
    ];
    let (width, height) = (u32::from(unit[0]) + 1, u32::from(unit[1]) + 1);
    let picture = grey_picture(
        width,
        height,
        unit[2..]
            .iter()
            .copied()
            .cycle()
            .take((width * height) as usize),
    );
    let lens = UniversalLens::from_fov(0.0, 280.0, FovAxis::Horizontal, width, height).unwrap();
    let engine = Engine::open(DeviceChoice::Cpu).unwrap();
    let detector = MarkerDetector::new(
        &engine,
        &Lens::Universal(lens),
        DetectOptions::new(Dictionary::all()),
    )
    .unwrap();
    assert!(detector.detect(&picture).is_ok());
}

/// An 8-bit picture of the grey `levels` (row-major, R = G = B, opaque).
fn grey_picture(width: u32, height: u32, levels: impl Iterator<Item = u8>) -> Picture {
    let pixels = levels
        .map(|v| {
            let v = u32::from(v);
            v | v << 8 | v << 16 | 0xFF00_0000
        })
        .collect();
    Picture::Rgba8(PackedImage {
        width,
        height,
        pixels,
    })
}

/// `picture` with Gaussian noise of `sigma` grey levels on each channel.
fn with_noise(picture: &PackedImage, sigma: f64, seed: u64) -> PackedImage {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let normal = Normal::new(0.0, sigma).unwrap();
    let pixels = picture
        .pixels
        .iter()
        .map(|&p| {
            let mut bytes = p.to_le_bytes();
            for b in &mut bytes[..3] {
                *b = (f64::from(*b) + normal.sample(&mut rng))
                    .round()
                    .clamp(0.0, 255.0) as u8;
            }
            u32::from_le_bytes(bytes)
        })
        .collect();
    PackedImage {
        pixels,
        ..picture.clone()
    }
}

#[test]
fn marker_free_noisy_pictures_have_no_detection_in_any_dictionary() {
    let engine = Engine::open(DeviceChoice::Auto).unwrap();
    let lens = UniversalLens::from_fov(0.0, 220.0, FovAxis::Horizontal, 800, 800).unwrap();
    let lens = Lens::Universal(lens);
    let detector =
        MarkerDetector::new(&engine, &lens, DetectOptions::new(Dictionary::all())).unwrap();
    for (seed, (kind, camera)) in [
        (SceneKind::Walls, DVec3::ZERO),
        (SceneKind::Walls, DVec3::new(0.7, -0.4, 0.9)),
        (SceneKind::Checker, DVec3::ZERO),
    ]
    .into_iter()
    .enumerate()
    {
        let Lens::Universal(universal) = lens else {
            unreachable!()
        };
        let view = View::from_yaw_pitch_roll(Projection::Universal(universal), 17.0, 5.0, 0.0);
        let clean = engine.render_scene(&view, kind, camera, 2).unwrap().value;
        let noisy = with_noise(&clean, 6.0, seed as u64);
        let found = detector.detect(&Picture::Rgba8(noisy)).unwrap();
        assert!(
            found.is_empty(),
            "{kind:?}: {} detections: {:?}",
            found.len(),
            found.first()
        );
    }
}

/// A marker the picture's edge cuts (two of its corners off the picture, its centre on it),
/// through the OpenCV lens the `detection_lens` fuzzer wrote (k2 = 90: a 41° picture): both
/// searches find it with its corners where its edges meet, on the picture or off it, within
/// 0.5 px of the truth's (the fuzzer's first assertion, corners on the picture, was wrong: the
/// README says a marker is kept when its centre is on the picture).
#[test]
fn a_marker_the_pictures_edge_cuts_has_its_corners_off_the_picture_where_its_edges_meet() {
    let d = tempfile::tempdir().unwrap();
    write(
        d.path(),
        "lens.toml",
        "model = \"opencv\"\nwidth = 96\nheight = 48\nfx = 50.0\ncx = 31.4\ncy = 23.5\ndistortion = [0.0, 90.05, 0.001, 0.0, 0.0002]\n",
    );
    let lens = visphere::io::lens_file::load_lens(&d.path().join("lens.toml")).unwrap();
    let Lens::Calibrated(calibrated) = &lens else {
        panic!("an OpenCV lens is calibrated");
    };
    let view = View::from_yaw_pitch_roll(Projection::Calibrated(*calibrated), 0.0, 0.0, 0.0);
    let family = Dictionary::Aruco {
        cells: 4,
        count: 50,
    };
    let marker =
        SceneMarker::facing(family, 7, 0.5, DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO, 10.0).unwrap();
    let engine = Engine::open(DeviceChoice::Cpu).unwrap();
    let picture = engine
        .render_scene_with(
            &view,
            SceneKind::Walls,
            std::slice::from_ref(&marker),
            DVec3::ZERO,
            1,
        )
        .unwrap()
        .value;
    let truth = &marker_truth(SceneKind::Walls, &[marker], &view, DVec3::ZERO)[0];
    let expected = truth
        .corners_view
        .map(|c| lens.direction_to_pixel(c.normalize()).unwrap());
    let off = expected
        .iter()
        .filter(|p| !lens.contains_pixel(**p))
        .count();
    assert!(off >= 2, "{expected:?}: the case is a marker the edge cuts");
    for search in [Search::Candidates, Search::Exhaustive] {
        let options = DetectOptions {
            search,
            ..DetectOptions::new(vec![family])
        };
        let detector = MarkerDetector::new(&engine, &lens, options).unwrap();
        let found = detector.detect(&Picture::Rgba8(picture.clone())).unwrap();
        assert_eq!(found.len(), 1, "{search:?}: {found:?}");
        assert_eq!(found[0].id, 7);
        for (got, want) in found[0].corners_px.iter().zip(&expected) {
            assert!(
                got.distance(*want) < 0.5,
                "{search:?}: corner {got} is not {want}"
            );
        }
    }
}

/// Lenses a pixel or a few wide (a line scanner, a 1 x 1 "lens"): both searches find nothing and
/// say so, where the exhaustive search's views, a pixel across, were an "internal error" of
/// kornia's decoder, which needs 4 x 4 pixels.
#[test]
fn lenses_a_pixel_wide_have_no_markers_and_no_error() {
    let engine = Engine::open(DeviceChoice::Cpu).unwrap();
    // 200° along the long side: across one pixel, a 1 x 2000 lens's focal length is 0.29 px
    // and it sees nothing beyond 0.9 px of its centre, a lens refused where it is made.
    assert!(UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 1, 2000).is_err());
    for (width, height) in [(1, 1), (1, 2000), (2000, 1), (3, 3), (5, 400)] {
        let axis = if width >= height {
            FovAxis::Horizontal
        } else {
            FovAxis::Vertical
        };
        let lens = UniversalLens::from_fov(0.0, 200.0, axis, width, height).unwrap();
        let lens = Lens::Universal(lens);
        let picture = Picture::Rgba8(PackedImage {
            width,
            height,
            pixels: vec![0xff80_8080; (width * height) as usize],
        });
        for search in [Search::Candidates, Search::Exhaustive] {
            let options = DetectOptions {
                search,
                ..DetectOptions::new(Dictionary::all())
            };
            let detector = MarkerDetector::new(&engine, &lens, options).unwrap();
            let found = detector.detect(&picture);
            assert!(
                found.as_ref().is_ok_and(Vec::is_empty),
                "{width}x{height}, {search:?}: {found:?}"
            );
        }
    }
}

#[test]
fn detect_and_pose_image_run_a_batch_past_a_bad_picture() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path();
    write(
        path,
        "fisheye.toml",
        "model = \"universal\"\nk = 0.0\nfov_deg = 200\nfov_axis = \"horizontal\"\nwidth = 640\nheight = 640\n",
    );
    write(
        path,
        "markers.toml",
        "[[marker]]\nfamily = \"aruco:5x5_100\"\nid = 42\nside = 0.25\ncentre = [0.2, -0.1, 1.2]\nroll_deg = 40\n\n\
         [[marker]]\nfamily = \"apriltag:36h11\"\nid = 7\nside = 0.25\ncentre = [1.2, 0.1, 0.105]\n",
    );
    visphere(
        path,
        &[
            "render",
            "--view",
            "fisheye.toml",
            "--scene",
            "walls",
            "--markers",
            "markers.toml",
            "--supersample",
            "3",
            "-o",
            "a.png",
        ],
    )
    .success();
    std::fs::write(path.join("b.png"), b"not a picture").unwrap();
    let run = visphere(
        path,
        &[
            "detect",
            "--lens",
            "fisheye.toml",
            "--markers",
            "aruco:5x5_100,apriltag:36h11",
            "a.png",
            "b.png",
            "-o",
            "corners",
        ],
    );
    assert_eq!(run.code(), 3, "{}", run.stderr());
    assert!(run.stderr().contains("b.png"), "{}", run.stderr());
    assert!(!path.join("corners/b.corners.json").exists());
    // Resuming: the corner file written is left alone, the bad picture fails again.
    let before = std::fs::read_to_string(path.join("corners/a.corners.json")).unwrap();
    let again = visphere(
        path,
        &[
            "detect",
            "--lens",
            "fisheye.toml",
            "--markers",
            "aruco:5x5_100",
            "a.png",
            "b.png",
            "-o",
            "corners",
            "--skip-existing",
        ],
    );
    assert_eq!(again.code(), 3, "{}", again.stderr());
    assert!(
        again.stderr().contains("exists, skipped"),
        "{}",
        again.stderr()
    );
    assert_eq!(
        std::fs::read_to_string(path.join("corners/a.corners.json")).unwrap(),
        before
    );
    let corners: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(path.join("corners/a.corners.json")).unwrap(),
    )
    .unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path.join("a.truth.json")).unwrap()).unwrap();
    let quads = corners["quads"].as_array().unwrap();
    assert_eq!(quads.len(), 2, "{corners}");
    for quad in quads {
        let (id, dictionary) = (
            quad["id"].as_str().unwrap(),
            quad["dictionary"].as_str().unwrap(),
        );
        let marker = truth["markers"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| {
                m["dictionary"] == dictionary
                    && m["marker_id"].as_u64().map(|v| v.to_string()).as_deref() == Some(id)
            })
            .unwrap_or_else(|| panic!("{dictionary} {id} not in the truth"));
        for (c, t) in quad["corners"]
            .as_array()
            .unwrap()
            .iter()
            .zip(marker["corners_px"].as_array().unwrap())
        {
            let d = DVec2::new(
                c[0].as_f64().unwrap() - t[0].as_f64().unwrap(),
                c[1].as_f64().unwrap() - t[1].as_f64().unwrap(),
            );
            assert!(d.length() < 0.5, "{dictionary} {id}: corner off by {d}");
        }
        assert_eq!(quad["corrected_bits"], 0);
    }
    // The corner file is what `pose` reads; `pose --image` detects and solves in one step.
    visphere(
        path,
        &[
            "pose",
            "--lens",
            "fisheye.toml",
            "--corners",
            "corners/a.corners.json",
            "--marker-size",
            "0.25",
            "-o",
            "from_file.json",
        ],
    )
    .success();
    visphere(
        path,
        &[
            "pose",
            "--lens",
            "fisheye.toml",
            "--image",
            "a.png",
            "--markers",
            "aruco:5x5_100,apriltag:36h11",
            "--marker-size",
            "0.25",
            "-o",
            "from_image.json",
            "--draw-output",
            "drawn.png",
        ],
    )
    .success();
    let from_file = std::fs::read_to_string(path.join("from_file.json")).unwrap();
    let from_image = std::fs::read_to_string(path.join("from_image.json")).unwrap();
    assert_eq!(from_file, from_image);
    let poses: serde_json::Value = serde_json::from_str(&from_image).unwrap();
    for quad in poses["quads"].as_array().unwrap() {
        assert_eq!(quad["status"], "ok", "{quad}");
    }
    assert!(path.join("drawn.png").exists());
    // --draw without --draw-output would draw nowhere: refused, not ignored.
    let nowhere = visphere(
        path,
        &[
            "pose",
            "--lens",
            "fisheye.toml",
            "--image",
            "a.png",
            "--markers",
            "aruco:5x5_100",
            "--marker-size",
            "0.25",
            "--draw",
            "a.png",
        ],
    );
    assert_eq!(nowhere.code(), 1, "{}", nowhere.stderr());
    assert!(
        nowhere.stderr().contains("--draw needs --draw-output"),
        "{}",
        nowhere.stderr()
    );
    let bad = visphere(
        path,
        &[
            "detect",
            "--lens",
            "fisheye.toml",
            "--markers",
            "aruco:9x9_50",
            "a.png",
        ],
    );
    assert!(![0, 3].contains(&bad.code()), "{}", bad.stderr());
    assert!(
        bad.stderr()
            .contains("unknown marker family `aruco:9x9_50`"),
        "{}",
        bad.stderr()
    );
    // A batch that cannot start (its lens file invalid) leaves no output folder behind.
    std::fs::write(path.join("broken.toml"), "model = \"universal\"\nk = 7\n").unwrap();
    for (command, size) in [("detect", None), ("pose", Some("0.25"))] {
        let mut args = vec![
            command,
            "--lens",
            "broken.toml",
            "--markers",
            "aruco:5x5_100",
        ];
        if let Some(size) = size {
            args.extend(["--marker-size", size, "--image"]);
        }
        args.extend(["a.png", "b.png", "-o", "never"]);
        let run = visphere(path, &args);
        assert!(![0, 3].contains(&run.code()), "{command}: {}", run.stderr());
        assert!(
            run.stderr().contains("broken.toml"),
            "{command}: {}",
            run.stderr()
        );
        assert!(
            !path.join("never").exists(),
            "{command} left its output folder"
        );
    }
}

#[test]
fn views_sampled_on_the_gpu_find_the_same_markers_and_corners_as_the_cpu_path() {
    if common::gpu().is_none() {
        return;
    }
    let on_gpu = Engine::open(DeviceChoice::Gpu).unwrap();
    let on_cpu = Engine::open(DeviceChoice::Cpu).unwrap();
    let lens = UniversalLens::from_fov(0.0, 240.0, FovAxis::Horizontal, 700, 700).unwrap();
    let dictionary: Dictionary = "aruco:5x5_250".parse().unwrap();
    let field = marker_field(dictionary, 115.0, 25.0, 0.2, 1.2, DVec3::ZERO).unwrap();
    let view = View::from_yaw_pitch_roll(Projection::Universal(lens), 0.0, 0.0, 0.0);
    let picture = on_cpu
        .render_scene_with(&view, SceneKind::Walls, &field, DVec3::ZERO, 3)
        .unwrap()
        .value;
    let lens = Lens::Universal(lens);
    // The exhaustive search: its views are sampled as the engine routes them (the candidates'
    // views are made and sampled per picture on the CPU).
    let detect = |engine: &Engine| {
        let options = DetectOptions {
            search: Search::Exhaustive,
            ..DetectOptions::new(vec![dictionary])
        };
        MarkerDetector::new(engine, &lens, options)
            .unwrap()
            .detect(&Picture::Rgba8(picture.clone()))
            .unwrap()
    };
    let (gpu, cpu) = (detect(&on_gpu), detect(&on_cpu));
    assert!(cpu.len() >= 15, "{} markers", cpu.len());
    let ids = |found: &[visphere::markers::MarkerDetection]| {
        found.iter().map(|d| d.id).collect::<Vec<_>>()
    };
    assert_eq!(ids(&gpu), ids(&cpu));
    // The views differ by the GPU's f32 sampling, so the corners found in them do, and the
    // refinement in the picture depends on its start by a few hundredths of a pixel (its edge
    // samples are placed from the corners it starts from): within CORNERS_AGREE_PX.
    let mut worst = 0.0f64;
    for (g, c) in gpu.iter().zip(&cpu) {
        for (p, q) in g.corners_px.iter().zip(&c.corners_px) {
            worst = worst.max(p.distance(*q));
            assert!(
                p.distance(*q) < CORNERS_AGREE_PX,
                "marker {}: {p} against {q} (views {} and {})",
                g.id,
                g.view,
                c.view
            );
        }
    }
    eprintln!("{} markers, corners within {worst:.4} px", cpu.len());
}

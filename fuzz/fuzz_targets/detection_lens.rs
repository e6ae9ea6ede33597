// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker detection, both searches, through any lens a lens file gives (the real loader, a file in
//! a temporary folder), on a picture of that lens: the room's walls with an ArUco 4x4 marker
//! facing the camera a metre ahead, rendered through the lens on the CPU (`cpu::scene`'s
//! colours, one ray a pixel). No panic and no internal error, whatever the lens (a pixel wide,
//! a line of the sphere, a vector map); every marker found has finite corners, unit rays and its
//! centre on the picture (its corners may lie off it). This is the gap `detection_views` (the layout alone) and `candidates` (one fixed
//! lens) leave: a lens 1 x 1, 1 x 2000 or 3 x 3 pixels made the exhaustive search fail with
//! "internal error" until 2026-12-23. Lenses are kept to 96 x 96 pixels, the detector's time
//! grows with them.
#![no_main]
use glam::{DVec2, DVec3};
use visphere::Error;
use visphere::engine::{DeviceChoice, Engine};
use visphere::markers::{DetectOptions, Dictionary, MarkerDetector, Search};
use visphere::picture::{PackedImage, Picture};
use visphere::scene::{SceneKind, SceneMarker, scene_markers};

/// The most pixels a lens may have here.
const MAX_PIXELS: u64 = 96 * 96;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(lens) = visphere_fuzz::load_lens_bytes(data) else {
        return;
    };
    let (width, height) = (lens.width(), lens.height());
    if u64::from(width) * u64::from(height) > MAX_PIXELS {
        return;
    }
    let picture = room_through(&lens);
    let engine = Engine::open(DeviceChoice::Cpu).expect("the CPU engine");
    let dictionaries = vec![Dictionary::Aruco {
        cells: 4,
        count: 50,
    }];
    for search in [Search::Candidates, Search::Exhaustive] {
        let options = DetectOptions {
            search,
            ..DetectOptions::new(dictionaries.clone())
        };
        let detector = match MarkerDetector::new(&engine, &lens, options) {
            Ok(detector) => detector,
            Err(Error::Internal(why)) => panic!("{search:?} detector: internal error: {why}"),
            Err(_) => continue,
        };
        let found = match detector.detect(&picture) {
            Ok(found) => found,
            Err(Error::Internal(why)) => panic!("{search:?} search: internal error: {why}"),
            Err(_) => continue,
        };
        for marker in &found {
            for (p, ray) in marker.corners_px.iter().zip(&marker.corners_ray) {
                assert!(p.is_finite(), "{search:?}: corner {p}");
                assert!(
                    ray.is_finite() && (ray.length() - 1.0).abs() < 1e-6,
                    "{search:?}: corner ray {ray} is not unit"
                );
            }
            // A corner may lie off the picture (a marker the picture's edge cuts, its corners
            // where its fitted edges meet: 0.1 px from the truth on 2026-12-24's first find);
            // the marker's centre lies on it (README, detect), to the refinement's shift.
            let centre = marker.corners_ray.iter().sum::<DVec3>().normalize();
            let centre_px = lens.direction_to_pixel(centre);
            assert!(
                centre_px.is_some_and(|c| (-2.5..=f64::from(width) + 1.5).contains(&c.x)
                    && (-2.5..=f64::from(height) + 1.5).contains(&c.y)),
                "{search:?}: the centre of {:?} is at {centre_px:?}, off the {width}x{height} picture",
                marker.corners_px
            );
        }
    }
});

/// The walls with an ArUco 4x4 marker (id 7, 0.5 m) a metre ahead of the camera, facing it,
/// through `lens` from the room's centre; pixels with no ray are transparent black.
fn room_through(lens: &visphere::lens::Lens) -> Picture {
    let camera = DVec3::ZERO;
    let marker = SceneMarker::facing(
        Dictionary::Aruco {
            cells: 4,
            count: 50,
        },
        7,
        0.5,
        DVec3::new(0.0, 0.0, 1.0),
        camera,
        10.0,
    )
    .expect("the marker");
    let markers = scene_markers(SceneKind::Walls, &[marker]);
    let (width, height) = (lens.width(), lens.height());
    let pixels = (0..height)
        .flat_map(|y| (0..width).map(move |x| DVec2::new(f64::from(x), f64::from(y))))
        .map(|p| {
            let Some(ray) = lens.pixel_to_direction(p).map(DVec3::normalize) else {
                return 0;
            };
            let [r, g, b] =
                visphere::cpu::scene::colour_of(SceneKind::Walls, &markers, camera, ray)
                    .map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u32);
            r | g << 8 | b << 16 | 0xFF00_0000
        })
        .collect();
    Picture::Rgba8(PackedImage {
        width,
        height,
        pixels,
    })
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker files (`visphere render --markers`) through the real loader; every file it accepts is
//! rendered (a 16 x 16 fisheye view of the room, on the CPU path) with its ground truth.
#![no_main]
use glam::{DMat3, DVec3};
use visphere::lens::{FovAxis, UniversalLens};
use visphere::scene::SceneKind;
use visphere::view::{Projection, View};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("markers.toml");
    std::fs::write(&path, data).expect("the input file");
    let camera = DVec3::ZERO;
    if let Ok(markers) = visphere::io::marker_file::load_markers(&path, camera) {
        let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 16, 16).expect("lens");
        let view = View {
            projection: Projection::Universal(lens),
            rotation: DMat3::IDENTITY,
        };
        let _ = visphere::scene::marker_truth(SceneKind::Room, &markers, &view, camera);
        let _ = visphere::cpu::scene::render(&view, SceneKind::Room, &markers, camera, 1);
    }
});

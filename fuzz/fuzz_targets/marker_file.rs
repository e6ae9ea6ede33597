// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker files (`visphere render --markers`) through the real loader; every file it accepts is
//! rendered (a 15 x 15 fisheye view of the room, on the CPU path) with its ground truth. The
//! view's pixel count is odd: libFuzzer's 8-bit edge counters wrap at 256, so code run once a
//! pixel of a 16 x 16 view counted as never run (fuzz/coverage.sh).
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
        let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 15, 15).expect("lens");
        let view = View {
            projection: Projection::Universal(lens),
            rotation: DMat3::IDENTITY,
        };
        let _ = visphere::scene::marker_truth(SceneKind::Room, &markers, &view, camera);
        let _ = visphere::cpu::scene::render(&view, SceneKind::Room, &markers, camera, 1);
    }
});

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Truth sidecars (`visphere render`'s `NAME.truth.json`, read by [`SceneTruth::read`]): any bytes
//! read or fail, never a panic; and a sidecar that reads writes back (`SceneTruth::write`) to a
//! file that reads as the same sidecar, every field equal.
#![no_main]
use visphere::io::atomic::Overwrite;
use visphere::io::scene_truth::SceneTruth;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("in.truth.json");
    std::fs::write(&path, data).expect("the input file");
    let Ok(truth) = SceneTruth::read(&path) else {
        return;
    };
    let again = dir.path().join("again.truth.json");
    truth
        .write(&again, Overwrite::Refuse)
        .expect("a sidecar that reads writes");
    let back = SceneTruth::read(&again).expect("and reads back");
    assert_eq!(back, truth, "the sidecar changed on its way through a file");
});

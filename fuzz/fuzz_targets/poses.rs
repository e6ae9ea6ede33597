// SPDX-License-Identifier: MIT OR Apache-2.0
//! Pose files (what `face_marker` reads): any bytes parse or fail, and a parsed record's pose is
//! computed without a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(file) = serde_json::from_slice::<visphere::io::poses::PoseFile>(data) {
        for quad in &file.quads {
            let _ = quad.pose();
        }
    }
});

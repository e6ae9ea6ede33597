// SPDX-License-Identifier: MIT OR Apache-2.0
//! Corner files: any text parses to quads or an error, never a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = visphere::io::corners::parse_corners(&String::from_utf8_lossy(data));
});

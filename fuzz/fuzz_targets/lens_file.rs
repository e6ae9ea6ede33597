// SPDX-License-Identifier: MIT OR Apache-2.0
//! Lens files through the real loader (a file in a temporary folder), and any lens it accepts
//! maps its centre pixel without a panic. A small vector map lies beside each input, as
//! `map.exr` and `map.png`, so that a `vector-map` lens file (`path = "map.exr"`) reaches the
//! map readers through the lens loader.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(lens) = visphere_fuzz::load_lens_bytes(data) {
        visphere_fuzz::map_centre_and_back(&lens);
    }
});

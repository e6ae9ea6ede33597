// SPDX-License-Identifier: MIT OR Apache-2.0
//! Lens files through the real loader (a file in a temporary folder), and any lens it accepts
//! maps its centre pixel without a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("lens.toml");
    std::fs::write(&path, data).expect("the input file");
    if let Ok(lens) = visphere::io::lens_file::load_lens(&path) {
        visphere_fuzz::map_centre_and_back(&lens);
    }
});

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Lens files through the real loader (a file in a temporary folder), and any lens it accepts
//! maps its centre pixel without a panic. A small vector map lies beside each input, as
//! `map.exr` and `map.png`, so that a `vector-map` lens file (`path = "map.exr"`) reaches the
//! map readers through the lens loader.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("lens.toml");
    std::fs::write(&path, data).expect("the input file");
    visphere_fuzz::place_small_vector_maps(dir.path());
    if let Ok(lens) = visphere::io::lens_file::load_lens(&path) {
        visphere_fuzz::map_centre_and_back(&lens);
    }
});

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Lens files through the real loader (a file in a temporary folder), and any lens it accepts
//! maps its centre pixel without a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("lens.toml");
    std::fs::write(&path, data).expect("the input file");
    if let Ok(lens) = visphere::io::lens_file::load_lens(&path) {
        let centre = glam::DVec2::new(
            f64::from(lens.width()) / 2.0,
            f64::from(lens.height()) / 2.0,
        );
        if let Some(ray) = lens.pixel_to_direction(centre) {
            let _ = lens.direction_to_pixel(ray);
        }
    }
});

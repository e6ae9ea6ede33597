// SPDX-License-Identifier: MIT OR Apache-2.0
//! Calibration files (Gyroflow, OpenCV FileStorage, Kalibr, Basalt, ROS, camodocal) through the
//! importer, and every camera it accepts written as a lens file (at its own picture size, and
//! scaled to half and to twice it, which may be refused: an odd size halved changes the aspect,
//! a doubled one may pass the pixel limit), read back, and mapping its centre pixel without a
//! panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = std::path::Path::new("fuzz.yaml");
    let Ok(calibration) =
        visphere::io::calibration::parse_calibration(path, text, None, Some((64, 48)))
    else {
        return;
    };
    for (index, camera) in calibration.cameras.iter().enumerate() {
        let name = index.to_string();
        let (width, height) = (camera.lens.width(), camera.lens.height());
        for size in [
            None,
            Some((width.div_ceil(2), height.div_ceil(2))),
            Some((width.saturating_mul(2), height.saturating_mul(2))),
        ] {
            let Ok((file, camera)) =
                visphere::io::calibration::lens_file_of(path, &calibration, Some(&name), size)
            else {
                continue;
            };
            let text = file.to_toml("fuzz").expect("a lens file writes");
            let back: visphere::io::lens_file::LensFile =
                toml::from_str(&text).expect("it reads back");
            let lens = back.resolve(path).expect("and resolves");
            let centre = glam::DVec2::new(
                f64::from(camera.lens.width()) / 2.0,
                f64::from(camera.lens.height()) / 2.0,
            );
            if let Some(ray) = lens.pixel_to_direction(centre) {
                let _ = lens.direction_to_pixel(ray);
            }
        }
    }
});

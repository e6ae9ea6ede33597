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
    for (index, own) in calibration.cameras.iter().enumerate() {
        let name = index.to_string();
        let (width, height) = (own.lens.width(), own.lens.height());
        for size in [
            None,
            Some((width.div_ceil(2), height.div_ceil(2))),
            Some((width.saturating_mul(2), height.saturating_mul(2))),
        ] {
            let Ok((file, _)) =
                visphere::io::calibration::lens_file_of(path, &calibration, Some(&name), size)
            else {
                continue;
            };
            let text = file.to_toml("fuzz").expect("a lens file writes");
            let back: visphere::io::lens_file::LensFile =
                toml::from_str(&text).expect("it reads back");
            let lens = back.resolve(path).expect("and resolves");
            visphere_fuzz::map_centre_and_back(&lens);
        }
    }
});

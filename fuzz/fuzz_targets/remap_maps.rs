// SPDX-License-Identifier: MIT OR Apache-2.0
//! Remap maps read back: the first byte picks OpenCV .npy, ffmpeg PGM or a LUT PNG. The maps are
//! 63 x 47: an odd count of entries, since libFuzzer's 8-bit edge counters wrap at 256 and code
//! run once an entry of a 64 x 48 map (3,072 times) counted as never run (fuzz/coverage.sh).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    use visphere::io::{lut, remap_maps};
    let Some((kind, bytes)) = data.split_first() else {
        return;
    };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let _ = match kind % 3 {
        0 => {
            let path = dir.path().join("map.npy");
            std::fs::write(&path, bytes).expect("the input file");
            remap_maps::read_opencv_npy(&path, 63, 47).map(|_| ())
        }
        1 => {
            let path = dir.path().join("map.pgm");
            let half = bytes.len() / 2;
            std::fs::write(dir.path().join("map_x.pgm"), &bytes[..half]).expect("x");
            std::fs::write(dir.path().join("map_y.pgm"), &bytes[half..]).expect("y");
            remap_maps::read_ffmpeg_pgm(&path, 63, 47).map(|_| ())
        }
        _ => {
            let path = dir.path().join("lut.png");
            std::fs::write(&path, bytes).expect("the input file");
            lut::read_lut(&path, (63, 47), lut::VOrigin::Bottom).map(|_| ())
        }
    };
});

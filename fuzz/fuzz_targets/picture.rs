// SPDX-License-Identifier: MIT OR Apache-2.0
//! Pictures: the first byte picks JPEG, PNG, TIFF or EXR, the rest is the file.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((kind, bytes)) = data.split_first() else {
        return;
    };
    let name = ["in.jpg", "in.png", "in.tif", "in.exr"][usize::from(*kind) % 4];
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).expect("the input file");
    let _ = visphere::io::picture::read_picture(&path);
});

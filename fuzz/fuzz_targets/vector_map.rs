// SPDX-License-Identifier: MIT OR Apache-2.0
//! Vector maps: the first byte picks EXR or PNG, the rest is the file.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((kind, bytes)) = data.split_first() else {
        return;
    };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir
        .path()
        .join(if kind % 2 == 0 { "map.exr" } else { "map.png" });
    std::fs::write(&path, bytes).expect("the input file");
    let _ = visphere::io::vector_map::read_vector_map(&path);
});

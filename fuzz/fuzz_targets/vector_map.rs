// SPDX-License-Identifier: MIT OR Apache-2.0
//! Vector maps: the first byte picks EXR or PNG, the rest is the file. A map that reads becomes a
//! vector-map lens (or is refused as one with no valid texel), which maps its centre pixel to a
//! ray and back without a panic: the lens's inverse lookup runs on whatever texels the file holds.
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
    let Ok(map) = visphere::io::vector_map::read_vector_map(&path) else {
        return;
    };
    let Ok(lens) = visphere::lens::VectorMapLens::new(map) else {
        return;
    };
    visphere_fuzz::map_centre_and_back(&visphere::lens::Lens::VectorMap(lens));
});

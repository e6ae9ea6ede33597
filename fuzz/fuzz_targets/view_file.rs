// SPDX-License-Identifier: MIT OR Apache-2.0
//! View files through the real loader, with a pose file beside them for `face_marker` and a
//! small vector map (`map.exr`, `map.png`) for `lens = "map.exr"`.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("a temporary folder");
    std::fs::write(
        dir.path().join("poses.json"),
        r#"{"quads": [{"id": "m", "status": "ok", "rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation": [0,0,1]}]}"#,
    )
    .expect("the pose file");
    visphere_fuzz::place_small_vector_maps(dir.path());
    let path = dir.path().join("view.toml");
    std::fs::write(&path, data).expect("the input file");
    if let Ok(view) = visphere::io::view_file::load_view(&path) {
        let _ = view.input_ray(glam::DVec2::new(0.0, 0.0));
    }
});

// SPDX-License-Identifier: MIT OR Apache-2.0
//! What the fuzz targets share.

/// Maps `lens`'s centre pixel to its ray and the ray back to a pixel: neither may panic, whatever
/// lens a file gave (the targets check that, not the values).
pub fn map_centre_and_back(lens: &visphere::lens::Lens) {
    let centre = glam::DVec2::new(
        f64::from(lens.width()) / 2.0,
        f64::from(lens.height()) / 2.0,
    );
    if let Some(ray) = lens.pixel_to_direction(centre) {
        let _ = lens.direction_to_pixel(ray);
    }
}

/// The bytes of a 7 x 5 vector map of a 200-degree universal fisheye, as EXR and as PNG,
/// baked on the CPU once a process.
fn small_vector_maps() -> &'static (Vec<u8>, Vec<u8>) {
    static MAPS: std::sync::OnceLock<(Vec<u8>, Vec<u8>)> = std::sync::OnceLock::new();
    MAPS.get_or_init(|| {
        use visphere::io::atomic::Overwrite;
        use visphere::io::vector_map::{MapPrecision, write_vector_map};
        use visphere::lens::{FovAxis, Lens, UniversalLens};
        let lens = Lens::Universal(
            UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 7, 5).expect("the lens"),
        );
        let map = visphere::cpu::bake::bake(&lens).expect("the map");
        let dir = tempfile::tempdir().expect("a temporary folder");
        let bytes = |name: &str| {
            let path = dir.path().join(name);
            write_vector_map(&path, &map, MapPrecision::F32, "fuzz", Overwrite::Refuse)
                .expect("the map file");
            std::fs::read(&path).expect("the map file's bytes")
        };
        (bytes("map.exr"), bytes("map.png"))
    })
}

/// Writes [`small_vector_maps`] into `dir` as `map.exr` and `map.png`.
pub fn place_small_vector_maps(dir: &std::path::Path) {
    let (exr, png) = small_vector_maps();
    std::fs::write(dir.join("map.exr"), exr).expect("map.exr");
    std::fs::write(dir.join("map.png"), png).expect("map.png");
}

/// The lens the real loader makes of lens-file bytes `data`, written as `lens.toml` into a
/// temporary folder with [`place_small_vector_maps`] beside it (a `vector-map` lens file's
/// `path = "map.exr"` reaches the map readers).
pub fn load_lens_bytes(data: &[u8]) -> visphere::Result<visphere::lens::Lens> {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("lens.toml");
    std::fs::write(&path, data).expect("the input file");
    place_small_vector_maps(dir.path());
    visphere::io::lens_file::load_lens(&path)
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The reprojection map of a real 4K fisheye, a KB4 lens (RunCam 2 4K Wide, its Gyroflow
//! profile), into a 3840x2160 rectilinear view 100 degrees across, on the CPU path (once per
//! batch): the f64 spec and the engine's `--device cpu` map; then the `--device cpu` map of a
//! lens of every other model at the same size into the same view, and of the KB4 lens's own
//! vector map (a measured lens). Prints one JSON object per line;
//! `benches/kb4_vs_opencv.py` runs it beside `cv2.fisheye.initUndistortRectifyMap`. With
//! `--write-map PATH` it also writes the engine's map as .npy.

mod support;

use std::path::Path;

use support::median_ms;
use visphere::engine::{DeviceChoice, Engine};
use visphere::io::calibration::{lens_file_of, read_calibration};
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::view::{Projection, View};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs = support::runs();
    let profile = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/calibrations/gyroflow/RunCam_2_4k_Wide_3840x2160.json");
    let calibration = read_calibration(&profile, None, None).expect("profile");
    let (_, camera) = lens_file_of(&profile, &calibration, None, None).expect("camera");
    let lens = Lens::Calibrated(camera.lens);
    let pinhole =
        UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 3840, 2160).expect("view");
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 0.0, 0.0, 0.0);
    let spec_ms = median_ms(runs.min(3), || {
        std::hint::black_box(visphere::cpu::reproject::reproject_map(&lens, &view));
    });
    println!("{{\"bench\": \"kb4_map_spec\", \"ms\": {spec_ms:.3}}}");
    let engine = Engine::open(DeviceChoice::Cpu).expect("engine");
    let map_ms = median_ms(runs, || {
        std::hint::black_box(engine.reprojection_map(&lens, &view).expect("map"));
    });
    println!("{{\"bench\": \"kb4_map_cpu\", \"ms\": {map_ms:.3}}}");
    let map = engine.reprojection_map(&lens, &view).expect("map");
    eprintln!("map computed on: {}", map.on.device_name());
    // Every model at 3840x2160 (parameters of tests/common's lenses, focal lengths for 4K).
    let size = "width = 3840\nheight = 2160\nfx = 1150.0\nfy = 1149.0\ncx = 1921.3\ncy = 1078.9\n";
    for (name, extra) in [
        ("universal", "model = \"universal\"\nk = 0.0\n"),
        (
            "opencv",
            "model = \"opencv\"\nfx = 2100.0\nfy = 2098.0\ndistortion = [-0.28, 0.071, 1.2e-4, -2.3e-4, -0.0081]\n",
        ),
        (
            "mei",
            "model = \"mei\"\nfx = 2300.0\nfy = 2298.0\nxi = 1.2\ndistortion = [-0.21, 0.043, 2e-4, -3e-4]\n",
        ),
        ("ucm", "model = \"ucm\"\nalpha = 0.62\n"),
        ("eucm", "model = \"eucm\"\nalpha = 0.63\nbeta = 1.04\n"),
        (
            "double-sphere",
            "model = \"double-sphere\"\nxi = -0.24\nalpha = 0.567\n",
        ),
        ("fov", "model = \"fov\"\nw = 0.93\n"),
    ] {
        // A key given twice (fx, fy for the pinholes) keeps its last value: the model's own.
        let mut table: toml::Table = toml::from_str(size).expect("size");
        table.extend(toml::from_str::<toml::Table>(extra).expect("model"));
        let file: visphere::io::lens_file::LensFile = table.try_into().expect("lens file");
        let other = file.resolve(Path::new(name)).expect("lens");
        let ms = median_ms(runs.min(5), || {
            std::hint::black_box(engine.reprojection_map(&other, &view).expect("map"));
        });
        println!("{{\"bench\": \"map_{name}\", \"ms\": {ms:.3}}}");
    }
    // The KB4 lens as a measured lens would come: its vector map (the CPU's bake, f32 texels),
    // inverted by the map's own search (`lens::vector_map`), into the same view.
    let baked = visphere::cpu::bake::bake(&lens).expect("bake");
    // The lens and its direction index, made at its first inverse (once per lens).
    let mut index_ms: Vec<f64> = (0..runs.min(3))
        .map(|_| {
            let fresh = visphere::lens::VectorMapLens::new(baked.clone()).expect("map lens");
            let start = std::time::Instant::now();
            std::hint::black_box(fresh.direction_to_pixel(glam::DVec3::Z));
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    index_ms.sort_by(f64::total_cmp);
    let index_ms = index_ms[index_ms.len() / 2];
    println!("{{\"bench\": \"vector-map_index\", \"ms\": {index_ms:.3}}}");
    let map_lens = Lens::VectorMap(visphere::lens::VectorMapLens::new(baked).expect("map lens"));
    let ms = median_ms(runs.min(3), || {
        std::hint::black_box(engine.reprojection_map(&map_lens, &view).expect("map"));
    });
    println!("{{\"bench\": \"map_vector-map\", \"ms\": {ms:.3}}}");
    // A view of the whole sphere, 3840x1920 equirectangular, through the lens and through its
    // map: most of its rays miss the lens (the vector map's inverse refuses those at its index).
    let panorama = View::from_yaw_pitch_roll(
        Projection::Equirectangular {
            width: 3840,
            height: 1920,
        },
        0.0,
        0.0,
        0.0,
    );
    for (name, through) in [("kb4", &lens), ("vector-map", &map_lens)] {
        let ms = median_ms(runs.min(3), || {
            std::hint::black_box(engine.reprojection_map(through, &panorama).expect("map"));
        });
        println!("{{\"bench\": \"panorama_{name}\", \"ms\": {ms:.3}}}");
    }
    if let Some(i) = args.iter().position(|a| a == "--write-map") {
        visphere::io::remap_maps::write_opencv_npy(
            Path::new(&args[i + 1]),
            &map.value,
            visphere::io::atomic::Overwrite::Allow,
        )
        .expect("write map");
    }
}

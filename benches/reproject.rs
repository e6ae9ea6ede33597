// SPDX-License-Identifier: MIT OR Apache-2.0
//! Reprojecting one 3840x2160 RGBA8 fisheye frame (equidistant, 200 degrees across) into a
//! 3840x2160 rectilinear view (100 degrees across), in memory, upload to download: the map once,
//! then per frame the GPU remap (buffers reused) and the CPU remap, bilinear and Lanczos-3. Prints
//! one JSON object per line; `benches/reproject_vs_opencv.py` runs it beside cv2.remap. With
//! `--write-map PATH` it also writes the map as .npy for OpenCV.

mod support;

use support::median_ms;
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::picture::PackedImage;
use visphere::sampling::{Background, Filter};
use visphere::view::{Projection, View};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs = support::runs();
    let fisheye =
        UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 3840, 2160).expect("lens");
    let pinhole =
        UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 3840, 2160).expect("view");
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 0.0, 0.0, 0.0);
    let frame = image::RgbaImage::from_fn(3840, 2160, |x, y| {
        let wave = |a: f64, b: f64| {
            (127.5
                + 100.0
                    * (std::f64::consts::TAU * (a * f64::from(x) + b * f64::from(y)) / 3840.0)
                        .sin()) as u8
        };
        image::Rgba([wave(9.0, 4.0), wave(-5.0, 11.0), wave(13.0, -6.0), 255])
    });
    let source = PackedImage::from_rgba(&frame);
    let cpu_map_ms = median_ms(runs.min(3), || {
        std::hint::black_box(visphere::cpu::reproject::reproject_map(
            &Lens::Universal(fisheye),
            &view,
        ));
    });
    println!("{{\"bench\": \"cpu_map\", \"ms\": {cpu_map_ms:.3}}}");
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    if let Some(i) = args.iter().position(|a| a == "--write-map") {
        visphere::io::remap_maps::write_opencv_npy(
            std::path::Path::new(&args[i + 1]),
            &map,
            visphere::io::atomic::Overwrite::Allow,
        )
        .expect("write map");
    }
    match visphere::gpu::GpuContext::new() {
        Ok(gpu) => {
            eprintln!("adapter: {}", gpu.adapter_summary());
            let ms = median_ms(runs, || {
                std::hint::black_box(
                    visphere::gpu::reproject::reproject_map(&gpu, fisheye, &view).expect("map"),
                );
            });
            println!("{{\"bench\": \"gpu_map\", \"ms\": {ms:.3}}}");
            let remapper =
                visphere::gpu::remap::GpuRemapper::new(&gpu, &map, Background::default())
                    .expect("remapper");
            for (name, filter) in [
                ("bilinear", Filter::Bilinear),
                ("lanczos3", Filter::Lanczos3),
            ] {
                let ms = median_ms(runs, || {
                    std::hint::black_box(remapper.remap(&source, filter).expect("remap"));
                });
                println!("{{\"bench\": \"gpu_remap_{name}\", \"ms\": {ms:.3}}}");
            }
        }
        Err(error) => eprintln!("no GPU: {error}"),
    }
    for (name, filter) in [
        ("bilinear", Filter::Bilinear),
        ("lanczos3", Filter::Lanczos3),
    ] {
        let ms = median_ms(runs.min(3), || {
            std::hint::black_box(visphere::fast::remap::remap(
                &source,
                &map,
                filter,
                Background::default(),
            ));
        });
        println!("{{\"bench\": \"cpu_remap_{name}\", \"ms\": {ms:.3}}}");
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Baking a 3840x2160 f32 perspective vector map: GPU kernel only, GPU end to end (allocate,
//! dispatch, read back), CPU, and writing the EXR. Prints one JSON object per line; run through
//! `benches/bake_vs_opencv.py` to get the table beside OpenCV.
//!
//! `cargo bench --bench bake` (add `-- --quick` for fewer repetitions).

mod support;

use support::median_ms;

use visphere::gpu::GpuContext;
use visphere::gpu::bake::GpuBake;
use visphere::io::vector_map::{MapPrecision, write_vector_map};
use visphere::lens::{FovAxis, Lens, UniversalLens};

fn report(name: &str, ms: f64) {
    println!("{{\"bench\": \"{name}\", \"ms\": {ms:.3}, \"width\": 3840, \"height\": 2160}}");
}

fn main() {
    let runs = support::runs();
    let lens = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 3840, 2160).expect("lens");
    let any_lens = Lens::Universal(lens);
    match GpuContext::new() {
        Ok(gpu) => {
            eprintln!("adapter: {}", gpu.adapter_summary());
            let prepared = GpuBake::new(&gpu, lens).expect("gpu bake");
            report(
                "gpu_kernel_only",
                median_ms(runs, || prepared.run_kernel_only().expect("kernel")),
            );
            report(
                "gpu_end_to_end_prepared",
                median_ms(runs, || {
                    std::hint::black_box(prepared.run().expect("bake"));
                }),
            );
            let mut reused = prepared.run().expect("bake");
            report(
                "gpu_end_to_end_reused_output",
                median_ms(runs, || prepared.run_into(&mut reused).expect("bake")),
            );
            report(
                "gpu_end_to_end",
                median_ms(runs, || {
                    std::hint::black_box(visphere::gpu::bake::bake(&gpu, lens).expect("bake"));
                }),
            );
        }
        Err(error) => eprintln!("no GPU: {error}"),
    }
    report(
        "cpu_end_to_end",
        median_ms(runs, || {
            std::hint::black_box(visphere::cpu::bake::bake(&any_lens).expect("bake"));
        }),
    );
    let map = visphere::cpu::bake::bake(&any_lens).expect("bake");
    let dir = std::env::temp_dir().join(format!("visphere-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let exr = dir.join("map.exr");
    report(
        "exr_write_f32",
        median_ms(runs, || {
            write_vector_map(
                &exr,
                &map,
                MapPrecision::F32,
                "bench",
                visphere::io::atomic::Overwrite::Allow,
            )
            .expect("exr")
        }),
    );
    let half = dir.join("map-half.exr");
    report(
        "exr_write_f16",
        median_ms(runs, || {
            write_vector_map(
                &half,
                &map,
                MapPrecision::F16,
                "bench",
                visphere::io::atomic::Overwrite::Allow,
            )
            .expect("exr")
        }),
    );
    let png = dir.join("map.png");
    report(
        "png16_write",
        median_ms(runs.min(3), || {
            write_vector_map(
                &png,
                &map,
                MapPrecision::F32,
                "bench",
                visphere::io::atomic::Overwrite::Allow,
            )
            .expect("png")
        }),
    );
    let _ = std::fs::remove_dir_all(&dir);
}

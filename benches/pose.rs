// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker pose speed: the paper's closed form and the refined solver on one core, per pose (and
//! the refined solver through the camera's vector map, as a measured lens comes), and
//! batches of 1,000,000 quads on the GPU kernel (end to end: pack, upload, dispatch, read back,
//! decode) against the closed form on one core. Synthetic 10-cm markers at 0.3-2 m seen by a
//! 90-degree 1280x720 pinhole camera, 0.5 px of corner noise. Prints one JSON object per line;
//! `benches/pose_vs_opencv.py` runs it beside OpenCV.
//!
//! `cargo bench --bench pose` (add `-- --quick` for 100,000 instead of 1,000,000 GPU quads;
//! `-- --per-pose [--method closed-form|refined]` for the per-pose figures alone, one pass over
//! the markers each: the run to count instructions a pose with `valgrind --tool=callgrind`, a
//! figure this shared machine does not blur, as the README's pose section does).

use std::time::Instant;

use glam::DVec2;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::Normal;
use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::pose::batch::BatchPose;
use visphere::pose::{MarkerSize, PoseMethod, solve};

#[path = "support/markers.rs"]
mod markers;

fn random_quads(lens: &Lens, size: MarkerSize, count: usize, seed: u64) -> Vec<[DVec2; 4]> {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.5).unwrap();
    let mut quads = Vec::with_capacity(count);
    while quads.len() < count {
        if let Some(quad) =
            markers::random_marker(&mut rng, lens, size, (100.0..1180.0, 100.0..620.0), &noise)
        {
            quads.push(quad);
        }
    }
    quads
}

fn report(name: &str, value: f64, unit: &str, count: usize) {
    println!(
        "{{\"bench\": \"{name}\", \"value\": {value:.6}, \"unit\": \"{unit}\", \"count\": {count}}}"
    );
}

/// Best-of-3 wall time, seconds, of `f`.
fn best_of_3(f: impl FnMut()) -> f64 {
    best_of(3, f)
}

/// The best wall time of `passes` runs of `f`, seconds.
fn best_of(passes: usize, mut f: impl FnMut()) -> f64 {
    (0..passes)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let per_pose_only = std::env::args().any(|a| a == "--per-pose");
    // `--method closed-form` or `--method refined`: that method's per-pose figure alone.
    let args: Vec<String> = std::env::args().collect();
    let only = args
        .iter()
        .position(|a| a == "--method")
        .and_then(|i| args.get(i + 1))
        .cloned();
    let universal =
        UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, 1280, 720).expect("lens");
    let lens = Lens::Universal(universal);
    let size = MarkerSize::square(0.1);
    let sample = random_quads(&lens, size, 20_000, 1);
    for (name, flag, method) in [
        (
            "closed_form_per_pose",
            "closed-form",
            PoseMethod::ClosedForm,
        ),
        ("refined_per_pose", "refined", PoseMethod::Refined),
    ] {
        if only.as_deref().is_some_and(|o| o != flag) {
            continue;
        }
        let passes = if per_pose_only { 1 } else { 3 };
        let seconds = best_of(passes, || {
            for quad in &sample {
                // Each result stays where `solve` writes it (converting it to an `Option` would
                // copy its 470 bytes).
                let estimate = solve(&lens, quad, size, method);
                std::hint::black_box(&estimate);
            }
        });
        report(
            name,
            seconds / sample.len() as f64 * 1e6,
            "us",
            sample.len(),
        );
    }
    if per_pose_only {
        return;
    }
    // The refinement's work a marker: LM iterations of the best solution, on average.
    let iterations: usize = sample
        .iter()
        .filter_map(|quad| solve(&lens, quad, size, PoseMethod::Refined).ok())
        .map(|e| e.iterations)
        .sum();
    report(
        "refined_mean_iterations_of_the_best",
        iterations as f64 / sample.len() as f64,
        "iterations",
        sample.len(),
    );
    // The same camera as a measured lens comes, its vector map (1280x720 texels, the CPU's
    // bake): the inverse a Gauss–Newton search of the map, its Jacobian from the map's own.
    let map_lens = Lens::VectorMap(
        visphere::lens::VectorMapLens::new(visphere::cpu::bake::bake(&lens).expect("bake"))
            .expect("map lens"),
    );
    let through_map = &sample[..2_000];
    let seconds = best_of_3(|| {
        for quad in through_map {
            std::hint::black_box(&solve(&map_lens, quad, size, PoseMethod::Refined));
        }
    });
    report(
        "refined_per_pose_vector_map",
        seconds / through_map.len() as f64 * 1e6,
        "us",
        through_map.len(),
    );
    let batch = random_quads(&lens, size, if quick { 100_000 } else { 1_000_000 }, 2);
    // The batch results are collected, as the GPU path returns them.
    let start = Instant::now();
    let results: Vec<_> = batch
        .iter()
        .map(|quad| solve(&lens, quad, size, PoseMethod::ClosedForm).map(|e| BatchPose::from(&e)))
        .collect();
    std::hint::black_box(results);
    report(
        "cpu_closed_form_batch_one_core",
        start.elapsed().as_secs_f64(),
        "s",
        batch.len(),
    );
    let start = Instant::now();
    std::hint::black_box(visphere::cpu::pose::pose(
        &lens,
        &batch,
        size,
        PoseMethod::Refined,
    ));
    report(
        "cpu_refined_batch_all_cores",
        start.elapsed().as_secs_f64(),
        "s",
        batch.len(),
    );
    match visphere::gpu::GpuContext::new() {
        Ok(gpu) => {
            eprintln!("adapter: {}", gpu.adapter_summary());
            for (name, method) in [
                ("gpu_closed_form_batch_end_to_end", PoseMethod::ClosedForm),
                ("gpu_refined_batch_end_to_end", PoseMethod::Refined),
            ] {
                // Warm-up: lavapipe compiles the kernel at its first dispatch.
                let _ = visphere::gpu::pose::pose(&gpu, universal, &batch[..1024], size, method);
                let seconds = best_of_3(|| {
                    std::hint::black_box(
                        visphere::gpu::pose::pose(&gpu, universal, &batch, size, method)
                            .expect("gpu pose"),
                    );
                });
                report(name, seconds, "s", batch.len());
            }
        }
        Err(error) => eprintln!("no GPU: {error}"),
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Rectifying a 3840x2160 RGBA8 picture into a 3840x2160 output by a quad's homography: GPU
//! (upload, dispatch, read back) and CPU, per interpolation. Prints one JSON object per line;
//! `benches/rectify_vs_opencv.py` runs it beside cv2.warpPerspective.
//!
//! `cargo bench --bench warp` (add `-- --quick` for fewer repetitions).

mod support;

use support::median_ms;

use glam::DVec2;
use visphere::picture::PackedImage;
use visphere::quad::quad_to_rectangle;
use visphere::sampling::{Background, Filter};

const W: u32 = 3840;
const H: u32 = 2160;
/// The quad rectified, shared with benches/rectify_vs_opencv.py.
const QUAD: [[f64; 2]; 4] = [
    [700.0, 420.0],
    [3300.0, 260.0],
    [3500.0, 1900.0],
    [450.0, 1700.0],
];

fn main() {
    let runs = support::runs();
    let picture = image::RgbaImage::from_fn(W, H, |x, y| {
        let (u, v) = (f64::from(x) / f64::from(W), f64::from(y) / f64::from(H));
        let wave = |a: f64, b: f64| {
            (127.5 + 100.0 * (std::f64::consts::TAU * (a * u + b * v)).sin()) as u8
        };
        image::Rgba([wave(7.0, 3.0), wave(-4.0, 9.0), wave(11.0, -5.0), 255])
    });
    let source = PackedImage::from_rgba(&picture);
    let corners = QUAD.map(DVec2::from);
    let principal = DVec2::new((f64::from(W) - 1.0) / 2.0, (f64::from(H) - 1.0) / 2.0);
    let sampling = quad_to_rectangle(&corners, principal, f64::from(W), f64::from(H)).inverse();
    let filters = [
        ("bilinear", Filter::Bilinear),
        ("bicubic", Filter::Bicubic),
        ("lanczos3", Filter::Lanczos3),
    ];
    match visphere::gpu::GpuContext::new() {
        Ok(gpu) => {
            eprintln!("adapter: {}", gpu.adapter_summary());
            let warper = visphere::gpu::warp::GpuWarper::new(&gpu, (W, H), (W, H)).expect("warper");
            for (name, filter) in filters {
                let ms = median_ms(runs, || {
                    std::hint::black_box(
                        warper
                            .warp(&source, &sampling, filter, Background::default())
                            .expect("warp"),
                    );
                });
                println!("{{\"bench\": \"gpu_{name}\", \"ms\": {ms:.3}}}");
            }
            let ms = median_ms(runs, || {
                std::hint::black_box(
                    visphere::gpu::warp::warp(
                        &gpu,
                        &source,
                        &sampling,
                        W,
                        H,
                        Filter::Bilinear,
                        Background::default(),
                    )
                    .expect("warp"),
                );
            });
            println!("{{\"bench\": \"gpu_bilinear_first_call\", \"ms\": {ms:.3}}}");
        }
        Err(error) => eprintln!("no GPU: {error}"),
    }
    for (name, filter) in filters {
        let ms = median_ms(runs.min(3), || {
            std::hint::black_box(visphere::fast::warp::warp(
                &source,
                &sampling,
                W,
                H,
                filter,
                Background::default(),
            ));
        });
        println!("{{\"bench\": \"cpu_{name}\", \"ms\": {ms:.3}}}");
    }
}

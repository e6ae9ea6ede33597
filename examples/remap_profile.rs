// SPDX-License-Identifier: MIT OR Apache-2.0
//! Thirty GPU remaps of one 3840x2160 RGBA8 frame (200-degree fisheye into a 100-degree
//! rectilinear view, the reprojection benchmark's job), to profile where the time goes:
//!
//! ```sh
//! cargo build --release --example remap_profile
//! perf record -D 3000 target/release/examples/remap_profile [lanczos]
//! perf report --no-children --sort dso
//! ```
//!
//! (`-D 3000` skips the map, the adapter's start and the first dispatch's shader compile.)

use visphere::lens::{FovAxis, Lens, UniversalLens};
use visphere::picture::PackedImage;
use visphere::sampling::{Background, Filter};
use visphere::view::{Projection, View};

fn main() -> Result<(), visphere::Error> {
    let fisheye = UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 3840, 2160)?;
    let pinhole = UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 3840, 2160)?;
    let view = View::from_yaw_pitch_roll(Projection::Universal(pinhole), 0.0, 0.0, 0.0);
    let frame = image::RgbaImage::from_fn(3840, 2160, |x, y| {
        image::Rgba([(x % 251) as u8, (y % 241) as u8, ((x + y) % 239) as u8, 255])
    });
    let source = PackedImage::from_rgba(&frame);
    let map = visphere::cpu::reproject::reproject_map(&Lens::Universal(fisheye), &view);
    let gpu = visphere::gpu::GpuContext::new()?;
    eprintln!("adapter: {}", gpu.adapter_summary());
    let remapper = visphere::gpu::remap::GpuRemapper::new(&gpu, &map, Background::default())?;
    let filter = if std::env::args().any(|a| a == "lanczos") {
        Filter::Lanczos3
    } else {
        Filter::Bilinear
    };
    remapper.remap(&source, filter)?;
    let start = std::time::Instant::now();
    for _ in 0..30 {
        std::hint::black_box(remapper.remap(&source, filter)?);
    }
    eprintln!("{:?} per remap ({filter:?})", start.elapsed() / 30);
    Ok(())
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! JPEG codecs on one 3840x2160 frame, the batch's per-picture cost outside the sampling:
//! visphere's reader (libjpeg-turbo's decoder through `mozjpeg`, straight into packed RGBA8),
//! its encoder (libjpeg-turbo's code through `mozjpeg`, quality 90, 4:2:0) in memory and as the
//! batch writes a file (a temporary file, `fsync`ed, moved into place, its folder `fsync`ed), and
//! the `image` crate's own encoder at the same quality for comparison. Prints one JSON object per
//! line; `benches/reproject_vs_opencv.py` runs it beside cv2.imread, cv2.imencode and
//! cv2.imwrite on the same file.
//!
//! `cargo bench --bench codec [-- --quick] [-- --input FRAME.jpg]` (a built-in frame otherwise).

mod support;

use std::path::PathBuf;

use support::median_ms;

use visphere::io::atomic::JPEG_QUALITY;
use visphere::io::picture::{read_picture, write_picture_at_depth};
use visphere::picture::PackedImage;
use visphere::picture::Picture;

const W: u32 = 3840;
const H: u32 = 2160;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if !visphere::fast::jpeg_codec_has_simd() {
        eprintln!(
            "warning: this build's libjpeg-turbo has no SIMD code (nasm was missing when it was \
             built): its times are not visphere's; install nasm, then `cargo clean --release -p \
             mozjpeg-sys`"
        );
    }
    let runs = support::runs();
    let dir = tempfile::tempdir().expect("a temporary directory");
    let input = match args.iter().position(|a| a == "--input") {
        Some(i) => PathBuf::from(args.get(i + 1).expect("--input needs a JPEG path")),
        None => {
            let path = dir.path().join("frame.jpg");
            write_picture_at_depth(
                &path,
                &Picture::Rgba8(wave_frame()),
                visphere::io::atomic::Overwrite::Allow,
            )
            .expect("the frame");
            path
        }
    };
    let decoded = read_picture(&input).expect("the input frame");
    let Picture::Rgba8(frame) = &decoded else {
        panic!("{} is not an 8-bit picture", input.display());
    };
    let (width, height) = (frame.width, frame.height);
    let report = |bench: &str, ms: f64| {
        println!(r#"{{"bench": "{bench}", "width": {width}, "height": {height}, "ms": {ms:.2}}}"#);
    };

    report(
        "decode_jpeg",
        median_ms(runs, || {
            std::hint::black_box(read_picture(&input).expect("decode"));
        }),
    );
    let output = dir.path().join("out.jpg");
    report(
        "encode_jpeg_in_memory",
        median_ms(runs, || {
            std::hint::black_box(visphere::io::jpeg::encode_packed(frame).expect("encode"));
        }),
    );
    report(
        "encode_jpeg_visphere",
        median_ms(runs, || {
            let _ = std::fs::remove_file(&output);
            write_picture_at_depth(&output, &decoded, visphere::io::atomic::Overwrite::Allow)
                .expect("encode");
        }),
    );
    let rgb = image::DynamicImage::from(frame.to_rgba()).to_rgb8();
    report(
        "encode_jpeg_image_crate",
        median_ms(runs, || {
            let mut bytes = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, JPEG_QUALITY)
                .encode_image(&rgb)
                .expect("encode");
            std::fs::write(&output, bytes).expect("write");
        }),
    );
}

/// A smooth colour pattern, the same formula as the Python driver's frames.
fn wave_frame() -> PackedImage {
    let picture = image::RgbaImage::from_fn(W, H, |x, y| {
        let wave = |a: f64, b: f64| {
            let phase = std::f64::consts::TAU * (a * f64::from(x) + b * f64::from(y)) / 3840.0;
            (127.5 + 100.0 * phase.sin()) as u8
        };
        image::Rgba([wave(9.0, 4.0), wave(-5.0, 11.0), wave(13.0, -6.0), 255])
    });
    PackedImage::from_rgba(&picture)
}

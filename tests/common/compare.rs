// SPDX-License-Identifier: MIT OR Apache-2.0
//! Picture comparison with tolerances as data: how far a channel may differ (in 8-bit steps) and
//! what share of pixels may differ by more. On failure the actual, expected and difference
//! pictures are written under `target/test-failures/<name>/` and the panic names them.
#![allow(dead_code, reason = "each test binary uses a different subset")]

use std::path::PathBuf;

use visphere::picture::{PackedImage, lsb_difference};

/// How close two 8-bit pictures must be.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tolerance {
    /// Largest channel difference a pixel may have and still count as equal.
    pub(crate) max_lsb: u8,
    /// Share of pixels (0..1) allowed beyond `max_lsb`.
    pub(crate) max_share_beyond: f64,
}

/// How two pictures differ.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Difference {
    /// Largest channel difference of any pixel.
    pub(crate) worst_lsb: u8,
    /// Pixels beyond the tolerance's `max_lsb`.
    pub(crate) beyond: usize,
    /// Pixels compared.
    pub(crate) pixels: usize,
}

/// Compares `actual` with `expected` (same size) under `tolerance`; on failure writes both and
/// their difference (each pixel's worst channel difference x 16, grey) and panics.
#[track_caller]
pub(crate) fn assert_pictures_close(
    name: &str,
    actual: &PackedImage,
    expected: &PackedImage,
    tolerance: Tolerance,
) -> Difference {
    assert_eq!(
        (actual.width, actual.height),
        (expected.width, expected.height),
        "{name}: sizes differ"
    );
    let mut difference = Difference {
        worst_lsb: 0,
        beyond: 0,
        pixels: actual.pixels.len(),
    };
    for (&a, &e) in actual.pixels.iter().zip(&expected.pixels) {
        let d = lsb_difference(a, e);
        difference.worst_lsb = difference.worst_lsb.max(d);
        difference.beyond += usize::from(d > tolerance.max_lsb);
    }
    let share = difference.beyond as f64 / difference.pixels.max(1) as f64;
    eprintln!(
        "{name}: worst {} LSB, {} of {} pixels beyond {} LSB",
        difference.worst_lsb, difference.beyond, difference.pixels, tolerance.max_lsb
    );
    if share > tolerance.max_share_beyond {
        let dir = write_failure(name, actual, expected);
        panic!(
            "{name}: {:.4} % of pixels beyond {} LSB (allowed {:.4} %), worst {} LSB; pictures in {}",
            share * 100.0,
            tolerance.max_lsb,
            tolerance.max_share_beyond * 100.0,
            difference.worst_lsb,
            dir.display()
        );
    }
    difference
}

fn write_failure(name: &str, actual: &PackedImage, expected: &PackedImage) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join("test-failures")
        .join(name);
    std::fs::create_dir_all(&dir).expect("create the failure folder");
    let diff = PackedImage {
        width: actual.width,
        height: actual.height,
        pixels: actual
            .pixels
            .iter()
            .zip(&expected.pixels)
            .map(|(&a, &e)| {
                let v = lsb_difference(a, e).saturating_mul(16);
                u32::from_le_bytes([v, v, v, 255])
            })
            .collect(),
    };
    for (file, picture) in [
        ("actual.png", actual),
        ("expected.png", expected),
        ("difference.png", &diff),
    ] {
        picture
            .to_rgba()
            .save(dir.join(file))
            .expect("write a failure picture");
    }
    dir
}

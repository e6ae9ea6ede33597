// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere compare`, the real binary: its figures against OpenCV's `cv2.PSNR` and
//! scikit-image's SSIM on the fixture pictures (`tests/fixtures/compare/make_fixture.py` made
//! them and `expected.json`), its exit codes and its difference picture.

mod common;

use std::path::Path;

use common::cli::visphere;

fn fixture() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/compare")
}

fn report(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

#[test]
fn figures_match_opencv_and_scikit_image() {
    let dir = fixture();
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).unwrap()).unwrap();
    for pair in expected["pairs"].as_array().unwrap() {
        let (a, b) = (pair["a"].as_str().unwrap(), pair["b"].as_str().unwrap());
        let run = visphere(&dir, &["compare", a, b]).success();
        let got = report(&run.stdout());
        for (key, tolerance) in [
            ("psnr_db", 1e-9),
            ("ssim", 1e-9),
            ("max_abs_lsb", 1e-9),
            ("mean_abs_lsb", 1e-9),
        ] {
            let (g, e) = (got[key].as_f64().unwrap(), pair[key].as_f64().unwrap());
            eprintln!("{b}: {key} {g} (reference {e})");
            assert!(
                (g - e).abs() <= tolerance * e.abs().max(1.0),
                "{b} {key}: {g} vs {e}"
            );
        }
    }
}

#[test]
fn exit_codes_follow_the_tolerances_and_the_difference_picture_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for name in ["a.png", "noisy.png"] {
        std::fs::copy(fixture().join(name), d.join(name)).unwrap();
    }
    let same = visphere(
        d,
        &[
            "compare",
            "a.png",
            "a.png",
            "--max-lsb",
            "0",
            "--min-psnr",
            "60",
        ],
    )
    .success();
    let figures = report(&same.stdout());
    assert!(
        figures["psnr_db"].is_null() && figures["pass"] == true,
        "{figures}"
    );
    assert_eq!(figures["ssim"].as_f64(), Some(1.0));
    // 32.7 dB: passes 30, fails 40, each failure one line on stderr.
    visphere(d, &["compare", "noisy.png", "a.png", "--min-psnr", "30"]).success();
    let run = visphere(
        d,
        &[
            "compare",
            "noisy.png",
            "a.png",
            "--min-psnr",
            "40",
            "--max-lsb",
            "2",
            "--max-outliers",
            "0.01",
            "--diff",
            "diff.png",
        ],
    );
    assert_eq!(run.code(), 1, "{}", run.stderr());
    let failed = report(&run.stdout());
    assert_eq!(failed["pass"], false);
    assert_eq!(failed["failed"].as_array().unwrap().len(), 2, "{failed}");
    assert_eq!(run.stderr().lines().count(), 2, "{}", run.stderr());
    let diff = image::open(d.join("diff.png")).unwrap().into_rgba8();
    assert_eq!(diff.dimensions(), (64, 48));
    assert!(diff.pixels().any(|p| p[0] > 0));
    // A difference picture is not replaced without --overwrite; a size mismatch is an error.
    let again = visphere(d, &["compare", "noisy.png", "a.png", "--diff", "diff.png"]);
    assert_eq!(again.code(), 1);
    image::RgbaImage::new(8, 8)
        .save(d.join("small.png"))
        .unwrap();
    let mismatch = visphere(d, &["compare", "small.png", "a.png"]);
    assert_eq!(mismatch.code(), 1);
    assert!(
        mismatch.stderr().contains("differ in size"),
        "{}",
        mismatch.stderr()
    );
    // A mask that keeps nothing but the left column.
    let mut mask = image::RgbaImage::from_pixel(64, 48, image::Rgba([0, 0, 0, 255]));
    for y in 0..48 {
        mask.put_pixel(0, y, image::Rgba([255; 4]));
    }
    mask.save(d.join("mask.png")).unwrap();
    let masked = report(
        &visphere(d, &["compare", "noisy.png", "a.png", "--mask", "mask.png"])
            .success()
            .stdout(),
    );
    assert_eq!(masked["pixels"], 48);
    // That column holds no SSIM window's centre: the reason says so, not the picture's size.
    let run = visphere(
        d,
        &[
            "compare",
            "noisy.png",
            "a.png",
            "--mask",
            "mask.png",
            "--min-ssim",
            "0.5",
        ],
    );
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(
        run.stderr()
            .contains("SSIM needs a window centre inside the mask"),
        "{}",
        run.stderr()
    );
    // A mask that keeps nothing fails whatever the tolerances: nothing was compared (it passed
    // --min-psnr 40 --max-lsb 0, every figure vacuous).
    image::RgbaImage::from_pixel(64, 48, image::Rgba([0, 0, 0, 255]))
        .save(d.join("black.png"))
        .unwrap();
    let run = visphere(
        d,
        &[
            "compare",
            "noisy.png",
            "a.png",
            "--mask",
            "black.png",
            "--min-psnr",
            "40",
            "--max-lsb",
            "0",
        ],
    );
    assert_eq!(run.code(), 1, "{}", run.stderr());
    let nothing = report(&run.stdout());
    assert_eq!(nothing["pixels"], 0);
    assert!(
        run.stderr().contains("the mask selects no pixel"),
        "{}",
        run.stderr()
    );
    // A render gone NaN (a float EXR) against its reference fails whatever the tolerances: it
    // passed --min-psnr 40 --max-lsb 1 --min-ssim 0.9 with every figure NaN or null.
    let float = |value: f32| {
        visphere::picture::Picture::Float(visphere::picture::FloatImage {
            width: 16,
            height: 16,
            pixels: vec![[value; 4]; 256],
            unit_range: false,
        })
    };
    for (name, value) in [("grey.exr", 0.5), ("nan.exr", f32::NAN)] {
        visphere::io::picture::write_picture_at_depth(
            &d.join(name),
            &float(value),
            Default::default(),
        )
        .unwrap();
    }
    let run = visphere(
        d,
        &[
            "compare",
            "nan.exr",
            "grey.exr",
            "--min-psnr",
            "40",
            "--max-lsb",
            "1",
            "--min-ssim",
            "0.9",
        ],
    );
    assert_eq!(run.code(), 1, "{}", run.stderr());
    let nan = report(&run.stdout());
    assert_eq!(
        (nan["non_finite"].as_u64(), nan["outliers"].as_u64()),
        (Some(256), Some(256))
    );
    assert!(
        run.stderr()
            .contains("256 pixels hold NaN or infinite values"),
        "{}",
        run.stderr()
    );
    // Without any tolerance too; and NaN where the reference has NaN agrees.
    assert_eq!(visphere(d, &["compare", "nan.exr", "grey.exr"]).code(), 1);
    visphere(d, &["compare", "nan.exr", "nan.exr", "--max-lsb", "0"]).success();
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere compare A B [--mask M] [--min-psnr DB] [--max-lsb N --max-outliers F] [--min-ssim S]
//! [--diff OUT.png]`: the figures of a rendering test as JSON on stdout, exit code 0 when
//! within every tolerance given, 1 when not (the reasons on stderr, one line each).

use std::path::PathBuf;

use serde::Serialize;
use visphere::compare::{Comparison, compare, difference_picture};
use visphere::io::atomic::{Overwrite, check_output, write_picture};
use visphere::io::picture::read_picture;

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct CompareArgs {
    /// The picture under test.
    a: PathBuf,
    /// The reference picture (same size).
    b: PathBuf,
    /// Compare only where this picture (same size) is white (red channel at least one half).
    #[arg(long)]
    mask: Option<PathBuf>,
    /// Fail below this PSNR, dB.
    #[arg(long)]
    min_psnr: Option<f64>,
    /// A pixel is an outlier when a channel (or alpha) differs by more than this, LSB (default 1
    /// for the report).
    #[arg(long)]
    max_lsb: Option<f64>,
    /// Fail when more than this share of pixels (0..1) are outliers (0 with --max-lsb alone).
    #[arg(long)]
    max_outliers: Option<f64>,
    /// Fail below this SSIM.
    #[arg(long)]
    min_ssim: Option<f64>,
    /// Write a difference picture here (PNG: each pixel's largest difference x 16, grey).
    #[arg(long)]
    diff: Option<PathBuf>,
    /// Replace an existing difference picture.
    #[arg(long)]
    overwrite: bool,
}

#[derive(Serialize)]
struct Report<'a> {
    a: String,
    b: String,
    #[serde(flatten)]
    figures: &'a Comparison,
    pass: bool,
    failed: &'a [String],
}

/// Gain of the difference picture: 1 LSB of an 8-bit picture becomes 16 grey levels.
const DIFF_GAIN: f64 = 16.0;

pub(crate) fn run(args: &CompareArgs) -> anyhow::Result<Exit> {
    for (name, value) in [
        ("--min-psnr", args.min_psnr),
        ("--max-lsb", args.max_lsb),
        ("--max-outliers", args.max_outliers),
        ("--min-ssim", args.min_ssim),
    ] {
        if let Some(v) = value {
            anyhow::ensure!(v.is_finite(), "{name} {v}: must be a finite number");
        }
    }
    // A negative tolerance made every pixel an outlier, an SSIM bound beyond [-1, 1] a test that
    // cannot pass (or fail).
    if let Some(lsb) = args.max_lsb {
        anyhow::ensure!(lsb >= 0.0, "--max-lsb {lsb}: a tolerance of 0 LSB or more");
    }
    if let Some(ssim) = args.min_ssim {
        anyhow::ensure!(
            (-1.0..=1.0).contains(&ssim),
            "--min-ssim {ssim}: SSIM lies from -1 to 1"
        );
    }
    if let Some(share) = args.max_outliers {
        anyhow::ensure!(
            (0.0..=1.0).contains(&share),
            "--max-outliers {share}: a share from 0 to 1"
        );
    }
    let overwrite = Overwrite::from_flag(args.overwrite);
    if let Some(diff) = &args.diff {
        let png = diff
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        anyhow::ensure!(
            png,
            "{}: a difference picture is written as .png (lossless: a JPEG would blur the differences it shows)",
            diff.display()
        );
        let mut inputs = vec![args.a.as_path(), args.b.as_path()];
        inputs.extend(args.mask.as_deref());
        check_output(diff, &inputs, overwrite)?;
    }
    let a = read_picture(&args.a)?;
    let b = read_picture(&args.b)?;
    let mask = args.mask.as_deref().map(read_picture).transpose()?;
    let tolerance = args.max_lsb.unwrap_or(1.0);
    let figures = compare(&a, &b, mask.as_ref(), tolerance)?;
    let mut failed = Vec::new();
    // A mask with no white pixel compares nothing, and every tolerance would pass.
    if figures.pixels == 0 {
        failed.push(
            "the mask selects no pixel (none has red at least one half): nothing was compared"
                .into(),
        );
    }
    if figures.non_finite > 0 {
        failed.push(format!(
            "{} pixels hold NaN or infinite values where the other picture does not hold the same",
            figures.non_finite
        ));
    }
    if let Some(min) = args.min_psnr
        && figures.psnr_db.is_some_and(|db| db < min)
    {
        failed.push(format!(
            "PSNR {:.3} dB is below {min} dB",
            figures.psnr_db.unwrap_or(f64::INFINITY)
        ));
    }
    if args.max_lsb.is_some() || args.max_outliers.is_some() {
        let allowed = args.max_outliers.unwrap_or(0.0);
        if figures.outlier_share > allowed {
            failed.push(format!(
                "{} pixels ({:.4} %) differ by more than {tolerance} LSB; {:.4} % allowed",
                figures.outliers,
                figures.outlier_share * 100.0,
                allowed * 100.0
            ));
        }
    }
    if let Some(min) = args.min_ssim {
        match figures.ssim {
            Some(s) if s < min => failed.push(format!("SSIM {s:.6} is below {min}")),
            None if a.size().0 >= 11 && a.size().1 >= 11 => failed.push(
                "SSIM needs a window centre inside the mask (the mask keeps no pixel 5 or more from the edges)".into(),
            ),
            None => failed.push("SSIM needs pictures of at least 11 x 11 pixels".into()),
            _ => {}
        }
    }
    if let Some(diff) = &args.diff {
        let picture = difference_picture(&a, &b, DIFF_GAIN)?;
        write_picture(
            diff,
            &image::DynamicImage::from(picture.to_rgba()),
            overwrite,
        )?;
    }
    let report = Report {
        a: args.a.display().to_string(),
        b: args.b.display().to_string(),
        figures: &figures,
        pass: failed.is_empty(),
        failed: &failed,
    };
    outln!("{}", serde_json::to_string_pretty(&report)?)?;
    if failed.is_empty() {
        return Ok(Exit::Success);
    }
    for reason in &failed {
        errln!("visphere: compare: {reason}");
    }
    Ok(Exit::Failure)
}

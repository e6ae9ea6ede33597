// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere focal --corners CORNERS.json --image-size WxH`: the focal length a rectangle's
//! corners imply for a rectilinear picture (pose paper §5), with the field of view, the
//! rectangle's aspect ratio and the vanishing points, as JSON.

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;
use visphere::io::corners::read_corner_file;
use visphere::quad::{FocalReport, focal_report, picture_centre};

use super::Exit;
use super::rectify_quad::parse_point;

#[derive(Debug, clap::Args)]
pub(crate) struct FocalArgs {
    /// Corner file (JSON, as for `pose`).
    #[arg(long)]
    corners: PathBuf,
    /// Picture size "WxH" in pixels.
    #[arg(long)]
    image_size: String,
    /// Principal point "X,Y" in pixels (default: the picture's centre).
    #[arg(long)]
    principal_point: Option<String>,
}

#[derive(Serialize)]
struct FocalJson {
    id: String,
    status: String,
    #[serde(flatten)]
    report: FocalReport,
}

#[derive(Serialize)]
struct Output {
    quads: Vec<FocalJson>,
}

pub(crate) fn run(args: &FocalArgs) -> anyhow::Result<Exit> {
    let (w, h) = super::parse_pixel_size(&args.image_size)
        .map_err(|reason| anyhow::anyhow!("--image-size {reason}"))?;
    let principal = args
        .principal_point
        .as_deref()
        .map(parse_point)
        .transpose()
        .context("--principal-point")?;
    if let Some(p) = principal {
        visphere::quad::check_principal_point(p, (w, h))
            .map_err(|e| anyhow::anyhow!("--principal-point: {e}"))?;
    }
    let mut failures = Vec::new();
    let mut entries = Vec::new();
    for quad in read_corner_file(&args.corners)? {
        let report = quad
            .corners
            .clone()
            .and_then(|c| focal_report(&c, (w, h), principal).map_err(|e| e.to_string()));
        match report {
            Ok(report) => {
                if let Some(reason) = &report.focal_undefined {
                    failures.push(format!("{}: {reason}", quad.id));
                }
                entries.push(FocalJson {
                    id: quad.id,
                    status: "ok".into(),
                    report,
                });
            }
            Err(message) => {
                failures.push(format!("{}: {message}", quad.id));
                entries.push(FocalJson {
                    id: quad.id,
                    status: message,
                    report: FocalReport {
                        focal_px: None,
                        focal_undefined: None,
                        fov_deg: None,
                        aspect: None,
                        vanishing_x: None,
                        vanishing_y: None,
                        principal_point: principal
                            .unwrap_or_else(|| picture_centre((w, h)))
                            .to_array(),
                    },
                });
            }
        }
    }
    // Streamed: a corner file of millions of quads made a string of gigabytes.
    super::output::write_stdout_with(|w| {
        serde_json::to_writer_pretty(&mut *w, &Output { quads: entries })?;
        w.write_all(b"\n")
    })?;
    if failures.is_empty() {
        return Ok(Exit::Success);
    }
    eprintln!(
        "visphere: {} no focal length:",
        match failures.len() {
            1 => "1 quad has".to_string(),
            n => format!("{n} quads have"),
        }
    );
    super::batch::list_failures(failures.len(), failures.into_iter());
    Ok(Exit::SomeFailed)
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere focal --corners CORNERS.json --image-size WxH`: the focal length a rectangle's
//! corners imply for a rectilinear picture (pose paper §5), with the field of view, the
//! rectangle's aspect ratio and the vanishing points, as JSON.

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;
use visphere::io::corners::read_corner_file;
use visphere::quad::{
    FieldOfView, check_quad, estimate_focal, implied_aspect, picture_centre, pinhole_field_of_view,
};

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
    focal_px: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    focal_undefined: Option<String>,
    fov_deg: Option<FieldOfView>,
    aspect: Option<f64>,
    vanishing_x: Option<[f64; 2]>,
    vanishing_y: Option<[f64; 2]>,
    principal_point: [f64; 2],
}

#[derive(Serialize)]
struct Output {
    quads: Vec<FocalJson>,
}

fn parse_size(text: &str) -> anyhow::Result<(u32, u32)> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .with_context(|| format!("--image-size {text}: not WxH"))?;
    let (w, h): (u32, u32) = (w.trim().parse()?, h.trim().parse()?);
    anyhow::ensure!(w > 0 && h > 0, "--image-size {text}: must be positive");
    Ok((w, h))
}

pub(crate) fn run(args: &FocalArgs) -> anyhow::Result<Exit> {
    let (w, h) = parse_size(&args.image_size)?;
    let principal = match &args.principal_point {
        Some(text) => parse_point(text).context("--principal-point")?,
        None => picture_centre((w, h)),
    };
    let mut failures = Vec::new();
    let mut entries = Vec::new();
    for quad in read_corner_file(&args.corners)? {
        let checked = quad.corners.clone().and_then(|c| {
            check_quad(&c, Some((w, h)))
                .map(|_| c)
                .map_err(|e| e.to_string())
        });
        let corners = match checked {
            Ok(c) => c,
            Err(message) => {
                failures.push(format!("{}: {message}", quad.id));
                entries.push(FocalJson {
                    id: quad.id,
                    status: message,
                    focal_px: None,
                    focal_undefined: None,
                    fov_deg: None,
                    aspect: None,
                    vanishing_x: None,
                    vanishing_y: None,
                    principal_point: principal.to_array(),
                });
                continue;
            }
        };
        let estimate = estimate_focal(&corners, principal);
        let fov = estimate
            .focal_px
            .ok()
            .map(|f| pinhole_field_of_view(principal, (w, h), f));
        let aspect = implied_aspect(&corners, principal, estimate.focal_px);
        if let Err(reason) = estimate.focal_px {
            failures.push(format!("{}: {reason}", quad.id));
        }
        entries.push(FocalJson {
            id: quad.id,
            status: "ok".into(),
            focal_px: estimate.focal_px.ok(),
            focal_undefined: estimate.focal_px.err().map(|e| e.to_string()),
            fov_deg: fov,
            aspect,
            vanishing_x: estimate.vanishing_x.map(|v| v.to_array()),
            vanishing_y: estimate.vanishing_y.map(|v| v.to_array()),
            principal_point: principal.to_array(),
        });
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&Output { quads: entries })?
    );
    if failures.is_empty() {
        return Ok(Exit::Success);
    }
    eprintln!("visphere: {} quads have no focal length:", failures.len());
    for failure in &failures {
        eprintln!("  {failure}");
    }
    Ok(Exit::SomeFailed)
}

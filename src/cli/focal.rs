// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere focal --corners CORNERS.json --image-size WxH`: the focal length a rectangle's
//! corners imply for a rectilinear picture (pose paper §5), with the field of view, the
//! rectangle's aspect ratio and the vanishing points, as JSON.

use std::path::PathBuf;

use anyhow::Context;
use glam::DVec2;
use serde::Serialize;
use visphere::rectify::{FocalUndefined, affine_aspect, check_quad, estimate_focal, true_aspect};

use super::Exit;
use super::corners::read_quads;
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
struct FovJson {
    horizontal: f64,
    vertical: f64,
    diagonal: f64,
}

#[derive(Serialize)]
struct FocalJson {
    id: String,
    status: String,
    focal_px: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    focal_undefined: Option<String>,
    fov_deg: Option<FovJson>,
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

/// Field of view in degrees across [lo, hi] (picture edges) for a pinhole of focal f centred at c.
fn span_deg(c: f64, lo: f64, hi: f64, f: f64) -> f64 {
    (((c - lo) / f).atan() + ((hi - c) / f).atan()).to_degrees()
}

pub(crate) fn run(args: &FocalArgs) -> anyhow::Result<Exit> {
    let (w, h) = parse_size(&args.image_size)?;
    let principal = match &args.principal_point {
        Some(text) => parse_point(text).context("--principal-point")?,
        None => DVec2::new((f64::from(w) - 1.0) / 2.0, (f64::from(h) - 1.0) / 2.0),
    };
    let mut failures = Vec::new();
    let mut entries = Vec::new();
    for quad in read_quads(&args.corners)? {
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
        let (fw, fh) = (f64::from(w), f64::from(h));
        let fov = estimate.focal_px.ok().map(|f| FovJson {
            horizontal: span_deg(principal.x, -0.5, fw - 0.5, f),
            vertical: span_deg(principal.y, -0.5, fh - 0.5, f),
            diagonal: {
                let c = principal + DVec2::splat(0.5);
                let to_corner = |x: f64, y: f64| (DVec2::new(x, y) - c).length();
                ((to_corner(0.0, 0.0) / f).atan() + (to_corner(fw, fh) / f).atan()).to_degrees()
            },
        });
        let aspect = match estimate.focal_px {
            Ok(f) => true_aspect(&corners, principal, f),
            Err(FocalUndefined::NoPerspective) => Some(affine_aspect(&corners)),
            Err(_) => None,
        };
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

// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere pose`: marker poses from corner files, as JSON.
//!
//! Input (OpenCV pixel coordinates, corners A top-left, B top-right, C bottom-right,
//! D bottom-left): `{"quads": [{"id": "m7", "corners": [[x, y], ...], "fifth": [x, y]}]}`, with
//! `id` and `fifth` optional, or a bare array of 4-point arrays. A quad that cannot be read or
//! solved gets an error status and the batch goes on; the exit code is then 3.

use std::path::{Path, PathBuf};

use anyhow::Context;
use glam::{DMat3, DVec2};
use serde::Serialize;
use serde_json::Value;
use visphere::gpu::Executor;
use visphere::io::atomic::{Overwrite, check_output, write_atomically};
use visphere::lens::{Lens, load_lens};
use visphere::pose::{
    MarkerSize, PoseError, PoseEstimate, PoseMethod, PoseSolution, order_by_fifth_point, solve,
};

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct PoseArgs {
    /// Lens file (TOML) or vector map.
    #[arg(long)]
    lens: PathBuf,
    /// Corner file (JSON).
    #[arg(long)]
    corners: PathBuf,
    /// Marker size: side of a square ("0.1") or width x height ("0.2x0.1"), in the unit wanted
    /// for translations.
    #[arg(long)]
    marker_size: String,
    /// Solver: refined (default; LM on pixel error, both flips) or closed-form (the paper's
    /// eq. 2-9 as written).
    #[arg(long, value_enum, default_value_t = MethodArg::Refined)]
    method: MethodArg,
    /// Write the JSON here instead of stdout.
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// A picture from the lens to draw each solved marker's outline and axes on.
    #[arg(long, requires = "draw_output")]
    draw: Option<PathBuf>,
    /// Where to write the drawn picture (PNG).
    #[arg(long, requires = "draw")]
    draw_output: Option<PathBuf>,
    /// Replace existing output files.
    #[arg(long)]
    overwrite: bool,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum MethodArg {
    Refined,
    ClosedForm,
}

/// One quad as read from the corner file.
struct InputQuad {
    id: String,
    corners: Result<[DVec2; 4], String>,
    fifth: Option<DVec2>,
}

#[derive(Serialize)]
struct SolutionJson {
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    rvec: [f64; 3],
    tvec: [f64; 3],
    corners_camera: [[f64; 3]; 4],
    camera_position: [f64; 3],
    reprojection_rms_px: Option<f64>,
}

#[derive(Serialize)]
struct QuadJson {
    id: String,
    status: String,
    #[serde(flatten)]
    solution: Option<SolutionJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pose_matrix: Option<[[f64; 3]; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    vanishing_angle_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    iterations: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ambiguous: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    second: Option<SolutionJson>,
}

#[derive(Serialize)]
struct OutputJson<'a> {
    lens: String,
    method: &'a str,
    marker_size: [f64; 2],
    quads: Vec<QuadJson>,
}

pub(crate) fn run(args: &PoseArgs, _executor: Executor) -> anyhow::Result<Exit> {
    let overwrite = if args.overwrite {
        Overwrite::Allow
    } else {
        Overwrite::Refuse
    };
    let mut inputs: Vec<&Path> = vec![&args.lens, &args.corners];
    if let Some(draw) = &args.draw {
        inputs.push(draw);
    }
    for output in [&args.output, &args.draw_output].into_iter().flatten() {
        check_output(output, &inputs, overwrite)?;
    }
    let size = MarkerSize::parse(&args.marker_size)
        .map_err(|e| anyhow::anyhow!("--marker-size {}: {e}", args.marker_size))?;
    let lens = load_lens(&args.lens)?;
    let quads = read_quads(&args.corners)?;
    let method = match args.method {
        MethodArg::Refined => PoseMethod::Refined,
        MethodArg::ClosedForm => PoseMethod::ClosedForm,
    };
    let results: Vec<(String, Result<PoseEstimate, String>)> = {
        use rayon::prelude::*;
        quads
            .par_iter()
            .map(|quad| (quad.id.clone(), solve_quad(&lens, quad, size, method)))
            .collect()
    };
    let failed = results.iter().filter(|(_, r)| r.is_err()).count();
    let output = OutputJson {
        lens: lens.describe(),
        method: match method {
            PoseMethod::Refined => "refined",
            PoseMethod::ClosedForm => "closed-form",
        },
        marker_size: [size.width, size.height],
        quads: results.iter().map(|(id, r)| quad_json(id, r)).collect(),
    };
    let text = serde_json::to_string_pretty(&output)? + "\n";
    match &args.output {
        Some(path) => {
            use std::io::Write;
            write_atomically(path, |w| {
                w.write_all(text.as_bytes())
                    .map_err(|e| visphere::Error::Io {
                        path: path.clone(),
                        error: e,
                    })
            })?;
        }
        None => print!("{text}"),
    }
    if let (Some(picture), Some(out)) = (&args.draw, &args.draw_output) {
        draw(&lens, picture, out, &results, size)?;
    }
    if failed > 0 {
        eprintln!("visphere: {failed} of {} quads failed:", results.len());
        for (id, result) in &results {
            if let Err(message) = result {
                eprintln!("  {id}: {message}");
            }
        }
        return Ok(Exit::SomeFailed);
    }
    Ok(Exit::Success)
}

fn solve_quad(
    lens: &Lens,
    quad: &InputQuad,
    size: MarkerSize,
    method: PoseMethod,
) -> Result<PoseEstimate, String> {
    let corners = quad.corners.clone()?;
    let corners = match quad.fifth {
        Some(fifth) => {
            order_by_fifth_point(lens, &corners, fifth).map_err(|e: PoseError| e.to_string())?
        }
        None => corners,
    };
    solve(lens, &corners, size, method).map_err(|e| e.to_string())
}

fn rows(m: DMat3) -> [[f64; 3]; 3] {
    let t = m.transpose();
    [
        t.x_axis.to_array(),
        t.y_axis.to_array(),
        t.z_axis.to_array(),
    ]
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn solution_json(s: &PoseSolution) -> SolutionJson {
    let p = s.pose;
    SolutionJson {
        rotation: rows(p.rotation),
        translation: p.translation.to_array(),
        rvec: p.rvec().to_array(),
        tvec: p.translation.to_array(),
        corners_camera: s.corners_camera.map(|c| c.to_array()),
        camera_position: p.camera_position().to_array(),
        reprojection_rms_px: finite(s.rms_px),
    }
}

fn quad_json(id: &str, result: &Result<PoseEstimate, String>) -> QuadJson {
    match result {
        Ok(e) => QuadJson {
            id: id.to_string(),
            status: "ok".into(),
            solution: Some(solution_json(&e.best)),
            pose_matrix: Some(rows(e.paper_pose_matrix)),
            vanishing_angle_deg: finite(e.vanishing_angle_deg),
            iterations: Some(e.iterations),
            ambiguous: Some(e.ambiguous),
            second: e.second.as_ref().map(solution_json),
        },
        Err(message) => QuadJson {
            id: id.to_string(),
            status: message.clone(),
            solution: None,
            pose_matrix: None,
            vanishing_angle_deg: None,
            iterations: None,
            ambiguous: None,
            second: None,
        },
    }
}

/// Reads a corner file; a quad that is not four points gets an error of its own.
fn read_quads(path: &Path) -> anyhow::Result<Vec<InputQuad>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let value: Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", path.display()))?;
    let entries = match &value {
        Value::Array(items) => items.clone(),
        Value::Object(map) => match map.get("quads") {
            Some(Value::Array(items)) => items.clone(),
            _ => anyhow::bail!(
                "{}: expected {{\"quads\": [...]}} or an array of quads",
                path.display()
            ),
        },
        _ => anyhow::bail!(
            "{}: expected {{\"quads\": [...]}} or an array of quads",
            path.display()
        ),
    };
    Ok(entries
        .iter()
        .enumerate()
        .map(|(index, entry)| {
            let (id, corners, fifth) = match entry {
                Value::Object(map) => (
                    match map.get("id") {
                        Some(Value::String(s)) => s.clone(),
                        Some(other) => other.to_string(),
                        None => index.to_string(),
                    },
                    map.get("corners").cloned().unwrap_or(Value::Null),
                    map.get("fifth").cloned(),
                ),
                other => (index.to_string(), other.clone(), None),
            };
            let fifth = fifth.and_then(|v| point(&v));
            InputQuad {
                id,
                corners: four_points(&corners),
                fifth,
            }
        })
        .collect())
}

fn point(value: &Value) -> Option<DVec2> {
    match value.as_array()?.as_slice() {
        [x, y] => Some(DVec2::new(x.as_f64()?, y.as_f64()?)),
        _ => None,
    }
}

fn four_points(value: &Value) -> Result<[DVec2; 4], String> {
    let items = value
        .as_array()
        .ok_or("`corners` must be an array of four [x, y] points")?;
    if items.len() != 4 {
        return Err(format!("expected 4 corners, got {}", items.len()));
    }
    let mut out = [DVec2::ZERO; 4];
    for (slot, item) in out.iter_mut().zip(items) {
        // JSON has no NaN; null or a non-number stands for a missing coordinate.
        *slot = point(item).ok_or("a corner is not an [x, y] pair of numbers")?;
    }
    Ok(out)
}

fn draw(
    lens: &Lens,
    picture: &Path,
    out: &Path,
    results: &[(String, Result<PoseEstimate, String>)],
    size: MarkerSize,
) -> anyhow::Result<()> {
    let mut image = image::open(picture)
        .with_context(|| format!("reading {}", picture.display()))?
        .into_rgba8();
    if (image.width(), image.height()) != (lens.width(), lens.height()) {
        anyhow::bail!(
            "{}: the picture is {}x{} but the lens is {}x{}",
            picture.display(),
            image.width(),
            image.height(),
            lens.width(),
            lens.height()
        );
    }
    for (_, result) in results {
        if let Ok(estimate) = result {
            visphere::draw::draw_marker(&mut image, lens, &estimate.best.pose, size);
        }
    }
    write_atomically(out, |w| {
        image
            .write_to(w, image::ImageFormat::Png)
            .map_err(|e| visphere::Error::Format {
                path: out.to_path_buf(),
                reason: e.to_string(),
            })
    })?;
    eprintln!(
        "visphere: drew {} markers on {}",
        results.iter().filter(|(_, r)| r.is_ok()).count(),
        out.display()
    );
    Ok(())
}

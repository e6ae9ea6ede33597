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
use visphere::gpu::{DeviceChoice, Executor};
use visphere::io::atomic::{Overwrite, check_output, write_picture, write_text};
use visphere::lens::{Lens, load_lens};
use visphere::pose::batch::BatchPose;
use visphere::pose::{
    MarkerSize, Pose, PoseError, PoseEstimate, PoseMethod, PoseSolution, order_by_fifth_point,
    solve,
};

use super::Exit;
use super::corners::{InputQuad, read_quads};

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

/// With `--device auto`, batches at least this large go to the GPU kernel; smaller ones stay on
/// the CPU, where f64 is as fast for them. On a software adapter (lavapipe) only the closed form
/// goes to the GPU: there the refined kernel is slower than the CPU solver on all cores (3.8 s
/// against 1.9 s for 10^6 quads, `benches/pose.rs`).
const GPU_BATCH_MIN_QUADS: usize = 4096;

/// A solved quad from either path.
#[expect(
    clippy::large_enum_variant,
    reason = "one per quad and short-lived; boxing would allocate per quad"
)]
enum Solved {
    /// The CPU library solver (f64, all fields).
    Cpu(PoseEstimate),
    /// The GPU batch kernel (f32; no paper matrix).
    Gpu(BatchPose),
}

impl Solved {
    fn best(&self) -> Pose {
        match self {
            Solved::Cpu(e) => e.best.pose,
            Solved::Gpu(b) => b.best,
        }
    }
}

pub(crate) fn run(
    args: &PoseArgs,
    executor: Executor,
    device: DeviceChoice,
) -> anyhow::Result<Exit> {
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
    let gpu = match (executor.gpu(), &lens) {
        (Some(gpu), Lens::Universal(universal))
            if device == DeviceChoice::Gpu
                || (quads.len() >= GPU_BATCH_MIN_QUADS
                    && (!gpu.is_software() || method == PoseMethod::ClosedForm)) =>
        {
            Some((gpu, *universal))
        }
        _ if device == DeviceChoice::Gpu => {
            anyhow::bail!(
                "the GPU pose kernel needs a universal (parametric) lens; use --device cpu for a vector map"
            )
        }
        _ => None,
    };
    let results: Vec<(String, Result<Solved, String>)> = match gpu {
        Some((gpu, universal)) => solve_on_gpu(gpu, &universal, &lens, &quads, size, method)?,
        None => {
            use rayon::prelude::*;
            quads
                .par_iter()
                .map(|quad| {
                    (
                        quad.id.clone(),
                        solve_quad(&lens, quad, size, method).map(Solved::Cpu),
                    )
                })
                .collect()
        }
    };
    let failed = results.iter().filter(|(_, r)| r.is_err()).count();
    let output = OutputJson {
        lens: lens.describe(),
        method: match method {
            PoseMethod::Refined => "refined",
            PoseMethod::ClosedForm => "closed-form",
        },
        marker_size: [size.width, size.height],
        quads: results
            .iter()
            .map(|(id, r)| quad_json(id, r, size))
            .collect(),
    };
    let text = serde_json::to_string_pretty(&output)? + "\n";
    match &args.output {
        Some(path) => {
            write_text(path, &text)?;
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

/// The quad's corners as A, B, C, D: read, and reordered by the fifth point if it has one.
fn ordered_corners(lens: &Lens, quad: &InputQuad) -> Result<[DVec2; 4], String> {
    let corners = quad.corners.clone()?;
    match quad.fifth {
        Some(fifth) => {
            order_by_fifth_point(lens, &corners, fifth).map_err(|e: PoseError| e.to_string())
        }
        None => Ok(corners),
    }
}

fn solve_quad(
    lens: &Lens,
    quad: &InputQuad,
    size: MarkerSize,
    method: PoseMethod,
) -> Result<PoseEstimate, String> {
    let corners = ordered_corners(lens, quad)?;
    solve(lens, &corners, size, method).map_err(|e| e.to_string())
}

/// Solves every readable quad in one GPU batch; unreadable ones keep their error.
fn solve_on_gpu(
    gpu: &visphere::gpu::GpuContext,
    universal: &visphere::lens::UniversalLens,
    lens: &Lens,
    quads: &[InputQuad],
    size: MarkerSize,
    method: PoseMethod,
) -> anyhow::Result<Vec<(String, Result<Solved, String>)>> {
    let ordered: Vec<Result<[DVec2; 4], String>> =
        quads.iter().map(|q| ordered_corners(lens, q)).collect();
    let batch: Vec<[DVec2; 4]> = ordered
        .iter()
        .filter_map(|c| c.as_ref().ok().copied())
        .collect();
    let mut solved = visphere::gpu::pose::pose(gpu, universal, &batch, size, method)?.into_iter();
    Ok(quads
        .iter()
        .zip(ordered)
        .map(|(quad, corners)| {
            let result = match corners {
                Ok(_) => match solved.next() {
                    Some(Ok(pose)) => Ok(Solved::Gpu(pose)),
                    Some(Err(error)) => Err(error.to_string()),
                    None => Err("missing from the GPU batch".to_string()),
                },
                Err(message) => Err(message),
            };
            (quad.id.clone(), result)
        })
        .collect())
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

fn batch_solution_json(pose: &Pose, rms_px: f64, size: MarkerSize) -> SolutionJson {
    solution_json(&PoseSolution {
        pose: *pose,
        rms_px,
        corners_camera: size
            .object_points()
            .map(|p| pose.rotation * p + pose.translation),
    })
}

fn quad_json(id: &str, result: &Result<Solved, String>, size: MarkerSize) -> QuadJson {
    match result {
        Ok(Solved::Gpu(b)) => QuadJson {
            id: id.to_string(),
            status: "ok".into(),
            solution: Some(batch_solution_json(&b.best, b.best_rms_px, size)),
            pose_matrix: None,
            vanishing_angle_deg: finite(b.vanishing_angle_deg),
            iterations: Some(b.iterations),
            ambiguous: Some(b.ambiguous),
            second: b
                .second
                .map(|(pose, rms)| batch_solution_json(&pose, rms, size)),
        },
        Ok(Solved::Cpu(e)) => QuadJson {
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

fn draw(
    lens: &Lens,
    picture: &Path,
    out: &Path,
    results: &[(String, Result<Solved, String>)],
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
        if let Ok(solved) = result {
            visphere::draw::draw_marker(&mut image, lens, &solved.best(), size);
        }
    }
    write_picture(out, &image::DynamicImage::from(image))?;
    eprintln!(
        "visphere: drew {} markers on {}",
        results.iter().filter(|(_, r)| r.is_ok()).count(),
        out.display()
    );
    Ok(())
}

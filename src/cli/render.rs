// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere render --view VIEW [--scene room|markers|checker|ENV] -o OUT`: a test scene, or an
//! equirectangular environment picture, rendered through any view, with a ground-truth sidecar
//! (the markers' poses and corners as the view sees them) for rendering tests.

use std::path::{Path, PathBuf};

use anyhow::Context;
use glam::DVec3;
use visphere::engine::{Engine, RemapOptions};
use visphere::io::atomic::{Overwrite, check_distinct_outputs, check_output};
use visphere::io::marker_file::load_markers;
use visphere::io::picture::{check_picture_output, read_picture, write_picture_at_depth};
use visphere::io::scene_truth::{SceneTruth, TruthMarker};
use visphere::io::view_file::load_view;
use visphere::picture::Picture;
use visphere::sampling::Filter;
use visphere::scene::{SceneKind, marker_truth};

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct RenderArgs {
    /// The view to render through: a view file, or any lens file.
    #[arg(long)]
    view: PathBuf,
    /// room, markers, walls, checker, or an equirectangular picture of the whole sphere (.exr, .png,
    /// .jpg, .tif) to sample with the shared filters.
    #[arg(long, default_value = "room")]
    scene: String,
    /// Camera position in the room "X,Y,Z", metres (room scenes; default 0,0,0).
    #[arg(long)]
    camera: Option<String>,
    /// Markers of any dictionary to place in the room (TOML, `[[marker]]` tables: `family`, `id`,
    /// `side` in metres, `centre` [x, y, z] in the room; facing the camera, turned by `roll_deg`,
    /// or `rvec` [x, y, z], the marker-to-room rotation as OpenCV's Rodrigues vector).
    #[arg(long)]
    markers: Option<PathBuf>,
    /// Rays (samples) a pixel, N x N.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=8))]
    supersample: u32,
    /// Interpolation of an environment picture: nearest, bilinear, bicubic, lanczos3 (default
    /// bilinear).
    #[arg(long)]
    interpolation: Option<Filter>,
    /// Output picture (.png, .exr, .jpg, .tif).
    #[arg(long, short)]
    output: PathBuf,
    /// The ground-truth sidecar (JSON); by default OUTPUT with `.truth.json` for its extension.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Replace existing outputs.
    #[arg(long)]
    overwrite: bool,
}

/// "X,Y,Z" as three finite numbers.
fn parse_camera(text: &str) -> anyhow::Result<DVec3> {
    let values = super::parse_numbers::<3>(text, "X,Y,Z").context("--camera")?;
    Ok(DVec3::from_array(values))
}

pub(crate) fn truth_path(output: &Path) -> PathBuf {
    output.with_extension("truth.json")
}

pub(crate) fn run(args: &RenderArgs, engine: &Engine) -> anyhow::Result<Exit> {
    let overwrite = Overwrite::from_flag(args.overwrite);
    let truth_path = args
        .truth
        .clone()
        .unwrap_or_else(|| truth_path(&args.output));
    let kind = args.scene.parse::<SceneKind>().ok();
    // Options a scene would silently ignore are refused: the checker and an environment
    // picture lie at infinity (no camera position changes them), and the room scenes are
    // rendered, not sampled from a picture.
    let in_room = matches!(kind, Some(k) if k != SceneKind::Checker);
    anyhow::ensure!(
        args.camera.is_none() || in_room,
        "--camera places the camera in a room scene (room, markers, walls); `--scene {}` lies \
         at infinity, where no camera position changes it",
        args.scene
    );
    anyhow::ensure!(
        args.interpolation.is_none() || kind.is_none(),
        "--interpolation samples an environment picture (--scene PICTURE); `--scene {}` is \
         rendered, not sampled",
        args.scene
    );
    let camera = match &args.camera {
        Some(text) => parse_camera(text)?,
        None => DVec3::ZERO,
    };
    if let Some(kind) = kind {
        visphere::scene::check_camera(kind, camera)
            .with_context(|| format!("--camera {}", args.camera.as_deref().unwrap_or("0,0,0")))?;
    }
    let environment = kind.is_none().then(|| PathBuf::from(&args.scene));
    if let Some(env) = &environment
        && !env.exists()
    {
        anyhow::bail!(
            "--scene {}: not a scene (room, markers, walls, checker) nor an existing picture",
            args.scene
        );
    }
    let placed = match &args.markers {
        Some(path) => load_markers(path, camera)?,
        None => Vec::new(),
    };
    anyhow::ensure!(
        placed.is_empty() || matches!(kind, Some(k) if k != SceneKind::Checker),
        "--markers are placed in the room scenes (room, markers, walls)"
    );
    let mut inputs: Vec<&Path> = vec![&args.view];
    if let Some(path) = &args.markers {
        inputs.push(path);
    }
    if let Some(env) = &environment {
        inputs.push(env);
    }
    check_picture_output(&args.output)?;
    check_distinct_outputs(&[&args.output, &truth_path])?;
    for output in [&args.output, &truth_path] {
        check_output(output, &inputs, overwrite)?;
    }
    let view = load_view(&args.view)?;
    let (picture, on) = match (kind, &environment) {
        (Some(kind), _) => {
            let rendered =
                engine.render_scene_with(&view, kind, &placed, camera, args.supersample)?;
            (Picture::Rgba8(rendered.value), rendered.on)
        }
        (None, Some(env)) => {
            let environment = read_picture(env)?;
            let (width, height) = environment.size();
            // Longitude spans the width and latitude the height: a picture of the whole sphere
            // with square pixels is 2:1; another is sampled as it is, stretched.
            if u64::from(width) != 2 * u64::from(height) {
                errln!(
                    "visphere: notice: {} is {width}x{height}, not 2:1: an equirectangular \
                     picture of the whole sphere is twice as wide as tall; it is sampled \
                     stretched",
                    env.display()
                );
            }
            let options = RemapOptions {
                filter: args.interpolation.unwrap_or(Filter::Bilinear),
                supersample: args.supersample,
                ..RemapOptions::default()
            };
            let rendered = engine.render_environment(&environment, &view, options)?;
            (rendered.value, rendered.on)
        }
        (None, None) => unreachable!("a scene is a kind or a picture"),
    };
    write_picture_at_depth(&args.output, &picture, overwrite)?;
    let markers = kind
        .map(|kind| marker_truth(kind, &placed, &view, camera))
        .unwrap_or_default();
    let truth = SceneTruth {
        scene: args.scene.clone(),
        camera_position: camera.to_array(),
        size: [view.width(), view.height()],
        view_rotation: view.rotation.transpose().to_cols_array_2d(),
        supersample: args.supersample,
        rendered_on: on.device_name().to_string(),
        markers: markers.iter().map(TruthMarker::from).collect(),
    };
    truth.write(&truth_path, overwrite)?;
    outln!(
        "wrote {} ({}x{}, {} on the {}) and {} ({})",
        args.output.display(),
        view.width(),
        view.height(),
        args.scene,
        on.device_name(),
        truth_path.display(),
        super::counted(truth.markers.len(), "marker")
    )?;
    Ok(Exit::Success)
}

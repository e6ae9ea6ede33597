// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere pose`: marker poses from corner files, or from pictures (`--image`, the markers
//! detected through the lens first, as `visphere detect` does), as JSON.
//!
//! Input (OpenCV pixel coordinates, corners A top-left, B top-right, C bottom-right,
//! D bottom-left): `{"quads": [{"id": "m7", "corners": [[x, y], ...], "fifth": [x, y]}]}`, with
//! `id` and `fifth` optional, or a bare array of 4-point arrays. A quad that cannot be read or
//! solved gets an error status and the batch goes on; the exit code is then 3.

use std::path::{Path, PathBuf};

use anyhow::Context;
use glam::DVec2;
use visphere::engine::Engine;
use visphere::io::atomic::{
    Overwrite, check_distinct_outputs, check_output, create_output_dir, write_picture,
};
use visphere::io::corners::{ReadQuad, read_corner_file};
use visphere::io::lens_file::load_lens;
use visphere::io::picture::{check_picture_output, explain_picture_size, read_picture};
use visphere::io::poses::{PoseRecord, StreamedPoseFile};
use visphere::lens::Lens;
use visphere::markers::{DetectOptions, MarkerDetector};
use visphere::picture::Picture;
use visphere::pose::batch::{BatchPose, BatchResult};
use visphere::pose::{MarkerSize, PoseMethod, order_by_fifth_point};

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct PoseArgs {
    /// Lens file (TOML) or vector map.
    #[arg(long)]
    lens: PathBuf,
    /// Corner file (JSON).
    #[arg(long, required_unless_present = "image", conflicts_with = "image")]
    corners: Option<PathBuf>,
    /// Pictures (files, folders, globs) to detect the markers in, instead of a corner file.
    #[arg(long, num_args = 1.., requires = "markers")]
    image: Vec<PathBuf>,
    /// With --image: the marker families to detect (as `visphere detect --markers`).
    #[arg(long, requires = "image", conflicts_with = "corners")]
    markers: Option<String>,
    /// With --image: where to look for the markers, as `visphere detect --search`.
    #[arg(
        long,
        value_enum,
        default_value_t = super::detect::SearchArg::Candidates,
        requires = "image",
        conflicts_with = "corners"
    )]
    search: super::detect::SearchArg,
    /// Marker size: side of a square ("0.1") or width x height ("0.2x0.1"), in the unit wanted
    /// for translations.
    #[arg(long)]
    marker_size: String,
    /// The corner file's order: opencv (A top-left, B top-right, C bottom-right, D bottom-left,
    /// clockwise on screen) or apriltag (bottom-left, bottom-right, top-right, top-left, as the
    /// AprilTag library writes them), as the Python package's `corner_order`.
    #[arg(long, value_enum, default_value_t = CornerOrder::Opencv, conflicts_with = "image")]
    corner_order: CornerOrder,
    /// Solver: refined (default; LM on pixel error, both flips) or closed-form (the paper's
    /// eq. 2-9 as written).
    #[arg(long, value_enum, default_value_t = MethodArg::Refined)]
    method: MethodArg,
    /// Write the JSON here instead of stdout (`-`: stdout; with several --image pictures: a
    /// folder, each picture's `<stem>.poses.json` in it).
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// A picture from the lens to draw each solved marker's outline and axes on (with one
    /// --image picture: that picture, unless given).
    #[arg(long)]
    draw: Option<PathBuf>,
    /// Where to write the drawn picture (PNG).
    #[arg(long)]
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

/// The order of a corner file's four corners.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum CornerOrder {
    /// A top-left, B top-right, C bottom-right, D bottom-left: clockwise on screen (`cv2.aruco`,
    /// IPPE_SQUARE, `visphere detect`).
    Opencv,
    /// The AprilTag library's and `pupil_apriltags`'s: bottom-left, bottom-right, top-right,
    /// top-left, counter-clockwise on screen.
    Apriltag,
}

/// One solved corner set: each quad's id and its pose or why not, in the corner file's order,
/// held as the engine returned it (the ids moved from the corner file's quads, not copied; a
/// quad's outcome made when it is asked for).
struct Solved {
    /// Each quad's id.
    ids: Vec<String>,
    /// Each quad's outcome: its result in `batch`, or its message in `unread`.
    slots: Vec<Slot>,
    /// The engine's results for the quads whose corners were read, in order.
    batch: Vec<BatchResult>,
    /// Why the other quads' corners could not be used.
    unread: Vec<String>,
}

/// Where a quad's outcome is in a [`Solved`].
#[derive(Clone, Copy)]
enum Slot {
    /// Index in `batch`.
    Solved(usize),
    /// Index in `unread`.
    Unread(usize),
}

impl Solved {
    fn len(&self) -> usize {
        self.ids.len()
    }

    /// Quad `i`'s id and its pose or why not.
    fn get(&self, i: usize) -> (&str, Result<&BatchPose, String>) {
        let outcome = match self.slots[i] {
            Slot::Solved(k) => match self.batch.get(k) {
                Some(Ok(solved)) => Ok(solved),
                Some(Err(error)) => Err(error.to_string()),
                None => Err("missing from the batch".to_string()),
            },
            Slot::Unread(k) => Err(self.unread[k].clone()),
        };
        (self.ids[i].as_str(), outcome)
    }

    /// Every quad's id and outcome, in order.
    fn iter(&self) -> impl Iterator<Item = (&str, Result<&BatchPose, String>)> {
        (0..self.len()).map(|i| self.get(i))
    }

    /// The solved quads' poses.
    fn poses(&self) -> impl Iterator<Item = &BatchPose> {
        self.slots.iter().filter_map(|slot| match slot {
            Slot::Solved(k) => self.batch.get(*k).and_then(|r| r.as_ref().ok()),
            Slot::Unread(_) => None,
        })
    }
}

/// The memory a quad of a corner file takes while its batch is solved and its pose file
/// written, bytes: its id, its corners in the batch, the engine's result and where it is
/// (`Solved`; its pose file record is made as it is written): 460 bytes a quad measured at 2
/// million quads, 877 MiB resident, and 536 at 100,000 (`benches/pose_batch_memory.py`,
/// 2026-12-24; with each outcome copied and the records held whole, 1.77 KB a quad).
const BATCH_BYTES_PER_QUAD: u64 = 600;

pub(crate) fn run(args: &PoseArgs, engine: &Engine) -> anyhow::Result<Exit> {
    anyhow::ensure!(
        args.draw.is_none() || args.draw_output.is_some(),
        "--draw needs --draw-output (where to write the drawn picture)"
    );
    anyhow::ensure!(
        args.draw_output.is_none() || args.draw.is_some() || !args.image.is_empty(),
        "--draw-output needs --draw (the picture to draw on) or --image"
    );
    if let Some(out) = &args.draw_output {
        check_picture_output(out)?;
    }
    let size = MarkerSize::parse(&args.marker_size)
        .map_err(|e| anyhow::anyhow!("--marker-size {}: {e}", args.marker_size))?;
    let method = match args.method {
        MethodArg::Refined => PoseMethod::Refined,
        MethodArg::ClosedForm => PoseMethod::ClosedForm,
    };
    let Some(corners) = &args.corners else {
        return run_images(args, engine, size, method);
    };
    let overwrite = Overwrite::from_flag(args.overwrite);
    let mut inputs: Vec<&Path> = vec![&args.lens, corners];
    if let Some(draw) = &args.draw {
        inputs.push(draw);
    }
    let output = super::output::file_or_stdout(args.output.as_deref());
    check_pose_outputs([output, args.draw_output.as_deref()], &inputs, overwrite)?;
    let lens = load_lens(&args.lens)?;
    let mut quads = read_corner_file(corners)?;
    if args.corner_order == CornerOrder::Apriltag {
        // Bottom-left, bottom-right, top-right, top-left is D, C, B, A.
        for quad in &mut quads {
            if let Ok(corners) = &mut quad.corners {
                corners.reverse();
            }
        }
    }
    // What a batch holds while it is solved and written, probed first (`visphere::memory`):
    // a corner file of millions of quads ended in the allocator's abort.
    visphere::memory::ensure_available(
        visphere::memory::bytes_of(quads.len() as u64, BATCH_BYTES_PER_QUAD),
        || format!("{}: solving its {} quads", corners.display(), quads.len()),
    )?;
    // The quads are taken by the solve: their ids move into the results, their corners go.
    let (header, results) = solve_quads(engine, &lens, quads, size, method)?;
    write_pose_file(&header, &results, output, overwrite)?;
    if let (Some(picture), Some(out)) = (&args.draw, &args.draw_output) {
        draw(
            &lens,
            picture,
            read_picture(picture)?,
            out,
            &results,
            size,
            overwrite,
        )?;
    }
    Ok(report_failures(&results))
}

/// Reports the quads that failed; the exit code.
fn report_failures(results: &Solved) -> Exit {
    let failed = results.len() - results.poses().count();
    if failed > 0 {
        errln!("visphere: {failed} of {} quads failed:", results.len());
        super::batch::list_failures(
            failed,
            results
                .iter()
                .filter_map(|(id, result)| result.err().map(|m| format!("{id}: {m}"))),
        );
        return Exit::SomeFailed;
    }
    Exit::Success
}

/// Checks a run's pose file and drawing, where given: two files, neither an input nor in the
/// way ([`check_distinct_outputs`], [`check_output`]).
fn check_pose_outputs(
    outputs: [Option<&Path>; 2],
    inputs: &[&Path],
    overwrite: Overwrite,
) -> visphere::Result<()> {
    let outputs: Vec<&Path> = outputs.into_iter().flatten().collect();
    check_distinct_outputs(&outputs)?;
    for output in outputs {
        check_output(output, inputs, overwrite)?;
    }
    Ok(())
}

/// Writes the pose file of `results` to `output`, or to stdout, each record made as it is
/// written ([`StreamedPoseFile`]).
fn write_pose_file(
    header: &PoseFileHeader,
    results: &Solved,
    output: Option<&Path>,
    overwrite: Overwrite,
) -> anyhow::Result<()> {
    let size = header.size;
    let file = StreamedPoseFile {
        lens: Some(header.lens.clone()),
        method: Some(header.method.to_string()),
        marker_size: Some([size.width, size.height]),
        count: results.len(),
        record: |i: usize| match results.get(i) {
            (id, Ok(solved)) => PoseRecord::solved(id, solved, size),
            (id, Err(reason)) => PoseRecord::failed(id, reason),
        },
    };
    match output {
        Some(path) => file.write(path, overwrite)?,
        None => super::output::write_stdout_with(|w| file.write_json(w))?,
    }
    Ok(())
}

/// `pose --image`: each picture's markers detected, then solved (module docs).
fn run_images(
    args: &PoseArgs,
    engine: &Engine,
    size: MarkerSize,
    method: PoseMethod,
) -> anyhow::Result<Exit> {
    let overwrite = Overwrite::from_flag(args.overwrite);
    let dictionaries = super::detect::parse_dictionaries(args.markers.as_deref().unwrap_or(""))?;
    let pictures = super::batch::expand_inputs(&args.image)?;
    let orientations = super::batch::OrientationNotices::default();
    let several = pictures.len() > 1;
    if several {
        anyhow::ensure!(
            args.draw_output.is_none(),
            "--draw-output takes one --image picture"
        );
    }
    let output_option = super::output::file_or_stdout(args.output.as_deref());
    let outputs = super::batch::outputs_of(
        output_option,
        several,
        &pictures,
        ".poses.json",
        "pose files",
    )?;
    let lens = load_lens(&args.lens)?;
    let options = DetectOptions {
        search: args.search.search(),
        ..DetectOptions::new(dictionaries)
    };
    let detector = MarkerDetector::new(engine, &lens, options)?;
    // The output folder once the detector is made: a batch that cannot start leaves none behind.
    if let (true, Some(dir)) = (several, output_option) {
        create_output_dir(dir)?;
    }
    let mut failed_pictures = 0;
    let mut exit = Exit::Success;
    for (index, (picture, output)) in pictures.iter().zip(outputs).enumerate() {
        let result = (|| -> anyhow::Result<Solved> {
            let output =
                output.map_err(|reason| anyhow::anyhow!("{}: {reason}", picture.display()))?;
            let inputs = [picture.as_path(), args.lens.as_path()];
            check_pose_outputs(
                [output.as_deref(), args.draw_output.as_deref()],
                &inputs,
                overwrite,
            )?;
            // Read once: detected in, and drawn on unless --draw names another picture.
            orientations.check(picture);
            let read = read_picture(picture)?;
            let detections = super::detect::detect_on(&detector, picture, &read)?;
            let quads: Vec<ReadQuad> = detections
                .iter()
                .map(|d| ReadQuad {
                    id: d.id.to_string(),
                    corners: Ok(d.corners_px),
                    fifth: None,
                })
                .collect();
            let (header, results) = solve_quads(engine, &lens, quads, size, method)?;
            write_pose_file(&header, &results, output.as_deref(), overwrite)?;
            if let Some(out) = &args.draw_output {
                let (source, on) = match args.draw.as_deref() {
                    Some(other) => (other, read_picture(other)?),
                    None => (picture.as_path(), read),
                };
                draw(&lens, source, on, out, &results, size, overwrite)?;
            }
            Ok(results)
        })();
        match result {
            Ok(results) => {
                errln!(
                    "visphere: [{}/{}] {}: {} markers",
                    index + 1,
                    pictures.len(),
                    picture.display(),
                    results.len()
                );
                if let Exit::SomeFailed = report_failures(&results) {
                    exit = Exit::SomeFailed;
                }
            }
            Err(error) => {
                errln!("visphere: [{}/{}] {error:#}", index + 1, pictures.len(),);
                failed_pictures += 1;
                exit = Exit::SomeFailed;
            }
        }
    }
    orientations.finish(pictures.len());
    if failed_pictures > 0 {
        errln!(
            "visphere: {failed_pictures} of {} pictures failed",
            pictures.len()
        );
    }
    Ok(exit)
}

/// The poses of `quads` through `lens`, solved as one batch on the engine, as a pose file's
/// header and each quad's outcome.
fn solve_quads(
    engine: &Engine,
    lens: &Lens,
    quads: Vec<ReadQuad>,
    size: MarkerSize,
    method: PoseMethod,
) -> anyhow::Result<(PoseFileHeader, Solved)> {
    // Plan: the readable quads, in order, go to the engine as one batch; the others keep
    // their error.
    let mut ids = Vec::with_capacity(quads.len());
    let mut slots = Vec::with_capacity(quads.len());
    let mut corners = Vec::with_capacity(quads.len());
    let mut unread = Vec::new();
    for quad in quads {
        match ordered_corners(lens, &quad) {
            Ok(ordered) => {
                slots.push(Slot::Solved(corners.len()));
                corners.push(ordered);
            }
            Err(message) => {
                slots.push(Slot::Unread(unread.len()));
                unread.push(message);
            }
        }
        ids.push(quad.id);
    }
    let solved = engine.solve_poses(lens, &corners, size, method)?;
    log::info!("{} quads solved on the {}", corners.len(), solved.on);
    let output = PoseFileHeader {
        lens: lens.describe(),
        method: match method {
            PoseMethod::Refined => "refined",
            PoseMethod::ClosedForm => "closed-form",
        },
        size,
    };
    let results = Solved {
        ids,
        slots,
        batch: solved.value,
        unread,
    };
    Ok((output, results))
}

/// What a pose file says besides its records.
struct PoseFileHeader {
    lens: String,
    method: &'static str,
    size: MarkerSize,
}

/// The quad's corners as A, B, C, D: read, and reordered by the fifth point if it has one.
fn ordered_corners(lens: &Lens, quad: &ReadQuad) -> Result<[DVec2; 4], String> {
    let corners = quad.corners.clone()?;
    match quad.fifth {
        Some(fifth) => order_by_fifth_point(lens, &corners, fifth).map_err(|e| e.to_string()),
        None => Ok(corners),
    }
}

/// The solved markers of `results` drawn on `on`, the picture read from `picture` (as the
/// detector reads pictures: any depth, EXR and every TIFF it takes, within the same bounds), at
/// 8 bits, written to `out`.
fn draw(
    lens: &Lens,
    picture: &Path,
    on: Picture,
    out: &Path,
    results: &Solved,
    size: MarkerSize,
    overwrite: Overwrite,
) -> anyhow::Result<()> {
    let mut image = on.to_rgba8();
    if (image.width(), image.height()) != (lens.width(), lens.height()) {
        return Err(explain_picture_size(
            picture,
            visphere::Error::picture_size(
                (image.width(), image.height()),
                (lens.width(), lens.height()),
            ),
        ))
        .with_context(|| format!("{}", picture.display()));
    }
    for solved in results.poses() {
        visphere::draw::draw_marker(&mut image, lens, &solved.best, size);
    }
    write_picture(out, &image::DynamicImage::from(image), overwrite)?;
    errln!(
        "visphere: drew {} markers on {}",
        results.poses().count(),
        out.display()
    );
    Ok(())
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere detect --lens LENS --markers FAMILY[,FAMILY] IMAGES... [-o OUT]`: square markers
//! found through any lens over its whole field ([`visphere::markers`]), written as the corner
//! file `visphere pose` reads (each quad's `id` its id in its dictionary, with its dictionary, the
//! bits corrected and the view it was found in).
//!
//! One picture: OUT is the corner file (stdout without `-o`). Several: OUT is a folder, each
//! picture's file `<stem>.corners.json` in it. A picture that cannot be read or does not match the
//! lens is reported and skipped; the exit code is then 3.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use visphere::engine::Engine;
use visphere::io::atomic::{Overwrite, check_output, create_output_dir, write_text};
use visphere::io::corners::{CornerFile, CornerQuad};
use visphere::io::lens_file::load_lens;
use visphere::io::picture::{explain_picture_size, read_picture};
use visphere::markers::{DetectOptions, Dictionary, MarkerDetection, MarkerDetector, Search};
use visphere::picture::Picture;

use super::Exit;
use super::batch::{BatchOutputs, expand_inputs, outputs_of};

#[derive(Debug, clap::Args)]
pub(crate) struct DetectArgs {
    /// The pictures' lens: lens file (TOML) or vector map.
    #[arg(long)]
    lens: PathBuf,
    /// Marker families, comma-separated: aruco:4x4_50 ... aruco:7x7_1000, aruco:original,
    /// apriltag:36h11, apriltag:25h9, apriltag:16h5.
    #[arg(long)]
    markers: String,
    /// Pictures, folders of pictures, or glob patterns.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// The corner file (one picture; stdout without it or with `-`), or a folder (several
    /// pictures).
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// Where to look: "candidates" (dark regions with a light hole, each through its own small
    /// view: fast) or "exhaustive" (everywhere, through views covering the lens: for markers
    /// without a light margin, several times slower).
    #[arg(long, value_enum, default_value_t = SearchArg::Candidates)]
    pub(crate) search: SearchArg,
    /// View pixels to the picture's (below 1: faster, misses the smallest markers).
    #[arg(long, default_value_t = 1.0)]
    view_scale: f64,
    /// The quad finder's passes over each view, every n-th pixel, comma-separated: "1" (every
    /// pixel; the exhaustive views' coarser levels find the large markers); "2" is faster and
    /// misses markers under some 40 px.
    #[arg(long, default_value = "1")]
    passes: String,
    /// Keep the corners as found in the views (no great-circle refinement, and so no check that
    /// a detection has four straight edges).
    #[arg(long)]
    no_refine: bool,
    #[command(flatten)]
    batch: BatchOutputs,
}

/// `--search`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum SearchArg {
    Candidates,
    Exhaustive,
}

impl SearchArg {
    pub(crate) fn search(self) -> Search {
        match self {
            SearchArg::Candidates => Search::Candidates,
            SearchArg::Exhaustive => Search::Exhaustive,
        }
    }
}

/// What the detector made up front, for the batch's first line.
pub(crate) fn setup_line(detector: &MarkerDetector<'_>, pictures: usize, ms: f64) -> String {
    match detector.search() {
        Search::Candidates => format!(
            "visphere: {}, searched at their candidates (views made per picture)",
            super::counted(pictures, "picture")
        ),
        Search::Exhaustive => format!(
            "visphere: {}, {} detection views, made in {ms:.0} ms",
            super::counted(pictures, "picture"),
            detector.views().len()
        ),
    }
}

/// `FAMILY[,FAMILY]` as dictionaries.
pub(crate) fn parse_dictionaries(text: &str) -> anyhow::Result<Vec<Dictionary>> {
    let dictionaries = text
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            s.parse::<Dictionary>()
                .map_err(|e| anyhow::anyhow!("--markers: {e}"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    anyhow::ensure!(
        !dictionaries.is_empty(),
        "--markers: name at least one family"
    );
    Ok(dictionaries)
}

/// The detections as corner-file quads.
pub(crate) fn corner_file(detections: &[MarkerDetection]) -> CornerFile {
    CornerFile {
        quads: detections
            .iter()
            .map(|d| CornerQuad {
                dictionary: Some(d.dictionary.to_string()),
                corrected_bits: Some(d.corrected_bits),
                view: Some(d.view),
                ..CornerQuad::new(d.id.to_string(), &d.corners_px)
            })
            .collect(),
    }
}

/// The markers of the picture at `path`, or why not.
pub(crate) fn detect_in(
    detector: &MarkerDetector<'_>,
    path: &Path,
) -> anyhow::Result<Vec<MarkerDetection>> {
    detect_on(detector, path, &read_picture(path)?)
}

/// The markers of `picture`, read from `path` (named in errors), or why not.
pub(crate) fn detect_on(
    detector: &MarkerDetector<'_>,
    path: &Path,
    picture: &Picture,
) -> anyhow::Result<Vec<MarkerDetection>> {
    detector
        .detect(picture)
        .map_err(|e| explain_picture_size(path, e))
        .with_context(|| format!("{}", path.display()))
}

pub(crate) fn run(args: &DetectArgs, engine: &Engine) -> anyhow::Result<Exit> {
    let overwrite = Overwrite::from_flag(args.batch.overwrite);
    let dictionaries = parse_dictionaries(&args.markers)?;
    let inputs = expand_inputs(&args.inputs)?;
    // OUT is a folder for several pictures (the whole list's, before it is sharded: every shard
    // writes where the others do), or when it is one (or is named as one, `out/`).
    let output_option = super::output::file_or_stdout(args.output.as_deref());
    let several = inputs.len() > 1
        || output_option.is_some_and(|o| {
            o.is_dir()
                || o.as_os_str()
                    .to_string_lossy()
                    .ends_with(std::path::MAIN_SEPARATOR)
        });
    let outputs = outputs_of(
        output_option,
        several,
        &inputs,
        ".corners.json",
        "corner files",
    )?;
    let planned: Vec<(PathBuf, Result<Option<PathBuf>, String>)> =
        inputs.into_iter().zip(outputs).collect();
    let planned = args.batch.take_shard(planned)?;
    let total = planned.len();
    let orientations = super::batch::OrientationNotices::default();
    let lens = load_lens(&args.lens)?;
    let started = Instant::now();
    let passes = args
        .passes
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<usize>()
                .ok()
                .filter(|n| (1..=4).contains(n))
        })
        .collect::<Option<Vec<_>>>()
        .filter(|p| !p.is_empty())
        .with_context(|| format!("--passes {}: give factors 1 to 4, as 2,1", args.passes))?;
    let options = DetectOptions {
        view_scale: args.view_scale,
        passes,
        refine: !args.no_refine,
        search: args.search.search(),
        ..DetectOptions::new(dictionaries)
    };
    let detector = MarkerDetector::new(engine, &lens, options)?;
    // The output folder once the detector is made: a batch that cannot start leaves none behind.
    if let (true, Some(dir)) = (several, output_option) {
        create_output_dir(dir)?;
    }
    errln!(
        "{}",
        setup_line(&detector, total, started.elapsed().as_secs_f64() * 1e3)
    );
    let mut failed = Vec::new();
    for (index, (input, output)) in planned.iter().enumerate() {
        let output = match output {
            Ok(output) => output.clone(),
            Err(reason) => {
                errln!(
                    "visphere: [{}/{}] {}: {reason}",
                    index + 1,
                    total,
                    input.display()
                );
                failed.push(input.clone());
                continue;
            }
        };
        if args.batch.skip_existing
            && let Some(existing) = output.as_ref().filter(|o| o.exists())
        {
            errln!(
                "visphere: [{}/{}] {}: {} exists, skipped",
                index + 1,
                total,
                input.display(),
                existing.display()
            );
            continue;
        }
        let started = Instant::now();
        let result = (|| -> anyhow::Result<usize> {
            if let Some(output) = &output {
                check_output(output, &[input.as_path(), args.lens.as_path()], overwrite)?;
            }
            orientations.check(input);
            let detections = detect_in(&detector, input)?;
            let file = corner_file(&detections);
            let text = serde_json::to_string_pretty(&file)? + "\n";
            match &output {
                Some(path) => write_text(path, &text, overwrite)?,
                None => out!("{text}")?,
            }
            Ok(detections.len())
        })();
        match result {
            Ok(count) => errln!(
                "visphere: [{}/{}] {}: {} in {:.0} ms",
                index + 1,
                total,
                input.display(),
                super::counted(count, "marker"),
                started.elapsed().as_secs_f64() * 1e3
            ),
            Err(error) if args.batch.written_meanwhile(&error) => {
                errln!(
                    "visphere: [{}/{}] {}: written by another process meanwhile, skipped",
                    index + 1,
                    total,
                    input.display()
                );
            }
            Err(error) => {
                errln!("visphere: [{}/{}] {error:#}", index + 1, total,);
                failed.push(input.clone());
            }
        }
    }
    orientations.finish(total);
    if failed.is_empty() {
        Ok(Exit::Success)
    } else {
        errln!("visphere: {} of {} pictures failed", failed.len(), total);
        Ok(Exit::SomeFailed)
    }
}

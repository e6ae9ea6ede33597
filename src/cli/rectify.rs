// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere rectify --lens IN.toml --view OUT.toml INPUTS... --output-dir DIR`: fisheye (or any
//! lens's) pictures reprojected into a view, many at a time.
//!
//! The lens-to-view map is computed once per batch (on the GPU for a parametric lens) while one
//! thread starts decoding; the main thread samples each picture through the map (GPU or CPU),
//! and two threads encode and write, with at most two pictures waiting between stages, so
//! memory stays bounded whatever the batch size. 8-bit pictures' texels go back to the stage
//! before once a stage is done with them, so a batch allocates its frames once. A bad input is
//! reported and skipped; the summary lists it and the exit code is 3.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, sync_channel};
use std::time::Instant;

use visphere::engine::{Engine, RemapOptions};
use visphere::io::atomic::create_output_dir;
use visphere::io::lens_file::load_lens;
use visphere::io::picture::{
    explain_picture_size, read_picture_and_channels_reusing, write_picture_with_channels,
};
use visphere::io::view_file::load_view;
use visphere::picture::{Channels, Picture};
use visphere::sampling::{Background, Filter};

use super::Exit;
use super::batch::{BatchOutputs, expand_inputs, outputs_in};

/// Threads that encode and write the outputs.
const ENCODERS: usize = 2;

#[derive(Debug, clap::Args)]
pub(crate) struct RectifyArgs {
    /// The input pictures' lens: lens file (TOML) or vector map.
    #[arg(long)]
    lens: PathBuf,
    /// The output view: a view file (TOML; a lens plus yaw/pitch/roll, or equirectangular).
    #[arg(long)]
    view: PathBuf,
    /// Pictures, folders of pictures, or glob patterns.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Where the outputs go (created if missing); each keeps its input's stem.
    #[arg(long)]
    output_dir: PathBuf,
    /// Output format: auto (EXR for EXR inputs, TIFF for TIFF inputs, else PNG; 16-bit for
    /// 16-bit inputs), png, jpg, tif or exr. Depth is kept where the format can: 16-bit
    /// PNG/TIFF, float EXR/TIFF; so are the channels: grey stays grey, alpha where the input
    /// has it or the background is not opaque.
    #[arg(long, default_value = "auto")]
    format: String,
    /// Interpolation: nearest, bilinear, bicubic, lanczos3.
    #[arg(long, default_value = "bilinear")]
    interpolation: Filter,
    /// Samples per pixel, N x N, placed through the map's local derivative: against aliasing
    /// where the view squeezes many input pixels into one.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=8))]
    supersample: u32,
    /// Colour where a ray has no source: transparent, black, white, #rrggbb[aa].
    #[arg(long, default_value = "transparent")]
    background: Background,
    #[command(flatten)]
    batch: BatchOutputs,
}

/// One input's outcome.
enum Outcome {
    Written,
    Skipped,
    Failed(String),
}

pub(crate) fn run(args: &RectifyArgs, engine: &Engine) -> anyhow::Result<Exit> {
    let format = match args.format.as_str() {
        "auto" => None,
        "png" | "jpg" | "jpeg" | "tif" | "tiff" | "exr" => Some(args.format.as_str()),
        other => anyhow::bail!("--format {other}: use auto, png, jpg, tif or exr"),
    };
    super::output::notice_background_alpha(matches!(format, Some("jpg" | "jpeg")), args.background);
    let lens = load_lens(&args.lens)?;
    let view = load_view(&args.view)?;
    let inputs = expand_inputs(&args.inputs)?;
    // Each output's name from the whole list, before it is sharded (`outputs_in`).
    // `auto` keeps EXR and TIFF, the formats that hold float samples (a float TIFF written as
    // PNG lost every value outside [0, 1]: a depth map in metres), and writes PNG for the rest.
    let outputs = outputs_in(&args.output_dir, &inputs, |input| {
        let extension = input
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let kept = match extension.as_deref() {
            Some("exr") => "exr",
            Some("tif" | "tiff") => "tif",
            _ => "png",
        };
        format!(".{}", format.unwrap_or(kept))
    });
    let planned: Vec<(PathBuf, Result<PathBuf, String>)> =
        inputs.into_iter().zip(outputs).collect();
    let planned = args.batch.take_shard(planned)?;
    let (inputs, outputs): (Vec<PathBuf>, Vec<_>) = planned.into_iter().unzip();
    let orientations = super::batch::OrientationNotices::default();
    let started = Instant::now();
    let options = RemapOptions {
        filter: args.interpolation,
        background: args.background,
        supersample: args.supersample,
    };
    // Plan: outputs that exist are skipped or refused before any work.
    let mut outcomes: Vec<Option<Outcome>> = Vec::with_capacity(inputs.len());
    let mut jobs = Vec::new();
    for (index, (input, output)) in inputs.iter().zip(outputs).enumerate() {
        let output = match output {
            Ok(output) => output,
            Err(reason) => {
                outcomes.push(Some(Outcome::Failed(reason)));
                continue;
            }
        };
        let outcome = if same_file(input, &output) {
            Some(Outcome::Failed(
                "the output would overwrite the input".into(),
            ))
        } else if output.exists() && args.batch.skip_existing {
            Some(Outcome::Skipped)
        } else if output.exists() && !args.batch.overwrite {
            Some(Outcome::Failed(format!(
                "{} exists (pass --overwrite, or --skip-existing to resume)",
                output.display()
            )))
        } else {
            jobs.push((index, input.clone(), output));
            None
        };
        outcomes.push(outcome);
    }

    // An output that appears after the plan (another shard, a re-queued task) is kept unless
    // --overwrite: the writer reports it (`io::atomic`).
    let overwrite = visphere::io::atomic::Overwrite::from_flag(args.batch.overwrite);
    let batch = &args.batch;
    let progress = Progress::new(jobs.len());
    // Each output is written with its input's channels (grey stays grey), over the background.
    let (warped_tx, warped_rx) =
        sync_channel::<(usize, PathBuf, anyhow::Result<(Picture, Channels)>)>(2);
    // The encoders take turns at the channel, and own it between them: were they all to end
    // early (a panic), it would be dropped with the last, and the sampler's next send would fail
    // instead of waiting for them forever.
    let warped_rx = std::sync::Arc::new(std::sync::Mutex::new(warped_rx));
    let results = std::thread::scope(|scope| -> anyhow::Result<Vec<(usize, Outcome)>> {
        let (decoded_tx, decoded_rx) =
            sync_channel::<(usize, &Path, PathBuf, anyhow::Result<(Picture, Channels)>)>(2);
        // The texels of pictures a stage is done with go back to the stage that fills such
        // buffers: an input the sampler has read to the decoder, an output the encoder has
        // written to the sampler. A batch's 4K frames then take no new allocation (and none of
        // its page faults, about a tenth of the CPU time otherwise). The buffers in use are
        // never more than the pictures in flight, plus one.
        let (read_tx, read_rx) = channel::<Vec<u32>>();
        let (written_tx, written_rx) = channel::<Vec<u32>>();
        let decoder_jobs = &jobs;
        let inputs = &inputs;
        let progress = &progress;
        let orientations = &orientations;
        // The decoder starts while the map is made, so the first pictures are ready when it is.
        // With more than one picture the stages overlap and fill the cores between them: each
        // reads or writes an EXR on its own thread, without a pool of exr's beside it.
        let stages_overlap = decoder_jobs.len() > 1;
        scope.spawn(move || {
            if stages_overlap {
                visphere::io::exr::keep_exr_on_this_thread();
            }
            for (index, input, output) in decoder_jobs {
                let buffer = read_rx.try_recv().unwrap_or_default();
                orientations.check(input);
                let picture =
                    read_picture_and_channels_reusing(input, buffer).map_err(anyhow::Error::from);
                if decoded_tx
                    .send((*index, input.as_path(), output.clone(), picture))
                    .is_err()
                {
                    break;
                }
            }
        });
        // Where the map cannot be made, `decoded_rx` is dropped on the way out, which ends the
        // decoder.
        let remapper = engine.remapper(&lens, &view, options)?;
        // The output folder once the map is made: a batch that cannot start leaves none behind.
        create_output_dir(&args.output_dir)?;
        let map = remapper.map();
        errln!(
            "visphere: {}, {}x{} -> {}x{} map in {:.0} ms on the {}",
            super::counted(inputs.len(), "picture"),
            map.source_width,
            map.source_height,
            map.width,
            map.height,
            started.elapsed().as_secs_f64() * 1e3,
            remapper.map_ran_on().device_name()
        );

        // Two encoders: one picture's encoding is the longest single-threaded step, and with
        // two, the last pictures of a batch encode side by side and neither core waits on one.
        let encoders: Vec<_> = (0..ENCODERS)
            .map(|_| {
                let (warped_rx, written_tx) =
                    (std::sync::Arc::clone(&warped_rx), written_tx.clone());
                scope.spawn(move || {
                    if stages_overlap {
                        visphere::io::exr::keep_exr_on_this_thread();
                    }
                    let mut done = Vec::new();
                    loop {
                        // The lock is held only to take the next picture.
                        let next = match warped_rx.lock() {
                            Ok(receiver) => receiver.recv(),
                            Err(_) => break,
                        };
                        let Ok((index, output, warped)) = next else {
                            break;
                        };
                        let outcome = match warped.and_then(|(picture, channels)| {
                            write_picture_with_channels(&output, &picture, channels, overwrite)?;
                            if let Picture::Rgba8(packed) = picture {
                                // The sampler may have finished: then the buffer is dropped.
                                let _ = written_tx.send(packed.pixels);
                            }
                            Ok(())
                        }) {
                            Ok(()) => Outcome::Written,
                            Err(error) if batch.written_meanwhile(&error) => Outcome::Skipped,
                            Err(error) => Outcome::Failed(format!("{error:#}")),
                        };
                        progress.step(&inputs[index], &output, &outcome);
                        done.push((index, outcome));
                    }
                    done
                })
            })
            .collect();
        drop(warped_rx);
        drop(written_tx);
        for (index, input, output, picture) in decoded_rx {
            let buffer = written_rx.try_recv().unwrap_or_default();
            let warped = picture.and_then(|(p, channels)| {
                let warped = remapper
                    .remap_reusing(&p, buffer)
                    .map_err(|e| explain_picture_size(input, e))?
                    .value;
                if let Picture::Rgba8(packed) = p {
                    // The decoder may have finished: then the buffer is dropped.
                    let _ = read_tx.send(packed.pixels);
                }
                Ok((warped, channels.of_output(options.background.0)))
            });
            if warped_tx.send((index, output, warped)).is_err() {
                break;
            }
        }
        drop(warped_tx);
        let mut done = Vec::new();
        for encoder in encoders {
            done.extend(
                encoder
                    .join()
                    .map_err(|_| anyhow::anyhow!("an encoder thread panicked"))?,
            );
        }
        Ok(done)
    })?;
    for (index, outcome) in results {
        outcomes[index] = Some(outcome);
    }
    progress.finish();
    orientations.finish(jobs.len());

    let (mut written, mut skipped, mut failed) = (0, 0, Vec::new());
    for (input, outcome) in inputs.iter().zip(outcomes) {
        match outcome {
            Some(Outcome::Written) => written += 1,
            Some(Outcome::Skipped) => skipped += 1,
            Some(Outcome::Failed(reason)) => failed.push(failure_line(input, &reason)),
            None => failed.push(format!("{}: not processed", input.display())),
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    errln!(
        "visphere: {written} written, {skipped} skipped, {} failed in {seconds:.1} s ({:.2} pictures/s)",
        failed.len(),
        written as f64 / seconds.max(1e-9)
    );
    if failed.is_empty() {
        return Ok(Exit::Success);
    }
    for line in &failed {
        errln!("  failed: {line}");
    }
    Ok(Exit::SomeFailed)
}

/// `input: reason`, once: a reading error names the file already.
fn failure_line(input: &Path, reason: &str) -> String {
    let prefix = format!("{}: ", input.display());
    let reason = reason.strip_prefix(&prefix).unwrap_or(reason);
    format!("{}: {reason}", input.display())
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Progress on stderr: one updating line on a terminal, one log line per picture otherwise.
struct Progress {
    total: usize,
    started: Instant,
    terminal: bool,
    done: std::sync::atomic::AtomicUsize,
}

impl Progress {
    fn new(total: usize) -> Progress {
        Progress {
            total,
            started: Instant::now(),
            terminal: std::io::stderr().is_terminal(),
            done: 0.into(),
        }
    }

    /// One picture done: a line naming the output it wrote or skipped, or the input that
    /// failed and why (a reading error names its file already; a writing error, the output).
    fn step(&self, input: &Path, output: &Path, outcome: &Outcome) {
        let done = self.done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = done as f64 / elapsed.max(1e-9);
        let eta = (self.total - done) as f64 / rate.max(1e-9);
        if self.terminal {
            super::output::write_stderr(
                "\r",
                &format!(
                    "[{done}/{}] {rate:.2} pictures/s, ETA {eta:.0} s   ",
                    self.total
                ),
                "",
            );
        } else {
            let what = match outcome {
                Outcome::Written => format!("wrote {}", output.display()),
                Outcome::Skipped => format!("skipped {}", output.display()),
                Outcome::Failed(reason) => format!("failed {}", failure_line(input, reason)),
            };
            errln!("[{done}/{}] {what}", self.total);
        }
    }

    fn finish(&self) {
        if self.terminal && self.total > 0 {
            errln!();
        }
    }
}

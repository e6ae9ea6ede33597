// SPDX-License-Identifier: MIT OR Apache-2.0
//! Command-line parsing and dispatch. Each subcommand lives in its own module.

mod bake;
mod batch;
mod corners;
mod demo;
mod focal;
mod info;
mod pose;
mod rectify;
mod rectify_quad;

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use visphere::gpu::{DeviceChoice, Executor};

/// Exit codes of `visphere`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Exit {
    /// Everything asked for was done.
    Success = 0,
    /// An error stopped the command (printed once on stderr).
    Failure = 1,
    /// The command line itself was wrong (clap's usage errors).
    #[expect(
        dead_code,
        reason = "clap exits with 2 on its own; listed so the table is complete"
    )]
    Usage = 2,
    /// A batch ran to the end but some items failed (listed on stderr and in the output).
    SomeFailed = 3,
}

impl From<Exit> for ExitCode {
    fn from(exit: Exit) -> ExitCode {
        ExitCode::from(exit as u8)
    }
}

#[derive(Debug, Parser)]
#[command(
    name = "visphere",
    version,
    about = "Camera geometry on the visual sphere, on the GPU"
)]
struct Opts {
    /// Where to compute: auto (the GPU, else the CPU with a notice), gpu (fail without one), cpu.
    #[arg(long, global = true, value_enum, default_value_t = DeviceArg::Auto)]
    device: DeviceArg,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum DeviceArg {
    Auto,
    Gpu,
    Cpu,
}

impl From<DeviceArg> for DeviceChoice {
    fn from(arg: DeviceArg) -> DeviceChoice {
        match arg {
            DeviceArg::Auto => DeviceChoice::Auto,
            DeviceArg::Gpu => DeviceChoice::Gpu,
            DeviceArg::Cpu => DeviceChoice::Cpu,
        }
    }
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Show the GPU adapter visphere would use, and its limits.
    Info,
    /// Write a lens's perspective vector map (EXR or 16-bit PNG).
    Bake(bake::BakeArgs),
    /// Marker poses from corner files (JSON), through any lens, beyond 180 degrees too.
    Pose(pose::PoseArgs),
    /// Reproject pictures taken through a lens into another view, in batches.
    Rectify(rectify::RectifyArgs),
    /// Warp a picture so that a quad becomes an upright rectangle, with no lens parameters known.
    RectifyQuad(rectify_quad::RectifyQuadArgs),
    /// The focal length, field of view and aspect ratio that a rectangle's corners imply.
    Focal(focal::FocalArgs),
    /// Run the main job on built-in data and write the outputs under demo-out/.
    Demo(demo::DemoArgs),
}

/// Parses the command line and runs the subcommand.
pub(crate) fn run() -> anyhow::Result<Exit> {
    let opts = Opts::parse();
    let device = DeviceChoice::from(opts.device);
    match opts.command {
        Command::Info => info::run(device),
        Command::Bake(args) => bake::run(&args, open_executor(device)?),
        Command::Pose(args) => pose::run(&args, open_executor(device)?, device),
        Command::Rectify(args) => rectify::run(&args, open_executor(device)?, device),
        Command::RectifyQuad(args) => rectify_quad::run(&args, open_executor(device)?, device),
        Command::Focal(args) => focal::run(&args),
        Command::Demo(args) => demo::run(&args, open_executor(device)?),
    }
}

/// Whether `--device auto` should sample on the CPU path rather than the adapter: a software
/// adapter (lavapipe) is the same CPU running a compiled shader, and for one nearest or bilinear
/// sample a pixel the CPU path's vector code is several times faster there
/// (`benches/reproject_vs_opencv.py`, `benches/rectify_vs_opencv.py`). Says so in one line,
/// naming `what` runs on the CPU.
fn cpu_samples_faster(
    device: DeviceChoice,
    executor: &Executor,
    filter: visphere::sampling::Filter,
    supersample: u32,
    what: &str,
) -> bool {
    use visphere::sampling::Filter;
    let faster = device == DeviceChoice::Auto
        && executor.gpu().is_some_and(|gpu| gpu.is_software())
        && matches!(filter, Filter::Nearest | Filter::Bilinear)
        && supersample <= 1;
    if faster {
        eprintln!(
            "visphere: notice: the adapter is a software one; {what} on the CPU path, which is faster there (--device gpu to use the adapter)"
        );
    }
    faster
}

/// Opens the executor for `device`, printing the one-line notice of a fallback to the CPU.
fn open_executor(device: DeviceChoice) -> anyhow::Result<Executor> {
    let (executor, notice) = Executor::open(device)?;
    if let Some(notice) = notice {
        eprintln!("visphere: notice: {notice}");
    }
    Ok(executor)
}

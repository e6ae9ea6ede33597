// SPDX-License-Identifier: MIT OR Apache-2.0
//! Command-line parsing and dispatch. Each subcommand lives in its own module and holds only
//! argument parsing, planning, progress and summaries: every job runs through
//! [`visphere::engine::Engine`], which decides where.

#[macro_use]
pub(crate) mod output;

mod bake;
mod batch;
mod compare;
mod demo;
mod detect;
mod focal;
mod info;
mod lens;
mod lut;
mod pose;
mod rectify;
mod rectify_quad;
mod render;
mod shader;

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use visphere::engine::{DeviceChoice, Engine};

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
    /// A batch ran to the end but some items failed (listed on stderr and in the output); or a
    /// job was done but fell short of what was asked (`lens fit` with a model that cannot map
    /// some of the lens's pixels).
    SomeFailed = 3,
    /// Interrupted (Ctrl-C, SIGTERM, SIGHUP): the outputs being written were removed, those
    /// written before are whole ([`on_interrupt`]).
    Interrupted = 130,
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
    /// More log lines on stderr: -v the adapter and where each job runs, -vv wgpu's and naga's
    /// own messages too (RUST_LOG=... chooses them precisely).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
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
    /// Marker poses from corner files (JSON) or pictures, through any lens, beyond 180 degrees too.
    Pose(pose::PoseArgs),
    /// Find ArUco and AprilTag markers through any lens, over its whole field: a corner file.
    Detect(detect::DetectArgs),
    /// Reproject pictures taken through a lens into another view, in batches.
    Rectify(rectify::RectifyArgs),
    /// Warp a picture so that a quad becomes an upright rectangle, with no lens parameters known.
    RectifyQuad(rectify_quad::RectifyQuadArgs),
    /// The focal length, field of view and aspect ratio that a rectangle's corners imply.
    Focal(focal::FocalArgs),
    /// LUT textures for engines: forward (view -> source uv) or inverse (direction -> lens uv).
    Lut(lut::LutArgs),
    /// Compare two pictures as rendering tests do (PSNR, LSB, outliers, SSIM), as JSON; exit 1
    /// beyond the tolerances given.
    Compare(compare::CompareArgs),
    /// Render a test scene or an environment picture through any view, with ground truth.
    Render(render::RenderArgs),
    /// A lens model's shader functions for other engines (WGSL, GLSL, HLSL, MSL, SPIR-V).
    Shader(shader::ShaderArgs),
    /// Lenses: import a calibration (OpenCV, Kalibr, Basalt, Gyroflow, ROS, camodocal), show
    /// what a lens covers, fit another model.
    Lens(lens::LensArgs),
    /// Run the main job on built-in data and write the outputs under demo-out/.
    Demo(demo::DemoArgs),
}

/// Parses the command line and runs the subcommand.
pub(crate) fn run() -> anyhow::Result<Exit> {
    let opts = Opts::parse();
    init_logging(opts.verbose);
    if let Err(error) = ctrlc::set_handler(on_interrupt) {
        log::warn!("no handler of Ctrl-C ({error}): an interrupted run may leave temporary files");
    }
    let device = DeviceChoice::from(opts.device);
    match opts.command {
        Command::Info => info::run(device),
        Command::Bake(args) => bake::run(&args, &open_engine(device)?),
        Command::Pose(args) => pose::run(&args, &open_engine(device)?),
        Command::Detect(args) => detect::run(&args, &open_engine(device)?),
        Command::Rectify(args) => rectify::run(&args, &open_engine(device)?),
        Command::RectifyQuad(args) => rectify_quad::run(&args, &open_engine(device)?),
        Command::Focal(args) => focal::run(&args),
        Command::Compare(args) => compare::run(&args),
        Command::Lut(args) => lut::run(&args, &open_engine(device)?),
        Command::Shader(args) => shader::run(&args),
        Command::Lens(args) => lens::run(&args),
        Command::Render(args) => render::run(&args, &open_engine(device)?),
        Command::Demo(args) => demo::run(&args, &open_engine(device)?),
    }
}

/// Ctrl-C, SIGTERM or SIGHUP: the outputs being written (their temporary files) are removed and
/// the process ends with [`Exit::Interrupted`]; what was written before is whole, so a rerun with
/// `--skip-existing` finishes the job.
fn on_interrupt() {
    let removed = visphere::io::atomic::remove_temporary_files();
    errln!("visphere: interrupted; {removed} outputs being written were removed");
    std::process::exit(Exit::Interrupted as i32);
}

/// Installs the logger: warnings and errors by default (wgpu's validation messages among them),
/// `-v` info from visphere, `-vv` info from everything and debug from visphere, `-vvv` trace;
/// `RUST_LOG` overrides all of it. A line is env_logger's own, `[LEVEL target] message`, its
/// message made printable as every other message is ([`output`]'s rule: a log line may quote
/// what an input holds).
fn init_logging(verbose: u8) {
    use std::io::Write as _;
    let default = match verbose {
        0 => "warn",
        1 => "warn,visphere=info",
        2 => "info,visphere=debug",
        _ => "trace",
    };
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(default))
        .format(|buf, record| {
            writeln!(
                buf,
                "[{:<5} {}] {}",
                record.level(),
                visphere::display::printable(record.target()),
                visphere::display::printable_message(&record.args().to_string())
            )
        })
        .init();
}

/// "WxH" in whole pixels, each side at least 1 (`lens import --size`, `focal --image-size`, `lut
/// --size`): one parser, whose errors name the side that is not a size ("`64.5` in `64.5x48`").
pub(crate) fn parse_pixel_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{text}` is not WxH"))?;
    let side = |s: &str| {
        s.trim()
            .parse::<u32>()
            .ok()
            .filter(|v| *v > 0)
            .ok_or_else(|| format!("`{s}` in `{text}` is not a size in pixels"))
    };
    Ok((side(w)?, side(h)?))
}

/// `count` and `noun`, the noun in the plural unless the count is one ("1 picture", "3 markers").
pub(crate) fn counted(count: usize, noun: &str) -> String {
    if count == 1 {
        format!("1 {noun}")
    } else {
        format!("{count} {noun}s")
    }
}

/// Opens the engine for `device`; its notices (a fallback, work moved to the CPU) go to stderr,
/// one line each.
pub(crate) fn open_engine(device: DeviceChoice) -> anyhow::Result<Engine> {
    Ok(Engine::open_with_notices(
        device,
        std::sync::Arc::new(|notice: &str| errln!("visphere: notice: {notice}")),
    )?)
}

/// `N` finite numbers separated by commas ("X,Y", "X,Y,Z"); `shape` names the form in errors.
pub(crate) fn parse_numbers<const N: usize>(text: &str, shape: &str) -> anyhow::Result<[f64; N]> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("`{text}` is not {shape}"))?;
    match <[f64; N]>::try_from(parts) {
        Ok(values) if values.iter().all(|v| v.is_finite()) => Ok(values),
        _ => anyhow::bail!("`{text}` is not {shape}"),
    }
}

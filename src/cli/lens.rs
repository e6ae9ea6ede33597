// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere lens import|info|fit`: calibration files of other tools as visphere lenses, what a
//! lens covers, and the best lens of another model.

use std::path::PathBuf;

use visphere::io::atomic::{Overwrite, check_output};
use visphere::io::calibration::{lens_file_of, read_calibration};
use visphere::io::lens_file::{LensFile, load_lens};
use visphere::lens::fit::fit_lens;
use visphere::lens::info::lens_info;

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct LensArgs {
    #[command(subcommand)]
    command: LensCommand,
}

#[derive(Debug, clap::Subcommand)]
enum LensCommand {
    /// Write a lens file from a calibration: Gyroflow (.json), OpenCV FileStorage (YAML or
    /// JSON), Kalibr camchain, Basalt calibration.json, ROS camera_info, camodocal.
    Import(ImportArgs),
    /// What a lens covers, as JSON: fields of view, largest incidence angle, valid share.
    Info(InfoArgs),
    /// The best lens of another model for a lens (least squares on the pixel error).
    Fit(FitArgs),
}

#[derive(Debug, clap::Args)]
struct ImportArgs {
    /// The calibration file.
    calibration: PathBuf,
    /// The rig's camera, by name or index (listed when a file holds several).
    #[arg(long)]
    camera: Option<String>,
    /// Scale the calibration to pictures of this size (same aspect), WxH; for a file that
    /// records no size (some OpenCV files), the size it was made at.
    #[arg(long, value_parser = super::parse_pixel_size)]
    size: Option<(u32, u32)>,
    /// The model, where the file does not say (OpenCV with 4 coefficients: opencv or kb4).
    #[arg(long)]
    model: Option<String>,
    /// The lens file to write (TOML; `-`: stdout).
    #[arg(long, short)]
    output: PathBuf,
    /// Replace the output if it exists.
    #[arg(long)]
    overwrite: bool,
}

#[derive(Debug, clap::Args)]
struct InfoArgs {
    /// Lens file (TOML) or vector map.
    lens: PathBuf,
}

#[derive(Debug, clap::Args)]
struct FitArgs {
    /// Lens file (TOML) or vector map to fit.
    lens: PathBuf,
    /// The model to fit: universal, kb4, opencv, mei, ucm, eucm, double-sphere, fov.
    #[arg(long, default_value = "universal")]
    model: String,
    /// The fitted lens file to write (TOML; `-`: stdout, the report then on stderr).
    #[arg(long, short)]
    output: PathBuf,
    /// Replace the output if it exists.
    #[arg(long)]
    overwrite: bool,
}

pub(crate) fn run(args: &LensArgs) -> anyhow::Result<Exit> {
    match &args.command {
        LensCommand::Import(import) => run_import(import),
        LensCommand::Info(info) => {
            let lens = load_lens(&info.lens)?;
            outln!("{}", serde_json::to_string_pretty(&lens_info(&lens))?)?;
            Ok(Exit::Success)
        }
        LensCommand::Fit(fit) => run_fit(fit),
    }
}

fn run_import(args: &ImportArgs) -> anyhow::Result<Exit> {
    let overwrite = Overwrite::from_flag(args.overwrite);
    let output = super::output::file_or_stdout(Some(&args.output));
    if let Some(output) = output {
        check_output(output, &[&args.calibration], overwrite)?;
    }
    let calibration = read_calibration(&args.calibration, args.model.as_deref(), args.size)?;
    let (file, camera) = lens_file_of(
        &args.calibration,
        &calibration,
        args.camera.as_deref(),
        args.size,
    )?;
    let source = file.source.as_ref().map_or(String::new(), |s| {
        format!(
            "imported by visphere {} from {} ({}{}), calibrated at {}x{}, scale {}",
            env!("CARGO_PKG_VERSION"),
            s.file,
            s.format,
            s.camera
                .as_ref()
                .map_or(String::new(), |c| format!(", camera {c}")),
            s.calibration_size[0],
            s.calibration_size[1],
            s.scale
        )
    });
    let written = match output {
        Some(path) => {
            file.write(path, &source, overwrite)?;
            path.display().to_string()
        }
        None => {
            super::output::write_stdout(file.to_toml(&source)?.as_bytes())?;
            "the lens file to stdout".to_string()
        }
    };
    errln!(
        "visphere: wrote {written} ({} lens {}x{} from {} camera `{}`)",
        camera.lens.model.name(),
        camera.lens.width(),
        camera.lens.height(),
        calibration.format.name(),
        camera.name
    );
    Ok(Exit::Success)
}

fn run_fit(args: &FitArgs) -> anyhow::Result<Exit> {
    let overwrite = Overwrite::from_flag(args.overwrite);
    let output = super::output::file_or_stdout(Some(&args.output));
    if let Some(output) = output {
        check_output(output, &[&args.lens], overwrite)?;
    }
    let source = load_lens(&args.lens)?;
    let fit = fit_lens(&source, &args.model)?;
    let file = LensFile::of_lens(&fit.lens)
        .ok_or_else(|| anyhow::anyhow!("a fitted lens is parametric"))?;
    let r = &fit.report;
    let comment = format!(
        "fitted by visphere {} to {} ({}): RMS {:.4} px, max {:.4} px at ({:.1}, {:.1}) over {} pixels, {} unmapped",
        env!("CARGO_PKG_VERSION"),
        args.lens.display(),
        source.describe(),
        r.rms_px,
        r.max_px,
        r.worst_pixel[0],
        r.worst_pixel[1],
        r.samples,
        r.unmapped
    );
    match output {
        // The lens file on stdout, the report on stderr as one line.
        None => {
            super::output::write_stdout(file.to_toml(&comment)?.as_bytes())?;
            errln!(
                "visphere: wrote the fitted {} lens to stdout: RMS {:.4} px, max {:.4} px at ({:.1}, {:.1})",
                r.model,
                r.rms_px,
                r.max_px,
                r.worst_pixel[0],
                r.worst_pixel[1]
            );
        }
        Some(path) => {
            file.write(path, &comment, overwrite)?;
            outln!("{}", serde_json::to_string_pretty(r)?)?;
            errln!("visphere: wrote {}", path.display());
        }
    }
    // A fitted model that has no ray for some of the lens's pixels cannot see what the lens
    // sees (an opencv pinhole for a 200° fisheye had been written at 281 px RMS, exit 0): the
    // file is written, as asked, and the run says it fell short.
    if r.unmapped > 0 {
        errln!(
            "visphere: the fitted {} lens has no ray for {} of the {} sample pixels (RMS {:.2} px \
             over the rest): this model cannot hold the lens's field of view; fit another",
            r.model,
            r.unmapped,
            r.samples,
            r.rms_px
        );
        return Ok(Exit::SomeFailed);
    }
    Ok(Exit::Success)
}

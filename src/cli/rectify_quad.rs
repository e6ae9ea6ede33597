// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere rectify-quad IMAGE --corners CORNERS.json -o OUT`: the picture warped so that the
//! quad becomes an upright rectangle, with no lens parameters known (pose paper §4), its aspect
//! ratio given or recovered from the focal length (§5).

use std::path::PathBuf;

use anyhow::Context;
use glam::DVec2;
use visphere::engine::Engine;
use visphere::io::atomic::{Overwrite, check_output};
use visphere::io::corners::{ReadQuad, read_corner_file};
use visphere::io::picture::{
    check_picture_output, read_picture_and_channels_reusing, write_picture_with_channels,
};
use visphere::picture::{PackedImage, Picture};
use visphere::quad::{OutputSize, RectifyError, RectifyPlan, RectifyRequest, plan_rectification};
use visphere::sampling::{Background, Filter};

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct RectifyQuadArgs {
    /// The picture (PNG or JPEG), rectilinear.
    image: PathBuf,
    /// Corner file (JSON, as for `pose`): A top-left, B top-right, C bottom-right, D bottom-left.
    #[arg(long)]
    corners: PathBuf,
    /// Which quad of the corner file (its id, or its index); the first by default.
    #[arg(long)]
    quad: Option<String>,
    /// Output picture (.png keeps alpha, .jpg drops it).
    #[arg(long, short)]
    output: PathBuf,
    /// The rectangle's aspect ratio (width/height): "4:3", "1.414", or "auto" (recovered from
    /// the focal length the quad implies).
    #[arg(long, default_value = "auto")]
    aspect: String,
    /// The rectangle's physical size "WxH" in any unit (e.g. 0.297x0.21 for A4 landscape, in
    /// metres): sets the aspect, and with --pixels-per-unit the output size.
    #[arg(long, conflicts_with = "aspect")]
    size: Option<String>,
    /// Output pixels per unit of --size (e.g. 2000 px/m).
    #[arg(long, requires = "size", conflicts_with_all = ["width", "height"])]
    pixels_per_unit: Option<f64>,
    /// Output width in pixels (the height follows from the aspect unless given too).
    #[arg(long)]
    width: Option<u32>,
    /// Output height in pixels.
    #[arg(long)]
    height: Option<u32>,
    /// Keep the whole frame around the rectangle instead of the rectangle alone.
    #[arg(long)]
    keep_frame: bool,
    /// Interpolation: nearest, bilinear, bicubic, lanczos3.
    #[arg(long, default_value = "bilinear")]
    interpolation: Filter,
    /// Colour where the picture has no pixel: transparent, black, white, #rrggbb[aa].
    #[arg(long, default_value = "transparent")]
    background: Background,
    /// Principal point "X,Y" in pixels (default: the picture's centre).
    #[arg(long)]
    principal_point: Option<String>,
    /// Known focal length in pixels, used for --aspect auto instead of the estimate.
    #[arg(long)]
    focal_px: Option<f64>,
    /// Replace the output if it exists.
    #[arg(long)]
    overwrite: bool,
}

/// Parses "X,Y".
pub(crate) fn parse_point(text: &str) -> anyhow::Result<DVec2> {
    Ok(DVec2::from_array(super::parse_numbers::<2>(text, "X,Y")?))
}

/// Parses "WxH" (positive numbers).
fn parse_size(text: &str) -> anyhow::Result<(f64, f64)> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .with_context(|| format!("`{text}` is not WxH"))?;
    let (w, h): (f64, f64) = (w.trim().parse()?, h.trim().parse()?);
    anyhow::ensure!(
        w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0,
        "`{text}`: both sides must be positive"
    );
    Ok((w, h))
}

/// Parses "4:3" or "1.414".
fn parse_aspect(text: &str) -> anyhow::Result<Option<f64>> {
    if text == "auto" {
        return Ok(None);
    }
    let value = match text.split_once(':') {
        Some((w, h)) => w.trim().parse::<f64>()? / h.trim().parse::<f64>()?,
        None => text.trim().parse::<f64>()?,
    };
    anyhow::ensure!(value.is_finite() && value > 0.0, "not a positive ratio");
    Ok(Some(value))
}

/// The quad named by `--quad` (its id, or its index), else the first.
pub(crate) fn pick_quad<'q>(
    quads: &'q [ReadQuad],
    wanted: Option<&str>,
    file: &std::path::Path,
) -> anyhow::Result<&'q ReadQuad> {
    match wanted {
        None => quads.first(),
        Some(id) => quads
            .iter()
            .enumerate()
            .find(|(i, q)| q.id == id || i.to_string() == id)
            .map(|(_, q)| q),
    }
    .with_context(|| format!("{}: no quad {}", file.display(), wanted.unwrap_or("at all")))
}

pub(crate) fn run(args: &RectifyQuadArgs, engine: &Engine) -> anyhow::Result<Exit> {
    let overwrite = Overwrite::from_flag(args.overwrite);
    check_picture_output(&args.output)?;
    check_output(&args.output, &[&args.image, &args.corners], overwrite)?;
    super::output::notice_background_alpha(
        args.output
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("jpg") || e.eq_ignore_ascii_case("jpeg")),
        args.background,
    );
    let physical = args
        .size
        .as_deref()
        .map(parse_size)
        .transpose()
        .context("--size")?;
    let given_aspect = match physical {
        Some((w, h)) => Some(w / h),
        None => parse_aspect(&args.aspect).with_context(|| format!("--aspect {}", args.aspect))?,
    };
    let quads = read_corner_file(&args.corners)?;
    let quad = pick_quad(&quads, args.quad.as_deref(), &args.corners)?;
    let corners = quad
        .corners
        .clone()
        .map_err(|e| anyhow::anyhow!("{}: quad {}: {e}", args.corners.display(), quad.id))?;
    // Read as every picture is (a file, within visphere's bounds, any format it reads); the
    // warp is 8-bit, so a deeper picture is brought to 8 bits, and said so.
    let (read, channels) = read_picture_and_channels_reusing(&args.image, Vec::new())?;
    if !matches!(read, Picture::Rgba8(_)) {
        errln!(
            "visphere: {}: the {} picture is warped at 8 bits (rectify-quad's warp is 8-bit; \
             values clamped to [0, 1])",
            args.image.display(),
            read.depth_name()
        );
    }
    let source = match read {
        Picture::Rgba8(packed) => packed,
        deeper => PackedImage::from_rgba(&deeper.to_rgba8()),
    };
    let size = (source.width, source.height);
    let principal_point = args
        .principal_point
        .as_deref()
        .map(parse_point)
        .transpose()
        .context("--principal-point")?;
    let output = match (args.pixels_per_unit, physical, args.width, args.height) {
        (Some(n), Some((width, height)), _, _) if n.is_finite() && n > 0.0 => OutputSize::PerUnit {
            width,
            height,
            pixels_per_unit: n,
        },
        (Some(n), _, _, _) => anyhow::bail!(
            "--pixels-per-unit {}: must be positive",
            visphere::Compact(n)
        ),
        (None, _, Some(w), Some(h)) => OutputSize::Exact(w, h),
        (None, _, Some(w), None) => OutputSize::Width(w),
        (None, _, None, Some(h)) => OutputSize::Height(h),
        (None, _, None, None) => OutputSize::FitQuad,
    };
    let request = RectifyRequest {
        aspect: given_aspect,
        principal_point,
        focal_px: args.focal_px,
        output,
        keep_frame: args.keep_frame,
    };
    let plan = plan_rectification(&corners, size, &request).map_err(|e| match e {
        RectifyError::Quad(e) => anyhow::anyhow!("quad {}: {e}", quad.id),
        other => anyhow::anyhow!("{other}"),
    })?;
    let RectifyPlan {
        width: out_w,
        height: out_h,
        aspect,
        focal_px: focal,
        ..
    } = plan;
    let warped = engine.warp(
        &source,
        &plan.output_to_source,
        (out_w, out_h),
        args.interpolation,
        args.background,
    )?;
    log::info!("warped on the {}", warped.on);
    // With the input's channels (grey stays grey), over the background.
    write_picture_with_channels(
        &args.output,
        &Picture::Rgba8(warped.value),
        channels.of_output(args.background.0),
        overwrite,
    )?;
    let focal_text = match focal {
        Ok(f) => format!("{f:.2} px"),
        Err(reason) => format!("undefined ({reason})"),
    };
    outln!(
        "wrote {} ({out_w}x{out_h}): aspect {aspect:.6} ({}), focal {focal_text}",
        args.output.display(),
        if given_aspect.is_some() {
            "given"
        } else {
            "recovered"
        }
    )?;
    Ok(Exit::Success)
}

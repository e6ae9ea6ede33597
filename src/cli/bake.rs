// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere bake --lens LENS --output MAP`: a lens's perspective vector map.

use std::path::PathBuf;

use anyhow::Context;
use visphere::engine::Engine;
use visphere::io::atomic::{Overwrite, check_output};
use visphere::io::lens_file::load_lens;
use visphere::io::vector_map::{MapFormat, MapPrecision, write_vector_map};
use visphere::io::view_file::load_view;

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct BakeArgs {
    /// Lens file (TOML), or a vector map (.exr, .png) to convert.
    #[arg(long)]
    lens: PathBuf,
    /// Output map: .exr (RGBA float) or .png (16-bit RGBA, c = (v + 1)/2); with --view, the
    /// lens-to-view remap: .exr (ST map), .npy (OpenCV map_x/map_y) or .pgm (ffmpeg remap:
    /// NAME_x.pgm and NAME_y.pgm).
    #[arg(long, short)]
    output: PathBuf,
    /// A view file: write the remap from the lens to this view instead of the vector map.
    #[arg(long)]
    view: Option<PathBuf>,
    /// Write the EXR with 16-bit floats instead of 32-bit.
    #[arg(long)]
    half: bool,
    /// Replace the output if it exists.
    #[arg(long)]
    overwrite: bool,
}

pub(crate) fn run(args: &BakeArgs, engine: &Engine) -> anyhow::Result<Exit> {
    let overwrite = Overwrite::from_flag(args.overwrite);
    if let Some(view) = &args.view {
        // It was ignored: remap maps are written at their formats' own precision.
        anyhow::ensure!(
            !args.half,
            "--half applies to a vector map's EXR; a remap map (--view) is written at its \
             format's own precision"
        );
        return bake_remap(args, view, engine, overwrite);
    }
    // It was ignored for a PNG map, which is 16-bit (`lut` refused it already).
    if MapFormat::of_path(&args.output)? == MapFormat::Png && args.half {
        anyhow::bail!("--half applies to EXR output; PNG is 16-bit");
    }
    check_output(&args.output, &[&args.lens], overwrite)?;
    let lens = load_lens(&args.lens)?;
    let baked = engine.bake(&lens)?;
    let map = baked.value;
    let precision = if args.half {
        MapPrecision::F16
    } else {
        MapPrecision::F32
    };
    write_vector_map(&args.output, &map, precision, &lens.describe(), overwrite)
        .with_context(|| format!("writing {}", args.output.display()))?;
    outln!(
        "wrote {} ({}x{}, {} valid texels, {})",
        args.output.display(),
        map.width,
        map.height,
        map.valid_count(),
        baked.on.device_name()
    )?;
    Ok(Exit::Success)
}

/// `bake --view`: the lens-to-view remap in another tool's convention, chosen by extension.
fn bake_remap(
    args: &BakeArgs,
    view_path: &std::path::Path,
    engine: &Engine,
    overwrite: Overwrite,
) -> anyhow::Result<Exit> {
    use visphere::io::remap_maps::{
        ffmpeg_map_paths, write_ffmpeg_pgm, write_opencv_npy, write_st_map,
    };
    let extension = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let outputs = match extension.as_str() {
        "exr" | "npy" => vec![args.output.clone()],
        "pgm" => {
            let (x, y) = ffmpeg_map_paths(&args.output);
            vec![x, y]
        }
        _ => anyhow::bail!(
            "{}: a remap is written as .exr (ST map), .npy (OpenCV) or .pgm (ffmpeg)",
            args.output.display()
        ),
    };
    for output in &outputs {
        check_output(output, &[&args.lens, view_path], overwrite)?;
    }
    let lens = load_lens(&args.lens)?;
    let view = load_view(view_path)?;
    let map = engine.reprojection_map(&lens, &view)?.value;
    match extension.as_str() {
        "exr" => write_st_map(&args.output, &map, overwrite)?,
        "npy" => write_opencv_npy(&args.output, &map, overwrite)?,
        _ => write_ffmpeg_pgm(&args.output, &map, overwrite)?,
    }
    let valid = (0..map.coords.len()).filter(|i| map.is_valid(*i)).count();
    for output in &outputs {
        outln!(
            "wrote {} ({}x{} remap, {valid} pixels with a source)",
            output.display(),
            map.width,
            map.height
        )?;
    }
    Ok(Exit::Success)
}

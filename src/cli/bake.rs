// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere bake --lens LENS --output MAP`: a lens's perspective vector map.

use std::path::PathBuf;

use anyhow::Context;
use visphere::gpu::Executor;
use visphere::io::atomic::{Overwrite, check_output};
use visphere::io::vector_map::{MapFormat, MapPrecision, write_vector_map};
use visphere::lens::{Lens, VectorMap, load_lens};

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct BakeArgs {
    /// Lens file (TOML), or a vector map (.exr, .png) to convert.
    #[arg(long)]
    lens: PathBuf,
    /// Output map: .exr (RGBA float) or .png (16-bit RGBA, c = (v + 1)/2).
    #[arg(long, short)]
    output: PathBuf,
    /// Write the EXR with 16-bit floats instead of 32-bit.
    #[arg(long)]
    half: bool,
    /// Replace the output if it exists.
    #[arg(long)]
    overwrite: bool,
}

pub(crate) fn run(args: &BakeArgs, executor: Executor) -> anyhow::Result<Exit> {
    MapFormat::of_path(&args.output)?;
    let overwrite = if args.overwrite {
        Overwrite::Allow
    } else {
        Overwrite::Refuse
    };
    check_output(&args.output, &[&args.lens], overwrite)?;
    let lens = load_lens(&args.lens)?;
    let map = bake_map(&lens, &executor)?;
    let precision = if args.half {
        MapPrecision::F16
    } else {
        MapPrecision::F32
    };
    write_vector_map(&args.output, &map, precision, &lens.describe())
        .with_context(|| format!("writing {}", args.output.display()))?;
    println!(
        "wrote {} ({}x{}, {} valid texels, {})",
        args.output.display(),
        map.width,
        map.height,
        map.valid_count(),
        device_name(&executor, &lens)
    );
    Ok(Exit::Success)
}

/// The vector map of `lens`: on the GPU for a parametric lens when one is open, else the CPU.
pub(crate) fn bake_map(lens: &Lens, executor: &Executor) -> anyhow::Result<VectorMap> {
    Ok(match (lens, executor.gpu()) {
        (Lens::Universal(universal), Some(gpu)) => visphere::gpu::bake::bake(gpu, universal)?,
        _ => visphere::cpu::bake::bake(lens)?,
    })
}

fn device_name(executor: &Executor, lens: &Lens) -> &'static str {
    match (lens, executor.gpu()) {
        (Lens::Universal(_), Some(_)) => "gpu",
        _ => "cpu",
    }
}

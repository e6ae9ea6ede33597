// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere lut --lens LENS (--view VIEW | --inverse equirectangular|cubemap --size S) -o OUT`:
//! LUT textures for engines: the forward LUT (view texel -> source texture coordinates, what a
//! post-process shader samples) or the inverse (direction -> lens texture coordinates, as an
//! equirectangular texture or a cube map). Conventions: [`visphere::io::lut`].

use std::path::PathBuf;

use anyhow::Context;
use visphere::engine::Engine;
use visphere::io::atomic::{Overwrite, check_output};
use visphere::io::lens_file::load_lens;
use visphere::io::lut::{
    InverseLayout, LutPrecision, VOrigin, cube_face_view, join_cube_faces, write_lut,
};
use visphere::io::view_file::load_view;
use visphere::view::{Projection, View};

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct LutArgs {
    /// The lens (TOML) or vector map whose pictures the LUT samples.
    #[arg(long)]
    lens: PathBuf,
    /// The forward LUT of this view (view file or lens file).
    #[arg(long, conflicts_with = "inverse", required_unless_present = "inverse")]
    view: Option<PathBuf>,
    /// The inverse LUT instead: equirectangular or cubemap.
    #[arg(long, value_parser = ["equirectangular", "cubemap"])]
    inverse: Option<String>,
    /// Size of the inverse LUT: WxH for equirectangular (default 2048x1024), the face side for
    /// a cube map (default 512).
    #[arg(long, requires = "inverse", conflicts_with = "view")]
    size: Option<String>,
    /// v = 0 at the top of the source (Vulkan, Direct3D, Metal) instead of its bottom (OpenGL,
    /// Nuke).
    #[arg(long)]
    v_down: bool,
    /// Write EXR with 16-bit floats instead of 32-bit.
    #[arg(long)]
    half: bool,
    /// Output: .exr (RGBA float) or .png (16-bit RGBA).
    #[arg(long, short)]
    output: PathBuf,
    /// Replace the output if it exists.
    #[arg(long)]
    overwrite: bool,
}

fn layout(kind: &str, size: Option<&str>) -> anyhow::Result<InverseLayout> {
    Ok(match kind {
        "cubemap" => {
            let side = size.unwrap_or("512");
            InverseLayout::CubeMap {
                side: side
                    .parse::<u32>()
                    .ok()
                    .filter(|s| (1..=8192).contains(s))
                    .with_context(|| format!("--size {side}: a cube face side from 1 to 8192"))?,
            }
        }
        _ => {
            let text = size.unwrap_or("2048x1024");
            let (width, height) = super::parse_pixel_size(text)
                .map_err(|reason| anyhow::anyhow!("--size {reason}"))?;
            anyhow::ensure!(
                width <= 32768
                    && height <= 32768
                    && u64::from(width) * u64::from(height) <= visphere::lens::MAX_LENS_PIXELS,
                "--size {text}: sides from 1 to 32768, at most 2^28 pixels in all"
            );
            InverseLayout::Equirectangular { width, height }
        }
    })
}

pub(crate) fn run(args: &LutArgs, engine: &Engine) -> anyhow::Result<Exit> {
    let overwrite = Overwrite::from_flag(args.overwrite);
    let is_png = args
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let precision = match (is_png, args.half) {
        (true, true) => anyhow::bail!("--half applies to EXR output; PNG is 16-bit"),
        (true, false) => LutPrecision::U16,
        (false, true) => LutPrecision::F16,
        (false, false) => LutPrecision::F32,
    };
    let mut inputs = vec![args.lens.as_path()];
    if let Some(view) = &args.view {
        inputs.push(view);
    }
    check_output(&args.output, &inputs, overwrite)?;
    let lens = load_lens(&args.lens)?;
    let (map, what) = match (&args.view, &args.inverse) {
        (Some(view), _) => {
            let view = load_view(view)?;
            (
                engine.reprojection_map(&lens, &view)?.value,
                "forward".to_string(),
            )
        }
        (None, Some(kind)) => match layout(kind, args.size.as_deref())? {
            InverseLayout::Equirectangular { width, height } => {
                let view = View {
                    projection: Projection::equirectangular(width, height)?,
                    rotation: glam::DMat3::IDENTITY,
                };
                (
                    engine.reprojection_map(&lens, &view)?.value,
                    format!("inverse equirectangular {width}x{height}"),
                )
            }
            InverseLayout::CubeMap { side } => {
                let faces = (0..6)
                    .map(|face| {
                        let view = cube_face_view(face, side).context("a cube face")?;
                        Ok(engine.reprojection_map(&lens, &view)?.value)
                    })
                    .collect::<anyhow::Result<Vec<_>>>()?;
                (
                    join_cube_faces(&faces),
                    format!("inverse cube map, faces of {side}"),
                )
            }
        },
        (None, None) => anyhow::bail!("give --view or --inverse"),
    };
    let origin = if args.v_down {
        VOrigin::Top
    } else {
        VOrigin::Bottom
    };
    write_lut(&args.output, &map, precision, origin, overwrite)?;
    let valid = (0..map.coords.len()).filter(|i| map.is_valid(*i)).count();
    outln!(
        "wrote {} ({what} LUT, {}x{}, {valid} texels with a source, v {})",
        args.output.display(),
        map.width,
        map.height,
        if args.v_down { "down" } else { "up" }
    )?;
    Ok(Exit::Success)
}

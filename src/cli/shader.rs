// SPDX-License-Identifier: MIT OR Apache-2.0
//! `visphere shader --model MODEL --lang wgsl|glsl|hlsl|msl|spirv [--lens LENS] [-o FILE]`: a lens
//! model's project/unproject functions, exported through naga's back ends from the WGSL
//! visphere runs (see [`visphere::shader_export`]); stdout by default.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use visphere::io::atomic::{Overwrite, check_output, write_atomically};
use visphere::io::lens_file::load_lens;
use visphere::lens::{CalibratedLens, Lens};
use visphere::shader_export::{ExportedShader, ShaderLanguage, export_lens_shader};

use super::Exit;

#[derive(Debug, clap::Args)]
pub(crate) struct ShaderArgs {
    /// The lens model (universal, opencv, kb4, mei, ucm, eucm, double-sphere, fov); with
    /// --lens, the lens's own model by default.
    #[arg(long)]
    model: Option<String>,
    /// wgsl, glsl, hlsl, msl or spirv.
    #[arg(long)]
    lang: ShaderLanguage,
    /// A lens file whose constants are baked in (`VISPHERE_LENS`, `visphere_project`,
    /// `visphere_unproject`).
    #[arg(long)]
    lens: Option<PathBuf>,
    /// Write here instead of stdout (`-`: stdout).
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// Replace the output if it exists.
    #[arg(long)]
    overwrite: bool,
}

pub(crate) fn run(args: &ShaderArgs) -> anyhow::Result<Exit> {
    let lens = match &args.lens {
        Some(path) => match load_lens(path)? {
            Lens::Universal(lens) => Some(CalibratedLens::from(&lens)),
            Lens::Calibrated(lens) => Some(lens),
            Lens::VectorMap(_) => anyhow::bail!(
                "{}: a vector-map lens has no shader of its model; sample its map as a texture",
                path.display()
            ),
        },
        None => None,
    };
    let model = match (&args.model, &lens) {
        (Some(model), _) => model.clone(),
        (None, Some(lens)) => lens.model.name().to_string(),
        (None, None) => "universal".to_string(),
    };
    if let (Some(lens_path), Some(lens)) = (&args.lens, &lens)
        && lens.model.name() != model
    {
        anyhow::bail!(
            "{}: a {} lens, but --model {model}",
            lens_path.display(),
            lens.model.name()
        );
    }
    let shader = export_lens_shader(&model, lens.as_ref(), args.lang)?;
    let bytes = match &shader {
        ExportedShader::Text(text) => text.clone().into_bytes(),
        ExportedShader::SpirV(words) => words.iter().flat_map(|w| w.to_le_bytes()).collect(),
    };
    match super::output::file_or_stdout(args.output.as_deref()) {
        Some(path) => {
            let overwrite = Overwrite::from_flag(args.overwrite);
            let inputs: Vec<&std::path::Path> = args.lens.iter().map(PathBuf::as_path).collect();
            check_output(path, &inputs, overwrite)?;
            write_atomically(path, overwrite, |w| {
                w.write_all(&bytes).map_err(|e| visphere::Error::Io {
                    path: path.to_path_buf(),
                    error: e,
                })
            })?;
            errln!("visphere: wrote {} ({} bytes)", path.display(), bytes.len());
        }
        None => {
            if matches!(shader, ExportedShader::SpirV(_)) && std::io::stdout().is_terminal() {
                anyhow::bail!("SPIR-V is binary: give -o FILE or redirect stdout");
            }
            super::output::write_stdout(&bytes)?;
        }
    }
    Ok(Exit::Success)
}

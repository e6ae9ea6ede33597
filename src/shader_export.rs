// SPDX-License-Identifier: MIT OR Apache-2.0
//! The lens shaders for other engines (`visphere shader`): the very WGSL visphere runs — the
//! lens module (`shaders/shared/lens.wgsl`, every model's module it imports) and the `lens_map`
//! kernel as an entry point — translated by naga's back ends to WGSL, GLSL, HLSL, MSL or SPIR-V,
//! so an engine computes what visphere computes.
//!
//! The functions keep their WGSL names: `lens_pixel_to_direction(lens, pixel)` (pixel → unit
//! direction, `valid` false outside the domain), `lens_direction_to_pixel(lens, direction)` and,
//! with its Jacobian, `lens_direction_to_pixel_with_jacobian`, taking a `Lens` struct (model id,
//! size, fx fy cx cy, skew and the model's parameters; `LensGpu` in `src/gpu/uniforms.rs`
//! documents each slot). With a lens baked in, the module also has
//! `VISPHERE_LENS` (the constants) and `visphere_unproject(pixel)` / `visphere_project(direction)`,
//! which the exported entry point then calls. Frames: OpenCV pixels (the top-left pixel's centre
//! at (0, 0)) and the OpenCV camera (x right, y down, z forward).
//!
//! GLSL is written as `#version 450 core` (OpenGL 4.5, or Vulkan GLSL) with explicit bindings;
//! HLSL for shader model 5.1; MSL 1.2; SPIR-V 1.0. The entry point is the batch kernel (`main`, 64 threads, one
//! point each; bindings as in `shaders/lens_map.wgsl`).

use crate::error::{Error, Result};
use crate::gpu::shader::{compose, kernel};
use crate::lens::CalibratedLens;

/// Lens models the exported module evaluates, as `--model` names them (all of them: one module
/// holds every model).
pub const MODELS: [&str; 8] = crate::lens::models::MODEL_NAMES;

/// A language `visphere shader` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShaderLanguage {
    /// WGSL, as naga writes it back.
    Wgsl,
    /// GLSL 4.50 core, explicit bindings.
    Glsl,
    /// HLSL, shader model 5.1.
    Hlsl,
    /// Metal Shading Language.
    Msl,
    /// SPIR-V words.
    SpirV,
}

impl std::str::FromStr for ShaderLanguage {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "wgsl" => Ok(ShaderLanguage::Wgsl),
            "glsl" => Ok(ShaderLanguage::Glsl),
            "hlsl" => Ok(ShaderLanguage::Hlsl),
            "msl" => Ok(ShaderLanguage::Msl),
            "spirv" | "spv" => Ok(ShaderLanguage::SpirV),
            other => Err(format!(
                "unknown language `{other}` (wgsl, glsl, hlsl, msl, spirv)"
            )),
        }
    }
}

/// An exported shader.
#[derive(Clone, Debug, PartialEq)]
pub enum ExportedShader {
    /// Source text.
    Text(String),
    /// SPIR-V words.
    SpirV(Vec<u32>),
}

/// A WGSL float literal that reads back as exactly `v`.
fn float_literal(v: f32) -> String {
    let text = format!("{v:?}");
    if text.contains(['.', 'e', 'E']) {
        format!("{text}f")
    } else {
        format!("{text}.0f")
    }
}

/// `vec4<f32>(a, b, c, d)` with exact literals.
fn vec4_literal(v: [f32; 4]) -> String {
    let parts: Vec<String> = v.iter().map(|x| float_literal(*x)).collect();
    format!("vec4<f32>({})", parts.join(", "))
}

/// The WGSL of the lens module and the batch kernel, with `lens` baked in when given; `model`
/// must name the lens's model.
pub fn lens_shader_wgsl(model: &str, lens: Option<&CalibratedLens>) -> Result<String> {
    if !MODELS.contains(&model) {
        return Err(Error::InvalidInput(format!(
            "unknown lens model `{model}`; models with a shader: {}",
            MODELS.join(", ")
        )));
    }
    let mut source = compose(kernel("lens_map")?)?;
    if let Some(lens) = lens {
        if lens.model.name() != model {
            return Err(Error::InvalidInput(format!(
                "the lens is a `{}` lens, but the model asked for is `{model}`",
                lens.model.name()
            )));
        }
        let gpu = crate::gpu::uniforms::LensGpu::from(lens);
        let [c0, c1, c2] = gpu.coefficients;
        source.push_str(&format!(
            "\n// visphere: the lens baked in ({}).\n\
             const VISPHERE_LENS: Lens = Lens({}u, {}u, {}u, 0u, {}, {}, array<vec4<f32>, 3>({}, {}, {}));\n\
             fn visphere_unproject(pixel: vec2<f32>) -> LensRay {{\n    return lens_pixel_to_direction(VISPHERE_LENS, pixel);\n}}\n\
             fn visphere_project(direction: vec3<f32>) -> LensPixel {{\n    return lens_direction_to_pixel(VISPHERE_LENS, direction);\n}}\n",
            lens.describe(),
            gpu.model,
            gpu.width,
            gpu.height,
            vec4_literal(gpu.focal_centre),
            vec4_literal(gpu.head),
            vec4_literal(c0),
            vec4_literal(c1),
            vec4_literal(c2),
        ));
        // The entry point calls the baked functions, so every back end keeps them.
        source = source
            .replace(
                "lens_pixel_to_direction(params.lens, p.xy)",
                "visphere_unproject(p.xy)",
            )
            .replace(
                "lens_direction_to_pixel(params.lens, p.xyz)",
                "visphere_project(p.xyz)",
            );
    }
    Ok(source)
}

/// Parses and validates visphere's own WGSL: a failure is a fault of visphere's shaders.
fn module_of(source: &str) -> Result<(naga::Module, naga::valid::ModuleInfo)> {
    let module = naga::front::wgsl::parse_str(source)
        .map_err(|e| Error::Shader(e.emit_to_string(source)))?;
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .map_err(|e| Error::Shader(e.emit_to_string(source)))?;
    Ok((module, info))
}

fn back_end(language: &str, error: impl std::fmt::Display) -> Error {
    Error::Shader(format!("naga's {language} back end: {error}"))
}

/// `model`'s lens shader (with `lens` baked in when given) in `language`.
pub fn export_lens_shader(
    model: &str,
    lens: Option<&CalibratedLens>,
    language: ShaderLanguage,
) -> Result<ExportedShader> {
    let source = lens_shader_wgsl(model, lens)?;
    let (module, info) = module_of(&source)?;
    let header = format!(
        "visphere {} lens shader ({model}): {}",
        env!("CARGO_PKG_VERSION"),
        lens.map_or("the lens is a uniform".to_string(), |l| format!(
            "{} baked in",
            l.describe()
        ))
    );
    Ok(match language {
        ShaderLanguage::Wgsl => ExportedShader::Text(format!(
            "// {header}\n{}",
            naga::back::wgsl::write_string(&module, &info, naga::back::wgsl::WriterFlags::empty())
                .map_err(|e| back_end("WGSL", e))?
        )),
        ShaderLanguage::Glsl => {
            let mut out = String::new();
            // Bindings 0, 1, 2 of group 0 keep their numbers (`layout(binding = N)`).
            let binding_map = (0..3u8)
                .map(|binding| {
                    (
                        naga::ResourceBinding {
                            group: 0,
                            binding: u32::from(binding),
                        },
                        binding,
                    )
                })
                .collect();
            let options = naga::back::glsl::Options {
                version: naga::back::glsl::Version::Desktop(450),
                binding_map,
                ..Default::default()
            };
            let pipeline = naga::back::glsl::PipelineOptions {
                shader_stage: naga::ShaderStage::Compute,
                entry_point: "main".into(),
                multiview: None,
            };
            naga::back::glsl::Writer::new(
                &mut out,
                &module,
                &info,
                &options,
                &pipeline,
                naga::proc::BoundsCheckPolicies::default(),
            )
            .and_then(|mut writer| writer.write())
            .map_err(|e| back_end("GLSL", e))?;
            // GLSL's first line must be #version: the header goes after it.
            let (version, rest) = out.split_once('\n').unwrap_or((&out, ""));
            ExportedShader::Text(format!("{version}\n// {header}\n{rest}"))
        }
        ShaderLanguage::Hlsl => {
            let mut out = String::new();
            let options = naga::back::hlsl::Options {
                fake_missing_bindings: true,
                ..Default::default()
            };
            let pipeline = naga::back::hlsl::PipelineOptions::default();
            naga::back::hlsl::Writer::new(&mut out, &options, &pipeline)
                .write(&module, &info, None)
                .map_err(|e| back_end("HLSL", e))?;
            ExportedShader::Text(format!("// {header}\n{out}"))
        }
        ShaderLanguage::Msl => {
            let (out, _) = naga::back::msl::write_string(
                &module,
                &info,
                &naga::back::msl::Options::default(),
                &naga::back::msl::PipelineOptions::default(),
            )
            .map_err(|e| back_end("MSL", e))?;
            ExportedShader::Text(format!("// {header}\n{out}"))
        }
        ShaderLanguage::SpirV => ExportedShader::SpirV(
            naga::back::spv::write_vec(&module, &info, &naga::back::spv::Options::default(), None)
                .map_err(|e| back_end("SPIR-V", e))?,
        ),
    })
}

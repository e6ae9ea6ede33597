// SPDX-License-Identifier: MIT OR Apache-2.0
//! The exported lens shaders compute what visphere computes: WGSL, SPIR-V and GLSL exports
//! compiled back by naga's own front ends and run through wgpu against the f64 CPU model (with
//! the lens as a uniform and baked in), HLSL and MSL checked for the functions (no compiler for
//! them here); and the `visphere shader` command.

mod common;

use std::borrow::Cow;

use common::cli::{visphere, write};
use glam::{DVec2, DVec3};
use rand::{Rng, SeedableRng};
use visphere::gpu::uniforms::{LensGpu, LensMapParamsGpu};
use visphere::lens::models::{CameraModel, DoubleSphere, Kb4};
use visphere::lens::{CalibratedLens, FovAxis, Intrinsics, Lens, UniversalLens};
use visphere::shader_export::{ExportedShader, ShaderLanguage, export_lens_shader};
use wgpu::util::DeviceExt;

/// As `tests/gpu_vs_cpu.rs` states for the kernel the export is made of.
const ANGLE_TOLERANCE_RAD: f64 = 2e-6;
const PIXEL_TOLERANCE_PX: f64 = 5e-4;

fn validate(module: &naga::Module, what: &str) {
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(module)
    .unwrap_or_else(|e| panic!("{what} does not validate: {e:?}"));
}

/// Runs the exported module's `main` in `mode` (0 unproject, 1 project) over `points`.
fn run_export(
    gpu: &visphere::gpu::GpuContext,
    source: wgpu::ShaderSource<'_>,
    lens: &CalibratedLens,
    points: &[[f32; 4]],
    mode: u32,
) -> Vec<[f32; 4]> {
    let device = &gpu.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("exported lens shader"),
        source,
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("exported lens shader"),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let params = LensMapParamsGpu {
        lens: LensGpu::from(lens),
        count: points.len() as u32,
        mode,
        pad: [0; 2],
    };
    let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::bytes_of(&params),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let input = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(points),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let bytes = std::mem::size_of_val(points) as u64;
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: bytes,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups((points.len() as u32).div_ceil(64), 1, 1);
    }
    encoder.copy_buffer_to_buffer(&output, 0, &staging, 0, bytes);
    gpu.queue.submit([encoder.finish()]);
    let slice = staging.slice(..);
    slice.map_async(wgpu::MapMode::Read, |_| {});
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    let data = bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&slice.get_mapped_range().unwrap());
    staging.unmap();
    data
}

/// The worst angle (unprojection) and pixel distance (projection) between an export run on the
/// GPU and the f64 model.
fn check_against_model(
    gpu: &visphere::gpu::GpuContext,
    shader: impl Fn() -> wgpu::ShaderSource<'static>,
    lens: &CalibratedLens,
    what: &str,
) {
    let any = Lens::Calibrated(*lens);
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let pixels: Vec<DVec2> = (0..2000)
        .map(|_| {
            DVec2::new(
                rng.random_range(-0.5..f64::from(lens.width()) - 0.5),
                rng.random_range(-0.5..f64::from(lens.height()) - 0.5),
            )
        })
        .collect();
    let points: Vec<[f32; 4]> = pixels
        .iter()
        .map(|p| [p.x as f32, p.y as f32, 0.0, 0.0])
        .collect();
    let rays = run_export(gpu, shader(), lens, &points, 0);
    let mut directions = Vec::new();
    let mut worst_angle = 0.0f64;
    for (pixel, got) in pixels.iter().zip(&rays) {
        let model = any.pixel_to_direction(*pixel);
        assert_eq!(model.is_some(), got[3] > 0.5, "{what}: validity at {pixel}");
        if let Some(model) = model {
            let got = DVec3::new(got[0].into(), got[1].into(), got[2].into());
            worst_angle = worst_angle.max(common::angle_between(model, got));
            directions.push(model);
        }
    }
    let points: Vec<[f32; 4]> = directions
        .iter()
        .map(|d| [d.x as f32, d.y as f32, d.z as f32, 0.0])
        .collect();
    let projected = run_export(gpu, shader(), lens, &points, 1);
    let mut worst_px = 0.0f64;
    for (direction, got) in directions.iter().zip(&projected) {
        let model = any.direction_to_pixel(*direction).unwrap();
        assert!(got[3] > 0.5, "{what}: {direction} has no pixel");
        worst_px = worst_px.max((model - DVec2::new(got[0].into(), got[1].into())).length());
    }
    eprintln!("{what}: worst {worst_angle:.2e} rad, {worst_px:.2e} px");
    assert!(
        worst_angle < ANGLE_TOLERANCE_RAD,
        "{what}: {worst_angle} rad"
    );
    assert!(worst_px < PIXEL_TOLERANCE_PX, "{what}: {worst_px} px");
}

#[test]
fn exported_wgsl_and_spirv_compute_what_the_model_computes() {
    let intrinsics = Intrinsics {
        fx: 230.0,
        fy: 228.5,
        cx: 321.0,
        cy: 238.5,
        skew: 0.0,
        width: 640,
        height: 480,
    };
    let lenses = [
        UniversalLens::from_fov(0.0, 200.0, FovAxis::Horizontal, 640, 480)
            .unwrap()
            .into(),
        UniversalLens::from_fov(-0.5, 230.0, FovAxis::Diagonal, 500, 500)
            .unwrap()
            .into(),
        UniversalLens::from_fov(1.0, 100.0, FovAxis::Horizontal, 320, 200)
            .unwrap()
            .into(),
        CalibratedLens::new(
            CameraModel::Kb4(Kb4::new([0.03, -0.01, 0.002, -0.0002]).unwrap()),
            intrinsics,
        )
        .unwrap(),
        CalibratedLens::new(
            CameraModel::DoubleSphere(DoubleSphere::new(-0.2, 0.58).unwrap()),
            Intrinsics {
                fx: 160.0,
                fy: 160.0,
                ..intrinsics
            },
        )
        .unwrap(),
    ];
    for lens in &lenses {
        let model = lens.model.name();
        for baked in [None, Some(lens)] {
            let label = format!("{} baked={}", lens.describe(), baked.is_some());
            let ExportedShader::Text(wgsl) =
                export_lens_shader(model, baked, ShaderLanguage::Wgsl).unwrap()
            else {
                panic!("WGSL is text");
            };
            let module = naga::front::wgsl::parse_str(&wgsl).unwrap();
            validate(&module, "exported WGSL");
            let ExportedShader::SpirV(words) =
                export_lens_shader(model, baked, ShaderLanguage::SpirV).unwrap()
            else {
                panic!("SPIR-V is words");
            };
            let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
            let module =
                naga::front::spv::parse_u8_slice(&bytes, &naga::front::spv::Options::default())
                    .unwrap();
            validate(&module, "exported SPIR-V");
            let Some(gpu) = common::gpu() else { continue };
            let text = wgsl.clone();
            check_against_model(
                gpu,
                move || wgpu::ShaderSource::Wgsl(Cow::Owned(text.clone())),
                lens,
                &format!("WGSL {label}"),
            );
            let spirv = words.clone();
            check_against_model(
                gpu,
                move || wgpu::ShaderSource::SpirV(Cow::Owned(spirv.clone())),
                lens,
                &format!("SPIR-V {label}"),
            );
        }
    }
}

#[test]
fn glsl_compiles_back_and_runs_and_hlsl_msl_hold_the_functions() {
    let lens: CalibratedLens = UniversalLens::from_fov(0.25, 250.0, FovAxis::Horizontal, 800, 600)
        .unwrap()
        .into();
    let model = "universal";
    for baked in [None, Some(&lens)] {
        let ExportedShader::Text(glsl) =
            export_lens_shader(model, baked, ShaderLanguage::Glsl).unwrap()
        else {
            panic!("GLSL is text");
        };
        assert!(glsl.starts_with("#version 450 core\n"), "{}", &glsl[..40]);
        let module = naga::front::glsl::Frontend::default()
            .parse(
                &naga::front::glsl::Options::from(naga::ShaderStage::Compute),
                &glsl,
            )
            .unwrap_or_else(|e| panic!("exported GLSL does not parse back: {e:?}"));
        validate(&module, "exported GLSL");
        // And run on the GPU against the model, as the WGSL and SPIR-V are.
        if let Some(gpu) = common::gpu() {
            let text = glsl.clone();
            check_against_model(
                gpu,
                move || wgpu::ShaderSource::Glsl {
                    shader: Cow::Owned(text.clone()),
                    stage: naga::ShaderStage::Compute,
                    defines: &[],
                },
                &lens,
                &format!("GLSL baked={}", baked.is_some()),
            );
        }
        for language in [ShaderLanguage::Hlsl, ShaderLanguage::Msl] {
            let ExportedShader::Text(text) = export_lens_shader(model, baked, language).unwrap()
            else {
                panic!("{language:?} is text");
            };
            for name in ["lens_pixel_to_direction", "lens_direction_to_pixel"] {
                assert!(text.contains(name), "{language:?} lacks {name}");
            }
            if baked.is_some() {
                assert!(text.contains("VISPHERE_LENS") && text.contains("visphere_project"));
            }
        }
    }
    assert!(export_lens_shader("kb9", None, ShaderLanguage::Wgsl).is_err());
}

#[test]
fn shader_command_writes_every_language() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "lens.toml",
        "k = 0.5\nwidth = 640\nheight = 480\nfov_deg = 220.0\n",
    );
    for lang in ["wgsl", "glsl", "hlsl", "msl"] {
        let run = visphere(d, &["shader", "--lang", lang, "--lens", "lens.toml"]).success();
        assert!(run.stdout().contains("VISPHERE_LENS"), "{lang}");
    }
    visphere(d, &["shader", "--lang", "spirv", "-o", "lens.spv"]).success();
    let bytes = std::fs::read(d.join("lens.spv")).unwrap();
    assert_eq!(
        &bytes[..4],
        &0x0723_0203u32.to_le_bytes(),
        "the SPIR-V magic number"
    );
    let run = visphere(d, &["shader", "--lang", "cuda"]);
    assert_eq!(run.code(), 2, "{}", run.stderr());
    let run = visphere(d, &["shader", "--lang", "wgsl", "--model", "kb9"]);
    assert_eq!(run.code(), 1);
    assert!(run.stderr().contains("kb9"), "{}", run.stderr());
}

/// Whether `tool` is on PATH; with `VISPHERE_REQUIRE_TOOLS=1` (as `.ci/run` sets where it
/// installed them) a missing one fails the test instead of skipping it.
fn have_tool(tool: &str) -> bool {
    let found = std::process::Command::new(tool)
        .arg("--version")
        .output()
        .is_ok();
    if !found {
        assert!(
            std::env::var("VISPHERE_REQUIRE_TOOLS").map_or(true, |v| v != "1"),
            "VISPHERE_REQUIRE_TOOLS=1 but {tool} is not installed"
        );
        eprintln!("notice: {tool} is not installed; skipping its check");
    }
    found
}

#[test]
fn khronos_validators_accept_the_exports() {
    let dir = tempfile::tempdir().unwrap();
    let lens: CalibratedLens = UniversalLens::from_fov(-0.25, 240.0, FovAxis::Horizontal, 640, 480)
        .unwrap()
        .into();
    let model = "universal";
    for (name, baked) in [("uniform", None), ("baked", Some(&lens))] {
        if have_tool("spirv-val") {
            let ExportedShader::SpirV(words) =
                export_lens_shader(model, baked, ShaderLanguage::SpirV).unwrap()
            else {
                panic!("SPIR-V is words");
            };
            let path = dir.path().join(format!("{name}.spv"));
            std::fs::write(
                &path,
                words
                    .iter()
                    .flat_map(|w| w.to_le_bytes())
                    .collect::<Vec<u8>>(),
            )
            .unwrap();
            let run = std::process::Command::new("spirv-val")
                .arg(&path)
                .output()
                .unwrap();
            assert!(
                run.status.success(),
                "spirv-val {name}: {}",
                String::from_utf8_lossy(&run.stderr)
            );
        }
        if have_tool("glslangValidator") {
            let ExportedShader::Text(glsl) =
                export_lens_shader(model, baked, ShaderLanguage::Glsl).unwrap()
            else {
                panic!("GLSL is text");
            };
            let source = dir.path().join(format!("{name}.comp"));
            std::fs::write(&source, glsl).unwrap();
            let compiled = dir.path().join(format!("{name}-glslang.spv"));
            let run = std::process::Command::new("glslangValidator")
                .arg("-V")
                .arg(&source)
                .arg("-o")
                .arg(&compiled)
                .output()
                .unwrap();
            assert!(
                run.status.success(),
                "glslangValidator {name}: {}",
                String::from_utf8_lossy(&run.stdout)
            );
        }
    }
}

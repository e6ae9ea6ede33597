// SPDX-License-Identifier: MIT OR Apache-2.0
//! GPU round trips of every struct shared with WGSL: the host writes the struct, a probe entry
//! point appended to the kernel's own composed source copies each field's bits out, and the
//! bytes must come back unchanged. A field at the wrong offset on either side fails here.

mod common;

use visphere::gpu::shader::{compose, kernel};
use visphere::gpu::uniforms::{BakeParamsGpu, UniversalLensGpu};
use wgpu::util::DeviceExt;

/// Runs `probe` (appended to `kernel_name`'s source; it writes the kernel's output buffer) with
/// `uniform` at binding 0, returning the first `words` u32 words of binding `out_binding`.
fn probe(
    kernel_name: &str,
    probe: &str,
    uniform: &[u8],
    out_binding: u32,
    words: usize,
) -> Option<Vec<u32>> {
    probe_with_inputs(kernel_name, probe, uniform, &[], out_binding, words)
}

/// As [`probe`], with read-only storage buffers `inputs` (binding, bytes) bound too.
fn probe_with_inputs(
    kernel_name: &str,
    probe: &str,
    uniform: &[u8],
    inputs: &[(u32, &[u8])],
    out_binding: u32,
    words: usize,
) -> Option<Vec<u32>> {
    let gpu = common::gpu()?;
    let source = compose(kernel(kernel_name).unwrap()).unwrap() + probe;
    let device = &gpu.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("layout probe"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("layout probe"),
        layout: None,
        module: &module,
        entry_point: Some("probe"),
        compilation_options: Default::default(),
        cache: None,
    });
    let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: uniform,
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let size = (words * 4).next_multiple_of(16) as u64;
    let out = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let input_buffers: Vec<(u32, wgpu::Buffer)> = inputs
        .iter()
        .map(|(binding, bytes)| {
            let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytes,
                usage: wgpu::BufferUsages::STORAGE,
            });
            (*binding, buffer)
        })
        .collect();
    let mut entries = vec![
        wgpu::BindGroupEntry {
            binding: 0,
            resource: params.as_entire_binding(),
        },
        wgpu::BindGroupEntry {
            binding: out_binding,
            resource: out.as_entire_binding(),
        },
    ];
    entries.extend(
        input_buffers
            .iter()
            .map(|(binding, buffer)| wgpu::BindGroupEntry {
                binding: *binding,
                resource: buffer.as_entire_binding(),
            }),
    );
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &entries,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }
    encoder.copy_buffer_to_buffer(&out, 0, &staging, 0, size);
    gpu.queue.submit([encoder.finish()]);
    staging.slice(..).map_async(wgpu::MapMode::Read, |_| {});
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    let words_back: Vec<u32> =
        bytemuck::cast_slice(&staging.slice(..).get_mapped_range().unwrap()).to_vec();
    Some(words_back[..words].to_vec())
}

#[test]
fn bake_params_round_trip() {
    let params = BakeParamsGpu {
        lens: UniversalLensGpu {
            k: -0.375,
            focal_px: 612.25,
            cx: 1919.5,
            cy: 1079.5,
            theta_max: 3.0,
            theta_max_inclusive: 1,
            width: 3840,
            height: 2160,
        },
        origin: [7, 1234],
        size: [3840, 517],
    };
    let probe_source = r#"
@compute @workgroup_size(1)
fn probe() {
    let l = params.lens;
    band[0] = vec4<f32>(l.k, l.focal_px, l.cx, l.cy);
    band[1] = vec4<f32>(l.theta_max, bitcast<f32>(l.theta_max_inclusive), bitcast<f32>(l.width), bitcast<f32>(l.height));
    band[2] = bitcast<vec4<f32>>(vec4<u32>(params.origin, params.size));
}
"#;
    let Some(words) = probe("bake", probe_source, bytemuck::bytes_of(&params), 1, 12) else {
        return;
    };
    let expected: &[u32] = bytemuck::cast_slice(bytemuck::bytes_of(&params));
    assert_eq!(std::mem::size_of::<BakeParamsGpu>(), 48);
    assert_eq!(words, expected);
}

/// The pose kernel's three structs in one trip: the probe copies `PoseParams` and two `Quad`s
/// into a `PoseRecord`, field by field, and the host compares bytes with the record it expects.
#[test]
fn pose_structs_round_trip() {
    use visphere::gpu::uniforms::{PoseParamsGpu, PoseRecordGpu, QuadGpu};
    let params = PoseParamsGpu {
        lens: UniversalLensGpu {
            k: 0.25,
            focal_px: 700.5,
            cx: 959.5,
            cy: 539.5,
            theta_max: 3.1,
            theta_max_inclusive: 1,
            width: 1920,
            height: 1080,
        },
        marker_width: 0.2,
        marker_height: 0.1,
        quad_count: 2,
        method: 77,
    };
    let quads = [
        QuadGpu {
            ab: [1.0, 2.0, 3.0, 4.0],
            cd: [5.0, 6.0, 7.0, 8.0],
        },
        QuadGpu {
            ab: [9.0, 10.0, 11.0, 12.0],
            cd: [13.0, 14.0, 15.0, 16.0],
        },
    ];
    let probe = r#"
@compute @workgroup_size(1)
fn probe() {
    let l = params.lens;
    var r: PoseRecord;
    r.best_row0 = vec4<f32>(l.k, l.focal_px, l.cx, l.cy);
    r.best_row1 = vec4<f32>(l.theta_max, bitcast<f32>(l.theta_max_inclusive), bitcast<f32>(l.width), bitcast<f32>(l.height));
    r.best_row2 = vec4<f32>(params.marker_width, params.marker_height, bitcast<f32>(params.quad_count), bitcast<f32>(params.method));
    r.second_row0 = quads[0].ab;
    r.second_row1 = quads[0].cd;
    r.second_row2 = quads[1].ab;
    r.fit = quads[1].cd;
    r.info = vec4<u32>(7u, 8u, 9u, 10u);
    records[0] = r;
}
"#;
    let Some(words) = probe_with_inputs(
        "pose",
        probe,
        bytemuck::bytes_of(&params),
        &[(1, bytemuck::cast_slice(&quads))],
        2,
        std::mem::size_of::<PoseRecordGpu>() / 4,
    ) else {
        return;
    };
    let record: PoseRecordGpu = bytemuck::pod_read_unaligned(bytemuck::cast_slice(&words));
    let p: &[f32] = bytemuck::cast_slice(bytemuck::bytes_of(&params));
    let expected = PoseRecordGpu {
        best: [
            [p[0], p[1], p[2], p[3]],
            [p[4], p[5], p[6], p[7]],
            [p[8], p[9], p[10], p[11]],
        ],
        second: [quads[0].ab, quads[0].cd, quads[1].ab],
        fit: quads[1].cd,
        info: [7, 8, 9, 10],
    };
    assert_eq!(std::mem::size_of::<PoseParamsGpu>(), 48);
    assert_eq!(std::mem::size_of::<PoseRecordGpu>(), 128);
    assert_eq!(bytemuck::bytes_of(&record), bytemuck::bytes_of(&expected));
}

#[test]
fn warp_reproject_and_remap_params_round_trip() {
    use visphere::gpu::uniforms::{RemapParamsGpu, ReprojectParamsGpu, WarpParamsGpu};
    let lens = |k: f32, w: u32| UniversalLensGpu {
        k,
        focal_px: 500.25,
        cx: 10.5,
        cy: 20.5,
        theta_max: 3.0,
        theta_max_inclusive: 1,
        width: w,
        height: 77,
    };
    let warp = WarpParamsGpu {
        rows: [
            [1.0, 2.0, 3.0, 0.0],
            [4.0, 5.0, 6.0, 0.0],
            [7.0, 8.0, 9.0, 0.0],
        ],
        source_size: [640, 480],
        output_size: [320, 240],
        background: [0.1, 0.2, 0.3, 0.4],
    };
    let warp_probe = r#"
@compute @workgroup_size(1)
fn probe() {
    let p = params;
    let f = array<f32, 16>(p.row0.x, p.row0.y, p.row0.z, p.row0.w, p.row1.x, p.row1.y, p.row1.z, p.row1.w,
        p.row2.x, p.row2.y, p.row2.z, p.row2.w, bitcast<f32>(p.source_size.x), bitcast<f32>(p.source_size.y),
        bitcast<f32>(p.output_size.x), bitcast<f32>(p.output_size.y));
    for (var i = 0u; i < 16u; i++) {
        output_pixels[i] = bitcast<u32>(f[i]);
    }
    output_pixels[16] = bitcast<u32>(p.background.x);
    output_pixels[17] = bitcast<u32>(p.background.y);
    output_pixels[18] = bitcast<u32>(p.background.z);
    output_pixels[19] = bitcast<u32>(p.background.w);
}
"#;
    let Some(words) = probe("warp", warp_probe, bytemuck::bytes_of(&warp), 2, 20) else {
        return;
    };
    assert_eq!(std::mem::size_of::<WarpParamsGpu>(), 80);
    assert_eq!(
        words,
        bytemuck::cast_slice::<_, u32>(bytemuck::bytes_of(&warp))
    );

    let reproject = ReprojectParamsGpu {
        input_lens: lens(0.25, 1000),
        view_lens: lens(1.0, 2000),
        rows: [
            [1.0, 2.0, 3.0, 0.0],
            [4.0, 5.0, 6.0, 0.0],
            [7.0, 8.0, 9.0, 0.0],
        ],
        output_size: [800, 600],
        view_kind: 1,
        pad0: 5,
    };
    // The reprojection kernel's output is array<vec2<f32>>: two words per entry.
    let reproject_probe = r#"
fn put(i: u32, word: u32) {
    if i % 2u == 0u {
        map[i / 2u].x = bitcast<f32>(word);
    } else {
        map[i / 2u].y = bitcast<f32>(word);
    }
}

fn lens_words(l: UniversalLens, base: u32) {
    put(base, bitcast<u32>(l.k));
    put(base + 1u, bitcast<u32>(l.focal_px));
    put(base + 2u, bitcast<u32>(l.cx));
    put(base + 3u, bitcast<u32>(l.cy));
    put(base + 4u, bitcast<u32>(l.theta_max));
    put(base + 5u, l.theta_max_inclusive);
    put(base + 6u, l.width);
    put(base + 7u, l.height);
}

@compute @workgroup_size(1)
fn probe() {
    let p = params;
    lens_words(p.input_lens, 0u);
    lens_words(p.view_lens, 8u);
    let rows = array<vec4<f32>, 3>(p.row0, p.row1, p.row2);
    for (var i = 0u; i < 3u; i++) {
        put(16u + 4u * i, bitcast<u32>(rows[i].x));
        put(17u + 4u * i, bitcast<u32>(rows[i].y));
        put(18u + 4u * i, bitcast<u32>(rows[i].z));
        put(19u + 4u * i, bitcast<u32>(rows[i].w));
    }
    put(28u, p.output_size.x);
    put(29u, p.output_size.y);
    put(30u, p.view_kind);
    put(31u, p.pad0);
}
"#;
    let Some(words) = probe(
        "reproject",
        reproject_probe,
        bytemuck::bytes_of(&reproject),
        1,
        32,
    ) else {
        return;
    };
    assert_eq!(std::mem::size_of::<ReprojectParamsGpu>(), 128);
    assert_eq!(
        words,
        bytemuck::cast_slice::<_, u32>(bytemuck::bytes_of(&reproject))
    );

    let remap = RemapParamsGpu {
        source_size: [11, 12],
        output_size: [13, 14],
        background: [0.5, 0.25, 0.125, 1.0],
        tile_origin: [21, 22],
        tile_size: [23, 24],
        core_min: [-1.0, 2.5],
        core_max: [3.5, 4.5],
        supersample: 3,
        write_background: 1,
        pad: [7, 8],
    };
    let remap_probe = r#"
@compute @workgroup_size(1)
fn probe() {
    output_pixels[0] = params.source_size.x;
    output_pixels[1] = params.source_size.y;
    output_pixels[2] = params.output_size.x;
    output_pixels[3] = params.output_size.y;
    output_pixels[4] = bitcast<u32>(params.background.x);
    output_pixels[5] = bitcast<u32>(params.background.y);
    output_pixels[6] = bitcast<u32>(params.background.z);
    output_pixels[7] = bitcast<u32>(params.background.w);
    output_pixels[8] = params.tile_origin.x;
    output_pixels[9] = params.tile_origin.y;
    output_pixels[10] = params.tile_size.x;
    output_pixels[11] = params.tile_size.y;
    output_pixels[12] = bitcast<u32>(params.core_min.x);
    output_pixels[13] = bitcast<u32>(params.core_min.y);
    output_pixels[14] = bitcast<u32>(params.core_max.x);
    output_pixels[15] = bitcast<u32>(params.core_max.y);
    output_pixels[16] = params.supersample;
    output_pixels[17] = params.write_background;
    output_pixels[18] = params.pad0;
    output_pixels[19] = params.pad1;
}
"#;
    let Some(words) = probe("remap", remap_probe, bytemuck::bytes_of(&remap), 2, 20) else {
        return;
    };
    assert_eq!(std::mem::size_of::<RemapParamsGpu>(), 80);
    assert_eq!(
        words,
        bytemuck::cast_slice::<_, u32>(bytemuck::bytes_of(&remap))
    );
}

#[test]
fn scene_params_round_trip() {
    use visphere::gpu::uniforms::SceneParamsGpu;
    let params = SceneParamsGpu {
        view_lens: UniversalLensGpu {
            k: 0.5,
            focal_px: 300.0,
            cx: 1.5,
            cy: 2.5,
            theta_max: 3.0,
            theta_max_inclusive: 0,
            width: 64,
            height: 48,
        },
        rows: [
            [1.0, 2.0, 3.0, 0.0],
            [4.0, 5.0, 6.0, 0.0],
            [7.0, 8.0, 9.0, 0.0],
        ],
        camera: [0.1, 0.2, 0.3, 0.0],
        output_size: [64, 48],
        view_kind: 1,
        scene_kind: 2,
        supersample: 3,
        pad: [7, 8, 9],
    };
    let probe_source = r#"
@compute @workgroup_size(1)
fn probe() {
    let p = params;
    let l = p.view_lens;
    output_pixels[0] = bitcast<u32>(l.k);
    output_pixels[1] = bitcast<u32>(l.focal_px);
    output_pixels[2] = bitcast<u32>(l.cx);
    output_pixels[3] = bitcast<u32>(l.cy);
    output_pixels[4] = bitcast<u32>(l.theta_max);
    output_pixels[5] = l.theta_max_inclusive;
    output_pixels[6] = l.width;
    output_pixels[7] = l.height;
    let v = array<vec4<f32>, 4>(p.row0, p.row1, p.row2, p.camera);
    for (var i = 0u; i < 4u; i++) {
        output_pixels[8u + 4u * i] = bitcast<u32>(v[i].x);
        output_pixels[9u + 4u * i] = bitcast<u32>(v[i].y);
        output_pixels[10u + 4u * i] = bitcast<u32>(v[i].z);
        output_pixels[11u + 4u * i] = bitcast<u32>(v[i].w);
    }
    output_pixels[24] = p.output_size.x;
    output_pixels[25] = p.output_size.y;
    output_pixels[26] = p.view_kind;
    output_pixels[27] = p.scene_kind;
    output_pixels[28] = p.supersample;
    output_pixels[29] = p.pad0;
    output_pixels[30] = p.pad1;
    output_pixels[31] = p.pad2;
}
"#;
    let Some(words) = probe("scene", probe_source, bytemuck::bytes_of(&params), 1, 32) else {
        return;
    };
    assert_eq!(std::mem::size_of::<SceneParamsGpu>(), 128);
    assert_eq!(
        words,
        bytemuck::cast_slice::<_, u32>(bytemuck::bytes_of(&params))
    );
}

#[test]
fn lens_map_params_round_trip() {
    use visphere::gpu::uniforms::LensMapParamsGpu;
    let params = LensMapParamsGpu {
        lens: UniversalLensGpu {
            k: -0.5,
            focal_px: 410.0,
            cx: 11.5,
            cy: 12.5,
            theta_max: 2.5,
            theta_max_inclusive: 1,
            width: 320,
            height: 200,
        },
        count: 77,
        mode: 1,
        pad: [5, 6],
    };
    let probe_source = r#"
@compute @workgroup_size(1)
fn probe() {
    let l = params.lens;
    mapped[0] = bitcast<vec4<f32>>(vec4<u32>(bitcast<u32>(l.k), bitcast<u32>(l.focal_px), bitcast<u32>(l.cx), bitcast<u32>(l.cy)));
    mapped[1] = bitcast<vec4<f32>>(vec4<u32>(bitcast<u32>(l.theta_max), l.theta_max_inclusive, l.width, l.height));
    mapped[2] = bitcast<vec4<f32>>(vec4<u32>(params.count, params.mode, params.pad0, params.pad1));
    let unused = points[0];
}
"#;
    let points = [0u8; 16];
    let Some(words) = probe_with_inputs(
        "lens_map",
        probe_source,
        bytemuck::bytes_of(&params),
        &[(1, &points)],
        2,
        12,
    ) else {
        return;
    };
    assert_eq!(std::mem::size_of::<LensMapParamsGpu>(), 48);
    assert_eq!(
        words,
        bytemuck::cast_slice::<_, u32>(bytemuck::bytes_of(&params))
    );
}

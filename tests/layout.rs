// SPDX-License-Identifier: MIT OR Apache-2.0
//! GPU round trips of every struct shared with WGSL: the host writes the struct, a probe entry
//! point appended to the kernel's own composed source copies each field's bits out, and the
//! bytes must come back unchanged. A field at the wrong offset on either side fails here.

mod common;

use visphere::gpu::shader::{compose, kernel};
use visphere::gpu::uniforms::{BakeParamsGpu, LensGpu};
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

/// A lens with a distinct value in every word, so a field at the wrong offset shows.
fn test_lens(seed: f32, model: u32) -> LensGpu {
    let f = |i: f32| seed + i * 0.125;
    LensGpu {
        model,
        width: 3840 + model,
        height: 2160 + model,
        pad0: 99,
        focal_centre: [f(1.0), f(2.0), f(3.0), f(4.0)],
        head: [f(5.0), f(6.0), f(7.0), f(8.0)],
        coefficients: [
            [f(9.0), f(10.0), f(11.0), f(12.0)],
            [f(13.0), f(14.0), f(15.0), f(16.0)],
            [f(17.0), f(18.0), f(19.0), f(20.0)],
        ],
    }
}

/// WGSL appended to every probe: a `Lens` as six vec4s of its bits.
const LENS_WORDS: &str = r#"
fn lens_vec4s(l: Lens) -> array<vec4<f32>, 6> {
    return array<vec4<f32>, 6>(
        bitcast<vec4<f32>>(vec4<u32>(l.model, l.width, l.height, l.pad0)),
        l.focal_centre, l.head, l.coefficients[0], l.coefficients[1], l.coefficients[2]);
}
"#;

#[test]
fn lens_is_96_bytes() {
    assert_eq!(std::mem::size_of::<LensGpu>(), 96);
}

#[test]
fn bake_params_round_trip() {
    let params = BakeParamsGpu {
        lens: test_lens(0.5, 2),
        origin: [7, 1234],
        size: [3840, 517],
    };
    let probe_source = LENS_WORDS.to_string()
        + r#"
@compute @workgroup_size(1)
fn probe() {
    let l = lens_vec4s(params.lens);
    for (var i = 0u; i < 6u; i++) {
        band[i] = l[i];
    }
    band[6] = bitcast<vec4<f32>>(vec4<u32>(params.origin, params.size));
}
"#;
    let Some(words) = probe("bake", &probe_source, bytemuck::bytes_of(&params), 1, 28) else {
        return;
    };
    let expected: &[u32] = bytemuck::cast_slice(bytemuck::bytes_of(&params));
    assert_eq!(std::mem::size_of::<BakeParamsGpu>(), 112);
    assert_eq!(words, expected);
}

/// The pose kernel's three structs in one trip: the probe copies `PoseParams` into record 0 and
/// two `Quad`s into record 1, field by field, and the host compares bytes.
#[test]
fn pose_structs_round_trip() {
    use visphere::gpu::uniforms::{PoseParamsGpu, PoseRecordGpu, QuadGpu};
    let params = PoseParamsGpu {
        lens: test_lens(1.5, 1),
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
    let probe = LENS_WORDS.to_string()
        + r#"
@compute @workgroup_size(1)
fn probe() {
    let l = lens_vec4s(params.lens);
    var r: PoseRecord;
    r.best_row0 = l[0];
    r.best_row1 = l[1];
    r.best_row2 = l[2];
    r.second_row0 = l[3];
    r.second_row1 = l[4];
    r.second_row2 = l[5];
    r.fit = vec4<f32>(params.marker_width, params.marker_height, bitcast<f32>(params.quad_count), bitcast<f32>(params.method));
    r.info = vec4<u32>(7u, 8u, 9u, 10u);
    records[0] = r;
    var q: PoseRecord;
    q.best_row0 = quads[0].ab;
    q.best_row1 = quads[0].cd;
    q.best_row2 = quads[1].ab;
    q.second_row0 = quads[1].cd;
    records[1] = q;
}
"#;
    let Some(words) = probe_with_inputs(
        "pose",
        &probe,
        bytemuck::bytes_of(&params),
        &[(1, bytemuck::cast_slice(&quads))],
        2,
        2 * std::mem::size_of::<PoseRecordGpu>() / 4,
    ) else {
        return;
    };
    let p: &[u32] = bytemuck::cast_slice(bytemuck::bytes_of(&params));
    assert_eq!(&words[..28], p);
    assert_eq!(&words[28..32], &[7, 8, 9, 10]);
    let q: &[u32] = bytemuck::cast_slice(&quads);
    assert_eq!(&words[32..48], q);
    assert_eq!(std::mem::size_of::<PoseParamsGpu>(), 112);
    assert_eq!(std::mem::size_of::<PoseRecordGpu>(), 128);
}
#[test]
fn warp_reproject_and_remap_params_round_trip() {
    use visphere::gpu::uniforms::{RemapParamsGpu, ReprojectParamsGpu, WarpParamsGpu};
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
        input_lens: test_lens(0.25, 3),
        view_lens: test_lens(10.0, 4),
        rows: [
            [1.0, 2.0, 3.0, 0.0],
            [4.0, 5.0, 6.0, 0.0],
            [7.0, 8.0, 9.0, 0.0],
        ],
        output_size: [800, 600],
        view_kind: 1,
        input_kind: 5,
        input_map: visphere::gpu::uniforms::VectorMapShapeGpu {
            width: 6,
            height: 7,
            face_cells: 8,
            coarse_stride: 9,
            covers_all: 10,
            pad: [11, 12, 13],
        },
    };
    // The reprojection kernel's output is array<vec2<f32>>: two words per entry.
    let reproject_probe = LENS_WORDS.to_string()
        + r#"
fn put(i: u32, word: u32) {
    if i % 2u == 0u {
        map[i / 2u].x = bitcast<f32>(word);
    } else {
        map[i / 2u].y = bitcast<f32>(word);
    }
}

fn put4(base: u32, v: vec4<f32>) {
    put(base, bitcast<u32>(v.x));
    put(base + 1u, bitcast<u32>(v.y));
    put(base + 2u, bitcast<u32>(v.z));
    put(base + 3u, bitcast<u32>(v.w));
}

@compute @workgroup_size(1)
fn probe() {
    let p = params;
    let a = lens_vec4s(p.input_lens);
    let b = lens_vec4s(p.view_lens);
    for (var i = 0u; i < 6u; i++) {
        put4(4u * i, a[i]);
        put4(24u + 4u * i, b[i]);
    }
    put4(48u, p.row0);
    put4(52u, p.row1);
    put4(56u, p.row2);
    put(60u, p.output_size.x);
    put(61u, p.output_size.y);
    put(62u, p.view_kind);
    put(63u, p.input_kind);
    put(64u, p.input_map.width);
    put(65u, p.input_map.height);
    put(66u, p.input_map.face_cells);
    put(67u, p.input_map.coarse_stride);
    put(68u, p.input_map.covers_all);
    put(69u, p.input_map.pad0);
    put(70u, p.input_map.pad1);
    put(71u, p.input_map.pad2);
}
"#;
    let Some(words) = probe(
        "reproject",
        &reproject_probe,
        bytemuck::bytes_of(&reproject),
        1,
        72,
    ) else {
        return;
    };
    assert_eq!(std::mem::size_of::<ReprojectParamsGpu>(), 288);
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
        view_lens: test_lens(2.0, 7),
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
        marker_count: 7,
        pad: [8, 9],
    };
    let probe_source = LENS_WORDS.to_string()
        + r#"
@compute @workgroup_size(1)
fn probe() {
    let p = params;
    let l = lens_vec4s(p.view_lens);
    let v = array<vec4<f32>, 10>(l[0], l[1], l[2], l[3], l[4], l[5], p.row0, p.row1, p.row2, p.camera);
    for (var i = 0u; i < 10u; i++) {
        output_pixels[4u * i] = bitcast<u32>(v[i].x);
        output_pixels[1u + 4u * i] = bitcast<u32>(v[i].y);
        output_pixels[2u + 4u * i] = bitcast<u32>(v[i].z);
        output_pixels[3u + 4u * i] = bitcast<u32>(v[i].w);
    }
    output_pixels[40] = p.output_size.x;
    output_pixels[41] = p.output_size.y;
    output_pixels[42] = p.view_kind;
    output_pixels[43] = p.scene_kind;
    output_pixels[44] = p.supersample;
    output_pixels[45] = p.marker_count;
    output_pixels[46] = p.pad1;
    output_pixels[47] = p.pad2;
}
"#;
    let Some(words) = probe("scene", &probe_source, bytemuck::bytes_of(&params), 1, 48) else {
        return;
    };
    assert_eq!(std::mem::size_of::<SceneParamsGpu>(), 192);
    assert_eq!(
        words,
        bytemuck::cast_slice::<_, u32>(bytemuck::bytes_of(&params))
    );
}

#[test]
fn scene_marker_round_trip() {
    use visphere::gpu::uniforms::{SceneMarkerGpu, SceneParamsGpu};
    let card = |seed: f32| SceneMarkerGpu {
        x_axis: [seed, seed + 1.0, seed + 2.0, 0.3],
        y_down: [seed + 3.0, seed + 4.0, seed + 5.0, 1.0],
        out: [seed + 6.0, seed + 7.0, seed + 8.0, 6.0],
        centre: [seed + 9.0, seed + 10.0, seed + 11.0, seed + 12.0],
        bits: [0xDEAD_BEEF, 0x0123_4567, 5, 6],
    };
    let cards = [card(0.5), card(20.25)];
    let probe_source = r#"
@compute @workgroup_size(1)
fn probe() {
    for (var k = 0u; k < 2u; k++) {
        let m = markers[k];
        let v = array<vec4<f32>, 4>(m.x_axis, m.y_down, m.out, m.centre);
        for (var i = 0u; i < 4u; i++) {
            output_pixels[20u * k + 4u * i] = bitcast<u32>(v[i].x);
            output_pixels[20u * k + 4u * i + 1u] = bitcast<u32>(v[i].y);
            output_pixels[20u * k + 4u * i + 2u] = bitcast<u32>(v[i].z);
            output_pixels[20u * k + 4u * i + 3u] = bitcast<u32>(v[i].w);
        }
        output_pixels[20u * k + 16u] = m.bits.x;
        output_pixels[20u * k + 17u] = m.bits.y;
        output_pixels[20u * k + 18u] = m.bits.z;
        output_pixels[20u * k + 19u] = m.bits.w;
    }
    output_pixels[40] = params.marker_count;
}
"#;
    let params = SceneParamsGpu {
        marker_count: 2,
        ..SceneParamsGpu::default()
    };
    let Some(words) = probe_with_inputs(
        "scene",
        probe_source,
        bytemuck::bytes_of(&params),
        &[(2, bytemuck::cast_slice(&cards))],
        1,
        41,
    ) else {
        return;
    };
    assert_eq!(std::mem::size_of::<SceneMarkerGpu>(), 80);
    assert_eq!(words[..40], *bytemuck::cast_slice::<_, u32>(&cards));
    assert_eq!(words[40], 2);
}

#[test]
fn lens_map_params_round_trip() {
    use visphere::gpu::uniforms::LensMapParamsGpu;
    let params = LensMapParamsGpu {
        lens: test_lens(3.0, 5),
        count: 77,
        mode: 1,
        pad: [5, 6],
    };
    let probe_source = LENS_WORDS.to_string()
        + r#"
@compute @workgroup_size(1)
fn probe() {
    let l = lens_vec4s(params.lens);
    for (var i = 0u; i < 6u; i++) {
        mapped[i] = l[i];
    }
    mapped[6] = bitcast<vec4<f32>>(vec4<u32>(params.count, params.mode, params.pad0, params.pad1));
    let unused = points[0];
}
"#;
    let points = [0u8; 16];
    let Some(words) = probe_with_inputs(
        "lens_map",
        &probe_source,
        bytemuck::bytes_of(&params),
        &[(1, &points)],
        2,
        28,
    ) else {
        return;
    };
    assert_eq!(std::mem::size_of::<LensMapParamsGpu>(), 112);
    assert_eq!(
        words,
        bytemuck::cast_slice::<_, u32>(bytemuck::bytes_of(&params))
    );
}

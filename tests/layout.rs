// SPDX-License-Identifier: MIT OR Apache-2.0
//! GPU round trips of every struct shared with WGSL: the host writes the struct, a probe entry
//! point appended to the kernel's own composed source copies each field's bits out, and the
//! bytes must come back unchanged. A field at the wrong offset on either side fails here.

mod common;

use visphere::gpu::shader::{compose, kernel};
use visphere::gpu::uniforms::{BakeParamsGpu, UniversalLensGpu};
use wgpu::util::DeviceExt;

/// Runs `probe` (appended to `kernel_name`'s source; it writes `band[0..n]`) with `uniform` at
/// binding 0, returning the first `words` u32 words of binding 1.
fn probe(kernel_name: &str, probe: &str, uniform: &[u8], words: usize) -> Option<Vec<u32>> {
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
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: params.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: out.as_entire_binding(),
            },
        ],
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
    let Some(words) = probe("bake", probe_source, bytemuck::bytes_of(&params), 12) else {
        return;
    };
    let expected: &[u32] = bytemuck::cast_slice(bytemuck::bytes_of(&params));
    assert_eq!(std::mem::size_of::<BakeParamsGpu>(), 48);
    assert_eq!(words, expected);
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/scene.wgsl`: the test scene rendered through any view on the GPU. CPU
//! twin and the scene's definition: [`crate::cpu::scene`].

use glam::DVec3;
use wgpu::util::DeviceExt;

use super::GpuContext;
use super::readback::ResultBuffer;
use super::uniforms::{SceneParamsGpu, UniversalLensGpu};
use crate::cpu::sampling::PackedImage;
use crate::error::{Error, Result};
use crate::view::{Projection, View};

/// `@workgroup_size(16, 16)` in scene.wgsl; if changing, also change it there.
const WORKGROUP_EDGE: u32 = 16;
const LABEL: &str = "visphere.scene";

/// The scene kernel's pipeline.
pub(crate) struct ScenePipeline {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

impl ScenePipeline {
    pub(crate) fn new(device: &wgpu::Device) -> Result<Self> {
        let pipeline = GpuContext::build_pipeline(device, "scene")?;
        let layout = pipeline.get_bind_group_layout(0);
        Ok(ScenePipeline { pipeline, layout })
    }
}

/// The scene through `view` from `camera` (room frame, metres), on the GPU.
pub fn scene(context: &GpuContext, view: &View, camera: DVec3) -> Result<PackedImage> {
    let (width, height) = (view.width(), view.height());
    let bytes = u64::from(width) * u64::from(height) * 4;
    let device = &context.device;
    if bytes == 0 || bytes > device.limits().max_storage_buffer_binding_size {
        return Err(Error::Unsupported(format!(
            "a {width}x{height} scene exceeds this GPU's buffer binding"
        )));
    }
    let (view_lens, view_kind) = match view.projection {
        Projection::Universal(l) => (UniversalLensGpu::from(&l), 0),
        Projection::Equirectangular { .. } => (UniversalLensGpu::default(), 1),
    };
    let params = SceneParamsGpu {
        view_lens,
        rows: view
            .rotation
            .transpose()
            .to_cols_array_2d()
            .map(|r| [r[0] as f32, r[1] as f32, r[2] as f32, 0.0]),
        camera: [camera.x as f32, camera.y as f32, camera.z as f32, 0.0],
        output_size: [width, height],
        view_kind,
        pad0: 0,
    };
    let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(LABEL),
        contents: bytemuck::bytes_of(&params),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let output = ResultBuffer::new(context, LABEL, bytes);
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(LABEL),
        layout: &context.kernels.scene.layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: output.storage().as_entire_binding(),
            },
        ],
    });
    let mut encoder =
        device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(LABEL) });
    {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(LABEL),
            timestamp_writes: None,
        });
        pass.set_pipeline(&context.kernels.scene.pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups(
            width.div_ceil(WORKGROUP_EDGE),
            height.div_ceil(WORKGROUP_EDGE),
            1,
        );
    }
    output.encode_copy(&mut encoder, bytes);
    context.queue.submit([encoder.finish()]);
    let pixels = output.read(context, bytes, bytemuck::pod_collect_to_vec::<u8, u32>)?;
    Ok(PackedImage {
        width,
        height,
        pixels,
    })
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/reproject.wgsl`: the reprojection map of a universal input lens and a
//! view, on the GPU. CPU twin: [`crate::cpu::reproject`] (which also takes vector-map lenses).

use super::GpuContext;
use super::readback::ResultBuffer;
use super::uniforms::{ReprojectParamsGpu, UniversalLensGpu};
use crate::error::{Error, Result};
use crate::lens::UniversalLens;
use crate::view::{Projection, ReprojectionMap, View};

/// `@workgroup_size(16, 16)` in reproject.wgsl; if changing, also change it there.
const WORKGROUP_EDGE: u32 = 16;
const LABEL: &str = "visphere.reproject";

/// The reprojection kernel's pipeline.
pub(crate) struct ReprojectPipeline {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

impl ReprojectPipeline {
    pub(crate) fn new(device: &wgpu::Device) -> Result<Self> {
        let pipeline = GpuContext::build_pipeline(device, "reproject")?;
        let layout = pipeline.get_bind_group_layout(0);
        Ok(ReprojectPipeline { pipeline, layout })
    }
}

/// The map from `view`'s pixels to pixels of pictures taken through `lens`, computed on the GPU.
pub fn reproject_map(
    context: &GpuContext,
    lens: &UniversalLens,
    view: &View,
) -> Result<ReprojectionMap> {
    let (width, height) = (view.width(), view.height());
    let bytes = u64::from(width) * u64::from(height) * 8;
    let device = &context.device;
    if bytes == 0 || bytes > device.limits().max_storage_buffer_binding_size {
        return Err(Error::Unsupported(format!(
            "a {width}x{height} reprojection map exceeds this GPU's buffer binding"
        )));
    }
    let (view_lens, view_kind) = match view.projection {
        Projection::Universal(l) => (UniversalLensGpu::from(&l), 0),
        Projection::Equirectangular { .. } => (UniversalLensGpu::default(), 1),
    };
    let params = ReprojectParamsGpu {
        input_lens: UniversalLensGpu::from(lens),
        view_lens,
        rows: view
            .rotation
            .transpose()
            .to_cols_array_2d()
            .map(|r| [r[0] as f32, r[1] as f32, r[2] as f32, 0.0]),
        output_size: [width, height],
        view_kind,
        pad0: 0,
    };
    let uniform = wgpu::util::DeviceExt::create_buffer_init(
        device,
        &wgpu::util::BufferInitDescriptor {
            label: Some(LABEL),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        },
    );
    let output = ResultBuffer::new(context, LABEL, bytes);
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(LABEL),
        layout: &context.kernels.reproject.layout,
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
        pass.set_pipeline(&context.kernels.reproject.pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups(
            width.div_ceil(WORKGROUP_EDGE),
            height.div_ceil(WORKGROUP_EDGE),
            1,
        );
    }
    output.encode_copy(&mut encoder, bytes);
    context.queue.submit([encoder.finish()]);
    let coords = output.read(context, bytes, bytemuck::pod_collect_to_vec::<u8, [f32; 2]>)?;
    Ok(ReprojectionMap {
        width,
        height,
        source_width: lens.width,
        source_height: lens.height,
        coords,
    })
}

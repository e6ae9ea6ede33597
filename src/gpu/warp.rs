// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/warp.wgsl`: a picture warped by a homography on the GPU. CPU twin:
//! [`crate::cpu::warp`].

use glam::DMat3;
use wgpu::util::DeviceExt;

use super::GpuContext;
use super::uniforms::WarpParamsGpu;
use crate::cpu::sampling::PackedImage;
use crate::error::{Error, Result};
use crate::sampling::{Background, Filter};

/// `@workgroup_size(16, 16)` in warp.wgsl; if changing, also change it there.
const WORKGROUP_EDGE: u32 = 16;
const LABEL: &str = "visphere.warp";

/// The warp kernel's pipeline.
pub(crate) struct WarpPipeline {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

impl WarpPipeline {
    pub(crate) fn new(device: &wgpu::Device) -> Result<Self> {
        let pipeline = GpuContext::build_pipeline(device, "warp")?;
        let layout = pipeline.get_bind_group_layout(0);
        Ok(WarpPipeline { pipeline, layout })
    }
}

/// Warps `source` into a `width` x `height` picture on the GPU; `homography` maps output pixels
/// to source pixels.
pub fn warp(
    context: &GpuContext,
    source: &PackedImage,
    homography: &DMat3,
    width: u32,
    height: u32,
    filter: Filter,
    background: Background,
) -> Result<PackedImage> {
    let device = &context.device;
    let limit = device.limits().max_storage_buffer_binding_size;
    let out_bytes = u64::from(width) * u64::from(height) * 4;
    let in_bytes = source.pixels.len() as u64 * 4;
    if out_bytes > limit || in_bytes > limit || width == 0 || height == 0 {
        return Err(Error::Unsupported(format!(
            "a {}x{} to {width}x{height} warp exceeds this GPU's {limit}-byte buffer binding",
            source.width, source.height
        )));
    }
    let rows = homography
        .transpose()
        .to_cols_array_2d()
        .map(|r| [r[0] as f32, r[1] as f32, r[2] as f32, 0.0]);
    let params = WarpParamsGpu {
        rows,
        source_size: [source.width, source.height],
        output_size: [width, height],
        background: background.0,
        filter: filter as u32,
        pad: [0; 3],
    };
    let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("visphere.warp.params"),
        contents: bytemuck::bytes_of(&params),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let input = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("visphere.warp.source"),
        contents: bytemuck::cast_slice(&source.pixels),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let output_usage = if context.unified_memory {
        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::MAP_READ
    } else {
        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC
    };
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("visphere.warp.output"),
        size: out_bytes,
        usage: output_usage,
        mapped_at_creation: false,
    });
    let staging = (!context.unified_memory).then(|| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("visphere.warp.staging"),
            size: out_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("visphere.warp.bind_group"),
        layout: &context.kernels.warp.layout,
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
    let mut encoder =
        device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(LABEL) });
    {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(LABEL),
            timestamp_writes: None,
        });
        pass.set_pipeline(&context.kernels.warp.pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups(
            width.div_ceil(WORKGROUP_EDGE),
            height.div_ceil(WORKGROUP_EDGE),
            1,
        );
    }
    if let Some(staging) = &staging {
        encoder.copy_buffer_to_buffer(&output, 0, staging, 0, out_bytes);
    }
    context.queue.submit([encoder.finish()]);
    let readable = staging.as_ref().unwrap_or(&output);
    let slice = readable.slice(..);
    slice.map_async(wgpu::MapMode::Read, |_| {});
    context.wait(LABEL)?;
    let pixels = {
        let view = slice.get_mapped_range().map_err(|e| Error::Gpu {
            kernel: LABEL,
            reason: e.to_string(),
        })?;
        bytemuck::pod_collect_to_vec::<u8, u32>(&view)
    };
    readable.unmap();
    Ok(PackedImage {
        width,
        height,
        pixels,
    })
}

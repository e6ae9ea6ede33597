// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/warp.wgsl`: a picture warped by a homography on the GPU. CPU twin:
//! [`crate::cpu::warp`].

use glam::DMat3;

use super::GpuContext;
use super::readback::ResultBuffer;
use super::uniforms::WarpParamsGpu;
use crate::cpu::sampling::PackedImage;
use crate::error::{Error, Result};
use crate::sampling::{Background, Filter};

/// `@workgroup_size(16, 16)` in warp.wgsl; if changing, also change it there.
const WORKGROUP_EDGE: u32 = 16;
const LABEL: &str = "visphere.warp";

/// The warp kernel's pipelines, one per filter (the `filter_kind` override), sharing one layout.
pub(crate) struct WarpPipeline {
    pipelines: [wgpu::ComputePipeline; 4],
    layout: wgpu::BindGroupLayout,
}

impl WarpPipeline {
    pub(crate) fn new(device: &wgpu::Device) -> Result<Self> {
        let storage = |read_only| wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty,
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("visphere.warp.layout"),
            entries: &[
                entry(
                    0,
                    wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                ),
                entry(
                    1,
                    wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                ),
                entry(2, storage(false)),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("visphere.warp.pipeline_layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let build = |filter: Filter| {
            GpuContext::build_pipeline_with(
                device,
                "warp",
                Some(&pipeline_layout),
                &[("filter_kind", f64::from(filter as u32))],
            )
        };
        let pipelines = [
            build(Filter::Nearest)?,
            build(Filter::Bilinear)?,
            build(Filter::Bicubic)?,
            build(Filter::Lanczos3)?,
        ];
        Ok(WarpPipeline { pipelines, layout })
    }
}

/// A warp prepared on the GPU for one source and output size: buffers allocated once, so a batch
/// of pictures of that size pays for allocation (and first-touch page faults) once.
pub struct GpuWarper<'a> {
    context: &'a GpuContext,
    source_size: (u32, u32),
    output_size: (u32, u32),
    uniform: wgpu::Buffer,
    input: wgpu::Texture,
    output: ResultBuffer,
    bind_group: wgpu::BindGroup,
}

impl<'a> GpuWarper<'a> {
    /// Allocates the buffers for `source_size` → `output_size` warps.
    pub fn new(
        context: &'a GpuContext,
        source_size: (u32, u32),
        output_size: (u32, u32),
    ) -> Result<Self> {
        let device = &context.device;
        let limit = device.limits().max_storage_buffer_binding_size;
        let out_bytes = u64::from(output_size.0) * u64::from(output_size.1) * 4;
        let in_bytes = u64::from(source_size.0) * u64::from(source_size.1) * 4;
        if out_bytes > limit || in_bytes > limit || out_bytes == 0 || in_bytes == 0 {
            return Err(Error::Unsupported(format!(
                "a {}x{} to {}x{} warp exceeds this GPU's {limit}-byte buffer binding",
                source_size.0, source_size.1, output_size.0, output_size.1
            )));
        }
        let uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("visphere.warp.params"),
            size: std::mem::size_of::<WarpParamsGpu>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let max_side = device.limits().max_texture_dimension_2d;
        if source_size.0 > max_side || source_size.1 > max_side {
            return Err(Error::Unsupported(format!(
                "a {}x{} picture exceeds this GPU's {max_side}-pixel texture limit",
                source_size.0, source_size.1
            )));
        }
        let input = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("visphere.warp.source"),
            size: wgpu::Extent3d {
                width: source_size.0,
                height: source_size.1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let input_view = input.create_view(&wgpu::TextureViewDescriptor::default());
        let output = ResultBuffer::new(context, LABEL, out_bytes);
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
                    resource: wgpu::BindingResource::TextureView(&input_view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: output.storage().as_entire_binding(),
                },
            ],
        });
        Ok(GpuWarper {
            context,
            source_size,
            output_size,
            uniform,
            input,
            output,
            bind_group,
        })
    }

    /// Warps `source` (of the prepared size); `homography` maps output pixels to source pixels.
    pub fn warp(
        &self,
        source: &PackedImage,
        homography: &DMat3,
        filter: Filter,
        background: Background,
    ) -> Result<PackedImage> {
        if (source.width, source.height) != self.source_size {
            return Err(Error::Unsupported(format!(
                "this warper takes {}x{} pictures, not {}x{}",
                self.source_size.0, self.source_size.1, source.width, source.height
            )));
        }
        let (width, height) = self.output_size;
        let rows = homography
            .transpose()
            .to_cols_array_2d()
            .map(|r| [r[0] as f32, r[1] as f32, r[2] as f32, 0.0]);
        let params = WarpParamsGpu {
            rows,
            source_size: [source.width, source.height],
            output_size: [width, height],
            background: background.0,
        };
        let queue = &self.context.queue;
        queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&params));
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.input,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(&source.pixels),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(source.width * 4),
                rows_per_image: Some(source.height),
            },
            wgpu::Extent3d {
                width: source.width,
                height: source.height,
                depth_or_array_layers: 1,
            },
        );
        let device = &self.context.device;
        let mut encoder =
            device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(LABEL) });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(LABEL),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.context.kernels.warp.pipelines[filter as usize]);
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.dispatch_workgroups(
                width.div_ceil(WORKGROUP_EDGE),
                height.div_ceil(WORKGROUP_EDGE),
                1,
            );
        }
        let out_bytes = u64::from(width) * u64::from(height) * 4;
        self.output.encode_copy(&mut encoder, out_bytes);
        queue.submit([encoder.finish()]);
        let pixels = self.output.read(
            self.context,
            out_bytes,
            bytemuck::pod_collect_to_vec::<u8, u32>,
        )?;
        Ok(PackedImage {
            width,
            height,
            pixels,
        })
    }
}

/// Warps `source` into a `width` x `height` picture on the GPU; `homography` maps output pixels
/// to source pixels. For many pictures of one size, prepare a [`GpuWarper`] instead.
pub fn warp(
    context: &GpuContext,
    source: &PackedImage,
    homography: &DMat3,
    width: u32,
    height: u32,
    filter: Filter,
    background: Background,
) -> Result<PackedImage> {
    GpuWarper::new(context, (source.width, source.height), (width, height))?
        .warp(source, homography, filter, background)
}

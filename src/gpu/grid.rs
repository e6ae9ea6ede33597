// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side shared by the kernels that take a uniform at binding 0, write one output buffer at
//! binding 1, read any further storage buffers at bindings 2, 3, ..., and run one invocation per
//! output pixel in 16 x 16 workgroups (`reproject.wgsl`, `scene.wgsl`).

use wgpu::util::DeviceExt;

use super::GpuContext;
use super::readback::ResultBuffer;
use crate::error::{Error, Result};

/// `@workgroup_size(16, 16)` of these kernels; if changing, also change it there.
const WORKGROUP_EDGE: u32 = 16;

/// A per-pixel kernel's pipeline.
pub(crate) struct GridKernel {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    label: &'static str,
}

impl GridKernel {
    pub(crate) fn new(device: &wgpu::Device, name: &str) -> Result<Self> {
        let label = super::shader::kernel(name)?.label;
        let pipeline = GpuContext::build_pipeline(device, name)?;
        let layout = pipeline.get_bind_group_layout(0);
        Ok(GridKernel {
            pipeline,
            layout,
            label,
        })
    }

    /// Runs the kernel over `size` pixels with `params` and the read-only storage buffers
    /// `inputs` at bindings 2, 3, ... (each non-empty and within one binding), returning one `T`
    /// a pixel, row-major.
    pub(crate) fn run_with_inputs<T: bytemuck::Pod>(
        &self,
        context: &GpuContext,
        params: &[u8],
        inputs: &[&[u8]],
        size: (u32, u32),
    ) -> Result<Vec<T>> {
        let device = &context.device;
        for input in inputs {
            let bytes = input.len() as u64;
            if bytes == 0 || bytes > device.limits().max_storage_buffer_binding_size {
                return Err(Error::DeviceLimit {
                    kernel: self.label,
                    reason: format!(
                        "an input of {bytes} bytes does not fit the {}-byte buffer binding",
                        device.limits().max_storage_buffer_binding_size
                    ),
                });
            }
        }
        let out_bytes = u64::from(size.0) * u64::from(size.1) * std::mem::size_of::<T>() as u64;
        if out_bytes == 0 || out_bytes > device.limits().max_storage_buffer_binding_size {
            return Err(Error::DeviceLimit {
                kernel: self.label,
                reason: format!(
                    "a {}x{} output of {out_bytes} bytes exceeds the {}-byte buffer binding",
                    size.0,
                    size.1,
                    device.limits().max_storage_buffer_binding_size
                ),
            });
        }
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(self.label),
            contents: params,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let output = ResultBuffer::new(context, self.label, out_bytes);
        let input_buffers: Vec<wgpu::Buffer> = inputs
            .iter()
            .map(|bytes| {
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(self.label),
                    contents: bytes,
                    usage: wgpu::BufferUsages::STORAGE,
                })
            })
            .collect();
        let mut buffers = vec![&uniform, output.storage()];
        buffers.extend(input_buffers.iter());
        let bind_group = super::bind_buffers(device, self.label, &self.layout, &buffers);
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some(self.label),
        });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(self.label),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups(
                size.0.div_ceil(WORKGROUP_EDGE),
                size.1.div_ceil(WORKGROUP_EDGE),
                1,
            );
        }
        output.encode_copy(&mut encoder, out_bytes);
        context.queue.submit([encoder.finish()]);
        output.read(context, out_bytes, bytemuck::pod_collect_to_vec::<u8, T>)
    }
}

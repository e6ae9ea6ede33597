// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/remap.wgsl`: pictures sampled through a reprojection map on the GPU,
//! the map uploaded once for a whole batch. CPU twin: [`crate::cpu::remap`].

use wgpu::util::DeviceExt;

use super::GpuContext;
use super::sampling::SamplingRun;
use super::uniforms::RemapParamsGpu;
use crate::cpu::sampling::PackedImage;
use crate::error::{Error, Result};
use crate::sampling::{Background, Filter};
use crate::view::ReprojectionMap;

/// A map uploaded to the GPU with the buffers to remap pictures of its source size through it.
pub struct GpuRemapper<'a> {
    context: &'a GpuContext,
    run: SamplingRun,
    params: RemapParamsGpu,
    // Kept alive for the bind group.
    _map: wgpu::Buffer,
}

impl<'a> GpuRemapper<'a> {
    /// Uploads `map` and allocates the buffers.
    pub fn new(
        context: &'a GpuContext,
        map: &ReprojectionMap,
        background: Background,
    ) -> Result<Self> {
        let device = &context.device;
        let bytes = map.coords.len() as u64 * 8;
        if bytes == 0 || bytes > device.limits().max_storage_buffer_binding_size {
            return Err(Error::Unsupported(format!(
                "a {}x{} map exceeds this GPU's buffer binding",
                map.width, map.height
            )));
        }
        let map_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("visphere.remap.map"),
            contents: bytemuck::cast_slice(&map.coords),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let uniform_size = std::mem::size_of::<RemapParamsGpu>() as u64;
        let sizes = (
            (map.source_width, map.source_height),
            (map.width, map.height),
        );
        let run = SamplingRun::new(
            context,
            &context.kernels.remap,
            uniform_size,
            sizes.0,
            sizes.1,
            Some(&map_buffer),
        )?;
        let params = RemapParamsGpu {
            source_size: [map.source_width, map.source_height],
            output_size: [map.width, map.height],
            background: background.0,
        };
        Ok(GpuRemapper {
            context,
            run,
            params,
            _map: map_buffer,
        })
    }

    /// One picture through the map.
    pub fn remap(&self, source: &PackedImage, filter: Filter) -> Result<PackedImage> {
        self.run.run(
            self.context,
            &self.context.kernels.remap,
            bytemuck::bytes_of(&self.params),
            source,
            filter,
        )
    }
}

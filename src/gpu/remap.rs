// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/remap.wgsl`: pictures sampled through a reprojection map on the GPU,
//! the map uploaded once for a whole batch; 8-bit, 16-bit and float pictures. CPU twin:
//! [`crate::cpu::remap`].

use std::cell::RefCell;

use wgpu::util::DeviceExt;

use super::GpuContext;
use super::sampling::{Depth, SamplingRun, Source};
use super::uniforms::RemapParamsGpu;
use crate::cpu::sampling::{FloatImage, PackedImage};
use crate::error::{Error, Result};
use crate::sampling::{Background, Filter};
use crate::view::ReprojectionMap;

/// A map uploaded to the GPU, with the buffers to remap pictures of its source size through it
/// (allocated at the first picture of each depth).
pub struct GpuRemapper<'a> {
    context: &'a GpuContext,
    map: wgpu::Buffer,
    sizes: ((u32, u32), (u32, u32)),
    params: RemapParamsGpu,
    runs: RefCell<Vec<(Depth, SamplingRun)>>,
}

impl<'a> GpuRemapper<'a> {
    /// Uploads `map`.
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
        let params = RemapParamsGpu {
            source_size: [map.source_width, map.source_height],
            output_size: [map.width, map.height],
            background: background.0,
            supersample: 1,
            pad: [0; 3],
        };
        let sizes = (
            (map.source_width, map.source_height),
            (map.width, map.height),
        );
        Ok(GpuRemapper {
            context,
            map: map_buffer,
            sizes,
            params,
            runs: RefCell::new(Vec::new()),
        })
    }

    /// Takes `n` x `n` samples a pixel (see `supersampled` in remap.wgsl); 1 by default.
    #[must_use]
    pub fn with_supersample(mut self, n: u32) -> Self {
        self.params.supersample = n.max(1);
        self
    }

    fn run(&self, source: Source<'_>, filter: Filter) -> Result<Vec<u32>> {
        let depth = source.depth();
        let mut runs = self.runs.borrow_mut();
        if !runs.iter().any(|(d, _)| *d == depth) {
            let uniform_size = std::mem::size_of::<RemapParamsGpu>() as u64;
            let run = SamplingRun::new(
                self.context,
                &self.context.kernels.remap,
                uniform_size,
                self.sizes.0,
                self.sizes.1,
                depth,
                Some(&self.map),
            )?;
            runs.push((depth, run));
        }
        let run = &runs
            .iter()
            .find(|(d, _)| *d == depth)
            .map(|(_, r)| r)
            .ok_or_else(|| Error::Unsupported("no run".into()))?;
        run.run(
            self.context,
            &self.context.kernels.remap,
            bytemuck::bytes_of(&self.params),
            source,
            filter,
        )
    }

    /// An 8-bit picture through the map.
    pub fn remap(&self, source: &PackedImage, filter: Filter) -> Result<PackedImage> {
        let pixels = self.run(Source::Packed(source), filter)?;
        Ok(PackedImage {
            width: self.sizes.1.0,
            height: self.sizes.1.1,
            pixels,
        })
    }

    /// A 16-bit (`unit_range`) or float picture through the map.
    pub fn remap_float(&self, source: &FloatImage, filter: Filter) -> Result<FloatImage> {
        let words = self.run(Source::Float(source), filter)?;
        let pixels = if source.unit_range {
            words
                .chunks_exact(2)
                .map(|w| {
                    let unpack = |v: u32| {
                        [
                            f32::from((v & 0xffff) as u16) / 65535.0,
                            f32::from((v >> 16) as u16) / 65535.0,
                        ]
                    };
                    let (rg, ba) = (unpack(w[0]), unpack(w[1]));
                    [rg[0], rg[1], ba[0], ba[1]]
                })
                .collect()
        } else {
            words
                .chunks_exact(4)
                .map(|w| {
                    [
                        f32::from_bits(w[0]),
                        f32::from_bits(w[1]),
                        f32::from_bits(w[2]),
                        f32::from_bits(w[3]),
                    ]
                })
                .collect()
        };
        Ok(FloatImage {
            width: self.sizes.1.0,
            height: self.sizes.1.1,
            pixels,
            unit_range: source.unit_range,
        })
    }
}

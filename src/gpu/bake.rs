// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/bake.wgsl`: the perspective vector map of a parametric lens (any model) on the GPU.
//!
//! The map is computed in bands of whole rows, each at most one storage-buffer binding
//! (`max_storage_buffer_binding_size`, 128 MiB on lavapipe), so any picture size works. CPU
//! twin: [`crate::cpu::bake`].

use glam::Vec4;
use rayon::prelude::*;
use wgpu::util::DeviceExt;

use super::GpuContext;
use super::readback::ResultBuffer;
use super::uniforms::{BakeParamsGpu, LensGpu};
use crate::error::{Error, Result};
use crate::lens::{CalibratedLens, VectorMap};

/// Workgroup edge of `bake.wgsl` (`@workgroup_size(16, 16)`); if changing, also change it there.
const WORKGROUP_EDGE: u32 = 16;
/// Bytes per texel: `vec4<f32>`.
const TEXEL_BYTES: u64 = 16;
const LABEL: &str = "visphere.bake";
/// Largest band by default: big enough that dispatch overhead is negligible, small enough that
/// allocating and first touching the band buffer (page faults on CPU adapters) stays cheap.
const DEFAULT_BAND_BYTES: u64 = 16 << 20;

/// A bake prepared on the GPU: buffers allocated once, runnable many times (the benchmark
/// times the kernel alone and the whole round trip).
pub struct GpuBake<'a> {
    context: &'a GpuContext,
    pipeline: &'a wgpu::ComputePipeline,
    lens: LensGpu,
    rows_per_band: u32,
    params: wgpu::Buffer,
    band: ResultBuffer,
    bind_group: wgpu::BindGroup,
}

impl<'a> GpuBake<'a> {
    /// Allocates the band buffers for `lens`, bands of about 16 MiB.
    pub fn new(context: &'a GpuContext, lens: impl Into<CalibratedLens>) -> Result<Self> {
        let lens: CalibratedLens = lens.into();
        let rows = (DEFAULT_BAND_BYTES / (u64::from(lens.width()) * TEXEL_BYTES)).max(1);
        Self::with_max_band_rows(context, lens, u32::try_from(rows).unwrap_or(u32::MAX))
    }

    /// As [`GpuBake::new`], with bands of at most `max_rows` rows (less memory, more dispatches).
    pub fn with_max_band_rows(
        context: &'a GpuContext,
        lens: impl Into<CalibratedLens>,
        max_rows: u32,
    ) -> Result<Self> {
        let lens: CalibratedLens = lens.into();
        let limits = context.device.limits();
        let row_bytes = u64::from(lens.width()) * TEXEL_BYTES;
        let max_band_bytes = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        if row_bytes > max_band_bytes {
            return Err(Error::DeviceLimit {
                kernel: LABEL,
                reason: format!(
                    "a {}-pixel-wide map needs {row_bytes} bytes per row, above this GPU's binding limit of {max_band_bytes}",
                    lens.width()
                ),
            });
        }
        let rows_per_band = u32::try_from(max_band_bytes / row_bytes)
            .unwrap_or(u32::MAX)
            .min(lens.height())
            .min(max_rows.max(1))
            .min(limits.max_compute_workgroups_per_dimension * WORKGROUP_EDGE);
        let band_bytes = row_bytes * u64::from(rows_per_band);
        let device = &context.device;
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("visphere.bake.params"),
            contents: bytemuck::bytes_of(&BakeParamsGpu::default()),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let band = ResultBuffer::new(context, LABEL, band_bytes);
        let bind_group = super::bind_buffers(
            device,
            "visphere.bake.bind_group",
            &context.bake_kernel()?.layout,
            &[&params, band.storage()],
        );
        Ok(GpuBake {
            context,
            pipeline: &context.bake_kernel()?.pipeline,
            lens: LensGpu::from(&lens),
            rows_per_band,
            params,
            band,
            bind_group,
        })
    }

    /// The bands (first row, row count) covering the picture.
    fn bands(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..self.lens.height)
            .step_by(self.rows_per_band as usize)
            .map(|y| (y, self.rows_per_band.min(self.lens.height - y)))
    }

    /// Encodes the kernel for the band starting at row `y0` with `rows` rows.
    fn encode_band(&self, y0: u32, rows: u32, read_back: bool) {
        let params = BakeParamsGpu {
            lens: self.lens,
            origin: [0, y0],
            size: [self.lens.width, rows],
        };
        let queue = &self.context.queue;
        queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
        let mut encoder = self
            .context
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(LABEL) });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(LABEL),
                timestamp_writes: None,
            });
            pass.set_pipeline(self.pipeline);
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.dispatch_workgroups(
                self.lens.width.div_ceil(WORKGROUP_EDGE),
                rows.div_ceil(WORKGROUP_EDGE),
                1,
            );
        }
        if read_back {
            self.band.encode_copy(
                &mut encoder,
                u64::from(self.lens.width) * u64::from(rows) * TEXEL_BYTES,
            );
        }
        queue.submit([encoder.finish()]);
    }

    /// Runs the kernel over the whole picture without reading it back (for timing).
    pub fn run_kernel_only(&self) -> Result<()> {
        for (y0, rows) in self.bands() {
            self.encode_band(y0, rows, false);
            self.context.wait(LABEL)?;
        }
        Ok(())
    }

    /// Runs the kernel and reads the whole map back into a new map.
    pub fn run(&self) -> Result<VectorMap> {
        let mut texels: Vec<Vec4> =
            Vec::with_capacity(self.lens.width as usize * self.lens.height as usize);
        self.read_bands(|_, bytes| {
            texels.par_extend(
                bytes
                    .par_chunks_exact(TEXEL_BYTES as usize)
                    .map(bytemuck::pod_read_unaligned::<Vec4>),
            );
        })?;
        VectorMap::new(self.lens.width, self.lens.height, texels)
    }

    /// Runs the kernel and reads the whole map into `out`, reusing its memory (for baking many
    /// maps of one size).
    pub fn run_into(&self, out: &mut VectorMap) -> Result<()> {
        let count = self.lens.width as usize * self.lens.height as usize;
        out.width = self.lens.width;
        out.height = self.lens.height;
        out.texels.resize(count, Vec4::ZERO);
        let width = self.lens.width as usize;
        let texels = &mut out.texels;
        self.read_bands(|y0, bytes| {
            let band = &mut texels[y0 as usize * width..][..bytes.len() / TEXEL_BYTES as usize];
            band.par_chunks_mut(COPY_CHUNK_TEXELS)
                .zip(bytes.par_chunks(COPY_CHUNK_TEXELS * TEXEL_BYTES as usize))
                .for_each(|(dst, src)| {
                    bytemuck::cast_slice_mut::<Vec4, u8>(dst).copy_from_slice(src)
                });
        })
    }

    /// Runs every band and hands its mapped bytes, with its first row, to `sink`.
    fn read_bands(&self, mut sink: impl FnMut(u32, &[u8])) -> Result<()> {
        for (y0, rows) in self.bands() {
            self.encode_band(y0, rows, true);
            let bytes = u64::from(self.lens.width) * u64::from(rows) * TEXEL_BYTES;
            self.band.read(self.context, bytes, |view| sink(y0, view))?;
        }
        Ok(())
    }
}

/// Texels per parallel copy task when reading a band back (copies are bound by memory and page
/// faults, which spread over cores).
const COPY_CHUNK_TEXELS: usize = 1 << 16;

/// The perspective vector map of `lens`, computed on the GPU.
pub fn bake(context: &GpuContext, lens: impl Into<CalibratedLens>) -> Result<VectorMap> {
    GpuBake::new(context, lens)?.run()
}

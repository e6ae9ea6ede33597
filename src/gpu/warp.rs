// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/warp.wgsl`: a picture warped by a homography on the GPU. CPU twin:
//! [`crate::cpu::warp`].

use glam::DMat3;

use super::GpuContext;
use super::sampling::{Depth, SamplingRun, Source};
use super::uniforms::WarpParamsGpu;
use crate::error::Result;
use crate::picture::{PackedImage, PackedRef};
use crate::sampling::{Background, Filter};

/// A warp prepared on the GPU for one source and output size (see `SamplingRun`).
pub struct GpuWarper<'a> {
    context: &'a GpuContext,
    run: SamplingRun,
    output_size: (u32, u32),
}

impl<'a> GpuWarper<'a> {
    /// Allocates the buffers for `source_size` → `output_size` warps.
    pub fn new(
        context: &'a GpuContext,
        source_size: (u32, u32),
        output_size: (u32, u32),
    ) -> Result<Self> {
        let uniform_size = std::mem::size_of::<WarpParamsGpu>() as u64;
        let run = SamplingRun::new(
            context,
            context.warp_kernel()?,
            uniform_size,
            source_size,
            output_size,
            Depth::Rgba8,
            None,
        )?;
        Ok(GpuWarper {
            context,
            run,
            output_size,
        })
    }

    /// Warps `source` (of the prepared size); `homography` maps output pixels to source pixels.
    pub fn warp<'s>(
        &self,
        source: impl Into<PackedRef<'s>>,
        homography: &DMat3,
        filter: Filter,
        background: Background,
    ) -> Result<PackedImage> {
        let source = source.into();
        let rows = homography
            .transpose()
            .to_cols_array_2d()
            .map(|r| [r[0] as f32, r[1] as f32, r[2] as f32, 0.0]);
        let params = WarpParamsGpu {
            rows,
            source_size: [source.width, source.height],
            output_size: [self.output_size.0, self.output_size.1],
            background: background.0,
        };
        let pixels = self.run.run(
            self.context,
            self.context.warp_kernel()?,
            bytemuck::bytes_of(&params),
            Source::Packed(source),
            filter,
        )?;
        let (width, height) = self.run.output_size();
        Ok(PackedImage {
            width,
            height,
            pixels,
        })
    }
}

/// Warps `source` into a `width` x `height` picture on the GPU; `homography` maps output pixels
/// to source pixels. For many pictures of one size, prepare a [`GpuWarper`] instead.
pub fn warp<'s>(
    context: &GpuContext,
    source: impl Into<PackedRef<'s>>,
    homography: &DMat3,
    width: u32,
    height: u32,
    filter: Filter,
    background: Background,
) -> Result<PackedImage> {
    let source = source.into();
    GpuWarper::new(context, (source.width, source.height), (width, height))?
        .warp(source, homography, filter, background)
}

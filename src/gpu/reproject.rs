// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/reproject.wgsl`: full-frame reprojection of a picture taken through a
//! universal lens into any view, on the GPU. CPU twin: [`crate::cpu::reproject`].

use super::GpuContext;
use super::sampling::SamplingRun;
use super::uniforms::{ReprojectParamsGpu, UniversalLensGpu};
use crate::cpu::sampling::PackedImage;
use crate::error::{Error, Result};
use crate::lens::UniversalLens;
use crate::sampling::{Background, Filter};
use crate::view::{Projection, View};

/// A reprojection prepared on the GPU for one input lens and view (buffers allocated once, for
/// batches of pictures).
pub struct GpuReprojector<'a> {
    context: &'a GpuContext,
    run: SamplingRun,
    params: ReprojectParamsGpu,
}

impl<'a> GpuReprojector<'a> {
    /// Prepares `lens` → `view` reprojections.
    pub fn new(
        context: &'a GpuContext,
        lens: &UniversalLens,
        view: &View,
        background: Background,
    ) -> Result<Self> {
        let (view_lens, view_kind) = match view.projection {
            Projection::Universal(l) => (UniversalLensGpu::from(&l), 0),
            Projection::Equirectangular { .. } => (UniversalLensGpu::default(), 1),
        };
        let rows = view
            .rotation
            .transpose()
            .to_cols_array_2d()
            .map(|r| [r[0] as f32, r[1] as f32, r[2] as f32, 0.0]);
        let params = ReprojectParamsGpu {
            input_lens: UniversalLensGpu::from(lens),
            view_lens,
            rows,
            output_size: [view.width(), view.height()],
            view_kind,
            pad0: 0,
            background: background.0,
        };
        let uniform_size = std::mem::size_of::<ReprojectParamsGpu>() as u64;
        let run = SamplingRun::new(
            context,
            &context.kernels.reproject,
            uniform_size,
            (lens.width, lens.height),
            (view.width(), view.height()),
        )?;
        Ok(GpuReprojector {
            context,
            run,
            params,
        })
    }

    /// Reprojects one picture taken through the prepared lens.
    pub fn reproject(&self, source: &PackedImage, filter: Filter) -> Result<PackedImage> {
        if [source.width, source.height]
            != [self.params.input_lens.width, self.params.input_lens.height]
        {
            return Err(Error::Unsupported(format!(
                "the lens is {}x{} but the picture is {}x{}",
                self.params.input_lens.width,
                self.params.input_lens.height,
                source.width,
                source.height
            )));
        }
        self.run.run(
            self.context,
            &self.context.kernels.reproject,
            bytemuck::bytes_of(&self.params),
            source,
            filter,
        )
    }
}

/// Reprojects `source`, taken through `lens`, into `view` on the GPU.
pub fn reproject(
    context: &GpuContext,
    lens: &UniversalLens,
    source: &PackedImage,
    view: &View,
    filter: Filter,
    background: Background,
) -> Result<PackedImage> {
    GpuReprojector::new(context, lens, view, background)?.reproject(source, filter)
}

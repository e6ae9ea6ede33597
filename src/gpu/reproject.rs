// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/reproject.wgsl`: the reprojection map of a parametric input lens (any model)
//! and a view, on the GPU. CPU twin: [`crate::cpu::reproject`] (which also takes vector-map lenses).

use super::GpuContext;
use super::uniforms::{LensGpu, ReprojectParamsGpu};
use crate::error::Result;
use crate::lens::CalibratedLens;
use crate::view::{Projection, ReprojectionMap, View};

/// The view's lens for the kernels and its `view_kind` (0 lens, 1 equirectangular).
pub(crate) fn view_lens(view: &View) -> (LensGpu, u32) {
    match view.projection {
        Projection::Universal(l) => (LensGpu::from(&l), 0),
        Projection::Calibrated(l) => (LensGpu::from(&l), 0),
        Projection::Equirectangular { .. } => (LensGpu::default(), 1),
    }
}

/// The view's rotation as the kernels' three rows (w unused).
pub(crate) fn rotation_rows(view: &View) -> [[f32; 4]; 3] {
    view.rotation
        .transpose()
        .to_cols_array_2d()
        .map(|r| [r[0] as f32, r[1] as f32, r[2] as f32, 0.0])
}

/// The map from `view`'s pixels to pixels of pictures taken through `lens`, computed on the GPU.
pub fn reproject_map(
    context: &GpuContext,
    lens: impl Into<CalibratedLens>,
    view: &View,
) -> Result<ReprojectionMap> {
    let lens: CalibratedLens = lens.into();
    let (width, height) = (view.width(), view.height());
    let (view_lens, view_kind) = view_lens(view);
    let params = ReprojectParamsGpu {
        input_lens: LensGpu::from(&lens),
        view_lens,
        rows: rotation_rows(view),
        output_size: [width, height],
        view_kind,
        pad0: 0,
    };
    let coords: Vec<[f32; 2]> =
        context
            .reproject_kernel()?
            .run(context, bytemuck::bytes_of(&params), (width, height))?;
    Ok(ReprojectionMap::new(
        (width, height),
        (lens.width(), lens.height()),
        coords,
    ))
}

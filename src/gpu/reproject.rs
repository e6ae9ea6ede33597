// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/reproject.wgsl`: the reprojection map of an input lens (any parametric
//! model, or a vector map) and a view, on the GPU. CPU twin: [`crate::cpu::reproject`].

use super::GpuContext;
use super::uniforms::{LensGpu, ReprojectParamsGpu, VectorMapShapeGpu};
use crate::error::Result;
use crate::lens::{CalibratedLens, VectorMapLens};
use crate::view::{Projection, ReprojectionMap, View};

/// `input_kind` of a parametric input lens and of a vector map (`INPUT_*` in the kernel).
const INPUT_PARAMETRIC: u32 = 0;
const INPUT_VECTOR_MAP: u32 = 1;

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
    let params = params(
        view,
        LensGpu::from(&lens),
        INPUT_PARAMETRIC,
        VectorMapShapeGpu::default(),
    );
    // The vector map's bindings hold a placeholder (the kernel reads them for vector maps only).
    run(
        context,
        &params,
        view,
        (lens.width(), lens.height()),
        &[&[0; 16], &[0; 4]],
    )
}

/// [`reproject_map`] of pictures taken through a vector-map lens: its texels and its direction
/// index (made here if not yet) uploaded beside the view.
pub fn reproject_map_of_vector_map(
    context: &GpuContext,
    lens: &VectorMapLens,
    view: &View,
) -> Result<ReprojectionMap> {
    let index = lens.index_for_kernels();
    let shape = VectorMapShapeGpu {
        width: lens.width(),
        height: lens.height(),
        face_cells: index.face_cells,
        coarse_stride: index.coarse_stride,
        covers_all: u32::from(index.covers_all),
        pad: [0; 3],
    };
    let size_only = LensGpu {
        width: lens.width(),
        height: lens.height(),
        ..LensGpu::default()
    };
    let params = params(view, size_only, INPUT_VECTOR_MAP, shape);
    let texels: &[u8] = bytemuck::cast_slice(&lens.map().texels);
    let index: &[u8] = bytemuck::cast_slice(index.cells);
    run(
        context,
        &params,
        view,
        (lens.width(), lens.height()),
        &[texels, index],
    )
}

fn params(
    view: &View,
    input_lens: LensGpu,
    input_kind: u32,
    input_map: VectorMapShapeGpu,
) -> ReprojectParamsGpu {
    let (view_lens, view_kind) = view_lens(view);
    ReprojectParamsGpu {
        input_lens,
        view_lens,
        rows: rotation_rows(view),
        output_size: [view.width(), view.height()],
        view_kind,
        input_kind,
        input_map,
    }
}

fn run(
    context: &GpuContext,
    params: &ReprojectParamsGpu,
    view: &View,
    source: (u32, u32),
    inputs: &[&[u8]],
) -> Result<ReprojectionMap> {
    let (width, height) = (view.width(), view.height());
    let coords: Vec<[f32; 2]> = context.reproject_kernel()?.run_with_inputs(
        context,
        bytemuck::bytes_of(params),
        inputs,
        (width, height),
    )?;
    Ok(ReprojectionMap::new((width, height), source, coords))
}

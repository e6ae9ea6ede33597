// SPDX-License-Identifier: MIT OR Apache-2.0
//! Host side of `shaders/scene.wgsl`: the test scene rendered through any view on the GPU. CPU
//! twin and the scene's definition: [`crate::cpu::scene`].

use glam::DVec3;

use super::GpuContext;
use super::reproject::{rotation_rows, view_lens};
use super::uniforms::{SceneMarkerGpu, SceneParamsGpu};
use crate::error::{Error, Result};
use crate::picture::PackedImage;
use crate::scene::{SceneKind, SceneMarker, scene_markers};
use crate::view::View;

/// The room scene through `view` from `camera` (room frame, metres), one ray a pixel, on the GPU.
pub fn scene(context: &GpuContext, view: &View, camera: DVec3) -> Result<PackedImage> {
    render(context, view, SceneKind::Room, &[], camera, 1)
}

/// `kind` with `placed` markers through `view` from `camera`, `supersample` x `supersample` rays
/// a pixel, on the GPU.
pub fn render(
    context: &GpuContext,
    view: &View,
    kind: SceneKind,
    placed: &[SceneMarker],
    camera: DVec3,
    supersample: u32,
) -> Result<PackedImage> {
    let markers: Vec<SceneMarkerGpu> = scene_markers(kind, placed)
        .iter()
        .map(SceneMarkerGpu::from)
        .collect();
    let marker_count = u32::try_from(markers.len()).map_err(|_| Error::DeviceLimit {
        kernel: "scene",
        reason: format!("{} markers are more than one dispatch takes", markers.len()),
    })?;
    // A binding is never empty: one unused card when there are none.
    let buffer = if markers.is_empty() {
        vec![SceneMarkerGpu::default()]
    } else {
        markers
    };
    let (width, height) = (view.width(), view.height());
    let (view_lens, view_kind) = view_lens(view);
    let params = SceneParamsGpu {
        view_lens,
        rows: rotation_rows(view),
        camera: [camera.x as f32, camera.y as f32, camera.z as f32, 0.0],
        output_size: [width, height],
        view_kind,
        scene_kind: kind as u32,
        supersample: supersample.max(1),
        marker_count,
        pad: [0; 2],
    };
    let pixels = context.scene_kernel()?.run_with_inputs(
        context,
        bytemuck::bytes_of(&params),
        &[bytemuck::cast_slice(&buffer)],
        (width, height),
    )?;
    Ok(PackedImage {
        width,
        height,
        pixels,
    })
}

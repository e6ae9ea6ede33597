// SPDX-License-Identifier: MIT OR Apache-2.0
//! Structs shared with WGSL. Each is `#[repr(C)]` Pod with explicit padding and names its WGSL
//! twin; `tests/layout.rs` round-trips each through the GPU.

use bytemuck::{Pod, Zeroable};

use crate::lens::UniversalLens;

/// A universal lens as the GPU reads it.
///
/// This struct must be kept in sync with `UniversalLens` in `shaders/shared/universal_lens.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct UniversalLensGpu {
    /// Model parameter.
    pub k: f32,
    /// Focal length, pixels.
    pub focal_px: f32,
    /// Principal point x.
    pub cx: f32,
    /// Principal point y.
    pub cy: f32,
    /// Domain bound, radians.
    pub theta_max: f32,
    /// 1 when `theta_max` itself is in the domain.
    pub theta_max_inclusive: u32,
    /// Picture width.
    pub width: u32,
    /// Picture height.
    pub height: u32,
}

impl From<&UniversalLens> for UniversalLensGpu {
    fn from(lens: &UniversalLens) -> Self {
        let bound = lens.theta_max();
        UniversalLensGpu {
            k: lens.k as f32,
            focal_px: lens.focal_px as f32,
            cx: lens.cx as f32,
            cy: lens.cy as f32,
            theta_max: bound.angle as f32,
            theta_max_inclusive: u32::from(bound.inclusive),
            width: lens.width,
            height: lens.height,
        }
    }
}

/// Parameters of one band of the bake kernel.
///
/// This struct must be kept in sync with `BakeParams` in `shaders/bake.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct BakeParamsGpu {
    /// The lens.
    pub lens: UniversalLensGpu,
    /// First pixel (x, y) of the band.
    pub origin: [u32; 2],
    /// Band size (width, height) in pixels.
    pub size: [u32; 2],
}

/// Parameters of the pose kernel.
///
/// This struct must be kept in sync with `PoseParams` in `shaders/pose.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct PoseParamsGpu {
    /// The lens.
    pub lens: UniversalLensGpu,
    /// Marker width (side AB).
    pub marker_width: f32,
    /// Marker height (side DA).
    pub marker_height: f32,
    /// Quads in this dispatch.
    pub quad_count: u32,
    /// 0 refined, 1 closed form (`METHOD_*` in pose.wgsl).
    pub method: u32,
}

/// One quad's corners for the pose kernel: (ax, ay, bx, by), (cx, cy, dx, dy).
///
/// This struct must be kept in sync with `Quad` in `shaders/pose.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct QuadGpu {
    /// Corners A and B.
    pub ab: [f32; 4],
    /// Corners C and D.
    pub cd: [f32; 4],
}

/// One quad's result from the pose kernel.
///
/// This struct must be kept in sync with `PoseRecord` in `shaders/pose.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct PoseRecordGpu {
    /// Rows of [R | t] of the best solution.
    pub best: [[f32; 4]; 3],
    /// Rows of [R | t] of the second solution (zero without one).
    pub second: [[f32; 4]; 3],
    /// (best RMS px, second RMS px, vanishing angle degrees, 0).
    pub fit: [f32; 4],
    /// (status, iterations, flags: 1 ambiguous | 2 has second, corner index).
    pub info: [u32; 4],
}

/// Parameters of the warp kernel.
///
/// This struct must be kept in sync with `WarpParams` in `shaders/warp.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct WarpParamsGpu {
    /// Rows of the homography (output pixel → source pixel), w unused.
    pub rows: [[f32; 4]; 3],
    /// Source width, height.
    pub source_size: [u32; 2],
    /// Output width, height.
    pub output_size: [u32; 2],
    /// Background colour, RGBA in [0, 1].
    pub background: [f32; 4],
}

/// Parameters of the reprojection-map kernel.
///
/// This struct must be kept in sync with `ReprojectParams` in `shaders/reproject.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct ReprojectParamsGpu {
    /// The input picture's lens.
    pub input_lens: UniversalLensGpu,
    /// The output view's lens (unused for equirectangular views).
    pub view_lens: UniversalLensGpu,
    /// Rows of R (input-camera ray = R · view ray), w unused.
    pub rows: [[f32; 4]; 3],
    /// Output width, height.
    pub output_size: [u32; 2],
    /// 0 universal-model view, 1 equirectangular.
    pub view_kind: u32,
    /// Padding.
    pub pad0: u32,
}

/// Parameters of the remap kernel.
///
/// This struct must be kept in sync with `RemapParams` in `shaders/remap.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct RemapParamsGpu {
    /// Source width, height.
    pub source_size: [u32; 2],
    /// Output width, height.
    pub output_size: [u32; 2],
    /// Background colour, RGBA in [0, 1].
    pub background: [f32; 4],
    /// Origin of the source region the texture holds, pixels.
    pub tile_origin: [u32; 2],
    /// Size of that region.
    pub tile_size: [u32; 2],
    /// Source positions this dispatch writes, from...
    pub core_min: [f32; 2],
    /// ... to (exclusive).
    pub core_max: [f32; 2],
    /// N for N x N supersampling (1: none).
    pub supersample: u32,
    /// 1 for the dispatch that also writes the background.
    pub write_background: u32,
    /// Padding.
    pub pad: [u32; 2],
}

/// Parameters of the scene kernel.
///
/// This struct must be kept in sync with `SceneParams` in `shaders/scene.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct SceneParamsGpu {
    /// The view's lens (unused for equirectangular views).
    pub view_lens: UniversalLensGpu,
    /// Rows of R (room ray = R · view ray), w unused.
    pub rows: [[f32; 4]; 3],
    /// Camera position in the room, metres, w unused.
    pub camera: [f32; 4],
    /// Output width, height.
    pub output_size: [u32; 2],
    /// 0 universal-model view, 1 equirectangular.
    pub view_kind: u32,
    /// 0 room, 1 markers, 2 checker ([`crate::scene::SceneKind`]).
    pub scene_kind: u32,
    /// N x N rays a pixel.
    pub supersample: u32,
    /// Padding.
    pub pad: [u32; 3],
}

/// Parameters of the lens-map kernel.
///
/// This struct must be kept in sync with `LensMapParams` in `shaders/lens_map.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct LensMapParamsGpu {
    /// The lens.
    pub lens: UniversalLensGpu,
    /// Points in the batch.
    pub count: u32,
    /// 0 unproject (pixel -> direction), 1 project (direction -> pixel).
    pub mode: u32,
    /// Padding.
    pub pad: [u32; 2],
}

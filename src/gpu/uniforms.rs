// SPDX-License-Identifier: MIT OR Apache-2.0
//! Structs shared with WGSL. Each is `#[repr(C)]` Pod with explicit padding and names its WGSL
//! twin; `tests/layout.rs` round-trips each through the GPU.

use bytemuck::{Pod, Zeroable};

use crate::lens::{CalibratedLens, CameraModel, ThetaMax, UniversalLens};

/// Model ids of [`LensGpu::model`] (`MODEL_*` in `shaders/shared/lens.wgsl`).
pub mod model_id {
    /// Fober's universal model.
    pub const UNIVERSAL: u32 = 0;
    /// OpenCV pinhole.
    pub const OPENCV: u32 = 1;
    /// Kannala–Brandt.
    pub const KB4: u32 = 2;
    /// Mei.
    pub const MEI: u32 = 3;
    /// Unified camera model.
    pub const UCM: u32 = 4;
    /// Extended unified camera model.
    pub const EUCM: u32 = 5;
    /// Double sphere.
    pub const DOUBLE_SPHERE: u32 = 6;
    /// FOV.
    pub const FOV: u32 = 7;
}

/// A parametric lens of any model as the GPU reads it (96 bytes).
///
/// `head` is (skew, p1, p2, p3) and `coefficients` twelve more floats, by model:
///
/// | model | p1 | p2 | p3 | coefficients |
/// |---|---|---|---|---|
/// | universal | k | θ_max | 1 if θ_max is inclusive | – |
/// | opencv | radius limit | – | – | k1 k2 p1 p2, k3 k4 k5 k6, s1 s2 s3 s4 |
/// | kb4 | θ_max | – | – | k1 k2 k3 k4 |
/// | mei | ξ | radius limit | – | k1 k2 p1 p2 |
/// | ucm | α | – | – | – |
/// | eucm | α | β | – | – |
/// | double-sphere | ξ | α | – | – |
/// | fov | w | – | – | – |
///
/// An unbounded radius limit is 1e30.
///
/// This struct must be kept in sync with `Lens` in `shaders/shared/lens.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct LensGpu {
    /// One of [`model_id`].
    pub model: u32,
    /// Picture width.
    pub width: u32,
    /// Picture height.
    pub height: u32,
    /// Padding.
    pub pad0: u32,
    /// fx, fy, cx, cy in pixels.
    pub focal_centre: [f32; 4],
    /// Skew and the model's first three parameters (table above).
    pub head: [f32; 4],
    /// The model's coefficients (table above).
    pub coefficients: [[f32; 4]; 3],
}

/// A radius limit that is no limit: 1e30 (WGSL has no reliable infinity, and values near
/// `f32::MAX` overflow in the kernels' arithmetic).
const UNBOUNDED: f32 = 1e30;

/// f64 to f32 with an unbounded limit as [`UNBOUNDED`].
fn bound(value: f64) -> f32 {
    if value.is_finite() {
        (value as f32).min(UNBOUNDED)
    } else {
        UNBOUNDED
    }
}

impl From<&CalibratedLens> for LensGpu {
    fn from(lens: &CalibratedLens) -> Self {
        let i = &lens.intrinsics;
        let mut head = [i.skew as f32, 0.0, 0.0, 0.0];
        let mut coefficients = [[0.0f32; 4]; 3];
        let mut set_coefficients = |values: &[f64]| {
            for (slot, value) in values.iter().enumerate() {
                coefficients[slot / 4][slot % 4] = *value as f32;
            }
        };
        let model = match &lens.model {
            CameraModel::Universal { k } => {
                let limit = ThetaMax::of(*k);
                head[1] = *k as f32;
                head[2] = limit.angle as f32;
                head[3] = if limit.inclusive { 1.0 } else { 0.0 };
                model_id::UNIVERSAL
            }
            CameraModel::OpenCv(distortion) => {
                head[1] = bound(distortion.radius_limit);
                set_coefficients(&distortion.coefficients);
                model_id::OPENCV
            }
            CameraModel::Kb4(kb4) => {
                head[1] = kb4.theta_max as f32;
                set_coefficients(&kb4.k);
                model_id::KB4
            }
            CameraModel::Mei(mei) => {
                head[1] = mei.xi as f32;
                head[2] = bound(mei.distortion.radius_limit);
                set_coefficients(&mei.distortion.coefficients);
                model_id::MEI
            }
            CameraModel::Ucm(ucm) => {
                head[1] = ucm.alpha as f32;
                model_id::UCM
            }
            CameraModel::Eucm(eucm) => {
                head[1] = eucm.alpha as f32;
                head[2] = eucm.beta as f32;
                model_id::EUCM
            }
            CameraModel::DoubleSphere(ds) => {
                head[1] = ds.xi as f32;
                head[2] = ds.alpha as f32;
                model_id::DOUBLE_SPHERE
            }
            CameraModel::Fov(fov) => {
                head[1] = fov.w as f32;
                model_id::FOV
            }
        };
        LensGpu {
            model,
            width: i.width,
            height: i.height,
            pad0: 0,
            focal_centre: [i.fx as f32, i.fy as f32, i.cx as f32, i.cy as f32],
            head,
            coefficients,
        }
    }
}

impl From<&UniversalLens> for LensGpu {
    fn from(lens: &UniversalLens) -> Self {
        LensGpu::from(&CalibratedLens::from(lens))
    }
}

/// Parameters of one band of the bake kernel.
///
/// This struct must be kept in sync with `BakeParams` in `shaders/bake.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct BakeParamsGpu {
    /// The lens.
    pub lens: LensGpu,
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
    pub lens: LensGpu,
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
    pub input_lens: LensGpu,
    /// The output view's lens (unused for equirectangular views).
    pub view_lens: LensGpu,
    /// Rows of R (input-camera ray = R · view ray), w unused.
    pub rows: [[f32; 4]; 3],
    /// Output width, height.
    pub output_size: [u32; 2],
    /// 0 universal-model view, 1 equirectangular.
    pub view_kind: u32,
    /// 0 a parametric input lens (`input_lens`), 1 a vector map (`input_map`, with
    /// `input_lens`'s width and height).
    pub input_kind: u32,
    /// The input vector map's shape, where `input_kind` is 1.
    pub input_map: VectorMapShapeGpu,
}

/// A vector-map lens's shape for the kernels (its texels and direction index are storage
/// buffers beside it).
///
/// This struct must be kept in sync with `VectorMapShape` in
/// `shaders/shared/vector_map_lens.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
#[repr(C)]
pub struct VectorMapShapeGpu {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Cells along a cube face's side of the direction index.
    pub face_cells: u32,
    /// Texel spacing of the coarse grid the inverse searches where the index's start fails.
    pub coarse_stride: u32,
    /// 1 where a cell without a start holds no covered direction (the index covers the map),
    /// 0 where such a cell's directions are searched.
    pub covers_all: u32,
    /// Padding.
    pub pad: [u32; 3],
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
    pub view_lens: LensGpu,
    /// Rows of R (room ray = R · view ray), w unused.
    pub rows: [[f32; 4]; 3],
    /// Camera position in the room, metres, w unused.
    pub camera: [f32; 4],
    /// Output width, height.
    pub output_size: [u32; 2],
    /// 0 universal-model view, 1 equirectangular.
    pub view_kind: u32,
    /// 0 room, 1 markers, 2 checker, 3 walls ([`crate::scene::SceneKind`]).
    pub scene_kind: u32,
    /// N x N rays a pixel.
    pub supersample: u32,
    /// Markers in the marker buffer (binding 2).
    pub marker_count: u32,
    /// Padding.
    pub pad: [u32; 2],
}

/// A marker card of the scene kernel ([`crate::scene::SceneMarker`]).
///
/// This struct must be kept in sync with `SceneMarker` in `shaders/scene.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct SceneMarkerGpu {
    /// Its x axis in the room; w half the black square's side, metres.
    pub x_axis: [f32; 4],
    /// Down its face (−y of its pose); w its white margin, cells.
    pub y_down: [f32; 4],
    /// Out of its face; w data cells per side.
    pub out: [f32; 4],
    /// Its centre in the room, metres; w unused.
    pub centre: [f32; 4],
    /// Data cells, cell i at bit i % 32 of word i / 32; zw unused.
    pub bits: [u32; 4],
}

impl From<&crate::scene::SceneMarker> for SceneMarkerGpu {
    fn from(marker: &crate::scene::SceneMarker) -> Self {
        let v4 = |v: glam::DVec3, w: f64| [v.x as f32, v.y as f32, v.z as f32, w as f32];
        let r = marker.pose.rotation;
        let bits = marker.cell_bits();
        SceneMarkerGpu {
            x_axis: v4(r.x_axis, marker.side / 2.0),
            y_down: v4(-r.y_axis, f64::from(marker.margin_cells)),
            out: v4(r.z_axis, marker.data_cells as f64),
            centre: v4(marker.pose.translation, 0.0),
            bits: [bits as u32, (bits >> 32) as u32, 0, 0],
        }
    }
}

/// Parameters of the lens-map kernel.
///
/// This struct must be kept in sync with `LensMapParams` in `shaders/lens_map.wgsl`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct LensMapParamsGpu {
    /// The lens.
    pub lens: LensGpu,
    /// Points in the batch.
    pub count: u32,
    /// 0 unproject (pixel -> direction), 1 project (direction -> pixel).
    pub mode: u32,
    /// Padding.
    pub pad: [u32; 2],
}

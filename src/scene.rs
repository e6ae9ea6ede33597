// SPDX-License-Identifier: MIT OR Apache-2.0
//! The test scenes' definition and their ground truth: what `visphere render` draws (the kernel
//! `shaders/scene.wgsl`, its twin [`crate::cpu::scene`]; keep the three in sync) and the poses and
//! corners of the markers in it, for a user's rendering test to compare against.
//!
//! * `room`: a 4 m cube room around the camera (OpenCV frame: x right, y down, z forward), each
//!   wall tinted and covered in a smooth checker of period 0.5 m, with a 0.6 m square marker
//!   (black border, 4 x 4 code) centred on the front wall z = +2 m;
//! * `markers`: the same room with a marker centred on each of its six walls
//!   ([`MARKER_WALLS`]: ids, codes and axes);
//! * `checker`: the sphere of directions in sharp 10-degree cells of longitude and latitude
//!   (lon = atan2(x, z), lat = atan2(−y, √(x² + z²))), dark where ⌊lon/10°⌋ + ⌊lat/10°⌋ is even, light where
//!   odd: independent of the camera's position.

use glam::{DMat3, DVec2, DVec3};

use crate::pose::{MarkerSize, Pose};
use crate::view::View;

/// Which test scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u32)]
pub enum SceneKind {
    /// The room with one marker on its front wall.
    #[default]
    Room = 0,
    /// The room with a marker on each wall.
    Markers = 1,
    /// Sharp 10-degree cells of longitude and latitude.
    Checker = 2,
}

impl std::str::FromStr for SceneKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "room" => Ok(SceneKind::Room),
            "markers" => Ok(SceneKind::Markers),
            "checker" => Ok(SceneKind::Checker),
            other => Err(format!("unknown scene `{other}` (room, markers, checker)")),
        }
    }
}

/// Side of the checker scene's cells, degrees of longitude and latitude.
pub const CHECKER_CELL_DEG: f64 = 10.0;
/// The checker scene's two shades.
pub const CHECKER_SHADES: [f64; 2] = [0.1, 0.9];

/// A marker on a wall of the room: its id, 4 x 4 code (row-major from the top-left, 1 = white),
/// and the axes of its picture along the wall (x right, y down as seen from inside the room),
/// centred on the wall's middle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerWall {
    /// The marker's id in the truth file.
    pub id: &'static str,
    /// The wall (`face` index: 0 +x, 1 −x, 2 +y floor, 3 −y ceiling, 4 +z front, 5 −z back).
    pub face: usize,
    /// 4 x 4 code.
    pub code: u32,
    /// Marker x axis in the room frame.
    pub x_axis: [f64; 3],
    /// Marker y axis in the room frame.
    pub y_axis: [f64; 3],
}

/// The markers of the `markers` scene, one per wall; the first is the `room` scene's only one.
/// For each, x × y points into its wall (`marker_on` in `scene.wgsl` must match).
pub const MARKER_WALLS: [MarkerWall; 6] = [
    wall("front", 4, MARKER_CODE, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    wall("back", 5, 0x6C93, [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    wall("right", 0, 0x3A65, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
    wall("left", 1, 0xC5A3, [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
    wall("floor", 2, 0x5E21, [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
    wall("ceiling", 3, 0x87B4, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
];

/// A row of [`MARKER_WALLS`].
const fn wall(
    id: &'static str,
    face: usize,
    code: u32,
    x_axis: [f64; 3],
    y_axis: [f64; 3],
) -> MarkerWall {
    MarkerWall {
        id,
        face,
        code,
        x_axis,
        y_axis,
    }
}

impl MarkerWall {
    /// The marker's pose in the room: rotation (columns: its axes in the room frame) and centre.
    /// The frame is the one `visphere pose` reports (IPPE_SQUARE's, [`crate::pose`]): x right,
    /// y up, z = x × y out of the wall, towards the room.
    #[must_use]
    pub fn pose_in_room(&self) -> (DMat3, DVec3) {
        let (x, down) = (
            DVec3::from_array(self.x_axis),
            DVec3::from_array(self.y_axis),
        );
        let (y, z) = (-down, x.cross(-down));
        (DMat3::from_cols(x, y, z), -z * ROOM_HALF)
    }
}

/// The markers a scene shows.
#[must_use]
pub fn scene_markers(kind: SceneKind) -> &'static [MarkerWall] {
    match kind {
        SceneKind::Room => &MARKER_WALLS[..1],
        SceneKind::Markers => &MARKER_WALLS,
        SceneKind::Checker => &[],
    }
}

/// Half the room's side, metres (`ROOM_HALF` in scene.wgsl).
pub const ROOM_HALF: f64 = 2.0;
/// Checker period on the walls, metres.
pub const CHECKER_PERIOD: f64 = 0.5;
/// Half the marker's side, metres.
pub const MARKER_HALF: f64 = 0.3;
/// The marker's 4 x 4 code, row-major from the top-left, 1 = white.
pub const MARKER_CODE: u32 = 0x9A5C;

/// A marker of a rendered scene as the view sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerTruth {
    /// The marker's wall and code.
    pub marker: MarkerWall,
    /// Its side, metres.
    pub size: MarkerSize,
    /// Marker-to-view pose (rotation columns: the marker's axes in the view's frame; translation:
    /// its centre), as `visphere pose` reports it.
    pub pose: Pose,
    /// Corners A, B, C, D in the view's frame.
    pub corners_view: [DVec3; 4],
    /// Their pixels in the rendered picture, `None` where outside the view's domain.
    pub corners_px: [Option<DVec2>; 4],
}

/// The markers of `kind` seen through `view` from `camera` (room frame): the view's rotation
/// R_v takes view rays to room rays, so a room point p is R_vᵀ(p − camera) in the view's frame.
#[must_use]
pub fn marker_truth(kind: SceneKind, view: &View, camera: DVec3) -> Vec<MarkerTruth> {
    let to_view = view.rotation.transpose();
    let size = MarkerSize::square(2.0 * MARKER_HALF);
    scene_markers(kind)
        .iter()
        .map(|marker| {
            let (rotation, centre) = marker.pose_in_room();
            let pose = Pose {
                rotation: to_view * rotation,
                translation: to_view * (centre - camera),
            };
            let corners_view = size
                .object_points()
                .map(|p| pose.rotation * p + pose.translation);
            let corners_px = corners_view.map(|c| view.pixel_of_view_ray(c));
            MarkerTruth {
                marker: *marker,
                size,
                pose,
                corners_view,
                corners_px,
            }
        })
        .collect()
}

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
//! * `walls`: the room without markers (a backdrop for [`SceneMarker`]s placed at will);
//! * `checker`: the sphere of directions in sharp 10-degree cells of longitude and latitude
//!   (lon = atan2(x, z), lat = atan2(−y, √(x² + z²))), dark where ⌊lon/10°⌋ + ⌊lat/10°⌋ is even, light where
//!   odd: independent of the camera's position.
//!
//! Markers of any dictionary ([`crate::markers::Dictionary`]), at any pose and size and in any
//! number, are [`SceneMarker`]s placed in the room scenes (not in `checker`): a card of
//! (N + 2 + 2m) x (N + 2 + 2m) cells, the marker's black-bordered N x N code inside a white margin
//! of m cells, seen from its front only (from behind it is not there). The wall markers are
//! [`SceneMarker`]s too ([`MarkerWall::scene_marker`]), without a margin. A ray takes the nearest
//! card it meets in front of the walls (a card on a wall wins over the wall).

use glam::{DMat3, DVec2, DVec3};

use crate::markers::Dictionary;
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
    /// The room without markers.
    Walls = 3,
}

impl std::str::FromStr for SceneKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "room" => Ok(SceneKind::Room),
            "markers" => Ok(SceneKind::Markers),
            "checker" => Ok(SceneKind::Checker),
            "walls" => Ok(SceneKind::Walls),
            other => Err(format!(
                "unknown scene `{other}` (room, markers, walls, checker)"
            )),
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

    /// The wall marker as a [`SceneMarker`] (its 4 x 4 code, no margin).
    #[must_use]
    pub fn scene_marker(&self) -> SceneMarker {
        let (rotation, translation) = self.pose_in_room();
        SceneMarker {
            label: self.id.to_string(),
            dictionary: None,
            marker_id: None,
            code: Some(self.code),
            data_cells: 4,
            cells: (0..16).map(|i| (self.code >> (15 - i)) & 1 == 1).collect(),
            side: 2.0 * MARKER_HALF,
            margin_cells: 0,
            pose: Pose {
                rotation,
                translation,
            },
        }
    }
}

/// A square marker placed in a room scene (module docs): its code's cells and its pose in the
/// room.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneMarker {
    /// Its name in the truth file.
    pub label: String,
    /// The dictionary it comes from, if any.
    pub dictionary: Option<Dictionary>,
    /// Its id in that dictionary.
    pub marker_id: Option<usize>,
    /// A wall marker's 4 x 4 code (row-major from the top-left, 1 = white).
    pub code: Option<u32>,
    /// Data cells per side, N (at most 7: the GPU holds 64 bits).
    pub data_cells: usize,
    /// The N x N data cells, row-major from the top-left, `true` = white.
    pub cells: Vec<bool>,
    /// Side of the black square (the marker's size for `visphere pose`), metres.
    pub side: f64,
    /// White cells around the black border.
    pub margin_cells: u32,
    /// Marker-to-room pose: rotation columns x right, y up, z out of its face (towards whoever
    /// sees it), translation its centre, metres.
    pub pose: Pose,
}

/// Why a marker cannot be placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlaceMarkerError {
    /// No such id in the dictionary.
    #[error("{dictionary} has no marker {id} (ids 0 to {last})")]
    NoSuchId {
        /// The dictionary.
        dictionary: Dictionary,
        /// The id asked for.
        id: usize,
        /// Its last id.
        last: usize,
    },
    /// A side that is not a positive finite length, or a pose that is not a rotation.
    #[error("marker {0}: its side must be positive and finite and its rotation a rotation")]
    Degenerate(String),
    /// A card that reaches out of the room: the walls hide what lies beyond them, and the
    /// truth would give corners the picture does not show.
    #[error(
        "marker {label}: its card reaches {reach:.3} m from the room's centre along an axis, out of the room (a {room} m cube about the origin, walls at ±{half} m): place it inside, or on a wall",
        room = 2.0 * ROOM_HALF,
        half = ROOM_HALF
    )]
    OutsideRoom {
        /// The marker.
        label: String,
        /// The card's farthest corner's largest coordinate, metres.
        reach: f64,
    },
}

/// How far past a wall a card's corner may reach and still count as on the wall, metres.
const WALL_TOLERANCE_M: f64 = 1e-6;

/// Checks that a camera at `camera` (room frame, metres) is inside the room of the room scenes
/// (each coordinate strictly between −[`ROOM_HALF`] and +[`ROOM_HALF`]): the scenes are traced
/// from inside the walls, and from outside they show no room. `checker` does not depend on the
/// camera's position: any finite one is taken.
pub fn check_camera(kind: SceneKind, camera: DVec3) -> Result<(), crate::Error> {
    let reach = camera.abs().max_element();
    if !camera.is_finite() || (kind != SceneKind::Checker && reach >= ROOM_HALF) {
        return Err(crate::Error::InvalidInput(format!(
            "camera at {}, {}, {} m: not inside the room (a {} m cube about the origin: each coordinate between -{ROOM_HALF} and {ROOM_HALF} m, the walls excluded)",
            crate::Compact(camera.x),
            crate::Compact(camera.y),
            crate::Compact(camera.z),
            2.0 * ROOM_HALF
        )));
    }
    Ok(())
}

impl SceneMarker {
    /// Marker `id` of `dictionary` with a black square of `side` metres and a one-cell white
    /// margin, at `pose` (marker to room).
    pub fn from_dictionary(
        dictionary: Dictionary,
        id: usize,
        side: f64,
        pose: Pose,
    ) -> Result<SceneMarker, PlaceMarkerError> {
        let cells = dictionary.cells(id).ok_or(PlaceMarkerError::NoSuchId {
            dictionary,
            id,
            last: dictionary.len().saturating_sub(1),
        })?;
        let label = format!("{dictionary}/{id}");
        let r = pose.rotation;
        let orthonormal = (r.transpose() * r - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .all(|v| v.abs() < 1e-6)
            && r.determinant() > 0.0;
        if !(side.is_finite() && side > 0.0 && orthonormal && pose.translation.is_finite()) {
            return Err(PlaceMarkerError::Degenerate(label));
        }
        let marker = SceneMarker {
            label,
            dictionary: Some(dictionary),
            marker_id: Some(id),
            code: None,
            data_cells: dictionary.data_cells(),
            cells,
            side,
            margin_cells: 1,
            pose,
        };
        let reach = marker.card_reach();
        if reach > ROOM_HALF + WALL_TOLERANCE_M {
            return Err(PlaceMarkerError::OutsideRoom {
                label: marker.label,
                reach,
            });
        }
        Ok(marker)
    }

    /// Half the card's side (its margin included), metres.
    #[must_use]
    pub fn half_card(&self) -> f64 {
        let n = self.data_cells as f64;
        let across = n + 2.0 + 2.0 * f64::from(self.margin_cells);
        self.side / 2.0 * across / (n + 2.0)
    }

    /// The largest coordinate (in absolute value) of the card's four corners in the room,
    /// metres: at most [`ROOM_HALF`] for a card inside the room.
    #[must_use]
    pub fn card_reach(&self) -> f64 {
        let h = self.half_card();
        let (r, c) = (self.pose.rotation, self.pose.translation);
        [(-h, -h), (h, -h), (h, h), (-h, h)]
            .iter()
            .map(|&(x, y)| (c + r.x_axis * x + r.y_axis * y).abs().max_element())
            .fold(0.0, f64::max)
    }

    /// A marker at `centre` (room frame) facing a camera at `camera`, its x axis as near the
    /// room's x as the facing allows, turned by `roll_deg` about its normal.
    pub fn facing(
        dictionary: Dictionary,
        id: usize,
        side: f64,
        centre: DVec3,
        camera: DVec3,
        roll_deg: f64,
    ) -> Result<SceneMarker, PlaceMarkerError> {
        let out = (camera - centre).normalize_or_zero();
        let helper = if out.y.abs() > 0.9 {
            DVec3::Z
        } else {
            DVec3::NEG_Y
        };
        // y up in the room is −y (OpenCV frame, y down).
        let x = helper.cross(out).normalize_or_zero();
        let y = out.cross(x);
        let roll = DMat3::from_axis_angle(out, -roll_deg.to_radians());
        let pose = Pose {
            rotation: roll * DMat3::from_cols(x, y, out),
            translation: centre,
        };
        SceneMarker::from_dictionary(dictionary, id, side, pose)
    }

    /// The bits of [`SceneMarker::cells`], bit i of the 64 the i-th cell (the GPU's form).
    #[must_use]
    pub fn cell_bits(&self) -> u64 {
        self.cells
            .iter()
            .take(64)
            .enumerate()
            .fold(0u64, |bits, (i, &white)| bits | (u64::from(white) << i))
    }

    /// The card's face at room point `p` on its plane: `None` off the card, else the shade
    /// (0.05 black, 0.95 white) of the cell there. `m` is `p` in the card's frame: along its
    /// x axis and down its face (−y), from its centre, metres.
    #[must_use]
    pub fn shade_at(&self, m: DVec2) -> Option<f64> {
        let n = self.data_cells as i64;
        let across = n + 2 + 2 * i64::from(self.margin_cells);
        let half_card = self.half_card();
        if m.x.abs() >= half_card || m.y.abs() >= half_card {
            return None;
        }
        let cell = ((m + DVec2::splat(half_card)) / (2.0 * half_card) * across as f64).floor();
        let margin = i64::from(self.margin_cells);
        let (cx, cy) = (cell.x as i64 - margin, cell.y as i64 - margin);
        let inside = |c: i64| (0..n + 2).contains(&c);
        if !inside(cx) || !inside(cy) {
            return Some(0.95);
        }
        if cx == 0 || cy == 0 || cx == n + 1 || cy == n + 1 {
            return Some(0.05);
        }
        let white = self.cells[((cy - 1) * n + (cx - 1)) as usize];
        Some(if white { 0.95 } else { 0.05 })
    }
}

/// A field of markers of `dictionary` for detection tests, the demo and the benchmark: on rings
/// of constant angle θ off the camera's axis (+z), from 0 to `reach_deg` in steps of
/// `ring_step_deg`, as many on each ring as fit two marker widths apart, each `distance` metres
/// from `camera`, facing it, black squares `side` metres across, turned by 7° + 23° per id (so every quarter
/// turn of the code is seen, and no edge lies along the pixel grid, where a supersampled render's
/// edges fall on its sub-sample grid); ids 0, 1, 2, ... in that order. The rings
/// are at least 1.5 card widths apart (a turned card is up to 1.41 across) (a smaller `ring_step_deg` is widened), so no card hides
/// another.
pub fn marker_field(
    dictionary: Dictionary,
    reach_deg: f64,
    ring_step_deg: f64,
    side: f64,
    distance: f64,
    camera: DVec3,
) -> Result<Vec<SceneMarker>, PlaceMarkerError> {
    let across = 2.0
        * (side * (dictionary.data_cells() + 4) as f64
            / dictionary.cells_across() as f64
            / 2.0
            / distance)
            .atan();
    let ring_step_deg = ring_step_deg.max(1.5 * across.to_degrees());
    let mut markers = Vec::new();
    let mut theta_deg: f64 = 0.0;
    while theta_deg <= reach_deg + 1e-9 && markers.len() < dictionary.len() {
        let theta = theta_deg.to_radians();
        let count = if theta_deg == 0.0 {
            1
        } else {
            ((std::f64::consts::TAU * theta.sin() / (2.0 * across)).floor() as usize).max(1)
        };
        for i in 0..count {
            if markers.len() >= dictionary.len() {
                break;
            }
            let phi = (i as f64 + 0.25 * theta_deg / ring_step_deg) / count as f64
                * std::f64::consts::TAU;
            let direction = DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            );
            let id = markers.len();
            markers.push(SceneMarker::facing(
                dictionary,
                id,
                side,
                camera + direction * distance,
                camera,
                7.0 + 23.0 * id as f64,
            )?);
        }
        theta_deg += ring_step_deg;
    }
    Ok(markers)
}

/// The markers a scene shows of its own (its walls'), then `placed` (none in `checker`).
#[must_use]
pub fn scene_markers(kind: SceneKind, placed: &[SceneMarker]) -> Vec<SceneMarker> {
    let walls: &[MarkerWall] = match kind {
        SceneKind::Room => &MARKER_WALLS[..1],
        SceneKind::Markers => &MARKER_WALLS,
        SceneKind::Checker | SceneKind::Walls => &[],
    };
    if kind == SceneKind::Checker {
        return Vec::new();
    }
    walls
        .iter()
        .map(MarkerWall::scene_marker)
        .chain(placed.iter().cloned())
        .collect()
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
    /// The marker.
    pub marker: SceneMarker,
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

/// The markers of `kind` and `placed` seen through `view` from `camera` (room frame): the view's
/// rotation R_v takes view rays to room rays, so a room point p is R_vᵀ(p − camera) in the view's
/// frame.
#[must_use]
pub fn marker_truth(
    kind: SceneKind,
    placed: &[SceneMarker],
    view: &View,
    camera: DVec3,
) -> Vec<MarkerTruth> {
    let to_view = view.rotation.transpose();
    scene_markers(kind, placed)
        .into_iter()
        .map(|marker| {
            let size = MarkerSize::square(marker.side);
            let pose = Pose {
                rotation: to_view * marker.pose.rotation,
                translation: to_view * (marker.pose.translation - camera),
            };
            let corners_view = size
                .object_points()
                .map(|p| pose.rotation * p + pose.translation);
            let corners_px = corners_view.map(|c| view.pixel_of_view_ray(c));
            MarkerTruth {
                marker,
                size,
                pose,
                corners_view,
                corners_px,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const FAMILY: Dictionary = Dictionary::Aruco {
        cells: 4,
        count: 50,
    };

    fn at(centre: DVec3, side: f64) -> Result<SceneMarker, PlaceMarkerError> {
        SceneMarker::facing(FAMILY, 7, side, centre, DVec3::ZERO, 0.0)
    }

    /// A card is placed inside the room or flat on a wall; one that reaches through a wall (or
    /// lies beyond it, where the walls hide it) is refused, with how far it reaches.
    #[test]
    fn markers_are_placed_inside_the_room_or_on_a_wall() {
        assert!(at(DVec3::new(0.0, 0.0, 1.0), 0.5).is_ok());
        // Flat on the front wall (x right, y up, facing −z): the card's plane is z = 2.
        let on_wall = Pose {
            rotation: DMat3::from_cols(DVec3::X, DVec3::NEG_Y, DVec3::NEG_Z),
            translation: DVec3::new(0.3, -0.2, ROOM_HALF),
        };
        assert!(SceneMarker::from_dictionary(FAMILY, 7, 0.5, on_wall).is_ok());
        // Facing the camera from the same centre, it is tilted through the wall.
        assert!(at(on_wall.translation, 0.5).is_err());
        // 0.5 m of black square (6 cells with the border) and a one-cell margin: half a card is
        // 0.25 x 8/6 m.
        let near_right_wall = Pose {
            translation: DVec3::new(1.8, 0.0, 1.0),
            ..on_wall
        };
        let Err(PlaceMarkerError::OutsideRoom { reach, .. }) =
            SceneMarker::from_dictionary(FAMILY, 7, 0.5, near_right_wall)
        else {
            panic!("a card through the right wall was placed");
        };
        assert!((reach - (1.8 + 0.25 * 8.0 / 6.0)).abs() < 1e-12, "{reach}");
        assert!(matches!(
            at(DVec3::new(0.0, 0.0, 5.0), 0.5),
            Err(PlaceMarkerError::OutsideRoom { .. })
        ));
        let message = at(DVec3::new(0.0, 0.0, 1.0), 10.0).unwrap_err().to_string();
        assert!(message.contains("out of the room"), "{message}");
    }

    /// The room scenes are traced from inside the walls; the checker from anywhere finite.
    #[test]
    fn the_camera_is_inside_the_room() {
        for kind in [SceneKind::Room, SceneKind::Markers, SceneKind::Walls] {
            assert!(check_camera(kind, DVec3::new(1.9, -1.9, 0.0)).is_ok());
            for outside in [
                DVec3::new(ROOM_HALF, 0.0, 0.0),
                DVec3::new(0.0, -5.0, 0.0),
                DVec3::new(0.0, 0.0, 1e300),
            ] {
                let error = check_camera(kind, outside).unwrap_err().to_string();
                assert!(error.contains("not inside the room"), "{error}");
            }
        }
        assert!(check_camera(SceneKind::Checker, DVec3::new(0.0, 0.0, 5.0)).is_ok());
        assert!(check_camera(SceneKind::Checker, DVec3::new(f64::NAN, 0.0, 0.0)).is_err());
    }
}

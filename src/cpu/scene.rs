// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/scene.wgsl`, and the test scene's definition: a 4 m cube room around the
//! camera (OpenCV frame: x right, y down, z forward), each wall tinted and covered in a smooth
//! checker of period 0.5 m, with a 0.6 m square marker (black border, 4 x 4 code) centred on the
//! front wall z = +2 m. Rendered through any view; pixels outside the view's domain are
//! transparent. Rows in parallel; f64 rays, f32 colours.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use super::sampling::pack;
use crate::picture::PackedImage;
use crate::view::View;

/// Half the room's side, metres (`ROOM_HALF` in scene.wgsl).
pub const ROOM_HALF: f64 = 2.0;
/// Checker period on the walls, metres.
pub const CHECKER_PERIOD: f64 = 0.5;
/// Half the marker's side, metres.
pub const MARKER_HALF: f64 = 0.3;
/// The marker's 4 x 4 code, row-major from the top-left, 1 = white.
pub const MARKER_CODE: u32 = 0x9A5C;

fn wall_tint(face: usize) -> [f64; 3] {
    [
        [0.95, 0.55, 0.45],
        [0.45, 0.85, 0.55],
        [0.75, 0.75, 0.75],
        [0.55, 0.65, 0.95],
        [0.95, 0.9, 0.6],
        [0.8, 0.6, 0.9],
    ][face.min(5)]
}

/// The colour seen along unit ray `d` from `o` inside the room.
#[must_use]
pub fn scene_colour(o: DVec3, d: DVec3) -> [f64; 3] {
    let bound = |c: f64| if c > 0.0 { ROOM_HALF } else { -ROOM_HALF };
    let t = (DVec3::new(bound(d.x), bound(d.y), bound(d.z)) - o) / d;
    let (mut hit, mut axis) = (t.x, 0);
    if t.y < hit {
        (hit, axis) = (t.y, 1);
    }
    if t.z < hit {
        (hit, axis) = (t.z, 2);
    }
    let p = o + d * hit;
    let (uv, positive) = match axis {
        0 => (DVec2::new(p.y, p.z), d.x > 0.0),
        1 => (DVec2::new(p.x, p.z), d.y > 0.0),
        _ => (DVec2::new(p.x, p.y), d.z > 0.0),
    };
    let face = axis * 2 + usize::from(!positive);
    if face == 4 && uv.x.abs() < MARKER_HALF && uv.y.abs() < MARKER_HALF {
        let cell = ((uv + DVec2::splat(MARKER_HALF)) / (2.0 * MARKER_HALF) * 6.0).floor();
        let (cx, cy) = (cell.x as i32, cell.y as i32);
        if cx == 0 || cy == 0 || cx == 5 || cy == 5 {
            return [0.05; 3];
        }
        let bit = ((cy - 1) * 4 + (cx - 1)) as u32;
        return if (MARKER_CODE >> (15 - bit)) & 1 == 1 {
            [0.95; 3]
        } else {
            [0.05; 3]
        };
    }
    let tau = std::f64::consts::TAU;
    let wave = (tau * uv.x / CHECKER_PERIOD).sin() * (tau * uv.y / CHECKER_PERIOD).sin();
    wall_tint(face).map(|c| c * (0.6 + 0.35 * wave))
}

/// The scene through `view`, from camera position `camera` (metres, room frame); the view's
/// rotation takes its rays to room rays.
#[must_use]
pub fn scene(view: &View, camera: DVec3) -> PackedImage {
    let (width, height) = (view.width(), view.height());
    let mut pixels = vec![0u32; width as usize * height as usize];
    pixels
        .par_chunks_mut(width as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                if let Some(ray) = view.input_ray(DVec2::new(x as f64, y as f64)) {
                    let c = scene_colour(camera, ray.normalize());
                    *out = pack([c[0] as f32, c[1] as f32, c[2] as f32, 1.0]);
                }
            }
        });
    PackedImage {
        width,
        height,
        pixels,
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/scene.wgsl`: the test scenes defined in [`crate::scene`], rendered
//! through any view, N x N rays a pixel at offsets ((i + ½)/N − ½, (j + ½)/N − ½); the colour is
//! averaged over the rays inside the view's domain and alpha is their share (0 outside). Rows in
//! parallel; f64 rays, f32 colours.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use super::sampling::pack;
use crate::picture::PackedImage;
use crate::scene::{
    CHECKER_CELL_DEG, CHECKER_PERIOD, CHECKER_SHADES, ROOM_HALF, SceneKind, SceneMarker,
    scene_markers,
};
use crate::view::View;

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

/// How far past the wall a card on it still wins (relative to the ray's length to the wall).
const ON_WALL: f64 = 1e-5;

/// The colour of `kind` with `markers` (its own and placed ones, [`scene_markers`]) seen along
/// unit ray `d` from `o` inside the room.
#[must_use]
pub fn colour_of(kind: SceneKind, markers: &[SceneMarker], o: DVec3, d: DVec3) -> [f64; 3] {
    if kind == SceneKind::Checker {
        let lon = d.x.atan2(d.z).to_degrees();
        let lat = (-d.y).atan2(d.x.hypot(d.z)).to_degrees();
        let parity = ((lon / CHECKER_CELL_DEG).floor() + (lat / CHECKER_CELL_DEG).floor()) as i64;
        return [CHECKER_SHADES[parity.rem_euclid(2) as usize]; 3];
    }
    room_colour(o, d, markers)
}

/// The shade of the nearest card along the ray that lies before `wall_t`, if any.
fn card_shade(o: DVec3, d: DVec3, wall_t: f64, markers: &[SceneMarker]) -> Option<f64> {
    let mut nearest: Option<(f64, f64)> = None;
    for marker in markers {
        let out = marker.pose.rotation.z_axis;
        let facing = d.dot(out);
        if facing >= 0.0 {
            continue;
        }
        let t = (marker.pose.translation - o).dot(out) / facing;
        if t <= 0.0 || t > wall_t * (1.0 + ON_WALL) || nearest.is_some_and(|(n, _)| t >= n) {
            continue;
        }
        let offset = o + d * t - marker.pose.translation;
        let m = DVec2::new(
            offset.dot(marker.pose.rotation.x_axis),
            -offset.dot(marker.pose.rotation.y_axis),
        );
        if let Some(shade) = marker.shade_at(m) {
            nearest = Some((t, shade));
        }
    }
    nearest.map(|(_, shade)| shade)
}

fn room_colour(o: DVec3, d: DVec3, markers: &[SceneMarker]) -> [f64; 3] {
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
    if let Some(shade) = card_shade(o, d, hit, markers) {
        return [shade; 3];
    }
    let tau = std::f64::consts::TAU;
    let wave = (tau * uv.x / CHECKER_PERIOD).sin() * (tau * uv.y / CHECKER_PERIOD).sin();
    wall_tint(face).map(|c| c * (0.6 + 0.35 * wave))
}

/// The room scene through `view`, from camera position `camera` (metres, room frame), one ray
/// a pixel; the view's rotation takes its rays to room rays.
#[must_use]
pub fn scene(view: &View, camera: DVec3) -> PackedImage {
    render(view, SceneKind::Room, &[], camera, 1)
}

/// `kind` with `placed` markers through `view` from `camera`, `supersample` x `supersample` rays
/// a pixel (module docs).
#[must_use]
pub fn render(
    view: &View,
    kind: SceneKind,
    placed: &[SceneMarker],
    camera: DVec3,
    supersample: u32,
) -> PackedImage {
    let markers = scene_markers(kind, placed);
    let (width, height) = (view.width(), view.height());
    let n = supersample.max(1);
    let mut pixels = vec![0u32; width as usize * height as usize];
    pixels
        .par_chunks_mut(width.max(1) as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let (mut sum, mut inside) = ([0.0f32; 3], 0u32);
                for j in 0..n {
                    for i in 0..n {
                        let offset = |k: u32| (f64::from(k) + 0.5) / f64::from(n) - 0.5;
                        let pixel = DVec2::new(x as f64 + offset(i), y as f64 + offset(j));
                        if let Some(ray) = view.input_ray(pixel) {
                            let c = colour_of(kind, &markers, camera, ray.normalize());
                            for (s, v) in sum.iter_mut().zip(c) {
                                *s += v as f32;
                            }
                            inside += 1;
                        }
                    }
                }
                // Colour averaged over the rays inside the view's domain, alpha their share.
                if inside > 0 {
                    let k = inside as f32;
                    *out = pack([sum[0] / k, sum[1] / k, sum[2] / k, k / (n * n) as f32]);
                }
            }
        });
    PackedImage {
        width,
        height,
        pixels,
    }
}

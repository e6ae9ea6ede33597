// SPDX-License-Identifier: MIT OR Apache-2.0
//! Overlays drawn through the lens model: 3-D segments are sampled densely and each sample is
//! projected, so straight edges bend as the lens bends them (fisheye pictures included).

use glam::{DVec2, DVec3};
use image::{Rgba, RgbaImage};

use crate::lens::Lens;
use crate::pose::{MarkerSize, Pose};

/// Samples per 3-D segment.
const SEGMENT_SAMPLES: usize = 96;

/// Colours of the overlay.
const OUTLINE: Rgba<u8> = Rgba([255, 255, 0, 255]);
const X_AXIS: Rgba<u8> = Rgba([255, 40, 40, 255]);
const Y_AXIS: Rgba<u8> = Rgba([40, 255, 40, 255]);
const Z_AXIS: Rgba<u8> = Rgba([60, 120, 255, 255]);

/// Draws a marker's outline and its x (red), y (green), z (blue) axes, each half the marker's
/// smaller side long, onto `picture`, whose pixels are `lens`'s.
pub fn draw_marker(picture: &mut RgbaImage, lens: &Lens, pose: &Pose, size: MarkerSize) {
    let thickness = (f64::from(picture.width().max(picture.height())) / 500.0).clamp(1.0, 6.0);
    let corners = size.object_points();
    for i in 0..4 {
        draw_segment(
            picture,
            lens,
            pose,
            corners[i],
            corners[(i + 1) % 4],
            OUTLINE,
            thickness,
        );
    }
    let length = size.width.min(size.height) / 2.0;
    for (axis, colour) in [(DVec3::X, X_AXIS), (DVec3::Y, Y_AXIS), (DVec3::Z, Z_AXIS)] {
        draw_segment(
            picture,
            lens,
            pose,
            DVec3::ZERO,
            axis * length,
            colour,
            thickness,
        );
    }
}

/// Draws the marker-frame segment from `a` to `b`, projected through `lens`.
fn draw_segment(
    picture: &mut RgbaImage,
    lens: &Lens,
    pose: &Pose,
    a: DVec3,
    b: DVec3,
    colour: Rgba<u8>,
    thickness: f64,
) {
    let project = |t: f64| lens.direction_to_pixel(pose.rotation * a.lerp(b, t) + pose.translation);
    let mut previous = project(0.0);
    for step in 1..=SEGMENT_SAMPLES {
        let current = project(step as f64 / SEGMENT_SAMPLES as f64);
        if let (Some(p), Some(q)) = (previous, current) {
            draw_line(picture, p, q, colour, thickness);
        }
        previous = current;
    }
}

/// A straight line of the given thickness (pixels) between two pixel positions.
fn draw_line(picture: &mut RgbaImage, p: DVec2, q: DVec2, colour: Rgba<u8>, thickness: f64) {
    let length = p.distance(q);
    // Skip pieces that jump across the picture (a lens's seam) or lie far outside it.
    if length > f64::from(picture.width().max(picture.height())) / 4.0 {
        return;
    }
    let steps = (length * 2.0).ceil().max(1.0) as usize;
    let radius = thickness / 2.0;
    for s in 0..=steps {
        let c = p.lerp(q, s as f64 / steps as f64);
        let (x0, x1) = ((c.x - radius).floor() as i64, (c.x + radius).ceil() as i64);
        let (y0, y1) = ((c.y - radius).floor() as i64, (c.y + radius).ceil() as i64);
        for y in y0.max(0)..=y1.min(i64::from(picture.height()) - 1) {
            for x in x0.max(0)..=x1.min(i64::from(picture.width()) - 1) {
                if DVec2::new(x as f64, y as f64).distance(c) <= radius + 0.5 {
                    picture.put_pixel(x as u32, y as u32, colour);
                }
            }
        }
    }
}

/// Renders a flat rectangle of `size` at `pose` through `lens`, one ray per pixel: where the
/// ray meets the rectangle, `texture(u, v)` gives the colour, with (u, v) in [0, 1]² from corner
/// A (u right along AB, v down along AD); elsewhere `background`. For tests and the demo:
/// pictures with an analytic ground truth.
pub fn render_rectangle<F>(
    lens: &Lens,
    pose: &Pose,
    size: MarkerSize,
    texture: F,
    background: Rgba<u8>,
) -> RgbaImage
where
    F: Fn(f64, f64) -> Rgba<u8> + Sync,
{
    use rayon::prelude::*;
    let (width, height) = (lens.width(), lens.height());
    let normal = pose.rotation.z_axis;
    let mut picture = RgbaImage::from_pixel(width, height, background);
    picture
        .par_chunks_mut(width as usize * 4)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, pixel) in row.chunks_mut(4).enumerate() {
                let Some(ray) = lens.pixel_to_direction(DVec2::new(x as f64, y as f64)) else {
                    continue;
                };
                let t = pose.translation.dot(normal) / ray.dot(normal);
                if t.is_nan() || t <= 0.0 {
                    continue;
                }
                let local = pose.rotation.transpose() * (ray * t - pose.translation);
                let (u, v) = (local.x / size.width + 0.5, 0.5 - local.y / size.height);
                if (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v) {
                    pixel.copy_from_slice(&texture(u, v).0);
                }
            }
        });
    picture
}

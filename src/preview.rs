// SPDX-License-Identifier: MIT OR Apache-2.0
//! A picture of a vector map for people: each direction as a colour (the paper's
//! c = (v + 1)/2), circles of equal incidence angle every 10° in black, the 90° circle (the
//! edge of the front hemisphere) in white, meridians every 30° in grey, and texels outside the
//! lens's domain black.

use image::{Rgb, RgbImage};

use crate::lens::VectorMap;

/// Spacing of the equal-angle circles, degrees.
const CIRCLE_STEP_DEG: f32 = 10.0;
/// Spacing of the meridians, degrees.
const MERIDIAN_STEP_DEG: f32 = 30.0;

/// The preview picture of `map`, one pixel per texel.
#[must_use]
pub fn vector_map_preview(map: &VectorMap) -> RgbImage {
    let (w, h) = (map.width, map.height);
    let angles = |x: u32, y: u32| -> Option<(f32, f32)> {
        let t = map.texel(x, y);
        (t.w > 0.5).then(|| {
            (
                t.z.clamp(-1.0, 1.0).acos().to_degrees(),
                t.y.atan2(t.x).to_degrees(),
            )
        })
    };
    RgbImage::from_fn(w, h, |x, y| {
        let Some((theta, phi)) = angles(x, y) else {
            return Rgb([0, 0, 0]);
        };
        let neighbours = [
            (x + 1 < w).then(|| angles(x + 1, y)),
            (y + 1 < h).then(|| angles(x, y + 1)),
        ];
        let band = |a: f32, step: f32| (a / step).floor() as i32;
        let mut on_circle = false;
        let mut on_horizon = false;
        let mut on_meridian = false;
        for (t, p) in neighbours.into_iter().flatten().flatten() {
            if band(theta, CIRCLE_STEP_DEG) != band(t, CIRCLE_STEP_DEG) {
                on_circle = true;
                on_horizon |= (theta - 90.0).signum() != (t - 90.0).signum();
            }
            // Crossing the ±180° cut is crossing a meridian too (180 is a multiple of the step).
            let crosses = (phi - p).abs() > 180.0
                || band(phi, MERIDIAN_STEP_DEG) != band(p, MERIDIAN_STEP_DEG);
            if theta > 5.0 && crosses {
                on_meridian = true;
            }
        }
        if on_horizon {
            Rgb([255, 255, 255])
        } else if on_circle {
            Rgb([0, 0, 0])
        } else if on_meridian {
            Rgb([96, 96, 96])
        } else {
            let t = map.texel(x, y);
            let colour = |v: f32| ((v + 1.0) * 0.5 * 255.0).round().clamp(0.0, 255.0) as u8;
            Rgb([colour(t.x), colour(t.y), colour(t.z)])
        }
    })
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/shared/sampling.wgsl`: the same filters, taps and clamps, in f32.
#![expect(
    clippy::needless_range_loop,
    reason = "keeps the loops comparable with the WGSL module"
)]

use crate::picture::{FloatImage, PackedImage};
use crate::sampling::Filter;

/// What the filters read: a picture's pixels as RGBA f32, clamped to the edge.
pub trait Texels: Sync {
    /// Width.
    fn width(&self) -> u32;
    /// Height.
    fn height(&self) -> u32;
    /// The pixel at (x, y), which lie inside the picture.
    fn at(&self, x: u32, y: u32) -> [f32; 4];
    /// Whether filtered values are clamped to [0, 1] (integer pictures; float data is not).
    fn unit_range(&self) -> bool;
}

impl Texels for PackedImage {
    fn width(&self) -> u32 {
        self.width
    }
    fn height(&self) -> u32 {
        self.height
    }
    fn at(&self, x: u32, y: u32) -> [f32; 4] {
        unpack(self.pixels[(y * self.width + x) as usize])
    }
    fn unit_range(&self) -> bool {
        true
    }
}

impl Texels for FloatImage {
    fn width(&self) -> u32 {
        self.width
    }
    fn height(&self) -> u32 {
        self.height
    }
    fn at(&self, x: u32, y: u32) -> [f32; 4] {
        self.pixels[(y * self.width + x) as usize]
    }
    fn unit_range(&self) -> bool {
        self.unit_range
    }
}

/// `unpack4x8unorm`.
fn unpack(p: u32) -> [f32; 4] {
    p.to_le_bytes().map(|b| f32::from(b) / 255.0)
}

/// `pack4x8unorm`: clamp, scale, round to nearest.
#[must_use]
pub fn pack(c: [f32; 4]) -> u32 {
    u32::from_le_bytes(c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
}

fn texel<T: Texels + ?Sized>(image: &T, x: i32, y: i32) -> [f32; 4] {
    let cx = x.clamp(0, image.width() as i32 - 1) as u32;
    let cy = y.clamp(0, image.height() as i32 - 1) as u32;
    image.at(cx, cy)
}

fn add_scaled(sum: &mut [f32; 4], c: [f32; 4], w: f32) {
    for k in 0..4 {
        sum[k] += c[k] * w;
    }
}

/// The Catmull-Rom weights of the taps at offsets -1, 0, 1, 2 for fraction `t`:
/// ½ (−t³ + 2t² − t, 3t³ − 5t² + 2, −3t³ + 4t² + t, t³ − t²), summing to 1 (the fast path uses
/// these too).
#[inline(always)]
pub(crate) fn catmull_rom_weights(t: f32) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// The Lanczos-3 weight L(x) = 3 sin(πx) sin(πx/3) / (πx)², 1 at x = 0, 0 for |x| >= 3 (the
/// fast path computes the same from sine identities, tested against this).
pub(crate) fn lanczos3_weight(x: f32) -> f32 {
    let ax = x.abs();
    if ax < 1e-6 {
        return 1.0;
    }
    if ax >= 3.0 {
        return 0.0;
    }
    let px = std::f32::consts::PI * x;
    3.0 * px.sin() * (px / 3.0).sin() / (px * px)
}

/// The picture at pixel position `p` through `filter`, RGBA in [0, 1].
#[must_use]
pub fn sample<T: Texels + ?Sized>(image: &T, p: [f32; 2], filter: Filter) -> [f32; 4] {
    if filter == Filter::Nearest {
        return texel(
            image,
            (p[0] + 0.5).floor() as i32,
            (p[1] + 0.5).floor() as i32,
        );
    }
    let (bx, by) = (p[0].floor(), p[1].floor());
    let (fx, fy) = (p[0] - bx, p[1] - by);
    let (x0, y0) = (bx as i32, by as i32);
    let mut sum = [0.0f32; 4];
    match filter {
        Filter::Bilinear => {
            let mix = |a: [f32; 4], b: [f32; 4], t: f32| {
                std::array::from_fn::<f32, 4, _>(|k| a[k] + (b[k] - a[k]) * t)
            };
            let top = mix(texel(image, x0, y0), texel(image, x0 + 1, y0), fx);
            let bottom = mix(texel(image, x0, y0 + 1), texel(image, x0 + 1, y0 + 1), fx);
            return mix(top, bottom, fy);
        }
        Filter::Bicubic => {
            let (wx, wy) = (catmull_rom_weights(fx), catmull_rom_weights(fy));
            for j in 0..4 {
                let mut row = [0.0f32; 4];
                for i in 0..4 {
                    add_scaled(
                        &mut row,
                        texel(image, x0 - 1 + i as i32, y0 - 1 + j as i32),
                        wx[i],
                    );
                }
                add_scaled(&mut sum, row, wy[j]);
            }
        }
        Filter::Lanczos3 | Filter::Nearest => {
            // Separable weights at offsets -2..3, normalised to sum 1.
            let wx: [f32; 6] = std::array::from_fn(|i| lanczos3_weight(i as f32 - 2.0 - fx));
            let wx_sum: f32 = wx.iter().sum();
            let mut weight_sum = 0.0;
            for j in -2..=3 {
                let wy = lanczos3_weight(j as f32 - fy);
                let mut row = [0.0f32; 4];
                for i in 0..6 {
                    add_scaled(&mut row, texel(image, x0 - 2 + i as i32, y0 + j), wx[i]);
                }
                add_scaled(&mut sum, row, wy);
                weight_sum += wy * wx_sum;
            }
            sum = sum.map(|v| v / weight_sum);
        }
    }
    // Bicubic and Lanczos overshoot near edges: clamped to [0, 1] for integer pictures.
    if image.unit_range() {
        sum.map(|v| v.clamp(0.0, 1.0))
    } else {
        sum
    }
}

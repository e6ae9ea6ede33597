// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/remap.wgsl`: each output pixel samples the source at its map entry with
//! the shared filters (N x N samples placed through the map's local derivative when
//! supersampling), or takes the background; 8-bit pictures come out packed RGBA8, 16-bit ones
//! quantised to 16 bits as the kernel's pack2x16unorm does, float ones as they are. Rows in
//! parallel. The production path for 8-bit pictures is [`crate::fast::remap`] (within 1 LSB of
//! the code here, tested there).

use rayon::prelude::*;

use super::sampling::{Texels, pack, sample};
use crate::picture::{FloatImage, PackedImage};
use crate::sampling::{Background, Filter};
use crate::view::ReprojectionMap;

pub(crate) fn remap_with<T: Texels, O: Copy + Send>(
    source: &T,
    map: &ReprojectionMap,
    filter: Filter,
    supersample: u32,
    background: O,
    encode: impl Fn([f32; 4]) -> O + Sync,
) -> Vec<O> {
    let (sw, sh) = (source.width() as f32 - 0.5, source.height() as f32 - 0.5);
    let inside = |p: [f32; 2]| p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= sw && p[1] <= sh;
    let (w, h) = (map.width as usize, map.height as usize);
    let mut pixels = vec![background; map.coords.len()];
    pixels.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            let p = map.coords[y * w + x];
            if inside(p) {
                *out = encode(supersampled(
                    source,
                    map,
                    filter,
                    supersample,
                    (x, y, w, h),
                    p,
                    &inside,
                ));
            }
        }
    });
    pixels
}

/// As `supersampled` in remap.wgsl: N x N samples spread over the output pixel through the map's
/// local derivative (forward differences, backward at the last row and column), or one sample
/// where a neighbour has no source or N = 1.
fn supersampled<T: Texels>(
    source: &T,
    map: &ReprojectionMap,
    filter: Filter,
    n: u32,
    (x, y, w, h): (usize, usize, usize, usize),
    p: [f32; 2],
    inside: &impl Fn([f32; 2]) -> bool,
) -> [f32; 4] {
    if n <= 1 {
        return sample(source, p, filter);
    }
    let index = y * w + x;
    let diff = |a: [f32; 2], b: [f32; 2]| [a[0] - b[0], a[1] - b[1]];
    let dx = if x + 1 < w {
        diff(map.coords[index + 1], p)
    } else if x > 0 {
        diff(p, map.coords[index - 1])
    } else {
        [0.0; 2]
    };
    let dy = if y + 1 < h {
        diff(map.coords[index + w], p)
    } else if y > 0 {
        diff(p, map.coords[index - w])
    } else {
        [0.0; 2]
    };
    let at = |a: f32, b: f32| [p[0] + dx[0] * a + dy[0] * b, p[1] + dx[1] * a + dy[1] * b];
    if !inside(at(1.0, 0.0))
        || !inside(at(0.0, 1.0))
        || !inside(at(-1.0, 0.0))
        || !inside(at(0.0, -1.0))
    {
        return sample(source, p, filter);
    }
    let mut sum = [0.0f32; 4];
    for j in 0..n {
        for i in 0..n {
            let o = [
                (i as f32 + 0.5) / n as f32 - 0.5,
                (j as f32 + 0.5) / n as f32 - 0.5,
            ];
            let c = sample(source, at(o[0], o[1]), filter);
            for (s, v) in sum.iter_mut().zip(c) {
                *s += v;
            }
        }
    }
    sum.map(|v| v / (n * n) as f32)
}

/// An 8-bit `source` sampled through `map`, one sample per pixel.
#[must_use]
pub fn remap(
    source: &PackedImage,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
) -> PackedImage {
    remap_supersampled(source, map, filter, background, 1)
}

/// An 8-bit `source` sampled through `map` with `supersample` x `supersample` samples a pixel.
#[must_use]
pub fn remap_supersampled(
    source: &PackedImage,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
    supersample: u32,
) -> PackedImage {
    let background = pack(background.0);
    let pixels = remap_with(source, map, filter, supersample, background, pack);
    PackedImage {
        width: map.width,
        height: map.height,
        pixels,
    }
}

/// `pack2x16unorm` then unpack: the kernel's 16-bit quantisation.
fn quantise16(c: [f32; 4]) -> [f32; 4] {
    c.map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() / 65535.0)
}

/// A 16-bit or float `source` sampled through `map`, one sample per pixel.
#[must_use]
pub fn remap_float(
    source: &FloatImage,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
) -> FloatImage {
    remap_float_supersampled(source, map, filter, background, 1)
}

/// A 16-bit or float `source` sampled through `map` with `supersample`² samples a pixel.
#[must_use]
pub fn remap_float_supersampled(
    source: &FloatImage,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
    supersample: u32,
) -> FloatImage {
    let unit = source.unit_range;
    let encode = move |c: [f32; 4]| if unit { quantise16(c) } else { c };
    let pixels = remap_with(
        source,
        map,
        filter,
        supersample,
        encode(background.0),
        encode,
    );
    FloatImage {
        width: map.width,
        height: map.height,
        pixels,
        unit_range: unit,
    }
}

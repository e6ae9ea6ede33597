// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/remap.wgsl`: each output pixel samples the source at its map entry with
//! the shared filters, or takes the background; 8-bit pictures come out packed RGBA8, 16-bit
//! ones quantised to 16 bits as the kernel's pack2x16unorm does, float ones as they are. Rows in
//! parallel.

use rayon::prelude::*;

use super::sampling::{FloatImage, PackedImage, Texels, pack, sample};
use crate::sampling::{Background, Filter};
use crate::view::ReprojectionMap;

fn remap_with<T: Texels, O: Copy + Send>(
    source: &T,
    map: &ReprojectionMap,
    filter: Filter,
    background: O,
    encode: impl Fn([f32; 4]) -> O + Sync,
) -> Vec<O> {
    let (sw, sh) = (source.width() as f32 - 0.5, source.height() as f32 - 0.5);
    let mut pixels = vec![background; map.coords.len()];
    pixels
        .par_chunks_mut(map.width as usize)
        .zip(map.coords.par_chunks(map.width as usize))
        .for_each(|(row, coords)| {
            for (out, p) in row.iter_mut().zip(coords) {
                if p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= sw && p[1] <= sh {
                    *out = encode(sample(source, *p, filter));
                }
            }
        });
    pixels
}

/// An 8-bit `source` sampled through `map`.
#[must_use]
pub fn remap(
    source: &PackedImage,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
) -> PackedImage {
    let pixels = remap_with(source, map, filter, pack(background.0), pack);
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

/// A 16-bit or float `source` sampled through `map`.
#[must_use]
pub fn remap_float(
    source: &FloatImage,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
) -> FloatImage {
    let unit = source.unit_range;
    let encode = move |c: [f32; 4]| if unit { quantise16(c) } else { c };
    let pixels = remap_with(source, map, filter, encode(background.0), encode);
    FloatImage {
        width: map.width,
        height: map.height,
        pixels,
        unit_range: unit,
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/remap.wgsl`: each output pixel samples the source at its map entry with
//! the shared filters, or takes the background. Rows in parallel.

use rayon::prelude::*;

use super::sampling::{PackedImage, pack, sample};
use crate::sampling::{Background, Filter};
use crate::view::ReprojectionMap;

/// `source` sampled through `map`.
#[must_use]
pub fn remap(
    source: &PackedImage,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
) -> PackedImage {
    let background = pack(background.0);
    let (sw, sh) = (source.width as f32 - 0.5, source.height as f32 - 0.5);
    let mut pixels = vec![background; map.coords.len()];
    pixels
        .par_chunks_mut(map.width as usize)
        .zip(map.coords.par_chunks(map.width as usize))
        .for_each(|(row, coords)| {
            for (out, p) in row.iter_mut().zip(coords) {
                if p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= sw && p[1] <= sh {
                    *out = pack(sample(source, *p, filter));
                }
            }
        });
    PackedImage {
        width: map.width,
        height: map.height,
        pixels,
    }
}

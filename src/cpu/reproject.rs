// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/reproject.wgsl`: every output pixel's ray, turned by the view's
//! orientation, is looked up in the input lens (f64; any lens, vector maps included) and the
//! source is sampled there with the shared filters (f32). Rows in parallel.

use glam::DVec2;
use rayon::prelude::*;

use super::sampling::{PackedImage, pack, sample};
use crate::lens::Lens;
use crate::sampling::{Background, Filter};
use crate::view::View;

/// Reprojects `source`, taken through `lens`, into `view`.
#[must_use]
pub fn reproject(
    lens: &Lens,
    source: &PackedImage,
    view: &View,
    filter: Filter,
    background: Background,
) -> PackedImage {
    let (width, height) = (view.width(), view.height());
    let background = pack(background.0);
    let mut pixels = vec![background; width as usize * height as usize];
    pixels
        .par_chunks_mut(width as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let Some(ray) = view.input_ray(DVec2::new(x as f64, y as f64)) else {
                    continue;
                };
                let Some(p) = lens
                    .direction_to_pixel(ray)
                    .filter(|p| lens.contains_pixel(*p))
                else {
                    continue;
                };
                *out = pack(sample(source, [p.x as f32, p.y as f32], filter));
            }
        });
    PackedImage {
        width,
        height,
        pixels,
    }
}

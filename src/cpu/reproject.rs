// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/reproject.wgsl`: the reprojection map of any input lens (vector maps
//! included) and view, in f64, stored as f32. Rows in parallel. Also the map into an
//! equirectangular environment picture ([`environment_map`]), which the kernel does not take
//! (its input is a universal lens), so the engine computes it here.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::lens::Lens;
use crate::view::{REPROJECT_INVALID, ReprojectionMap, View, equirectangular_pixel};

/// The map from `view`'s pixels to pixels of pictures taken through `lens`.
#[must_use]
pub fn reproject_map(lens: &Lens, view: &View) -> ReprojectionMap {
    map_with(view, (lens.width(), lens.height()), |ray| {
        lens.direction_to_pixel(ray)
            .filter(|p| lens.contains_pixel(*p))
    })
}

/// The map from `view`'s pixels to pixels of a `width` x `height` equirectangular picture of the
/// whole sphere (the convention of [`crate::view`]): every ray has a source. Near the ±180°
/// seam a filter's taps are clamped to the picture's edge, not wrapped.
#[must_use]
pub fn environment_map(view: &View, (width, height): (u32, u32)) -> ReprojectionMap {
    map_with(view, (width, height), |ray| {
        Some(equirectangular_pixel(ray, width, height))
    })
}

/// The map of `view` into a `source` sized picture, through `source_pixel` (ray to pixel, `None`
/// without one).
fn map_with(
    view: &View,
    source: (u32, u32),
    source_pixel: impl Fn(DVec3) -> Option<DVec2> + Sync,
) -> ReprojectionMap {
    let (width, height) = (view.width(), view.height());
    let mut coords = vec![[REPROJECT_INVALID; 2]; width as usize * height as usize];
    coords
        .par_chunks_mut(width.max(1) as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, entry) in row.iter_mut().enumerate() {
                let found = view
                    .input_ray(DVec2::new(x as f64, y as f64))
                    .and_then(&source_pixel);
                if let Some(p) = found {
                    *entry = [p.x as f32, p.y as f32];
                }
            }
        });
    ReprojectionMap::new((width, height), (source.0, source.1), coords)
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twin of `shaders/reproject.wgsl`: the reprojection map of any input lens (vector maps
//! included) and view, in f64, stored as f32. Rows in parallel.

use glam::DVec2;
use rayon::prelude::*;

use crate::lens::Lens;
use crate::view::{REPROJECT_INVALID, ReprojectionMap, View};

/// The map from `view`'s pixels to pixels of pictures taken through `lens`.
#[must_use]
pub fn reproject_map(lens: &Lens, view: &View) -> ReprojectionMap {
    let (width, height) = (view.width(), view.height());
    let mut coords = vec![[REPROJECT_INVALID; 2]; width as usize * height as usize];
    coords
        .par_chunks_mut(width as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, entry) in row.iter_mut().enumerate() {
                let source = view
                    .input_ray(DVec2::new(x as f64, y as f64))
                    .and_then(|ray| lens.direction_to_pixel(ray))
                    .filter(|p| lens.contains_pixel(*p));
                if let Some(p) = source {
                    *entry = [p.x as f32, p.y as f32];
                }
            }
        });
    ReprojectionMap {
        width,
        height,
        source_width: lens.width(),
        source_height: lens.height(),
        coords,
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The reprojection map on the CPU path, fast: the f64 spec ([`crate::cpu::reproject`])
//! evaluated on a grid every 16 output pixels and interpolated in between where that is exact
//! enough, the spec itself everywhere else.
//!
//! A map is smooth away from its domain's edges. Each 16x16 cell is first tried with
//! Catmull–Rom interpolation of the 4x4 grid nodes around it (exact for quadratics, error
//! O(h³)), accepted if the exact positions at `TEST_POINTS` (a 3x3 lattice inside and the
//! midpoints of its top and left edges) lie within [`INTERPOLATION_TOLERANCE_PX`] of the
//! estimate. Otherwise the cell is filled adaptively: bilinear from its corners with the same
//! test, split in four down to 2x2 cells, and a cell with a corner outside the lens's or the
//! view's domain pixel by pixel. The test is a sampling, not a bound: between test points the
//! error can exceed the tolerance where the map's curvature changes within a cell (measured
//! for every model in `tests/reproject.rs`).
//! Positions are interpolated before the test against the source picture's bounds, so validity
//! can differ from the spec only for positions within the tolerance of the picture's edge.
//! `tests/reproject.rs` measures the map against the spec for every lens model.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::lens::Lens;
use crate::view::{REPROJECT_INVALID, ReprojectionMap, View};

/// Largest distance, in source pixels, between a cell's exact and interpolated positions at
/// its test points: 1/512 pixel.
pub const INTERPOLATION_TOLERANCE_PX: f64 = 1.0 / 512.0;
/// Where a cell's interpolation is checked against the spec, in cell units: a 3x3 lattice
/// inside and the midpoints of the top and left edges (the others are the next cells').
const TEST_POINTS: [(f64, f64); 11] = [
    (0.25, 0.25),
    (0.5, 0.25),
    (0.75, 0.25),
    (0.25, 0.5),
    (0.5, 0.5),
    (0.75, 0.5),
    (0.25, 0.75),
    (0.5, 0.75),
    (0.75, 0.75),
    (0.5, 0.0),
    (0.0, 0.5),
];
/// Side of the largest cell, output pixels.
const CELL: u32 = 16;
/// Side of the smallest interpolated cell; below it, pixels are evaluated one by one.
const SMALLEST_CELL: u32 = 2;

/// The map from `view`'s pixels to pixels of pictures taken through `lens`, within
/// [`INTERPOLATION_TOLERANCE_PX`] of [`crate::cpu::reproject::reproject_map`] (module docs).
#[must_use]
pub fn reproject_map(lens: &Lens, view: &View) -> ReprojectionMap {
    reproject_map_within(lens, view, INTERPOLATION_TOLERANCE_PX)
}

/// [`reproject_map`] with the interpolation's test tolerance `tolerance_px` (source pixels) in
/// place of [`INTERPOLATION_TOLERANCE_PX`]: a coarser one interpolates more cells, for maps
/// whose use does not need 1/512 pixel (marker detection's views).
#[must_use]
pub fn reproject_map_within(lens: &Lens, view: &View, tolerance_px: f64) -> ReprojectionMap {
    let (width, height) = (view.width(), view.height());
    // The spec at output pixel (x, y); `near`, an estimate of it, starts an iterative inverse.
    let source = |x: f64, y: f64, near: Option<DVec2>| -> Option<DVec2> {
        view.input_ray(DVec2::new(x, y))
            .and_then(|ray: DVec3| match near {
                Some(near) => lens.direction_to_pixel_near(ray, near),
                None => lens.direction_to_pixel(ray),
            })
            .filter(|p| p.is_finite())
    };
    // Grid nodes at multiples of CELL, one beyond each side for the cubic's support.
    let (cells_x, cells_y) = (width.div_ceil(CELL), height.div_ceil(CELL));
    let (nodes_x, nodes_y) = (cells_x as usize + 3, cells_y as usize + 3);
    let nodes: Vec<Option<DVec2>> = (0..nodes_y)
        .into_par_iter()
        .flat_map_iter(|j| {
            let y = (j as f64 - 1.0) * f64::from(CELL);
            (0..nodes_x).map(move |i| source((i as f64 - 1.0) * f64::from(CELL), y, None))
        })
        .collect();
    // Node (i, j) for i, j ≥ −1.
    let node = |i: i64, j: i64| nodes[(j + 1) as usize * nodes_x + (i + 1) as usize];
    // Every entry is written below, once: zeroed memory (calloc'd, faulted in on first write,
    // in 2 MiB pages where the kernel gives them: `huge_pages`) saves a pass over the map.
    let mut coords = vec![[0.0f32; 2]; width as usize * height as usize];
    super::huge_pages::advise(&mut coords);
    let band_len = width as usize * CELL as usize;
    coords
        .par_chunks_mut(band_len.max(1))
        .enumerate()
        .for_each(|(band, rows)| {
            let y0 = band as u32 * CELL;
            let band_rows = (rows.len() / width.max(1) as usize) as u32;
            for cx in 0..cells_x {
                let cell = Cell {
                    x0: cx * CELL,
                    y0,
                    size: CELL,
                    width: CELL.min(width - cx * CELL),
                    height: CELL.min(band_rows),
                    tolerance: tolerance_px,
                };
                let gy = band as u32;
                // The 4x4 nodes around the cell: columns cx-1..cx+2, rows gy-1..gy+2.
                let mut grid = [[DVec2::ZERO; 4]; 4];
                let mut complete = true;
                for (b, row) in grid.iter_mut().enumerate() {
                    for (a, value) in row.iter_mut().enumerate() {
                        match node(i64::from(cx) + a as i64 - 1, i64::from(gy) + b as i64 - 1) {
                            Some(p) => *value = p,
                            None => complete = false,
                        }
                    }
                }
                if !(complete && cubic_fill(&cell, &grid, &source, lens, width, y0, rows)) {
                    fill(&cell, &source, lens, width, y0, rows);
                }
            }
        });
    ReprojectionMap::new((width, height), (lens.width(), lens.height()), coords)
}

/// The Catmull–Rom weights of a cell's CELL offsets i/CELL, computed once at compile time.
const CELL_WEIGHTS: [[f64; 4]; CELL as usize] = {
    let mut table = [[0.0; 4]; CELL as usize];
    let mut i = 0;
    while i < CELL as usize {
        table[i] = catmull_rom(i as f64 / CELL as f64);
        i += 1;
    }
    table
};

/// Catmull–Rom weights of the four nodes around parameter t ∈ [0, 1].
const fn catmull_rom(t: f64) -> [f64; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// Fills `cell` by Catmull–Rom interpolation of `grid` (rows of nodes around it) if the test
/// points agree with the spec (module docs); whether it did.
fn cubic_fill(
    cell: &Cell,
    grid: &[[DVec2; 4]; 4],
    source: &(impl Fn(f64, f64, Option<DVec2>) -> Option<DVec2> + Sync),
    lens: &Lens,
    width: u32,
    band_y0: u32,
    rows: &mut [[f32; 2]],
) -> bool {
    let tolerance = cell.tolerance;
    let s = f64::from(cell.size);
    let estimate = |u: f64, v: f64| {
        let (wu, wv) = (catmull_rom(u), catmull_rom(v));
        let mut p = DVec2::ZERO;
        for (b, row) in grid.iter().enumerate() {
            let across = row[0] * wu[0] + row[1] * wu[1] + row[2] * wu[2] + row[3] * wu[3];
            p += across * wv[b];
        }
        p
    };
    let (x0, y0) = (f64::from(cell.x0), f64::from(cell.y0));
    for (u, v) in TEST_POINTS {
        let guess = estimate(u, v);
        match source(x0 + u * s, y0 + v * s, Some(guess)) {
            Some(exact) if (exact - guess).length() <= tolerance => {}
            _ => return false,
        }
    }
    // Every interpolated cell has side CELL: its offsets' weights are the table's.
    let weights = &CELL_WEIGHTS;
    let (picture_w, picture_h) = (
        f64::from(lens.width()) - 0.5,
        f64::from(lens.height()) - 0.5,
    );
    for j in 0..cell.height {
        let wv = weights[j as usize];
        // The column nodes interpolated down to this row once, then across per pixel.
        let column: [DVec2; 4] = std::array::from_fn(|a| {
            grid[0][a] * wv[0] + grid[1][a] * wv[1] + grid[2][a] * wv[2] + grid[3][a] * wv[3]
        });
        let row = &mut rows[(cell.y0 + j - band_y0) as usize * width as usize..];
        for (i, wu) in weights.iter().enumerate().take(cell.width as usize) {
            let p = column[0] * wu[0] + column[1] * wu[1] + column[2] * wu[2] + column[3] * wu[3];
            // The lens's picture, [−0.5, W − 0.5] × [−0.5, H − 0.5] (`Lens::contains_pixel`).
            let inside = p.x >= -0.5 && p.y >= -0.5 && p.x <= picture_w && p.y <= picture_h;
            row[cell.x0 as usize + i] = if inside {
                [p.x as f32, p.y as f32]
            } else {
                [REPROJECT_INVALID; 2]
            };
        }
    }
    true
}

/// A square cell of side `size` at (x0, y0), of which `width` x `height` pixels are on the
/// output, interpolated where its test points lie within `tolerance` source pixels of the spec.
struct Cell {
    x0: u32,
    y0: u32,
    size: u32,
    width: u32,
    height: u32,
    tolerance: f64,
}

/// Writes `cell`'s entries into `rows` (the band starting at output row `band_y0`).
fn fill(
    cell: &Cell,
    source: &(impl Fn(f64, f64, Option<DVec2>) -> Option<DVec2> + Sync),
    lens: &Lens,
    width: u32,
    band_y0: u32,
    rows: &mut [[f32; 2]],
) {
    let tolerance = cell.tolerance;
    let put = |rows: &mut [[f32; 2]], x: u32, y: u32, p: Option<DVec2>| {
        rows[(y - band_y0) as usize * width as usize + x as usize] =
            match p.filter(|p| lens.contains_pixel(*p)) {
                Some(p) => [p.x as f32, p.y as f32],
                None => [REPROJECT_INVALID; 2],
            };
    };
    let (x0, y0, s) = (f64::from(cell.x0), f64::from(cell.y0), f64::from(cell.size));
    let corners = [
        source(x0, y0, None),
        source(x0 + s, y0, None),
        source(x0, y0 + s, None),
        source(x0 + s, y0 + s, None),
    ];
    let interpolable = match corners {
        [Some(a), Some(b), Some(c), Some(d)] => {
            let estimate = move |u: f64, v: f64| {
                a * ((1.0 - u) * (1.0 - v))
                    + b * (u * (1.0 - v))
                    + c * ((1.0 - u) * v)
                    + d * (u * v)
            };
            let close = |u: f64, v: f64| {
                let guess = estimate(u, v);
                source(x0 + u * s, y0 + v * s, Some(guess))
                    .is_some_and(|exact| (exact - guess).length() <= tolerance)
            };
            TEST_POINTS
                .iter()
                .all(|&(u, v)| close(u, v))
                .then_some(estimate)
        }
        _ => None,
    };
    if let Some(estimate) = interpolable {
        for j in 0..cell.height {
            for i in 0..cell.width {
                let p = estimate(f64::from(i) / s, f64::from(j) / s);
                put(rows, cell.x0 + i, cell.y0 + j, Some(p));
            }
        }
    } else if cell.size > SMALLEST_CELL {
        let half = cell.size / 2;
        for (dx, dy) in [(0, 0), (half, 0), (0, half), (half, half)] {
            if dx < cell.width && dy < cell.height {
                let sub = Cell {
                    x0: cell.x0 + dx,
                    y0: cell.y0 + dy,
                    size: half,
                    width: half.min(cell.width - dx),
                    height: half.min(cell.height - dy),
                    tolerance: cell.tolerance,
                };
                fill(&sub, source, lens, width, band_y0, rows);
            }
        }
    } else {
        for j in 0..cell.height {
            for i in 0..cell.width {
                let (x, y) = (cell.x0 + i, cell.y0 + j);
                put(rows, x, y, source(f64::from(x), f64::from(y), None));
            }
        }
    }
}

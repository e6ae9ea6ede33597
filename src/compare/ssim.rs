// SPDX-License-Identifier: MIT OR Apache-2.0
//! SSIM of two pictures (the parent module's definition: an 11 x 11 Gaussian window of σ = 1.5,
//! population statistics, the centres whose window fits), streamed: tile by tile of window
//! centres on every core, each input row of a tile filtered across into a ring of the last 11
//! rows, each centre row then filtered down from them. Each filtered value is the same sum, in
//! the same order, as two whole-picture passes of the separable window would make; the tiles'
//! sums are added in their order, so the mean does not depend on the number of threads.

use rayon::prelude::*;

use super::{Pair, inside_mask, unit_pixels};
#[cfg(test)]
use crate::picture::Picture;

/// SSIM's window: Gaussian of σ = 1.5 pixels, 11 taps (radius 5).
const SSIM_SIGMA: f64 = 1.5;
const SSIM_RADIUS: usize = 5;
const SSIM_C1: f64 = 0.01 * 0.01;
const SSIM_C2: f64 = 0.03 * 0.03;

/// Window centres a task of SSIM covers: rows, and columns (its buffers, about 0.7 MiB, hold
/// 11 rows of 15 filtered values per column: 3 channels × x, y, x², y², xy).
const TILE_ROWS: usize = 128;
const TILE_COLUMNS: usize = 512;

impl Pair<'_> {
    /// Mean SSIM over R, G, B and the window centres (inside the mask) whose window fits, or
    /// `None` where there is none. Tile by tile in parallel (`TILE_ROWS` x `TILE_COLUMNS`
    /// centres), each tile's sum added in the tiles' order.
    pub(super) fn ssim(&self) -> Option<f64> {
        let (w, h) = self.a.size();
        let (w, h) = (w as usize, h as usize);
        let r = SSIM_RADIUS;
        if w <= 2 * r || h <= 2 * r {
            return None;
        }
        let (ow, oh) = (w - 2 * r, h - 2 * r);
        let (across, down) = (ow.div_ceil(TILE_COLUMNS), oh.div_ceil(TILE_ROWS));
        let taps = gaussian_taps();
        let tiles: Vec<(f64, usize)> = (0..across * down)
            .into_par_iter()
            .map(|tile| {
                let (j0, i0) = ((tile / across) * TILE_ROWS, (tile % across) * TILE_COLUMNS);
                let rows = j0..(j0 + TILE_ROWS).min(oh);
                let columns = i0..(i0 + TILE_COLUMNS).min(ow);
                self.ssim_tile(w, rows, columns, &taps)
            })
            .collect();
        let (total, count) = tiles
            .into_iter()
            .fold((0.0, 0), |(t, c), (tt, tc)| (t + tt, c + tc));
        (count > 0).then(|| total / count as f64)
    }

    /// SSIM's sum and count (centres × 3 channels) over the window centres `rows` x `columns`
    /// (counted from the first centre, (5, 5)) of pictures `w` wide.
    ///
    /// Each input row the tile's windows reach is filtered across into a ring of the last 11
    /// rows, 15 lines of the tile's width (channel k's x, y, x², y², xy); each centre row is
    /// then those 11 rows filtered down. Each filtered value is the same sum, in the same order,
    /// as the two whole-picture passes of the separable window.
    fn ssim_tile(
        &self,
        w: usize,
        rows: std::ops::Range<usize>,
        columns: std::ops::Range<usize>,
        taps: &[f64; WINDOW],
    ) -> (f64, usize) {
        const LINES: usize = 15;
        let r = SSIM_RADIUS;
        let tw = columns.len();
        let iw = tw + 2 * r;
        let mut ring = vec![0.0f64; WINDOW * LINES * tw];
        let (mut pa, mut pb) = (vec![[0.0; 4]; iw], vec![[0.0; 4]; iw]);
        let (mut xa, mut xb, mut line) = (vec![0.0f64; iw], vec![0.0f64; iw], vec![0.0f64; iw]);
        let mut filtered_down = vec![0.0f64; LINES * tw];
        let mut mask_scratch = vec![[0.0; 4]; tw];
        let mut inside = vec![false; tw];
        let (mut total, mut count) = (0.0, 0usize);
        for input_row in rows.start..rows.end + 2 * r {
            unit_pixels(self.a, input_row * w + columns.start, &mut pa);
            unit_pixels(self.b, input_row * w + columns.start, &mut pb);
            let slot = (input_row - rows.start) % WINDOW;
            let slot_lines = &mut ring[slot * LINES * tw..(slot + 1) * LINES * tw];
            for k in 0..3 {
                for ((x, y), (p, q)) in xa.iter_mut().zip(&mut xb).zip(pa.iter().zip(&pb)) {
                    (*x, *y) = (finite_or_zero(p[k]), finite_or_zero(q[k]));
                }
                for m in 0..5 {
                    for ((l, x), y) in line.iter_mut().zip(&xa).zip(&xb) {
                        *l = match m {
                            0 => *x,
                            1 => *y,
                            2 => x * x,
                            3 => y * y,
                            _ => x * y,
                        };
                    }
                    filter_across(&line, taps, &mut slot_lines[(k * 5 + m) * tw..][..tw]);
                }
            }
            let Some(centre_row) = (input_row - rows.start)
                .checked_sub(2 * r)
                .map(|j| rows.start + j)
            else {
                continue;
            };
            // The 11 rows about the centre row, oldest first, in their ring slots.
            filtered_down.fill(0.0);
            for (t, tap) in taps.iter().enumerate() {
                let slot = (centre_row - rows.start + t) % WINDOW;
                let slot_lines = &ring[slot * LINES * tw..(slot + 1) * LINES * tw];
                for (d, v) in filtered_down.iter_mut().zip(slot_lines) {
                    *d += tap * v;
                }
            }
            inside_mask(
                self.mask,
                (centre_row + r) * w + columns.start + r,
                &mut mask_scratch,
                &mut inside,
            );
            for i in (0..tw).filter(|&i| inside[i]) {
                for k in 0..3 {
                    let at = |m: usize| filtered_down[(k * 5 + m) * tw + i];
                    let (ux, uy) = (at(0), at(1));
                    let (vx, vy, cxy) = (at(2) - ux * ux, at(3) - uy * uy, at(4) - ux * uy);
                    total += ((2.0 * ux * uy + SSIM_C1) * (2.0 * cxy + SSIM_C2))
                        / ((ux * ux + uy * uy + SSIM_C1) * (vx + vy + SSIM_C2));
                    count += 1;
                }
            }
        }
        (total, count)
    }
}

/// `out[o] = Σ_t taps[t] · values[o + t]`, summed from t = 0 (the order of the separable
/// window's pass across).
fn filter_across(values: &[f64], taps: &[f64; WINDOW], out: &mut [f64]) {
    out.fill(0.0);
    for (t, tap) in taps.iter().enumerate() {
        for (o, v) in out.iter_mut().zip(&values[t..]) {
            *o += tap * v;
        }
    }
}

/// A value as SSIM reads it: non-finite values as 0 (module docs).
fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// Taps of the window: 11.
const WINDOW: usize = 2 * SSIM_RADIUS + 1;

/// The normalised Gaussian window's taps, `SSIM_RADIUS` each side.
fn gaussian_taps() -> [f64; WINDOW] {
    let mut taps = [0.0; WINDOW];
    for (i, t) in taps.iter_mut().enumerate() {
        let x = i as f64 - SSIM_RADIUS as f64;
        *t = (-x * x / (2.0 * SSIM_SIGMA * SSIM_SIGMA)).exp();
    }
    let sum: f64 = taps.iter().sum();
    taps.map(|t| t / sum)
}

/// SSIM by its definition, window by window: the weights `taps[u]·taps[v]` of the 11 x 11
/// window summed directly at each centre (not as two passes), for small pictures.
#[cfg(test)]
pub(super) fn ssim_by_definition(a: &Picture, b: &Picture, mask: Option<&Picture>) -> Option<f64> {
    let (w, h) = a.size();
    let (w, h) = (w as usize, h as usize);
    let all = |p: &Picture| {
        let mut out = vec![[0.0; 4]; w * h];
        unit_pixels(p, 0, &mut out);
        out
    };
    let (pa, pb) = (all(a), all(b));
    let pm = mask.map(all);
    let taps = gaussian_taps();
    let r = SSIM_RADIUS;
    let (mut total, mut count) = (0.0, 0);
    for cy in r..h - r {
        for cx in r..w - r {
            if pm.as_ref().is_some_and(|m| m[cy * w + cx][0] < 0.5) {
                continue;
            }
            for k in 0..3 {
                let mut s = [0.0f64; 5];
                for v in 0..WINDOW {
                    for u in 0..WINDOW {
                        let i = (cy + v - r) * w + cx + u - r;
                        let (x, y) = (finite_or_zero(pa[i][k]), finite_or_zero(pb[i][k]));
                        let weight = taps[u] * taps[v];
                        for (s, q) in s.iter_mut().zip([x, y, x * x, y * y, x * y]) {
                            *s += weight * q;
                        }
                    }
                }
                let [ux, uy, xx, yy, xy] = s;
                let (vx, vy, cxy) = (xx - ux * ux, yy - uy * uy, xy - ux * uy);
                total += ((2.0 * ux * uy + SSIM_C1) * (2.0 * cxy + SSIM_C2))
                    / ((ux * ux + uy * uy + SSIM_C1) * (vx + vy + SSIM_C2));
                count += 1;
            }
        }
    }
    (count > 0).then(|| total / count as f64)
}

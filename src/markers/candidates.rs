// SPDX-License-Identifier: MIT OR Apache-2.0
//! Where markers may be in a picture, found in the picture itself whatever the lens: a marker is
//! a dark border around its code, on a light margin, and through any lens (however it bends the
//! border's edges) that border stays a dark region that encloses light ones. So candidates are
//! the dark connected regions of the picture with a light hole, of a marker's size and fill.
//!
//! # Method
//!
//! 1. **Threshold.** The picture's grey levels are averaged over blocks of [`BLOCK`] pixels; a
//!    pixel is dark when it is more than [`DARKER_BY`] grey levels under the mean of the 3 x 3
//!    blocks about its own (a window of 96 pixels: wider than a marker's cells, so a marker's
//!    black border and white cells fall on either side; a region wider than the window goes
//!    hollow, which keeps a large marker's outer edge a ring around the rest).
//! 2. **Regions.** Each row's dark runs and the light runs between them; dark runs joined into
//!    regions when they touch in 8-connectivity across rows, light runs in 4-connectivity (the
//!    dual pair: a light region is closed exactly when dark pixels ring it), union-find over runs.
//! 3. **Holes.** A light region that does not touch the picture's border is a hole of the dark
//!    region just left of its leftmost run (its leftmost pixel's left neighbour lies on its outer
//!    boundary, which is one 8-connected dark region).
//! 4. **Filter.** A candidate is a dark region whose bounding box is [`MIN_SIDE_PX`] to the
//!    picture's size across (at least [`MIN_THICKNESS_PX`] the other way), whose area with its
//!    holes fills at least [`MIN_BOX_FILL`] of its box (a quad, however skewed, fills half its
//!    box or more; a thin curve does not), whose dark pixels are at least [`MIN_DARK_FILL`] of that
//!    area (a marker's border alone is 44 % of it or more) and whose largest hole is at least
//!    [`MIN_HOLE_CELLS`] of a cell (the area over `cells²`; a marker's white cells are holes, a
//!    blob's noise pin-holes are not), and lighter than the dark pixels by [`MIN_CONTRAST`] and
//!    [`MIN_LEVELS_APART`] (a region wider than the threshold's window goes hollow, its inside
//!    near the local mean: a hole only a little lighter than its rim).
//!
//! 5. **Levels.** Steps 1-4 run on the picture and on its coarser levels, each
//!    [`LEVEL_SHRINK`] times smaller a side, down to [`MIN_LEVEL_SIDE`]: a marker whose cells are
//!    wider than the window goes hollow, its border's inside near the local mean (its largest hole
//!    that hollow, of the border's own grey), and is found on a level where they are not.
//!
//! What a candidate is not: a decision. The detector looks at each through a small rectilinear
//! view and lets the decoder and the four-edge check decide ([`super::detect`]); this stage only
//! has to miss no marker and keep the views few. A marker without a light margin, or one whose
//! border the threshold breaks (cells under about 1.5 pixels), is no candidate: the exhaustive
//! search ([`super::detect::Search::Exhaustive`]) looks everywhere.

use rayon::prelude::*;

use crate::error::Result;
use crate::memory;

/// Side of the blocks whose mean the threshold is taken from, pixels.
pub const BLOCK: usize = 32;
/// A pixel is dark when this many grey levels or more under its local mean.
pub const DARKER_BY: i32 = 10;
/// The smallest bounding box side (the larger of its two) of a candidate, pixels.
pub const MIN_SIDE_PX: u32 = 10;
/// The smallest thickness (the smaller side of its box) of a candidate, pixels.
pub const MIN_THICKNESS_PX: u32 = 4;
/// The smallest fraction of its box a candidate's area (with its holes) fills.
pub const MIN_BOX_FILL: f64 = 0.3;
/// The smallest fraction of its area (with its holes) a candidate's dark pixels are.
pub const MIN_DARK_FILL: f64 = 0.3;
/// The smallest largest hole of a candidate, in cells (its area over `cells²`).
pub const MIN_HOLE_CELLS: f64 = 0.25;
/// The least contrast between the mean grey level of a candidate's largest hole, `l`, and that of
/// its dark pixels, `d`: `(l − d)/(l + d)` (a marker's white cells against its black border, 0.8
/// and more in a well-lit picture, above 0.3 in a dim or hazy one; a hollow blob's inside is only
/// a little lighter than its rim, under 0.15).
pub const MIN_CONTRAST: f64 = 0.25;
/// The least difference of those means, grey levels.
pub const MIN_LEVELS_APART: f64 = 2.0 * DARKER_BY as f64;
/// The most candidates kept from one picture (the largest, if more).
pub const MAX_CANDIDATES: usize = 4096;

/// A region of the picture that may be a marker: its dark border's bounding box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Candidate {
    /// The box's first column.
    pub x0: u32,
    /// The box's first row.
    pub y0: u32,
    /// One past its last column.
    pub x1: u32,
    /// One past its last row.
    pub y1: u32,
    /// Its dark pixels.
    pub dark_px: u32,
    /// Its holes' pixels.
    pub hole_px: u32,
}

impl Candidate {
    /// The box's width, pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }

    /// The box's height, pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }

    /// Whether pixel position `(x, y)` (centres at integers) lies in the box.
    #[must_use]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= f64::from(self.x0) - 0.5
            && y >= f64::from(self.y0) - 0.5
            && x <= f64::from(self.x1) - 0.5
            && y <= f64::from(self.y1) - 0.5
    }
}

/// A run of one row: columns `x0..x1`, and the sum of its grey levels.
#[derive(Clone, Copy, Debug)]
struct Run {
    x0: u32,
    x1: u32,
    sum: u32,
}

/// Union-find over run indices.
struct Regions {
    parent: Vec<u32>,
}

impl Regions {
    fn new(count: usize) -> Regions {
        Regions {
            parent: (0..count as u32).collect(),
        }
    }

    fn root(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let grand = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = grand;
            i = grand;
        }
        i
    }

    fn join(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.root(a), self.root(b));
        if ra != rb {
            let (low, high) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.parent[high as usize] = low;
        }
    }
}

/// The mean of each block of `BLOCK` x `BLOCK` pixels, then over the 3 x 3 blocks about each.
fn local_means(luma: &[u8], width: usize, height: usize) -> (Vec<i32>, usize) {
    let (bw, bh) = (width.div_ceil(BLOCK), height.div_ceil(BLOCK));
    let sums: Vec<(u64, u64)> = (0..bh)
        .into_par_iter()
        .flat_map_iter(|by| {
            let mut row = vec![(0u64, 0u64); bw];
            for y in by * BLOCK..((by + 1) * BLOCK).min(height) {
                let line = &luma[y * width..(y + 1) * width];
                for (bx, chunk) in line.chunks(BLOCK).enumerate() {
                    row[bx].0 += chunk.iter().map(|&v| u64::from(v)).sum::<u64>();
                    row[bx].1 += chunk.len() as u64;
                }
            }
            row
        })
        .collect();
    let mut means = vec![0i32; bw * bh];
    for by in 0..bh {
        for bx in 0..bw {
            let (mut sum, mut count) = (0u64, 0u64);
            for y in by.saturating_sub(1)..(by + 2).min(bh) {
                for x in bx.saturating_sub(1)..(bx + 2).min(bw) {
                    sum += sums[y * bw + x].0;
                    count += sums[y * bw + x].1;
                }
            }
            means[by * bw + bx] = (sum / count.max(1)) as i32;
        }
    }
    (means, bw)
}

/// The dark runs of each row (module docs, step 1).
fn dark_runs(luma: &[u8], width: usize, height: usize) -> Vec<Vec<Run>> {
    let (means, blocks_across) = local_means(luma, width, height);
    (0..height)
        .into_par_iter()
        .map_init(
            || vec![0u8; width],
            |dark, y| {
                let line = &luma[y * width..(y + 1) * width];
                let limits = &means[(y / BLOCK) * blocks_across..][..blocks_across];
                // 1 where dark, 0 where light (a loop the compiler vectorizes).
                for ((flags, chunk), &mean) in
                    dark.chunks_mut(BLOCK).zip(line.chunks(BLOCK)).zip(limits)
                {
                    match u8::try_from(mean - DARKER_BY) {
                        Ok(limit) => {
                            for (flag, &v) in flags.iter_mut().zip(chunk) {
                                *flag = u8::from(v <= limit);
                            }
                        }
                        Err(_) => flags.fill(0),
                    }
                }
                runs_of(dark, line)
            },
        )
        .collect()
}

/// The runs of 1s in `flags` (each 0 or 1), with the sums of `line` over them: the flags packed
/// 64 to a word, the runs' ends where a flag differs from the one before it.
fn runs_of(flags: &[u8], line: &[u8]) -> Vec<Run> {
    let mut runs = Vec::new();
    let mut start: Option<u32> = None;
    let mut before = 0u64;
    for (block, chunk) in flags.chunks(64).enumerate() {
        let mut mask = 0u64;
        for (k, bytes) in chunk.chunks(8).enumerate() {
            let mut word = [0u8; 8];
            word[..bytes.len()].copy_from_slice(bytes);
            // Byte i (0 or 1) to bit i of the top byte: the product's terms land on distinct
            // bits, so nothing carries.
            let packed = u64::from_le_bytes(word).wrapping_mul(0x0102_0408_1020_4080) >> 56;
            mask |= packed << (8 * k);
        }
        // Past a short last block the flags read 0: a run open there ends at the row's end.
        let mut changes = mask ^ ((mask << 1) | before);
        before = mask >> 63;
        while changes != 0 {
            let x = (block * 64) as u32 + changes.trailing_zeros();
            match start.take() {
                None => start = Some(x),
                Some(x0) => runs.push(Run {
                    x0,
                    x1: x,
                    sum: sum_of(line, x0, x),
                }),
            }
            changes &= changes - 1;
        }
    }
    if let Some(x0) = start {
        let x1 = flags.len() as u32;
        runs.push(Run {
            x0,
            x1,
            sum: sum_of(line, x0, x1),
        });
    }
    runs
}

/// The sum of `line[x0..x1]`.
fn sum_of(line: &[u8], x0: u32, x1: u32) -> u32 {
    line[x0 as usize..x1 as usize]
        .iter()
        .map(|&v| u32::from(v))
        .sum()
}

/// The light runs of a row `width` long between its dark `runs`, each with the index (in the
/// row) of the dark run just left of it, if any (their sums are left 0: only holes' are needed,
/// `candidates_of_level`).
fn light_runs(width: u32, dark: &[Run]) -> Vec<(Run, Option<usize>)> {
    let mut light = Vec::with_capacity(dark.len() + 1);
    let mut x = 0;
    let mut push = |x0: u32, x1: u32, left: Option<usize>| {
        light.push((Run { x0, x1, sum: 0 }, left));
    };
    for (i, run) in dark.iter().enumerate() {
        if run.x0 > x {
            push(x, run.x0, i.checked_sub(1));
        }
        x = run.x1;
    }
    if x < width {
        push(x, width, dark.len().checked_sub(1));
    }
    light
}

/// Joins the runs of a row to those of the row above that they touch: with `reach` 1, diagonal
/// neighbours too (8-connectivity), with 0 only those sharing a column (4-connectivity).
fn join_rows(
    regions: &mut Regions,
    above: &[Run],
    above_first: u32,
    row: &[Run],
    first: u32,
    reach: u32,
) {
    let mut j = 0;
    for (i, run) in row.iter().enumerate() {
        while j < above.len() && above[j].x1 + reach <= run.x0 {
            j += 1;
        }
        let mut k = j;
        while k < above.len() && above[k].x0 < run.x1 + reach {
            regions.join(first + i as u32, above_first + k as u32);
            k += 1;
        }
    }
}

/// The regions of `rows`' runs (global index of a row's first run in `first`, one past the last
/// at the end), each row's runs joined to the row above's they touch ([`join_rows`]'s `reach`).
fn joined_regions(rows: &[Vec<Run>], first: &[u32], reach: u32) -> Regions {
    let mut regions = Regions::new(first[rows.len()] as usize);
    for y in 1..rows.len() {
        join_rows(
            &mut regions,
            &rows[y - 1],
            first[y - 1],
            &rows[y],
            first[y],
            reach,
        );
    }
    regions
}

/// A dark region's statistics.
#[derive(Clone, Copy, Debug)]
struct DarkStats {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    dark_px: u32,
    dark_sum: u64,
    hole_px: u32,
    largest_hole: u32,
    /// The light region (its root run) of the largest hole.
    largest_hole_root: u32,
}

/// A light region's statistics: its pixels, whether it touches the picture's border, and its
/// leftmost run's left dark neighbour (a dark run's global index).
#[derive(Clone, Copy)]
struct LightStats {
    px: u32,
    border: bool,
    leftmost_x: u32,
    left_dark: Option<u32>,
}

/// Bytes a run takes past its own, at most: its region's parent and statistics, and (light) its
/// root and the index of its hole's sum.
const BYTES_PER_RUN: u64 = 64;

/// Each coarser level of the picture is this many times smaller a side.
pub const LEVEL_SHRINK: usize = 4;
/// The smallest side of a coarser level, pixels: none smaller is made.
pub const MIN_LEVEL_SIDE: usize = 64;

/// The candidates in a grey picture (`width` x `height`, row-major), for markers of up to `cells`
/// cells across with their border (module docs), largest first; [`crate::error::Error::OutOfMemory`] when the
/// picture's regions (bounded by its runs, found first) cannot be held. The picture and its
/// coarser levels, each [`LEVEL_SHRINK`] times smaller a side (block means) down to
/// [`MIN_LEVEL_SIDE`], are searched: a marker whose cells are wider than the threshold's window
/// goes hollow (its border's inside is near the local mean), and is found on a level where they
/// are not. A coarser level keeps only candidates whose cells would be a quarter block wide or
/// more there (so the levels overlap: a finer one holds cells of up to half its window), and
/// drops those whose box is a finer level's ([`SAME_BOX_OVERLAP`]).
pub fn find_candidates(
    luma: &[u8],
    width: u32,
    height: u32,
    cells: usize,
) -> Result<Vec<Candidate>> {
    let (w, h) = (width as usize, height as usize);
    if w == 0 || h == 0 || luma.len() < w * h {
        return Ok(Vec::new());
    }
    let mut found = candidates_of_level(luma, width, height, cells)?;
    let (mut level, mut lw, mut lh, mut scale) = (None::<Vec<u8>>, w, h, 1usize);
    while lw / LEVEL_SHRINK >= MIN_LEVEL_SIDE && lh / LEVEL_SHRINK >= MIN_LEVEL_SIDE {
        let shrunk = shrink(level.as_deref().unwrap_or(luma), lw, lh);
        (lw, lh, scale) = (lw / LEVEL_SHRINK, lh / LEVEL_SHRINK, scale * LEVEL_SHRINK);
        let coarse = candidates_of_level(&shrunk, lw as u32, lh as u32, cells)?;
        let scale32 = scale as u32;
        // Only markers with cells of a quarter block or more (on this level): the finer level's
        // window holds cells of up to half of its 3 blocks, so the two overlap.
        let large = (BLOCK / 4 * cells) as u32;
        for c in coarse
            .into_iter()
            .filter(|c| c.width().max(c.height()) >= large)
        {
            let up = Candidate {
                x0: c.x0 * scale32,
                y0: c.y0 * scale32,
                x1: (c.x1 * scale32).min(width),
                y1: (c.y1 * scale32).min(height),
                dark_px: c.dark_px.saturating_mul(scale32 * scale32),
                hole_px: c.hole_px.saturating_mul(scale32 * scale32),
            };
            let known = found.iter().any(|f| overlap(f, &up) >= SAME_BOX_OVERLAP);
            if !known {
                found.push(up);
            }
        }
        level = Some(shrunk);
    }
    found.sort_by_key(|c| std::cmp::Reverse(u64::from(c.dark_px) + u64::from(c.hole_px)));
    found.truncate(MAX_CANDIDATES);
    Ok(found)
}

/// Boxes of two levels whose intersection is at least this share of their union are the same
/// candidate (a coarse level's box is a finer one's to a coarse pixel or two).
pub const SAME_BOX_OVERLAP: f64 = 0.5;

/// The area of the intersection of two candidates' boxes over that of their union.
fn overlap(a: &Candidate, b: &Candidate) -> f64 {
    let across =
        |a0: u32, a1: u32, b0: u32, b1: u32| f64::from(a1.min(b1).saturating_sub(a0.max(b0)));
    let inter = across(a.x0, a.x1, b.x0, b.x1) * across(a.y0, a.y1, b.y0, b.y1);
    let area = |c: &Candidate| f64::from(c.width()) * f64::from(c.height());
    inter / (area(a) + area(b) - inter).max(1.0)
}

/// The picture `luma` (`w` x `h`) [`LEVEL_SHRINK`] times smaller a side: the means of its
/// blocks (a part block at the right and bottom edges dropped).
fn shrink(luma: &[u8], w: usize, h: usize) -> Vec<u8> {
    let (sw, sh) = (w / LEVEL_SHRINK, h / LEVEL_SHRINK);
    let n = LEVEL_SHRINK;
    (0..sh)
        .into_par_iter()
        .flat_map_iter(|y| {
            let band = &luma[y * n * w..(y * n + n) * w];
            (0..sw).map(move |x| {
                let sum: u32 = band
                    .chunks_exact(w)
                    .map(|row| {
                        row[x * n..x * n + n]
                            .iter()
                            .map(|&v| u32::from(v))
                            .sum::<u32>()
                    })
                    .sum();
                ((sum + (n * n / 2) as u32) / (n * n) as u32) as u8
            })
        })
        .collect()
}

/// The candidates of one level (module docs).
fn candidates_of_level(
    luma: &[u8],
    width: u32,
    height: u32,
    cells: usize,
) -> Result<Vec<Candidate>> {
    let (w, h) = (width as usize, height as usize);
    let dark = dark_runs(luma, w, h);
    let runs = dark.iter().map(|row| 2 * row.len() as u64 + 1).sum::<u64>();
    memory::ensure_available(memory::bytes_of(runs, BYTES_PER_RUN), || {
        format!("the candidate regions of a {width}x{height} picture ({runs} runs)")
    })?;
    let light: Vec<Vec<(Run, Option<usize>)>> = dark
        .par_iter()
        .enumerate()
        .map(|(_, row)| light_runs(width, row))
        .collect();
    // Global run indices: the first of each row.
    let firsts = |rows: &[usize]| -> Vec<u32> {
        let mut first = Vec::with_capacity(rows.len() + 1);
        let mut total = 0u32;
        for &n in rows {
            first.push(total);
            total += n as u32;
        }
        first.push(total);
        first
    };
    let dark_first = firsts(&dark.iter().map(Vec::len).collect::<Vec<_>>());
    let light_first = firsts(&light.iter().map(Vec::len).collect::<Vec<_>>());
    // The dark and the light regions are independent until the holes are assigned: each joined
    // and summed on its own thread.
    let dark_side = || {
        let mut regions = joined_regions(&dark, &dark_first, 1);
        // Dark regions' boxes and pixels, keyed by root.
        let mut stats: Vec<Option<DarkStats>> = vec![None; dark_first[h] as usize];
        for (y, row) in dark.iter().enumerate() {
            for (i, run) in row.iter().enumerate() {
                let root = regions.root(dark_first[y] + i as u32) as usize;
                let y = y as u32;
                let s = stats[root].get_or_insert(DarkStats {
                    x0: run.x0,
                    y0: y,
                    x1: run.x1,
                    y1: y + 1,
                    dark_px: 0,
                    dark_sum: 0,
                    hole_px: 0,
                    largest_hole: 0,
                    largest_hole_root: 0,
                });
                s.x0 = s.x0.min(run.x0);
                s.x1 = s.x1.max(run.x1);
                s.y1 = y + 1;
                s.dark_px += run.x1 - run.x0;
                s.dark_sum += u64::from(run.sum);
            }
        }
        (regions, stats)
    };
    let light_side = || {
        let runs_of_row: Vec<Vec<Run>> = light
            .iter()
            .map(|row| row.iter().map(|(r, _)| *r).collect())
            .collect();
        let mut regions = joined_regions(&runs_of_row, &light_first, 0);
        // Light regions: pixels, border, leftmost run's left neighbour.
        let mut lights: Vec<Option<LightStats>> = vec![None; light_first[h] as usize];
        let mut roots = Vec::with_capacity(light_first[h] as usize);
        for (y, row) in light.iter().enumerate() {
            for (i, (run, left)) in row.iter().enumerate() {
                let root = regions.root(light_first[y] + i as u32);
                roots.push(root);
                let border = y == 0 || y == h - 1 || run.x0 == 0 || run.x1 == width;
                let left_dark = left.map(|k| dark_first[y] + k as u32);
                let s = lights[root as usize].get_or_insert(LightStats {
                    px: 0,
                    border: false,
                    leftmost_x: run.x0,
                    left_dark,
                });
                s.px += run.x1 - run.x0;
                s.border |= border;
                if run.x0 < s.leftmost_x {
                    s.leftmost_x = run.x0;
                    s.left_dark = left_dark;
                }
            }
        }
        (lights, roots)
    };
    let ((mut dark_regions, mut stats), (lights, light_roots)) = rayon::join(dark_side, light_side);
    for (root, light) in lights.iter().enumerate() {
        let Some(light) = light.filter(|l| !l.border) else {
            continue;
        };
        let Some(left) = light.left_dark else {
            continue;
        };
        let dark_root = dark_regions.root(left) as usize;
        if let Some(s) = stats[dark_root].as_mut() {
            s.hole_px += light.px;
            if light.px > s.largest_hole {
                s.largest_hole = light.px;
                s.largest_hole_root = root as u32;
            }
        }
    }
    // The shape's tests, then the contrast's (the grey levels of the remaining regions' largest
    // holes summed over their runs).
    let cells_squared = (cells.max(1) * cells.max(1)) as f64;
    let shaped: Vec<DarkStats> = stats
        .iter()
        .flatten()
        .filter(|s| {
            let (bw, bh) = (s.x1 - s.x0, s.y1 - s.y0);
            let area = f64::from(s.dark_px) + f64::from(s.hole_px);
            bw.max(bh) >= MIN_SIDE_PX
                && bw.min(bh) >= MIN_THICKNESS_PX
                && area >= MIN_BOX_FILL * f64::from(bw) * f64::from(bh)
                && f64::from(s.dark_px) >= MIN_DARK_FILL * area
                && f64::from(s.largest_hole) >= MIN_HOLE_CELLS * area / cells_squared
        })
        .copied()
        .collect();
    // Per light root: 1 + the index of its sum, or 0 where it is no shaped region's largest hole.
    let mut sum_index = vec![0u32; light_roots.len()];
    for (k, s) in shaped.iter().enumerate() {
        sum_index[s.largest_hole_root as usize] = k as u32 + 1;
    }
    let mut hole_sum = vec![0u64; shaped.len() + 1];
    let mut run_index = 0;
    for (y, row) in light.iter().enumerate() {
        for (run, _) in row {
            let k = sum_index[light_roots[run_index] as usize] as usize;
            if k > 0 {
                hole_sum[k] += u64::from(sum_of(&luma[y * w..(y + 1) * w], run.x0, run.x1));
            }
            run_index += 1;
        }
    }
    let candidates: Vec<Candidate> = shaped
        .iter()
        .filter(|s| {
            let k = sum_index[s.largest_hole_root as usize] as usize;
            let hole_mean = hole_sum[k] as f64 / f64::from(s.largest_hole);
            let dark_mean = s.dark_sum as f64 / f64::from(s.dark_px.max(1));
            hole_mean - dark_mean >= MIN_LEVELS_APART
                && hole_mean - dark_mean >= MIN_CONTRAST * (hole_mean + dark_mean)
        })
        .map(|s| Candidate {
            x0: s.x0,
            y0: s.y0,
            x1: s.x1,
            y1: s.y1,
            dark_px: s.dark_px,
            hole_px: s.hole_px,
        })
        .collect();
    Ok(candidates)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `size` x `size` light picture with `paint` applied to each pixel.
    fn picture(size: u32, paint: impl Fn(u32, u32) -> u8) -> Vec<u8> {
        (0..size * size)
            .map(|i| paint(i % size, i / size))
            .collect()
    }

    #[test]
    fn a_ring_with_cells_is_a_candidate_a_solid_blob_is_not() {
        // A marker-like square (side 42 at (30, 30): a 6-pixel border, a light 6-pixel cell
        // inside) and a solid dark square (side 42 at (120, 120)).
        let luma = picture(200, |x, y| {
            let in_square =
                |x0: u32, side: u32| x >= x0 && y >= x0 && x < x0 + side && y < x0 + side;
            let marker = in_square(30, 42) && !((42..48).contains(&x) && (42..48).contains(&y));
            if marker || in_square(120, 42) {
                20
            } else {
                220
            }
        });
        let found = find_candidates(&luma, 200, 200, 7).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
        let c = found[0];
        assert_eq!((c.x0, c.y0, c.x1, c.y1), (30, 30, 72, 72));
        assert_eq!(c.hole_px, 36);
        assert!(c.contains(50.0, 50.0) && !c.contains(130.0, 130.0));
    }

    #[test]
    fn a_dim_marker_is_a_candidate_a_faint_ring_is_not() {
        // A ring of grey level 40 around a cell of 80 on 70 (contrast 1/3): a marker in the
        // shade; the same ring around 50 (contrast 1/9): a hollow blob.
        for (inside, found) in [(80u8, 1usize), (50, 0)] {
            let luma = picture(120, |x, y| {
                let ring = (30..72).contains(&x) && (30..72).contains(&y);
                let cell = (42..60).contains(&x) && (42..60).contains(&y);
                if cell {
                    inside
                } else if ring {
                    40
                } else {
                    70
                }
            });
            assert_eq!(
                find_candidates(&luma, 120, 120, 7).unwrap().len(),
                found,
                "{inside}"
            );
        }
    }

    #[test]
    fn a_hole_open_to_the_border_is_no_hole() {
        // A ring cut open at the picture's left edge: its light inside reaches the border.
        let luma = picture(100, |x, y| {
            let ring = x < 60 && (10..60).contains(&y) && !(x < 50 && (20..50).contains(&y));
            if ring { 20 } else { 220 }
        });
        assert!(find_candidates(&luma, 100, 100, 7).unwrap().is_empty());
    }

    #[test]
    fn packed_runs_are_the_runs_flag_by_flag() {
        // Rows of every length about the 8- and 64-flag words, flags from a fixed LCG.
        let mut state = 12_345u32;
        for len in [1usize, 7, 8, 9, 63, 64, 65, 127, 128, 200, 1000] {
            for density in [1u32, 8, 16, 30] {
                let flags: Vec<u8> = (0..len)
                    .map(|_| {
                        state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                        u8::from((state >> 16) % 32 < density)
                    })
                    .collect();
                let line: Vec<u8> = (0..len).map(|i| (i * 7 % 251) as u8).collect();
                let mut expected = Vec::new();
                let mut x = 0;
                while x < len {
                    if flags[x] == 1 {
                        let x0 = x;
                        while x < len && flags[x] == 1 {
                            x += 1;
                        }
                        expected.push((x0 as u32, x as u32, sum_of(&line, x0 as u32, x as u32)));
                    } else {
                        x += 1;
                    }
                }
                let found: Vec<_> = runs_of(&flags, &line)
                    .iter()
                    .map(|r| (r.x0, r.x1, r.sum))
                    .collect();
                assert_eq!(found, expected, "length {len}, density {density}");
            }
        }
    }

    #[test]
    fn empty_and_flat_pictures_have_none() {
        assert!(find_candidates(&[], 0, 0, 7).unwrap().is_empty());
        assert!(
            find_candidates(&[128; 64 * 48], 64, 48, 7)
                .unwrap()
                .is_empty()
        );
        // Too short a buffer for the size it claims.
        assert!(find_candidates(&[0; 10], 64, 48, 7).unwrap().is_empty());
    }
}

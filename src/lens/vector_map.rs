// SPDX-License-Identifier: MIT OR Apache-2.0
//! Perspective vector maps: a texture holding each pixel's unit incidence vector, and the lens
//! that reads one (pose paper §2.1).
//!
//! Texel (i, j) holds the direction of pixel (i, j) in OpenCV pixel coordinates, that is of
//! texture coordinates ((i + 0.5)/W, (j + 0.5)/H), with a validity flag (1 inside the lens's
//! domain, 0 outside; the direction is 0 there). Directions are in the OpenCV camera frame.
//!
//! Between texel centres the lens interpolates bilinearly over the *valid* neighbours only
//! (normalised convolution) and re-normalises; a position is valid where valid neighbours carry
//! at least half of the bilinear weight. In the half pixel between the outermost texel centres
//! and the picture's edge the field is extrapolated linearly from the two outermost columns (or
//! rows) where their four texels are valid, so the map covers the picture to its edge, as its
//! lens does (it stopped at the outer centres: a 200° lens's map showed 199.8°, and a lens
//! fitted to the map missed by 0.47 px at the corners); elsewhere there the edge texels are
//! used. The inverse (direction → pixel) starts from a texel whose direction lies near the one
//! asked for: the texel nearest the centre of the direction's cell in a cube map over the
//! sphere ([`DirectionIndex`], made at the lens's first inverse), else, where that cell holds no texel or
//! its start does not converge, the best texel of a coarse grid (a search of every grid texel,
//! about 10⁴ a direction: it was the only start, and 84 % of a 1080p reprojection map's time);
//! it finishes with Gauss–Newton on the interpolated map. Where a direction has one pixel, both
//! starts end there (to within about 1e-12 px: Gauss–Newton stops after a step under 1e-6 px,
//! converging quadratically); where it has several (a lens of
//! over 360°), which one is found depends on the start. A cell that holds no texel gets a start
//! too where some texel cell's directions reach it ([`DirectionIndex::mark_covered_cells`]), so
//! that a direction whose cell has none is one the map does not cover, refused at once.
//!
//! GPU twin: `shaders/shared/vector_map_lens.wgsl` (f32; the reprojection kernel reads the map
//! and this index through it). Keep the two in sync: the interpolation, the edge's
//! extrapolation, the index's cells and the inverse's steps and limits.

use glam::{DVec2, DVec3, Vec4};

use crate::error::{Error, Result};

/// A perspective vector map: per texel (x, y, z, valid), row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct VectorMap {
    /// Width in texels (= picture width in pixels).
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// `width · height` texels; w is 1 for a valid direction, 0 outside the domain.
    pub texels: Vec<Vec4>,
}

impl VectorMap {
    /// A map from its texels, checking the count.
    pub fn new(width: u32, height: u32, texels: Vec<Vec4>) -> Result<Self> {
        let expected = width as usize * height as usize;
        if width == 0 || height == 0 || texels.len() != expected {
            return Err(Error::Degenerate(format!(
                "a {width}x{height} vector map needs {expected} texels, got {}",
                texels.len()
            )));
        }
        Ok(VectorMap {
            width,
            height,
            texels,
        })
    }

    /// The texel at (x, y).
    #[must_use]
    pub fn texel(&self, x: u32, y: u32) -> Vec4 {
        self.texels[y as usize * self.width as usize + x as usize]
    }

    /// Number of valid texels.
    #[must_use]
    pub fn valid_count(&self) -> usize {
        self.texels.iter().filter(|t| t.w > 0.5).count()
    }
}

/// Coarse grid spacing (texels) of the inverse lookup's starting search: about 128 samples across.
const INVERSE_GRID_SAMPLES: u32 = 128;
/// Gauss–Newton iterations of the inverse lookup.
const INVERSE_MAX_ITERATIONS: usize = 30;
/// The inverse stops after a Gauss–Newton step shorter than this, pixels.
const INVERSE_STOP_STEP_PX: f64 = 1e-6;
/// The inverse from a pixel near the answer ([`VectorMapLens::direction_to_pixel_near`]) ends
/// at a pixel within this distance of the root, pixels, to first order: one Gauss–Newton step
/// and one more look at the map from an estimate within a few thousandths of a pixel (the
/// map's f32 coordinates keep 2.4e-4 px at 4K).
const NEAR_WITHIN_PX: f64 = 1e-6;
/// Finite-difference step of the inverse lookup's Jacobian, in pixels (the map is bilinear).
const INVERSE_JACOBIAN_STEP_PX: f64 = 0.25;
/// The inverse accepts a pixel whose direction misses by at most this share of a pixel's angle.
const INVERSE_ACCEPT_PIXEL_FRACTION: f64 = 0.05;

/// Cells along a cube face's side of the inverse's [`DirectionIndex`], for a map of `texels`
/// texels: about one cell for every 16 texels where the map would cover the whole sphere (a
/// cell some four texels wide), at least 8 and at most 256 (6 · 256² cells of 4 bytes, 1.5 MiB).
fn index_face_cells(texels: usize) -> u32 {
    let cells = ((texels as f64 / 16.0 / 6.0).sqrt()).round();
    cells.clamp(8.0, 256.0) as u32
}

/// A cube map over the sphere of directions: for each cell, the valid texel whose direction lies
/// in it nearest its centre (the inverse's start, module docs).
///
/// A direction d belongs to the face of its largest component: ±x, ±y, ±z, faces 0-5; on it,
/// (u, v) = the other two components (in the order y z, x z, x y) over the largest's magnitude,
/// in [−1, 1]; its cell is (⌊(u + 1)/2 · N⌋, ⌊(v + 1)/2 · N⌋), clamped to N − 1.
/// Per cube face (0-5: +x, −x, +y, −y, +z, −z, as [`DirectionIndex::cell`] numbers them): its
/// axis, the axis's sign, and the two components that are its (u, v) coordinates.
const FACE_AXES: [(usize, f64, (usize, usize)); 6] = [
    (0, 1.0, (1, 2)),
    (0, -1.0, (1, 2)),
    (1, 1.0, (0, 2)),
    (1, -1.0, (0, 2)),
    (2, 1.0, (0, 1)),
    (2, -1.0, (0, 1)),
];

#[derive(Clone, Debug)]
struct DirectionIndex {
    /// N, cells along a face's side.
    face_cells: u32,
    /// Per cell (face-major, then v, then u): the texel's index in the map plus 1, or 0 where
    /// no texel's direction lies in the cell.
    texel_plus_one: Vec<u32>,
    /// Whether every cell a direction of the map can fall in has its start
    /// ([`Self::mark_covered_cells`]), so that a cell without one holds no covered direction;
    /// false where marking them would have taken more than its bound (a map whose texel cells
    /// span whole faces: hostile or noise), and then an empty cell's directions are searched.
    covers_all: bool,
}

impl DirectionIndex {
    /// The index of `map`'s valid texels.
    fn new(map: &VectorMap) -> Self {
        let face_cells = index_face_cells(map.texels.len());
        let cell_count = 6 * face_cells as usize * face_cells as usize;
        let mut texel_plus_one = vec![0u32; cell_count];
        // The squared distance, in cells, of the texel kept from its cell's centre.
        let mut kept_distance = vec![f32::INFINITY; cell_count];
        for (i, t) in map.texels.iter().enumerate() {
            if t.w <= 0.5 {
                continue;
            }
            let Some((cell, distance)) = Self::cell(t.truncate().as_dvec3(), face_cells) else {
                continue;
            };
            if distance < kept_distance[cell] {
                kept_distance[cell] = distance;
                texel_plus_one[cell] = i as u32 + 1;
            }
        }
        let mut index = DirectionIndex {
            face_cells,
            texel_plus_one,
            covers_all: true,
        };
        index.mark_covered_cells(map);
        index
    }

    /// Gives every cell that any interpolated direction of the map can fall in a start (one of
    /// the texels it is interpolated from), where the first pass left it empty: afterwards a
    /// cell without a start holds no direction the map covers, and the inverse refuses its
    /// directions at once (a whole-sphere view through a 200° lens's map searched the coarse
    /// grid for each of its millions of uncovered directions: 124 s for a 3840x1920 map).
    ///
    /// Why it covers them all: each direction the lens gives is n = s/|s| with s a positive
    /// combination of at most four vectors of one texel cell (`pixel_to_direction`: the valid
    /// texels among the four; in the half pixel beyond the outermost centres, where all four are
    /// valid, the bilinear sum over the extended cell, itself a convex combination of its values
    /// at the extended cell's corners). On a face whose axis component a is positive for every
    /// one of those vectors, the face coordinates of s, (s_b/s_a, s_c/s_a), are a convex
    /// combination of theirs, so lie in their bounding box. Where a vector is not on that face
    /// side, s still lands on the face only if its component there reaches 1/√3 of |s|; with
    /// unit vectors t̂ᵢ and m = minᵢ t̂ᵢ·t̂₁ (so |s| ≥ m·Σ weights), that needs maxᵢ t̂ᵢ·a ≥ m/√3,
    /// and where it holds (a texel cell some 55° wide or more: tiny maps) the whole face is marked.
    fn mark_covered_cells(&mut self, map: &VectorMap) {
        let (width, height) = (map.width, map.height);
        let texel = |x: u32, y: u32| {
            let t = map.texel(x, y);
            (t.w > 0.5).then(|| t.truncate().as_dvec3())
        };
        let cells_x = (width - 1).max(1);
        let cells_y = (height - 1).max(1);
        let extrapolates = width >= 2 && height >= 2;
        // Cells the marking may still visit (8 a texel and 4 an index cell: a well-sampled map
        // visits about one a texel): its time stays linear in the map's size, whatever the map.
        let mut visits_left = 8 * map.texels.len() as u64 + 4 * self.texel_plus_one.len() as u64;
        // Each valid texel's face, its face coordinates, and the cell that holds it with a margin
        // where one does, a row at a time (each texel is a corner of up to four texel cells):
        // four texels held by one cell that has its start need nothing more.
        let n = self.face_cells;
        let cells = n as usize;
        let on_cube_row = |y: u32| -> Vec<Option<(usize, DVec2, Option<usize>)>> {
            (0..width)
                .map(|x| {
                    let t = texel(x, y)?;
                    let face = one_face(&[t])?;
                    let (at, _) = face_box(&[t], face);
                    if !at.is_finite() {
                        return None;
                    }
                    let (lo, hi) = (cell_of(at - COVER_MARGIN, n), cell_of(at + COVER_MARGIN, n));
                    let held = (lo == hi && at.abs().max_element() < 1.0 - COVER_MARGIN)
                        .then(|| (face * cells + lo.1 as usize) * cells + lo.0 as usize);
                    Some((face, at, held))
                })
                .collect()
        };
        let mut row0 = on_cube_row(0);
        let mut row1 = on_cube_row(1.min(height - 1));
        for y0 in 0..cells_y {
            let y1 = (y0 + 1).min(height - 1);
            if y0 > 0 {
                row0 = std::mem::replace(&mut row1, on_cube_row(y1));
            }
            if !self.covers_all {
                return;
            }
            for x0 in 0..cells_x {
                let x1 = (x0 + 1).min(width - 1);
                let on_border = x0 == 0 || y0 == 0 || x1 == width - 1 || y1 == height - 1;
                // Inside the border, four valid texels on one face, well inside it: their box.
                if !on_border
                    && let (Some(a), Some(b), Some(c), Some(d)) = (
                        row0[x0 as usize],
                        row0[x1 as usize],
                        row1[x0 as usize],
                        row1[x1 as usize],
                    )
                    && a.0 == b.0
                    && a.0 == c.0
                    && a.0 == d.0
                {
                    if let Some(cell) = a.2
                        && a.2 == b.2
                        && a.2 == c.2
                        && a.2 == d.2
                        && self.texel_plus_one[cell] != 0
                    {
                        continue;
                    }
                    let lo = a.1.min(b.1).min(c.1.min(d.1));
                    let hi = a.1.max(b.1).max(c.1.max(d.1));
                    if well_inside_the_face(lo, hi) {
                        self.mark_rectangle(a.0, lo, hi, y0 * width + x0 + 1, &mut visits_left);
                        continue;
                    }
                }
                let corners = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)];
                let taps = corners.map(|(x, y)| texel(x, y));
                let Some(start) = corners
                    .iter()
                    .zip(&taps)
                    .find_map(|(&(x, y), t)| t.map(|_| y * width + x + 1))
                else {
                    continue;
                };
                let mut members = [DVec3::ZERO; 8];
                let mut count = 0;
                for t in taps.iter().flatten() {
                    members[count] = *t;
                    count += 1;
                }
                if extrapolates && on_border && count == 4 {
                    // The extended cell's corners (bilinear weights past 0 or 1).
                    let fx = [
                        if x0 == 0 { -0.5 } else { 0.0 },
                        if x1 == width - 1 { 1.5 } else { 1.0 },
                    ];
                    let fy = [
                        if y0 == 0 { -0.5 } else { 0.0 },
                        if y1 == height - 1 { 1.5 } else { 1.0 },
                    ];
                    let [t00, t10, t01, t11] = [members[0], members[1], members[2], members[3]];
                    for &u in &fx {
                        for &v in &fy {
                            members[count] = t00 * ((1.0 - u) * (1.0 - v))
                                + t10 * (u * (1.0 - v))
                                + t01 * ((1.0 - u) * v)
                                + t11 * (u * v);
                            count += 1;
                        }
                    }
                }
                self.mark_hull(&members[..count], start, &mut visits_left);
            }
        }
    }

    /// Marks with `start` (a texel index plus 1) every empty cell that a positive combination
    /// of `vectors` (at most eight) can fall in ([`Self::mark_covered_cells`]).
    fn mark_hull(&mut self, vectors: &[DVec3], start: u32, visits_left: &mut u64) {
        // Where all lie on one face, well inside it, so do their combinations (each of them
        // wins or loses the ties of `cell` as that face does): its box alone.
        if let Some(face) = one_face(vectors) {
            let (lo, hi) = face_box(vectors, face);
            if well_inside_the_face(lo, hi) {
                self.mark_rectangle(face, lo, hi, start, visits_left);
                return;
            }
        }
        let mut units = [DVec3::ZERO; 8];
        let mut count = 0;
        for v in vectors.iter().take(8) {
            if let Some(unit) = v.try_normalize() {
                units[count] = unit;
                count += 1;
            }
        }
        let units = &units[..count];
        let Some(&first) = units.first() else {
            return;
        };
        let least_cosine = units.iter().map(|u| u.dot(first)).fold(1.0, f64::min);
        for (face, &(axis, sign, _)) in FACE_AXES.iter().enumerate() {
            let components = units.iter().map(|u| sign * u[axis]);
            if components.clone().all(|a| a > 0.0) {
                let (lo, hi) = face_box(units, face);
                self.mark_rectangle(face, lo, hi, start, visits_left);
            } else if components.fold(f64::NEG_INFINITY, f64::max)
                >= least_cosine / 3f64.sqrt() - 1e-9
            {
                self.mark_rectangle(face, DVec2::NEG_ONE, DVec2::ONE, start, visits_left);
            }
        }
    }

    /// Marks with `start` the empty cells of `face` that meet the rectangle [lo, hi] of face
    /// coordinates (widened by [`COVER_MARGIN`] for rounding), where it meets the face.
    fn mark_rectangle(
        &mut self,
        face: usize,
        lo: DVec2,
        hi: DVec2,
        start: u32,
        visits_left: &mut u64,
    ) {
        let (lo, hi) = (lo - COVER_MARGIN, hi + COVER_MARGIN);
        if !(lo.x <= 1.0 && lo.y <= 1.0 && hi.x >= -1.0 && hi.y >= -1.0) {
            return;
        }
        let n = self.face_cells;
        let ((u0, v0), (u1, v1)) = (cell_of(lo, n), cell_of(hi, n));
        let visits = u64::from(u1 - u0 + 1) * u64::from(v1 - v0 + 1);
        if visits > *visits_left {
            self.covers_all = false;
            return;
        }
        *visits_left -= visits;
        let cells = n as usize;
        for v in v0..=v1 {
            let row = (face * cells + v as usize) * cells;
            for u in u0..=u1 {
                let slot = &mut self.texel_plus_one[row + u as usize];
                if *slot == 0 {
                    *slot = start;
                }
            }
        }
    }

    /// The cell of `direction` and the squared distance, in cells, from its centre; `None` for
    /// a zero or non-finite direction.
    fn cell(direction: DVec3, face_cells: u32) -> Option<(usize, f32)> {
        let a = direction.abs();
        let (face, u, v, largest) = if a.x >= a.y && a.x >= a.z {
            (
                usize::from(direction.x < 0.0),
                direction.y,
                direction.z,
                a.x,
            )
        } else if a.y >= a.z {
            (
                2 + usize::from(direction.y < 0.0),
                direction.x,
                direction.z,
                a.y,
            )
        } else {
            (
                4 + usize::from(direction.z < 0.0),
                direction.x,
                direction.y,
                a.z,
            )
        };
        if !(largest > 0.0 && direction.is_finite()) {
            return None;
        }
        // (w/largest + 1)·N/2, with one division; its cell by truncation (it is at least 0).
        let n = f64::from(face_cells);
        let scale = 0.5 * n / largest;
        let at = |w: f64| (w * scale + 0.5 * n).clamp(0.0, n);
        let (cu, cv) = (at(u), at(v));
        let (iu, iv) = (
            (cu as u32).min(face_cells - 1),
            (cv as u32).min(face_cells - 1),
        );
        let off_centre = |c: f64, i: u32| c - f64::from(i) - 0.5;
        let distance = off_centre(cu, iu).powi(2) + off_centre(cv, iv).powi(2);
        let cells = face_cells as usize;
        Some((
            (face * cells + iv as usize) * cells + iu as usize,
            distance as f32,
        ))
    }

    /// The texel (x, y) kept in `direction`'s cell, if any.
    fn start(&self, direction: DVec3, width: u32) -> Option<DVec2> {
        let (cell, _) = Self::cell(direction, self.face_cells)?;
        let index = self.texel_plus_one[cell].checked_sub(1)?;
        Some(DVec2::new(
            f64::from(index % width),
            f64::from(index / width),
        ))
    }
}

/// How far, in face coordinates, the covering's boxes are widened for rounding: a direction on a
/// cell's edge may be put in the cell on either side by `DirectionIndex::cell`'s f64 steps, and
/// by the f32 steps of its GPU twin (`vector_map_cell`, some 1e-7 off); a cell is at least
/// 2/256 wide, so this widens a box by at most 0.13 % of one.
const COVER_MARGIN: f64 = 1e-5;

/// Whether the box [lo, hi] of face coordinates lies inside the face by more than
/// [`COVER_MARGIN`], so that its directions belong to that face alone.
fn well_inside_the_face(lo: DVec2, hi: DVec2) -> bool {
    lo.min_element() > -1.0 + COVER_MARGIN && hi.max_element() < 1.0 - COVER_MARGIN
}

/// The cell (u, v) of face coordinates `at` on a face of `n` × `n` cells, clamped to the face.
fn cell_of(at: DVec2, n: u32) -> (u32, u32) {
    let index = |w: f64| (((w.clamp(-1.0, 1.0) + 1.0) * 0.5 * f64::from(n)) as u32).min(n - 1);
    (index(at.x), index(at.y))
}

/// The face all of `vectors` lie on (as [`DirectionIndex::cell`] assigns them), if one.
fn one_face(vectors: &[DVec3]) -> Option<usize> {
    let face_of = |d: DVec3| {
        let a = d.abs();
        if a.x >= a.y && a.x >= a.z {
            usize::from(d.x < 0.0)
        } else if a.y >= a.z {
            2 + usize::from(d.y < 0.0)
        } else {
            4 + usize::from(d.z < 0.0)
        }
    };
    let face = face_of(*vectors.first()?);
    vectors.iter().all(|&v| face_of(v) == face).then_some(face)
}

/// The bounding box of `vectors`' coordinates on `face`, each (u, v) = its two other components
/// over its component along the face's axis (which the caller has found positive).
fn face_box(vectors: &[DVec3], face: usize) -> (DVec2, DVec2) {
    let (axis, sign, (b, c)) = FACE_AXES[face];
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for v in vectors {
        let at = DVec2::new(v[b], v[c]) / (sign * v[axis]);
        lo = lo.min(at);
        hi = hi.max(at);
    }
    (lo, hi)
}

/// A vector-map lens's direction index and coarse grid as the kernels read them
/// ([`VectorMapLens::index_for_kernels`]).
pub(crate) struct IndexForKernels<'a> {
    /// Cells along a cube face's side.
    pub(crate) face_cells: u32,
    /// Per cell (face-major, then v, then u): the start texel's index plus 1, 0 for none.
    pub(crate) cells: &'a [u32],
    /// Whether a cell without a start holds no covered direction (else it is searched).
    pub(crate) covers_all: bool,
    /// The coarse grid's spacing in texels.
    pub(crate) coarse_stride: u32,
}

/// The interpolated direction at a pixel inside a texel cell, linearised
/// ([`VectorMapLens::direction_with_jacobian`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Linearised {
    /// The unit direction n.
    direction: DVec3,
    /// ∂n/∂x, per pixel.
    dx: DVec3,
    /// ∂n/∂y.
    dy: DVec3,
    /// K with |n(p + δ) − n(p) − J·δ| ≤ K·|δ|² for p + δ in the same cell (a bound, twice the
    /// leading-order one).
    second_order: f64,
}

/// A lens defined by a perspective vector map.
#[derive(Clone)]
pub struct VectorMapLens {
    map: VectorMap,
    /// Valid texels of a coarse grid, for the inverse's starting point where the index has none.
    coarse: Vec<(DVec2, DVec3)>,
    /// The coarse grid's spacing in texels (1 where it held no valid texel and `coarse` holds
    /// them all).
    coarse_stride: u32,
    /// The inverse's first start ([`DirectionIndex`]), made at the first inverse (about 13 ns
    /// a texel: 0.1 s for a 4K map, which a lens used only forward, as a view, never pays).
    index: std::sync::OnceLock<DirectionIndex>,
}

/// Its size and valid texels, not its millions of texels nor its index (a `{:?}` of a 4K map's
/// lens in a log line or a failed assertion printed 8 million of them).
impl std::fmt::Debug for VectorMapLens {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VectorMapLens")
            .field("width", &self.map.width)
            .field("height", &self.map.height)
            .field("valid_texels", &self.map.valid_count())
            .finish_non_exhaustive()
    }
}

impl VectorMapLens {
    /// A lens reading `map`; refuses a map with no valid texel.
    pub fn new(map: VectorMap) -> Result<Self> {
        let stride = (map.width.max(map.height) / INVERSE_GRID_SAMPLES).max(1);
        let mut coarse = Vec::new();
        for y in (0..map.height).step_by(stride as usize) {
            for x in (0..map.width).step_by(stride as usize) {
                let t = map.texel(x, y);
                if t.w > 0.5 {
                    coarse.push((
                        DVec2::new(f64::from(x), f64::from(y)),
                        t.truncate().as_dvec3().normalize(),
                    ));
                }
            }
        }
        if coarse.is_empty() && map.valid_count() == 0 {
            return Err(Error::Degenerate(
                "the vector map has no valid texel".into(),
            ));
        }
        let mut coarse_stride = stride;
        if coarse.is_empty() {
            coarse_stride = 1;
            for (i, t) in map.texels.iter().enumerate() {
                if t.w > 0.5 {
                    let (x, y) = (i as u32 % map.width, i as u32 / map.width);
                    coarse.push((
                        DVec2::new(f64::from(x), f64::from(y)),
                        t.truncate().as_dvec3().normalize(),
                    ));
                }
            }
        }
        Ok(VectorMapLens {
            map,
            coarse,
            coarse_stride,
            index: std::sync::OnceLock::new(),
        })
    }

    /// The map this lens reads.
    #[must_use]
    pub fn map(&self) -> &VectorMap {
        &self.map
    }

    /// Picture width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.map.width
    }

    /// Picture height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.map.height
    }

    /// Whether a pixel position lies on the picture, [−0.5, W − 0.5] × [−0.5, H − 0.5].
    #[must_use]
    pub fn contains_pixel(&self, pixel: DVec2) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x <= f64::from(self.map.width) - 0.5
            && pixel.y <= f64::from(self.map.height) - 0.5
    }

    /// Unit direction at a pixel position by bilinear lookup over valid texels, re-normalised;
    /// `None` off the picture or where valid texels carry under half the weight.
    #[must_use]
    pub fn pixel_to_direction(&self, pixel: DVec2) -> Option<DVec3> {
        if !self.contains_pixel(pixel) {
            return None;
        }
        let max_x = f64::from(self.map.width - 1);
        let max_y = f64::from(self.map.height - 1);
        if let Some(direction) = self.extrapolated_at_edge(pixel, max_x, max_y) {
            return Some(direction);
        }
        // Clamp to the outermost texel centres: the half pixel beyond them uses edge texels.
        let p = DVec2::new(pixel.x.clamp(0.0, max_x), pixel.y.clamp(0.0, max_y));
        let x0 = p.x.floor().min((max_x - 1.0).max(0.0));
        let y0 = p.y.floor().min((max_y - 1.0).max(0.0));
        let (fx, fy) = (p.x - x0, p.y - y0);
        let (x0, y0) = (x0 as u32, y0 as u32);
        let x1 = (x0 + 1).min(self.map.width - 1);
        let y1 = (y0 + 1).min(self.map.height - 1);
        let mut sum = DVec3::ZERO;
        let mut valid_weight = 0.0;
        for (x, y, weight) in bilinear_taps((x0, y0), (x1, y1), fx, fy) {
            let t = self.map.texel(x, y);
            if t.w > 0.5 && weight > 0.0 {
                sum += t.truncate().as_dvec3() * weight;
                valid_weight += weight;
            }
        }
        if valid_weight < 0.5 {
            return None;
        }
        sum.try_normalize()
    }

    /// The direction at `pixel` in the half pixel beyond the outermost texel centres (module
    /// docs): bilinear weights with the position past the last centre (a weight above 1 and
    /// one below 0), over the 2 x 2 texels nearest the edge, where all four are valid; `None`
    /// inside the centres, on a map one texel wide or tall, or where a texel is invalid.
    fn extrapolated_at_edge(&self, pixel: DVec2, max_x: f64, max_y: f64) -> Option<DVec3> {
        let beyond = |v: f64, max: f64| v < 0.0 || v > max;
        if !(beyond(pixel.x, max_x) || beyond(pixel.y, max_y)) || max_x < 1.0 || max_y < 1.0 {
            return None;
        }
        let x0 = pixel.x.floor().clamp(0.0, max_x - 1.0);
        let y0 = pixel.y.floor().clamp(0.0, max_y - 1.0);
        let (fx, fy) = (pixel.x - x0, pixel.y - y0);
        let (x0, y0) = (x0 as u32, y0 as u32);
        let mut sum = DVec3::ZERO;
        for (x, y, weight) in bilinear_taps((x0, y0), (x0 + 1, y0 + 1), fx, fy) {
            let t = self.map.texel(x, y);
            if t.w <= 0.5 {
                return None;
            }
            sum += t.truncate().as_dvec3() * weight;
        }
        sum.try_normalize()
    }

    /// Pixel position whose interpolated direction is `direction`, or `None` where the map does
    /// not cover it.
    #[must_use]
    pub fn direction_to_pixel(&self, direction: DVec3) -> Option<DVec2> {
        let target = direction.try_normalize()?;
        let index = self.index();
        match index.start(target, self.map.width) {
            Some(start) => {
                if let Some(pixel) = self.refine_to(target, start, 0.0) {
                    return Some(pixel);
                }
            }
            // No start: no direction of the cell is covered
            // ([`DirectionIndex::mark_covered_cells`]).
            None if index.covers_all => return None,
            None => {}
        }
        self.direction_to_pixel_by_search(target)
    }

    /// [`Self::direction_to_pixel`] and the 2×3 Jacobian ∂pixel/∂direction (rows x, y), where
    /// the pixel lies inside a texel cell whose four texels are valid: there the interpolated
    /// direction n(p) has the tangent Jacobian J = [∂n/∂x ∂n/∂y], and the inverse p(d), defined
    /// by n(p(d)) = d/|d|, has ∂p/∂d = (JᵀJ)⁻¹·Jᵀ·(I − n·nᵀ)/|d| = (JᵀJ)⁻¹·Jᵀ/|d| (J's columns
    /// are orthogonal to n). `None` elsewhere (the caller takes differences of the inverse).
    #[must_use]
    pub fn direction_to_pixel_with_jacobian(
        &self,
        direction: DVec3,
    ) -> Option<(DVec2, [DVec3; 2])> {
        let length = direction.length();
        let pixel = self.direction_to_pixel(direction)?;
        let l = self.direction_with_jacobian(pixel)?;
        let (a, b, c) = (l.dx.dot(l.dx), l.dx.dot(l.dy), l.dy.dot(l.dy));
        let scale = (a * c - b * b) * length;
        if !(scale.is_finite() && scale > 0.0) {
            return None;
        }
        let row_x = (l.dx * c - l.dy * b) / scale;
        let row_y = (l.dy * a - l.dx * b) / scale;
        Some((pixel, [row_x, row_y]))
    }

    /// [`Self::direction_to_pixel`] from `near`, a pixel close to the answer (an interpolated
    /// estimate within a few thousandths of a pixel needs one or two Gauss–Newton steps where
    /// the index's texel needs three or four); the usual start where `near` is off the picture
    /// or the iteration from it fails.
    #[must_use]
    pub fn direction_to_pixel_near(&self, direction: DVec3, near: DVec2) -> Option<DVec2> {
        let target = direction.try_normalize()?;
        if self.contains_pixel(near)
            && let Some(pixel) = self.refine_to(target, near, NEAR_WITHIN_PX)
        {
            return Some(pixel);
        }
        self.direction_to_pixel(target)
    }

    /// What the GPU's twin (`shaders/shared/vector_map_lens.wgsl`) reads besides the texels:
    /// the direction index (made here if not yet) and the coarse grid's spacing.
    pub(crate) fn index_for_kernels(&self) -> IndexForKernels<'_> {
        let index = self.index();
        IndexForKernels {
            face_cells: index.face_cells,
            cells: &index.texel_plus_one,
            covers_all: index.covers_all,
            coarse_stride: self.coarse_stride,
        }
    }

    /// The direction index, made at the first call.
    fn index(&self) -> &DirectionIndex {
        self.index.get_or_init(|| DirectionIndex::new(&self.map))
    }

    /// [`Self::direction_to_pixel`] of the unit `target` from the best texel of the coarse grid
    /// (the start where the direction index has none).
    fn direction_to_pixel_by_search(&self, target: DVec3) -> Option<DVec2> {
        let start = self
            .coarse
            .iter()
            .max_by(|a, b| a.1.dot(target).total_cmp(&b.1.dot(target)))?
            .0;
        self.refine_to(target, start, 0.0)
    }

    /// The direction at `pixel`, its derivatives along x and y and a bound on the rest of its
    /// Taylor expansion, where `pixel` lies between texel centres (not on the last column or
    /// row) and its four texels are valid: there the direction is n = s/|s| with s = Σ wᵢ·tᵢ,
    /// the bilinear sum (the valid weight is 1), so ∂n = (∂s − n·(n·∂s))/|s| with ∂s/∂x =
    /// (1 − fy)(t₁₀ − t₀₀) + fy(t₁₁ − t₀₁) and ∂s/∂y = (1 − fx)(t₀₁ − t₀₀) + fx(t₁₁ − t₁₀).
    /// `None` elsewhere (the edges' extrapolation and clamping, invalid neighbours), where the
    /// inverse takes central differences.
    ///
    /// The bound: for p + δ in the same cell, s(p + δ) = s + ∂s·δ + D·δx·δy exactly, with D =
    /// t₁₁ − t₁₀ − t₀₁ + t₀₀, and s ↦ s/|s| has first derivatives at most 1/|s| and second at
    /// most 3/|s|², so |n(p + δ) − n − J·δ| ≤ |δ|²·(|D|/(2|s|) + 1.5·((|∂s/∂x| + |∂s/∂y|)/|s|)²)
    /// to leading order; [`Linearised::second_order`] is twice that factor.
    fn direction_with_jacobian(&self, pixel: DVec2) -> Option<Linearised> {
        let (max_x, max_y) = (
            f64::from(self.map.width - 1),
            f64::from(self.map.height - 1),
        );
        if !(pixel.x >= 0.0 && pixel.y >= 0.0 && pixel.x < max_x && pixel.y < max_y) {
            return None;
        }
        let (x0, y0) = (pixel.x.floor(), pixel.y.floor());
        let (fx, fy) = (pixel.x - x0, pixel.y - y0);
        let (x0, y0) = (x0 as u32, y0 as u32);
        let tap = |x: u32, y: u32| {
            let t = self.map.texel(x, y);
            (t.w > 0.5).then(|| t.truncate().as_dvec3())
        };
        let (t00, t10) = (tap(x0, y0)?, tap(x0 + 1, y0)?);
        let (t01, t11) = (tap(x0, y0 + 1)?, tap(x0 + 1, y0 + 1)?);
        // The sum as `pixel_to_direction` forms it, tap by tap, so that the two agree.
        let mut sum = DVec3::ZERO;
        for ((_, _, weight), t) in bilinear_taps((x0, y0), (x0 + 1, y0 + 1), fx, fy)
            .into_iter()
            .zip([t00, t10, t01, t11])
        {
            if weight > 0.0 {
                sum += t * weight;
            }
        }
        let n = sum.try_normalize()?;
        let length = sum.length();
        let ds_dx = (t10 - t00) * (1.0 - fy) + (t11 - t01) * fy;
        let ds_dy = (t01 - t00) * (1.0 - fx) + (t11 - t10) * fx;
        let tangent = |ds: DVec3| (ds - n * n.dot(ds)) / length;
        let spread = (ds_dx.length() + ds_dy.length()) / length;
        let twist = (t11 - t10 - t01 + t00).length() / length;
        Some(Linearised {
            direction: n,
            dx: tangent(ds_dx),
            dy: tangent(ds_dy),
            second_order: 2.0 * (0.5 * twist + 1.5 * spread * spread),
        })
    }

    /// Gauss–Newton on the interpolated map from `start` to the pixel whose direction is the
    /// unit `target`; `None` where it does not get within the accepted miss.
    ///
    /// It stops after a step shorter than [`INVERSE_STOP_STEP_PX`], or, where `within_px` is
    /// positive, at a pixel provably that close to the root to first order: the residual r
    /// (target − direction) and the Jacobian J give the remaining step |J⁺·r| ≤ |r|/√λ, λ the
    /// smaller eigenvalue of JᵀJ, so |r|² ≤ within_px²·λ ends it before the step is made.
    fn refine_to(&self, target: DVec3, start: DVec2, within_px: f64) -> Option<DVec2> {
        let mut pixel = start;
        let lo = DVec2::splat(-0.5);
        let hi = DVec2::new(
            f64::from(self.map.width) - 0.5,
            f64::from(self.map.height) - 0.5,
        );
        let h = INVERSE_JACOBIAN_STEP_PX;
        let mut pixel_angle = 0.0;
        for _ in 0..INVERSE_MAX_ITERATIONS {
            let (here, jx, jy, linearised) = match self.direction_with_jacobian(pixel) {
                Some(l) => (l.direction, l.dx, l.dy, Some(l)),
                None => {
                    let here = self.pixel_to_direction(pixel)?;
                    let sample = |q: DVec2| self.pixel_to_direction(q.clamp(lo, hi));
                    let jx =
                        (sample(pixel + DVec2::X * h)? - sample(pixel - DVec2::X * h)?) / (2.0 * h);
                    let jy =
                        (sample(pixel + DVec2::Y * h)? - sample(pixel - DVec2::Y * h)?) / (2.0 * h);
                    (here, jx, jy, None)
                }
            };
            pixel_angle = jx.length().min(jy.length());
            let residual = target - here;
            // Normal equations of min |J·δ − residual|².
            let (a, b, c) = (jx.dot(jx), jx.dot(jy), jy.dot(jy));
            // |J⁺·r|² ≤ |r|²/λ: within `within_px` when |r|² ≤ within_px²·λ (0 when not asked).
            let within_squared = if within_px > 0.0 {
                let smaller_eigenvalue = 0.5 * (a + c) - (0.25 * (a - c).powi(2) + b * b).sqrt();
                within_px * within_px * smaller_eigenvalue
            } else {
                0.0
            };
            if within_squared > 0.0 && residual.length_squared() <= within_squared {
                return Some(pixel);
            }
            let (rx, ry) = (jx.dot(residual), jy.dot(residual));
            let det = a * c - b * b;
            if det == 0.0 || !det.is_finite() {
                return None;
            }
            let step = DVec2::new(c * rx - b * ry, a * ry - b * rx) / det;
            let unclamped = pixel + step;
            let next = unclamped.clamp(lo, hi);
            let moved = (next - pixel).length();
            // Where the step stays in the cell, the pixel it reaches misses the root by at most
            // the Taylor rest over √λ (`Linearised`): within `within_px`, the step is the last,
            // its miss r − J·δ plus that rest.
            if within_squared > 0.0
                && next == unclamped
                && let Some(l) = linearised
                && next.floor() == pixel.floor()
            {
                let rest = l.second_order * step.length_squared();
                if rest * rest <= within_squared {
                    let miss = (residual - jx * step.x - jy * step.y).length() + rest;
                    if miss <= INVERSE_ACCEPT_PIXEL_FRACTION * pixel_angle.max(1e-12) {
                        return Some(next);
                    }
                }
            }
            pixel = next;
            // Gauss–Newton converges quadratically here (the map is smooth within a texel and
            // the residual at the root is zero): after a step of 1e-6 px the pixel is within
            // about 1e-12 px of the root, as the next step would show.
            if moved < INVERSE_STOP_STEP_PX {
                break;
            }
        }
        let reached = self.pixel_to_direction(pixel)?;
        let miss = reached.cross(target).length().atan2(reached.dot(target));
        (miss <= INVERSE_ACCEPT_PIXEL_FRACTION * pixel_angle.max(1e-12)).then_some(pixel)
    }
}

/// The four taps of bilinear weights `fx`, `fy` (from texel `a` towards texel `b`), each texel
/// with its weight; weights outside [0, 1] extrapolate.
fn bilinear_taps(a: (u32, u32), b: (u32, u32), fx: f64, fy: f64) -> [(u32, u32, f64); 4] {
    [
        (a.0, a.1, (1.0 - fx) * (1.0 - fy)),
        (b.0, a.1, fx * (1.0 - fy)),
        (a.0, b.1, (1.0 - fx) * fy),
        (b.0, b.1, fx * fy),
    ]
}

#[cfg(test)]
mod tests {
    use glam::{DVec2, DVec3};

    use super::{DirectionIndex, NEAR_WITHIN_PX, VectorMapLens, index_face_cells};
    use crate::lens::{FovAxis, Lens, UniversalLens};

    fn baked(k: f64, fov_deg: f64, width: u32, height: u32) -> VectorMapLens {
        let lens = UniversalLens::from_fov(k, fov_deg, FovAxis::Horizontal, width, height).unwrap();
        VectorMapLens::new(crate::cpu::bake::bake(&Lens::Universal(lens)).unwrap()).unwrap()
    }

    /// The direction index's start and the coarse grid's search end at the same pixel wherever a
    /// direction has one pixel (a 200° fisheye, a pinhole, a map of 5 x 4 texels, most of whose
    /// cells hold no texel and have their start from the cells' covering), within Gauss–Newton's
    /// stopping step (1e-6 px: in the half pixel beyond the outermost centres its Jacobian is
    /// by differences and it converges linearly, two starts ending 1.6e-8 px apart); the index's
    /// start is found for nearly every direction.
    #[test]
    fn the_index_start_and_the_coarse_search_find_the_same_pixel() {
        for (lens, step) in [
            (baked(0.0, 200.0, 400, 300), 3.7),
            (baked(1.0, 90.0, 320, 240), 2.9),
            (baked(0.5, 120.0, 5, 4), 0.23),
        ] {
            let (width, height) = (f64::from(lens.width()), f64::from(lens.height()));
            let (mut checked, mut from_index) = (0, 0);
            let mut y = -0.5;
            while y <= height - 0.5 {
                let mut x = -0.5;
                while x <= width - 0.5 {
                    let pixel = DVec2::new(x, y);
                    let direction = lens.pixel_to_direction(pixel).unwrap();
                    let found = lens.direction_to_pixel(direction).unwrap();
                    let searched = lens.direction_to_pixel_by_search(direction).unwrap();
                    assert!(
                        (found - searched).length() < super::INVERSE_STOP_STEP_PX
                            && (found - pixel).length() < 1e-3,
                        "{pixel}: {found} from the index, {searched} by the search"
                    );
                    let indexed = lens
                        .index()
                        .start(direction, lens.width())
                        .and_then(|start| lens.refine_to(direction, start, 0.0));
                    from_index += usize::from(indexed.is_some());
                    checked += 1;
                    x += step;
                }
                y += step;
            }
            eprintln!(
                "{}x{}: {from_index} of {checked} directions from the index's start",
                lens.width(),
                lens.height()
            );
            if lens.width() > 100 {
                assert!(
                    from_index * 100 >= checked * 99,
                    "{from_index} of {checked}"
                );
            }
        }
    }

    /// Numbers uniform in [−1, 1) from a xorshift generator seeded with `state`.
    fn uniform_from(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// The pixel positions `step` apart over `lens`'s picture, from (−0.5, −0.5), row by row.
    fn pixels_every(lens: &VectorMapLens, step: f64) -> Vec<DVec2> {
        let (width, height) = (f64::from(lens.width()), f64::from(lens.height()));
        let mut pixels = Vec::new();
        let mut y = -0.5;
        while y <= height - 0.5 {
            let mut x = -0.5;
            while x <= width - 0.5 {
                pixels.push(DVec2::new(x, y));
                x += step;
            }
            y += step;
        }
        pixels
    }

    /// A map with invalid texels: a block of them in the middle and every seventh one scattered,
    /// so that cells interpolate from two or three valid texels.
    fn holed(lens: &VectorMapLens) -> VectorMapLens {
        let mut map = lens.map().clone();
        let width = map.width as usize;
        for (i, t) in map.texels.iter_mut().enumerate() {
            let (x, y) = (i % width, i / width);
            if (x * 3 / width == 1 && y * 3 / (map.height as usize) == 1) || i % 7 == 3 {
                *t = glam::Vec4::ZERO;
            }
        }
        VectorMapLens::new(map).unwrap()
    }

    /// Every direction the map gives has a start in the index (pixels across the picture,
    /// its edges' half pixel and the cells beside invalid texels included), and a direction
    /// with none is one that the coarse search finds no pixel for either: the inverse refuses
    /// those at once, as it does now, and the rest as it did.
    #[test]
    fn a_direction_without_a_start_is_one_the_map_does_not_cover() {
        let fisheye = baked(0.0, 200.0, 400, 300);
        let pinhole = baked(1.0, 90.0, 320, 240);
        for (name, lens, step) in [
            ("200° fisheye", fisheye.clone(), 0.37),
            ("pinhole", pinhole.clone(), 0.29),
            ("150° disc", baked(-1.0, 150.0, 64, 64), 0.061),
            ("5 x 4 map", baked(0.5, 120.0, 5, 4), 0.023),
            ("3 x 1 map", baked(0.5, 120.0, 3, 1), 0.011),
            ("fisheye with holes", holed(&fisheye), 0.37),
            ("pinhole with holes", holed(&pinhole), 0.29),
        ] {
            let (mut given, mut uncovered, mut searched) = (0, 0, 0);
            for pixel in pixels_every(&lens, step) {
                let Some(direction) = lens.pixel_to_direction(pixel) else {
                    continue;
                };
                given += 1;
                assert!(
                    lens.index().start(direction, lens.width()).is_some(),
                    "{name}: {pixel}'s direction {direction} has no start"
                );
            }
            // Directions over the whole sphere (a Fibonacci spiral).
            let count = 40_000;
            for i in 0..count {
                let z = 1.0 - (2.0 * f64::from(i) + 1.0) / f64::from(count);
                let azimuth = f64::from(i) * std::f64::consts::PI * (3.0 - 5f64.sqrt());
                let r = (1.0 - z * z).sqrt();
                let direction = DVec3::new(r * azimuth.cos(), r * azimuth.sin(), z);
                let start = lens.index().start(direction, lens.width());
                if start.is_some() && lens.direction_to_pixel(direction).is_none() {
                    searched += 1;
                }
                if start.is_none() {
                    uncovered += 1;
                    assert_eq!(
                        lens.direction_to_pixel_by_search(direction),
                        None,
                        "{name}: {direction} has no start but a pixel"
                    );
                    assert_eq!(lens.direction_to_pixel(direction), None);
                }
            }
            assert!(
                lens.index().covers_all,
                "{name}: its index does not cover it"
            );
            eprintln!(
                "{name}: {given} pixels' directions; of {count} over the sphere, {uncovered} \
                 without a start, {searched} with one but no pixel"
            );
            assert!(given > 1000, "{name}: {given}");
        }
    }

    /// A map of noise (each texel a random direction within 70° of the axis, so that each texel
    /// cell spans much of that) would have its index mark most of a face for each of its cells:
    /// the marking stops at its bound, the index says it does not cover the map, and a
    /// direction whose cell has no start is searched as before the covering.
    #[test]
    fn a_map_of_noise_stops_the_covering_at_its_bound() {
        let mut uniform = uniform_from(0x2545_f491_4f6c_dd1d);
        let (width, height) = (300u32, 200u32);
        let texels = (0..width * height)
            .map(|_| {
                // Within 70° of the axis: the cells of the rest of the sphere stay empty.
                let d = DVec3::new(uniform(), uniform(), 1.1 + uniform().abs()).normalize();
                glam::Vec4::new(d.x as f32, d.y as f32, d.z as f32, 1.0)
            })
            .collect();
        let lens =
            VectorMapLens::new(super::VectorMap::new(width, height, texels).unwrap()).unwrap();
        let index = lens.index();
        assert!(!index.covers_all);
        let cells = index.texel_plus_one.len();
        let mut searched = 0;
        for i in 0..2000 {
            let z = 1.0 - (2.0 * f64::from(i) + 1.0) / 2000.0;
            let azimuth = f64::from(i) * 2.399_963;
            let r = (1.0 - z * z).sqrt();
            let direction = DVec3::new(r * azimuth.cos(), r * azimuth.sin(), z);
            if index.start(direction, width).is_none() {
                searched += 1;
                assert_eq!(
                    lens.direction_to_pixel(direction),
                    lens.direction_to_pixel_by_search(direction)
                );
            }
        }
        eprintln!("{cells} cells; {searched} of 2000 directions without a start, searched");
    }

    /// From an estimate a few thousandths of a pixel off (an interpolated map's) or further,
    /// the inverse lands within [`NEAR_WITHIN_PX`] (and a little: the bound is first-order) of
    /// the precise inverse's pixel on a 200° fisheye, a pinhole and an orthographic disc, edges
    /// and texel corners included; so does it from a start off the picture; a direction the map
    /// does not cover has none, from any start.
    #[test]
    fn the_inverse_from_a_near_estimate_is_the_precise_inverse() {
        let (mut worst, mut checked): (f64, usize) = (0.0, 0);
        for (lens, step) in [
            (baked(0.0, 200.0, 400, 300), 3.7),
            (baked(1.0, 90.0, 320, 240), 2.9),
            (baked(-1.0, 150.0, 64, 64), 0.61),
        ] {
            let (width, height) = (f64::from(lens.width()), f64::from(lens.height()));
            let mut y = -0.5;
            while y <= height - 0.5 {
                let mut x = -0.5;
                while x <= width - 0.5 {
                    let pixel = DVec2::new(x, y);
                    x += step;
                    let Some(direction) = lens.pixel_to_direction(pixel) else {
                        continue;
                    };
                    // Beside the disc's invalid ring some directions have no inverse, others
                    // several pixels within the accepted miss (the renormalised partial sums
                    // are flat there): only directions with one are compared.
                    let Some(precise) = lens.direction_to_pixel(direction) else {
                        continue;
                    };
                    if beside_an_invalid_texel(&lens, precise) {
                        continue;
                    }
                    checked += 1;
                    for offset in [
                        DVec2::ZERO,
                        DVec2::new(4e-3, 0.0),
                        DVec2::new(-2.8e-3, 2.8e-3),
                        DVec2::new(0.3, -0.2),
                        DVec2::new(5.0, 3.0),
                        DVec2::splat(1e9),
                    ] {
                        let near = lens
                            .direction_to_pixel_near(direction, precise + offset)
                            .unwrap_or_else(|| panic!("{pixel} from {offset}"));
                        worst = worst.max((near - precise).length());
                    }
                }
                y += step;
            }
        }
        eprintln!("{checked} directions, the worst {worst:.2e} px from the precise inverse");
        assert!(
            checked > 25_000 && worst < 2.0 * NEAR_WITHIN_PX,
            "{checked}: {worst}"
        );
        // The 150° disc sees nothing behind it nor 80° off its axis.
        let disc = baked(-1.0, 150.0, 64, 64);
        let off = DVec3::new(80f64.to_radians().sin(), 0.0, 80f64.to_radians().cos());
        for direction in [DVec3::new(0.0, 0.0, -1.0), off] {
            for near in [DVec2::new(31.5, 31.5), DVec2::new(63.0, 31.5), DVec2::ZERO] {
                assert_eq!(
                    disc.direction_to_pixel_near(direction, near),
                    None,
                    "{direction} {near}"
                );
            }
        }
    }

    /// The inverse's analytic Jacobian, (JᵀJ)⁻¹·Jᵀ/|d|, is its central differences (a step of
    /// 1e-7 of the direction, to 1e-5 of its size) inside texel cells, for directions of any
    /// length, on a 200° fisheye and a pinhole; none where the pixel is not inside a cell.
    #[test]
    fn the_inverses_jacobian_is_its_differences() {
        for lens in [baked(0.0, 200.0, 400, 300), baked(1.0, 90.0, 320, 240)] {
            let mut checked = 0;
            for (x, y) in [(17.3, 20.6), (150.25, 99.5), (250.7, 201.1), (301.4, 37.8)] {
                let pixel = DVec2::new(x, y);
                if !lens.contains_pixel(pixel) {
                    continue;
                }
                let unit = lens.pixel_to_direction(pixel).unwrap();
                for length in [1.0, 3.5] {
                    let direction = unit * length;
                    let (at, [row_x, row_y]) =
                        lens.direction_to_pixel_with_jacobian(direction).unwrap();
                    assert!((at - pixel).length() < 1e-6, "{pixel}: {at}");
                    let h = 1e-7 * length;
                    for axis in 0..3 {
                        let mut offset = DVec3::ZERO;
                        offset[axis] = h;
                        let plus = lens.direction_to_pixel(direction + offset).unwrap();
                        let minus = lens.direction_to_pixel(direction - offset).unwrap();
                        let column = (plus - minus) / (2.0 * h);
                        let analytic = DVec2::new(row_x[axis], row_y[axis]);
                        let size = row_x.length().max(row_y.length());
                        assert!(
                            (column - analytic).length() < 1e-5 * size,
                            "{pixel} axis {axis}: {analytic} against {column}"
                        );
                    }
                    checked += 1;
                }
            }
            assert!(checked >= 6, "{checked}");
        }
        // On the last texel row (the edge's extrapolation) there is none.
        let lens = baked(0.0, 200.0, 400, 300);
        let edge = lens.pixel_to_direction(DVec2::new(100.0, 299.3)).unwrap();
        assert_eq!(lens.direction_to_pixel_with_jacobian(edge), None);
    }

    /// Whether a texel of the 4 x 4 around `pixel` is invalid.
    fn beside_an_invalid_texel(lens: &VectorMapLens, pixel: DVec2) -> bool {
        let (x, y) = (pixel.x.floor() as i64, pixel.y.floor() as i64);
        (y - 1..=y + 2).any(|ty| {
            (x - 1..=x + 2).any(|tx| {
                let tx = tx.clamp(0, i64::from(lens.width()) - 1) as u32;
                let ty = ty.clamp(0, i64::from(lens.height()) - 1) as u32;
                lens.map.texel(tx, ty).w < 0.5
            })
        })
    }

    /// The analytic derivatives of the interpolated direction are its central differences
    /// within a texel cell (a step of 1e-6 px, to 1e-7 of the pixel's angle), and the direction
    /// is `pixel_to_direction`'s, bit for bit; none at the edges or beside invalid texels.
    #[test]
    fn the_interpolated_directions_derivatives_are_its_differences() {
        let lens = baked(0.0, 200.0, 400, 300);
        let h = 1e-6;
        for (x, y) in [
            (0.3, 0.4),
            (17.25, 203.5),
            (199.9, 149.1),
            (398.7, 298.2),
            (250.4, 31.6),
        ] {
            let pixel = DVec2::new(x, y);
            let l = lens.direction_with_jacobian(pixel).unwrap();
            let (n, jx, jy) = (l.direction, l.dx, l.dy);
            assert_eq!(n, lens.pixel_to_direction(pixel).unwrap(), "{pixel}");
            let at = |p: DVec2| lens.pixel_to_direction(p).unwrap();
            let dx = (at(pixel + DVec2::X * h) - at(pixel - DVec2::X * h)) / (2.0 * h);
            let dy = (at(pixel + DVec2::Y * h) - at(pixel - DVec2::Y * h)) / (2.0 * h);
            let scale = jx.length().min(jy.length());
            assert!(
                (jx - dx).length() < 1e-7 * scale,
                "{pixel}: {jx} against {dx}"
            );
            assert!(
                (jy - dy).length() < 1e-7 * scale,
                "{pixel}: {jy} against {dy}"
            );
        }
        for (x, y) in [(-0.2, 10.0), (399.2, 10.0), (10.0, 299.0), (5.0, -0.5)] {
            assert_eq!(
                lens.direction_with_jacobian(DVec2::new(x, y)),
                None,
                "{x}, {y}"
            );
        }
        // Beside the ring of invalid texels around a 150° orthographic lens's disc.
        let ortho = baked(-1.0, 150.0, 64, 64);
        let invalid = (0..64 * 64).find(|i| ortho.map.texels[*i].w < 0.5).unwrap() as u32;
        let beside = DVec2::new(f64::from(invalid % 64) - 0.5, f64::from(invalid / 64) + 0.5);
        assert_eq!(ortho.direction_with_jacobian(beside.max(DVec2::ZERO)), None);
    }

    /// A lens's `{:?}` names its size and valid texels, not its texels.
    #[test]
    fn a_lens_debug_text_is_short() {
        let text = format!("{:?}", baked(0.0, 200.0, 400, 300));
        assert_eq!(
            text,
            "VectorMapLens { width: 400, height: 300, valid_texels: 120000, .. }"
        );
    }

    /// Every direction falls in one cell of the face of its largest component, within half a
    /// cell of its centre in each axis; the axes, the cube's edges and corners included; a zero
    /// or non-finite direction in none.
    #[test]
    fn every_direction_falls_in_one_cell() {
        let n = index_face_cells(640 * 480);
        assert_eq!((index_face_cells(1), index_face_cells(1 << 30)), (8, 256));
        let cells = 6 * n as usize * n as usize;
        let mut seen = vec![false; cells];
        let mut directions = vec![
            DVec3::X,
            DVec3::NEG_X,
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::Z,
            DVec3::NEG_Z,
            DVec3::ONE,
            -DVec3::ONE,
            DVec3::new(1.0, -1.0, 0.0),
        ];
        let mut uniform = uniform_from(0x9e37_79b9_7f4a_7c15);
        for _ in 0..200_000 {
            directions.push(DVec3::new(uniform(), uniform(), uniform()));
        }
        for d in directions {
            let (cell, distance) = DirectionIndex::cell(d, n).unwrap();
            assert!(
                cell < cells && distance <= 0.5 + 1e-6,
                "{d}: {cell}, {distance}"
            );
            let face = cell / (n as usize * n as usize);
            let largest = d.abs().max_element();
            let axis = [d.x, d.x, d.y, d.y, d.z, d.z][face];
            assert!(
                axis.abs() == largest && (axis < 0.0) == (face % 2 == 1),
                "{d}: face {face}"
            );
            seen[cell] = true;
        }
        assert!(
            seen.iter().all(|s| *s),
            "200,000 directions left a cell empty"
        );
        for d in [DVec3::ZERO, DVec3::new(f64::NAN, 0.0, 1.0), DVec3::INFINITY] {
            assert_eq!(DirectionIndex::cell(d, n), None);
        }
    }
}

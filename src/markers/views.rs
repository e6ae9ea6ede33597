// SPDX-License-Identifier: MIT OR Apache-2.0
//! The virtual views marker detection looks through: rectilinear views that cover a lens's whole
//! domain, on a pyramid of levels, each view cut to the part of it that sees the picture.
//!
//! # Layout
//!
//! A marker's edges are straight only in a rectilinear (pinhole) picture, and a detector finds
//! quads by their straight edges, so the sphere is seen through the six faces of a cube turned
//! with the lens (one face on its axis), each a pinhole view padded past the cube's edges. A
//! direction's *own* face is the one whose axis it is nearest; padded to `|x/z|, |y/z| ≤ t`, a face
//! holds every direction it owns at least `M` inside its frustum, where (the worst case, a cube
//! corner: the angle from `(1, 1, 1)/√3` to the plane `x = t z`) `sin M = (t − 1) / (√3 √(1 + t²))`,
//! so [`padding_for_margin`] solves `(t − 1)² = 3 sin²M (1 + t²)` for `t`. A marker whose
//! angular radius is at most `M` is then wholly inside the face that owns its centre. (`tests`
//! check the bound on a dense sample of the sphere, and the cut views on real lenses.)
//!
//! The margin a face needs grows with the markers it must hold whole, and a face padded for
//! large markers wastes pixels on small ones; but a large marker needs no full resolution to be
//! found. So the cube is repeated on levels `n = 0, 1, ...`, level `n` at `2⁻ⁿ` of the lens's
//! scale and padded for margin `Mₙ = 2ⁿ M₀`: a marker is found on the first level where its cells
//! are at most [`CELL_PX`] view pixels (so between `CELL_PX / 2` and `CELL_PX` there, or fewer on
//! level 0), and that level's margin holds it: `M₀ = (1/√2) · CELL_PX · cells / f`, the angular
//! radius of a facing square of `cells` cells of [`CELL_PX`] pixels at the face's scale `f`
//! (pixels a radian, below). The last level is padded for [`MAX_MARGIN_DEG`] (markers up to
//! twice that across are held whole): the first whose successor's margin would pass it, or whose
//! successor's faces would be under [`MIN_VIEW_SIDE`] pixels; and on every face at once, the
//! first whose successor's views, cut to the picture, would all be under [`MIN_VIEW_SIDE`]
//! pixels a side (a narrow lens's picture is a small part of a face: its faces' size alone would
//! stack levels of ever tinier views).
//!
//! A face may be split into 2 x 2 tiles, each its own pinhole view (its axis through the tile's
//! centre), holding the directions within the margin of the tile: found numerically, the caps of
//! radius `M` about the tile's sampled edges projected into the view (the tile is convex on the
//! sphere, so the outline of its margin is theirs), widened by a hair; for a whole face this is
//! the padding `t` above. A tile is less stretched than a face (a pinhole view's scale grows as
//! `1/cos²` off its axis, three times at a cube corner) but pays the margin on every side; for
//! each face and level the split with fewer pixels is taken (whole faces where the margin is wide
//! against the face, as on a small picture's coarse levels).
//!
//! Each view's scale is the lens's own at its axis (the smaller singular value of its projection's
//! Jacobian there, so a marker keeps about the pixels it has in the picture, times `scale`);
//! where the axis is off the picture (the back face of a lens past 180°), the scale at the tile's
//! sampled direction nearest its axis that is on the picture, times that direction's cosine to
//! the axis (a pinhole view's scale grows as `1/cos` off its axis). A tile is kept when a
//! direction it owns lands on the picture, and cut to the bounding box of its pixels whose rays
//! land on the picture (sampled every [`CUT_STEP_PX`] pixels, widened by [`CUT_PAD_PX`]): the rest
//! is off the picture and holds no marker wholly on it. A view is at most [`MAX_VIEW_SIDE`] pixels
//! a side (a larger one is made coarser).
//!
//! Through a 280° fisheye on a 4K frame (3840 x 2160) the old layout (90° views on rings 35°
//! apart, every direction 12° inside one) took 38 views of 94 Mpx, 11 times the picture; this one
//! takes 96 views of 19 Mpx, 2.3 times (`tests` bound it). The lens's domain is the picture: a
//! circular fisheye in a frame, or a frame cropping the circle, both work.
//!
//! Which view a detection is taken from is [`super::detect`]'s rule: one that holds it whole,
//! [`DetectionView::angle_to_tile`] plus its radius under the level's margin.

use glam::{DMat3, DVec2, DVec3};
use rayon::prelude::*;

use crate::error::Result;
use crate::lens::{Lens, UniversalLens};
use crate::view::{Projection, View};

/// A marker is found on the first level where its cells are at most this many view pixels.
pub const CELL_PX: f64 = 6.0;
/// The largest margin a level is padded for, degrees: markers up to twice this across are held
/// whole by some view.
pub const MAX_MARGIN_DEG: f64 = 20.0;
/// The largest side of a view, pixels.
pub const MAX_VIEW_SIDE: u32 = 4096;
/// The smallest side of a face, pixels: no level is made whose faces would be under it, nor one
/// whose views, cut to the picture, would all be (module docs).
pub const MIN_VIEW_SIDE: u32 = 64;
/// The pixel step at which a view's footprint on the picture is sampled, at the finest.
pub const CUT_STEP_PX: u32 = 4;
/// How far a view's cut reaches past its sampled footprint, pixels.
pub const CUT_PAD_PX: u32 = 2 * CUT_STEP_PX;

/// One view of a layout: the view (its rotation takes its rays to the lens's), the part of a
/// cube face it owns, and its level.
#[derive(Clone, Debug)]
pub struct DetectionView {
    /// The rectilinear view (cut: its principal point need not be its centre).
    pub view: View,
    /// Its axis in the lens's frame (unit).
    pub axis: DVec3,
    /// Its cube face: the rotation taking the face's rays to the lens's (its z column the face's
    /// axis), one of [`cube_faces`].
    pub face: DMat3,
    /// The tile of the face it owns, `[u0, u1, v0, v1]`: the directions the face owns with
    /// `u0 ≤ x/z ≤ u1`, `v0 ≤ y/z ≤ v1` in the face's frame.
    pub owned: [f64; 4],
    /// Its level: its scale is `2^-level` of the lens's.
    pub level: u32,
    /// The margin its level is padded for, radians (module docs).
    pub margin: f64,
    /// Whether its level is its face's last (padded for [`MAX_MARGIN_DEG`], or the coarsest its
    /// face's size allows).
    pub last_level: bool,
}

impl DetectionView {
    /// The angle from the direction `d` (lens frame, unit) to the tile this view owns: 0 inside
    /// it; else to the nearest of its edges, arcs of great circles between its corners.
    #[must_use]
    pub fn angle_to_tile(&self, d: DVec3) -> f64 {
        let face = self.face;
        let [u0, u1, v0, v1] = self.owned;
        let corners = [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]
            .map(|(u, v)| (face * DVec3::new(u, v, 1.0)).normalize());
        let inside_of = (face * DVec3::new(0.5 * (u0 + u1), 0.5 * (v0 + v1), 1.0)).normalize();
        let mut inside = true;
        let mut nearest = f64::INFINITY;
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let mut n = a.cross(b).normalize();
            if n.dot(inside_of) < 0.0 {
                n = -n;
            }
            let side = d.dot(n);
            inside &= side >= 0.0;
            // The nearest point of the great circle, if it lies on the arc; else the arc's ends.
            let foot = (d - n * side).normalize_or_zero();
            let on_arc =
                a.cross(foot).dot(a.cross(b)) >= 0.0 && foot.cross(b).dot(a.cross(b)) >= 0.0;
            let to_edge = if on_arc && foot != DVec3::ZERO {
                side.abs().clamp(0.0, 1.0).asin()
            } else {
                d.angle_between(a).min(d.angle_between(b))
            };
            nearest = nearest.min(to_edge);
        }
        if inside && d.dot(inside_of) > 0.0 {
            0.0
        } else {
            nearest
        }
    }
}

/// The six faces of the cube turned with the lens: rotations whose z column is the face's axis
/// (right-handed, taking the face's rays to the lens's).
#[must_use]
pub fn cube_faces() -> [DMat3; 6] {
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    [
        DMat3::from_cols(x, y, z),
        DMat3::from_cols(-z, y, x),
        DMat3::from_cols(z, y, -x),
        DMat3::from_cols(x, -z, y),
        DMat3::from_cols(x, z, -y),
        DMat3::from_cols(-x, y, -z),
    ]
}

/// The padding `t` (a face reaching `|x/z|, |y/z| ≤ t`) that holds every direction a face owns at
/// least `margin` radians inside it (module docs); `None` from about 35.26°, where no padding
/// does.
#[must_use]
pub fn padding_for_margin(margin: f64) -> Option<f64> {
    // (t − 1)² = s² (1 + t²), s = √3 sin M: (1 − s²) t² − 2 t + (1 − s²) = 0, the larger root.
    let s2 = 3.0 * margin.sin().powi(2);
    let a = 1.0 - s2;
    if !(margin >= 0.0 && a > 0.0) {
        return None;
    }
    Some((1.0 + (1.0 - a * a).max(0.0).sqrt()) / a)
}

/// The lens's scale at direction `d`, pixels a radian: the smaller singular value of its
/// projection's Jacobian across the direction.
fn scale_at(lens: &Lens, d: DVec3) -> Option<f64> {
    let (_, jacobian) = lens.direction_to_pixel_with_jacobian(d)?;
    let frame = crate::view::facing_rotation(d, DVec3::X)?;
    let column = |t: DVec3| DVec2::new(jacobian[0].dot(t), jacobian[1].dot(t));
    let (a, b) = (column(frame.x_axis), column(frame.y_axis));
    // Singular values of the 2 x 2 matrix [a b].
    let (p, q, r) = (a.length_squared(), b.length_squared(), a.dot(b));
    let mean = 0.5 * (p + q);
    let spread = (0.25 * (p - q) * (p - q) + r * r).sqrt();
    let smaller = (mean - spread).max(0.0).sqrt();
    (smaller.is_finite() && smaller > 0.0).then_some(smaller)
}

/// Whether the ray `d` (lens frame) lands on the picture.
fn on_picture(lens: &Lens, d: DVec3) -> bool {
    lens.direction_to_pixel(d)
        .is_some_and(|p| lens.contains_pixel(p))
}

/// A tile's scale at the lens's own (module docs): at the view's axis, or at the tile's sampled
/// direction nearest it that is on the picture (a 33 x 33 grid, and the picture's centre and
/// corner rays), times that direction's cosine to the axis; `None` when none is on the picture.
fn tile_scale(lens: &Lens, face: DMat3, owned: [f64; 4], axis: DVec3) -> Option<f64> {
    const N: i32 = 32;
    let [u0, u1, v0, v1] = owned;
    let mut nearest: Option<(f64, DVec3)> = None;
    for j in 0..=N {
        for i in 0..=N {
            // A hair inside the tile.
            let (a, b) = (f64::from(i) / f64::from(N), f64::from(j) / f64::from(N));
            let u = u0 + (u1 - u0) * (0.0005 + 0.999 * a);
            let v = v0 + (v1 - v0) * (0.0005 + 0.999 * b);
            let d = face * DVec3::new(u, v, 1.0).normalize();
            let cosine = d.dot(axis);
            if on_picture(lens, d) && nearest.is_none_or(|(c, _)| cosine > c) {
                nearest = Some((cosine, d));
            }
        }
    }
    // The picture's centre and corner rays the tile owns, so a picture narrower than the grid's
    // step is not missed.
    for d in picture_landmarks(lens) {
        let local = face.transpose() * d;
        let (u, v) = (local.x / local.z, local.y / local.z);
        let owned_by_face = local.z >= local.x.abs().max(local.y.abs());
        let cosine = d.dot(axis);
        if owned_by_face
            && (u0..=u1).contains(&u)
            && (v0..=v1).contains(&v)
            && on_picture(lens, d)
            && nearest.is_none_or(|(c, _)| cosine > c)
        {
            nearest = Some((cosine, d));
        }
    }
    let (cosine, d) = nearest?;
    Some(scale_at(lens, d)? * cosine)
}

/// The rays of the picture's centre and corner pixels (those that have one).
fn picture_landmarks(lens: &Lens) -> impl Iterator<Item = DVec3> + '_ {
    let (w, h) = (f64::from(lens.width()), f64::from(lens.height()));
    [(0.5, 0.5), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
        .into_iter()
        .filter_map(move |(a, b)| lens.pixel_to_direction(DVec2::new(a * (w - 1.0), b * (h - 1.0))))
}

/// The smallest box `[x0, x1, y0, y1]` holding boxes `a` and `b`.
fn union(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0].min(b[0]),
        a[1].max(b[1]),
        a[2].min(b[2]),
        a[3].max(b[3]),
    ]
}

/// The rotation of a tile's view: its axis through the tile's centre, its x axis as near the
/// face's as that allows.
fn tile_rotation(face: DMat3, owned: [f64; 4]) -> DMat3 {
    let [u0, u1, v0, v1] = owned;
    let axis = face * DVec3::new(0.5 * (u0 + u1), 0.5 * (v0 + v1), 1.0).normalize();
    crate::view::facing_rotation(axis, face.x_axis).unwrap_or(face)
}

/// The extent `[x0, x1, y0, y1]` (in `x/z`, `y/z` of the view `rotation`) of the directions within
/// `margin` of the tile `owned` of `face`: the caps of radius `margin` about its sampled edges
/// (the tile is convex on the sphere, so its margin's outline is theirs), widened by
/// [`EXTENT_SLACK`] for the sampling. For a whole face it is the padding `t` of
/// [`padding_for_margin`] (a test checks it).
fn tile_extent(face: DMat3, owned: [f64; 4], rotation: DMat3, margin: f64) -> Option<[f64; 4]> {
    const EDGE: usize = 48;
    const RIM: usize = 48;
    let [u0, u1, v0, v1] = owned;
    let corners = [(u0, v0), (u1, v0), (u1, v1), (u0, v1)];
    let to_view = rotation.transpose() * face;
    let mut extent = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for k in 0..4 {
        let ((ua, va), (ub, vb)) = (corners[k], corners[(k + 1) % 4]);
        for i in 0..=EDGE {
            let s = i as f64 / EDGE as f64;
            let p = to_view * DVec3::new(ua + (ub - ua) * s, va + (vb - va) * s, 1.0).normalize();
            let frame = crate::view::facing_rotation(p, DVec3::X)?;
            for j in 0..RIM {
                let a = j as f64 / RIM as f64 * std::f64::consts::TAU;
                let q = frame
                    * DVec3::new(margin.sin() * a.cos(), margin.sin() * a.sin(), margin.cos());
                if q.z < 0.05 {
                    return None;
                }
                let (x, y) = (q.x / q.z, q.y / q.z);
                extent = union(extent, [x, x, y, y]);
            }
        }
    }
    Some([
        extent[0] - EXTENT_SLACK,
        extent[1] + EXTENT_SLACK,
        extent[2] - EXTENT_SLACK,
        extent[3] + EXTENT_SLACK,
    ])
}

/// How far a tile's extent is widened past its sampled outline, in `x/z` (a 48-point rim misses
/// a cap's extent by under 0.3 % of its radius).
const EXTENT_SLACK: f64 = 2e-3;

/// The view of a tile at `focal` (pixels a radian at its axis), cut to its footprint on the
/// picture (module docs); `None` when it has none, or no extent. Made coarser only where the cut
/// view would pass [`MAX_VIEW_SIDE`].
fn tile_view(
    lens: &Lens,
    face: DMat3,
    owned: [f64; 4],
    focal: f64,
    margin: f64,
) -> Result<Option<View>> {
    let rotation = tile_rotation(face, owned);
    let Some(extent) = tile_extent(face, owned, rotation, margin) else {
        return Ok(None);
    };
    let Some([x0, x1, y0, y1]) = footprint(lens, rotation, extent, focal) else {
        return Ok(None);
    };
    let largest = f64::from(MAX_VIEW_SIDE);
    let focal = focal.min(largest / (x1 - x0)).min(largest / (y1 - y0));
    let (width, height) = (
        ((x1 - x0) * focal).ceil().clamp(1.0, largest) as u32,
        ((y1 - y0) * focal).ceil().clamp(1.0, largest) as u32,
    );
    // Pixel centres at integers: x/z = x0 at pixel −0.5.
    Ok(Some(View {
        projection: Projection::Universal(UniversalLens::new(
            1.0,
            focal,
            -x0 * focal - 0.5,
            -y0 * focal - 0.5,
            width,
            height,
        )?),
        rotation,
    }))
}

/// The part `[x0, x1, y0, y1]` (in `x/z`, `y/z` of the view `rotation`) of `extent` whose rays
/// land on the picture: sampled on a grid of at most [`COARSE_SAMPLES`] a side, then within the
/// box found (widened by a coarse step) every [`CUT_STEP_PX`] pixels at `focal` (or at most
/// [`FINE_SAMPLES`] a side), widened by [`CUT_PAD_PX`] and kept inside `extent`; the picture's
/// centre and corner rays are samples too, so a picture smaller than a coarse step is not missed.
/// Where what the first look found is under a quarter of that box in each direction, looks of
/// [`COARSE_SAMPLES`] a side in between narrow it first (the same rule: each box found, widened
/// by its step). `None` when none lands.
fn footprint(lens: &Lens, rotation: DMat3, extent: [f64; 4], focal: f64) -> Option<[f64; 4]> {
    let [x0, x1, y0, y1] = extent;
    let lands = |x: f64, y: f64| on_picture(lens, rotation * DVec3::new(x, y, 1.0).normalize());
    // The box of the grid points of [a0, a1] x [b0, b1], `n` a side, that land.
    let sampled = |[a0, a1, b0, b1]: [f64; 4], n: usize| -> Option<[f64; 4]> {
        let at = |lo: f64, hi: f64, i: usize| lo + (hi - lo) * i as f64 / (n - 1) as f64;
        (0..n)
            .into_par_iter()
            .filter_map(|j| {
                let y = at(b0, b1, j);
                let hits: Vec<f64> = (0..n)
                    .map(|i| at(a0, a1, i))
                    .filter(|&x| lands(x, y))
                    .collect();
                Some([*hits.first()?, *hits.last()?, y, y])
            })
            .reduce_with(union)
    };
    let side = |span: f64, most: usize| {
        ((span * focal / f64::from(CUT_STEP_PX)).ceil() as usize + 1).clamp(2, most)
    };
    // A box's larger side, in x/z or y/z.
    let span = |b: [f64; 4]| (b[1] - b[0]).max(b[3] - b[2]);
    let n = side(span(extent), COARSE_SAMPLES);
    let step = span(extent) / (n - 1) as f64;
    // The picture's centre and corners, where they lie in the extent.
    let seeds: Vec<[f64; 4]> = picture_landmarks(lens)
        .filter_map(|d| {
            let local = rotation.transpose() * d;
            let (x, y) = (local.x / local.z, local.y / local.z);
            (local.z > 0.0 && (x0..=x1).contains(&x) && (y0..=y1).contains(&y))
                .then_some([x, x, y, y])
        })
        .collect();
    let mut coarse = sampled(extent, n).into_iter().chain(seeds).reduce(union)?;
    let within = |b: [f64; 4], pad: f64| {
        [
            (b[0] - pad).max(x0),
            (b[1] + pad).min(x1),
            (b[2] - pad).max(y0),
            (b[3] + pad).min(y1),
        ]
    };
    let mut fine_box = within(coarse, step);
    let mut fine = side(span(fine_box), FINE_SAMPLES);
    // Where what landed is a small part of the box the fine look would sample (a picture much
    // narrower than a coarse step: a narrow lens seen through a face), looks in between narrow
    // the box first, each at most COARSE_SAMPLES a side, so the fine look's samples fall on the
    // picture (a 0.02-degree lens took a million samples a tile, a second a layout).
    let small = |a: [f64; 4], b: [f64; 4]| {
        4.0 * (a[1] - a[0]) < b[1] - b[0] && 4.0 * (a[3] - a[2]) < b[3] - b[2]
    };
    while fine > COARSE_SAMPLES && small(coarse, fine_box) {
        let between = sampled(fine_box, COARSE_SAMPLES).map_or(coarse, |f| union(f, coarse));
        let step = span(fine_box) / (COARSE_SAMPLES - 1) as f64;
        let narrowed = within(between, step);
        if span(narrowed) >= span(fine_box) {
            break;
        }
        (coarse, fine_box) = (between, narrowed);
        fine = side(span(fine_box), FINE_SAMPLES);
    }
    let found = sampled(fine_box, fine).map_or(coarse, |f| union(f, coarse));
    let fine_step = span(fine_box) / (fine - 1) as f64;
    Some(within(found, fine_step + f64::from(CUT_PAD_PX) / focal))
}

/// The most samples a side of a tile's first look at its footprint.
const COARSE_SAMPLES: usize = 129;
/// The most samples a side of its second look, within what the first found.
const FINE_SAMPLES: usize = 1025;

/// The tiles of a face split `n` x `n`, each `[u0, u1, v0, v1]`.
fn tiles(n: usize) -> Vec<[f64; 4]> {
    let edge = |i: usize| -1.0 + 2.0 * i as f64 / n as f64;
    (0..n)
        .flat_map(|j| (0..n).map(move |i| [edge(i), edge(i + 1), edge(j), edge(j + 1)]))
        .collect()
}

/// How each face may be split into tiles (module docs): whole, or 2 x 2.
const SPLITS: [usize; 2] = [1, 2];

/// The detection views of `lens` (module docs), `scale` view pixels to the picture's, for
/// markers of up to `cells` cells across (their data cells and black border): each face's levels,
/// finest first.
pub fn detection_views(lens: &Lens, scale: f64, cells: usize) -> Result<Vec<DetectionView>> {
    let largest_margin = MAX_MARGIN_DEG.to_radians();
    // The faces that see the picture, each with its scale and its pyramid so far.
    let mut pyramids: Vec<Pyramid> = cube_faces()
        .into_iter()
        .filter_map(|face| {
            let whole = [-1.0, 1.0, -1.0, 1.0];
            let focal = tile_scale(lens, face, whole, face.z_axis)? * scale;
            Some(Pyramid {
                face,
                focal,
                first_margin: std::f64::consts::FRAC_1_SQRT_2 * CELL_PX * cells as f64 / focal,
                views: Vec::new(),
                done: false,
            })
        })
        .collect();
    for level in 0u32..31 {
        let shrink = f64::from(1u32 << level);
        // Each unfinished face's level, padded for its margin; the last by its own bounds: the
        // level whose successor's margin would pass the largest, or whose successor's face
        // would be under the smallest side, padded for the largest margin.
        let mut made = Vec::new();
        for (index, pyramid) in pyramids.iter().enumerate().filter(|(_, p)| !p.done) {
            let doubled = pyramid.first_margin * shrink;
            let t = padding_for_margin(doubled.min(largest_margin)).unwrap_or(1.0);
            let last = 2.0 * doubled > largest_margin
                || t * pyramid.focal / shrink < f64::from(MIN_VIEW_SIDE);
            let margin = if last { largest_margin } else { doubled };
            let views = level_views(lens, pyramid, scale, level, margin, last)?;
            made.push((index, last, views));
        }
        // The last level of every face, too, where the successor's views, cut to the picture,
        // would all be under the smallest side: a narrow lens's picture is a small part of a
        // face, and the face's size alone would make levels of ever tinier views.
        let side = |v: &DetectionView| v.view.width().max(v.view.height());
        let tiny = made
            .iter()
            .filter(|(_, last, _)| !last)
            .flat_map(|(_, _, views)| views)
            .all(|v| side(v) < 2 * MIN_VIEW_SIDE);
        for (index, last, views) in made {
            let pyramid = &mut pyramids[index];
            let views = if tiny && !last {
                level_views(lens, pyramid, scale, level, largest_margin, true)?
            } else {
                views
            };
            pyramid.views.extend(views);
            pyramid.done = last || tiny;
        }
        if pyramids.iter().all(|p| p.done) {
            break;
        }
    }
    Ok(pyramids.into_iter().flat_map(|p| p.views).collect())
}

/// One face's pyramid of levels, as [`detection_views`] makes it.
struct Pyramid {
    face: DMat3,
    /// The lens's scale at the face (pixels a radian, times the views' `scale`).
    focal: f64,
    /// Level 0's margin, radians (module docs).
    first_margin: f64,
    /// Its views so far, finest first.
    views: Vec<DetectionView>,
    /// Whether its last level is made.
    done: bool,
}

/// The views of `pyramid`'s face on `level`, padded for `margin`: whole or split into tiles,
/// whichever has fewer pixels.
fn level_views(
    lens: &Lens,
    pyramid: &Pyramid,
    scale: f64,
    level: u32,
    margin: f64,
    last: bool,
) -> Result<Vec<DetectionView>> {
    let face = pyramid.face;
    let shrink = f64::from(1u32 << level);
    let mut best: Option<(u64, Vec<DetectionView>)> = None;
    for split in SPLITS {
        let mut made = Vec::new();
        for owned in tiles(split) {
            let axis = tile_rotation(face, owned).z_axis;
            let Some(tile_focal) = tile_scale(lens, face, owned, axis) else {
                continue;
            };
            let tile_focal = tile_focal * scale / shrink;
            if let Some(view) = tile_view(lens, face, owned, tile_focal, margin)? {
                made.push(DetectionView {
                    axis: view.rotation.z_axis,
                    view,
                    face,
                    owned,
                    level,
                    margin,
                    last_level: last,
                });
            }
        }
        let pixels: u64 = made
            .iter()
            .map(|v| u64::from(v.view.width()) * u64::from(v.view.height()))
            .sum();
        if best.as_ref().is_none_or(|(p, _)| pixels < *p) {
            best = Some((pixels, made));
        }
    }
    Ok(best.map(|(_, made)| made).unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lens::FovAxis;

    /// `n` directions spread evenly over the sphere (a Fibonacci spiral).
    fn spiral(n: usize) -> impl Iterator<Item = DVec3> {
        (0..n).map(move |i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let phi = i as f64 * 2.399_963_229_728_653;
            let s = (1.0 - z * z).sqrt();
            DVec3::new(s * phi.cos(), s * phi.sin(), z)
        })
    }

    /// The points of the cap of angular radius `radius` about `d`: its centre and 16 on its rim.
    fn cap(d: DVec3, radius: f64) -> Vec<DVec3> {
        let frame = crate::view::facing_rotation(d, DVec3::X).unwrap();
        let mut points = vec![d];
        for i in 0..16 {
            let a = f64::from(i) / 16.0 * std::f64::consts::TAU;
            let local = DVec3::new(radius.sin() * a.cos(), radius.sin() * a.sin(), radius.cos());
            points.push(frame * local);
        }
        points
    }

    #[test]
    fn cube_faces_are_rotations_onto_their_axes() {
        let faces = cube_faces();
        for face in faces {
            assert!((face.determinant() - 1.0).abs() < 1e-12);
            assert!((face.transpose() * face - DMat3::IDENTITY).abs_diff_eq(DMat3::ZERO, 1e-12));
        }
        let axes: Vec<DVec3> = faces.iter().map(|f| f.z_axis).collect();
        for axis in [
            DVec3::X,
            DVec3::Y,
            DVec3::Z,
            -DVec3::X,
            -DVec3::Y,
            -DVec3::Z,
        ] {
            assert_eq!(axes.iter().filter(|&&a| a == axis).count(), 1, "{axis}");
        }
    }

    #[test]
    fn a_padded_face_holds_every_direction_it_owns_its_margin_inside() {
        let faces = cube_faces();
        for margin_deg in [1.0f64, 5.0, 12.0, 20.0, 30.0] {
            let margin = margin_deg.to_radians();
            let t = padding_for_margin(margin).unwrap();
            // The angle of a face-frame direction inside the frustum |x/z|, |y/z| ≤ t.
            let n = DVec2::new(1.0, -t).normalize();
            let depth = |l: DVec3| {
                [l.x, -l.x, l.y, -l.y]
                    .map(|u| -(n.x * u + n.y * l.z).asin())
                    .into_iter()
                    .fold(f64::INFINITY, f64::min)
            };
            let mut worst = f64::INFINITY;
            for d in spiral(20_000) {
                let own = faces
                    .iter()
                    .max_by(|a, b| a.z_axis.dot(d).total_cmp(&b.z_axis.dot(d)))
                    .unwrap();
                worst = worst.min(depth(own.transpose() * d));
            }
            assert!(
                worst >= margin - 1e-12,
                "{margin_deg}°: {}°",
                worst.to_degrees()
            );
            // Tight: the cube's corner lies exactly the margin inside.
            let corner = depth(DVec3::ONE.normalize());
            assert!(
                (corner - margin).abs() < 1e-9,
                "{margin_deg}°: corner {corner}"
            );
            assert!(worst < margin + 0.5f64.to_radians());
        }
        assert!(padding_for_margin(36f64.to_radians()).is_none());
    }

    /// The lenses the layout is checked on: 90° rectilinear, 200° fisheye (square frames), 280°
    /// fisheye on a 4K frame that crops its circle.
    fn lenses() -> Vec<Lens> {
        let lens = |k, fov, w, h| {
            Lens::Universal(UniversalLens::from_fov(k, fov, FovAxis::Horizontal, w, h).unwrap())
        };
        vec![
            lens(1.0, 90.0, 1000, 1000),
            lens(0.0, 200.0, 1000, 1000),
            lens(0.0, 280.0, 3840, 2160),
        ]
    }

    #[test]
    fn every_marker_on_the_picture_lies_wholly_in_a_view_of_each_level() {
        let faces = cube_faces();
        for lens in lenses() {
            let views = detection_views(&lens, 1.0, 7).unwrap();
            let mut checked = 0;
            for d in spiral(6000) {
                let own = faces
                    .iter()
                    .max_by(|a, b| a.z_axis.dot(d).total_cmp(&b.z_axis.dot(d)))
                    .unwrap()
                    .z_axis;
                let face = faces.iter().find(|f| f.z_axis == own).unwrap();
                let local = face.transpose() * d;
                let (u, v) = (local.x / local.z, local.y / local.z);
                let mut levels: Vec<u32> = views
                    .iter()
                    .filter(|w| w.face.z_axis == own)
                    .map(|w| w.level)
                    .collect();
                levels.dedup();
                for level in levels {
                    let owner = views.iter().find(|w| {
                        let [u0, u1, v0, v1] = w.owned;
                        w.face.z_axis == own
                            && w.level == level
                            && (u0..=u1).contains(&u)
                            && (v0..=v1).contains(&v)
                    });
                    let points = cap(
                        d,
                        views
                            .iter()
                            .find(|w| w.level == level && w.face.z_axis == own)
                            .unwrap()
                            .margin,
                    );
                    if !points.iter().all(|&p| on_picture(&lens, p)) {
                        continue;
                    }
                    let view = owner.unwrap_or_else(|| {
                        panic!("{}: level {level}: no view owns {d}", lens.describe())
                    });
                    assert_eq!(view.angle_to_tile(d), 0.0);
                    checked += 1;
                    let held = points.iter().all(|&p| {
                        let local = view.view.rotation.transpose() * p;
                        local.z > 0.0 && view.view.pixel_of_view_ray(local).is_some()
                    });
                    assert!(
                        held,
                        "{}: level {level}: a cap of {:.2}° about {d} is not in its face's view",
                        lens.describe(),
                        view.margin.to_degrees()
                    );
                }
            }
            let levels = views.iter().map(|v| v.level).max().unwrap() + 1;
            assert!(levels >= 2, "{}: {levels} levels", lens.describe());
            assert!(checked > 1000, "{}: {checked}", lens.describe());
        }
    }

    #[test]
    fn the_angle_to_a_tile_is_zero_inside_and_the_arc_distance_outside() {
        let lens = &lenses()[2];
        let views = detection_views(lens, 1.0, 7).unwrap();
        for view in views.iter().take(12) {
            let face = view.face;
            let [u0, u1, v0, v1] = view.owned;
            let at = |u: f64, v: f64| (face * DVec3::new(u, v, 1.0)).normalize();
            let centre = at(0.5 * (u0 + u1), 0.5 * (v0 + v1));
            assert_eq!(view.angle_to_tile(centre), 0.0);
            // Past the middle of the u1 edge by a small angle, along the edge's normal.
            let edge = at(u1, 0.5 * (v0 + v1));
            let out = (face * DVec3::new(1.0, 0.0, -u1)).normalize();
            for angle in [0.001f64, 0.01, 0.05] {
                let d = (edge * angle.cos() + out * angle.sin()).normalize();
                let got = view.angle_to_tile(d);
                assert!((got - angle).abs() < 1e-9, "{got} against {angle}");
            }
            // Beyond a corner: the distance to the corner.
            let corner = at(u1, v1);
            let away = (corner - centre).normalize();
            let d = (corner + away * 0.02).normalize();
            assert!((view.angle_to_tile(d) - d.angle_between(corner)).abs() < 1e-9);
        }
    }

    #[test]
    fn a_narrow_lens_keeps_its_resolution_on_level_zero() {
        // 30° across 4K: 7,165 pixels a radian, a face of which would be some 16,000 across.
        let lens = Lens::Universal(
            UniversalLens::from_fov(1.0, 30.0, FovAxis::Horizontal, 3840, 2160).unwrap(),
        );
        let views = detection_views(&lens, 1.0, 7).unwrap();
        let Lens::Universal(universal) = &lens else {
            unreachable!()
        };
        let finest = views.iter().filter(|v| v.level == 0);
        let mut pixels = 0.0;
        for view in finest {
            let Projection::Universal(projection) = view.view.projection else {
                unreachable!()
            };
            assert!(
                projection.focal_px >= 0.99 * universal.focal_px,
                "{} against {}",
                projection.focal_px,
                universal.focal_px
            );
            pixels += f64::from(view.view.width()) * f64::from(view.view.height());
        }
        // About the picture itself, its margin beside.
        assert!(pixels < 1.6 * 3840.0 * 2160.0, "{pixels}");
        // A picture narrower than the tiles' sampling grid still has its views.
        let telephoto = Lens::Universal(
            UniversalLens::from_fov(1.0, 1.0, FovAxis::Horizontal, 1920, 1080).unwrap(),
        );
        let views = detection_views(&telephoto, 1.0, 7).unwrap();
        assert!(views.iter().any(|v| v.level == 0), "{} views", views.len());
    }

    #[test]
    fn a_narrow_lens_ends_its_pyramid_where_its_cut_views_get_small() {
        // 0.02° over 356 x 672 pixels (a lens the fuzzer found): its faces are a million pixels
        // a radian, so their size alone made 14 levels, down to views of 23 x 23; its picture
        // is a speck in a coarse step, so each tile's fine look took a million samples.
        let speck = Lens::Universal(
            UniversalLens::from_fov(0.0, 0.02, FovAxis::Horizontal, 356, 672).unwrap(),
        );
        let views = detection_views(&speck, 1.0, 6).unwrap();
        let levels = views.iter().map(|v| v.level).max().unwrap() + 1;
        assert!(levels <= 5, "{levels} levels");
        // Level 0 is the picture, cut to its pixels and the padding.
        let pad = 4 * CUT_PAD_PX;
        for v in views.iter().filter(|v| v.level == 0) {
            assert!(
                v.view.width() <= 356 + pad && v.view.height() <= 672 + pad,
                "{}x{}",
                v.view.width(),
                v.view.height()
            );
        }
        // Every level but the last has a view its successor halves to the smallest side or more.
        let telephoto = |fov, w, h| {
            Lens::Universal(UniversalLens::from_fov(1.0, fov, FovAxis::Horizontal, w, h).unwrap())
        };
        let mut all = lenses();
        all.extend([
            speck,
            telephoto(5.0, 1920, 1080),
            telephoto(30.0, 3840, 2160),
        ]);
        for lens in all {
            let views = detection_views(&lens, 1.0, 7).unwrap();
            let coarsest = views.iter().map(|v| v.level).max().unwrap();
            for level in 0..coarsest {
                assert!(
                    views.iter().any(|v| v.level == level
                        && !v.last_level
                        && v.view.width().max(v.view.height()) >= 2 * MIN_VIEW_SIDE),
                    "{}: level {level} of {coarsest}",
                    lens.describe()
                );
            }
        }
    }

    #[test]
    fn every_face_has_a_last_level_even_when_its_size_ends_the_pyramid() {
        // A small picture: its faces reach the smallest side before the largest margin.
        let small = Lens::Universal(
            UniversalLens::from_fov(0.0, 180.0, FovAxis::Horizontal, 320, 240).unwrap(),
        );
        for lens in [small, lenses()[2].clone()] {
            let views = detection_views(&lens, 1.0, 7).unwrap();
            for face in cube_faces() {
                let of_face: Vec<&DetectionView> =
                    views.iter().filter(|v| v.face == face).collect();
                let Some(coarsest) = of_face.iter().map(|v| v.level).max() else {
                    continue;
                };
                for v in &of_face {
                    assert_eq!(v.last_level, v.level == coarsest, "{}", lens.describe());
                }
            }
        }
    }

    #[test]
    fn a_whole_face_extent_is_its_padding() {
        for margin_deg in [2.0f64, 10.0, 20.0] {
            let margin = margin_deg.to_radians();
            let t = padding_for_margin(margin).unwrap();
            for face in cube_faces() {
                let owned = [-1.0, 1.0, -1.0, 1.0];
                let rotation = tile_rotation(face, owned);
                assert!((rotation.z_axis - face.z_axis).length() < 1e-12);
                let extent = tile_extent(face, owned, rotation, margin).unwrap();
                for (e, want) in extent.iter().zip([-t, t, -t, t]) {
                    assert!(
                        (e - want).abs() <= EXTENT_SLACK + 1e-9,
                        "{margin_deg}°: {e} against {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_views_cost_a_few_pictures_not_dozens() {
        // Pixels of all views against the picture's (measured 1.36, 4.45 and 2.33), with the
        // old layout's figures beside: 38 views of 94 Mpx (11.3 pictures) for the 4K 280°
        // fisheye, 37 Mpx for the 1 Mpx rectilinear lens, 13.5 for the 200° fisheye.
        for (lens, most) in lenses().into_iter().zip([2.0, 5.0, 2.7]) {
            let views = detection_views(&lens, 1.0, 7).unwrap();
            let pixels: f64 = views
                .iter()
                .map(|v| f64::from(v.view.width()) * f64::from(v.view.height()))
                .sum();
            let picture = f64::from(lens.width()) * f64::from(lens.height());
            let ratio = pixels / picture;
            eprintln!(
                "{}: {} views, {ratio:.2} pictures",
                lens.describe(),
                views.len()
            );
            assert!(ratio <= most, "{}: {ratio:.2} pictures", lens.describe());
        }
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Sub-pixel marker corners in the original picture, from the paper's geometry: a straight edge
//! of the marker is a great circle on the visual sphere whatever the lens, so each edge is fitted
//! as a plane through the centre of projection to edge points found in the picture, and each
//! corner is the intersection of its two edges' planes.
//!
//! For each edge A→B (rays a, b), at N points r(t) = slerp(a, b, t), t ∈ [0.12, 0.88] (clear of the
//! corners, where the other edge bends the profile; about every 2 pixels of its image, at most
//! 64), the picture is sampled (bilinear) along the normal of the edge's image p(t) = project(r(t))
//! (its tangent from the neighbouring points' images), in quarter pixels; the edge point is the
//! centroid of the profile's rise (dark inside to light outside) within 1.5 pixels of its steepest
//! step (a pixel's interpolated ramp either side, whole: exact for a sharp edge on any grid), that step searched within ±w pixels (the profile reaching 1.5 pixels further, so the
//! centroid is never cut), unprojected to ray e_j with weight g_j (the step). The plane's normal n is the
//! eigenvector of Σ g_j e_j e_jᵀ with the smallest eigenvalue (inverse iteration from a × b); edge
//! points more than 3 robust deviations off the plane are dropped and the plane refitted. Corner
//! A = ±(n_DA × n_AB), the sign that keeps it near the old A. Two rounds, w from 4 pixels (a
//! quarter cell for cells over 16 pixels: their corners come from views at a few pixels a cell)
//! but never past 0.45 of a cell (the one-cell black border or white margin), then half that
//! (at least 0.75 pixels).

use glam::{DMat3, DVec2, DVec3};

use crate::lens::Lens;

/// A grey picture, row-major: grey levels (an 8-bit picture's luminance) or values in [0, 1].
#[derive(Clone, Debug)]
pub struct GreyPicture {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Values.
    pub values: GreyValues,
}

/// A grey picture's values.
#[derive(Clone, Debug)]
pub enum GreyValues {
    /// Grey levels 0 to 255 (read as level / 255).
    Levels(Vec<u8>),
    /// Values in [0, 1] (a 16-bit or float picture's).
    Fractions(Vec<f32>),
}

impl GreyPicture {
    /// The bilinear values, in [0, 1], at `first + k · step` for `k` in `0..count`, into `out`
    /// (cleared first); false, with `out` incomplete, when a point is off the picture (the
    /// picture is convex: the two ends are checked).
    #[must_use]
    pub fn profile(&self, first: DVec2, step: DVec2, count: usize, out: &mut Vec<f32>) -> bool {
        out.clear();
        let last = first + step * count.saturating_sub(1) as f64;
        let (w, h) = (self.width as usize, self.height as usize);
        let inside =
            |p: DVec2| p.x >= 0.0 && p.y >= 0.0 && p.x <= (w - 1) as f64 && p.y <= (h - 1) as f64;
        if count == 0 || !(inside(first) && inside(last)) {
            return false;
        }
        match &self.values {
            GreyValues::Levels(levels) => {
                sample_line(levels, w, first, step, count, out, |v| {
                    f32::from(v) * (1.0 / 255.0)
                });
            }
            GreyValues::Fractions(values) => sample_line(values, w, first, step, count, out, |v| v),
        }
        true
    }
}

/// Bilinear samples of the grid `values` (`w` wide) along a line wholly on it (the caller
/// checked), as [`GreyPicture::profile`] takes them.
fn sample_line<T: Copy>(
    values: &[T],
    w: usize,
    first: DVec2,
    step: DVec2,
    count: usize,
    out: &mut Vec<f32>,
    value: impl Fn(T) -> f32,
) {
    let h = values.len() / w;
    // In f32 (positions to 1/4096 pixel on a 16k picture), stepped.
    let (mut x, mut y) = (first.x as f32, first.y as f32);
    let (dx, dy) = (step.x as f32, step.y as f32);
    for _ in 0..count {
        // On the grid: the floor is the truncation (non-negative), clamped for the last row and
        // column (and a hair of rounding past them).
        let (x0, y0) = ((x as usize).min(w - 1), (y as usize).min(h - 1));
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let v = |i: usize| value(values[i]);
        let (top_left, top_right) = (v(y0 * w + x0), v(y0 * w + x1));
        let (bottom_left, bottom_right) = (v(y1 * w + x0), v(y1 * w + x1));
        let top = top_left + (top_right - top_left) * fx;
        let bottom = bottom_left + (bottom_right - bottom_left) * fx;
        x += dx;
        y += dy;
        out.push(top + (bottom - top) * fy);
    }
}

/// Rounds of edge search and fit.
const ROUNDS: usize = 2;
/// Profile step, pixels.
const STEP: f64 = 0.25;
/// The weakest step (of the [0, 1] range) taken as an edge.
const MIN_STEP: f32 = 0.04;
/// Half-width of the centroid around the steepest step, pixels.
const CENTROID_PX: f64 = 1.5;
/// Fewest edge points an edge is fitted to.
const MIN_POINTS: usize = 6;

/// Edge points are searched about every this many pixels along an edge's image.
const POINT_SPACING_PX: f64 = 2.0;
/// The most edge points searched along one edge.
const MAX_POINTS: usize = 64;

/// The great circle's arc from `a` to `b` (unit vectors), its angle computed once.
struct Arc {
    a: DVec3,
    b: DVec3,
    angle: f64,
    sin_angle: f64,
}

impl Arc {
    fn new(a: DVec3, b: DVec3) -> Arc {
        let angle = a.angle_between(b);
        Arc {
            a,
            b,
            angle,
            sin_angle: angle.sin(),
        }
    }

    /// The unit vector at fraction `t` of the way (slerp).
    fn at(&self, t: f64) -> DVec3 {
        if self.angle < 1e-12 {
            return self.a;
        }
        ((self.a * ((1.0 - t) * self.angle).sin() + self.b * (t * self.angle).sin())
            / self.sin_angle)
            .normalize()
    }
}

/// The unit normal of the plane through the origin nearest (weighted least squares) to `points`,
/// starting from `guess`.
fn fit_plane(points: &[(DVec3, f64)], guess: DVec3) -> Option<DVec3> {
    let mut m = DMat3::ZERO;
    for &(e, w) in points {
        m += DMat3::from_cols(e * e.x, e * e.y, e * e.z) * w;
    }
    let shift = 1e-12 * (m.x_axis.x + m.y_axis.y + m.z_axis.z);
    let m = m + DMat3::from_diagonal(DVec3::splat(shift));
    if m.determinant().abs() < 1e-300 {
        return None;
    }
    let inverse = m.inverse();
    let mut n = guess.normalize();
    for _ in 0..4 {
        n = (inverse * n).normalize_or_zero();
    }
    (n.length_squared() > 0.5).then_some(n)
}

/// Edge points of the edge from `a` to `b` in `picture`, searched ±`window` pixels, and their
/// weights; `centre_px` (the marker's centre in the picture) tells inside from outside.
fn edge_points(
    lens: &Lens,
    picture: &GreyPicture,
    a: DVec3,
    b: DVec3,
    centre_px: DVec2,
    window: f64,
) -> Vec<(DVec3, f64)> {
    let (pa, pb) = match (lens.direction_to_pixel(a), lens.direction_to_pixel(b)) {
        (Some(pa), Some(pb)) => (pa, pb),
        _ => return Vec::new(),
    };
    let count = ((pa.distance(pb) / POINT_SPACING_PX).round() as usize).clamp(8, MAX_POINTS);
    // The profile reaches CENTROID_PX + a step past the search window, so the centroid around a
    // peak at the window's end is whole (a cut one leans towards the window's centre).
    let steps = ((window + CENTROID_PX + STEP) / STEP).ceil() as i64;
    let search = (window / STEP).ceil() as i64;
    let mut points = Vec::with_capacity(count);
    let mut profile = Vec::with_capacity(2 * steps as usize + 1);
    if steps < 2 {
        return points;
    }
    // The edge's image at the points and one step beyond each end: p(t_i), i = -1 ..= count.
    let arc = Arc::new(a, b);
    let at = |i: isize| 0.12 + 0.76 * (i as f64 + 0.5) / count as f64;
    let image: Vec<Option<DVec2>> = (-1..=count as isize)
        .map(|i| lens.direction_to_pixel(arc.at(at(i))))
        .collect();
    for i in 0..count {
        let (Some(before), Some(p), Some(after)) = (image[i], image[i + 1], image[i + 2]) else {
            continue;
        };
        let tangent = (after - before).normalize_or_zero();
        let mut normal = tangent.perp();
        if normal.dot(p - centre_px) < 0.0 {
            normal = -normal;
        }
        let (first, step) = (p - normal * (steps as f64 * STEP), normal * STEP);
        if !picture.profile(first, step, 2 * steps as usize + 1, &mut profile) {
            continue;
        }
        // The rise along +normal (outward: dark border to light margin).
        let rise: Vec<f32> = (1..profile.len() - 1)
            .map(|k| 0.5 * (profile[k + 1] - profile[k - 1]))
            .collect();
        let offset_of = |k: usize| (k as i64 + 1 - steps) as f64 * STEP;
        let Some((peak, &top)) = rise
            .iter()
            .enumerate()
            .filter(|(k, _)| (k + 1).abs_diff(steps as usize) as i64 <= search)
            .max_by(|x, y| x.1.total_cmp(y.1))
        else {
            continue;
        };
        if top * 2.0 < MIN_STEP {
            continue;
        }
        let reach = (CENTROID_PX / STEP) as usize;
        let (lo, hi) = (
            peak.saturating_sub(reach),
            (peak + reach).min(rise.len() - 1),
        );
        let (mut sum, mut weight) = (0.0f64, 0.0f64);
        for (k, &g) in rise.iter().enumerate().take(hi + 1).skip(lo) {
            let g = f64::from(g.max(0.0));
            sum += g * offset_of(k);
            weight += g;
        }
        if weight <= 0.0 {
            continue;
        }
        let offset = sum / weight;
        if let Some(e) = lens.pixel_to_direction(p + normal * offset) {
            points.push((e, f64::from(top)));
        }
    }
    points
}

/// Drops points further than 3 robust deviations from the plane of normal `n`.
fn without_outliers(points: &[(DVec3, f64)], n: DVec3) -> Vec<(DVec3, f64)> {
    let mut residuals: Vec<f64> = points.iter().map(|(e, _)| e.dot(n).abs()).collect();
    residuals.sort_by(f64::total_cmp);
    let median = residuals[residuals.len() / 2];
    let limit = 3.0 * 1.4826 * median + 1e-9;
    points
        .iter()
        .filter(|(e, _)| e.dot(n).abs() <= limit)
        .copied()
        .collect()
}

/// The marker's corner rays A, B, C, D refined in `picture` (module docs); `cells` is its
/// width in cells with the border (N + 2). `None` when an edge cannot be fitted (off the
/// picture, too faint): the caller keeps the corners it had.
#[must_use]
pub fn refine_corners(
    lens: &Lens,
    picture: &GreyPicture,
    corners: [DVec3; 4],
    cells: usize,
) -> Option<[DVec3; 4]> {
    let mut corners = corners;
    for round in 0..ROUNDS {
        let pixels = corners.map(|c| lens.direction_to_pixel(c));
        let pixels: Vec<DVec2> = pixels.iter().copied().collect::<Option<Vec<_>>>()?;
        let centre_px = pixels.iter().sum::<DVec2>() / 4.0;
        let side_px = (0..4)
            .map(|i| pixels[i].distance(pixels[(i + 1) % 4]))
            .fold(f64::INFINITY, f64::min);
        let cell_px = side_px / cells as f64;
        // The first round's reach: 4 pixels, or a quarter cell for large cells (their corners
        // come from views at a few pixels a cell, a view pixel many of the picture's), never
        // past 0.45 of a cell.
        let first = (0.45 * cell_px).min((0.25 * cell_px).max(4.0));
        let window = (first / f64::from(1u32 << round)).max(0.75);
        let mut normals = [DVec3::ZERO; 4];
        for i in 0..4 {
            let (a, b) = (corners[i], corners[(i + 1) % 4]);
            let points = edge_points(lens, picture, a, b, centre_px, window);
            if points.len() < MIN_POINTS {
                return None;
            }
            let guess = a.cross(b);
            let n = fit_plane(&points, guess)?;
            let kept = without_outliers(&points, n);
            if kept.len() < MIN_POINTS {
                return None;
            }
            let n = fit_plane(&kept, n)?;
            normals[i] = if n.dot(guess) < 0.0 { -n } else { n };
        }
        let mut next = corners;
        for i in 0..4 {
            let c = normals[(i + 3) % 4].cross(normals[i]).normalize_or_zero();
            if c.length_squared() < 0.5 {
                return None;
            }
            next[i] = if c.dot(corners[i]) < 0.0 { -c } else { c };
        }
        corners = next;
    }
    Some(corners)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_fit_finds_a_great_circle() {
        let n = DVec3::new(0.2, -0.5, 0.8).normalize();
        let u = n.any_orthonormal_vector();
        let v = n.cross(u);
        let points: Vec<(DVec3, f64)> = (0..20)
            .map(|i| {
                let t = f64::from(i) * 0.1;
                (u * t.cos() + v * t.sin(), 1.0)
            })
            .collect();
        let fitted = fit_plane(&points, n + DVec3::new(0.1, 0.1, 0.0)).unwrap();
        assert!(fitted.dot(n).abs() > 1.0 - 1e-12);
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The small rectilinear view through which the detector looks at one candidate
//! ([`super::candidates`]): its axis through the candidate's centre, wide enough to hold it with
//! its light margin, at the picture's own resolution there.
//!
//! For a candidate's box (in picture pixels) the rays of its centre, corners and side midpoints
//! are taken through the lens; the view's axis is the centre's ray, its half-angle `α` the largest
//! angle `r` from the axis to the outline's rays times [`REACH`] (the marker's margin, and the
//! [`super::detect::VIEW_EDGE_PX`] its corners keep from the view's edge), at most
//! [`MAX_HALF_ANGLE_DEG`]. Its scale `f` (pixels a radian) is the picture's smaller across the box
//! (box width over the angle between its side midpoints' rays, height over the top and bottom
//! midpoints'), times the detector's view scale, so the marker keeps about its pixels; but no more
//! than [`MAX_CELL_PX`] pixels a cell (a decoder needs no more, and the corners are refined in the
//! picture itself) for the smallest marker the box can hold (its larger angular extent over √2, a
//! marker turned 45°), and no less than [`MIN_CELL_PX`] for the largest (`2r` across). The view is
//! square, `N = 2 f tan α` rounded up to a multiple of [`SIDE_STEP`] (so the decoders, built per
//! size, are few), between [`MIN_SIDE`] and [`MAX_SIDE`] (a larger marker is seen coarser: its
//! cells are large, and its corners are refined in the picture itself).

use glam::{DMat3, DVec2, DVec3};

use super::candidates::Candidate;
use crate::lens::{Lens, UniversalLens};
use crate::view::{REPROJECT_INVALID, ReprojectionMap, View};

/// The view's half-angle over the candidate's angular radius.
pub const REACH: f64 = 1.15;
/// The widest half-angle of a candidate's view, degrees.
pub const MAX_HALF_ANGLE_DEG: f64 = 70.0;
/// The fewest view pixels a cell of the marker a candidate's box holds.
pub const MIN_CELL_PX: f64 = 4.0;
/// The most view pixels a cell of the marker a candidate's box holds (a decoder needs no more; the
/// corners are refined in the picture).
pub const MAX_CELL_PX: f64 = 5.0;
/// A view's side is a multiple of this, pixels.
pub const SIDE_STEP: u32 = 16;
/// The smallest side of a candidate's view, pixels.
pub const MIN_SIDE: u32 = 48;
/// The largest side of a candidate's view, pixels.
pub const MAX_SIDE: u32 = 512;
/// Grey level of view pixels with no source.
pub const NO_SOURCE_GREY: u8 = 128;

/// The view of `candidate` (module docs) through `lens`, for markers of `cells` cells across
/// with their border, at `scale` times the picture's resolution; `None` when its centre is not
/// in the lens's domain.
#[must_use]
pub fn candidate_view(
    lens: &Lens,
    candidate: &Candidate,
    cells: usize,
    scale: f64,
) -> Option<View> {
    let (x0, y0) = (f64::from(candidate.x0) - 0.5, f64::from(candidate.y0) - 0.5);
    let (x1, y1) = (f64::from(candidate.x1) - 0.5, f64::from(candidate.y1) - 0.5);
    let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let ray = |x: f64, y: f64| {
        lens.pixel_to_direction(DVec2::new(x, y))
            .map(DVec3::normalize)
    };
    let axis = ray(xm, ym)?;
    let outline = [
        (x0, y0),
        (xm, y0),
        (x1, y0),
        (x1, ym),
        (x1, y1),
        (xm, y1),
        (x0, y1),
        (x0, ym),
    ]
    .map(|(x, y)| ray(x, y));
    let radius = outline
        .iter()
        .flatten()
        .map(|r| r.angle_between(axis))
        .fold(0.0, f64::max);
    if !(radius.is_finite() && radius > 0.0) {
        return None;
    }
    let half_angle = (REACH * radius).min(MAX_HALF_ANGLE_DEG.to_radians());
    // The picture's scale across the box, the larger of its two directions.
    let across = |a: Option<DVec3>, b: Option<DVec3>, px: f64| match (a, b) {
        (Some(a), Some(b)) if a.angle_between(b) > 0.0 => px / a.angle_between(b),
        _ => 0.0,
    };
    let (across_x, across_y) = (
        across(outline[7], outline[3], x1 - x0),
        across(outline[1], outline[5], y1 - y0),
    );
    let picture_scale = match (across_x > 0.0, across_y > 0.0) {
        (true, true) => across_x.min(across_y),
        _ => across_x.max(across_y),
    };
    // The marker's angular side: at most the box's diagonal, 2 · radius; at least its larger
    // extent over √2 (a marker turned 45° in the box).
    let (angle_x, angle_y) = (
        (x1 - x0) / across_x.max(f64::MIN_POSITIVE),
        (y1 - y0) / across_y.max(f64::MIN_POSITIVE),
    );
    let least_side = angle_x.max(angle_y).min(2.0 * radius) / std::f64::consts::SQRT_2;
    let finest = MAX_CELL_PX * cells as f64 / least_side;
    let coarsest = MIN_CELL_PX * cells as f64 / (2.0 * radius);
    let focal = (picture_scale * scale).min(finest).max(coarsest);
    let side = (2.0 * focal * half_angle.tan()).ceil().max(1.0) as u32;
    let side = side
        .div_ceil(SIDE_STEP)
        .saturating_mul(SIDE_STEP)
        .clamp(MIN_SIDE, MAX_SIDE);
    let focal = f64::from(side) / (2.0 * half_angle.tan());
    let centre = 0.5 * f64::from(side) - 0.5;
    let projection = UniversalLens::new(1.0, focal, centre, centre, side, side).ok()?;
    Some(View {
        projection: crate::view::Projection::Universal(projection),
        rotation: looking_along(axis),
    })
}

/// A rotation taking a view's rays to the lens's whose z axis is `axis` (unit): the view's x the
/// lens's x made perpendicular to it (or its y, where x is nearly along the axis).
fn looking_along(axis: DVec3) -> DMat3 {
    let reference = if axis.x.abs() < 0.9 {
        DVec3::X
    } else {
        DVec3::Y
    };
    let x = (reference - axis * reference.dot(axis)).normalize();
    let y = axis.cross(x);
    DMat3::from_cols(x, y, axis)
}

/// Nodes of [`view_map`]'s grid are this many view pixels apart.
pub const MAP_NODE_STEP: u32 = 4;
/// How near [`view_map`] is to the exact map on a 280° fisheye, from its axis to its rim, in view
/// pixels (picture pixels where a view pixel spans less than one; `tests`).
pub const MAP_TOLERANCE_PX: f64 = 0.05;

/// The map from `view`'s pixels to the picture's through `lens`: exact at the nodes of a grid
/// every [`MAP_NODE_STEP`] pixels, bilinear between them (a candidate's view spans a few degrees,
/// over which the map is nearly affine: `tests` bound the error on a 280° fisheye's rim); a pixel
/// whose cell has a node off the lens's domain or the picture is exact on its own. (Only the
/// decoder reads these pixels: a detection's corners are mapped back exactly, view pixel → ray →
/// picture pixel.)
#[must_use]
pub fn view_map(lens: &Lens, view: &View) -> ReprojectionMap {
    let (width, height) = (view.width(), view.height());
    let exact = |x: f64, y: f64| -> Option<DVec2> {
        view.input_ray(DVec2::new(x, y))
            .and_then(|ray| lens.direction_to_pixel(ray))
            .filter(|&p| p.is_finite() && lens.contains_pixel(p))
    };
    let step = MAP_NODE_STEP as usize;
    let (nodes_x, nodes_y) = (width as usize / step + 2, height as usize / step + 2);
    let nodes: Vec<Option<DVec2>> = (0..nodes_y)
        .flat_map(|j| (0..nodes_x).map(move |i| (i, j)))
        .map(|(i, j)| exact((i * step) as f64, (j * step) as f64))
        .collect();
    let (w, h) = (width as usize, height as usize);
    let mut coords = vec![[REPROJECT_INVALID; 2]; w * h];
    for j in 0..h.div_ceil(step) {
        for i in 0..w.div_ceil(step) {
            let node = |di: usize, dj: usize| nodes[(j + dj) * nodes_x + i + di];
            let (rows, columns) = (
                j * step..((j + 1) * step).min(h),
                i * step..((i + 1) * step).min(w),
            );
            if let (Some(a), Some(b), Some(c), Some(d)) =
                (node(0, 0), node(1, 0), node(0, 1), node(1, 1))
            {
                let (a, b, c, d) = (a.as_vec2(), b.as_vec2(), c.as_vec2(), d.as_vec2());
                for y in rows {
                    let fy = (y - j * step) as f32 / step as f32;
                    let (left, right) = (a + (c - a) * fy, b + (d - b) * fy);
                    let along = (right - left) / step as f32;
                    for (k, x) in columns.clone().enumerate() {
                        let p = left + along * k as f32;
                        coords[y * w + x] = [p.x, p.y];
                    }
                }
            } else {
                for y in rows {
                    for x in columns.clone() {
                        if let Some(p) = exact(x as f64, y as f64) {
                            coords[y * w + x] = [p.x as f32, p.y as f32];
                        }
                    }
                }
            }
        }
    }
    ReprojectionMap::new((width, height), (lens.width(), lens.height()), coords)
}

/// The grey picture `luma` (`width` x `height`) sampled (bilinear) through `map`: its view's
/// grey picture, [`NO_SOURCE_GREY`] where the map has no source.
#[must_use]
pub fn sample_grey(map: &ReprojectionMap, luma: &[u8], width: u32, height: u32) -> Vec<u8> {
    let (w, h) = (width as usize, height as usize);
    let (max_x, max_y) = ((w - 1) as f32, (h - 1) as f32);
    map.coords
        .iter()
        .map(|&[x, y]| {
            // (An invalid entry, REPROJECT_INVALID, is negative: off the picture too.)
            if !((0.0..=max_x).contains(&x) && (0.0..=max_y).contains(&y)) {
                return NO_SOURCE_GREY;
            }
            let (x0, y0) = (x as usize, y as usize);
            let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            let v = |x: usize, y: usize| f32::from(luma[y * w + x]);
            let top = v(x0, y0) + (v(x1, y0) - v(x0, y0)) * fx;
            let bottom = v(x0, y1) + (v(x1, y1) - v(x0, y1)) * fx;
            (top + (bottom - top) * fy + 0.5) as u8
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lens::FovAxis;

    #[test]
    fn a_candidate_view_looks_at_its_box_and_holds_it() {
        let lens = Lens::Universal(
            UniversalLens::from_fov(0.0, 280.0, FovAxis::Horizontal, 3840, 2160).unwrap(),
        );
        let candidate = Candidate {
            x0: 100,
            y0: 1000,
            x1: 160,
            y1: 1100,
            dark_px: 3000,
            hole_px: 600,
        };
        let view = candidate_view(&lens, &candidate, 7, 1.0).unwrap();
        assert_eq!(view.width(), view.height());
        assert!(
            view.width().is_multiple_of(SIDE_STEP) && (MIN_SIDE..=MAX_SIDE).contains(&view.width())
        );
        // The box's centre is at the view's centre, its corners inside the view.
        let centre = lens
            .pixel_to_direction(DVec2::new(129.5, 1049.5))
            .unwrap()
            .normalize();
        let at = view
            .pixel_of_view_ray(view.rotation.transpose() * centre)
            .unwrap();
        let middle = 0.5 * f64::from(view.width()) - 0.5;
        assert!(at.distance(DVec2::splat(middle)) < 1e-6, "{at}");
        for (x, y) in [
            (99.5, 999.5),
            (159.5, 999.5),
            (159.5, 1099.5),
            (99.5, 1099.5),
        ] {
            let ray = lens.pixel_to_direction(DVec2::new(x, y)).unwrap();
            let p = view
                .pixel_of_view_ray(view.rotation.transpose() * ray)
                .unwrap();
            let side = f64::from(view.width());
            assert!(
                p.x > 2.0 && p.y > 2.0 && p.x < side - 3.0 && p.y < side - 3.0,
                "{p}"
            );
        }
        // A right-handed rotation.
        assert!((view.rotation.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_view_map_is_near_the_exact_map_at_a_280_degree_rim() {
        let lens = Lens::Universal(
            UniversalLens::from_fov(0.0, 280.0, FovAxis::Horizontal, 3840, 2160).unwrap(),
        );
        // Boxes from the centre to the frame's edge (138° off the axis), small and large.
        let mut worst = 0.0f64;
        for (x0, y0, side) in [
            (1900, 1060, 80),
            (60, 1000, 120),
            (4, 900, 300),
            (3000, 200, 200),
        ] {
            let candidate = Candidate {
                x0,
                y0,
                x1: x0 + side,
                y1: y0 + side,
                dark_px: side * side / 2,
                hole_px: side * side / 4,
            };
            let view = candidate_view(&lens, &candidate, 7, 1.0).unwrap();
            let map = view_map(&lens, &view);
            for y in 0..view.height() {
                for x in 0..view.width() {
                    let exact_at = |x: f64, y: f64| {
                        view.input_ray(DVec2::new(x, y))
                            .and_then(|r| lens.direction_to_pixel(r))
                            .filter(|p| lens.contains_pixel(*p))
                    };
                    let (x, y) = (f64::from(x), f64::from(y));
                    let exact = exact_at(x, y);
                    let [mx, my] = map.coords[(y as u32 * view.width() + x as u32) as usize];
                    match exact {
                        Some(p) if mx > REPROJECT_INVALID * 0.5 => {
                            // In view pixels: over the picture pixels a view pixel spans there.
                            let span = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)]
                                .iter()
                                .filter_map(|(dx, dy)| exact_at(x + dx, y + dy))
                                .map(|q| q.distance(p))
                                .fold(0.0, f64::max);
                            let error = p.distance(DVec2::new(f64::from(mx), f64::from(my)));
                            worst = worst.max(error / span.max(1.0));
                        }
                        // Invalid in one and not the other only within a pixel of the domain's
                        // edge (the interpolated cell's corners are all inside it).
                        Some(p) => assert!(
                            !lens.contains_pixel(p + DVec2::ONE)
                                || !lens.contains_pixel(p - DVec2::ONE),
                            "{p}"
                        ),
                        None => assert!(
                            mx <= REPROJECT_INVALID * 0.5
                                || !lens.contains_pixel(DVec2::new(f64::from(mx), f64::from(my))),
                            "({x}, {y}): {mx}, {my}"
                        ),
                    }
                }
            }
        }
        eprintln!("candidate views' maps within {worst:.4} view pixels of the exact map");
        assert!(worst < MAP_TOLERANCE_PX, "{worst}");
    }
}

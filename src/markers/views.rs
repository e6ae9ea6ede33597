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
//! radius of a facing square of `cells` cells of [`CELL_PX`] pixels at the lens's smallest face
//! scale `f` (pixels a radian). The last level is padded for [`MAX_MARGIN_DEG`] (markers up to
//! twice that across are held whole): the first whose successor's margin would pass it, or whose
//! successor's faces would be under [`MIN_VIEW_SIDE`] pixels.
//!
//! Each face's scale is the lens's own at the face's axis (the smaller singular value of its
//! projection's Jacobian there, so a marker keeps about the pixels it has in the picture, times
//! `scale`); where the axis is off the picture (the back face of a lens past 180°), the scale at the
//! face's sampled direction nearest its axis that is on the picture, times that direction's cosine
//! to the axis (a pinhole view's scale grows as `1/cos` off its axis). A face is kept when a
//! direction it owns lands on the picture, and cut to the bounding box of its pixels whose rays
//! land on the picture (sampled every [`CUT_STEP_PX`] pixels, widened by [`CUT_PAD_PX`]): the
//! rest is off the picture and holds no marker wholly on it. A face is at most
//! [`MAX_VIEW_SIDE`] pixels a side (a larger one is made coarser).
//!
//! Through a 280° fisheye on a 4K frame (3840 x 2160) the old layout (90° views on rings 35°
//! apart, every direction 12° inside one) took 38 views of 94 Mpx, 11 times the picture; this one
//! takes some 17 Mpx (`benches/detect_vs_opencv.py` prints the figure). The lens's domain is the
//! picture: a circular fisheye in a frame, or a frame cropping the circle, both work.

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
/// The smallest side of a face, pixels: no coarser level is made.
pub const MIN_VIEW_SIDE: u32 = 64;
/// The pixel step at which a face's footprint on the picture is sampled.
pub const CUT_STEP_PX: u32 = 4;
/// How far a face's cut reaches past its sampled footprint, pixels.
pub const CUT_PAD_PX: u32 = 2 * CUT_STEP_PX;

/// One view of a layout: the view (its rotation takes its rays to the lens's), its face's axis
/// and its level.
#[derive(Clone, Debug)]
pub struct DetectionView {
    /// The rectilinear view (cut: its principal point need not be its centre).
    pub view: View,
    /// Its face's axis in the lens's frame (unit).
    pub axis: DVec3,
    /// Its level: its scale is `2^-level` of the lens's.
    pub level: u32,
    /// The margin its level is padded for, radians (module docs).
    pub margin: f64,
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

/// A face's scale at the lens's own (module docs): at its axis, or at its sampled direction
/// nearest the axis that is on the picture, times that direction's cosine to the axis; `None`
/// when no direction the face owns is on the picture.
fn face_scale(lens: &Lens, face: DMat3) -> Option<f64> {
    const N: i32 = 32;
    let mut nearest: Option<(f64, DVec3)> = None;
    for j in 0..=N {
        for i in 0..=N {
            // Directions the face owns: |x|, |y| ≤ z, a hair inside.
            let u = 0.999 * (2.0 * f64::from(i) / f64::from(N) - 1.0);
            let v = 0.999 * (2.0 * f64::from(j) / f64::from(N) - 1.0);
            let local = DVec3::new(u, v, 1.0).normalize();
            let d = face * local;
            if on_picture(lens, d) && nearest.is_none_or(|(c, _)| local.z > c) {
                nearest = Some((local.z, d));
            }
        }
    }
    let (cosine, d) = nearest?;
    Some(scale_at(lens, d)? * cosine)
}

/// The pixel box `[x0, x1) x [y0, y1)` of a `side` x `side` face view whose rays land on the
/// picture, widened by [`CUT_PAD_PX`] and kept inside the face; `None` when none does.
fn footprint(lens: &Lens, view: &View, side: u32) -> Option<[u32; 4]> {
    let samples: Vec<u32> = (0..side)
        .step_by(CUT_STEP_PX as usize)
        .chain(std::iter::once(side - 1))
        .collect();
    let rows: Vec<Option<(u32, u32, u32)>> = samples
        .par_iter()
        .map(|&y| {
            let mut span: Option<(u32, u32)> = None;
            for &x in &samples {
                let ray = view.input_ray(DVec2::new(f64::from(x), f64::from(y)));
                if ray.is_some_and(|r| on_picture(lens, r)) {
                    span = Some(span.map_or((x, x), |(a, b)| (a.min(x), b.max(x))));
                }
            }
            span.map(|(a, b)| (y, a, b))
        })
        .collect();
    let mut cut: Option<[u32; 4]> = None;
    for (y, a, b) in rows.into_iter().flatten() {
        cut = Some(cut.map_or([a, y, b, y], |[x0, y0, x1, y1]| {
            [x0.min(a), y0.min(y), x1.max(b), y1.max(y)]
        }));
    }
    let [x0, y0, x1, y1] = cut?;
    Some([
        x0.saturating_sub(CUT_PAD_PX),
        y0.saturating_sub(CUT_PAD_PX),
        (x1 + CUT_PAD_PX + 1).min(side),
        (y1 + CUT_PAD_PX + 1).min(side),
    ])
}

/// The detection views of `lens` (module docs), `scale` view pixels to the picture's, for
/// markers of up to `cells` cells across (their data cells and black border): each face's levels,
/// finest first.
pub fn detection_views(lens: &Lens, scale: f64, cells: usize) -> Result<Vec<DetectionView>> {
    let largest_margin = MAX_MARGIN_DEG.to_radians();
    let mut views = Vec::new();
    for face in cube_faces() {
        let Some(focal) = face_scale(lens, face).map(|f| f * scale) else {
            continue;
        };
        let first_margin = std::f64::consts::FRAC_1_SQRT_2 * CELL_PX * cells as f64 / focal;
        for level in 0u32..31 {
            let shrink = f64::from(1u32 << level);
            // The last level: the one whose successor's margin would pass the largest, or whose
            // successor's face would be under the smallest side.
            let doubled = first_margin * shrink;
            let mut last = 2.0 * doubled > largest_margin;
            let margin = if last { largest_margin } else { doubled };
            let t = padding_for_margin(margin).unwrap_or(1.0);
            let side = ((2.0 * t * focal / shrink).ceil() as u32).clamp(1, MAX_VIEW_SIDE);
            last |= side / 2 < MIN_VIEW_SIDE;
            let focal = f64::from(side) / (2.0 * t);
            let centre = (f64::from(side) - 1.0) / 2.0;
            let whole = View {
                projection: Projection::Universal(UniversalLens::new(
                    1.0, focal, centre, centre, side, side,
                )?),
                rotation: face,
            };
            if let Some([x0, y0, x1, y1]) = footprint(lens, &whole, side) {
                let view = View {
                    projection: Projection::Universal(UniversalLens::new(
                        1.0,
                        focal,
                        centre - f64::from(x0),
                        centre - f64::from(y0),
                        x1 - x0,
                        y1 - y0,
                    )?),
                    rotation: face,
                };
                views.push(DetectionView {
                    view,
                    axis: face.z_axis,
                    level,
                    margin,
                });
            }
            if last {
                break;
            }
        }
    }
    Ok(views)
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
                let levels: Vec<&DetectionView> = views.iter().filter(|v| v.axis == own).collect();
                for level in levels.iter().map(|v| v.level) {
                    let view = levels.iter().find(|v| v.level == level).unwrap();
                    let points = cap(d, view.margin);
                    if !points.iter().all(|&p| on_picture(&lens, p)) {
                        continue;
                    }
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
    fn the_views_cost_a_few_pictures_not_dozens() {
        // Pixels of all views against the picture's, with the old layout's figure beside (38
        // views of 94 Mpx for the 4K 280° fisheye, 37 Mpx for the 1 Mpx rectilinear lens).
        for (lens, most) in lenses().into_iter().zip([2.0, 7.0, 3.5]) {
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

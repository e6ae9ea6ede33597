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
//! used. The inverse (direction → pixel) starts from the best texel of a coarse grid and
//! finishes with Gauss–Newton on the interpolated map.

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
/// Finite-difference step of the inverse lookup's Jacobian, in pixels (the map is bilinear).
const INVERSE_JACOBIAN_STEP_PX: f64 = 0.25;
/// The inverse accepts a pixel whose direction misses by at most this share of a pixel's angle.
const INVERSE_ACCEPT_PIXEL_FRACTION: f64 = 0.05;

/// A lens defined by a perspective vector map.
#[derive(Clone, Debug)]
pub struct VectorMapLens {
    map: VectorMap,
    /// Valid texels of a coarse grid, for the inverse's starting point.
    coarse: Vec<(DVec2, DVec3)>,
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
        if coarse.is_empty() {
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
        Ok(VectorMapLens { map, coarse })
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
        let mut pixel = self
            .coarse
            .iter()
            .max_by(|a, b| a.1.dot(target).total_cmp(&b.1.dot(target)))?
            .0;
        let lo = DVec2::splat(-0.5);
        let hi = DVec2::new(
            f64::from(self.map.width) - 0.5,
            f64::from(self.map.height) - 0.5,
        );
        let h = INVERSE_JACOBIAN_STEP_PX;
        let mut pixel_angle = 0.0;
        for _ in 0..INVERSE_MAX_ITERATIONS {
            let here = self.pixel_to_direction(pixel)?;
            let sample = |q: DVec2| self.pixel_to_direction(q.clamp(lo, hi));
            let jx = (sample(pixel + DVec2::X * h)? - sample(pixel - DVec2::X * h)?) / (2.0 * h);
            let jy = (sample(pixel + DVec2::Y * h)? - sample(pixel - DVec2::Y * h)?) / (2.0 * h);
            pixel_angle = jx.length().min(jy.length());
            let residual = target - here;
            // Normal equations of min |J·δ − residual|².
            let (a, b, c) = (jx.dot(jx), jx.dot(jy), jy.dot(jy));
            let (rx, ry) = (jx.dot(residual), jy.dot(residual));
            let det = a * c - b * b;
            if det == 0.0 || !det.is_finite() {
                return None;
            }
            let step = DVec2::new(c * rx - b * ry, a * ry - b * rx) / det;
            let next = (pixel + step).clamp(lo, hi);
            let moved = (next - pixel).length();
            pixel = next;
            if moved < 1e-10 {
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

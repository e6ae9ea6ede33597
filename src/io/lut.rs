// SPDX-License-Identifier: MIT OR Apache-2.0
//! LUT textures for engines and post-process shaders: a lens-to-view map as texture coordinates.
//!
//! Each texel holds (u, v, 0, a) for the texel of a destination (the view, or a direction
//! texture): u = (x + ½)/W_src and v = (y + ½)/H_src of the source pixel position (x, y) in
//! OpenCV pixels, so texel centres sit at half-integers as in every graphics API; with
//! [`VOrigin::Bottom`] v = 1 − (y + ½)/H_src (OpenGL's and Nuke's ST maps, the default), with
//! [`VOrigin::Top`] v grows downward (Vulkan, Direct3D, Metal). a = 1 where the destination
//! texel has a source, 0 where not (u = v = −1 in EXR, 0 in PNG). The destination's own rows run
//! top to bottom: its first row is the top of the view. Formats: EXR RGBA f32 or f16, or 16-bit
//! PNG (u, v quantised to 1/65535).
//!
//! The inverse LUT ([`InverseLayout`]) holds, for every direction, the lens pixel its ray lands
//! on: an equirectangular texture (longitude across, −180° at the left edge; latitude down, +90°
//! at the top, [`crate::view`]) or a cube map of six square faces side by side in the order
//! +X, −X, +Y, −Y, +Z, −Z of the camera frame (OpenCV: x right, y down, z forward), each face a
//! 90° rectilinear view along its axis ([`cube_face_view`] gives each face's orientation).

use std::path::Path;

use crate::error::{Error, Result};
use crate::io::atomic::write_atomically;
use crate::lens::{FovAxis, UniversalLens};
use crate::view::{Projection, REPROJECT_INVALID, ReprojectionMap, View};

/// Which way v runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum VOrigin {
    /// v = 0 at the source's bottom edge (OpenGL, Nuke ST maps).
    #[default]
    Bottom,
    /// v = 0 at the source's top edge (Vulkan, Direct3D, Metal).
    Top,
}

/// Texel format of a LUT file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LutPrecision {
    /// EXR, 32-bit float.
    F32,
    /// EXR, 16-bit float (about 1/2048 of the texture's width near u = 1).
    F16,
    /// PNG, 16-bit unsigned (1/65535).
    U16,
}

/// The texture coordinates of map entry `i`, or `None` without a source.
fn uv(map: &ReprojectionMap, i: usize, origin: VOrigin) -> Option<[f32; 2]> {
    map.is_valid(i).then(|| {
        let [x, y] = map.coords[i];
        let u = (x + 0.5) / map.source_width as f32;
        let v = (y + 0.5) / map.source_height as f32;
        match origin {
            VOrigin::Bottom => [u, 1.0 - v],
            VOrigin::Top => [u, v],
        }
    })
}

/// Writes `map` as a LUT texture (see the module docs); the format follows `precision`
/// (`.exr` for F32 and F16, `.png` for U16: the extension must agree).
pub fn write_lut(
    path: &Path,
    map: &ReprojectionMap,
    precision: LutPrecision,
    origin: VOrigin,
    overwrite: crate::io::atomic::Overwrite,
) -> Result<()> {
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match (precision, extension.as_str()) {
        (LutPrecision::F32 | LutPrecision::F16, "exr") => {
            write_exr(path, map, precision == LutPrecision::F16, origin, overwrite)
        }
        (LutPrecision::U16, "png") => write_png16(path, map, origin, overwrite),
        _ => Err(Error::format(
            path,
            "a LUT is written as .exr (f32 or f16) or .png (16-bit)",
        )),
    }
}

/// The LUT as EXR, f16 where `half`.
fn write_exr(
    path: &Path,
    map: &ReprojectionMap,
    half: bool,
    origin: VOrigin,
    overwrite: crate::io::atomic::Overwrite,
) -> Result<()> {
    use exr::prelude::*;
    let width = map.width as usize;
    let texel = |p: Vec2<usize>| match uv(map, p.y() * width + p.x(), origin) {
        Some([u, v]) => (u, v, 0.0f32, 1.0f32),
        None => (-1.0, -1.0, 0.0, 0.0),
    };
    let size = (width, map.height as usize);
    write_atomically(path, overwrite, |writer| {
        let mut attributes = LayerAttributes::named("lut");
        attributes.software_name = Some(exr::meta::attribute::Text::from(
            format!("visphere {}", env!("CARGO_PKG_VERSION")).as_str(),
        ));
        // One image, its channels f16 or f32 (the element type is the closure's).
        macro_rules! write_image {
            ($channels:expr) => {
                crate::io::exr::writer(
                    Image::from_layer(Layer::new(
                        size,
                        attributes,
                        crate::io::exr::FAST_LOSSLESS,
                        $channels,
                    ))
                    .write(),
                    (size.0 * size.1) as u64,
                )
                .to_buffered(writer)
            };
        }
        let result = if half {
            write_image!(SpecificChannels::rgba(|p: Vec2<usize>| {
                let (r, g, b, a) = texel(p);
                (
                    f16::from_f32(r),
                    f16::from_f32(g),
                    f16::from_f32(b),
                    f16::from_f32(a),
                )
            }))
        } else {
            write_image!(SpecificChannels::rgba(texel))
        };
        result.map_err(|e| crate::error::Error::format(path, format!("writing EXR: {e}")))
    })
}

fn write_png16(
    path: &Path,
    map: &ReprojectionMap,
    origin: VOrigin,
    overwrite: crate::io::atomic::Overwrite,
) -> Result<()> {
    let quantise = |v: f32| (v.clamp(0.0, 1.0) * 65535.0).round() as u16;
    let data: Vec<u16> = (0..map.coords.len())
        .flat_map(|i| match uv(map, i, origin) {
            Some([u, v]) => [quantise(u), quantise(v), 0, u16::MAX],
            None => [0; 4],
        })
        .collect();
    let picture = image::ImageBuffer::<image::Rgba<u16>, _>::from_raw(map.width, map.height, data)
        .ok_or_else(|| Error::Internal("LUT buffer size".into()))?;
    crate::io::atomic::write_picture(path, &image::DynamicImage::ImageRgba16(picture), overwrite)
}

/// Reads a LUT texture back into source positions for a `source_width` x `source_height`
/// picture (for tests and for tools that take a LUT made elsewhere).
pub fn read_lut(
    path: &Path,
    (source_width, source_height): (u32, u32),
    origin: VOrigin,
) -> Result<ReprojectionMap> {
    super::require_file(path, "a LUT")?;
    let texels: Vec<[f32; 4]>;
    let (width, height);
    let is_png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if is_png {
        // Through visphere's picture reader: its size bound and fallible reservations (the
        // `image` crate's own reader had only its limit a buffer).
        match crate::io::picture::read_picture(path)? {
            crate::picture::Picture::Rgba16(picture) => {
                (width, height) = (picture.width, picture.height);
                texels = picture.pixels;
            }
            other => {
                return Err(Error::format(
                    path,
                    format!(
                        "{} PNG: a LUT PNG is 16-bit RGBA (as `visphere lut` writes it)",
                        match other {
                            crate::picture::Picture::Rgba8(_) => "an 8-bit",
                            _ => "a float",
                        }
                    ),
                ));
            }
        }
    } else {
        let (w, h, raw) = crate::io::exr::read_rgba_exr(path)?;
        (width, height) = (w, h);
        texels = raw.iter().map(|t| t.to_array()).collect();
    }
    let (sw, sh) = (source_width as f32, source_height as f32);
    let coords = texels
        .iter()
        .map(|t| {
            if t[3] < 0.5 {
                return [REPROJECT_INVALID; 2];
            }
            let v = match origin {
                VOrigin::Bottom => 1.0 - t[1],
                VOrigin::Top => t[1],
            };
            [t[0] * sw - 0.5, v * sh - 0.5]
        })
        .collect();
    Ok(ReprojectionMap::new(
        (width, height),
        (source_width, source_height),
        coords,
    ))
}

/// The layout of an inverse LUT: which directions its texels stand for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InverseLayout {
    /// An equirectangular texture of this size.
    Equirectangular {
        /// Width (360° of longitude).
        width: u32,
        /// Height (180° of latitude).
        height: u32,
    },
    /// Six square faces of this side, side by side (+X, −X, +Y, −Y, +Z, −Z).
    CubeMap {
        /// Each face's side in texels.
        side: u32,
    },
}

/// Cube-map faces in file order, as (name, yaw, pitch) of the 90° view along each axis.
pub const CUBE_FACES: [(&str, f64, f64); 6] = [
    ("+X", 90.0, 0.0),
    ("-X", -90.0, 0.0),
    ("+Y", 0.0, -90.0),
    ("-Y", 0.0, 90.0),
    ("+Z", 0.0, 0.0),
    ("-Z", 180.0, 0.0),
];

/// The 90° rectilinear view of cube face `face` (index into [`CUBE_FACES`]) of side `side`, as
/// yaw and pitch make it ([`crate::view`]): +X looks right, −X left, +Z forward, −Z back, each
/// with the camera's down as its down; +Y looks down with the camera's forward at its top, −Y
/// looks up with the camera's back at its top.
#[must_use]
pub fn cube_face_view(face: usize, side: u32) -> Option<View> {
    let (_, yaw, pitch) = *CUBE_FACES.get(face)?;
    let lens = UniversalLens::from_fov(1.0, 90.0, FovAxis::Horizontal, side, side).ok()?;
    Some(View::from_yaw_pitch_roll(
        Projection::Universal(lens),
        yaw,
        pitch,
        0.0,
    ))
}

/// Six face maps joined side by side into one map (6·side x side).
#[must_use]
pub fn join_cube_faces(faces: &[ReprojectionMap]) -> ReprojectionMap {
    let side = faces.first().map_or(0, |f| f.width);
    let (source_width, source_height) = faces
        .first()
        .map_or((0, 0), |f| (f.source_width, f.source_height));
    let width = side * faces.len() as u32;
    let mut coords = vec![[REPROJECT_INVALID; 2]; (width * side) as usize];
    for (k, face) in faces.iter().enumerate() {
        for y in 0..side as usize {
            for x in 0..side as usize {
                coords[y * width as usize + k * side as usize + x] =
                    face.coords[y * side as usize + x];
            }
        }
    }
    ReprojectionMap::new((width, side), (source_width, source_height), coords)
}

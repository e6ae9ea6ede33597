// SPDX-License-Identifier: MIT OR Apache-2.0
//! Reprojection maps in the conventions other tools use, written and read back.
//!
//! | format | file | per output pixel | no source |
//! |---|---|---|---|
//! | ST map (Nuke, Gyroflow) | `.exr`, RGBA f32 | R = s = (x + 0.5)/W_src, G = t = 1 − (y + 0.5)/H_src (origin bottom-left), B = 0, A = 1 | R = G = −1, A = 0 |
//! | OpenCV | `.npy`, float32 H x W x 2 | `[..., 0]` = map_x, `[..., 1]` = map_y in OpenCV pixels, for `cv2.remap(img, m[..., 0], m[..., 1], cv2.INTER_LINEAR)` | −10 (outside any picture: `BORDER_CONSTANT` fills it) |
//! | ffmpeg `remap` | `NAME_x.pgm`, `NAME_y.pgm`, 16-bit binary PGM | source pixel column and row, rounded (the filter samples the nearest pixel) | 65535 (outside: the filter fills it) |
//!
//! (x, y) is the source position in OpenCV pixels (centre of the top-left pixel at (0, 0)).

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::atomic::{Overwrite, write_atomically};
use crate::view::{REPROJECT_INVALID, ReprojectionMap};

/// OpenCV map value for a pixel with no source.
pub const OPENCV_INVALID: f32 = -10.0;
/// ffmpeg map value for a pixel with no source.
pub const FFMPEG_INVALID: u16 = u16::MAX;

/// The two file names of an ffmpeg map written as `path` (`NAME.pgm` → `NAME_x.pgm`, `NAME_y.pgm`).
#[must_use]
pub fn ffmpeg_map_paths(path: &Path) -> (PathBuf, PathBuf) {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "map".into());
    let dir = path.parent().unwrap_or(Path::new(""));
    (
        dir.join(format!("{stem}_x.pgm")),
        dir.join(format!("{stem}_y.pgm")),
    )
}

/// Writes `map` as an ST map EXR.
pub fn write_st_map(path: &Path, map: &ReprojectionMap, overwrite: Overwrite) -> Result<()> {
    use exr::prelude::*;
    let (w, h) = (map.source_width as f32, map.source_height as f32);
    let width = map.width as usize;
    write_atomically(path, overwrite, |writer| {
        let pixels = SpecificChannels::rgba(|p: Vec2<usize>| {
            let i = p.y() * width + p.x();
            if map.is_valid(i) {
                let [x, y] = map.coords[i];
                ((x + 0.5) / w, 1.0 - (y + 0.5) / h, 0.0f32, 1.0f32)
            } else {
                (-1.0, -1.0, 0.0, 0.0)
            }
        });
        let mut attributes = LayerAttributes::named("st-map");
        attributes.software_name = Some(exr::meta::attribute::Text::from(
            format!("visphere {}", env!("CARGO_PKG_VERSION")).as_str(),
        ));
        let image = Image::from_layer(Layer::new(
            (width, map.height as usize),
            attributes,
            crate::io::exr::FAST_LOSSLESS,
            pixels,
        ));
        let texels = width as u64 * map.height as u64;
        crate::io::exr::writer(image.write(), texels)
            .to_buffered(writer)
            .map_err(|e| crate::error::Error::format(path, format!("writing EXR: {e}")))
    })
}

/// Writes `map` as a NumPy `.npy` float32 array of shape (H, W, 2) for `cv2.remap`.
pub fn write_opencv_npy(path: &Path, map: &ReprojectionMap, overwrite: Overwrite) -> Result<()> {
    let mut header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}, 2), }}",
        map.height, map.width
    );
    // The magic, version, length and header together are a multiple of 64 bytes, newline last.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    write_atomically(path, overwrite, |w| {
        let io = |e| Error::io(path, e);
        w.write_all(b"\x93NUMPY\x01\x00").map_err(io)?;
        w.write_all(&(header.len() as u16).to_le_bytes())
            .map_err(io)?;
        w.write_all(header.as_bytes()).map_err(io)?;
        for (i, c) in map.coords.iter().enumerate() {
            let entry = if map.is_valid(i) {
                *c
            } else {
                [OPENCV_INVALID; 2]
            };
            w.write_all(&entry[0].to_le_bytes()).map_err(io)?;
            w.write_all(&entry[1].to_le_bytes()).map_err(io)?;
        }
        Ok(())
    })
}

/// Writes `map` as the two 16-bit PGM maps of ffmpeg's `remap` filter (see [`ffmpeg_map_paths`]).
pub fn write_ffmpeg_pgm(path: &Path, map: &ReprojectionMap, overwrite: Overwrite) -> Result<()> {
    let (xs, ys) = ffmpeg_map_paths(path);
    for (file, axis, limit) in [(&xs, 0usize, map.source_width), (&ys, 1, map.source_height)] {
        write_atomically(file, overwrite, |w| {
            let io = |e| Error::io(file, e);
            write!(w, "P5\n{} {}\n65535\n", map.width, map.height).map_err(io)?;
            for (i, c) in map.coords.iter().enumerate() {
                let value = if map.is_valid(i) {
                    c[axis].round().clamp(0.0, (limit - 1) as f32) as u16
                } else {
                    FFMPEG_INVALID
                };
                w.write_all(&value.to_be_bytes()).map_err(io)?;
            }
            Ok(())
        })?;
    }
    Ok(())
}

/// Reads an ST map EXR back into source positions for a `source_width` x `source_height` picture.
pub fn read_st_map(path: &Path, source_width: u32, source_height: u32) -> Result<ReprojectionMap> {
    super::require_file(path, "an ST map")?;
    let raw = crate::io::exr::read_rgba_exr(path)?;
    let (w, h) = (source_width as f32, source_height as f32);
    let coords = raw
        .2
        .iter()
        .map(|t| {
            if t.w > 0.5 {
                [t.x * w - 0.5, (1.0 - t.y) * h - 0.5]
            } else {
                [REPROJECT_INVALID; 2]
            }
        })
        .collect();
    Ok(ReprojectionMap::new(
        (raw.0, raw.1),
        (source_width, source_height),
        coords,
    ))
}

/// Reads an OpenCV `.npy` map (as [`write_opencv_npy`] writes it: little-endian float32 of shape
/// (H, W, 2), C order) for a `source_width` x `source_height` picture; entries below −0.5 (the
/// −10 of [`OPENCV_INVALID`], or any position left of the picture) have no source.
pub fn read_opencv_npy(
    path: &Path,
    source_width: u32,
    source_height: u32,
) -> Result<ReprojectionMap> {
    // Its header (under 64 KiB: a u16 gives its length) and two float32 a texel.
    let limit = (1 << 16) + 8 * crate::lens::MAX_LENS_PIXELS;
    let bytes = crate::io::bounded::read_bounded(path, limit, "a .npy map")?;
    let bad = |reason: &str| Error::format(path, format!("not a visphere .npy map: {reason}"));
    if bytes.len() < 10 || &bytes[..8] != b"\x93NUMPY\x01\x00" {
        return Err(bad("no NumPy 1.0 magic"));
    }
    let header_len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let header = bytes
        .get(10..10 + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| bad("truncated header"))?;
    if !header.contains("'descr': '<f4'") || !header.contains("'fortran_order': False") {
        return Err(bad("needs little-endian float32 in C order"));
    }
    let dims: Vec<usize> = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .map(|shape| {
            shape
                .split(',')
                .filter_map(|d| d.trim().parse().ok())
                .collect()
        })
        .unwrap_or_default();
    let [height, width, 2] = dims[..] else {
        return Err(bad("the shape is not (H, W, 2)"));
    };
    let data = &bytes[10 + header_len..];
    let expected = width
        .checked_mul(height)
        .and_then(|n| n.checked_mul(8))
        .ok_or_else(|| bad("the shape is too large"))?;
    if data.len() != expected {
        return Err(bad(&format!(
            "{} bytes of data for a {width}x{height} map, expected {expected}",
            data.len()
        )));
    }
    let coords = data
        .chunks_exact(8)
        .map(|c| {
            let x = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            let y = f32::from_le_bytes([c[4], c[5], c[6], c[7]]);
            if x >= -0.5 && y >= -0.5 {
                [x, y]
            } else {
                [REPROJECT_INVALID; 2]
            }
        })
        .collect();
    Ok(ReprojectionMap::new(
        (
            u32::try_from(width).map_err(|_| bad("too wide"))?,
            u32::try_from(height).map_err(|_| bad("too tall"))?,
        ),
        (source_width, source_height),
        coords,
    ))
}

/// Reads the two 16-bit PGM maps of ffmpeg's `remap` filter written as `path` (see
/// [`ffmpeg_map_paths`]) for a `source_width` x `source_height` picture: whole source pixels,
/// [`FFMPEG_INVALID`] (or any value off the picture) for no source.
pub fn read_ffmpeg_pgm(
    path: &Path,
    source_width: u32,
    source_height: u32,
) -> Result<ReprojectionMap> {
    let (xs, ys) = ffmpeg_map_paths(path);
    let (width, height, x_map) = read_pgm16(&xs)?;
    let (y_width, y_height, y_map) = read_pgm16(&ys)?;
    if (width, height) != (y_width, y_height) {
        return Err(Error::format(
            &ys,
            format!(
                "{y_width}x{y_height}, but {} is {width}x{height}",
                xs.display()
            ),
        ));
    }
    let coords = x_map
        .iter()
        .zip(&y_map)
        .map(|(&x, &y)| {
            if u32::from(x) < source_width && u32::from(y) < source_height {
                [f32::from(x), f32::from(y)]
            } else {
                [REPROJECT_INVALID; 2]
            }
        })
        .collect();
    Ok(ReprojectionMap::new(
        (width, height),
        (source_width, source_height),
        coords,
    ))
}

/// A binary 16-bit PGM (`P5`, maxval 65535, big-endian samples).
fn read_pgm16(path: &Path) -> Result<(u32, u32, Vec<u16>)> {
    // Its header (four short fields) and two bytes a texel.
    let limit = (1 << 16) + 2 * crate::lens::MAX_LENS_PIXELS;
    let bytes = crate::io::bounded::read_bounded(path, limit, "a PGM map")?;
    let bad = |reason: &str| Error::format(path, format!("not a 16-bit PGM map: {reason}"));
    // The header: four whitespace-separated fields, one whitespace byte after the last.
    let mut fields = Vec::new();
    let mut at = 0;
    while fields.len() < 4 {
        while bytes.get(at).is_some_and(u8::is_ascii_whitespace) {
            at += 1;
        }
        let start = at;
        while bytes.get(at).is_some_and(|b| !b.is_ascii_whitespace()) {
            at += 1;
        }
        if start == at {
            return Err(bad("truncated header"));
        }
        fields.push(String::from_utf8_lossy(&bytes[start..at]).into_owned());
    }
    let data = bytes.get(at + 1..).ok_or_else(|| bad("no samples"))?;
    let number = |s: &str| {
        s.parse::<u32>()
            .map_err(|_| bad("the size is not a number"))
    };
    if fields[0] != "P5" || fields[3] != "65535" {
        return Err(bad("needs P5 with maxval 65535"));
    }
    let (width, height) = (number(&fields[1])?, number(&fields[2])?);
    let expected = u64::from(width) * u64::from(height) * 2;
    if data.len() as u64 != expected {
        return Err(bad(&format!(
            "{} bytes of samples for {width}x{height}, expected {expected}",
            data.len()
        )));
    }
    let samples = data
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]))
        .collect();
    Ok((width, height, samples))
}

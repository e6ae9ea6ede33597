// SPDX-License-Identifier: MIT OR Apache-2.0
//! Perspective vector maps on disk.
//!
//! | format | channels | encoding |
//! |---|---|---|
//! | `.exr` | R, G, B, A as f32 (or f16 with `--half`) | RGB = unit direction (x, y, z), A = 1 valid / 0 outside the domain (RGB = 0 there) |
//! | `.png` | 16-bit RGBA | c = (v + 1)/2 per channel (pose paper §2.1), A = 65535 valid / 0 outside |
//!
//! Texel (i, j) is OpenCV pixel (i, j); directions are in the OpenCV camera frame (x right,
//! y down, z forward). Both formats carry the generator and the lens in their header (EXR
//! attributes `software`, `visphereLens`; PNG `tEXt` chunks `Software`, `visphere.lens`).
//! Reading re-normalises every direction (decode v = normalize(2c − 1) for PNG) and treats a
//! texel as valid when its alpha is at least 0.5 and its direction is not zero (shorter than
//! [`UNIT_LENGTH_TOLERANCE`]); a file without alpha counts every non-zero direction as valid.
//! A valid texel must hold a unit direction within [`UNIT_LENGTH_TOLERANCE`] (16-bit PNG
//! rounding is 3e-5, f16 EXR 1e-3), and a PNG must be 16-bit RGB or RGBA: anything else is
//! refused, naming the texel (a picture given as `--lens` had been read as a lens of
//! directions of every length, its 8-bit RGB pixels taken for a map's).

use std::io::{BufWriter, Write};
use std::path::Path;

use glam::Vec4;

use crate::error::{Error, Result};
use crate::io::atomic::write_atomically;
use crate::lens::VectorMap;

/// Sample precision of an EXR vector map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MapPrecision {
    /// 32-bit float: bit-exact.
    #[default]
    F32,
    /// 16-bit float: about 0.02° worst case, half the size.
    F16,
}

/// A vector-map file format, chosen by the file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapFormat {
    /// OpenEXR, float directions.
    Exr,
    /// 16-bit PNG, the paper's (v + 1)/2 encoding.
    Png,
}

impl MapFormat {
    /// The format named by `path`'s extension.
    pub fn of_path(path: &Path) -> Result<MapFormat> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("exr") => Ok(MapFormat::Exr),
            Some("png") => Ok(MapFormat::Png),
            _ => Err(Error::format(
                path,
                "a vector map is written as .exr or .png",
            )),
        }
    }
}

/// What the PNG and EXR headers say about the encoding.
const ENCODING_NOTE: &str = "texel (i,j) = OpenCV pixel (i,j); unit direction in the OpenCV camera frame (x right, y down, z forward); alpha 1 = inside the lens domain";

/// Writes `map` to `path` atomically, as EXR or 16-bit PNG by extension; `lens` describes the
/// lens in the file's header.
pub fn write_vector_map(
    path: &Path,
    map: &VectorMap,
    precision: MapPrecision,
    lens: &str,
    overwrite: crate::io::atomic::Overwrite,
) -> Result<()> {
    match MapFormat::of_path(path)? {
        MapFormat::Exr => write_atomically(path, overwrite, |w| {
            write_exr(path, w, map, precision, lens)
        }),
        MapFormat::Png => write_atomically(path, overwrite, |w| write_png(path, w, map, lens)),
    }
}

fn software_name() -> String {
    format!("visphere {}", env!("CARGO_PKG_VERSION"))
}

fn write_exr(
    path: &Path,
    writer: &mut BufWriter<std::fs::File>,
    map: &VectorMap,
    precision: MapPrecision,
    lens: &str,
) -> Result<()> {
    use exr::meta::attribute::{AttributeValue, Text};
    use exr::prelude::*;

    let width = map.width as usize;
    let mut attributes = LayerAttributes::named("vector-map");
    attributes.software_name = Some(Text::from(software_name().as_str()));
    attributes.comments = Some(Text::from(ENCODING_NOTE));
    attributes.other.insert(
        Text::from("visphereLens"),
        AttributeValue::Text(Text::from(lens)),
    );
    let texel = |p: Vec2<usize>| map.texels[p.y() * width + p.x()];
    let size = (width, map.height as usize);
    let pixels = width as u64 * map.height as u64;
    let result = match precision {
        MapPrecision::F32 => {
            let image = Image::from_layer(Layer::new(
                size,
                attributes,
                Encoding::UNCOMPRESSED,
                SpecificChannels::rgba(|p| {
                    let t = texel(p);
                    (t.x, t.y, t.z, t.w)
                }),
            ));
            crate::io::exr::writer(image.write(), pixels).to_buffered(writer)
        }
        MapPrecision::F16 => {
            let image = Image::from_layer(Layer::new(
                size,
                attributes,
                crate::io::exr::SMALL_FAST_LOSSLESS,
                SpecificChannels::rgba(|p| {
                    let t = texel(p);
                    (
                        f16::from_f32(t.x),
                        f16::from_f32(t.y),
                        f16::from_f32(t.z),
                        f16::from_f32(t.w),
                    )
                }),
            ));
            crate::io::exr::writer(image.write(), pixels).to_buffered(writer)
        }
    };
    result.map_err(|e| crate::error::Error::format(path, format!("writing EXR: {e}")))
}

/// Encodes one direction component as the paper's c = (v + 1)/2 in 16 bits.
fn encode_unorm16(v: f32) -> u16 {
    (((v + 1.0) * 0.5).clamp(0.0, 1.0) * 65535.0).round() as u16
}

fn write_png(
    path: &Path,
    writer: &mut BufWriter<std::fs::File>,
    map: &VectorMap,
    lens: &str,
) -> Result<()> {
    let png_error = |e: png::EncodingError| Error::format(path, format!("writing PNG: {e}"));
    let mut encoder = png::Encoder::new(writer.by_ref(), map.width, map.height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Sixteen);
    encoder.set_compression(png::Compression::Fast);
    encoder
        .add_text_chunk("Software".into(), software_name())
        .map_err(png_error)?;
    encoder
        .add_text_chunk("visphere.lens".into(), lens.into())
        .map_err(png_error)?;
    encoder
        .add_text_chunk(
            "visphere.encoding".into(),
            format!("c = (v + 1)/2; {ENCODING_NOTE}"),
        )
        .map_err(png_error)?;
    let mut bytes = Vec::with_capacity(map.texels.len() * 8);
    for t in &map.texels {
        let alpha = if t.w > 0.5 { u16::MAX } else { 0 };
        for value in [
            encode_unorm16(t.x),
            encode_unorm16(t.y),
            encode_unorm16(t.z),
            alpha,
        ] {
            bytes.extend_from_slice(&value.to_be_bytes());
        }
    }
    let mut png_writer = encoder.write_header().map_err(png_error)?;
    png_writer.write_image_data(&bytes).map_err(png_error)?;
    png_writer.finish().map_err(png_error)
}

/// Reads a vector map (`.exr` or `.png`), re-normalising each direction.
pub fn read_vector_map(path: &Path) -> Result<VectorMap> {
    // A missing file in the system's own words ("No such file or directory"), not std's bare
    // "entity not found"; a pipe or a device refused.
    super::require_file(path, "a vector map")?;
    let (width, height, texels) = match MapFormat::of_path(path)? {
        MapFormat::Exr => crate::io::exr::read_rgba_exr(path)?,
        MapFormat::Png => read_png(path)?,
    };
    let texels = clean_texels(width, texels).map_err(|reason| Error::format(path, reason))?;
    VectorMap::new(width, height, texels).map_err(|e| Error::format(path, e.to_string()))
}

/// How far from 1 a valid texel's direction may be in length, and the length below which a
/// direction is zero (outside the domain).
pub const UNIT_LENGTH_TOLERANCE: f32 = 0.01;

/// A texel as the lens uses it: unit direction and w = 1, or all zero; an error for a texel
/// marked valid whose direction is neither zero nor of unit length (NaN included).
fn clean_texel(raw: Vec4) -> std::result::Result<Vec4, f32> {
    let direction = raw.truncate();
    let length = direction.length();
    if raw.w < 0.5 || length < UNIT_LENGTH_TOLERANCE {
        return Ok(Vec4::ZERO);
    }
    if (length - 1.0).abs() <= UNIT_LENGTH_TOLERANCE {
        Ok((direction / length).extend(1.0))
    } else {
        Err(length)
    }
}

/// The texels as the lens uses them ([`clean_texel`]), or the reason naming the first texel
/// that holds no direction.
fn clean_texels(width: u32, raw: Vec<Vec4>) -> std::result::Result<Vec<Vec4>, String> {
    let width = width.max(1) as usize;
    raw.into_iter()
        .enumerate()
        .map(|(index, texel)| {
            clean_texel(texel).map_err(|length| {
                format!(
                    "texel ({}, {}) is marked valid but holds ({}, {}, {}), of length {length}: \
                     a vector map holds unit directions (is it a picture, not a map?)",
                    index % width,
                    index / width,
                    texel.x,
                    texel.y,
                    texel.z
                )
            })
        })
        .collect()
}

fn read_png(path: &Path) -> Result<(u32, u32, Vec<Vec4>)> {
    use image::ImageDecoder;
    let mut reader = image::ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    reader.limits(crate::io::picture::decoding_limits());
    // By its bytes, not its name: a JPEG or a TIFF named `.png` is refused before it is decoded
    // (it had been decoded as what it is, and its decoder's errors said "reading PNG").
    match reader.format() {
        Some(image::ImageFormat::Png) => {}
        Some(other) => {
            return Err(Error::format(
                path,
                format!(
                    "not a PNG: its bytes are {} file (a vector map is EXR or 16-bit PNG)",
                    format_with_article(other)
                ),
            ));
        }
        None => {
            return Err(Error::format(
                path,
                "not a PNG: its first bytes are not a PNG signature",
            ));
        }
    }
    let png = |e: image::ImageError| Error::format(path, format!("reading PNG: {e}"));
    let decoder = reader.into_decoder().map_err(png)?;
    // The header first: the texels are allocated from it (16-bit RGBA, then RGBA f32 twice).
    let (width, height) = decoder.dimensions();
    let pixels = crate::io::picture::check_pixel_limit(path, width, height, "map")?;
    crate::memory::ensure_available(crate::memory::bytes_of(pixels, 48), || {
        format!("{}: the {width}x{height} vector map", path.display())
    })?;
    let image = image::DynamicImage::from_decoder(decoder).map_err(png)?;
    let color = image.color();
    if !matches!(color, image::ColorType::Rgb16 | image::ColorType::Rgba16) {
        return Err(Error::format(
            path,
            format!(
                "{} PNG: a vector map PNG is 16-bit RGBA (or RGB), c = (v + 1)/2 (is it a \
                 picture, not a map?)",
                describe_color(color)
            ),
        ));
    }
    let has_alpha = color.has_alpha();
    let rgba = image.into_rgba16();
    let (width, height) = rgba.dimensions();
    let texels = rgba
        .pixels()
        .map(|p| {
            let decode = |c: u16| f32::from(c) / 65535.0 * 2.0 - 1.0;
            let alpha = if has_alpha {
                f32::from(p[3]) / 65535.0
            } else {
                1.0
            };
            Vec4::new(decode(p[0]), decode(p[1]), decode(p[2]), alpha)
        })
        .collect();
    Ok((width, height, texels))
}

/// A picture format's name with its article ("a JPEG", "an EXR").
fn format_with_article(format: image::ImageFormat) -> String {
    let name = match format {
        image::ImageFormat::OpenExr => "EXR".to_string(),
        other => format!("{other:?}").to_uppercase(),
    };
    let article = if name.starts_with(['A', 'E', 'I', 'O', 'U', 'H']) {
        "an"
    } else {
        "a"
    };
    format!("{article} {name}")
}

/// A PNG's colour type in words, with its article ("an 8-bit RGB").
fn describe_color(color: image::ColorType) -> String {
    let channels = match color.channel_count() {
        1 => "gray",
        2 => "gray and alpha",
        3 => "RGB",
        _ => "RGBA",
    };
    let bits = u16::from(color.bytes_per_pixel()) * 8 / u16::from(color.channel_count().max(1));
    let article = if bits == 8 { "an" } else { "a" };
    format!("{article} {bits}-bit {channels}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A valid texel holds a unit direction (within the formats' rounding) or is outside the
    /// domain (alpha 0, or no direction); any other length, NaN included, is no map's.
    #[test]
    fn a_valid_texel_holds_a_unit_direction() {
        assert_eq!(
            clean_texel(Vec4::new(0.0, 0.0, 1.004, 1.0)),
            Ok(Vec4::new(0.0, 0.0, 1.0, 1.0))
        );
        assert_eq!(clean_texel(Vec4::new(0.3, 0.5, 0.1, 0.0)), Ok(Vec4::ZERO));
        assert_eq!(clean_texel(Vec4::new(1e-5, 0.0, 0.0, 1.0)), Ok(Vec4::ZERO));
        assert!(clean_texel(Vec4::new(0.3, 0.5, 0.1, 1.0)).is_err());
        assert!(clean_texel(Vec4::new(f32::NAN, 0.0, 1.0, 1.0)).is_err());
        let reason = clean_texels(
            2,
            vec![Vec4::new(0.0, 0.0, 1.0, 1.0), Vec4::ZERO, Vec4::ONE],
        )
        .unwrap_err();
        assert!(
            reason.starts_with("texel (0, 1) is marked valid but holds (1, 1, 1), of length 1.7"),
            "{reason}"
        );
    }

    /// A picture (8-bit RGB) named as a vector map is refused, saying what it is; a 16-bit
    /// RGB map without alpha is read, each non-zero texel valid.
    #[test]
    fn a_picture_is_not_a_vector_map() {
        let dir = tempfile::tempdir().unwrap();
        let picture = dir.path().join("photo.png");
        image::RgbImage::from_pixel(4, 3, image::Rgb([200, 40, 90]))
            .save(&picture)
            .unwrap();
        let refused = read_vector_map(&picture).unwrap_err().to_string();
        assert!(
            refused.contains("an 8-bit RGB PNG: a vector map PNG is 16-bit RGBA"),
            "{refused}"
        );
        let map = dir.path().join("rgb16.png");
        let forward = [32768, 32768, 65535];
        image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_pixel(4, 3, image::Rgb(forward))
            .save(&map)
            .unwrap();
        let read = read_vector_map(&map).unwrap();
        assert_eq!(read.valid_count(), 12);
        assert!((read.texel(1, 1) - Vec4::new(0.0, 0.0, 1.0, 1.0)).length() < 1e-4);
        // A 16-bit RGBA picture of colours, not directions, names its first texel.
        let colours = dir.path().join("colours.png");
        image::ImageBuffer::<image::Rgba<u16>, Vec<u16>>::from_pixel(
            4,
            3,
            image::Rgba([60000, 60000, 60000, 65535]),
        )
        .save(&colours)
        .unwrap();
        let refused = read_vector_map(&colours).unwrap_err().to_string();
        assert!(
            refused.contains("texel (0, 0) is marked valid"),
            "{refused}"
        );
    }

    /// A `.png` map is read as a PNG by its bytes: a JPEG, or a 16-bit TIFF that would decode to
    /// texels, named `.png` is refused for what it is, before any decoder runs; bytes of no
    /// picture format are refused by the PNG decoder.
    #[test]
    fn a_png_map_is_a_png_by_its_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let jpeg = dir.path().join("jpeg.png");
        image::RgbImage::from_pixel(4, 3, image::Rgb([200, 40, 90]))
            .save_with_format(&jpeg, image::ImageFormat::Jpeg)
            .unwrap();
        let refused = read_vector_map(&jpeg).unwrap_err().to_string();
        assert!(
            refused.ends_with(
                "jpeg.png: not a PNG: its bytes are a JPEG file (a vector map is EXR or 16-bit PNG)"
            ),
            "{refused}"
        );
        let tiff = dir.path().join("tiff.png");
        image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_pixel(
            4,
            3,
            image::Rgb([32768, 32768, 65535]),
        )
        .save_with_format(&tiff, image::ImageFormat::Tiff)
        .unwrap();
        let refused = read_vector_map(&tiff).unwrap_err().to_string();
        assert!(
            refused.contains("not a PNG: its bytes are a TIFF file"),
            "{refused}"
        );
        let text = dir.path().join("text.png");
        std::fs::write(&text, "not a picture at all").unwrap();
        // (Bytes of no known format keep the name's: the PNG decoder says what it found.)
        let refused = read_vector_map(&text).unwrap_err().to_string();
        assert!(
            refused.ends_with(
                "text.png: reading PNG: Format error decoding Png: Invalid PNG signature."
            ),
            "{refused}"
        );
    }
}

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
//! texel as valid when its alpha is at least 0.5 and its direction is finite and non-zero; a
//! file without alpha counts every non-zero direction as valid.

use std::io::{BufWriter, Write};
use std::path::Path;

use glam::Vec4;

use crate::error::{Error, Result};
use crate::io::atomic::write_atomically;
use crate::lens::VectorMap;

/// Lossless EXR compression with blocks in increasing order, so the same picture gives the same
/// bytes run after run (exr's `FAST_LOSSLESS` writes compressed blocks in completion order).
pub(crate) const EXR_FAST_LOSSLESS: exr::prelude::Encoding = exr::prelude::Encoding {
    line_order: exr::prelude::LineOrder::Increasing,
    ..exr::prelude::Encoding::FAST_LOSSLESS
};
/// As [`EXR_FAST_LOSSLESS`], for `SMALL_FAST_LOSSLESS` (f16 maps).
pub(crate) const EXR_SMALL_FAST_LOSSLESS: exr::prelude::Encoding = exr::prelude::Encoding {
    line_order: exr::prelude::LineOrder::Increasing,
    ..exr::prelude::Encoding::SMALL_FAST_LOSSLESS
};

/// Layers below this many texels are read and written on the calling thread ([`exr_in_parallel`]).
pub(crate) const EXR_PARALLEL_MIN_PIXELS: u64 = 1 << 16;

/// Whether exr should compress or decompress a layer of `pixels` texels in parallel: on a thread
/// that is neither a rayon worker nor marked by [`keep_exr_on_this_thread`], for a layer of at
/// least [`EXR_PARALLEL_MIN_PIXELS`]. Each parallel read or write builds a rayon pool of its
/// own, one thread a core, and drops it at the end: 300 EXR pictures of 96 x 64 through
/// `rectify` spawned 1,205 threads. On a rayon worker that pool oversubscribes the cores the
/// worker's own pool already fills, and below [`EXR_PARALLEL_MIN_PIXELS`] it costs more than
/// its blocks save. The bytes are the same either way: the blocks are written in increasing
/// order ([`EXR_FAST_LOSSLESS`]).
pub(crate) fn exr_in_parallel(pixels: u64) -> bool {
    rayon::current_thread_index().is_none()
        && !EXR_ON_THIS_THREAD_ONLY.get()
        && pixels >= EXR_PARALLEL_MIN_PIXELS
}

thread_local! {
    /// Set by [`keep_exr_on_this_thread`].
    static EXR_ON_THIS_THREAD_ONLY: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// From now on, this thread reads and writes EXR files on itself alone ([`exr_in_parallel`]
/// says no). For the stages of a pipeline that fill the cores between them, such as a batch's
/// decoder and encoders, which are threads of their own rather than rayon workers: a 4K EXR
/// batch of 10 pictures through `rectify` took 7.0-7.4 s this way against 7.6-8.0 s with a
/// pool a picture, while one picture alone is faster with the pool (1.06-1.29 s against
/// 1.22-1.45 s).
pub fn keep_exr_on_this_thread() {
    EXR_ON_THIS_THREAD_ONLY.set(true);
}

/// exr's writer for a layer of `pixels` texels, made sequential unless [`exr_in_parallel`].
pub(crate) fn exr_writer<'img, L, F>(
    writer: exr::image::write::WriteImageWithOptions<'img, L, F>,
    pixels: u64,
) -> exr::image::write::WriteImageWithOptions<'img, L, F>
where
    L: exr::image::write::layers::WritableLayers<'img>,
    F: FnMut(f64),
{
    if exr_in_parallel(pixels) {
        writer
    } else {
        writer.non_parallel()
    }
}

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
            exr_writer(image.write(), pixels).to_buffered(writer)
        }
        MapPrecision::F16 => {
            let image = Image::from_layer(Layer::new(
                size,
                attributes,
                EXR_SMALL_FAST_LOSSLESS,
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
            exr_writer(image.write(), pixels).to_buffered(writer)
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
    if !path.exists() {
        return Err(Error::io(
            path,
            std::io::Error::from(std::io::ErrorKind::NotFound),
        ));
    }
    let (width, height, texels) = match MapFormat::of_path(path)? {
        MapFormat::Exr => read_rgba_exr(path)?,
        MapFormat::Png => read_png(path)?,
    };
    let texels = texels.into_iter().map(clean_texel).collect();
    VectorMap::new(width, height, texels).map_err(|e| Error::format(path, e.to_string()))
}

/// A texel as the lens uses it: unit direction and w = 1, or all zero.
fn clean_texel(raw: Vec4) -> Vec4 {
    let direction = raw.truncate();
    match direction.try_normalize() {
        Some(unit) if raw.w >= 0.5 => unit.extend(1.0),
        _ => Vec4::ZERO,
    }
}

/// The raw RGBA texels of an EXR file (first valid layer, largest level), as written.
pub(crate) fn read_rgba_exr(path: &Path) -> Result<(u32, u32, Vec<Vec4>)> {
    use exr::prelude::*;
    // The header first: a file may claim any size, and the pixels are allocated from it.
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| crate::error::Error::format(path, format!("reading EXR: {e}")))?;
    for header in &meta.headers {
        let size = header.layer_size;
        let pixels = size.width() as u64 * size.height() as u64;
        if pixels > crate::io::picture::MAX_PICTURE_PIXELS {
            return Err(crate::error::Error::format(
                path,
                format!(
                    "a {}x{} layer is {pixels} pixels, above visphere's limit of {}",
                    size.width(),
                    size.height(),
                    crate::io::picture::MAX_PICTURE_PIXELS
                ),
            ));
        }
        // The texels, and the reader's own decoded lines besides (about as much again).
        crate::memory::ensure_available(crate::memory::bytes_of(pixels, 32), || {
            format!(
                "{}: the {}x{} EXR layer",
                path.display(),
                size.width(),
                size.height()
            )
        })?;
    }
    let largest = meta
        .headers
        .iter()
        .map(|h| h.layer_size.width() as u64 * h.layer_size.height() as u64)
        .max()
        .unwrap_or(0);
    let reader = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |resolution, _| (resolution.width(), vec![Vec4::ZERO; resolution.area()]),
            |(width, texels): &mut (usize, Vec<Vec4>), p, (r, g, b, a): (f32, f32, f32, f32)| {
                // A missing alpha channel reads as 1: every non-zero direction is valid.
                texels[p.y() * *width + p.x()] = Vec4::new(r, g, b, a);
            },
        )
        .first_valid_layer()
        .all_attributes();
    let reader = if exr_in_parallel(largest) {
        reader
    } else {
        reader.non_parallel()
    };
    let image = reader
        .from_file(path)
        .map_err(|e| crate::error::Error::format(path, format!("reading EXR: {e}")))?;
    let size = image.layer_data.size;
    let (_, texels) = image.layer_data.channel_data.pixels;
    Ok((
        to_u32(path, size.width())?,
        to_u32(path, size.height())?,
        texels,
    ))
}

fn to_u32(path: &Path, n: usize) -> Result<u32> {
    u32::try_from(n).map_err(|_| Error::format(path, format!("dimension {n} is too large")))
}

fn read_png(path: &Path) -> Result<(u32, u32, Vec<Vec4>)> {
    let image = image::ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?
        .decode()
        .map_err(|e| Error::format(path, format!("reading PNG: {e}")))?;
    let has_alpha = image.color().has_alpha();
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

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Pictures at their own depth: 8-bit (JPEG, PNG, TIFF), 16-bit (PNG, TIFF) and float (EXR,
//! float TIFF), read and written without losing precision. Colour channels pass through as they
//! are (no colour management); missing alpha reads as opaque.

use std::path::Path;

use crate::error::{Error, Result};
use crate::io::atomic::{
    Overwrite, write_atomically, write_jpeg_grey8, write_jpeg_rgba8, write_picture,
};
use crate::picture::{Channels, FloatImage, PackedImage, Picture};

/// The most pixels of a picture visphere decodes: 2^28 (the lens limit,
/// [`crate::lens::MAX_LENS_PIXELS`]); JPEG headers beyond it are not decoded by libjpeg-turbo,
/// and the `image` crate, which reads the rest, is held to [`decoding_limits`].
pub const MAX_PICTURE_PIXELS: u64 = crate::lens::MAX_LENS_PIXELS;

/// The `image` crate's limits for decoding a picture (or a vector map's PNG): any single
/// allocation up to 16 bytes a pixel of the largest picture, 4 GiB (RGBA f32, the widest buffer
/// a picture decodes to). The crate's default, 512 MiB, refused pictures well within
/// [`MAX_PICTURE_PIXELS`] ("Memory limit exceeded" for a 12000 x 6000 16-bit RGBA panorama, 576
/// MB); the memory a picture needs is checked before decoding (`crate::memory`).
#[must_use]
pub fn decoding_limits() -> image::Limits {
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_PICTURE_PIXELS * 16);
    limits
}

/// The pixels of a `width` x `height` `what` (a picture, an EXR layer, a vector map) an input
/// claims, or an error naming `path` where they are above [`MAX_PICTURE_PIXELS`]: checked
/// before anything is allocated from them.
pub(crate) fn check_pixel_limit(path: &Path, width: u32, height: u32, what: &str) -> Result<u64> {
    let pixels = u64::from(width) * u64::from(height);
    if pixels > MAX_PICTURE_PIXELS {
        return Err(Error::format(
            path,
            format!(
                "a {width}x{height} {what} is {pixels} pixels, above visphere's limit of \
                 {MAX_PICTURE_PIXELS} (2^28)"
            ),
        ));
    }
    Ok(pixels)
}

/// A decoder's message with the PNG decoder's debug print of a chunk type (`ChunkType { type:
/// IDAT, critical: true, private: false, reserved: false, safecopy: false } chunk`) written as
/// its name (`IDAT chunk`).
fn plain_chunk_names(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(start) = rest.find("ChunkType { type: ") {
        let after = &rest[start + "ChunkType { type: ".len()..];
        let Some(end) = after.find(" }") else {
            break;
        };
        let name = after[..end].split(',').next().unwrap_or_default();
        out.push_str(&rest[..start]);
        out.push_str(name);
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    out
}

/// The largest JPEG file visphere reads into memory to decode, bytes: four a pixel of the
/// largest picture (1 GiB), past any JPEG's compressed size (a baseline JPEG at quality 100 is
/// about 1 byte a pixel).
pub const MAX_JPEG_FILE_BYTES: u64 = 4 * MAX_PICTURE_PIXELS;

/// Reads a picture at its own depth (`.exr` through the EXR reader, JPEG through libjpeg-turbo
/// where `crate::io::jpeg::decode_rgba8_reusing` applies, the rest through `image`).
pub fn read_picture(path: &Path) -> Result<Picture> {
    read_picture_reusing(path, Vec::new())
}

/// [`read_picture`], an 8-bit JPEG decoded into `buffer`'s memory where it holds enough (a
/// batch hands back the texels of a picture it is done with; other formats drop it).
pub fn read_picture_reusing(path: &Path, buffer: Vec<u32>) -> Result<Picture> {
    read_picture_and_channels_reusing(path, buffer).map(|(picture, _)| picture)
}

/// [`read_picture_reusing`], with the channels the file holds (an EXR's as RGBA).
pub fn read_picture_and_channels_reusing(
    path: &Path,
    buffer: Vec<u32>,
) -> Result<(Picture, Channels)> {
    // A picture is read from a file: its header, then its pixels (a pipe would be used up by
    // the first read; a device named .jpg, `/dev/zero`, grew the `image` crate's header read to
    // 14 GB).
    super::require_file(path, "a picture")?;
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (is_jpeg, is_tiff) = match extension.as_deref() {
        Some("exr") => {
            let (width, height, texels) = crate::io::exr::read_rgba_exr(path)?;
            let pixels = texels.iter().map(|t| t.to_array()).collect();
            let picture = Picture::Float(FloatImage {
                width,
                height,
                pixels,
                unit_range: false,
            });
            return Ok((picture, Channels::RGBA));
        }
        Some("jpg" | "jpeg") => (true, false),
        Some("tif" | "tiff") => {
            crate::io::tiff::check_entry_sizes(path)?;
            (false, true)
        }
        _ => (false, false),
    };
    // A JPEG is read into memory once, within its bound, and its header, libjpeg-turbo and the
    // `image` crate all take it from there.
    let jpeg = if is_jpeg {
        Some(crate::io::bounded::read_bounded(
            path,
            MAX_JPEG_FILE_BYTES,
            "a JPEG file",
        )?)
    } else {
        None
    };
    // The header first: the picture within visphere's limit (the `image` crate's own limit,
    // [`decoding_limits`], is a single allocation's), and the decoded pixels and the picture
    // made from them in memory. A header the `image` crate cannot read is left to the decoders
    // below, which may still read the picture (libjpeg-turbo) or say why not.
    // A JPEG's header also says whether it is grey (libjpeg-turbo decodes it as RGBA).
    let mut jpeg_grey = false;
    let dimensions = match &jpeg {
        Some(bytes) => {
            use image::ImageDecoder;
            image::ImageReader::with_format(
                std::io::Cursor::new(bytes.as_slice()),
                image::ImageFormat::Jpeg,
            )
            .into_decoder()
            .map(|decoder| {
                jpeg_grey = !decoder.color_type().has_color();
                decoder.dimensions()
            })
        }
        None => image::image_dimensions(path),
    };
    if let Ok((width, height)) = dimensions {
        let pixels = check_pixel_limit(path, width, height, "picture")?;
        crate::memory::ensure_available(crate::memory::bytes_of(pixels, 24), || {
            format!("{}: the {width}x{height} picture", path.display())
        })?;
    }
    if let Some(bytes) = &jpeg {
        match crate::io::jpeg::decode_rgba8_reusing(bytes, buffer) {
            Ok(Some(packed)) => {
                let channels = Channels {
                    grey: jpeg_grey,
                    alpha: false,
                };
                return Ok((Picture::Rgba8(packed), channels));
            }
            Ok(None) => {}
            Err(damaged) => {
                return Err(Error::format(
                    path,
                    format!("reading the picture: {damaged}"),
                ));
            }
        }
    }
    let decoded = match &jpeg {
        Some(bytes) => {
            let mut reader = image::ImageReader::with_format(
                std::io::Cursor::new(bytes.as_slice()),
                image::ImageFormat::Jpeg,
            );
            reader.limits(decoding_limits());
            reader.decode()
        }
        None => image::ImageReader::open(path)
            .map_err(image::ImageError::IoError)
            .and_then(|mut reader| {
                reader.limits(decoding_limits());
                reader.decode()
            }),
    };
    let image = match decoded {
        Ok(image) => image,
        // Float samples of 16 or 64 bits, grey float, two-band grey and alpha: `io::tiff`.
        Err(image::ImageError::Unsupported(_)) if is_tiff => {
            return crate::io::tiff::read_other_tiff(path);
        }
        Err(e) => {
            let message = plain_chunk_names(&e.to_string());
            return Err(Error::format(
                path,
                format!("reading the picture: {message}"),
            ));
        }
    };
    let channels = Channels {
        grey: !image.color().has_color(),
        alpha: image.color().has_alpha(),
    };
    use image::DynamicImage as D;
    let picture = match image {
        D::ImageLuma16(_) | D::ImageLumaA16(_) | D::ImageRgb16(_) | D::ImageRgba16(_) => {
            let rgba = image.to_rgba16();
            let (width, height) = rgba.dimensions();
            let pixels = rgba
                .pixels()
                .map(|p| p.0.map(|v| f32::from(v) / 65535.0))
                .collect();
            Picture::Rgba16(FloatImage {
                width,
                height,
                pixels,
                unit_range: true,
            })
        }
        D::ImageRgb32F(_) | D::ImageRgba32F(_) => {
            let rgba = image.to_rgba32f();
            let (width, height) = rgba.dimensions();
            Picture::Float(FloatImage {
                width,
                height,
                pixels: rgba.pixels().map(|p| p.0).collect(),
                unit_range: false,
            })
        }
        D::ImageRgb8(rgb) => Picture::Rgba8(PackedImage {
            width: rgb.width(),
            height: rgb.height(),
            pixels: rgb
                .pixels()
                .map(|p| u32::from_le_bytes([p.0[0], p.0[1], p.0[2], u8::MAX]))
                .collect(),
        }),
        other => Picture::Rgba8(PackedImage::from_rgba(&other.into_rgba8())),
    };
    Ok((picture, channels))
}

/// The EXIF orientation of the picture at `path` (1 to 8) where it carries one other than 1
/// (JPEG, PNG, TIFF): the turn or flip a viewer applies to show it. visphere works in the
/// stored pixels, as calibrations from video frames are made; `cv2.imread` applies the turn
/// unless given `IMREAD_IGNORE_ORIENTATION`. `None` where there is none or it cannot be read.
#[must_use]
pub fn exif_orientation(path: &Path) -> Option<u8> {
    use image::ImageDecoder;
    let mut decoder = image::ImageReader::open(path)
        .ok()?
        .with_guessed_format()
        .ok()?
        .into_decoder()
        .ok()?;
    let exif = decoder.orientation().ok()?.to_exif();
    (exif != 1).then_some(exif)
}

/// What a viewer does with EXIF orientation `orientation` (2 to 8), in words.
fn orientation_words(orientation: u8) -> &'static str {
    match orientation {
        2 => "mirrored left to right",
        3 => "turned by 180°",
        4 => "mirrored top to bottom",
        5 | 7 => "turned by 90° and mirrored",
        6 => "turned by 90° clockwise",
        8 => "turned by 90° counter-clockwise",
        _ => "as stored",
    }
}

/// A notice for a picture at `path` that carries an EXIF orientation
/// ([`exif_orientation`]), or `None`: visphere works in the stored pixels, so a calibration
/// made on pictures a viewer or `cv2.imread` turned does not fit them. Where the turn keeps
/// the size (180°, a mirror, a square picture) nothing else says so: the lens is used mirrored,
/// its principal point on the wrong side, and the outputs are as stored, not as shown.
#[must_use]
pub fn orientation_notice(path: &Path) -> Option<String> {
    exif_orientation(path).map(|orientation| orientation_notice_for(path, orientation))
}

/// [`orientation_notice`] of the picture at `path`, whose EXIF orientation (2 to 8) was read.
#[must_use]
pub fn orientation_notice_for(path: &Path, orientation: u8) -> String {
    format!(
        "{}: its EXIF orientation {orientation} shows it {}; visphere works in the pixels as \
         stored, and the lens's calibration must be of them too (`cv2.imread` turns them unless \
         given `cv2.IMREAD_IGNORE_ORIENTATION`; `exiftran -ai` turns the files)",
        path.display(),
        orientation_words(orientation)
    )
}

/// `error` for the picture at `path`, with what the file itself says where `error` is an
/// [`Error::PictureSize`] and the picture carries an EXIF orientation that turns it by 90°
/// to the lens's size for display ([`exif_orientation`]): the calibration was then made on
/// turned pictures (by `cv2.imread`, say), and the advice to import it at the picture's size,
/// which would squeeze it, is replaced by the advice to turn the pictures first.
#[must_use]
pub fn explain_picture_size(path: &Path, error: Error) -> Error {
    let Error::PictureSize { picture, lens, .. } = error else {
        return error;
    };
    let turned = (picture.1, picture.0);
    match exif_orientation(path) {
        Some(orientation @ 5..=8) if turned == lens => Error::PictureSize {
            picture,
            lens,
            advice: format!(
                "its EXIF orientation {orientation} shows it turned by 90°, as {}x{}: the \
                 calibration was made on turned pictures (`cv2.imread` turns them), but \
                 visphere works in the stored pixels; turn the pictures first (`exiftran -ai`, \
                 `magick mogrify -auto-orient`) or calibrate with `cv2.IMREAD_IGNORE_ORIENTATION`",
                turned.0, turned.1
            ),
        },
        _ => error,
    }
}

/// Writes a picture in the format its extension names, keeping its depth where the format can:
/// 16-bit to PNG or TIFF, float to EXR or TIFF; JPEG is always 8-bit, PNG at most 16-bit. As
/// RGBA (JPEG: RGB); [`write_picture_with_channels`] writes other channels.
pub fn write_picture_at_depth(path: &Path, picture: &Picture, overwrite: Overwrite) -> Result<()> {
    write_picture_with_channels(path, picture, Channels::RGBA, overwrite)
}

/// [`write_picture_at_depth`] with `channels`, where the format holds them: PNG and TIFF as
/// grey, grey and alpha, RGB or RGBA (a float TIFF as grey, RGB or RGBA), JPEG as grey or RGB,
/// EXR always RGBA. Grey is the picture's red channel (a grey picture's samples have R = G = B).
pub fn write_picture_with_channels(
    path: &Path,
    picture: &Picture,
    channels: Channels,
    overwrite: Overwrite,
) -> Result<()> {
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    // The copy each format's encoder is given (bytes a pixel), checked before it is made.
    let copy_bytes = match (picture, extension.as_str()) {
        (Picture::Rgba8(_), "exr") | (Picture::Float(_), "tif" | "tiff") => 16,
        (Picture::Rgba8(_), "jpg" | "jpeg") | (Picture::Rgba16(_) | Picture::Float(_), "exr") => 0,
        (Picture::Rgba8(_), _) => 4,
        (Picture::Rgba16(_) | Picture::Float(_), "jpg" | "jpeg") => 12,
        (Picture::Rgba16(_) | Picture::Float(_), _) => 8,
    };
    let (width, height) = picture.size();
    crate::memory::ensure_available(
        crate::memory::bytes_of(u64::from(width) * u64::from(height), copy_bytes),
        || format!("{}: encoding the {width}x{height} picture", path.display()),
    )?;
    let to16 = |f: &FloatImage| {
        let data: Vec<u16> = f
            .pixels
            .iter()
            .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16))
            .collect();
        WithChannels::with_channels(f.width, f.height, data, channels)
    };
    match (picture, extension.as_str()) {
        (Picture::Rgba8(p), "exr") => {
            let f = FloatImage {
                width: p.width,
                height: p.height,
                pixels: p
                    .pixels
                    .iter()
                    .map(|v| v.to_le_bytes().map(|b| f32::from(b) / 255.0))
                    .collect(),
                unit_range: true,
            };
            write_exr(path, &f, overwrite)
        }
        (Picture::Rgba16(f) | Picture::Float(f), "exr") => write_exr(path, f, overwrite),
        (Picture::Rgba8(p), "jpg" | "jpeg") if channels.grey => {
            let grey: Vec<u8> = p.pixels.iter().map(|v| v.to_le_bytes()[0]).collect();
            write_jpeg_grey8(path, p.width, p.height, &grey, overwrite)
        }
        (Picture::Rgba8(p), "jpg" | "jpeg") => {
            write_jpeg_rgba8(path, p.width, p.height, &p.rgba_bytes(), overwrite)
        }
        (Picture::Rgba8(p), _) => {
            let rgba = p.rgba_bytes().into_owned();
            let image = WithChannels::with_channels(p.width, p.height, rgba, channels);
            write_picture(path, &image, overwrite)
        }
        (Picture::Rgba16(f), "jpg" | "jpeg") | (Picture::Float(f), "jpg" | "jpeg") => {
            let eight = to16(f);
            let eight = if channels.grey {
                image::DynamicImage::ImageLuma8(eight.to_luma8())
            } else {
                image::DynamicImage::ImageRgba8(eight.to_rgba8())
            };
            write_picture(path, &eight, overwrite)
        }
        (Picture::Float(f), "tif" | "tiff") if channels.grey && !channels.alpha => {
            let grey: Vec<f32> = f.pixels.iter().map(|p| p[0]).collect();
            crate::io::tiff::write_grey_float_tiff(path, f.width, f.height, &grey, overwrite)
        }
        (Picture::Float(f), "tif" | "tiff") => {
            let image = if channels.alpha {
                let data: Vec<f32> = f.pixels.iter().flatten().copied().collect();
                image::DynamicImage::ImageRgba32F(
                    image::ImageBuffer::from_raw(f.width, f.height, data).unwrap_or_default(),
                )
            } else {
                let data: Vec<f32> = f.pixels.iter().flat_map(|p| [p[0], p[1], p[2]]).collect();
                image::DynamicImage::ImageRgb32F(
                    image::ImageBuffer::from_raw(f.width, f.height, data).unwrap_or_default(),
                )
            };
            write_picture(path, &image, overwrite)
        }
        (Picture::Rgba16(f) | Picture::Float(f), _) => write_picture(path, &to16(f), overwrite),
    }
}

/// Interleaved RGBA samples (`width * height * 4`, 8 or 16 bits) as an image of `channels`:
/// grey from the red channel, alpha dropped where not asked for.
trait WithChannels: Sized {
    fn with_channels(
        width: u32,
        height: u32,
        rgba: Vec<Self>,
        channels: Channels,
    ) -> image::DynamicImage;
}

macro_rules! with_channels_for {
    ($sample:ty) => {
        impl WithChannels for $sample {
            fn with_channels(
                width: u32,
                height: u32,
                rgba: Vec<$sample>,
                channels: Channels,
            ) -> image::DynamicImage {
                use image::{ImageBuffer, Luma, LumaA, Rgb, Rgba};
                let pick = |take: &[usize]| -> Vec<$sample> {
                    rgba.chunks_exact(4)
                        .flat_map(|p| take.iter().map(move |&i| p[i]))
                        .collect()
                };
                match (channels.grey, channels.alpha) {
                    (false, false) => {
                        ImageBuffer::<Rgb<$sample>, _>::from_raw(width, height, pick(&[0, 1, 2]))
                            .unwrap_or_default()
                            .into()
                    }
                    (true, false) => {
                        ImageBuffer::<Luma<$sample>, _>::from_raw(width, height, pick(&[0]))
                            .unwrap_or_default()
                            .into()
                    }
                    (true, true) => {
                        ImageBuffer::<LumaA<$sample>, _>::from_raw(width, height, pick(&[0, 3]))
                            .unwrap_or_default()
                            .into()
                    }
                    (false, true) => ImageBuffer::<Rgba<$sample>, _>::from_raw(width, height, rgba)
                        .unwrap_or_default()
                        .into(),
                }
            }
        }
    };
}

with_channels_for!(u8);
with_channels_for!(u16);

/// The extensions of the picture formats visphere writes (any case): PNG, JPEG, TIFF, OpenEXR.
pub const WRITTEN_PICTURE_EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "tif", "tiff", "exr"];

/// Checks that `path` names a picture format visphere writes ([`WRITTEN_PICTURE_EXTENSIONS`]),
/// so that a command refuses `-o out.webp` before the work, not after it.
pub fn check_picture_output(path: &Path) -> Result<()> {
    let known = path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
        WRITTEN_PICTURE_EXTENSIONS
            .iter()
            .any(|w| e.eq_ignore_ascii_case(w))
    });
    if known {
        Ok(())
    } else {
        Err(Error::format(
            path,
            "a picture is written as .png, .jpg, .tif or .exr (its extension names the format)",
        ))
    }
}

pub(crate) fn write_exr(path: &Path, f: &FloatImage, overwrite: Overwrite) -> Result<()> {
    use exr::prelude::*;
    let width = f.width as usize;
    write_atomically(path, overwrite, |w| {
        let channels = SpecificChannels::rgba(|p: Vec2<usize>| {
            let c = f.pixels[p.y() * width + p.x()];
            (c[0], c[1], c[2], c[3])
        });
        let image = Image::from_layer(Layer::new(
            (width, f.height as usize),
            LayerAttributes::named("rgba"),
            crate::io::exr::FAST_LOSSLESS,
            channels,
        ));
        let pixels = width as u64 * f.height as u64;
        crate::io::exr::writer(image.write(), pixels)
            .to_buffered(w)
            .map_err(|e| crate::error::Error::format(path, format!("writing EXR: {e}")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG whose IDAT chunk fails its CRC: the error names the chunk, not the decoder's
    /// debug print of its type's five fields.
    #[test]
    fn a_damaged_png_chunk_is_named_plainly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("damaged.png");
        let image =
            image::RgbaImage::from_fn(16, 8, |x, y| image::Rgba([x as u8, y as u8, 7, 255]));
        image.save(&path).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        let idat = bytes.windows(4).position(|w| w == b"IDAT").unwrap();
        let length = u32::from_be_bytes(bytes[idat - 4..idat].try_into().unwrap()) as usize;
        // The chunk's CRC, after its type and data.
        bytes[idat + 4 + length] ^= 0x5a;
        std::fs::write(&path, &bytes).unwrap();
        let error = read_picture(&path).unwrap_err().to_string();
        assert!(error.contains("CRC error"), "{error}");
        assert!(error.ends_with("while decoding IDAT chunk."), "{error}");
        assert!(!error.contains("ChunkType"), "{error}");
    }

    /// A picture claiming more than [`MAX_PICTURE_PIXELS`] is refused for its size before any
    /// decoding, in one line: a 40-byte TIFF header claiming 20000 x 20000 grey pixels (400
    /// Mpx, one 400 MB buffer, within the `image` crate's own limit).
    #[test]
    fn a_picture_above_the_pixel_limit_is_refused_before_decoding() {
        // Little-endian TIFF, one IFD of 8 entries (tag, type, count, value): width, height
        // (LONG), 8 bits a sample, no compression, black is zero, the strip at 8 (SHORT/LONG),
        // one sample a pixel, 16 bytes in the strip.
        let mut tiff = b"II*\0\x08\0\0\0".to_vec();
        let entries: [(u16, u16, u32); 8] = [
            (256, 4, 20_000),
            (257, 4, 20_000),
            (258, 3, 8),
            (259, 3, 1),
            (262, 3, 1),
            (273, 4, 8),
            (277, 3, 1),
            (279, 4, 16),
        ];
        tiff.extend((entries.len() as u16).to_le_bytes());
        for (tag, kind, value) in entries {
            tiff.extend(tag.to_le_bytes());
            tiff.extend(kind.to_le_bytes());
            tiff.extend(1u32.to_le_bytes());
            tiff.extend(value.to_le_bytes());
        }
        tiff.extend(0u32.to_le_bytes());
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("claims.tif");
        std::fs::write(&path, &tiff).unwrap();
        let refused = read_picture(&path).unwrap_err().to_string();
        assert!(
            refused.contains("a 20000x20000 picture is 400000000 pixels, above visphere's limit"),
            "{refused}"
        );
    }

    /// A picture whose decoded pixels pass the `image` crate's default single allocation of
    /// 512 MiB, well within visphere's limit, reads: a 16384 x 8200 RGBA PNG, 537 MB of pixels
    /// (it was refused, "Memory limit exceeded", as a 12000 x 6000 16-bit RGBA panorama was).
    #[test]
    fn pictures_over_512_mib_within_the_limit_read() {
        use image::ImageEncoder;
        let (width, height) = (16384u32, 8200u32);
        let mut rgba = vec![0u8; width as usize * height as usize * 4];
        // A few marked pixels, the last one among them.
        for (i, chunk) in rgba.chunks_exact_mut(4).enumerate().step_by(1_000_003) {
            chunk.copy_from_slice(&[(i % 251) as u8, 7, 9, 255]);
        }
        let last = rgba.len() - 4;
        rgba[last..].copy_from_slice(&[1, 2, 3, 4]);
        assert!(rgba.len() > 512 << 20);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("large.png");
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        image::codecs::png::PngEncoder::new_with_quality(
            file,
            image::codecs::png::CompressionType::Fast,
            image::codecs::png::FilterType::NoFilter,
        )
        .write_image(&rgba, width, height, image::ExtendedColorType::Rgba8)
        .unwrap();
        let Picture::Rgba8(read) = read_picture(&path).unwrap() else {
            panic!("an 8-bit picture");
        };
        assert_eq!((read.width, read.height), (width, height));
        let bytes: &[u8] = bytemuck::cast_slice(&read.pixels);
        assert!(bytes == rgba.as_slice(), "the pixels as written");
    }

    /// A 64 x 48 JPEG at `path` carrying EXIF orientation `orientation` (an APP1 segment with
    /// one IFD entry, tag 0x0112, after the start-of-image marker).
    fn jpeg_with_orientation(path: &Path, orientation: u16) {
        let (width, height) = (64, 48);
        let rgba: Vec<u8> = (0..width * height * 4).map(|i| (i % 251) as u8).collect();
        let plain = crate::io::jpeg::encode_rgba8(width, height, &rgba).unwrap();
        let mut tiff = b"II*\0\x08\0\0\0\x01\0".to_vec();
        tiff.extend(0x0112u16.to_le_bytes());
        tiff.extend(3u16.to_le_bytes());
        tiff.extend(1u32.to_le_bytes());
        tiff.extend(u32::from(orientation).to_le_bytes());
        tiff.extend(0u32.to_le_bytes());
        let mut app1 = b"Exif\0\0".to_vec();
        app1.extend(tiff);
        let mut file = plain[..2].to_vec();
        file.extend([0xFF, 0xE1]);
        file.extend(u16::try_from(app1.len() + 2).unwrap().to_be_bytes());
        file.extend(app1);
        file.extend(&plain[2..]);
        std::fs::write(path, file).unwrap();
    }

    /// A picture whose EXIF orientation turns it to its lens's size is said to be turned, with
    /// what to do, not advised to be imported at its stored size (which would squeeze the
    /// calibration); other mismatches keep their advice, chosen by the sizes' aspects.
    #[test]
    fn a_size_mismatch_names_the_exif_orientation_that_explains_it() {
        let dir = tempfile::tempdir().unwrap();
        let turned = dir.path().join("turned.jpg");
        jpeg_with_orientation(&turned, 6);
        let upright = dir.path().join("upright.jpg");
        jpeg_with_orientation(&upright, 1);
        assert_eq!(exif_orientation(&turned), Some(6));
        assert_eq!(exif_orientation(&upright), None);
        assert_eq!(
            read_picture(&turned).unwrap().size(),
            (64, 48),
            "the stored pixels"
        );
        let says = |path: &Path, lens: (u32, u32)| {
            explain_picture_size(path, Error::picture_size((64, 48), lens)).to_string()
        };
        let message = says(&turned, (48, 64));
        assert!(
            message.contains("EXIF orientation 6 shows it turned by 90°, as 48x64"),
            "{message}"
        );
        assert!(!message.contains("--size"), "{message}");
        assert!(says(&upright, (48, 64)).contains("turned by 90° against the calibration"));
        assert!(says(&turned, (640, 480)).contains("--size 64x48"));
        assert!(says(&turned, (100, 100)).contains("another aspect"));
        // Another error passes through as it is.
        let other = explain_picture_size(&turned, Error::InvalidInput("other".into()));
        assert_eq!(other.to_string(), "other");
    }

    #[test]
    fn rgb_pictures_read_as_opaque_rgba8_in_channel_order() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rgb.png");
        let rgb =
            image::RgbImage::from_fn(5, 3, |x, y| image::Rgb([x as u8 * 40, y as u8 * 90, 7]));
        image::DynamicImage::ImageRgb8(rgb.clone())
            .save(&path)
            .unwrap();
        let Picture::Rgba8(read) = read_picture(&path).unwrap() else {
            panic!("an 8-bit RGB picture reads as Rgba8");
        };
        assert_eq!((read.width, read.height), (5, 3));
        for (packed, p) in read.pixels.iter().zip(rgb.pixels()) {
            assert_eq!(packed.to_le_bytes(), [p.0[0], p.0[1], p.0[2], 255]);
        }
    }

    /// An EXR written and read on a rayon worker (on that thread alone, [`in_parallel`]) has the
    /// bytes and texels of one written and read on this thread (in parallel, for a layer above
    /// the threshold).
    ///
    /// [`in_parallel`]: crate::io::exr::in_parallel
    #[test]
    fn exr_pictures_have_the_same_bytes_written_and_read_in_parallel_or_not() {
        use crate::io::exr::{PARALLEL_MIN_PIXELS, in_parallel};
        let (width, height) = (301u32, 223u32);
        assert!(width as u64 * height as u64 >= PARALLEL_MIN_PIXELS);
        let pixels = (0..width * height)
            .map(|i| {
                let (x, y) = ((i % width) as f32, (i / width) as f32);
                [x / 7.0, (x * y).sin(), y * 0.25, 1.0 - x / 300.0]
            })
            .collect();
        let picture = Picture::Float(FloatImage {
            width,
            height,
            pixels,
            unit_range: false,
        });
        let dir = tempfile::tempdir().unwrap();
        let (parallel, sequential) = (dir.path().join("p.exr"), dir.path().join("s.exr"));
        assert!(in_parallel(u64::from(width * height)));
        write_picture_at_depth(&parallel, &picture, Overwrite::Refuse).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let read_on_worker = pool.install(|| {
            assert!(!in_parallel(u64::from(width * height)));
            write_picture_at_depth(&sequential, &picture, Overwrite::Refuse).unwrap();
            read_picture(&parallel).unwrap()
        });
        assert_eq!(
            std::fs::read(&parallel).unwrap(),
            std::fs::read(&sequential).unwrap()
        );
        let (Picture::Float(on_worker), Picture::Float(here), Picture::Float(written)) =
            (read_on_worker, read_picture(&sequential).unwrap(), picture)
        else {
            panic!("a float EXR reads as float");
        };
        assert_eq!(on_worker.pixels, written.pixels);
        assert_eq!(here.pixels, written.pixels);
        assert!(!in_parallel(PARALLEL_MIN_PIXELS - 1));
        // A thread marked as a pipeline's stage keeps its EXRs to itself; others do not.
        let marked = std::thread::spawn(|| {
            crate::io::exr::keep_exr_on_this_thread();
            in_parallel(PARALLEL_MIN_PIXELS)
        });
        assert!(!marked.join().unwrap());
        assert!(
            std::thread::spawn(|| in_parallel(PARALLEL_MIN_PIXELS))
                .join()
                .unwrap()
        );
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! TIFFs the `image` crate refuses, read with the `tiff` crate it decodes TIFF with: samples of
//! half, single or double float on one channel or more (a thermal camera's or a depth map's grey
//! float32, a VFX tool's half-float RGB), and grey with alpha that the `tiff` crate reports as
//! two bands (ImageMagick writes them so). One to four channels of unsigned integers or floats:
//! grey becomes R = G = B, a missing alpha 1. Floats give a float picture, 8-bit samples an
//! 8-bit one, wider integers a 16-bit one (normalised to [0, 1]).

use std::io::BufReader;
use std::path::Path;

use tiff::ColorType;
use tiff::decoder::{Decoder, DecodingResult, Limits};

use crate::error::{Error, Result};
use crate::io::picture::MAX_PICTURE_PIXELS;
use crate::picture::{Channels, FloatImage, PackedImage, Picture};

/// IFDs of a file [`check_entry_sizes`] reads at most (a picture's, and the pages after it).
const MAX_CHECKED_IFDS: usize = 64;

/// The bytes a value of TIFF field type `field_type` takes (`None` for a type TIFF 6 and BigTIFF
/// do not define, which decoders skip).
fn field_type_size(field_type: u64) -> Option<u64> {
    match field_type {
        1 | 2 | 6 | 7 => Some(1),
        3 | 8 => Some(2),
        4 | 9 | 11 | 13 => Some(4),
        5 | 10 | 12 | 16..=18 => Some(8),
        _ => None,
    }
}

/// Refuses a TIFF (classic or BigTIFF) one of whose IFD entries claims more bytes of values than
/// the whole file holds, which no written file can: the `tiff` crate (0.11.3) answers a text
/// entry beyond its buffer limit with a `dbg!` print on stderr before its error, so such a file
/// is refused here, in one line, before it reaches that crate (a fuzzed file's SamplesPerPixel
/// claimed 3,452,108,288 characters of 498 bytes). Walks the chain of IFDs, at most
/// [`MAX_CHECKED_IFDS`]; a file too short for its header or an IFD is left to the decoder, which
/// says so.
pub(crate) fn check_entry_sizes(path: &Path) -> Result<()> {
    use std::io::{Read, Seek, SeekFrom};
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let length = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut header = [0u8; 16];
    if file.read_exact(&mut header).is_err() {
        return Ok(());
    }
    let little = match &header[..2] {
        b"II" => true,
        b"MM" => false,
        _ => return Ok(()),
    };
    // An unsigned integer of the file's byte order, of `b`'s length (2, 4 or 8 bytes).
    let uint = |b: &[u8]| -> u64 {
        let digit = |value: u64, &byte: &u8| (value << 8) | u64::from(byte);
        if little {
            b.iter().rev().fold(0, digit)
        } else {
            b.iter().fold(0, digit)
        }
    };
    // Classic TIFF: 2-byte entry counts, 12-byte entries, 4-byte counts and offsets; BigTIFF:
    // 8-byte entry counts, 20-byte entries, 8-byte counts and offsets.
    let (big, mut ifd) = match uint(&header[2..4]) {
        42 => (false, uint(&header[4..8])),
        43 => (true, uint(&header[8..16])),
        _ => return Ok(()),
    };
    // The widths of an IFD's entry count, an entry, a value count and an offset.
    let (count_bytes, entry_bytes, field_bytes) = if big { (8, 20, 8) } else { (2, 12, 4) };
    let mut seen = Vec::new();
    while ifd != 0 && seen.len() < MAX_CHECKED_IFDS && !seen.contains(&ifd) {
        seen.push(ifd);
        let mut count = [0u8; 8];
        if file.seek(SeekFrom::Start(ifd)).is_err()
            || file.read_exact(&mut count[..count_bytes]).is_err()
        {
            return Ok(());
        }
        let entries = uint(&count[..count_bytes]);
        // No written IFD has more entries than classic TIFF's count can say.
        if entries > u64::from(u16::MAX) || entries * entry_bytes > length {
            return Ok(());
        }
        // The entries, then the next IFD's offset.
        let mut table = vec![0u8; (entries * entry_bytes) as usize + field_bytes];
        if file.read_exact(&mut table).is_err() {
            return Ok(());
        }
        let (entry_table, next) = table.split_at(table.len() - field_bytes);
        for entry in entry_table.chunks_exact(entry_bytes as usize) {
            let (tag, field_type) = (uint(&entry[..2]), uint(&entry[2..4]));
            let values = uint(&entry[4..4 + field_bytes]);
            if let Some(size) = field_type_size(field_type)
                && values.saturating_mul(size) > length
            {
                return Err(Error::format(
                    path,
                    format!(
                        "reading the picture: its TIFF tag {tag} claims {values} values of \
                         {size} bytes, more than the file's {length} bytes: a damaged TIFF"
                    ),
                ));
            }
        }
        ifd = uint(next);
    }
    Ok(())
}

/// The picture in the TIFF file at `path`, for a layout [`crate::io::picture`]'s reader
/// refused, and the channels the file holds.
pub(crate) fn read_other_tiff(path: &Path) -> Result<(Picture, Channels)> {
    let bad = |reason: String| Error::format(path, format!("reading the TIFF: {reason}"));
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut decoder = Decoder::new(BufReader::new(file)).map_err(|e| bad(e.to_string()))?;
    let (width, height) = decoder.dimensions().map_err(|e| bad(e.to_string()))?;
    let channels = match decoder.colortype().map_err(|e| bad(e.to_string()))? {
        ColorType::Gray(_) => 1,
        ColorType::GrayA(_) => 2,
        ColorType::RGB(_) => 3,
        ColorType::RGBA(_) => 4,
        ColorType::Multiband { num_samples, .. } if (1..=4).contains(&num_samples) => {
            usize::from(num_samples)
        }
        other => return Err(bad(format!("its colour type {other:?} is not read"))),
    };
    let pixels = u64::from(width) * u64::from(height);
    if pixels == 0 || pixels > MAX_PICTURE_PIXELS {
        return Err(bad(format!(
            "{width}x{height} pixels, outside visphere's limit of 1 to {MAX_PICTURE_PIXELS}"
        )));
    }
    // The decoded samples (at most 8 bytes each) and the RGBA picture made from them.
    let samples = pixels * channels as u64;
    crate::memory::ensure_available(samples * 8 + pixels * 16, || {
        format!("{}: the {width}x{height} picture", path.display())
    })?;
    let limits = {
        let mut limits = Limits::default();
        limits.decoding_buffer_size = usize::try_from(samples * 8).unwrap_or(usize::MAX);
        limits
    };
    let decoded = decoder
        .with_limits(limits)
        .read_image()
        .map_err(|e| bad(e.to_string()))?;
    // The samples as f32, and the depth they keep: 8-bit, integers to [0, 1], or float.
    enum Depth {
        Bytes,
        Unit,
        Float,
    }
    let (values, depth): (Vec<f32>, Depth) = match decoded {
        DecodingResult::U8(v) => (v.iter().map(|&s| f32::from(s)).collect(), Depth::Bytes),
        DecodingResult::U16(v) => (
            v.iter().map(|&s| f32::from(s) / 65535.0).collect(),
            Depth::Unit,
        ),
        DecodingResult::U32(v) => (
            v.iter()
                .map(|&s| (f64::from(s) / f64::from(u32::MAX)) as f32)
                .collect(),
            Depth::Unit,
        ),
        DecodingResult::F16(v) => (v.iter().map(|s| s.to_f32()).collect(), Depth::Float),
        DecodingResult::F32(v) => (v, Depth::Float),
        DecodingResult::F64(v) => (v.iter().map(|&s| s as f32).collect(), Depth::Float),
        _ => return Err(bad("signed or 64-bit integer samples are not read".into())),
    };
    if values.len() as u64 != samples {
        return Err(bad(format!(
            "{} samples for {width}x{height} pixels of {channels} channels",
            values.len()
        )));
    }
    let opaque = if matches!(depth, Depth::Bytes) {
        255.0
    } else {
        1.0
    };
    let pixels = values.chunks_exact(channels).map(|p| match *p {
        [g] => [g, g, g, opaque],
        [g, a] => [g, g, g, a],
        [r, g, b] => [r, g, b, opaque],
        [r, g, b, a] => [r, g, b, a],
        _ => unreachable!("1 to 4 channels"),
    });
    let held = Channels {
        grey: channels <= 2,
        alpha: channels % 2 == 0,
    };
    let picture = match depth {
        Depth::Bytes => Picture::Rgba8(PackedImage {
            width,
            height,
            pixels: pixels
                .map(|p| u32::from_le_bytes(p.map(|c| c as u8)))
                .collect(),
        }),
        Depth::Unit | Depth::Float => {
            let unit_range = matches!(depth, Depth::Unit);
            let image = FloatImage {
                width,
                height,
                pixels: pixels.collect(),
                unit_range,
            };
            if unit_range {
                Picture::Rgba16(image)
            } else {
                Picture::Float(image)
            }
        }
    };
    Ok((picture, held))
}

/// Writes `grey` (`width * height` float samples) atomically as a one-channel float32 TIFF:
/// a depth map stays a depth map (the `image` crate writes float TIFF as RGB or RGBA only).
pub(crate) fn write_grey_float_tiff(
    path: &Path,
    width: u32,
    height: u32,
    grey: &[f32],
    overwrite: crate::io::atomic::Overwrite,
) -> Result<()> {
    crate::io::atomic::write_atomically(path, overwrite, |w| {
        let bad = |e: tiff::TiffError| Error::format(path, format!("writing the TIFF: {e}"));
        let mut encoder = tiff::encoder::TiffEncoder::new(w).map_err(bad)?;
        encoder
            .write_image::<tiff::encoder::colortype::Gray32Float>(width, height, grey)
            .map_err(bad)
    })
}

#[cfg(test)]
mod tests {
    use tiff::encoder::TiffEncoder;
    use tiff::encoder::colortype::{self, ColorType as EncodedColour};
    use tiff::tags::{PhotometricInterpretation, SampleFormat};

    use crate::io::picture::read_picture;
    use crate::picture::Picture;

    /// A TIFF whose IFD entry claims more bytes than the file (SamplesPerPixel as text of
    /// 3,452,108,288 characters, as a fuzzed file had it; classic and BigTIFF, both byte
    /// orders) is refused in one line naming the tag, before the `tiff` crate prints its
    /// `dbg!`; a whole TIFF of the encoder's, with its pages after the first, still reads.
    #[test]
    fn an_entry_claiming_more_than_the_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let classic = |little: bool| {
            let w16 = |v: u16| {
                if little {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                }
            };
            let w32 = |v: u32| {
                if little {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                }
            };
            let mut b = if little {
                b"II".to_vec()
            } else {
                b"MM".to_vec()
            };
            b.extend(w16(42));
            b.extend(w32(8));
            b.extend(w16(2));
            for (tag, field_type, count, value) in [(256, 3, 1, 4), (277, 2, 3_452_108_288, 0)] {
                b.extend(w16(tag));
                b.extend(w16(field_type));
                b.extend(w32(count));
                b.extend(w32(value));
            }
            b.extend(w32(0));
            b
        };
        let mut big = b"II".to_vec();
        big.extend(43u16.to_le_bytes());
        big.extend(8u16.to_le_bytes());
        big.extend(0u16.to_le_bytes());
        big.extend(16u64.to_le_bytes());
        big.extend(1u64.to_le_bytes());
        big.extend(277u16.to_le_bytes());
        big.extend(2u16.to_le_bytes());
        big.extend(3_452_108_288u64.to_le_bytes());
        big.extend(0u64.to_le_bytes());
        big.extend(0u64.to_le_bytes());
        for (name, bytes) in [
            ("le.tif", classic(true)),
            ("be.tif", classic(false)),
            ("big.tif", big),
        ] {
            let path = dir.path().join(name);
            std::fs::write(&path, &bytes).unwrap();
            let error = read_picture(&path).unwrap_err().to_string();
            let says = format!(
                "reading the picture: its TIFF tag 277 claims 3452108288 values of 1 bytes, more \
                 than the file's {} bytes: a damaged TIFF",
                bytes.len()
            );
            assert!(error.ends_with(&says), "{name}: {error}");
        }
        let path = dir.path().join("pages.tif");
        let mut encoder = TiffEncoder::new(std::fs::File::create(&path).unwrap()).unwrap();
        for _ in 0..3 {
            encoder
                .write_image::<colortype::RGB8>(3, 2, &[7u8; 18])
                .unwrap();
        }
        drop(encoder);
        assert!(matches!(read_picture(&path), Ok(Picture::Rgba8(_))));
    }

    /// Grey and alpha, 8 bits each, with no ExtraSamples tag: the `tiff` crate reports two bands
    /// (ImageMagick's grey-and-alpha TIFFs read so).
    struct TwoBands8;
    impl EncodedColour for TwoBands8 {
        type Inner = u8;
        const TIFF_VALUE: PhotometricInterpretation = PhotometricInterpretation::BlackIsZero;
        const BITS_PER_SAMPLE: &'static [u16] = &[8, 8];
        const SAMPLE_FORMAT: &'static [SampleFormat] = &[SampleFormat::Uint, SampleFormat::Uint];
        fn horizontal_predict(_: &[u8], _: &mut Vec<u8>) {
            unreachable!("no predictor")
        }
    }

    /// TIFFs written by the `tiff` crate's encoder that the `image` crate refuses, read through
    /// `read_picture`: grey float32 (a thermal camera's, a depth map's), RGB float64, two-band
    /// grey and alpha; every sample where it was written, grey on R, G and B.
    #[test]
    fn tiffs_the_image_crate_refuses_are_read_at_their_depth() {
        let dir = tempfile::tempdir().unwrap();
        let (width, height) = (5u32, 3u32);
        let count = (width * height) as usize;
        let write = |name: &str, encode: &dyn Fn(&mut TiffEncoder<std::fs::File>)| {
            let path = dir.path().join(name);
            encode(&mut TiffEncoder::new(std::fs::File::create(&path).unwrap()).unwrap());
            assert!(
                image::open(&path).is_err(),
                "{name}: the image crate reads it now"
            );
            read_picture(&path).unwrap()
        };

        let grey: Vec<f32> = (0..count).map(|i| i as f32 * 1.5 - 4.0).collect();
        let picture = write("grey.tif", &|e| {
            e.write_image::<colortype::Gray32Float>(width, height, &grey)
                .unwrap();
        });
        let Picture::Float(image) = picture else {
            panic!("grey float32: {picture:?}")
        };
        assert_eq!((image.width, image.height), (width, height));
        assert!(!image.unit_range);
        for (pixel, g) in image.pixels.iter().zip(&grey) {
            assert_eq!(*pixel, [*g, *g, *g, 1.0]);
        }

        let rgb: Vec<f64> = (0..3 * count).map(|i| i as f64 / 7.0 - 1.0).collect();
        let picture = write("rgb64.tif", &|e| {
            e.write_image::<colortype::RGB64Float>(width, height, &rgb)
                .unwrap();
        });
        let Picture::Float(image) = picture else {
            panic!("RGB float64: {picture:?}")
        };
        for (pixel, c) in image.pixels.iter().zip(rgb.chunks_exact(3)) {
            assert_eq!(*pixel, [c[0] as f32, c[1] as f32, c[2] as f32, 1.0]);
        }

        let bands: Vec<u8> = (0..2 * count).map(|i| (i * 13 % 256) as u8).collect();
        let picture = write("grey-alpha.tif", &|e| {
            e.write_image::<TwoBands8>(width, height, &bands).unwrap();
        });
        let Picture::Rgba8(image) = picture else {
            panic!("two bands: {picture:?}")
        };
        for (pixel, b) in image.pixels.iter().zip(bands.chunks_exact(2)) {
            assert_eq!(pixel.to_le_bytes(), [b[0], b[0], b[0], b[1]]);
        }
    }
}

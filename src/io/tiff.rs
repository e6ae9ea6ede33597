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
use crate::picture::{FloatImage, PackedImage, Picture};

/// The picture in the TIFF file at `path`, for a layout [`crate::io::picture`]'s reader refused.
pub(crate) fn read_other_tiff(path: &Path) -> Result<Picture> {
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
    Ok(match depth {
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
    })
}

#[cfg(test)]
mod tests {
    use tiff::encoder::TiffEncoder;
    use tiff::encoder::colortype::{self, ColorType as EncodedColour};
    use tiff::tags::{PhotometricInterpretation, SampleFormat};

    use crate::io::picture::read_picture;
    use crate::picture::Picture;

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

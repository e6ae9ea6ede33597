// SPDX-License-Identifier: MIT OR Apache-2.0
//! JPEG through libjpeg-turbo's code, as the `mozjpeg` crate builds it (its SIMD where `nasm`
//! was present at build time): baseline encoding of RGBA8 rows and decoding straight into packed
//! RGBA8, the batch's per-picture cost outside the sampling. About 17 ms each way for a 4K
//! frame here, as fast as OpenCV's libjpeg-turbo (`benches/codec.rs`).
//!
//! libjpeg reports errors by unwinding (the error managers, the crate's for the encoder and
//! `crate::fast::jpeg_errors`'s for the decoder, resume an unwind without the panic hook); both
//! functions catch it and return `None` or an error, so a bad file never takes the process
//! down. Warnings are silent but for the decoder's that say image data is missing or wrong: such
//! a file is an error (`DamagedJpeg`), not a picture with a grey band.

use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::fast::jpeg_errors::{self, Damage};
use crate::picture::PackedImage;

/// Quality of every JPEG visphere writes, on libjpeg's 1-100 scale (chroma subsampled 4:2:0).
pub const JPEG_QUALITY: u8 = 90;

/// Interleaved RGBA8 rows (`width * height * 4` bytes; alpha dropped) as a baseline JPEG at
/// [`JPEG_QUALITY`], chroma 4:2:0 (libjpeg's and OpenCV's default), with the speed-first
/// settings (no trellis quantisation, no progressive scans). Errors name what is wrong with the
/// input; the caller adds the path.
pub(crate) fn encode_rgba8(width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>, String> {
    encode(
        width,
        height,
        rgba,
        mozjpeg::ColorSpace::JCS_EXT_RGBA,
        "RGBA",
        4,
    )
}

/// Grey rows (`width * height` bytes) as a one-channel baseline JPEG, as [`encode_rgba8`]
/// otherwise.
pub(crate) fn encode_grey8(width: u32, height: u32, grey: &[u8]) -> Result<Vec<u8>, String> {
    encode(
        width,
        height,
        grey,
        mozjpeg::ColorSpace::JCS_GRAYSCALE,
        "grey",
        1,
    )
}

fn encode(
    width: u32,
    height: u32,
    rows: &[u8],
    colour_space: mozjpeg::ColorSpace,
    what: &str,
    bytes_per_pixel: usize,
) -> Result<Vec<u8>, String> {
    if width > 65_535 || height > 65_535 {
        return Err(format!("{width}x{height} is beyond JPEG's 65535 px"));
    }
    let expected = width as usize * height as usize * bytes_per_pixel;
    if rows.len() != expected || expected == 0 {
        return Err(format!(
            "{width}x{height} {what} needs {expected} bytes, got {}",
            rows.len()
        ));
    }
    // With the size and length checked, no libjpeg error is expected; any is caught.
    let encoded = catch_unwind(|| {
        let mut encoder = mozjpeg::Compress::new(colour_space);
        encoder.set_size(width as usize, height as usize);
        encoder.set_fastest_defaults();
        encoder.set_quality(f32::from(JPEG_QUALITY));
        if bytes_per_pixel > 1 {
            encoder.set_chroma_sampling_pixel_sizes((2, 2), (2, 2));
        }
        let mut started = encoder.start_compress(Vec::with_capacity(expected / 16))?;
        started.write_scanlines(rows)?;
        started.finish()
    });
    match encoded {
        Ok(Ok(bytes)) => Ok(bytes),
        Ok(Err(e)) => Err(format!("encoding the JPEG: {e}")),
        Err(_) => Err("encoding the JPEG: libjpeg failed".into()),
    }
}

/// An 8-bit picture as the JPEG visphere writes for it ([`JPEG_QUALITY`], 4:2:0, alpha
/// dropped), in memory: the encoding alone, without the file, its `fsync` and the move into
/// place that [`crate::io::picture::write_picture_at_depth`] adds (`benches/codec.rs` times both
/// beside OpenCV's `imencode` and `imwrite`). An empty or over-large picture is an
/// [`Error::InvalidInput`](crate::error::Error::InvalidInput).
pub fn encode_packed(picture: &PackedImage) -> crate::error::Result<Vec<u8>> {
    let rgba: &[u8] = bytemuck::cast_slice(&picture.pixels);
    encode_rgba8(picture.width, picture.height, rgba).map_err(crate::error::Error::InvalidInput)
}

/// [`decode_rgba8_reusing`] into a new buffer.
#[cfg(test)]
pub(crate) fn decode_rgba8(bytes: &[u8]) -> Option<PackedImage> {
    decode_rgba8_reusing(bytes, Vec::new()).ok().flatten()
}

/// A JPEG file whose image data libjpeg found missing or wrong ([`Damage`]): it would have
/// decoded it with grey or garbage blocks and only a warning.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct DamagedJpeg(pub(crate) Damage);

impl std::fmt::Display for DamagedJpeg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self.0 {
            Damage::EndedEarly => {
                "its image data ends before its last pixel: a truncated or corrupt JPEG \
                 (libjpeg-turbo: premature end of data segment)"
            }
            Damage::BadCode => {
                "its image data is corrupt: a damaged JPEG (libjpeg-turbo: bad Huffman code)"
            }
            Damage::LostRestart => {
                "its image data is corrupt: a damaged JPEG (libjpeg-turbo: a restart marker \
                 out of sequence)"
            }
        })
    }
}

/// A JPEG file's bytes decoded to packed RGBA8 (alpha 255); `Ok(None)` where this path does not
/// apply or fails: not starting with SOI, a colour space other than YCbCr or greyscale (CMYK,
/// whose data libjpeg reads through first for damage, [`check_cmyk_data`]), or any libjpeg
/// error (the caller then reads the file through the `image` crate, which reports what is wrong
/// with it); [`DamagedJpeg`] where libjpeg warns that image data is missing or wrong (cut
/// short, libjpeg decodes it with grey for the missing blocks and the `image` crate with its own
/// filling, neither with an error; `crate::fast::jpeg_errors`). A file that lacks only its end
/// marker, or has data after it, decodes whole. The texels go into `buffer`'s memory where it
/// holds enough (a batch's pictures of one size then decode with no allocation and no page
/// faults), else into a new buffer.
pub(crate) fn decode_rgba8_reusing(
    bytes: &[u8],
    buffer: Vec<u32>,
) -> Result<Option<PackedImage>, DamagedJpeg> {
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return Ok(None);
    }
    // The closure owns nothing that an unwind could leave half-changed: `pixels` is dropped
    // with it.
    let (decoded, damage) = jpeg_errors::with_damage_recorded(|| {
        catch_unwind(AssertUnwindSafe(|| -> Option<PackedImage> {
            let decoder = mozjpeg::Decompress::with_err(jpeg_errors::error_manager())
                .from_mem(bytes)
                .ok()?;
            use mozjpeg::ColorSpace as C;
            // A header may claim up to 65535 x 65535 pixels (17 GB as RGBA): beyond the picture
            // limit nothing is allocated, and the `image` crate's limits answer instead.
            let (width, height) = decoder.size();
            if (width as u64) * (height as u64) > crate::io::picture::MAX_PICTURE_PIXELS {
                return None;
            }
            if matches!(decoder.color_space(), C::JCS_CMYK | C::JCS_YCCK) {
                // The `image` crate decodes these to RGB; libjpeg reads them through once
                // before it, a row at a time, only to see whether their data is whole (a
                // second decode, for a colour space cameras do not write).
                check_cmyk_data(decoder);
                return None;
            }
            if !matches!(decoder.color_space(), C::JCS_YCbCr | C::JCS_GRAYSCALE) {
                return None;
            }
            let mut started = decoder.rgba().ok()?;
            // RGBA bytes in memory order are the packed u32s on a little-endian machine; read
            // straight into them (no zeroed buffer first).
            if !cfg!(target_endian = "little") {
                return None;
            }
            let count = width.checked_mul(height)?;
            let pixels = if buffer.capacity() >= count {
                // A buffer of this size already holds a picture's texels: resizing it writes
                // nothing, and the decoder overwrites them all.
                let mut pixels = buffer;
                pixels.resize(count, 0);
                if started.read_scanlines_into(&mut pixels).ok()?.len() != count {
                    return None;
                }
                pixels
            } else {
                started.read_scanlines::<u32>().ok()?
            };
            if pixels.len() != count {
                return None;
            }
            started.finish().ok()?;
            Some(PackedImage {
                width: u32::try_from(width).ok()?,
                height: u32::try_from(height).ok()?,
                pixels,
            })
        }))
    });
    if let Some(damage) = damage {
        return Err(DamagedJpeg(damage));
    }
    Ok(decoded.ok().flatten())
}

/// Decodes a CMYK or YCCK file's data as CMYK, a row at a time, and drops it: libjpeg's
/// warnings of damage are recorded on the way ([`jpeg_errors::with_damage_recorded`]).
fn check_cmyk_data(decoder: mozjpeg::Decompress<&[u8]>) {
    let Ok(mut started) = decoder.to_colorspace(mozjpeg::ColorSpace::JCS_CMYK) else {
        return;
    };
    let mut row = vec![[0u8; 4]; started.width()];
    for _ in 0..started.height() {
        if started.read_scanlines_into(&mut row).is_err() {
            return;
        }
    }
    let _ = started.finish();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_claiming_a_huge_picture_is_refused_without_a_panic() {
        // SOI, a baseline SOF0 of 65000 x 65000 with three components, EOI: no picture data.
        let mut bytes = vec![0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x11, 0x08];
        bytes.extend_from_slice(&65000u16.to_be_bytes());
        bytes.extend_from_slice(&65000u16.to_be_bytes());
        bytes.extend_from_slice(&[0x03, 0x01, 0x22, 0x00, 0x02, 0x11, 0x01, 0x03, 0x11, 0x01]);
        bytes.extend_from_slice(&[0xFF, 0xD9]);
        assert!(decode_rgba8(&bytes).is_none());
    }

    fn ramp(width: u32, height: u32) -> Vec<u8> {
        (0..width * height)
            .flat_map(|i| {
                let (x, y) = (i % width, i / width);
                [(x * 2) as u8, (y * 3) as u8, 128, (i % 7) as u8]
            })
            .collect()
    }

    #[test]
    fn a_picture_encodes_in_memory_as_its_bytes_do_and_an_empty_one_is_refused() {
        let (width, height) = (45, 29);
        let bytes = ramp(width, height);
        let picture = PackedImage {
            width,
            height,
            pixels: bytes
                .chunks_exact(4)
                .map(|p| u32::from_le_bytes([p[0], p[1], p[2], p[3]]))
                .collect(),
        };
        assert_eq!(
            encode_packed(&picture).unwrap(),
            encode_rgba8(width, height, &bytes).unwrap()
        );
        let empty = PackedImage {
            width: 0,
            height: 0,
            pixels: Vec::new(),
        };
        let error = encode_packed(&empty).unwrap_err().to_string();
        assert!(error.contains("0x0 RGBA needs 0 bytes"), "{error}");
    }

    #[test]
    fn decodes_what_it_encodes_faithfully_and_opaque() {
        let (width, height) = (96u32, 64u32);
        let rgba = ramp(width, height);
        let bytes = encode_rgba8(width, height, &rgba).unwrap();
        let decoded = decode_rgba8(&bytes).expect("a complete YCbCr JPEG");
        assert_eq!((decoded.width, decoded.height), (width, height));
        // The same file through the `image` crate (zune-jpeg): the two decoders agree closely
        // (their chroma upsampling differs by rounding).
        let reference = image::load_from_memory(&bytes).unwrap().to_rgb8();
        let mut worst = 0;
        for (packed, p) in decoded.pixels.iter().zip(reference.pixels()) {
            let b = packed.to_le_bytes();
            assert_eq!(b[3], 255, "JPEG keeps no alpha");
            for (&x, &y) in b.iter().zip(&p.0) {
                worst = worst.max(x.abs_diff(y));
            }
        }
        assert!(worst <= 3, "decoders differ by {worst}");
    }

    #[test]
    fn decoding_into_a_used_buffer_gives_the_same_picture() {
        let (width, height) = (96u32, 64u32);
        let bytes = encode_rgba8(width, height, &ramp(width, height)).unwrap();
        let fresh = decode_rgba8(&bytes).expect("a complete YCbCr JPEG");
        // Larger, of the same size and smaller than the picture, full of other texels.
        for len in [96 * 64 + 100, 96 * 64, 10] {
            let used = vec![0xdead_beef_u32; len];
            let reused = decode_rgba8_reusing(&bytes, used).ok().flatten();
            assert_eq!(reused, Some(fresh.clone()), "a used buffer of {len}");
        }
    }

    #[test]
    fn greyscale_reads_as_grey_rgba() {
        let grey = image::GrayImage::from_fn(40, 24, |x, y| image::Luma([(x * 5 + y) as u8]));
        let mut bytes = Vec::new();
        image::DynamicImage::ImageLuma8(grey)
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Jpeg,
            )
            .unwrap();
        let decoded = decode_rgba8(&bytes).expect("a greyscale JPEG");
        assert!(decoded.pixels.iter().all(|p| {
            let [r, g, b, a] = p.to_le_bytes();
            r == g && g == b && a == 255
        }));
    }

    /// Grey rows encode as a one-channel JPEG (libjpeg's header says grey) that decodes to
    /// them within JPEG's loss; a wrong length is refused.
    #[test]
    fn grey_rows_encode_as_one_channel() {
        let (width, height) = (48u32, 32u32);
        let grey: Vec<u8> = (0..width * height)
            .map(|i| (i % 200) as u8 / 2 + 40)
            .collect();
        let bytes = encode_grey8(width, height, &grey).unwrap();
        let decoder = mozjpeg::Decompress::new_mem(&bytes).unwrap();
        assert_eq!(decoder.color_space(), mozjpeg::ColorSpace::JCS_GRAYSCALE);
        let decoded = decode_rgba8(&bytes).expect("a grey JPEG");
        let worst = decoded
            .pixels
            .iter()
            .zip(&grey)
            .map(|(p, g)| p.to_le_bytes()[0].abs_diff(*g))
            .max()
            .unwrap();
        assert!(worst <= 12, "{worst}");
        assert!(encode_grey8(width, height, &grey[1..]).is_err());
    }

    #[test]
    fn foreign_bytes_take_the_fallback() {
        assert_eq!(decode_rgba8_reusing(b"not a jpeg", Vec::new()), Ok(None));
        // Valid framing around garbage: libjpeg's error is caught.
        let mut garbage = vec![0xFF, 0xD8];
        garbage.extend(std::iter::repeat_n(0x55, 100));
        garbage.extend([0xFF, 0xD9]);
        assert_eq!(decode_rgba8_reusing(&garbage, Vec::new()), Ok(None));
    }

    /// The file cut after each of its bytes: never a picture other than the whole file's. Cut
    /// inside its image data (or its scan's header), it is [`DamagedJpeg`], ended early (libjpeg
    /// and the `image` crate alike would have filled the missing blocks, grey or otherwise,
    /// without an error); cut in its headers, the fallback, whose decoder refuses it too; cut
    /// just before its end marker, or with data after that marker, the whole picture.
    #[test]
    fn a_file_cut_anywhere_is_refused_or_whole() {
        let (width, height) = (48u32, 40u32);
        let bytes = encode_rgba8(width, height, &ramp(width, height)).unwrap();
        let whole = decode_rgba8(&bytes).expect("the whole file decodes");
        // The first scan's data starts after the SOS segment's header (FF DA, its length).
        let sos = bytes
            .windows(2)
            .position(|w| w == [0xFF, 0xDA])
            .expect("a scan");
        let data_start =
            sos + 2 + usize::from(u16::from_be_bytes([bytes[sos + 2], bytes[sos + 3]]));
        let mut incomplete = 0;
        for cut in 0..bytes.len() - 2 {
            let part = &bytes[..cut];
            match decode_rgba8_reusing(part, Vec::new()) {
                Ok(Some(picture)) => assert_eq!(picture, whole, "cut at {cut} of {}", bytes.len()),
                Ok(None) => {
                    assert!(
                        cut <= data_start,
                        "cut at {cut}, in the data from {data_start}"
                    );
                    assert!(
                        image::load_from_memory(part).is_err(),
                        "cut at {cut}: the fallback decodes it"
                    );
                }
                Err(DamagedJpeg(Damage::EndedEarly)) => {
                    assert!(cut > sos, "cut at {cut}, before the scan at {sos}");
                    incomplete += 1;
                }
                Err(other) => panic!("cut at {cut}: {other}"),
            }
        }
        // Every cut inside the data but the last few bytes, whose bits may be padding.
        assert!(
            incomplete + 8 >= bytes.len() - 2 - data_start,
            "{incomplete}"
        );
        let without_end = &bytes[..bytes.len() - 2];
        assert_eq!(
            decode_rgba8(without_end),
            Some(whole.clone()),
            "no end marker"
        );
        let mut with_tail = bytes.clone();
        with_tail.extend_from_slice(b"trailing bytes after the end marker");
        assert_eq!(decode_rgba8(&with_tail), Some(whole));
    }

    /// Bytes of the image data overwritten (three at a time, 300 files): libjpeg's warnings of
    /// damage are errors (in so small a file almost all are the decoder running out of data,
    /// desynchronised); the other files decode (their corruption reads as valid codes, which
    /// nothing can tell from a picture) or take the fallback. And 16 one-bits where the first
    /// block's code begins (a stuffed 0xFF 0x00 twice), a code no Huffman table may hold: a bad
    /// code.
    #[test]
    fn damaged_image_data_is_refused_where_libjpeg_sees_it() {
        let (width, height) = (48u32, 40u32);
        let bytes = encode_rgba8(width, height, &ramp(width, height)).unwrap();
        let sos = bytes.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap();
        let data_start =
            sos + 2 + usize::from(u16::from_be_bytes([bytes[sos + 2], bytes[sos + 3]]));
        let data = bytes.len() - 2 - data_start;
        let mut state = 0x2545_f491_u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 33) as usize
        };
        let (mut ended, mut bad_code, mut decoded) = (0, 0, 0);
        for _ in 0..300 {
            let mut damaged = bytes.clone();
            for _ in 0..3 {
                damaged[data_start + next() % data] = next() as u8;
            }
            match decode_rgba8_reusing(&damaged, Vec::new()) {
                Err(DamagedJpeg(Damage::EndedEarly)) => ended += 1,
                Err(DamagedJpeg(Damage::BadCode)) => bad_code += 1,
                Err(DamagedJpeg(Damage::LostRestart)) => panic!("no restart markers here"),
                Ok(Some(_)) => decoded += 1,
                Ok(None) => {}
            }
        }
        eprintln!("ended early {ended}, bad code {bad_code}, decoded {decoded} of 300");
        assert!(ended > 200 && decoded > 0, "{ended} {bad_code} {decoded}");
        let mut ones = bytes.clone();
        ones.splice(data_start..data_start, [0xFF, 0x00, 0xFF, 0x00]);
        assert_eq!(
            decode_rgba8_reusing(&ones, Vec::new()),
            Err(DamagedJpeg(Damage::BadCode))
        );
    }

    /// A CMYK JPEG takes the fallback (the `image` crate converts it to RGB) when whole, and is
    /// refused when cut short, which the fallback would have filled in without an error.
    #[test]
    fn a_cmyk_file_is_checked_before_the_fallback() {
        let (width, height) = (40usize, 32usize);
        let cmyk: Vec<u8> = (0..width * height * 4)
            .map(|i| (i * 13 % 251) as u8)
            .collect();
        let bytes = catch_unwind(|| {
            let mut encoder = mozjpeg::Compress::new(mozjpeg::ColorSpace::JCS_CMYK);
            encoder.set_size(width, height);
            encoder.set_quality(90.0);
            let mut started = encoder.start_compress(Vec::new())?;
            started.write_scanlines(&cmyk)?;
            started.finish()
        })
        .unwrap()
        .unwrap();
        assert_eq!(decode_rgba8_reusing(&bytes, Vec::new()), Ok(None));
        let fallback = image::load_from_memory(&bytes).expect("the image crate reads CMYK");
        assert_eq!((fallback.width(), fallback.height()), (40, 32));
        let cut = &bytes[..bytes.len() * 7 / 10];
        assert!(
            image::load_from_memory(cut).is_ok(),
            "the fallback fills it in"
        );
        assert_eq!(
            decode_rgba8_reusing(cut, Vec::new()),
            Err(DamagedJpeg(Damage::EndedEarly))
        );
    }

    #[test]
    fn refuses_sizes_and_lengths_it_cannot_encode() {
        assert!(
            encode_rgba8(70_000, 1, &[0; 280_000])
                .unwrap_err()
                .contains("65535")
        );
        assert!(
            encode_rgba8(4, 4, &[0; 60])
                .unwrap_err()
                .contains("64 bytes")
        );
    }
}

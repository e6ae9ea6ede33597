// SPDX-License-Identifier: MIT OR Apache-2.0
//! What every EXR file visphere reads or writes shares: the encodings (lossless, blocks in
//! increasing order, so that the same picture gives the same bytes), the reader of RGBA layers
//! (pictures, vector maps, LUTs, ST maps), and when exr may use threads of its own
//! ([`in_parallel`]).

use std::path::Path;

use glam::Vec4;

use crate::error::Result;

/// Lossless EXR compression with blocks in increasing order, so the same picture gives the same
/// bytes run after run (exr's `FAST_LOSSLESS` writes compressed blocks in completion order).
pub(crate) const FAST_LOSSLESS: exr::prelude::Encoding = exr::prelude::Encoding {
    line_order: exr::prelude::LineOrder::Increasing,
    ..exr::prelude::Encoding::FAST_LOSSLESS
};
/// As [`FAST_LOSSLESS`], for `SMALL_FAST_LOSSLESS` (f16 maps).
pub(crate) const SMALL_FAST_LOSSLESS: exr::prelude::Encoding = exr::prelude::Encoding {
    line_order: exr::prelude::LineOrder::Increasing,
    ..exr::prelude::Encoding::SMALL_FAST_LOSSLESS
};

/// Layers below this many texels are read and written on the calling thread ([`in_parallel`]).
pub const PARALLEL_MIN_PIXELS: u64 = 1 << 16;

/// Whether exr should compress or decompress a layer of `pixels` texels in parallel: on a thread
/// that is neither a rayon worker nor marked by [`keep_exr_on_this_thread`], for a layer of at
/// least [`PARALLEL_MIN_PIXELS`]. Each parallel read or write builds a rayon pool of its
/// own, one thread a core, and drops it at the end (300 EXR pictures of 96 x 64 through
/// `rectify` spawned 1,205 threads: `benches/exr_batch.py`). On a rayon worker that pool
/// oversubscribes the cores the worker's own pool already fills, and below
/// [`PARALLEL_MIN_PIXELS`] it costs more than its blocks save. The bytes are the same either
/// way: the blocks are written in increasing order (`FAST_LOSSLESS`).
pub fn in_parallel(pixels: u64) -> bool {
    rayon::current_thread_index().is_none()
        && !ON_THIS_THREAD_ONLY.get()
        && pixels >= PARALLEL_MIN_PIXELS
}

thread_local! {
    /// Set by [`keep_exr_on_this_thread`].
    static ON_THIS_THREAD_ONLY: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// From now on, this thread reads and writes EXR files on itself alone ([`in_parallel`]
/// says no). For the stages of a pipeline that fill the cores between them, such as a batch's
/// decoder and encoders, which are threads of their own rather than rayon workers. One picture
/// alone is faster with exr's pool, a batch without it (`benches/exr_batch.py`; the figures
/// are in the README, "EXR on the calling thread").
pub fn keep_exr_on_this_thread() {
    ON_THIS_THREAD_ONLY.set(true);
}

/// exr's writer for a layer of `pixels` texels, made sequential unless [`in_parallel`].
pub(crate) fn writer<'img, L, F>(
    writer: exr::image::write::WriteImageWithOptions<'img, L, F>,
    pixels: u64,
) -> exr::image::write::WriteImageWithOptions<'img, L, F>
where
    L: exr::image::write::layers::WritableLayers<'img>,
    F: FnMut(f64),
{
    if in_parallel(pixels) {
        writer
    } else {
        writer.non_parallel()
    }
}

/// How many times a file's own size its layers may decode to before [`require_chunks_present`]
/// reads its chunks first: float directions and pictures compress a few times at most, a
/// hostile header claims anything.
const DECODED_PER_FILE_BYTE_UNCHECKED: u64 = 16;

/// An error unless every chunk the file's offset tables promise is in the file, read (not
/// decompressed) before the texels are allocated, where the largest layer's `largest_pixels`
/// would decode to over [`DECODED_PER_FILE_BYTE_UNCHECKED`] times the file's size: a 1.4 KB
/// file (the `vector_map` fuzz target's) whose header claims 2^28 pixels had the reader fill 4
/// GB of texels (4-5 s, 4.2 GB resident) before it found the chunks missing.
fn require_chunks_present(path: &Path, file_bytes: u64, largest_pixels: u64) -> Result<()> {
    let decoded = crate::memory::bytes_of(largest_pixels, 16);
    if decoded <= file_bytes.saturating_mul(DECODED_PER_FILE_BYTE_UNCHECKED) {
        return Ok(());
    }
    let file = std::fs::File::open(path).map_err(|e| crate::error::Error::io(path, e))?;
    let missing =
        |e: exr::error::Error| crate::error::Error::format(path, format!("reading EXR: {e}"));
    let chunks = exr::block::read(std::io::BufReader::new(file), false)
        .and_then(|reader| reader.all_chunks(false))
        .map_err(missing)?;
    for chunk in chunks {
        // A flat block holds at least one pixel, which no compression writes in 0 bytes; the
        // exr crate decodes an empty DWA chunk as zeros of the block's claimed size (an 11.5-KB
        // file claiming 2,687,008 x 32 texels decoded to 86 Mpx of them in 2.2 s and 1.4 GB,
        // the `vector_map` fuzz target's slow input).
        let empty = match &chunk.map_err(missing)?.compressed_block {
            exr::block::chunk::CompressedBlock::ScanLine(block) => block
                .compressed_pixels_le
                .is_empty()
                .then(|| format!("the chunk of line {}", block.y_coordinate)),
            exr::block::chunk::CompressedBlock::Tile(block) => block
                .compressed_pixels_le
                .is_empty()
                .then(|| format!("the chunk of tile {:?}", block.coordinates.tile_index)),
            _ => None,
        };
        if let Some(which) = empty {
            return Err(crate::error::Error::format(
                path,
                format!("reading EXR: {which} holds no bytes (is the file cut off?)"),
            ));
        }
    }
    Ok(())
}

/// The most bytes one byte of a chunk decompresses to, for each compression (the format bounds
/// it); `None` for HTJ2K and compressions the exr crate adds later, whose claims
/// [`require_chunks_present`] and the picture limit bound instead.
///
/// * uncompressed: 1;
/// * RLE: 64 (a run of at most 128 equal bytes is written in 2);
/// * ZIP (one line or sixteen a block): 1032, deflate's largest ratio (a 258-byte match in
///   about 2 bits);
/// * PXR24: 1376 (deflate, then 32-bit floats widened from the 24 bits stored);
/// * B44, B44A: 11 (a flat 4 x 4 block of half floats, 32 bytes, in 3; other channels as they
///   are);
/// * PIZ: 454. The wavelet keeps the count of 16-bit values (a 32-bit channel is two), and
///   the Huffman code gives at most 255 repeats of the last value for a run code (at least
///   one bit) and its 8-bit count: 510 bytes from 9 bits, 453.3 bytes a byte;
/// * DWAA, DWAB: 132,096. Each channel is lossy DCT, RLE or kept as it is: a lossy channel's
///   8 x 8 block (at most 64 32-bit floats, 256 bytes) has its DC value, 2 bytes, deflated
///   (at most 1032 bytes a byte: 256 bytes from 2/1032 of a byte); an RLE channel is RLE, then
///   deflate (64 · 1032 = 66,048); the rest deflate (1032). (The exr crate reads an empty DWA
///   chunk as zeros: a 2-KB file claiming 86 Mpx decoded to them in 1.2 s and 1.39 GB, the
///   `vector_map` fuzz target's slow input, now refused for its size.)
fn max_expansion(compression: exr::compression::Compression) -> Option<u64> {
    use exr::compression::Compression;
    match compression {
        Compression::Uncompressed => Some(1),
        Compression::RLE => Some(64),
        Compression::ZIP1 | Compression::ZIP16 => Some(1032),
        Compression::PXR24 => Some(1376),
        Compression::B44 | Compression::B44A => Some(11),
        Compression::PIZ => Some(454),
        Compression::DWAA(_) | Compression::DWAB(_) => Some(132_096),
        _ => None,
    }
}

/// The raw RGBA texels of an EXR file (first valid layer, largest level), as written.
pub(crate) fn read_rgba_exr(path: &Path) -> Result<(u32, u32, Vec<Vec4>)> {
    use exr::prelude::*;
    // The header first: a file may claim any size, and the pixels are allocated from it.
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| crate::error::Error::format(path, format!("reading EXR: {e}")))?;
    let file_bytes = std::fs::metadata(path)
        .map_err(|e| crate::error::Error::io(path, e))?
        .len();
    // The largest layer's texels decide whether exr reads it on threads of its own.
    let mut largest = 0;
    for header in &meta.headers {
        let size = header.layer_size;
        let side = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        let pixels = crate::io::picture::check_pixel_limit(
            path,
            side(size.width()),
            side(size.height()),
            "layer",
        )?;
        largest = largest.max(pixels);
        // A channel sampled every 0 pixels has no size: the exr crate divides by it (a panic;
        // the `vector_map` fuzz target's input, kept as a test). Refused before any size is
        // computed from it.
        if let Some(channel) = header
            .channels
            .list
            .iter()
            .find(|c| c.sampling.x() == 0 || c.sampling.y() == 0)
        {
            return Err(crate::error::Error::format(
                path,
                format!(
                    "reading EXR: channel {} is sampled every {}x{} pixels; each must be at least 1",
                    channel.name,
                    channel.sampling.x(),
                    channel.sampling.y()
                ),
            ));
        }
        // Uncompressed pixels are in the file as they are: a file shorter than them is cut off
        // (the reader would fill a chunk's buffer of the claimed size before finding it out:
        // 2.1 GB and 2.5 s for a 400-byte file claiming 134,174,209 x 1 pixels, the
        // `vector_map` fuzz target's). A compression that expands a byte to at most so many
        // bounds the layer the file can hold the same way (a 931-byte RLE file claiming
        // 67,108,865 x 1 pixels had the reader fill 1 GB of texels, 0.56 s, before its chunk
        // turned out to be garbage).
        if !header.deep
            && let Some(expansion) = max_expansion(header.compression)
        {
            let needed = header.total_pixel_bytes() as u64;
            if needed > file_bytes.saturating_mul(expansion) {
                let (width, height) = (size.width(), size.height());
                let message = if expansion == 1 {
                    format!(
                        "reading EXR: its uncompressed {width}x{height} layer needs {needed} \
                         bytes, the file has {file_bytes} (is it cut off?)"
                    )
                } else {
                    format!(
                        "reading EXR: its {width}x{height} layer is {needed} bytes, more than \
                         {} can make of the file's {file_bytes} (at most \
                         {expansion} bytes a byte; is it cut off?)",
                        header.compression
                    )
                };
                return Err(crate::error::Error::format(path, message));
            }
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
    require_chunks_present(path, file_bytes, largest)?;
    let reader = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            // Zeroed pages from the allocator, not written here: a header whose chunks turn out
            // to be garbage is refused before its texels are touched (a 931-byte PIZ file
            // claiming 67,108,865 x 1 pixels took 0.95 s and 1.06 GB resident with
            // `vec![Vec4::ZERO; n]`, which writes every texel).
            |resolution, _| (resolution.width(), bytemuck::zeroed_vec(resolution.area())),
            |(width, texels): &mut (usize, Vec<Vec4>), p, (r, g, b, a): (f32, f32, f32, f32)| {
                // A missing alpha channel reads as 1: every non-zero direction is valid.
                texels[p.y() * *width + p.x()] = Vec4::new(r, g, b, a);
            },
        )
        .first_valid_layer()
        .all_attributes();
    let reader = if in_parallel(largest) {
        reader
    } else {
        reader.non_parallel()
    };
    let image = reader
        .from_file(path)
        .map_err(|e| crate::error::Error::format(path, format!("reading EXR: {e}")))?;
    let size = image.layer_data.size;
    let (_, texels) = image.layer_data.channel_data.pixels;
    let dimension = |n: usize| {
        u32::try_from(n)
            .map_err(|_| crate::error::Error::format(path, format!("dimension {n} is too large")))
    };
    Ok((dimension(size.width())?, dimension(size.height())?, texels))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::{read_rgba_exr, require_chunks_present};

    /// The `vector_map` fuzz target's slow input (966 bytes, its selector byte dropped): a header
    /// claiming hundreds of millions of pixels whose chunks are not in the file. Refused by the
    /// chunk check, before any texel is allocated (it had taken 2-5 s and 4.2 GB resident); a
    /// real map, written here, passes the check and reads.
    #[test]
    fn a_header_claiming_more_than_its_chunks_hold_is_refused_before_allocating() {
        let hostile = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/fuzz/exr-claims-many-pixels.exr");
        let meta = exr::meta::MetaData::read_from_file(&hostile, false).unwrap();
        let claimed: u64 = meta
            .headers
            .iter()
            .map(|h| h.layer_size.width() as u64 * h.layer_size.height() as u64)
            .max()
            .unwrap();
        assert!(claimed > 100_000_000, "{claimed}");
        let file_bytes = std::fs::metadata(&hostile).unwrap().len();
        let refused = require_chunks_present(&hostile, file_bytes, claimed)
            .unwrap_err()
            .to_string();
        assert!(refused.contains("reading EXR"), "{refused}");
        // (Its layer is uncompressed: the reader now refuses it for its size first.)
        let read = read_rgba_exr(&hostile).unwrap_err().to_string();
        assert!(
            read.contains("uncompressed 32x4161537 layer needs"),
            "{read}"
        );

        // Its three slow inputs after the chunk check: uncompressed layers of 134,174,209 x 1
        // pixels in 400-byte files, whose one chunk's buffer the reader filled first.
        let refusal = |fixture: &str| {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/fixtures/fuzz")
                .join(fixture);
            read_rgba_exr(&path).unwrap_err().to_string()
        };
        let refused = refusal("exr-uncompressed-cut-off.exr");
        assert!(
            refused.contains("uncompressed 134174209x1 layer needs 2146787344 bytes, the file has"),
            "{refused}"
        );

        // A compressed layer larger than its compression can make of the file: a 931-byte RLE
        // file claiming 67,108,865 x 1 pixels (RLE makes at most 64 bytes of one).
        let refused = refusal("exr-rle-claims-many-pixels.exr");
        assert!(
            refused.contains("67108865x1 layer is")
                && refused.contains("rle compression can make of the file's 931")
                && refused.contains("at most 64 bytes a byte"),
            "{refused}"
        );

        // The same file with its compression byte set to PIZ (454 bytes a byte at most), DWAA
        // or DWAB (132,096): the exr crate read an empty DWA chunk as zeros, so a 2-KB file
        // claiming 86 Mpx decoded to them (the `vector_map` fuzz target's slow input).
        for (byte, name, most) in [(4, "piz", 454), (8, "dwaa", 132_096), (9, "dwab", 132_096)] {
            let refused = refusal_with_compression("exr-piz-claims-many-pixels.exr", byte);
            assert!(
                refused.contains(&format!("{name} compression can make of the file's 931"))
                    && refused.contains(&format!("at most {most} bytes a byte")),
                "{refused}"
            );
        }

        // A channel sampled every 0 pixels (the exr crate divided by it: a panic).
        let refused = refusal("exr-channel-sampled-zero.exr");
        assert!(
            refused.contains("is sampled every") && refused.contains("at least 1"),
            "{refused}"
        );

        let dir = tempfile::tempdir().unwrap();
        let map = dir.path().join("map.exr");
        let lens = crate::lens::UniversalLens::from_fov(
            0.0,
            180.0,
            crate::lens::FovAxis::Horizontal,
            64,
            48,
        )
        .unwrap();
        let baked = crate::cpu::bake::bake(&crate::lens::Lens::Universal(lens)).unwrap();
        crate::io::vector_map::write_vector_map(
            &map,
            &baked,
            crate::io::vector_map::MapPrecision::F32,
            "test",
            crate::io::atomic::Overwrite::Allow,
        )
        .unwrap();
        // Checked whatever its size: a claim of more than 16 times the file's bytes.
        let file_bytes = std::fs::metadata(&map).unwrap().len();
        require_chunks_present(&map, file_bytes, u64::MAX / 32).unwrap();
        let (width, height, texels) = read_rgba_exr(&map).unwrap();
        assert_eq!((width, height, texels.len()), (64, 48, 64 * 48));
    }

    /// The refusal of `fixture` (in `tests/fixtures/fuzz`) with its compression byte (the
    /// `compression` attribute's value) set to `compression`, from a copy in a temporary folder.
    fn refusal_with_compression(fixture: &str, compression: u8) -> String {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/fuzz")
            .join(fixture);
        let mut bytes = std::fs::read(path).unwrap();
        let attribute = b"compression\0compression\0";
        let at = bytes
            .windows(attribute.len())
            .position(|w| w == attribute)
            .expect("a compression attribute")
            + attribute.len()
            + 4;
        bytes[at] = compression;
        let dir = tempfile::tempdir().unwrap();
        let copy = dir.path().join(fixture);
        std::fs::write(&copy, bytes).unwrap();
        read_rgba_exr(&copy).unwrap_err().to_string()
    }

    /// The fixture above with HTJ2K compression (no bound), claiming 67,108,865 x 1 pixels:
    /// its one chunk holds no bytes, which no compression writes for a pixel (the exr crate
    /// decodes an empty DWA chunk as zeros: the `vector_map` target's slow inputs), refused
    /// when the chunks are read, before the texels are allocated.
    #[test]
    fn an_empty_chunk_is_refused() {
        let refused = refusal_with_compression("exr-piz-claims-many-pixels.exr", 11);
        assert!(
            refused.contains("the chunk of line 0 holds no bytes"),
            "{refused}"
        );
        // The `vector_map` target's slow input itself: 11.5 KB, a DWAA layer of 2,687,008 x 32
        // RGBA f32 (within DWA's bound), its one chunk empty.
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/fuzz/exr-dwaa-empty-chunk.exr");
        let refused = read_rgba_exr(&path).unwrap_err().to_string();
        assert!(
            refused.contains("the chunk of line 0 holds no bytes"),
            "{refused}"
        );
    }

    /// A file whose chunks are all there but none decodes, claiming 512 MB of texels: a
    /// constant 16384 x 2048 RGBA f32 layer written with ZIP (16 lines a chunk, 0.8 MB), each
    /// chunk's deflated bytes then overwritten (its line and size kept), so that the chunks are
    /// read whole and the first to decode fails. The texels come as zeroed pages from the
    /// allocator, untouched until a chunk decodes, so the refusal costs no resident memory: a
    /// 931-byte file whose garbage chunk claimed 1 GB took 0.95 s and 1.06 GB resident while
    /// they were written zero by zero.
    #[test]
    fn a_refused_file_leaves_its_claimed_texels_untouched() {
        use exr::prelude::*;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("zip.exr");
        let (width, height, lines_a_chunk) = (16384, 2048, 16);
        let encoding = Encoding {
            compression: Compression::ZIP16,
            blocks: Blocks::ScanLines,
            line_order: LineOrder::Increasing,
        };
        let texel = |_: Vec2<usize>| (0.0f32, 0.0f32, 0.0f32, 1.0f32);
        let layer = Layer::new(
            (width, height),
            LayerAttributes::default(),
            encoding,
            SpecificChannels::rgba(texel),
        );
        Image::from_layer(layer).write().to_file(&path).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        // The offset table follows the header; its first entry is where it ends.
        let chunks = height / lines_a_chunk;
        let word = |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
        let table = (0..bytes.len() - 8)
            .find(|&at| word(&bytes, at) == (at + 8 * chunks) as u64)
            .expect("the offset table");
        for k in 0..chunks {
            let at = word(&bytes, table + 8 * k) as usize;
            let size = u32::from_le_bytes(bytes[at + 4..at + 8].try_into().unwrap()) as usize;
            bytes[at + 8..at + 8 + size].fill(0xAA);
        }
        std::fs::write(&path, bytes).unwrap();
        crate::memory::assert_resident_rise_below(
            128 << 20,
            "refusing the file: the claimed texels were written",
            || {
                let refused = read_rgba_exr(&path).unwrap_err().to_string();
                assert!(refused.contains("reading EXR"), "{refused}");
            },
        );
    }

    /// The expansion bounds refuse no real file: a constant layer (the most any compression
    /// shrinks) written with each bounded compression, f32 and f16, reads back. (Written by
    /// OpenEXR 3.5.5 itself, 16384 x 512 constant layers reached RLE 63, ZIP 955, PXR24 1247,
    /// B44A 11, PIZ 361, DWAA 20,044 and DWAB 33,825 bytes a byte of the file, each under its
    /// bound, and all read.)
    #[test]
    fn constant_layers_compressed_as_far_as_they_go_still_read() {
        use exr::prelude::*;
        let dir = tempfile::tempdir().unwrap();
        let (width, height) = (1024, 512);
        for compression in [
            Compression::Uncompressed,
            Compression::RLE,
            Compression::ZIP1,
            Compression::ZIP16,
            Compression::PXR24,
            Compression::B44,
            Compression::B44A,
            Compression::PIZ,
            Compression::DWAA(None),
            Compression::DWAB(None),
        ] {
            for half in [false, true] {
                let path = dir.path().join(format!("{compression}-{half}.exr"));
                let encoding = Encoding {
                    compression,
                    blocks: Blocks::ScanLines,
                    line_order: LineOrder::Increasing,
                };
                let size = (width, height);
                let attributes = LayerAttributes::default();
                if half {
                    let texel = |_: Vec2<usize>| (f16::ZERO, f16::ZERO, f16::ZERO, f16::ONE);
                    let channels = SpecificChannels::rgba(texel);
                    let layer = Layer::new(size, attributes, encoding, channels);
                    Image::from_layer(layer).write().to_file(&path).unwrap();
                } else {
                    let texel = |_: Vec2<usize>| (0.0f32, 0.0f32, 0.0f32, 1.0f32);
                    let channels = SpecificChannels::rgba(texel);
                    let layer = Layer::new(size, attributes, encoding, channels);
                    Image::from_layer(layer).write().to_file(&path).unwrap();
                }
                let file_bytes = std::fs::metadata(&path).unwrap().len();
                let decoded = (width * height * if half { 8 } else { 16 }) as u64;
                let (w, h, texels) = read_rgba_exr(&path)
                    .unwrap_or_else(|e| panic!("{compression}, half {half}, {file_bytes} B: {e}"));
                assert_eq!((w as usize, h as usize), (width, height));
                // (B44 and DWA are lossy: their values are not compared.)
                let lossy = matches!(
                    compression,
                    Compression::B44
                        | Compression::B44A
                        | Compression::DWAA(_)
                        | Compression::DWAB(_)
                );
                assert!(
                    lossy
                        || texels
                            .iter()
                            .all(|t| *t == glam::Vec4::new(0.0, 0.0, 0.0, 1.0)),
                    "{compression}, half {half}"
                );
                eprintln!(
                    "{compression}, half {half}: {file_bytes} bytes, {:.0} bytes a byte",
                    decoded as f64 / file_bytes as f64
                );
            }
        }
    }
}

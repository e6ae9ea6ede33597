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

/// The raw RGBA texels of an EXR file (first valid layer, largest level), as written.
pub(crate) fn read_rgba_exr(path: &Path) -> Result<(u32, u32, Vec<Vec4>)> {
    use exr::prelude::*;
    // The header first: a file may claim any size, and the pixels are allocated from it.
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| crate::error::Error::format(path, format!("reading EXR: {e}")))?;
    // The largest layer's texels decide whether exr reads it on threads of its own.
    let mut largest = 0;
    for header in &meta.headers {
        let size = header.layer_size;
        let pixels = size.width() as u64 * size.height() as u64;
        largest = largest.max(pixels);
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

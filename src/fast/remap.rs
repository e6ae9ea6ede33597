// SPDX-License-Identifier: MIT OR Apache-2.0
//! The production CPU remap for 8-bit pictures with one sample a pixel, every filter, through
//! `remap_rgba8/`: within 1 LSB of the spec ([`crate::cpu::remap::remap`]; tested there),
//! nearest identical. Other depths and supersampling have no fast path: [`crate::engine`] sends
//! them to the spec.

use crate::cpu::sampling::pack;
use crate::picture::{PackedImage, PackedRef};
use crate::sampling::{Background, Filter};
use crate::view::ReprojectionMap;

/// The vector code the 8-bit nearest and bilinear remap runs on this CPU (detected at run time),
/// for a person: "AVX-512F", "AVX2 and FMA" or "scalar".
#[must_use]
pub fn sampling_code() -> &'static str {
    super::remap_rgba8::widest_path_name()
}

/// An 8-bit `source` sampled through `map`, one sample per pixel.
#[must_use]
pub fn remap<'s>(
    source: impl Into<PackedRef<'s>>,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
) -> PackedImage {
    remap_into(source, map, filter, background, Vec::new())
}

/// [`remap`] into `buffer`'s memory where it holds enough (its texels are overwritten, never
/// read): a batch's outputs of one size then take no allocation and no page faults.
#[must_use]
pub fn remap_into<'s>(
    source: impl Into<PackedRef<'s>>,
    map: &ReprojectionMap,
    filter: Filter,
    background: Background,
    buffer: Vec<u32>,
) -> PackedImage {
    let source = source.into();
    match super::remap_rgba8::remap_rgba8(source, map, filter, pack(background.0), buffer) {
        Some(pixels) => PackedImage {
            width: map.width,
            height: map.height,
            pixels,
        },
        // An empty source: the spec fills the background.
        None => crate::cpu::remap::remap(&source.to_owned_image(), map, filter, background),
    }
}

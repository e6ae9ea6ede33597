// SPDX-License-Identifier: MIT OR Apache-2.0
//! Files: atomic output, pictures and their JPEG codec, the vector-map and remap-map formats.

pub mod atomic;
pub mod jpeg;
pub mod picture;
pub mod remap_maps;
pub mod vector_map;

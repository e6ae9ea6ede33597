// SPDX-License-Identifier: MIT OR Apache-2.0
//! Files: atomic output and the vector-map formats.

pub mod atomic;
pub mod picture;
pub mod remap_maps;
pub mod vector_map;

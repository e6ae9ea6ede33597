// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twins of the WGSL kernels, one module per kernel with the kernel's name. They are the
//! reference the GPU is tested against, and the path the tool takes where no adapter exists.

pub mod bake;
pub mod pose;
pub mod remap;
mod remap_rgba8;
pub mod reproject;
pub mod sampling;
pub mod scene;
pub mod warp;

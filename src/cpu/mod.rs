// SPDX-License-Identifier: MIT OR Apache-2.0
//! CPU twins of the WGSL kernels, one module per kernel with the kernel's name: the spec. Each
//! computes what its kernel computes, in the same order and precision where the kernel is f32,
//! written to be read, not to be fast; the GPU is tested against them (`tests/gpu_vs_cpu.rs`), and
//! so is the production CPU path of [`crate::fast`]. Nothing here is tuned for speed, and no
//! front end calls it directly: [`crate::engine`] chooses between the GPU, this spec and the
//! fast path.

pub mod bake;
pub mod lens_map;
pub mod pose;
pub mod remap;
pub mod reproject;
pub mod sampling;
pub mod scene;
pub mod warp;

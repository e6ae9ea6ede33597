// SPDX-License-Identifier: MIT OR Apache-2.0
//! The production CPU path: the kernels' work done fast on the CPU where the spec
//! ([`crate::cpu`]) is too slow for a batch, each within a stated tolerance of the spec and
//! tested against it. Today that is 8-bit sampling (remap and warp, every filter, one sample a
//! pixel), the batch job's common case, and the reprojection map (the f64 model on a grid,
//! interpolated where exact enough: [`reproject`]); every other CPU job runs the spec itself,
//! which is already the fast way to do it (f64 geometry in parallel rows). [`crate::engine`] is
//! the only caller, but for [`gram`], the pose refinement's normal equations in one product
//! ([`crate::pose::refine`]).
//!
//! [`vex`] compiles the pose solver a second time for AVX ([`crate::pose::solve`]), and
//! [`finite`] gives its checks finiteness tests that cost a few instructions.
//!
//! All of visphere's `unsafe` code is here, in `remap_rgba8/` (uninitialised output written once,
//! SIMD intrinsics behind run-time feature detection), `gram.rs` and `vex.rs` (the same
//! detection), `huge_pages.rs` (Linux's `madvise` for the large buffers written once),
//! `jpeg_simd.rs` (libjpeg-turbo asked whether it has its SIMD code) and `jpeg_errors.rs` (the
//! JPEG decoder's libjpeg error manager, which notes a truncated picture), each block with its
//! `SAFETY` argument.

pub mod finite;
pub mod gram;
mod huge_pages;
pub(crate) mod jpeg_errors;
mod jpeg_simd;
pub mod remap;
mod remap_rgba8;
pub mod reproject;
pub mod vex;
pub mod warp;

pub use jpeg_simd::jpeg_codec_has_simd;

/// Whether this CPU has AVX2 and FMA, the pair the SIMD paths here are built for (std detects
/// them once and caches the answer).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! Whether the JPEG codec linked in runs libjpeg-turbo's SIMD code: `mozjpeg-sys` builds it only
//! where `nasm` was present at its build, and cargo does not rebuild it when `nasm` arrives
//! later, so a build can silently decode and encode three times slower (a batch of 4K JPEGs
//! here: 6.8 against 16.3 pictures/s). libjpeg-turbo answers the question itself: its
//! `jsimd_can_*` functions, linked in either way (`jsimd_none.c` answers 0 in a build without
//! SIMD), say whether a stage has a SIMD routine on this CPU. `visphere info` prints the answer.

use std::ffi::c_int;

unsafe extern "C" {
    /// libjpeg-turbo: 1 where the islow inverse DCT (the decoder's) has a SIMD routine here.
    fn jsimd_can_idct_islow() -> c_int;
    /// libjpeg-turbo: 1 where the forward DCT (the encoder's) has one.
    fn jsimd_can_fdct_islow() -> c_int;
}

/// Whether the linked libjpeg-turbo decodes and encodes with SIMD code on this CPU.
#[must_use]
pub fn jpeg_codec_has_simd() -> bool {
    // SAFETY: both take no arguments and only read the CPU's features (once, into a thread-local
    // of libjpeg-turbo's, with `JSIMD_FORCE*` from the environment, which visphere sets only
    // before any thread starts) and return an int.
    unsafe { jsimd_can_idct_islow() != 0 && jsimd_can_fdct_islow() != 0 }
}

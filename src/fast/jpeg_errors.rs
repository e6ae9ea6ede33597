// SPDX-License-Identifier: MIT OR Apache-2.0
//! libjpeg-turbo's error manager for visphere's JPEG decoder (`crate::io::jpeg`): errors unwind,
//! as the `mozjpeg` crate's own manager makes them, and the warning that says pixels are missing
//! is recorded instead of dropped.
//!
//! libjpeg decodes a file that ends inside its image data (a truncated download, a copy cut
//! short) without an error: where the entropy-coded data runs out before the last block it
//! warns once, JWRN_HIT_MARKER ("premature end of data segment"), and fills the rest with zero
//! coefficients, a grey band the batch would have written as a rectified picture. The `mozjpeg`
//! crate's manager silences every warning; this one notes that one, and
//! [`with_missing_data_recorded`] tells the decoder whether it came. (A file that lacks only its
//! end marker, its data whole, draws a different warning, JWRN_JPEG_EOF, and decodes
//! complete.)

use std::cell::Cell;
use std::ffi::c_int;

use mozjpeg_sys::{JWRN_HIT_MARKER, jpeg_common_struct, jpeg_error_mgr};

thread_local! {
    /// Whether libjpeg warned, on this thread since the flag was cleared, that a data segment
    /// ended before its blocks did.
    static MISSING_DATA: Cell<bool> = const { Cell::new(false) };
}

/// A libjpeg error manager: libjpeg's standard one (its message table) with errors that unwind
/// (the payload: the message code, a `c_int`) and warnings that are silent but for JWRN_HIT_MARKER, recorded.
pub(crate) fn error_manager() -> jpeg_error_mgr {
    // SAFETY: `jpeg_error_mgr` is a C struct of integers, raw pointers and optional function
    // pointers, for each of which all-zero bits are a valid value (0, null, `None`);
    // `jpeg_std_error` only writes its fields (the standard handlers and libjpeg's static
    // message table) and keeps no pointer to it, so the struct may then be moved.
    let mut manager: jpeg_error_mgr = unsafe { std::mem::zeroed() };
    // SAFETY: as above; the argument is a valid, exclusive reference for the call.
    unsafe { mozjpeg_sys::jpeg_std_error(&mut manager) };
    manager.error_exit = Some(unwind_on_error);
    manager.emit_message = Some(record_missing_data);
    manager
}

/// Runs `decode` (a libjpeg decode on this thread, through [`error_manager`]) and says whether
/// libjpeg warned during it that image data was missing.
pub(crate) fn with_missing_data_recorded<T>(decode: impl FnOnce() -> T) -> (T, bool) {
    MISSING_DATA.with(|flag| flag.set(false));
    let result = decode();
    (result, MISSING_DATA.with(Cell::get))
}

/// The message code of the error or warning libjpeg is reporting on `cinfo`.
fn message_code(cinfo: &jpeg_common_struct) -> c_int {
    // SAFETY: libjpeg calls its handlers with `cinfo.err` pointing at the error manager it was
    // created with (`jpeg_create_decompress` requires one), alive for the whole decode.
    unsafe { cinfo.err.as_ref() }.map_or(0, |manager| manager.msg_code)
}

/// libjpeg's `error_exit`: ends the decode by unwinding (libjpeg-turbo is built to unwind
/// through, as the `mozjpeg` crate's own handler requires) with the message code.
unsafe extern "C-unwind" fn unwind_on_error(cinfo: &mut jpeg_common_struct) {
    std::panic::resume_unwind(Box::new(message_code(cinfo)));
}

/// libjpeg's `emit_message`: level −1 is a warning (the rest are traces); JWRN_HIT_MARKER is
/// noted for [`with_missing_data_recorded`].
unsafe extern "C-unwind" fn record_missing_data(cinfo: &mut jpeg_common_struct, level: c_int) {
    if level < 0 && message_code(cinfo) == JWRN_HIT_MARKER as c_int {
        MISSING_DATA.with(|flag| flag.set(true));
    }
}

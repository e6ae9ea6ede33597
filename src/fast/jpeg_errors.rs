// SPDX-License-Identifier: MIT OR Apache-2.0
//! libjpeg-turbo's error manager for visphere's JPEG decoder (`crate::io::jpeg`): errors unwind,
//! as the `mozjpeg` crate's own manager makes them, and the warnings that say pixels are missing
//! or wrong are recorded instead of dropped.
//!
//! libjpeg decodes a damaged file without an error. Where the entropy-coded data runs out
//! before the last block (a truncated download, a copy cut short, or a marker inside the data)
//! it warns once, JWRN_HIT_MARKER ("premature end of data segment"), and fills the rest with
//! zero coefficients: a grey band the batch would have written as a rectified picture. Where
//! the data holds a code its Huffman tables lack (JWRN_HUFF_BAD_CODE) or a restart marker is out
//! of sequence (JWRN_MUST_RESYNC), the blocks from there on are garbage or skipped. The `mozjpeg`
//! crate's manager silences every warning; this one records the first of those three, and
//! [`with_damage_recorded`] gives it to the decoder. Other warnings stay silent: a file that
//! lacks only its end marker, its data whole (JWRN_JPEG_EOF), decodes complete, and bytes before
//! a marker (JWRN_EXTRANEOUS_DATA) are what some cameras pad their files with. (Corruption that
//! still decodes as valid codes draws no warning at all and cannot be told from a picture.)

use std::cell::Cell;
use std::ffi::c_int;

use mozjpeg_sys::{
    JWRN_HIT_MARKER, JWRN_HUFF_BAD_CODE, JWRN_MUST_RESYNC, jpeg_common_struct, jpeg_error_mgr,
};

thread_local! {
    /// The first damage libjpeg warned of on this thread since it was cleared.
    static DAMAGE: Cell<Option<Damage>> = const { Cell::new(None) };
}

/// What libjpeg warned of, where image data was missing or wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Damage {
    /// JWRN_HIT_MARKER: the data ended (or a marker came) before the last block.
    EndedEarly,
    /// JWRN_HUFF_BAD_CODE: a code the Huffman tables do not have.
    BadCode,
    /// JWRN_MUST_RESYNC: a restart marker out of sequence.
    LostRestart,
}

impl Damage {
    fn of_warning(code: c_int) -> Option<Damage> {
        const ENDED_EARLY: c_int = JWRN_HIT_MARKER as c_int;
        const BAD_CODE: c_int = JWRN_HUFF_BAD_CODE as c_int;
        const LOST_RESTART: c_int = JWRN_MUST_RESYNC as c_int;
        match code {
            ENDED_EARLY => Some(Damage::EndedEarly),
            BAD_CODE => Some(Damage::BadCode),
            LOST_RESTART => Some(Damage::LostRestart),
            _ => None,
        }
    }
}

/// A libjpeg error manager: libjpeg's standard one (its message table) with errors that unwind
/// (the payload: the message code, a `c_int`) and warnings that are silent, those of damage
/// ([`Damage`]) recorded.
pub(crate) fn error_manager() -> jpeg_error_mgr {
    // SAFETY: `jpeg_error_mgr` is a C struct of integers, raw pointers and optional function
    // pointers, for each of which all-zero bits are a valid value (0, null, `None`);
    // `jpeg_std_error` only writes its fields (the standard handlers and libjpeg's static
    // message table) and keeps no pointer to it, so the struct may then be moved.
    let mut manager: jpeg_error_mgr = unsafe { std::mem::zeroed() };
    // SAFETY: as above; the argument is a valid, exclusive reference for the call.
    unsafe { mozjpeg_sys::jpeg_std_error(&mut manager) };
    manager.error_exit = Some(unwind_on_error);
    manager.emit_message = Some(record_damage);
    manager
}

/// Runs `decode` (a libjpeg decode on this thread, through [`error_manager`]) and gives the
/// first damage libjpeg warned of during it.
pub(crate) fn with_damage_recorded<T>(decode: impl FnOnce() -> T) -> (T, Option<Damage>) {
    DAMAGE.with(|first| first.set(None));
    let result = decode();
    (result, DAMAGE.with(Cell::get))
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

/// libjpeg's `emit_message`: level −1 is a warning (the rest are traces); the first of damage
/// is kept for [`with_damage_recorded`].
unsafe extern "C-unwind" fn record_damage(cinfo: &mut jpeg_common_struct, level: c_int) {
    if level < 0
        && let Some(damage) = Damage::of_warning(message_code(cinfo))
    {
        DAMAGE.with(|first| {
            if first.get().is_none() {
                first.set(Some(damage));
            }
        });
    }
}

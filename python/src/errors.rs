// SPDX-License-Identifier: MIT OR Apache-2.0
//! visphere's errors as Python exceptions: the classes live in `visphere/_errors.py` (so that
//! they can also be `ValueError`, `OSError` or `RuntimeError`), looked up when one is raised.
//!
//! | `visphere::Error` | Python |
//! |---|---|
//! | `InvalidLens` | `LensError` (an `InvalidInputError`, a `ValueError`) |
//! | `InvalidInput`, `Degenerate`, `PictureSize` | `InvalidInputError` |
//! | `LensFileSyntax`, `Format` | `FileFormatError` (a `ValueError`) |
//! | `Io`, `RefusedOverwrite`, `OutputAppeared` | `FileError` (an `OSError`) |
//! | `NoAdapter` | `NoAdapterError` (a `DeviceError`, a `RuntimeError`) |
//! | `Gpu`, `DeviceLimit`, `NoGpuKernel` | `DeviceError` |
//! | `OutOfMemory` | `OutOfMemoryError` (a `MemoryError`) |
//! | `Shader`, `Internal` | `InternalError` (a `RuntimeError`) |
//!
//! Every message is made printable first ([`visphere::display::printable_message`], as the
//! command line's): a message echoes what an input holds (a TOML key, a quad's id), and Python
//! prints a traceback's message as it is, so an escape sequence in a hostile lens file would
//! reach the terminal (retitle it, clear it); it is written as its escape, `\u{1b}`.

use pyo3::prelude::*;

/// A `visphere.<class_name>` exception with `message`, made printable.
pub(crate) fn raise(class_name: &str, message: impl Into<String>) -> PyErr {
    let message = visphere::display::printable_message(&message.into()).into_owned();
    Python::attach(|py| {
        let class = py
            .import("visphere._errors")
            .and_then(|module| module.getattr(class_name));
        match class {
            Ok(class) => match class.call1((message.clone(),)) {
                Ok(instance) => PyErr::from_value(instance),
                Err(error) => error,
            },
            // The package's Python half is missing: still an exception, not an abort.
            Err(_) => pyo3::exceptions::PyRuntimeError::new_err(message),
        }
    })
}

/// A shape, dtype or value error in the argument `name` (`InvalidInputError`, a `ValueError`).
pub(crate) fn invalid(name: &str, reason: impl std::fmt::Display) -> PyErr {
    raise("InvalidInputError", format!("{name}: {reason}"))
}

/// `InvalidInputError` for the picture argument `name` of `picture` pixels given to a lens of
/// `lens`, with the likely cause's advice in the package's words
/// ([`visphere::error::PictureSizeCause`]; the command line says `lens import --size`).
pub(crate) fn picture_size(name: &str, picture: (u32, u32), lens: (u32, u32)) -> PyErr {
    use visphere::error::PictureSizeCause as Cause;
    let advice = match Cause::of(picture, lens) {
        Cause::OtherSize => format!(
            "a calibration made at another size of the same aspect: \
             Lens.import_calibration(path, size=({}, {}))",
            picture.0, picture.1
        ),
        Cause::Turned => Cause::TURNED_ADVICE.to_string(),
        Cause::OtherAspect => Cause::OTHER_ASPECT_ADVICE.to_string(),
    };
    invalid(
        name,
        format!(
            "{}x{} pixels, but the lens is {}x{} ({advice})",
            picture.0, picture.1, lens.0, lens.1
        ),
    )
}

/// A library error as its Python exception.
pub(crate) fn to_py(error: visphere::Error) -> PyErr {
    use visphere::Error as E;
    let class = match &error {
        E::InvalidLens { .. } => "LensError",
        E::InvalidInput(_) | E::Degenerate(_) | E::PictureSize { .. } => "InvalidInputError",
        E::LensFileSyntax { .. } | E::Format { .. } => "FileFormatError",
        E::Io { .. } | E::RefusedOverwrite { .. } | E::OutputAppeared { .. } => "FileError",
        E::NoAdapter { .. } => "NoAdapterError",
        E::Gpu { .. } | E::DeviceLimit { .. } | E::NoGpuKernel { .. } => "DeviceError",
        E::OutOfMemory { .. } => "OutOfMemoryError",
        _ => "InternalError",
    };
    raise(class, error.to_string())
}

/// `Result<T, visphere::Error>` as a `PyResult`.
pub(crate) trait OrRaise<T> {
    /// The value, or the error as its Python exception.
    fn or_raise(self) -> PyResult<T>;
}

impl<T> OrRaise<T> for visphere::Result<T> {
    fn or_raise(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

// SPDX-License-Identifier: MIT OR Apache-2.0
//! The library's error type, sorted by whose fault an error is: the caller's input (a lens, a
//! quad, a size), a file, the GPU (no adapter, its limits, a kernel fault), or visphere itself
//! (its shaders, its invariants). Only [`Error::DeviceLimit`] moves work to the CPU path.

use std::path::PathBuf;

/// Everything that can go wrong in visphere's library code.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A lens description has a field with a value the model cannot use.
    #[error("{source_name}: field `{field}`: {reason}")]
    InvalidLens {
        /// Where the lens came from (a file path, or "lens" for values built in code).
        source_name: String,
        /// The offending field, as spelled in the lens file.
        field: &'static str,
        /// What is wrong with it, naming the value.
        reason: String,
    },

    /// A lens or view file could not be parsed at all.
    #[error("{path}: {reason}")]
    LensFileSyntax {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        reason: String,
    },

    /// A file exists but its content is not what visphere can read.
    #[error("{path}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },

    /// Reading or writing a file failed.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error (part of the message, so not repeated as a source).
        error: std::io::Error,
    },

    /// An output would overwrite an input or an existing file without permission.
    #[error("{path}: {reason}")]
    RefusedOverwrite {
        /// The output that was not written.
        path: PathBuf,
        /// Why not.
        reason: String,
    },

    /// An output that did not exist when this process began it appeared while it was written
    /// (another process wrote it): theirs is kept. A worker with `--skip-existing` counts it as
    /// skipped.
    #[error(
        "{path}: appeared while this output was being written (another writer?); kept it (pass \
         --overwrite to replace it)"
    )]
    OutputAppeared {
        /// The output that was not written.
        path: PathBuf,
    },

    /// A picture is not of its lens's size.
    #[error(
        "the picture is {}x{} but the lens is {}x{} ({advice})",
        picture.0,
        picture.1,
        lens.0,
        lens.1
    )]
    PictureSize {
        /// The picture's width and height, pixels.
        picture: (u32, u32),
        /// The lens's.
        lens: (u32, u32),
        /// What may be wrong, and what to do
        /// ([`crate::io::picture::explain_picture_size`] adds what the file itself says).
        advice: String,
    },

    /// Geometry given by the caller is degenerate for the requested computation.
    #[error("{0}")]
    Degenerate(String),

    /// No GPU adapter could be opened.
    #[error(
        "no GPU adapter found ({reason}); install a Vulkan driver (for a software one: \
         `apt-get install mesa-vulkan-drivers libvulkan1`) or run on the CPU (`--device cpu`; \
         `device=\"cpu\"` in Python)"
    )]
    NoAdapter {
        /// What wgpu said.
        reason: String,
    },

    /// The GPU reported an error while running a kernel.
    #[error("GPU error in {kernel}: {reason}")]
    Gpu {
        /// The kernel's name (`visphere.<name>`).
        kernel: &'static str,
        /// wgpu's message.
        reason: String,
    },

    /// The job is beyond this adapter's limits (texture side, buffer binding, buffer size). The
    /// one error on which [`crate::engine`] moves a job from the GPU to the CPU path, which has
    /// no such limits.
    #[error("{kernel}: beyond this GPU's limits: {reason}")]
    DeviceLimit {
        /// The kernel's label (`visphere.<name>`).
        kernel: &'static str,
        /// The size asked for and the limit it passes, in numbers.
        reason: String,
    },

    /// `--device gpu` was asked for a job that has no GPU kernel for this input (a vector-map
    /// lens, for kernels that evaluate the parametric model).
    #[error(
        "{job} has no GPU kernel for {reason}; use the device auto or cpu (`--device auto`; \
         `device=\"auto\"` in Python)"
    )]
    NoGpuKernel {
        /// The job (`bake`, `pose`, ...).
        job: &'static str,
        /// What about the input keeps it off the GPU.
        reason: String,
    },

    /// A buffer whose size comes from an input could not be allocated: the process has less
    /// memory (or address space) than the job needs. Checked before the job starts, so nothing
    /// is half written.
    #[error("out of memory: {what} needs {}, which this process cannot allocate", crate::memory::human_bytes(*bytes))]
    OutOfMemory {
        /// The buffer, with its size in pixels or items.
        what: String,
        /// Bytes asked for.
        bytes: u64,
    },

    /// The caller's input does not fit the job (a map with no pixels, a value out of range).
    #[error("{0}")]
    InvalidInput(String),

    /// A WGSL source could not be composed (an unknown `#import`, an unknown kernel): a fault in
    /// visphere's own shaders, never a reason to fall back.
    #[error("shader composition: {0}")]
    Shader(String),

    /// A broken invariant inside visphere: a bug to report, never a reason to fall back.
    #[error("internal error (please report it): {0}")]
    Internal(String),
}

/// Why a picture is likely not of its lens's size: what [`Error::picture_size`] advises, and
/// each front end in its own words (the command line's `lens import --size`, the Python
/// package's `Lens.import_calibration(path, size=...)`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PictureSizeCause {
    /// The same aspect at another size ([`crate::lens::models::same_aspect`], as `lens import
    /// --size` takes it): a calibration made at another resolution, to be scaled.
    OtherSize,
    /// The lens's size with width and height swapped: pictures turned by 90° against the
    /// calibration.
    Turned,
    /// Another aspect: a picture of another camera, or cropped; no scaling mends it.
    OtherAspect,
}

impl PictureSizeCause {
    /// Advice for [`PictureSizeCause::Turned`], the same in every front end.
    pub const TURNED_ADVICE: &'static str = "turned by 90° against the calibration: turn the \
        pictures, or calibrate on them as they are stored";
    /// Advice for [`PictureSizeCause::OtherAspect`], the same in every front end.
    pub const OTHER_ASPECT_ADVICE: &'static str =
        "another aspect than the lens's: a picture of another camera, or cropped";

    /// The likely cause for a picture of `picture` pixels taken through a lens of `lens`.
    #[must_use]
    pub fn of(picture: (u32, u32), lens: (u32, u32)) -> Self {
        if crate::lens::models::same_aspect(lens, picture) {
            PictureSizeCause::OtherSize
        } else if (picture.1, picture.0) == lens {
            PictureSizeCause::Turned
        } else {
            PictureSizeCause::OtherAspect
        }
    }
}

/// Shorthand for results of visphere's library functions.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An [`Error::Io`] for `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            error,
        }
    }

    /// [`Error::PictureSize`] for a picture of `picture` pixels and a lens of `lens`, with the
    /// command line's advice for the likely cause ([`PictureSizeCause`]).
    pub fn picture_size(picture: (u32, u32), lens: (u32, u32)) -> Self {
        let advice = match PictureSizeCause::of(picture, lens) {
            PictureSizeCause::OtherSize => format!(
                "a calibration made at another size of the same aspect: \
                 `visphere lens import CALIB --size {}x{}`",
                picture.0, picture.1
            ),
            PictureSizeCause::Turned => PictureSizeCause::TURNED_ADVICE.to_string(),
            PictureSizeCause::OtherAspect => PictureSizeCause::OTHER_ASPECT_ADVICE.to_string(),
        };
        Error::PictureSize {
            picture,
            lens,
            advice,
        }
    }

    /// An [`Error::Format`] for `path`.
    pub(crate) fn format(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::Format {
            path: path.into(),
            reason: reason.into(),
        }
    }
}

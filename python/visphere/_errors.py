# SPDX-License-Identifier: MIT OR Apache-2.0
"""visphere's exceptions and its notice warning.

Every exception visphere raises is a ``visphere.Error``; each is also the built-in exception a
Python caller expects for its kind (``ValueError`` for bad arguments and files, ``OSError`` for
files that cannot be read, ``RuntimeError`` for the device).
"""


class Error(Exception):
    """Base class of every exception visphere raises."""


class InvalidInputError(Error, ValueError):
    """An argument of the wrong shape, dtype or value (its message names the argument), or an
    input that does not fit the job (a picture of another size than the lens)."""


class LensError(InvalidInputError):
    """A lens parameter the model cannot use (its message names the field)."""


class QuadError(InvalidInputError):
    """A quad that cannot be rectified: degenerate, not convex, counter-clockwise, outside the
    picture, or an aspect ratio that cannot be recovered."""


class FileFormatError(Error, ValueError):
    """A file that exists but is not what visphere can read (its message names the file and the
    key or line)."""


class FileError(Error, OSError):
    """A file that cannot be read or written."""


class DeviceError(Error, RuntimeError):
    """The GPU failed, or a job is beyond it."""


class NoAdapterError(DeviceError):
    """``device="gpu"`` and no GPU adapter opens (install a Vulkan driver, or use "auto" or
    "cpu")."""


class OutOfMemoryError(Error, MemoryError):
    """A buffer sized by an input (a map, a picture) is more than the process can allocate: the
    message names it and its size; nothing was computed or written."""


class InternalError(Error, RuntimeError):
    """A broken invariant inside visphere: a bug to report."""


class Notice(UserWarning):
    """A one-line notice from the engine: no adapter (the CPU path is used), or a job moved to
    the CPU path where it is faster."""

# SPDX-License-Identifier: MIT OR Apache-2.0
"""visphere: camera geometry on the visual sphere, from numpy and OpenCV code.

Lenses of every model visphere knows (Fober's universal model, OpenCV pinhole and fisheye,
Kannala-Brandt, Mei, UCM, EUCM, double sphere, FOV, vector maps), marker detection and poses
from four corners through any of them (beyond 180 degrees), reprojection of pictures into any view, and
quad rectification, on the GPU (WGSL through wgpu) or the CPU path, by the same rule as the
``visphere`` command line.

Conventions: pixels are OpenCV's (the top-left pixel's centre is (0, 0)); rays are in the OpenCV
camera frame (x right, y down, z forward); geometry is float64; pictures keep their dtype.
"""

from ._errors import (
    DeviceError,
    OutOfMemoryError,
    Error,
    FileError,
    FileFormatError,
    InternalError,
    InvalidInputError,
    LensError,
    NoAdapterError,
    Notice,
    QuadError,
)
from ._visphere import (
    Lens,
    MarkerDetector,
    Pose,
    Poses,
    Reprojector,
    Solutions,
    View,
    __version__,
    compare,
    device_info,
    difference,
    focal,
    rectify_quad,
    solve_poses,
)

__all__ = [
    "DeviceError",
    "OutOfMemoryError",
    "Error",
    "FileError",
    "FileFormatError",
    "InternalError",
    "InvalidInputError",
    "Lens",
    "LensError",
    "MarkerDetector",
    "NoAdapterError",
    "Notice",
    "Pose",
    "Poses",
    "QuadError",
    "Reprojector",
    "Solutions",
    "View",
    "compare",
    "__version__",
    "device_info",
    "difference",
    "focal",
    "rectify_quad",
    "solve_poses",
]

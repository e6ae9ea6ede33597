# SPDX-License-Identifier: MIT OR Apache-2.0
"""Type stubs of visphere's native module (the docstrings are on the objects themselves)."""

from os import PathLike
from typing import Any, Dict, Iterator, List, Literal, Optional, Sequence, SupportsIndex, Tuple, Union, final, overload

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = [
    "__version__",
    "Lens",
    "View",
    "Poses",
    "Solutions",
    "Pose",
    "Reprojector",
    "MarkerDetector",
    "solve_poses",
    "rectify_quad",
    "focal",
    "compare",
    "difference",
    "device_info",
]

_Device = Literal["auto", "gpu", "cpu"]
_Interpolation = Literal["nearest", "bilinear", "bicubic", "lanczos3"]
_Background = Union[None, str, Sequence[float]]
_Path = Union[str, PathLike]
_Picture = npt.NDArray[Union[np.uint8, np.uint16, np.float32, np.float64]]
# A picture passed in: any array, its dtype (uint8, uint16, float32 or float64) and shape checked at run
# time, so that OpenCV's pictures (its stubs type `cv2.imread` as arrays of any integer or
# floating dtype) type-check as they run.
_PictureIn = npt.NDArray[Any]
_Float64 = npt.NDArray[np.float64]
_Bool = npt.NDArray[np.bool_]

@final
class Lens:
    @staticmethod
    def from_file(path: _Path) -> Lens: ...
    @staticmethod
    def universal(
        k: float,
        width: int,
        height: int,
        fov_deg: Optional[float] = None,
        fov_axis: Literal["horizontal", "vertical", "diagonal"] = "horizontal",
        focal_px: Optional[float] = None,
        cx: Optional[float] = None,
        cy: Optional[float] = None,
    ) -> Lens: ...
    @staticmethod
    def from_opencv(K: npt.ArrayLike, dist: npt.ArrayLike, width: int, height: int) -> Lens: ...
    @staticmethod
    def from_opencv_fisheye(K: npt.ArrayLike, D: npt.ArrayLike, width: int, height: int) -> Lens: ...
    @staticmethod
    def import_calibration(
        path: _Path,
        camera: Union[None, str, int] = None,
        size: Optional[Tuple[int, int]] = None,
        model: Optional[str] = None,
    ) -> Lens: ...
    def unproject(self, pixels: npt.ArrayLike, device: _Device = "auto") -> Tuple[_Float64, _Bool]: ...
    def project(self, rays: npt.ArrayLike, device: _Device = "auto") -> Tuple[_Float64, _Bool]: ...
    def bake(self, device: _Device = "auto") -> npt.NDArray[np.float32]: ...
    def info(self) -> dict[str, Any]: ...
    def to_toml(self) -> str: ...
    @property
    def model(self) -> str: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...

@final
class View:
    @staticmethod
    def from_file(path: _Path) -> View: ...
    @staticmethod
    def rectilinear(
        width: int,
        height: int,
        fov_deg: float,
        yaw_deg: float = 0.0,
        pitch_deg: float = 0.0,
        roll_deg: float = 0.0,
    ) -> View: ...
    @staticmethod
    def of_lens(lens: Lens, rotation: Optional[npt.ArrayLike] = None) -> View: ...
    @staticmethod
    def equirectangular(
        width: int,
        height: int,
        yaw_deg: float = 0.0,
        pitch_deg: float = 0.0,
        roll_deg: float = 0.0,
    ) -> View: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def rotation(self) -> _Float64: ...

@final
class Solutions:
    @property
    def ok(self) -> _Bool: ...
    @property
    def rotation(self) -> _Float64: ...
    @property
    def translation(self) -> _Float64: ...
    @property
    def rvec(self) -> _Float64: ...
    @property
    def tvec(self) -> _Float64: ...
    @property
    def reprojection_rms_px(self) -> _Float64: ...
    @property
    def corners_camera(self) -> _Float64: ...
    @property
    def camera_position(self) -> _Float64: ...
    def __len__(self) -> int: ...

@final
class Pose:
    """One marker's pose: ``poses[i]`` or each of ``for pose in poses``; ``None`` fields where
    the marker has no such solution."""
    @property
    def index(self) -> int: ...
    @property
    def ok(self) -> bool: ...
    @property
    def status(self) -> str: ...
    @property
    def rotation(self) -> Optional[_Float64]: ...
    @property
    def translation(self) -> Optional[_Float64]: ...
    @property
    def rvec(self) -> Optional[_Float64]: ...
    @property
    def tvec(self) -> Optional[_Float64]: ...
    @property
    def reprojection_rms_px(self) -> Optional[float]: ...
    @property
    def corners_camera(self) -> Optional[_Float64]: ...
    @property
    def camera_position(self) -> Optional[_Float64]: ...
    @property
    def second(self) -> Optional["Pose"]: ...
    @property
    def ambiguous(self) -> bool: ...
    @property
    def iterations(self) -> Optional[int]: ...
    @property
    def vanishing_angle_deg(self) -> Optional[float]: ...

@final
class Poses:
    @property
    def ok(self) -> _Bool: ...
    @property
    def status(self) -> list[str]: ...
    @property
    def rotation(self) -> _Float64: ...
    @property
    def translation(self) -> _Float64: ...
    @property
    def rvec(self) -> _Float64: ...
    @property
    def tvec(self) -> _Float64: ...
    @property
    def reprojection_rms_px(self) -> _Float64: ...
    @property
    def corners_camera(self) -> _Float64: ...
    @property
    def camera_position(self) -> _Float64: ...
    @property
    def second(self) -> Solutions: ...
    @property
    def ambiguous(self) -> _Bool: ...
    @property
    def iterations(self) -> npt.NDArray[np.int64]: ...
    @property
    def vanishing_angle_deg(self) -> _Float64: ...
    @property
    def device(self) -> Literal["gpu", "cpu"]: ...
    @property
    def indices(self) -> npt.NDArray[np.int64]: ...
    def to_json(self) -> str: ...
    def __len__(self) -> int: ...
    @overload
    def __getitem__(self, index: SupportsIndex, /) -> Pose: ...  # type: ignore[overload-overlap]
    @overload
    def __getitem__(self, index: Union[slice, Sequence[int], Sequence[bool], npt.NDArray[Any]], /) -> Poses: ...
    def __iter__(self) -> _PoseIterator: ...

@final
class _PoseIterator(Iterator[Pose]):
    """What ``iter(poses)`` gives (``PoseIterator`` at run time, not importable): the markers
    in order, and ``len()`` of those still to come."""
    def __next__(self) -> Pose: ...
    def __len__(self) -> int: ...

def solve_poses(
    lens: Lens,
    corners: npt.ArrayLike,
    marker_size: Union[float, Tuple[float, float]],
    method: Literal["refined", "closed-form"] = "refined",
    corner_order: Literal["opencv", "apriltag"] = "opencv",
    device: _Device = "auto",
) -> Poses: ...

@final
class Reprojector:
    def __new__(
        cls,
        lens: Lens,
        view: View,
        interpolation: _Interpolation = "bilinear",
        background: _Background = None,
        supersample: int = 1,
        device: _Device = "auto",
    ) -> Reprojector: ...
    def __call__(self, image: _PictureIn) -> _Picture: ...
    def maps(self) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    @property
    def source_size(self) -> Tuple[int, int]: ...
    @property
    def output_size(self) -> Tuple[int, int]: ...
    @property
    def map_device(self) -> Literal["gpu", "cpu"]: ...

@final
class MarkerDetector:
    def __new__(
        cls,
        lens: Lens,
        markers: Union[str, Sequence[str]],
        refine: bool = True,
        device: _Device = "auto",
        search: Literal["candidates", "exhaustive"] = "candidates",
    ) -> MarkerDetector: ...
    def detect(self, image: _PictureIn) -> List[Dict[str, Any]]: ...
    @property
    def view_count(self) -> int: ...
    @property
    def search(self) -> Literal["candidates", "exhaustive"]: ...

def rectify_quad(
    image: _PictureIn,
    corners: npt.ArrayLike,
    aspect: Union[None, Literal["auto"], float] = None,
    width: Optional[int] = None,
    height: Optional[int] = None,
    size: Optional[Tuple[float, float]] = None,
    pixels_per_unit: Optional[float] = None,
    keep_frame: bool = False,
    interpolation: _Interpolation = "bilinear",
    background: _Background = None,
    principal_point: Optional[npt.ArrayLike] = None,
    focal_px: Optional[float] = None,
    device: _Device = "auto",
) -> npt.NDArray[np.uint8]: ...
def focal(
    corners: npt.ArrayLike,
    width: int,
    height: int,
    principal_point: Optional[npt.ArrayLike] = None,
) -> dict[str, Any]: ...
def compare(
    a: _PictureIn,
    b: _PictureIn,
    mask: Optional[npt.ArrayLike] = None,
    max_lsb: float = 1.0,
) -> dict[str, Any]: ...
def difference(a: _PictureIn, b: _PictureIn, gain: float = 16.0) -> npt.NDArray[np.uint8]: ...
def device_info(device: _Device = "auto") -> dict[str, Any]: ...

# SPDX-License-Identifier: MIT OR Apache-2.0
"""Type stubs of visphere's native module (the docstrings are on the objects themselves)."""

from os import PathLike
from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Device = Literal["auto", "gpu", "cpu"]
Interpolation = Literal["nearest", "bilinear", "bicubic", "lanczos3"]
Background = Union[None, str, Sequence[float]]
Path = Union[str, PathLike]
Picture = npt.NDArray[Union[np.uint8, np.uint16, np.float32]]
Float64 = npt.NDArray[np.float64]
Bool = npt.NDArray[np.bool_]

class Lens:
    @staticmethod
    def from_file(path: Path) -> Lens: ...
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
        path: Path,
        camera: Union[None, str, int] = None,
        size: Optional[Tuple[int, int]] = None,
        model: Optional[str] = None,
    ) -> Lens: ...
    def unproject(self, pixels: npt.ArrayLike, device: Device = "auto") -> Tuple[Float64, Bool]: ...
    def project(self, rays: npt.ArrayLike, device: Device = "auto") -> Tuple[Float64, Bool]: ...
    def bake(self, device: Device = "auto") -> npt.NDArray[np.float32]: ...
    def info(self) -> dict[str, Any]: ...
    def to_toml(self) -> str: ...
    @property
    def model(self) -> str: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...

class View:
    @staticmethod
    def from_file(path: Path) -> View: ...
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
    def rotation(self) -> Float64: ...

class Solutions:
    @property
    def ok(self) -> Bool: ...
    @property
    def rotation(self) -> Float64: ...
    @property
    def translation(self) -> Float64: ...
    @property
    def rvec(self) -> Float64: ...
    @property
    def tvec(self) -> Float64: ...
    @property
    def reprojection_rms_px(self) -> Float64: ...
    @property
    def corners_camera(self) -> Float64: ...
    @property
    def camera_position(self) -> Float64: ...
    def __len__(self) -> int: ...

class Poses:
    @property
    def ok(self) -> Bool: ...
    @property
    def status(self) -> list[str]: ...
    @property
    def rotation(self) -> Float64: ...
    @property
    def translation(self) -> Float64: ...
    @property
    def rvec(self) -> Float64: ...
    @property
    def tvec(self) -> Float64: ...
    @property
    def reprojection_rms_px(self) -> Float64: ...
    @property
    def corners_camera(self) -> Float64: ...
    @property
    def camera_position(self) -> Float64: ...
    @property
    def second(self) -> Solutions: ...
    @property
    def ambiguous(self) -> Bool: ...
    @property
    def iterations(self) -> npt.NDArray[np.int64]: ...
    @property
    def vanishing_angle_deg(self) -> Float64: ...
    @property
    def device(self) -> Literal["gpu", "cpu"]: ...
    def to_json(self) -> str: ...
    def __len__(self) -> int: ...

def solve_poses(
    lens: Lens,
    corners: npt.ArrayLike,
    marker_size: Union[float, Tuple[float, float]],
    method: Literal["refined", "closed-form"] = "refined",
    corner_order: Literal["opencv", "apriltag"] = "opencv",
    device: Device = "auto",
) -> Poses: ...

class Reprojector:
    def __init__(
        self,
        lens: Lens,
        view: View,
        interpolation: Interpolation = "bilinear",
        background: Background = None,
        supersample: int = 1,
        device: Device = "auto",
    ) -> None: ...
    def __call__(self, image: Picture) -> Picture: ...
    def maps(self) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    @property
    def source_size(self) -> Tuple[int, int]: ...
    @property
    def output_size(self) -> Tuple[int, int]: ...
    @property
    def map_device(self) -> Literal["gpu", "cpu"]: ...

class MarkerDetector:
    def __init__(
        self,
        lens: Lens,
        markers: Union[str, Sequence[str]],
        refine: bool = True,
        device: Device = "auto",
    ) -> None: ...
    def detect(self, image: Picture) -> List[Dict[str, Any]]: ...
    @property
    def view_count(self) -> int: ...

def rectify_quad(
    image: npt.NDArray[np.uint8],
    corners: npt.ArrayLike,
    aspect: Union[None, Literal["auto"], float] = None,
    width: Optional[int] = None,
    height: Optional[int] = None,
    size: Optional[Tuple[float, float]] = None,
    pixels_per_unit: Optional[float] = None,
    keep_frame: bool = False,
    interpolation: Interpolation = "bilinear",
    background: Background = None,
    principal_point: Optional[npt.ArrayLike] = None,
    focal_px: Optional[float] = None,
    device: Device = "auto",
) -> npt.NDArray[np.uint8]: ...
def focal(
    corners: npt.ArrayLike,
    width: int,
    height: int,
    principal_point: Optional[npt.ArrayLike] = None,
) -> dict[str, Any]: ...
def device_info(device: Device = "auto") -> dict[str, Any]: ...

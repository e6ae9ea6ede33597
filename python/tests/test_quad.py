# SPDX-License-Identifier: MIT OR Apache-2.0
"""visphere.rectify_quad and visphere.focal against the command line's `rectify-quad` and
`focal`, and their errors."""

import json

import cv2
import numpy as np
import pytest
import visphere
from conftest import picture

def _projected_rectangle():
    """A 0.3 x 0.2 rectangle 1 m away, turned 25 degrees about x and 20 about y, through a pinhole
    with f = 500 px centred in a 640 x 480 picture: A B C D clockwise."""
    w, h = 0.3, 0.2
    rectangle = np.array([[-w / 2, h / 2, 0], [w / 2, h / 2, 0], [w / 2, -h / 2, 0], [-w / 2, -h / 2, 0]])
    facing = cv2.Rodrigues(np.array([np.pi, 0.0, 0.0]))[0]
    turn = cv2.Rodrigues(np.array([np.radians(25.0), np.radians(20.0), 0.0]))[0]
    K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    rvec = cv2.Rodrigues(turn @ facing)[0]
    return cv2.projectPoints(rectangle, rvec, np.array([0.0, 0.0, 1.0]), K, None)[0].reshape(4, 2)


QUAD = _projected_rectangle()


def test_rectify_quad_matches_the_command_line(cli, tmp_path):
    image = picture(480, 640, 4, np.uint8, seed=7)
    image[..., 3] = 255
    cv2.imwrite(str(tmp_path / "in.png"), cv2.cvtColor(image, cv2.COLOR_RGBA2BGRA))
    (tmp_path / "quad.json").write_text(json.dumps([QUAD.tolist()]))
    for options, kwargs in (
        ([], {}),
        (["--aspect", "1.5", "--width", "300"], {"aspect": 1.5, "width": 300}),
        (["--keep-frame", "--interpolation", "bicubic"], {"keep_frame": True, "interpolation": "bicubic"}),
        (["--size", "0.3x0.2", "--pixels-per-unit", "1000"], {"size": (0.3, 0.2), "pixels_per_unit": 1000.0}),
    ):
        cli.run("rectify-quad", "in.png", "--corners", "quad.json", "-o", "out.png", "--overwrite", *options)
        from_cli = cv2.cvtColor(cv2.imread(str(tmp_path / "out.png"), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGRA2RGBA)
        ours = visphere.rectify_quad(image, QUAD, device="cpu", **kwargs)
        np.testing.assert_array_equal(ours, from_cli)
    # The channels of the input come back.
    assert visphere.rectify_quad(image[..., :3], QUAD).shape[2] == 3
    assert visphere.rectify_quad(image[..., 0], QUAD).ndim == 2


def test_focal_matches_the_command_line(cli, tmp_path):
    (tmp_path / "quad.json").write_text(json.dumps([QUAD.tolist()]))
    from_cli = cli.json("focal", "--corners", "quad.json", "--image-size", "640x480")["quads"][0]
    ours = visphere.focal(QUAD, 640, 480)
    assert from_cli.pop("id") == "0" and from_cli.pop("status") == "ok"
    assert ours == from_cli
    assert ours["focal_px"] == pytest.approx(500.0, rel=1e-9) and ours["aspect"] == pytest.approx(1.5, rel=1e-9)
    shifted = visphere.focal(QUAD, 640, 480, principal_point=(300.0, 200.0))
    assert shifted["principal_point"] == [300.0, 200.0] and shifted["focal_px"] != ours["focal_px"]


def test_quad_errors():
    image = picture(480, 640, 3, np.uint8)
    with pytest.raises(visphere.QuadError, match="counter-clockwise"):
        visphere.rectify_quad(image, QUAD[::-1])
    with pytest.raises(visphere.QuadError, match="outside"):
        visphere.rectify_quad(image, QUAD + 1000)
    with pytest.raises(visphere.QuadError, match="aspect ratio must be positive"):
        visphere.rectify_quad(image, QUAD, aspect=-1.0)
    with pytest.raises(visphere.QuadError, match="above visphere's limit"):
        visphere.rectify_quad(image, QUAD, width=1_000_000, height=1_000_000)
    with pytest.raises(visphere.InvalidInputError, match="8-bit"):
        visphere.rectify_quad(image.astype(np.uint16), QUAD)
    with pytest.raises(visphere.InvalidInputError, match=r"corners: shape \[3, 2\]"):
        visphere.rectify_quad(image, QUAD[:3])
    with pytest.raises(visphere.QuadError, match="collinear"):
        visphere.focal([[0, 0], [1, 0], [2, 0], [0, 1]], 640, 480)
    # A principal point far off the picture lost the vanishing points to rounding ("no perspective").
    for far in [(1e200, 0.0), (-641.0, 240.0), (320.0, 960.0)]:
        with pytest.raises(visphere.QuadError, match="more than the picture's size off the 640x480 picture"):
            visphere.focal(QUAD, 640, 480, principal_point=far)
        with pytest.raises(visphere.QuadError, match="more than the picture's size off"):
            visphere.rectify_quad(image, QUAD, principal_point=far)
    square = np.array([[100.0, 100.0], [200.0, 100.0], [200.0, 200.0], [100.0, 200.0]])
    no_perspective = visphere.focal(square, 640, 480)
    assert no_perspective["focal_px"] is None and "no perspective" in no_perspective["focal_undefined"]
    assert no_perspective["aspect"] == pytest.approx(1.0)


def test_device_info_and_notices():
    info = visphere.device_info("cpu")
    assert info["device"] == "cpu" and info["adapter"] is None
    auto = visphere.device_info()
    assert auto["device"] in ("cpu", "gpu")
    if auto["device"] == "gpu":
        assert auto["limits"]["max_texture_dimension_2d"] >= 2048
    with pytest.raises(visphere.InvalidInputError, match="device"):
        visphere.device_info("npu")
    assert issubclass(visphere.Notice, UserWarning)
    assert issubclass(visphere.NoAdapterError, visphere.DeviceError) and issubclass(visphere.DeviceError, RuntimeError)
    assert issubclass(visphere.FileError, OSError) and issubclass(visphere.FileFormatError, ValueError)


def test_every_public_name_has_a_docstring():
    for name in visphere.__all__:
        obj = getattr(visphere, name)
        if name == "__version__":
            continue
        assert obj.__doc__ and len(obj.__doc__) > 20, name
        for attribute, member in vars(obj).items() if isinstance(obj, type) else ():
            if not attribute.startswith("_") and callable(member) or isinstance(member, property):
                assert getattr(member, "__doc__", None), f"{name}.{attribute}"


def test_a_map_the_process_cannot_allocate_is_a_memory_error():
    # In a child process whose address space is limited to 1.5 GB: a 16384 x 16384 view's
    # reprojection map is 2 GiB.
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent(
        """
        import resource, sys, visphere
        resource.setrlimit(resource.RLIMIT_AS, (1_500_000_000, 1_500_000_000))
        lens = visphere.Lens.universal(0.0, 64, 64, fov_deg=180.0)
        view = visphere.View.rectilinear(16384, 16384, fov_deg=90.0)
        try:
            visphere.Reprojector(lens, view, device="cpu")
        except visphere.OutOfMemoryError as error:
            assert isinstance(error, MemoryError)
            print(error)
            sys.exit(0)
        sys.exit("no error")
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "the 16384x16384 reprojection map needs 2.0 GiB" in done.stdout

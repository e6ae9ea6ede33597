# SPDX-License-Identifier: MIT OR Apache-2.0
"""visphere.Lens: constructors, the maps both ways, shapes, dtypes, errors, and the command line
and OpenCV as references."""

import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
import visphere
from conftest import FIXTURES, GPU, REQUIRE_GPU, under_memory_limit, write_lens


def random_rays(n, max_deg, seed=1):
    rng = np.random.default_rng(seed)
    theta = np.radians(rng.uniform(0, max_deg, n))
    phi = rng.uniform(-np.pi, np.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)


def test_universal_fisheye_round_trip(device):
    lens = visphere.Lens.universal(0.0, 640, 480, fov_deg=200.0)
    assert (lens.model, lens.width, lens.height) == ("universal", 640, 480)
    rays = random_rays(500, 99.0)
    pixels, valid = lens.project(rays, device=device)
    assert pixels.shape == (500, 2) and pixels.dtype == np.float64 and valid.all()
    back, valid = lens.unproject(pixels, device=device)
    assert back.shape == (500, 3) and valid.all()
    # f64 on the CPU; the GPU kernel is f32 (about 1e-4 px, 1e-6 rad).
    tolerance = 1e-9 if device == "cpu" else 2e-5
    np.testing.assert_allclose(back, rays, atol=tolerance)


def test_outside_the_domain_is_nan_and_invalid():
    lens = visphere.Lens.universal(1.0, 640, 480, fov_deg=90.0)
    pixels, valid = lens.project(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]))
    assert valid.tolist() == [True, False]
    assert np.isnan(pixels[1]).all() and not np.isnan(pixels[0]).any()


def test_fov_and_focal_forms_agree():
    by_fov = visphere.Lens.universal(1.0, 800, 600, fov_deg=90.0)
    by_focal = visphere.Lens.universal(1.0, 800, 600, focal_px=400.0)
    pixel = np.array([[10.0, 20.0]])
    np.testing.assert_allclose(by_fov.unproject(pixel)[0], by_focal.unproject(pixel)[0], atol=1e-12)
    shifted = visphere.Lens.universal(1.0, 800, 600, focal_px=400.0, cx=300.0, cy=200.0)
    rays, _ = shifted.unproject(np.array([[300.0, 200.0]]))
    np.testing.assert_allclose(rays, [[0, 0, 1]], atol=1e-12)


def test_inputs_of_other_dtypes_layouts_and_lists_are_converted():
    lens = visphere.Lens.universal(0.5, 640, 480, fov_deg=160.0)
    pixels = np.array([[1.0, 2.0], [300.0, 200.0], [600.0, 400.0]])
    expected, _ = lens.unproject(pixels)
    wide = np.zeros((3, 4))
    wide[:, ::2] = pixels
    strided = wide[:, ::2]
    assert not strided.flags.c_contiguous
    for variant in (pixels.astype(np.float32), strided, pixels.tolist(), np.asfortranarray(pixels)):
        rays, _ = lens.unproject(variant)
        np.testing.assert_allclose(rays, expected, atol=1e-6)
    assert lens.unproject(np.zeros((0, 2)))[0].shape == (0, 3)


def test_points_of_any_leading_shape_keep_it():
    # cv2's (N, 1, 2), a grid (H, W, 2), one point (2,): the outputs keep the leading shape.
    lens = visphere.Lens.universal(0.0, 640, 480, fov_deg=200.0)
    pixels = np.array([[1.0, 2.0], [300.0, 200.0], [600.0, 400.0], [-50.0, 10.0]])
    rays, valid = lens.unproject(pixels)
    for shape in ((4, 1, 2), (2, 2, 2), (1, 4, 2)):
        shaped_rays, shaped_valid = lens.unproject(pixels.reshape(shape))
        assert shaped_rays.shape == shape[:-1] + (3,) and shaped_valid.shape == shape[:-1]
        np.testing.assert_array_equal(shaped_rays.reshape(-1, 3), rays)
        np.testing.assert_array_equal(shaped_valid.reshape(-1), valid)
        back, back_valid = lens.project(shaped_rays)
        assert back.shape == shape and back_valid.shape == shape[:-1]
    one_ray, one_valid = lens.unproject(pixels[1])
    assert one_ray.shape == (3,) and one_valid.shape == () and bool(one_valid)
    np.testing.assert_array_equal(one_ray, rays[1])
    pixel, pixel_valid = lens.project(one_ray)
    assert pixel.shape == (2,) and bool(pixel_valid)
    np.testing.assert_allclose(pixel, pixels[1], atol=1e-9)


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.zeros((3, 3)), "pixels: shape [3, 3], expected (..., 2): (N, 2), (N, 1, 2) or (2,)"),
        (np.zeros(3), "pixels: shape [3], expected (..., 2)"),
        (np.float64(2.0), "pixels: shape [1], expected (..., 2)"),  # numpy makes it 1-d
        (["a", "b"], "pixels: not an array of numbers"),
    ],
)
def test_bad_shapes_name_the_argument(bad, message):
    lens = visphere.Lens.universal(1.0, 640, 480, fov_deg=90.0)
    with pytest.raises(visphere.InvalidInputError) as raised:
        lens.unproject(bad)
    assert message in str(raised.value)
    assert isinstance(raised.value, ValueError) and isinstance(raised.value, visphere.Error)


def test_lens_errors_name_the_field():
    with pytest.raises(visphere.LensError, match="fov_deg"):
        visphere.Lens.universal(1.0, 640, 480, fov_deg=200.0)
    with pytest.raises(visphere.LensError, match="width"):
        visphere.Lens.universal(1.0, 0, 480, fov_deg=90.0)
    with pytest.raises(visphere.InvalidInputError, match="height: -5, expected a whole number of pixels"):
        visphere.Lens.universal(1.0, 640, -5, fov_deg=90.0)
    with pytest.raises(visphere.InvalidInputError, match="width: -1"):
        visphere.Lens.from_opencv_fisheye(np.eye(3), np.zeros(4), -1, 480)
    with pytest.raises(visphere.InvalidInputError, match="width: 1099511627776 pixels, above visphere's limit"):
        visphere.Lens.universal(1.0, 2**40, 480, fov_deg=90.0)
    with pytest.raises(visphere.InvalidInputError, match="exactly one of fov_deg and focal_px"):
        visphere.Lens.universal(1.0, 640, 480)
    with pytest.raises(visphere.InvalidInputError, match="fov_axis"):
        visphere.Lens.universal(1.0, 640, 480, fov_deg=90.0, fov_axis="sideways")
    with pytest.raises(visphere.InvalidInputError, match="dist: 3 distortion coefficients"):
        visphere.Lens.from_opencv(np.eye(3), [0.1, 0.2, 0.3], 640, 480)
    with pytest.raises(visphere.InvalidInputError, match="K: not a camera matrix"):
        visphere.Lens.from_opencv(np.ones((3, 3)), np.zeros(5), 640, 480)
    with pytest.raises(visphere.InvalidInputError, match="K: 4 numbers, expected 9"):
        visphere.Lens.from_opencv(np.eye(2), np.zeros(5), 640, 480)
    # A principal point a picture size off the picture is a crop's; 1e308 px off is nobody's.
    far = np.array([[300.0, 0, 1e308], [0, 300, 240], [0, 0, 1]])
    with pytest.raises(visphere.LensError, match="field `cx`: 1e308: the principal point is more than 64 picture sizes"):
        visphere.Lens.from_opencv_fisheye(far, np.zeros(4), 640, 480)
    with pytest.raises(visphere.LensError, match="field `cy`"):
        visphere.Lens.universal(0.0, 640, 480, focal_px=300.0, cy=-1e9)
    assert visphere.Lens.from_opencv(np.array([[300.0, 0, 1400], [0, 300, 240], [0, 0, 1]]), np.zeros(5), 640, 480).width == 640


def test_files_that_are_missing_or_malformed(tmp_path):
    with pytest.raises(visphere.FileError) as raised:
        visphere.Lens.from_file(tmp_path / "missing.toml")
    assert isinstance(raised.value, OSError) and "missing.toml" in str(raised.value)
    bad = write_lens(tmp_path / "bad.toml", "model = \n")
    with pytest.raises(visphere.FileFormatError, match="bad.toml"):
        visphere.Lens.from_file(bad)
    with pytest.raises(visphere.FileFormatError, match="garbage.yaml"):
        visphere.Lens.import_calibration(write_lens(tmp_path / "garbage.yaml", "[1, 2"))


def test_control_characters_from_a_file_are_escaped_in_messages(tmp_path):
    # A key that sets the terminal's title: Python prints an exception's message as it is, so
    # the message carries the escapes, not the characters (as the command line's do).
    hostile = write_lens(tmp_path / "evil.toml", '"\\u001b]0;TITLE\\u0007" = 1\n')
    with pytest.raises(visphere.Error) as raised:
        visphere.Lens.from_file(hostile)
    message = str(raised.value)
    assert "\\u{1b}]0;TITLE\\u{7}" in message, message
    assert not any(ord(c) < 0x20 or 0x7F <= ord(c) < 0xA0 for c in message), message


def camera_matrix(fx, fy, cx, cy, skew=0.0):
    return np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def test_opencv_fisheye_matches_cv2_fisheye():
    K = camera_matrix(280.0, 279.0, 322.0, 241.0)
    D = np.array([[0.05], [-0.02], [0.004], [-0.0005]])  # the shape cv2.fisheye.calibrate returns
    lens = visphere.Lens.from_opencv_fisheye(K, D, 640, 480)
    assert lens.model == "kb4"
    # OpenCV's fisheye takes theta = atan(r / z), which folds beyond 90 degrees; visphere's KB4
    # takes atan2 and goes on to the polynomial's turning point.
    rays = random_rays(400, 89.5, seed=2)
    ours, valid = lens.project(rays)
    assert valid.all()
    theirs, _ = cv2.fisheye.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    np.testing.assert_allclose(ours, theirs.reshape(-1, 2), atol=1e-8)
    # The inverse against cv2.fisheye.undistortPoints (normalised points, rays short of 90 deg).
    front = random_rays(400, 80.0, seed=3)
    pixels, _ = lens.project(front)
    back, valid = lens.unproject(pixels)
    normalised = cv2.fisheye.undistortPoints(pixels.reshape(-1, 1, 2), K, D).reshape(-1, 2)
    expected = np.column_stack([normalised, np.ones(len(normalised))])
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    assert valid.all()
    np.testing.assert_allclose(back, expected, atol=1e-7)


def test_opencv_fisheye_skew_is_alpha_times_fx():
    fx, alpha = 280.0, 0.01
    K = camera_matrix(fx, 279.0, 322.0, 241.0, skew=alpha * fx)
    D = np.array([0.05, -0.02, 0.004, -0.0005])
    lens = visphere.Lens.from_opencv_fisheye(K, D, 640, 480)
    rays = random_rays(100, 89.5, seed=4)
    theirs, _ = cv2.fisheye.projectPoints(
        rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), camera_matrix(fx, 279.0, 322.0, 241.0), D, alpha=alpha
    )
    np.testing.assert_allclose(lens.project(rays)[0], theirs.reshape(-1, 2), atol=1e-8)


@pytest.mark.parametrize(
    "dist",
    [
        [-0.28, 0.07, 0.001, -0.0005],
        [-0.28, 0.07, 0.001, -0.0005, -0.008],
        [0.4, -0.1, 0.001, 0.0007, 0.01, 0.7, -0.05, 0.02],
        [0.4, -0.1, 0.001, 0.0007, 0.01, 0.7, -0.05, 0.02, 0.001, -0.0005, 0.0008, 0.0002, 0.0, 0.0],
    ],
)
def test_opencv_pinhole_matches_cv2_project_points(dist):
    K = camera_matrix(500.0, 498.0, 319.0, 241.0)
    lens = visphere.Lens.from_opencv(K, np.array(dist).reshape(1, -1), 640, 480)
    assert lens.model == "opencv"
    rays = random_rays(300, 30.0, seed=5)
    ours, valid = lens.project(rays)
    assert valid.all()
    theirs, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, np.array(dist))
    np.testing.assert_allclose(ours, theirs.reshape(-1, 2), atol=1e-8)


def test_bake_matches_the_command_line(cli, fisheye_path, device):
    lens = visphere.Lens.from_file(fisheye_path)
    baked = lens.bake(device=device)
    assert baked.shape == (480, 640, 4) and baked.dtype == np.float32
    cli.run("bake", "--lens", fisheye_path, "--output", "map.exr")
    from_cli = visphere.Lens.from_file(cli.workdir / "map.exr")
    assert from_cli.model == "vector-map"
    np.testing.assert_allclose(baked, from_cli.bake(), atol=1e-5)
    valid = baked[..., 3] == 1.0
    np.testing.assert_allclose(np.linalg.norm(baked[valid][:, :3], axis=1), 1.0, atol=1e-5)


def test_info_is_the_command_lines(cli, kb4_path):
    assert visphere.Lens.from_file(kb4_path).info() == cli.json("lens", "info", kb4_path)


@pytest.mark.parametrize(
    "relative, camera",
    [
        ("kalibr/camchain-wiki.yaml", 1),
        ("gyroflow/GoPro_HERO8_Black_Wide_2.7k_4by3.json", None),
        ("basalt/euroc_ds_calib.json", "0"),
        ("opencv/fisheye_calibration.yml", None),
    ],
)
def test_import_calibration_is_the_command_lines(cli, relative, camera):
    source = FIXTURES / "calibrations" / relative
    lens = visphere.Lens.import_calibration(source, camera=camera)
    args = ["lens", "import", source, "-o", "imported.toml"]
    if camera is not None:
        args += ["--camera", camera]
    cli.run(*args)
    from_cli = visphere.Lens.from_file(cli.workdir / "imported.toml")
    assert lens.to_toml() == from_cli.to_toml()
    doubled = visphere.Lens.import_calibration(source, camera=camera, size=(lens.width * 2, lens.height * 2))
    assert (doubled.width, doubled.height) == (lens.width * 2, lens.height * 2)


def test_a_rig_without_a_camera_lists_its_cameras():
    with pytest.raises(visphere.FileFormatError, match="cameras in this file .*`camera=` in Python"):
        visphere.Lens.import_calibration(FIXTURES / "calibrations" / "kalibr" / "camchain-wiki.yaml")
    with pytest.raises(visphere.InvalidInputError, match="camera: a name"):
        visphere.Lens.import_calibration(FIXTURES / "calibrations" / "kalibr" / "camchain-wiki.yaml", camera=1.5)


def test_to_toml_round_trips(tmp_path):
    lens = visphere.Lens.from_opencv_fisheye(camera_matrix(280, 279, 322, 241), [0.05, -0.02, 0.004, -0.0005], 640, 480)
    path = tmp_path / "lens.toml"
    path.write_text(lens.to_toml())
    again = visphere.Lens.from_file(path)
    rays = random_rays(50, 95.0)
    np.testing.assert_array_equal(lens.project(rays)[0], again.project(rays)[0])
    assert json.dumps(lens.info()) == json.dumps(again.info())


def _unproject_in_a_worker(lens, pixels):
    """Runs in another process: the lens came there by pickle."""
    return lens.unproject(pixels, device="cpu")[0]


def test_lenses_and_views_pickle_exactly(cli, fisheye_path):
    """multiprocessing, concurrent.futures and joblib hand lenses to workers by pickle, and
    copy.deepcopy uses it: every kind of lens and view comes back the same, to the bit."""
    import concurrent.futures
    import copy
    import multiprocessing
    import pickle

    K = camera_matrix(280, 279, 322, 241)
    cli.run("bake", "--lens", fisheye_path, "--output", "pickled-map.exr")
    lenses = [
        visphere.Lens.from_file(fisheye_path),
        visphere.Lens.universal(0.3, 640, 480, focal_px=180.5, cx=300.25),
        visphere.Lens.from_opencv(K, [0.1, -0.05, 0.001, 0.002, 0.01], 640, 480),
        visphere.Lens.from_opencv_fisheye(K, [0.05, -0.02, 0.004, -0.0005], 640, 480),
        visphere.Lens.import_calibration(FIXTURES / "calibrations" / "basalt" / "euroc_ds_calib.json", camera="cam0"),
        visphere.Lens.from_file(cli.workdir / "pickled-map.exr"),
    ]
    for lens in lenses:
        pixels = np.array([[0.0, 0.0], [lens.width / 3.0, lens.height / 2.0 + 0.25], [lens.width - 1.0, lens.height - 1.0]])
        for again in (pickle.loads(pickle.dumps(lens)), copy.deepcopy(lens)):
            assert type(again) is visphere.Lens and again.model == lens.model
            assert (again.width, again.height) == (lens.width, lens.height)
            np.testing.assert_array_equal(again.unproject(pixels, device="cpu")[0], lens.unproject(pixels, device="cpu")[0])
    assert lenses[-1].model == "vector-map"
    # Into a worker process started afresh (spawn: nothing inherited).
    pixels = np.array([[10.0, 20.0], [320.0, 240.0]])
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        for lens in (lenses[3], lenses[-1]):
            np.testing.assert_array_equal(pool.submit(_unproject_in_a_worker, lens, pixels).result(),
                                          lens.unproject(pixels, device="cpu")[0])
    views = [
        visphere.View.rectilinear(320, 240, 90.0, yaw_deg=20.0, pitch_deg=-5.0, roll_deg=1.5),
        visphere.View.equirectangular(400, 200, yaw_deg=33.0),
        visphere.View.of_lens(lenses[3], rotation=cv2.Rodrigues(np.array([0.1, 0.3, -0.2]))[0]),
    ]
    image = np.random.default_rng(3).integers(0, 256, (480, 640, 3), np.uint8)
    for view in views:
        again = pickle.loads(pickle.dumps(view))
        np.testing.assert_array_equal(again.rotation, view.rotation)
        assert repr(again) == repr(view)
        np.testing.assert_array_equal(visphere.Reprojector(lenses[3], again, device="cpu")(image),
                                      visphere.Reprojector(lenses[3], view, device="cpu")(image))
    with pytest.raises(visphere.InvalidInputError, match="not a pickled visphere.Lens"):
        visphere.Lens._from_state(("lens-file", 3))
    with pytest.raises(visphere.InvalidInputError, match="16 bytes each"):
        visphere.Lens._from_state(("vector-map", 2, 1, b"\0" * 17))
    with pytest.raises(visphere.InvalidInputError, match="texels"):
        visphere.Lens._from_state(("vector-map", 2, 2, b"\0" * 16))


def test_opening_the_gpu_on_a_headless_machine_prints_nothing(tmp_path):
    """Without ``XDG_RUNTIME_DIR`` (a container, a CI runner), Mesa's Vulkan drivers printed
    "error: XDG_RUNTIME_DIR is invalid or not set in the environment." twice when the device
    opened; the package names a Wayland display that cannot exist while it opens the device,
    and leaves the environment as it found it."""
    if not GPU:
        if REQUIRE_GPU:
            pytest.fail("VISPHERE_REQUIRE_GPU=1 but no GPU adapter opens")
        pytest.skip("no GPU adapter")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("XDG_", "WAYLAND_"))}
    script = (
        "import os, visphere\n"
        "info = visphere.device_info('gpu')\n"
        "print(info['device'], 'WAYLAND_DISPLAY' in os.environ)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["gpu", "False"], done.stdout
    assert "XDG_RUNTIME_DIR" not in done.stderr, done.stderr


def test_outputs_this_process_cannot_hold_are_a_memory_error(tmp_path):
    """Under an address-space limit that holds the inputs but not the outputs, unproject,
    project and solve_poses raise ``OutOfMemoryError`` (the outputs, sized by the input's
    length, were allocated unchecked: the interpreter aborted)."""
    setup = """
import numpy as np, visphere
lens = visphere.Lens.universal(0.5, 640, 480, fov_deg=180)
pixels = np.full((20_000_000, 2), 100.0)
rays = np.tile([0.0, 0.0, 1.0], (20_000_000, 1))
quads = np.tile(np.array([[300, 200], [340, 200], [340, 240], [300, 240]], float), (4_000_000, 1, 1))
lens.unproject(pixels[:8], device="cpu"); lens.project(rays[:8], device="cpu")
visphere.solve_poses(lens, quads[:8], 0.1, device="cpu")
"""
    calls = [
        "lens.unproject(pixels, device='cpu')",
        "lens.project(rays, device='cpu')",
        "visphere.solve_poses(lens, quads, 0.1, device='cpu')",
    ]
    lines = under_memory_limit(setup, calls, 384, tmp_path)
    assert len(lines) == 3 and all(line.startswith("OutOfMemoryError") for line in lines), lines

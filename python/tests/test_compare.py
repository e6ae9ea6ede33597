# SPDX-License-Identifier: MIT OR Apache-2.0
"""visphere.compare against the command line's `compare` (the same figures of the same
pictures), OpenCV's PSNR and scikit-image's SSIM as the fixture recorded them, masks, depths and
errors."""

import json
import shutil

import cv2
import numpy as np
import pytest
import visphere
from conftest import FIXTURES, picture, under_memory_limit

COMPARE = FIXTURES / "compare"
# The keys of `visphere compare`'s JSON that are figures (the rest name the files and the verdict).
FIGURES = (
    "size", "pixels", "lsb_scale", "psnr_db", "max_abs_lsb", "max_alpha_lsb", "mean_abs_lsb",
    "outliers", "outlier_share", "tolerance_lsb", "non_finite", "ssim",
)


def close(got, want):
    """Equal, or within 1e-12 relative for floats (the channels' order, BGR or RGB, changes the
    order of the sums)."""
    if isinstance(want, float) and isinstance(got, float):
        return abs(got - want) <= 1e-12 * max(abs(want), 1.0)
    return got == want


def cli_figures(cli, *args):
    """`visphere compare ARGS`'s JSON, whether the pictures pass its tolerances or not."""
    done = cli.run("compare", *args, check=False)
    assert done.returncode in (0, 1), done.stderr
    return json.loads(done.stdout)


def read(path):
    """A picture as OpenCV reads it: BGR or BGRA, at its depth."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert image is not None, path
    return image


def test_figures_are_the_command_lines_and_the_references(cli, tmp_path):
    expected = json.loads((COMPARE / "expected.json").read_text())
    for pair in expected["pairs"]:
        for name in (pair["a"], pair["b"]):
            shutil.copy(COMPARE / name, tmp_path / name)
        got = visphere.compare(read(COMPARE / pair["a"]), read(COMPARE / pair["b"]), max_lsb=2)
        from_cli = cli_figures(cli, pair["a"], pair["b"], "--max-lsb", "2")
        for key in FIGURES:
            assert close(got[key], from_cli[key]), (pair["b"], key, got[key], from_cli[key])
        # OpenCV's cv2.PSNR and scikit-image's SSIM, recorded with the fixture.
        for key in ("psnr_db", "ssim", "max_abs_lsb", "mean_abs_lsb"):
            assert abs(got[key] - pair[key]) <= 1e-9 * max(abs(pair[key]), 1.0), (key, got[key], pair[key])


def test_identical_pictures_and_every_depth_and_layout():
    for dtype in (np.uint8, np.uint16, np.float32):
        for channels in (1, 3, 4):
            a = picture(40, 50, channels, dtype, seed=3)
            same = visphere.compare(a, a.copy())
            assert same["psnr_db"] is None and same["ssim"] == 1.0 and same["outliers"] == 0, (dtype, channels)
            assert same["size"] == [50, 40] and same["pixels"] == 2000
            assert same["lsb_scale"] == (65535 if dtype == np.uint16 else 255)
    # One level apart everywhere: exactly 1 LSB, no outlier at max_lsb=1 (16-bit levels read as
    # levels, not through the f32 that holds them).
    a = picture(64, 64, 3, np.uint16, seed=4)
    a = np.minimum(a, 65534)
    one = visphere.compare(a, a + 1, max_lsb=1)
    assert (one["max_abs_lsb"], one["mean_abs_lsb"], one["outliers"]) == (1.0, 1.0, 0)
    # A strided view and a Fortran-ordered copy read as the pictures they show.
    big = picture(80, 100, 4, np.uint8, seed=5)
    view = big[::2, ::2]
    assert visphere.compare(view, np.ascontiguousarray(view))["psnr_db"] is None
    assert visphere.compare(np.asfortranarray(view), np.ascontiguousarray(view))["psnr_db"] is None


def test_a_mask_keeps_its_true_pixels_as_the_command_lines_does(cli, tmp_path):
    a = read(COMPARE / "a.png")
    noisy = read(COMPARE / "noisy.png")
    h, w = a.shape[:2]
    keep = np.zeros((h, w), bool)
    keep[:, : w // 3] = True
    for name in ("a.png", "noisy.png"):
        shutil.copy(COMPARE / name, tmp_path / name)
    cv2.imwrite(str(tmp_path / "mask.png"), np.where(keep, 255, 0).astype(np.uint8))
    from_cli = cli_figures(cli, "noisy.png", "a.png", "--mask", "mask.png")
    for mask in (keep, keep.astype(np.uint8) * 255, keep.astype(np.float32)):
        got = visphere.compare(noisy, a, mask=mask)
        assert got["pixels"] == int(keep.sum())
        for key in FIGURES:
            assert close(got[key], from_cli[key]), (key, got[key], from_cli[key])
    nothing = visphere.compare(noisy, a, mask=np.zeros((h, w), bool))
    assert nothing["pixels"] == 0 and nothing["ssim"] is None


def test_bad_arguments_name_themselves():
    a = picture(16, 16, 3, np.uint8)
    with pytest.raises(visphere.InvalidInputError, match="differ in size"):
        visphere.compare(a, picture(16, 17, 3, np.uint8))
    with pytest.raises(visphere.InvalidInputError, match="max_lsb"):
        visphere.compare(a, a, max_lsb=-1)
    with pytest.raises(visphere.InvalidInputError, match="max_lsb"):
        visphere.compare(a, a, max_lsb=float("nan"))
    with pytest.raises(visphere.InvalidInputError, match="mask"):
        visphere.compare(a, a, mask=np.ones((16, 16, 3), bool))
    with pytest.raises(visphere.InvalidInputError, match="the mask is 8x8"):
        visphere.compare(a, a, mask=np.ones((8, 8), bool))
    with pytest.raises(visphere.InvalidInputError, match="dtype"):
        visphere.compare(a.astype(np.int32), a)
    with pytest.raises(visphere.InvalidInputError, match="a numpy array"):
        visphere.compare([[1, 2]], a)


def test_the_difference_picture_is_the_command_lines(cli, tmp_path):
    """``visphere.difference`` gives the pixels ``visphere compare --diff`` writes, for the
    fixture's pairs read by OpenCV (BGR), and at another gain the same differences scaled."""
    for name in ("noisy.png", "shifted.png"):
        for file in ("a.png", name):
            shutil.copy(COMPARE / file, tmp_path / file)
        cli_figures(cli, "a.png", name, "--diff", f"diff-{name}")
        written = cv2.imread(str(tmp_path / f"diff-{name}"), cv2.IMREAD_UNCHANGED)
        written = written if written.ndim == 2 else written[..., 0]
        got = visphere.difference(read(COMPARE / "a.png"), read(COMPARE / name))
        assert got.dtype == np.uint8 and got.shape == written.shape
        assert np.array_equal(got, written), name
        assert got.max() > 0
        # Gain 1: each pixel's largest difference in LSB itself (8-bit pictures).
        a, b = read(COMPARE / "a.png").astype(int), read(COMPARE / name).astype(int)
        unit = visphere.difference(read(COMPARE / "a.png"), read(COMPARE / name), gain=1.0)
        assert np.array_equal(unit, np.abs(a - b).max(axis=2))


def test_float64_pictures_compare_as_their_float32_roundings():
    a = picture(40, 50, 3, np.float64, seed=5)
    b = np.clip(a + np.random.default_rng(6).normal(0, 0.01, a.shape), 0, 1)
    assert visphere.compare(a, b) == visphere.compare(a.astype(np.float32), b.astype(np.float32))
    assert np.array_equal(
        visphere.difference(a, b), visphere.difference(a.astype(np.float32), b.astype(np.float32))
    )


def test_the_difference_picture_of_every_depth_and_its_errors():
    a = picture(12, 16, 3, np.float32)
    b = a.copy()
    b[3, 4, 1] += 2.0 / 255.0
    b[5, 6, 0] = np.nan
    got = visphere.difference(a, b)
    assert got.shape == (12, 16) and got[3, 4] == 32 and got[5, 6] == 255
    assert np.count_nonzero(got) == 2
    sixteen = (a * 65535).round().astype(np.uint16)
    assert np.count_nonzero(visphere.difference(sixteen, sixteen)) == 0
    with pytest.raises(visphere.InvalidInputError, match="differ in size"):
        visphere.difference(a, picture(13, 16, 3, np.float32))
    with pytest.raises(visphere.InvalidInputError, match="gain"):
        visphere.difference(a, a, gain=0)
    with pytest.raises(visphere.InvalidInputError, match="gain"):
        visphere.difference(a, a, gain=float("inf"))


def test_a_picture_this_process_cannot_copy_is_a_memory_error(tmp_path):
    """Under an address-space limit (a small container, ``ulimit -v``) that holds the pictures
    but not their conversion, ``compare`` and a ``Reprojector`` raise ``OutOfMemoryError``:
    the conversions are probed first (they aborted the interpreter, SIGABRT)."""
    setup = """
import numpy as np, visphere
a = np.zeros((6000, 8000, 4), np.uint16)
visphere.compare(a[:16, :16], a[:16, :16])
rp = visphere.Reprojector(visphere.Lens.universal(1.0, 8000, 6000, fov_deg=90),
                          visphere.View.rectilinear(64, 48, 60), device="cpu")
"""
    lines = under_memory_limit(setup, ["visphere.compare(a, a)", "rp(a)"], 512, tmp_path)
    assert len(lines) == 2 and all(line.startswith("OutOfMemoryError") for line in lines), lines
    assert "a: converting its 8000x6000 pixels" in lines[0], lines[0]

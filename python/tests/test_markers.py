# SPDX-License-Identifier: MIT OR Apache-2.0
"""`visphere.MarkerDetector` on the README example's picture (OpenCV's own ArUco marker images,
cast through a 200-degree fisheye by its script): every marker found, the one 100 degrees
off-axis too (cv2.aruco misses it, `test_examples.py`), with corners that solve to the recorded
truth; the same corners as `visphere detect`; and bad input refused with a clear error."""

import json

import cv2
import numpy as np
import pytest
import visphere
from conftest import ROOT

EXAMPLES = ROOT / "examples" / "python"


def rotation_error_deg(a, b):
    r = np.asarray(a).T @ np.asarray(b)
    return np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1)))


def test_every_marker_is_found_and_solves_to_its_truth():
    truth = {m["id"]: m for m in json.loads((EXAMPLES / "aruco_fisheye_truth.json").read_text())["markers"]}
    picture = cv2.imread(str(EXAMPLES / "aruco_fisheye.png"))
    lens = visphere.Lens.from_file(EXAMPLES / "fisheye_200.toml")
    detector = visphere.MarkerDetector(lens, "aruco:4x4_50")
    assert detector.search == "candidates" and detector.view_count == 0
    found = detector.detect(picture)
    assert [d["id"] for d in found] == sorted(truth)
    # The exhaustive search (views covering the lens) finds the same markers, and a grey array
    # (taken as the grey picture itself) the same corners as its RGB picture.
    exhaustive = visphere.MarkerDetector(lens, "aruco:4x4_50", search="exhaustive")
    assert exhaustive.search == "exhaustive" and exhaustive.view_count > 10
    assert [d["id"] for d in exhaustive.detect(picture)] == sorted(truth)
    grey = detector.detect(cv2.cvtColor(picture, cv2.COLOR_RGB2GRAY))
    assert [d["id"] for d in grey] == sorted(truth)
    for g, d in zip(grey, found):
        np.testing.assert_allclose(g["corners"], d["corners"], atol=0.05)
    # A Fortran-ordered grey array is the same picture (its buffer is not in rows).
    fortran = detector.detect(np.asfortranarray(cv2.cvtColor(picture, cv2.COLOR_RGB2GRAY)))
    assert [d["id"] for d in fortran] == sorted(truth)
    for f, g in zip(fortran, grey):
        np.testing.assert_array_equal(f["corners"], g["corners"])
    assert all(d["dictionary"] == "aruco:4x4_50" and d["corners"].shape == (4, 2) for d in found)
    poses = visphere.solve_poses(lens, np.stack([d["corners"] for d in found]), 0.15)
    for d, rotation, tvec in zip(found, poses.rotation, poses.tvec):
        marker = truth[d["id"]]
        # Within 1.5 % of the 1 m distance: the example casts 3 x 3 rays a pixel, so the upright
        # marker's edges (id 3, along the pixel grid) sit on a third-of-a-pixel grid.
        assert np.linalg.norm(tvec - marker["translation"]) < 0.015, d["id"]
        # A 41-pixel marker facing the camera: its tilt is ill-conditioned (a tenth of a pixel
        # turns it by degrees; cv2.solvePnP on the same corners does no better).
        assert rotation_error_deg(rotation, marker["rotation"]) < 5.0, d["id"]


def test_the_package_and_the_command_line_find_the_same_corners(cli):
    picture = cv2.imread(str(EXAMPLES / "aruco_fisheye.png"))
    lens = visphere.Lens.from_file(EXAMPLES / "fisheye_200.toml")
    found = visphere.MarkerDetector(lens, ["aruco:4x4_50"], device="cpu").detect(picture)
    quads = cli.json("detect", "--lens", EXAMPLES / "fisheye_200.toml", "--markers", "aruco:4x4_50",
                     EXAMPLES / "aruco_fisheye.png")["quads"]
    assert [q["id"] for q in quads] == [str(d["id"]) for d in found]
    for q, d in zip(quads, found):
        np.testing.assert_allclose(np.array(q["corners"]), d["corners"], atol=1e-9)


def test_bad_input_is_refused_clearly():
    lens = visphere.Lens.from_file(EXAMPLES / "fisheye_200.toml")
    with pytest.raises(visphere.InvalidInputError, match="unknown marker family"):
        visphere.MarkerDetector(lens, "aruco:9x9_50")
    with pytest.raises(visphere.InvalidInputError, match="search"):
        visphere.MarkerDetector(lens, "aruco:4x4_50", search="everywhere")
    detector = visphere.MarkerDetector(lens, "apriltag:36h11")
    with pytest.raises(visphere.InvalidInputError, match=r"120x100 pixels, but the lens is 960x960 \(another aspect"):
        detector.detect(np.zeros((100, 120, 3), np.uint8))
    with pytest.raises(visphere.InvalidInputError, match=r"size=\(480, 480\)"):
        detector.detect(np.zeros((480, 480), np.uint8))
    assert detector.detect(np.full((960, 960), 128, np.uint8)) == []

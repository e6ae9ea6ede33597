# SPDX-License-Identifier: MIT OR Apache-2.0
"""The README example's picture is what its script makes: regenerated, pixel for pixel, and the
truth it records agrees with solving the corners `cv2.aruco` finds in it."""

import json
import subprocess
import sys

import cv2
import numpy as np
import visphere
from conftest import ROOT

EXAMPLES = ROOT / "examples" / "python"


def test_the_example_picture_is_what_its_script_makes(tmp_path):
    subprocess.run([sys.executable, str(EXAMPLES / "make_aruco_fisheye.py"), str(tmp_path)], check=True, cwd=ROOT)
    made = cv2.imread(str(tmp_path / "aruco_fisheye.png"), cv2.IMREAD_UNCHANGED)
    committed = cv2.imread(str(EXAMPLES / "aruco_fisheye.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(made, committed)
    assert json.loads((tmp_path / "aruco_fisheye_truth.json").read_text()) == json.loads(
        (EXAMPLES / "aruco_fisheye_truth.json").read_text()
    )


def test_the_detected_markers_solve_near_their_truth():
    truth = {m["id"]: m for m in json.loads((EXAMPLES / "aruco_fisheye_truth.json").read_text())["markers"]}
    picture = cv2.imread(str(EXAMPLES / "aruco_fisheye.png"))
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = detector.detectMarkers(picture)
    assert sorted(ids.ravel().tolist()) == [3, 7, 12]  # the marker 100 degrees off-axis is missed
    lens = visphere.Lens.from_file(EXAMPLES / "fisheye_200.toml")
    poses = visphere.solve_poses(lens, np.array(corners), 0.15)
    for marker, tvec in zip(ids.ravel(), poses.tvec):
        # cv2.aruco's straight-edged corners on 55-pixel markers: within 3 % of the distance.
        assert np.linalg.norm(tvec - truth[marker]["translation"]) < 0.03, marker

# SPDX-License-Identifier: MIT OR Apache-2.0
"""Renders aruco_fisheye.png, the picture of the README's Python example: four ArUco markers
(DICT_4X4_50 ids 3, 7, 12 and 21, 0.15 m, each 1 m away and facing the camera) at 0, 40, 75 and
100 degrees off-axis (the last beyond the reach of cv2.aruco's detector on the raw picture), seen
through fisheye_200.toml, by casting every pixel's ray (visphere's
``Lens.unproject``, 3 x 3 rays a pixel) onto the markers' planes. The true poses go to
aruco_fisheye_truth.json, beside this script or in the folder given as the first argument. Run
from the repository root: ``python examples/python/make_aruco_fisheye.py [OUT_DIR]`` (numpy,
opencv-python-headless, visphere). ``python/tests/test_examples.py`` checks that it makes the
committed picture again, pixel for pixel.
"""

import json
import pathlib
import sys

import cv2
import numpy as np
import visphere

HERE = pathlib.Path(__file__).resolve().parent
SIDE = 0.15  # the marker's black square, metres
MODULES = 6  # 4 x 4 bits and a one-module black border
QUIET = 1.0  # white quiet zone around it, modules
MARKERS = [(3, 0.0, 0.0), (7, 40.0, -10.0), (12, 75.0, 25.0), (21, 100.0, 200.0)]  # id, off-axis, azimuth


def facing_pose(off_axis_deg, azimuth_deg, distance=1.0):
    """A marker at `distance` in the direction (off-axis, azimuth), facing the camera upright."""
    t, a = np.radians(off_axis_deg), np.radians(azimuth_deg)
    direction = np.array([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)])
    z = -direction
    x = np.cross([0.0, -1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z]), direction * distance


def main(out=HERE):
    lens = visphere.Lens.from_file(HERE / "fisheye_200.toml")
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    w, h = lens.width, lens.height
    n = 3
    accumulated = np.zeros(h * w)
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    truth = []
    bitmaps = []
    for marker_id, off_axis, azimuth in MARKERS:
        rotation, centre = facing_pose(off_axis, azimuth)
        bitmaps.append((cv2.aruco.generateImageMarker(dictionary, marker_id, MODULES), rotation, centre))
        truth.append({"id": marker_id, "rotation": rotation.tolist(), "translation": centre.tolist()})
    for i in range(n):
        for j in range(n):
            pixels = np.column_stack([(x + (j + 0.5) / n - 0.5).ravel(), (y + (i + 0.5) / n - 0.5).ravel()])
            rays, valid = lens.unproject(pixels)
            value = np.where(valid, 0.55, 0.0)  # grey walls, black beyond the lens's domain
            nearest = np.full(len(rays), np.inf)
            for bitmap, rotation, centre in bitmaps:
                normal = rotation[:, 2]
                denominator = rays @ normal
                with np.errstate(divide="ignore", invalid="ignore"):
                    depth = (centre @ normal) / denominator
                hit = valid & (denominator < 0) & (depth > 0) & (depth < nearest)
                local = (rays[hit] * depth[hit, None] - centre) @ rotation  # marker frame (x right, y up)
                u = local[:, 0] / (SIDE / MODULES) + MODULES / 2  # modules from the left
                v = -local[:, 1] / (SIDE / MODULES) + MODULES / 2  # modules from the top
                on = (u > -QUIET) & (u < MODULES + QUIET) & (v > -QUIET) & (v < MODULES + QUIET)
                inside = on & (u >= 0) & (u < MODULES) & (v >= 0) & (v < MODULES)
                shade = np.ones(on.sum())
                ui, vi = u[on].astype(int), v[on].astype(int)
                inner = inside[on]
                shade[inner] = bitmap[vi[inner], ui[inner]] / 255.0
                index = np.flatnonzero(hit)[on]
                value[index] = 0.08 + 0.84 * shade
                nearest[index] = depth[index]
            accumulated += value
    picture = np.round(accumulated.reshape(h, w) / (n * n) * 255).astype(np.uint8)
    cv2.imwrite(str(out / "aruco_fisheye.png"), picture)
    (out / "aruco_fisheye_truth.json").write_text(json.dumps({"marker_size": SIDE, "markers": truth}, indent=2) + "\n")


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)

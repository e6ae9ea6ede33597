#!/usr/bin/env python3
# SPDX-License-Identifier: MIT OR Apache-2.0
"""Bake benchmark, side by side in one run: visphere's 3840x2160 perspective-vector-map bake
(GPU kernel, GPU end to end, CPU, EXR write, and the `visphere bake` command as a user runs it)
against cv2.fisheye.initUndistortRectifyMap computing float32 maps of the same size (the
nearest per-pixel map users have today), with cv2.setNumThreads(2).

Usage: benches/bake_vs_opencv.py [--quick]   (needs opencv-python-headless and numpy)
The OpenCV call is timed before and after visphere's runs; the table uses the faster of the two
medians, so a noisy neighbour penalises visphere, not OpenCV.
"""
import os
import subprocess
import tempfile

import cv2
import numpy as np

W, H = 3840, 2160
from common import QUICK, ROOT, cargo_bench, median_ms

RUNS = 3 if QUICK else 7


def opencv_fisheye_map():
    # Equidistant fisheye (D = 0) of 200 degrees across the width, undistorted to a 3840x2160
    # rectilinear view of 100 degrees: float32 map_x, map_y.
    f = (W / 2) / np.radians(100.0)
    K = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1]], dtype=np.float64)
    D = np.zeros(4)
    P = K.copy()
    P[0, 0] = P[1, 1] = (W / 2) / np.tan(np.radians(50.0))
    return cv2.fisheye.initUndistortRectifyMap(K, D, np.eye(3), P, (W, H), cv2.CV_32FC1)


def visphere_bench():
    return cargo_bench("bake")


def cli_bake_ms(binary, tmp):
    lens = os.path.join(tmp, "lens.toml")
    with open(lens, "w") as f:
        f.write('k = 0.0\nwidth = 3840\nheight = 2160\nfov_deg = 200.0\n')
    out = os.path.join(tmp, "map.exr")
    env = dict(os.environ, XDG_RUNTIME_DIR=tmp)

    def run():
        subprocess.run([binary, "bake", "--lens", lens, "--output", out, "--overwrite"], check=True,
                       env=env, capture_output=True)

    return median_ms(run, runs=min(RUNS, 5))


def main():
    cv2.setNumThreads(2)
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    before = median_ms(opencv_fisheye_map, RUNS)
    results = visphere_bench()
    with tempfile.TemporaryDirectory() as tmp:
        results["cli_bake_exr"] = cli_bake_ms(os.path.join(ROOT, "target", "release", "visphere"), tmp)
    after = median_ms(opencv_fisheye_map, RUNS)
    opencv = min(before, after)

    rows = [
        ("visphere GPU bake, kernel only", results.get("gpu_kernel_only")),
        ("visphere GPU bake, end to end, GPU buffers and host map reused (`GpuBake::run_into`)", results.get("gpu_end_to_end_reused_output")),
        ("visphere GPU bake, end to end, GPU buffers reused, new host map (`GpuBake::run`)", results.get("gpu_end_to_end_prepared")),
        ("visphere GPU bake, end to end, first call (`gpu::bake::bake`: allocate + dispatch + readback)", results.get("gpu_end_to_end")),
        ("visphere CPU bake (f64, 2 threads)", results.get("cpu_end_to_end")),
        ("EXR write, RGBA f32 uncompressed (133 MB)", results.get("exr_write_f32")),
        ("EXR write, RGBA f16 PIZ", results.get("exr_write_f16")),
        ("PNG write, 16-bit RGBA, fast deflate", results.get("png16_write")),
        ("`visphere bake` command to .exr (process start to file)", results.get("cli_bake_exr")),
        ("cv2.fisheye.initUndistortRectifyMap, CV_32FC1 (2 threads)", opencv),
    ]
    print(f"3840x2160, median of {RUNS}; OpenCV {cv2.__version__} (before {before:.1f} ms, after {after:.1f} ms)\n")
    print("| step | ms | OpenCV map / this |")
    print("|---|---|---|")
    for name, ms in rows:
        if ms is None:
            print(f"| {name} | n/a | |")
        else:
            print(f"| {name} | {ms:.1f} | {opencv / ms:.2f}x |")


if __name__ == "__main__":
    main()

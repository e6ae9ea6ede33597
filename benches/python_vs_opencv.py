#!/usr/bin/env python3
# SPDX-License-Identifier: MIT OR Apache-2.0
"""The Python package against OpenCV from Python, side by side in one run:

1. Marker poses: ``visphere.solve_poses`` on 100,000 pinhole markers (one call, closed form and
   refined) against a Python loop of ``cv2.solvePnP(..., SOLVEPNP_IPPE_SQUARE)`` on the same
   corners (0.5 px of noise), with the accuracy of each against the truth (median and p95
   rotation and translation errors); and the per-frame case, one marker a call.
2. Reprojection: ``visphere.Reprojector`` on a 4K RGBA8 array (a 200-degree fisheye into a
   3840x2160 rectilinear view, bilinear) against ``cv2.remap`` with the same maps precomputed
   (float maps, and OpenCV's fixed-point CV_16SC2 maps, its fastest form).

Usage, with the package installed (``pip install ./python opencv-python-headless``):
``python benches/python_vs_opencv.py [--quick] [--device auto|cpu]``. It prints a Markdown table.
"""
import argparse
import os
import statistics
import sys
import tempfile
import time

import cv2
import numpy as np
import visphere

parser = argparse.ArgumentParser()
parser.add_argument("--quick", action="store_true", help="10,000 markers and fewer repeats")
parser.add_argument("--device", default="auto", choices=["auto", "cpu", "gpu"])
args = parser.parse_args()
os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.mkdtemp())

MARKERS = 10_000 if args.quick else 100_000
REPEATS = 3 if args.quick else 5
SIDE = 0.1
K = np.array([[800.0, 0.0, 639.5], [0.0, 800.0, 479.5], [0.0, 0.0, 1.0]])
OBJECT = np.array([[-SIDE / 2, SIDE / 2, 0], [SIDE / 2, SIDE / 2, 0], [SIDE / 2, -SIDE / 2, 0], [-SIDE / 2, -SIDE / 2, 0]])
cv2.setNumThreads(2)


def best_of(fn, repeats=REPEATS):
    """The fastest of `repeats` timed calls of `fn` (after one warm-up), seconds."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def rodrigues_many(rvecs):
    theta = np.linalg.norm(rvecs, axis=1, keepdims=True)
    axis = rvecs / np.maximum(theta, 1e-300)
    x, y, z = axis.T
    zero = np.zeros_like(x)
    cross = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=1).reshape(-1, 3, 3)
    outer = axis[:, :, None] * axis[:, None, :]
    s, c = np.sin(theta)[:, :, None], np.cos(theta)[:, :, None]
    return c * np.eye(3) + s * cross + (1 - c) * outer


def markers(n, seed=0):
    """True rotations and translations of `n` markers facing the camera within 60 degrees, and
    their corners through K with 0.5 px of Gaussian noise (all inside the 1280x960 picture)."""
    rng = np.random.default_rng(seed)
    rotations, translations, corners = [], [], []
    facing = np.diag([1.0, -1.0, -1.0])
    while sum(len(c) for c in corners) < n:
        m = 2 * n
        t = np.column_stack([rng.uniform(-0.3, 0.3, m), rng.uniform(-0.2, 0.2, m), rng.uniform(0.5, 1.5, m)])
        axis = rng.normal(size=(m, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        tilt = rodrigues_many(axis * np.radians(rng.uniform(0, 60, (m, 1))))
        r = tilt @ facing
        camera = np.einsum("mij,kj->mki", r, OBJECT) + t[:, None, :]
        pixels = camera[..., :2] / camera[..., 2:] * 800.0 + np.array([639.5, 479.5])
        pixels += rng.normal(0, 0.5, pixels.shape)
        inside = ((pixels >= 0) & (pixels <= [1279, 959])).all(axis=(1, 2))
        rotations.append(r[inside])
        translations.append(t[inside])
        corners.append(pixels[inside])
    return np.concatenate(rotations)[:n], np.concatenate(translations)[:n], np.ascontiguousarray(np.concatenate(corners)[:n])


def errors(rotations, translations, true_r, true_t):
    relative = np.einsum("nji,njk->nik", rotations, true_r)
    angle = np.degrees(np.arccos(np.clip((np.trace(relative, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    distance = np.linalg.norm(translations - true_t, axis=1) * 1000
    return angle, distance


def pose_section(rows):
    true_r, true_t, corners = markers(MARKERS)
    lens = visphere.Lens.from_opencv(K, np.zeros(5), 1280, 960)

    def opencv_loop():
        out_r, out_t = np.empty((MARKERS, 3)), np.empty((MARKERS, 3))
        for i, quad in enumerate(corners):
            _, rvec, tvec = cv2.solvePnP(OBJECT, quad, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            out_r[i], out_t[i] = rvec.ravel(), tvec.ravel()
        return out_r, out_t

    opencv_s = best_of(opencv_loop, max(1, REPEATS - 2))
    rvecs, tvecs = opencv_loop()
    cv_angle, cv_distance = errors(np.array([cv2.Rodrigues(r)[0] for r in rvecs]), tvecs, true_r, true_t)
    results = {}
    for method in ("closed-form", "refined"):
        solve = lambda: visphere.solve_poses(lens, corners, SIDE, method=method, device=args.device).rvec
        seconds = best_of(solve)
        poses = visphere.solve_poses(lens, corners, SIDE, method=method, device=args.device)
        angle, distance = errors(poses.rotation, poses.translation, true_r, true_t)
        results[method] = (seconds, poses.device, angle, distance, poses.ok.mean())
    print(f"\n### solve_poses, {MARKERS:,} pinhole markers, 0.5 px noise\n")
    print("| solver | time | per marker | vs the cv2 loop | rotation error median / p95 | translation error median / p95 | solved |")
    print("|---|---|---|---|---|---|---|")
    print(f"| `cv2.solvePnP(SOLVEPNP_IPPE_SQUARE)`, Python loop | {opencv_s * 1e3:.0f} ms | {opencv_s / MARKERS * 1e6:.2f} µs | 1x | "
          f"{np.median(cv_angle):.3f}° / {np.percentile(cv_angle, 95):.3f}° | {np.median(cv_distance):.2f} / {np.percentile(cv_distance, 95):.2f} mm | 100 % |")
    for method, (seconds, device, angle, distance, solved) in results.items():
        ratio = opencv_s / seconds
        print(f"| `visphere.solve_poses(method=\"{method}\")`, one call, on the {device} | {seconds * 1e3:.1f} ms | {seconds / MARKERS * 1e6:.3f} µs | "
              f"**{ratio:.0f}x** | {np.median(angle):.3f}° / {np.percentile(angle, 95):.3f}° | {np.median(distance):.2f} / {np.percentile(distance, 95):.2f} mm | {solved * 100:.0f} % |")
        rows[f"poses_{method}"] = ratio

    # The per-frame case: one marker a call, result read back (rvec and tvec), against one
    # cv2.solvePnP call; the median over many calls.
    quad = corners[0]
    calls = 2000 if args.quick else 20000

    def per_call(fn):
        samples = []
        for _ in range(5):
            start = time.perf_counter()
            for _ in range(calls):
                fn()
            samples.append((time.perf_counter() - start) / calls)
        return statistics.median(samples)

    cv_single = per_call(lambda: cv2.solvePnP(OBJECT, quad, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE))
    print(f"\n### One marker a call (the per-frame case), median of 5 x {calls:,} calls\n")
    print("| call | per call | vs cv2.solvePnP |")
    print("|---|---|---|")
    print(f"| `cv2.solvePnP(SOLVEPNP_IPPE_SQUARE)` | {cv_single * 1e6:.2f} µs | 1x |")
    for method in ("closed-form", "refined"):
        def one():
            poses = visphere.solve_poses(lens, quad, SIDE, method=method, device="cpu")
            return poses.rvec, poses.tvec
        ours = per_call(one)
        print(f"| `visphere.solve_poses(lens, quad, s, method=\"{method}\")` + `.rvec`, `.tvec` | {ours * 1e6:.2f} µs | {cv_single / ours:.2f}x |")
        rows[f"single_{method}"] = cv_single / ours


def remap_section(rows):
    w, h = 3840, 2160
    lens = visphere.Lens.universal(0.0, w, h, fov_deg=200.0)
    view = visphere.View.rectilinear(w, h, 100.0)
    rp = visphere.Reprojector(lens, view, interpolation="bilinear", background="black", device=args.device)
    map_x, map_y = rp.maps()
    fixed_xy, fixed_frac = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2)
    y, x = np.mgrid[0:h, 0:w]
    image = np.dstack([(127 + 100 * np.sin((a * x + b * y) / 300.0)).astype(np.uint8) for a, b in ((3, 1), (-1, 2), (2, -3), (0, 0))])
    image[..., 3] = 255
    ours = best_of(lambda: rp(image))
    float_maps = best_of(lambda: cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT))
    fixed_maps = best_of(lambda: cv2.remap(image, fixed_xy, fixed_frac, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT))
    a = rp(image).astype(int)
    b = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 255)).astype(int)
    print("\n### Reprojector on a 4K RGBA8 array (3840x2160 -> 3840x2160, bilinear)\n")
    print("| call | time | cv2.remap / this |")
    print("|---|---|---|")
    print(f"| `rp(image)` (`Reprojector`, map made once; sampled on the {'CPU path' if args.device == 'cpu' or visphere.device_info(args.device)['software'] or visphere.device_info(args.device)['device'] == 'cpu' else 'GPU'}) | {ours * 1e3:.1f} ms | 1x |")
    print(f"| `cv2.remap`, float maps from `rp.maps()` | {float_maps * 1e3:.1f} ms | {float_maps / ours:.2f}x |")
    print(f"| `cv2.remap`, the same maps as CV_16SC2 (`cv2.convertMaps`) | {fixed_maps * 1e3:.1f} ms | {fixed_maps / ours:.2f}x |")
    print(f"\nLargest channel difference between `rp(image)` and `cv2.remap` (float maps): {np.abs(a - b).max()} LSB.")
    rows["remap_float"] = float_maps / ours
    rows["remap_fixed"] = fixed_maps / ours


def main():
    info = visphere.device_info(args.device)
    print(f"visphere {visphere.__version__}, OpenCV {cv2.__version__}, numpy {np.__version__}, Python {sys.version.split()[0]}; "
          f"device {args.device}: {info['adapter'] or 'the CPU path'}; {os.cpu_count()} cores")
    rows = {}
    pose_section(rows)
    remap_section(rows)
    print("\nGoals: closed form >= 50x, refined >= 10x, one marker a call >= 1x, Reprojector >= 1x cv2.remap:")
    print(", ".join(f"{k} {v:.2f}x" for k, v in rows.items()))


if __name__ == "__main__":
    main()

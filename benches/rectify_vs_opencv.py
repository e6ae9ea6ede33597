#!/usr/bin/env python3
# SPDX-License-Identifier: MIT OR Apache-2.0
"""2-D rectification benchmark, in one run:

1. Focal length and aspect ratio recovered by `visphere focal` from a rectangle's corners
   (pose paper section 5, plus the aspect once the focal length is known) against corner noise
   of 0.1, 0.5, 1 and 2 px: synthetic 0.42 x 0.297 rectangles (A3) 1-3 m from a 1600x1200 pinhole
   camera of focal length 1150 px, tilted 20-60 degrees. A table, and a plot written to
   benches/results/rectify-noise.png.
2. Warp speed for a 3840x2160 RGBA8 picture rectified to 3840x2160 by the same quad:
   `cargo bench --bench warp` (visphere GPU and CPU) beside cv2.getPerspectiveTransform +
   cv2.warpPerspective (cv2.setNumThreads(2)).

Usage: benches/rectify_vs_opencv.py [--quick]   (needs opencv-python-headless, numpy, matplotlib)
"""
import json
import os
import subprocess
import tempfile

import cv2
import numpy as np

from common import BINARY, QUICK, ROOT, cargo_bench, median_ms
N = 300 if QUICK else 2000
W, H, F = 1600, 1200, 1150.0
C = np.array([(W - 1) / 2, (H - 1) / 2])
SIZE = (0.42, 0.297)
NOISE = [0.1, 0.5, 1.0, 2.0]
# The 4K quad of benches/warp.rs.
QUAD = np.array([[700.0, 420.0], [3300.0, 260.0], [3500.0, 1900.0], [450.0, 1700.0]], dtype=np.float32)


def rectangles(rng, n):
    w, h = SIZE
    obj = np.array([[-w / 2, h / 2, 0], [w / 2, h / 2, 0], [w / 2, -h / 2, 0], [-w / 2, -h / 2, 0]])
    out = []
    while len(out) < n:
        sight = np.array([rng.uniform(-0.25, 0.25), rng.uniform(-0.2, 0.2), 1.0])
        sight /= np.linalg.norm(sight)
        axis = np.cross(sight, rng.normal(size=3))
        axis /= np.linalg.norm(axis)
        z = cv2.Rodrigues(axis * np.radians(rng.uniform(20, 60)))[0] @ -sight
        x = np.cross(z, np.array([rng.uniform(-0.3, 0.3), 1.0, 0.0]))
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(z, x), z])
        points = obj @ R.T + sight * rng.uniform(1.0, 3.0)
        pixels = C + F * points[:, :2] / points[:, 2:3]
        if np.all(pixels > 0) and np.all(pixels[:, 0] < W - 1) and np.all(pixels[:, 1] < H - 1):
            out.append(pixels)
    return out


def focal_table(tmp):
    rng = np.random.default_rng(7)
    base = rectangles(rng, N)
    rows = []
    for sigma in NOISE:
        quads = [q + rng.normal(0, sigma, (4, 2)) for q in base]
        path = os.path.join(tmp, "quads.json")
        with open(path, "w") as f:
            json.dump({"quads": [{"corners": q.tolist()} for q in quads]}, f)
        out = subprocess.run([BINARY, "focal", "--corners", path, "--image-size", f"{W}x{H}"], capture_output=True, text=True,
                             env=dict(os.environ, XDG_RUNTIME_DIR=tmp))
        entries = json.loads(out.stdout)["quads"]
        focal = np.array([e["focal_px"] for e in entries if e["focal_px"] is not None])
        aspect = np.array([e["aspect"] for e in entries if e["aspect"] is not None])
        undefined = sum(e["focal_px"] is None for e in entries)
        f_err = np.abs(focal / F - 1) * 100
        a_err = np.abs(aspect / (SIZE[0] / SIZE[1]) - 1) * 100
        rows.append((sigma, np.median(f_err), np.percentile(f_err, 90), np.median(a_err), np.percentile(a_err, 90), undefined))
    print(f"### Focal length and aspect from a rectangle's corners ({N} rectangles per noise level, true f = {F:.0f} px)\n")
    print("| corner noise px | focal error median % | focal error p90 % | aspect error median % | aspect error p90 % | undefined |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.2f} | {r[2]:.2f} | {r[3]:.2f} | {r[4]:.2f} | {r[5]} |")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
        sig = [r[0] for r in rows]
        ax.plot(sig, [r[1] for r in rows], "o-", label="focal length, median")
        ax.plot(sig, [r[2] for r in rows], "o--", label="focal length, p90")
        ax.plot(sig, [r[3] for r in rows], "s-", label="aspect ratio, median")
        ax.plot(sig, [r[4] for r in rows], "s--", label="aspect ratio, p90")
        ax.set_xlabel("corner noise (px, Gaussian sigma)")
        ax.set_ylabel("relative error (%)")
        ax.set_title("visphere focal: error against corner noise")
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        # A --quick run's plot (fewer rectangles) goes to the run's folder, not over the
        # committed one.
        folder = tmp if QUICK else os.path.join(ROOT, "benches", "results")
        os.makedirs(folder, exist_ok=True)
        fig.savefig(os.path.join(folder, "rectify-noise.png"))
        print(f"\n(plot: {os.path.relpath(os.path.join(folder, 'rectify-noise.png'), ROOT)})")
    except ImportError:
        print("\n(matplotlib missing: no plot)")


def warp_table():
    runs = 3 if QUICK else 7
    cv2.setNumThreads(2)
    u, v = np.meshgrid(np.arange(3840) / 3840, np.arange(2160) / 2160)
    wave = lambda a, b: (127.5 + 100 * np.sin(2 * np.pi * (a * u + b * v))).astype(np.uint8)
    picture = np.dstack([wave(7, 3), wave(-4, 9), wave(11, -5), np.full_like(u, 255, dtype=np.uint8)])
    target = np.array([[-0.5, -0.5], [3839.5, -0.5], [3839.5, 2159.5], [-0.5, 2159.5]], dtype=np.float32)

    def opencv(flags):
        m = cv2.getPerspectiveTransform(QUAD, target)
        return cv2.warpPerspective(picture, m, (3840, 2160), flags=flags)

    before = {k: median_ms(lambda: opencv(f), runs) for k, f in [("bilinear", cv2.INTER_LINEAR), ("bicubic", cv2.INTER_CUBIC), ("lanczos3", cv2.INTER_LANCZOS4)]}
    bench = cargo_bench("warp")
    after = {k: median_ms(lambda: opencv(f), runs) for k, f in [("bilinear", cv2.INTER_LINEAR), ("bicubic", cv2.INTER_CUBIC), ("lanczos3", cv2.INTER_LANCZOS4)]}
    print(f"\n### Rectifying a 3840x2160 RGBA8 picture (median of {runs}; OpenCV {cv2.__version__}, 2 threads, best of the runs before and after)\n")
    print("| interpolation | visphere GPU (lavapipe), buffers reused | visphere GPU, first call | visphere CPU | cv2.warpPerspective | OpenCV / visphere GPU | OpenCV / visphere CPU |")
    print("|---|---|---|---|---|---|---|")
    for k, cv_name in [("bilinear", "INTER_LINEAR"), ("bicubic", "INTER_CUBIC"), ("lanczos3", "INTER_LANCZOS4")]:
        cv = min(before[k], after[k])
        gpu = bench.get(f"gpu_{k}")
        first = bench.get("gpu_bilinear_first_call") if k == "bilinear" else None
        cpu = bench.get(f"cpu_{k}")
        cell = lambda x: f"{x:.1f} ms" if x is not None else "n/a"
        ratio = lambda x: f"{cv / x:.2f}x" if x else "n/a"
        print(f"| {k} (OpenCV {cv_name}) | {cell(gpu)} | {cell(first)} | {cell(cpu)} | {cv:.1f} ms | {ratio(gpu)} | {ratio(cpu)} |")


def main():
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    with tempfile.TemporaryDirectory() as tmp:
        focal_table(tmp)
    warp_table()


if __name__ == "__main__":
    main()

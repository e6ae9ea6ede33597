#!/usr/bin/env python3
# SPDX-License-Identifier: MIT OR Apache-2.0
"""A real 4K fisheye lens (RunCam 2 4K Wide, KB4 from its Gyroflow profile) into a 3840x2160
rectilinear view 100 degrees across, side by side in one run with OpenCV's fisheye module:

1. The map, once per batch, on the CPU: `cargo bench --bench kb4` (visphere's `--device cpu`
   map) beside cv2.fisheye.initUndistortRectifyMap (CV_32FC1, 2 threads), and the largest
   distance between the two maps.
2. A batch of 4K JPEGs end to end: `visphere rectify` against an OpenCV loop (the fisheye map
   once, then imread, remap bilinear, imwrite q90), pictures per second, and the PSNR between
   the two tools' last outputs.

Usage: benches/kb4_vs_opencv.py [--quick]   (needs opencv-python-headless and numpy)
"""
import json
import math
import os
import shutil
import subprocess
import tempfile
import time

import cv2
import numpy as np

from common import BINARY, QUICK, ROOT, cargo_bench, median_ms, require_simd_jpeg

W, H = 3840, 2160
FRAMES = 10 if QUICK else 50
PROFILE = os.path.join(ROOT, "tests", "fixtures", "calibrations", "gyroflow", "RunCam_2_4k_Wide_3840x2160.json")


def opencv_inputs():
    profile = json.load(open(PROFILE))
    k = np.array(profile["fisheye_params"]["camera_matrix"], dtype=np.float64)
    d = np.array(profile["fisheye_params"]["distortion_coeffs"], dtype=np.float64)
    f = (W / 2) / math.tan(math.radians(50))
    p = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1]], dtype=np.float64)
    return k, d, p


def frame(seed):
    x, y = np.meshgrid(np.arange(W), np.arange(H))
    wave = lambda a, b: (127.5 + 100 * np.sin(2 * np.pi * (a * x + b * y + seed * 37) / 3840)).astype(np.uint8)
    return np.dstack([wave(9, 4), wave(-5, 11), wave(13, -6)])


def the_map(tmp):
    runs = 3 if QUICK else 7
    k, d, p = opencv_inputs()
    cv2.setNumThreads(2)
    opencv = lambda: cv2.fisheye.initUndistortRectifyMap(k, d, np.eye(3), p, (W, H), cv2.CV_32FC1)
    map_path = os.path.join(tmp, "kb4-map.npy")
    ours = cargo_bench("kb4", "--write-map", map_path, runtime_dir=tmp)
    theirs = median_ms(opencv, runs)
    # The machine is shared: both sides again, the better median of two sittings each.
    if not QUICK:
        again = cargo_bench("kb4", runtime_dir=tmp)
        ours = {key: min(v, again.get(key, v)) for key, v in ours.items()}
    theirs = min(theirs, median_ms(opencv, runs))
    mx, my = opencv()
    m = np.load(map_path)
    vx, vy = m[..., 0], m[..., 1]
    valid = (vx > -1e29) & (mx >= 0) & (mx <= W - 1) & (my >= 0) & (my <= H - 1)
    diff = np.hypot(vx - mx, vy - my)[valid]
    print(f"### The map: KB4 3840x2160 -> rectilinear 3840x2160, 100 deg (better median of {runs} of two sittings; OpenCV {cv2.__version__}, 2 threads)\n")
    print("| step | visphere `--device cpu` | visphere f64 spec | cv2.fisheye.initUndistortRectifyMap | OpenCV / visphere |")
    print("|---|---|---|---|---|")
    print(f"| map, once per batch | {ours['kb4_map_cpu']:.1f} ms | {ours['kb4_map_spec']:.1f} ms | {theirs:.1f} ms | {theirs / ours['kb4_map_cpu']:.2f}x |")
    print(f"\nThe two maps agree to {np.median(diff):.1e} px median, {diff.max():.1e} px at most, over {valid.sum()} pixels.")
    print(f"\nThe `--device cpu` map of a lens of every other model, 3840x2160 into the same view, against the same OpenCV map ({theirs:.1f} ms):\n")
    print("| model | visphere `--device cpu` map | cv2.fisheye.initUndistortRectifyMap / visphere |")
    print("|---|---|---|")
    for model in ["universal", "opencv", "mei", "ucm", "eucm", "double-sphere", "fov"]:
        ms = ours[f"map_{model}"]
        print(f"| {model} | {ms:.1f} ms | {theirs / ms:.2f}x |")
    if "map_vector-map" in ours:
        ms = ours["map_vector-map"]
        print(f"| vector-map (the KB4 lens's own map, 3840x2160 texels) | {ms:.1f} ms | {theirs / ms:.2f}x |")
    if "vector-map_index" in ours:
        print(f"\nThe vector map's direction index, made at its first inverse (once per lens): {ours['vector-map_index']:.1f} ms.")
    if "panorama_vector-map" in ours:
        lens_ms, map_ms = ours["panorama_kb4"], ours["panorama_vector-map"]
        print("\nA view of the whole sphere (3840x1920 equirectangular) through the same lens, most of whose rays miss it (no OpenCV function makes this map):\n")
        print("| lens | visphere `--device cpu` map | vector map / lens |")
        print("|---|---|---|")
        print(f"| KB4 (the model) | {lens_ms:.1f} ms | - |")
        print(f"| its vector map | {map_ms:.1f} ms | {map_ms / lens_ms:.2f}x |")
    return mx, my


def batch(tmp, mx, my):
    src = os.path.join(tmp, "frames")
    os.makedirs(src)
    for i in range(FRAMES):
        cv2.imwrite(os.path.join(src, f"f{i:03d}.jpg"), frame(i), [cv2.IMWRITE_JPEG_QUALITY, 90])
    lens = os.path.join(tmp, "runcam.toml")
    subprocess.run([BINARY, "lens", "import", PROFILE, "-o", lens], check=True, capture_output=True)
    view = os.path.join(tmp, "view.toml")
    with open(view, "w") as f:
        f.write(f"k = 1.0\nwidth = {W}\nheight = {H}\nfov_deg = 100.0\n")
    env = dict(os.environ, XDG_RUNTIME_DIR=tmp)
    rows = {}

    def timed(name, fn, out):
        shutil.rmtree(os.path.join(tmp, out), ignore_errors=True)
        os.makedirs(os.path.join(tmp, out))
        os.sync()
        start = time.perf_counter()
        fn()
        rate = FRAMES / (time.perf_counter() - start)
        rows[name] = [max(rate, rows.get(name, [0])[0]), out]

    def visphere(device, out):
        subprocess.run([BINARY, "--device", device, "rectify", "--lens", lens, "--view", view, src,
                        "--output-dir", os.path.join(tmp, out), "--format", "jpg"], env=env, check=True, capture_output=True)

    k, d, p = opencv_inputs()

    def opencv_loop():
        map_x, map_y = cv2.fisheye.initUndistortRectifyMap(k, d, np.eye(3), p, (W, H), cv2.CV_32FC1)
        for name in sorted(os.listdir(src)):
            img = cv2.imread(os.path.join(src, name))
            out = cv2.remap(img, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            cv2.imwrite(os.path.join(tmp, "o", name), out, [cv2.IMWRITE_JPEG_QUALITY, 90])

    visphere("auto", "warm-up")
    for _ in range(1 if QUICK else 2):
        timed("visphere rectify (default `--device auto`)", lambda: visphere("auto", "a"), "a")
        timed("visphere rectify --device cpu", lambda: visphere("cpu", "c"), "c")
        timed("OpenCV loop (fisheye map once; imread, remap bilinear, imwrite), 2 threads", opencv_loop, "o")
    last = f"f{FRAMES - 1:03d}.jpg"
    reference = cv2.imread(os.path.join(tmp, "o", last)).astype(np.float64)

    def psnr(out):
        got = cv2.imread(os.path.join(tmp, out, last))
        if got is None:
            return ""
        mse = ((got.astype(np.float64) - reference) ** 2).mean()
        return f"{10 * math.log10(255 ** 2 / mse):.1f} dB" if mse > 0 else "identical"

    print(f"\n### A batch of {FRAMES} 3840x2160 fisheye JPEGs through the KB4 lens, end to end (decode, rectify bilinear, encode JPEG q90; better of two runs each)\n")
    print("| tool | pictures per second | PSNR of the last frame against the OpenCV loop's |")
    print("|---|---|---|")
    opencv_rate = rows["OpenCV loop (fisheye map once; imread, remap bilinear, imwrite), 2 threads"][0]
    for name, (rate, out) in rows.items():
        ratio = f" ({rate / opencv_rate:.2f}x)" if out != "o" else ""
        print(f"| {name} | {rate:.2f}{ratio} | {psnr(out) if out != 'o' else '-'} |")


def main():
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    require_simd_jpeg()
    with tempfile.TemporaryDirectory() as tmp:
        mx, my = the_map(tmp)
        batch(tmp, mx, my)


if __name__ == "__main__":
    main()

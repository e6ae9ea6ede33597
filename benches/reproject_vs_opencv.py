#!/usr/bin/env python3
# SPDX-License-Identifier: MIT OR Apache-2.0
"""Reprojection benchmark, side by side in one run, 3840x2160 equidistant 200-degree fisheye to a
3840x2160 rectilinear 100-degree view:

1. One RGBA8 frame in memory, upload to download: `cargo bench --bench reproject` (visphere's GPU
   remap with the map uploaded once, and the CPU remap) beside cv2.remap with the same float map
   (exported by visphere as .npy), cv2.setNumThreads(2), bilinear and Lanczos.
2. A batch of 50 4K JPEGs end to end (decode, reproject, encode JPEG): `visphere rectify` against
   an OpenCV loop (imread, remap, imwrite) and ffmpeg's v360 filter, in pictures per second.
3. The JPEG codecs alone on one frame: `cargo bench --bench codec` beside cv2.imread, cv2.imencode
   and cv2.imwrite.
4. The batch against its ceiling: the CPU time a picture needs, decode + remap + encode (in
   memory) as measured alone above, divided by the cores.

Usage: benches/reproject_vs_opencv.py [--quick]   (needs opencv-python-headless, numpy; ffmpeg
for its row)
"""
import math
import os
import shutil
import subprocess
import tempfile
import time

import cv2
import numpy as np

from common import BINARY, QUICK, ROOT, cargo_bench as run_cargo_bench, median_ms, require_simd_jpeg
W, H = 3840, 2160
FRAMES = 10 if QUICK else 50


def cargo_bench(name, tmp, *args):
    """`common.cargo_bench` with the run's temporary folder as XDG_RUNTIME_DIR."""
    return run_cargo_bench(name, *args, runtime_dir=tmp)


def frame(seed=0):
    x, y = np.meshgrid(np.arange(W), np.arange(H))
    wave = lambda a, b: (127.5 + 100 * np.sin(2 * np.pi * (a * x + b * y + seed * 37) / 3840)).astype(np.uint8)
    return np.dstack([wave(9, 4), wave(-5, 11), wave(13, -6), np.full((H, W), 255, np.uint8)])


def in_memory(tmp):
    runs = 3 if QUICK else 7
    map_path = os.path.join(tmp, "map.npy")
    bench = cargo_bench("reproject", tmp, "--write-map", map_path)
    m = np.load(map_path)
    mx, my = np.ascontiguousarray(m[..., 0]), np.ascontiguousarray(m[..., 1])
    cv2.setNumThreads(2)
    img = frame()
    filters = [("bilinear", cv2.INTER_LINEAR), ("lanczos3", cv2.INTER_LANCZOS4)]
    cv = {k: median_ms(lambda: cv2.remap(img, mx, my, f, borderMode=cv2.BORDER_CONSTANT), runs) for k, f in filters}
    # The machine is shared: each side is measured again after the other, and the better median
    # of the two sittings kept, so a busy minute does not decide the ratio.
    again = cargo_bench("reproject", tmp)
    bench = {k: min(v, again.get(k, v)) for k, v in bench.items()}
    cv = {k: min(cv[k], median_ms(lambda: cv2.remap(img, mx, my, f, borderMode=cv2.BORDER_CONSTANT), runs)) for k, f in filters}
    print(f"### One 3840x2160 RGBA8 frame in memory (better median of {runs} of two sittings each; OpenCV {cv2.__version__}, 2 threads)\n")
    print("| interpolation | visphere GPU (lavapipe), map uploaded once | visphere CPU | cv2.remap, float maps | cv2.remap / visphere GPU | cv2.remap / visphere CPU |")
    print("|---|---|---|---|---|---|")
    for k, name in [("bilinear", "INTER_LINEAR"), ("lanczos3", "INTER_LANCZOS4 (8x8)")]:
        gpu, cpu = bench.get(f"gpu_remap_{k}"), bench.get(f"cpu_remap_{k}")
        cell = lambda v: f"{v:.1f} ms" if v is not None else "n/a"
        ratio = lambda v: f"{cv[k] / v:.2f}x" if v else "n/a"
        print(f"| {k} (OpenCV {name}) | {cell(gpu)} | {cell(cpu)} | {cv[k]:.1f} ms | {ratio(gpu)} | {ratio(cpu)} |")
    print(f"\nThe map itself, once per batch: GPU {bench.get('gpu_map', float('nan')):.0f} ms, CPU {bench.get('cpu_map', float('nan')):.0f} ms.")
    return mx, my, bench.get("cpu_remap_bilinear")


def batch(tmp, mx, my):
    src = os.path.join(tmp, "frames")
    os.makedirs(src)
    for i in range(FRAMES):
        cv2.imwrite(os.path.join(src, f"f{i:03d}.jpg"), frame(i)[..., :3], [cv2.IMWRITE_JPEG_QUALITY, 90])
    lens = os.path.join(tmp, "lens.toml")
    view = os.path.join(tmp, "view.toml")
    with open(lens, "w") as f:
        f.write(f"k = 0.0\nwidth = {W}\nheight = {H}\nfov_deg = 200.0\n")
    with open(view, "w") as f:
        f.write(f"k = 1.0\nwidth = {W}\nheight = {H}\nfov_deg = 100.0\n")
    env = dict(os.environ, XDG_RUNTIME_DIR=tmp)
    rows = {}  # name -> [best pictures per second, output folder]

    def timed(name, fn, out):
        # Written files are flushed first, so no tool pays for the previous one's writes; the
        # output folder is emptied so every run writes all of its frames.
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

    def opencv_loop():
        for name in sorted(os.listdir(src)):
            img = cv2.imread(os.path.join(src, name))
            out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            cv2.imwrite(os.path.join(tmp, "o", name), out, [cv2.IMWRITE_JPEG_QUALITY, 90])

    v_fov_in = 200.0 * H / W
    v_fov_out = math.degrees(2 * math.atan(math.tan(math.radians(50)) * H / W))
    vf = f"v360=input=fisheye:ih_fov=200:iv_fov={v_fov_in:.4f}:output=flat:h_fov=100:v_fov={v_fov_out:.4f}:w={W}:h={H}:interp=linear"

    def ffmpeg():
        subprocess.run(["ffmpeg", "-loglevel", "error", "-threads", "2", "-i", os.path.join(src, "f%03d.jpg"), "-vf", vf,
                        "-q:v", "2", "-start_number", "0", os.path.join(tmp, "f", "f%03d.jpg")], check=True)

    # The first batch run after the frames are written is slower whichever tool makes it (by a
    # fifth here); one untimed run takes that out. Then every tool runs twice, in turn, and keeps
    # its better rate: the machine is shared, and a busy minute should not decide the ranking.
    visphere("auto", "warm-up")
    for _ in range(2):
        timed("visphere rectify (default `--device auto`: CPU sampling beside a software adapter)", lambda: visphere("auto", "a"), "a")
        timed("visphere rectify --device gpu (lavapipe samples)", lambda: visphere("gpu", "g"), "g")
        timed("visphere rectify --device cpu", lambda: visphere("cpu", "c"), "c")
        timed("OpenCV loop (imread, remap, imwrite), 2 threads", opencv_loop, "o")
        if shutil.which("ffmpeg"):
            timed("ffmpeg v360 (linear), 2 threads", ffmpeg, "f")
    if not shutil.which("ffmpeg"):
        rows["ffmpeg v360"] = [None, None]
    print(f"\n### A batch of {FRAMES} 3840x2160 JPEGs, end to end (decode, reproject bilinear, encode JPEG q90; better of two runs each)\n")
    # Each tool's last frame against the OpenCV loop's: the figures are only worth comparing if
    # every tool did the same job (JPEG noise aside).
    reference = cv2.imread(os.path.join(tmp, "o", f"f{FRAMES - 1:03d}.jpg")).astype(np.int16)

    def agreement(out):
        got = cv2.imread(os.path.join(tmp, out, f"f{FRAMES - 1:03d}.jpg"))
        return "" if got is None else f"{np.abs(got.astype(np.int16) - reference).mean():.3f}"

    print("| tool | pictures per second | mean abs. difference from the OpenCV loop's output, last frame (8-bit) |")
    print("|---|---|---|")
    for name, (rate, out) in rows.items():
        print(f"| {name} | {rate:.2f} | {agreement(out)} |" if rate else f"| {name} | not installed | |")
    return {name: rate for name, (rate, _) in rows.items()}


def codecs(tmp):
    runs = 3 if QUICK else 7
    path = os.path.join(tmp, "codec.jpg")
    cv2.imwrite(path, frame()[..., :3], [cv2.IMWRITE_JPEG_QUALITY, 90])
    bench = cargo_bench("codec", tmp, "--input", path)
    img = cv2.imread(path)
    out_path = os.path.join(tmp, "codec-out.jpg")
    decode = median_ms(lambda: cv2.imread(path), runs)
    encode = median_ms(lambda: cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90]), runs)
    write = median_ms(lambda: cv2.imwrite(out_path, img, [cv2.IMWRITE_JPEG_QUALITY, 90]), runs)
    print(f"\n### JPEG codecs, one 3840x2160 frame, quality 90 (median of {runs})\n")
    print("| step | visphere | OpenCV (libjpeg-turbo) | OpenCV / visphere |")
    print("|---|---|---|---|")
    print(f"| decode (file to pixels) | {bench['decode_jpeg']:.1f} ms | {decode:.1f} ms | {decode / bench['decode_jpeg']:.2f}x |")
    print(f"| encode in memory (libjpeg-turbo's code through `mozjpeg`, 4:2:0; cv2.imencode) | {bench['encode_jpeg_in_memory']:.1f} ms | {encode:.1f} ms | {encode / bench['encode_jpeg_in_memory']:.2f}x |")
    print(f"| encode and write the file (visphere: temporary file, fsync, rename, folder fsync; cv2.imwrite: write) | {bench['encode_jpeg_visphere']:.1f} ms | {write:.1f} ms | {write / bench['encode_jpeg_visphere']:.2f}x |")
    print(f"| encode (`image` crate, not used) | {bench['encode_jpeg_image_crate']:.1f} ms | | |")
    return bench["decode_jpeg"], bench["encode_jpeg_in_memory"]


def ceiling(remap_ms, decode_ms, encode_ms, rates):
    """The batch's ceiling on this machine: the CPU time a picture needs, summed over the stages
    measured alone in this run (decode and encode on one thread each, the encoding in memory, as
    the time a durable write waits on the disk is not CPU time; the remap on both cores, so twice
    its wall time), divided by the cores."""
    cores = 2
    per_picture = decode_ms + cores * remap_ms + encode_ms
    limit = cores * 1000.0 / per_picture
    default = next(r for n, r in rates.items() if n.startswith("visphere rectify (default"))
    opencv = next(r for n, r in rates.items() if n.startswith("OpenCV loop"))
    print("\n### The batch against its ceiling\n")
    print(f"CPU time a picture needs, stage by stage (this run): decode {decode_ms:.1f} ms + remap "
          f"{remap_ms:.1f} ms x {cores} cores + encode (in memory) {encode_ms:.1f} ms = {per_picture:.1f} ms; on {cores} "
          f"cores the ceiling is {limit:.2f} pictures/s.\n")
    print("| | pictures per second | share of the ceiling | against the OpenCV loop |")
    print("|---|---|---|---|")
    print(f"| ceiling | {limit:.2f} | 100 % | {limit / opencv:.2f}x |")
    print(f"| visphere rectify (default) | {default:.2f} | {100 * default / limit:.0f} % | {default / opencv:.2f}x |")
    print(f"| OpenCV loop | {opencv:.2f} | {100 * opencv / limit:.0f} % | 1.00x |")


def main():
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    require_simd_jpeg()
    with tempfile.TemporaryDirectory() as tmp:
        mx, my, remap_ms = in_memory(tmp)
        rates = batch(tmp, mx, my)
        decode_ms, encode_ms = codecs(tmp)
        ceiling(remap_ms, decode_ms, encode_ms, rates)


if __name__ == "__main__":
    main()

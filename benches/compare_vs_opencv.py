# SPDX-License-Identifier: MIT OR Apache-2.0
"""`visphere compare` against the same figures from OpenCV, numpy and scikit-image, on large
pictures: seconds and peak resident memory of each, in alternating rounds of fresh processes,
and whether the figures agree (the README's "Compare" paragraph).

    .venv-bench/bin/pip install opencv-python-headless numpy scikit-image
    cargo build --release && .venv-bench/bin/python benches/compare_vs_opencv.py [--quick] [--rounds N]

Pairs (written once as PNG by OpenCV, compression level 1): 4000 x 3000 RGB 8-bit and
4000 x 3000 RGB 16-bit (`--quick`: 2000 x 1500 of each), a smooth pattern against a copy with
Gaussian noise. The peer, the way a Python rendering test computes these figures: `cv2.imread`
(IMREAD_UNCHANGED), `cv2.PSNR` at the depth's peak, the largest and mean absolute difference
and the share of pixels beyond 1 LSB with numpy, and
`skimage.metrics.structural_similarity(gaussian_weights=True, sigma=1.5,
use_sample_covariance=False, channel_axis=2, data_range=peak)`, the definition visphere follows.
Each side runs in its own process, timed from its start to its exit (decoding both PNGs
included), and the peer also from the end of its imports (about half a second of Python,
OpenCV and scikit-image starting); its peak RSS is the child's `ru_maxrss`. Prints a Markdown table (best of the
rounds, and each round) and checks that PSNR and SSIM agree to 1e-9.
"""
import json
import os
import subprocess
import sys
import tempfile

import cv2
import numpy as np
import skimage

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import BINARY, QUICK, measured  # noqa: E402

SIZE = (1500, 2000) if QUICK else (3000, 4000)
ROUNDS = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 3

# The peer, run as its own process: prints its figures as JSON.
PEER = r"""
import json, sys
import cv2, numpy as np
from skimage.metrics import structural_similarity
import time
start = time.perf_counter()
a = cv2.imread(sys.argv[1], cv2.IMREAD_UNCHANGED)
b = cv2.imread(sys.argv[2], cv2.IMREAD_UNCHANGED)
peak = 65535.0 if a.dtype == np.uint16 else 255.0
psnr = cv2.PSNR(a, b, peak)
difference = np.abs(a.astype(np.int32) - b.astype(np.int32))
lsb = difference  # in the picture's own levels, as visphere counts LSB
ssim = structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                             channel_axis=2, data_range=peak)
print(json.dumps({"psnr_db": psnr, "max_abs_lsb": float(lsb.max()), "mean_abs_lsb": float(lsb.mean()),
                  "outlier_share": float((lsb > 1.0).any(axis=2).mean()), "ssim": float(ssim),
                  "seconds_after_imports": time.perf_counter() - start}))
"""


def pictures(folder):
    """Writes the pairs; returns [(label, a, b)]."""
    h, w = SIZE
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    smooth = np.stack([(np.sin(x / 37.0) * np.cos(y / 23.0) + 1) / 2,
                       ((x + y) % 512) / 511.0,
                       (np.cos(x / 11.0 + y / 17.0) + 1) / 2], axis=-1)
    rng = np.random.default_rng(24)
    noisy = np.clip(smooth + rng.normal(0, 0.01, smooth.shape), 0, 1)
    pairs = []
    for depth, peak, dtype in [(8, 255, np.uint8), (16, 65535, np.uint16)]:
        label = f"{w} x {h} RGB {depth}-bit"
        names = []
        for name, values in [("a", smooth), ("b", noisy)]:
            path = os.path.join(folder, f"{name}{depth}.png")
            cv2.imwrite(path, np.round(values * peak).astype(dtype), [cv2.IMWRITE_PNG_COMPRESSION, 1])
            names.append(path)
        pairs.append((label, *names))
    return pairs


def main():
    version = subprocess.run([BINARY, "--version"], capture_output=True, text=True, check=True).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for label, a, b in pictures(folder):
            sides = {
                "visphere compare": [BINARY, "--device", "cpu", "compare", a, b],
                "OpenCV + numpy + scikit-image": [sys.executable, "-c", PEER, a, b],
            }
            rounds = {name: [] for name in sides}
            figures = {}
            for _ in range(ROUNDS):
                for name, command in sides.items():
                    seconds, peak, stdout = measured(command)
                    figures[name] = json.loads(stdout)
                    rounds[name].append((seconds, peak, figures[name].get("seconds_after_imports", seconds)))
            ours, theirs = figures["visphere compare"], figures["OpenCV + numpy + scikit-image"]
            for key in ["psnr_db", "ssim", "max_abs_lsb", "mean_abs_lsb", "outlier_share"]:
                if abs(ours[key] - theirs[key]) > 1e-9 * max(1.0, abs(theirs[key])):
                    sys.exit(f"error: {label}: {key} differs: visphere {ours[key]!r}, peer {theirs[key]!r}")
            rows.append((label, rounds, ours, theirs))
    print(f"{version}; OpenCV {cv2.__version__}, numpy {np.__version__}, scikit-image "
          f"{skimage.__version__}; {os.cpu_count()} cores; best of {ROUNDS} alternating rounds, "
          "each a fresh process decoding both PNGs\n")
    print("| pair | side | seconds | peer / visphere | seconds after the imports | peer / visphere | peak RSS (MiB) | PSNR dB | SSIM |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, rounds, ours, theirs in rows:
        best = {name: min(r[0] for r in runs) for name, runs in rounds.items()}
        peak = {name: max(r[1] for r in runs) for name, runs in rounds.items()}
        ours_s, peer_s = best["visphere compare"], best["OpenCV + numpy + scikit-image"]
        peer_work = min(r[2] for r in rounds["OpenCV + numpy + scikit-image"])
        print(f"| {label} | visphere compare | {ours_s:.2f} | {peer_s / ours_s:.1f}x | {ours_s:.2f} | "
              f"{peer_work / ours_s:.1f}x | {peak['visphere compare']:.0f} | {ours['psnr_db']:.6f} | {ours['ssim']:.9f} |")
        print(f"| {label} | OpenCV + numpy + scikit-image | {peer_s:.2f} | 1.0x | {peer_work:.2f} | 1.0x | "
              f"{peak['OpenCV + numpy + scikit-image']:.0f} | {theirs['psnr_db']:.6f} | {theirs['ssim']:.9f} |")
    print("\nEach round, seconds (visphere, peer):\n")
    for label, rounds, _, _ in rows:
        pairs = zip(rounds["visphere compare"], rounds["OpenCV + numpy + scikit-image"])
        print(f"- {label}: " + "; ".join(f"{o[0]:.2f}, {p[0]:.2f}" for o, p in pairs))


if __name__ == "__main__":
    main()

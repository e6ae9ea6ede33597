#!/usr/bin/env python3
# SPDX-License-Identifier: MIT OR Apache-2.0
"""Marker pose accuracy and speed, visphere against OpenCV, side by side in one run.

Accuracy: synthetic 10-cm square markers at 0.3-2 m, tilted up to 60 degrees, any roll, with
Gaussian corner noise of 0, 0.1, 0.5, 1 and 2 px. The same corners go to
* visphere (`visphere pose`, refined default and the paper's closed form),
* OpenCV `solvePnPGeneric(..., SOLVEPNP_IPPE_SQUARE)` on a 90-degree 1280x720 pinhole camera, and,
  for equidistant fisheye lenses of 180, 200 and 280 degrees (1024x1024), the `cv2.fisheye` route
  (fisheye.undistortPoints, then IPPE_SQUARE on the normalised points), which cannot handle
  corners 90 degrees or more off-axis.
Per case: median rotation error (degrees) and translation error (mm), the flip rate (share of
markers off by more than 10 degrees) and the 95th percentile of the better of the two solutions.

Speed: `cargo bench --bench pose` (visphere, per pose on one core, and 1,000,000-quad batches)
beside OpenCV's IPPE_SQUARE calls timed here, one core each (cv2.setNumThreads(1)), and, where
g++ and OpenCV's C++ headers are installed (Debian: libopencv-calib3d-dev), the same calls timed
from C++ on the same corners (`benches/ippe_square.cpp`), without Python's call overhead. The
per-pose figures come from five rounds in which visphere and OpenCV take turns (two with
--quick), the best of each: a slow spell of this shared machine then falls on both sides.

Usage: benches/pose_vs_opencv.py [--quick] [--speed-only]   (needs opencv-python-headless and numpy;
--speed-only skips the accuracy tables, for repeated speed runs on a noisy machine)
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np

from common import BINARY, QUICK, ROOT
SIDE = 0.1
NOISE = [0.0, 0.1, 0.5, 1.0, 2.0]
N_PINHOLE = 600 if QUICK else 3000
N_FISHEYE = 300 if QUICK else 1500
OBJECT = np.array([[-SIDE / 2, SIDE / 2, 0], [SIDE / 2, SIDE / 2, 0], [SIDE / 2, -SIDE / 2, 0], [-SIDE / 2, -SIDE / 2, 0]])


def rotation_from_axis_angle(axis, angle):
    return cv2.Rodrigues(np.asarray(axis, float) * angle)[0]


def random_pose(rng, sight):
    """A marker centred on the unit ray `sight`, 0.3-2 m away, facing the camera within 60 degrees."""
    facing = -sight
    helper = rng.normal(size=3)
    tilt_axis = np.cross(facing, helper)
    tilt_axis /= np.linalg.norm(tilt_axis)
    z = rotation_from_axis_angle(tilt_axis, rng.uniform(0, np.radians(60))) @ facing
    x = np.cross(z, rng.normal(size=3))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z]), sight * rng.uniform(0.3, 2.0)


class Pinhole:
    name = "pinhole 90 deg, 1280x720"

    def __init__(self):
        self.w, self.h, self.f = 1280, 720, 640.0
        self.c = np.array([(self.w - 1) / 2, (self.h - 1) / 2])
        self.K = np.array([[self.f, 0, self.c[0]], [0, self.f, self.c[1]], [0, 0, 1.0]])
        self.toml = "k = 1.0\nwidth = 1280\nheight = 720\nfov_deg = 90.0\n"

    def project(self, points):
        if np.any(points[:, 2] <= 0):
            return None
        return self.c + self.f * points[:, :2] / points[:, 2:3]

    def random_sight(self, rng):
        pixel = np.array([rng.uniform(60, self.w - 60), rng.uniform(60, self.h - 60)])
        ray = np.append((pixel - self.c) / self.f, 1.0)
        return ray / np.linalg.norm(ray)


class Equidistant:
    def __init__(self, fov):
        self.fov = fov
        self.name = f"equidistant fisheye {fov} deg, 1024x1024"
        self.w = self.h = 1024
        self.f = (self.w / 2) / np.radians(fov / 2)
        self.c = np.array([(self.w - 1) / 2, (self.h - 1) / 2])
        self.K = np.array([[self.f, 0, self.c[0]], [0, self.f, self.c[1]], [0, 0, 1.0]])
        self.toml = f"k = 0.0\nwidth = 1024\nheight = 1024\nfov_deg = {fov}\n"

    def project(self, points):
        rho = np.linalg.norm(points[:, :2], axis=1)
        theta = np.arctan2(rho, points[:, 2])
        if np.any(theta >= np.pi):
            return None
        return self.c + (self.f * theta / rho)[:, None] * points[:, :2]

    def random_sight(self, rng):
        theta = np.arccos(rng.uniform(np.cos(np.radians(self.fov / 2 - 8)), 1.0))
        phi = rng.uniform(0, 2 * np.pi)
        return np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])


def make_markers(camera, n, seed):
    rng = np.random.default_rng(seed)
    markers = []
    while len(markers) < n:
        R, t = random_pose(rng, camera.random_sight(rng))
        points = OBJECT @ R.T + t
        pixels = camera.project(points)
        if pixels is None or np.any(pixels < 0) or np.any(pixels[:, 0] > camera.w - 1) or np.any(pixels[:, 1] > camera.h - 1):
            continue
        markers.append((R, t, pixels, bool(np.any(points[:, 2] <= 0))))
    return markers


def rotation_error_deg(Ra, Rb):
    cos = (np.trace(Ra.T @ Rb) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))))


def run_visphere(camera, corners, method, tmp):
    lens = os.path.join(tmp, "lens.toml")
    with open(lens, "w") as f:
        f.write(camera.toml)
    path = os.path.join(tmp, "corners.json")
    with open(path, "w") as f:
        json.dump({"quads": [{"id": str(i), "corners": c.tolist()} for i, c in enumerate(corners)]}, f)
    out = os.path.join(tmp, f"poses-{method}.json")
    env = dict(os.environ, XDG_RUNTIME_DIR=tmp)
    subprocess.run([BINARY, "--device", "cpu", "pose", "--lens", lens, "--corners", path, "--marker-size", str(SIDE),
                    "--method", method, "-o", out, "--overwrite"], env=env, capture_output=True)
    with open(out) as f:
        quads = json.load(f)["quads"]
    results = []
    for q in quads:
        if q["status"] != "ok":
            results.append(None)
            continue
        solutions = [(np.array(q["rotation"]), np.array(q["translation"]))]
        if q.get("second"):
            solutions.append((np.array(q["second"]["rotation"]), np.array(q["second"]["translation"])))
        results.append(solutions)
    return results


def run_ippe(K, corners):
    results = []
    for c in corners:
        try:
            n, rvecs, tvecs, _ = cv2.solvePnPGeneric(OBJECT, c.astype(np.float64), K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        except cv2.error:
            results.append(None)
            continue
        if n == 0:
            results.append(None)
            continue
        results.append([(cv2.Rodrigues(r)[0], t.ravel()) for r, t in zip(rvecs, tvecs)])
    return results


def run_fisheye_route(camera, corners):
    results = []
    for c in corners:
        try:
            normalised = cv2.fisheye.undistortPoints(c.reshape(1, 4, 2).astype(np.float64), camera.K, np.zeros(4)).reshape(4, 2)
        except cv2.error:
            results.append(None)
            continue
        if not np.all(np.isfinite(normalised)) or np.any(np.abs(normalised) > 1e5):
            results.append(None)
            continue
        results.extend(run_ippe(np.eye(3), [normalised]))
    return results


def summarise(markers, results):
    rot, trans, better = [], [], []
    failed = 0
    for (R, t, _, _), solutions in zip(markers, results):
        if solutions is None:
            failed += 1
            rot.append(180.0)
            trans.append(np.inf)
            better.append(180.0)
            continue
        rot.append(rotation_error_deg(solutions[0][0], R))
        trans.append(1000 * float(np.linalg.norm(solutions[0][1] - t)))
        better.append(min(rotation_error_deg(s[0], R) for s in solutions))
    rot, trans, better = map(np.array, (rot, trans, better))
    return {
        "rot": float(np.median(rot)),
        "trans": float(np.median(trans)),
        "flip": float(np.mean(rot > 10)) * 100,
        "p95": float(np.percentile(better, 95)),
        "failed": failed,
    }


def fmt(s):
    return f"{s['rot']:.3f} / {s['trans']:.2f} / {s['flip']:.1f} / {s['p95']:.2f}"


def accuracy_tables(tmp):
    rng = np.random.default_rng(2026)
    cam = Pinhole()
    markers = make_markers(cam, N_PINHOLE, 1)
    print(f"### Pinhole: {cam.name}, {N_PINHOLE} markers per noise level\n")
    print("Each cell: median rotation error (deg) / median translation error (mm) / flips > 10 deg (%) / p95 of the better solution (deg)\n")
    print("| noise px | visphere refined (default) | OpenCV IPPE_SQUARE | visphere closed form (paper) | refined / IPPE median rot |")
    print("|---|---|---|---|---|")
    for sigma in NOISE:
        corners = [m[2] + rng.normal(0, sigma, (4, 2)) for m in markers]
        refined = summarise(markers, run_visphere(cam, corners, "refined", tmp))
        closed = summarise(markers, run_visphere(cam, corners, "closed-form", tmp))
        ippe = summarise(markers, run_ippe(cam.K, corners))
        ratio = refined["rot"] / ippe["rot"] if ippe["rot"] > 0 else float("nan")
        print(f"| {sigma} | {fmt(refined)} | {fmt(ippe)} | {fmt(closed)} | {ratio:.3f} |")
    for fov in (180, 200, 280):
        cam = Equidistant(fov)
        markers = make_markers(cam, N_FISHEYE, fov)
        beyond = sum(m[3] for m in markers)
        print(f"\n### Fisheye: {cam.name}, {N_FISHEYE} markers per noise level, {beyond} with corners 90 degrees or more off-axis\n")
        print("| noise px | visphere refined (default) | cv2.fisheye + IPPE_SQUARE | visphere closed form (paper) | OpenCV failures (of which beyond 90 deg) |")
        print("|---|---|---|---|---|")
        for sigma in NOISE:
            corners = [m[2] + rng.normal(0, sigma, (4, 2)) for m in markers]
            refined = summarise(markers, run_visphere(cam, corners, "refined", tmp))
            closed = summarise(markers, run_visphere(cam, corners, "closed-form", tmp))
            route_results = run_fisheye_route(cam, corners)
            route = summarise(markers, route_results)
            off = 0
            failures_beyond = 0
            for m, r in zip(markers, route_results):
                bad = r is None or rotation_error_deg(r[0][0], m[0]) > 10
                off += bad
                failures_beyond += bad and m[3]
            print(f"| {sigma} | {fmt(refined)} | {fmt(route)} | {fmt(closed)} | {off} ({failures_beyond} of {beyond}) |")


ROUNDS = 2 if QUICK else 5


def speed_table():
    """Per-pose speed, visphere and OpenCV's IPPE_SQUARE taking turns: ROUNDS rounds, each the
    visphere per-pose bench (`benches/pose.rs --per-pose`, best of one pass each method), the
    Python calls (best of 3 passes) and the C++ calls (best of 3), and the best of each over the
    rounds. This machine is shared, and its speed changes from second to second; alternating
    puts a slow spell on both sides, not on whichever was timed then. The batches come from one
    full run of the bench."""
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", tempfile.mkdtemp()))

    def run_bench(extra):
        args = ["cargo", "bench", "--quiet", "--bench", "pose", "--"] + extra
        out = subprocess.run(args, cwd=ROOT, env=env, check=True, capture_output=True, text=True)
        return {r["bench"]: r for r in (json.loads(l) for l in out.stdout.splitlines() if l.startswith("{"))}

    bench = run_bench(["--quick"] if QUICK else [])
    cam = Pinhole()
    markers = make_markers(cam, 2000, 5)
    rng = np.random.default_rng(5)
    corners = [m[2] + rng.normal(0, 0.5, (4, 2)) for m in markers]
    cv2.setNumThreads(1)

    def per_call_us(fn):
        # Best of 3, as `benches/pose.rs` times visphere.
        best = float("inf")
        for _ in range(3):
            start = time.perf_counter()
            for c in corners:
                fn(c)
            best = min(best, time.perf_counter() - start)
        return best / len(corners) * 1e6

    best = {}

    def keep(name, value):
        best.setdefault(name, []).append(value)

    with tempfile.TemporaryDirectory() as tmp:
        cpp = build_ippe_cpp(tmp)
        for _ in range(ROUNDS):
            per_pose = run_bench(["--per-pose"])
            keep("closed", per_pose["closed_form_per_pose"]["value"])
            keep("refined", per_pose["refined_per_pose"]["value"])
            keep("ippe", per_call_us(lambda c: cv2.solvePnP(OBJECT, c, cam.K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)))
            keep("ippe_generic", per_call_us(lambda c: cv2.solvePnPGeneric(OBJECT, c, cam.K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)))
            if cpp:
                timed = run_ippe_cpp(cpp, cam, corners)
                if timed:
                    keep("cpp_single", timed["single"])
                    keep("cpp_both", timed["both"])
                    version = timed["version"]
    closed, refined, ippe, ippe_generic = (min(best[k]) for k in ("closed", "refined", "ippe", "ippe_generic"))
    have_cpp = "cpp_single" in best
    print(f"\n### Speed per pose, one core (pinhole, 0.5 px noise), best of {ROUNDS} alternating rounds\n")
    print("| solver | us per pose | IPPE_SQUARE (solvePnP) / this | IPPE_SQUARE both solutions (solvePnPGeneric) / this |")
    print("|---|---|---|---|")
    rows = [("visphere closed form (paper)", closed), ("visphere refined, both flips", refined),
            ("OpenCV solvePnP IPPE_SQUARE (from Python)", ippe), ("OpenCV solvePnPGeneric IPPE_SQUARE (from Python)", ippe_generic)]
    if have_cpp:
        cpp_single, cpp_both = min(best["cpp_single"]), min(best["cpp_both"])
        rows += [(f"OpenCV {version} solvePnP IPPE_SQUARE (from C++)", cpp_single),
                 (f"OpenCV {version} solvePnPGeneric IPPE_SQUARE (from C++)", cpp_both)]
    for name, us in rows:
        print(f"| {name} | {us:.3f} | {ippe / us:.1f}x | {ippe_generic / us:.1f}x |")
    if have_cpp:
        print(f"\nAgainst the C++ calls: closed form {cpp_single / closed:.1f}x (solvePnP), "
              f"{cpp_both / closed:.1f}x (solvePnPGeneric); refined {cpp_single / refined:.1f}x, {cpp_both / refined:.1f}x.")
    else:
        print("\n(No C++ OpenCV here, g++ and /usr/include/opencv4 needed: the C++ rows are left out.)")
    print("\nEach round, µs (closed form, refined, IPPE_SQUARE from Python" + (", from C++" if have_cpp else "") + "):\n")
    for i in range(ROUNDS):
        cells = [best["closed"][i], best["refined"][i], best["ippe"][i]] + ([best["cpp_single"][i]] if have_cpp and i < len(best["cpp_single"]) else [])
        print(f"- round {i + 1}: " + ", ".join(f"{v:.3f}" for v in cells)
              + f" (ratios {cells[2] / cells[0]:.1f}x and {cells[2] / cells[1]:.1f}x against Python)")
    n = bench["cpu_closed_form_batch_one_core"]["count"]
    print(f"\n### Batches of {n:,} quads\n")
    print("| path | seconds | quads per second |")
    print("|---|---|---|")
    for key, name in [("cpu_closed_form_batch_one_core", "CPU closed form, one core"),
                      ("gpu_closed_form_batch_end_to_end", "GPU closed form, lavapipe, end to end"),
                      ("cpu_refined_batch_all_cores", "CPU refined, both cores"),
                      ("gpu_refined_batch_end_to_end", "GPU refined, lavapipe, end to end")]:
        if key in bench:
            s = bench[key]["value"]
            print(f"| {name} | {s:.3f} | {n / s:,.0f} |")


def build_ippe_cpp(tmp):
    """The C++ IPPE_SQUARE peer (benches/ippe_square.cpp) built in `tmp`, or None where g++ or
    OpenCV's C++ headers are missing or the build fails."""
    if shutil.which("g++") is None or not os.path.isdir("/usr/include/opencv4"):
        return None
    binary = os.path.join(tmp, "ippe_square")
    try:
        subprocess.run(["g++", "-O2", "-o", binary, os.path.join(ROOT, "benches", "ippe_square.cpp"),
                        "-I/usr/include/opencv4", "-lopencv_calib3d", "-lopencv_core"], check=True)
    except (subprocess.CalledProcessError, OSError) as error:
        # Headers without the libraries: the C++ rows are left out.
        print(f"(The C++ IPPE_SQUARE peer could not be built: {error})", file=sys.stderr)
        return None
    return binary


def run_ippe_cpp(binary, cam, corners):
    """OpenCV's IPPE_SQUARE timed from C++ on `corners`, or None where the binary does not run."""
    k = cam.K
    lines = [" ".join(repr(float(v)) for v in (SIDE, k[0, 0], k[1, 1], k[0, 2], k[1, 2]))]
    lines += [" ".join(repr(float(v)) for v in c.ravel()) for c in corners]
    try:
        out = subprocess.run([binary], input="\n".join(lines) + "\n", check=True, capture_output=True, text=True)
    except (subprocess.CalledProcessError, OSError) as error:
        print(f"(The C++ IPPE_SQUARE peer could not run: {error})", file=sys.stderr)
        return None
    rows = {r["bench"]: r for r in (json.loads(l) for l in out.stdout.splitlines() if l.startswith("{"))}
    return {"single": rows["cpp_solvepnp_ippe_square"]["value"],
            "both": rows["cpp_solvepnpgeneric_ippe_square"]["value"],
            "version": rows["cpp_solvepnp_ippe_square"]["opencv"]}


def main():
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    print(f"OpenCV {cv2.__version__}\n")
    if "--speed-only" not in sys.argv:
        with tempfile.TemporaryDirectory() as tmp:
            accuracy_tables(tmp)
    speed_table()


if __name__ == "__main__":
    main()

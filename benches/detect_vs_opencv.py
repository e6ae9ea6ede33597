# SPDX-License-Identifier: MIT OR Apache-2.0
"""Marker detection through a 280° fisheye, visphere against the raw-picture detectors.

    .venv-bench/bin/pip install opencv-python-headless numpy matplotlib pupil-apriltags ./python
    cargo build --release
    .venv-bench/bin/python benches/detect_vs_opencv.py        # --quick: one picture a family

The same rendered 4K pictures (3840 x 2160, an equidistant 280° fisheye across the width; markers
0.12 m across 1.2 m away, facing the camera, on rings from the axis to 138° off it, `visphere
render` with 2 x 2 rays a pixel) with image noise (a Gaussian blur of 0.5 px, then Gaussian noise
of 3 grey levels) go to `visphere detect`, at its candidates (the default) and exhaustively (one
batch each, whose corner files are scored; the exhaustive views' maps made once per batch, that
time reported apart) and, in this process, to
`cv2.aruco.ArucoDetector` (sub-pixel corner refinement) for ArUco 5x5_1000 and to
`pupil_apriltags` (the AprilTag library, 2 threads, no decimation) for tag36h11, both on the raw
picture. The time a picture is the median of 3 calls in this process on the same grey array for
all (visphere through its Python package, `MarkerDetector(lens, family, search=...).detect(grey)`,
the detector made once, as the peers' are; the calls interleaved, so the machine's load falls on
all alike), and its ratio to the peer's; the command line's own per-picture time, with its PNG
read and corner file written, is reported beside. (Install the package from this checkout, the
`./python` above, so it is the code the binary was built from.) A marker counts as found when its
id is reported with its corners within 3 px RMS of the truth (any corner order, so conventions do
not count against anyone). Bands: the angle of the marker's centre off the axis.
Writes benches/results/detect_vs_opencv-<date>.md and benches/results/detect-rate.png.
"""
import datetime
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
import visphere

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import BINARY, QUICK, ROOT  # noqa: E402

WIDTH, HEIGHT, FOV = 3840, 2160, 280.0
SIDE, DISTANCE = 0.12, 1.2
BANDS = [(0, 45), (45, 90), (90, 140)]
FOUND_RMS_PX = 3.0
PICTURES = 1 if QUICK else 3


def field(family, count_limit, seed):
    """[[marker]] entries on rings from the axis to 138°, facing the camera."""
    across = 2 * math.atan(SIDE * 1.4 / 2 / DISTANCE)
    entries, theta = [], 0.0
    step = math.degrees(1.6 * across)
    while theta <= 138.0 and len(entries) < count_limit:
        t = math.radians(theta)
        count = 1 if theta == 0 else max(1, int(2 * math.pi * math.sin(t) / (2.2 * across)))
        for i in range(count):
            if len(entries) >= count_limit:
                break
            phi = (i + 0.37 * seed + 0.21 * theta / step) / count * 2 * math.pi
            d = (math.sin(t) * math.cos(phi), math.sin(t) * math.sin(phi), math.cos(t))
            entries.append(
                f'[[marker]]\nfamily = "{family}"\nid = {len(entries)}\nside = {SIDE}\n'
                f"centre = [{d[0] * DISTANCE}, {d[1] * DISTANCE}, {d[2] * DISTANCE}]\n"
                f"roll_deg = {(len(entries) * 23 + seed * 11) % 360}\n"
            )
        theta += step
    return "\n".join(entries)


def run(args, cwd):
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", tempfile.mkdtemp()))
    return subprocess.run([BINARY] + args, cwd=cwd, env=env, check=False, capture_output=True, text=True)


def noisy(path, out, seed):
    picture = cv2.imread(path, cv2.IMREAD_COLOR).astype(np.float32)
    picture = cv2.GaussianBlur(picture, (0, 0), 0.5)
    picture += np.random.default_rng(seed).normal(0.0, 3.0, picture.shape).astype(np.float32)
    cv2.imwrite(out, np.clip(np.round(picture), 0, 255).astype(np.uint8))


def corner_rms(found, truth):
    """RMS corner distance for the best corner order (cyclic, either direction)."""
    found = np.asarray(found, dtype=float)
    truth = np.asarray(truth, dtype=float)
    best = math.inf
    for order in (found, found[::-1]):
        for k in range(4):
            best = min(best, float(np.sqrt(np.mean(np.sum((np.roll(order, k, axis=0) - truth) ** 2, axis=1)))))
    return best


def truth_markers(path):
    truth = json.load(open(path))
    markers = []
    for m in truth["markers"]:
        corners = m["corners_px"]
        if any(c is None for c in corners):
            continue
        if any(not (0 <= c[0] <= WIDTH - 1 and 0 <= c[1] <= HEIGHT - 1) for c in corners):
            continue
        t = m["translation"]
        angle = math.degrees(math.acos(t[2] / math.sqrt(sum(v * v for v in t))))
        markers.append({"id": m["marker_id"], "corners": corners, "angle": angle})
    return markers


def score(markers, detections):
    """Per marker: (angle, found, rms or None)."""
    by_id = {}
    for marker_id, corners in detections:
        by_id.setdefault(int(marker_id), []).append(corners)
    out = []
    for m in markers:
        rms = min((corner_rms(c, m["corners"]) for c in by_id.get(m["id"], [])), default=math.inf)
        out.append((m["angle"], rms <= FOUND_RMS_PX, rms if rms <= FOUND_RMS_PX else None))
    return out


def opencv_aruco(gray):
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_1000)
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(dictionary, parameters)
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return []
    return [(int(i), c.reshape(4, 2)) for i, c in zip(ids.ravel(), corners)]


_APRIL = []


def april_detector(pupil_apriltags):
    """One AprilTag detector for the run, never destroyed: pupil_apriltags 1.0.4.post11's destructor
    (apriltag_detector_destroy -> quick_decode_uninit) reads and writes freed memory (valgrind
    shows it), which aborts the process in glibc's malloc checks once other libraries share the heap."""
    if not _APRIL:
        _APRIL.append(pupil_apriltags.Detector(families="tag36h11", nthreads=2, quad_decimate=1.0, refine_edges=1))
    return _APRIL[0]


def main():
    try:
        import pupil_apriltags
    except ImportError:
        pupil_apriltags = None
    assert os.path.exists(BINARY), "cargo build --release first"
    tmp = tempfile.mkdtemp(prefix="visphere-detect-bench-")
    with open(os.path.join(tmp, "lens.toml"), "w") as f:
        f.write(f'model = "universal"\nk = 0.0\nfov_deg = {FOV}\nfov_axis = "horizontal"\nwidth = {WIDTH}\nheight = {HEIGHT}\n')
    families = [("aruco:5x5_1000", 1000, "cv2.aruco.ArucoDetector")]
    if pupil_apriltags is not None:
        families.append(("apriltag:36h11", 587, "pupil_apriltags (AprilTag 3)"))
    rows, curves = [], {}
    for family, limit, peer in families:
        tag = family.replace(":", "_")
        pictures = []
        for seed in range(PICTURES):
            name = f"{tag}_{seed}"
            with open(os.path.join(tmp, f"{name}.toml"), "w") as f:
                f.write(field(family, limit, seed))
            r = run(["render", "--view", "lens.toml", "--scene", "walls", "--markers", f"{name}.toml",
                     "--supersample", "2", "-o", f"{name}_clean.png", "--overwrite"], tmp)
            assert r.returncode == 0, r.stderr
            noisy(os.path.join(tmp, f"{name}_clean.png"), os.path.join(tmp, f"{name}.png"), seed)
            pictures.append(name)
        searches = {}
        for search in ("candidates", "exhaustive"):
            out = f"out_{tag}_{search}"
            os.makedirs(os.path.join(tmp, out), exist_ok=True)
            r = run(["detect", "--lens", "lens.toml", "--markers", family, "--search", search]
                    + [f"{n}.png" for n in pictures] + ["-o", out, "--overwrite"], tmp)
            assert r.returncode == 0, r.stderr
            setup = re.search(r"(\d+) detection views, made in (\d+) ms", r.stderr)
            searches[search] = {
                "out": out,
                "cli_ms": [float(x) for x in re.findall(r"markers in (\d+) ms", r.stderr)],
                "setup": setup.groups() if setup else None,
                # Timed as the peers are: in this process, on the same grey array, the detector
                # made once (for the exhaustive search, its views' maps), a first call beside
                # (it sizes the quad finder's buffers).
                "detector": visphere.MarkerDetector(
                    visphere.Lens.from_file(os.path.join(tmp, "lens.toml")), family, search=search),
                "scored": [],
                "ms": [],
            }
        theirs, peer_ms = [], []
        for name in pictures:
            markers = truth_markers(os.path.join(tmp, f"{name}_clean.truth.json"))
            gray = cv2.cvtColor(cv2.imread(os.path.join(tmp, f"{name}.png")), cv2.COLOR_BGR2GRAY)
            for search in searches.values():
                quads = json.load(open(os.path.join(tmp, search["out"], f"{name}.corners.json")))["quads"]
                search["scored"] += score(markers, [(q["id"], q["corners"]) for q in quads])
            if family.startswith("aruco"):
                detect = lambda: opencv_aruco(gray)  # noqa: E731
            else:
                detector = april_detector(pupil_apriltags)
                detect = lambda: [(d.tag_id, d.corners) for d in detector.detect(gray)]  # noqa: E731
            found = detect()
            for search in searches.values():
                search["detector"].detect(gray)
            # Interleaved, so that the machine's load falls on all alike.
            times = {key: [] for key in list(searches) + ["peer"]}
            for _ in range(1 if QUICK else 3):
                for key, search in searches.items():
                    start = time.perf_counter()
                    search["detector"].detect(gray)
                    times[key].append((time.perf_counter() - start) * 1e3)
                start = time.perf_counter()
                detect()
                times["peer"].append((time.perf_counter() - start) * 1e3)
            for key, search in searches.items():
                search["ms"].append(statistics.median(times[key]))
            peer_ms.append(statistics.median(times["peer"]))
            theirs += score(markers, found)
        rms = lambda v: math.sqrt(sum(x * x for x in v) / len(v)) if v else float("nan")  # noqa: E731
        labelled = [("visphere detect", searches["candidates"]["scored"], searches["candidates"]["ms"]),
                    ("visphere detect --search exhaustive", searches["exhaustive"]["scored"],
                     searches["exhaustive"]["ms"]),
                    (peer, theirs, peer_ms)]
        for label, scored, ms in labelled:
            cells = []
            for lo, hi in BANDS:
                band = [s for s in scored if lo <= s[0] < hi]
                hits = sum(1 for s in band if s[1])
                cells.append(f"{hits}/{len(band)} ({100 * hits / max(1, len(band)):.1f} %)")
            central = [s[2] for s in scored if s[0] < 45 and s[2] is not None]
            every = [s[2] for s in scored if s[2] is not None]
            ratio = statistics.median(ms) / statistics.median(peer_ms)
            rows.append(f"| {family} | {label} | " + " | ".join(cells)
                        + f" | {rms(central):.3f} / {rms(every):.3f} px | {statistics.median(ms):.0f} ms"
                        + (f" ({ratio:.2f}x)" if ms is not peer_ms else "") + " |")
            if label != "visphere detect --search exhaustive":
                curves[f"{label}, {family}"] = scored
        exhaustive = searches["exhaustive"]
        rows.append(f"| | (`visphere detect` {statistics.median(searches['candidates']['cli_ms']):.0f} ms a picture with "
                    f"its PNG read and corner file written, {statistics.median(exhaustive['cli_ms']):.0f} ms exhaustive; "
                    f"the exhaustive search's {exhaustive['setup'][0]} views' maps made once in {exhaustive['setup'][1]} ms) | | | | | |")
    today = datetime.date.today().isoformat()
    header = [
        f"# Marker detection through a 280° fisheye, {WIDTH} x {HEIGHT} ({today})",
        "",
        f"{PICTURES} picture(s) a family, blur 0.5 px + noise 3 grey levels; found = id with corners within {FOUND_RMS_PX} px RMS.",
        f"OpenCV {cv2.__version__}; {os.cpu_count()} cores; command: .venv-bench/bin/python benches/detect_vs_opencv.py",
        "",
        "| family | detector | 0-45° | 45-90° | 90-140° | corner RMS 0-45° / all | time a picture (to the peer's) |",
        "|---|---|---|---|---|---|---|",
    ]
    text = "\n".join(header + rows) + "\n"
    print(text)
    folder = tmp if QUICK else os.path.join(ROOT, "benches", "results")
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, f"detect_vs_opencv-{today}.md"), "w") as f:
        f.write(text)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        edges = list(range(0, 141, 10))
        for label, scored in curves.items():
            xs, ys = [], []
            for lo, hi in zip(edges, edges[1:]):
                band = [s for s in scored if lo <= s[0] < hi]
                if band:
                    xs.append((lo + hi) / 2)
                    ys.append(100 * sum(1 for s in band if s[1]) / len(band))
            ax.plot(xs, ys, "o-" if label.startswith("visphere") else "s--", label=label)
        ax.set_xlabel("marker centre off the axis (deg)")
        ax.set_ylabel("found (%)")
        ax.set_title("Markers found through a 280° fisheye (4K)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(folder, "detect-rate.png"))
        print(f"(plot: {os.path.relpath(os.path.join(folder, 'detect-rate.png'), ROOT)})")
    except ImportError:
        print("(matplotlib missing: no plot)")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    # Past the AprilTag library's faulty destructor (april_detector).
    os._exit(0)

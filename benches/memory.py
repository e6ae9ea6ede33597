# SPDX-License-Identifier: MIT OR Apache-2.0
"""Peak resident memory of a `visphere rectify` batch against its length: the pipeline holds at
most two pictures between stages, so the peak should not grow with the batch.

    cargo build --release && python3 benches/memory.py [--quick]

Makes one 320x320 picture of the test room through a 200-degree fisheye (`visphere render`),
copies it into batches of 100 and 10,000 (1,000 with --quick), rectifies each batch on the CPU
path and on the default device, and prints the peak RSS of each run (the child's ru_maxrss).
Standard library only.
"""
import os
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import BINARY, QUICK, measured  # noqa: E402

SIZES = [100, 1000] if QUICK else [100, 10000]


def peak_rss_mib(args, cwd, check=True):
    """Runs visphere with `args` in a fresh process and returns (peak RSS MiB, seconds); with
    `check`, a non-zero exit is an error (`focal` exits 3 on quads with no focal length)."""
    seconds, peak, _ = measured([BINARY, *args], cwd=cwd, env={**os.environ, "XDG_RUNTIME_DIR": cwd},
                                check=check)
    return peak, seconds


def main():
    with tempfile.TemporaryDirectory() as d:
        with open(os.path.join(d, "lens.toml"), "w") as f:
            f.write("k = 0.0\nwidth = 320\nheight = 320\nfov_deg = 200.0\n")
        with open(os.path.join(d, "view.toml"), "w") as f:
            f.write("k = 1.0\nwidth = 240\nheight = 180\nfov_deg = 90.0\n")
        subprocess.run([BINARY, "--device", "cpu", "render", "--view", "lens.toml", "-o", "room.png"],
                       cwd=d, check=True, stdout=subprocess.DEVNULL)
        print("| pictures | device | peak RSS (MiB) | seconds |")
        print("|---|---|---|---|")
        for n in SIZES:
            folder = os.path.join(d, f"in-{n}")
            os.makedirs(folder)
            for i in range(n):
                shutil.copyfile(os.path.join(d, "room.png"), os.path.join(folder, f"f{i:05}.png"))
            for device in ["cpu", "auto"]:
                out = os.path.join(d, f"out-{n}-{device}")
                rss, seconds = peak_rss_mib(
                    ["--device", device, "rectify", "--lens", "lens.toml", "--view", "view.toml",
                     folder, "--output-dir", out], d)
                print(f"| {n} | {device} | {rss:.1f} | {seconds:.1f} |", flush=True)
                shutil.rmtree(out)
            shutil.rmtree(folder)


if __name__ == "__main__":
    main()

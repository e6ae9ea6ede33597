# SPDX-License-Identifier: MIT OR Apache-2.0
"""Peak resident memory of `visphere pose` and `visphere focal` on one corner file of many quads,
against its length: the corner file is read quad by quad, the pose file streamed, so the peak
grows by about the batch's own records a quad (the `BATCH_BYTES_PER_QUAD` probe of
`src/cli/pose.rs`), not by the text's JSON value or the output's string.

    cargo build --release && python3 benches/pose_batch_memory.py [--quick]

Writes corner files of 100,000 and 2,000,000 quads (500,000 with --quick; one quad's corners
as `[[30.1,30.2],[34.3,30.1],[34.2,34.4],[30.3,34.1]]`, 50 bytes), solves each on the CPU path
through a 64 x 48 200-degree fisheye into a pose file, and runs `focal` on it, printing the
peak RSS of each run (the child's ru_maxrss) and its bytes a quad. Standard library only.
"""
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import QUICK  # noqa: E402
from memory import peak_rss_mib  # noqa: E402

SIZES = [100_000, 500_000] if QUICK else [100_000, 2_000_000]
QUAD = "[[30.1,30.2],[34.3,30.1],[34.2,34.4],[30.3,34.1]]"


def main():
    with tempfile.TemporaryDirectory() as d:
        with open(os.path.join(d, "lens.toml"), "w") as f:
            f.write("k = 0.0\nwidth = 64\nheight = 48\nfov_deg = 200.0\n")
        print("| quads | corner file (MB) | command | peak RSS (MiB) | bytes a quad | seconds |")
        print("|---|---|---|---|---|---|")
        for n in SIZES:
            corners = os.path.join(d, f"c{n}.json")
            with open(corners, "w") as f:
                f.write("[" + ",".join([QUAD] * n) + "]")
            megabytes = os.path.getsize(corners) / 1e6
            for name, args in [
                ("pose", ["--device", "cpu", "pose", "--lens", "lens.toml", "--corners", corners,
                          "--marker-size", "0.1", "-o", os.path.join(d, "poses.json"),
                          "--overwrite"]),
                ("focal", ["focal", "--corners", corners, "--image-size", "64x48"]),
            ]:
                rss, seconds = peak_rss_mib(args, d, check=False)
                per_quad = rss * 2**20 / n
                print(f"| {n:,} | {megabytes:.0f} | {name} | {rss:.0f} | {per_quad:,.0f} | {seconds:.1f} |",
                      flush=True)
            os.remove(corners)


if __name__ == "__main__":
    main()

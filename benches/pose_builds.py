# SPDX-License-Identifier: MIT OR Apache-2.0
"""The refined pose solver's time a pose for two or more builds side by side: alternating
rounds, each a few fresh runs of each build's `benches/pose.rs` in its per-pose mode (one core,
the benchmark's 20,000 pinhole markers at 0.5 px), the best of them its figure for the round.
For changes too small to show in one noisy run: the "twenty-eighth session" cuts of benches/results/pose-speed-log.md.

    cargo bench --bench pose --no-run            # prints the binary, target/release/deps/pose-*
    git worktree add /tmp/old REV && (cd /tmp/old && CARGO_TARGET_DIR=/tmp/old-target cargo bench --bench pose --no-run)
    python3 benches/pose_builds.py OLD_BENCH NEW_BENCH [--rounds 12] [--runs 5] [--method refined]

Prints each build's figure per round (µs a pose), its best and median, and for each build after
the first the rounds it was faster in and its mean time as a share of the first's. Standard
library only.
"""
import json
import os
import statistics
import subprocess
import sys


def option(name, default):
    return sys.argv[sys.argv.index(name) + 1] if name in sys.argv else default


def per_pose_us(binary, method):
    """One run of `binary --per-pose --method METHOD`: its figure, µs a pose."""
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
    out = subprocess.run([binary, "--per-pose", "--method", method], capture_output=True, text=True,
                         check=True, env=env).stdout
    return next(json.loads(l)["value"] for l in out.splitlines() if l.startswith("{"))


def main():
    values = {"--rounds", "--runs", "--method"}
    binaries = [a for i, a in enumerate(sys.argv[1:], 1) if a not in values and sys.argv[i - 1] not in values]
    if len(binaries) < 2:
        sys.exit(__doc__)
    rounds, runs = int(option("--rounds", 12)), int(option("--runs", 5))
    method = option("--method", "refined")
    figures = {b: [] for b in binaries}
    for r in range(rounds):
        for b in binaries:
            figures[b].append(min(per_pose_us(b, method) for _ in range(runs)))
        print(f"round {r + 1}: " + ", ".join(f"{figures[b][-1]:.4f}" for b in binaries), flush=True)
    first = figures[binaries[0]]
    for b in binaries:
        line = f"{b}: best {min(figures[b]):.4f} µs, median {statistics.median(figures[b]):.4f} µs"
        if b != binaries[0]:
            faster = sum(x < y for x, y in zip(figures[b], first))
            share = statistics.mean(x / y for x, y in zip(figures[b], first))
            line += f"; faster than the first in {faster} of {rounds} rounds, {share:.3f} of its time on average"
        print(line)


if __name__ == "__main__":
    main()

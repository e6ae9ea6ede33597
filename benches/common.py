# SPDX-License-Identifier: MIT OR Apache-2.0
"""What the benchmark drivers under benches/ share: the repository root, the built binary,
`--quick`, median timing, and running a `cargo bench` binary for its JSON lines."""
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BINARY = os.path.join(ROOT, "target", "release", "visphere")
QUICK = "--quick" in sys.argv


def median_ms(fn, runs):
    """Median wall time of `runs` calls of `fn` in milliseconds, after one warm-up call."""
    fn()
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def cargo_bench(name, *args, runtime_dir=None):
    """Runs `cargo bench --bench NAME -- [--quick] ARGS` (XDG_RUNTIME_DIR set, to keep Mesa
    quiet) and returns its JSON lines as {bench: ms}; its stderr goes to ours."""
    runtime_dir = runtime_dir or os.environ.get("XDG_RUNTIME_DIR") or tempfile.mkdtemp()
    command = ["cargo", "bench", "--quiet", "--bench", name, "--"] + (["--quick"] if QUICK else []) + list(args)
    out = subprocess.run(command, cwd=ROOT, env=dict(os.environ, XDG_RUNTIME_DIR=runtime_dir), check=True,
                         capture_output=True, text=True)
    sys.stderr.write(out.stderr)
    return {r["bench"]: r["ms"] for r in (json.loads(l) for l in out.stdout.splitlines() if l.startswith("{"))}

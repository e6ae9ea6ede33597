# SPDX-License-Identifier: MIT OR Apache-2.0
"""What the benchmark drivers under benches/ share: the repository root, the built binary,
`--quick`, median timing, a command's time and peak memory in a fresh process, and running a
`cargo bench` binary for its JSON lines."""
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


def jpeg_built_without_simd():
    """Whether target/release's libjpeg-turbo (mozjpeg-sys) was built without its SIMD code:
    `visphere info` asks libjpeg-turbo itself (its build script skips the SIMD code when nasm
    is missing, and cargo does not rebuild it when nasm is installed later). Its JPEG decode and
    encode then run about three times slower (a local batch of 4K JPEGs: 6.8 against 16.3
    pictures/s on 2026-12-24), which no table should show as visphere's speed."""
    info = subprocess.run([BINARY, "--device", "cpu", "info"], capture_output=True, text=True, check=True)
    return "jpeg codec: libjpeg-turbo with SIMD" not in info.stdout


def require_simd_jpeg():
    """Stops a benchmark whose visphere build has no SIMD JPEG codec (`jpeg_built_without_simd`),
    saying how to rebuild it; VISPHERE_BENCH_ALLOW_SCALAR_JPEG=1 goes on with a warning."""
    if not jpeg_built_without_simd():
        return
    advice = ("visphere's libjpeg-turbo was built without SIMD (nasm was missing at build time): "
              "install nasm, then `cargo clean --release -p mozjpeg-sys && cargo build --release`")
    if os.environ.get("VISPHERE_BENCH_ALLOW_SCALAR_JPEG") == "1":
        sys.stderr.write(f"warning: {advice}\n")
        return
    sys.exit(f"error: {advice} (or VISPHERE_BENCH_ALLOW_SCALAR_JPEG=1 to measure it as it is)")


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


def measured(command, cwd=None, env=None, check=True):
    """Runs `command` in a fresh process under a small Python wrapper whose one child it is (so
    that RUSAGE_CHILDREN's maximum is that command's alone); returns (seconds, peak RSS MiB,
    stdout). With `check`, a non-zero exit stops the benchmark with its stderr."""
    wrapper = (
        "import resource, subprocess, sys, time\n"
        "start = time.perf_counter()\n"
        "out = subprocess.run(sys.argv[2:], capture_output=True, text=True)\n"
        "seconds = time.perf_counter() - start\n"
        "if out.returncode != 0 and sys.argv[1] == '1': sys.exit(out.stderr)\n"
        "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024\n"
        "print(seconds, peak)\n"
        "print(out.stdout, end='')\n"
    )
    out = subprocess.run([sys.executable, "-c", wrapper, "1" if check else "0", *map(str, command)],
                         cwd=cwd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"error: {command[0]} failed: {out.stderr.strip()}")
    first, rest = out.stdout.split("\n", 1)
    seconds, peak = map(float, first.split())
    return seconds, peak, rest

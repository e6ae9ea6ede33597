# SPDX-License-Identifier: MIT OR Apache-2.0
"""EXR batches through `visphere rectify` on the CPU path: seconds and threads started, for one or
more builds side by side in alternating rounds (the README's "EXR on the calling thread").

    cargo build --release && python3 benches/exr_batch.py [--rounds N] [BINARY ...]

BINARY defaults to target/release/visphere; pass an older build too (`git worktree add /tmp/old
REV && cargo build --release --manifest-path /tmp/old/Cargo.toml`) to compare before and after.
Three batches, each rendered once by the first binary (`visphere render --scene checker`):
300 float EXR pictures of 96 x 64 into a 64 x 48 pinhole view, ten of 3840 x 2160 (117 MB each,
1.2 GB of disk) into a 100-degree pinhole view of the same size, and one of those alone. Prints,
per batch and binary, the seconds of each round (best first) and, where `strace` is installed,
the threads the run started (clone3 calls); and checks that every binary wrote the same bytes.
Standard library only.
"""
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time

LENS = 'model = "universal"\nk = 0.0\nfov_deg = 200.0\nwidth = {w}\nheight = {h}\n'
VIEW = 'model = "universal"\nk = 1.0\nfov_deg = {fov}\nwidth = {w}\nheight = {h}\n'
BATCHES = [
    ("300 x 96x64", (96, 64), (64, 48, 90.0), 300),
    ("10 x 3840x2160", (3840, 2160), (3840, 2160, 100.0), 10),
    ("1 x 3840x2160", (3840, 2160), (3840, 2160, 100.0), 1),
]


def rectify(binary, folder, inputs, out):
    shutil.rmtree(out, ignore_errors=True)
    command = [binary, "--device", "cpu", "rectify", "--lens", os.path.join(folder, "lens.toml"),
               "--view", os.path.join(folder, "view.toml"), "--output-dir", out, inputs]
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start, command


def threads_started(command, out):
    if shutil.which("strace") is None:
        return None
    shutil.rmtree(out, ignore_errors=True)
    run = subprocess.run(["strace", "-f", "-c", "-e", "trace=clone3"] + command,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, check=True)
    for line in run.stderr.splitlines():
        if line.rstrip().endswith("clone3"):
            return int(line.split()[3])
    return 0


def digest(folder):
    h = hashlib.sha256()
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name), "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:16]


def main():
    args = sys.argv[1:]
    rounds = 3
    if "--rounds" in args:
        i = args.index("--rounds")
        rounds = int(args[i + 1])
        del args[i:i + 2]
    binaries = [os.path.abspath(b) for b in args] or [os.path.abspath("target/release/visphere")]
    os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.gettempdir())
    for name, (w, h), (vw, vh, fov), count in BATCHES:
        with tempfile.TemporaryDirectory() as folder:
            with open(os.path.join(folder, "lens.toml"), "w") as f:
                f.write(LENS.format(w=w, h=h))
            with open(os.path.join(folder, "view.toml"), "w") as f:
                f.write(VIEW.format(fov=fov, w=vw, h=vh))
            inputs = os.path.join(folder, "in")
            os.mkdir(inputs)
            first = os.path.join(inputs, "p0000.exr")
            subprocess.run([binaries[0], "--device", "cpu", "render", "--view",
                            os.path.join(folder, "lens.toml"), "--scene", "checker", "-o", first,
                            "--truth", os.path.join(folder, "truth.json")],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for i in range(1, count):
                os.link(first, os.path.join(inputs, f"p{i:04d}.exr"))
            times = {b: [] for b in binaries}
            digests = {}
            commands = {}
            for _ in range(rounds):
                for b in binaries:
                    out = os.path.join(folder, "out")
                    seconds, commands[b] = rectify(b, folder, inputs, out)
                    times[b].append(seconds)
                    digests[b] = digest(out)
            print(f"{name} pictures:")
            for b in binaries:
                runs = ", ".join(f"{t:.3f}" for t in sorted(times[b]))
                threads = threads_started(commands[b], os.path.join(folder, "out"))
                print(f"  {b}: {runs} s; threads started {threads}; outputs {digests[b]}")
            if len(set(digests.values())) != 1:
                print("  the binaries' outputs differ", file=sys.stderr)
                sys.exit(1)


if __name__ == "__main__":
    main()

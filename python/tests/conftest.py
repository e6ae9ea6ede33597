# SPDX-License-Identifier: MIT OR Apache-2.0
"""Shared fixtures: the repository, the built ``visphere`` binary (the command line every
function is compared with), lens files, and the devices to run on.

``cargo test --release`` runs this suite through ``tests/python.rs``, which installs the package
into a virtual environment and sets ``VISPHERE_BIN``. Run by hand: ``pip install ./python`` and
``cargo build --release`` first. With ``VISPHERE_REQUIRE_GPU=1`` (CI) the GPU cases fail where no
adapter opens instead of skipping.
"""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import visphere

ROOT = pathlib.Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures"


def _binary() -> pathlib.Path:
    given = os.environ.get("VISPHERE_BIN")
    path = pathlib.Path(given) if given else ROOT / "target" / "release" / "visphere"
    if not path.exists():
        pytest.fail(f"no visphere binary at {path}: run `cargo build --release` or set VISPHERE_BIN")
    return path


class Cli:
    """The built command line, run in a temporary directory."""

    def __init__(self, binary: pathlib.Path, workdir: pathlib.Path):
        self.binary = binary
        self.workdir = workdir

    def run(self, *args, check=True):
        """Runs ``visphere --device cpu ARGS``; returns the completed process."""
        env = dict(os.environ)
        env.setdefault("XDG_RUNTIME_DIR", str(self.workdir))
        done = subprocess.run(
            [str(self.binary), "--device", "cpu", *map(str, args)],
            cwd=self.workdir,
            capture_output=True,
            text=True,
            env=env,
        )
        if check and done.returncode != 0:
            raise AssertionError(f"visphere {' '.join(map(str, args))} failed:\n{done.stderr}")
        return done

    def json(self, *args):
        """The JSON that ``visphere --device cpu ARGS`` prints."""
        return json.loads(self.run(*args).stdout)


@pytest.fixture
def cli(tmp_path):
    return Cli(_binary(), tmp_path)


def write_lens(path: pathlib.Path, text: str) -> pathlib.Path:
    path.write_text(text)
    return path


FISHEYE_TOML = """model = "universal"
k = 0.0
width = 640
height = 480
fov_deg = 200.0
"""

KB4_TOML = """model = "kb4"
width = 640
height = 480
fx = 210.0
fy = 209.5
cx = 321.2
cy = 238.7
distortion = [0.02, -0.01, 0.003, -0.0004]
"""


@pytest.fixture
def fisheye_path(tmp_path):
    return write_lens(tmp_path / "fisheye.toml", FISHEYE_TOML)


@pytest.fixture
def kb4_path(tmp_path):
    return write_lens(tmp_path / "kb4.toml", KB4_TOML)


def _gpu_available() -> bool:
    try:
        return visphere.device_info("gpu")["device"] == "gpu"
    except visphere.NoAdapterError:
        return False


GPU = _gpu_available()
REQUIRE_GPU = os.environ.get("VISPHERE_REQUIRE_GPU") == "1"


@pytest.fixture(params=["cpu", "gpu"])
def device(request):
    """Each device: the CPU path, and the GPU where an adapter opens (required in CI)."""
    if request.param == "gpu" and not GPU:
        if REQUIRE_GPU:
            pytest.fail("VISPHERE_REQUIRE_GPU=1 but no GPU adapter opens")
        pytest.skip("no GPU adapter")
    return request.param


def under_memory_limit(setup, calls, headroom_mb, cwd):
    """Runs ``setup`` (Python source) in a fresh interpreter, then limits its address space to
    what it holds plus ``headroom_mb`` MiB (``RLIMIT_AS``: a small container, ``ulimit -v``) and
    runs each expression of ``calls``; returns one line a call, ``"OutOfMemoryError <message>"``
    or ``"no error"``. A call that aborts the interpreter fails the test."""
    script = "\n".join([
        "import resource, sys",
        setup,
        "size = [int(l.split()[1]) * 1024 for l in open('/proc/self/status') if l.startswith('VmSize:')][0]",
        f"limit = size + ({headroom_mb} << 20)",
        "resource.setrlimit(resource.RLIMIT_AS, (limit, limit))",
        "for call in [" + ", ".join(f"lambda: {c}" for c in calls) + "]:",
        "    try:",
        "        call()",
        "        print('no error')",
        "    except visphere.OutOfMemoryError as e:",
        "        print('OutOfMemoryError', e)",
    ])
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=cwd)
    assert done.returncode == 0, (done.returncode, done.stderr)
    return done.stdout.splitlines()


def picture(height, width, channels, dtype, seed=0):
    """A smooth random picture of a dtype (values spanning its range)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    layers = []
    for c in range(max(channels, 1)):
        a, b, p = rng.uniform(0.02, 0.08, 3)
        layers.append(0.5 + 0.5 * np.sin(a * x + b * y + p + c))
    unit = np.stack(layers, axis=-1)
    if channels == 4:
        unit[..., 3] = 1.0
    if channels == 1:
        unit = unit[..., 0]
    if dtype == np.uint8:
        return np.round(unit * 255).astype(np.uint8)
    if dtype == np.uint16:
        return np.round(unit * 65535).astype(np.uint16)
    return unit.astype(dtype)

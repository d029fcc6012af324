"""Test configuration: per-process Warp kernel cache, headless matplotlib,
and the location of the shared reference data."""

from __future__ import annotations

import contextlib
import os
import pathlib
import signal
import tempfile

import matplotlib

matplotlib.use("Agg")

# One Warp kernel cache per test process (pytest-xdist workers run in parallel).
_worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
if "WARP_CACHE_PATH" not in os.environ or _worker != "main":
    base = os.environ.get("RAILWEAR_TEST_CACHE", os.path.join(tempfile.gettempdir(), "railwear-warp-cache"))
    os.environ["WARP_CACHE_PATH"] = os.path.join(base, _worker)

import pytest  # noqa: E402


@contextlib.contextmanager
def hang_alarm(seconds, what="test"):
    """Turn a hang into a failure: SIGALRM after ``seconds`` raises TimeoutError (main thread,
    POSIX only; elsewhere nothing happens)."""
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def on_alarm(signum, frame):
        raise TimeoutError(f"{what} exceeded {seconds} s: a hang")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def pytest_addoption(parser):
    parser.addoption("--long", action="store_true", default=False,
                     help="also run the minutes-long reference tests (marker 'long')")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--long"):
        return
    skip = pytest.mark.skip(reason="minutes-long reference run: pass --long to run it")
    for item in items:
        if "long" in item.keywords:
            item.add_marker(skip)

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED_REFERENCE = ROOT.parent / "shared" / "reference"


@pytest.fixture(scope="session")
def reference_dir() -> pathlib.Path:
    """``../shared/reference`` beside the checkout; tests that need it skip without it."""
    if not SHARED_REFERENCE.is_dir():
        pytest.skip("../shared/reference is absent (a user's clone has none): reference-data test skipped")
    return SHARED_REFERENCE


def result_arrays(path) -> dict:
    """Every array of a study result file (railwear.study.read_results), flat by
    ``group/name`` (the ``config`` and ``attrs`` groups left out)."""
    import numpy as np

    from railwear.study import read_results

    flat = {}
    for k, v in read_results(path).items():
        if isinstance(v, dict) and k not in ("config", "attrs"):
            flat.update({f"{k}/{kk}": vv for kk, vv in v.items()})
        elif isinstance(v, np.ndarray):
            flat[k] = v
    return flat


def assert_same_results(a, b, *, skip=()):
    """Two study result files hold the same arrays, bit for bit (but the names in ``skip``)."""
    import numpy as np

    a, b = result_arrays(a), result_arrays(b)
    assert sorted(a) == sorted(b)
    for k in a:
        if k not in skip:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{k} differs from the reference run")


def cuda_available() -> bool:
    try:
        from railwear._warp import cuda_devices

        return bool(cuda_devices())
    except Exception:
        return False


def device_params():
    """'cpu' always, and 'cuda:0' when a CUDA device exists (skipped otherwise)."""
    return [
        "cpu",
        pytest.param("cuda:0", marks=pytest.mark.skipif(not cuda_available(), reason="no CUDA device")),
    ]


def run_under_file_limit(config_path, out, limit=48 * 1024, timeout=120):
    """``railwear run CONFIG --out OUT`` in a child process under ``ulimit -f`` (RLIMIT_FSIZE of
    ``limit`` bytes), so that a write past it fails with EFBIG as on a full disk. Returns the
    ``subprocess.CompletedProcess`` (text output captured)."""
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent("""
        import resource, sys
        from railwear.cli import main
        resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[3]), resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
        sys.exit(main(["run", sys.argv[1], "--out", sys.argv[2], "--no-progress"]))
    """)
    return subprocess.run([sys.executable, "-c", script, str(config_path), str(out), str(int(limit))],
                          capture_output=True, text=True, timeout=timeout)

"""Warp initialisation and device handling (the one place that touches ``wp.init``).

``device=None`` everywhere in railwear means Warp's default device (the first
CUDA device when one is present, else the CPU). The kernel cache may be
redirected per process with the ``WARP_CACHE_PATH`` environment variable
(the test suite does so for parallel workers).
"""

from __future__ import annotations

import threading

import numpy as np

_lock = threading.Lock()
_initialised = False


def warp():
    """Return the initialised ``warp`` module (quiet, initialised once per process)."""
    global _initialised
    import warp as wp

    if not _initialised:
        with _lock:
            if not _initialised:
                # quiet start-up: only warnings and errors (module compile/load
                # notices and the device banner are informational)
                if hasattr(wp.config, "log_level") and hasattr(wp, "LOG_WARNING"):
                    wp.config.log_level = wp.LOG_WARNING
                else:  # older Warp releases
                    wp.config.quiet = True
                wp.init()
                _initialised = True
    return wp


def get_device(device=None):
    """Resolve ``device`` (None, "cpu", "cuda", "cuda:N" or a Warp device) to a Warp device.

    Raises :class:`railwear.ParameterError` for an unknown or unavailable device.
    """
    from .errors import ParameterError

    wp = warp()
    try:
        return wp.get_device(device)
    except Exception as exc:  # warp raises RuntimeError/ValueError for unknown devices
        raise ParameterError(
            f"device {device!r} is not available (available: "
            f"{[str(d) for d in wp.get_devices()]}); pass device='cpu' or a valid 'cuda:N'"
        ) from exc


def is_cuda(device) -> bool:
    """True when ``device`` resolves to a CUDA device."""
    return get_device(device).is_cuda


def cuda_devices() -> list[str]:
    """Names of the available CUDA devices (empty list on a CPU-only machine)."""
    wp = warp()
    return [str(d) for d in wp.get_cuda_devices()]


def to_device(a, dtype, device):
    """Copy a numpy array to a Warp array of ``dtype`` on ``device``."""
    wp = warp()
    return wp.array(np.ascontiguousarray(a), dtype=dtype, device=get_device(device))


def synchronize(device=None):
    """Wait for all work on ``device`` (no-op on CPU)."""
    wp = warp()
    dev = get_device(device)
    if dev.is_cuda:
        wp.synchronize_device(dev)


def cpu_threads() -> int:
    """Cores this process may run on (``os.sched_getaffinity``; ``os.cpu_count`` elsewhere)."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def launch_parts(n, device, min_part, cores=None) -> list[tuple[int, int]]:
    """Contiguous parts ``(i0, i1)`` of ``n`` independent threads of one launch on ``device``.

    A Warp CPU launch runs its threads one after another on one core (and releases the GIL
    while it runs), so on the CPU a launch of at least ``2 min_part`` threads is cut into up
    to ``cores`` (default :func:`cpu_threads`) parts of about equal size, each at least
    ``min_part`` threads, to be launched side by side by :func:`run_parts`. On CUDA, and for
    small launches, one part ``(0, n)``. The parts depend on ``n``, ``min_part`` and the
    core count only."""
    n = int(n)
    k = 1
    if n > 0 and not get_device(device).is_cuda:
        k = max(1, min(cpu_threads() if cores is None else int(cores), n // max(int(min_part), 1)))
    cut = np.linspace(0, n, k + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(cut[:-1], cut[1:])]


def run_parts(fn, parts) -> list:
    """``[fn(i0, i1) for (i0, i1) in parts]``, the parts on a pool of threads when more than one
    (each ``fn`` launches its part; the results in the order of ``parts``; the first error
    raised is re-raised)."""
    parts = list(parts)
    if len(parts) <= 1:
        return [fn(*p) for p in parts]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(parts)) as ex:
        futs = [ex.submit(fn, *p) for p in parts]
        return [f.result() for f in futs]

"""The wall time of a stage: :func:`timed`, the one timer of the package's per-stage times (the wear
operators' ``timings``, the chunk loop's ODE time, the study's time in its steps; a study writes
them to ``timings.json``)."""

from __future__ import annotations

import contextlib
import time

__all__ = ["timed"]


@contextlib.contextmanager
def timed(timings: dict, stage: str):
    """Add the wall time [s] of the ``with`` block to ``timings[stage]``, also when the block raises."""
    t0 = time.perf_counter()
    try:
        yield
    finally:
        timings[stage] += time.perf_counter() - t0

"""The CUDA code of the kernel modules compiles, on a machine without a GPU.

Warp generates each module's CUDA source and compiles it with NVRTC (which the Warp wheel
carries) ahead of time, here to PTX for sm_90 (the H100 / H200 the GPU runs use): a kernel
that the CPU build accepts but CUDA's does not (a type the device code lacks, an atomic of an
unsupported type) fails here instead of on the device. What the kernels compute on CUDA is
tested on the device (tests/test_cuda.py, benchmarks/gpu_run.sh). ``railwear.kernels.dynamics``
is left out: its single large integration kernel takes NVRTC about 90 s on one core here, more
than the rest of a test file should; the device runs compile it.
"""

from __future__ import annotations

import importlib
import os
import pathlib

import pytest

MODULES = ("wear", "fastsim", "geometry", "exact")


@pytest.mark.parametrize("name", MODULES)
def test_kernel_module_compiles_for_cuda(name):
    wp = pytest.importorskip("warp")
    wp.init()
    mod = importlib.import_module(f"railwear.kernels.{name}")
    out = pathlib.Path(os.environ.get("WARP_CACHE_PATH", "/tmp")) / "aot_sm90" / name
    try:
        paths = wp.compile_aot_module(mod, device=None, arch=90, module_dir=str(out), use_ptx=True)
    except RuntimeError as exc:     # no NVRTC in this Warp build: nothing to compile with
        if "nvrtc" in str(exc).lower() or "not supported" in str(exc).lower():
            pytest.skip(f"Warp cannot compile CUDA code here: {exc}")
        raise
    ptx = [pathlib.Path(p) for p in paths]
    assert ptx and all(p.suffix == ".ptx" and p.stat().st_size > 1000 for p in ptx)
    assert all(".entry" in p.read_text(errors="replace") for p in ptx)   # kernels, not an empty module

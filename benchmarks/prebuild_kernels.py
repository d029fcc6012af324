"""Build the kernel modules' binaries ahead of time into a Warp kernel cache folder.

    python3 benchmarks/prebuild_kernels.py CACHE [--modules dynamics,exact,...] [--cuda-arch 90] [--no-cpu]

A device run whose lease is short should spend it running, not compiling: NVRTC takes about 90 s of
one core for ``railwear.kernels.dynamics`` alone. This writes, for every module, what Warp's loader
looks for in ``CACHE/<warp version>/wp_<module>_<hash>/``: the CUDA binary for ``--cuda-arch``
(a cubin, which a driver at least as new as Warp's NVRTC loads) and the PTX for Warp's default PTX
architecture (what Warp compiles for a device whose driver cannot load that cubin), each with the
module's metadata, plus the CPU object (``--no-cpu`` to skip it; it is only found on a host of the
same CPU target). The names and hashes are Warp's own (a module whose source changes gets another
hash, so a stale cache is never loaded: it is compiled again). On the device machine, set
``WARP_CACHE_PATH=CACHE`` (``benchmarks/gpu_run.sh`` does, with ``WARP_CACHE_PATH`` given).
Needs no GPU. Prints one JSON line: the files written and their sizes.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import importlib
import json
import os
import pathlib
import time

MODULES = ("wear", "fastsim", "geometry", "exact", "dynamics")


def _build(cache: str, name: str, arch: int, cpu: bool) -> dict:
    """One module's binaries, in a process of its own (NVRTC runs on one core)."""
    os.environ["WARP_CACHE_PATH"] = cache
    import warp as wp

    wp.config.quiet = True
    wp.init()
    mod = importlib.import_module(f"railwear.kernels.{name}")
    module = wp.get_module(mod.__name__)
    out = pathlib.Path(wp.config.kernel_cache_dir) / module.get_module_identifier()
    t0 = time.perf_counter()
    wp.compile_aot_module(mod, device=None, arch=arch, module_dir=str(out), use_ptx=False)
    ptx_arch = min(arch, wp._src.context.runtime.default_ptx_arch)
    wp.compile_aot_module(mod, device=None, arch=ptx_arch, module_dir=str(out), use_ptx=True)
    if cpu:
        wp.load_module(mod, device="cpu")
    files = {p.name: p.stat().st_size for p in out.iterdir() if p.suffix in (".cubin", ".ptx", ".o", ".meta")}
    return {"module": name, "dir": out.name, "seconds": time.perf_counter() - t0, "files": files}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cache", help="the kernel cache folder (WARP_CACHE_PATH on the device)")
    ap.add_argument("--modules", default=",".join(MODULES), help="kernel modules (railwear.kernels.*)")
    ap.add_argument("--cuda-arch", type=int, default=90, help="compute capability of the cubin (90: H100, H200)")
    ap.add_argument("--no-cpu", action="store_true", help="leave out the CPU objects")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="modules built at a time")
    args = ap.parse_args(argv)
    names = [m for m in args.modules.split(",") if m]
    unknown = sorted(set(names) - set(MODULES))
    if unknown:
        ap.error(f"unknown modules {unknown}; known: {', '.join(MODULES)}")
    cache = os.path.realpath(args.cache)
    os.makedirs(cache, exist_ok=True)
    with concurrent.futures.ProcessPoolExecutor(max_workers=max(1, args.jobs)) as ex:
        done = list(ex.map(_build, [cache] * len(names), names, [args.cuda_arch] * len(names),
                           [not args.no_cpu] * len(names)))
    print(json.dumps({"cache": cache, "modules": done}))


if __name__ == "__main__":
    main()

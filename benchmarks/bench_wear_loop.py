"""Benchmark of the patch side of ``mean_wear_power``: the fused FASTSIM-to-profile kernel
against the reference path (Hertz patches built, ``fastsim_forces`` / ``fastsim``, strip sums,
``accumulate_on_profile``), in the same process on the same runs.

S1002 / UIC60 1:40, True's wheelset, the default table, at 1.15 times the linear critical
speed (as ``bench_dynamics.py --parts ensemble``); an ensemble of ``--ensemble`` members
(default 64) with the default :class:`railwear.wear.Averaging` (converged means, 16 x 16 cells,
elliptic bound). Rows: the reference path and the fused kernel for the power, and both with
a cell-wise wear law (``--law``, default the KTH map). Prints the timings of each
(``WearPower.info["timings"]``) and one JSON line.

Part ``nonhertz`` (``--parts nonhertz``): one trajectory over a fixed window (``--window`` s
after a 0.5 s transient, samples every 0.5 ms, 16 x 16 cells) with the patches of
``normal="numerical"`` (the normal problem on the profiles' gap) and ``tangential="exact"``
against the default ``normal="hertz"``, ``tangential="fastsim"`` (the fused kernel), and the
two mixed pairs, in the same process on the same run (the trajectory does not depend on the
patch solver): wall time of each and the ratios to the baseline.

Part ``normal`` (``--parts normal``; also run by ``nonhertz``): the numerical patches of that
run (the calls of ``numerical_patches`` made by ``mean_wear_power(normal="numerical")``,
recorded and replayed) by the numpy backend and by the device backend on ``--device`` (the
gaps and the normal problem's Warp tile FFTs and CG kernels there), in the same process: wall
time of each, the part of it spent building the gaps (``profile_gap``) and in the normal
problem, the ratio numpy / device and the largest pressure difference.

Part ``kernels`` (``--parts kernels``): the fused kernel's calls of an ensemble run, recorded and
replayed with one strip per thread and with four per thread (the CPU default), same process.

    python benchmarks/bench_wear_loop.py [--parts fused,nonhertz,normal,kernels] [--ensemble 64] [--device cpu]
                                         [--law archard_kth] [--window 0.25]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_bench_dynamics")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ensemble", type=int, default=64)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--law", default="archard_kth", choices=("energy", "archard_kth", "usfd"))
    ap.add_argument("--speed", type=float, default=None, help="speed [m/s] (default 1.15 x linear critical)")
    ap.add_argument("--parts", default="fused,nonhertz", help="comma-separated: fused, nonhertz, normal, kernels")
    ap.add_argument("--window", type=float, default=0.25, help="averaging window [s] of the nonhertz part")
    args = ap.parse_args(argv)
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]

    from railwear.geometry import TrackSetup, WheelRailGeometry
    from railwear.profiles import s1002, uic60
    from railwear.wheelset import WheelsetModel, WheelsetParams

    geo = WheelRailGeometry(s1002(), uic60(), TrackSetup(), device=args.device)
    model = WheelsetModel(geo, WheelsetParams(), contact_law="she")
    V = args.speed if args.speed is not None else 1.15 * model.linear_critical_speed((5.0, 200.0))
    out = {"device": args.device, "V": V}
    if "nonhertz" in parts or "normal" in parts:
        if "nonhertz" in parts:
            out["nonhertz"] = _nonhertz(model, V, args.window)
        out["normal_backends"] = _normal_backends(model, V, args.window, args.device)
    if "fused" in parts:
        out.update(_fused(model, V, args))
    if "kernels" in parts:
        out["kernels"] = _kernels(model, V, args)
    print(json.dumps(out))


def _nonhertz(model, V, window):
    """hertz + fastsim (fused) against numerical + exact (and the mixed pairs), one run each."""
    import warnings

    from railwear import ContactWarning
    from railwear.wear import mean_wear_power, sampling

    sampling.FUSED = True
    kw = dict(averaging="fixed", t_transient=0.5, t_chunk=window, t_max=window, dt_sample=5e-4, nx=16, ny=16)
    mean_wear_power(model, V, **dict(kw, t_max=0.01, t_chunk=0.01, normal="numerical", tangential="exact"))
    res, out = {}, {"window_s": window}
    for normal, tangential in (("hertz", "fastsim"), ("numerical", "fastsim"), ("hertz", "exact"),
                               ("numerical", "exact")):
        name = f"{normal}+{tangential}"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ContactWarning)
            t0 = time.perf_counter()
            wp = mean_wear_power(model, V, normal=normal, tangential=tangential, **kw)
            wall = time.perf_counter() - t0
        res[name] = wp
        tm = wp.info["timings"]
        total = float(np.sum(wp.power * np.gradient(wp.s)))
        out[name] = {"wall_s": wall, "timings": tm, "n_patches": wp.info["n_patches"], "total_power_W_per_m": total,
                     "contact_warnings": len(caught)}
        print(f"{name:20s} wall {wall:7.2f} s ("
              + ", ".join(f"{k} {v:.2f}" for k, v in tm.items()) + f"; {wp.info['n_patches']} patches, "
              f"integral of the mean power {total:.4g} W/m)", flush=True)
    base = out["hertz+fastsim"]["wall_s"]
    for name in res:
        out[name]["ratio_to_hertz_fastsim"] = out[name]["wall_s"] / base
    ref = res["hertz+fastsim"].power
    for name in res:
        out[name]["rel_L2_to_hertz_fastsim"] = float(np.linalg.norm(res[name].power - ref) / np.linalg.norm(ref))
    print(f"numerical + exact / hertz + fastsim: {out['numerical+exact']['ratio_to_hertz_fastsim']:.1f}x", flush=True)
    return out


class _recording:
    """Record the arguments of the wear loop's calls of ``name`` (``numerical_patches`` or
    ``fastsim_on_profile`` of ``railwear.wear.sampling``) into ``calls``."""

    def __init__(self, calls, name="numerical_patches"):
        self.calls, self.name = calls, name

    def __enter__(self):
        from railwear.wear import sampling

        self.orig = orig = getattr(sampling, self.name)

        def rec(*a, **kw):
            self.calls.append((a, kw))
            return orig(*a, **kw)

        setattr(sampling, self.name, rec)
        return self

    def __exit__(self, *exc):
        from railwear.wear import sampling

        setattr(sampling, self.name, self.orig)


def _kernels(model, V, args):
    """The fused kernel's calls of an ensemble run, recorded and replayed with one strip per thread
    and with four strips per thread (the CPU default), same process: wall time of each, the ratio,
    and whether the results are the same bits."""
    from railwear.wear import mean_wear_power
    from railwear.wear.power import fastsim_on_profile

    calls = []
    with _recording(calls, "fastsim_on_profile"):
        mean_wear_power(model, V, ensemble=args.ensemble, engine="batch")
    out = {"calls": len(calls), "n_patches": int(sum(np.size(a[0]) for a, _ in calls)),
           "grid_bins": int(np.size(calls[0][0][5])), "rows": int(calls[0][1].get("n_rows") or 1)}
    res = {}
    for kernel in ("strips", "strips4"):
        fastsim_on_profile(*calls[0][0], **dict(calls[0][1], kernel=kernel))       # warm-up
        t0 = time.perf_counter()
        res[kernel] = [fastsim_on_profile(*a, **dict(kw, kernel=kernel)) for a, kw in calls]
        out[kernel + "_s"] = time.perf_counter() - t0
    out["ratio_strips_to_strips4"] = out["strips_s"] / out["strips4_s"]
    out["bit_identical"] = all(np.array_equal(x, y) for x, y in zip(res["strips"], res["strips4"]))
    print(f"fused kernel, {out['n_patches']} patches in {out['calls']} calls ({out['rows']} rows x "
          f"{out['grid_bins']} bins): one strip per thread {out['strips_s']:.2f} s, four {out['strips4_s']:.2f} s "
          f"(x{out['ratio_strips_to_strips4']:.2f}; same bits: {out['bit_identical']})", flush=True)
    return out


def _normal_backends(model, V, window, device):
    """The recorded numerical patches of one run replayed on the normal problem's numpy and
    device backends (gap construction and solve timed apart), same process."""
    import warnings

    from railwear import ContactWarning
    from railwear._warp import synchronize
    from railwear.contact import numerical as num
    from railwear.wear import mean_wear_power, sampling

    calls = []                          # the patches of a numerical + fastsim run
    kw = dict(averaging="fixed", t_transient=0.5, t_chunk=window, t_max=window, dt_sample=5e-4, nx=16, ny=16)
    with _recording(calls), warnings.catch_warnings():
        warnings.simplefilter("ignore", ContactWarning)
        mean_wear_power(model, V, normal="numerical", tangential="fastsim", **kw)
    spent = {"gap": 0.0, "solve": 0.0}
    orig_gap, orig_solve = num.profile_gap, num.normal_problem

    def timed(key, f):
        def g(*a, **kw):
            t0 = time.perf_counter()
            r = f(*a, **kw)
            if key == "solve":
                synchronize(kw.get("device"))
            spent[key] += time.perf_counter() - t0
            return r
        return g

    def replay(backend):
        spent.update(gap=0.0, solve=0.0)
        res = []
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ContactWarning)
            for a, kw in calls:
                res.append(num.numerical_patches(*a, **dict(kw, backend=backend, device=device)))
        return time.perf_counter() - t0, dict(spent), res

    num.profile_gap, num.normal_problem = timed("gap", orig_gap), timed("solve", orig_solve)
    try:
        a, kw = calls[0]
        for backend in ("numpy", "device"):     # warm-up: compile the kernels and tile FFTs of the grid size
            num.numerical_patches(*[v[:2] if np.ndim(v) else v for v in a],
                                  **{k: (v[:2] if np.ndim(v) else v) for k, v in kw.items()}, backend=backend,
                                  device=device)
        out = {"device": device, "tol": sampling.NORMAL_TOL, "calls": len(calls),
               "n_patches": int(sum(np.size(a[2]) for a, _ in calls))}
        res = {}
        for backend in ("numpy", "device"):
            wall, sp, res[backend] = replay(backend)
            out[backend] = {"wall_s": wall, "gap_s": sp["gap"], "solve_s": sp["solve"],
                            "iterations_mean": float(np.mean(np.concatenate([r.normal.iterations for r in
                                                                             res[backend]])))}
            print(f"normal problem, {backend:6s} backend: wall {wall:7.2f} s (gaps {sp['gap']:.2f} s, "
                  f"solve {sp['solve']:.2f} s; {out['n_patches']} patches in {len(calls)} calls)", flush=True)
    finally:
        num.profile_gap, num.normal_problem = orig_gap, orig_solve
    dp = max(float(np.max(np.abs(r1.patch.pressure - r2.patch.pressure)) / float(np.max(r1.patch.pressure)))
             for r1, r2 in zip(res["numpy"], res["device"]))
    out["max_rel_pressure_difference"] = dp
    out["ratio_numpy_to_device"] = out["numpy"]["wall_s"] / out["device"]["wall_s"]
    out["solve_ratio_numpy_to_device"] = out["numpy"]["solve_s"] / out["device"]["solve_s"]
    print(f"numpy / device: {out['ratio_numpy_to_device']:.2f}x wall, {out['solve_ratio_numpy_to_device']:.2f}x "
          f"solve; max pressure difference {dp:.2g} of the peak", flush=True)
    return out


def _fused(model, V, args):
    from railwear.wear import make_law, mean_wear_power, sampling

    law = make_law(args.law)
    out = {"members": args.ensemble, "law": args.law}
    for fused in (False, True):                       # warm-up: compile both paths' kernels
        sampling.FUSED = fused
        mean_wear_power(model, V, ensemble=2, t_transient=0.1, t_max=0.5, averaging="fixed", wear_law=law)
    res = {}
    for name, fused, wl in (("reference", False, None), ("fused", True, None),
                            ("reference_cellwise", False, law), ("fused_cellwise", True, law)):
        sampling.FUSED = fused
        t0 = time.perf_counter()
        wp = mean_wear_power(model, V, ensemble=args.ensemble, engine="batch", wear_law=wl)
        wall = time.perf_counter() - t0
        res[name] = wp
        tm = wp.info["timings"]
        patch = tm["patch_build"] + tm["patch_solve"] + tm["accumulate"]
        out[name] = {"wall_s": wall, "patch_side_s": patch, "timings": tm, "n_patches": wp.info["n_patches"]}
        print(f"{name:20s} wall {wall:6.2f} s, patch side {patch:5.2f} s ("
              + ", ".join(f"{k} {v:.2f}" for k, v in tm.items()) + f"; {wp.info['n_patches']} patches)", flush=True)
    sampling.FUSED = True
    for a, b in (("reference", "fused"), ("reference_cellwise", "fused_cellwise")):
        pa, pb = res[a].power, res[b].power
        out[f"{b}_rel_L2_power"] = float(np.linalg.norm(pb - pa) / np.linalg.norm(pa))
    ra, rb = res["reference_cellwise"].rate, res["fused_cellwise"].rate
    out["fused_cellwise_rel_L2_rate"] = float(np.linalg.norm(rb - ra) / np.linalg.norm(ra))
    out["patch_side_ratio"] = out["reference"]["patch_side_s"] / out["fused"]["patch_side_s"]
    out["patch_side_ratio_cellwise"] = (out["reference_cellwise"]["patch_side_s"]
                                        / out["fused_cellwise"]["patch_side_s"])
    return out


if __name__ == "__main__":
    main()

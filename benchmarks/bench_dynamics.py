"""Benchmark: wheelset dynamics and the time-mean wear power, S1002 on UIC60 1:40.

Runs ``--time`` seconds (default 10) of hunting above the linear critical
speed and reports the wall time of each stage: geometry table, ODE
integration (scipy LSODA on the geometry table), contact-state sampling,
patch building (Hertz), patch solve (batched FASTSIM, Warp) against the
vectorised numpy FASTSIM on the same batch, and the mapping onto the wheel
profile; then one full ``mean_wear_power`` evaluation.  Then the batched
engine (``railwear.wheelset.batch``, Dormand-Prince 5(4) per trajectory in one
kernel launch): per trajectory against the scalar SciPy path above (same
process, same model), its throughput for n = 1, 16, 64 trajectories, and the
alternative design, a step loop driven from Python with one kernel launch per
Runge-Kutta stage.  Then the wear power of an ensemble: ``mean_wear_power`` with
``--ensemble`` members (default 64, engine "batch") against one trajectory on
the scalar SciPy path (engine "scipy"), both with the default averaging, in the
same process; and the batch of ``--many`` trajectories (default 1,024) x
``--many-time`` seconds (default 10) with the patch solves of all their samples
(``mean_wear_power(ensemble=n, averaging="fixed")``, for the GPU).  Part
``irregular``: the batched engine on irregular tracks (``--irregular`` trajectories,
default 64, quick 16, each on its own ERRI B176 low-level realisation, 3-150 m, from
x = 0) against the same batch on the ideal track, same process, the ratio of wall
times and of right-hand-side evaluations.  Part ``sampling`` (not in the default parts): the error
of an ensemble's mean wear power against the sampling interval and the patch grid (``--sampling``
members, default 16; see :func:`sampling`). Part ``scheme`` (not in the default parts): stratified
against regular samples in time, the ensemble and one SciPy trajectory each way, with the error
against a 0.25 ms reference (see :func:`scheme`). ``--baseline`` adds to part ``ensemble`` the run as
before the split launches and the 1 ms default sampling, in the same process.  Prints one JSON line
at the end.

    python benchmarks/bench_dynamics.py [--quick] [--device cpu|cuda:0] [--batch 1,16,64]
        [--parts base,batch,ensemble,many,irregular,sampling,scheme] [--ensemble 64] [--baseline] [--many 1024]
        [--many-time 10] [--irregular 64] [--sampling 16]

``--quick`` shortens everything (2 s of running, an ensemble of 16, 64 x 1 s).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s of running instead of 10 s")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--time", type=float, default=None, help="simulated time [s] (default 10, quick 2)")
    ap.add_argument("--speed", type=float, default=None,
                    help="speed [m/s] (default 1.15 x the linear critical speed)")
    ap.add_argument("--law", default="she", choices=("she", "fastsim"))
    ap.add_argument("--batch", default="1,16,64", help="trajectory counts of the batched engine")
    ap.add_argument("--batch-rtol", type=float, default=1e-5, help="rtol of the batched engine")
    ap.add_argument("--parts", default="base,batch,ensemble,many,irregular", help="which parts to run")
    ap.add_argument("--ensemble", type=int, default=None, help="members of the ensemble (default 64, quick 16)")
    ap.add_argument("--many", type=int, default=None, help="trajectories of the batch with patches "
                    "(default 1024, quick 64)")
    ap.add_argument("--many-time", type=float, default=None, help="simulated time of that batch [s] "
                    "(default 10, quick 1)")
    ap.add_argument("--baseline", action="store_true", help="part ensemble: also the ensemble as before the "
                    "split launches and the 1 ms sampling, same process")
    ap.add_argument("--sampling", type=int, default=None, help="members of the sampling-interval and patch-grid "
                    "convergence part (default 16)")
    ap.add_argument("--irregular", type=int, default=None, help="trajectories of the irregular-track part "
                    "(default 64, quick 16)")
    args = ap.parse_args(argv)
    parts = set(args.parts.split(","))
    os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_bench_dynamics")

    from railwear.contact import fastsim, fastsim_numpy, hertz_patch
    from railwear.geometry import TrackSetup, WheelRailGeometry
    from railwear.profiles import s1002, uic60
    from railwear.wear import accumulate_on_profile, mean_wear_power, strip_power
    from railwear.wheelset import WheelsetModel, WheelsetParams

    T = args.time if args.time is not None else (2.0 if args.quick else 10.0)
    out = {"device": args.device, "law": args.law, "t_sim": T}

    t0 = time.perf_counter()
    geo = WheelRailGeometry(s1002(), uic60(), TrackSetup(), device=args.device)
    model = WheelsetModel(geo, WheelsetParams(), contact_law=args.law)   # on the geometry's device
    out["table_s"] = time.perf_counter() - t0
    out["table_nodes"] = [int(model.table.y.size), int(model.table.yaw.size)]   # incl. the 25 um core at y = 0

    t0 = time.perf_counter()
    vlin = model.linear_critical_speed((5.0, 200.0))
    out["linear_critical_speed"] = vlin
    out["eig_s"] = time.perf_counter() - t0
    V = args.speed if args.speed is not None else 1.15 * vlin
    out["V"] = V
    if "base" not in parts:
        out.update(ensembles(model, V, args, parts))
        print(json.dumps(out))
        return out

    # warm-up (Warp kernel load/compile) on a tiny batch
    pw = hertz_patch([5e-3], [5e-3], [5e4], nx=16, ny=16)
    fastsim(pw, np.array([[1e-3, 0, 0]]), mu=0.15, V=V, device=args.device)

    t0 = time.perf_counter()
    res = model.simulate(V, (0.0, T), (3e-3, 0, 0, 0), dt_out=2e-3)
    t_ode = time.perf_counter() - t0
    out.update(ode_s=t_ode, nfev=res.nfev, rhs_us=1e6 * t_ode / max(res.nfev, 1),
               amplitude_y_mm=1e3 * 0.5 * float(np.ptp(res.y[res.t > T / 2])))

    sel = res.valid & (res.normal_force > 0)
    t0 = time.perf_counter()
    patch = hertz_patch(res.a[sel], res.b[sel], res.normal_force[sel], nx=16, ny=16)
    t_build = time.perf_counter() - t0
    cr = res.creepages[sel]
    p = model.params
    t0 = time.perf_counter()
    sol = fastsim(patch, cr, mu=p.mu, G=p.G, nu=p.nu, V=V, device=args.device)
    t_solve = time.perf_counter() - t0
    t0 = time.perf_counter()
    sol_np = fastsim_numpy(patch, cr, mu=p.mu, G=p.G, nu=p.nu, V=V)
    t_np = time.perf_counter() - t0
    t0 = time.perf_counter()
    yc, P = strip_power(sol)
    wheel = np.argwhere(sel)[:, 1]
    left = wheel[:, None] == 0
    accumulate_on_profile(np.where(left, -yc[:, ::-1], yc), np.where(left, P[:, ::-1], P),
                          res.s_wheel[sel], res.angle[sel], geo.wheel.s,
                          weights=1.0 / (2 * np.pi * res.radius[sel]), device=args.device)
    t_acc = time.perf_counter() - t0
    stages = {"ode": t_ode, "patch_build": t_build, "patch_solve": t_solve, "accumulate": t_acc}
    tot = sum(stages.values())
    out.update(n_patches=int(sel.sum()), patch_build_s=t_build, patch_solve_s=t_solve,
               patch_solve_numpy_s=t_np, fastsim_speedup_vs_numpy=t_np / max(t_solve, 1e-12),
               fastsim_max_rel_diff=float(np.max(np.abs(sol.Fy - sol_np.Fy)) / max(np.max(np.abs(sol_np.Fy)), 1e-30)),
               accumulate_s=t_acc, share={k: v / tot for k, v in stages.items()})

    t0 = time.perf_counter()
    wp = mean_wear_power(model, V, tol=0.02, t_max=60.0)
    out.update(mean_power_s=time.perf_counter() - t0, mean_power_t_total=wp.t_total,
               mean_power_converged=wp.converged, mean_power_timings=wp.info["timings"],
               mean_power_peak_W_m2=float(wp.power.max()))

    print(f"S1002/UIC60 1:40, law {args.law}, device {args.device}")
    print(f"  geometry table + model        {out['table_s']:.2f} s")
    print(f"  linear critical speed         {vlin:.2f} m/s  ({out['eig_s']:.2f} s)")
    print(f"  ODE {T:g} s at V = {V:.1f} m/s   {t_ode:.2f} s  ({res.nfev} RHS, {out['rhs_us']:.0f} us/RHS), "
          f"amplitude {out['amplitude_y_mm']:.2f} mm")
    print(f"  {out['n_patches']} patches: build {t_build:.3f} s, FASTSIM (Warp) {t_solve:.3f} s, "
          f"numpy {t_np:.3f} s (x{out['fastsim_speedup_vs_numpy']:.1f}), map {t_acc:.3f} s")
    print("  shares: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in out["share"].items()))
    print(f"  mean_wear_power: {out['mean_power_s']:.2f} s wall for {wp.t_total:.2f} s simulated "
          f"(converged: {wp.converged})")
    if "batch" in parts:
        out.update(batched(model, V, T, res, t_ode, [int(v) for v in args.batch.split(",") if v],
                           args.batch_rtol))
    out.update(ensembles(model, V, args, parts))
    print(json.dumps(out))
    return out


def one_and_ensemble(model, V, K):
    """``mean_wear_power`` of one trajectory on the SciPy path and of K members on the batched engine,
    default averaging: (one, its wall time [s], ensemble, its wall time [s])."""
    from railwear.wear import mean_wear_power

    t0 = time.perf_counter()
    one = mean_wear_power(model, V, engine="scipy")
    t_one = time.perf_counter() - t0
    t0 = time.perf_counter()
    ens = mean_wear_power(model, V, ensemble=K, engine="batch")
    return one, t_one, ens, time.perf_counter() - t0


def ensembles(model, V, args, parts):
    """The ensemble rows (see the module docstring)."""
    from railwear.wear import mean_wear_power

    out = {}
    if "ensemble" in parts:
        K = args.ensemble or (16 if args.quick else 64)
        mean_wear_power(model, V, ensemble=2, t_transient=0.1, t_max=0.5, averaging="fixed")  # warm-up
        one, t_one, ens, t_ens = one_and_ensemble(model, V, K)
        l2 = float(np.linalg.norm(ens.power - one.power) / np.linalg.norm(one.power))
        out["ensemble"] = {"members": K, "wall_s": t_ens, "scipy_one_wall_s": t_one, "ratio_to_scipy_one": t_ens / t_one,
                           "timings": ens.info["timings"], "scipy_timings": one.info["timings"],
                           "member_t_total_mean": float(np.mean(ens.info["member_t_total"])),
                           "scipy_t_total": one.t_total, "n_patches": ens.info["n_patches"], "shares": ens.shares,
                           "spread_l2": ens.info["spread_l2"], "rel_L2_to_scipy_one": l2}
        print(f"  mean_wear_power, ensemble of {K} (batch): {t_ens:.2f} s wall ({ens.info['n_patches']} patches; "
              + ", ".join(f"{k} {v:.2f} s" for k, v in ens.info["timings"].items())
              + f"); one trajectory on the SciPy path: {t_one:.2f} s (x{t_ens / t_one:.2f}); shares {ens.shares}, "
              f"ensemble mean {100 * l2:.1f} % (L2) from the single trajectory's")
        if args.baseline:
            out["ensemble"]["baseline"] = baseline(model, V, K, ens, t_one)
    if "sampling" in parts:
        out["sampling"] = sampling(model, V, args)
    if "scheme" in parts:
        out["scheme"] = scheme(model, V, args)
    if "irregular" in parts:
        out["irregular"] = irregular(model, V, args)
    if "many" in parts:
        n = args.many or (64 if args.quick else 1024)
        T = args.many_time or (1.0 if args.quick else 10.0)
        t0 = time.perf_counter()
        w = mean_wear_power(model, V, ensemble=n, averaging="fixed", t_transient=0.0, t_max=T)
        dt = time.perf_counter() - t0
        out["many"] = {"trajectories": n, "t_sim": T, "wall_s": dt, "trajectory_seconds_per_s": n * T / dt,
                       "n_patches": w.info["n_patches"], "timings": w.info["timings"], "shares": w.shares}
        print(f"  {n} trajectories x {T:g} s with the patch solves of their samples: {dt:.2f} s wall, "
              f"{n * T / dt:.1f} simulated trajectory-s per s ({w.info['n_patches']} patches; "
              + ", ".join(f"{k} {v:.2f} s" for k, v in w.info["timings"].items()) + ")")
    return out


def scheme(model, V, args, dt_ref=2.5e-4, tol_ref=0.005):
    """Stratified against regular samples in time (``railwear.wear.sampling.STRATIFIED``), same process:
    ``mean_wear_power`` of ``--ensemble`` members (default 64; engine "batch") and of one trajectory on
    the SciPy path, each with the default averaging (1 ms), and for the error a reference of the same
    members sampled every ``dt_ref`` [s] to ``tol_ref``: wall time, the members' mean simulated time
    after the transient, patches, relative L2 distance of the mean to the reference."""
    from railwear.wear import mean_wear_power
    from railwear.wear import sampling as smp

    K = args.ensemble or (16 if args.quick else 64)
    keep, rows = smp.STRATIFIED, {}
    try:
        ref = mean_wear_power(model, V, ensemble=K, engine="batch", dt_sample=dt_ref, tol=tol_ref)
        for strat in (False, True):
            smp.STRATIFIED = strat
            name = "stratified" if strat else "regular"
            one, t_one, ens, t_ens = one_and_ensemble(model, V, K)
            rows[name] = {"ensemble_wall_s": t_ens, "scipy_one_wall_s": t_one, "timings": ens.info["timings"],
                          "member_t_total_mean": float(np.mean(ens.info["member_t_total"])),
                          "scipy_t_total": one.t_total, "n_patches": ens.info["n_patches"],
                          "rel_L2_to_reference": float(np.linalg.norm(ens.power - ref.power)
                                                       / np.linalg.norm(ref.power))}
            r = rows[name]
            print(f"  {name} samples: ensemble of {K} {t_ens:.2f} s ({r['n_patches']} patches, members "
                  f"{r['member_t_total_mean']:.2f} s each after the transient, "
                  + ", ".join(f"{k} {v:.2f} s" for k, v in ens.info["timings"].items())
                  + f"), {100 * r['rel_L2_to_reference']:.2f} % (L2) from the reference; one SciPy trajectory "
                  f"{t_one:.2f} s ({one.t_total:.2f} s)")
    finally:
        smp.STRATIFIED = keep
    rows["reference"] = {"dt_sample": dt_ref, "tol": tol_ref,
                         "member_t_total_mean": float(np.mean(ref.info["member_t_total"]))}
    rows["ensemble_stratified_over_scipy_one_regular"] = (rows["stratified"]["ensemble_wall_s"]
                                                          / rows["regular"]["scipy_one_wall_s"])
    print(f"  the stratified ensemble over the regular SciPy trajectory: x{rows['ensemble_stratified_over_scipy_one_regular']:.2f}")
    return rows


def baseline(model, V, K, ens, t_one):
    """The ensemble as before the split integration launches and the 1 ms default sampling
    (same process): each integration and contact-state launch on one core, samples every
    0.5 ms; its time, ratio to the SciPy trajectory (``t_one`` [s]) and distance from ``ens``."""
    from railwear.wear import mean_wear_power
    from railwear.wheelset import batch as bt

    keep = bt._PART_ROWS
    bt._PART_ROWS = {k: 2**62 for k in keep}
    try:
        t0 = time.perf_counter()
        old = mean_wear_power(model, V, ensemble=K, engine="batch", dt_sample=5e-4)
        dt = time.perf_counter() - t0
    finally:
        bt._PART_ROWS = keep
    l2 = float(np.linalg.norm(ens.power - old.power) / np.linalg.norm(old.power))
    row = {"wall_s": dt, "ratio_to_scipy_one": dt / t_one, "timings": old.info["timings"],
           "n_patches": old.info["n_patches"], "member_t_total_mean": float(np.mean(old.info["member_t_total"])),
           "spread_l2": old.info["spread_l2"], "rel_L2_new_to_baseline": l2,
           "max_power_rel_diff": float(ens.power.max() / old.power.max() - 1)}
    print(f"  baseline (unsplit integration launches, 0.5 ms sampling): {dt:.2f} s wall (x{dt / t_one:.2f} the SciPy "
          f"trajectory; " + ", ".join(f"{k} {v:.2f} s" for k, v in old.info["timings"].items())
          + f"); the new mean {100 * l2:.2f} % (L2) from it, spread {100 * old.info['spread_l2']:.1f} %")
    return row


def sampling(model, V, args, dt_ref=2.5e-4, grid_ref=32, window=2.0, t_transient=2.0, coarse_bin=5e-4):
    """The error of the ensemble's mean wear power against the sampling interval and the patch grid.

    ``--sampling`` members (default 16) from :func:`railwear.wear.ensemble_states` run
    ``t_transient`` [s] on the batched engine (rtol 1e-5), then ``window`` [s] sampled every
    ``dt_ref`` [s]; coarser intervals take every m-th of those samples (the same trajectories:
    the engine's output is its dense output). Each (interval, grid) gives the members' mean
    power over the window (all samples, ``railwear.wear.sampling._patch_power``: FASTSIM on Hertz
    patches, elliptic bound) and the ensemble mean; errors are relative L2 norms on the
    profile grid against (``dt_ref``, ``grid_ref`` x ``grid_ref``): of the ensemble mean, and
    the largest over the members of a member's mean against its own reference. The
    ensemble's own statistical error for comparison: the standard error of the mean
    (||std over members|| / sqrt(K) / ||mean||) and the largest member distance from the mean.
    Every error on the profile's own grid and on bins of ``coarse_bin`` [m] of arc length (the
    default study's wear grid), the power averaged over each bin."""
    from railwear.wear import ensemble_states
    from railwear.wear.sampling import _FIELDS, _patch_power
    from railwear.wheelset import batch_engine

    K = args.sampling or 16
    eng = batch_engine(model)
    Q = ensemble_states(K, 0)
    q = eng.run(V, (0.0, t_transient), Q, t_eval=np.array([t_transient]), contacts=False, rtol=1e-5).states[:, -1]
    n_t = int(round(window / dt_ref))
    r = eng.run(V, (0.0, window), q, t_eval=np.linspace(0.0, window, n_t + 1), rtol=1e-5)
    full = {f: getattr(r, f)[:, 1:] for f in _FIELDS}
    s_grid = np.asarray(model.geometry.wheel.s, float)
    rows_all = np.repeat(np.arange(K)[:, None], n_t, axis=1)

    def means(m, n):
        smp = {f: v[:, m - 1::m] for f, v in full.items()}
        t0 = time.perf_counter()
        acc, n_p, _ = _patch_power(model, V, smp, rows_all[:, m - 1::m], K, s_grid, tangential="fastsim", nx=n,
                                   ny=n)
        return acc[:, 0] / smp["valid"].shape[1], n_p, time.perf_counter() - t0

    # the same power averaged over bins of coarse_bin [m] of arc length (the default study's wear grid)
    ds = np.gradient(s_grid)
    cuts = np.flatnonzero(np.diff(np.floor((s_grid - s_grid[0]) / coarse_bin))) + 1
    starts = np.concatenate([[0], cuts])
    coarse = lambda P: np.add.reduceat(P * ds, starts, axis=-1) / np.add.reduceat(ds, starts)  # noqa: E731

    def errors(P, R):
        """(ensemble mean, worst member) relative L2 of P against R, on the grid and on the bins."""
        out = []
        for f in (lambda x: x, coarse):
            p, r = f(P), f(R)
            e = r.mean(axis=0)
            out += [float(np.linalg.norm(p.mean(axis=0) - e) / np.linalg.norm(e)),
                    float(np.max(np.linalg.norm(p - r, axis=1) / np.linalg.norm(r, axis=1)))]
        return out

    ref, _, _ = means(1, grid_ref)
    stat = {}
    for name, f in (("grid", lambda x: x), ("bins", coarse)):
        R = f(ref)
        e = R.mean(axis=0)
        stat[name] = {"standard_error_l2": float(np.linalg.norm(R.std(axis=0, ddof=1)) / np.sqrt(K) / np.linalg.norm(e)),
                      "spread_l2": float(np.max(np.linalg.norm(R - e, axis=1)) / np.linalg.norm(e))}
    rows, same = [], {}
    configs = [(m, n) for n in (16, 12) for m in (1, 2, 4, 8, 16)] + [(1, n) for n in (24, 10, 8)]
    for m, n in configs:
        P, n_p, dt = means(m, n)
        if m == 1:
            same[n] = P
        e = errors(P, ref)
        e_s = errors(P, same[n])
        rows.append({"dt_sample": m * dt_ref, "grid": n, "patches": n_p, "patch_s": dt,
                     "vs_reference": dict(zip(("ensemble_grid", "member_grid", "ensemble_bins", "member_bins"), e)),
                     "vs_finest_sampling": dict(zip(("ensemble_grid", "member_grid", "ensemble_bins", "member_bins"),
                                                    e_s))})
        print(f"    dt {1e3 * m * dt_ref:5.2f} ms, {n:2d} x {n:2d} ({n_p} patches, {dt:.2f} s): against the reference "
              f"ensemble {100 * e[0]:.2f} / {100 * e[2]:.2f} %, worst member {100 * e[1]:.2f} / {100 * e[3]:.2f} %; "
              f"against {1e3 * dt_ref:g} ms on its grid: ensemble {100 * e_s[0]:.2f} / {100 * e_s[2]:.2f} %, worst "
              f"member {100 * e_s[1]:.2f} / {100 * e_s[3]:.2f} % (profile grid / {1e3 * coarse_bin:g} mm bins)")
    print(f"  sampling and grid against {1e3 * dt_ref:g} ms, {grid_ref} x {grid_ref}, {K} members x {window:g} s on "
          f"the {s_grid.size}-point profile grid / {1e3 * coarse_bin:g} mm bins: standard error of the ensemble mean "
          f"{100 * stat['grid']['standard_error_l2']:.2f} / {100 * stat['bins']['standard_error_l2']:.2f} %, largest "
          f"member distance {100 * stat['grid']['spread_l2']:.2f} / {100 * stat['bins']['spread_l2']:.2f} %")
    return {"members": K, "window_s": window, "dt_ref": dt_ref, "grid_ref": grid_ref, "n_s": int(s_grid.size),
            "bin_m": coarse_bin, "statistics": stat, "rows": rows}


def irregular(model, V, args):
    """The batch on irregular tracks against the ideal track (same states, speed, rtol)."""
    from railwear.track import Irregularities
    from railwear.wheelset import batch_engine

    n = args.irregular or (16 if args.quick else 64)
    T = args.time if args.time is not None else (2.0 if args.quick else 10.0)
    irr = Irregularities.erri("low")
    tracks = [irr.realise(V * T + 1.0, 0.25, seed=s) for s in range(n)]
    eng = batch_engine(model)
    q0 = np.column_stack([np.linspace(-6e-3, 6e-3, n), np.zeros((n, 3))])
    eng.run(V, (0.0, 0.01), q0, rtol=args.batch_rtol, track=tracks, contacts=False)   # warm-up
    row = {"trajectories": n, "t_sim": T, "rtol": args.batch_rtol}
    for name, tr in (("ideal", None), ("irregular", tracks)):
        t0 = time.perf_counter()
        r = eng.run(V, (0.0, T), q0, rtol=args.batch_rtol, dt_out=1e-3, track=tr, contacts=False,
                    raise_on_failure=False)
        row[name] = {"wall_s": time.perf_counter() - t0, "nfev": int(r.nfev.sum()),
                     "finished": int(sum(s == "finished" for s in r.status))}
    row["wall_ratio"] = row["irregular"]["wall_s"] / row["ideal"]["wall_s"]
    row["nfev_ratio"] = row["irregular"]["nfev"] / row["ideal"]["nfev"]
    row["us_per_rhs_ratio"] = row["wall_ratio"] / row["nfev_ratio"]
    print(f"  batch of {n} x {T:g} s on ERRI B176 low tracks: {row['irregular']['wall_s']:.2f} s against "
          f"{row['ideal']['wall_s']:.2f} s on the ideal track (x{row['wall_ratio']:.2f}; RHS x{row['nfev_ratio']:.2f}, "
          f"per RHS x{row['us_per_rhs_ratio']:.2f})")
    return row


def _crossings(t, y):
    k = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def _amp_freq(t, y, T):
    sel = t > T / 2
    tz = _crossings(t[sel], y[sel])
    f = (tz.size - 1) / (tz[-1] - tz[0]) if tz.size > 1 else float("nan")
    return 0.5 * float(np.ptp(y[sel])), float(f)


def stage_loop(eng, V, T, q0, rtol, max_step=2e-3):
    """Dormand-Prince 5(4) with per-trajectory step sizes, the step loop in Python and
    one kernel launch per stage (BatchEngine.derivatives): the design not chosen."""
    A = [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
         [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
         [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]]
    B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
    E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])
    q = np.array(q0, float)
    n = q.shape[0]
    Vn = np.full(n, V)
    atol = np.array([1e-7, 1e-7, 1e-5, 1e-5]) * (rtol / 1e-4)
    t = np.zeros(n)
    h = np.full(n, 1e-4)
    k1 = eng.derivatives(q, Vn)[:, :4]
    steps = 0
    while np.any(t < T):
        hh = np.minimum(np.minimum(h, max_step), T - t)[:, None]
        ks = [k1]
        for s_ in range(1, 6):
            qs = q + hh * sum(a * k for a, k in zip(A[s_], ks))
            ks.append(eng.derivatives(qs, Vn)[:, :4])
        q1 = q + hh * sum(b * k for b, k in zip(B, ks))
        k7 = eng.derivatives(q1, Vn)[:, :4]
        e = hh * sum(c * k for c, k in zip(E, ks + [k7]))
        err = np.sqrt(np.mean((e / (atol + rtol * np.maximum(np.abs(q), np.abs(q1)))) ** 2, axis=1))
        ok = (err <= 1) & (t < T)
        t = np.where(ok, t + hh[:, 0], t)
        q = np.where(ok[:, None], q1, q)
        k1 = np.where(ok[:, None], k7, k1)
        h = hh[:, 0] * np.clip(0.9 * np.maximum(err, 1e-10) ** -0.2, 0.2, 10.0)
        steps += 1
    return q, steps


def batched(model, V, T, res, t_ode, ns, rtol):
    """The batched engine's rows (see the module docstring)."""
    from railwear.wheelset.batch import batch_engine

    out = {}
    eng = batch_engine(model)
    q0 = (3e-3, 0, 0, 0)
    eng.run(V, (0.0, 0.01), q0, contacts=False)        # warm-up (kernel load)
    t0 = time.perf_counter()
    one = eng.run(V, (0.0, T), q0, rtol=rtol, dt_out=2e-3, contacts=False)
    t_one = time.perf_counter() - t0
    a_s, f_s = _amp_freq(res.t, res.y, T)
    a_b, f_b = _amp_freq(one.t, one.y[0], T)
    out.update(batch_rtol=rtol, batch_1_s=t_one, batch_nfev=int(one.nfev[0]),
               batch_rhs_us=1e6 * t_one / int(one.nfev[0]), batch_speedup_vs_scipy=t_ode / t_one,
               batch_amplitude_rel_diff=a_b / a_s - 1, batch_frequency_rel_diff=f_b / f_s - 1)
    thr = {}
    for n in ns:
        Q = np.zeros((n, 4))
        Q[:, 0] = np.linspace(2e-3, 7e-3, n)
        t0 = time.perf_counter()
        eng.run(V, (0.0, T), Q, rtol=rtol, dt_out=2e-3, contacts=False)
        dt = time.perf_counter() - t0
        thr[n] = {"wall_s": dt, "per_trajectory_s": dt / n, "trajectory_seconds_per_s": n * T / dt}
    out["batch_throughput"] = thr
    # the alternative: the step loop on the host, one launch per stage (over a shorter time)
    Ts = min(T, 1.0)
    loop = {}
    for n in sorted({1, max(ns)}):
        Q = np.zeros((n, 4))
        Q[:, 0] = np.linspace(2e-3, 7e-3, n)
        t0 = time.perf_counter()
        _, steps = stage_loop(eng, V, Ts, Q, rtol)
        dt = time.perf_counter() - t0
        t0 = time.perf_counter()
        eng.run(V, (0.0, Ts), Q, rtol=rtol, dt_out=2e-3, contacts=False)
        dk = time.perf_counter() - t0
        loop[n] = {"t_sim": Ts, "stage_loop_s": dt, "kernel_loop_s": dk, "host_steps": steps,
                   "kernel_loop_speedup": dt / dk}
    out["stage_loop"] = loop
    print(f"  batched engine (rtol {rtol:g}), 1 trajectory x {T:g} s: {t_one:.3f} s ({one.nfev[0]} RHS, "
          f"{out['batch_rhs_us']:.2f} us/RHS), x{out['batch_speedup_vs_scipy']:.1f} vs scipy LSODA; "
          f"amplitude {100 * out['batch_amplitude_rel_diff']:+.3f} %, "
          f"frequency {100 * out['batch_frequency_rel_diff']:+.3f} % vs LSODA")
    for n, r in thr.items():
        print(f"    n = {n:3d}: {r['wall_s']:.2f} s wall, {r['per_trajectory_s']:.3f} s per trajectory, "
              f"{r['trajectory_seconds_per_s']:.1f} simulated trajectory-s per s")
    for n, r in loop.items():
        print(f"    step loop in Python, one launch per stage, n = {n}, {Ts:g} s: {r['stage_loop_s']:.2f} s "
              f"against {r['kernel_loop_s']:.3f} s with the loop in the kernel (x{r['kernel_loop_speedup']:.0f})")
    return out


if __name__ == "__main__":
    main()

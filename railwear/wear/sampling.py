"""Sampling a run of the wheelset and the power of its patches on the wheel profile: the
samples' times, the engines' chunked runs and the batched patch solves (the running means
over the chunks: :mod:`railwear.wear.chunks`)."""

from __future__ import annotations

import time
import warnings

import numpy as np

from ..contact import Patch, carry_tractions, fastsim, fastsim_forces, hertz_patch, numerical_patches, solve_exact
from ..errors import ContactWarning, ParameterError
from ..wheelset import WheelsetModel, batch_engine
from .cellwise import strip_wear_rate
from .power import accumulate_on_profile, fastsim_on_profile, strip_power

#: Contact angle [rad] above which a loaded contact counts as flange contact (the
#: S1002 flange root starts near 0.3 rad, its flank reaches 1.22 rad; the same
#: threshold as :meth:`railwear.wheelset.WheelsetModel.speed_sweep`).
FLANGE_ANGLE = 0.6

#: FASTSIM patches go through the fused kernel (:func:`railwear.wear.fastsim_on_profile`: FASTSIM,
#: strip sums, cell-wise wear and the mapping onto the profile in one launch, nothing stored per
#: cell); False: the reference path (patches built, solved by ``fastsim_forces`` / ``fastsim``,
#: strip sums, then :func:`railwear.wear.accumulate_on_profile`), the same numbers to round-off.
FUSED = True

#: Stopping tolerance (relative pressure change) of the numerical normal problem of the wear
#: loop's patches (``normal="numerical"``): on 878 S1002/UIC60 contacts at 16 x 16 cells, 1e-7
#: gives the pressures of 1e-10 to 4.5e-7 and 1e-5 to 5e-5 of the peak (the same contact
#: areas), in 70 % and 43 % of the time; the load balance is exact at any tolerance.
NORMAL_TOL = 1e-6

#: Exact solves on Hertz patches (``tangential="exact"``) in waves along the trajectories, each
#: patch warm-started from the solution of the previous sample of the same trajectory, wheel and
#: contact slot (:func:`_exact_waves`); False: all patches in one batch from zero (the same
#: solutions to the solver's tolerance, the baseline of ``benchmarks/bench_exact_loop.py``).
EXACT_WARM = True

#: Least patches in one wave of the warm-started exact solves, on the CPU and on CUDA: each
#: trajectory's samples are cut into segments (the first sample of a segment starts cold) so that a
#: wave (the k-th sample of every segment) holds about this many patches. On the CPU the cost of a
#: patch hardly depends on the batch, so one segment per trajectory (every sample but the first
#: warm) is fastest: on 129 patches of 40 x 40 at 170 m/s, 29.7 ms a case with waves of 2 patches
#: against 32.7 ms with 8 and 35.6 ms with 16 (``benchmarks/bench_exact_loop.py``); a GPU needs
#: wide batches.
EXACT_WAVE = {"cpu": 1, "cuda": 512}

#: Samples stratified in time (:func:`sample_times`): the k-th sample of the run lies at a
#: fraction frac(k g) of its interval of ``dt_sample``, g = (sqrt 5 - 1) / 2 (a Weyl sequence);
#: False: every sample at its interval's end (a regular grid; the baseline of
#: ``benchmarks/bench_dynamics.py --parts scheme``).
STRATIFIED = True

#: The fractional part of the golden ratio: the offsets of the stratified samples
_WEYL = 0.5 * (5.0 ** 0.5 - 1.0)


def sample_times(tc, dt_sample, k0=0):
    """Output times [s] of one averaging chunk of length ``tc`` [s] and the sample count after it.

    The chunk is cut into ``n = max(1, round(tc / dt_sample))`` intervals of ``tc / n``; the
    returned times are 0 (the chunk's start, the previous chunk's last output, not a sample),
    one sample in each interval and ``tc`` (the chunk's end, the sample of its last interval).
    With :data:`STRATIFIED` the sample of interval i (the run's sample ``k0 + i``, i = 1, 2, ...)
    lies at ``(i - 1 + frac((k0 + i) g)) tc / n``, g the golden ratio's fractional part. A
    regular grid whose interval nearly divides the motion's period (1 ms on the 57.01 ms cycle
    of flange hunting at 153 m/s) revisits the same phases for about a hundred periods before
    the running mean settles; the offsets break that drift (the members converge in half the
    time there, closer to a finely sampled mean), at the price of a little scatter where the
    regular grid had no drift to wait for (``docs/theory/wear.md``, "Sampling in time"). Each
    sample still stands for one interval, so the time mean is their plain mean. Returns
    ``(t (n + 1,), k0 + n)``."""
    n = max(1, int(round(tc / dt_sample)))
    t = np.linspace(0.0, tc, n + 1)
    if STRATIFIED and n > 1:
        i = np.arange(1, n)
        t[1:-1] = (i - 1 + np.mod((k0 + i) * _WEYL, 1.0)) * (tc / n)
    return t, k0 + n


#: Most patch cells solved in one call (one chunk's patches of all members are split
#: into calls of at most this many cells: about 70 bytes a cell).
_CELLS_PER_CALL = 25_000_000


def _fastsim_patches(a, b, N, nx, ny):
    """Hertz patches as :func:`railwear.contact.hertz_patch` builds them (no margin), from one
    unit template: the normalised grid, the cells inside and the shape of the pressure are
    the same for every patch, so ``inside`` is a broadcast view and the pressure one product
    (a fifth of the work; FASTSIM's parabolic and elliptic bounds read only the grid and a, b, N)."""
    u = hertz_patch(1.0, 1.0, 2.0 * np.pi / 3.0, nx=nx, ny=ny)     # p0 = 1: the shape sqrt(1 - r^2)
    n = a.size
    p0 = 3.0 * N / (2.0 * np.pi * a * b)
    return Patch(x=a[:, None] * u.x, y=b[:, None] * u.y, dx=2.0 * a / nx, dy=2.0 * b / ny,
                 inside=np.broadcast_to(u.inside, (n, nx, ny)), pressure=p0[:, None, None] * u.pressure,
                 a=a, b=b, N=N)


def _waves(idx, shape, size):
    """The wave schedule of the warm-started exact solves.

    ``idx`` (np, 4) the (trajectory, sample, wheel, slot) of each patch, ``shape`` that of
    the sample arrays, ``size`` the least patches in a wave. The samples are cut into
    segments of L = clip(np // size, 1, n_t) samples; wave j holds sample j of every
    segment. Returns ``(waves, pred)``: a list of index arrays into the patches (in wave
    order), and (np,) the patch of the previous sample of the same trajectory, wheel and
    slot (in the previous wave), or -1 at a segment's start or where that slot had no
    contact."""
    n_p, n_t = idx.shape[0], shape[1]
    L = int(np.clip(n_p // max(int(size), 1), 1, n_t))
    pos = np.full(shape, -1, dtype=np.int64)
    pos[tuple(idx.T)] = np.arange(n_p)
    s = idx[:, 1]
    j = s % L
    pred = np.where(j > 0, pos[idx[:, 0], np.maximum(s - 1, 0), idx[:, 2], idx[:, 3]], -1)
    order = np.argsort(j, kind="stable")
    cuts = np.searchsorted(j[order], np.arange(L + 1))
    return [order[cuts[k]:cuts[k + 1]] for k in range(L) if cuts[k + 1] > cuts[k]], pred


def _exact_waves(a, b, N, cr, V, idx, shape, p, nx, ny, device, law, per, ys, Ps, Ws):
    """The exact solves of Hertz patches in warm-started waves (:func:`_waves`): each patch
    starts from the previous sample's solution carried onto its grid
    (:func:`railwear.contact.carry_tractions`). Fills ``ys``, ``Ps`` (and ``Ws`` with a wear
    ``law``) row by row; returns the build and the solve times [s]."""
    from .._warp import is_cuda

    waves, pred = _waves(idx, shape, EXACT_WAVE["cuda" if is_cuda(device) else "cpu"])
    slot = np.full(idx.shape[0], -1, dtype=np.int64)        # row of each patch in its wave's solution
    prev = None
    t_build = t_solve = 0.0
    for ids in waves:
        tb = time.perf_counter()
        patch = hertz_patch(a[ids], b[ids], N[ids], nx=nx, ny=ny)
        rows = np.where(pred[ids] >= 0, slot[np.maximum(pred[ids], 0)], -1)
        q0 = None if prev is None or np.all(rows < 0) else carry_tractions(prev, patch, rows=rows)
        ts = time.perf_counter()
        sols = []
        for i0 in range(0, ids.size, per):
            sl, part = slice(i0, min(ids.size, i0 + per)), ids[i0:i0 + per]
            sol = solve_exact(patch[sl], cr[part], mu=p.mu, G=p.G, nu=p.nu, V=V if np.ndim(V) == 0 else V[part],
                              device=device, initial=None if q0 is None else (q0[0][sl], q0[1][sl]))
            ys[part], Ps[part] = strip_power(sol)           # [m], [W/m]
            if law is not None:
                Ws[part] = strip_wear_rate(sol, law)[1]     # [m^2/s]
            sols.append(sol)
        slot[ids] = np.arange(ids.size)
        prev = sols[0] if len(sols) == 1 else _join(sols)
        t_build += ts - tb
        t_solve += time.perf_counter() - ts
    return t_build, t_solve


def _join(sols):
    """The tractions of consecutive PatchSolutions as one (what :func:`_exact_waves` carries on)."""
    from types import SimpleNamespace

    cat = np.concatenate
    pf = sols[0].patch
    patch = type(pf)(**{f: cat([getattr(s.patch, f) for s in sols]) for f in
                        ("x", "y", "dx", "dy", "inside", "pressure", "a", "b", "N")})
    return SimpleNamespace(patch=patch, qx=cat([s.qx for s in sols]), qy=cat([s.qy for s in sols]))


_FIELDS = ("valid", "normal_force", "a", "b", "creepages", "radius", "s_wheel", "angle", "s_rail")


def _numerical(model, smp, sel, idx, nx, ny):
    """The numerical patches (:func:`railwear.contact.numerical_patches`) of the selected
    contacts ``smp[...][sel]`` (``idx`` their (trajectory, sample, wheel, slot)): the gap of
    the model's wheel and rail profiles at each contact point pair, each window stopped at
    the largest gap toward the neighbouring loaded contacts of the same wheel."""
    geo = model.geometry
    wheel, rail = getattr(geo, "wheel", None), getattr(geo, "rail", None)
    if wheel is None or rail is None or not hasattr(wheel, "surface_at") or not hasattr(rail, "surface_at"):
        raise ParameterError("normal='numerical' needs the profiles: a WheelsetModel of a WheelRailGeometry "
                             "(model.geometry.wheel and .rail)")
    if smp.get("s_rail") is None:
        raise ParameterError("normal='numerical' needs the contacts' s_rail in the samples")
    p = model.params
    s_all = np.where(sel, smp["s_wheel"], np.nan)[idx[:, 0], idx[:, 1], idx[:, 2]]     # (np, K)
    s_c = smp["s_wheel"][sel]
    d = s_all - s_c[:, None]
    d[np.arange(d.shape[0]), idx[:, 3]] = np.nan                                       # the contact itself
    with np.errstate(invalid="ignore"):
        hi = np.nanmin(np.where(d > 0, d, np.nan), axis=1, initial=np.inf)
        lo = np.nanmax(np.where(d < 0, d, np.nan), axis=1, initial=-np.inf)
    res = numerical_patches(wheel, rail, s_c, smp["s_rail"][sel], smp["angle"][sel], smp["radius"][sel],
                            smp["normal_force"][sel], smp["a"][sel], smp["b"][sel], nx=int(nx), ny=int(ny),
                            mirror=idx[:, 2] == 0, neighbour_lo=lo, neighbour_hi=hi, G=p.G, nu=p.nu,
                            tol=NORMAL_TOL, device=model.device)
    return res.patch


def _patch_power(model: WheelsetModel, V, smp, rows, n_rows, s_grid, *, tangential, nx, ny, bound="elliptic",
                 law=None, fused=None, normal="hertz", sides=False):
    """Sum over samples of the wheel-surface power density on ``s_grid`` [W/m^2 x samples],
    averaged over the two wheels, per output row; with a wear ``law`` also the sum of the
    cell-wise wear depth rate of the wheel surface [m/s x samples].

    ``sides``: keep the wheels apart instead: output row ``2 r + w`` holds the sums of wheel
    w (0 left, 1 right) of row r (2 ``n_rows`` rows), each wheel on its own profile (a left
    wheel of its own, ``model.geometry.wheels[0]``, with the point count of ``s_grid``, has its
    contacts moved to ``s_grid`` point for point).

    ``smp`` holds the contact fields (:data:`_FIELDS`) of n trajectories at n_t samples
    ((n, n_t, 2, K[, 3])); ``rows`` (n, n_t) the output row of each sample; ``V`` [m/s] one
    rolling speed or one per trajectory (n,). All patches
    are built and solved together (in calls of at most ``_CELLS_PER_CALL`` cells) and
    accumulated in one launch. ``law`` (a :class:`railwear.wear.WearLaw`) is applied cell
    by cell on the solved patches (:func:`railwear.wear.strip_wear_rate`), its strip
    integral mapped onto the profile and divided by the rolling circumference like the
    power. FASTSIM patches take the fused kernel where ``fused`` (default :data:`FUSED`).
    ``tangential`` ("fastsim" or "exact") solves the patches; ``normal="numerical"`` builds
    them by the numerical normal problem on the profiles' gap (:func:`_numerical`).
    Returns (sums (n_rows, n_q, n_s) with n_q = 1 (power) or 2 (power, wear rate),
    n_patches, timings [s])."""
    p = model.params
    device = model.device
    t0 = time.perf_counter()
    sel = smp["valid"] & (smp["normal_force"] > 0)
    idx = np.argwhere(sel)                            # (np, 4): trajectory, sample, wheel, slot
    n_s = s_grid.size
    n_q = 1 if law is None else 2
    if idx.size == 0:
        return np.zeros((n_rows, n_q, n_s)), 0, {}
    if np.ndim(V):                                    # one speed per trajectory: one per patch
        V = np.asarray(V, dtype=float)[idx[:, 0]]
    a, b, N, cr = smp["a"][sel], smp["b"][sel], smp["normal_force"][sel], smp["creepages"][sel]
    t1 = time.perf_counter()
    n_p = idx.shape[0]
    left = idx[:, 2] == 0
    w = 1.0 / (2.0 * np.pi * smp["radius"][sel])       # per unit wheel area / per revolution
    r = rows[idx[:, 0], idx[:, 1]]
    s_c, ang = smp["s_wheel"][sel], smp["angle"][sel]
    half = 0.5                                        # the mean over the two wheels
    if sides:
        r, n_rows, half = 2 * r + idx[:, 2], 2 * n_rows, 1.0
        s_c = np.where(left, _left_to_grid(model, s_c, s_grid), s_c)
    if tangential not in ("fastsim", "exact"):
        raise ParameterError(f"tangential must be 'fastsim' or 'exact', got {tangential!r}")
    if normal not in ("hertz", "numerical"):
        raise ParameterError(f"normal must be 'hertz' or 'numerical', got {normal!r}")
    if normal == "numerical":
        tn = time.perf_counter()
        npatch = _numerical(model, smp, sel, idx, nx, ny)
        t_numerical = time.perf_counter() - tn
    if normal == "hertz" and tangential == "fastsim" and (FUSED if fused is None else fused):
        # patch lateral axis is track +y; the wheel profile's y runs along +y on the
        # right wheel and along -y on the left wheel (mirror image)
        t2 = time.perf_counter()
        acc = fastsim_on_profile(a, b, N, cr, s_c, s_grid, mu=p.mu, G=p.G, nu=p.nu, V=V, nx=int(nx), ny=int(ny),
                                 weights=w, mirror=left, rows=r, n_rows=n_rows, bound=bound, law=law,
                                 device=device)
        t3 = time.perf_counter()
        return half * acc.transpose(1, 0, 2), int(n_p), {"patch_build": t2 - t0, "patch_solve": t3 - t2,
                                                         "accumulate": 0.0}
    per = max(1, _CELLS_PER_CALL // (int(nx) * int(ny)))
    ys, Ps = np.empty((n_p, int(ny))), np.empty((n_p, int(ny)))
    Ws = np.empty((n_p, int(ny))) if law is not None else None
    t_build = t_solve = 0.0
    starts = range(0, n_p, per)
    if normal == "hertz" and tangential == "exact" and EXACT_WARM:
        t_build, t_solve = _exact_waves(a, b, N, cr, V, idx, sel.shape, p, int(nx), int(ny), device, law, per,
                                        ys, Ps, Ws)
        starts = ()
    for i0 in starts:
        i1 = min(n_p, i0 + per)
        Vi = V if np.ndim(V) == 0 else V[i0:i1]
        tb = time.perf_counter()
        ts = time.perf_counter()
        if normal == "numerical":
            patch = npatch[i0:i1]
            if tangential == "fastsim":
                sol = fastsim(patch, cr[i0:i1], mu=p.mu, G=p.G, nu=p.nu, V=Vi, bound="pressure", flexibility="strip",
                              device=device)
            else:
                # a contact split from its neighbour at the largest gap between them touches that
                # side of its grid by construction (numerical_patches checked the other edges)
                with warnings.catch_warnings():
                    warnings.filterwarnings("ignore", "solve_exact: the contact reaches the edge", ContactWarning)
                    sol = solve_exact(patch, cr[i0:i1], mu=p.mu, G=p.G, nu=p.nu, V=Vi, normal="patch",
                                      device=device)
        elif tangential == "fastsim":
            patch = _fastsim_patches(a[i0:i1], b[i0:i1], N[i0:i1], int(nx), int(ny))
            ts = time.perf_counter()
            run = fastsim_forces if law is None else fastsim
            sol = run(patch, cr[i0:i1], mu=p.mu, G=p.G, nu=p.nu, V=Vi, bound=bound, device=device)
        else:
            patch = hertz_patch(a[i0:i1], b[i0:i1], N[i0:i1], nx=nx, ny=ny)
            ts = time.perf_counter()
            sol = solve_exact(patch, cr[i0:i1], mu=p.mu, G=p.G, nu=p.nu, V=Vi, device=device)
        ys[i0:i1], Ps[i0:i1] = strip_power(sol)       # [m], [W/m]
        if law is not None:
            Ws[i0:i1] = strip_wear_rate(sol, law)[1]  # [m^2/s]
        t_build += ts - tb
        t_solve += time.perf_counter() - ts
    t2 = time.perf_counter()
    if normal == "numerical":
        t_build += t_numerical
    # patch lateral axis is track +y; the wheel profile's y runs along +y on the
    # right wheel and along -y on the left wheel (mirror image)
    ys = np.where(left[:, None], -ys[:, ::-1], ys)
    Ps = np.where(left[:, None], Ps[:, ::-1], Ps)
    if law is not None:                                # one launch: the wear rates in rows n_rows..
        Ws = np.where(left[:, None], Ws[:, ::-1], Ws)
        ys, Ps, w, s_c, ang = (np.concatenate([v, v]) for v in (ys, Ps, w, s_c, ang))
        Ps[n_p:] = Ws
        r = np.concatenate([r, r + n_rows])
    acc = accumulate_on_profile(ys, Ps, s_c, ang, s_grid, weights=w, rows=r, n_rows=n_q * n_rows, device=device)
    acc = np.asarray(acc, float).reshape(n_q, n_rows, n_s).transpose(1, 0, 2)
    t3 = time.perf_counter()
    return half * acc, int(n_p), {"patch_build": t_build + (t1 - t0), "patch_solve": t_solve, "accumulate": t3 - t2}


def _left_to_grid(model, s_c, s_grid):
    """Arc lengths ``s_c`` [m] on the left wheel's own profile moved to ``s_grid`` point for point
    (unchanged when the left wheel is the right one)."""
    wheels = getattr(model.geometry, "wheels", None)
    if wheels is None or wheels[0] is wheels[1]:
        return s_c
    s_left = np.asarray(wheels[0].s, float)
    if s_left.size != s_grid.size:
        raise ParameterError(f"the left wheel profile has {s_left.size} points and the grid {s_grid.size}: "
                             "wheels that wear on their own grids must share the point count")
    return np.interp(s_c, s_left, s_grid)


def _stepper(model, engine, V, sim_kw, curve=None, track=None):
    """(transient(Q, t) -> Q, chunk(Q, t_eval, members=None) -> (samples dict, final Q)) of the
    engine; samples (n, n_t, ...) hold the states and :data:`_FIELDS`.

    ``model``: a :class:`~railwear.wheelset.WheelsetModel` (states (n, 4), contact fields
    (n, n_t, 2, K[, 3])) or a :class:`~railwear.wheelset.BogieModel` (states (n, 12), contact
    fields with the wheelset axis after the sample axis, (n, n_t, 2, 2, K[, 3]): leading then
    trailing wheelset, each with its left and right wheel).

    ``V`` [m/s]: one speed, or one per member (K,). ``curve`` and ``track``: one
    :class:`~railwear.wheelset.Curve` / :class:`~railwear.track.TrackInput` (or None) for every
    member, or a sequence of one per member (K, the members of the first call); ``members`` are
    the indices of the rows of ``Q`` among them (default: all, in order).
    Each call restarts the time at 0 and continues the track where the last one stopped:
    the wheelset (the bogie's centre) is at x = V (t_done + t) on the track, t_done the time run
    by the earlier calls (the transient, then every chunk), so the irregularity is continuous
    across chunks."""
    from ..track import TrackInput
    from ..wheelset import BogieModel, Curve, bogie_batch_engine

    clock = {"t": 0.0, "K": None}
    bogie = isinstance(model, BogieModel)
    V_all = V if np.ndim(V) == 0 else np.asarray(V, dtype=float)

    def pick(arg, members, n, single):
        if arg is None or isinstance(arg, single) or isinstance(arg, (str, bytes)):
            return arg                     # (the engine names a bad argument)
        try:
            seq = list(arg)
        except TypeError:
            return arg
        if clock["K"] is None:
            clock["K"] = n if members is None else int(np.max(members)) + 1
        if len(seq) != clock["K"]:
            name = "curve" if single is Curve else "track"
            raise ParameterError(f"{name} holds {len(seq)} entries but the run has {clock['K']} members: give "
                                 f"one {name} for all or one per member")
        idx = range(n) if members is None else members
        return [seq[int(i)] for i in idx]

    def args(Q, members):
        """(curves, tracks, speeds, x0) of the rows of Q."""
        if np.ndim(V_all) == 0:
            v = V_all
        else:
            if clock["K"] is None:
                clock["K"] = V_all.size
            if len(Q) > V_all.size or (members is None and len(Q) != V_all.size):
                raise ParameterError(f"V holds {V_all.size} speeds but the run has {len(Q)} members: give one "
                                     "speed for all or one per member")
            v = V_all if members is None else V_all[np.asarray(members, dtype=int)]
        return pick(curve, members, len(Q), Curve), pick(track, members, len(Q), TrackInput), v, v * clock["t"]

    def fields_of(r, stack=None):
        """The contact fields of a result: the engine's (n, [2,] n_t, ...) with the bogie's wheelset
        axis moved behind the sample axis."""
        get = (lambda f: getattr(r, f)) if stack is None else (lambda f: np.stack([getattr(x, f) for x in stack]))
        return {f: np.moveaxis(get(f), 1, 2) if bogie else get(f) for f in _FIELDS}

    if engine == "batch":
        kw = dict(sim_kw)
        method = kw.pop("method", "dopri5")
        if method != "dopri5":
            raise ParameterError(f"sim_kw method {method!r} is a SciPy method: engine='batch' runs the kernel "
                                 "Dormand-Prince pair (pass engine='scipy' for it)")
        unknown = sorted(set(kw) - {"rtol", "atol", "max_step", "first_step", "max_steps"})
        if unknown:
            raise ParameterError(f"sim_kw has keys {unknown} that engine='batch' does not take "
                                 "(rtol, atol, max_step, first_step, max_steps)")
        eng = bogie_batch_engine(model) if bogie else batch_engine(model)

        def transient(Q, t, members=None):
            c, tr, v, x0 = args(Q, members)
            r = eng.run(v, (0.0, t), Q, t_eval=np.array([t]), contacts=False, curve=c, track=tr, x0=x0, **kw)
            clock["t"] += t
            return r.states[:, -1].copy()

        def chunk(Q, t_eval, members=None):
            c, tr, v, x0 = args(Q, members)
            r = eng.run(v, (0.0, float(t_eval[-1])), Q, t_eval=t_eval, curve=c, track=tr, x0=x0, **kw)
            clock["t"] += float(t_eval[-1])
            smp = fields_of(r)
            smp["states"] = r.states
            return smp, r.states[:, -1].copy()
        return transient, chunk

    def each(x, n):
        return x if isinstance(x, (list, np.ndarray)) else [x] * n

    def sim(q, T, ci, ti, V, x0, t_eval=None):
        if bogie:                          # the scalar bogie: its SciPy path (LSODA by default)
            return model.simulate(V, (0.0, T), q, t_eval=t_eval, curve=ci, track=ti, x0=x0, **sim_kw)
        return model.simulate(V, (0.0, T), q, t_eval=t_eval, curve=ci, track=ti, x0=x0, **sim_kw)

    def transient(Q, t, members=None):
        c, tr, v, x0 = args(Q, members)
        out = np.array([sim(q, t, ci, ti, vi, xi).final_state
                        for q, ci, ti, vi, xi in zip(Q, each(c, len(Q)), each(tr, len(Q)), each(v, len(Q)),
                                                     each(x0, len(Q)))])
        clock["t"] += t
        return out

    def chunk(Q, t_eval, members=None):
        c, tr, v, x0 = args(Q, members)
        rs = [sim(q, float(t_eval[-1]), ci, ti, vi, xi, t_eval)
              for q, ci, ti, vi, xi in zip(Q, each(c, len(Q)), each(tr, len(Q)), each(v, len(Q)), each(x0, len(Q)))]
        clock["t"] += float(t_eval[-1])
        smp = fields_of(None, rs)
        smp["states"] = np.stack([r.states for r in rs])
        return smp, np.array([r.final_state for r in rs])
    return transient, chunk

"""The time-mean wear power of several running conditions in one batched run.

:func:`mean_wear_powers` gives, for each of a set of cases (a speed, a steady curve, an
irregular track), the :class:`~railwear.wear.WearPower` that :func:`railwear.wear.mean_wear_power`
gives for it alone, but runs the members of all cases together: each chunk is one call of
the batched engine for every member still running (each with its own speed, curve, track
and initial state), all their samples one batch of patches (each patch solved at its
member's rolling speed), and every member keeps its own running mean and stops at its own
convergence. The cases share the model, hence one friction coefficient (the dynamics'
creep law and the patches read ``model.params.mu``): cases of other friction run as
separate calls, one model each.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import ParameterError
from ..wheelset import BogieModel, WheelsetModel, check_speed
from .mean import WearPower, _case_result, _run, _setup

__all__ = ["mean_wear_powers"]

_CASE_KEYS = ("V", "curve", "track")


def _check_cases(cases) -> list[dict]:
    if isinstance(cases, (str, bytes, Mapping)):
        raise ParameterError(f"cases must be a sequence of mappings {{'V', 'curve', 'track'}}, got {cases!r}")
    try:
        cases = list(cases)
    except TypeError:
        raise ParameterError(f"cases must be a sequence of mappings {{'V', 'curve', 'track'}}, got {cases!r}") \
            from None
    if not cases:
        raise ParameterError("cases must hold at least one case")
    out = []
    for i, c in enumerate(cases):
        if not isinstance(c, Mapping) or "V" not in c:
            raise ParameterError(f"cases[{i}] must be a mapping with the speed 'V' [m/s] (and 'curve', 'track'), "
                                 f"got {c!r}")
        bad = sorted(set(c) - set(_CASE_KEYS))
        if bad:
            raise ParameterError(f"cases[{i}] has keys {bad}: a case takes {list(_CASE_KEYS)}")
        out.append({"V": check_speed(c["V"]), "curve": c.get("curve"), "track": c.get("track")})
    return out


def mean_wear_powers(model: WheelsetModel | BogieModel, cases, *, averaging=None, initial_state=None, tol=None,
                     normal=None, tangential=None, solver=None, nx=None, ny=None, t_transient=None, t_chunk=None,
                     dt_sample=None, t_max=None, engine=None, ensemble=None, seed=None, n_stable=3, min_chunks=4,
                     raise_on_failure=True, sim_kw=None, wear_law=None, wheels="mean") -> list[WearPower]:
    """Time-mean frictional power on the wheel profile of each case, all cases in one batched run.

    Each case's result means what ``mean_wear_power(model, V, curve=..., track=..., **options)``
    gives for it: the same members (the same initial states, an ensemble drawn once for
    all cases), the same chunks, the same convergence test per member. On the CPU with the
    engine "batch" and FASTSIM patches (the fused kernel) the numbers are the separate
    calls' bit for bit: every trajectory of the batched engine has its own step-size control,
    and the patches of a profile row are summed in the same order, up to the cores' split
    of batches of more than 200 000 strips (:func:`railwear.wear.fastsim_on_profile`), whose
    partial sums move the last bits. The exact solver takes the forcing term of its
    inexact Newton iteration over the whole batch, so its patches agree with the
    separate calls' within its tolerance (``solve_exact``'s ``tol``).

    Parameters
    ----------
    model : WheelsetModel or BogieModel
        One model for all cases (one friction coefficient, ``params.mu``).
    cases : sequence of mappings
        ``{"V": speed [m/s], "curve": Curve or None, "track": TrackInput or None}`` (curve and
        track optional): each case's running condition; a case's track must cover
        ``V (t_transient + t_max)`` [m].
    averaging, initial_state, tol, normal, tangential, solver, nx, ny, t_transient, t_chunk, dt_sample, t_max,
    engine, ensemble, seed, n_stable, min_chunks, raise_on_failure, sim_kw, wear_law, wheels
        As for :func:`railwear.wear.mean_wear_power`, common to all cases. With
        ``raise_on_failure`` the :class:`~railwear.errors.ConvergenceError` of the first
        unconverged case (in the order given) is raised after the run.

    Returns
    -------
    list of WearPower
        One per case, in order. ``info["timings"]`` [s] are those of the whole batched run
        (the same dict for every case) and ``info["batched_cases"]`` the number of cases run
        together; everything else is the case's own.
    """
    cases = _check_cases(cases)
    run = _setup(model, averaging, initial_state, ensemble, raise_on_failure, sim_kw, wear_law,
                 dict(tol=tol, normal=normal, tangential=tangential, solver=solver, nx=nx, ny=ny,
                      t_transient=t_transient, t_chunk=t_chunk, dt_sample=dt_sample, t_max=t_max, engine=engine,
                      seed=seed), sides=wheels == "each")
    n_c, K = len(cases), run.Q.shape[0]
    speeds = np.array([c["V"] for c in cases])
    Q = np.tile(run.Q, (n_c, 1))                                     # case-major: case c's members c K ..
    # one speed for all (the path of a single mean_wear_power call), else one per member
    V = float(speeds[0]) if np.all(speeds == speeds[0]) else np.repeat(speeds, K)
    curve = [c["curve"] for c in cases for _ in range(K)]
    track = [c["track"] for c in cases for _ in range(K)]
    curve = curve[0] if all(c is curve[0] for c in curve) else curve
    track = track[0] if all(t is track[0] for t in track) else track
    group = np.repeat(np.arange(n_c), K)
    members, hists, n_patch, timings = _run(run, V, Q, curve, track, n_stable, min_chunks, wear_law, group, n_c)
    out = []
    for c in range(n_c):
        sl = slice(c * K, (c + 1) * K)
        wp = _case_result(run, float(speeds[c]), members[sl], hists[c], n_patch[sl], timings)
        wp.info["batched_cases"] = n_c
        out.append(wp)
    return out

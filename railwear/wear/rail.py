"""Wear of the rail: the rail side of the wheelset's sampled contact patches.

A rail cross-section at track position x sees the wheel pass once per axle
passage, in the state the wheelset has when it is at x: over a run at speed V
the passages a rail sees are the time samples of the run. Under a strip of a
patch (lateral position y, strip power P [W/m], the frictional power density
integrated along the rolling direction) a rail point is in contact for the
patch's length at speed V, so the frictional energy per unit rail area of one
passage is

    e = P / V  [J/m^2],

while a wheel point sees the same strip once per revolution (energy P / V per
revolution, a mean power per unit wheel area P / (2 pi r)). Both bodies take
the same frictional energy per unit track length, the patch's power over V.
The strips are mapped onto the rail profile's own arc length through the
contact point's ``s_rail`` (``s = s_rail + y_patch``; the left rail is the
mirror image of the right one, as the left wheel is of the right wheel, so
its patch axis is mirrored) by the same conserving accumulation as the
wheel's (:func:`railwear.wear.accumulate_on_profile` / the fused FASTSIM kernel).

:func:`rail_wear_per_passage` runs the wheelset as :func:`railwear.wear.mean_wear_power`
does (the same engines, chunks, complete hunting cycles and convergence test, from
:mod:`railwear.wear.sampling`) and returns the mean energy and wear depth per axle
passage along the rail profile (:class:`RailWear`). Theory: docs/theory/rail_wear.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError, ParameterError
from ..wheelset import WheelsetModel, check_speed
from .averaging import ENGINE_RTOL, _averaging
from .chunks import _Member, run_chunks
from .ensemble import _check_ensemble
from .laws import EnergyLaw, WearLaw
from .mean import _initial_states
from .sampling import _patch_power, _stepper

__all__ = ["RailWear", "rail_wear_per_passage", "rail_passage_sums"]

#: Relative change below which a "fixed" average stops early (as :func:`railwear.wear.mean_wear_power`).
_FIXED_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class RailWear:
    """Mean frictional energy and wear depth per axle passage along the rail profile.

    Attributes
    ----------
    s : (n_r,) rail-profile arc length [m] (``model.geometry.rail.s``)
    energy : (n_r,) mean frictional energy per unit rail area of one wheel passage [J/m^2],
        the mean of the left and right rails
    depth : (n_r,) wear depth per axle passage [m] (the mean of the two rails): the energy
        law on ``energy``, or the law cell by cell on every solved patch (``cellwise``)
    rails : (2, n_r) ``energy`` of the left (0) and right (1) rail [J/m^2]
    rails_depth : (2, n_r) ``depth`` of the left and right rail [m]
    energy_per_length : (2,) frictional energy per passage and unit track length on each rail
        [J/m], the integral of ``rails`` over the profile
    band : (2,) the rail arc lengths [m] covered by the sampled patches (smallest
        s_rail - b, largest s_rail + b over every loaded contact of either rail)
    law : WearLaw
    V : speed [m/s]
    converged : bool (every member)
    t_total : integrated time after the transient [s] (the longest member's)
    n_samples : samples (passages) averaged, all members
    history : (n_chunks,) relative L2 change of the running mean after each chunk [-]
    info : dict (``timings`` [s], ``n_patches``, ``cellwise``, ``n_chunks``, ``rel_change``,
        ``flange_fraction`` [-], ``max_contact_angle`` [rad], ``ensemble``)
    """

    s: np.ndarray
    energy: np.ndarray
    depth: np.ndarray
    rails: np.ndarray
    rails_depth: np.ndarray
    energy_per_length: np.ndarray
    band: np.ndarray
    law: WearLaw
    V: float
    converged: bool
    t_total: float
    n_samples: int
    history: np.ndarray
    info: dict = field(default_factory=dict)


def _rail_grid(model):
    rail = getattr(getattr(model, "geometry", None), "rail", None)
    if rail is None or not hasattr(rail, "s"):
        raise ParameterError("rail_wear_per_passage needs model.geometry.rail (a Profile with an arc-length grid s)")
    return np.asarray(rail.s, float)


def rail_passage_sums(model: WheelsetModel, V, smp, rows, n_rows, s_rail, *, tangential="fastsim", nx=16, ny=16,
                      bound="elliptic", law=None):
    """Sums over samples of the rail's frictional energy per passage [J/m^2 x samples] (and, with a
    cell-wise ``law``, of its wear depth per passage [m x samples]) on the rail grid ``s_rail``,
    each rail on its own.

    ``smp`` holds the contact fields of :mod:`railwear.wear.sampling` (``_FIELDS`` with
    ``s_rail``; (n, n_t, 2, K[, 3])), ``rows`` (n, n_t) the output row of each sample. The
    patches are built and solved by the wheel's patch chain (``_patch_power``: FASTSIM, fused or
    not, or the exact solver), given the rail's contact positions in place of the wheel's and a
    radius V / (2 pi) in place of the rolling radius, so that its per-revolution weight
    1 / (2 pi r) becomes the per-passage weight 1 / V; the left wheel's patches are mirrored there,
    as the left rail is the mirror image of the right one.

    Returns (sums (n_rows, n_q, 2 n_r): the left rail's grid then the right rail's, n_q = 1
    (energy) or 2 (energy, depth); patches; timings [s]).
    """
    if smp.get("s_rail") is None:
        raise ParameterError("the contact samples carry no s_rail (a wheelset engine without the rail's contact "
                             "position)")
    V = float(V)
    parts, n_p, tm = [], 0, {}
    wheel = np.arange(2)[None, None, :, None]
    for side in (0, 1):
        sub = dict(smp)
        sub["valid"] = np.asarray(smp["valid"], bool) & (wheel == side)
        sub["s_wheel"] = smp["s_rail"]
        sub["radius"] = np.full(np.shape(smp["radius"]), V / (2.0 * np.pi))
        acc, npt, t = _patch_power(model, V, sub, rows, n_rows, s_rail, tangential=tangential, nx=nx, ny=ny, bound=bound,
                                   law=law)
        parts.append(2.0 * acc)           # _patch_power halves the sum (its mean over two wheels)
        n_p += npt
        for k, v in t.items():
            tm[k] = tm.get(k, 0.0) + v
    return np.concatenate(parts, axis=-1), n_p, tm


def _band(smp):
    sel = np.asarray(smp["valid"], bool) & (np.asarray(smp["normal_force"]) > 0)
    if not np.any(sel):
        return np.inf, -np.inf
    s, b = np.asarray(smp["s_rail"])[sel], np.asarray(smp["b"])[sel]
    return float(np.min(s - b)), float(np.max(s + b))


def rail_wear_per_passage(model: WheelsetModel, V, *, averaging=None, law=None, cellwise=False, initial_state=None,
                          tol=None, tangential=None, solver=None, nx=None, ny=None, t_transient=None, t_chunk=None, dt_sample=None,
                          t_max=None, engine=None, ensemble=None, seed=None, n_stable=3, min_chunks=4,
                          raise_on_failure=True, sim_kw=None, curve=None, track=None) -> RailWear:
    """Mean frictional energy and wear depth per axle passage along the rail profile.

    Runs the wheelset as :func:`railwear.wear.mean_wear_power` does (transient, chunks
    sampled every ``dt_sample``, all patches of a chunk solved in one batch, the running
    mean over complete hunting cycles until it settles; the same options), maps each
    patch's strip power over V onto the rail profile's arc length through the contact's
    ``s_rail`` (the left rail mirrored) and averages over the samples: every sample is
    one passage over the rail cross-section at the wheelset's position.

    Parameters
    ----------
    model : WheelsetModel
        Its geometry must carry the rail profile (``model.geometry.rail.s``).
    V : float
        Speed [m/s].
    averaging : Averaging or str, optional
        As for :func:`railwear.wear.mean_wear_power`; the keywords ``initial_state``, ``tol``,
        ``tangential`` (``solver``: its deprecated name), ``nx``, ``ny``, ``t_transient``, ``t_chunk``, ``dt_sample``, ``t_max``,
        ``engine``, ``ensemble``, ``seed``, ``n_stable``, ``min_chunks``,
        ``raise_on_failure``, ``sim_kw``, ``curve`` and ``track`` too.
    law : WearLaw, optional
        The rail's wear law (default :class:`EnergyLaw`: depth = beta e / rho per passage).
        Other laws are applied cell by cell on the solved patches (a rail point spends
        dx / V in each cell: the depth per passage is the strip integral of the law's depth
        rate over V).
    cellwise : bool
        Apply the energy law cell by cell too (the same depth to round-off).

    Returns
    -------
    RailWear

    Raises
    ------
    ParameterError
        A bad option, a model without the rail profile, a law that is not a WearLaw.
    ConvergenceError
        "converge" mode without convergence within ``t_max`` (``raise_on_failure``).
    """
    V = check_speed(V)
    if law is None:
        law = EnergyLaw()
    if not isinstance(law, WearLaw):
        raise ParameterError(f"law must be a WearLaw (railwear.wear.make_law(...)), got {law!r}")
    cell = bool(cellwise) or not isinstance(law, EnergyLaw)
    s_rail = _rail_grid(model)
    n_r = s_rail.size
    one_state = initial_state if (initial_state is not None and np.ndim(initial_state) != 2) else None
    avg = _averaging(averaging, initial_state=one_state, tol=tol, tangential=tangential, solver=solver, nx=nx,
                     ny=ny, t_transient=t_transient, t_chunk=t_chunk, dt_sample=dt_sample, t_max=t_max,
                     engine=engine, seed=seed)
    if avg.normal != "hertz":
        raise ParameterError("rail_wear_per_passage solves Hertz patches (normal='hertz'); the numerical normal "
                             "problem is the wheel's (mean_wear_power)")
    if ensemble is not None:
        _check_ensemble(ensemble)
    elif initial_state is None:
        ensemble = avg.ensemble
    Q, is_ensemble = _initial_states(avg, initial_state, ensemble)
    tol_c = _FIXED_TOL if avg.averaging == "fixed" else avg.tol
    if avg.averaging == "fixed":
        raise_on_failure = False
    sim_kw = dict({"rtol": ENGINE_RTOL[avg.engine]} if sim_kw is None else sim_kw)
    transient, chunk = _stepper(model, avg.engine, V, sim_kw, curve=curve, track=track)
    K = Q.shape[0]
    timings = {"ode": 0.0, "patch_build": 0.0, "patch_solve": 0.0, "accumulate": 0.0}
    members = [_Member(2 * n_r, 2 if cell else 1) for _ in range(K)]
    n_patch, band = [0], [np.inf, -np.inf]

    def sums(smp, rows, active):
        lo, hi = _band(smp)
        band[:] = [min(band[0], lo), max(band[1], hi)]
        acc, npt, tm = rail_passage_sums(model, V, smp, rows, 2 * active.size, s_rail, tangential=avg.tangential,
                                         nx=avg.nx, ny=avg.ny, bound=avg.bound, law=law if cell else None)
        n_patch[0] += npt
        return acc.reshape(active.size, 2, *acc.shape[1:]), tm

    (hist,), _ = run_chunks(transient, chunk, Q, members, sums, t_transient=avg.t_transient, t_chunk=avg.t_chunk,
                            dt_sample=avg.dt_sample, t_max=avg.t_max, tol=tol_c, n_stable=n_stable,
                            min_chunks=min_chunks, timings=timings)
    n_patch = n_patch[0]
    converged = all(m.converged for m in members)
    if not converged and raise_on_failure:
        bad = [i for i, m in enumerate(members) if not m.converged]
        raise ConvergenceError(
            f"the rail's mean energy per passage (member {bad[0]} of {K}) did not converge to tol = {tol_c} within "
            f"t_max = {avg.t_max} s at V = {V} m/s (last relative changes "
            f"{np.round(members[bad[0]].hist[-3:], 4).tolist()}); raise t_max or tol")
    res = [m.result(avg.dt_sample) for m in members]
    E = np.mean([r[0] for r in res], axis=0).reshape(2, n_r)
    D = (np.mean([r[6] for r in res], axis=0).reshape(2, n_r) if cell
         else np.asarray(law.depth_rate(E), float))      # the energy law: beta / rho per joule
    widths = np.diff(np.concatenate([[s_rail[0]], 0.5 * (s_rail[1:] + s_rail[:-1]), [s_rail[-1]]]))
    info = {"timings": timings, "n_patches": n_patch, "cellwise": cell, "tangential": avg.tangential, "engine": avg.engine,
            "ensemble": K if is_ensemble else 0, "n_chunks": max(len(m.ys) for m in members),
            "rel_change": float(hist[-1]) if hist else float("nan"),
            "flange_fraction": float(np.mean([r[4] for r in res])),
            "max_contact_angle": max(m.max_angle for m in members), "y_mean": float(np.mean([r[5] for r in res]))}
    return RailWear(s=s_rail, energy=E.mean(axis=0), depth=D.mean(axis=0), rails=E, rails_depth=D,
                    energy_per_length=E @ widths, band=np.array(band, float), law=law, V=V,
                    converged=bool(converged), t_total=float(max(m.t_done for m in members)),
                    n_samples=int(sum(r[1] for r in res)), history=np.array(hist), info=info)

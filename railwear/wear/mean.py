"""Time-mean frictional power on the wheel profile over a run of the wheelset.

:func:`mean_wear_power` integrates the wheelset (:class:`railwear.wheelset.WheelsetModel`),
samples its contacts, solves every sampled patch (FASTSIM or the exact solver,
:mod:`railwear.contact`) and maps the strip power onto the wheel profile
(:mod:`railwear.wear.power`), until the running mean settles. Its settings are
an :class:`railwear.wear.Averaging` (:mod:`railwear.wear.averaging`).

One trajectory (the default) or an ensemble of trajectories from initial
states drawn from :data:`ENSEMBLE_REGION` (``ensemble=K``): the ensemble is
integrated together by the batched engine (:class:`railwear.wheelset.BatchEngine`),
all members' samples of a chunk are solved as one batch of patches and
accumulated onto the profile per member in one launch, each member runs to its
own converged mean, and the result is their mean, with the spread and the
share of members on each attractor (:data:`ATTRACTORS`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError, ParameterError
from ..wheelset import N_BOGIE_STATE, BogieModel, WheelsetModel, check_bogie_state, check_speed, check_state
from .ensemble import ATTRACTORS, BOGIE_ENSEMBLE_REGION, ENSEMBLE_REGION, FLANGE_SHARE, _check_ensemble, \
    attractor_of, ensemble_states
from .averaging import _FIXED_TOL, ENGINE_RTOL, Averaging, _averaging
from .laws import WearLaw
from .chunks import _run_members
from .sampling import FLANGE_ANGLE

__all__ = ["WearPower", "mean_wear_power", "FLANGE_ANGLE", "MOTION_CODES", "ATTRACTORS",
           "ENSEMBLE_REGION", "BOGIE_ENSEMBLE_REGION", "FLANGE_SHARE", "WHEELS", "ensemble_states",
           "attractor_of"]

#: How the wheels of a run wear (``mean_wear_power(wheels=)``): "mean", one profile worn by both
#: wheels alike, the mean of the two (traffic in both directions); "each", every wheel its own
#: (``info["wheel_power"]``: left, right).
WHEELS = ("mean", "each")

#: Codes of :func:`railwear.wheelset.classify_motion`'s classes (``WearPower.info["motion_code"]``).
MOTION_CODES = {"steady": 0, "periodic": 1, "irregular": 2, "growing": 3}

@dataclass(frozen=True, eq=False)
class WearPower:
    """Time-mean frictional power on the wheel profile.

    Attributes
    ----------
    s : (n_s,) wheel-profile arc length [m] (``model.geometry.wheel.s``)
    power : (n_s,) mean frictional power per unit area of wheel surface
        [W/m^2]: the strip power [W/m] of every contact, mapped onto the
        profile, divided by the rolling circumference 2 pi r, averaged over
        time and over the left and right wheel (and over the members of an
        ensemble, each with equal weight)
    history : (n_chunks,) relative L2 change of the running mean after each chunk [-]
        (of an ensemble: the largest over the members that ran the chunk)
    converged : bool (of an ensemble: every member converged)
    t_total : integrated time after the transient [s] (of an ensemble: the longest member's)
    n_samples : number of contact-state samples used (all members)
    V : speed [m/s]
    info : dict (timings [s], number of patches, ...; see :func:`mean_wear_power`)
    members : (K, n_s) each member's mean power [W/m^2] (K = 1 for one trajectory)
    spread : (n_s,) standard deviation of the members' means [W/m^2] (zero for one trajectory)
    initial_states : (K, 4) the members' initial states (y [m], psi [rad], ydot [m/s], psidot [rad/s])
    attractor : (K,) each member's attractor code (index into :data:`ATTRACTORS`)
    shares : dict {attractor name: share of the members on it [-]} (sums to 1)
    phase : (K, n, 2) each member's last chunk in the phase plane: y [m], ydot [m/s]
        (NaN-padded where a member's last chunk was shorter)
    rate : (n_s,) or None
        With ``wear_law``: the time-mean wear depth rate of the wheel surface [m/s], the
        law applied cell by cell on every solved patch (:mod:`railwear.wear.cellwise`),
        integrated along the rolling direction, mapped onto the profile and divided
        by 2 pi r like the power, averaged as the power is
    """

    s: np.ndarray
    power: np.ndarray
    history: np.ndarray
    converged: bool
    t_total: float
    n_samples: int
    V: float
    info: dict = field(default_factory=dict)
    members: np.ndarray | None = None
    spread: np.ndarray | None = None
    initial_states: np.ndarray | None = None
    attractor: np.ndarray | None = None
    shares: dict = field(default_factory=dict)
    phase: np.ndarray | None = None
    rate: np.ndarray | None = None


def _vehicle_of(model):
    """(wheelset model, wheelsets, state size, ensemble region) of a WheelsetModel or a BogieModel
    (the bogie's wheelsets share its wheelset model: profiles, patch material, device)."""
    if isinstance(model, BogieModel):
        return model.wheelset, 2, N_BOGIE_STATE, BOGIE_ENSEMBLE_REGION
    if isinstance(model, WheelsetModel):
        return model, 1, 4, ENSEMBLE_REGION
    raise ParameterError(f"model must be a WheelsetModel or a BogieModel, got {type(model).__name__}")


def _initial_states(avg, initial_state, ensemble, n_state=4, region=ENSEMBLE_REGION, body_state=None):
    """The members' initial states (K, n_state) and whether they are an ensemble.

    For the bogie (``n_state`` 12) a state of 4 (y, psi, ydot, psidot) is that of each of its
    three bodies (leading, trailing wheelset, frame); ``body_state`` is a full (12,) state."""
    def whole(Q):                      # (K, 4) -> (K, n_state): the same state for every body
        return np.tile(Q, (1, n_state // 4)) if Q.shape[1] == 4 else Q

    if initial_state is not None and np.ndim(initial_state) == 2:
        try:
            Q = np.array(initial_state, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError(f"initial_state must be numbers (K, {n_state}), got {initial_state!r}") from None
        if Q.shape[1] not in (4, n_state) or Q.shape[0] < 1:
            shapes = "(4,) or (K, 4)" if n_state == 4 else f"(4,), ({n_state},), (K, 4) or (K, {n_state})"
            raise ParameterError(f"initial_state must have shape {shapes} (y, psi, ydot, psidot per body), "
                                 f"got {Q.shape}")
        if ensemble is not None and ensemble != Q.shape[0]:
            raise ParameterError(f"ensemble = {ensemble!r} but initial_state holds {Q.shape[0]} states: give "
                                 "one initial state per member (or leave ensemble out)")
        bad = np.flatnonzero(~np.all(np.isfinite(Q), axis=1))
        if bad.size:
            raise ParameterError(f"initial_state[{bad[0]}] must be finite, got {Q[bad[0]].tolist()}")
        return whole(Q), True
    if ensemble is not None:
        if initial_state is not None:
            raise ParameterError("initial_state (one state) and ensemble both given: an ensemble draws its "
                                 f"states from its region; pass initial_state of shape (K, {n_state}) instead")
        return ensemble_states(ensemble, avg.seed, region), True
    if body_state is not None:
        return body_state[None, :], False
    return whole(check_state(avg.initial_state)[None, :]), False


def mean_wear_power(model: WheelsetModel | BogieModel, V, *, averaging=None, initial_state=None, tol=None, normal=None,
                    tangential=None, solver=None,
                    nx=None, ny=None, t_transient=None, t_chunk=None, dt_sample=None, t_max=None,
                    engine=None, ensemble=None, seed=None, n_stable=3, min_chunks=4, raise_on_failure=True,
                    sim_kw=None, wear_law=None, curve=None, track=None, wheels="mean") -> WearPower:
    """Time-mean frictional power per unit area of wheel surface along the wheel profile.

    Integrates ``t_transient`` [s] from ``initial_state``, then chunks of
    ``t_chunk`` [s]; in each chunk the contact states are sampled every
    ``dt_sample`` [s], all patches of the chunk are built (Hertz) and solved
    in one batched call on ``model.device`` (FASTSIM, or the exact solver),
    the strip power is mapped onto the wheel profile's arc length and divided
    by 2 pi r.  The running mean is taken over complete hunting cycles
    (samples after a chunk's last upward crossing of y are carried into the
    next chunk).  Stops when the relative L2 change of the running mean (on
    the profile's own arc-length grid) stayed below ``tol`` over the last
    ``n_stable`` chunks (and at least ``min_chunks`` chunks ran).  The mean
    over the wheels is (left + right)/2, each wheel's contacts mapped onto the
    one profile through its own ``s_wheel`` (the left wheel's patch axis
    mirrored).

    An ensemble (``ensemble=K``, or ``initial_state`` of shape (K, 4)) runs K
    trajectories together: each chunk is one launch of the batched engine for
    all members still running, their samples one batch of patches, their
    strip power accumulated per member in one launch. Each member stops at its
    own converged mean (the test above, per member; a converged member does
    no more work); the result is the mean of the members' means, with their
    spread and the share of members on each attractor (:data:`ATTRACTORS`,
    by :func:`attractor_of`).

    A bogie (``model`` a :class:`railwear.wheelset.BogieModel`, engine "batch": the
    :class:`railwear.wheelset.BogieBatchEngine`) runs the same way: every sampled
    contact of both wheelsets is a patch, each wheelset's power is accumulated on its
    own (``info["wheelset_power"]``), and the power of the vehicle is the mean over its
    wheelsets, that is over its four wheels ((left + right)/2 of each wheelset, averaged
    over the leading and the trailing one): one wheel profile worn by every wheel of the
    bogie alike. The complete cycles, the motion class and the phase plane are those of the
    leading wheelset's lateral motion (state 0); a sample counts as flange contact when a
    wheel of either wheelset has one. Its states are (12,) (:class:`~railwear.wheelset.BogieModel`:
    leading wheelset, trailing wheelset, frame, each (y, psi, ydot, psidot)); a state of 4
    (``averaging.initial_state``, or ``initial_state`` (4,) / (K, 4)) is that of each of the
    three bodies, and an ensemble draws from :data:`BOGIE_ENSEMBLE_REGION`.

    Which to use: one trajectory (``ensemble=None``) where the wheelset has
    one attractor at this speed and profile (a single run from a state near
    it is then the time mean, and the cheapest); an ensemble where attractors
    may coexist (on S1002/UIC60 1:40 tread and flange hunting between about
    110 and 145 m/s on the new profile, and on profiles worn by tread
    hunting), so that the mean does not depend on one initial state and hence
    on round-off (the CPU and a GPU can pick different limit cycles from one
    state), and where the shares themselves are wanted.

    Parameters
    ----------
    model : WheelsetModel or BogieModel
        Its (the bogie's wheelset model's) geometry must carry the wheel profile
        (``geometry.wheel.s``).
    V : float
        Speed [m/s].
    averaging : Averaging or str, optional
        The averaging settings (:class:`Averaging`; default ``Averaging()``),
        or only its mode ``"converge"`` / ``"fixed"``.
    initial_state : (4,) or (K, 4), optional
        One initial state, replacing ``averaging.initial_state``, or the K
        members' initial states of an ensemble (y [m], psi [rad], ydot [m/s],
        psidot [rad/s]). For a bogie also (12,) or (K, 12) (all three bodies).
    tol, normal, tangential, nx, ny, t_transient, t_chunk, dt_sample, t_max, engine, ensemble, seed : optional
        Replace the field of the same name of ``averaging`` (see :class:`Averaging`
        for their units and defaults; ``solver=`` is the deprecated name of ``tangential``). ``ensemble=K`` draws K initial states
        from :data:`ENSEMBLE_REGION` by :func:`ensemble_states` (``seed``).
    n_stable, min_chunks : int
        Convergence test: the last ``n_stable`` changes below ``tol``, at least
        ``min_chunks`` chunks.
    raise_on_failure : bool
        In "converge" mode, raise :class:`ConvergenceError` when ``t_max`` [s]
        of integration is reached first (by any member; else return the
        unconverged mean with ``converged=False``). "fixed" mode never raises.
    sim_kw : dict, optional
        Passed to :meth:`WheelsetModel.simulate` / ``BogieModel.simulate`` (engine "scipy") or
        :meth:`railwear.wheelset.BatchEngine.run` / ``BogieBatchEngine.run`` (engine "batch": ``rtol``,
        ``atol``, ``max_step``, ...). Default ``rtol=1e-5`` for "batch" and
        ``1e-3`` for "scipy" (measured on the default study's model at 170 m/s,
        against a 20 s mean at rtol 1e-8: the converged mean is 0.8 % off with
        "batch" at 1e-5, 2.7 % with "scipy" at 1e-3, which takes 25 times longer).
    wear_law : WearLaw, optional
        Also return the time-mean wear depth rate [m/s] of this law applied cell by
        cell on the solved patches (``WearPower.rate``; docs/theory/wear.md, "Wear cell
        by cell"). With FASTSIM the patches are then solved with their per-cell fields.
    curve, track : optional
        The steady curve (:class:`railwear.wheelset.Curve`) and the irregular track
        (:class:`railwear.track.TrackInput`) of the run: one for every member, or a sequence
        of one (or None) per member of an ensemble. The track is read from x = 0 at the
        start of the transient on, x = V t over the whole run (chunks included), so it must
        cover V (t_transient + t_max) [m] (docs/theory/track.md).
    wheels : {"mean", "each"}
        "mean" (default): ``power`` is the mean over the two wheels, the profile worn by
        traffic in both directions. "each": also each wheel's own mean, ``info["wheel_power"]``
        (2, n_s) [W/m^2] (row 0 the left wheel, on the left wheel's profile point for point,
        ``model.geometry.wheels[0]``; with ``wear_law`` also ``info["wheel_rate"]`` [m/s]);
        ``power`` is their mean and the convergence test runs on it.

    Returns
    -------
    WearPower
        Its ``info`` holds, besides timings: ``n_chunks``, ``rel_change`` (the
        relative L2 change of the running mean after the last chunk [-]),
        ``motion`` / ``motion_code`` (:func:`railwear.wheelset.classify_motion`
        of the lateral motion over the averaging window; :data:`MOTION_CODES`),
        ``amplitude`` (half its peak-to-peak range [m]), ``y_mean`` [m],
        ``flange_fraction`` (the fraction of samples with a loaded contact
        steeper than :data:`FLANGE_ANGLE`), ``max_contact_angle`` [rad],
        ``attractor`` / ``attractor_code``, ``engine``, ``ensemble`` (K; 0 for
        one trajectory), ``share_centred``, ``share_tread``, ``share_flange``
        [-], ``spread_l2`` (largest relative L2 distance of a member's mean
        from the mean [-]) and per member (K,): ``member_motion_code``,
        ``member_attractor_code``, ``member_amplitude``,
        ``member_flange_fraction``, ``member_converged``, ``member_t_total``,
        ``member_n_chunks``, ``member_rel_change`` and
        ``member_initial_state`` (K, 4) (a bogie's (K, 12)), ``vehicle``
        ("wheelset" or "bogie") and ``wheelset_power`` (n_ws, n_s) [W/m^2] (the
        mean power of each wheelset, its two wheels; row 0 the leading one; n_ws = 1
        for the wheelset), whose mean over the rows is ``power``. Of an ensemble, ``n_chunks`` and
        ``rel_change`` are the largest over the members, ``amplitude``,
        ``flange_fraction`` and ``y_mean`` the members' means, ``motion`` and
        ``attractor`` the commonest.

    ``averaging="fixed"`` is an approximation of the converged mean (see
    :class:`Averaging` for its measured error).
    """
    V = check_speed(V)
    if wheels not in WHEELS:
        raise ParameterError(f"wheels must be one of {list(WHEELS)}, got {wheels!r}")
    run = _setup(model, averaging, initial_state, ensemble, raise_on_failure, sim_kw, wear_law,
                 dict(tol=tol, normal=normal, tangential=tangential, solver=solver, nx=nx, ny=ny,
                      t_transient=t_transient, t_chunk=t_chunk, dt_sample=dt_sample, t_max=t_max, engine=engine,
                      seed=seed), sides=wheels == "each")
    members, hists, n_patch, timings = _run(run, V, run.Q, curve, track, n_stable, min_chunks, wear_law)
    return _case_result(run, V, members, hists[0], n_patch, timings)


@dataclass(frozen=True)
class _Run:
    """The checked settings of a run (:func:`_setup`)."""

    model: object
    ws_model: object
    n_ws: int
    avg: Averaging
    Q: np.ndarray
    is_ensemble: bool
    tol: float
    raise_on_failure: bool
    s_grid: np.ndarray
    sim_kw: dict
    sides: bool = False


def _setup(model, averaging, initial_state, ensemble, raise_on_failure, sim_kw, wear_law, given, sides=False) -> _Run:
    """The settings of :func:`mean_wear_power` (and of each case of :func:`mean_wear_powers`) checked:
    the averaging with ``given`` replacing its fields, the members' initial states, the profile grid."""
    one_state = initial_state if (initial_state is not None and np.ndim(initial_state) != 2) else None
    body_state = None
    if isinstance(model, BogieModel) and one_state is not None and np.size(one_state) == N_BOGIE_STATE:
        body_state, one_state = check_bogie_state(one_state), None     # the bogie's whole state (12,)
    avg = _averaging(averaging, initial_state=one_state, **given)
    ws_model, n_ws, n_state, region = _vehicle_of(model)
    if ensemble is not None:
        _check_ensemble(ensemble)
    elif initial_state is None:
        ensemble = avg.ensemble
    Q, is_ensemble = _initial_states(avg, initial_state, ensemble, n_state, region, body_state)
    tol = avg.tol
    if avg.averaging == "fixed":
        # a fixed averaging window: the run stops at t_max unless the mean no longer
        # changes at all, and an unconverged mean is the result
        tol, raise_on_failure = _FIXED_TOL, False
    wheel = getattr(ws_model.geometry, "wheel", None)
    if wheel is None or not hasattr(wheel, "s"):
        raise ParameterError("mean_wear_power needs model.geometry.wheel (a Profile with an arc-length grid s)")
    s_grid = np.asarray(wheel.s, float)
    sim_kw = dict({"rtol": ENGINE_RTOL[avg.engine]} if sim_kw is None else sim_kw)
    if wear_law is not None and not isinstance(wear_law, WearLaw):
        raise ParameterError(f"wear_law must be a WearLaw (railwear.wear.make_law(...)), got {wear_law!r}")
    return _Run(model, ws_model, n_ws, avg, Q, is_ensemble, tol, raise_on_failure, s_grid, sim_kw, bool(sides))


def _run(run, V, Q, curve, track, n_stable, min_chunks, wear_law, group=None, n_groups=1):
    """:func:`railwear.wear.chunks._run_members` with the settings of ``run``."""
    avg = run.avg
    return _run_members(run.model, run.ws_model, run.n_ws, V, Q, run.s_grid, engine=avg.engine, sim_kw=run.sim_kw,
                        curve=curve, track=track, t_transient=avg.t_transient, t_chunk=avg.t_chunk,
                        dt_sample=avg.dt_sample, t_max=avg.t_max, tol=run.tol, n_stable=n_stable,
                        min_chunks=min_chunks, tangential=avg.tangential, normal=avg.normal, nx=avg.nx, ny=avg.ny,
                        bound=avg.bound, law=wear_law, group=group, n_groups=n_groups, sides=run.sides)


def _case_result(run, V, members, hist, n_patch, timings, raise_on_failure=None) -> WearPower:
    """The :class:`WearPower` of the members of one speed (raises as :func:`mean_wear_power` does)."""
    avg, Q, K = run.avg, run.Q, len(members)
    converged = all(m.converged for m in members)
    if not converged and (run.raise_on_failure if raise_on_failure is None else raise_on_failure):
        bad = [i for i, m in enumerate(members) if not m.converged]
        last = members[bad[0]].hist[-3:]
        who = f"member {bad[0]} of {K} (initial state {Q[bad[0]].tolist()}) " if run.is_ensemble else ""
        raise ConvergenceError(
            f"mean wear power {who}did not converge to tol = {run.tol} within t_max = {avg.t_max} s at V = {V} m/s "
            f"(last relative changes {np.round(last, 4).tolist()}); raise t_max or tol")
    return _result(run.ws_model, V, run.s_grid, members, Q, run.is_ensemble, hist, converged, avg, avg.dt_sample,
                   timings, int(np.sum(n_patch)), avg.tangential, "bogie" if run.n_ws > 1 else "wheelset",
                   sides=run.sides)


def _result(model, V, s_grid, members, Q, is_ensemble, hist, converged, avg, dt_sample, timings, n_patch, solver,
            vehicle="wheelset", sides=False):
    K = len(members)
    res = [m.result(dt_sample) for m in members]
    P = np.array([r[0] for r in res])
    power = P.mean(axis=0) if K > 1 else P[0]
    nrm = np.linalg.norm(power)
    spread_l2 = float(np.max(np.linalg.norm(P - power, axis=1)) / nrm) if nrm > 0 else 0.0
    motion = [r[2] for r in res]
    amp = np.array([r[3] for r in res])
    ff = np.array([r[4] for r in res])
    att = np.array([ATTRACTORS.index(attractor_of(mo, f)) for mo, f in zip(motion, ff)])
    shares = {name: float(np.mean(att == c)) for c, name in enumerate(ATTRACTORS)}
    common = lambda v: max(set(v), key=lambda x: (v.count(x), -list(v).index(x)))  # noqa: E731
    mo = common(motion)
    at = ATTRACTORS[common(att.tolist())]
    n_ph = max(m.phase.shape[0] for m in members)
    phase = np.full((K, n_ph, 2), np.nan)
    for i, m in enumerate(members):
        phase[i, :m.phase.shape[0]] = m.phase
    t_tot = np.array([m.t_done for m in members])
    rel = np.array([m.hist[-1] if m.hist else np.nan for m in members])
    info = {"timings": timings, "n_patches": n_patch, "tangential": solver, "normal": avg.normal,
            "law": model.law_name,
            "engine": avg.engine, "ensemble": K if is_ensemble else 0, "seed": avg.seed,
            "n_chunks": max(len(m.ys) for m in members),
            "rel_change": float(np.nanmax(rel)) if np.any(np.isfinite(rel)) else float("nan"),
            "motion": mo, "motion_code": MOTION_CODES[mo], "amplitude": float(np.mean(amp)),
            "flange_fraction": float(np.mean(ff)), "max_contact_angle": max(m.max_angle for m in members),
            "y_mean": float(np.mean([r[5] for r in res])), "attractor": at, "attractor_code": ATTRACTORS.index(at),
            **{f"share_{k}": v for k, v in shares.items()}, "spread_l2": spread_l2,
            "member_motion_code": np.array([MOTION_CODES[m] for m in motion], float),
            "member_attractor_code": att.astype(float), "member_amplitude": amp, "member_flange_fraction": ff,
            "member_converged": np.array([float(m.converged) for m in members]), "member_t_total": t_tot,
            "member_n_chunks": np.array([len(m.ys) for m in members], float), "member_rel_change": rel,
            "member_initial_state": Q.copy(), "vehicle": vehicle,
            "wheelset_power": np.mean([r[7] for r in res], axis=0)}
    if sides:   # the slots are (wheelset, wheel): each wheel's own mean, the wheelsets' as the mean of their wheels
        n_ws = info["wheelset_power"].shape[0] // 2
        per = info["wheelset_power"].reshape(n_ws, 2, -1)
        info["wheel_power"] = per.mean(axis=0)
        info["wheelset_power"] = per.mean(axis=1)
        if res[0][8] is not None:
            info["wheel_rate"] = np.mean([r[8] for r in res], axis=0).reshape(n_ws, 2, -1).mean(axis=0)
    return WearPower(s=s_grid, power=power, history=np.array(hist), converged=bool(converged),
                     t_total=float(t_tot.max()), n_samples=int(sum(r[1] for r in res)), V=V, info=info,
                     members=P, spread=P.std(axis=0), initial_states=Q.copy(), attractor=att, shares=shares,
                     phase=phase, rate=None if res[0][6] is None else np.mean([r[6] for r in res], axis=0))

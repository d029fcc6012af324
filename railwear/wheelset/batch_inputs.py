"""The inputs of a batched run, checked: speeds and states, step options, curves and tracks
(:class:`railwear.wheelset.BatchEngine` and :class:`railwear.wheelset.BogieBatchEngine`)."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..track import TrackInput
from .irregular import check_tracks
from .params import GRAVITY, SPEED_RANGE, Curve, check_curve, check_time_span

__all__ = ["check_batch", "check_step_options", "starting_steps", "check_curves", "with_tracks", "check_inputs"]


def check_batch(V, initial_state, *, n_state=4, names="y, psi, ydot, psidot"):
    """(V (n,), states (n, n_state)) from a speed () or (n,) [m/s] and states (n_state,) or
    (n, n_state) (``names``: what the components are, for the messages; the bogie's 12).

    A single speed or state is repeated over the batch. Raises
    :class:`ParameterError` naming the argument for a wrong shape, mismatched
    batch sizes, a non-finite state or a non-positive speed."""
    try:
        q = np.array(initial_state, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"initial_state must be numbers (n, {n_state}), got {initial_state!r}") from None
    try:
        v = np.array(V, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"V must be a speed [m/s] or an array (n,) of speeds, got {V!r}") from None
    if q.ndim not in (1, 2) or q.shape[-1] != n_state:
        raise ParameterError(f"initial_state must have shape ({n_state},) or (n, {n_state}) ({names}), got {q.shape}")
    if v.ndim > 1:
        raise ParameterError(f"V must have shape () or (n,), got {v.shape}")
    q = np.atleast_2d(q)
    v = np.atleast_1d(v)
    n = max(q.shape[0], v.size)
    if q.shape[0] not in (1, n) or v.size not in (1, n) or n == 0:
        raise ParameterError(f"V has {v.size} speeds but initial_state has {q.shape[0]} states: "
                             "give one speed or one per state")
    bad = np.flatnonzero(~np.all(np.isfinite(q), axis=1))
    if bad.size:
        raise ParameterError(f"initial_state[{bad[0]}] must be finite, got {q[bad[0]].tolist()}")
    bad = np.flatnonzero(~(np.isfinite(v) & (v > 0)))
    if bad.size:
        raise ParameterError(f"V[{bad[0]}] must be > 0 m/s, got {v[bad[0]]!r}")
    lo, hi = SPEED_RANGE  # the scalar path's range (check_speed)
    bad = np.flatnonzero((v < lo) | (v > hi))
    if bad.size:
        raise ParameterError(f"V[{bad[0]}] = {float(v[bad[0]])!r} m/s must lie in [{lo:g}, {hi:g}] m/s (a slower wheelset "
                             "makes the equations of motion too stiff to integrate; a faster one is beyond any railway)")
    return (np.ascontiguousarray(np.broadcast_to(v, (n,))),
            np.ascontiguousarray(np.broadcast_to(q, (n, n_state))))


def check_step_options(t0, t1, t_eval, rtol, atol, atol_default, max_step, chunk):
    """(t_eval, atol (n_state,)) of a batched run after checking its step options: ``max_step`` and
    ``chunk`` [s] > 0, ``rtol`` in (0, 1), ``atol`` > 0 (None: ``atol_default`` (n_state,) times
    rtol/1e-4), ``t_eval`` (None: every 1e-3 s over [t0, t1]) not empty. Raises
    :class:`ParameterError` naming the argument."""
    if max_step is None or not (np.isfinite(max_step) and max_step > 0):
        raise ParameterError(f"max_step must be > 0 s, got {max_step!r}")
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ParameterError(f"rtol must lie in (0, 1), got {rtol!r}")
    n_state = len(atol_default)
    if atol is None:
        atol = np.asarray(atol_default, float) * (rtol / 1e-4)
    atol = np.broadcast_to(np.asarray(atol, float), (n_state,)).copy()
    if not np.all(np.isfinite(atol) & (atol > 0)):
        raise ParameterError(f"atol must be > 0 (a number or {n_state} numbers), got {atol!r}")
    if t_eval is None:
        t_eval = check_time_span((t0, t1), None, 1e-3)[2]
    if t_eval.size == 0:
        raise ParameterError("t_eval must hold at least one time [s]")
    if chunk is not None and not (np.isfinite(chunk) and chunk > 0):
        raise ParameterError(f"chunk must be > 0 s, got {chunk!r}")
    return t_eval, atol


def starting_steps(q0, f0, atol, rtol, first_step, max_step) -> np.ndarray:
    """First step [s] of each trajectory (n,): Hairer's starting-step estimate from the states
    ``q0`` (n, n_state) and their derivatives ``f0`` (the first n_state columns), or
    ``first_step``; at most ``max_step``."""
    m = q0.shape[1]
    sc = atol + rtol * np.abs(q0)
    d0 = np.sqrt(np.mean((q0 / sc) ** 2, axis=1))
    d1 = np.sqrt(np.mean((f0[:, :m] / sc) ** 2, axis=1))
    h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.maximum(d1, 1e-300))
    if first_step is not None:
        h0 = np.full(q0.shape[0], float(first_step))
    return np.minimum(h0, max_step)


def check_curves(curve, V, q):
    """(V (n,), states (n, 4), cv) with the curves of a batch: ``curve`` None (tangent track), one
    :class:`Curve` for every trajectory, or a sequence of n Curves (or None); a single speed and
    state are repeated over a sequence of curves. ``cv`` is None when every trajectory runs on
    tangent track, else the rows (kappa [1/m], cos(theta), side g sin(theta) [m/s^2]) (n, 3)
    of the kernels. Raises :class:`ParameterError` for anything else or a mismatched length."""
    if curve is None or isinstance(curve, Curve):
        cs = [check_curve(curve)]
    else:
        try:
            cs = [check_curve(c) for c in curve]
        except TypeError:
            raise ParameterError(f"curve must be a Curve, None or a sequence of them, got {curve!r}") from None
        if len(cs) == 0:
            raise ParameterError("curve must hold at least one Curve (or None)")
    n = V.size
    if len(cs) not in (1, n):
        if n != 1:
            raise ParameterError(f"curve has {len(cs)} curves but the batch has {n} trajectories: give one "
                                 "curve or one per trajectory")
        n = len(cs)
        V, q = np.repeat(V, n), np.repeat(q, n, axis=0)
    if all(c is None for c in cs):
        return V, q, None
    rows = np.array([(0.0, 1.0, 0.0) if c is None else
                     (c.curvature, np.cos(c.cant_angle), c.side * GRAVITY * np.sin(c.cant_angle)) for c in cs])
    return V, q, np.ascontiguousarray(np.broadcast_to(rows, (n, 3)))


def with_tracks(track, V, q, cv):
    """(V, q, cv, tracks, index) with the tracks of a batch (:func:`check_tracks`); a single
    speed and state (and curve) are repeated over a sequence of tracks."""
    n = V.size
    if n == 1 and not (track is None or isinstance(track, TrackInput)):
        try:
            m = len(track)
        except TypeError:
            raise ParameterError(f"track must be a TrackInput, None or a sequence of them, got {track!r}") from None
        if m > 1:
            V, q = np.repeat(V, m), np.repeat(q, m, axis=0)
            cv = None if cv is None else np.repeat(cv, m, axis=0)
    tracks, index = check_tracks(track, V.size)
    return V, q, cv, tracks, index


def check_inputs(V, states, curve=None, track=None, *, n_state=4, names="y, psi, ydot, psidot"):
    """(V (n,), states (n, n_state), cv, tracks, index) of a batch: its speeds and states
    (:func:`check_batch`), then its curves (:func:`check_curves`), then its tracks
    (:func:`with_tracks`), each repeating a single speed and state over the others' batch."""
    V, q = check_batch(V, states, n_state=n_state, names=names)
    V, q, cv = check_curves(curve, V, q)
    return with_tracks(track, V, q, cv)

"""Batched bogie dynamics: n bogies integrated together in one Warp kernel launch.

:class:`BogieBatchEngine` uploads the bogie's wheelset data once (the
:class:`~railwear.wheelset.BatchEngine` of the suspension-free wheelset model
that :class:`~railwear.wheelset.BogieModel` evaluates: the same table,
creep law and kernels) and the bogie's suspension; the kernel
``bogie_dopri5_advance`` (the bogie section of ``railwear.kernels.dynamics``)
integrates every bogie with its own Dormand-Prince 5(4) step control, the
whole time loop in one launch, one thread per bogie. The contact state at the
output times is evaluated by the wheelset engine's contact kernel, two rows
(the two wheelsets) per bogie and output time.

``BogieModel.simulate`` routes here for a batch (``initial_state`` (n, 12),
``V`` (n,) or a sequence of curves) or for ``method="dopri5"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._warp import warp
from ..errors import ConvergenceError, ParameterError
from ..track import TrackInput
from .batch import STATUS, BatchArrays, BatchEngine
from .batch_inputs import check_batch, check_inputs, check_step_options, starting_steps
from .irregular import check_track_range, check_x0, track_state, track_table
from .params import N_BOGIE_STATE, STATE_ATOL, Curve, check_time_span, wheelset_positions
from .result import CONTACT_FIELDS, BogieSimulationResult

__all__ = ["BogieBatchEngine", "BogieBatchResult", "bogie_batch_engine", "is_bogie_batch",
           "simulate_bogie_batch", "check_bogie_batch"]


@dataclass(frozen=True, eq=False)
class BogieBatchResult(BatchArrays):
    """n bogie trajectories at common output times.

    Arrays carry a leading trajectory axis; ``result[i]`` is trajectory i as a
    :class:`~railwear.wheelset.BogieSimulationResult`.

    Attributes
    ----------
    V : (n,) forward speeds [m/s]
    t : (n_t,) output times [s], common to all trajectories
    states : (n, n_t, 12) bogie states (:class:`BogieSimulationResult`); NaN after a failure
    W_drive, W_diss : (n, n_t) the frame's work on both wheelsets and their dissipated creep
        energy since ``t_span[0]`` [J] (quadratures riding with the state)
    status : list of n messages ("finished" or why the trajectory stopped)
    t_stop : (n,) time each trajectory reached [s]
    nfev, n_steps, n_rejected : (n,) right-hand-side evaluations, accepted and rejected steps
    valid, creepages, normal_force, creep_force, s_wheel, y_wheel, angle, radius, a, b, s_rail :
        (n, 2, n_t, 2, K[, 3]) per wheelset (axis 1: 0 leading, 1 trailing), as
        :class:`~railwear.wheelset.BatchSimulationResult` (None with ``contacts=False``)
    roll, P_diss, P_drive : (n, 2, n_t)
    """

    @property
    def angle_of_attack(self):
        """(n, n_t) angle of attack of the leading wheelsets [rad]."""
        return self.states[..., 1].copy()

    def __getitem__(self, i) -> BogieSimulationResult:
        """Trajectory i as a BogieSimulationResult (needs ``contacts=True``)."""
        if self.valid is None:
            raise ParameterError("this batch was run with contacts=False: no per-trajectory result")
        i = int(i)
        return BogieSimulationResult(V=float(self.V[i]), t=self.t, states=self.states[i], status=self.status[i],
                                     nfev=int(self.nfev[i]), **{f: getattr(self, f)[i] for f in CONTACT_FIELDS})


#: The bogie's state for :func:`~railwear.wheelset.batch_inputs.check_batch` and its messages.
_BOGIE_STATES = {"n_state": N_BOGIE_STATE, "names": "bogie states"}


def check_bogie_batch(V, initial_state):
    """(V (n,), states (n, 12)) from a speed () or (n,) [m/s] and bogie states (12,) or (n, 12):
    :func:`railwear.wheelset.batch_inputs.check_batch` for the bogie's state."""
    return check_batch(V, initial_state, **_BOGIE_STATES)


def bogie_batch_engine(bogie) -> "BogieBatchEngine":
    """The bogie's :class:`BogieBatchEngine` (built on first use, rebuilt when the parameters changed)."""
    eng = bogie.__dict__.get("_batch_engine")
    if eng is None or eng.params is not bogie.params:
        eng = BogieBatchEngine(bogie)
        bogie.__dict__["_batch_engine"] = eng
    return eng


class BogieBatchEngine:
    """Kernel-backed right-hand side and integrator of n bogies (on the bogie's device).

    Parameters
    ----------
    bogie : BogieModel
        Its wheelset model's law must be "she", "fastsim" or "exact" (a callable cannot run in a kernel).
    """

    def __init__(self, bogie):
        from ..kernels import dynamics as kd

        self._wp, self._kd = warp(), kd
        self.bogie = bogie
        self.params = p = bogie.params
        self.ws = BatchEngine(bogie._ws)          # the wheelsets' kernel data (suspension-free model)
        self.device = self.ws.device
        self.table = bogie.table
        bp = np.zeros(kd.N_BPRM)
        for k, v in {kd.B_HALF: p.b, kd.B_KPY: p.K_py, kd.B_CPY: p.C_py, kd.B_KPP: p.K_ppsi, kd.B_CPP: p.C_ppsi,
                     kd.B_KSY: p.K_sy, kd.B_CSY: p.C_sy, kd.B_KSP: p.K_spsi, kd.B_CSP: p.C_spsi,
                     kd.B_MLAT: p.m_f + p.m_b, kd.B_MF: p.m_f, kd.B_IF: p.I_fz}.items():
            bp[int(k)] = float(v)
        self._bp = self.ws._arr(bp)

    def _data(self, n, cv):
        """Wheelset kernel data with two scratch rows per bogie; row 2 i + w has trajectory i's curve."""
        return self.ws._data(2 * n, None if cv is None else np.repeat(cv, 2, axis=0))

    def _track(self, tk):
        """The kernels' TrackData, two rows per bogie (row 2 i + w: wheelset w of bogie i, at
        ``wheelset_positions`` of the bogie's position x (n,) [m] at t = 0)."""
        tracks, index, x = tk
        if tracks is None:
            return self.ws._no_track
        return self.ws._track(tracks, np.repeat(index, 2), wheelset_positions(x, self.params.b).ravel())

    def derivatives(self, states, V, curve=None, track=None, x=0.0) -> np.ndarray:
        """d/dt of (12 bogie states, W_drive, W_diss) at states (n, 12), speeds () or (n,): (n, 14), one launch,
        in the curves ``curve``, on the tracks ``track`` (None, a TrackInput or one per bogie) with the
        bogie at x () or (n,) [m] (its trailing wheelset there, the leading one 2 b ahead)."""
        V, q, cv, tracks, index = check_inputs(V, states, curve, track, **_BOGIE_STATES)
        x = check_x0(x, V.size)
        if tracks is not None:
            for xw in wheelset_positions(x, self.params.b).T:
                check_track_range(tracks, index, np.zeros_like(V), xw, 0.0, 0.0)
        return self._derivatives(q, V, cv, (tracks, index, x))

    def _derivatives(self, q, V, cv, tk=(None, None, None)):
        wp, kd = self._wp, self._kd
        n = q.shape[0]
        D = self._data(n, cv)
        out = wp.empty((n, 14), dtype=wp.float64, device=self.device)
        wp.launch(kd.bogie_derivatives, dim=n, inputs=[D, self._bp, self._track(tk), self.ws._arr(q),
                                                      self.ws._arr(V), self.ws._dummy, out], device=self.device)
        res = out.numpy()
        if np.any(D.err.numpy()):
            raise ConvergenceError("a wheel of the bogie lost contact in the geometry table; reduce y_max / yaw_max")
        return res

    # ------------------------------------------------------------------
    def run(self, V, t_span, initial_state, *, t_eval=None, dt_out=None, rtol=1e-6, atol=None, max_step=2e-3,
            first_step=None, max_steps=10_000_000, chunk=None, contacts=True, raise_on_failure=True,
            curve=None, track=None, x0=0.0) -> BogieBatchResult:
        """Integrate n bogies from ``initial_state`` (12,) or (n, 12) at speeds ``V`` () or (n,) [m/s], on
        tangent track or in steady curves (``curve``: one Curve or one per trajectory), on the ideal
        or an irregular track (``track``: None, a :class:`~railwear.track.TrackInput` for all, or one
        (or None) per trajectory): the bogie's trailing wheelset is at x = ``x0`` + V t [m] on it, the
        leading one at x + 2 b (:func:`~railwear.wheelset.params.wheelset_positions`), and both must
        stay on the track over ``t_span``. Wheelset and frame states are then measured from the
        design track, the contacts read at each wheelset's position relative to its displaced rails
        (docs/theory/bogie.md).

        Arguments as :meth:`BatchEngine.run`: per-trajectory Dormand-Prince 5(4) error control
        against ``atol + rtol |q|`` (RMS over the 12 states; ``atol`` default the wheelset's per
        body, times rtol/1e-4), steps of at most ``max_step`` [s], dense output at ``t_eval`` or
        every ``dt_out`` [s] (default 1e-3 s), ``chunk`` [s] of simulated time per launch (same
        steps and bits as one launch). A trajectory that leaves the table or whose step collapses
        stops (later outputs NaN); with ``raise_on_failure`` that raises ConvergenceError.
        """
        wp, kd = self._wp, self._kd
        V, q0, cv, tracks, index = check_inputs(V, initial_state, curve, track, **_BOGIE_STATES)
        n = V.size
        t0, t1, t_eval = check_time_span(t_span, t_eval, dt_out)
        x0 = check_x0(x0, n)
        xw0 = wheelset_positions(x0, self.params.b)             # (n, 2) at t = 0
        if tracks is not None:
            for xw in xw0.T:
                check_track_range(tracks, index, V, xw, t0, t1)
        t_eval, atol = check_step_options(t0, t1, t_eval, rtol, atol, np.tile(STATE_ATOL, 3), max_step, chunk)
        tab = self.table
        rel = q0[:, :8].reshape(n, 2, 4)[..., :2].copy()
        if tracks is not None:                     # the positions relative to the displaced rails
            coef, dx = track_table(tracks)
            for i in np.flatnonzero(index >= 0):
                rel[i] -= track_state(coef[index[i]], dx, xw0[i] + V[i] * t0)[:, :2]
        out_tab = np.any((np.abs(rel[..., 0]) > tab.y[-1]) | (np.abs(rel[..., 1]) > tab.yaw[-1]), axis=1)
        if np.any(out_tab):
            i = int(np.flatnonzero(out_tab)[0])
            on = " relative to the track" if tracks is not None else ""
            raise ParameterError(f"initial_state[{i}]: a wheelset lies outside the geometry table{on} "
                                 f"(|y| <= {tab.y[-1]:.4g} m, |psi| <= {tab.yaw[-1]:.4g} rad)")
        q14 = np.zeros((n, 14))
        q14[:, :12] = q0
        f0 = self._derivatives(q0, V, cv, (tracks, index, None if tracks is None else x0 + V * t0))
        h0 = starting_steps(q0, f0, atol, rtol, first_step, max_step)
        dev = self.device
        arr = self.ws._arr
        D = self._data(n, cv)
        T = self._track((tracks, index, x0))
        t_a, h_a, q_a, f_a, V_a = arr(np.full(n, t0)), arr(h0), arr(q14), arr(f0), arr(V)
        kout = wp.zeros(n, dtype=wp.int32, device=dev)
        status = wp.zeros(n, dtype=wp.int32, device=dev)
        counts = wp.zeros((n, 3), dtype=wp.int32, device=dev)
        out_t = arr(t_eval)
        out_q = arr(np.full((n, t_eval.size, 14), np.nan))
        at = arr(atol)
        h_min = 1e-12 * max(abs(t0), abs(t1), 1.0)
        ends = [t1] if chunk is None else list(np.arange(t0 + chunk, t1, chunk)) + [t1]
        for te in ends:
            wp.launch(kd.bogie_dopri5_advance, dim=n,
                      inputs=[D, self._bp, T, V_a, t_a, h_a, q_a, f_a, kout, status, counts, float(te), t1, out_t,
                              out_q, float(rtol), at, float(max_step), h_min, int(max_steps), float(tab.y[-1]),
                              float(tab.yaw[-1]), self.ws._dummy], device=dev)
        Y = out_q.numpy()
        st = status.numpy()
        cnt = counts.numpy()
        t_stop = t_a.numpy()
        msgs = [STATUS.get(int(s), f"status {int(s)}") for s in st]
        if raise_on_failure and np.any(st != 0):
            i = int(np.flatnonzero(st != 0)[0])
            raise ConvergenceError(f"bogie trajectory {i} (V = {V[i]:.4g} m/s) stopped at t = {t_stop[i]:.4g} s: "
                                   f"{msgs[i]}; increase y_max/yaw_max of the WheelsetModel, lower the speed or "
                                   "loosen rtol")
        states = Y[..., :12]
        kw = self._contacts(states, V, cv, t_eval, (tracks, index, x0)) if contacts else {}
        return BogieBatchResult(V=V, t=t_eval, states=states, W_drive=Y[..., 12], W_diss=Y[..., 13], status=msgs,
                                t_stop=t_stop, nfev=cnt[:, 2] + 1, n_steps=cnt[:, 0], n_rejected=cnt[:, 1], **kw)

    def _contacts(self, states, V, cv, t_eval, tk=(None, None, None)):
        """Per-wheelset contact fields (n, 2, n_t, ...) at the output states (times ``t_eval``), by the
        wheelset engine (on a track at the wheelsets' positions of the integration)."""
        n, nt = states.shape[:2]
        ws = states[..., :8].reshape(n, nt, 2, 4).transpose(0, 2, 1, 3)     # (n, 2, n_t, 4)
        flat = ws.reshape(-1, 4)
        ok = np.all(np.isfinite(flat), axis=1)
        Vf = np.repeat(V, 2 * nt)
        cvf = None if cv is None else np.repeat(cv, 2 * nt, axis=0)[ok]
        tkf = (None, None, None)
        if tk[0] is not None:
            tracks, index, x0 = tk
            xf = (wheelset_positions(x0, self.params.b)[:, :, None] + V[:, None, None] * t_eval[None, None, :])
            tkf = (tracks, np.repeat(index, 2 * nt)[ok], xf.ravel()[ok])
        cs = self.ws._contact_state(flat[ok], Vf[ok], cvf, tkf) if ok.any() else None
        K = self.ws.K
        kw = {}
        for name in CONTACT_FIELDS:
            tail = () if name in ("roll", "P_diss", "P_drive") else (2, K)
            if name in ("creepages", "creep_force"):
                tail = tail + (3,)
            full = np.zeros((flat.shape[0],) + tail, bool) if name == "valid" else np.full((flat.shape[0],) + tail,
                                                                                             np.nan)
            if cs is not None:
                full[ok] = cs[name]
            kw[name] = full.reshape((n, 2, nt) + tail)
        return kw


def is_bogie_batch(V, initial_state, method, curve=None, track=None) -> bool:
    """Whether ``BogieModel.simulate`` goes to the batched engine: ``method="dopri5"``, states (n, 12),
    speeds (n,) or a list or tuple of curves or tracks."""
    if isinstance(curve, (list, tuple)) or isinstance(track, (list, tuple)):
        return True
    try:
        return method == "dopri5" or np.ndim(initial_state) == 2 or np.ndim(V) == 1
    except (TypeError, ValueError):
        return False


def simulate_bogie_batch(bogie, V, t_span, initial_state, *, method="dopri5", max_step=2e-3, t_eval=None,
                         rtol=1e-4, atol=None, dt_out=None, curve=None, track=None, x0=0.0, **kw):
    """``BogieModel.simulate`` for a batch or ``method="dopri5"``: a BogieBatchResult, or a
    BogieSimulationResult for one state, speed, curve and track."""
    if method not in ("dopri5", "LSODA"):
        raise ParameterError(f"a batch of bogies runs the kernel Dormand-Prince pair: pass method='dopri5' "
                             f"(got {method!r}), or simulate the states one by one")
    single = (np.ndim(initial_state) == 1 and np.ndim(V) == 0 and (curve is None or isinstance(curve, Curve))
              and (track is None or isinstance(track, TrackInput)) and np.ndim(x0) == 0)
    res = bogie_batch_engine(bogie).run(V, t_span, initial_state, t_eval=t_eval, dt_out=dt_out, rtol=rtol,
                                        atol=atol, max_step=max_step, curve=curve, track=track, x0=x0, **kw)
    return res[0] if single else res

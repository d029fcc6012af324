"""Batched wheelset dynamics: n trajectories integrated together by Warp kernels.

:class:`BatchEngine` uploads a :class:`~railwear.wheelset.WheelsetModel`'s
contact-geometry table, parameters and creep law to the model's device
(``model.device``) once; its kernels (``railwear.kernels.dynamics``) evaluate
the same right-hand side as the model's scalar path (table interpolation over
(y, psi), normal-load sharing by a common approach, Shen-Hedrick-Elkins in
closed form or the FASTSIM/exact ``CreepTable``, suspension, flange spring,
gyroscopic pair) and integrate every trajectory with its own Dormand-Prince
5(4) step-size control, the whole time loop in one kernel launch, one thread
per trajectory (why: ``docs/theory/dynamics.md``). Output is dense at fixed
times shared by all trajectories; the contact state at those times (one more
launch) is what the wear stage samples.

``WheelsetModel.simulate`` routes here for a batch (``initial_state`` of
shape (n, 4), ``V`` of shape (n,) or a sequence of curves) or for
``method="dopri5"``. Each trajectory may run in its own steady curve
(``curve=``: one :class:`~railwear.wheelset.Curve` for all, or one per
trajectory; docs/theory/curving.md) and on its own irregular track (``track=``: one
:class:`~railwear.track.TrackInput` for all, or one per trajectory, None for the ideal
track; the track position x = x0 + V t; docs/theory/track.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._warp import get_device, launch_parts, run_parts, warp
from ..errors import ConvergenceError, ParameterError
from ..track import TrackInput
from .batch_inputs import check_inputs, check_step_options, starting_steps
from .irregular import check_track_range, check_x0, track_state, track_table
from .params import STATE_ATOL, Curve, check_time_span
from .result import SimulationResult

__all__ = ["BatchEngine", "BatchSimulationResult", "batch_engine", "is_batch", "simulate_batch"]

STATUS = {0: "finished", 1: "left the geometry table (derailment or flange climb)",
          2: "step size below the minimum", 3: "too many steps", 4: "a wheel without contact",
          5: "non-finite state"}
_ROWS = 65536          # samples per contact-state launch (bounds the scratch memory)
#: Least rows (trajectories, contact-state samples) of each part of a CPU launch split over the
#: cores (``railwear._warp.launch_parts``): every row is independent, so the parts' results are
#: those of one launch, bit for bit
_PART_ROWS = {"trajectories": 1, "samples": 512}


@dataclass(frozen=True, eq=False)
class BatchArrays:
    """The arrays of a batch of trajectories at common output times, a leading trajectory
    axis on each (their shapes and units: :class:`BatchSimulationResult` for wheelsets,
    :class:`~railwear.wheelset.bogie_batch.BogieBatchResult` for bogies)."""

    V: np.ndarray
    t: np.ndarray
    states: np.ndarray
    W_drive: np.ndarray
    W_diss: np.ndarray
    status: list
    t_stop: np.ndarray
    nfev: np.ndarray
    n_steps: np.ndarray
    n_rejected: np.ndarray
    valid: np.ndarray | None = None
    creepages: np.ndarray | None = None
    normal_force: np.ndarray | None = None
    creep_force: np.ndarray | None = None
    s_wheel: np.ndarray | None = None
    s_rail: np.ndarray | None = None
    y_wheel: np.ndarray | None = None
    angle: np.ndarray | None = None
    radius: np.ndarray | None = None
    a: np.ndarray | None = None
    b: np.ndarray | None = None
    roll: np.ndarray | None = None
    P_diss: np.ndarray | None = None
    P_drive: np.ndarray | None = None

    def __len__(self):
        return int(self.V.size)

    @property
    def final_states(self):
        """(n, n_state) each trajectory's state at the last output time."""
        return self.states[:, -1].copy()


@dataclass(frozen=True, eq=False)
class BatchSimulationResult(BatchArrays):
    """n wheelset trajectories at common output times.

    Arrays carry a leading trajectory axis; ``result[i]`` is trajectory i as a
    :class:`~railwear.wheelset.SimulationResult`. Fields as in
    SimulationResult (with the trajectory axis first), and:

    Attributes
    ----------
    V : (n,) forward speeds [m/s]
    t : (n_t,) output times [s], common to all trajectories
    states : (n, n_t, 4) (y [m], psi [rad], ydot [m/s], psidot [rad/s]); NaN after a failure
    valid, creepages, normal_force, creep_force, s_wheel, y_wheel, angle, radius, a, b, s_rail :
        (n, n_t, 2, K[, 3]) contact state at the output times (None with ``contacts=False``);
        ``s_rail`` [m] the contact position on the rail profile (arc length)
    roll, P_diss, P_drive : (n, n_t) roll [rad], dissipated creep power and frame power [W]
    W_drive, W_diss : (n, n_t) the frame's work and the dissipated creep energy since
        ``t_span[0]`` [J], integrated with the state (the Runge-Kutta quadrature of
        P_drive and P_diss, outside the error control)
    status : list of n messages ("finished" or why the trajectory stopped)
    t_stop : (n,) time each trajectory reached [s]
    nfev, n_steps, n_rejected : (n,) right-hand-side evaluations, accepted and rejected steps
    """

    @property
    def y(self):
        return self.states[..., 0]

    @property
    def psi(self):
        return self.states[..., 1]

    def __getitem__(self, i) -> SimulationResult:
        """Trajectory i as a SimulationResult (needs the contact state: ``contacts=True``)."""
        if self.valid is None:
            raise ParameterError("this batch was run with contacts=False: no per-trajectory SimulationResult")
        i = int(i)
        return SimulationResult(
            V=float(self.V[i]), t=self.t, states=self.states[i], valid=self.valid[i],
            creepages=self.creepages[i], normal_force=self.normal_force[i], creep_force=self.creep_force[i],
            s_wheel=self.s_wheel[i], s_rail=self.s_rail[i], y_wheel=self.y_wheel[i], angle=self.angle[i],
            radius=self.radius[i],
            a=self.a[i], b=self.b[i], roll=self.roll[i], P_diss=self.P_diss[i], P_drive=self.P_drive[i],
            status=self.status[i], nfev=int(self.nfev[i]))


def batch_engine(model) -> "BatchEngine":
    """The model's :class:`BatchEngine` (built on first use, rebuilt when the parameters changed)."""
    eng = model.__dict__.get("_batch_engine")
    if eng is None or eng.params is not model.params or eng.table is not model.table:
        eng = BatchEngine(model)
        model.__dict__["_batch_engine"] = eng
    return eng


class BatchEngine:
    """Kernel-backed right-hand side and integrator of n wheelset trajectories.

    Parameters
    ----------
    model : WheelsetModel
        Its table, parameters, spin radius, tape-circle distance and creep law
        ("she", "fastsim" or "exact"; a custom callable cannot run in a
        kernel) are uploaded once to ``model.device``.
    """

    def __init__(self, model):
        from ..kernels import dynamics as kd

        wp = warp()
        self._wp, self._kd = wp, kd
        self.model = model
        self.params = p = model.params
        self.table = tab = model.table
        self.device = get_device(model.device)
        if model.law_name not in ("she", "fastsim", "exact"):
            raise ParameterError(f"the batched engine runs contact_law 'she', 'fastsim' or 'exact', not the "
                                 f"callable {model.law_name!r}; use method='LSODA' (the scalar path) for it")
        dev = self.device
        f64 = wp.float64
        prm = np.zeros(kd.N_PRM)
        vals = {kd.P_M: p.m, kd.P_IY: p.I_y, kd.P_IZ: p.I_z, kd.P_KLAT: p.k_lat, kd.P_CY: p.c_y,
                kd.P_KYAW: p.k_yaw, kd.P_CPSI: p.c_psi, kd.P_Q: p.Q, kd.P_MU: p.mu, kd.P_G: p.G,
                kd.P_FLANGE: float(bool(p.flange_spring)), kd.P_FDELTA: p.flange_delta, kd.P_FK0: p.flange_k0,
                kd.P_GYRO: float(bool(p.gyro)), kd.P_R0: model.r0, kd.P_ETAPE: model.e_tape,
                kd.P_GAPBIG: tab.gap_big, kd.P_KCL0: tab.kc_l0, kd.P_KCDL: tab.kc_dl, kd.P_P0: tab.p0,
                kd.P_DP: tab.dp, kd.P_PMAX: tab.yaw[-1]}
        for k, v in vals.items():
            prm[int(k)] = float(v)
        ix = tab.idx
        fields = [ix[f] for f in ("gap", "radius", "angle", "y_wheel", "s_wheel", "a1", "b1", "kh", "s_rail")]
        D = kd.WheelsetData()
        arr = lambda a, dtype=f64: wp.array(np.ascontiguousarray(a), dtype=dtype, device=dev)  # noqa: E731
        D.prm = arr(prm)
        D.ygrid = arr(tab.y)
        D.ws = arr(tab.ws)
        D.sl = arr(tab.flat[:, :, fields, :])
        D.vb = arr(tab.vflat)
        D.kc = arr(tab.kc)
        law = getattr(model._law, "table", None)
        if model.law_name == "she":
            D.law = 0
            ct = None
        else:
            D.law = 1
            ct = law
        if ct is None:
            z1 = np.zeros(4)
            D.ct_coef = arr(np.zeros((1, 3)))
            D.ct_strides = arr(np.zeros(4, np.int32), wp.int32)
            D.ct_offsets = arr(np.zeros(256, np.int32), wp.int32)
            D.ct_origin, D.ct_step, D.ct_upper = arr(z1), arr(np.ones(4)), arr(z1)
            D.kk_lr, D.kk_c = arr(np.array([0.0, 1.0])), arr(np.zeros((3, 2)))
        else:
            ct._kalker(np.ones(1), p.nu)           # fills its cached Kalker table for this nu
            lr, cc = ct._kalker_cache[float(p.nu)]
            D.ct_coef = arr(ct._cflat)
            D.ct_strides = arr(np.asarray(ct._strides, np.int32), wp.int32)
            D.ct_offsets = arr(np.asarray(ct._offsets, np.int32), wp.int32)
            D.ct_origin, D.ct_step, D.ct_upper = arr(ct._origin), arr(ct._steps), arr(ct._upper)
            D.kk_lr, D.kk_c = arr(lr), arr(cc)
        self._D = D
        self.S = tab.vflat.shape[-1]
        self.K = self.S // 2
        self._dummy = wp.zeros((1, 1, 1), dtype=f64, device=dev)
        self._no_curve = wp.zeros((1, 3), dtype=f64, device=dev)
        self._scratch = {}
        T = kd.TrackData()
        T.coef = wp.zeros((1, 1, 8), dtype=f64, device=dev)
        T.idx = wp.zeros(1, dtype=wp.int32, device=dev)
        T.x0 = wp.zeros(1, dtype=f64, device=dev)
        T.dx, T.on = 1.0, 0
        self._no_track = T
        self._track_cache = (None, None)     # (the tracks uploaded, their coefficients on the device)

    # ------------------------------------------------------------------
    def _data(self, rows, cv=None):
        """The kernel data with scratch for ``rows`` threads, and the rows' curves ``cv``
        ((rows, 3) or None: tangent track)."""
        wp, kd = self._wp, self._kd
        D = self._scratch.get(rows)
        if D is None:
            D = kd.WheelsetData()
            for name in ("prm", "ygrid", "ws", "sl", "vb", "kc", "law", "ct_coef", "ct_strides", "ct_offsets",
                         "ct_origin", "ct_step", "ct_upper", "kk_lr", "kk_c"):
                setattr(D, name, getattr(self._D, name))
            D.work = wp.zeros((rows, 11, self.S), dtype=wp.float64, device=self.device)
            D.err = wp.zeros(rows, dtype=wp.int32, device=self.device)
            self._scratch = {rows: D}          # keep one (the last size)
        else:
            D.err.zero_()
        if cv is None:
            D.cv, D.curved = self._no_curve, 0
        else:
            D.cv, D.curved = self._arr(cv), 1
        return D

    def _track(self, tracks, index, x0):
        """The kernels' TrackData of rows with tracks ``index`` (rows,) into ``tracks`` (or None:
        the ideal track) at positions ``x0`` (rows,) [m] at t = 0. The coefficients of the last
        tracks are kept on the device."""
        if tracks is None:
            return self._no_track
        wp, kd = self._wp, self._kd
        cached, arrs = self._track_cache
        if cached is None or len(cached) != len(tracks) or any(a is not b for a, b in zip(cached, tracks)):
            coef, dx = track_table(tracks)
            arrs = (self._arr(coef), dx)
            self._track_cache = (list(tracks), arrs)
        T = kd.TrackData()
        T.coef, T.dx = arrs
        T.idx = self._arr(np.asarray(index, np.int32), wp.int32)
        T.x0 = self._arr(np.asarray(x0, np.float64))
        T.on = 1
        return T

    def _part(self, D, T, i0, i1, whole):
        """The kernel data ``D`` and track data ``T`` of rows ``i0:i1`` of a launch of ``whole``
        rows (views of their per-row arrays; ``D`` and ``T`` themselves for the whole)."""
        if i0 == 0 and i1 == whole:
            return D, T
        kd = self._kd
        Dp = kd.WheelsetData()
        for name in ("prm", "ygrid", "ws", "sl", "vb", "kc", "law", "ct_coef", "ct_strides", "ct_offsets",
                     "ct_origin", "ct_step", "ct_upper", "kk_lr", "kk_c", "curved"):
            setattr(Dp, name, getattr(D, name))
        Dp.work, Dp.err = D.work[i0:i1], D.err[i0:i1]
        Dp.cv = D.cv[i0:i1] if D.curved else D.cv
        if not T.on:
            return Dp, T
        Tp = kd.TrackData()
        Tp.coef, Tp.dx, Tp.on = T.coef, T.dx, T.on
        Tp.idx, Tp.x0 = T.idx[i0:i1], T.x0[i0:i1]
        return Dp, Tp

    def _arr(self, a, dtype=None):
        wp = self._wp
        return wp.array(np.ascontiguousarray(a), dtype=dtype or wp.float64, device=self.device)

    # ------------------------------------------------------------------
    def derivatives(self, states, V, curve=None, track=None, x=0.0) -> np.ndarray:
        """d/dt (y, psi, ydot, psidot, W_drive, W_diss) at states (n, 4), speeds () or (n,): (n, 6),
        in the curves ``curve`` (None, a Curve or one per row; see
        :func:`~railwear.wheelset.batch_inputs.check_curves`), on the
        tracks ``track`` (None, a TrackInput or one per row) at the positions ``x`` () or (n,) [m].

        One kernel launch (the model's ``rhs`` for every row, plus P_drive and P_diss)."""
        V, q, cv, tracks, index = check_inputs(V, states, curve, track)
        x = check_x0(x, V.size)
        if tracks is not None:
            check_track_range(tracks, index, np.zeros_like(V), x, 0.0, 0.0)
        return self._derivatives(q, V, cv, (tracks, index, x))

    def _derivatives(self, q, V, cv=None, tk=(None, None, None)):
        wp, kd = self._wp, self._kd
        n = q.shape[0]
        D = self._data(n, cv)
        out = wp.empty((n, 6), dtype=wp.float64, device=self.device)
        wp.launch(kd.wheelset_derivatives, dim=n, inputs=[D, self._track(*tk), self._arr(q), self._arr(V),
                                                          self._dummy, out], device=self.device)
        res = out.numpy()
        if np.any(D.err.numpy()):
            raise ConvergenceError("a wheel lost contact in the geometry table; reduce y_max / yaw_max")
        return res

    def contact_state(self, states, V, curve=None, track=None, x=0.0) -> dict:
        """Contact state at states (m, 4) and speeds () or (m,), in the curves ``curve`` (None, a
        Curve or one per row), on the tracks ``track`` (None, a TrackInput or one per row) at the
        positions ``x`` () or (m,) [m], by the kernel of the right-hand side.

        Returns a dict of numpy arrays: ``valid`` (m, 2, K) bool (loaded contacts),
        ``creepages`` (m, 2, K, 3), ``normal_force``, ``s_wheel``, ``s_rail``, ``y_wheel``,
        ``angle``, ``radius``, ``a``, ``b`` (m, 2, K), ``creep_force`` (m, 2, K, 3),
        ``roll``, ``P_diss``, ``P_drive``, ``Q_y``, ``Q_psi`` (m,); zero where a contact
        is not loaded (as :meth:`WheelsetModel.contact_state`)."""
        V, q, cv, tracks, index = check_inputs(V, states, curve, track)
        x = check_x0(x, V.size)
        if tracks is not None:
            check_track_range(tracks, index, np.zeros_like(V), x, 0.0, 0.0)
        return self._contact_state(q, V, cv, (tracks, index, x))

    def _contact_state(self, q, V, cv=None, tk=(None, None, None)):
        wp, kd = self._wp, self._kd
        m = q.shape[0]
        S, K = self.S, self.K
        C = np.empty((m, S, kd.N_CONTACT_FIELDS))
        Gl = np.empty((m, 5))
        for r0 in range(0, m, _ROWS):
            r1 = min(m, r0 + _ROWS)
            rows = r1 - r0
            D = self._data(rows, None if cv is None else cv[r0:r1])
            T = self._track(tk[0], None if tk[0] is None else tk[1][r0:r1], None if tk[0] is None else tk[2][r0:r1])

            def launch(i0, i1, D=D, T=T, r0=r0, rows=rows):     # rows r0 + i0 .. r0 + i1, into C and Gl
                Dp, Tp = self._part(D, T, i0, i1, rows)
                out = wp.empty((i1 - i0, S, kd.N_CONTACT_FIELDS), dtype=wp.float64, device=self.device)
                glob = wp.empty((i1 - i0, 5), dtype=wp.float64, device=self.device)
                wp.launch(kd.wheelset_contacts, dim=i1 - i0,
                          inputs=[Dp, Tp, self._arr(q[r0 + i0:r0 + i1]), self._arr(V[r0 + i0:r0 + i1]), out, glob],
                          device=self.device)
                C[r0 + i0:r0 + i1] = out.numpy()
                Gl[r0 + i0:r0 + i1] = glob.numpy()

            run_parts(launch, launch_parts(rows, self.device, _PART_ROWS["samples"]))
        C = C.reshape(m, 2, K, -1)
        f = lambda k: C[..., int(k)]  # noqa: E731
        return dict(valid=f(kd.C_VALID) > 0, creepages=C[..., int(kd.C_XI):int(kd.C_PHI) + 1].copy(),
                    normal_force=f(kd.C_N), creep_force=C[..., int(kd.C_FX):int(kd.C_MZ) + 1].copy(),
                    s_wheel=f(kd.C_S), s_rail=f(kd.C_SR), y_wheel=f(kd.C_YW), angle=f(kd.C_ANGLE), radius=f(kd.C_RADIUS),
                    a=f(kd.C_A), b=f(kd.C_B), roll=Gl[:, 0], P_diss=Gl[:, 1], P_drive=Gl[:, 2],
                    Q_y=Gl[:, 3], Q_psi=Gl[:, 4])

    # ------------------------------------------------------------------
    def run(self, V, t_span, initial_state, *, t_eval=None, dt_out=None, rtol=1e-6, atol=None,
            max_step=2e-3, first_step=None, max_steps=10_000_000, chunk=None, contacts=True,
            raise_on_failure=True, curve=None, track=None, x0=0.0) -> BatchSimulationResult:
        """Integrate n trajectories from ``initial_state`` (4,) or (n, 4) at speeds ``V`` () or (n,) [m/s],
        on tangent track or in steady curves (``curve``: a Curve for all or one per trajectory),
        on the ideal or an irregular track (``track``: None, a :class:`~railwear.track.TrackInput`
        for all, or a sequence of one (or None) per trajectory; the wheelset is at
        x = ``x0`` + V t [m] on it, ``x0`` () or (n,), and every x over ``t_span`` must lie on the
        track: a run continued from a previous one passes the distance already run as ``x0``).

        Each trajectory has its own step size, controlled by the embedded
        Dormand-Prince 5(4) error estimate against ``atol + rtol |q|`` per
        component (RMS norm over (y, psi, ydot, psidot)); ``atol`` defaults to
        (1e-7 m, 1e-7 rad, 1e-5 m/s, 1e-5 rad/s) times rtol/1e-4, as the
        scalar path. Steps are at most ``max_step`` [s]. Output at ``t_eval``
        (increasing, inside ``t_span``) or every ``dt_out`` [s] (default
        1e-3 s), by the pair's dense output. ``chunk`` [s] splits the run into
        launches of that much simulated time (the same steps and results as one
        launch). ``contacts``: also evaluate the contact state at the output
        times. A trajectory that leaves the geometry table, or whose step size
        collapses, stops (its later outputs are NaN); with
        ``raise_on_failure`` that raises :class:`ConvergenceError`. On a track the table is
        left where the position relative to the displaced rails (y - y_t, psi - y_t') leaves it.
        """
        wp, kd = self._wp, self._kd
        V, q0, cv, tracks, index = check_inputs(V, initial_state, curve, track)
        n = V.size
        t0, t1, t_eval = check_time_span(t_span, t_eval, dt_out)
        x0 = check_x0(x0, n)
        tk = (tracks, index, x0)
        if tracks is not None:
            check_track_range(tracks, index, V, x0, t0, t1)
        t_eval, atol = check_step_options(t0, t1, t_eval, rtol, atol, STATE_ATOL, max_step, chunk)
        tab = self.table
        rel = q0[:, :2].copy()
        if tracks is not None:
            coef, dx = track_table(tracks)
            for i in np.flatnonzero(index >= 0):
                rel[i] -= track_state(coef[index[i]], dx, x0[i] + V[i] * t0)[:2]
        out_tab = (np.abs(rel[:, 0]) > tab.y[-1]) | (np.abs(rel[:, 1]) > tab.yaw[-1])
        if np.any(out_tab):
            i = int(np.flatnonzero(out_tab)[0])
            on = " relative to the track" if tracks is not None else ""
            raise ParameterError(
                f"initial_state[{i}] (y={rel[i, 0]:.4g} m, psi={rel[i, 1]:.4g} rad{on}) lies outside the geometry "
                f"table (|y| <= {tab.y[-1]:.4g} m, |psi| <= {tab.yaw[-1]:.4g} rad)")
        # initial derivatives (FSAL) and step size (Hairer's starting-step estimate, one launch)
        q6 = np.zeros((n, 6))
        q6[:, :4] = q0
        f0 = self._derivatives(q0, V, cv, (tracks, index, None if tracks is None else x0 + V * t0))
        h0 = starting_steps(q0, f0, atol, rtol, first_step, max_step)
        dev = self.device
        D = self._data(n, cv)
        T = self._track(*tk)
        t_a = self._arr(np.full(n, t0))
        h_a = self._arr(h0)
        q_a = self._arr(q6)
        f_a = self._arr(f0)
        V_a = self._arr(V)
        kout = wp.zeros(n, dtype=wp.int32, device=dev)
        status = wp.zeros(n, dtype=wp.int32, device=dev)
        counts = wp.zeros((n, 3), dtype=wp.int32, device=dev)
        out_t = self._arr(t_eval)
        out_q = self._arr(np.full((n, t_eval.size, 6), np.nan))
        at = self._arr(atol)
        h_min = 1e-12 * max(abs(t0), abs(t1), 1.0)
        ends = [t1] if chunk is None else list(np.arange(t0 + chunk, t1, chunk)) + [t1]

        def advance(i0, i1):
            # trajectories i0 .. i1 over the whole span (on the CPU the parts run side by side)
            Dp, Tp = self._part(D, T, i0, i1, n)
            rows = [a if (i0, i1) == (0, n) else a[i0:i1] for a in (V_a, t_a, h_a, q_a, f_a, kout, status, counts,
                                                                      out_q)]
            for te in ends:
                wp.launch(kd.dopri5_advance, dim=i1 - i0,
                          inputs=[Dp, Tp, *rows[:8], float(te), t1, out_t, rows[8], float(rtol), at, float(max_step),
                                  h_min, int(max_steps), float(tab.y[-1]), float(tab.yaw[-1]), self._dummy],
                          device=dev)

        run_parts(advance, launch_parts(n, dev, _PART_ROWS["trajectories"]))
        Y = out_q.numpy()
        st = status.numpy()
        cnt = counts.numpy()
        t_stop = t_a.numpy()
        msgs = [STATUS.get(int(s), f"status {int(s)}") for s in st]
        if raise_on_failure and np.any(st != 0):
            i = int(np.flatnonzero(st != 0)[0])
            raise ConvergenceError(
                f"trajectory {i} (V = {V[i]:.4g} m/s) stopped at t = {t_stop[i]:.4g} s: {msgs[i]}; "
                "increase y_max/yaw_max of the WheelsetModel, lower the speed or loosen rtol")
        states = Y[..., :4]
        kw = {}
        if contacts:
            ok = np.all(np.isfinite(states), axis=-1)
            flat = states.reshape(-1, 4)
            okf = ok.ravel()
            Vf = np.repeat(V, t_eval.size)
            cvf = None if cv is None else np.repeat(cv, t_eval.size, axis=0)[okf]
            tkf = (None, None, None)
            if tracks is not None:       # the same track positions x0 + V t as the integration
                xf = (x0[:, None] + V[:, None] * t_eval[None, :]).ravel()
                tkf = (tracks, np.repeat(index, t_eval.size)[okf], xf[okf])
            cs = self._contact_state(flat[okf], Vf[okf], cvf, tkf) if okf.any() else None
            for name in ("valid", "creepages", "normal_force", "creep_force", "s_wheel", "s_rail", "y_wheel", "angle",
                         "radius", "a", "b", "roll", "P_diss", "P_drive"):
                shape = (n * t_eval.size,) + ((2, self.K) if name not in ("roll", "P_diss", "P_drive") else ())
                if name in ("creepages", "creep_force"):
                    shape = shape + (3,)
                if cs is not None and cs[name].shape[0] == okf.size:
                    full = cs[name]                 # every output finite: the contact state as it is
                else:
                    full = np.zeros(shape, bool) if name == "valid" else np.full(shape, np.nan)
                    if cs is not None:
                        full[okf] = cs[name]
                kw[name] = full.reshape((n, t_eval.size) + shape[1:])
        return BatchSimulationResult(
            V=V, t=t_eval, states=states, W_drive=Y[..., 4], W_diss=Y[..., 5], status=msgs, t_stop=t_stop,
            nfev=cnt[:, 2] + 1, n_steps=cnt[:, 0], n_rejected=cnt[:, 1], **kw)


def is_batch(V, initial_state, method, curve=None, track=None) -> bool:
    """Whether ``WheelsetModel.simulate`` goes to the batch engine: ``method="dopri5"``,
    ``initial_state`` of shape (n, 4), ``V`` of shape (n,) or ``curve`` or ``track`` a list or tuple."""
    if isinstance(curve, (list, tuple)) or isinstance(track, (list, tuple)):
        return True
    try:
        return method == "dopri5" or np.ndim(initial_state) == 2 or np.ndim(V) == 1
    except (TypeError, ValueError):
        return False


def simulate_batch(model, V, t_span, initial_state, *, method="dopri5", max_step=2e-3, t_eval=None,
                   rtol=1e-4, atol=None, dt_out=None, curve=None, track=None, x0=0.0, **kw):
    """``WheelsetModel.simulate`` for a batch or ``method="dopri5"``: a BatchSimulationResult for a
    batch (``initial_state`` (n, 4), ``V`` (n,) or a sequence of curves), a SimulationResult for one
    state, speed and curve."""
    if method not in ("dopri5", "LSODA"):
        raise ParameterError(f"a batch of trajectories runs the kernel Dormand-Prince pair: pass "
                             f"method='dopri5' (got {method!r}), or simulate the states one by one")
    single = (np.ndim(initial_state) == 1 and np.ndim(V) == 0 and (curve is None or isinstance(curve, Curve))
              and (track is None or isinstance(track, TrackInput)))
    res = batch_engine(model).run(V, t_span, initial_state, t_eval=t_eval, dt_out=dt_out, rtol=rtol,
                                  atol=atol, max_step=max_step, curve=curve, track=track, x0=x0, **kw)
    return res[0] if single else res

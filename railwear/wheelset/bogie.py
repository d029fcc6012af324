"""A two-axle bogie: two wheelsets in a bogie frame, after Cooperrider's truck.

The frame carries the wheelsets through the primary suspension (lateral and
longitudinal springs and dampers at each axle box) and is held by the
secondary suspension (lateral springs and dampers, the shear stiffness of the
vertical springs, longitudinal yaw dampers) to a car body that follows the
track. Degrees of freedom, as in Cooperrider's truck without the frame's roll
(docs/theory/bogie.md): per wheelset (y, psi) and the frame's (y, psi); the
car body moves with the track centre line.

The wheel-rail forces of each wheelset are those of a
:class:`~railwear.wheelset.WheelsetModel` (its contact table, load sharing,
creep law, gravitational stiffness, gyroscopic pair, flange spring and curve
terms): the bogie evaluates that model's right-hand side with its own
suspension taken out and adds the primary suspension to the moving frame.
Equations, parameters with their sources and the linear steady-curving
solution: ``docs/theory/bogie.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

from ..errors import ConvergenceError, ParameterError
from ..units import quantity, quantity_of
from .irregular import check_track, check_track_range
from .model import WheelsetModel
from .params import (N_BOGIE_STATE, STATE_ATOL, check_bogie_state, check_curve, check_speed, check_time_span,
                     wheelset_positions)
from .result import CONTACT_FIELDS, BogieSimulationResult
from .sweep import linear_critical_speed

__all__ = ["BogieParams", "BogieModel", "BogieSimulationResult", "N_BOGIE_STATE", "check_bogie_state",
           "CONTACT_FIELDS", "wheelset_positions"]

@dataclass(frozen=True)
class BogieParams:
    """Frame and suspension of Cooperrider's two-axle bogie (SI units).

    Defaults: the bogie of the DTU vehicle-dynamics code DYTSI
    (``daniele-bigoni/dytsi``, ``src/Models/CooperriderModel.cpp`` and its input
    ``input/InputFiles/inputTransient-Cooperrider.xml``), True's group's version
    of N. K. Cooperrider, "The hunting behavior of conventional railway trucks",
    ASME J. Eng. Ind. 94 (1972) 752-762, as given by C. Kaas-Petersen, "Chaos in a
    railway bogie", Acta Mech. 61 (1986) 89-107. The names of DYTSI's inputs are
    given in brackets. The wheelsets' own parameters (mass 1022 kg, inertias,
    wheel load, friction) are the :class:`~railwear.wheelset.WheelsetParams` of
    the wheelset model; its suspension fields (``k_y``, ``k_x``, ``d``, ``c_y``,
    ``c_psi``: springs to a frame fixed to the track) are not used by the bogie.

    Attributes
    ----------
    m_f : float
        Frame mass [kg] (2918.9).
    I_fz : float
        Frame yaw inertia [kg m^2] (6780).
    b : float
        Half wheelbase [m] (1.074, [u2]): the wheelsets lie at x = +b (leading) and -b.
    k_px : float
        Primary longitudinal spring per axle box [N/m] (3.646e6, [k2]).
    k_py : float
        Primary lateral spring per axle box [N/m] (1.823e6, [k1]).
    d_p : float
        Lateral arm of the primary longitudinal springs [m] (0.62, [s1]); primary
        yaw stiffness ``2 k_px d_p^2`` per wheelset.
    c_px, c_py : float
        Primary longitudinal and lateral dampers per axle box [N s/m] (0, [D3], [D5]).
    k_sy : float
        Secondary lateral spring per side [N/m] (1.823e5, [k4]).
    c_sy : float
        Secondary lateral damper per side [N s/m] (2.92e4, [D2]).
    k_ss : float
        Shear stiffness (lateral and longitudinal) of each of the two secondary
        vertical springs [N/m] (1.5e5, DYTSI's shear springs).
    d_s : float
        Lateral arm of the secondary vertical springs [m] (0.68, [s3]); secondary
        yaw stiffness ``2 k_ss d_s^2``.
    c_sx : float
        Secondary yaw (longitudinal) damper per side [N s/m] (1.66669e5, [D6]),
        taken along x in this planar model.
    d_sx : float
        Lateral arm of the yaw dampers [m] (1.35, [a + l1 + l2]); secondary yaw
        damping ``2 c_sx d_sx^2``.
    m_b : float
        Car body mass carried by the bogie [kg] (22194, half of DYTSI's 44388 kg
        body): the body follows the track, and in a curve its unbalanced lateral
        force ``m_b a_y`` passes through the secondary suspension to the frame.
    """

    m_f: float = quantity(2918.9, "kg", "bogie frame mass", positive=True, bounds=(1.0, 1.0e5))
    I_fz: float = quantity(6780.0, "kg m^2", "bogie frame yaw inertia", positive=True, bounds=(1.0e-2, 1.0e6))
    b: float = quantity(1.074, "m", "half wheelbase (wheelsets at x = +b and -b)", positive=True,
                        bounds=(0.2, 5.0))
    k_px: float = quantity(3.646e6, "N/m", "primary longitudinal spring per axle box", nonneg=True,
                           bounds=(0.0, 1.0e10))
    k_py: float = quantity(1.823e6, "N/m", "primary lateral spring per axle box", nonneg=True,
                           bounds=(0.0, 1.0e10))
    d_p: float = quantity(0.62, "m", "lateral arm of the primary longitudinal springs", nonneg=True,
                          bounds=(0.0, 3.0))
    c_px: float = quantity(0.0, "N s/m", "primary longitudinal damper per axle box", nonneg=True,
                           bounds=(0.0, 1.0e8))
    c_py: float = quantity(0.0, "N s/m", "primary lateral damper per axle box", nonneg=True, bounds=(0.0, 1.0e8))
    k_sy: float = quantity(1.823e5, "N/m", "secondary lateral spring per side", nonneg=True, bounds=(0.0, 1.0e10))
    c_sy: float = quantity(2.92e4, "N s/m", "secondary lateral damper per side", nonneg=True, bounds=(0.0, 1.0e8))
    k_ss: float = quantity(1.5e5, "N/m", "shear stiffness of each secondary vertical spring", nonneg=True,
                           bounds=(0.0, 1.0e10))
    d_s: float = quantity(0.68, "m", "lateral arm of the secondary vertical springs", nonneg=True,
                          bounds=(0.0, 3.0))
    c_sx: float = quantity(1.66669e5, "N s/m", "secondary yaw damper per side (along x)", nonneg=True,
                           bounds=(0.0, 1.0e8))
    d_sx: float = quantity(1.35, "m", "lateral arm of the yaw dampers", nonneg=True, bounds=(0.0, 3.0))
    m_b: float = quantity(22194.0, "kg", "car body mass carried by the bogie (its unbalanced lateral force in a "
                          "curve goes to the frame)", nonneg=True, bounds=(0.0, 1.0e6))

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            q = quantity_of(f)
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ParameterError(f"BogieParams.{f.name} must be a number [{q.unit}], got {v!r}") from None
            if isinstance(v, bool) or not math.isfinite(fv):
                raise ParameterError(f"BogieParams.{f.name} must be a finite number [{q.unit}], got {v!r}")
            if not q.contains(fv):
                raise ParameterError(f"BogieParams.{f.name} = {v!r} {q.unit} must lie in {q.interval()} {q.unit} "
                                     f"({q.doc})")

    # totals per wheelset / per bogie (docs/theory/bogie.md)
    @property
    def K_py(self) -> float:
        """Primary lateral stiffness per wheelset, 2 k_py [N/m]."""
        return 2.0 * self.k_py

    @property
    def C_py(self) -> float:
        """Primary lateral damping per wheelset, 2 c_py [N s/m]."""
        return 2.0 * self.c_py

    @property
    def K_ppsi(self) -> float:
        """Primary yaw stiffness per wheelset, 2 k_px d_p^2 [N m/rad]."""
        return 2.0 * self.k_px * self.d_p ** 2

    @property
    def C_ppsi(self) -> float:
        """Primary yaw damping per wheelset, 2 c_px d_p^2 [N m s/rad]."""
        return 2.0 * self.c_px * self.d_p ** 2

    @property
    def K_sy(self) -> float:
        """Secondary lateral stiffness, 2 k_sy + 2 k_ss [N/m]."""
        return 2.0 * (self.k_sy + self.k_ss)

    @property
    def C_sy(self) -> float:
        """Secondary lateral damping, 2 c_sy [N s/m]."""
        return 2.0 * self.c_sy

    @property
    def K_spsi(self) -> float:
        """Secondary yaw stiffness, 2 k_ss d_s^2 [N m/rad]."""
        return 2.0 * self.k_ss * self.d_s ** 2

    @property
    def C_spsi(self) -> float:
        """Secondary yaw damping, 2 c_sx d_sx^2 [N m s/rad]."""
        return 2.0 * self.c_sx * self.d_sx ** 2


class BogieModel:
    """Cooperrider's two-axle bogie on the contact table of a wheelset model.

    Parameters
    ----------
    wheelset : WheelsetModel
        Both wheelsets: its contact table, creep law and
        :class:`~railwear.wheelset.WheelsetParams` (mass, inertias, wheel load,
        friction, gyroscopic pair, flange spring). Its own suspension fields are
        replaced by the bogie's primary suspension.
    params : BogieParams

    Attributes
    ----------
    device : the wheelset model's Warp device (the batched engine runs there).
    x : (2,) longitudinal positions of the wheelsets from the bogie centre [m] (+b, -b).
    """

    def __init__(self, wheelset: WheelsetModel, params: BogieParams = BogieParams()):
        if not isinstance(wheelset, WheelsetModel):
            raise ParameterError(f"wheelset must be a WheelsetModel, got {type(wheelset).__name__}")
        if not isinstance(params, BogieParams):
            raise ParameterError(f"params must be a BogieParams, got {type(params).__name__}")
        self.wheelset = wheelset
        self.params = params
        # the wheelset's own terms (contact, curve, gyroscopic pair, flange spring) without its suspension
        self._ws = wheelset.with_params(k_y=0.0, k_x=0.0, c_y=0.0, c_psi=0.0)
        self.device = wheelset.device
        self.table = wheelset.table
        self.x = np.array([params.b, -params.b])

    # ------------------------------------------------------------------
    def rhs(self, t, q, V, curve=None, track=None, x0=0.0):
        """Right-hand side dq/dt (12,) of the bogie's equations of motion (docs/theory/bogie.md), on
        tangent track or in the steady ``curve``, on the ideal track or on ``track`` (a
        :class:`~railwear.track.TrackInput`) with the bogie at x = ``x0`` + V t [m]
        (:func:`wheelset_positions`: each wheelset's contact at its own position)."""
        p = self.params
        ws = self._ws
        pw = ws.params
        curve = check_curve(curve)
        kap = 0.0 if curve is None else curve.curvature
        q = np.asarray(q, float)
        yf, pf, ydf, pdf = q[8], q[9], q[10], q[11]
        out = np.empty(N_BOGIE_STATE)
        F_f = 0.0
        M_f = 0.0
        half_b2 = 0.5 * p.b * p.b
        xw = wheelset_positions(x0, p.b)
        for i in (0, 1):
            qi = q[4 * i:4 * i + 4]
            d = ws.rhs(t, qi, V, curve, track, xw[i])    # rails, curve, gyroscopic pair, flange spring
            x = self.x[i]
            F = -(p.K_py * (qi[0] + kap * half_b2 - yf - x * pf) + p.C_py * (qi[2] - ydf - x * pdf))
            M = -(p.K_ppsi * (qi[1] + kap * x - pf) + p.C_ppsi * (qi[3] - pdf))
            out[4 * i] = qi[2]
            out[4 * i + 1] = qi[3]
            out[4 * i + 2] = d[2] + F / pw.m
            out[4 * i + 3] = d[3] + M / pw.I_z
            F_f -= F
            M_f -= x * F + M
        F_f -= p.K_sy * yf + p.C_sy * ydf
        if curve is not None:
            F_f -= (p.m_f + p.m_b) * curve.lateral_acceleration_y(V)
        M_f -= p.K_spsi * pf + p.C_spsi * pdf
        out[8] = ydf
        out[9] = pdf
        out[10] = F_f / p.m_f
        out[11] = M_f / p.I_fz
        return out

    # ------------------------------------------------------------------
    def simulate(self, V, t_span, initial_state=None, *, method="LSODA", max_step=2e-3, t_eval=None, rtol=1e-4,
                 atol=None, dt_out=None, curve=None, track=None, x0=0.0, **batch_kw):
        """Integrate the bogie from ``initial_state`` (12,) (default: centred, at rest) over ``t_span`` [s]
        at speed V [m/s], on tangent track or in the steady ``curve``.

        Arguments as :meth:`WheelsetModel.simulate` (``atol`` defaults to the wheelset's per
        (y, psi, ydot, psidot), for each of the three bodies). Returns a
        :class:`BogieSimulationResult`. A batch (``initial_state`` (n, 12), ``V`` (n,), a sequence
        of curves) or ``method="dopri5"`` runs the kernel engine
        (:mod:`railwear.wheelset.bogie_batch`) and returns a ``BogieBatchResult``
        (a BogieSimulationResult for one state, speed and curve); ``batch_kw`` go to
        :meth:`BogieBatchEngine.run` (``contacts``, ``chunk``, ``max_steps``, ...). On an irregular
        ``track`` (a :class:`~railwear.track.TrackInput`; for a batch one or one per trajectory) the
        bogie is at x = ``x0`` + V t [m] (:func:`wheelset_positions`; both wheelsets' positions
        over ``t_span`` must lie on the track).
        """
        from .bogie_batch import is_bogie_batch, simulate_bogie_batch
        if initial_state is None:
            initial_state = np.zeros(N_BOGIE_STATE)
        if is_bogie_batch(V, initial_state, method, curve, track):
            return simulate_bogie_batch(self, V, t_span, initial_state, max_step=max_step, t_eval=t_eval,
                                        rtol=rtol, atol=atol, dt_out=dt_out, curve=curve, method=method,
                                        track=track, x0=x0, **batch_kw)
        if batch_kw:
            raise ParameterError(f"{sorted(batch_kw)} are arguments of the batched engine: pass method='dopri5' "
                                 "or a batch of states")
        V = check_speed(V)
        curve = check_curve(curve)
        q0 = check_bogie_state(initial_state)
        t0, t1, t_eval = check_time_span(t_span, t_eval, dt_out)
        if max_step is None or not max_step > 0:
            raise ParameterError(f"max_step must be > 0 s, got {max_step!r}")
        track = check_track(track)
        x0 = float(x0)
        xw0 = wheelset_positions(x0, self.params.b)
        ws = self._ws

        def rel(t, q):                                   # (2, 2) wheelsets' (y, psi) relative to the rails
            r = np.array([q[0:2], q[4:6]], dtype=np.float64)
            if track is not None:
                r -= np.array([ws._track1(track, xw0[i] + V * t)[:2] for i in (0, 1)])
            return r

        if track is not None:
            for xw in xw0:
                check_track_range([track], np.zeros(1, np.int32), np.array([V]), np.array([xw]), t0, t1)
        tab = self.table
        r0 = rel(t0, q0)
        for i in (0, 1):
            if not tab.contains(r0[i, 0], r0[i, 1]):
                raise ParameterError(
                    f"initial_state: wheelset {i} (y={r0[i, 0]:.4g} m, psi={r0[i, 1]:.4g} rad"
                    f"{' relative to the track' if track is not None else ''}) lies outside "
                    f"the geometry table (|y| <= {tab.y[-1]:.4g} m, |psi| <= {tab.yaw[-1]:.4g} rad)")

        def leave(t, q, V, curve, track, x0):
            r = np.abs(rel(t, q))
            return min(tab.y[-1] - r[:, 0].max(), tab.yaw[-1] - r[:, 1].max())
        leave.terminal = True
        if atol is None:
            atol = np.tile(STATE_ATOL, 3) * (rtol / 1e-4)
        sol = solve_ivp(self.rhs, (t0, t1), q0, method=method, t_eval=t_eval, args=(V, curve, track, x0),
                        rtol=rtol, atol=atol, events=leave, max_step=max_step)
        if sol.status == 1 and len(sol.t_events[0]):
            raise ConvergenceError(
                f"a wheelset of the bogie left the geometry table at t = {sol.t_events[0][0]:.4g} s "
                f"(V = {V:.4g} m/s): derailment or flange climb; increase y_max/yaw_max of the WheelsetModel "
                "or lower the speed")
        if sol.status < 0:
            raise ConvergenceError(f"the ODE integration of the bogie failed at V = {V:.4g} m/s: {sol.message}; "
                                   "try method='Radau' or a smaller max_step")
        return self._result(V, sol.t, sol.y.T, sol.message, sol.nfev, curve, track, x0)

    def _result(self, V, t, X, status="", nfev=0, curve=None, track=None, x0=0.0) -> BogieSimulationResult:
        xw = wheelset_positions(x0, self.params.b)
        per = [self._ws._result(V, t, X[:, 4 * i:4 * i + 4], curve=curve, track=track, x0=xw[i]) for i in (0, 1)]
        return BogieSimulationResult(V=V, t=t, states=X, status=status, nfev=int(nfev),
                                     **{f: np.stack([getattr(r, f) for r in per]) for f in CONTACT_FIELDS})

    # ------------------------------------------------------------------
    def steady_state(self, V, curve=None, guess=None) -> np.ndarray:
        """The steady state (12,) of the bogie at speed V [m/s] in the steady ``curve`` (velocities 0):
        the zero of the accelerations over the six positions (``scipy.optimize.root`` from ``guess``,
        default centred), the equilibrium a run into the curve settles on when it is stable.

        Raises :class:`ConvergenceError` when no equilibrium is found inside the geometry table."""
        V = check_speed(V)
        curve = check_curve(curve)
        q = np.zeros(N_BOGIE_STATE) if guess is None else check_bogie_state(guess, "guess").copy()
        pos = np.array([0, 1, 4, 5, 8, 9])
        q[pos + 2] = 0.0

        def acc(x):                                 # positions in mm / mrad: unknowns of order 1
            s = q.copy()
            s[pos] = x * 1e-3
            return self.rhs(0.0, s, V, curve)[pos + 2]

        sol = root(acc, q[pos] * 1e3, method="hybr", tol=1e-14)
        q[pos] = sol.x * 1e-3
        tab = self.table
        inside = all(tab.contains(q[4 * i], q[4 * i + 1]) for i in (0, 1))
        if not (inside and np.all(np.isfinite(sol.fun)) and np.abs(sol.fun).max() < 1e-8):
            raise ConvergenceError(f"no steady state of the bogie found at V = {V:.4g} m/s in {curve!r} "
                                   f"(residual {np.abs(sol.fun).max():.3g}, {sol.message}); give a guess, or "
                                   "simulate the run into the curve")
        return q

    def jacobian(self, V, state=None, h=None, curve=None) -> np.ndarray:
        """Numerical Jacobian (12, 12) (central differences) of the RHS at ``state`` (default: centred)."""
        V = check_speed(V)
        q = np.zeros(N_BOGIE_STATE) if state is None else check_bogie_state(state, "state")
        h = np.tile([1e-6, 1e-6, 1e-4, 1e-4], 3) if h is None else np.broadcast_to(np.asarray(h, float), (12,))
        J = np.empty((N_BOGIE_STATE, N_BOGIE_STATE))
        for k in range(N_BOGIE_STATE):
            dq = np.zeros(N_BOGIE_STATE)
            dq[k] = h[k]
            J[:, k] = (self.rhs(0.0, q + dq, V, curve) - self.rhs(0.0, q - dq, V, curve)) / (2 * h[k])
        return J

    def eigenvalues(self, V) -> np.ndarray:
        """Eigenvalues [1/s] of the Jacobian of the centred bogie on tangent track, by decreasing real part."""
        lam = np.linalg.eigvals(self.jacobian(V))
        return lam[np.argsort(-lam.real)]

    def linear_critical_speed(self, V_range=(5.0, 150.0), n_scan=30, xtol=1e-3) -> float:
        """Hopf point [m/s]: the lowest speed in ``V_range`` where the largest real part of the
        eigenvalues of the centred bogie crosses zero (scan of ``n_scan`` speeds, then brentq).

        Raises :class:`ConvergenceError` when no crossing lies in V_range
        (:func:`railwear.wheelset.sweep.linear_critical_speed`)."""
        return linear_critical_speed(self, V_range, n_scan, xtol, what="bogie")

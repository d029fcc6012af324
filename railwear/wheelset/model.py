"""The wheelset model: equations of motion on the contact-geometry table, time
integration, linear stability and speed continuation.

The frames, creepages, load sharing and equations of motion are written out in
the docstring of :mod:`railwear.wheelset`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import ConvergenceError, GeometryError, ParameterError
from .irregular import check_track, check_track_range, track_state, track_table
from .params import GRAVITY, STATE_ATOL, WheelsetParams, _make_law, check_curve, check_speed, check_state, check_time_span
from .result import SimulationResult
from .sweep import SweepResult, classify_motion, linear_critical_speed, speed_sweep
from .table import _DY_CORE, _Y_CORE, MAX_TABLE_NODES, _geometry_table, _lateral_grid, _Table, symmetric_grid

__all__ = ["WheelsetModel", "SimulationResult", "SweepResult", "classify_motion"]


class WheelsetModel:
    """True's single wheelset on a contact-geometry table.

    Parameters
    ----------
    geometry : WheelRailGeometry, GeometryTable or any object with
        ``interpolate(y, yaw) -> ContactGeometry`` (or ``table``/``solve``).
        It is sampled once on a uniform (y, yaw) grid.
    params : WheelsetParams
    contact_law : "she" | "fastsim" | "exact" | callable(a, b, N, creepage)
    y_max, n_y : lateral range [m] (table covers [-y_max, y_max]) and points
    yaw_max, n_yaw : yaw range [rad] and points
    e_tape : lateral distance of the wheel tape circle from the wheelset
        centre [m]; default from the geometry's track set-up
        (flange_back_spacing / 2 - min wheel y), else ``params.e``
    r0 : spin radius [m] (Omega = V / r0); default the load-weighted mean
        rolling radius of the centred wheelset from the table (the nominal
        radius of the track set-up, ``geometry.setup.r0``, is not used here)
    y_core, dy_core : the lateral grid is refined to a spacing <= ``dy_core``
        [m] (25 um) inside ``|y| <= y_core`` [m] (0.5 mm, extended to the next
        coarse node), where the centred S1002/UIC60 wheel has two-point
        contact and contact events at 0.1-0.4 mm (see ``_Y_CORE``); the
        linearisation at y = 0 (eigenvalues) then does not depend on ``n_y``.
        ``dy_core=0`` gives the plain uniform grid.

    Attributes
    ----------
    device : the Warp device of the geometry (``geometry.device``; None, i.e.
        Warp's default device, for a geometry object without one): the creep
        tables and the patch solves of the model run there.
    table : the contact-geometry table (y, yaw grid).
    r0 : spin radius [m].
    e_tape : lateral distance of the tape circle from the wheelset centre [m].
    """

    def __init__(self, geometry, params: WheelsetParams = WheelsetParams(), contact_law="she", *,
                 y_max=0.012, n_y=241, yaw_max=0.012, n_yaw=5, e_tape=None, r0=None,
                 y_core=_Y_CORE, dy_core=_DY_CORE):
        if not isinstance(params, WheelsetParams):
            raise ParameterError(f"params must be a WheelsetParams, got {type(params).__name__}")
        for name, val, lo in (("y_max", y_max, 0.0), ("yaw_max", yaw_max, 0.0)):
            if not (np.isfinite(val) and val > lo):
                raise ParameterError(f"{name} must be > 0, got {val!r}")
        if int(n_y) < 3 or int(n_yaw) < 2:
            raise ParameterError(f"n_y must be >= 3 and n_yaw >= 2, got {n_y}, {n_yaw}")
        if int(n_y) * int(n_yaw) > MAX_TABLE_NODES:
            raise ParameterError(f"n_y x n_yaw = {int(n_y)} x {int(n_yaw)} table nodes exceeds {MAX_TABLE_NODES} "
                                 "(about 3 ms of geometry per node on one CPU core); use a coarser table")
        self.geometry = geometry
        self.params = params
        self.device = getattr(geometry, "device", None)
        for name, val in (("y_core", y_core), ("dy_core", dy_core)):
            if not (np.isfinite(val) and val >= 0):
                raise ParameterError(f"{name} must be >= 0 m, got {val!r}")
        y_grid = _lateral_grid(float(y_max), int(n_y), float(y_core), float(dy_core))
        yaw_grid = symmetric_grid(float(yaw_max), int(n_yaw))
        gy, gp, cg = _geometry_table(geometry, y_grid, yaw_grid)
        self.table = _Table(gy, gp, cg, params)
        self.K = self.table.K
        self.law_name, self._law = _make_law(contact_law, params, self.device)
        if e_tape is None:
            e_tape = params.e
            setup = getattr(geometry, "setup", None)
            wheel = getattr(geometry, "wheel", None)
            if setup is not None and wheel is not None and hasattr(setup, "flange_back_spacing"):
                e_tape = 0.5 * float(setup.flange_back_spacing) - float(np.min(wheel.y))
            sides = getattr(geometry, "e_tapes", None)
            if sides is not None and abs(sides[0] - sides[1]) > 1e-9:
                raise ParameterError(f"the wheels' tape circles lie at {sides[0]:.6g} and {sides[1]:.6g} m from the "
                                     "wheelset centre (flange backs of their own); the model takes one: give e_tape")
        self.e_tape = float(e_tape)
        self._sw = np.array([-1.0, 1.0])[None, :, None]   # (1,2,1)
        if r0 is None:
            # load-weighted mean rolling radius of the centred wheelset (the
            # centred S1002/UIC60 1:40 wheel may touch at two points)
            g0 = self.table.interpolate(np.zeros(1), np.zeros(1))
            valid0 = g0["valid"]
            w = self._vertical_shares(g0, valid0, np.where(valid0, np.cos(g0["angle"]), 1.0))[0]
            r0 = float(np.sum(w * g0["radius"][0]) / np.sum(w))
        if not (np.isfinite(r0) and r0 > 0):
            raise ParameterError(f"r0 must be > 0, got {r0!r}")
        self.r0 = float(r0)

    # ------------------------------------------------------------------
    def with_params(self, **changes) -> "WheelsetModel":
        """A copy of the model with some parameters changed (same geometry table and law).

        E and nu enter the tabulated Hertz constants: changing them needs a new model."""
        if "E" in changes or "nu" in changes:
            raise ParameterError("E and nu set the tabulated Hertz constants; build a new WheelsetModel "
                                 "with the new WheelsetParams instead of with_params")
        new = object.__new__(WheelsetModel)
        new.__dict__.update(self.__dict__)
        new.params = replace(self.params, **changes)
        new.law_name, new._law = _make_law(self._law if self.law_name not in ("she", "fastsim", "exact")
                                           else self.law_name, new.params, self.device)
        return new

    # ------------------------------------------------------------------
    def contact_state(self, states, V, curve=None, track=None, x=None):
        """Contacts, creepages and forces at states (n, 4) and speed V (vectorised), on tangent
        track or in the steady ``curve`` (:class:`~railwear.wheelset.Curve`), on the ideal track
        or on ``track`` (a :class:`~railwear.track.TrackInput`) at the positions ``x`` (n,) [m].

        Returns a dict of arrays; see :mod:`railwear.wheelset`, docs/theory/curving.md and
        docs/theory/track.md (on a track the table is read at the position relative to the
        rails; ``g["roll"]`` is the roll relative to the track).
        """
        p = self.params
        curve = check_curve(curve)
        X = np.atleast_2d(np.asarray(states, float))
        y, psi, yd, pd = X[:, 0], X[:, 1], X[:, 2], X[:, 3]
        pdr = pd
        tr = self._track_states(track, x, X.shape[0])
        if tr is not None:       # relative to the displaced rails
            y, psi, yd, pdr = y - tr[:, 0], psi - tr[:, 1], yd - V * tr[:, 1], pd - V * tr[:, 2]
        g = self.table.interpolate(y, psi)
        sw = self._sw
        valid = g["valid"]
        d = g["angle"]
        r = g["radius"]
        cd, sd = np.cos(d), np.sin(d)
        cd = np.where(valid, cd, 1.0)
        Q = p.Q
        Qc = self._vertical_shares(g, valid, cd)    # vertical share [N]
        load = valid & (Qc > 1e-9 * Q)
        N0 = np.where(load, Qc / cd, 0.0)
        n13 = np.cbrt(N0)
        a = g["a1"] * n13
        b = g["b1"] * n13
        # creepages
        Om = V / self.r0
        l = sw * (self.e_tape + g["y_wheel"])
        phidot = g["roll_y"] * yd + g["roll_psi"] * pdr
        pdz = pd if curve is None else pd + V * curve.curvature     # absolute yaw rate in a curve
        xi = (V - Om * r - l * pdz[:, None, None]) / V
        eta = (yd[:, None, None] - r * phidot[:, None, None] - Om * r * psi[:, None, None]) / (V * cd)
        phi = (pdz[:, None, None] * cd - sw * Om * sd) / V
        cr = np.stack([xi, eta, phi], axis=-1)
        cr = np.where(load[..., None], cr, 0.0)
        Fx = np.zeros_like(N0)
        Fy = np.zeros_like(N0)
        Mz = np.zeros_like(N0)
        if np.any(load):
            fx, fy, mz = self._law(a[load], b[load], N0[load], cr[load])
            Fx[load] = fx
            Fy[load] = fy
            Mz[load] = mz
        Nrep = np.where(load, (Qc - sw * Fy * sd) / cd, 0.0)
        # generalised forces (creep parts) and normal-force lateral resultant
        ry = g["roll_y"][:, None, None]
        rp = g["roll_psi"][:, None, None]
        Qy_creep = (Fy * (1.0 - r * ry) / cd).sum(axis=(1, 2))
        Qy_norm = (-sw * Qc * np.tan(d)).sum(axis=(1, 2))
        Qp_creep = (-l * Fx + Mz * cd - Fy * r * rp / cd).sum(axis=(1, 2))
        P_diss = -V * (Fx * xi + Fy * eta + Mz * phi).sum(axis=(1, 2))
        T_axle = (r * Fx + psi[:, None, None] * r * Fy / cd + sw * Mz * sd).sum(axis=(1, 2))
        F_pull = -Fx.sum(axis=(1, 2))
        P_drive = V * F_pull + Om * T_axle
        if curve is not None:     # the frame turns the wheelset at V kappa against the creep yaw moment
            P_drive = P_drive - V * curve.curvature * (-l * Fx + Mz * cd).sum(axis=(1, 2))
        if tr is not None:        # P_diss = P_drive - (ydot Qy_creep + psidot Qp_creep), absolute velocities
            P_drive = P_drive + V * (tr[:, 1] * Qy_creep - tr[:, 2] * (Fy * r * rp / cd).sum(axis=(1, 2)))
        return dict(g=g, valid=load, creepage=cr, Fx=Fx, Fy=Fy, Mz=Mz, N=Nrep, N0=N0, Qc=Qc,
                    a=a, b=b, Qy_creep=Qy_creep, Qy_norm=Qy_norm, Qp_creep=Qp_creep,
                    phidot=phidot, P_diss=P_diss, P_drive=P_drive, Omega=Om)

    def _track_states(self, track, x, n):
        """(n, 5) track states (y_t, y_t', y_t'', phi_t, phi_t') at the positions ``x`` (n,) [m]
        of ``track`` (None: the ideal track, returns None)."""
        track = check_track(track)
        if track is None:
            return None
        if x is None:
            raise ParameterError("contact_state on a track needs x, the positions [m] of the states on it")
        xa = np.broadcast_to(np.asarray(x, float), (n,))
        if not np.all(np.isfinite(xa)):
            raise ParameterError("x must be finite [m]")
        check_track_range([track], np.zeros(n, np.int32), np.zeros(n), xa, 0.0, 0.0)
        return track_state(*self._track_coef(track), xa)

    def _track1(self, track, x):
        """The track state (y_t, y_t', y_t'', phi_t, phi_t') at x [m], in Python floats (the
        arithmetic of :func:`railwear.wheelset.irregular.track_state`)."""
        coef, dx = self._track_coef(track)
        if not -1e-9 * max(1.0, track.length) <= x <= track.length * (1 + 1e-9) + 1e-9:
            check_track_range([check_track(track)], np.zeros(1, np.int32), np.zeros(1), np.array([x]), 0.0, 0.0)
        i = min(max(int(math.floor(x / dx)), 0), coef.shape[0] - 1)
        u = x - dx * i
        c0, c1, c2, c3, d0, d1, d2, d3 = coef[i].tolist()
        return (((c0 * u + c1) * u + c2) * u + c3, (3.0 * c0 * u + 2.0 * c1) * u + c2, 6.0 * c0 * u + 2.0 * c1,
                ((d0 * u + d1) * u + d2) * u + d3, (3.0 * d0 * u + 2.0 * d1) * u + d2)

    def _track_coef(self, track):
        """(coefficients (n_cells, 8), dx) of ``track`` (the last one is kept)."""
        c = self.__dict__.get("_track_c")
        if c is None or c[0] is not track:
            coef, dx = track_table([track])
            c = (track, coef[0], dx)
            self.__dict__["_track_c"] = c
        return c[1], c[2]

    def _vertical_shares(self, g, valid, cd):
        """Vertical share ``Q_c = N_c cos delta_c`` [N] of each contact, (n, 2, K).

        Each wheel carries the load ``Q``, shared by a common vertical approach
        ``D`` of the wheel (Newton on the convex ``sum_c N_c cos delta_c = Q``);
        ``g`` are the interpolated table fields, ``cd`` the cosines of the
        contact angles (1 where a contact is invalid)."""
        Q = self.params.Q
        kh = np.where(valid, g["kh"], 0.0)
        gap = np.where(valid, g["gap"], np.inf)
        ceff = kh * cd ** 2.5                         # N_c cos d_c = ceff (D - g)^1.5
        gmin = gap.min(axis=2, keepdims=True)
        imin = np.argmin(gap, axis=2)[..., None]
        c0 = np.take_along_axis(ceff, imin, axis=2)
        D = gmin + (Q / np.maximum(c0, 1e-300)) ** (2.0 / 3.0)   # upper bound (convex, Newton from the right)
        for _ in range(30):
            pen = np.clip(D - gap, 0.0, None)
            f = (ceff * pen ** 1.5).sum(axis=2, keepdims=True) - Q
            df = (1.5 * ceff * np.sqrt(pen)).sum(axis=2, keepdims=True)
            step = f / np.maximum(df, 1e-300)
            D = D - step
            if np.all(np.abs(step) < 1e-13):
                break
        pen = np.clip(D - gap, 0.0, None)
        Qc = ceff * pen ** 1.5                        # vertical share [N]
        return Qc

    def _forces1(self, q, V, wz=None, tr=None):
        """Scalar fast path of :meth:`contact_state` for the RHS (same equations, Python
        floats over the few active contacts): (Q_y creep + normal, Q_psi creep, (phi_y, phi_psi)).
        ``wz``: the yaw rate V kappa [rad/s] of the frame in a curve (None: tangent track);
        ``tr``: the track state (y_t, y_t', y_t'', phi_t, phi_t') (None: the ideal track)."""
        p = self.params
        tab = self.table
        ix = tab.idx
        y, psi, yd, pd = (float(v) for v in q)
        pdz = pd if wz is None else pd + wz           # absolute yaw rate (creepages xi, phi)
        pdr = pd
        if tr is not None:                            # relative to the displaced rails
            y, psi, yd, pdr = y - tr[0], psi - tr[1], yd - V * tr[1], pd - V * tr[2]
        ws, f, wsum = tab.interp1(y, psi)
        roll_y, roll_p = float(ws[2]), float(ws[3])
        act = np.flatnonzero(wsum > 1e-12)
        sub = f[:, act].tolist()
        wl = wsum[act].tolist()
        K = self.K
        wheel = [int(k) // K for k in act]
        gap = [g + (1.0 - w) * tab.gap_big for g, w in zip(sub[ix["gap"]], wl)]
        ang = sub[ix["angle"]]
        rad = sub[ix["radius"]]
        yw = sub[ix["y_wheel"]]
        a1 = sub[ix["a1"]]
        b1 = sub[ix["b1"]]
        kh = sub[ix["kh"]]
        n = len(act)
        cd = [math.cos(d) for d in ang]
        sd = [math.sin(d) for d in ang]
        Q = p.Q
        Qc = [0.0] * n
        for w in (0, 1):
            idx = [k for k in range(n) if wheel[k] == w]
            if not idx:
                raise GeometryError(f"no contact on wheel {w} at y = {y:.4g} m, psi = {psi:.4g} rad")
            if len(idx) == 1:
                Qc[idx[0]] = Q
                continue
            ce = [kh[k] * cd[k] ** 2.5 for k in idx]
            gg = [gap[k] for k in idx]
            k0 = min(range(len(idx)), key=gg.__getitem__)
            D = gg[k0] + (Q / max(ce[k0], 1e-300)) ** (2.0 / 3.0)
            for _ in range(50):
                fv = -Q
                df = 0.0
                for c_, g_ in zip(ce, gg):
                    pen = D - g_
                    if pen > 0:
                        sq = math.sqrt(pen)
                        fv += c_ * pen * sq
                        df += 1.5 * c_ * sq
                step = fv / max(df, 1e-300)
                D -= step
                if abs(step) < 1e-14:
                    break
            for k, c_, g_ in zip(idx, ce, gg):
                pen = D - g_
                Qc[k] = c_ * pen ** 1.5 if pen > 0 else 0.0
        Om = V / self.r0
        et = self.e_tape
        she = self.law_name == "she"
        if she:
            G, mu = p.G, p.mu
            l0, dl, kc = tab.kc_l0, tab.kc_dl, tab.kc_list
            nk = len(kc[0]) - 1
        Qyw = [0.0, 0.0]      # per wheel, then left + right (exactly odd under the mirror, as the kernel)
        Qpw = [0.0, 0.0]
        rows = []
        for k in range(n):
            if Qc[k] <= 1e-9 * Q:
                continue
            s = 1.0 if wheel[k] == 1 else -1.0
            c, sn, r = cd[k], sd[k], rad[k]
            N0 = Qc[k] / c
            l = s * (et + yw[k])
            xi = (V - Om * r - l * pdz) / V
            eta = (yd - r * (roll_y * yd + roll_p * pdr) - Om * r * psi) / (V * c)
            sp = (pdz * c - s * Om * sn) / V
            n13 = N0 ** (1.0 / 3.0)
            a = a1[k] * n13
            b = b1[k] * n13
            if she:
                u = (math.log(a / b) - l0) / dl
                i0 = min(max(int(u), 0), nk - 1)
                t = min(max(u - i0, 0.0), 1.0)
                c11, c22, c23, c33 = (cf[i0] + t * (cf[i0 + 1] - cf[i0]) for cf in kc)
                c2 = a * b
                cc = math.sqrt(c2)
                Fx = -G * c2 * c11 * xi
                Fy = -G * c2 * (c22 * eta + cc * c23 * sp)
                Mz = G * c2 * cc * (c23 * eta - cc * c33 * sp)
                F = math.hypot(Fx, Fy)
                zz = F / (mu * N0)
                fac = (1.0 - zz / 3.0 + zz * zz / 27.0) if zz < 3.0 else 1.0 / zz
                Fx *= fac
                Fy *= fac
                Mz *= fac
                Qyw[wheel[k]] += Fy * (1.0 - r * roll_y) / c - s * Qc[k] * sn / c
                Qpw[wheel[k]] += -l * Fx + Mz * c - Fy * r * roll_p / c
            else:
                rows.append((a, b, N0, xi, eta, sp, s, c, sn, r, l, Qc[k]))
        Qy = Qyw[0] + Qyw[1]
        Qp = Qpw[0] + Qpw[1]
        if rows:
            R = np.array(rows)
            Fx, Fy, Mz = self._law(R[:, 0], R[:, 1], R[:, 2], R[:, 3:6])
            s, c, sn, r, l, qc = R[:, 6], R[:, 7], R[:, 8], R[:, 9], R[:, 10], R[:, 11]
            Qy = float(np.sum(Fy * (1.0 - r * roll_y) / c - s * qc * sn / c))
            Qp = float(np.sum(-l * Fx + Mz * c - Fy * r * roll_p / c))
        return Qy, Qp, (roll_y, roll_p)

    def rhs(self, t, q, V, curve=None, track=None, x0=0.0):
        """Right-hand side dq/dt of the equations of motion (:mod:`railwear.wheelset`), on
        tangent track or in the steady ``curve`` (docs/theory/curving.md), on the ideal track or
        on ``track`` (a :class:`~railwear.track.TrackInput`) at x = ``x0`` + V t [m]
        (docs/theory/track.md: the suspension holds to the design track)."""
        p = self.params
        y, psi, yd, pd = q
        curve = check_curve(curve)
        wz = None if curve is None else V * curve.curvature
        tr = None if track is None else self._track1(track, float(x0) + V * float(t))
        Qy, Qp, phidot = self._forces1(q, V, wz, tr)   # phidot: (phi_y, phi_psi)
        Fy = Qy - p.k_lat * y - p.c_y * yd
        if curve is not None:                      # unbalanced lateral acceleration of the track frame
            Fy -= p.m * curve.lateral_acceleration_y(V)
        if tr is not None:                         # the gravity component of the track's roll phi_t
            Fy -= p.m * self._roll_acceleration(V, curve, tr[3])
        yr = y if tr is None else y - tr[0]
        if p.flange_spring:
            over = abs(yr) - p.flange_delta
            if over > 0:
                Fy -= p.flange_k0 * over * math.copysign(1.0, yr)
        M = Qp - p.k_yaw * psi - p.c_psi * pd
        if p.gyro:
            IO = p.I_y * (V / self.r0)
            gy = IO * phidot[0]                    # I_y Omega phi_y
            Fy -= gy * (pd if wz is None else pd + wz)
            M += gy * yd if tr is None else gy * (yd - V * tr[1]) + IO * V * tr[4]
        return np.array([yd, pd, Fy / p.m, M / p.I_z])

    @staticmethod
    def _roll_acceleration(V, curve, phi_t):
        """Change [m/s^2] of the unbalanced lateral acceleration along +y when the plane of the
        rails rolls by ``phi_t`` [rad] beyond the curve's cant (docs/theory/track.md)."""
        cph, sph = math.cos(phi_t) - 1.0, math.sin(phi_t)
        if curve is None:
            return -GRAVITY * sph
        kap, ct, gs = curve.curvature, math.cos(curve.cant_angle), curve.side * GRAVITY * math.sin(curve.cant_angle)
        return V * V * kap * (ct * cph - gs * sph / GRAVITY) - gs * cph - GRAVITY * ct * sph

    # ------------------------------------------------------------------
    def simulate(self, V, t_span, initial_state, *, method="LSODA", max_step=2e-3, t_eval=None,
                 rtol=1e-4, atol=None, dt_out=None, curve=None, track=None, x0=0.0) -> SimulationResult:
        """Integrate the wheelset from ``initial_state`` over ``t_span`` [s] at speed V [m/s],
        on tangent track or in the steady ``curve`` (a :class:`~railwear.wheelset.Curve`; for a
        batch, one Curve or a sequence of one per trajectory), on the ideal track or on the
        irregular ``track`` (a :class:`~railwear.track.TrackInput`; for a batch, one or a
        sequence of one (or None) per trajectory) at x = ``x0`` + V t [m]
        (docs/theory/track.md; every x over ``t_span`` must lie on the track).

        ``method`` is any :func:`scipy.integrate.solve_ivp` method (LSODA by
        default, stiff-capable; ``max_step`` [s] keeps it from stepping over
        contact jumps).  ``rtol`` and ``atol`` (default
        (1e-7 m, 1e-7 rad, 1e-5 m/s, 1e-5 rad/s) times rtol/1e-4) set the
        error control; on S1002/UIC60 the hunting amplitude changes by 0.1 %
        between rtol = 1e-4 and 1e-6, by 1 % at rtol = 1e-3.  Output at ``t_eval``, or every ``dt_out`` [s], or at
        the integrator's steps.  Stops with :class:`ConvergenceError` if the
        wheelset leaves the geometry table (derailment or a too small
        ``y_max``/``yaw_max``) or the integrator fails.

        A batch (``initial_state`` of shape (n, 4) and/or ``V`` of shape (n,))
        or ``method="dopri5"`` runs the kernel-backed engine of
        :mod:`railwear.wheelset.batch` (Dormand-Prince 5(4) per trajectory, on
        ``self.device``) and returns a ``BatchSimulationResult`` (arrays with a
        leading trajectory axis; a SimulationResult for one state and speed).
        """
        from .batch import is_batch, simulate_batch
        if is_batch(V, initial_state, method, curve, track):
            return simulate_batch(self, V, t_span, initial_state, method=method, max_step=max_step,
                                  t_eval=t_eval, rtol=rtol, atol=atol, dt_out=dt_out, curve=curve,
                                  track=track, x0=x0)
        V = check_speed(V)
        curve = check_curve(curve)
        track = check_track(track)
        q0 = check_state(initial_state)
        t0, t1, t_eval = check_time_span(t_span, t_eval, dt_out)
        if max_step is None or not max_step > 0:
            raise ParameterError(f"max_step must be > 0 s, got {max_step!r}")
        try:
            x0 = float(x0)
        except (TypeError, ValueError):
            raise ParameterError(f"x0 must be a distance [m], got {x0!r}") from None
        if not math.isfinite(x0):
            raise ParameterError(f"x0 must be finite [m], got {x0!r}")
        tab = self.table
        rel = q0[:2].copy()
        if track is not None:
            check_track_range([track], np.zeros(1, np.int32), np.array([V]), np.array([x0]), t0, t1)
            rel -= track_state(*self._track_coef(track), x0 + V * t0)[:2]
        if not tab.contains(rel[0], rel[1]):
            on = " relative to the track" if track is not None else ""
            raise ParameterError(
                f"initial state (y={rel[0]:.4g} m, psi={rel[1]:.4g} rad{on}) lies outside the geometry table "
                f"(|y| <= {tab.y[-1]:.4g} m, |psi| <= {tab.yaw[-1]:.4g} rad)")

        def leave(t, q, V, curve, track, x0):
            r = (q[0], q[1])
            if track is not None:
                ts = track_state(*self._track_coef(track), x0 + V * t)
                r = (q[0] - ts[0], q[1] - ts[1])
            return min(tab.y[-1] - abs(r[0]), tab.yaw[-1] - abs(r[1]))
        leave.terminal = True
        if atol is None:
            atol = np.array(STATE_ATOL) * (rtol / 1e-4)
        kw = dict(method=method, t_eval=t_eval, args=(V, curve, track, x0), rtol=rtol, atol=atol, events=leave,
                  max_step=max_step)
        sol = solve_ivp(self.rhs, (t0, t1), q0, **kw)
        if sol.status == 1 and len(sol.t_events[0]):
            raise ConvergenceError(
                f"the wheelset left the geometry table at t = {sol.t_events[0][0]:.4g} s "
                f"(V = {V:.4g} m/s): derailment or flange climb; increase y_max/yaw_max of the "
                "WheelsetModel or lower the speed")
        if sol.status < 0:
            raise ConvergenceError(f"the ODE integration failed at V = {V:.4g} m/s: {sol.message}; "
                                   "try method='Radau' or a smaller max_step")
        return self._result(V, sol.t, sol.y.T, sol.message, sol.nfev, curve, track, x0)

    def _result(self, V, t, X, status="", nfev=0, curve=None, track=None, x0=0.0) -> SimulationResult:
        cs = self.contact_state(X, V, curve, track, None if track is None else x0 + V * np.asarray(t))
        g = cs["g"]
        return SimulationResult(
            V=V, t=t, states=X, valid=cs["valid"], creepages=cs["creepage"], normal_force=cs["N"],
            creep_force=np.stack([cs["Fx"], cs["Fy"], cs["Mz"]], axis=-1),
            s_wheel=np.where(cs["valid"], g["s_wheel"], 0.0),
            s_rail=np.where(cs["valid"], g["s_rail"], 0.0),
            y_wheel=np.where(cs["valid"], g["y_wheel"], 0.0),
            angle=np.where(cs["valid"], g["angle"], 0.0),
            radius=np.where(cs["valid"], g["radius"], 0.0),
            a=cs["a"], b=cs["b"], roll=g["roll"], P_diss=cs["P_diss"], P_drive=cs["P_drive"],
            status=status, nfev=int(nfev))

    # ------------------------------------------------------------------
    def jacobian(self, V, state=None, h=None) -> np.ndarray:
        """Numerical Jacobian (central differences) of the RHS at ``state`` (default: centred)."""
        V = check_speed(V)
        q = np.zeros(4) if state is None else check_state(state, "state")
        if h is None:
            h = np.array([1e-6, 1e-6, 1e-4, 1e-4])
        J = np.empty((4, 4))
        for k in range(4):
            dq = np.zeros(4)
            dq[k] = h[k]
            J[:, k] = (self.rhs(0.0, q + dq, V) - self.rhs(0.0, q - dq, V)) / (2 * h[k])
        return J

    def eigenvalues(self, V) -> np.ndarray:
        """Eigenvalues [1/s] of the Jacobian at the centred position, sorted by decreasing real part."""
        lam = np.linalg.eigvals(self.jacobian(V))
        return lam[np.argsort(-lam.real)]

    def linear_critical_speed(self, V_range=(5.0, 150.0), n_scan=30, xtol=1e-3) -> float:
        """Hopf point [m/s] of the centred wheelset in ``V_range``
        (:func:`railwear.wheelset.sweep.linear_critical_speed`)."""
        return linear_critical_speed(self, V_range, n_scan, xtol)

    def speed_sweep(self, V_values, **kw) -> SweepResult:
        """Continuation in V up (and down) through ``V_values`` [m/s]
        (:func:`railwear.wheelset.sweep.speed_sweep`, which lists the keywords)."""
        return speed_sweep(self, V_values, **kw)

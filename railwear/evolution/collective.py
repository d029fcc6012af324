"""Load collectives: the wear rate of a weighted set of running conditions.

A wheel in service runs on tangent track and in curves, at several speeds, on
track of some quality, in varying friction. A load collective describes this
as a set of :class:`LoadCase` s, each a running condition (speed, steady curve
with its superelevation, track irregularities, friction coefficient) with its
share ``weight`` of the running distance. The wear rate per metre run of the
route is the distance-weighted sum of the cases' rates (docs/theory/collective.md):

    dw/dd = sum_c  w_c  F_c(w),        sum_c w_c = 1,

with ``F_c = law_c.depth_rate(P_c, V_c, C) / V_c`` the rate of case ``c`` alone
(:class:`railwear.evolution.PowerOperator`). :class:`CollectiveOperator` is
that operator on the real chain: at every evaluation it builds the worn
profile, its contact geometry and one wheelset model per friction coefficient,
and runs the cases of each friction coefficient together in one
:func:`railwear.wear.mean_wear_powers` (each case in its own curve, on its own
irregularity realisation, at its own speed; the result of each case is that of
its own :func:`railwear.wear.mean_wear_power`).

The wear of the wheel is the mean of the left and the right wheel (as
:func:`railwear.wear.mean_wear_power` gives it): traffic in both directions, so
that both wheels see the outer rail of a curve; the wear of each wheel on its
own is not modelled. With ``vehicle="bogie"`` (:class:`WearOperator`) every case
runs Cooperrider's bogie, and the wear is the mean over its four wheels (both
wheelsets, both sides): in service each wheelset leads in one running direction
and trails in the other.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, replace

import numpy as np

from .._timing import timed
from ..errors import ConvergenceError, ParameterError
from ..track import Irregularities
from ..wear import ATTRACTORS, Averaging, mean_wear_power, mean_wear_powers
from .sides import mean_sides
from ..wheelset import GRAVITY, Curve, check_speed
from .operators import Evaluation
from .wear_operator import MEMBER_INFO, WearOperator, phase_window

__all__ = ["LoadCase", "CollectiveOperator", "balanced_superelevation", "BALANCED_CANT_LIMIT", "CASE_INFO",
           "TRACK_DX"]

#: Largest superelevation [m] :func:`balanced_superelevation` gives (over the 1.5 m cant base):
#: 160 mm, the recommended limit of EN 13803 for ballasted track with mixed traffic.
BALANCED_CANT_LIMIT = 0.16

#: Grid step [m] of a case's irregularity realisation (an eighth of the shortest default
#: wavelength, 3 m: the interpolation error below 1e-4 of that wave's amplitude).
TRACK_DX = 0.375

#: The per-case entries of a :class:`CollectiveOperator` evaluation's ``info`` (arrays (n_cases,),
#: ``case_power`` and ``case_rate`` (n_cases, n)); units in :meth:`CollectiveOperator.power`.
CASE_INFO = ("case_weight", "case_time_share", "case_speed", "case_radius", "case_side", "case_superelevation",
             "case_lateral_acceleration", "case_mu", "case_seed", "case_line_power", "case_converged",
             "case_t_total", "case_motion_code", "case_attractor_code", "case_amplitude", "case_y_mean",
             "case_flange_fraction", "case_share_centred", "case_share_tread", "case_share_flange",
             "case_spread_l2", "case_power", "case_rate")


def balanced_superelevation(radius, V, *, cant_base=1.5, limit=BALANCED_CANT_LIMIT) -> float:
    """The superelevation [m] of zero unbalanced lateral acceleration at speed ``V`` [m/s], at most ``limit``.

    ``tan(theta) = V^2 / (g R)`` (docs/theory/curving.md: ``V^2/R cos(theta) - g sin(theta) = 0``),
    ``h = cant_base sin(theta)`` over ``cant_base`` [m]; 0 on tangent track (``radius`` inf).
    Above ``limit`` [m] (default :data:`BALANCED_CANT_LIMIT`) the cant is cut to it and the
    case runs with a cant deficiency.
    """
    R = float(radius)
    V = check_speed(V)
    if not R > 0:
        raise ParameterError(f"radius must be > 0 m (inf: tangent track), got {radius!r}")
    if math.isinf(R):
        return 0.0
    h = float(cant_base) * math.sin(math.atan(V * V / (GRAVITY * R)))
    return min(h, float(limit))


@dataclass(frozen=True)
class LoadCase:
    """One running condition of a load collective.

    Attributes
    ----------
    weight : float
        Share of the running distance [-] (> 0; :class:`CollectiveOperator`
        normalises the weights by their sum).
    V : float
        Speed [m/s].
    curve : Curve or None
        The steady curve (:class:`railwear.wheelset.Curve`); None: tangent track.
    irregularities : Irregularities or None
        The track irregularity spectrum (:class:`railwear.track.Irregularities`);
        None: the perfect track.
    seed : int
        Seed of the irregularity realisation.
    mu : float or None
        Friction coefficient [-] (None: the vehicle's, ``WheelsetParams.mu``).
    name : str
        A label.
    """

    weight: float = 1.0
    V: float = 40.0
    curve: Curve | None = None
    irregularities: Irregularities | None = None
    seed: int = 0
    mu: float | None = None
    name: str = ""

    def __post_init__(self):
        try:
            wgt = float(self.weight)
        except (TypeError, ValueError):
            raise ParameterError(f"LoadCase.weight must be a number, got {self.weight!r}") from None
        if not (math.isfinite(wgt) and wgt > 0):
            raise ParameterError(f"LoadCase.weight must be finite and > 0, got {self.weight!r}")
        object.__setattr__(self, "weight", wgt)
        object.__setattr__(self, "V", check_speed(self.V))
        if self.curve is not None and not isinstance(self.curve, Curve):
            raise ParameterError(f"LoadCase.curve must be a railwear.wheelset.Curve or None, got {self.curve!r}")
        if self.irregularities is not None and not isinstance(self.irregularities, Irregularities):
            raise ParameterError("LoadCase.irregularities must be a railwear.track.Irregularities or None, got "
                                 f"{self.irregularities!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError(f"LoadCase.seed must be a non-negative integer, got {self.seed!r}")
        if self.mu is not None:
            mu = float(self.mu)
            if not (math.isfinite(mu) and 0 < mu < 1.5):
                raise ParameterError(f"LoadCase.mu must lie in (0, 1.5), got {self.mu!r}")
            object.__setattr__(self, "mu", mu)

    @property
    def label(self) -> str:
        """``name``, else a description (``"R = 500 m right, 30 m/s"``)."""
        if self.name:
            return self.name
        c = self.curve
        where = "tangent" if c is None or math.isinf(c.radius) else f"R = {c.radius:g} m {c.direction}"
        return f"{where}, {self.V:g} m/s"


def run_span(power_kw) -> float:
    """The longest time [s] one mean of the wear power runs: ``t_transient + t_max`` of the
    averaging in ``power_kw`` (options of :func:`railwear.wear.mean_wear_power`; default
    :class:`railwear.wear.Averaging`'s)."""
    avg = power_kw.get("averaging")
    avg = avg if isinstance(avg, Averaging) else Averaging()
    return float(power_kw.get("t_transient") or avg.t_transient) + float(power_kw.get("t_max") or avg.t_max)


def case_track(case, span, track_dx=TRACK_DX):
    """The irregular track of a :class:`LoadCase` (None on the perfect track): its spectrum realised
    once, from its seed, on a grid of ``track_dx`` [m] over the longest distance a run of ``span``
    [s] covers, ``V span`` plus 10 % (and four grid steps)."""
    if case.irregularities is None:
        return None
    return case.irregularities.realise(1.1 * case.V * span + 4 * float(track_dx), float(track_dx), case.seed)


def _supports(name) -> bool:
    return name in inspect.signature(mean_wear_power).parameters


class CollectiveOperator(WearOperator):
    """The wear-speed operator of a load collective on the real chain.

    ``F(d, w) = sum_c w_c law_c.depth_rate(P_c, V_c, C) / V_c`` with the
    normalised weights ``w_c`` and ``P_c`` the time-mean power of case ``c``
    (module docstring). Each evaluation builds the worn profile and its
    geometry once, one :class:`railwear.wheelset.WheelsetModel` per distinct
    friction coefficient, and runs the cases of one friction coefficient (and, cell by
    cell, one wear law) in one :func:`railwear.wear.mean_wear_powers`: every chunk one
    batched engine call and one batch of patches for the members of all its cases. The
    cases of other friction run as separate groups (the model's dynamics and patches
    carry one ``mu``).

    Parameters
    ----------
    wheel, rail, setup, params
        As :class:`WearOperator` (``params.mu`` is the friction of cases with
        ``mu`` None).
    cases : sequence of LoadCase
        At least one.
    law : WearLaw or sequence of WearLaw
        One law for all cases or one per case (the KTH law carries the
        friction coefficient).
    track_dx : float
        Grid step [m] of the irregularity realisations (default :data:`TRACK_DX`).
    **kw
        The options of :class:`WearOperator` (``contact_law``, ``geometry_kw``,
        ``model_kw``, ``power_kw``, ``conicity_amplitude``, ``contact_y``,
        ``device``, ``uniqueness_*``).

    Attributes
    ----------
    V : float
        The route's mean speed [m/s], ``1 / sum_c (w_c / V_c)`` (the running
        distance over the running time): ``power`` is the route's time-mean
        power and ``energy_rate = power / V``.
    weights, time_shares : ndarray (n_cases,)
        The normalised distance shares and the shares of running time
        ``(w_c / V_c) / sum_j (w_j / V_j)``.
    batched : bool
        True (default): the cases of a group in one batched run; False: one
        :func:`railwear.wear.mean_wear_power` per case (the reference; the same records).

    Notes
    -----
    A collective of one case equals :class:`WearOperator` at that case's speed
    and curve bit for bit (its weight is exactly 1). The irregularities of a
    case are realised once (seeded) over the longest distance a run covers,
    ``V_c (t_transient + t_max)`` plus 10 %. The uniqueness check of a case on
    irregular track runs the evaluation's own chunks (not ``uniqueness_kw``'s),
    so that its means are taken over the same stretch of track as the case's own.
    """

    def __init__(self, wheel, rail, setup, params, cases, law, *, track_dx=TRACK_DX, **kw):
        cases = tuple(cases)
        if not cases or not all(isinstance(c, LoadCase) for c in cases):
            raise ParameterError("CollectiveOperator: cases must be a non-empty sequence of LoadCase")
        laws = tuple(law) if isinstance(law, (list, tuple)) else (law,) * len(cases)
        if len(laws) != len(cases):
            raise ParameterError(f"CollectiveOperator: {len(laws)} wear laws for {len(cases)} cases; give one law "
                                 "or one per case")
        V0 = cases[0].V
        super().__init__(wheel, rail, setup, params, V0, laws[0], **kw)
        self.cases, self.laws = cases, laws
        self.batched = True
        wsum = math.fsum(c.weight for c in cases)
        self.weights = np.array([c.weight / wsum for c in cases])
        inv = self.weights / np.array([c.V for c in cases])
        self.time_shares = inv / inv.sum()
        self.V = V0 if all(c.V == V0 for c in cases) else float(1.0 / inv.sum())
        for what, need in (("curve", any(c.curve is not None for c in cases)),
                           ("track", any(c.irregularities is not None for c in cases))):
            if need and not _supports(what):
                raise ParameterError(f"CollectiveOperator: a case runs with a {what} but this mean_wear_power "
                                     f"takes no {what}= argument")
        avg = self.power_kw.get("averaging")
        avg = avg if isinstance(avg, Averaging) else Averaging()
        self._t_chunk = float(self.power_kw.get("t_chunk") or avg.t_chunk)
        span = run_span(self.power_kw)
        self.tracks = tuple(case_track(c, span, track_dx) for c in cases)

    def _case_kw(self, i) -> dict:
        """The running condition of case ``i`` as options of :func:`railwear.wear.mean_wear_power`
        (none on the perfect tangent track: the call is then the single-case operator's)."""
        kw = {}
        if self.cases[i].curve is not None:
            kw["curve"] = self.cases[i].curve
        if self.tracks[i] is not None:
            kw["track"] = self.tracks[i]
        return kw

    def _models(self, geo):
        """{mu: vehicle model} for the friction coefficients of the cases (one table build each; a
        :class:`~railwear.wheelset.WheelsetModel`, or the bogie on it, :meth:`WearOperator.vehicle_model`)."""
        out = {}
        for c in self.cases:
            mu = self.params.mu if c.mu is None else c.mu
            if mu not in out:
                p = self.params if mu == self.params.mu else replace(self.params, mu=mu)
                out[mu] = self.vehicle_model(geo, p)
        return out

    def _case_powers(self, models) -> list:
        """The :class:`~railwear.wear.WearPower` of every case: with :attr:`batched` one
        :func:`railwear.wear.mean_wear_powers` run per group of cases of one friction coefficient
        (one model) and, cell by cell, one wear law; else one :func:`railwear.wear.mean_wear_power`
        per case (the same numbers; on the CPU bit for bit, see :func:`~railwear.wear.mean_wear_powers`)."""
        mus = [self.params.mu if c.mu is None else c.mu for c in self.cases]
        laws = [self.laws[i] if self.cellwise else None for i in range(len(self.cases))]
        if not self.batched:
            return [mean_wear_power(models[mus[i]], c.V, wear_law=laws[i], wheels=self.wheels, **self.power_kw,
                                    **self._case_kw(i)) for i, c in enumerate(self.cases)]
        groups = []                                    # [(mu, law, [case indices])]
        for i in range(len(self.cases)):
            g = next((g for g in groups if g[0] == mus[i] and g[1] is laws[i]), None)
            if g is None:
                groups.append((mus[i], laws[i], [i]))
            else:
                g[2].append(i)
        wps = [None] * len(self.cases)
        for mu, law, idx in groups:
            runs = [{"V": self.cases[i].V, **self._case_kw(i)} for i in idx]
            for i, wp in zip(idx, mean_wear_powers(models[mu], runs, wear_law=law, wheels=self.wheels,
                                                   **self.power_kw)):
                wps[i] = wp
        return wps

    def power(self, d, w):
        """The route's time-mean power [W/m^2] on the reference grid, ``info``, and the cases' powers.

        Returns ``(P, info, P_cases)``: ``P = sum_c t_c P_c`` with the time shares ``t_c``;
        ``P_cases`` (n_cases, n) [W/m^2]. ``info`` holds the diagnostics of
        :meth:`WearOperator.power` (geometry, conicity, wheel measures), the route's
        :data:`MEAN_INFO` and :data:`ENSEMBLE_INFO` (``t_total`` the cases' sum [s]; ``converged``
        1 when every case converged; ``n_chunks``, ``rel_change``, ``spread_l2`` the largest;
        ``amplitude`` [m], ``flange_fraction`` and the attractor shares weighted by distance,
        so that ``share_flange`` is the share of the running distance on flange hunting;
        ``motion_code``, ``attractor_code`` those of the most distance), the members of all cases
        (:data:`MEMBER_INFO`, ``member_phase`` and ``member_case``, case after case) and
        :data:`CASE_INFO`: ``case_weight``, ``case_time_share`` [-], ``case_speed`` [m/s],
        ``case_radius`` [m] (inf: tangent), ``case_side`` (+1 right, -1 left, 0 tangent),
        ``case_superelevation`` [m], ``case_lateral_acceleration`` [m/s^2] (unbalanced, positive
        outward), ``case_mu`` [-], ``case_seed``, ``case_line_power`` [W/m] (power over the arc
        length), the convergence and motion of each case's mean, ``case_power`` [W/m^2] and
        ``case_rate`` [m/m] (n_cases, n); of the bogie also ``case_wheelset_power`` (n_cases, 2, n)
        [W/m^2], each case's power of the leading and the trailing wheelset.
        """
        worn, geo, models = self._chain(w, self._models)
        check = self._checks_at(d)
        where = f"d = {float(d) / 1e3:.6g} km"
        P_cases, cells, checks = [], [], []
        with timed(self.timings, "power"):
            wps = self._case_powers(models)
        for i, c in enumerate(self.cases):
            model = models[self.params.mu if c.mu is None else c.mu]
            wp = wps[i]
            P_cases.append(self._side_field(wp, "wheel_power", wp.power))
            if self.cellwise:
                cells.append(self._side_field(wp, "wheel_rate", wp.rate))
            if check:
                with timed(self.timings, "uniqueness"):
                    run_kw = self._case_kw(i)
                    if self.tracks[i] is not None:  # on irregular track the check's windows cover the same track
                        run_kw["t_chunk"] = self._t_chunk
                    checks.append(self.uniqueness_check(model, wp, where=f"{where}, case {c.label!r}", V=c.V,
                                                        run_kw=run_kw))
        with timed(self.timings, "diagnostics"):
            P_cases = np.array(P_cases)
            P = self.time_shares[0] * P_cases[0]
            for k in range(1, len(self.cases)):
                P = P + self.time_shares[k] * P_cases[k]
            info = self._route_info(wps)
            self.evaluation_log.append({"distance": float(d), **info})
            info.update(self._member_info(wps))
            info.update(self._case_info(wps, P_cases))
            if self.vehicle == "bogie":   # (n_cases, 2, n) each case's power of the leading and the trailing wheelset
                info["case_wheelset_power"] = np.array([self._wheelset_power(wp) for wp in wps])
            if checks:
                info.update(self._worst_check(checks))
            if self.cellwise:  # the laws applied cell by cell: each case's depth rate [m/s] (evaluate takes it)
                info["case_depth_rate"] = np.array(cells)
            self._diagnostics(geo, worn, info, w)
        return P, info, P_cases

    def evaluate(self, d, w) -> Evaluation:
        """The :class:`Evaluation` at ``(d, w)``: ``rate = sum_c w_c law_c.depth_rate(P_c, V_c, C) / V_c``
        (``cellwise``: each law applied cell by cell in the case's patches),
        ``energy_rate = sum_c w_c P_c / V_c``, ``power`` the route's time mean; ConvergenceError on a
        non-finite or misshapen power."""
        w = np.asarray(w, dtype=np.float64)
        P, info, P_cases = self.power(d, w)
        self.n_evals += 1
        if P_cases.shape != (len(self.cases), self.n_state) or not np.all(np.isfinite(P_cases)):
            raise ConvergenceError(f"mean power of a load case on the worn profile at d = {d:.6g} m is not finite or "
                                   f"has the wrong shape {P_cases.shape}")
        cell = info.pop("case_depth_rate", None)  # cellwise: the laws applied in the patches
        if cell is not None and (np.shape(cell) != P_cases.shape or not np.all(np.isfinite(cell))):
            raise ConvergenceError(f"cell-wise wear rate of a load case at d = {d:.6g} m is not finite or has the "
                                   f"wrong shape {np.shape(cell)}")
        rates = np.array([(self.laws[k].depth_rate(P_cases[k], c.V, self.circumference) if cell is None
                           else cell[k]) / c.V for k, c in enumerate(self.cases)])
        rate = self.weights[0] * rates[0]
        energy = self.weights[0] * (P_cases[0] / self.cases[0].V)
        for k in range(1, len(self.cases)):
            rate = rate + self.weights[k] * rates[k]
            energy = energy + self.weights[k] * (P_cases[k] / self.cases[k].V)
        info["case_rate"] = mean_sides(rates, self.s.size)
        if self.wheels == "each":   # (n_cases, 2, n) each wheel's rate; case_rate is the mean wheel's
            info["case_wheel_rate"] = rates.reshape(len(self.cases), 2, self.s.size)
        return Evaluation(rate=rate, energy_rate=energy, power=P, info=info)

    # ------------------------------------------------------------------ info

    def _route_info(self, wps) -> dict:
        wgt = self.weights
        f = lambda k: np.array([float(wp.info[k]) for wp in wps])  # noqa: E731
        shares = {a: float(np.dot(wgt, f(f"share_{a}"))) for a in ATTRACTORS}
        heavy = int(np.argmax(wgt))
        att = int(np.argmax([shares[a] for a in ATTRACTORS]))
        info = {"t_total": float(sum(wp.t_total for wp in wps)),
                "converged": float(all(bool(wp.converged) for wp in wps)),
                "n_chunks": float(np.max(f("n_chunks"))), "rel_change": float(np.nanmax(f("rel_change"))),
                "motion_code": float(wps[heavy].info["motion_code"]),
                "amplitude": float(np.dot(wgt, f("amplitude"))),
                "flange_fraction": float(np.dot(wgt, f("flange_fraction"))),
                "ensemble": float(wps[0].info["ensemble"]),
                **{f"share_{a}": v for a, v in shares.items()},
                "spread_l2": float(np.max(f("spread_l2"))), "attractor_code": float(att)}
        return info

    def _member_info(self, wps) -> dict:
        out = {k: np.concatenate([np.asarray(wp.info[k], dtype=np.float64) for wp in wps]) for k in MEMBER_INFO}
        out["member_case"] = np.concatenate([np.full(np.size(wp.info[MEMBER_INFO[0]]), float(i))
                                             for i, wp in enumerate(wps)])
        out["member_phase"] = np.concatenate([phase_window(wp.phase) for wp in wps])
        return out

    def _case_info(self, wps, P_cases) -> dict:
        cs = self.cases
        ds = np.diff(self.s)
        n = self.s.size
        if self.wheels == "each":   # the cases' arrays of the mean wheel; each wheel's as case_wheel_*
            P_cases = np.asarray(P_cases, dtype=np.float64)
            wheel_power = P_cases.reshape(len(cs), 2, n)
            P_cases = mean_sides(P_cases, n)
        info = {"case_weight": self.weights.copy(), "case_time_share": self.time_shares.copy(),
                "case_speed": np.array([c.V for c in cs]),
                "case_radius": np.array([math.inf if c.curve is None else c.curve.radius for c in cs]),
                "case_side": np.array([0.0 if c.curve is None or math.isinf(c.curve.radius) else c.curve.side
                                       for c in cs]),
                "case_superelevation": np.array([0.0 if c.curve is None else c.curve.superelevation for c in cs]),
                "case_lateral_acceleration": np.array([0.0 if c.curve is None else c.curve.lateral_acceleration(c.V)
                                                       for c in cs]),
                "case_mu": np.array([self.params.mu if c.mu is None else c.mu for c in cs]),
                "case_seed": np.array([float(c.seed) for c in cs]),
                "case_line_power": np.array([float(np.sum(0.5 * (P[1:] + P[:-1]) * ds)) for P in P_cases]),
                "case_converged": np.array([float(bool(wp.converged)) for wp in wps]),
                "case_t_total": np.array([float(wp.t_total) for wp in wps]),
                "case_power": np.asarray(P_cases, dtype=np.float64).copy()}
        for k in ("motion_code", "attractor_code", "amplitude", "y_mean", "flange_fraction", "share_centred",
                  "share_tread", "share_flange", "spread_l2"):
            info[f"case_{k}"] = np.array([float(wp.info[k]) for wp in wps])
        if self.wheels == "each":
            info["case_wheel_power"] = wheel_power
        return info

    def _worst_check(self, checks) -> dict:
        """The uniqueness entries of the case whose check parted most (``uniqueness_case``: its index);
        ``uniqueness_ok`` is 1 only when every case's check passed."""
        i = int(np.argmax([c["uniqueness_spread"] for c in checks]))
        out = dict(checks[i])
        out["uniqueness_ok"] = float(all(c["uniqueness_ok"] for c in checks))
        out["uniqueness_case"] = float(i)
        return out

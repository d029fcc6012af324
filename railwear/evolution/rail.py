"""Wear evolution of the rail profile under the traffic of a wheel population.

State
-----
The normal wear depth ``w`` [m] (``w >= 0`` removes material) on the new rail
profile's arc-length grid; the worn rail is ``rail.offset(w)``, held in the track
where the new rail lies (its foot does not move: the worn head keeps the new
rail's lateral offset in the track, so that gauge-face wear widens the gauge).
The independent variable is the traffic ``n`` in axle passages (the integrators'
"distance"; their step sizes and ``min_step`` count passages):

    dw/dn = sum_k c_k  d_k(w),

``d_k`` the mean wear depth per passage of wheel k of the population (weights c_k,
summing to 1) on the worn rail (:func:`railwear.wear.rail_wear_per_passage`). The
traffic in million gross tonnes is ``MGT = n Q_axle / (g 1e9)`` with the axle load
``Q_axle = 2 Q`` [N] of the wheelset (each passage carries one axle load; a tonne
is 1e3 kg, so 1e9 kg per MGT).

Per recorded state the rail measures (:func:`rail_measures`): the head height loss
(vertical wear on the rail's centre line, y = 0 of the rail profile frame) and the
gauge-face wear (horizontal wear ``gauge_depth`` = 14 mm below the new rail's top on
the gauge side, the gauge point of EN 13848-1 measured at the fixed, unworn height).
Theory: docs/theory/rail_wear.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._timing import timed
from ..errors import ParameterError, ProfileError
from ..geometry import WheelRailGeometry
from ..wear import EnergyLaw, WearLaw, rail_wear_per_passage
from ..wheelset import GRAVITY, WheelsetModel
from .drive import integrate
from .integrators import PASSAGES
from .operators import Evaluation
from .wear_operator import GEOMETRY_OPTIONS, MODEL_OPTIONS, POWER_OPTIONS, _options

__all__ = ["RailMeasures", "rail_measures", "RailWearOperator", "RailStudyResult", "run_rail_study",
           "rail_study_result", "mgt_per_passage", "GAUGE_FACE_DEPTH"]

#: Depth [m] below the new rail's top at which the gauge-face wear is measured: the gauge
#: point of EN 13848-1 (track gauge measured 14 mm below the running surface).
GAUGE_FACE_DEPTH = 0.014

_RAIL_POWER_OPTIONS = POWER_OPTIONS + ("curve", "track", "cellwise")


def mgt_per_passage(params) -> float:
    """Million gross tonnes [Mt] carried by one axle passage: ``2 Q / g / 1e9`` (Q [N] the wheel load of
    ``params``, a :class:`railwear.wheelset.WheelsetParams`; g = 9.80665 m/s^2)."""
    Q = float(getattr(params, "Q", float("nan")))
    if not (math.isfinite(Q) and Q > 0):
        raise ParameterError(f"params.Q (the wheel load) must be a positive number of newtons, got {Q!r}")
    return 2.0 * Q / GRAVITY / 1e9


@dataclass(frozen=True)
class RailMeasures:
    """Wear measures of a rail profile against the new one [m] (positive: material removed).

    Attributes
    ----------
    head_loss : vertical wear on the centre line (y = 0 of the rail profile frame)
    gauge_face_wear : horizontal wear ``depth`` below the new rail's top on the gauge side (y < 0)
    """

    head_loss: float
    gauge_face_wear: float

    NAMES = (("head_loss", "m"), ("gauge_face_wear", "m"))


def _gauge_face_y(profile, zq):
    """y [m] of the gauge-side (y < 0) face at height ``zq`` [m]: walking from the head's top toward
    the gauge side, the first crossing of z = zq (refined by bisection on the profile's curve)."""
    from scipy.optimize import brentq

    n = max(int(math.ceil(profile.length / 2e-5)), 64)
    s = np.linspace(0.0, profile.length, n + 1)
    y, z = profile.at_s(s)
    top = int(np.argmin(np.abs(y)))
    below = np.flatnonzero(z[:top + 1][::-1] < zq)
    if below.size == 0:
        raise ProfileError(f"the rail profile {profile.name!r} does not reach {-zq * 1e3:.3g} mm below its top "
                           "on the gauge side: no gauge-face measure")
    j = top - below[0]
    t = brentq(lambda u: float(profile.at_s(u)[1][()]) - zq, s[j], s[j + 1], xtol=1e-13)
    return float(profile.at_s(t)[0][()])


def rail_measures(profile, reference, *, depth=GAUGE_FACE_DEPTH) -> RailMeasures:
    """Head height loss and gauge-face wear of ``profile`` against the new rail ``reference``.

    Parameters
    ----------
    profile, reference : Profile
        The worn and the new rail in the rail profile frame (origin at the new head's top,
        z up, y < 0 on the gauge side).
    depth : float
        Depth [m] below the new rail's highest point at which the gauge face is measured
        (default :data:`GAUGE_FACE_DEPTH`, 14 mm).

    Returns
    -------
    RailMeasures
        ``head_loss = z_new(0) - z_worn(0)``; ``gauge_face_wear = y_worn - y_new`` at
        z = z_top,new - depth on the gauge side (the "fixed-point" gauge face wear, at the
        unworn gauge height).

    Raises
    ------
    ParameterError
        A profile that is not a rail, or a depth outside (0, 50 mm).
    ProfileError
        A profile that does not span y = 0 or does not reach the depth on the gauge side.
    """
    for name, p in (("profile", profile), ("reference", reference)):
        if getattr(p, "kind", None) != "rail":
            raise ParameterError(f"rail_measures: {name} must be a rail Profile, got {type(p).__name__} "
                                 f"{getattr(p, 'kind', '')!r}")
    try:
        depth = float(depth)
    except (TypeError, ValueError):
        raise ParameterError(f"rail_measures: depth must be a number of metres, got {depth!r}") from None
    if not 0 < depth < 0.05:
        raise ParameterError(f"rail_measures: depth = {depth!r} m must lie in (0, 0.05) m (e.g. 0.014)")
    head = float(reference.z_at(0.0)) - float(profile.z_at(0.0))
    zq = float(np.max(reference.at_s(np.linspace(0.0, reference.length, 4001))[1])) - depth
    gauge = _gauge_face_y(profile, zq) - _gauge_face_y(reference, zq)
    return RailMeasures(head_loss=head, gauge_face_wear=gauge)


def _population(wheels, weights):
    wheels = list(wheels) if not hasattr(wheels, "kind") else [wheels]
    if not wheels:
        raise ParameterError("RailWearOperator: wheels must hold at least one wheel Profile")
    for i, w in enumerate(wheels):
        if getattr(w, "kind", None) != "wheel":
            raise ParameterError(f"RailWearOperator: wheels[{i}] must be a wheel Profile, got {type(w).__name__}")
    c = np.ones(len(wheels)) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if c.shape != (len(wheels),) or not np.all(np.isfinite(c)) or np.any(c < 0) or not c.sum() > 0:
        raise ParameterError(f"RailWearOperator: weights must be {len(wheels)} finite numbers >= 0 with a positive "
                             f"sum (one per wheel), got {weights!r}")
    return wheels, c / c.sum()


class RailWearOperator:
    """The rail's wear-speed operator ``F(n, w) -> dw/dn`` [m per axle passage] over a wheel population.

    Parameters
    ----------
    rail : Profile
        The new rail, whose arc-length grid carries the state ``w``.
    wheels : Profile or sequence of Profile
        The wheel population (new wheels, or the worn wheels of a wheel study:
        ``wheel.offset(w_i)`` of its recorded states, see :func:`railwear.study.reference_profiles`).
    setup : TrackSetup
    params : WheelsetParams
        The wheelset (its wheel load Q gives the axle load 2 Q of the traffic).
    V : float
        Speed [m/s].
    law : WearLaw, optional
        The rail's wear law (default :class:`railwear.wear.EnergyLaw`).
    weights : sequence of float, optional
        Share of the passages of each wheel (normalised to sum 1; default equal).
    contact_law : str
        Creep-force law of the wheelset model ("she", "fastsim", "exact").
    geometry_kw, model_kw, power_kw : dict, optional
        Options of :class:`railwear.geometry.WheelRailGeometry`, :class:`railwear.wheelset.WheelsetModel`
        and :func:`railwear.wear.rail_wear_per_passage` (keys of :data:`GEOMETRY_OPTIONS`,
        :data:`MODEL_OPTIONS`, :data:`POWER_OPTIONS` and ``curve``, ``track``, ``cellwise``).
    device : str, optional
        Warp device.
    cases : sequence of LoadCase, optional
        The traffic of the rail's site (:class:`railwear.evolution.LoadCase`): its running
        conditions (speed, irregularity seed, friction) with their shares of the axle passages
        (the weights, normalised). A rail lies at one place of the line, so the cases must
        share one curve (radius, direction and superelevation; None for tangent track). Without
        cases every passage runs at ``V`` on tangent track (or on ``power_kw``'s ``curve``).
        ``V`` is then not used.
    laws : sequence of WearLaw, optional
        One wear law per case (default ``law`` for every case; the KTH law carries the
        friction coefficient).

    Attributes
    ----------
    s : (n,) the new rail's arc-length grid [m]
    mgt_per_passage : traffic of one axle passage [Mt]
    n_evals : evaluations so far
    timings : wall time [s] per stage over all evaluations
    """

    def __init__(self, rail, wheels, setup, params, V, law=None, *, weights=None, contact_law="she",
                 geometry_kw=None, model_kw=None, power_kw=None, device=None, cases=None, laws=None):
        if getattr(rail, "kind", None) != "rail":
            raise ParameterError(f"RailWearOperator: rail must be a rail Profile, got {type(rail).__name__}")
        self.rail = rail
        self.wheels, self.weights = _population(wheels, weights)
        self.setup = setup
        self.params = params
        self.V = float(V)
        if not (math.isfinite(self.V) and self.V > 0):
            raise ParameterError(f"RailWearOperator: V must be a positive speed [m/s], got {V!r}")
        self.law = EnergyLaw() if law is None else law
        if not isinstance(self.law, WearLaw):
            raise ParameterError(f"RailWearOperator: law must be a WearLaw, got {law!r}")
        self.contact_law = contact_law
        self.geometry_kw = _options("geometry_kw", geometry_kw, GEOMETRY_OPTIONS, "WheelRailGeometry")
        self.model_kw = _options("model_kw", model_kw, MODEL_OPTIONS, "WheelsetModel")
        self.power_kw = _options("power_kw", power_kw, _RAIL_POWER_OPTIONS, "rail_wear_per_passage")
        self.device = device
        self.s = np.asarray(rail.s, dtype=np.float64)
        self.mgt_per_passage = mgt_per_passage(params)
        self.n_evals = 0
        self.timings = {"profile": 0.0, "geometry": 0.0, "model": 0.0, "wear": 0.0}
        # the new rail's lateral offset in the track (gauge point at gauge/2): the worn rail keeps it
        self.y_rail_offset = WheelRailGeometry(self.wheels[0], rail, setup, device=device,
                                               **self.geometry_kw).y_rail_offset
        self._site_traffic(cases, laws)

    def _site_traffic(self, cases, laws):
        """The running conditions of the passages: ``self.runs`` = [(share, V, law, mu, options)]."""
        from .collective import LoadCase, case_track, run_span

        if cases is None:
            self.runs = [(1.0, self.V, self.law, self.params.mu, {})]
            return
        cases = tuple(cases)
        if not cases or not all(isinstance(c, LoadCase) for c in cases):
            raise ParameterError("RailWearOperator: cases must be a non-empty sequence of LoadCase")
        site = {(None if c.curve is None else (c.curve.radius, c.curve.direction, c.curve.superelevation))
                for c in cases}
        if len(site) > 1:
            raise ParameterError("RailWearOperator: the cases of a rail study are the traffic of one rail site and "
                                 f"must share its curve (radius, direction, superelevation); got {sorted(map(str, site))}")
        laws = (self.law,) * len(cases) if laws is None else tuple(laws)
        if len(laws) != len(cases) or not all(isinstance(x, WearLaw) for x in laws):
            raise ParameterError(f"RailWearOperator: laws must hold one WearLaw per case ({len(cases)})")
        wsum = math.fsum(c.weight for c in cases)
        span = run_span(self.power_kw)
        self.runs = []
        for c, law in zip(cases, laws):
            kw = {} if c.curve is None else {"curve": c.curve}
            track = case_track(c, span)  # realised once, seeded, over the longest run (as CollectiveOperator)
            if track is not None:
                kw["track"] = track
            self.runs.append((c.weight / wsum, c.V, law, self.params.mu if c.mu is None else c.mu, kw))

    def worn_profile(self, w):
        """The worn rail: each point of the new rail moved by ``w`` [m] along its normal into the head."""
        return self.rail.offset(np.asarray(w, dtype=np.float64))

    def placed_setup(self, worn, wheel=None):
        """The track set-up that holds ``worn`` where the new rail lies (the same lateral offset of the
        rail profile's origin from the track centre). The set-up places a rail by its gauge point
        (``gauge_depth`` below its top, at gauge/2); the worn rail's gauge point lies farther out by
        the gauge-face wear, so the set-up's gauge is widened by twice the change of that offset:
        the gauge measured between the worn rails."""
        wheel = self.wheels[0] if wheel is None else wheel
        off = WheelRailGeometry(wheel, worn, self.setup, device=self.device, **self.geometry_kw).y_rail_offset
        return replace(self.setup, gauge=float(self.setup.gauge + 2.0 * (self.y_rail_offset - off)))

    def geometry(self, worn, wheel):
        """The contact geometry of ``wheel`` on the worn rail held in place (:meth:`placed_setup`)."""
        geo = WheelRailGeometry(wheel, worn, self.placed_setup(worn, wheel), device=self.device, **self.geometry_kw)
        if abs(geo.y_rail_offset - self.y_rail_offset) > 1e-9:
            raise ProfileError(f"the worn rail could not be held in place (offset {geo.y_rail_offset!r} m against "
                               f"{self.y_rail_offset!r} m of the new rail)")
        return geo

    def evaluate(self, n, w) -> Evaluation:
        """The :class:`~railwear.evolution.Evaluation` at traffic ``n`` [passages] and rail wear ``w`` [m]:
        ``rate`` the wear depth per passage [m], ``energy_rate`` the frictional energy per passage
        [J/m^2] (population means on the new rail's grid, point i of the worn rail <-> point i);
        ``info``: ``head_loss``, ``gauge_face_wear`` [m] of the worn rail (:func:`rail_measures`),
        ``energy_per_length`` (2,) [J/m] per passage on the left and right rail, ``band_lo``,
        ``band_hi`` [m] (rail arc lengths the patches covered), ``converged`` (1 when every
        wheel's mean converged), ``t_total`` [s] (summed over the wheels)."""
        w = np.asarray(w, dtype=np.float64)
        if w.shape != self.s.shape or not np.all(np.isfinite(w)):
            raise ParameterError(f"RailWearOperator: w must be finite with shape {self.s.shape}, got {w.shape}")
        with timed(self.timings, "profile"):
            worn = self.worn_profile(w)
        rate, energy = np.zeros_like(self.s), np.zeros_like(self.s)
        epl, band, conv, t_tot = np.zeros(2), [np.inf, -np.inf], True, 0.0
        for wheel, c in zip(self.wheels, self.weights):
            if c == 0:
                continue
            with timed(self.timings, "geometry"):
                geo = self.geometry(worn, wheel)
            models = {}
            for share, V, law, mu, kw in self.runs:
                with timed(self.timings, "model"):
                    if mu not in models:   # one contact table per friction coefficient
                        p = self.params if mu == self.params.mu else replace(self.params, mu=mu)
                        models[mu] = WheelsetModel(geo, p, contact_law=self.contact_law, **self.model_kw)
                with timed(self.timings, "wear"):
                    rw = rail_wear_per_passage(models[mu], V, law=law, **{**self.power_kw, **kw})
                if rw.s.shape != self.s.shape:
                    raise ProfileError(f"the worn rail has {rw.s.size} points, the new one {self.s.size}")
                cw = c * share
                rate += cw * rw.depth
                energy += cw * rw.energy
                epl += cw * rw.energy_per_length
                band = [min(band[0], rw.band[0]), max(band[1], rw.band[1])]
                conv = conv and rw.converged
                t_tot += rw.t_total
        self.n_evals += 1
        info = {"energy_per_length": epl, "band_lo": band[0], "band_hi": band[1], "converged": float(conv),
                "t_total": t_tot}
        info.update({k: float(v) for k, v in vars(rail_measures(worn, self.rail)).items()})
        return Evaluation(rate=rate, energy_rate=energy, power=None, info=info)

    def __call__(self, n, w):
        return self.evaluate(n, w).rate


@dataclass(frozen=True, eq=False)
class RailStudyResult:
    """A rail wear study (:func:`run_rail_study`).

    Attributes
    ----------
    passages : (n_rec,) axle passages of the recorded states (0 and every accepted step)
    mgt : (n_rec,) the same traffic in million gross tonnes [Mt]
    s : (n,) the new rail's arc-length grid [m]
    w : (n_rec, n) rail wear depth [m]
    head_loss, gauge_face_wear : (n_rec,) :func:`rail_measures` of each state [m]
    energy : (n,) frictional energy per unit rail area over the whole traffic [J/m^2]
    evolution : the integrator's :class:`~railwear.evolution.EvolutionResult` (None for a
        checkpointed study's, :func:`railwear.study.run_study`)
    """

    passages: np.ndarray
    mgt: np.ndarray
    s: np.ndarray
    w: np.ndarray
    head_loss: np.ndarray
    gauge_face_wear: np.ndarray
    energy: np.ndarray | None
    evolution: object = None


def rail_study_result(op, passages, w, energy=None, evolution=None) -> RailStudyResult:
    """The :class:`RailStudyResult` of the recorded states of a rail wear evolution.

    Parameters
    ----------
    op : RailWearOperator
        The operator that ran it (its new rail and traffic per passage).
    passages : (n_rec,) array_like
        Axle passages of the recorded states.
    w : (n_rec, n) array_like
        Rail wear depth [m] of the recorded states on ``op.s``.
    energy : (n,) array_like, optional
        Frictional energy per unit rail area over the traffic [J/m^2].
    evolution : optional
        The integrator's :class:`~railwear.evolution.EvolutionResult`.
    """
    passages = np.asarray(passages, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64).reshape(passages.size, op.s.size)
    ms = [vars(rail_measures(op.worn_profile(wi), op.rail)) for wi in w]
    ms = np.array([(m["head_loss"], m["gauge_face_wear"]) for m in ms], dtype=np.float64).reshape(-1, 2)
    return RailStudyResult(passages=passages, mgt=passages * op.mgt_per_passage, s=op.s, w=w,
                           head_loss=ms[:, 0], gauge_face_wear=ms[:, 1],
                           energy=None if energy is None else np.asarray(energy, dtype=np.float64),
                           evolution=evolution)


def run_rail_study(rail, wheels, setup, params, V, *, passages=None, mgt=None, law=None, weights=None,
                   method="rk23", operator_kw=None, callback=None, throw=True, **options) -> RailStudyResult:
    """Evolve the rail under the traffic of a wheel population.

    Parameters
    ----------
    rail, wheels, setup, params, V, law, weights
        As for :class:`RailWearOperator`.
    passages : float, optional
        Traffic [axle passages] to run; or ``mgt`` [Mt] (one of the two).
    method : str
        Integrator (:data:`railwear.evolution.METHODS`); ``**options`` its options
        (``step``, ``rtol``, ``atol`` [m], ``max_depth_per_step`` [m], ``first_step``,
        ``max_step``, ``min_step`` in passages, ...; the integrator's ``variable`` is
        :data:`railwear.evolution.PASSAGES`, so its messages count passages).
    operator_kw : dict, optional
        More keywords of :class:`RailWearOperator` (``contact_law``, ``geometry_kw``,
        ``model_kw``, ``power_kw``, ``device``).
    callback, throw
        As for :func:`railwear.evolution.integrate`.

    Returns
    -------
    RailStudyResult
    """
    op = RailWearOperator(rail, wheels, setup, params, V, law, weights=weights, **(operator_kw or {}))
    if (passages is None) == (mgt is None):
        raise ParameterError("run_rail_study: give the traffic as passages or as mgt (one of the two)")
    if mgt is not None:
        try:
            passages = float(mgt) / op.mgt_per_passage
        except (TypeError, ValueError):
            raise ParameterError(f"run_rail_study: mgt must be a number of million gross tonnes, got {mgt!r}") from None
    if method == "smoothed":
        options.setdefault("s", op.s)
    options.setdefault("variable", PASSAGES)  # steps, bounds and messages in axle passages
    res = integrate(op, np.zeros_like(op.s), passages, method, callback=callback, throw=throw, **options)
    return rail_study_result(op, res.distance, res.w, res.energy, res)

"""The wear-speed operator of the real chain (:class:`WearOperator`): worn profile -> contact
geometry -> wheelset (or bogie) model -> time-mean frictional power -> wear law, with the
profile's diagnostics and the uniqueness check of the mean."""

from __future__ import annotations

import math
import warnings

import numpy as np

from .._timing import timed
from ..errors import ParameterError, RailwearWarning
from ..geometry import WheelRailGeometry, equivalent_conicity
from ..profiles import WheelMeasures, wheel_measures
from ..wear import Averaging, mean_wear_power
from ..wear.averaging import _averaging
from ..wheelset import BogieModel, BogieParams, WheelsetModel
from .operators import PowerOperator
from .sides import check_wheels, mean_sides, side_measures, side_power, split_sides, worn_sides

__all__ = ["WearOperator", "GEOMETRY_OPTIONS", "MODEL_OPTIONS", "POWER_OPTIONS", "UNIQUENESS_STATES",
           "UNIQUENESS_TOL", "UNIQUENESS_KW", "MEAN_INFO", "ENSEMBLE_INFO", "MEMBER_INFO", "PHASE_POINTS",
           "phase_window", "VEHICLES"]

#: Initial states (y [m], psi [rad], ydot [m/s], psidot [rad/s]) of the uniqueness check
#: of :class:`WearOperator`: near the centre, far out at the flange and with a yaw
#: (the survey of ``benchmarks/attractors.py`` uses these and more).
UNIQUENESS_STATES = ((0.5e-3, 0.0, 0.0, 0.0), (8.0e-3, 0.0, 0.0, 0.0), (2.0e-3, 5.0e-3, 0.0, 0.0))

#: Largest relative L2 distance [-] of a check's mean from the operator's own mean that
#: still counts as the same attractor. Means from one attractor differ by their
#: convergence tolerance (a few %); tread and flange hunting differ by an order of
#: magnitude (320 against 4,300 W/m at 140-150 m/s on the new S1002).
UNIQUENESS_TOL = 0.1

#: Options of :func:`railwear.wear.mean_wear_power` for the check's runs (replacing the
#: operator's own): a coarser tolerance and shorter chunks, so that a check costs
#: about two seconds of simulated running per initial state.
UNIQUENESS_KW = {"tol": 0.05, "t_chunk": 0.25}

#: The patches of the check's means where ``uniqueness_kw`` does not choose them: Hertz's ellipse
#: with FASTSIM, the cheapest chain. The patches only post-process the sampled contacts (the motion
#: follows the wheelset's creep law, ``contact_law``), so the attractor a run reaches, which the
#: check is about, does not depend on them; an evaluation on other patches has its own mean run
#: again on these for the comparison (row 0 of the check).
CHECK_PATCHES = {"normal": "hertz", "tangential": "fastsim"}

#: The entries of :func:`railwear.wear.mean_wear_power`'s ``info`` a WearOperator
#: records per evaluation (``Evaluation.info``), with ``t_total`` and ``converged``.
MEAN_INFO = ("n_chunks", "rel_change", "motion_code", "amplitude", "flange_fraction")

#: The ensemble entries of :func:`railwear.wear.mean_wear_power`'s ``info`` a WearOperator
#: records per evaluation (scalars; also in ``evaluation_log``): the members (0 for one
#: trajectory), the share of members on each attractor (centred, tread and flange hunting),
#: the members' spread (largest relative L2 distance from the mean) and the commonest attractor.
ENSEMBLE_INFO = ("ensemble", "share_centred", "share_tread", "share_flange", "spread_l2", "attractor_code")

#: Per-member arrays (K,) of ``info`` a WearOperator records per evaluation (``Evaluation.info``).
MEMBER_INFO = ("member_attractor_code", "member_amplitude", "member_flange_fraction", "member_converged",
               "member_t_total", "member_rel_change")


#: The vehicle models of the real chain: the single wheelset (:class:`railwear.wheelset.WheelsetModel`)
#: and Cooperrider's two-axle bogie (:class:`railwear.wheelset.BogieModel`) on it.
VEHICLES = ("wheelset", "bogie")

#: Points of each member's phase-plane window recorded per evaluation (``member_phase``).
PHASE_POINTS = 240


def phase_window(phase, n=PHASE_POINTS) -> np.ndarray:
    """Each member's last averaging chunk in the phase plane, decimated to ``n`` points.

    ``phase`` (K, m, 2): :attr:`railwear.wear.WearPower.phase` (y [m], ydot [m/s], NaN-padded).
    Returns (K, n, 2): the last ``n`` samples of each member's window taken with one stride
    (``ceil(m_k / n)``, so the window keeps its full length), NaN-padded at the end where a
    member has fewer; a fixed shape, so that the records of a study stack.
    """
    ph = np.asarray(phase, dtype=np.float64)
    if ph.ndim != 3 or ph.shape[-1] != 2:
        return np.full((0, n, 2), np.nan)
    out = np.full((ph.shape[0], n, 2), np.nan)
    for k in range(ph.shape[0]):
        v = ph[k][np.all(np.isfinite(ph[k]), axis=1)]
        if v.shape[0]:
            step = -(-v.shape[0] // n)
            take = v[::-1][::step][::-1]       # strided from the last sample back
            out[k, :take.shape[0]] = take[-n:]
    return out


#: Keyword arguments of :class:`railwear.geometry.WheelRailGeometry` a WearOperator passes on.
GEOMETRY_OPTIONS = ("grid", "separation", "max_contacts", "prominence")
#: Keyword arguments of :class:`railwear.wheelset.WheelsetModel` a WearOperator passes on.
MODEL_OPTIONS = ("y_max", "n_y", "yaw_max", "n_yaw", "e_tape", "r0", "y_core", "dy_core")
#: Keyword arguments of :func:`railwear.wear.mean_wear_power` a WearOperator passes on.
POWER_OPTIONS = ("averaging", "initial_state", "tol", "normal", "tangential", "solver", "nx", "ny", "t_transient",
                 "t_chunk", "dt_sample", "t_max", "engine", "ensemble", "seed", "n_stable", "min_chunks",
                 "raise_on_failure", "sim_kw")


def _options(name, given, allowed, callee):
    """``given`` as a dict after checking that every key is one of ``allowed``."""
    given = dict(given or {})
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        hint = " (the device is WearOperator's device=)" if "device" in unknown else ""
        raise ParameterError(f"WearOperator: {name} has unknown keys {unknown}{hint}; {callee} takes "
                             f"{list(allowed)}")
    return given


class WearOperator(PowerOperator):
    """The real wear-speed operator: worn profile -> geometry -> wheelset -> mean power -> wear law.

    Parameters
    ----------
    wheel, rail : Profile or (Profile, Profile)
        The new (reference) wheel profile, whose arc-length grid carries the
        state ``w``, and the rail profile (never worn); either may be a (left,
        right) pair, each given in the right-hand frame
        (:class:`railwear.geometry.WheelRailGeometry`): new wheels of their own
        need ``wheels="each"`` and the same number of grid points (the right
        one is the reference, ``wheel``).
    setup : TrackSetup
        Track set-up; its ``r0`` [m] gives the rolling circumference.
    params : WheelsetParams
    V : float
        Speed [m/s].
    law : WearLaw
    contact_law : str
        Creep-force law of the wheelset model ("she", "fastsim", "exact").
    geometry_kw : dict, optional
        Options of :class:`railwear.geometry.WheelRailGeometry`, keys from
        :data:`GEOMETRY_OPTIONS` (e.g. ``grid`` [m]).
    model_kw : dict, optional
        Options of :class:`railwear.wheelset.WheelsetModel`, keys from
        :data:`MODEL_OPTIONS` (e.g. ``y_max`` [m], ``n_y``).
    power_kw : dict, optional
        Options of :func:`railwear.wear.mean_wear_power`, keys from
        :data:`POWER_OPTIONS` (e.g. ``t_max`` [s], ``tangential``, ``normal``).
    conicity_amplitude : float
        Amplitude [m] of the equivalent conicity recorded per evaluation.
    contact_y : array_like, optional
        Lateral shifts [m] at which the primary contact positions
        ``s_wheel`` (both wheels) are recorded (default: 17 from -8 to 8 mm).
    device : str, optional
        Warp device of the geometry (the wheelset model and the mean power
        run on the geometry's device); None: Warp's default device.
    uniqueness_at : sequence of float, optional
        Running distances [m] (a study passes its start, 0, and its end) at
        which an evaluation also checks that the time mean does not depend on
        the initial state (:meth:`uniqueness_check`); none by default.
    uniqueness_states : sequence of (4,) states
        Initial states (y [m], psi [rad], ydot [m/s], psidot [rad/s]) of the
        check (default :data:`UNIQUENESS_STATES`).
    uniqueness_tol : float
        Largest relative L2 distance [-] of a check's mean from the
        evaluation's own (default :data:`UNIQUENESS_TOL`).
    uniqueness_kw : dict, optional
        Options of :func:`railwear.wear.mean_wear_power` that replace
        ``power_kw``'s for the check's runs (default :data:`UNIQUENESS_KW`).
    cellwise : bool
        Apply ``law`` cell by cell on every solved patch of the time mean
        (:func:`railwear.wear.mean_wear_power`'s ``wear_law``, ``WearPower.rate``)
        instead of to the mean power on a nominal patch (the default; for the
        energy law the two agree to round-off).
    vehicle : str
        ``"wheelset"`` (the default: the single wheelset of ``params``) or ``"bogie"``
        (:class:`railwear.wheelset.BogieModel`: two such wheelsets in Cooperrider's bogie
        of ``bogie_params``; the power is the mean over its four wheels, and ``info``
        also holds ``wheelset_power`` (2, n) [W/m^2], the leading and the trailing
        wheelset's). The uniqueness check's states (4,) are then those of each of the
        bogie's three bodies.
    bogie_params : BogieParams, optional
        The bogie's frame and suspension (default ``BogieParams()``); only with ``vehicle="bogie"``.
    wheels : {"mean", "each"}
        How the wheelset's wheels wear (:mod:`railwear.evolution.sides`): "mean" (the default)
        one profile, the mean of the two wheels' power (traffic in both directions); "each"
        every wheel on its own grid: the state, power and rate are (2 n,), the left wheel's
        then the right one's (``n_state``), the geometry takes the pair of worn profiles,
        ``info`` holds the wheel measures of each (``<name>_left``, ``<name>_right``; the
        plain names measure the mean wheel). Only with ``vehicle="wheelset"``.

    Raises
    ------
    ParameterError
        A key of ``geometry_kw``, ``model_kw``, ``power_kw`` or
        ``uniqueness_kw`` that the stage does not take.

    Notes
    -----
    Each evaluation is independent of the previous ones (no warm start), so
    the same ``w`` always gives the same result: resumed studies are
    bit-identical on the CPU. ``timings`` holds the wall time [s] spent in
    each stage over all evaluations. ``evaluation_log`` holds one dict per
    evaluation of this object (accepted or not): ``distance`` [m] and the
    convergence entries of its ``info`` (``t_total``, ``converged`` and
    :data:`MEAN_INFO`).
    """

    def __init__(self, wheel, rail, setup, params, V, law, *, contact_law="she", geometry_kw=None,
                 model_kw=None, power_kw=None, conicity_amplitude=0.003, contact_y=None, device=None,
                 uniqueness_at=None, uniqueness_states=UNIQUENESS_STATES, uniqueness_tol=UNIQUENESS_TOL,
                 uniqueness_kw=None, cellwise=False, vehicle="wheelset", bogie_params=None, wheels="mean"):
        super().__init__()
        if vehicle not in VEHICLES:
            raise ParameterError(f"WearOperator: vehicle must be one of {list(VEHICLES)}, got {vehicle!r}")
        if bogie_params is not None and vehicle != "bogie":
            raise ParameterError("WearOperator: bogie_params given but vehicle is 'wheelset'; pass vehicle='bogie'")
        if bogie_params is not None and not isinstance(bogie_params, BogieParams):
            raise ParameterError(f"WearOperator: bogie_params must be a railwear.wheelset.BogieParams, got "
                                 f"{type(bogie_params).__name__}")
        self.vehicle = vehicle
        self.bogie_params = (bogie_params or BogieParams()) if vehicle == "bogie" else None
        self.new_wheels = tuple(wheel) if isinstance(wheel, (tuple, list)) else (wheel, wheel)
        wheel = self.new_wheels[1]
        self.wheel = wheel
        self.rail = rail
        self.setup = setup
        self.params = params
        self.V = float(V)
        self.law = law
        self.contact_law = contact_law
        self.cellwise = bool(cellwise)
        self.geometry_kw = _options("geometry_kw", geometry_kw, GEOMETRY_OPTIONS, "WheelRailGeometry")
        self.model_kw = _options("model_kw", model_kw, MODEL_OPTIONS, "WheelsetModel")
        self.power_kw = _options("power_kw", power_kw, POWER_OPTIONS, "mean_wear_power")
        self.conicity_amplitude = float(conicity_amplitude)
        self.contact_y = np.asarray(contact_y if contact_y is not None else np.linspace(-0.008, 0.008, 17),
                                    dtype=np.float64)
        self.device = device
        self.s = np.asarray(wheel.s, dtype=np.float64)
        self.wheels = check_wheels(wheels, vehicle)
        if self.new_wheels[0] is not wheel and (self.wheels != "each" or self.new_wheels[0].n != wheel.n):
            raise ParameterError("WearOperator: a (left, right) pair of new wheels needs wheels='each' and the same "
                                 f"number of grid points on both (got {self.new_wheels[0].n} and {wheel.n})")
        self.circumference = 2.0 * math.pi * float(setup.r0)
        self.timings = {"profile": 0.0, "geometry": 0.0, "model": 0.0, "power": 0.0, "diagnostics": 0.0,
                        "uniqueness": 0.0}
        self.uniqueness_at = tuple(float(x) for x in (uniqueness_at or ()))
        states = np.asarray(uniqueness_states, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != 4 or states.shape[0] < 1 or not np.all(np.isfinite(states)):
            raise ParameterError(f"WearOperator: uniqueness_states must be a list of at least one "
                                 f"(y, psi, ydot, psidot) state, got shape {states.shape}")
        self.uniqueness_states = states
        self.uniqueness_tol = float(uniqueness_tol)
        if not 0 < self.uniqueness_tol < 1:
            raise ParameterError(f"WearOperator: uniqueness_tol must lie in (0, 1), got {uniqueness_tol!r}")
        self.uniqueness_kw = _options("uniqueness_kw", UNIQUENESS_KW if uniqueness_kw is None else uniqueness_kw,
                                      POWER_OPTIONS, "mean_wear_power")
        self.evaluation_log = []

    def vehicle_model(self, geo, params=None):
        """The vehicle model on the contact geometry ``geo``: a :class:`~railwear.wheelset.WheelsetModel`
        of ``params`` (default the operator's), in a :class:`~railwear.wheelset.BogieModel` when
        ``vehicle`` is "bogie"."""
        ws = WheelsetModel(geo, self.params if params is None else params, contact_law=self.contact_law,
                           **self.model_kw)
        return BogieModel(ws, self.bogie_params) if self.vehicle == "bogie" else ws

    @property
    def n_state(self) -> int:
        """Length of the state ``w``: the reference grid's points, twice with ``wheels="each"`` (both wheels)."""
        return int(self.s.size) * (2 if self.wheels == "each" else 1)

    def worn_profile(self, w):
        """The worn wheel profile: each reference point moved by ``w`` [m] along its normal (with
        ``wheels="each"``, by the mean of the two wheels' depths: the mean wheel)."""
        return self.wheel.offset(mean_sides(w, self.s.size))

    def worn_profiles(self, w):
        """The worn profile the geometry takes: :meth:`worn_profile`, or with ``wheels="each"`` the
        (left, right) pair."""
        if self.wheels == "each":
            return worn_sides(self.new_wheels, split_sides(w, self.s.size))
        return self.worn_profile(w)

    def _side_field(self, wp, name, field):
        """``wp``'s ``field`` (the mean power, the cell-wise rate) on the reference grid: of each wheel
        with ``wheels="each"`` (``info[name]``), else of the mean wheel."""
        if self.wheels == "each":
            return side_power(wp, self._to_reference, name)
        return self._to_reference(field, np.asarray(wp.s))

    def _to_reference(self, P_worn, s_worn):
        """A field on the worn profile's grid mapped to the reference grid (point i <-> point i)."""
        P_worn = np.asarray(P_worn, dtype=np.float64)
        if P_worn.shape == self.s.shape:
            return P_worn
        # different point count: map by normalised arc length
        t_w = (np.asarray(s_worn) - s_worn[0]) / (s_worn[-1] - s_worn[0])
        t_r = (self.s - self.s[0]) / (self.s[-1] - self.s[0])
        return np.interp(t_r, t_w, P_worn)

    def _chain(self, w, build):
        """The worn profiles of ``w``, their :class:`WheelRailGeometry` and ``build(geometry)`` (the vehicle
        model, or the models of a collective), each stage's wall time added to ``timings``."""
        with timed(self.timings, "profile"):
            worn = self.worn_profiles(w)
        with timed(self.timings, "geometry"):
            geo = WheelRailGeometry(worn, self.rail, self.setup, device=self.device, **self.geometry_kw)
        with timed(self.timings, "model"):
            models = build(geo)
        return worn, geo, models

    def _checks_at(self, d) -> bool:
        """Whether the uniqueness check runs at the distance ``d`` [m] (one of ``uniqueness_at``)."""
        return any(abs(float(d) - x) <= 1e-9 * max(1.0, abs(x)) for x in self.uniqueness_at)

    def power(self, d, w):
        """Mean power [W/m^2] on the reference grid and ``info``.

        ``info``: the convergence of the mean power (``t_total`` [s] simulated
        after the transient, ``converged`` (1/0), ``n_chunks``, ``rel_change``
        [-] (relative L2 change of the running mean after the last chunk),
        ``motion_code`` (:data:`railwear.wear.mean.MOTION_CODES`: 0 steady,
        1 periodic, 2 irregular, 3 growing), ``amplitude`` [m] (half the
        peak-to-peak lateral motion over the averaging window),
        ``flange_fraction`` [-] (samples with a loaded contact steeper than
        ``railwear.wear.mean.FLANGE_ANGLE``)), the ensemble's :data:`ENSEMBLE_INFO`
        (``ensemble`` members, 0 for one trajectory; ``share_centred``,
        ``share_tread``, ``share_flange`` [-]; ``spread_l2`` [-];
        ``attractor_code``: 0 centred, 1 tread, 2 flange hunting) and the
        members' :data:`MEMBER_INFO` arrays (K,), ``member_phase`` (K,
        :data:`PHASE_POINTS`, 2) (y [m], ydot [m/s] of each member's last chunk,
        :func:`phase_window`), ``contact_s`` (n_y, 2) [m],
        ``rolling_radius_difference`` (n_y,) [m] at ``contact_y``,
        ``conicity`` [-], the EN 15313 wheel measures of the worn profile
        against the new one (:func:`railwear.profiles.wheel_measures`:
        ``flange_thickness`` S_d, ``flange_height`` S_h, ``flange_slope`` q_R,
        ``hollow_depth``, ``hollow_wear``, ``diameter_loss`` [m]; NaN and a
        ``measures_error`` string where the profile cannot be measured);
        ``diagnostics_error`` (a string) when a diagnostic
        failed (diagnostics never stop a study); at a distance of
        ``uniqueness_at``, the entries of :meth:`uniqueness_check`.
        """
        worn, geo, model = self._chain(w, self.vehicle_model)
        with timed(self.timings, "power"):
            wp = mean_wear_power(model, self.V, wear_law=self.law if self.cellwise else None, wheels=self.wheels,
                                 **self.power_kw)
        with timed(self.timings, "diagnostics"):
            P = self._side_field(wp, "wheel_power", wp.power)
            info = {"t_total": float(wp.t_total), "converged": float(bool(wp.converged)),
                    **{k: float(wp.info[k]) for k in MEAN_INFO + ENSEMBLE_INFO}}
            self.evaluation_log.append({"distance": float(d), **info})
            info.update({k: np.asarray(wp.info[k], dtype=np.float64) for k in MEMBER_INFO})
            info["member_phase"] = phase_window(wp.phase)
            if self.vehicle == "bogie":   # each wheelset's mean power, the leading one first
                info["wheelset_power"] = self._wheelset_power(wp)
            if self.cellwise:        # the wear rate of the law cell by cell (PowerOperator.evaluate takes it)
                info["wear_depth_rate"] = self._side_field(wp, "wheel_rate", wp.rate)
        if self._checks_at(d):
            with timed(self.timings, "uniqueness"):
                info.update(self.uniqueness_check(model, wp, where=f"d = {float(d) / 1e3:.6g} km"))
        with timed(self.timings, "diagnostics"):
            self._diagnostics(geo, worn, info, w)
        return P, info

    def _wheelset_power(self, wp) -> np.ndarray:
        """(n_ws, n) each wheelset's mean power [W/m^2] of ``wp`` on the reference grid."""
        return np.array([self._to_reference(P, np.asarray(wp.s)) for P in np.asarray(wp.info["wheelset_power"])])

    #: Whether :meth:`power` computes the profile's diagnostics (conicity, contact positions, wheel
    #: measures). A study's runner turns it off for the evaluations that cannot become a recorded
    #: state (the stages of a step of a method that is not FSAL), whose diagnostics nobody reads.
    diagnose = True

    def _diagnostics(self, geo, worn, info, w=None) -> None:
        """The profile's diagnostics into ``info``: ``contact_s``, ``rolling_radius_difference``,
        ``conicity`` and the wheel measures (:meth:`power`; of the two worn wheels ``worn`` and the
        mean wheel of the state ``w`` with ``wheels="each"``); a failure is recorded, never raised.
        Nothing when :attr:`diagnose` is off."""
        if not self.diagnose:
            return
        if isinstance(worn, tuple):
            side_measures(worn, self.new_wheels, info)
            worn = self.worn_profile(w)
        try:
            cg = geo.solve(self.contact_y, 0.0)
            sw = np.where(cg.valid[:, :, 0], cg.s_wheel[:, :, 0], np.nan)
            info["contact_s"] = np.asarray(sw, dtype=np.float64)  # (n_y, 2)
            info["rolling_radius_difference"] = np.asarray(cg.delta_r, dtype=np.float64)
        except Exception as exc:  # diagnostics must not stop the study, but say why
            info["contact_s"] = np.full((self.contact_y.size, 2), np.nan)
            info["diagnostics_error"] = str(exc)[:200]
        try:
            info["conicity"] = float(np.asarray(equivalent_conicity(geo, self.conicity_amplitude)).ravel()[0])
        except Exception as exc:
            info["conicity"] = float("nan")
            info["diagnostics_error"] = str(exc)[:200]
        try:  # EN 15313 wheel measures of the worn profile, wear measures against the new one
            wm = wheel_measures(worn, self.wheel)
            info.update({k: float(getattr(wm, k)) for k, _ in WheelMeasures.NAMES})
        except Exception as exc:  # a profile the gauges cannot measure (no flange left, ...): NaN and why
            info.update({k: float("nan") for k, _ in WheelMeasures.NAMES})
            info["measures_error"] = str(exc)[:200]

    def _initial_state(self):
        """The initial state (4,) of the operator's own mean (``power_kw``, else :class:`Averaging`'s;
        of the bogie, each body's); NaN for an ensemble, whose members start from several, and for
        a bogie's whole state (12,) that is not one state per body."""
        avg = self.power_kw.get("averaging")
        if self.power_kw.get("ensemble") is not None or (isinstance(avg, Averaging) and avg.ensemble is not None):
            return np.full(4, np.nan)
        if self.power_kw.get("initial_state") is not None:
            x = np.asarray(self.power_kw["initial_state"], dtype=np.float64).ravel()
            return x if x.size == 4 else np.full(4, np.nan)
        avg = self.power_kw.get("averaging")
        return np.asarray((avg if isinstance(avg, Averaging) else Averaging()).initial_state, dtype=np.float64)

    def _check_patches(self) -> dict:
        """:data:`CHECK_PATCHES` where the evaluation's own patches are others and ``uniqueness_kw`` does
        not choose the check's, else ``{}`` (the check runs the evaluation's patches)."""
        if any(k in self.uniqueness_kw for k in ("normal", "tangential", "solver")):
            return {}
        kw = self.power_kw
        with warnings.catch_warnings():   # a deprecated solver= warns in the evaluation's own runs
            warnings.simplefilter("ignore", RailwearWarning)
            avg = _averaging(kw.get("averaging"), **{k: kw.get(k) for k in ("normal", "tangential", "solver")})
        own = {"normal": avg.normal, "tangential": avg.tangential}
        return {} if own == CHECK_PATCHES else dict(CHECK_PATCHES)

    def uniqueness_check(self, model, wp, *, where="", V=None, run_kw=None) -> dict:
        """Means from the other initial states, compared with ``wp`` (the evaluation's own mean).

        Runs :func:`railwear.wear.mean_wear_power` on ``model`` from each of
        ``uniqueness_states`` (the options of ``power_kw``, replaced by
        ``uniqueness_kw``; an unconverged mean is recorded, not raised), on
        Hertz patches with FASTSIM (:data:`CHECK_PATCHES`) unless ``uniqueness_kw``
        chooses others: where the evaluation's patches differ (``normal =
        "numerical"``, ``tangential = "exact"``), its own mean is run again on
        these for row 0, so that the check compares means on the same patches
        at the cost of the cheapest chain, and
        gives a :class:`railwear.RailwearWarning` when a mean lies farther
        than ``uniqueness_tol`` (relative L2) from ``wp`` or its amplitude
        differs by more than that: the wheelset has more than one attractor
        there, and the study's wear rate depends on its initial state.
        ``V`` [m/s] (default the operator's) and ``run_kw`` (more options of
        the runs, e.g. a load case's ``curve``) describe the running condition
        of ``wp``.

        Returns
        -------
        dict
            ``uniqueness_initial_state`` (K+1, 4) (row 0: the evaluation's own),
            ``uniqueness_line_power`` (K+1,) [W/m] (the mean power integrated
            over the profile's arc length), ``uniqueness_distance_l2`` (K+1,) [-]
            (relative L2 distance from row 0), ``uniqueness_motion_code``,
            ``uniqueness_amplitude`` [m], ``uniqueness_flange_fraction``,
            ``uniqueness_converged`` (K+1,), ``uniqueness_spread`` [-] (largest
            distance), ``uniqueness_ok`` (1 when all agree) and
            ``uniqueness_tol`` [-].
        """
        kw = dict(self.power_kw)
        kw.update(self.uniqueness_kw)
        kw.pop("initial_state", None)
        kw["raise_on_failure"] = False
        kw["ensemble"] = len(self.uniqueness_states)
        kw.update(run_kw or {})
        V = self.V if V is None else float(V)
        swap = self._check_patches()
        kw.update(swap)
        if swap:
            kw.pop("solver", None)
        # the check's states as one ensemble (one batched run on the batch engine); each member
        # converges on its own, as a separate run would
        chk = mean_wear_power(model, V, initial_state=self.uniqueness_states, **kw)
        if swap:  # the evaluation's own mean again, on the check's patches (CHECK_PATCHES), for row 0
            own = {k: v for k, v in self.power_kw.items() if k != "solver"}
            own.update(run_kw or {})
            own.update(swap, raise_on_failure=False)
            wp = mean_wear_power(model, V, **own)
        ci = chk.info
        P0 = np.asarray(wp.power, dtype=np.float64)
        Ps = [P0] + list(np.asarray(chk.members, dtype=np.float64))
        n0 = float(np.linalg.norm(P0))
        dist = np.array([np.linalg.norm(P - P0) / n0 if n0 > 0 else float(np.linalg.norm(P) > 0) for P in Ps])
        amp = np.concatenate([[wp.info["amplitude"]], ci["member_amplitude"]])
        amp_spread = float(np.ptp(amp) / max(np.max(amp), 1e-6))
        ds = np.diff(np.asarray(wp.s, dtype=np.float64))
        line = np.array([float(np.sum(0.5 * (P[1:] + P[:-1]) * ds)) for P in Ps])
        spread = float(np.max(dist))
        ok = spread <= self.uniqueness_tol and amp_spread <= self.uniqueness_tol
        if not ok:
            if amp_spread <= self.uniqueness_tol:
                cause = ("the members reach the same amplitude, so the means have not converged: average longer "
                         "(dynamics.averaging = 'converge', a smaller dynamics.tol or a longer t_max)")
            else:
                cause = (f"the wheelset has more than one attractor at V = {V} m/s; choose a speed with one "
                         "(benchmarks/attractors.py)")
            warnings.warn(
                f"WearOperator: the time-mean wear power at {where or 'this profile'} depends on the initial "
                f"state (relative L2 distances {np.round(dist, 3).tolist()}, amplitudes "
                f"{np.round(amp * 1e3, 2).tolist()} mm from {self.uniqueness_states.tolist()}): {cause}",
                RailwearWarning, stacklevel=2)
        return {
            "uniqueness_initial_state": np.vstack([self._initial_state()[None, :], self.uniqueness_states]),
            "uniqueness_line_power": line, "uniqueness_distance_l2": dist,
            "uniqueness_motion_code": np.concatenate([[float(wp.info["motion_code"])], ci["member_motion_code"]]),
            "uniqueness_amplitude": amp,
            "uniqueness_flange_fraction": np.concatenate([[float(wp.info["flange_fraction"])],
                                                          ci["member_flange_fraction"]]),
            "uniqueness_converged": np.concatenate([[float(bool(wp.converged))], ci["member_converged"]]),
            "uniqueness_spread": spread, "uniqueness_ok": float(ok), "uniqueness_tol": self.uniqueness_tol,
        }


"""The study's own settings: the config keys that belong to no stage of the chain.

Most keys of a study config are fields of a stage's dataclass
(:class:`railwear.geometry.TrackSetup`, :class:`railwear.wheelset.WheelsetParams`,
:class:`railwear.wear.Averaging`, the wear laws of :mod:`railwear.wear`); the
config schema (:mod:`railwear.study.config`) reads their defaults, units and
bounds from those fields. The dataclasses here hold, the same way
(:func:`railwear.units.quantity`: SI default, the unit of the number in a study
file, bounds, one line of description), what only a study has: its running
distance and speed, the profiles' sources, the grids of the contact-geometry
table, the integrator's settings, the operator and the output.

:data:`STUDY_AVERAGING` lists where the default study's averaging window
departs from :class:`railwear.wear.Averaging`'s defaults.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields

from ..errors import ConfigError, RailwearWarning
from ..evolution import BALANCED_CANT_LIMIT
from ..track import SPECTRA
from ..units import factor, quantity
from ..wheelset import MAX_TABLE_NODES, WheelsetParams

__all__ = ["StudySettings", "WheelSettings", "RailSettings", "GeometrySettings", "ContactSettings",
           "WearSettings", "IntegratorSettings", "OperatorSettings", "OutputSettings", "CaseSettings",
           "VehicleSettings",
           "BALANCED_CANT_LIMIT", "IRREGULARITY_LEVELS",
           "STUDY_AVERAGING", "BUILTIN_WHEELS", "BUILTIN_RAILS", "AveragingWarning", "hunting_period",
           "SPEED_BOUNDS", "MAX_DISTANCE", "MIN_STEP", "MIN_RESAMPLE", "MAX_TABLE_NODES", "MAX_CHUNK_SAMPLES",
           "KLINGEL_CONICITY", "check_ranges", "check_sides", "averaging_warnings", "parse_inclination"]

# Ranges of the study's settings (SI). A value outside raises a ConfigError naming
# the key and the range; the ranges hold every real wheel-rail case with room to
# spare and keep a run from hanging or running out of memory:
#
# - speed in (0.1, 200) m/s: the wheel-rail speed record is 160 m/s (574.8 km/h);
#   below ~1e-3 m/s the creepages (slip / V) make the wheelset ODE so stiff that
#   one second of running takes minutes (measured 0.17 s at 1e-3 m/s, > 20 s at
#   1e-6 m/s for 0.5 s of running), and a walking-pace study means nothing;
# - distance up to 1e7 km: about ten times the longest service life of a wheel;
# - integrator steps from 1 m to 1e7 km; rtol below 100 (above 1 it only lets the depth
#   cap max_depth_per_step bind), atol below 10 mm (a tiny atol ends in a StepSizeError
#   with a checkpoint, not a hang);
# - the wear grid spacing 0 (the profile's own grid) or 0.01 to 2 mm: finer
#   than 0.01 mm gives > 10^4 profile points per evaluation, coarser than 2 mm
#   does not resolve a contact patch (about 10 mm);
# - the contact table: at most 2001 lateral shifts, 201 yaw angles and
#   MAX_TABLE_NODES nodes in all (the geometry kernel takes about 3 ms a node on a
#   CPU core at the default 0.1 mm grid, measured: 81 x 21 nodes in 4.9 s, and
#   the table is rebuilt at every operator evaluation).

#: open interval of the running speed [m/s]
SPEED_BOUNDS = (0.1, 200.0)
#: largest running distance [m] (1e7 km)
MAX_DISTANCE = 1.0e10
#: smallest integrator step [m] (bounds of first_step, min_step, max_step, step)
MIN_STEP = 1.0
#: smallest non-zero wear-grid spacing [m] (wheel.resample)
MIN_RESAMPLE = 1.0e-5
#: most contact-state samples per averaging chunk (t_chunk / dt_sample)
MAX_CHUNK_SAMPLES = 100_000
#: conicity of the hunting-period estimate (:func:`hunting_period`): half the
#: equivalent conicity of a new S1002 wheel on UIC60 1:40 (about 0.1-0.2, EN 15302
#: ranges); a low conicity gives a long wavelength, so the estimate errs on the
#: side of warning
KLINGEL_CONICITY = 0.05


class AveragingWarning(RailwearWarning):
    """The averaging of the wear power is legal but its result cannot be trusted (a window shorter
    than a hunting period, no discarded transient)."""


def hunting_period(V, r0=0.46, e=0.75, conicity=KLINGEL_CONICITY) -> float:
    """Klingel's estimate of the hunting period [s] of a free wheelset: wavelength
    ``L = 2 pi sqrt(r0 e / conicity)`` [m] (Klingel 1883) travelled at the speed ``V`` [m/s].

    ``r0`` rolling radius [m], ``e`` half distance of the contact points [m], ``conicity`` [-]
    (default :data:`KLINGEL_CONICITY`, a conservative low value: a longer period).
    With the defaults, L = 16.5 m: 0.12 s at 140 m/s.
    """
    return 2.0 * math.pi * math.sqrt(r0 * e / conicity) / V

#: standard profiles a study config may name instead of a file
BUILTIN_WHEELS = ("s1002",)
BUILTIN_RAILS = ("uic60", "60e1", "rail_60e1")

#: The default study's averaging of the wear power (SI), where it departs from
#: :class:`railwear.wear.Averaging`: the time mean is taken to convergence
#: ("converge", tol 0.02 as Averaging's), after a 1 s transient (about 19
#: flange-hunting periods of 0.053 s at the default speed; from every initial state of the survey
#: ``benchmarks/attractors.py`` the amplitude settles within 0.55 s), in chunks of
#: 0.5 s sampled every 1 ms, from a 6 mm lateral offset; at most 30 s, Averaging's (the 100 km
#: study's means converge within 5.5 s; run on to 100,000 km, 42 of its 885 evaluations needed
#: 10-27 s, from 413 km on); an ensemble of 4
#: trajectories (the worn profile of one trajectory moves by 3-6 % of the maximum wear under a
#: 1e-8 m change of its initial state, as the adaptive wear integrator then takes other steps;
#: with 4 members two seeds end 0.5 % apart: benchmarks/RESULTS.md, "Reproducibility").
STUDY_AVERAGING = {
    "averaging": "converge",
    "initial_state": [0.006, 0.0, 0.0, 0.0],
    "tol": 0.02,
    "t_transient": 1.0,
    "t_chunk": 0.5,
    "dt_sample": 0.001,
    "t_max": 30.0,
    "ensemble": 4,
}


@dataclass(frozen=True)
class StudySettings:
    """``[study]``: what is studied and where its files go."""

    name: str = quantity("default", None, "label of the study")
    distance: float = quantity(1.0e5, "m", "running distance of the study", config_unit="km", positive=True,
                               bounds=(0.0, MAX_DISTANCE))
    speed: float = quantity(170.0, "m/s", "running speed", config_unit="km/h", positive=True,
                            bounds=SPEED_BOUNDS)
    output_dir: str = quantity("railwear-study", None, "output folder (relative to the config file)")
    wear: str = quantity("wheel", None, "what wears: 'wheel' (the wheel over the running distance), 'rail' "
                         "(the rail under a wheel population, over the traffic rail.mgt) or 'both' (the wheel "
                         "study, then the rail under its worn wheels)", choices=("wheel", "rail", "both"))
    wheels: str = quantity("mean", None, "how the wheelset's wheels wear: 'mean' (one profile worn by both wheels "
                           "alike, the mean of the two: traffic in both directions) or 'each' (every wheel on its "
                           "own grid: the state and the results hold both, the measures per side)",
                           choices=("mean", "each"))


@dataclass(frozen=True)
class WheelSettings:
    """``[wheel]``: the wheel profile and the wear grid."""

    profile: str = quantity("s1002", None, "standard wheel profile (s1002) or a profile file")
    left: str | None = quantity(None, None, "new profile of the left wheel (standard or file, given in the "
                                "right-hand frame: flange toward y < 0; mirrored into place); default: profile; "
                                "needs study.wheels = 'each'")
    right: str | None = quantity(None, None, "new profile of the right wheel (standard or file); default: profile; "
                                 "needs study.wheels = 'each'")
    units: str = quantity("mm", None, "length unit of a profile file", choices=("mm", "m"))
    resample: float = quantity(0.5e-3, "m", "arc-length spacing of the wear grid (0 keeps the profile's own "
                               "grid; wheels of their own and of different lengths both take the finer one's "
                               "point count, each spaced evenly over its own length)", config_unit="mm",
                               nonneg=True, bounds=(0.0, 2.0e-3))


@dataclass(frozen=True)
class RailSettings:
    """``[rail]``: the rail profile and, for ``study.wear = "rail"`` or ``"both"``, its wear study."""

    profile: str = quantity("uic60", None, "standard rail profile (uic60, 60e1) or a profile file")
    left: str | None = quantity(None, None, "profile of the left rail (standard or file, given in the right-hand "
                                "frame: gauge side toward y < 0; mirrored into place); default: profile; wheel "
                                "study only")
    right: str | None = quantity(None, None, "profile of the right rail (standard or file); default: profile; wheel "
                                 "study only")
    units: str = quantity("mm", None, "length unit of a profile file", choices=("mm", "m"))
    mgt: float = quantity(1.0, "", "traffic of the rail study [million gross tonnes, Mt]", positive=True,
                          bounds=(0.0, 1.0e4))
    wheels: str = quantity("new", None, "wheel population of a rail study: 'new' (the study's new wheel) or a "
                           "wheel study's result file study.h5 (its recorded worn wheels); with study.wear = "
                           "'both' the wheel study just run")
    population: int = quantity(3, "", "wheels taken from a wheel study's recorded states (evenly over its "
                               "distance, the new and the final wheel included; equal shares of the traffic)",
                               positive=True, bounds=(1, 50))
    resample: float = quantity(0.5e-3, "m", "arc-length spacing of the rail's wear grid (0 keeps the profile's "
                               "own grid)", config_unit="mm", nonneg=True, bounds=(0.0, 2.0e-3))


@dataclass(frozen=True)
class GeometrySettings:
    """``[geometry]``: grids of the contact geometry and of the wheelset's contact table."""

    grid: float = quantity(1.0e-4, "m", "grid of the contact-geometry kernel", config_unit="mm", positive=True,
                           bounds=(1.0e-6, 2.0e-3))
    y_max: float = quantity(0.012, "m", "lateral range of the contact table", config_unit="mm", positive=True,
                            bounds=(0.0, 0.05))
    n_y: int = quantity(81, "", "lateral shifts of the contact table", positive=True, bounds=(2, 2002))
    yaw_max: float = quantity(0.012, "rad", "yaw range of the contact table", config_unit="mrad", positive=True,
                              bounds=(0.0, 0.05))
    n_yaw: int = quantity(3, "", "yaw angles of the contact table", positive=True, bounds=(1, 202))


@dataclass(frozen=True)
class ContactSettings:
    """``[contact]`` keys of the study (the patch solver and its grid are :class:`railwear.wear.Averaging`'s)."""

    law: str = quantity("she", None, "creep-force law of the wheelset dynamics",
                        choices=("she", "fastsim", "exact"))


@dataclass(frozen=True)
class WearSettings:
    """``[wear]`` choice of the law (its parameters are the wear laws' fields, :mod:`railwear.wear`)."""

    law: str = quantity("energy", None, "wear law", choices=("energy", "archard_kth", "usfd"))
    cellwise: bool = quantity(False, None, "apply the wear law cell by cell on every solved patch (true) or to "
                              "the time-mean power on a nominal patch (false)")


@dataclass(frozen=True)
class IntegratorSettings:
    """``[integrator]``: the wear-evolution integrator of the study (:func:`railwear.evolution.make_integrator`)."""

    method: str = quantity("rk12", None, "integration method: 'rk12', 'rk23' (adaptive), 'heun', 'euler', "
                           "'smoothed' (fixed step)", choices=("rk12", "rk23", "heun", "euler", "smoothed"))
    rtol: float = quantity(0.03, "", "relative tolerance on the wear depth (adaptive methods)", nonneg=True,
                           bounds=(0.0, 100.0))
    atol: float = quantity(5.0e-6, "m", "absolute tolerance on the wear depth (adaptive methods)",
                           config_unit="mm", positive=True, bounds=(1.0e-15, 1.0e-2))
    first_step: float = quantity(5.0e5, "m", "first step (adaptive methods)", config_unit="km", positive=True,
                                 bounds=(MIN_STEP, MAX_DISTANCE))
    max_step: float = quantity(5.0e6, "m", "largest step", config_unit="km", positive=True,
                               bounds=(MIN_STEP, MAX_DISTANCE))
    min_step: float = quantity(1.0e3, "m", "smallest step (a smaller one raises StepSizeError, with a "
                               "checkpoint)", config_unit="km", positive=True, bounds=(MIN_STEP, MAX_DISTANCE))
    step: float = quantity(2.0e6, "m", "step of the fixed-step methods", config_unit="km", positive=True,
                           bounds=(MIN_STEP, MAX_DISTANCE))
    max_depth_per_step: float = quantity(1.0e-4, "m", "cap on the wear depth added in one step",
                                         config_unit="mm", positive=True, bounds=(1.0e-12, 1.0e-2))
    smoothing_length: float = quantity(3.0e-3, "m", "'smoothed': wavelength cutoff 2 pi x this over the life",
                                       config_unit="mm", nonneg=True, bounds=(0.0, 0.1))


@dataclass(frozen=True)
class VehicleSettings:
    """``[vehicle]`` keys of the study besides the fields of :class:`railwear.wheelset.WheelsetParams`."""

    model: str = quantity("wheelset", None, "vehicle model: 'wheelset' (one wheelset held by its primary "
                          "suspension to a frame that follows the track) or 'bogie' (two such wheelsets in "
                          "Cooperrider's bogie, the [bogie] section; railwear.wheelset.BogieModel)",
                          choices=("wheelset", "bogie"))


@dataclass(frozen=True)
class OperatorSettings:
    """``[operator]``: which wear-speed operator the study integrates."""

    kind: str = quantity("wheelset", None, "'wheelset' (the real chain) or 'synthetic' (a fast stand-in)",
                         choices=("wheelset", "synthetic"))
    synthetic: dict = quantity({}, None, "options of railwear.evolution.SyntheticOperator (SI)")


@dataclass(frozen=True)
class OutputSettings:
    """``[output]``: diagnostics and figures."""

    conicity_amplitude: float = quantity(3.0e-3, "m", "amplitude of the equivalent conicity (EN 15302)",
                                         config_unit="mm", positive=True, bounds=(1.0e-4, 1.0e-2))
    figures: bool = quantity(True, None, "draw the study's figures (the command line draws them)")
    stage_figures: bool = quantity(True, None, "also the geometry and wheelset figures of the initial and "
                                   "final profiles")


#: irregularity levels of a ``[[case]]``: "none" (the perfect track) or a spectrum of
#: :data:`railwear.track.SPECTRA` (ERRI B176 "erri-low", "erri-high"; FRA "fra-1" ... "fra-6")
IRREGULARITY_LEVELS = ("none",) + tuple(SPECTRA)


@dataclass(frozen=True)
class CaseSettings:
    """One ``[[case]]`` of a load collective: a running condition and its share of the distance.

    A study with ``[[case]]`` tables integrates the weighted sum of the cases' wear rates
    (:class:`railwear.evolution.CollectiveOperator`); the weights are normalised by their sum.
    Keys left out take these defaults (``speed`` the study's, ``mu`` the vehicle's).
    """

    name: str = quantity("", None, "label of the case (default: 'case <i>')")
    weight: float = quantity(1.0, "", "share of the running distance (normalised over the cases)",
                             positive=True, bounds=(0.0, 1.0e6))
    radius: float = quantity(math.inf, "m", "radius of the curve ('inf' or left out: tangent track)",
                             positive=True, bounds=(10.0, None))
    direction: str = quantity("right", None, "direction the curve turns, 'left' or 'right'",
                              choices=("left", "right"))
    superelevation: float = quantity(0.0, "m", "cant over the 1.5 m cant base, or 'balanced' (b V^2 / (g R) at "
                                     "the case's speed, at most BALANCED_CANT_LIMIT)", config_unit="mm",
                                     nonneg=True, bounds=(0.0, 0.3))
    speed: float = quantity(None, "m/s", "running speed of the case (default: study.speed)", config_unit="km/h",
                            positive=True, bounds=SPEED_BOUNDS)
    level: str = quantity("none", None, "track irregularities: 'none' or a spectrum of railwear.track.SPECTRA",
                          choices=IRREGULARITY_LEVELS)
    seed: int = quantity(0, "", "seed of the case's irregularity realisation", nonneg=True, bounds=(0, 2**63))
    mu: float = quantity(None, "", "friction coefficient of the case (default: vehicle.mu)", bounds=(0.0, 1.5))


def _err(key, msg):
    return ConfigError(f"{key}: {msg}")


def _field(name, owner=None):
    return {f.name: f for f in fields(owner or StudySettings)}[name]


def check_sides(values, check_profile) -> None:
    """The per-side profiles (``wheel.left``/``right``, ``rail.left``/``right``, each checked by
    ``check_profile(key, value, builtins)``) and ``study.wheels`` against the rest of validated config
    ``values``: a :class:`railwear.ConfigError` naming the key of a combination the chain cannot run."""
    for sec, builtins in (("wheel", BUILTIN_WHEELS), ("rail", BUILTIN_RAILS)):
        for side in ("left", "right"):
            if values[sec].get(side) is not None:
                values[sec][side] = check_profile(f"{sec}.{side}", values[sec][side], builtins)
    each = values["study"]["wheels"] == "each"
    wheel_pair = [s for s in ("left", "right") if values["wheel"].get(s) is not None]
    rail_pair = [s for s in ("left", "right") if values["rail"].get(s) is not None]
    if wheel_pair and not each:
        raise ConfigError(f"wheel.{wheel_pair[0]}: wheels of their own need study.wheels = 'each' (with 'mean' both "
                          "wheels wear one profile, wheel.profile)")
    if rail_pair and values["study"]["wear"] != "wheel":
        raise ConfigError(f"rail.{rail_pair[0]}: the rail study wears one rail, rail.profile; rails of their own "
                          "are for the wheel study (study.wear = 'wheel')")
    if not each:
        return
    for key, bad, why in (
            ("study.wear", values["study"]["wear"] != "wheel", "the rail study's wheel population wears one profile"),
            ("vehicle.model", values["vehicle"].get("model", "wheelset") != "wheelset",
             "the bogie's four wheels wear one profile"),
            ("integrator.method", values["integrator"]["method"] == "smoothed",
             "the smoothed method's Laplacian runs on one wheel's grid"),
            ("operator.kind", values["operator"]["kind"] != "wheelset", "the synthetic operator has no wheels")):
        if bad:
            raise ConfigError(f"{key}: study.wheels = 'each' is not available here ({why}); use study.wheels = "
                              "'mean'")


def check_ranges(values) -> None:
    """Checks across the keys of validated config ``values`` (each in its config unit): the wear
    grid, the contact-table size, the averaging window, the integrator's steps; a
    :class:`railwear.ConfigError` naming the key."""
    ds = values["wheel"]["resample"] * 1e-3
    if 0 < ds < MIN_RESAMPLE:
        raise _err("wheel.resample", f"must be 0 (keep the profile's grid) or at least {MIN_RESAMPLE * 1e3:g} mm, "
                                     f"got {values['wheel']['resample']!r}")
    ds = values["rail"]["resample"] * 1e-3
    if 0 < ds < MIN_RESAMPLE:
        raise _err("rail.resample", f"must be 0 (keep the profile's grid) or at least {MIN_RESAMPLE * 1e3:g} mm, "
                                    f"got {values['rail']['resample']!r}")
    g = values["geometry"]
    if g["n_y"] * g["n_yaw"] > MAX_TABLE_NODES:
        raise _err("geometry.n_y", f"n_y x n_yaw = {g['n_y']} x {g['n_yaw']} exceeds {MAX_TABLE_NODES} nodes of "
                                   "the contact table (rebuilt at every operator evaluation); use fewer")
    dyn = values["dynamics"]
    if dyn["t_max"] < dyn["dt_sample"]:
        raise _err("dynamics.t_max", f"({dyn['t_max']} s) is shorter than dynamics.dt_sample "
                                     f"({dyn['dt_sample']} s): nothing would be averaged")
    it = values["integrator"]
    if it["min_step"] > it["max_step"]:
        raise _err("integrator.min_step", f"({it['min_step']} km) exceeds integrator.max_step ({it['max_step']} km)")
    if it["first_step"] > it["max_step"]:
        raise _err("integrator.first_step", f"({it['first_step']} km) exceeds integrator.max_step "
                                            f"({it['max_step']} km)")


def averaging_warnings(values) -> list:
    """Why the averaging of a study's wear power cannot be trusted, in words (empty: nothing).

    An averaging window (``dynamics.t_max``) or a transient (``dynamics.t_transient``)
    shorter than one hunting period, estimated by :func:`hunting_period`
    from the speed, ``track.r0``, ``vehicle.e`` and a conservative conicity. The synthetic
    operator does not average.
    """
    if values["operator"]["kind"] != "wheelset":
        return []
    V = values["study"]["speed"] * factor(_field("speed").metadata["railwear"].config_unit)
    e = values["vehicle"].get("e", WheelsetParams().e)
    T = hunting_period(V, r0=values["track"]["r0"], e=e)
    dyn = values["dynamics"]
    where = (f"about {T:.3g} s at {V:.4g} m/s (Klingel's wavelength 2 pi sqrt(r0 e / conicity) at conicity "
             f"{KLINGEL_CONICITY})")
    out = []
    if dyn["t_max"] < T:
        out.append(f"dynamics.t_max = {dyn['t_max']:g} s is shorter than one hunting period, {where}: the mean wear "
                   "power depends on where the window falls in the cycle and cannot be trusted; average over "
                   "several periods")
    if dyn["t_transient"] < T:
        out.append(f"dynamics.t_transient = {dyn['t_transient']:g} s is shorter than one hunting period, {where}: the "
                   "average includes the start from dynamics.initial_state and cannot be trusted; discard a few "
                   "periods")
    return out


def parse_inclination(key, value) -> float:
    """A rail inclination: a number tan(angle) or a ratio ``"1:N"`` / ``"1/N"`` (N > 0)."""
    if isinstance(value, bool):
        raise _err(key, "expected a number or '1:N'")
    if isinstance(value, (int, float)):
        x = float(value)
    elif isinstance(value, str):
        m = re.match(r"^\s*1\s*[:/]\s*(\d+(?:\.\d*)?)\s*$", value)
        if not m:
            raise _err(key, f"expected a number (tan of the angle) or '1:N' / '1/N', got {value!r}")
        n = float(m.group(1))
        if not n > 0:
            raise _err(key, f"the ratio 1:N needs N > 0 (1:40 is the usual inclination), got {value!r}")
        x = 1.0 / n
    else:
        raise _err(key, f"expected a number or '1:N', got {value!r}")
    if not (math.isfinite(x) and 0 <= x < 0.2):
        raise _err(key, f"must lie in [0, 0.2) (tan of the angle), got {value!r}")
    return x

"""Study configuration: a TOML file (or a dict) validated into a :class:`StudyConfig`.

Every key has a default (:func:`default_config`, also shipped as
``railwear/data/default_study.toml``), a unit and a description, all read
from one place: the field of the dataclass the key configures (:data:`SCHEMA`
is built from :class:`railwear.geometry.TrackSetup`,
:class:`railwear.wheelset.WheelsetParams`, :class:`railwear.wear.Averaging`,
the wear laws of :mod:`railwear.wear` and the study's own settings,
:mod:`railwear.study.settings`). A value is either a plain number in the
key's config unit, or a string ``"<number> <unit>"`` in any unit of the same
dimension (``distance = "1e8 m"``, ``speed = "60 m/s"``). Unknown sections
or keys, values of the wrong type, incompatible units, values outside the
key's range (the ``bounds`` of its dataclass field: ``study.speed`` in
(0.36, 720) km/h, ``contact.nx`` in [2, 400], ...), missing profile files ...
raise :class:`railwear.ConfigError` whose message starts with the dotted key
(``"integrator.rtol: ..."``). The stage objects are built from the values
(:class:`~railwear.geometry.TrackSetup`, :class:`~railwear.wheelset.WheelsetParams`,
:class:`~railwear.wear.Averaging`, the wear law, the integrator), and their
errors are reported under the key the user typed (``"track.gauge: ..."``).
A legal averaging whose result cannot be trusted (a window or a transient
shorter than one hunting period) gives a
:class:`railwear.study.settings.AveragingWarning`. Validation touches no
computation.

Sections and keys (config unit in brackets)
-------------------------------------------
``[study]``      name, distance [km], speed [km/h], output_dir (relative to the config file)
``[wheel]``      profile ("s1002" or a file), units ("mm"/"m", for files), resample [mm] (uniform
                 arc-length spacing of the wear grid; 0 keeps the profile's own grid)
``[rail]``       profile ("uic60", "60e1" or a file), units
``[track]``      gauge [m], gauge_depth [m], rail_inclination [-] (a number or "1:40"),
                 flange_back_spacing [m], r0 [m] (fields of TrackSetup)
``[vehicle]``    model ("wheelset" or "bogie"; :class:`railwear.study.settings.VehicleSettings`) and
                 any field of :class:`railwear.wheelset.WheelsetParams`, SI; keys left out keep
                 the dataclass's default (and the wheelset)
``[bogie]``      any field of :class:`railwear.wheelset.BogieParams`, SI (only with
                 vehicle.model = "bogie"; the section enters a config only when given)
``[contact]``    law (creep-force law of the wheelset: "she", "fastsim", "exact"),
                 normal (normal problem of the wear power's patches: "hertz", "numerical"), tangential
                 ("fastsim", "exact"; solver is its deprecated name), bound, nx, ny (patch grid)
``[geometry]``   grid [mm] (geometry kernel grid), y_max [mm], n_y, yaw_max [mrad], n_yaw
``[dynamics]``   initial_state ([y m, psi rad, ydot m/s, psidot rad/s]), averaging ("fixed": the mean
                 power over exactly t_max after the transient, so that F depends smoothly on the
                 profile; "converge": stop when the running mean changes less than tol), tol [-],
                 t_transient [s], t_chunk [s], dt_sample [s], t_max [s] (see railwear.wear.mean_wear_power)
``[wear]``       law ("energy", "archard_kth", "usfd"), beta [kg/J], density [kg/m^3],
                 k1..k4 [-], hardness [GPa], pressure [MPa], patch_length [mm]
                 (KTH/USFD nominal patch; the KTH law takes the friction coefficient vehicle.mu)
``[integrator]`` method ("rk23", "rk12", "heun", "euler", "smoothed"), rtol [-], atol [mm],
                 first_step [km], max_step [km], min_step [km], step [km] (fixed-step methods),
                 max_depth_per_step [mm], smoothing_length [mm]
``[operator]``   kind ("wheelset" or "synthetic"), synthetic (table of SyntheticOperator options, SI)
``[output]``     conicity_amplitude [mm], figures (bool), stage_figures (bool: also the geometry
                 and wheelset figures of the initial and final profiles)

Renamed keys raise a :class:`ConfigError` naming the new key: ``track.cant`` is
``track.rail_inclination``; the nominal rolling radius is ``track.r0`` only
(``vehicle.r0`` is gone).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import inspect
import json
import math
import os
import pathlib
import re
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, RailwearError
from ..evolution import SyntheticOperator
from ..geometry import TrackSetup
from ..wear import ArchardKTH, Averaging, EnergyLaw
from ..wheelset import BogieParams, WheelsetParams
from . import settings as st
from .keys import Spec, check_value, key_error, number_of, section_of, spec_of, to_si
from .tomlio import to_toml

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

__all__ = ["StudyConfig", "Spec", "SCHEMA", "RENAMED", "OPTIONAL_SECTIONS", "default_config", "load_config",
           "to_toml", "config_unit", "averaging_of", "bogie_params"]


#: ``[contact]`` keys that are :class:`railwear.wear.Averaging` fields (``solver``: the deprecated
#: name of ``tangential``, accepted with a RailwearWarning)
_PATCH_KEYS = ("normal", "tangential", "solver", "bound", "nx", "ny")


def _build_schema() -> dict:
    avg = st.STUDY_AVERAGING
    return {
        "study": section_of(st.StudySettings),
        "wheel": section_of(st.WheelSettings),
        "rail": section_of(st.RailSettings),
        "track": {
            "gauge": spec_of(TrackSetup, "gauge"),
            "gauge_depth": spec_of(TrackSetup, "gauge_depth"),
            "rail_inclination": spec_of(TrackSetup, "rail_inclination", kind="inclination"),
            "flange_back_spacing": spec_of(TrackSetup, "flange_back_spacing"),
            "r0": spec_of(TrackSetup, "r0"),
        },
        "vehicle": {"model": spec_of(st.VehicleSettings, "model", given_only=True),
                    **{f.name: spec_of(WheelsetParams, f.name, given_only=True)
                       for f in dataclasses.fields(WheelsetParams)}},
        "bogie": {f.name: spec_of(BogieParams, f.name, given_only=True) for f in dataclasses.fields(BogieParams)},
        "contact": {"law": spec_of(st.ContactSettings, "law"), **section_of(Averaging, _PATCH_KEYS)},
        "geometry": section_of(st.GeometrySettings),
        "dynamics": {
            "initial_state": spec_of(Averaging, "initial_state", default=avg["initial_state"], kind="list"),
            **{k: spec_of(Averaging, k, default=avg[k]) for k in ("averaging", "tol", "t_transient", "t_chunk", "dt_sample",
                                                               "t_max")},
            "engine": spec_of(Averaging, "engine"),
            "ensemble": spec_of(Averaging, "ensemble", default=avg["ensemble"], kind="int"),
            "seed": spec_of(Averaging, "seed"),
        },
        "wear": {
            "law": spec_of(st.WearSettings, "law"),
            "cellwise": spec_of(st.WearSettings, "cellwise"),
            "beta": spec_of(EnergyLaw, "beta"),
            "density": spec_of(EnergyLaw, "density"),
            **section_of(ArchardKTH, ["k1", "k2", "k3", "k4", "hardness", "pressure", "patch_length"]),
        },
        "integrator": section_of(st.IntegratorSettings),
        "operator": section_of(st.OperatorSettings),
        "output": section_of(st.OutputSettings),
    }


#: {section: {key: Spec}}, built from the dataclasses' fields
SCHEMA = _build_schema()

#: sections that enter a config's values only when it gives them (a config without them, the
#: default study's included, keeps its values and digest)
OPTIONAL_SECTIONS = ("bogie",)

#: keys that were renamed or removed: (section, key) -> what to write instead
RENAMED = {
    ("track", "cant"): "track.rail_inclination (the rail inclination; cant is the superelevation of the track)",
    ("vehicle", "r0"): "track.r0 (the nominal rolling radius is the track set-up's, one value for the study)",
}

def config_unit(key: str) -> str:
    """The config unit of a dotted key (``"study.speed"`` -> ``"km/h"``), ``""`` when it has none."""
    sec, _, k = key.partition(".")
    spec = SCHEMA.get(sec, {}).get(k)
    return (spec.unit or "") if spec is not None else ""


def default_config() -> dict:
    """The default study as a plain nested dict (values in each key's documented unit)."""
    out = {}
    for sec, keys in SCHEMA.items():
        out[sec] = {k: copy.deepcopy(spec.default) for k, spec in keys.items()
                    if spec.default is not None and not spec.given_only}
    return out


def _check_profile(key, value, builtins, base_dir):
    if value.lower() in builtins:
        return value.lower()
    p = pathlib.Path(value)
    if not p.is_absolute() and base_dir is not None:
        p = pathlib.Path(base_dir) / p
    if not p.is_file():
        raise key_error(key, f"{value!r} is neither a standard profile ({', '.join(builtins)}) nor an existing "
                        f"file (looked for {p})")
    return str(p.resolve())


def _check_wheel_source(value, base_dir):
    """``rail.wheels``: "new" or an existing result file (made absolute, relative to the config's folder)."""
    if str(value).strip().lower() == "new":
        return "new"
    p = pathlib.Path(value)
    if not p.is_absolute() and base_dir is not None:
        p = pathlib.Path(base_dir) / p
    if not p.is_file():
        raise key_error("rail.wheels", f"{value!r} is neither 'new' nor an existing wheel study result file "
                                  f"(looked for {p})")
    return str(p.resolve())


def _check_params(sec, table, cls):
    """``[vehicle]`` / ``[bogie]``: the given fields of ``cls`` (WheelsetParams / BogieParams; numbers in
    their config units, flags true/false) and ``vehicle.model``."""
    keys = SCHEMA[sec]
    out = {}
    for k, v in table.items():
        spec = keys[k]
        if spec.kind in ("choice", "bool"):
            out[k] = check_value(f"{sec}.{k}", v, spec, None)
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise key_error(f"{sec}.{k}", f"expected a finite number in SI units, got {v!r}")
        out[k] = number_of(f"{sec}.{k}", v, spec)
    _build(sec, lambda: cls(**{k: v if keys[k].kind == "bool" else to_si(v, keys[k]) for k, v in out.items()
                               if k != "model"}))
    return out


def bogie_params(cfg) -> BogieParams:
    """The :class:`railwear.wheelset.BogieParams` of a config (keys its ``[bogie]`` leaves out keep the defaults)."""
    table = cfg.values.get("bogie", {})
    return BogieParams(**{k: to_si(v, SCHEMA["bogie"][k]) for k, v in table.items()})


def _key_of(section, message, names):
    """The dotted config key a stage's error message is about: the first field of ``names``
    ({field: key}) the message names (``TrackSetup.gauge`` or ``gauge``), else the section."""
    best = None
    for name, key in names.items():
        m = re.search(rf"(?<![\w.])(?:\w+\.)?{re.escape(name)}(?!\w)", message)
        if m and (best is None or m.start() < best[0]):
            best = (m.start(), key)
    return best[1] if best else section


def _build(section, build, names=None):
    """Build a stage object (``build()``); its railwear error becomes a ConfigError naming the
    config key (``"track.flange_back_spacing: ..."``) instead of the stage's field."""
    names = names if names is not None else {k: f"{section}.{k}" for k in SCHEMA[section]}
    try:
        return build()
    except RailwearError as exc:
        msg = re.sub(r"\b(TrackSetup|WheelsetParams|BogieParams|Averaging|EnergyLaw|ArchardKTH|USFDTGamma|"
                     r"SyntheticOperator|Integrator)\.", "", str(exc))
        raise key_error(_key_of(section, msg, names), msg) from exc


def _check_track(values):
    """``[track]``: the values must make a :class:`TrackSetup` (its bounds)."""
    _build("track", lambda: TrackSetup(**{k: to_si(v, SCHEMA["track"][k]) for k, v in values.items()}))


def averaging_of(values) -> Averaging:
    """The :class:`railwear.wear.Averaging` of validated ``[dynamics]`` and ``[contact]`` values (SI)."""
    dyn, c = values["dynamics"], values["contact"]
    kw = {k: to_si(dyn[k], SCHEMA["dynamics"][k]) for k in ("averaging", "tol", "t_transient", "t_chunk",
                                                              "dt_sample", "t_max")}
    kw.update({k: c[k] for k in _PATCH_KEYS if c.get(k) is not None})
    kw.update({k: dyn[k] for k in ("engine", "ensemble", "seed") if dyn.get(k) is not None})
    if kw.get("ensemble") == 0:                    # 0: one trajectory from initial_state (TOML has no None)
        del kw["ensemble"]
    return Averaging(initial_state=tuple(dyn["initial_state"]), **kw)


def _check_averaging(values):
    """``[dynamics]`` and the patch keys of ``[contact]`` must make an :class:`Averaging`."""
    names = {k: f"dynamics.{k}" for k in SCHEMA["dynamics"]}
    names.update({k: f"contact.{k}" for k in _PATCH_KEYS})
    _build("dynamics", lambda: averaging_of(values), names)


#: options of the synthetic operator that are counts: (smallest, largest)
_SYNTHETIC_COUNTS = {"n": (8, 10_000), "n_phases": (1, 1_000)}


def _check_synthetic(table):
    sig = inspect.signature(SyntheticOperator.__init__)
    allowed = {n for n in sig.parameters if n not in ("self", "law", "V", "fail_after")}
    out = {}
    for k, v in table.items():
        key = f"operator.synthetic.{k}"
        if k not in allowed:
            raise key_error(key, f"unknown option; known: {sorted(allowed)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise key_error(key, f"expected a positive number (SI), got {v!r}")
        if k in _SYNTHETIC_COUNTS:
            lo, hi = _SYNTHETIC_COUNTS[k]
            if v != int(v) or not lo <= v <= hi:
                raise key_error(key, f"expected an integer in [{lo}, {hi}], got {v!r}")
        elif not 1e-12 < v < 1e20:
            raise key_error(key, f"expected a number in (1e-12, 1e20) (SI), got {v!r}")
        out[k] = v
    _build("operator", lambda: SyntheticOperator(**out), {k: f"operator.synthetic.{k}" for k in out})
    return out


def _check_stages(cfg):
    """Build the wear law and the integrator as the runner does (their errors name the key)."""
    from .build import build_integrator, build_law  # the builders import this module

    _build("wear", lambda: build_law(cfg))
    _build("integrator", lambda: build_integrator(cfg, np.linspace(0.0, 0.12, 241)))


@dataclass(frozen=True, eq=False)
class StudyConfig:
    """A validated study configuration.

    ``values``: nested dict, each value in its key's documented unit (module
    docstring), every key present (None = the callee's default).
    ``base_dir``: directory relative paths were resolved against.
    Use :meth:`si` for SI values and :meth:`to_dict` / :meth:`to_toml` to save.
    """

    values: dict
    base_dir: str | None = None

    def __getitem__(self, section):
        return self.values[section]

    def si(self, section, key):
        """The value of ``section.key`` in SI units."""
        v = self.values[section][key]
        spec = SCHEMA[section].get(key)
        return v if spec is None else to_si(v, spec)

    def to_dict(self) -> dict:
        """A plain nested dict that :func:`load_config` turns back into an equal config."""
        return copy.deepcopy(self.values)

    def to_toml(self) -> str:
        return to_toml(self.to_dict())

    def to_json(self) -> str:
        return json.dumps(self.values, sort_keys=True)

    @property
    def digest(self) -> str:
        """SHA-256 of the canonical JSON of the physics keys (excludes study.output_dir and output.figures)."""
        v = copy.deepcopy(self.values)
        v["study"].pop("output_dir", None)
        v["output"].pop("figures", None)
        v["output"].pop("stage_figures", None)
        return hashlib.sha256(json.dumps(v, sort_keys=True).encode()).hexdigest()

    def output_dir(self) -> pathlib.Path:
        p = pathlib.Path(self.values["study"]["output_dir"])
        if not p.is_absolute() and self.base_dir is not None:
            p = pathlib.Path(self.base_dir) / p
        return p

    def replace(self, **sections) -> "StudyConfig":
        """A new validated config with some keys changed: ``cfg.replace(study={"distance": 10.0})``."""
        d = self.to_dict()
        for sec, kv in sections.items():
            if sec == "case":  # the [[case]] tables: replaced as a whole (None: no collective)
                d.pop("case", None)
                if kv is not None:
                    d["case"] = copy.deepcopy(list(kv))
                continue
            d.setdefault(sec, {}).update(kv)
        return load_config(d, base_dir=self.base_dir)


def load_config(path_or_dict=None, *, base_dir=None) -> StudyConfig:
    """Validate a study config (TOML path, dict, or None for the default study).

    Missing keys take their defaults; unknown sections/keys, bad types or
    units, non-positive distances and missing profile files raise
    :class:`ConfigError` naming the key.
    """
    if path_or_dict is None:
        raw = {}
    elif isinstance(path_or_dict, StudyConfig):
        return path_or_dict
    elif isinstance(path_or_dict, dict):
        raw = copy.deepcopy(path_or_dict)
    elif not isinstance(path_or_dict, (str, os.PathLike)):
        raise ConfigError(f"config: expected a TOML file path, a dict of sections or None, got "
                          f"{type(path_or_dict).__name__} {path_or_dict!r:.80}")
    else:
        p = pathlib.Path(path_or_dict)
        if not p.is_file():
            raise ConfigError(f"config: file {str(p)!r} does not exist")
        try:
            raw = tomllib.loads(p.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"config: {p} is not valid TOML: {exc}") from exc
        if base_dir is None:
            base_dir = str(p.resolve().parent)
    if not isinstance(raw, dict):
        raise ConfigError("config: expected a table of sections")
    values = {}
    cases = raw.pop("case", None)  # the [[case]] array of tables of a load collective (railwear.study.cases)
    for sec in raw:
        if sec not in SCHEMA:
            raise key_error(sec, f"unknown section; known sections: {sorted(SCHEMA)}")
        if not isinstance(raw[sec], dict):
            raise key_error(sec, f"expected a table ([{sec}]), got {raw[sec]!r}")
    for sec, keys in SCHEMA.items():
        given = raw.get(sec, {})
        for k in given:
            if (sec, k) in RENAMED:
                raise key_error(f"{sec}.{k}", f"this key is gone; use {RENAMED[sec, k]}")
            if k not in keys:
                what = {"vehicle": "wheelset parameter", "bogie": "bogie parameter"}.get(sec, "key")
                raise key_error(f"{sec}.{k}", f"unknown {what}; known keys of [{sec}]: {sorted(keys)}")
        if sec == "vehicle":
            values[sec] = _check_params(sec, given, WheelsetParams)
            continue
        if sec in OPTIONAL_SECTIONS:       # [bogie]: read only for vehicle.model = "bogie"
            if given and values["vehicle"].get("model", "wheelset") != "bogie":
                raise key_error(f"bogie.{next(iter(given))}", "the [bogie] section needs vehicle.model = \"bogie\" (the "
                                                        "study runs the single wheelset otherwise)")
            if given:
                values[sec] = _check_params(sec, given, BogieParams)
            continue
        out = {}
        for k, spec in keys.items():
            v = given.get(k, copy.deepcopy(spec.default))
            out[k] = check_value(f"{sec}.{k}", v, spec, base_dir)
        values[sec] = out
    values["wheel"]["profile"] = _check_profile("wheel.profile", values["wheel"]["profile"], st.BUILTIN_WHEELS,
                                                base_dir)
    values["rail"]["profile"] = _check_profile("rail.profile", values["rail"]["profile"], st.BUILTIN_RAILS,
                                               base_dir)
    values["rail"]["wheels"] = _check_wheel_source(values["rail"]["wheels"], base_dir)
    st.check_sides(values, lambda key, v, builtins: _check_profile(key, v, builtins, base_dir))
    values["operator"]["synthetic"] = _check_synthetic(values["operator"]["synthetic"])
    _check_track(values["track"])
    _check_averaging(values)
    st.check_ranges(values)
    if values["study"]["wear"] != "wheel" and values["vehicle"].get("model", "wheelset") != "wheelset":
        raise key_error("vehicle.model", f"study.wear = {values['study']['wear']!r}: the rail study runs the single "
                                    "wheelset (the bogie is not applied to the rail yet); use 'wheelset'")
    if cases is not None:
        from .cases import check_cases

        values["case"] = check_cases(cases, values)
        if values["study"]["wear"] != "wheel":  # the rail's collective: the traffic of one site
            site = {(c["radius"], c["direction"] if c["radius"] != math.inf else "", c["superelevation"])
                    for c in values["case"]}
            if len(site) > 1:
                raise key_error("case", f"study.wear = {values['study']['wear']!r}: the [[case]] tables of a rail study "
                                   "are the traffic of one rail site and must share its radius, direction and "
                                   "superelevation")
    cfg = StudyConfig(values=values, base_dir=base_dir)
    _check_stages(cfg)
    for msg in st.averaging_warnings(values):
        warnings.warn(msg, st.AveragingWarning, stacklevel=2)
    return cfg

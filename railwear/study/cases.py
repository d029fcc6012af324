"""The load collective of a study config: its ``[[case]]`` array of tables.

Each ``[[case]]`` is a running condition with its share of the running distance
(:class:`railwear.study.settings.CaseSettings`: the keys, their units, defaults
and bounds)::

    [[case]]
    name = "R 500"            # a label (default "case <i>")
    weight = 0.05             # share of the running distance (> 0; normalised by the sum)
    radius = 500.0            # m; "inf" or left out: tangent track
    direction = "right"       # "left" or "right"
    superelevation = "balanced"   # mm over the 1.5 m cant base, or "balanced"
    speed = 108.0             # km/h (default: study.speed)
    level = "erri-low"        # irregularities: "none" or a spectrum of railwear.track.SPECTRA
    seed = 3                  # seed of the irregularity realisation
    mu = 0.3                  # friction coefficient (default: vehicle.mu)

The weights are normalised by their sum (0.6/0.2/0.15/0.05 and 60/20/15/5 are
the same collective). ``superelevation = "balanced"`` is the cant of zero
unbalanced lateral acceleration at the case's speed, at most
:data:`railwear.evolution.BALANCED_CANT_LIMIT` (160 mm)
(:func:`railwear.evolution.balanced_superelevation`). The study's wear rate is
the weighted sum of the cases' rates (:class:`railwear.evolution.CollectiveOperator`);
the wheel's wear is the mean of the left and right wheel's (traffic in both
directions). A config without ``[[case]]`` is the single case of ``study.speed``
on tangent track, with the :class:`railwear.evolution.WearOperator` of before.

Errors name the case and key (``"case[2].radius: ..."``), like the other sections'.
"""

from __future__ import annotations

import copy
import dataclasses
import math

from ..errors import ConfigError, RailwearError
from ..evolution import LoadCase, balanced_superelevation
from ..track import Irregularities
from ..wheelset import Curve
from . import settings as st
from .keys import check_value, key_error, number_of, spec_of, to_si

__all__ = ["CASE_SCHEMA", "CASE_UNITS", "check_cases", "build_cases", "case_si"]

#: {key: Spec} of a ``[[case]]`` table, from :class:`railwear.study.settings.CaseSettings`
CASE_SCHEMA = {f.name: spec_of(st.CaseSettings, f.name, kind="float" if f.name in ("speed", "mu") else None)
               for f in dataclasses.fields(st.CaseSettings)}
#: the most cases of one collective (each is a mean-power run per operator evaluation)
MAX_CASES = 256


def _check_one(i, table, values) -> dict:
    where = f"case[{i}]"
    if not isinstance(table, dict):
        raise key_error(where, f"expected a table ([[case]]), got {table!r}")
    unknown = sorted(set(table) - set(CASE_SCHEMA))
    if unknown:
        raise key_error(f"{where}.{unknown[0]}", f"unknown key; known keys of [[case]]: {sorted(CASE_SCHEMA)}")
    out = {}
    for k, spec in CASE_SCHEMA.items():
        key = f"{where}.{k}"
        v = table.get(k, copy.deepcopy(spec.default))
        if k == "name":
            if v == "":
                v = f"case {i}"
            if not isinstance(v, str) or not v.strip():
                raise key_error(key, f"expected a non-empty string, got {v!r}")
            out[k] = v
        elif k == "radius":
            if isinstance(v, str) and v.strip().lower() in ("inf", "infinity", "tangent"):
                out[k] = "inf"
            elif isinstance(v, float) and math.isinf(v) and v > 0:
                out[k] = "inf"
            else:
                out[k] = number_of(key, v, spec)
        elif k == "superelevation" and isinstance(v, str) and v.strip().lower() == "balanced":
            out[k] = "balanced"
        else:
            out[k] = check_value(key, v, spec, None)
    if out["speed"] is None:
        out["speed"] = values["study"]["speed"]  # km/h, the study's unit
    _case_objects(out, where, values)  # the curve and the irregularities must build
    return out


def check_cases(raw, values) -> list:
    """The validated ``[[case]]`` tables (``raw``: the TOML array of tables), each key in its config
    unit; ``values``: the validated sections (``study.speed`` is the default speed, ``vehicle.mu``
    the default friction). Raises :class:`railwear.ConfigError` naming ``case[i].<key>``."""
    if isinstance(raw, dict):
        raise key_error("case", "expected an array of tables ([[case]], one per running condition), got one table "
                           "([case]); write [[case]]")
    if not isinstance(raw, (list, tuple)) or not raw:
        raise key_error("case", f"expected an array of at least one table ([[case]]), got {raw!r}")
    if len(raw) > MAX_CASES:
        raise key_error("case", f"{len(raw)} cases exceed {MAX_CASES} (each runs the wheelset at every evaluation)")
    cases = [_check_one(i, t, values) for i, t in enumerate(raw)]
    names = [c["name"] for c in cases]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise key_error(f"case[{names.index(dup[0], names.index(dup[0]) + 1)}].name", f"{dup[0]!r} names two cases; "
                   "give each case its own name")
    return cases


def case_si(case, key):
    """The value of a validated ``[[case]]`` key in SI units (``radius`` "inf": ``math.inf``;
    ``superelevation`` "balanced" is left as it is: :func:`build_cases` resolves it)."""
    v = case[key]
    if key == "radius" and v == "inf":
        return math.inf
    if key == "superelevation" and v == "balanced":
        return v
    return to_si(v, CASE_SCHEMA[key])


def _case_objects(case, where, values=None):
    """(Curve or None, Irregularities or None, speed [m/s]) of a validated case; a stage's error names the key."""
    V = case_si(case, "speed")
    R = case_si(case, "radius")
    h = case_si(case, "superelevation")
    key = "superelevation"
    try:
        h = balanced_superelevation(R, V) if h == "balanced" else h
        key = "radius"
        curve = None if math.isinf(R) and h == 0 else Curve(radius=R, direction=case["direction"], superelevation=h)
        key = "level"
        irr = None if case["level"] == "none" else Irregularities(spectrum=case["level"])
    except RailwearError as exc:
        msg = str(exc)
        if "superelevation" in msg:
            key = "superelevation"
        raise key_error(f"{where}.{key}", msg) from exc
    return curve, irr, V


def build_cases(cfg) -> list:
    """The :class:`railwear.evolution.LoadCase` s of a config's ``[[case]]`` tables (SI; the default
    friction is ``vehicle.mu``, the KTH law's too)."""
    out = []
    for i, c in enumerate(cfg.values.get("case", ())):
        curve, irr, V = _case_objects(c, f"case[{i}]")
        mu = case_si(c, "mu")
        try:
            out.append(LoadCase(weight=c["weight"], V=V, curve=curve, irregularities=irr, seed=int(c["seed"]),
                                mu=mu, name=c["name"]))
        except RailwearError as exc:
            raise ConfigError(f"case[{i}]: {exc}") from exc
    return out


#: units and descriptions of the collective's entries of ``history/info`` (the result file's
#: ``case_*`` datasets, (n_rec, n_cases[, n]), and the members' phase windows)
CASE_UNITS = {
    "case_weight": ("1", "share of the running distance of each load case (normalised weights)"),
    "case_time_share": ("1", "share of the running time of each load case ((w/V) / sum(w/V))"),
    "case_speed": ("m/s", "speed of each load case"),
    "case_radius": ("m", "curve radius of each load case (inf: tangent track)"),
    "case_side": ("1", "direction of each load case's curve: +1 right, -1 left, 0 tangent"),
    "case_superelevation": ("m", "superelevation (cant over 1.5 m) of each load case"),
    "case_lateral_acceleration": ("m/s^2", "unbalanced lateral acceleration of each load case (positive outward: "
                                           "cant deficiency)"),
    "case_mu": ("1", "friction coefficient of each load case"),
    "case_seed": ("1", "seed of each load case's irregularity realisation"),
    "case_line_power": ("W/m", "each load case's time-mean power density integrated over the profile's arc length"),
    "case_converged": ("1", "1 when the load case's running mean power reached its tolerance"),
    "case_t_total": ("s", "simulated time of each load case's mean power after the transient"),
    "case_motion_code": ("1", "motion of each load case: 0 steady, 1 periodic, 2 irregular, 3 growing"),
    "case_attractor_code": ("1", "commonest attractor of each load case: 0 centred, 1 tread, 2 flange hunting"),
    "case_amplitude": ("m", "half the peak-to-peak lateral motion of each load case"),
    "case_y_mean": ("m", "mean lateral wheelset position of each load case (positive to the right)"),
    "case_flange_fraction": ("1", "fraction of each load case's samples with a loaded contact steeper than 0.6 rad"),
    "case_share_centred": ("1", "share of each load case's ensemble members running centred"),
    "case_share_tread": ("1", "share of each load case's ensemble members hunting on the tread"),
    "case_share_flange": ("1", "share of each load case's ensemble members with flange contact"),
    "case_spread_l2": ("1", "largest relative L2 distance of a member's mean from each load case's mean"),
    "case_power": ("W/m^2", "time-mean frictional power density of each load case on the reference grid"),
    "case_rate": ("m/m", "wear depth rate per metre run of each load case alone on the reference grid"),
    "member_case": ("1", "load case of each ensemble member"),
    "member_phase": ("m, m/s", "each member's last averaging chunk in the phase plane (y, ydot), decimated, "
                               "NaN-padded"),
    "uniqueness_case": ("1", "load case whose uniqueness check parted most"),
}

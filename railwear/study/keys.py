"""One key of a study config: its :class:`Spec` (kind, config unit, bounds and default, read from the
dataclass field the key configures), the check of a value given for it, and its conversion to SI.

:mod:`railwear.study.config` builds the schema of every section from these, and
:mod:`railwear.study.cases` checks the keys of a ``[[case]]`` table with the same functions. Every
error is a :class:`railwear.ConfigError` whose message starts with the dotted key.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

from ..errors import ConfigError, ParameterError
from ..units import UNITS, factor, field_default, parse_quantity, quantity_of, to_unit, within
from . import settings as st

__all__ = ["Spec", "spec_of", "section_of", "key_error", "number_of", "check_value", "to_si"]


@dataclass(frozen=True)
class Spec:
    """One key of the config schema.

    Attributes
    ----------
    default : the default, in the key's config unit (None: not written; the callee's default).
    kind : "float", "int", "str", "bool", "list", "table", "choice", "inclination" or "path".
    unit : the key's config unit (plain numbers are in it); None for non-numbers.
    dim : dimension of ``unit`` (a key of :data:`railwear.units.UNITS`), None: no unit strings.
    positive, nonneg, choices : checks of the value.
    bounds : (low, high) open interval of the value in SI units (its lower end 0 included
        where ``nonneg``), or None; for an integer key the integers inside it.
    doc : one line: what the key is.
    source : the dataclass field the key configures (``"TrackSetup.gauge"``).
    given_only : only keys a config gives enter it (``[vehicle]``: the rest keep the
        dataclass's defaults).
    """

    default: object
    kind: str
    unit: str | None = None
    dim: str | None = None
    positive: bool = False
    nonneg: bool = False
    choices: tuple = ()
    bounds: tuple | None = None
    doc: str = ""
    source: str = ""
    given_only: bool = False


_MISSING = dataclasses.MISSING


def spec_of(owner, name, *, default=_MISSING, kind=None, given_only=False) -> Spec:
    """The :class:`Spec` of ``owner``'s field ``name``: unit, bounds and description from the
    field's metadata; the default from the field (``default``: the study's own, SI)."""
    f = {g.name: g for g in dataclasses.fields(owner)}[name]
    q = quantity_of(f)
    value = field_default(f) if default is _MISSING else copy.deepcopy(default)
    if kind is None:
        if q.choices:
            kind = "choice"
        elif isinstance(value, bool) or f.type in ("bool", bool):
            kind = "bool"
        elif isinstance(value, int) and q.unit in ("", None):
            kind = "int"
        elif isinstance(value, (int, float)):
            kind = "float"
        elif isinstance(value, (list, tuple)):
            kind = "list"
            value = list(value)
        elif isinstance(value, dict):
            kind = "table"
        else:
            kind = "str"
    unit = q.config_unit if kind in ("float", "int") else None
    if kind == "float" and value is not None and unit and factor(unit) != 1.0:
        value = to_unit(value, unit)
    return Spec(default=value, kind=kind, unit=unit or None, dim=q.dim if kind == "float" else None,
                positive=q.positive, nonneg=q.nonneg, choices=tuple(q.choices),
                bounds=q.bounds if kind in ("float", "int") else None, doc=q.doc,
                source=f"{owner.__name__}.{name}", given_only=given_only)


def section_of(owner, names=None, **defaults) -> dict:
    names = names or [f.name for f in dataclasses.fields(owner)]
    return {n: spec_of(owner, n, **({"default": defaults[n]} if n in defaults else {})) for n in names}


def key_error(key, msg):
    return ConfigError(f"{key}: {msg}")


def number_of(key, value, spec):
    """Return the value in the key's unit (float), converting "<x> <unit>" strings
    (:func:`railwear.units.parse_quantity`: ``"100 mph"``, ``"16 t"``, ``"0.5 inch"``)."""
    if isinstance(value, bool):
        raise key_error(key, f"expected a number, got the boolean {value!r}")
    if isinstance(value, (int, float)):
        x = float(value)
    elif isinstance(value, str):  # "<number> <unit>", any unit of the key's dimension (pint)
        try:
            x = parse_quantity(value, spec.unit)
        except ParameterError as exc:
            raise key_error(key, str(exc)) from None
    else:
        raise key_error(key, f"expected a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(x):
        raise key_error(key, f"must be finite, got {value!r}")
    if spec.positive and not x > 0:
        raise key_error(key, f"must be positive, got {value!r}")
    if spec.nonneg and x < 0:
        raise key_error(key, f"must not be negative, got {value!r}")
    if spec.bounds is not None and not within(to_si(x, spec), spec.bounds, spec.nonneg):
        lo, hi = spec.bounds

        def show(bound, inf):
            return inf if bound is None else f"{(to_unit(bound, spec.unit) if spec.unit else bound):g}"

        unit = f" {spec.unit}" if spec.unit else ""
        left = "[" if spec.nonneg and lo == 0 else "("
        raise key_error(key, f"must lie in {left}{show(lo, '-inf')}, {show(hi, 'inf')}){unit}, got {value!r}")
    return x


def check_value(key, value, spec, base_dir):
    if value is None:
        if spec.default is None:  # None: the callee's default
            return None
        raise key_error(key, "must be given")
    k = spec.kind
    if k == "float":
        return number_of(key, value, spec)
    if k == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise key_error(key, f"expected an integer, got {value!r}")
        if spec.positive and value <= 0:
            raise key_error(key, f"must be a positive integer, got {value}")
        if spec.bounds is not None and not within(value, spec.bounds, spec.nonneg):
            lo, hi = spec.bounds
            first = 0 if (spec.nonneg and lo == 0) else math.floor(lo) + 1   # within(): [0, hi) or (lo, hi)
            raise key_error(key, f"must be an integer in [{first}, {math.ceil(hi) - 1}], got {value}")
        return int(value)
    if k == "str":
        if not isinstance(value, str) or not value:
            raise key_error(key, f"expected a non-empty string, got {value!r}")
        return value
    if k == "bool":
        if not isinstance(value, bool):
            raise key_error(key, f"expected true or false, got {value!r}")
        return value
    if k == "choice":
        if value not in spec.choices:
            raise key_error(key, f"must be one of {list(spec.choices)}, got {value!r}")
        return value
    if k == "inclination":
        return st.parse_inclination(key, value)
    if k == "table":
        if not isinstance(value, dict):
            raise key_error(key, f"expected a table, got {value!r}")
        return dict(value)
    if k == "list":
        if not isinstance(value, (list, tuple)) or len(value) != 4:
            raise key_error(key, f"expected a list of 4 numbers [y m, psi rad, ydot m/s, psidot rad/s], got {value!r}")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise key_error(f"{key}[{i}]", f"expected a finite number, got {v!r}")
            out.append(float(v))
        return out
    if k == "path":
        if not isinstance(value, str) or not value:
            raise key_error(key, f"expected a standard profile name or a file path, got {value!r}")
        return value
    raise AssertionError(k)  # pragma: no cover


def to_si(v, spec):
    """A value in its key's config unit -> SI (``value * factor``, the one conversion of the package)."""
    if v is None or spec.dim is None or spec.kind != "float":
        return v
    return v * UNITS[spec.dim][spec.unit]

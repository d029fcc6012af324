"""Units of railwear's parameters, in one place.

railwear computes in SI units. Three things need more than that, and all read
this module:

- the unit tables (:data:`UNITS`) of the units a study file states its
  numbers in (the config units: ``km/h``, ``mm`` ...) and their factors to SI;
- :func:`parse_quantity`, which turns a quantity typed by a user
  (``"504 km/h"``, ``"100 mph"``, ``"16 t"``, ``"0.5 inch"``) into a number in a
  key's config unit, through `pint <https://pint.readthedocs.io>`_ (imported on
  the first string converted, so that importing railwear stays cheap);
- the metadata of the stage dataclasses' fields (:func:`quantity`): every
  parameter with a default (``TrackSetup.gauge``, ``WheelsetParams.k_y``, the
  integrator's tolerances ...) states its SI unit, the unit a study file gives
  it in, its bounds and a one-line description next to its default, so that
  the config schema and the command line read defaults from the dataclass
  instead of repeating them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import re
from dataclasses import dataclass

from .errors import ParameterError

__all__ = ["UNITS", "Quantity", "quantity", "quantity_of", "field_default", "dimension_of", "factor", "to_unit",
           "positive",
           "within", "interval_text", "parse_quantity", "dimension_name"]

#: Unit tables: dimension -> {unit: factor to the SI unit}.
UNITS = {
    "length": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "km": 1e3, "cm": 1e-2},
    "speed": {"m/s": 1.0, "km/h": 1.0 / 3.6},
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0},
    "angle": {"rad": 1.0, "mrad": 1e-3, "deg": math.pi / 180.0},
    "mass_per_energy": {"kg/J": 1.0, "g/J": 1e-3, "mg/J": 1e-6, "ug/J": 1e-9, "µg/J": 1e-9},
    "density": {"kg/m^3": 1.0, "kg/m3": 1.0, "g/cm^3": 1e3, "g/cm3": 1e3},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "N/mm^2": 1e6},
}


def dimension_of(unit: str | None) -> str | None:
    """The dimension (key of :data:`UNITS`) of ``unit``; None for a unit outside the tables
    (e.g. ``"N/m"``, ``"kg"``) or for a dimensionless quantity."""
    if unit is None:
        return None
    for dim, table in UNITS.items():
        if unit in table:
            return dim
    return None


def factor(unit: str) -> float:
    """Factor from ``unit`` to its SI unit (1.0 for units outside the tables)."""
    dim = dimension_of(unit)
    return 1.0 if dim is None else UNITS[dim][unit]


#: a number as a study file writes it ("140", "-1.5e-3", ".5")
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
#: one factor of a unit: a name (``m``, ``km``, ``µg``, ``%``, ``°``), an optional power
#: (``^2``, ``**-1``; ``m3`` is ``m^3``); small powers only, so that no unit string makes pint's
#: parser compute a huge number (``m**(10**10**10)``)
_FACTOR = r"[A-Za-z_µμ°%Ω]+\d?(?:\s*(?:\^|\*\*)\s*[-+]?\d{1,2}(?:\.\d{1,3})?)?"
_QUANTITY = re.compile(rf"^\s*(?P<x>{_NUMBER})\s*(?P<unit>(?:1\s*/\s*)?{_FACTOR}"
                       rf"(?:\s*[*/·]\s*{_FACTOR}|\s+{_FACTOR})*)?\s*$")

#: names of the dimensions of railwear's quantities, each by a unit of it (messages of
#: :func:`parse_quantity`); angles are told apart from plain numbers (pint counts the radian
#: dimensionless)
_DIMENSION_NAMES = (
    ("length", "m"), ("mass", "kg"), ("time", "s"), ("speed", "m/s"), ("acceleration", "m/s^2"),
    ("force", "N"), ("pressure", "Pa"), ("energy", "J"), ("power", "W"), ("power per area", "W/m^2"),
    ("power per length", "W/m"), ("energy per area", "J/m^2"), ("angle", "rad"), ("angular speed", "rad/s"),
    ("density", "kg/m^3"), ("mass per energy", "kg/J"), ("stiffness", "N/m"), ("damping", "N s/m"),
    ("rotational stiffness", "N m/rad"), ("rotational damping", "N m s/rad"), ("moment of inertia", "kg m^2"),
    ("area", "m^2"), ("curvature", "1/m"), ("frequency", "1/s"), ("dimensionless number", ""),
)


@functools.lru_cache(maxsize=1)
def _registry():
    """pint's unit registry (imported and built on first use: about 0.5 s)."""
    import pint

    return pint.UnitRegistry()


def _unit(text: str):
    """The pint unit of a unit string (``"m3"`` read as ``"m^3"``, ``"·"`` as ``"*"``)."""
    text = re.sub(r"(?<=[A-Za-zµμ])(\d)(?![\d.])", r"^\1", text.replace("·", "*"))
    return _registry().parse_units(text)


def _kind(unit) -> tuple:
    """What tells two units' dimensions apart: pint's dimensionality and the power of the radian."""
    ureg = _registry()
    root = dict(ureg.Quantity(1.0, unit).to_root_units().unit_items())
    return unit.dimensionality, root.get("radian", 0)


@functools.lru_cache(maxsize=256)
def dimension_name(unit: str | None) -> str:
    """The dimension of ``unit`` in words (``"km/h"`` -> ``"speed"``, ``"N s/m"`` -> ``"damping"``;
    a unit of no named dimension gives pint's dimensionality, ``"[mass] / [time]"``)."""
    kind = _kind(_unit(unit or ""))
    for name, u in _DIMENSION_NAMES:
        if _kind(_unit(u)) == kind:
            return name
    dims, angle = kind
    return f"quantity of dimension {dims}" + (f" * radian ** {angle}" if angle else "")


def _a(name: str) -> str:
    return ("an " if name[0] in "aeiou" else "a ") + name


def parse_quantity(text: str, unit: str | None) -> float:
    """The quantity ``text`` (``"<number> [<unit>]"``) as a number in ``unit``.

    Parameters
    ----------
    text : str
        A number, optionally followed by a unit pint knows (``"140 m/s"``,
        ``"100 mph"``, ``"0.5 inch"``, ``"16 t"`` (tonne), ``"900 N/mm^2"``,
        ``"3 mrad"``, ``"7.85 g/cm3"``); without a unit the number is in ``unit``.
    unit : str or None
        The unit wanted (a key's config unit: ``"km/h"``, ``"mm"``); None or
        ``""`` for a dimensionless number (``"5 %"`` gives 0.05).

    Returns
    -------
    float
        The value in ``unit`` (not rounded: ``"100 mph"`` in m/s is 44.704).

    Raises
    ------
    ParameterError
        ``text`` is no number with a unit, pint does not know its unit, or the
        unit is of another dimension than ``unit`` (an angle is not a plain
        number: ``"3 mrad"`` for a dimensionless key is refused). The message
        does not name the parameter; the caller adds its name.
    """
    m = _QUANTITY.match(text) if isinstance(text, str) else None
    if m is None:
        raise ParameterError(f"expected a number or '<number> <unit>', got {text!r}")
    x = float(m.group("x"))
    if not m.group("unit"):
        return x
    ureg = _registry()
    try:
        given = _unit(m.group("unit"))
    except Exception as exc:  # pint raises UndefinedUnitError, DefinitionSyntaxError, tokenizer errors ...
        raise ParameterError(f"{text!r}: unknown unit {m.group('unit')!r} ({exc})") from None
    want = _unit(unit or "")
    if _kind(given) != _kind(want):
        raise ParameterError(f"{text!r} is {_a(dimension_name(str(given)))}, expected "
                             f"{_a(dimension_name(unit or ''))}" + (f" ({unit})" if unit else ""))
    try:
        return float(ureg.Quantity(x, given).to(want).magnitude)
    except Exception as exc:  # offset units (degC) and the like
        raise ParameterError(f"{text!r} cannot be converted to {unit or 'a plain number'} ({exc})") from None


def to_unit(value_si: float, unit: str) -> float:
    """``value_si`` expressed in ``unit``, rounded to 12 significant digits (so that a
    default of 1.2e-2 m reads 12.0 mm, not 11.999999999999998)."""
    return float(f"{value_si / factor(unit):.12g}")


@dataclass(frozen=True)
class Quantity:
    """What a dataclass field states about itself (see :func:`quantity`).

    Attributes
    ----------
    unit : SI unit of the field's value ("" for dimensionless, None for non-numbers).
    config_unit : unit of the number in a study file (defaults to ``unit``).
    doc : one line: what the parameter is.
    positive, nonneg : bounds (> 0, >= 0).
    bounds : (low, high) open interval in the SI unit, or None.
    choices : allowed values of a string parameter, or ().
    """

    unit: str | None = None
    config_unit: str | None = None
    doc: str = ""
    positive: bool = False
    nonneg: bool = False
    bounds: tuple | None = None
    choices: tuple = ()

    @property
    def dim(self) -> str | None:
        """Dimension of the config unit (None: no unit conversion)."""
        return dimension_of(self.config_unit)

    def contains(self, x) -> bool:
        """Whether ``x`` (SI) lies in :attr:`bounds` (see :func:`within`)."""
        return within(x, self.bounds, self.nonneg)

    def interval(self) -> str:
        """:attr:`bounds` in words (see :func:`interval_text`)."""
        return interval_text(self.bounds, self.nonneg)


def positive(name: str, value, unit: str = "") -> float:
    """``value`` as a float where it is a real number (numpy's included), finite and > 0; else a
    :class:`~railwear.ParameterError` naming ``name`` and ``unit``. A string, None or a bool is no
    such number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} must be a finite number > 0{f' [{unit}]' if unit else ''}, got {value!r}")
    return float(value)


def within(x, bounds, nonneg=False) -> bool:
    """Whether ``x`` lies in ``bounds``: the open interval (low, high), either end None for
    none, whose lower end 0 is included where ``nonneg``; no bounds (None) hold every ``x``."""
    if bounds is None:
        return True
    lo, hi = bounds
    return bool((lo is None or x > lo or (nonneg and lo == 0 and x == 0)) and (hi is None or x < hi))


def interval_text(bounds, nonneg=False) -> str:
    """``bounds`` as an interval in words (``"(0, 1.5)"``, ``"[0, 0.5)"``; see :func:`within`)."""
    lo, hi = bounds
    left = "[" if (nonneg and lo == 0) else "("
    return f"{left}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'})"


def quantity(default, unit: str | None = None, doc: str = "", *, config_unit: str | None = None,
             positive: bool = False, nonneg: bool = False, bounds=None, choices=(), **field_kw):
    """A dataclass field with its unit and bounds in the field's metadata.

    ``default`` is in the SI ``unit``; ``config_unit`` is the unit numbers are given
    in by a study file (``"mm"`` for a field kept in metres). Mutable defaults
    (lists) are copied per instance.

    >>> from dataclasses import dataclass
    >>> @dataclass
    ... class Track:
    ...     gauge: float = quantity(1.435, "m", "track gauge")
    """
    meta = {"railwear": Quantity(unit=unit, config_unit=config_unit if config_unit is not None else unit,
                                 doc=doc, positive=positive, nonneg=nonneg,
                                 bounds=tuple(bounds) if bounds is not None else None,
                                 choices=tuple(choices))}
    if isinstance(default, (list, dict, set)):
        return dataclasses.field(default_factory=lambda d=default: type(d)(d), metadata=meta, **field_kw)
    return dataclasses.field(default=default, metadata=meta, **field_kw)


def quantity_of(f: dataclasses.Field) -> Quantity:
    """The :class:`Quantity` metadata of a dataclass field (an empty one if it has none)."""
    return f.metadata.get("railwear", Quantity())


def field_default(f: dataclasses.Field):
    """The default value of a dataclass field (calling its factory), or ``dataclasses.MISSING``."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return dataclasses.MISSING

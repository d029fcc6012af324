"""How the wheels of a wheelset wear: one profile for both, or each wheel its own.

``wheels="mean"`` (the default of every wheel operator): one wheel profile worn by
both wheels alike, with the mean of the two wheels' power, the profile of traffic in
both directions (a left curve wears the left wheel as a right curve the right one).
``wheels="each"``: every wheel wears on its own grid; the state is the two wheels'
wear depths one after the other, ``w = [w_left, w_right]`` (2 n,) on the new
profile's grid (n,), and so are the power and the wear rate. The geometry then
takes the pair of worn profiles (left, right), each in the right-hand frame
(:class:`railwear.geometry.WheelRailGeometry`), and the wheels' powers are the
per-wheel means of :func:`railwear.wear.mean_wear_power` (``info["wheel_power"]``).
Used by :class:`railwear.evolution.WearOperator` and
:class:`railwear.evolution.CollectiveOperator`.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..profiles import WheelMeasures, wheel_measures
from ..wear import WHEELS

__all__ = ["WHEELS", "SIDES", "check_wheels", "split_sides", "mean_sides", "worn_sides", "side_power",
           "side_measures"]

#: Suffixes of the per-wheel entries of an operator's ``info`` with ``wheels="each"``.
SIDES = ("left", "right")


def check_wheels(wheels, vehicle="wheelset", who="WearOperator") -> str:
    """``wheels`` checked (one of :data:`WHEELS`); "each" runs the single wheelset only."""
    if wheels not in WHEELS:
        raise ParameterError(f"{who}: wheels must be one of {list(WHEELS)}, got {wheels!r}")
    if wheels == "each" and vehicle != "wheelset":
        raise ParameterError(f"{who}: wheels='each' runs the single wheelset; the bogie's four wheels wear one "
                             "profile (wheels='mean')")
    return wheels


def split_sides(w, n) -> np.ndarray:
    """The state ``w`` (2 n,) as (2, n): row 0 the left wheel, row 1 the right one."""
    w = np.asarray(w, dtype=np.float64)
    if w.shape != (2 * n,):
        raise ParameterError(f"the state of wheels='each' holds both wheels, shape ({2 * n},); got {w.shape}")
    return w.reshape(2, n)


def mean_sides(a, n) -> np.ndarray:
    """The mean of the two wheels of an array whose last axis holds both (2 n), else ``a`` itself."""
    a = np.asarray(a, dtype=np.float64)
    if a.shape[-1:] == (2 * n,):
        return 0.5 * (a[..., :n] + a[..., n:])
    return a


def worn_sides(wheels, w):
    """(left, right) worn profiles: the new ``wheels`` (left, right) offset by the rows of ``w`` (2, n) [m]."""
    return tuple(p.offset(np.asarray(x, dtype=np.float64)) for p, x in zip(wheels, w))


def side_power(wp, to_reference, field="wheel_power") -> np.ndarray:
    """The two wheels' mean power (or ``field``) of a :class:`railwear.wear.WearPower` on the reference
    grid, one after the other (2 n,)."""
    per = np.asarray(wp.info[field], dtype=np.float64)
    return np.concatenate([to_reference(per[k], np.asarray(wp.s)) for k in range(2)])


def side_measures(worn, new, info) -> None:
    """EN 15313 wheel measures of each worn wheel (against its new one, ``new`` (left, right)) into ``info``
    as ``<name>_left`` and ``<name>_right`` (NaN and ``measures_error_<side>`` where a profile cannot be
    measured)."""
    for side, prof, new in zip(SIDES, worn, new):
        try:
            wm = wheel_measures(prof, new)
            info.update({f"{k}_{side}": float(getattr(wm, k)) for k, _ in WheelMeasures.NAMES})
        except Exception as exc:  # a profile the gauges cannot measure: NaN and why
            info.update({f"{k}_{side}": float("nan") for k, _ in WheelMeasures.NAMES})
            info[f"measures_error_{side}"] = str(exc)[:200]

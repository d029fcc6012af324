"""The points of a profile checked before a curve is built on them: the unit (m or mm), at least
four finite points of a plausible size (a unit mistake between m and mm is named), and a
polyline that neither folds back (:func:`first_fold`) nor crosses itself (:func:`first_crossing`)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ProfileError

__all__ = ["KINDS", "units_factor", "validate_points", "first_fold", "first_crossing"]

#: The kinds of profile.
KINDS = ("wheel", "rail")

# Plausible size of a wheel or rail profile [m] (bounding-box extent); outside
# this the unit is almost certainly wrong.
_MIN_EXTENT = 1e-3
_MAX_EXTENT = 1.0



def units_factor(units) -> float:
    """Factor [m per unit] of a profile length unit, ``"m"`` or ``"mm"``."""
    table = {"m": 1.0, "mm": 1e-3}
    if units not in table:
        raise ProfileError(f"units must be 'm' or 'mm', got {units!r}")
    return table[units]


def validate_points(y, z, kind, factor, units=None):
    """Check profile points and convert them to metres.

    Parameters
    ----------
    y, z : array_like
        The points, in the unit whose factor [m per unit] is ``factor``.
    kind : {"wheel", "rail"}
    factor : float
        Conversion factor to metres (:func:`units_factor`).
    units : str, optional
        Name of the unit, for the message of a wrong-unit error.

    Returns
    -------
    y, z : ndarray, shape (n,)
        The points [m], flattened.

    Raises :class:`~railwear.ProfileError` for a bad kind, non-numeric data,
    unequal lengths, fewer than 4 points, NaN/inf or an implausible extent
    (below 1 mm or above 1 m after conversion).
    """
    if kind not in KINDS:
        raise ProfileError(f"kind must be 'wheel' or 'rail', got {kind!r}")
    try:
        y = np.asarray(y, dtype=np.float64).ravel() * factor
        z = np.asarray(z, dtype=np.float64).ravel() * factor
    except (TypeError, ValueError) as exc:
        raise ProfileError(f"profile points must be numeric arrays: {exc}") from exc
    if y.shape != z.shape:
        raise ProfileError(f"y and z must have the same length, got {y.size} and {z.size}")
    if y.size < 4:
        raise ProfileError(f"a profile needs at least 4 points, got {y.size}")
    bad = ~(np.isfinite(y) & np.isfinite(z))
    if np.any(bad):
        raise ProfileError(
            f"profile points contain NaN or inf ({int(bad.sum())} of {y.size}, first at index {int(np.argmax(bad))}); "
            "remove or repair those points"
        )
    _check_units(y, z, kind, units)
    return y, z


def _check_units(y, z, kind, units):
    """Raise ProfileError where the extent [m] of the points is no wheel's or rail's."""
    extent = max(float(np.ptp(y)), float(np.ptp(z)))
    if extent < _MIN_EXTENT:
        hint = (
            "the numbers look like metres: pass units='m'"
            if units == "mm"
            else "check the unit of the data (units='m' or 'mm')"
        )
        raise ProfileError(
            f"the {kind} profile spans only {extent:.3g} m after conversion (units={units!r}), "
            f"smaller than any wheel or rail profile; {hint}"
        )
    if extent > _MAX_EXTENT:
        hint = (
            "the numbers look like millimetres: pass units='mm'"
            if units == "m"
            else "check the unit of the data (units='m' or 'mm')"
        )
        raise ProfileError(
            f"the {kind} profile spans {extent:.3g} m after conversion (units={units!r}), "
            f"larger than any wheel or rail profile; {hint}"
        )


#: A turn whose cosine lies below this (more than about 96 degrees) folds the polyline back.
FOLD_COS = -0.1


def first_fold(y, z):
    """``(i, cos)`` of the first point where the polyline through (y, z) folds back
    (the turn's cosine below :data:`FOLD_COS`), or None."""
    d = np.stack([np.diff(y), np.diff(z)], axis=1)
    L = np.hypot(d[:, 0], d[:, 1])
    u = d / L[:, None]
    cosang = np.einsum("ij,ij->i", u[:-1], u[1:])
    fold = np.flatnonzero(cosang < FOLD_COS)
    if not fold.size:
        return None
    return int(fold[0]) + 1, float(cosang[fold[0]])


def first_crossing(y, z):
    """``(a, b)``, a < b - 1, of the first pair of segments of the polyline through
    (y, z) that cross each other (smallest a, then smallest b), or None."""
    d = np.stack([np.diff(y), np.diff(z)], axis=1)
    L = np.hypot(d[:, 0], d[:, 1])
    from scipy.spatial import cKDTree

    # Candidate pairs: two segments can only meet if their midpoints are closer
    # than half the sum of their lengths. Short segments (<= r0) are paired by
    # a k-d tree; the few long ones are tested against all segments by boxes.
    mid = 0.5 * (np.stack([y[:-1], z[:-1]], axis=1) + np.stack([y[1:], z[1:]], axis=1))
    r0 = 2.0 * float(np.median(L))
    short = np.flatnonzero(L <= r0)
    pairs = cKDTree(mid[short]).query_pairs(r0 * (1 + 1e-9), output_type="ndarray")
    pairs = short[pairs] if pairs.size else np.empty((0, 2), dtype=np.intp)
    long_ = np.flatnonzero(L > r0)
    if long_.size:
        lo = np.minimum(np.stack([y[:-1], z[:-1]], 1), np.stack([y[1:], z[1:]], 1))
        hi = np.maximum(np.stack([y[:-1], z[:-1]], 1), np.stack([y[1:], z[1:]], 1))
        extra = []
        for a in long_:
            ov = np.flatnonzero(np.all(lo <= hi[a], axis=1) & np.all(hi >= lo[a], axis=1))
            extra.append(np.stack([np.full(ov.size, a), ov], 1))
        pairs = np.concatenate([pairs] + extra)
    if pairs.size == 0:
        return None
    pairs = pairs[np.abs(pairs[:, 0] - pairs[:, 1]) > 1]
    if pairs.size == 0:
        return None
    i, j = pairs.min(axis=1), pairs.max(axis=1)
    p1 = np.stack([y[i], z[i]], 1)
    p2 = np.stack([y[i + 1], z[i + 1]], 1)
    q1 = np.stack([y[j], z[j]], 1)
    q2 = np.stack([y[j + 1], z[j + 1]], 1)

    def orient(a, b, c):
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

    o1, o2 = orient(p1, p2, q1), orient(p1, p2, q2)
    o3, o4 = orient(q1, q2, p1), orient(q1, q2, p2)
    hit = np.flatnonzero((o1 * o2 < 0) & (o3 * o4 < 0))
    if not hit.size:
        return None
    k = hit[np.lexsort((j[hit], i[hit]))[0]]
    return int(i[k]), int(j[k])


def _check_curve(y, z):
    """Raise ProfileError where the polyline folds back or crosses itself."""
    fold = first_fold(y, z)
    if fold is not None:
        i, c = fold
        raise ProfileError(
            f"the profile folds back at point {i} (y={y[i]:.6g} m, z={z[i]:.6g} m): the direction reverses "
            f"by {math.degrees(math.acos(max(-1.0, c))):.0f} deg; check the point order or remove outliers"
        )
    cross = first_crossing(y, z)
    if cross is not None:
        a, b = cross
        raise ProfileError(
            f"the profile crosses itself: segment {a} (near y={y[a]:.6g} m, z={z[a]:.6g} m) intersects "
            f"segment {b} (near y={y[b]:.6g} m, z={z[b]:.6g} m); check the point order"
        )

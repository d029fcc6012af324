"""Profiles given as exact line and arc segments: :func:`from_segments`.

Where a standard defines a profile by lines and circular arcs (EN 13715
S1002's flange, EN 15302 Wheel A / Rail A, rail heads), a point file sampled
at 0.1 mm limits the accuracy of the contact geometry at the arc junctions.
:func:`from_segments` builds the profile from the definition itself, on the
exact curve classes of :mod:`railwear.profiles.curves` (:class:`Line`,
:class:`Arc`, chained by :class:`Piecewise`): points, normals and curvatures
are evaluated from the segments (curvature exactly ``1/R`` on an arc, 0 on a
line), as for the built-in standard profiles.

Segment spec (a list of dicts, in the order of the curve; coordinates in
``units``):

``{"type": "line", "end": (y, z)}``
    A straight line from the current point to ``end``.
``{"type": "arc", "centre": (yc, zc), "radius": R, "end": (y, z)}``
    An arc of the circle (centre, R) from the current point to ``end``
    (both must lie on the circle), the shorter way round unless ``"sense"``
    says ``"ccw"`` (counter-clockwise in the (y, z) plane) or ``"cw"``.
``{"type": "arc", "radius": R, "end": (y, z)}``
    A tangent continuation: the arc of radius R that leaves the current
    point along the previous segment's direction and turns toward ``end``
    (which must lie on it).

The first segment also gives ``"start": (y, z)``, the first point. A later
segment may give ``"start"`` too: it is then checked against the previous
end, and the segment starts there (a definition's joints are kept exactly as
stated). Continuity is validated: a gap larger than ``gap_tol`` between
consecutive segments (or a point off its circle by more than that), or a
kink (a jump of the tangent direction) larger than ``kink_tol``, raises
:class:`~railwear.ProfileError` naming the segment. A curve given from the
larger-y end is reversed, so that the profile runs along increasing y.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ProfileError
from .checks import check_shape, set_flange_back
from .curves import Arc, Line, Millimetres, Piecewise
from .points import KINDS, _check_curve, units_factor, validate_points
from .profile import Profile, profile_from_curve

__all__ = ["from_segments"]


def _point(spec, key, i):
    v = spec.get(key)
    try:
        p = np.asarray(v, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        p = np.empty(0)
    if p.size != 2 or not np.all(np.isfinite(p)):
        raise ProfileError(f"segment {i}: {key!r} must be a point (y, z) of two finite numbers, got {v!r}")
    return p


def _radius(spec, i):
    try:
        R = float(spec.get("radius"))
    except (TypeError, ValueError):
        R = math.nan
    if not (math.isfinite(R) and R > 0):
        raise ProfileError(f"segment {i}: 'radius' must be a positive number, got {spec.get('radius')!r}")
    return R


def _end_tangent(seg):
    """End point and unit tangent of an exact segment."""
    y, z, ty, tz, _ = seg.eval(np.array([seg.length]))
    return np.array([y[0], z[0]]), np.array([ty[0], tz[0]])


def _start_tangent(seg):
    y, z, ty, tz, _ = seg.eval(np.array([0.0]))
    return np.array([y[0], z[0]]), np.array([ty[0], tz[0]])


def _arc(c, R, p, e, sense, i, gap):
    """The Arc of circle (c, R) from p toward e in ``sense`` ("ccw", "cw" or None: shorter)."""
    for what, q in (("start", p), ("end", e)):
        off = abs(float(np.hypot(*(q - c))) - R)
        if off > gap:
            raise ProfileError(
                f"segment {i}: the arc's {what} point ({q[0]:.9g}, {q[1]:.9g}) lies {off:.3g} off its circle "
                f"(centre ({c[0]:.9g}, {c[1]:.9g}), radius {R:.9g}), more than gap_tol")
    phi0 = math.atan2(p[1] - c[1], p[0] - c[0])
    phie = math.atan2(e[1] - c[1], e[0] - c[0])
    ccw = (phie - phi0) % (2 * math.pi)
    if sense is None:
        sense = "ccw" if ccw <= math.pi else "cw"
    if sense == "ccw":
        phi1 = phi0 + ccw
    elif sense == "cw":
        phi1 = phi0 - ((phi0 - phie) % (2 * math.pi))
    else:
        raise ProfileError(f"segment {i}: 'sense' must be 'ccw' or 'cw', got {sense!r}")
    if phi1 == phi0:
        raise ProfileError(f"segment {i}: the arc has zero length (its end is its start)")
    return Arc(c, R, phi0, phi1)


def _tangent_arc(p, t, R, e, i, gap):
    """The arc of radius R leaving p along t and turning toward e."""
    n = np.array([-t[1], t[0]])  # left normal
    side = float(np.dot(e - p, n))
    if abs(side) < 1e-300:
        raise ProfileError(f"segment {i}: the end point lies on the tangent line: a tangent arc cannot reach it")
    c = p + math.copysign(R, side) * n
    off = abs(float(np.hypot(*(e - c))) - R)
    if off > gap:
        R_fit = float(np.dot(e - p, e - p)) / (2.0 * abs(side))
        raise ProfileError(
            f"segment {i}: the tangent arc of radius {R:.9g} misses its end point ({e[0]:.9g}, {e[1]:.9g}) by "
            f"{off:.3g}, more than gap_tol (the tangent circle through it has radius {R_fit:.9g})")
    return _arc(c, R, p, e, "ccw" if side > 0 else "cw", i, gap)


def _reversed(seg):
    if isinstance(seg, Line):
        return Line(seg.p0 + seg.length * seg.t, seg.p0)
    phi1 = seg.phi0 + seg.sign * seg.length / seg.R
    return Arc(seg.c, seg.R, phi1, seg.phi0)


def from_segments(segments, *, kind, units="m", name="", ds=1e-5, gap_tol=1e-6, kink_tol=1e-3,
                  flange_back=None, check=True) -> Profile:
    """Build an exact :class:`Profile` from line and arc segments.

    Parameters
    ----------
    segments : sequence of dict
        The segment spec of :mod:`railwear.profiles.segments` (``"line"``
        to an end point; ``"arc"`` by centre and radius, or as a tangent
        continuation with radius and end point), in the frame of ``kind``,
        the first with a ``"start"`` point.
    kind : {"wheel", "rail"}
    units : {"m", "mm"}
        Unit of the coordinates and radii.
    name : str
        A label.
    ds : float
        Largest arc-length spacing [m] of the sample points (a uniform grid,
        both ends kept), as in :func:`railwear.profiles.s1002`.
    gap_tol : float
        Largest gap [m] between consecutive segments, and largest distance
        of a stated point from its arc's circle (default 1 um).
    kink_tol : float
        Largest jump [rad] of the tangent direction between consecutive
        segments (default 1 mrad). Raise it to allow a deliberate corner.
    flange_back : float, optional
        Wheels: the y [m] of the flange back in the wheel frame (default:
        the smallest y), as in :func:`railwear.profiles.from_points`.
    check : bool
        Refuse a shape that does not look like a ``kind`` profile
        (:mod:`railwear.profiles.checks`); ``False`` for an unusual one.

    Returns
    -------
    Profile
        An analytic profile (exact points, normals and curvatures; never
        smoothed), ordered along increasing y.

    Raises
    ------
    railwear.ProfileError
        For a malformed segment, a gap or kink beyond the tolerances, a
        curve that folds back or crosses itself, an implausible size or
        (with ``check``) shape.
    """
    if kind not in KINDS:
        raise ProfileError(f"kind must be 'wheel' or 'rail', got {kind!r}")
    factor = units_factor(units)
    for label, v in (("gap_tol", gap_tol), ("kink_tol", kink_tol), ("ds", ds)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ProfileError(f"{label} must be a positive number, got {v!r}")
    gap = gap_tol / factor  # in the unit of the spec
    try:
        specs = list(segments)
    except TypeError:
        raise ProfileError(f"segments must be a list of segment dicts, got {type(segments).__name__}") from None
    if not specs:
        raise ProfileError("segments is empty: give at least one line or arc")
    segs = []
    for i, spec in enumerate(specs):
        if not isinstance(spec, dict):
            raise ProfileError(f"segment {i}: must be a dict such as {{'type': 'line', 'end': (y, z)}}, got {spec!r}")
        typ = spec.get("type")
        unknown = set(spec) - {"type", "start", "end", "centre", "radius", "sense"}
        if unknown:
            raise ProfileError(f"segment {i}: unknown keys {sorted(unknown)} (known: type, start, end, centre, "
                               "radius, sense)")
        if segs:
            p, t = _end_tangent(segs[-1])
            if "start" in spec:
                q = _point(spec, "start", i)
                g = float(np.hypot(*(q - p)))
                if g > gap:
                    raise ProfileError(
                        f"segment {i}: its start ({q[0]:.9g}, {q[1]:.9g}) lies {g * factor:.3g} m from the end of "
                        f"segment {i - 1} ({p[0]:.9g}, {p[1]:.9g}), more than gap_tol = {gap_tol:.3g} m")
                p = q  # the segment starts where it says (a definition's own joints are kept as they are)
        elif "start" in spec:
            p, t = _point(spec, "start", i), None
        else:
            raise ProfileError("segment 0: give the first point as 'start': (y, z)")
        e = _point(spec, "end", i)
        if typ == "line":
            if float(np.hypot(*(e - p))) == 0.0:
                raise ProfileError(f"segment {i}: the line has zero length (its end is its start)")
            seg = Line(p, e)
        elif typ == "arc":
            R = _radius(spec, i)
            if "centre" in spec:
                seg = _arc(_point(spec, "centre", i), R, p, e, spec.get("sense"), i, gap)
            elif t is None:
                raise ProfileError("segment 0: a tangent arc needs a previous segment; give its 'centre'")
            else:
                if "sense" in spec:
                    raise ProfileError(f"segment {i}: a tangent arc turns toward its end point; drop 'sense'")
                seg = _tangent_arc(p, t, R, e, i, gap)
        else:
            raise ProfileError(f"segment {i}: 'type' must be 'line' or 'arc', got {typ!r}")
        if t is not None:
            _, t0 = _start_tangent(seg)
            kink = abs(math.atan2(t[0] * t0[1] - t[1] * t0[0], float(np.dot(t, t0))))
            if kink > kink_tol:
                raise ProfileError(
                    f"segment {i}: the tangent turns by {kink:.3g} rad at its start (a kink), more than "
                    f"kink_tol = {kink_tol:.3g} rad; make the segments tangent or raise kink_tol for a corner")
        segs.append(seg)
    first, _ = _start_tangent(segs[0])
    last, _ = _end_tangent(segs[-1])
    if last[0] < first[0]:
        segs = [_reversed(sg) for sg in segs[::-1]]
    base = Piecewise(segs)
    curve = Millimetres(base) if units == "mm" else base
    n = int(math.ceil(curve.length / ds - 1e-9))
    if n < 3:
        raise ProfileError(f"ds = {ds} m is too coarse for a {curve.length:.4g} m profile")
    s = np.linspace(0.0, curve.length, n + 1)
    meta = {"source": "segments", "units_in": units, "segments": [dict(sp) for sp in specs],
            "ds": float(s[1] - s[0])}
    p = profile_from_curve(curve, s, kind=kind, name=name, analytic=True, meta=meta)
    validate_points(p.y, p.z, kind, 1.0, units)
    _check_curve(p.y, p.z)
    if check:
        check_shape(p.y, p.z, kind)
    set_flange_back(p, flange_back)
    return p

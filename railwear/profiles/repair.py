"""Curation of measured profile points, with a report of what was changed.

Profile gauges (MiniProf, laser scanners) write points with the faults of a
measurement: repeated points where the probe stood still, a point or a few
that jump back where the probe slipped (the profile "folds back"), small
loops where it went back and forth over an edge, the points in the
instrument's order and orientation, and gaps where it lost contact.
:func:`repair_points` removes what can be removed without inventing data and
says what it did in a :class:`RepairReport`; it raises
:class:`~railwear.ProfileError` only where no profile is left to recover.

The steps, in this order (lengths in metres, in the frame of ``kind``):

1. points with NaN or inf are dropped;
2. duplicates: a point closer than ``min_dist`` (0.1 um) to the last point
   kept is merged into it;
3. fold-backs: where the polyline turns back by more than 96 degrees (the
   limit :func:`~railwear.profiles.from_points` refuses), the apex point is
   removed, repeatedly; at most ``max_removed`` (a quarter) of the points;
4. loops: where two segments of the polyline cross, the points between the
   crossing segments are cut out and the crossing point is kept;
5. orientation (``orient=True``): where the points do not look like a
   ``kind`` profile (:func:`~railwear.profiles.checks.shape_problem`) but do
   after mirroring y (about ``y_mirror``), z, or both, that mirror is applied:
   the side faces (the wheel's flange back and field side, the rail's
   flanks) tell the orientation;
6. order: points are put in order of increasing y overall (reversed where
   the last has the smaller y);
7. gaps: a chord longer than ``max(gap, 10 x the median spacing)`` is
   reported (the spline bridges it; no data are made up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ProfileError
from .checks import shape_problem
from .points import first_crossing, first_fold

__all__ = ["RepairReport", "repair_points", "MIN_DIST", "GAP"]

#: points closer than this to the previous kept point are merged [m]
MIN_DIST = 1e-7
#: smallest chord [m] reported as a gap in the data
GAP = 2e-3
_MAX_REMOVED = 0.25  # largest share of the points that a repair may remove


@dataclass
class RepairReport:
    """What :func:`repair_points` changed in a set of measured points.

    Attributes
    ----------
    n_in, n_out : int
        Number of points before and after.
    nonfinite, duplicates, foldbacks : list of int
        Indices (in the input numbering) of the points dropped for NaN/inf,
        merged as duplicates, removed at fold-backs.
    loops : list of (int, int)
        For each loop cut out, the first and last input index removed.
    mirrored_y, mirrored_z, reversed : bool
        Whether the points were mirrored in y (about ``y_mirror``), in z,
        or reversed in order.
    gaps : list of (float, float, float)
        (y_start, y_end, chord) [m] of each gap in the data (not filled).
    notes : list of str
        Further remarks of the reader (the flange back placed at the data,
        an origin moved to the rail's top).
    """

    n_in: int = 0
    n_out: int = 0
    nonfinite: list = field(default_factory=list)
    duplicates: list = field(default_factory=list)
    foldbacks: list = field(default_factory=list)
    loops: list = field(default_factory=list)
    mirrored_y: bool = False
    mirrored_z: bool = False
    reversed: bool = False
    gaps: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def changed(self) -> bool:
        """True where the points were changed in any way (gaps are only reported)."""
        return bool(self.nonfinite or self.duplicates or self.foldbacks or self.loops or self.mirrored_y
                    or self.mirrored_z or self.reversed or self.notes)

    def lines(self) -> list:
        """One line of text per change (empty where nothing was changed or reported)."""
        out = []
        if self.nonfinite:
            out.append(f"dropped {len(self.nonfinite)} points with NaN or inf (first at {self.nonfinite[0]})")
        if self.duplicates:
            out.append(f"merged {len(self.duplicates)} duplicate points (closer than {MIN_DIST * 1e3:g} mm)")
        if self.foldbacks:
            shown = ", ".join(str(i) for i in self.foldbacks[:8]) + (" ..." if len(self.foldbacks) > 8 else "")
            out.append(f"removed {len(self.foldbacks)} points where the profile folded back (points {shown})")
        for a, b in self.loops:
            out.append(f"cut out a loop: points {a}-{b} removed, the crossing point kept")
        if self.mirrored_y:
            out.append("mirrored y: the side faces (flange back, field side) lay on the other side")
        if self.mirrored_z:
            out.append("mirrored z: the profile was upside down for its kind")
        if self.reversed:
            out.append("reversed the point order (now increasing y)")
        for y0, y1, d in self.gaps:
            out.append(f"gap of {d * 1e3:.2f} mm in the data between y = {y0 * 1e3:.2f} and {y1 * 1e3:.2f} mm "
                       "(bridged by the spline)")
        out.extend(self.notes)
        return out

    def __str__(self):
        lines = self.lines()
        head = f"repair: {self.n_in} points in, {self.n_out} out"
        return head + (": " + "; ".join(lines) if lines else ": nothing changed")


def _merge_close(y, z, idx, min_dist, report):
    keep = [0]
    for i in range(1, y.size):
        if math.hypot(y[i] - y[keep[-1]], z[i] - z[keep[-1]]) >= min_dist:
            keep.append(i)
    dropped = np.setdiff1d(np.arange(y.size), keep)
    report.duplicates.extend(int(idx[i]) for i in dropped)
    return y[keep], z[keep], idx[keep]


def _remove_folds(y, z, idx, limit, report):
    removed = 0
    while y.size >= 4:
        fold = first_fold(y, z)
        if fold is None:
            break
        i = fold[0]
        if removed >= limit:
            raise ProfileError(
                f"the profile folds back at more than {limit} points (near y = {y[i] * 1e3:.3f} mm, "
                f"z = {z[i] * 1e3:.3f} mm): too many to repair; check the point order of the data")
        report.foldbacks.append(int(idx[i]))
        y, z, idx = np.delete(y, i), np.delete(z, i), np.delete(idx, i)
        removed += 1
    return y, z, idx


def _crossing(y, z):
    """(a, b, t) of the first pair of crossing segments (:func:`first_crossing`), t the
    parameter of the crossing point along segment a, or None."""
    hit = first_crossing(y, z)
    if hit is None:
        return None
    a, b = hit
    r = (y[a + 1] - y[a], z[a + 1] - z[a])
    q = (y[b + 1] - y[b], z[b + 1] - z[b])
    w = (y[b] - y[a], z[b] - z[a])
    t = (w[0] * q[1] - w[1] * q[0]) / (r[0] * q[1] - r[1] * q[0])
    return a, b, float(t)


def _cut_loops(y, z, idx, limit, report):
    removed = 0
    while y.size >= 4:
        hit = _crossing(y, z)
        if hit is None:
            break
        a, b, t = hit
        n_cut = b - a
        if removed + n_cut > limit:
            raise ProfileError(
                f"the profile crosses itself between y = {y[a] * 1e3:.3f} and {y[b] * 1e3:.3f} mm over "
                f"{n_cut} points: more than a measurement loop; check the point order of the data")
        yc = y[a] + t * (y[a + 1] - y[a])
        zc = z[a] + t * (z[a + 1] - z[a])
        report.loops.append((int(idx[a + 1]), int(idx[b])))
        y = np.concatenate([y[:a + 1], [yc], y[b + 1:]])
        z = np.concatenate([z[:a + 1], [zc], z[b + 1:]])
        idx = np.concatenate([idx[:a + 1], [idx[a + 1]], idx[b + 1:]])
        removed += n_cut
    return y, z, idx


def _orient(y, z, kind, y_mirror, normalise, report):
    def view(yy, zz):
        return normalise(yy, zz) if normalise is not None else (yy, zz)

    if shape_problem(*view(y, z), kind) is None:
        return y, z
    for my, mz in ((True, False), (False, True), (True, True)):
        yy = 2.0 * y_mirror - y if my else y
        zz = -z if mz else z
        if shape_problem(*view(yy, zz), kind) is None:
            report.mirrored_y, report.mirrored_z = my, mz
            return yy, zz
    return y, z


def repair_points(y, z, kind, *, min_dist=MIN_DIST, orient=True, y_mirror=0.0, gap=GAP,
                  max_removed=_MAX_REMOVED, normalise=None):
    """Curate measured profile points; returns ``(y, z, report)``.

    Parameters
    ----------
    y, z : array_like
        The points [m], ordered along the curve as measured, in the frame of
        ``kind`` (:mod:`railwear.profiles`) up to a mirror.
    kind : {"wheel", "rail"}
    min_dist : float
        Points closer than this [m] to the last kept point are merged.
    orient : bool
        Mirror y and/or z where only that makes the points look like a
        ``kind`` profile (step 5 of the module docstring).
    y_mirror : float
        The y [m] about which y is mirrored (the frame's own origin: 0 for
        railwear's frame, the flange back for a file whose origin lies there).
    gap : float
        Smallest chord [m] reported as a gap (with 10 x the median spacing).
    max_removed : float
        Largest share of the points that fold-backs and loops may remove
        before the data are refused as unrecoverable.
    normalise : callable, optional
        ``(y, z) -> (y, z)`` applied before judging the orientation (a rail
        whose origin is not yet at its top).

    Returns
    -------
    y, z : ndarray
        The curated points [m], in order of increasing y overall.
    report : RepairReport

    Raises
    ------
    railwear.ProfileError
        Where fewer than 4 points remain, or the fold-backs and loops would
        take more than ``max_removed`` of the points.
    """
    try:
        y = np.asarray(y, dtype=np.float64).ravel()
        z = np.asarray(z, dtype=np.float64).ravel()
    except (TypeError, ValueError) as exc:
        raise ProfileError(f"profile points must be numeric arrays: {exc}") from exc
    if y.shape != z.shape:
        raise ProfileError(f"y and z must have the same length, got {y.size} and {z.size}")
    report = RepairReport(n_in=int(y.size))
    idx = np.arange(y.size)
    good = np.isfinite(y) & np.isfinite(z)
    report.nonfinite = [int(i) for i in np.flatnonzero(~good)]
    y, z, idx = y[good], z[good], idx[good]
    if y.size < 4:
        raise ProfileError(f"only {y.size} finite points: no profile can be recovered (a profile needs at least 4)")
    y, z, idx = _merge_close(y, z, idx, float(min_dist), report)
    if y.size < 4:
        raise ProfileError(f"only {y.size} distinct points: no profile can be recovered (a profile needs at least 4)")
    limit = int(max_removed * y.size)
    y, z, idx = _remove_folds(y, z, idx, limit, report)
    y, z, idx = _cut_loops(y, z, idx, limit - len(report.foldbacks), report)
    # a cut can leave a new fold at the crossing point
    y, z, idx = _remove_folds(y, z, idx, max(limit - len(report.foldbacks), 0) + 1, report)
    if y.size < 4:
        raise ProfileError("fewer than 4 points remain after the repair: no profile can be recovered")
    if orient:
        y, z = _orient(y, z, kind, float(y_mirror), normalise, report)
    if y[-1] < y[0]:
        y, z = y[::-1].copy(), z[::-1].copy()
        report.reversed = True
    d = np.hypot(np.diff(y), np.diff(z))
    big = np.flatnonzero(d > max(float(gap), 10.0 * float(np.median(d))))
    report.gaps = [(float(y[i]), float(y[i + 1]), float(d[i])) for i in big]
    report.n_out = int(y.size)
    return y, z, report

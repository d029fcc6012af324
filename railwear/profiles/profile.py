"""The :class:`Profile` object and its construction from points.

Frames: see :mod:`railwear.profiles` and ``docs/design.md`` (frames section).

A profile stores its points ordered by increasing ``y`` together with the arc
length ``s`` measured from the first point, unit normals pointing out of the
body toward the other body (see :attr:`Profile.normal`) and the signed
curvature (positive where convex toward the other body). It carries a
parametric curve (:mod:`railwear.profiles.curves`): the exact definition for
the standard profiles, an interpolating cubic spline in arc length for
sampled ones (:func:`from_points`).

Construction checks what would otherwise fail far downstream: at least four
finite points, a plausible size (a unit mistake between m and mm is named in
the message), a curve that neither folds back nor crosses itself
(:mod:`railwear.profiles.points`), and a shape
that looks like the stated kind in its frame (:mod:`railwear.profiles.checks`;
``check=False`` skips that last check for an unusual profile).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ProfileError
from .checks import check_shape, set_flange_back
from .curves import Rotated, Spline, solve_y
from .points import _check_curve, units_factor, validate_points

__all__ = ["Profile", "from_points"]

@dataclass(frozen=True, eq=False)
class Profile:
    """A 2D wheel or rail profile, in metres.

    Build one with :func:`from_points`, :func:`railwear.profiles.load` or a
    standard profile (:func:`railwear.profiles.s1002`, ...), not by calling
    the class.

    Attributes
    ----------
    kind : {"wheel", "rail"}
        Which body the profile belongs to; selects the frame.
    y, z : ndarray, shape (n,)
        Points [m] in the profile's own frame (:mod:`railwear.profiles`), ordered by
        arc length. ``y`` need not be monotone (flange back, rail flank).
    s : ndarray, shape (n,)
        Arc length [m] from the first point.
    normal : ndarray, shape (n, 2)
        Unit normal (ny, nz) [-] pointing out of the material, toward the
        other body: ``nz > 0`` on the running surfaces in both frames (the
        wheel's z is the radius increase, and the rail lies at larger radius;
        the rail's z is up).
    curvature : ndarray, shape (n,)
        Signed curvature [1/m]: positive where the surface is convex toward
        the other body (rail crown, flange tip), negative where concave
        (flange root).
    name : str
        A label (e.g. "S1002", "UIC60", a file name).
    analytic : bool
        True for profiles built from an exact piecewise definition (never
        smoothed), False for sampled data.
    meta : dict
        Provenance (source, units, file header values, smoothing parameter;
        ``meta["ds"]``: grid spacing [m] of a resampled or standard profile).
    flange_back : float
        (property, wheels) The y [m] of the flange back, the inner face of
        the wheel, in the wheel frame: it places the tape circle in the
        wheelset (:attr:`flange_back`).

    The private field ``_curve`` holds the parametric curve (exact definition
    or spline; lengths in m), built on first use for sampled data.
    """

    kind: str
    y: np.ndarray
    z: np.ndarray
    s: np.ndarray
    normal: np.ndarray
    curvature: np.ndarray
    name: str = ""
    analytic: bool = False
    meta: dict = field(default_factory=dict)
    _curve: object = field(default=None, repr=False)

    @property
    def n(self) -> int:
        """Number of points."""
        return int(self.y.size)

    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(self.s[-1])

    @property
    def flange_back(self) -> float:
        """The y [m] of a wheel's flange back (inner face) in the wheel frame.

        The wheel's tape circle (y = 0) lies ``-flange_back`` from its inner
        face, so this places the profile in the wheelset (half the
        flange-back spacing from the track centre). It is the value stated
        when the profile was made (``flange_back=`` of :func:`from_points`,
        :func:`railwear.profiles.load` or
        :func:`railwear.profiles.from_segments`, or what ``load`` reads from a
        file's frame: -0.070 m for SIMPACK ``.prw`` files), else the smallest
        y of the points (-0.070 m for :func:`railwear.profiles.s1002`).
        Profiles derived from this one (:meth:`offset`, :meth:`resampled`,
        :meth:`smoothed`) keep it. A rail has none: :class:`ProfileError`.
        """
        if self.kind != "wheel":
            raise ProfileError(f"flange_back: {self.name or 'the profile'} is a {self.kind}; only a wheel has one")
        return float(self.meta.get("flange_back_y", np.min(self.y)))

    @property
    def y_range(self) -> tuple:
        """(min y, max y) [m] of the points."""
        return float(self.y.min()), float(self.y.max())

    # -- the parametric curve ------------------------------------------------

    def _param(self):
        if self._curve is None:
            object.__setattr__(self, "_curve", Spline(self.y, self.z))
        return self._curve

    def _check_s(self, s):
        s = np.asarray(s, dtype=np.float64)
        if not np.all(np.isfinite(s)):
            raise ProfileError("arc lengths must be finite")
        tol = 1e-12 + 1e-12 * self.length
        if s.size and (s.min() < -tol or s.max() > self.length + tol):
            raise ProfileError(
                f"arc length outside the profile: s must lie in [0, {self.length:.9g}] m, "
                f"got [{s.min():.9g}, {s.max():.9g}]"
            )
        return np.clip(s, 0.0, self.length)

    def at_s(self, s):
        """Points (y, z) [m] at arc lengths ``s`` [m] (array_like, 0 <= s <= length)."""
        s = self._check_s(s)
        y, z, *_ = self._param().eval(s)
        return y, z

    def surface_at(self, s):
        """Point, outward unit normal and curvature at arc lengths ``s`` [m].

        Returns ``(y, z, normal, curvature)`` with ``normal`` of shape
        ``s.shape + (2,)``; exact for analytic profiles, from the spline
        otherwise.
        """
        s = self._check_s(s)
        y, z, ty, tz, k = self._param().eval(s)
        return y, z, np.stack([-tz, ty], axis=-1), -k

    def z_at(self, y):
        """z [m] of the profile at lateral coordinates ``y`` [m] (vectorised).

        Exact for analytic profiles in their own frame; elsewhere the curve is
        solved for y(s) = y (safeguarded Newton on the parametric curve), so a
        nearly vertical part (flange back, rail flank) is handled. Where the
        curve is not a graph of y (an undercut), the largest z is returned:
        the surface seen from the other body. Raises :class:`ProfileError`
        outside the profile's y range.
        """
        yq = np.asarray(y, dtype=np.float64)
        shape = yq.shape
        yq = yq.ravel()
        if not np.all(np.isfinite(yq)):
            raise ProfileError("z_at: y must be finite")
        lo, hi = self.y_range
        tol = 1e-12
        if yq.size and (yq.min() < lo - tol or yq.max() > hi + tol):
            raise ProfileError(
                f"z_at: y outside the profile {self.name!r}: y must lie in [{lo:.6g}, {hi:.6g}] m, "
                f"got [{yq.min():.6g}, {yq.max():.6g}]"
            )
        curve = self._param()
        if getattr(curve, "z_of_y", None) is not None:
            return curve.z_of_y(np.clip(yq, lo, hi)).reshape(shape)
        out = np.full(yq.shape, -np.inf)
        dy = np.diff(self.y)
        sgn = np.sign(dy)
        # split into runs where y is monotone (most profiles: one run)
        cuts = np.flatnonzero(np.diff(sgn) != 0) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [dy.size]])
        for a, b in zip(starts, ends):
            if sgn[a] == 0:
                continue
            ys = self.y[a:b + 1]
            ss = self.s[a:b + 1]
            if sgn[a] < 0:
                ys, ss = ys[::-1], ss[::-1]
            m = (yq >= ys[0] - tol) & (yq <= ys[-1] + tol)
            if not np.any(m):
                continue
            q = np.clip(yq[m], ys[0], ys[-1])
            j = np.clip(np.searchsorted(ys, q, side="right") - 1, 0, ys.size - 2)
            sa, sb = ss[j], ss[j + 1]
            lo_s, hi_s = np.minimum(sa, sb), np.maximum(sa, sb)
            sol = solve_y(curve, q, lo_s, hi_s, ys[j], ys[j + 1], sa, sb)
            zz = curve.eval(sol)[1]
            out[m] = np.maximum(out[m], zz)
        if np.any(~np.isfinite(out)):
            raise ProfileError("z_at: no profile point found at some y (gap in the profile)")
        return out.reshape(shape)

    def project(self, y, z):
        """Closest points of the profile to points (y, z) [m].

        Returns ``(s, distance)``: arc length of the foot point [m] and the
        signed distance [m] along the outward normal (positive outside the
        material). Found from the nearest stored point and refined by Newton
        on the exact (or spline) curve.
        """
        from scipy.spatial import cKDTree

        yq = np.atleast_1d(np.asarray(y, dtype=np.float64))
        zq = np.atleast_1d(np.asarray(z, dtype=np.float64))
        curve = self._param()
        _, i = cKDTree(np.stack([self.y, self.z], axis=1)).query(np.stack([yq, zq], axis=1))
        s = self.s[i].astype(np.float64)
        ds = float(np.max(np.diff(self.s)))
        lo, hi = np.maximum(s - ds, 0.0), np.minimum(s + ds, self.length)
        for _ in range(30):
            py, pz, ty, tz, k = curve.eval(s)
            ry, rz = py - yq, pz - zq
            f = ry * ty + rz * tz
            # d/ds of (P - q).T = 1 + (P - q).(k n), n = (-tz, ty)
            df = 1.0 + k * (-ry * tz + rz * ty)
            step = np.where(np.abs(df) > 1e-3, f / np.where(df == 0, 1.0, df), f)
            s = np.clip(s - step, lo, hi)
            if np.all(np.abs(step) < 1e-15):
                break
        py, pz, ty, tz, k = curve.eval(s)
        d = (yq - py) * (-tz) + (zq - pz) * ty
        return s, d

    def save(self, path, format=None, **kwargs) -> None:
        """Write the profile to ``path`` in ``format`` ("csv", "prw", "prr", "whl", "ban").

        The format's frame and unit (mm) are used; :func:`railwear.profiles.load`
        reads the file back within 1e-6 mm. See :func:`railwear.profiles.save`
        for the formats and the keywords (``units``, ``side``, ``measures``).
        """
        from .io import save

        save(self, path, format=format, **kwargs)

    # -- derived profiles ----------------------------------------------------

    def resampled(self, ds) -> "Profile":
        """The same curve on a uniform arc-length grid.

        The spacing is ``L / ceil(L / ds)`` (at most ``ds`` [m]) so that both
        end points are kept. Analytic profiles are re-evaluated from their
        definition; sampled ones from their spline (no smoothing).
        """
        ds = float(ds)
        if not (np.isfinite(ds) and ds > 0):
            raise ProfileError(f"resampled: ds must be a positive length in metres, got {ds}")
        n = int(math.ceil(self.length / ds - 1e-9))
        if n < 3:
            raise ProfileError(f"resampled: ds = {ds} m leaves fewer than 4 points on a {self.length:.4g} m profile")
        s = np.linspace(0.0, self.length, n + 1)
        meta = dict(self.meta)
        meta["ds"] = self.length / n
        return profile_from_curve(self._param(), s, kind=self.kind, name=self.name, analytic=self.analytic, meta=meta)

    def rotated(self, angle, about=(0.0, 0.0)) -> "Profile":
        """The profile rotated by ``angle`` [rad] about the point ``about`` [m].

        Counter-clockwise in the (y, z) plane of the profile's own frame: for a
        rail (z up) a positive angle lowers the gauge side (y < 0), i.e. the
        rail inclination of the right rail. The arc-length grid is kept; an analytic
        profile stays exact (its definition is rotated).
        """
        angle = float(angle)
        about = np.asarray(about, dtype=np.float64).ravel()
        if about.size != 2 or not np.all(np.isfinite(about)) or not np.isfinite(angle):
            raise ProfileError("rotated: angle must be a finite number [rad] and about a point (y, z) [m]")
        meta = dict(self.meta)
        meta["rotation"] = (angle, tuple(about))
        curve = Rotated(self._param(), angle, about)
        return profile_from_curve(curve, self.s.copy(), kind=self.kind, name=self.name, analytic=self.analytic, meta=meta)

    def offset(self, w) -> "Profile":
        """Move each point by ``w`` [m] along its normal into the material.

        ``w`` (scalar or shape (n,), on this profile's ``s`` grid) is the
        normal wear depth (w >= 0 removes material). The result is a sampled
        (non-analytic) profile through the moved points; it is validated, so
        an offset that makes the curve cross itself raises
        :class:`ProfileError`.
        """
        w = np.asarray(w, dtype=np.float64)
        if w.ndim == 0:
            w = np.full(self.n, float(w))
        if w.shape != (self.n,):
            raise ProfileError(f"offset: w must be a scalar or have shape ({self.n},) (one value per point), got {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ProfileError("offset: w contains NaN or inf")
        y = self.y - w * self.normal[:, 0]
        z = self.z - w * self.normal[:, 1]
        meta = dict(self.meta)
        meta["offset_max"] = float(np.max(np.abs(w))) if w.size else 0.0
        return sampled_profile(y, z, kind=self.kind, name=self.name, analytic=False, meta=meta)

    def smoothed(self, lam=None, *, ds=None) -> "Profile":
        """Smooth measured data with a penalised cubic smoothing spline.

        ``y(s)`` and ``z(s)`` are each fitted by
        :func:`scipy.interpolate.make_smoothing_spline` in the arc length
        ``s`` (minimising sum (data - fit)^2 + lam * integral (fit'')^2 ds);
        ``lam=None`` chooses lam by generalised cross-validation. The result
        is evaluated at this profile's ``s`` (or on a uniform grid of spacing
        ``ds`` [m]) and rebuilt as a sampled profile. Analytic profiles are
        never smoothed: :class:`ProfileError`.
        """
        from scipy.interpolate import make_smoothing_spline

        if self.analytic:
            raise ProfileError(
                f"{self.name or 'this profile'} is analytic (an exact definition); smoothing is only for measured data"
            )
        # fitted in millimetres (well-conditioned for the cross-validation);
        # lam [m] of the objective above equals lam_mm * 1e-9
        s = self.s * 1e3
        lam_mm = None
        if lam is not None:
            lam = float(lam)
            if not (np.isfinite(lam) and lam >= 0):
                raise ProfileError(f"smoothed: lam must be >= 0 or None (cross-validation), got {lam}")
            lam_mm = lam * 1e9
        try:
            sy = make_smoothing_spline(s, self.y * 1e3, lam=lam_mm)
            sz = make_smoothing_spline(s, self.z * 1e3, lam=lam_mm)
        except ValueError as exc:
            raise ProfileError(f"smoothed: the smoothing spline failed ({exc}); check the points") from exc
        if ds is None:
            se = s
        else:
            n = max(3, int(math.ceil(self.length / float(ds))))
            se = np.linspace(0.0, self.length, n + 1) * 1e3
        meta = dict(self.meta)
        meta["smoothing"] = {"method": "scipy.interpolate.make_smoothing_spline", "lam": lam if lam is not None else "gcv"}
        return sampled_profile(sy(se) * 1e-3, sz(se) * 1e-3, kind=self.kind, name=self.name, analytic=False, meta=meta)



# ---------------------------------------------------------------------------
# Construction and validation
# ---------------------------------------------------------------------------


def profile_from_curve(curve, s, *, kind, name="", analytic=False, meta=None) -> Profile:
    """A :class:`Profile` sampling ``curve`` (lengths in m) at the arc lengths ``s`` [m]."""
    y, z, ty, tz, k = curve.eval(s)
    return Profile(
        kind=kind, y=y, z=z, s=np.asarray(s, dtype=np.float64), normal=np.stack([-tz, ty], axis=1),
        curvature=-k, name=name, analytic=analytic, meta=dict(meta or {}), _curve=curve,
    )


def sampled_profile(y, z, *, kind, name="", analytic=False, meta=None) -> Profile:
    """Order, check and spline the points (metres) into a Profile.

    Consecutive points closer than 1e-12 m are merged; the points are
    reversed where the last has the smaller y; the polyline must neither fold
    back nor cross itself. The profile keeps the given points exactly and
    samples the spline's normals and curvatures there.
    """
    y = np.asarray(y, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    d = np.hypot(np.diff(y), np.diff(z))
    keep = np.concatenate([[True], d > 1e-12])
    y, z = y[keep], z[keep]
    if y.size < 4:
        raise ProfileError("a profile needs at least 4 distinct points")
    # order: along increasing y overall
    if y[-1] < y[0]:
        y, z = y[::-1].copy(), z[::-1].copy()
    _check_curve(y, z)
    curve = Spline(y, z)
    p = profile_from_curve(curve, curve.knots, kind=kind, name=name, analytic=analytic, meta=meta)
    # keep the given points exactly (the spline interpolates them)
    object.__setattr__(p, "y", y)
    object.__setattr__(p, "z", z)
    return p


def from_points(y, z, *, kind, units="m", name="", analytic=False, smoothing=None, mirror_y=False,
                mirror_z=False, flange_back=None, check=True) -> Profile:
    """Build a :class:`Profile` from arrays of points.

    Parameters
    ----------
    y, z : array_like
        Points in the frame of ``kind`` (:mod:`railwear.profiles`), in ``units``,
        ordered along the curve (either direction).
    kind : {"wheel", "rail"}
    units : {"m", "mm"}
        Unit of ``y`` and ``z``; converted to metres once.
    smoothing : None, "gcv" or float
        None: interpolate the points (cubic spline in arc length). "gcv" or a
        number lam >= 0: smooth them first (:meth:`Profile.smoothed`).
    mirror_y, mirror_z : bool
        Negate y or z first (data given in another convention).
    flange_back : float, optional
        Wheels: the y [m] of the flange back (inner face of the wheel) in the
        wheel frame, after ``mirror_y``; default: the smallest y of the points
        (:attr:`Profile.flange_back`).
    check : bool
        Refuse points that do not look like a ``kind`` profile in its frame
        (:mod:`railwear.profiles.checks`: a rail given as the wheel, a wheel
        flipped in y or z, ...; the message names the option that fixes it).
        ``False`` skips this check for an unusual profile (e.g. a cone
        without a flange); the other checks (finite points, size, a curve
        that neither folds back nor crosses itself) always apply.

    Raises
    ------
    railwear.ProfileError
        For any of the checks above.
    """
    factor = units_factor(units)
    y, z = validate_points(y, z, kind, factor, units)
    if mirror_y:
        y = -y
    if mirror_z:
        z = -z
    p = sampled_profile(y, z, kind=kind, name=name, analytic=analytic, meta={"units_in": units})
    if check:
        check_shape(p.y, p.z, kind)
    set_flange_back(p, flange_back)
    return apply_smoothing(p, smoothing)


def apply_smoothing(p, smoothing):
    """``p`` smoothed as the ``smoothing`` argument of :func:`from_points` asks (None: unchanged)."""
    if smoothing is None:
        return p
    if isinstance(smoothing, str):
        if smoothing != "gcv":
            raise ProfileError(f"smoothing must be None, 'gcv' or a number >= 0, got {smoothing!r}")
        return p.smoothed(None)
    return p.smoothed(float(smoothing))


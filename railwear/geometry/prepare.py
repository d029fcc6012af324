"""Preparation of one side's profile tables: the wheel grid and the inclined-rail table.

Every profile is placed as the RIGHT side's (the left side is mirrored into place by the
kernels): the wheel with its flange back at ``flange_back_spacing/2``, the rail turned by
its inclination and shifted so that its gauge point lies at ``gauge/2``. Used by
:class:`~railwear.geometry.WheelRailGeometry`, once per distinct (wheel, rail) pair; the
method: ``docs/theory/geometry.md``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ..errors import GeometryError
from .types import _RAIL_SLOPE_MAX, TrackSetup


def _surface(profile, s):
    """(y, z, ty, tz, curvature) of ``profile`` at arc lengths ``s`` [m] (exact where the profile is)."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, profile.length)
    if hasattr(profile, "surface_at"):
        y, z, nrm, k = profile.surface_at(s)
        return y, z, nrm[..., 1], -nrm[..., 0], k
    # fallback: cubic Hermite of the points and their unit tangents
    ty, tz = profile.normal[:, 1], -profile.normal[:, 0]
    sy = CubicHermiteSpline(profile.s, profile.y, ty)
    sz = CubicHermiteSpline(profile.s, profile.z, tz)
    dy, dz = sy(s, 1), sz(s, 1)
    nn = np.hypot(dy, dz)
    return sy(s), sz(s), dy / nn, dz / nn, np.interp(s, profile.s, profile.curvature)


def _prepare_wheel(wheel, setup: TrackSetup, grid: float) -> dict:
    """The wheel grid: stations every ~``grid`` [m] of arc length and the tape-circle position."""
    L = float(wheel.length)
    n = int(math.ceil(L / grid - 1e-9))
    s = np.linspace(0.0, L, n + 1)
    y, z, ty, tz, k = _surface(wheel, s)
    y_back = float(wheel.meta.get("flange_back_y", np.min(wheel.y)))
    e_tape = 0.5 * setup.flange_back_spacing - y_back
    return dict(h=float(s[1] - s[0]), e_tape=e_tape, w_s=s, w_y=y, w_z=z, w_ty=ty, w_tz=tz, w_curv=k,
                w_eta=e_tape + y)


def _prepare_rail(rail, setup: TrackSetup, grid: float) -> dict:
    """The inclined right rail in the track frame, tabulated on a uniform lateral grid of grid/2 [m]."""
    ca, sa = math.cos(setup.rail_inclination_angle), math.sin(setup.rail_inclination_angle)
    L = float(rail.length)
    nf = int(math.ceil(L / (grid / 4.0))) + 1
    s = np.linspace(0.0, L, nf)
    y, z, ty, tz, _ = _surface(rail, s)
    yc = y * ca - z * sa
    zc = y * sa + z * ca
    tyc = ty * ca - tz * sa
    # the part around the highest point that is a graph over y with a
    # slope below _RAIL_SLOPE_MAX (steeper flanks can never carry contact)
    top = int(np.argmax(zc))
    tzc = ty * sa + tz * ca
    steep = np.abs(tzc) > _RAIL_SLOPE_MAX * np.maximum(tyc, 0.0)
    inc = (np.diff(yc) > 0) & ~steep[1:] & ~steep[:-1]
    i0 = top
    while i0 > 0 and inc[i0 - 1]:
        i0 -= 1
    i1 = top
    while i1 < nf - 1 and inc[i1]:
        i1 += 1
    if i1 - i0 < 8:
        raise GeometryError("the inclined rail profile is not a graph over its lateral coordinate near its top")
    s_lo, s_hi = s[i0], s[i1]
    z_top = zc[top]
    # gauge point
    if setup.rail_gauge_point is None:
        zg = z_top - setup.gauge_depth
        seg = slice(i0, top + 1)
        zs, ss = zc[seg], s[seg]
        if zs[0] > zg:
            raise GeometryError(
                f"the rail profile ends less than gauge_depth = {setup.gauge_depth * 1e3:.3g} mm below its top on "
                "the gauge side; give TrackSetup.rail_gauge_point or a longer rail profile")
        sg = float(np.interp(zg, zs, ss))
        for _ in range(4):
            yg_, zg_, tyg, tzg, _ = _surface(rail, np.array([sg]))
            dzc = tyg * sa + tzg * ca
            sg = float(sg - ((yg_ * sa + zg_ * ca) - zg)[0] / dzc[0])
        yq, zq, *_ = _surface(rail, np.array([sg]))
        y_gp = float((yq * ca - zq * sa)[0])
    else:
        yq = float(setup.rail_gauge_point)
        if hasattr(rail, "z_at"):
            zq = float(np.asarray(rail.z_at(np.array([yq])))[0])
        else:
            zq = float(np.interp(yq, rail.y, rail.z))
        y_gp = yq * ca - zq * sa
    y_rail_offset = 0.5 * setup.gauge - y_gp
    # uniform lateral table of the inclined rail (track frame, z down)
    Yk = y_rail_offset + yc[i0:i1 + 1]
    sk = s[i0:i1 + 1]
    hr = grid / 2.0
    nr = int(math.floor((Yk[-1] - Yk[0]) / hr)) + 1
    Yg = Yk[0] + hr * np.arange(nr)
    sg = np.interp(Yg, Yk, sk)
    for _ in range(3):  # Newton on Y(s) = Yg with the exact curve
        yy, zz, tty, ttz, _ = _surface(rail, sg)
        Ys = y_rail_offset + yy * ca - zz * sa
        sg = np.clip(sg - (Ys - Yg) / np.maximum(tty * ca - ttz * sa, 1e-6), s_lo, s_hi)
    yy, zz, tty, ttz, kk = _surface(rail, sg)
    Zg = -(yy * sa + zz * ca)
    tyc_g = np.maximum(tty * ca - ttz * sa, 1e-9)
    slope = -(tty * sa + ttz * ca) / tyc_g
    # rail profile coordinates on the table (cubic Hermite in Y for the outputs)
    return dict(r_y0=float(Yg[0]), r_hr=float(hr), r_Y=Yg, r_z=Zg, r_m=slope, r_s=sg, r_dsdY=1.0 / tyc_g,
                r_yprof=yy, r_dydY=tty / tyc_g, r_curv=kk, y_rail_offset=y_rail_offset)

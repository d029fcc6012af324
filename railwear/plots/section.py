"""Cross-sections of wheel and rail in the track frame: the profiles in track position
(Fig. 1, :func:`profiles_figure`) and the wheelset on its rails at a lateral shift and
yaw (Fig. 4, :func:`wheelset_figure`).

Both draw the bodies where the geometry engine
(:class:`railwear.geometry.WheelRailGeometry`) places them: the rail profile turned
by the rail inclination about its top and shifted to the gauge
(:attr:`~railwear.geometry.WheelRailGeometry.tables`), the wheel profile at its
tape-circle offset, rolled by the solved roll and lowered by the solved vertical
shift (``docs/theory/geometry.md``, "Set-up"). The track frame has z down; the
figures plot the height -z upward [mm], so the wheel lies above the rail and
touches it at the contact points. :func:`section_curves` gives the placed curves.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.ticker import FixedLocator, FuncFormatter

from ..errors import ParameterError
from .base import figure_axes, finish, new_figure

__all__ = ["section_curves", "profiles_figure", "wheelset_figure", "wheelset_sections_figure", "DPI"]

#: resolution of the cross-section figures [dots per inch]
DPI = 130

_SIDES = ("left", "right")
_SGN = (-1.0, 1.0)
_WHEEL = dict(edge="C0", face="#d5e3f0")
_RAIL = dict(edge="0.25", face="0.82")
#: height [m] the wheel body is drawn to above its highest profile point
_WHEEL_TOP = 0.012
#: length [m] of the contact normals drawn by wheelset_figure
_NORMAL_LENGTH = 0.011


def _position(geometry, y, yaw, contact):
    """The solved contact geometry of one position (``contact`` if given, else ``geometry.solve``)."""
    if contact is None:
        contact = geometry.solve(float(y), float(yaw))
    return contact.take(slice(0, 1))


def section_curves(geometry, y=0.0, yaw=0.0, *, contact=None) -> dict:
    """Wheel and rail of both sides placed in the track frame at one wheelset position.

    Parameters
    ----------
    geometry : railwear.geometry.WheelRailGeometry
        The wheel/rail pair and its track set-up.
    y, yaw : float
        Lateral shift [m] and yaw angle [rad] of the wheelset.
    contact : railwear.geometry.ContactGeometry, optional
        The solved position (first of the batch); default ``geometry.solve(y, yaw)``.

    Returns
    -------
    dict
        ``"contact"``: the ContactGeometry of the position (one case);
        ``"wheel"``, ``"rail"``: per side (0 left, 1 right) a tuple (Y, height) of
        arrays [m], Y the lateral track coordinate (right positive), height = -z
        above the rail top; the wheel is its profile at the stations of the
        engine's grid (with yaw: each station's point closest to the rail, the
        engine's distance function), the rail the whole (inclined) rail profile;
        ``"tape"``: per side the (Y, height) [m] of the tape-circle point;
        ``"contacts"``: per side (Y, height, angle) arrays of the valid contacts [m, rad].
    """
    _check_geometry(geometry)
    pos = _position(geometry, y, yaw, contact)
    t = geometry.tables
    y, yaw, roll = float(pos.y[0]), float(pos.yaw[0]), float(pos.roll[0])
    dz_abs = float(pos.dz[0]) + geometry.dz_reference()
    # the inclined right rail: the engine's rotation about the profile's top and its gauge offset
    ang = geometry.setup.rail_inclination_angle
    ca, sa = math.cos(ang), math.sin(ang)
    ry, rz = np.asarray(geometry.rail.y), np.asarray(geometry.rail.z)
    rail_Y = t.y_rail_offset + ry * ca - rz * sa
    rail_Z = -(ry * sa + rz * ca)
    R = t.r0 + t.w_z
    dist = geometry.distance(y, yaw, roll, float(pos.dz[0])) if yaw != 0.0 else None
    out = {"contact": pos, "wheel": [], "rail": [], "tape": [], "contacts": []}
    for w, sgn in enumerate(_SGN):
        # each wheel is evaluated as a right wheel of the mirrored position (as the engine does)
        ph, ps, ty = sgn * roll, sgn * yaw, sgn * y
        cph, sph = math.cos(ph), math.sin(ph)
        Yp = ty + (t.w_eta * cph - R * sph) * math.cos(ps)     # lowest point of each station's circle
        Z = dz_abs + t.w_eta * sph + t.w_z * cph - t.r0 * (1.0 - cph)
        if dist is not None:
            # yawed: the point of each circle closest to the rail, which lies off the lowest
            # point by at most ~ R psi^2 tan^2(delta) / 2 (tens of micrometres at 10 mrad);
            # where that search ran to the cut-off flank of the rail, the lowest point stays
            g = dist.gap[0, w]
            Yd = sgn * dist.y_track[0, w]
            Zd = np.interp(Yd, t.r_Y, t.r_z) - g
            near = (g < 1.0) & (np.abs(Zd - Z) < 1e-4 + 5.0 * t.r0 * yaw * yaw)
            Yp, Z = np.where(near, Yd, Yp), np.where(near, Zd, Z)
        out["wheel"].append((sgn * Yp, -Z))
        out["rail"].append((sgn * rail_Y, -rail_Z))
        Yt = ty + (t.e_tape * cph - t.r0 * sph) * math.cos(ps)
        Zt = dz_abs + t.e_tape * sph - t.r0 * (1.0 - cph)
        out["tape"].append((sgn * Yt, -Zt))
        ok = pos.valid[0, w]
        out["contacts"].append((pos.y_track[0, w, ok], -pos.z_track[0, w, ok], pos.angle[0, w, ok]))
    return out


def _draw_side(ax, cur, w, shift=0.0, label=True):
    """Rail (filled polygon) and wheel (filled above its profile) of side ``w``, lateral
    coordinate moved by ``shift`` [m]; in mm. Returns the wheel's top height [mm]."""
    side = _SIDES[w]
    rY, rh = cur["rail"][w]
    wY, wh = cur["wheel"][w]
    top = (float(np.max(wh)) + _WHEEL_TOP) * 1e3
    # a collection, not ax.fill: a Polygon's data limits are updated segment by segment in Python
    # (0.24 s for the 20,000 vertices of a fine rail grid), a collection's in one array operation
    ax.add_collection(PolyCollection([np.column_stack([(rY + shift) * 1e3, rh * 1e3])], facecolors=_RAIL["face"],
                                     edgecolors="none", zorder=1), autolim=True)
    ax.plot((rY + shift) * 1e3, rh * 1e3, color=_RAIL["edge"], lw=1.0, zorder=3, gid=f"rail-{side}",
            label="rail (inclined)" if label else None)
    order = np.argsort(wY)
    X, H = (wY[order] + shift) * 1e3, wh[order] * 1e3
    ax.fill_between(X, H, top, facecolor=_WHEEL["face"], edgecolor="none", zorder=2)
    ax.plot(X, H, color=_WHEEL["edge"], lw=1.0, zorder=4, gid=f"wheel-{side}",
            label="wheel" if label else None)
    cY, ch, _ = cur["contacts"][w]
    ax.plot((cY + shift) * 1e3, ch * 1e3, "o", color="k", ms=4, zorder=6, gid=f"contact-{side}",
            label="contact point" if label else None)
    return top


def _side_limits(cur, w, shift=0.0):
    """(Y_min, Y_max) [mm] of side ``w``'s rail and wheel, moved by ``shift`` [m]."""
    Y = np.concatenate([cur["rail"][w][0], cur["wheel"][w][0]]) + shift
    return float(Y.min()) * 1e3, float(Y.max()) * 1e3


def profiles_figure(geometry, *, y=0.0, yaw=0.0, contact=None, title=None):
    """Fig. 1: wheel and rail of both sides in track position, touching at their contact points.

    Two panels (left and right side) in the track frame at true scale: lateral
    position Y [mm] from the track centre (right positive) and height above the
    rail top [mm] (the track frame's -z). The wheel lies above the rail.

    Parameters
    ----------
    geometry : railwear.geometry.WheelRailGeometry
        The pair and its track set-up.
    y, yaw : float
        Wheelset position: lateral shift [m] and yaw [rad] (default: centred).
    contact : ContactGeometry, optional
        The solved position, if already at hand.
    title : str, optional
        Figure title (default: the position).
    """
    cur = section_curves(geometry, y, yaw, contact=contact)
    pos = cur["contact"]
    fig = new_figure((11, 3.9))
    axs = fig.subplots(1, 2, sharey=True)
    for w, ax in enumerate(axs):
        _draw_side(ax, cur, w, label=(w == 1))
        tY, th = cur["tape"][w]
        ax.plot([tY * 1e3], [th * 1e3], "x", color="C0", ms=6, mew=1.2, zorder=6,
                label="tape circle" if w == 1 else None)
        ax.set_xlabel("lateral position Y [mm] (track frame, right positive)")
        ax.set_title(f"{_SIDES[w]} wheel and rail")
        ax.grid(alpha=0.3)
        a, b = _side_limits(cur, w)
        ax.set_xlim(a - 2, b + 2)
        ax.set_aspect("equal", adjustable="box")
    axs[0].set_ylim(-42, max(float(np.max(cur["wheel"][w][1])) for w in (0, 1)) * 1e3 + _WHEEL_TOP * 1e3 + 1)
    axs[0].set_ylabel("height above rail top [mm]")
    axs[1].legend(loc="lower right", fontsize=8)
    if title is None:
        title = "profiles in track position"
    title += (f" (y = {float(pos.y[0]) * 1e3:g} mm, yaw {float(pos.yaw[0]) * 1e3:g} mrad, "
              f"roll {float(pos.roll[0]) * 1e3:.3g} mrad)")
    return finish(fig, suptitle=title)


def wheelset_figure(geometry, y, yaw=0.0, *, ax=None, contact=None):
    """Fig. 4: cross-section of the wheelset on its two rails at lateral shift ``y`` and ``yaw``.

    Both wheel/rail pairs at true scale on one axis whose lateral axis is broken
    at the track centre (the omitted middle of the track is marked; tick labels
    give the true track coordinate Y). The wheels stand rolled and shifted as the
    geometry engine solves them; every contact point carries its normal (an
    arrow from the rail into the wheel, the direction of the normal force on the
    wheel) labelled with its contact angle, and the tape-circle points show the
    roll (their height difference is 2 e0 sin(roll)).

    Parameters
    ----------
    geometry : railwear.geometry.WheelRailGeometry
        The pair and its track set-up.
    y : float
        Lateral shift of the wheelset [m].
    yaw : float
        Yaw angle [rad].
    ax : matplotlib.axes.Axes, optional
        Draw into this axis.
    contact : ContactGeometry, optional
        The solved position (first of the batch), if already at hand.

    Returns
    -------
    Figure
    """
    cur = section_curves(geometry, y, yaw, contact=contact)
    pos = cur["contact"]
    fig, ax, owned = figure_axes(ax, (11, 3.8))
    # the lateral axis is broken at the track centre: the left side moves right by
    # `shift`, the right side left, so that the rails stand 110 mm apart (room for the
    # flanges at any lateral shift up to the engine's limit); the same for every position
    shift = float(np.min(cur["rail"][1][0])) - 0.055
    shifts = (shift, -shift)
    tops = []
    for w in (0, 1):
        tops.append(_draw_side(ax, cur, w, shifts[w], label=(w == 1)))
        tY, th = cur["tape"][w]
        ax.plot([(tY + shifts[w]) * 1e3], [th * 1e3], "x", color="C0", ms=6, mew=1.2, zorder=6,
                gid=f"tape-{_SIDES[w]}", label="tape circle" if w == 1 else None)
        cY, ch, ang = cur["contacts"][w]
        tips = []
        for k in range(cY.size):
            # the normal out of the rail into the wheel leans toward the flange by the contact angle
            d = np.array([-_SGN[w] * math.sin(ang[k]), math.cos(ang[k])])
            base = np.array([cY[k] + shifts[w], ch[k]])
            tip = base + _NORMAL_LENGTH * d
            tips.append(tip)
            ax.annotate("", xy=tuple(tip * 1e3), xytext=tuple(base * 1e3), zorder=7, gid=f"normal-{_SIDES[w]}-{k}",
                        arrowprops=dict(arrowstyle="-|>", color="C3", lw=1.2, shrinkA=0, shrinkB=0))
        if tips:
            # one label per wheel: the contact angles from left to right ("-0.0" written 0.0)
            order = np.argsort([t[0] for t in tips])
            text = ", ".join(f"{round(math.degrees(ang[k]), 1) + 0.0:.1f}°" for k in order)
            steep = bool(np.max(ang) > 0.3)
            at = tips[int(order[0] if (steep and w == 1) else order[-1])]
            ax.annotate(text, xy=tuple(at * 1e3), fontsize=8, color="C3", zorder=7,
                        xytext=(-4 if (steep and w == 1) else 4, 2), textcoords="offset points",
                        ha="right" if (steep and w == 1) else "left", va="bottom")
    ax.plot([], [], color="C3", lw=1.2, label="contact normal (contact angle)")
    lo = _side_limits(cur, 0, shifts[0])
    hi = _side_limits(cur, 1, shifts[1])
    ax.set_xlim(lo[0] - 3, hi[1] + 3)
    ax.set_ylim(-45, max(tops) + 14)  # room for the legend above the wheels
    ax.set_aspect("equal", adjustable="box")
    # true track coordinates on the broken axis
    ticks = []
    for w, (a, b) in ((0, lo), (1, hi)):
        true = np.arange(np.ceil((a / 1e3 - shifts[w]) * 1e3 / 25) * 25, (b / 1e3 - shifts[w]) * 1e3, 25)
        ticks += list(true + shifts[w] * 1e3)
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x - (shift if x < 0 else -shift) * 1e3:.0f}"))
    for x in (-8, 8):
        ax.plot([x - 2, x + 2], [-47, -43], color="k", lw=0.8, clip_on=False, zorder=9)
    ax.text(0, -35, f"track centre\n({2 * abs(shift) * 1e3:.0f} mm\nnot shown)", ha="center", va="center",
            fontsize=7, color="0.4", zorder=9)
    ax.set_xlabel("lateral position Y [mm] (track frame, right positive; axis broken at the track centre)")
    ax.set_ylabel("height above rail top [mm]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", fontsize=7, ncol=5, framealpha=0.9).set_zorder(10)
    ax.set_title(f"wheelset at y = {float(pos.y[0]) * 1e3:+.3g} mm, yaw {float(pos.yaw[0]) * 1e3:+.3g} mrad: "
                 f"roll {float(pos.roll[0]) * 1e3:+.3f} mrad, vertical shift {float(pos.dz[0]) * 1e3:+.3f} mm",
                 fontsize=10)
    return finish(fig, owned)


def wheelset_sections_figure(geometry, ys, yaw=0.0, *, title=None):
    """Fig. 4 at several lateral shifts ``ys`` [m] (one :func:`wheelset_figure` per row, yaw [rad])."""
    ys = [float(v) for v in np.atleast_1d(ys)]
    if not ys:
        raise ParameterError("wheelset_sections_figure needs at least one lateral shift")
    fig = new_figure((11, 3.3 * len(ys) + 0.5))
    axs = fig.subplots(len(ys), 1, squeeze=False)[:, 0]
    for k, (ax, yv) in enumerate(zip(axs, ys)):
        wheelset_figure(geometry, yv, yaw, ax=ax)
        if k:  # one legend, in the first row
            ax.get_legend().remove()
    return finish(fig, suptitle=title)


def _check_geometry(geometry):
    if not hasattr(geometry, "tables") or not hasattr(geometry, "solve"):
        raise ParameterError(f"expected a railwear.geometry.WheelRailGeometry, got {type(geometry).__name__}")

"""numpy reference of the contact-geometry kernels (``kernels/geometry.py``).

The same computation as the Warp kernels, vectorised over positions and
wheel stations, in the same floating-point operations: the tests check the
kernels against it and the benchmark uses it as the baseline. Every function
reads the prepared profile tables (:class:`~railwear.geometry.types.ProfileTables`)
and never the engine; ``WheelRailGeometry(..., backend="numpy")`` calls
:func:`solve_raw` and :func:`gap_grid`. The method: ``docs/theory/geometry.md``.

Wheel index ``w`` (0 left, 1 right) is the second axis of every per-wheel
array; the left wheel is evaluated as a right wheel of the mirrored position
(``sgn = -1, +1``) on the left side's tables, as in the kernels. The batched
steps take ``tabs``: one :class:`ProfileTables` for both sides or a (left, right)
pair; they work side by side, the per-side arrays padded to the longer grid.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConvergenceError
from .types import _BIG, _CAND, _MAX_IT, _PHI_MAX, _SLOT_FIELDS, _TOL_GRID, ProfileTables

__all__ = ["side_tables", "rail_eval", "station_gap", "hermite_uniform", "dgap_dphi", "wheel_point", "sides", "gap_grid",
           "grid_min", "dgap_ds", "refine", "find_minima", "assemble", "solve_raw"]


# ---------------------------------------------------------------------------
# pointwise functions (mirrors of the kernels' @wp.func)
# ---------------------------------------------------------------------------


def rail_eval(Y, y0, hr, rz, rm, second=False):
    """Inclined-rail height z [m] (track z, down), slope m [-] and (``second``) m' [1/m] at lateral
    positions ``Y`` [m] from the cubic Hermite table (nodes ``y0 + k hr``, heights ``rz``, slopes
    ``rm``); outside the table z = 1e3 m, m = 0. Returns (z, m, inside) or (z, m, m', inside)."""
    n = rz.size
    u = (Y - y0) / hr
    inside = (u >= 0.0) & (u <= n - 1)
    k = np.clip(np.floor(u), 0, n - 2).astype(np.int64)
    t = u - k
    t2 = t * t
    z0, z1 = rz[k], rz[k + 1]
    m0, m1 = rm[k] * hr, rm[k + 1] * hr
    h00 = (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t)
    h10 = t * (1.0 - t) * (1.0 - t)
    h01 = t2 * (3.0 - 2.0 * t)
    h11 = t2 * (t - 1.0)
    z = h00 * z0 + h10 * m0 + h01 * z1 + h11 * m1
    d00 = 6.0 * (t2 - t)
    d10 = 3.0 * t2 - 4.0 * t + 1.0
    d11 = 3.0 * t2 - 2.0 * t
    m = (d00 * (z0 - z1) + d10 * m0 + d11 * m1) / hr
    z = np.where(inside, z, _BIG)
    m = np.where(inside, m, 0.0)
    if not second:
        return z, m, inside
    m2 = ((12.0 * t - 6.0) * (z0 - z1) + (6.0 * t - 4.0) * m0 + (6.0 * t - 2.0) * m1) / (hr * hr)
    return z, m, np.where(inside, m2, 0.0), inside


def station_gap(ty, sps, cps, sph, cph, eta, dr, r0, rail):
    """Mirror of ``station_gap``: the vertical gap [m] of the closest point of each wheel-station circle.

    ``ty`` [m], sin/cos of yaw (``sps``, ``cps``) and roll (``sph``, ``cph``), station body
    coordinate ``eta`` [m] and radius increase ``dr`` [m] broadcast together; ``rail`` is
    ``ProfileTables.rail``. The Newton iteration on dg/dtheta = 0 runs on the still-active
    entries only, so its cost follows the kernel's. Returns (gap, sin(theta), Y, m, inside).
    """
    y0, hr, rz, rm = rail
    shape = np.broadcast_shapes(np.shape(ty), np.shape(sps), np.shape(eta), np.shape(dr))
    ty, sps, cps, sph, cph, eta, dr = (np.broadcast_to(q, shape).ravel() for q in (ty, sps, cps, sph, cph, eta, dr))
    R = r0 + dr
    st = np.zeros(ty.size)
    ct = np.ones(ty.size)
    idx = np.arange(ty.size)
    for _ in range(16):
        Ri, s_, c_ = R[idx], st[idx], ct[idx]
        ps, pc, hs, hc = sps[idx], cps[idx], sph[idx], cph[idx]
        Y = ty[idx] + Ri * s_ * ps + (eta[idx] * hc - Ri * c_ * hs) * pc
        _, m, m2, _ = rail_eval(Y, y0, hr, rz, rm, second=True)
        d1Y = Ri * (c_ * ps + s_ * hs * pc)
        d2Y = Ri * (c_ * hs * pc - s_ * ps)
        g1 = m * d1Y + Ri * s_ * hc
        g2 = m2 * d1Y * d1Y + m * d2Y + Ri * c_ * hc
        pos = g2 > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            dn = -g1 / np.where(pos, g2, 1.0)
        if not pos.all():
            b = np.maximum(m * hs * pc + hc, 1e-3)
            dn = np.where(pos, dn, np.arctan2(-m * ps, b) - np.arctan2(s_, c_))
        dth = np.clip(dn, -0.05, 0.05)
        go = np.abs(dth) >= 1e-14
        if not go.any():
            break
        idx, dth, s_, c_ = idx[go], dth[go], s_[go], c_[go]
        sd, cd = np.sin(dth), np.cos(dth)
        st[idx] = s_ * cd + c_ * sd
        ct[idx] = c_ * cd - s_ * sd
    Y = ty + R * st * sps + (eta * cph - R * ct * sph) * cps
    zr, m, inside = rail_eval(Y, y0, hr, rz, rm)
    omc = st * st / (1.0 + ct) + ct * (1.0 - cph)
    zw = eta * sph + dr * ct * cph - r0 * omc
    return tuple(q.reshape(shape) for q in (zr - zw, st, Y, m, inside))


def hermite_uniform(x, x0, h, f, df):
    """Cubic Hermite interpolation of nodal values f and derivatives df on the uniform grid x0 + k h."""
    n = f.size
    u = np.clip((x - x0) / h, 0.0, n - 1)
    k = np.clip(np.floor(u), 0, n - 2).astype(np.int64)
    t = u - k
    t2 = t * t
    h00 = (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t)
    h10 = t * (1.0 - t) * (1.0 - t)
    h11 = t2 * (t - 1.0)
    return h00 * f[k] + (1.0 - h00) * f[k + 1] + h * (h10 * df[k] + h11 * df[k + 1])


def dgap_dphi(sps, cps, sph, cph, eta, R, st, m):
    """Mirror of ``dgap_dphi``: derivative [m/rad] of a station's gap with respect to the roll
    (envelope theorem: at the closest point, theta fixed)."""
    ct = np.sqrt(np.maximum(1.0 - st * st, 0.0))
    dY = (-eta * sph - R * ct * cph) * cps
    dZ = eta * cph - R * ct * sph
    return m * dY - dZ


def wheel_point(s, h, wy, wz, wty, wtz):
    """Mirror of ``wheel_point``: the wheel profile point (y, z) [m] and its derivatives (dy/ds,
    dz/ds) at arc length ``s`` [m], cubic Hermite on the grid of step ``h``."""
    ns = wy.size
    u = s / h
    j = np.clip(np.floor(u), 0, ns - 2).astype(np.int64)
    t = u - j
    t2 = t * t
    h00 = (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t)
    h10 = t * (1.0 - t) * (1.0 - t) * h
    h11 = t2 * (t - 1.0) * h
    d00 = 6.0 * (t2 - t) / h
    d10 = 3.0 * t2 - 4.0 * t + 1.0
    d11 = 3.0 * t2 - 2.0 * t
    y = h00 * wy[j] + h10 * wty[j] + (1.0 - h00) * wy[j + 1] + h11 * wty[j + 1]
    z = h00 * wz[j] + h10 * wtz[j] + (1.0 - h00) * wz[j + 1] + h11 * wtz[j + 1]
    dy = d00 * (wy[j] - wy[j + 1]) + d10 * wty[j] + d11 * wty[j + 1]
    dz = d00 * (wz[j] - wz[j + 1]) + d10 * wtz[j] + d11 * wtz[j + 1]
    return y, z, dy, dz


# ---------------------------------------------------------------------------
# batched steps (mirrors of the kernels)
# ---------------------------------------------------------------------------


def sides(ty, psi, phi):
    """Right-wheel-frame pose of both wheels of (n,) positions: (ty, sin psi, cos psi, sin phi,
    cos phi), each (n, 2) (the left wheel mirrored)."""
    sgn = np.array([-1.0, 1.0])
    t = ty[:, None] * sgn
    ps = psi[:, None] * sgn
    ph = phi[:, None] * sgn
    return t, np.sin(ps), np.cos(ps), np.sin(ph), np.cos(ph)


def side_tables(tabs) -> tuple:
    """(left, right) tables from one ProfileTables (both sides) or a pair."""
    return (tabs, tabs) if isinstance(tabs, ProfileTables) else tuple(tabs)


def _ns(tabs):
    return max(t.n_stations for t in tabs)


def gap_grid(tabs, ty, psi, phi, full=False, block=2_000_000):
    """Mirror of ``gap_grid``: gaps (n, 2, ns) [m] of every wheel station at (n,) positions
    (ty [m], psi, phi [rad]), in blocks of about ``block`` stations; with ``full`` also the
    lateral track position Y [m] and sin(theta) of each closest point (else None). A side's
    stations beyond its own grid hold 1e3 m (and 0)."""
    tabs = side_tables(tabs)
    n = ty.size
    ns = _ns(tabs)
    rows = max(1, block // (2 * ns))
    gap = np.full((n, 2, ns), _BIG)
    yc = np.zeros((n, 2, ns)) if full else None
    sc = np.zeros((n, 2, ns)) if full else None
    for a in range(0, n, rows):
        b = min(n, a + rows)
        pose = sides(ty[a:b], psi[a:b], phi[a:b])
        for w, tab in enumerate(tabs):
            t, sps, cps, sph, cph = (q[:, w, None] for q in pose)
            g, st, Y, m, inside = station_gap(t, sps, cps, sph, cph, tab.w_eta, tab.w_z, tab.r0, tab.rail)
            k = tab.n_stations
            gap[a:b, w, :k] = g
            if full:
                yc[a:b, w, :k] = Y
                sc[a:b, w, :k] = st
    return gap, yc, sc


def grid_min(tabs, ty, psi, phi):
    """Mirror of ``chunk_min``: smallest grid gap (n, 2) [m] of each wheel, its station (n, 2)
    and the roll derivative of that gap (n, 2) [m/rad] (signed for the wheel)."""
    tabs = side_tables(tabs)
    gap, _, _ = gap_grid(tabs, ty, psi, phi)
    arg = np.argmin(gap, axis=-1)
    gmin = np.take_along_axis(gap, arg[..., None], -1)[..., 0]
    pose = sides(ty, psi, phi)
    dg = np.empty(gmin.shape)
    for w, tab in enumerate(tabs):
        t, sps, cps, sph, cph = (q[:, w] for q in pose)
        eta, dr = tab.w_eta[arg[:, w]], tab.w_z[arg[:, w]]
        g, st, Y, m, _ = station_gap(t, sps, cps, sph, cph, eta, dr, tab.r0, tab.rail)
        dg[:, w] = (2 * w - 1.0) * dgap_dphi(sps, cps, sph, cph, eta, tab.r0 + dr, st, m)
    return gmin, arg, dg


def dgap_ds(tab: ProfileTables, s, t, sps, cps, sph, cph):
    """Mirror of ``dgap_ds``: derivative of the gap [m/m] along the wheel profile at arc length s [m]."""
    y, z, dy, dz = wheel_point(s, tab.h, tab.w_y, tab.w_z, tab.w_ty, tab.w_tz)
    g, st, Y, m, inside = station_gap(t, sps, cps, sph, cph, tab.e_tape + y, z, tab.r0, tab.rail)
    ct = np.sqrt(np.maximum(1.0 - st * st, 0.0))
    dYs = dz * st * sps + (dy * cph - dz * ct * sph) * cps
    dZs = dy * sph + dz * ct * cph
    return m * dYs - dZs


def refine(tabs, ty, psi, phi, idx):
    """Mirror of ``refine``: sub-grid contact points by regula falsi on d(gap)/ds = 0.

    ``idx`` (n, 2, k) station indices (-1 empty) -> out (n, 2, k, 9) holding gap, s, y, z,
    sin(theta), Y, rail slope, d(gap)/d(roll) and inside (1.0/0.0), zeros for empty entries.
    """
    tabs = side_tables(tabs)
    pose = sides(ty, psi, phi)
    out = np.zeros(idx.shape + (9,))
    for w, tab in enumerate(tabs):
        out[:, w] = _refine_side(tab, w, [q[:, w, None] for q in pose], idx[:, w])
    return out


def _refine_side(tab: ProfileTables, w, pose, idx):
    """``refine`` of the wheel w of every case: idx (n, k) -> (n, k, 9)."""
    shape = idx.shape
    t, sps, cps, sph, cph = (np.broadcast_to(q, shape) for q in pose)
    ok = idx >= 0
    ns = tab.n_stations
    h = tab.h
    smax = h * (ns - 1)
    si = h * np.maximum(idx, 0)
    a = np.maximum(si - h, 0.0)
    b = np.minimum(si + h, smax)
    args = (t, sps, cps, sph, cph)
    fa = dgap_ds(tab, a, *args)
    fb = dgap_ds(tab, b, *args)
    s = si.copy()
    act = ok & (fa < 0) & (fb > 0)
    side = np.zeros(shape, dtype=np.int64)
    for _ in range(60):
        if not act.any():
            break
        sn = np.where(act, (a * fb - b * fa) / np.where(act, fb - fa, 1.0), s)
        fs = dgap_ds(tab, sn, *args)
        s = np.where(act, sn, s)
        stop = act & ((fs == 0) | (b - a < 1e-14))
        go = act & ~stop
        neg = go & (fs < 0)
        pos = go & ~(fs < 0)
        fb = np.where(neg & (side == -1), fb * 0.5, fb)
        fa = np.where(pos & (side == 1), fa * 0.5, fa)
        a = np.where(neg, s, a)
        fa = np.where(neg, fs, fa)
        b = np.where(pos, s, b)
        fb = np.where(pos, fs, fb)
        side = np.where(neg, -1, np.where(pos, 1, side))
        act = go
    y, z, dy, dz = wheel_point(s, h, tab.w_y, tab.w_z, tab.w_ty, tab.w_tz)
    r0 = tab.r0
    g, st, Y, m, inside = station_gap(t, sps, cps, sph, cph, tab.e_tape + y, z, r0, tab.rail)
    d = (2 * w - 1.0) * dgap_dphi(sps, cps, sph, cph, tab.e_tape + y, r0 + z, st, m)
    out = np.stack([g, s, y, z, st, Y, m, d, inside.astype(np.float64)], axis=-1)
    return np.where(ok[..., None], out, 0.0)


def find_minima(tabs, gap):
    """Mirror of ``find_minima``: gap (n, 2, ns) -> candidate stations (n, 2, 8), -1 empty.

    Local minima of the grid gaps (over each side's own grid) within ``cand_threshold`` of
    the smallest; neighbours separated by a rise below ``prominence`` count as one; the
    lowest first.
    """
    tabs = side_tables(tabs)
    cand = np.full(gap.shape[:2] + (_CAND,), -1, dtype=np.int64)
    for w, tab in enumerate(tabs):
        cand[:, w] = _minima_rows(tab, gap[:, w, :tab.n_stations])
    return cand


def _minima_rows(tab: ProfileTables, G):
    """``find_minima`` of the rows of G (m, ns) -> (m, 8)."""
    ns = G.shape[-1]
    gmin = G.min(axis=1)
    loc = np.zeros(G.shape, dtype=bool)
    mid = G[:, 1:-1]
    loc[:, 1:-1] = (mid <= G[:, :-2]) & (mid < G[:, 2:]) & (mid <= (gmin + tab.cand_threshold)[:, None])
    r, c = np.nonzero(loc)
    cand = np.full((G.shape[0], _CAND), -1, dtype=np.int64)
    if r.size:
        flat = r * ns + c
        gv = G.ravel()[flat]
        drop = np.zeros(r.size, dtype=bool)
        if r.size > 1:
            seg = np.maximum.reduceat(G.ravel(), flat)
            M = np.maximum(seg[:-1], gv[1:])
            same = r[1:] == r[:-1]
            shallow = same & (M - np.maximum(gv[:-1], gv[1:]) < tab.prominence)
            drop[:-1] |= shallow & (gv[1:] < gv[:-1])
            drop[1:] |= shallow & (gv[:-1] <= gv[1:])
        keep = ~drop
        r, c, gv = r[keep], c[keep], gv[keep]
        order = np.lexsort((gv, r))
        r, c = r[order], c[order]
        start = np.searchsorted(r, r, side="left")
        rank = np.arange(r.size) - start
        sel = rank < _CAND
        cand[r[sel], rank[sel]] = c[sel]
    return cand


def assemble(tabs, cand, out):
    """Mirror of ``assemble``: sort the refined candidates, keep ``max_contacts`` slots and
    evaluate the output fields. Returns dict(chk (n, 2, 3) = (candidates, candidates off the
    rail, smallest gap), fields {name: (n, 2, K)}, valid (n, 2, K))."""
    tabs = side_tables(tabs)
    parts = [_assemble_side(tab, w, cand[:, w], out[:, w]) for w, tab in enumerate(tabs)]
    return dict(chk=np.stack([p["chk"] for p in parts], axis=1),
                fields={name: np.stack([p["fields"][name] for p in parts], axis=1) for name in _SLOT_FIELDS},
                valid=np.stack([p["valid"] for p in parts], axis=1))


def _assemble_side(tab: ProfileTables, w, cand, out):
    """``assemble`` of the wheel w of every case: cand (n, 8), out (n, 8, 9)."""
    K = tab.max_contacts
    valid_c = cand >= 0
    nc = valid_c.sum(axis=-1)
    nbad = (valid_c & (out[..., 8] < 0.5)).sum(axis=-1)
    g_all = np.where(valid_c, out[..., 0], np.inf)
    gbest = np.where(nc > 0, g_all.min(axis=-1), 1e300)
    order = np.argsort(g_all, axis=-1, kind="stable")[..., :K]
    o = np.take_along_axis(out, order[..., None], axis=1)
    vc = np.take_along_axis(valid_c, order, axis=1)
    gap = o[..., 0] - gbest[..., None]
    valid = vc & (gap <= tab.separation + 1e-15)
    s_w = o[..., 1]
    radius = tab.r0 + o[..., 3]
    st, Y, m = o[..., 4], o[..., 5], o[..., 6]
    angle = np.arctan(-m)
    y0, hr = tab.r_y0, tab.r_hr
    z_track, _, _ = rail_eval(Y, *tab.rail)
    f = dict(gap=gap, y_wheel=o[..., 2], s_wheel=s_w,
             y_rail=hermite_uniform(Y, y0, hr, tab.r_yprof, tab.r_dydY),
             s_rail=hermite_uniform(Y, y0, hr, tab.r_s, tab.r_dsdY),
             x_contact=radius * st, radius=radius, angle=angle,
             curv_wheel_lat=np.interp(s_w, tab.w_s, tab.w_curv), curv_wheel_roll=np.cos(angle) / radius,
             curv_rail_lat=np.interp(Y, tab.r_Y, tab.r_curv), y_track=(2 * w - 1.0) * Y, z_track=z_track)
    fields = {name: np.where(valid, f[name], 0.0) for name in _SLOT_FIELDS}
    return dict(chk=np.stack([nc, nbad, gbest], axis=-1).astype(np.float64), fields=fields, valid=valid)


def solve_raw(tab, ty, psi, roll):
    """The whole solve at (n,) positions (ty [m], psi [rad]); ``roll`` solves the roll.

    Returns dict(phi (n,) [rad], fres (n,) [m] (gap difference of the two wheels), chk, fields,
    valid) as :func:`assemble`. Raises ConvergenceError when the roll iteration does not converge.
    """
    n = ty.size
    phi = np.zeros(n)
    lo = np.full(n, -_PHI_MAX)
    hi = np.full(n, _PHI_MAX)
    done = np.zeros(n, dtype=bool)
    for _ in range(_MAX_IT):
        gmin, arg, dg = grid_min(tab, ty, psi, phi)
        F = gmin[:, 1] - gmin[:, 0]
        dF = dg[:, 1] - dg[:, 0]
        fres = F
        if not roll:
            break
        newly = ~done & ((np.abs(F) <= _TOL_GRID) | (hi - lo < 1e-15))
        done |= newly
        act = ~done
        if not act.any():
            break
        lo = np.where(act & (F > 0), phi, lo)
        hi = np.where(act & ~(F > 0), phi, hi)
        nxt = 0.5 * (lo + hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            cand = phi - F / dF
        okn = (dF < 0) & (cand > lo) & (cand < hi)
        phi = np.where(act, np.where(okn, cand, nxt), phi)
    else:
        raise ConvergenceError(f"roll iteration did not converge in {_MAX_IT} steps")
    if roll:
        for _ in range(3):
            o = refine(tab, ty, psi, phi, arg[..., None])[:, :, 0, :]
            F = o[:, 1, 0] - o[:, 0, 0]
            dF = o[:, 1, 7] - o[:, 0, 7]
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.clip(-F / dF, -1e-4, 1e-4)
            phi = np.where(dF < 0, phi + step, phi)
    gap, _, _ = gap_grid(tab, ty, psi, phi)
    cand = find_minima(tab, gap)
    out = refine(tab, ty, psi, phi, cand)
    return dict(phi=phi, fres=fres, **assemble(tab, cand, out))

"""The wheelset's contact-geometry table: a (y, yaw) grid of contact fields with
cheap bilinear interpolation, and its lateral grid refined around the centred position.

The table is sampled once per :class:`railwear.wheelset.WheelsetModel` from a
:class:`railwear.geometry.WheelRailGeometry` (or a ``GeometryTable``, or any
object with ``interpolate(y, yaw) -> ContactGeometry``); the right-hand side of
the equations of motion reads it at every evaluation. Lengths in m, angles in
rad, curvatures in 1/m.
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from ..contact import hertz, kalker_coefficients
from ..errors import GeometryError, ParameterError
from .params import WheelsetParams

_SLOT_FIELDS = ("gap", "radius", "angle", "y_wheel", "s_wheel", "x_contact",
                "curv_wheel_lat", "curv_wheel_roll", "curv_rail_lat", "s_rail")


def _hertz_unit(A, B, E, nu):
    """Hertz semi-axes and approach at unit load: (a1, b1, approach1) [m/N^(1/3), m/N^(2/3)].

    Uses :func:`railwear.contact.hertz` (vectorised)."""
    h = hertz(A, B, np.ones_like(A), E=E, nu=nu)
    return np.asarray(h.a, float), np.asarray(h.b, float), np.asarray(h.approach, float)


class _Table:
    """(y, yaw) grid of contact-geometry fields with cheap bilinear interpolation.

    Uniform in yaw; increasing, possibly non-uniform in y (the fine core
    around the centred position, :func:`_lateral_grid`).

    The interpolation is exactly odd under the mirror when the grid is
    symmetric (``y[-1 - i] == -y[i]``, an odd number of yaw nodes centred on
    0, as :func:`_lateral_grid` and :func:`symmetric_grid` make them): the
    weights of a cell are computed from both of its nodes, ``(y1 - y) / dy``
    and ``(y - y0) / dy`` (never ``1 - w``), so a mirrored point gets the
    mirrored weights bit for bit, and the four corners are summed as the two
    pairs of opposite corners, ``(w00 f00 + w11 f11) + (w01 f01 + w10 f10)``,
    which the mirror swaps within each pair (exact: addition commutes). A
    left curve is then the mirror image of a right one bit for bit.

    Slots are re-ordered per wheel by decreasing wheel arc length (tread first,
    flange after), so that a slot keeps one physical contact from one grid node
    to the next.  An invalid corner contributes no weight; the gap of a
    partially valid contact is raised toward ``gap_big`` in proportion to the
    missing weight, so that a contact appearing between grid nodes takes load
    continuously.
    """

    def __init__(self, y, yaw, cg, params: WheelsetParams):
        y = np.asarray(y, float)
        yaw = np.asarray(yaw, float)
        ny, npsi = y.size, yaw.size
        if ny < 3 or npsi < 2:
            raise ParameterError("the geometry table needs at least 3 lateral and 2 yaw positions")
        if not np.all(np.diff(y) > 0):
            raise GeometryError("the geometry table's lateral positions must be strictly increasing")
        if not np.allclose(np.diff(yaw), yaw[1] - yaw[0]):
            raise GeometryError("the geometry table grid must be uniform in yaw")
        self.y = y
        self.yaw = yaw
        # y may be non-uniform (a fine core around y = 0, WheelsetModel): cells
        # are found by bisection (interp1) / searchsorted (interpolate)
        self.ylist = y.tolist()
        self.dylist = np.diff(y).tolist()
        self.y0, self.dy = y[0], float(np.min(np.diff(y)))
        self.p0, self.dp = yaw[0], yaw[1] - yaw[0]
        self.pc = 0.5 * (yaw[0] + yaw[-1])             # centre of the yaw grid (0 for a symmetric one)
        valid = np.asarray(cg.valid, bool).reshape(ny, npsi, 2, -1)
        K = valid.shape[-1]
        self.K = K
        slot = {f: np.where(valid, np.asarray(getattr(cg, f), float).reshape(ny, npsi, 2, K), 0.0)
                for f in _SLOT_FIELDS}
        # order slots: valid first, then by decreasing s_wheel (tread before flange)
        key = np.where(valid, -slot["s_wheel"], np.inf)
        order = np.argsort(key, axis=-1, kind="stable")
        valid = np.take_along_axis(valid, order, axis=-1)
        for f in _SLOT_FIELDS:
            slot[f] = np.take_along_axis(slot[f], order, axis=-1)
        if not np.all(valid[..., 0]):
            bad = np.argwhere(~valid[..., 0])[0]
            raise GeometryError(
                f"no contact on wheel {bad[2]} at y = {y[bad[0]]:.4g} m, yaw = {yaw[bad[1]]:.4g} rad "
                "in the geometry table; reduce y_max / yaw_max")
        # Hertz at unit load from the curvatures (A along rolling, B lateral)
        A = 0.5 * slot["curv_wheel_roll"]
        B = 0.5 * (slot["curv_wheel_lat"] + slot["curv_rail_lat"])
        A = np.where(valid, np.maximum(A, 1e-3), 1.0)
        # conformal (non-positive curvature sum) contacts lie outside Hertz's
        # assumptions: B is bounded below by A/10 (a/b <= ~4.6)
        B = np.where(valid, np.maximum(B, 0.1 * A), 1.0)
        a1, b1, d1 = _hertz_unit(A.ravel(), B.ravel(), params.E, params.nu)
        shape = A.shape
        a1, b1, d1 = a1.reshape(shape), b1.reshape(shape), d1.reshape(shape)
        kh = np.where(valid, d1 ** -1.5, 0.0)
        # Kalker's coefficients depend on a/b only (not on N): tabulated on a
        # fine log(a/b) grid (railwear.contact.kalker), interpolated at the
        # interpolated a/b in the RHS
        self.kc_log = np.linspace(np.log(1e-3), np.log(1e3), 4001)
        self.kc = np.array(kalker_coefficients(np.exp(self.kc_log), params.nu), float)
        self.kc_l0 = float(self.kc_log[0])
        self.kc_dl = float(self.kc_log[1] - self.kc_log[0])
        self.kc_list = [row.tolist() for row in self.kc]
        self.roll = np.asarray(cg.roll, float).reshape(ny, npsi)
        self.dz = np.asarray(cg.dz, float).reshape(ny, npsi)
        roll_y = _gradient_y(self.roll, y)             # second order on the non-uniform grid
        roll_p = np.gradient(self.roll, self.dp, axis=1)
        maxgap = float(slot["gap"][valid].max()) if np.any(valid) else 0.0
        self.gap_big = max(2.0 * maxgap, 1e-4)
        # pack: wheelset fields (ny, npsi, 4); slot fields (ny, npsi, F, 2, K)
        self.ws = np.stack([self.roll, self.dz, roll_y, roll_p], axis=-1)
        self.slot_names = _SLOT_FIELDS + ("a1", "b1", "kh")
        self.sl = np.stack([slot[f] for f in _SLOT_FIELDS] + [a1, b1, kh], axis=2)
        self.valid = valid.astype(float)
        F = self.sl.shape[2]
        self.flat = np.ascontiguousarray(self.sl.reshape(ny, npsi, F, 2 * K))
        self.vflat = np.ascontiguousarray(self.valid.reshape(ny, npsi, 2 * K))
        self.idx = {name: k for k, name in enumerate(self.slot_names)}

    def interp1(self, y, psi):
        """Scalar fast path: (wheelset fields (4,), slot fields (F, 2K), weight sums (2K,))."""
        ny, npsi = self.y.size, self.yaw.size
        yl = self.ylist
        yc = min(max(y, yl[0]), yl[-1])
        i = min(max(bisect_right(yl, yc) - 1, 0), ny - 2)
        ulo, uhi = (yl[i + 1] - yc) / self.dylist[i], (yc - yl[i]) / self.dylist[i]
        j, vlo, vhi = _yaw_cell(min(max(psi, self.yaw[0]), self.yaw[-1]), self.pc, self.dp, npsi)
        w00, w01, w10, w11 = ulo * vlo, ulo * vhi, uhi * vlo, uhi * vhi
        W = self.ws
        ws = (w00 * W[i, j] + w11 * W[i + 1, j + 1]) + (w01 * W[i, j + 1] + w10 * W[i + 1, j])
        vb = self.vflat
        v00, v01, v10, v11 = w00 * vb[i, j], w01 * vb[i, j + 1], w10 * vb[i + 1, j], w11 * vb[i + 1, j + 1]
        wsum = (v00 + v11) + (v01 + v10)
        S = self.flat
        sl = (v00 * S[i, j] + v11 * S[i + 1, j + 1]) + (v01 * S[i, j + 1] + v10 * S[i + 1, j])
        sl /= np.where(wsum > 0, wsum, 1.0)
        return ws, sl, wsum

    def contains(self, y, psi) -> bool:
        return (self.y[0] <= y <= self.y[-1]) and (self.yaw[0] <= psi <= self.yaw[-1])

    def interpolate(self, y, psi):
        """Fields at arrays y, psi (n,): dict of wheelset (n,) and slot (n, 2, K) arrays."""
        y = np.atleast_1d(np.asarray(y, float))
        psi = np.atleast_1d(np.asarray(psi, float))
        ny, npsi = self.y.size, self.yaw.size
        yc = np.clip(y, self.y[0], self.y[-1])
        i = np.clip(np.searchsorted(self.y, yc, side="right") - 1, 0, ny - 2)
        dy = self.y[i + 1] - self.y[i]
        ulo, uhi = (self.y[i + 1] - yc) / dy, (yc - self.y[i]) / dy
        j, vlo, vhi = _yaw_cell(np.clip(psi, self.yaw[0], self.yaw[-1]), self.pc, self.dp, npsi)
        # corners in the order (00, 11, 01, 10): two pairs of opposite corners (class docstring)
        w = np.stack([ulo * vlo, uhi * vhi, ulo * vhi, uhi * vlo], axis=1)  # (n,4)
        ii = np.stack([i, i + 1, i, i + 1], axis=1)
        jj = np.stack([j, j + 1, j + 1, j], axis=1)

        def pairs(a):  # (a0 + a1) + (a2 + a3) along axis 1
            return (a[:, 0] + a[:, 1]) + (a[:, 2] + a[:, 3])

        ws = pairs(w[:, :, None] * self.ws[ii, jj])
        val = self.valid[ii, jj]                       # (n,4,2,K)
        wv = w[:, :, None, None] * val                  # (n,4,2,K)
        wsum = pairs(wv)                                # (n,2,K)
        sl = pairs(wv[:, :, None] * self.sl[ii, jj])
        safe = np.where(wsum > 0, wsum, 1.0)
        sl = sl / safe[:, None]
        out = {"roll": ws[:, 0], "dz": ws[:, 1], "roll_y": ws[:, 2], "roll_psi": ws[:, 3]}
        for k, name in enumerate(self.slot_names):
            out[name] = sl[:, k]
        out["valid"] = wsum > 1e-12
        out["gap"] = out["gap"] + (1.0 - wsum) * self.gap_big
        return out


#: Most nodes n_y x n_yaw of a contact table (the geometry kernel takes about 3 ms a
#: node on one CPU core at the 0.1 mm grid: about a minute per table at the limit).
MAX_TABLE_NODES = 20_000

# Fine core of the lateral grid around the centred position.  On S1002/UIC60
# 1:40 (standard set-up) the centred wheel touches at two points (tread,
# y_wheel = +3.3 mm, 70 % of the load; flange root side, y_wheel = -7.7 mm,
# 8 um gap, 30 %); the load-weighted geometry is smooth only for |y| < ~0.10 mm:
# there the second contact of the unloading wheel vanishes (its gap minimum
# ceases to exist, 18 kN shift to the tread), at 0.22 mm the other wheel's
# primary contact jumps to the flange root, at 0.37 mm its tread contact
# vanishes.  The linearisation at y = 0 (eigenvalues, linear critical speed)
# sees the secants of the two table cells at y = 0: a cell that straddles such
# an event turns them into a jump secant (a 0.3 mm table gave 67 m/s instead of
# 133 m/s).  The core resolves these events at 25 um, i.e. a centred secant
# four times inside the smooth range (measured: the Hopf point changes by
# < 0.1 % between 25 and 50 um).

_Y_CORE = 5e-4
_DY_CORE = 2.5e-5


def symmetric_grid(x_max, n):
    """``n`` uniform points over [-x_max, x_max], exactly symmetric: ``x[-1 - i] == -x[i]`` bit for
    bit (the positive half is ``np.linspace``'s, the negative half its negation; 0 a node when n
    is odd). A mirrored point then finds the mirrored cell and weights (:class:`_Table`)."""
    x = np.linspace(-x_max, x_max, int(n))
    half = x[int(n) // 2:]
    if int(n) % 2:
        half[0] = 0.0
    return np.concatenate([-half[::-1][: int(n) // 2], half])


def _gradient_y(f, y):
    """df/dy along axis 0 on the increasing grid y: second-order central differences
    (``np.gradient``'s non-uniform formula), first order at the ends, with the two neighbours
    summed first so that the result is exactly even (odd) for an odd (even) f on a
    symmetric grid."""
    f = np.asarray(f, float)
    out = np.empty_like(f)
    dx1 = (y[1:-1] - y[:-2])[:, None]
    dx2 = (y[2:] - y[1:-1])[:, None]
    a = -dx2 / (dx1 * (dx1 + dx2))
    b = (dx2 - dx1) / (dx1 * dx2)
    c = dx1 / (dx2 * (dx1 + dx2))
    out[1:-1] = (a * f[:-2] + c * f[2:]) + b * f[1:-1]
    out[0] = (f[1] - f[0]) / (y[1] - y[0])
    out[-1] = (f[-1] - f[-2]) / (y[-1] - y[-2])
    return out


def _yaw_cell(psi, pc, dp, npsi):
    """Cell j and weights (1 - t, t) of yaw ``psi`` (scalar or array, inside the grid) on the
    uniform yaw grid of ``npsi`` nodes, spacing ``dp``, centred on ``pc``. With an odd ``npsi``
    the centred coordinate u = (psi - pc) / dp is odd in psi, j = floor(u) + (npsi - 1) / 2
    and the weights ((f + 1) - u, u - f), f = j - (npsi - 1) / 2, swap exactly under psi -> -psi."""
    u = (psi - pc) / dp
    if npsi % 2:
        hm = (npsi - 1) // 2
        fl = np.clip(np.floor(u), -hm, hm - 1)
        j = (fl + hm).astype(np.intp) if np.ndim(fl) else int(fl) + hm
        return j, (fl + 1.0) - u, u - fl
    v = u + 0.5 * (npsi - 1)
    j = np.minimum(np.floor(v), npsi - 2)
    j = j.astype(np.intp) if np.ndim(j) else int(j)
    t = v - j
    return j, 1.0 - t, t


def _lateral_grid(y_max, n_y, y_core=_Y_CORE, dy_core=_DY_CORE):
    """Lateral table positions [m]: ``n_y`` uniform points over [-y_max, y_max], refined to a
    spacing <= ``dy_core`` inside the innermost coarse nodes at or beyond ``|y| = y_core``
    (so the coarse and fine parts meet at coarse nodes; 0 is a node of the core). The grid is
    exactly symmetric (:func:`symmetric_grid`)."""
    y = symmetric_grid(y_max, int(n_y))
    if not dy_core or dy_core <= 0 or y_core <= 0 or (y[1] - y[0]) <= dy_core * (1 + 1e-9):
        return y
    outer = y[np.abs(y) >= y_core * (1 - 1e-9)]
    if outer.size < 2:
        return y
    Y = float(np.min(np.abs(outer)))
    n_half = int(math.ceil(Y / dy_core - 1e-9))
    core = symmetric_grid(Y, 2 * n_half + 1)
    tol = 1e-9 * Y
    return np.concatenate([outer[outer < -Y - tol], core, outer[outer > Y + tol]])


def _geometry_table(geometry, y_grid, yaw_grid):
    """(y, yaw, ContactGeometry) on the grid from a geometry, a table or any interpolate()-object.

    A :class:`railwear.geometry.WheelRailGeometry` computes the table on its own device."""
    Y, P = np.meshgrid(y_grid, yaw_grid, indexing="ij")
    if hasattr(geometry, "table") and callable(geometry.table):
        tab = geometry.table(y_grid, yaw_grid)
        return np.asarray(tab.y, float), np.asarray(tab.yaw, float), tab.result
    if hasattr(geometry, "interpolate") and callable(geometry.interpolate):
        if hasattr(geometry, "y") and hasattr(geometry, "yaw") and hasattr(geometry, "result"):
            return np.asarray(geometry.y, float), np.asarray(geometry.yaw, float), geometry.result
        return y_grid, yaw_grid, geometry.interpolate(Y.ravel(), P.ravel())
    if hasattr(geometry, "solve") and callable(geometry.solve):
        return y_grid, yaw_grid, geometry.solve(Y.ravel(), P.ravel())
    raise ParameterError(
        "geometry must be a WheelRailGeometry, a GeometryTable or an object with "
        f"interpolate(y, yaw) -> ContactGeometry; got {type(geometry).__name__}")

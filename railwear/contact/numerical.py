"""Non-Hertzian patches of two profiles: the undeformed gap around a contact point and the
numerical normal problem on it, batched.

* :func:`profile_gap` -- the lateral undeformed distance ``h(t)`` [m] between a wheel and
  a rail profile placed in contact at a pair of contact points (``s_wheel``, ``s_rail``)
  with a common tangent, ``t`` along that tangent;
* :func:`numerical_patches` -- for a batch of contacts, the patch grid over the region the
  bodies can touch, the gap ``h(x, t) = h(t) + A x^2`` on it and the discretised normal
  problem (:mod:`railwear.contact.exact.normal`, Polonsky-Keer CG, DC-FFT; on the host or,
  ``backend="device"``, gaps and solves on a Warp device) pressed by each
  contact's load: the pressure, contact area and approach of the actual (worn)
  profiles, with no Hertz assumption on the lateral shape (conformal and flat contacts,
  two contact points close together).

The tangency construction is the geometry stage's distance function near a contact point
written in the contact's own frame: at a contact point the vertical gap is stationary, so
the wheel and rail profiles touch there with a common tangent; placing them so fixes their
relative position and orientation (roll, vertical shift and rail inclination included),
and the normal distance between the two curves across the tangent is the lateral gap (the
distance function's vertical gap times the cosine of the contact angle, to second order in
the window's slope change; ``tests/test_numerical_normal.py`` checks the two against each
other). Yaw enters only through the contact point pair. Along the rolling direction the
gap is ``A x^2`` with ``A = cos(angle) / (2 r)`` (the wheel's rolling circle, a straight rail),
as in :func:`railwear.contact.gap_from_distance` and Hertz's A of the contact table.
Theory: ``docs/theory/exact.md`` ("Non-Hertzian patches of the wear loop").
"""

from __future__ import annotations

import warnings
import weakref

import numpy as np

from .._warp import get_device, warp
from ..errors import ContactError, ContactWarning, ParameterError
from .exact.normal import NormalSolution, normal_backend, normal_problem
from .hertz import hertz, hertz_curvatures
from .material import elastic_constants
from .patch import Patch

__all__ = ["profile_gap", "numerical_patches", "NumericalPatches"]

#: Arc-length spacing [m] of the tables of the profile curves (positions interpolated
#: linearly: an error of curvature x spacing^2 / 8, about 1e-9 m on a 10 mm radius).
_DS = 1e-5
#: Gap [m] where a profile ends within the window (no contact possible there).
_FAR = 1.0
#: Points of the polylines of the two curves in :func:`profile_gap` (odd: one at the contact point).
_N_CURVE = 801
#: Samples of the lateral search window of :func:`numerical_patches`.
_N_SEARCH = 601

_tables = weakref.WeakKeyDictionary()


def _curve_table(profile):
    """(s, y, z, dy, dz) of a profile on a uniform arc-length grid of about :data:`_DS`, dy and dz
    the differences to the next node (cached)."""
    tab = _tables.get(profile)
    if tab is None:
        L = float(profile.length)
        s = np.linspace(0.0, L, int(np.ceil(L / _DS)) + 1)
        y, z = (np.asarray(v, float) for v in profile.at_s(s))
        tab = (s, y, z, np.append(np.diff(y), 0.0), np.append(np.diff(z), 0.0))
        _tables[profile] = tab
    return tab


def _frame(profile, s0):
    """Point (n, 2) and unit tangent (n, 2) of ``profile`` at arc lengths ``s0`` (n,) [m] (exact)."""
    y, z, nrm, _ = profile.surface_at(s0)
    return np.stack([y, z], axis=-1), np.stack([nrm[..., 1], -nrm[..., 0]], axis=-1)


def _local(profile, s0, u):
    """Tangent and normal coordinates (t, n) (n, m) of the profile points at ``s0 + u`` in the
    frame of the point ``s0``: t along the tangent (increasing arc length), n along the
    outward normal (toward the other body; n <= 0 where the surface curves away from it).
    Points beyond the profile's ends are NaN. Positions interpolated linearly in the uniform
    table of :func:`_curve_table` (its node and weight computed, not searched)."""
    s_tab, y_tab, z_tab, dy_tab, dz_tab = _curve_table(profile)
    L = s_tab[-1]
    s = s0[:, None] + u
    off = (s < 0.0) | (s > L)
    f = np.clip(s, 0.0, L) * ((s_tab.size - 1) / L)
    i = np.minimum(f.astype(np.intp), s_tab.size - 2)
    w = f - i
    P0, T0 = _frame(profile, s0)
    dy = y_tab[i] + w * dy_tab[i] - P0[:, 0:1]
    dz = z_tab[i] + w * dz_tab[i] - P0[:, 1:2]
    ty, tz = T0[:, 0:1], T0[:, 1:2]
    t = dy * ty + dz * tz
    n = dz * ty - dy * tz                                   # outward normal (-tz, ty)
    t[off] = np.nan
    return t, n


def _graph(t, n):
    """Make each row's (t, n) a graph over t: the run of increasing t through the middle
    sample (u = 0). Returns (t, n, lo, hi) with t non-decreasing and lo, hi (n,) the ends
    of the run."""
    m = t.shape[1]
    c = m // 2
    inc = np.diff(t, axis=1) > 0
    inc &= np.isfinite(t[:, 1:]) & np.isfinite(t[:, :-1])
    k = np.arange(m - 1)
    # first break at or after the centre, last break before it
    br_hi = np.where(~inc & (k >= c), k, m - 1).min(axis=1)
    br_lo = np.where(~inc & (k < c), k + 1, 0).max(axis=1)
    rows = np.arange(t.shape[0])
    lo, hi = t[rows, br_lo], t[rows, br_hi]
    j = np.arange(m)[None, :]
    tt = np.clip(np.where(np.isfinite(t), t, 0.0), lo[:, None], hi[:, None])
    tt = np.where(j < br_lo[:, None], lo[:, None], np.where(j > br_hi[:, None], hi[:, None], tt))
    tt = np.maximum.accumulate(tt, axis=1)
    return tt, np.where(np.isfinite(n), n, 0.0), lo, hi


def _interp_rows(tq, t, n):
    """Row-wise linear interpolation of n(t) at tq (n, q): one np.interp over offset rows."""
    span = np.nanmax(np.abs(t)) + np.nanmax(np.abs(tq)) + 1.0
    off = (np.arange(t.shape[0]) * 4.0 * span)[:, None]
    return np.interp((tq + off).ravel(), (t + off).ravel(), n.ravel()).reshape(tq.shape)


def _arg(v, name, n=None):
    v = np.atleast_1d(np.asarray(v, dtype=np.float64)).ravel()
    if n is not None and v.size == 1 and n > 1:
        v = np.repeat(v, n)
    if (n is not None and v.size != n) or not np.all(np.isfinite(v)):
        raise ParameterError(f"{name} must be finite with one entry per contact ({n}), got shape {v.shape}")
    return v


def profile_gap(wheel, rail, s_wheel, s_rail, t, *, device=None, backend=None):
    """Lateral undeformed distance [m] between a wheel and a rail profile touching at a contact point.

    Parameters
    ----------
    wheel, rail : railwear.profiles.Profile
        The (worn) wheel profile and the rail profile, in their own frames.
    s_wheel, s_rail : float or (n,) [m]
        Arc lengths of the contact point on the wheel and on the rail profile
        (``ContactGeometry.s_wheel``, ``s_rail``).
    t : (m,) or (n, m) [m]
        Lateral coordinates along the common tangent, from the contact point, positive
        toward increasing wheel arc length.
    device : Warp device, optional
        Device of the ``"device"`` backend (None: Warp's default device).
    backend : {None, "numpy", "device"}
        "numpy": on host arrays; "device": the polylines and the query on ``device``
        (``kernels/exact.py``: ``gap_curve``, ``gap_query``; the same arithmetic, equal to
        1e-11 m); None: "device" on a CUDA device, else "numpy".

    Returns
    -------
    ndarray (n, m) [m]
        The normal distance between the two curves at ``t`` (0 at t = 0, >= 0 near it where
        the contact point is a true contact point); 1 m where one of the profiles ends (or
        folds back) before ``t``.
    """
    s_wheel = _arg(s_wheel, "s_wheel")
    n = s_wheel.size
    s_rail = _arg(s_rail, "s_rail", n)
    t = np.asarray(t, dtype=np.float64)
    if t.ndim == 1:
        t = np.broadcast_to(t, (n, t.size))
    if t.ndim != 2 or t.shape[0] != n or not np.all(np.isfinite(t)):
        raise ParameterError(f"t must be finite of shape (m,) or ({n}, m), got {t.shape}")
    if np.any((s_wheel < 0) | (s_wheel > wheel.length)) or np.any((s_rail < 0) | (s_rail > rail.length)):
        raise ParameterError("s_wheel and s_rail must lie on the profiles (0 <= s <= length) [m]")
    # the curves as polylines of _N_CURVE points over 1.25 times the widest t: the chord error
    # curvature x step^2 / 8 is below 1e-8 m for a 15 mm window on a 10 mm radius
    U = 1.25 * float(np.max(np.abs(t))) + 4.0 * _DS
    u = np.linspace(-U, U, _N_CURVE)[None, :]
    if normal_backend(backend, device) == "device":
        return _device_gap(wheel, rail, s_wheel, s_rail, t, u[0], device)
    tw, nw, lw, hw = _graph(*_local(wheel, s_wheel, u))
    tr, nr, lr, hr = _graph(*_local(rail, s_rail, u))
    # both profiles in the common contact frame: the tangents aligned (both run toward the
    # field side), the outward normals opposite (the wheel's frame has z toward the rail, the
    # rail's z toward the wheel: a reflection, which keeps the dot products); each surface
    # lies at n <= 0 in its own normal coordinate, so the distance is -(n_rail + n_wheel)
    h = -_interp_rows(t, tr, nr) - _interp_rows(t, tw, nw)
    out = (t < np.maximum(lw, lr)[:, None]) | (t > np.minimum(hw, hr)[:, None])
    return np.where(out, _FAR, h)


_dev_tables = weakref.WeakKeyDictionary()


def _device_gap(wheel, rail, s_wheel, s_rail, t, u, device):
    """:func:`profile_gap`'s polylines, graphs and query on a Warp device (validated inputs)."""
    from ..kernels import exact as kn

    wp = warp()
    dev = get_device(device)
    n, q = t.shape

    def arr(a):
        return wp.array(np.ascontiguousarray(a, dtype=np.float64), dtype=wp.float64, device=dev)

    ua = arr(u)
    graphs = []
    for profile, s0 in ((wheel, s_wheel), (rail, s_rail)):
        per = _dev_tables.setdefault(profile, {})
        if str(dev) not in per:
            s_tab, *cols = _curve_table(profile)
            per[str(dev)] = (float(s_tab[-1]), [arr(c) for c in cols])
        L, cols = per[str(dev)]
        P0, T0 = _frame(profile, s0)
        tt, nn = (wp.zeros((n, u.size), dtype=wp.float64, device=dev) for _ in range(2))
        ends = wp.zeros((n, 2), dtype=wp.float64, device=dev)
        wp.launch(kn.gap_curve, dim=n, inputs=[*cols, L, arr(s0), arr(np.concatenate([P0, T0], axis=1)), ua],
                  outputs=[tt, nn, ends], device=dev)
        graphs.append((tt, nn, ends))
    h = wp.zeros((n, q), dtype=wp.float64, device=dev)
    wp.launch(kn.gap_query, dim=(n, q), inputs=[arr(t), *graphs[0], *graphs[1], _FAR], outputs=[h], device=dev)
    return h.numpy()


class NumericalPatches:
    """The result of :func:`numerical_patches`: ``patch`` (a :class:`Patch` with the computed
    pressure, ``a``, ``b`` the semi-axes of the ellipse with the contact's area and second
    moments, ``N`` the load), ``normal`` (the :class:`railwear.contact.NormalSolution` of the
    final grids), ``gap`` (n, nx, ny) [m] the undeformed distance on the grid, ``hertz_area``
    (n,) [m^2] the area pi a b of the Hertz ellipses of the input, and ``rounds`` (n,) the
    number of windows each patch took."""

    def __init__(self, patch, normal, gap, hertz_area, rounds):
        self.patch, self.normal, self.gap, self.hertz_area, self.rounds = patch, normal, gap, hertz_area, rounds


def _lateral_window(hl, ts, level, lo_bar, hi_bar, c):
    """The run of ``ts`` (q,) around the samples ``c`` (n,) where ``hl`` (n, q) < ``level`` (n,),
    inside the barriers (n,) [m]: returns its ends (n,) [m] (one search step beyond the last
    sample inside)."""
    ok = (hl < level[:, None]) & (ts[None, :] > lo_bar[:, None]) & (ts[None, :] < hi_bar[:, None])
    ok[np.arange(hl.shape[0]), c] = True
    k = np.arange(ts.size)[None, :]
    c = c[:, None]
    hi_i = np.where(~ok & (k > c), k, ts.size).min(axis=1)
    lo_i = np.where(~ok & (k < c), k, -1).max(axis=1)
    step = ts[1] - ts[0]
    return ts[0] + lo_i * step, ts[0] + hi_i * step


def numerical_patches(wheel, rail, s_wheel, s_rail, angle, radius, N, a, b, *, nx, ny, mirror=None,
                      neighbour_lo=None, neighbour_hi=None, G=None, nu=None, tol=1e-10, max_rounds=4,
                      refine=True, device=None, backend=None) -> NumericalPatches:
    """Patches of the numerical normal problem on the actual profiles, batched.

    For each contact the lateral window is the run around the contact point where the
    undeformed distance ``h(t)`` (:func:`profile_gap`) stays below the Hertz approach of
    the input ellipse (the elastic contact lies where ``h < approach``), widened by a
    tenth; along x the window where ``A x^2`` stays below it. The normal problem is solved
    on ``nx x ny`` cells for the load ``N``; where the contact reaches the grid's edge, the
    window is taken at the computed approach (x 1.1, at least 1.5 times the previous
    level) and solved again (at most ``max_rounds``). With ``refine``, a last solve on the
    contact's bounding box (one cell of margin) puts all cells where the load is.

    Parameters
    ----------
    wheel, rail : railwear.profiles.Profile
    s_wheel, s_rail : (n,) [m]  contact points on the two profiles.
    angle : (n,) [rad]  contact angle; radius : (n,) [m] rolling radius.
    N : (n,) [N]  normal loads (> 0).
    a, b : (n,) [m]  semi-axes of the contact's Hertz ellipse (they size the first window only).
    nx, ny : int  cells along x and across.
    mirror : (n,) bool, optional
        Contacts whose patch lateral axis runs against the wheel arc length (the left wheel:
        patch y = -t).
    neighbour_lo, neighbour_hi : (n,) [m], optional
        t [m] of the nearest other contact point of the same wheel below and above the
        contact (which carries its own load): the window stops at the largest gap between
        the two (default: none; NaN or inf: none on that side).
    G, nu : elastic constants [Pa], [-] (None: :data:`railwear.contact.STEEL`'s).
    tol : tolerance of the normal problem.
    device : Warp device, optional
        Device of the ``"device"`` backend (None: Warp's default device; the wear loop
        passes its geometry's).
    backend : {None, "numpy", "device"}
        "numpy": gaps (:func:`profile_gap`) and normal problems
        (:func:`railwear.contact.solve_normal`) on the host; "device": both on ``device``
        (equal to the CG tolerance, ``tests/test_normal_device.py``); None: "device" on a
        CUDA device, else "numpy". The window search stays on the host.

    Returns
    -------
    NumericalPatches

    Raises
    ------
    ParameterError  bad shapes or values, an unknown backend or device.
    ContactError  a contact point pair at which the placed profiles cross or miss each other by
        more than ten Hertz approaches.

    Warns
    -----
    ContactWarning  a contact that still reaches the grid's edge after ``max_rounds`` windows.
    """
    G, nu = elastic_constants(G, nu)
    backend = normal_backend(backend, device)
    dev = get_device(device) if backend == "device" else None
    s_wheel = _arg(s_wheel, "s_wheel")
    n = s_wheel.size
    s_rail, angle, radius, N, a, b = (_arg(v, nm, n) for v, nm in
                                      ((s_rail, "s_rail"), (angle, "angle"), (radius, "radius"), (N, "N"),
                                       (a, "a"), (b, "b")))
    if np.any(N <= 0) or np.any(a <= 0) or np.any(b <= 0) or np.any(radius <= 0):
        raise ParameterError("N [N], a, b [m] and radius [m] must be > 0")
    if int(nx) != nx or int(ny) != ny or nx < 4 or ny < 4:
        raise ParameterError(f"nx and ny must be integers >= 4, got {nx!r}, {ny!r}")
    nx, ny = int(nx), int(ny)
    mir = np.zeros(n, bool) if mirror is None else np.broadcast_to(np.asarray(mirror, bool), (n,))
    nb_lo = np.full(n, -np.inf) if neighbour_lo is None else _nb(neighbour_lo, "neighbour_lo", n)
    nb_hi = np.full(n, np.inf) if neighbour_hi is None else _nb(neighbour_hi, "neighbour_hi", n)
    Ax = np.cos(angle) / (2.0 * radius)
    if np.any(Ax <= 0):
        raise ParameterError("contact angles must lie in (-90, 90) deg")
    A_h, B_h = hertz_curvatures(a, b, N, G, nu)
    delta_h = np.asarray(hertz(A_h, B_h, N, E=2.0 * G * (1.0 + nu), nu=nu).approach, float)
    # the lateral gap on a search line long enough for the widest window asked for
    half = np.maximum(10.0 * b, 0.025)
    ts = np.linspace(-1.0, 1.0, _N_SEARCH)
    tq = ts[None, :] * half[:, None]
    hl = profile_gap(wheel, rail, s_wheel, s_rail, tq, device=dev, backend=backend)
    # a contact point pair interpolated between the nodes of a contact table is a contact
    # point only to the table's accuracy: the profiles placed at it may cross or miss each
    # other by a little. The gap is taken from its smallest value near the point (the true
    # contact point of that relative orientation), where the window search starts.
    lo_bar, hi_bar = _barriers(hl, ts * half[:, None], nb_lo, nb_hi)
    tl = np.linspace(-1.0, 1.0, 301)[None, :] * np.maximum(1.5 * b, 3e-3)[:, None]
    hloc = profile_gap(wheel, rail, s_wheel, s_rail, tl, device=dev, backend=backend)
    own = (tl > lo_bar[:, None]) & (tl < hi_bar[:, None])       # on this contact's side of its neighbours
    own[:, 150] = True
    k = np.argmin(np.where(own, hloc, np.inf), axis=1)
    h_off = hloc[np.arange(n), k]
    bad = np.abs(h_off) > 10.0 * delta_h
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ContactError(f"the profiles placed at contact {i} (s_wheel = {s_wheel[i]:.6g} m, s_rail = "
                           f"{s_rail[i]:.6g} m) cross or miss each other by {abs(h_off[i]) * 1e6:.3g} um, more "
                           "than ten Hertz approaches: not a contact point pair of the two profiles")
    hl = hl - h_off[:, None]
    t_star = tl[np.arange(n), k]
    c = np.clip(np.rint((t_star / half + 1.0) * 0.5 * (_N_SEARCH - 1)).astype(int), 0, _N_SEARCH - 1)
    level = delta_h.copy()
    rounds = np.zeros(n, np.int64)
    todo = np.arange(n)
    final, gap = {}, np.zeros((n, nx, ny))
    win = np.zeros((4, n))                                  # t_lo, t_hi, barrier at t_lo, at t_hi
    solver = dict(G=G, nu=nu, tol=tol, device=dev, backend=backend)
    for _ in range(int(max_rounds)):
        lo_t, hi_t, h_lo, h_hi = _window(hl[todo], ts, half[todo], level[todo], lo_bar[todo], hi_bar[todo], c[todo],
                                         t_star[todo], b[todo])
        win[:, todo] = lo_t, hi_t, h_lo, h_hi
        hx = 1.1 * np.sqrt(level[todo] / Ax[todo])
        h, sol = _solve(wheel, rail, s_wheel[todo], s_rail[todo], h_off[todo], Ax[todo], N[todo], hx, lo_t, hi_t,
                        nx, ny, mir[todo], solver)
        rounds[todo] += 1
        gap[todo] = h
        for f in NormalSolution.__dataclass_fields__:
            v = getattr(sol, f)
            if f not in final:
                final[f] = np.zeros((n,) + v.shape[1:], v.dtype)
            final[f][todo] = v
        edge = _open_edge(sol.inside, mir[todo], h_lo, h_hi)
        if not np.any(edge):
            break
        nxt = todo[edge]
        level[nxt] = np.maximum(1.5 * level[nxt], 1.1 * sol.approach[edge])
        todo = nxt
    else:
        warnings.warn(f"numerical_patches: the contact of {todo.size} patch(es) (first: s_wheel = "
                      f"{s_wheel[todo[0]]:.6g} m) still reaches the edge of its window after {max_rounds} windows "
                      "and is cut off there (counted in normal.edge_contact)", ContactWarning, stacklevel=2)
    nsol = NormalSolution(**final)
    patch = _patch_of(nsol)
    if refine:
        patch, nsol, gap = _refine(wheel, rail, s_wheel, s_rail, h_off, Ax, N, patch, nsol, gap, nx, ny, mir, solver,
                                   win)
    return NumericalPatches(patch, nsol, gap, np.pi * a * b, rounds)


def _nb(v, name, n):
    v = np.atleast_1d(np.asarray(v, dtype=np.float64)).ravel()
    if v.size == 1 and n > 1:
        v = np.repeat(v, n)
    if v.size != n:
        raise ParameterError(f"{name} must have one entry per contact ({n}), got shape {v.shape}")
    return v


def _barriers(hl, tq, nb_lo, nb_hi):
    """t [m] of the largest gap between each contact and its neighbours (NaN / inf: none)."""
    out = []
    for nb, side in ((nb_lo, -1.0), (nb_hi, 1.0)):
        has = np.isfinite(nb) & (side * nb > 0)
        between = (side * tq > 0) & (side * tq < side * np.where(has, nb, 0.0)[:, None])
        k = np.argmax(np.where(between, hl, -np.inf), axis=1)
        t = tq[np.arange(tq.shape[0]), k]
        out.append(np.where(has & between.any(axis=1), t, side * np.inf))
    return out[0], out[1]


def _window(hl, ts, half, level, lo_bar, hi_bar, c, t0, b):
    """Lateral window (t_lo, t_hi) [m] of each contact: the run below ``level`` around ``t0``,
    widened by a tenth and at least ``t0 -+ 1.2 b``, and whether each end lies on a barrier
    (n,) bool (the window stops there)."""
    lo, hi = _lateral_window(hl, ts * 1.0, level, lo_bar / half, hi_bar / half, c)
    lo, hi = lo * half, hi * half
    w = hi - lo
    lo, hi = np.minimum(lo - 0.05 * w, t0 - 1.2 * b), np.maximum(hi + 0.05 * w, t0 + 1.2 * b)
    return np.maximum(lo, lo_bar), np.minimum(hi, hi_bar), lo <= lo_bar, hi >= hi_bar


def _open_edge(inside, mir, hit_lo, hit_hi):
    """(n,) bool: contact on an edge of the grid that is not a barrier (the rolling-direction
    edges, and the lateral ones unless the window stops there at a neighbouring contact)."""
    ins_t = np.where(mir[:, None, None], inside[:, :, ::-1], inside)          # lateral axis along t
    ex = ins_t[:, [0, -1], :].any(axis=(1, 2))
    return ex | (ins_t[:, :, 0].any(axis=1) & ~hit_lo) | (ins_t[:, :, -1].any(axis=1) & ~hit_hi)


def _grid(lo, hi, hx, nx, ny, mir):
    """Cell centres x (n, nx), t (n, ny) [m] and patch y (n, ny) [m] of the windows."""
    dx, dy = 2.0 * hx / nx, (hi - lo) / ny
    x = -hx[:, None] + (np.arange(nx) + 0.5)[None, :] * dx[:, None]
    t = lo[:, None] + (np.arange(ny) + 0.5)[None, :] * dy[:, None]
    y = np.where(mir[:, None], -t[:, ::-1], t)
    return x, t, y, dx, dy


def _solve(wheel, rail, s_w, s_r, h_off, Ax, N, hx, lo, hi, nx, ny, mir, solver):
    """The gaps on the windows' grids (host) and their normal problem (``solver``: G, nu, tol,
    device, backend of :func:`normal_problem`)."""
    x, t, y, dx, dy = _grid(lo, hi, hx, nx, ny, mir)
    hl = profile_gap(wheel, rail, s_w, s_r, t, device=solver["device"], backend=solver["backend"]) - h_off[:, None]
    hl = np.where(mir[:, None], hl[:, ::-1], hl)          # along the patch y
    h = hl[:, None, :] + Ax[:, None, None] * x[:, :, None] ** 2
    return h, normal_problem(h, dx, dy, N=N, x=x, y=y, **solver)


def _patch_of(sol):
    """The Patch of a NormalSolution (a, b: the ellipse of the contact's area and second moments)."""
    a, b = sol.equivalent_semi_axes()
    return Patch(x=sol.x, y=sol.y, dx=sol.dx, dy=sol.dy, inside=sol.inside, pressure=sol.pressure, a=a, b=b, N=sol.N)


def _refine(wheel, rail, s_w, s_r, h_off, Ax, N, patch, nsol, gap, nx, ny, mir, solver, win):
    """Solve again on the contact's bounding box widened by one and a half cells on each side
    (within the window ``win``: its lateral ends and barrier flags)."""
    ins = patch.inside
    anyx = ins.any(axis=2)
    anyy = ins.any(axis=1)
    k = np.arange(nx)[None, :]
    j = np.arange(ny)[None, :]
    i0 = np.where(anyx, k, nx).min(axis=1)
    i1 = np.where(anyx, k, -1).max(axis=1)
    j0 = np.where(anyy, j, ny).min(axis=1)
    j1 = np.where(anyy, j, -1).max(axis=1)
    xlo = patch.x[np.arange(patch.n), i0] - 1.5 * patch.dx
    xhi = patch.x[np.arange(patch.n), i1] + 1.5 * patch.dx
    hx = np.maximum(np.abs(xlo), np.abs(xhi))
    ylo = patch.y[np.arange(patch.n), j0] - 1.5 * patch.dy
    yhi = patch.y[np.arange(patch.n), j1] + 1.5 * patch.dy
    lo = np.maximum(np.where(mir, -yhi, ylo), win[0])   # back to t, within the window
    hi = np.minimum(np.where(mir, -ylo, yhi), win[1])
    h, sol = _solve(wheel, rail, s_w, s_r, h_off, Ax, N, hx, lo, hi, nx, ny, mir, solver)
    keep = ~_open_edge(sol.inside, mir, (lo <= win[0]) & (win[2] > 0), (hi >= win[1]) & (win[3] > 0))
    if not np.all(keep):          # the finer grid found contact on its edge: keep the coarse solution there
        sol = NormalSolution(**{f: np.where(keep.reshape((-1,) + (1,) * (np.ndim(getattr(sol, f)) - 1)),
                                            getattr(sol, f), getattr(nsol, f))
                                for f in NormalSolution.__dataclass_fields__})
        h = np.where(keep[:, None, None], h, gap)
    return _patch_of(sol), sol, h

"""Frictional power of the contact patches and its mapping onto the wheel profile.

* :func:`power_density` — local frictional power ``-(qx sx + qy sy)`` [W/m^2];
* :func:`patch_power` — its integral over each patch [W] (equals the rigid-slip
  power ``-V (xi Fx + eta Fy + phi Mz)`` up to the discretisation error);
* :func:`strip_power` — its integral along the rolling direction x, the power
  per unit lateral length [W/m] at each lateral cell position;
* :func:`accumulate_on_profile` / :func:`accumulate_solution` — map the strip
  power to the wheel profile's arc length through the contact point,
  ``s = s_contact + y_patch`` (the patch's lateral axis lies along the profile
  tangent), and sum many patches onto a fixed arc-length grid, conserving the
  integral (one Warp launch for the whole batch, ``railwear.kernels.wear``);
* :func:`fastsim_on_profile` — FASTSIM on Hertz patches fused with that mapping
  (and with a wear law cell by cell): one launch from the ellipses and
  creepages to the profile grid, no per-cell field or strip array stored; the
  same numbers as ``hertz_patch`` + ``fastsim`` + :func:`strip_power` (+
  :func:`railwear.wear.strip_wear_rate`) + :func:`accumulate_on_profile`.

Free functions: ``device=None`` is Warp's default device.
"""

from __future__ import annotations

import numpy as np

from .._warp import cpu_threads as _cpu_count
from .._warp import get_device, launch_parts, run_parts, warp
from ..errors import ContactError, ParameterError
from ..contact import fastsim_params, hertz_patch
from ..kernels.wear import HertzStrips, bins_to_density, fastsim_wear_strips, fastsim_wear_strips4, strips_to_profile
from .laws import kernel_law

__all__ = ["power_density", "patch_power", "strip_power", "profile_bins",
           "accumulate_on_profile", "accumulate_solution", "fastsim_on_profile"]


def power_density(solution) -> np.ndarray:
    """Frictional power density [W/m^2], shape (n, nx, ny), of a ``PatchSolution`` (>= 0)."""
    pw = np.asarray(solution.power_density, dtype=float)
    if not np.all(np.isfinite(pw)):
        raise ContactError("power density contains NaN/inf")
    return pw


def patch_power(solution) -> np.ndarray:
    """Total frictional power per patch [W], shape (n,)."""
    if hasattr(solution, "power_density"):
        return power_density(solution).sum(axis=(1, 2)) * solution.patch.cell_area
    return np.asarray(solution.power, dtype=float)


def strip_power(solution):
    """Power per unit lateral length [W/m]: ``(y_cells (n, ny) [m], P (n, ny) [W/m])``.

    ``solution`` is a ``PatchSolution`` (P = sum over x of the power density
    times dx) or a ``FastsimForces`` (which carries the strip power already).
    """
    if hasattr(solution, "strip_power"):
        return np.asarray(solution.y, dtype=float), np.asarray(solution.strip_power, dtype=float)
    pw = power_density(solution)
    return solution.patch.y, pw.sum(axis=1) * solution.patch.dx[:, None]


def profile_bins(s_grid):
    """Bin edges and widths [m] of an arc-length grid: each node owns the interval between the
    mid-points to its neighbours (the end nodes up to the grid ends)."""
    s = np.asarray(s_grid, dtype=float)
    if s.ndim != 1 or s.size < 2 or not np.all(np.diff(s) > 0) or not np.all(np.isfinite(s)):
        raise ParameterError("s_grid must be a strictly increasing 1-D arc-length grid [m] with >= 2 nodes")
    edges = np.concatenate([[s[0]], 0.5 * (s[1:] + s[:-1]), [s[-1]]])
    return edges, np.diff(edges)


def _common(y_patch, s_contact, angle, weights, rows, n_rows, along, n):
    s_contact = np.broadcast_to(np.asarray(s_contact, dtype=float), (n,))
    angle = np.broadcast_to(np.asarray(angle, dtype=float), (n,))
    if not (np.all(np.isfinite(s_contact)) and np.all(np.isfinite(angle))):
        raise ParameterError("s_contact and angle must be finite")
    if along == "tangent":
        scale = np.ones(n)
    elif along == "horizontal":
        cs = np.cos(angle)
        if np.any(np.abs(cs) < 1e-6):
            raise ParameterError("along='horizontal' needs |angle| < 90 deg")
        scale = 1.0 / cs
    else:
        raise ParameterError("along must be 'tangent' (patch y along the profile) or 'horizontal'")
    w = np.ones(n) if weights is None else np.broadcast_to(np.asarray(weights, dtype=float), (n,))
    if not np.all(np.isfinite(w)):
        raise ParameterError("weights must be finite")
    if rows is None:
        r = np.zeros(n, dtype=np.int32)
        m = 1
    else:
        r = np.broadcast_to(np.asarray(rows), (n,)).astype(np.int32)
        m = int(n_rows) if n_rows is not None else int(r.max()) + 1
        if np.any(r < 0) or np.any(r >= m):
            raise ParameterError("rows must lie in [0, n_rows)")
    y = np.asarray(y_patch, dtype=float)
    if y.ndim != 2 or y.shape[0] != n or y.shape[1] < 2:
        raise ParameterError("y_patch must have shape (n, ny) with ny >= 2")
    return s_contact, scale, w, r, m


def _launch(y, dy, P, pw, dx, use_density, s_contact, scale, w, r, m, edges, widths, device):
    wp = warp()
    dev = get_device(device)
    f64 = wp.float64

    def arr(v, dt=f64):
        return wp.array(np.ascontiguousarray(v), dtype=dt, device=dev)

    n, ny = y.shape
    return _binned(strips_to_profile, n * ny,
                   [arr(y), arr(dy), arr(P), arr(pw), arr(dx), int(use_density), arr(s_contact),
                    arr(scale), arr(w), arr(r, wp.int32), arr(edges)], m, widths, dev)


def _binned(kernel, dim, inputs, rows, widths, dev):
    """Launch a binning kernel (``railwear.kernels.wear``) of ``dim`` threads onto ``rows`` rows of
    the bins of ``widths`` [m], then ``bins_to_density`` over its three outputs (the end bins'
    amounts, the density ramp, the coverage count): the density per unit arc length, (rows, nb)."""
    wp = warp()
    nb = widths.size
    out, ramp = (wp.zeros((rows, nb), dtype=wp.float64, device=dev) for _ in range(2))
    cover = wp.zeros((rows, nb), dtype=wp.int32, device=dev)
    wp.launch(kernel, dim=dim, inputs=inputs, outputs=[out, ramp, cover], device=dev)
    wp.launch(bins_to_density, dim=rows, inputs=[out, ramp, cover, wp.array(widths, dtype=wp.float64, device=dev)],
              device=dev)
    return out.numpy()


def accumulate_on_profile(y_patch, P, s_contact, angle, s_grid, weights=None, *, dy=None,
                          along="tangent", rows=None, n_rows=None, device=None):
    """Sum the strip power of many patches onto a profile arc-length grid.

    Parameters
    ----------
    y_patch : (n, ny) [m]
        Lateral cell centres of each patch (uniform spacing ``dy``).
    P : (n, ny) [W/m]
        Power per unit lateral length (:func:`strip_power`).
    s_contact : (n,) [m]
        Arc length of the contact point on the wheel profile (geometry ``s_wheel``).
    angle : (n,) [rad]
        Contact angle; used only with ``along="horizontal"`` (patch y measured
        horizontally: ``s = s_contact + y / cos(angle)``). With the default
        ``along="tangent"``, ``s = s_contact + y``.
    s_grid : (m,) [m]
        Increasing arc-length grid (e.g. ``Profile.s``); node k owns the bin
        between the mid-points to its neighbours (:func:`profile_bins`).
    weights : (n,) optional
        Weight of each patch (e.g. time-sample weights dt/T); default 1.
    dy : (n,) [m], optional
        Strip width (default: the spacing of ``y_patch``).
    rows, n_rows : optional
        Accumulate patch i into output row ``rows[i]`` (e.g. left/right wheel).

    Returns
    -------
    ndarray (m,) or (n_rows, m) [W/m]: power per unit arc length on the grid,
    with ``sum(result * bin_width) == sum(weights * P * dy)`` (power beyond the
    grid ends is put into the end bins).
    """
    P = np.asarray(P, dtype=float)
    y = np.asarray(y_patch, dtype=float)
    n = y.shape[0] if y.ndim == 2 else -1
    if P.shape != y.shape:
        raise ParameterError("P must have the shape of y_patch (n, ny)")
    if not np.all(np.isfinite(P)):
        raise ParameterError("P contains NaN/inf")
    s_contact, scale, w, r, m = _common(y, s_contact, angle, weights, rows, n_rows, along, n)
    if dy is None:
        dy = y[:, 1] - y[:, 0]
    dy = np.broadcast_to(np.asarray(dy, dtype=float), (n,))
    if np.any(dy <= 0):
        raise ParameterError("dy (strip width) must be > 0; y_patch must increase along axis 1")
    edges, widths = profile_bins(s_grid)
    dens = _launch(y, dy, P, np.zeros((1, 1, 1)), np.ones(1), 0, s_contact, scale, w, r, m,
                   edges, widths, device)
    return dens[0] if rows is None else dens


def accumulate_solution(solution, s_contact, angle, s_grid, weights=None, *, along="tangent",
                        rows=None, n_rows=None, device=None):
    """:func:`accumulate_on_profile` straight from a ``PatchSolution``'s power density
    (the strip integral along x is done in the same kernel)."""
    pt = solution.patch
    n = pt.n
    pw = power_density(solution)
    s_contact, scale, w, r, m = _common(pt.y, s_contact, angle, weights, rows, n_rows, along, n)
    edges, widths = profile_bins(s_grid)
    dens = _launch(pt.y, pt.dy, np.zeros((1, 1)), pw, pt.dx, 1, s_contact, scale, w, r, m,
                   edges, widths, device)
    return dens[0] if rows is None else dens


def fastsim_on_profile(a, b, N, creepage, s_contact, s_grid, *, mu, G=None, nu=None, V, nx, ny, weights=None,
                       mirror=None, rows=None, n_rows=None, bound="elliptic", scheme="accurate", law=None,
                       device=None, kernel=None):
    """FASTSIM on Hertz patches, their strip power (and cell-wise wear rate) summed onto a
    profile arc-length grid, in one kernel launch (and one pass along the grid's rows).

    Parameters
    ----------
    a, b : (n,) [m]
        Semi-axes of the Hertz ellipses along x (rolling) and y (lateral); the patches are
        ``hertz_patch(a, b, N, nx=nx, ny=ny)`` (no margin).
    N : (n,) [N]
        Normal forces.
    creepage : (n, 3)
        (xi [-], eta [-], phi [rad/m]).
    s_contact : (n,) [m]
        Arc length of each contact point on the profile.
    s_grid : (m,) [m]
        Increasing arc-length grid (:func:`profile_bins`).
    mu, G, nu, V, bound, scheme
        As for :func:`railwear.contact.fastsim` (``V`` [m/s] per patch or one; ``bound``
        "elliptic" or "parabolic").
    nx, ny : int
        Cells of each patch along x and y.
    weights : (n,), optional
        Weight of each patch (default 1).
    mirror : (n,) bool, optional
        Patches whose lateral axis runs against the arc length (``s = s_contact - y``).
    rows, n_rows : optional
        Output row of each patch (default all in row 0).
    law : WearLaw, optional
        Also sum the law's depth rate cell by cell (:meth:`railwear.wear.WearLaw.cell_depth_rate`)
        integrated along x: the same as :func:`railwear.wear.strip_wear_rate` of the solved patches.
    kernel : None, "strips" or "strips4"
        One thread per strip (the default on CUDA) or per group of four strips marched in lock
        step (the default on the CPU, where a launch runs its threads one after another: the four
        independent recurrences overlap in the core's pipeline). The two give the same bits on the CPU.

    Returns
    -------
    ndarray (n_q, n_rows, m): the power [W/m] (q = 0) and, with ``law``, the wear rate
    [m^2/s] (q = 1) per unit arc length on the grid, weighted (as :func:`accumulate_on_profile`).
    """
    a, b, N = (np.ascontiguousarray(np.asarray(v, dtype=float).ravel()) for v in (a, b, N))
    n = a.size
    prm, bm, sc = fastsim_params(a, b, N, creepage, mu=mu, G=G, nu=nu, V=V, nx=nx, bound=bound, scheme=scheme)
    if int(ny) != ny or ny < 2:
        raise ParameterError(f"ny must be an integer >= 2, got {ny!r}")
    s_c, _, w, r, m = _common(np.zeros((n, 2)), s_contact, np.zeros(n), weights, rows, n_rows, "tangent", n)
    mir = np.zeros(n, np.int32) if mirror is None else np.broadcast_to(np.asarray(mirror, bool), (n,)).astype(np.int32)
    edges, widths = profile_bins(s_grid)
    mode, lawp = kernel_law(law)
    u = hertz_patch(1.0, 1.0, 2.0 * np.pi / 3.0, nx=int(nx), ny=int(ny))    # the unit template (p0 = 1)
    p0 = 3.0 * N / (2.0 * np.pi * a * b)
    if m > 1 and np.any(np.diff(r) < 0):
        # the patches in the order of their rows (stable: each bin's adds keep their order), so that
        # consecutive strips add to the same row's bins instead of jumping between rows in memory
        order = np.argsort(r, kind="stable")
        prm, b, p0, s_c, w, mir, r = (v[order] for v in (prm, b, p0, s_c, w, mir, r))
    wp = warp()
    dev = get_device(device)
    f64 = wp.float64
    if kernel is None:
        kernel = "strips" if dev.is_cuda else "strips4"
    if kernel not in ("strips", "strips4"):
        raise ParameterError(f"kernel must be None, 'strips' or 'strips4', got {kernel!r}")
    fn, per_thread = (fastsim_wear_strips, 1) if kernel == "strips" else (fastsim_wear_strips4, 4)
    threads = -(-int(ny) // per_thread)

    def arr(v, dt=f64):
        return wp.array(np.ascontiguousarray(v), dtype=dt, device=dev)

    n_q = 1 if law is None else 2
    consts = dict(ux=arr(u.x[0]), uy=arr(u.y[0]), upr=arr(u.pressure[0]), bound_mode=int(bm), scheme=int(sc),
                  law=int(mode), lawp=arr(lawp), wear_row=int(m), edges=arr(edges))

    def launch(sl):
        H = HertzStrips()
        for k, v in dict(consts, params=arr(prm[sl]), b=arr(b[sl]), p0=arr(p0[sl]), s_contact=arr(s_c[sl]),
                         weight=arr(w[sl]), mirror=arr(mir[sl], wp.int32), row=arr(r[sl], wp.int32)).items():
            setattr(H, k, v)
        return _binned(fn, (sl.stop - sl.start) * threads, [H], n_q * m, widths, dev)

    # a CPU launch runs on one core: a large batch is split over the cores (launch_parts), the
    # parts' densities added in order (deterministic; the same as one launch to round-off)
    parts = launch_parts(n, dev, max(1, _SPLIT_STRIPS // int(ny)), cores=_cpu_count())
    tot = None
    for q in run_parts(lambda i0, i1: launch(slice(i0, i1)), parts):
        tot = q if tot is None else tot + q
    return tot.reshape(n_q, m, -1)


#: Least strips in each part of a CPU batch that :func:`fastsim_on_profile` splits over the cores
_SPLIT_STRIPS = 100_000

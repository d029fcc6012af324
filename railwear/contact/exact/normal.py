"""The discretised normal contact problem of the exact solver.

On a rectangular grid of uniform elements, find the pressure ``p >= 0`` with
deformed gap ``e = h - delta + u_n >= 0`` and ``p e = 0``, for a prescribed
approach ``delta`` or total force ``N``. Method: projected conjugate gradients
with an active set (Polonsky & Keer 1999, Wear 231:206-219), products with the
influence matrix by DC-FFT (:mod:`.influence`), batched over patches; on the
host (numpy, scipy.fft) or with every array on a Warp device (``backend="device"``:
Warp tile FFTs and the CG steps as kernels of ``kernels/exact.py``).
Stopping test: relative pressure change ``sum|p_k - p_{k-1}| / sum p_k < tol``;
the gap residual on the contact area and the penetration outside it are
reported in the solution. Theory: ``docs/theory/exact.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._warp import get_device, is_cuda, warp
from ...errors import ContactError, ConvergenceError, ParameterError
from ..patch import Patch
from .influence import (ConvolutionPlan, DeviceRollingPlan, _pow2, _row_fft_kernel, device_fft_buffers,
                        device_per_patch, influence_coefficients)
from .inputs import as_batch, edge_contact, elastic, flag_edge_contact, per_patch

__all__ = ["NormalSolution", "solve_normal", "patch_from_gap", "grid_coords", "DeviceNormalPlan", "NORMAL_BACKENDS"]


@dataclass(frozen=True, eq=False)
class NormalSolution:
    """Solution of the discretised normal contact problem on ``n`` grids.

    Attributes
    ----------
    x : ndarray (n, nx)   cell-centre coordinates along x [m]
    y : ndarray (n, ny)   cell-centre coordinates along y [m]
    dx, dy : ndarray (n,) cell sizes [m]
    pressure : ndarray (n, nx, ny) normal pressure [Pa] (>= 0)
    inside : ndarray (n, nx, ny) bool, elements in contact (pressure > 0)
    gap : ndarray (n, nx, ny) deformed gap ``h - delta + u_n`` [m]
    approach : ndarray (n,) approach delta [m]
    N : ndarray (n,) total normal force [N]
    area : ndarray (n,) contact area [m^2]
    iterations : ndarray (n,) int, CG iterations
    residual : ndarray (n,) relative pressure change at the last iteration [-]
    gap_residual : ndarray (n,) max ``|gap|`` on the contact / max(h) [-]
    penetration : ndarray (n,) max(-gap, 0) outside the contact / max(h) [-]
    edge_contact : ndarray (n,) int, elements in contact on the grid's outermost
        rows and columns (> 0: the contact is cut off by the grid; a warning is issued)
    """

    x: np.ndarray
    y: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    pressure: np.ndarray
    inside: np.ndarray
    gap: np.ndarray
    approach: np.ndarray
    N: np.ndarray
    area: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    gap_residual: np.ndarray
    penetration: np.ndarray
    edge_contact: np.ndarray

    def equivalent_semi_axes(self):
        """Semi-axes ``(a, b)`` [m] of the ellipse with the same area and the same
        second moments of area as the contact (exact for an elliptic contact)."""
        w = self.inside.astype(np.float64)
        A = w.sum(axis=(1, 2))
        X = self.x[:, :, None]
        Y = self.y[:, None, :]
        xc = (w * X).sum(axis=(1, 2)) / A
        yc = (w * Y).sum(axis=(1, 2)) / A
        # second moments of the cells themselves add dx^2/12 per cell
        ixx = (w * (X - xc[:, None, None]) ** 2).sum(axis=(1, 2)) / A + self.dx ** 2 / 12
        iyy = (w * (Y - yc[:, None, None]) ** 2).sum(axis=(1, 2)) / A + self.dy ** 2 / 12
        return 2.0 * np.sqrt(ixx), 2.0 * np.sqrt(iyy)


def grid_coords(nx, ny, dx, dy, x=None, y=None):
    """Cell-centre coordinates ``(x (n, nx), y (n, ny))`` [m]: the given ones
    (broadcast), else a grid of cells ``dx, dy`` (n,) [m] centred on 0."""
    n = dx.shape[0]
    if x is None:
        x = (np.arange(nx) - 0.5 * (nx - 1))[None, :] * dx[:, None]
    else:
        x = np.broadcast_to(np.asarray(x, dtype=np.float64), (n, nx)).copy()
    if y is None:
        y = (np.arange(ny) - 0.5 * (ny - 1))[None, :] * dy[:, None]
    else:
        y = np.broadcast_to(np.asarray(y, dtype=np.float64), (n, ny)).copy()
    return x, y


NORMAL_BACKENDS = ("numpy", "device")


def normal_backend(backend, device):
    """The backend of the normal problem: ``backend`` checked, or (None) "device" where
    ``device`` (None: Warp's default) is a CUDA device, else "numpy"."""
    if backend is None:
        return "device" if is_cuda(device) else "numpy"
    if backend not in NORMAL_BACKENDS:
        raise ParameterError(f"backend must be one of {NORMAL_BACKENDS} or None (got {backend!r})")
    return backend


def normal_problem(h, dx, dy, *, approach=None, N=None, G=None, nu=None, tol=1e-10, max_iter=None, x=None,
                   y=None, raise_on_failure=True, device=None, backend=None) -> NormalSolution:
    """:func:`solve_normal` without the edge-contact warning (its count is in the solution)."""
    G, nu = elastic(G, nu)
    h = as_batch(h, "h", 3)
    n, nx, ny = h.shape
    dx = per_patch(dx, n, "dx")
    dy = per_patch(dy, n, "dy")
    if (approach is None) == (N is None):
        raise ParameterError("pass exactly one of approach= (m) or N= (N) to solve_normal")
    force_mode = N is not None
    if force_mode:
        Nt = per_patch(N, n, "N", positive=False)
        if np.any(Nt <= 0.0):
            raise ContactError(f"the normal force N must be > 0 [N] to press the bodies together (got {Nt})")
    else:
        delta = per_patch(approach, n, "approach", positive=False)
        if np.all(h.min(axis=(1, 2)) - delta >= 0):
            raise ContactError("the approach does not bring the bodies into contact (min h >= approach); increase it")
    backend = normal_backend(backend, device)
    if max_iter is None:
        max_iter = max(200, 4 * int(np.sqrt(nx * ny)) + 100)
    dA = (dx * dy)[:, None, None]
    hmin = h.min(axis=(1, 2), keepdims=True)
    hs = h - hmin                         # shift: only differences matter in force mode
    hscale = np.maximum(hs.max(axis=(1, 2)), 1e-300)
    if force_mode:
        p = np.broadcast_to((Nt / (nx * ny * dx * dy))[:, None, None], h.shape).copy()
        target = Nt
    else:
        # start from the pressure of the rigid overlap (diagonal scaling)
        ov = np.maximum(delta[:, None, None] - h, 0.0)
        k0 = influence_coefficients(0, 0, dx, dy, G, nu)[0]
        p = ov / k0[:, None, None] * 0.25
        target = delta
    hcg = hs if force_mode else h
    if backend == "device":
        plan = DeviceNormalPlan(nx, ny, dx, dy, G, nu, device)
        p, u, iters, eps = _device_cg(plan, hcg, p, target, dA[:, 0, 0], force_mode, tol, max_iter)
    else:
        plan = ConvolutionPlan.build(nx, ny, dx, dy, G, nu, extend_x=False, tangential=False)
        p, iters, eps = _host_cg(plan, hcg, p, target, dA, force_mode, tol, max_iter)
        u = plan.normal(p)

    # final gap, approach and residuals
    inside = p > 0.0
    nc = np.maximum(inside.sum(axis=(1, 2)), 1)
    if force_mode:
        delta_out = np.where(inside, u + hs, 0.0).sum(axis=(1, 2)) / nc + hmin[:, 0, 0]
    else:
        delta_out = delta
    gapf = h - delta_out[:, None, None] + u
    gres = np.max(np.where(inside, np.abs(gapf), 0.0), axis=(1, 2)) / hscale
    pen = np.max(np.where(inside, 0.0, np.maximum(-gapf, 0.0)), axis=(1, 2)) / hscale
    if raise_on_failure and np.any(eps > tol):
        bad = np.flatnonzero(eps > tol)
        raise ConvergenceError(
            f"normal solver did not reach tol={tol:g} in {max_iter} iterations for patches {bad[:10].tolist()} "
            f"(residual {eps[bad[:3]]}); raise max_iter or tol, or check h (it must open away from the contact)"
        )
    xg, yg = grid_coords(nx, ny, dx, dy, x, y)
    return NormalSolution(
        x=xg, y=yg, dx=dx, dy=dy, pressure=p, inside=inside, gap=gapf, approach=delta_out,
        N=p.sum(axis=(1, 2)) * dx * dy, area=inside.sum(axis=(1, 2)) * dx * dy, iterations=iters, residual=eps,
        gap_residual=gres, penetration=pen, edge_contact=edge_contact(inside)[0],
    )


def _host_cg(plan, hcg, p, target, dA, force_mode, tol, max_iter):
    """Polonsky-Keer CG on host arrays: ``hcg`` the gap (shifted to min 0 in force mode),
    ``p`` the start, ``target`` the loads N (force mode) or the approaches. Returns
    ``(p, iterations, eps)``."""
    n = p.shape[0]
    t = np.zeros_like(p)
    Gold = np.ones(n)
    dflag = np.zeros(n, dtype=bool)
    iters = np.zeros(n, dtype=np.int64)
    eps = np.full(n, np.inf)
    active = np.ones(n, dtype=bool)

    def bsum(a):
        return a.sum(axis=(1, 2))

    for _it in range(max_iter):
        u = plan.normal(p)
        gap = u + hcg
        Ic = p > 0.0
        nc = np.maximum(bsum(Ic), 1)
        if force_mode:
            gbar = bsum(np.where(Ic, gap, 0.0)) / nc
            gap = gap - gbar[:, None, None]
        else:
            gap = gap - target[:, None, None]
        Gn = bsum(np.where(Ic, gap * gap, 0.0))
        beta = np.where(dflag, Gn / np.where(Gold > 0, Gold, 1.0), 0.0)
        t = np.where(Ic, gap + beta[:, None, None] * t, 0.0)
        Gold = Gn
        r = plan.normal(t)
        if force_mode:
            rbar = bsum(np.where(Ic, r, 0.0)) / nc
            r = r - rbar[:, None, None]
        den = bsum(np.where(Ic, r * t, 0.0))
        tau = bsum(np.where(Ic, gap * t, 0.0)) / np.where(den != 0, den, 1.0)
        tau = np.where(active, tau, 0.0)
        pold = p
        p = np.where(Ic, p - tau[:, None, None] * t, p)
        p = np.maximum(p, 0.0)
        Iol = (p == 0.0) & (gap < 0.0)
        dflag = ~Iol.any(axis=(1, 2))
        p = np.where(Iol & active[:, None, None], p - tau[:, None, None] * gap, p)
        if force_mode:
            p = p * (target / (bsum(p) * dA[:, 0, 0]))[:, None, None]
        ps = np.maximum(bsum(p), 1e-300)
        eps_now = bsum(np.abs(p - pold)) / ps
        eps = np.where(active, eps_now, eps)
        iters = iters + active
        active = active & (eps > tol)
        if not active.any():
            break
    return p, iters, eps


class DeviceNormalPlan:
    """The product ``u_n = Knn * p`` of the normal problem on a Warp device: DC-FFT with
    the tile FFTs of :class:`.influence.DeviceRollingPlan` (power-of-two padded sizes that
    hold the offsets -(nx-1)..nx-1 and -(ny-1)..ny-1, at least 16), batched over patches.
    The kernel's spectrum is real (Knn even in both offsets); it is built on the device.
    Layout: pressures (n, nx, Py) -> FFT along y -> tile transpose to (n, Py, Px) -> FFT
    along x -> times the spectrum -> inverse FFT along x -> tile transpose back to (n, nx,
    Py) -> inverse FFT along y. After :meth:`apply`, ``ca[k, i, j][0]`` is ``u_n`` at
    (i, j < ny)."""

    _rows = DeviceRollingPlan._rows

    def __init__(self, nx, ny, dx, dy, G, nu, device):
        from ...kernels import exact as kn

        wp = self.wp = warp()
        self.kn = kn
        self.dev = dev = get_device(device)
        dx = np.atleast_1d(np.asarray(dx, dtype=np.float64))
        n = dx.shape[0]
        self.n, self.nx, self.ny = n, nx, ny
        self.px, self.py = px, py = max(_pow2(2 * nx), 16), max(_pow2(2 * ny), 16)
        self.rows = 1
        self.fft_y, self.fft_x = _row_fft_kernel(py, 1), _row_fft_kernel(px, 1)
        tt = int(kn.TT)
        self._tiles_fwd = (n, -(-nx // tt), -(-py // tt))
        self._tiles_inv = (n, -(-py // tt), -(-nx // tt))

        def f64(a):
            return device_per_patch(a, n, dev)

        c2 = wp.vec2d
        self.ca, self.t, self.s = device_fft_buffers(n, nx, px, py, dev)
        kpad = wp.zeros((n, px, py), dtype=c2, device=dev)
        wp.launch(kn.normal_influence_pad, dim=(n, px, py), inputs=[f64(dx), f64(dy), f64(G), f64(nu), nx, ny],
                  outputs=[kpad], device=dev)
        self._rows(self.fft_y, kpad, kpad, 0)
        wp.launch_tiled(kn.transpose_tiles, dim=(n, -(-px // tt), -(-py // tt)), inputs=[kpad, self.s, 0],
                        block_dim=256, device=dev)
        self._rows(self.fft_x, self.s, self.s, 0)
        self.knn = wp.zeros((n, py, px), dtype=wp.float64, device=dev)
        wp.launch(kn.normal_spectrum, dim=(n, py, px), inputs=[self.s, 1.0 / (px * py)], outputs=[self.knn],
                  device=dev)
        self.count = 0

    def apply(self, p):
        """``u_n`` of the pressures ``p`` (n, nx, ny) (device array) into ``self.ca`` (returned)."""
        wp, kn, dev = self.wp, self.kn, self.dev
        self.count += 1
        wp.launch(kn.pack_pressure, dim=(self.n, self.nx, self.py), inputs=[p], outputs=[self.ca], device=dev)
        self._rows(self.fft_y, self.ca, self.ca, 0)
        wp.launch_tiled(kn.transpose_tiles, dim=self._tiles_fwd, inputs=[self.ca, self.t, 0], block_dim=256,
                        device=dev)
        self._rows(self.fft_x, self.t, self.s, 0)
        wp.launch(kn.scale_spectrum, dim=(self.n, self.py, self.px), inputs=[self.knn], outputs=[self.s], device=dev)
        self._rows(self.fft_x, self.s, self.s, 1)
        wp.launch_tiled(kn.transpose_tiles, dim=self._tiles_inv, inputs=[self.s, self.ca, 0], block_dim=256,
                        device=dev)
        self._rows(self.fft_y, self.ca, self.ca, 1)
        return self.ca

    def normal(self, p):
        """``u_n`` [m] (n, nx, ny) of the pressures ``p`` (n, nx, ny) [Pa] (host arrays): the
        same as :meth:`.influence.ConvolutionPlan.normal`."""
        pw = self.wp.array(np.ascontiguousarray(p, dtype=np.float64), dtype=self.wp.float64, device=self.dev)
        return self.apply(pw).numpy()[:, :, : self.ny, 0].copy()


def _device_cg(plan, hcg, p0, target, dA, force_mode, tol, max_iter):
    """:func:`_host_cg` with every array on the plan's device: the same steps as kernels
    (``kernels/exact.py``: ``ncg_*``), per-patch sums by strip, the patch's scalars on the
    device; the number of patches still iterating is read back every iteration on the CPU,
    every 8 on CUDA (a converged patch is frozen on the device, so this changes no result).
    Returns host arrays ``(p, u_n of p, iterations, eps)``."""
    wp, kn, dev = plan.wp, plan.kn, plan.dev
    n, nx, ny = p0.shape
    f64 = wp.float64

    def arr(a):
        return wp.array(np.ascontiguousarray(a, dtype=np.float64), dtype=f64, device=dev)

    force = int(force_mode)
    p, hs = arr(p0), arr(hcg)
    g, t, pold = (wp.zeros((n, nx, ny), dtype=f64, device=dev) for _ in range(3))
    sc0 = np.zeros((n, int(kn.NCG_SC)))
    sc0[:, 0], sc0[:, 1], sc0[:, 2], sc0[:, 4], sc0[:, 5] = target, dA, 1.0, 1.0, np.inf
    sc = arr(sc0)
    acc = wp.zeros((n, int(kn.NCG_ACC)), dtype=f64, device=dev)
    n_active = wp.zeros(1, dtype=wp.int32, device=dev)
    strips = (n, ny)
    check = 1 if dev.is_cpu else 8
    for it in range(int(max_iter)):
        acc.zero_()
        n_active.zero_()
        c = plan.apply(p)
        wp.launch(kn.ncg_gap, dim=strips, inputs=[c, hs, p, sc, force], outputs=[g, acc], device=dev)
        wp.launch(kn.ncg_center, dim=strips, inputs=[p, sc, force], outputs=[g, acc], device=dev)
        wp.launch(kn.ncg_direction, dim=strips, inputs=[p, g, sc, acc], outputs=[t], device=dev)
        c = plan.apply(t)
        wp.launch(kn.ncg_step_sums, dim=strips, inputs=[c, p, g, t, sc], outputs=[acc], device=dev)
        wp.launch(kn.ncg_update, dim=strips, inputs=[g, t, sc, acc, force], outputs=[p, pold], device=dev)
        wp.launch(kn.ncg_scale, dim=strips, inputs=[sc, force, pold], outputs=[p, acc], device=dev)
        wp.launch(kn.ncg_finish, dim=n, inputs=[acc, f64(tol)], outputs=[sc, n_active], device=dev)
        if ((it + 1) % check == 0 or it + 1 == max_iter) and int(n_active.numpy()[0]) == 0:
            break
    u = plan.apply(p).numpy()[:, :, :ny, 0].copy()
    s = sc.numpy()
    return p.numpy(), u, np.rint(s[:, 6]).astype(np.int64), s[:, 5]


def solve_normal(h, dx, dy, *, approach=None, N=None, G=None, nu=None, tol=1e-10, max_iter=None, x=None, y=None,
                 raise_on_failure=True, device=None, backend=None) -> NormalSolution:
    """Solve the discretised normal contact problem (Polonsky-Keer projected CG).

    Parameters
    ----------
    h : array (nx, ny) or (n, nx, ny)
        Undeformed distance [m] at the element centres (its minimum need not be 0).
    dx, dy : float or (n,)
        Element sizes [m].
    approach : float or (n,), optional
        Prescribed approach delta [m]; or
    N : float or (n,), optional
        Prescribed total normal force [N] (exactly one of the two).
    G, nu : float, optional
        Combined shear modulus [Pa] and Poisson ratio [-] of the (identical)
        bodies (None: the default steel, :data:`railwear.contact.STEEL`).
    tol : float
        Relative pressure change [-] at which the iteration stops.
    max_iter : int, optional
        CG iterations (default ``max(200, 4 sqrt(nx ny) + 100)``).
    x, y : arrays, optional
        Cell-centre coordinates (n, nx) and (n, ny) [m] (default: a centred grid).
    raise_on_failure : bool
        Raise :class:`railwear.ConvergenceError` where ``tol`` is not reached.
    device : Warp device, optional
        Device of the ``"device"`` backend (None: Warp's default device).
    backend : {None, "numpy", "device"}
        "numpy": the iteration on host arrays, products by scipy.fft; "device": every
        array on ``device``, products by Warp tile FFTs, the CG steps as kernels (also
        runs, slowly, on the CPU device); None: "device" on a CUDA device, else "numpy".
        The two give the same solution to the CG tolerance (``tests/test_numerical_normal.py``).

    Returns
    -------
    NormalSolution

    Raises
    ------
    ParameterError
        Bad shapes or values (NaN, non-positive cell sizes, both or neither of
        ``approach`` and ``N``, elastic constants out of range, an unknown backend or
        device).
    ContactError
        ``N <= 0`` or an approach that brings no element into contact (no load
        carried), or a contact that covers the whole edge of the grid.

    Warns
    -----
    ContactWarning
        The contact reaches the grid's edge (``edge_contact > 0``).
    """
    sol = normal_problem(h, dx, dy, approach=approach, N=N, G=G, nu=nu, tol=tol, max_iter=max_iter, x=x, y=y,
                         raise_on_failure=raise_on_failure, device=device, backend=backend)
    flag_edge_contact(sol.inside, "solve_normal")
    return sol


def gap_patch(h, dx, dy, N, *, x=None, y=None, G=None, nu=None, tol=1e-10, device=None, backend=None):
    """:func:`patch_from_gap` without the edge-contact warning."""
    sol = normal_problem(h, dx, dy, N=N, G=G, nu=nu, tol=tol, x=x, y=y, device=device, backend=backend)
    a, b = sol.equivalent_semi_axes()
    patch = Patch(x=sol.x, y=sol.y, dx=sol.dx, dy=sol.dy, inside=sol.inside, pressure=sol.pressure,
                  a=a, b=b, N=sol.N)
    return patch, sol


def patch_from_gap(h, dx, dy, N, *, x=None, y=None, G=None, nu=None, tol=1e-10, device=None, backend=None):
    """Solve the normal problem on an undeformed distance and return ``(Patch, NormalSolution)``.

    ``h`` (nx, ny) or (n, nx, ny) [m], cells ``dx, dy`` [m], force ``N`` [N],
    optional cell-centre coordinates ``x, y`` [m], elastic constants ``G`` [Pa],
    ``nu`` [-] (None: the default steel), the CG tolerance ``tol`` and the ``device`` and
    ``backend`` of :func:`solve_normal`. The
    Patch's ``a``, ``b`` are the semi-axes of the ellipse with the same area
    and second moments as the computed contact. Warns (ContactWarning) where
    the contact reaches the grid's edge.
    """
    patch, sol = gap_patch(h, dx, dy, N, x=x, y=y, G=G, nu=nu, tol=tol, device=device, backend=backend)
    flag_edge_contact(sol.inside, "patch_from_gap")
    return patch, sol

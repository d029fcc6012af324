"""Kalker's exact theory of rolling contact, discretised as in CONTACT, for
quasi-identical bodies (normal and tangential problems decoupled).

Normal problem (:func:`solve_normal`)
    On a rectangular grid of uniform elements, find the pressure ``p >= 0``
    with deformed gap ``e = h - delta + u_n >= 0`` and ``p e = 0``, for a
    prescribed approach ``delta`` or total force ``N``. Method: projected
    conjugate gradients with an active set (Polonsky & Keer 1999, Wear
    231:206-219), products with the influence matrix by DC-FFT
    (:mod:`railwear.contact.influence`), batched over patches. Stopping test:
    relative pressure change ``sum|p_k - p_{k-1}| / sum p_k < tol``; the
    gap residual on the contact area and the penetration outside it are
    reported in ``info``.

Tangential steady rolling (:func:`exact`)
    Traction ``p_t`` on the contact area with, per element ``I``,
    ``s_I = w_I + (u_I - u_I')/dq``, ``dq = dx``, ``u_I'`` the displacement at
    the element on the leading side (x + dx) (exact_theory.md), rigid slip
    ``w = (xi - phi y, eta + phi x)``, Coulomb's law ``|p_t| <= mu p_n``, stick
    ``s = 0``, slip ``p_t = -mu p_n s/|s|``. Method: semi-smooth Newton on the
    projection form of Coulomb's law (Alart & Curnier 1991),
    ``F(p) = p - Proj_{|q| <= mu pn}(p - r s(p)) = 0`` with the element scaling
    ``r = 2/(Dxx + Dyy)`` (D the self-influence of the rolling operator); each
    Newton step is solved by restarted GMRES whose products with the influence
    matrix are batched DC-FFTs (O(N log N)), right-preconditioned by the exact
    inverse of the strip-bidiagonal near field of the Jacobian (one Warp
    kernel thread marches each strip from the leading to the trailing edge),
    then a backtracking line search on ``||F||``. Stopping test:
    ``max_I |F_I| <= tol mu max(pn)`` per patch (``F = 0`` iff every element
    satisfies the stick or slip conditions exactly).

Local power density: the upwind slip of the discretised problem paired with
the element tractions sums to only 0.86-0.94 of the global power
``-V (xi Fx + eta Fy + phi Mz)`` on 40-100 cells (as CONTACT's manual reports
for its own output). The slip reported in the solution is the centred slip
``w_I + (u_{I-e} - u_{I+e})/(2 dx)`` at the element centre (second order);
the centred rolling operator is antisymmetric, so ``sum q.s dA`` equals
``sum q.w dA`` = the global power exactly, apart from the few cells (in or
beside the stick zone) where the centred slip would pair to a negative power
and is set to zero (changes the sum by ~1e-5 relative). Inside the stick zone
the reported slip is small but not zero (O(dx) of the centred difference);
``slip`` flags the stick/slip division of the solver.
The upwind slip is in ``info["slip_upwind"]``.

Discretisation detail taken from CONTACT: the spin part of the rigid slip is
evaluated at ``x + dq/6`` (``spin_offset``; 0 gives the element centre).

Backends: on the CPU the FFT products use scipy.fft and the preconditioner
march is a Warp kernel; on a CUDA device (``backend="device"``) everything
stays on the device: DC-FFT products with Warp tile FFTs (power-of-two padded
grids), element kernels, and batched GMRES vector kernels (classical
Gram-Schmidt, twice); only per-patch scalars travel to the host.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ContactError, ConvergenceError, ParameterError
from .influence import ConvolutionPlan, _device_fft_sizes
from .patch import Patch, PatchSolution

_ETA = [0.3, 1e-6, 0.3]   # inexact Newton: GMRES rtol = clip(0.3 * residual, 1e-6, 0.3)
__all__ = ["NormalSolution", "solve_normal", "exact", "shift", "hertz_gap", "patch_from_gap", "gap_from_distance"]


# ---------------------------------------------------------------------------
# input helpers
# ---------------------------------------------------------------------------
def _as_batch(a, name, ndim):
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == ndim - 1:
        a = a[None]
    if a.ndim != ndim:
        raise ContactError(f"{name} must have {ndim - 1} or {ndim} dimensions (got shape {a.shape})")
    if not np.all(np.isfinite(a)):
        raise ContactError(f"{name} contains NaN or inf; pass finite values")
    return a


def _per_patch(v, n, name, positive=True):
    v = np.asarray(v, dtype=np.float64)
    try:
        v = np.broadcast_to(v, (n,)).copy()
    except ValueError as exc:
        raise ContactError(f"{name} must be a scalar or have shape ({n},) (got {v.shape})") from exc
    if not np.all(np.isfinite(v)) or (positive and np.any(v <= 0.0)):
        raise ContactError(f"{name} must be finite and > 0 (got {v})")
    return v


def _check_elastic(G, nu):
    if not (np.isfinite(G) and G > 0):
        raise ParameterError(f"shear modulus G must be > 0 Pa (got {G})")
    if not (0.0 <= nu < 0.5):
        raise ParameterError(f"Poisson ratio nu must lie in [0, 0.5) (got {nu})")


# ---------------------------------------------------------------------------
# normal problem
# ---------------------------------------------------------------------------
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
    gap_residual : ndarray (n,) max |gap| on the contact / max(h) [-]
    penetration : ndarray (n,) max(-gap, 0) outside the contact / max(h) [-]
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


def _grid_coords(nx, ny, dx, dy, x=None, y=None):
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


def solve_normal(h, dx, dy, *, approach=None, N=None, G=8.203e10, nu=0.28, tol=1e-10,
                 max_iter=None, x=None, y=None, raise_on_failure=True) -> NormalSolution:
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
    G, nu : combined shear modulus [Pa] and Poisson ratio of the (identical) bodies.
    tol : relative pressure change at which the iteration stops.
    x, y : optional cell-centre coordinates (n, nx) and (n, ny) [m] (default: centred grid).
    """
    _check_elastic(G, nu)
    h = _as_batch(h, "h", 3)
    n, nx, ny = h.shape
    dx = _per_patch(dx, n, "dx")
    dy = _per_patch(dy, n, "dy")
    if (approach is None) == (N is None):
        raise ContactError("pass exactly one of approach= (m) or N= (N) to solve_normal")
    force_mode = N is not None
    if force_mode:
        Nt = _per_patch(N, n, "N")
    else:
        delta = _per_patch(approach, n, "approach", positive=False)
        if np.all(h.min(axis=(1, 2)) - delta >= 0):
            raise ContactError("the approach does not bring the bodies into contact (min h >= approach); increase it")
    if max_iter is None:
        max_iter = max(200, 4 * int(np.sqrt(nx * ny)) + 100)
    plan = ConvolutionPlan.build(nx, ny, dx, dy, G, nu, extend_x=False, tangential=False)
    dA = (dx * dy)[:, None, None]
    hmin = h.min(axis=(1, 2), keepdims=True)
    hs = h - hmin                         # shift: only differences matter in force mode
    hscale = np.maximum(hs.max(axis=(1, 2)), 1e-300)
    if force_mode:
        p = np.broadcast_to((Nt / (nx * ny * dx * dy))[:, None, None], h.shape).copy()
        gtarget = np.zeros(n)
    else:
        # start from the pressure of the rigid overlap (diagonal scaling)
        ov = np.maximum(delta[:, None, None] - h, 0.0)
        p = ov / plan.k0[:, 0][:, None, None] * 0.25
        gtarget = delta
    t = np.zeros_like(p)
    Gold = np.ones(n)
    dflag = np.zeros(n, dtype=bool)
    iters = np.zeros(n, dtype=np.int64)
    eps = np.full(n, np.inf)
    active = np.ones(n, dtype=bool)

    def bsum(a):
        return a.sum(axis=(1, 2))

    for it in range(max_iter):
        u = plan.normal(p)
        gap = u + (hs if force_mode else h)
        Ic = p > 0.0
        nc = np.maximum(bsum(Ic), 1)
        if force_mode:
            gbar = bsum(np.where(Ic, gap, 0.0)) / nc
            gap = gap - gbar[:, None, None]
        else:
            gap = gap - gtarget[:, None, None]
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
            p = p * (Nt / (bsum(p) * dA[:, 0, 0]))[:, None, None]
        ps = np.maximum(bsum(p), 1e-300)
        eps_now = bsum(np.abs(p - pold)) / ps
        eps = np.where(active, eps_now, eps)
        iters = iters + active
        active = active & (eps > tol)
        if not active.any():
            break

    # final gap, approach and residuals
    u = plan.normal(p)
    inside = p > 0.0
    nc = np.maximum(bsum(inside), 1)
    if force_mode:
        delta_out = bsum(np.where(inside, u + hs, 0.0)) / nc + hmin[:, 0, 0]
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
    xg, yg = _grid_coords(nx, ny, dx, dy, x, y)
    return NormalSolution(
        x=xg, y=yg, dx=dx, dy=dy, pressure=p, inside=inside, gap=gapf, approach=delta_out,
        N=bsum(p) * dx * dy, area=bsum(inside) * dx * dy, iterations=iters, residual=eps,
        gap_residual=gres, penetration=pen,
    )


# ---------------------------------------------------------------------------
# Hertz helpers (self-contained; railwear.contact.normal.hertz is the public one)
# ---------------------------------------------------------------------------
def _hertz_curvatures(a, b, N, G, nu):
    """Combined half-curvatures (A along x, B along y) [1/m] of a Hertz contact
    with semi-axes a (x), b (y) under force N (hertz_reference.md formulas)."""
    from scipy.special import ellipe, ellipk

    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    Estar = G / (1.0 - nu)
    g = np.minimum(a, b) / np.maximum(a, b)
    m = 1.0 - g * g                   # scipy uses the parameter m = k^2
    K = ellipk(m)
    E = ellipe(m)
    c = np.sqrt(a * b)
    rho = 4.0 * np.pi * c ** 3 * Estar * np.sqrt(g) / (3.0 * N * E)
    ssum = 2.0 / rho                  # A + B
    ratio = np.where(g < 1.0, (E / g ** 2 - K) / np.where(K - E > 0, K - E, 1.0), 1.0)  # max/min curvature
    cmin = ssum / (1.0 + ratio)
    cmax = ssum - cmin
    # the larger semi-axis lies along the smaller curvature
    A = np.where(a >= b, cmin, cmax)
    B = np.where(a >= b, cmax, cmin)
    return A, B


def hertz_gap(patch: Patch, *, G=8.203e10, nu=0.28):
    """Undeformed distance ``A x^2 + B y^2`` [m] (n, nx, ny) on the patch grid, with
    A, B the curvatures of the Hertz contact with the patch's a, b, N."""
    A, B = _hertz_curvatures(patch.a, patch.b, patch.N, G, nu)
    return A[:, None, None] * patch.x[:, :, None] ** 2 + B[:, None, None] * patch.y[:, None, :] ** 2


def patch_from_gap(h, dx, dy, N, *, x=None, y=None, G=8.203e10, nu=0.28, tol=1e-10):
    """Solve the normal problem on an undeformed distance and return ``(Patch, NormalSolution)``.

    The Patch's ``a``, ``b`` are the semi-axes of the ellipse with the same
    area and second moments as the computed contact."""
    sol = solve_normal(h, dx, dy, N=N, G=G, nu=nu, tol=tol, x=x, y=y)
    a, b = sol.equivalent_semi_axes()
    patch = Patch(x=sol.x, y=sol.y, dx=sol.dx, dy=sol.dy, inside=sol.inside, pressure=sol.pressure,
                  a=a, b=b, N=sol.N)
    return patch, sol


def _hertz_pressure(patch: Patch):
    p0 = 1.5 * patch.N / (np.pi * patch.a * patch.b)
    X = patch.x[:, :, None] / patch.a[:, None, None]
    Y = patch.y[:, None, :] / patch.b[:, None, None]
    return p0[:, None, None] * np.sqrt(np.maximum(1.0 - X * X - Y * Y, 0.0))


# ---------------------------------------------------------------------------
# tangential steady rolling
# ---------------------------------------------------------------------------
def _creepage(creepage, n):
    c = np.asarray(creepage, dtype=np.float64)
    if c.ndim == 1:
        c = c[None]
    if c.shape[-1] != 3 or c.ndim != 2:
        raise ContactError(f"creepage must have shape (3,) or (n, 3) = (xi, eta, phi) (got {c.shape})")
    if not np.all(np.isfinite(c)):
        raise ContactError("creepage contains NaN or inf")
    if c.shape[0] == 1 and n > 1:
        c = np.repeat(c, n, axis=0)
    if c.shape[0] != n:
        raise ContactError(f"creepage has {c.shape[0]} rows for {n} patches")
    return c


class _Operator:
    """Batched steady-rolling operator ``B p = (u_I - u_I')/dq`` on the masked grid,
    with the element quantities of the semi-smooth Newton method."""

    def __init__(self, plan, dx, inside, mode="rolling"):
        self.plan = plan
        self.inv_dx = (1.0 / dx)[:, None, None]
        self.inside = inside
        self.count = 0
        self.mode = mode

    def B(self, px, py):
        self.count += 1
        m = self.inside
        ux, uy = self.plan.tangential(np.where(m, px, 0.0), np.where(m, py, 0.0))
        if self.mode == "shift":                 # transient shift from the unloaded state: s = W + u
            return ux[:, 1:-1], uy[:, 1:-1]
        return (ux[:, 1:-1] - ux[:, 2:]) * self.inv_dx, (uy[:, 1:-1] - uy[:, 2:]) * self.inv_dx


def _project(zx, zy, g):
    zn = np.hypot(zx, zy)
    f = np.where(zn > g, g / np.where(zn > 0, zn, 1.0), 1.0)
    return zx * f, zy * f, zn


def _givens_column(H, cs, sn, g, k):
    """Batched GMRES least-squares update of Hessenberg column k (in place): apply
    the previous Givens rotations to H[:, :, k], then the new one that zeroes
    H[:, k + 1, k], also to the rotated right-hand side g."""
    for i in range(k):
        t1 = cs[:, i] * H[:, i, k] + sn[:, i] * H[:, i + 1, k]
        t2 = -sn[:, i] * H[:, i, k] + cs[:, i] * H[:, i + 1, k]
        H[:, i, k], H[:, i + 1, k] = t1, t2
    den = np.hypot(H[:, k, k], H[:, k + 1, k])
    den = np.where(den > 0, den, 1.0)
    cs[:, k] = H[:, k, k] / den
    sn[:, k] = H[:, k + 1, k] / den
    H[:, k, k] = cs[:, k] * H[:, k, k] + sn[:, k] * H[:, k + 1, k]
    H[:, k + 1, k] = 0.0
    g[:, k + 1] = -sn[:, k] * g[:, k]
    g[:, k] = cs[:, k] * g[:, k]


def _back_substitute(H, g, kk):
    """Batched upper-triangular solve H[:, :kk, :kk] y = g[:, :kk] (0 where a pivot is 0)."""
    y = np.zeros((H.shape[0], kk))
    for i in range(kk - 1, -1, -1):
        acc = g[:, i] - np.einsum("nj,nj->n", H[:, i, i + 1:kk], y[:, i + 1:kk])
        hii = H[:, i, i]
        y[:, i] = np.where(hii != 0, acc / np.where(hii != 0, hii, 1.0), 0.0)
    return y


def _backtrack(active, fnorm, trial, take, tries=6):
    """Batched backtracking line search on ||F|| (Armijo factor 1e-4, halving).

    ``trial(alpha)`` evaluates the steps alpha (0 for inactive patches) and returns
    their residual norms; ``take(mask, ls)`` keeps the trial of the patches in mask
    (called at every try ``ls``); the last try is taken as it stands. Returns the
    updated norms."""
    alpha = np.where(active, 1.0, 0.0)
    accepted = ~active
    for ls in range(tries):
        nn = trial(alpha)
        ok = (~accepted) & (nn <= (1.0 - 1e-4 * alpha) * fnorm)
        mask = ok | ((~accepted) & (ls == tries - 1))
        take(mask, ls)
        fnorm = np.where(mask, nn, fnorm)
        accepted = accepted | mask
        if accepted.all():
            break
        alpha = np.where(accepted, alpha, 0.5 * alpha)
    return fnorm


def _gmres(matvec, precond, b, x0, rtol, m, max_restarts):
    """Right-preconditioned restarted GMRES, batched over the first axis.

    b, x0: (n, L). Converges per patch when ||b - A x|| <= rtol * ||b||.
    Returns (x, iterations, relative residual)."""
    n, L = b.shape
    x = x0.copy()
    bn = np.maximum(np.linalg.norm(b, axis=1), 1e-300)
    its = np.zeros(n, dtype=np.int64)
    rel = np.ones(n)
    for _restart in range(max_restarts):
        r = b - matvec(x)
        beta = np.linalg.norm(r, axis=1)
        rel = beta / bn
        act = rel > rtol
        if not act.any():
            break
        V = np.zeros((m + 1, n, L))
        Z = np.zeros((m, n, L))
        H = np.zeros((n, m + 1, m))
        cs = np.zeros((n, m)); sn = np.zeros((n, m))
        gvec = np.zeros((n, m + 1)); gvec[:, 0] = beta
        V[0] = r / np.where(beta > 0, beta, 1.0)[:, None]
        kdone = 0
        for k in range(m):
            Z[k] = precond(V[k])
            wv = matvec(Z[k])
            for i in range(k + 1):
                hik = np.einsum("nl,nl->n", wv, V[i])
                H[:, i, k] = hik
                wv -= hik[:, None] * V[i]
            hn = np.linalg.norm(wv, axis=1)
            H[:, k + 1, k] = hn
            V[k + 1] = wv / np.where(hn > 0, hn, 1.0)[:, None]
            _givens_column(H, cs, sn, gvec, k)
            its += act
            kdone = k + 1
            resk = np.abs(gvec[:, k + 1]) / bn
            act = act & (resk > rtol)
            if not act.any():
                break
        # back substitution (batched upper-triangular solve)
        kk = kdone
        y = _back_substitute(H, gvec, kk)
        x = x + np.einsum("kn,knl->nl", y.T, Z[:kk])
    r = b - matvec(x)
    rel = np.linalg.norm(r, axis=1) / bn
    return x, its, rel


def _element_inputs(x, y, pn, creep, mu, D):
    """Per-element data of both tangential solvers: contact mask, rigid slip
    ``(wx, wy) = (xi - phi y, eta + phi x)``, traction bound ``g = mu pn``, its
    per-patch maximum, and the element scaling ``r = 2/(Dxx + Dyy)`` of the
    Coulomb residual (D: the near-field diagonal, (n, 2))."""
    inside = pn > 0.0
    xi, eta, phi = creep[:, 0], creep[:, 1], creep[:, 2]
    wx = np.broadcast_to(xi[:, None, None] - phi[:, None, None] * y[:, None, :], pn.shape).copy()
    wy = np.broadcast_to(eta[:, None, None] + phi[:, None, None] * x[:, :, None], pn.shape).copy()
    g = mu[:, None, None] * pn
    gscale = np.maximum(g.max(axis=(1, 2)), 1e-300)
    rr = np.broadcast_to((2.0 / (D[:, 0] + D[:, 1]))[:, None, None], pn.shape).copy()
    return inside, wx, wy, g, gscale, rr


def _solve_tangential(x, y, dx, dy, pn, creep, mu, G, nu, *, tol, max_iter, gmres_m, device, backend="warp",
                      mode="rolling"):
    """Semi-smooth Newton (Alart-Curnier projection form) with preconditioned GMRES.

    Unknown: the traction p on the contact elements. With s(p) = w + B p and
    the element scaling r = 2/(Dxx + Dyy) (D the diagonal of B), the Coulomb
    conditions are F(p) = p - Proj_{|q| <= mu pn}(p - r s(p)) = 0. Each Newton
    step solves J dp = -F by GMRES (FFT products; right preconditioner: the
    exact inverse of the strip-bidiagonal near field of J, applied by one
    Warp march per strip), followed by a backtracking line search on ||F||.
    """
    from .._warp import get_device, warp
    from ..kernels import normal as kn

    wp = warp()
    dev = get_device(device)
    n, nx, ny = pn.shape
    plan = ConvolutionPlan.build(nx, ny, dx, dy, G, nu, extend_x=True, tangential=True)
    K = plan.kline
    D = (K[:, 0] - K[:, 1]) / dx[:, None]          # (n, 2): Dxx, Dyy
    if mode == "shift":
        D = K[:, 0].copy()                          # self-influence of the shift operator
        backend = "numpy"                           # (the Warp march kernel assumes rolling)
    inside, wx, wy, g, gscale, rr = _element_inputs(x, y, pn, creep, mu, D)
    op = _Operator(plan, dx, inside, mode)
    shp = (n, 2, nx, ny)
    L = 2 * nx * ny

    f64 = wp.float64
    st_w = wp.zeros(pn.shape, dtype=wp.int32, device=dev)
    zx_w = wp.zeros(pn.shape, dtype=f64, device=dev)
    zy_w = wp.zeros(pn.shape, dtype=f64, device=dev)
    ka_w = wp.zeros(pn.shape, dtype=f64, device=dev)
    r_w = wp.array(rr, dtype=f64, device=dev)
    d_w = wp.array(np.ascontiguousarray(D), dtype=f64, device=dev)
    v_w = wp.zeros(shp, dtype=f64, device=dev)
    o_w = wp.zeros(shp, dtype=f64, device=dev)

    def residual(px, py):
        bx, by = op.B(px, py)
        sx, sy = wx + bx, wy + by
        zx, zy = px - rr * sx, py - rr * sy
        qx, qy, zn = _project(zx, zy, g)
        Fx = np.where(inside, px - qx, px)
        Fy = np.where(inside, py - qy, py)
        return Fx, Fy, zx, zy, zn, sx, sy

    px = np.zeros(pn.shape)
    py = np.zeros(pn.shape)
    Fx, Fy, zx, zy, zn, sx, sy = residual(px, py)
    fnorm = np.sqrt((Fx ** 2 + Fy ** 2).sum(axis=(1, 2)))
    res = np.max(np.hypot(Fx, Fy), axis=(1, 2)) / gscale
    newton = np.zeros(n, dtype=np.int64)
    lin_its = np.zeros(n, dtype=np.int64)
    history = [float(res.max())]
    active = res > tol
    for it in range(max_iter):
        if not active.any():
            break
        slipm = inside & (zn > g)
        stickm = inside & ~slipm
        state = np.where(stickm, 1, np.where(slipm, 2, 0)).astype(np.int32)
        zs = np.where(zn > 0, zn, 1.0)
        ex, ey = zx / zs, zy / zs
        kap = np.where(slipm, g / zs, 0.0)
        st_w.assign(state)
        zx_w.assign(ex)
        zy_w.assign(ey)
        ka_w.assign(kap)

        def matvec(vflat):
            v = vflat.reshape(shp)
            vx, vy = v[:, 0], v[:, 1]
            bx, by = op.B(vx, vy)
            # slip rows: v - kappa P (v - r B v)
            tx, ty = vx - rr * bx, vy - rr * by
            dot = ex * tx + ey * ty
            ptx, pty = tx - dot * ex, ty - dot * ey
            ox = np.where(stickm, rr * bx, np.where(slipm, vx - kap * ptx, vx))
            oy = np.where(stickm, rr * by, np.where(slipm, vy - kap * pty, vy))
            return np.stack([ox, oy], axis=1).reshape(n, L)

        def precond_numpy(vflat):
            v = vflat.reshape(shp)
            out = np.empty_like(v)
            dxx, dyy = D[:, 0][:, None], D[:, 1][:, None]
            for i in range(nx - 1, -1, -1):
                vx, vy = v[:, 0, i], v[:, 1, i]
                if i + 1 < nx and mode == "rolling":
                    lead = state[:, i + 1] > 0
                    lx = np.where(lead, out[:, 0, i + 1], 0.0)
                    ly = np.where(lead, out[:, 1, i + 1], 0.0)
                else:
                    lx = ly = np.zeros_like(vx)
                st = state[:, i]
                ri, ka, exx, eyy = rr[:, i], kap[:, i], ex[:, i], ey[:, i]
                p11, p12, p22 = 1 - exx * exx, -exx * eyy, 1 - eyy * eyy
                m11 = 1 - ka * p11 + ka * ri * p11 * dxx
                m12 = -ka * p12 + ka * ri * p12 * dyy
                m21 = -ka * p12 + ka * ri * p12 * dxx
                m22 = 1 - ka * p22 + ka * ri * p22 * dyy
                bx = vx + ka * ri * (p11 * dxx * lx + p12 * dyy * ly)
                by = vy + ka * ri * (p12 * dxx * lx + p22 * dyy * ly)
                det = m11 * m22 - m12 * m21
                sx_ = (m22 * bx - m12 * by) / det
                sy_ = (m11 * by - m21 * bx) / det
                out[:, 0, i] = np.where(st == 1, vx / (ri * dxx) + lx, np.where(st == 2, sx_, vx))
                out[:, 1, i] = np.where(st == 1, vy / (ri * dyy) + ly, np.where(st == 2, sy_, vy))
            return out.reshape(n, L)

        def precond(vflat):
            if backend == "numpy":
                return precond_numpy(vflat)
            v_w.assign(vflat.reshape(shp))
            wp.launch(kn.precond_march, dim=(n, ny), inputs=[v_w, st_w, zx_w, zy_w, ka_w, r_w, d_w],
                      outputs=[o_w], device=dev)
            return o_w.numpy().reshape(n, L).copy()

        rhs = -np.stack([Fx, Fy], axis=1).reshape(n, L)
        rhs[~active] = 0.0
        eta_k = float(np.clip(_ETA[0] * res[active].max(), _ETA[1], _ETA[2]))
        dp, its, _rel = _gmres(matvec, precond, rhs, np.zeros_like(rhs), eta_k, gmres_m, 4)
        lin_its += its
        dp = dp.reshape(shp)
        # backtracking line search on ||F||_2 (per patch)
        cur = {}
        new = {"px": px, "py": py}

        def trial(alpha):
            tx = px + alpha[:, None, None] * dp[:, 0]
            ty = py + alpha[:, None, None] * dp[:, 1]
            nF = residual(tx, ty)
            cur.update(tx=tx, ty=ty, nF=nF)
            return np.sqrt((nF[0] ** 2 + nF[1] ** 2).sum(axis=(1, 2)))

        def take(mask, ls):
            m3 = mask[:, None, None]
            new["px"] = np.where(m3, cur["tx"], new["px"])
            new["py"] = np.where(m3, cur["ty"], new["py"])
            if ls == 0:
                new["F"] = [np.array(a) for a in cur["nF"]]
            new["F"] = [np.where(m3, a, b) for a, b in zip(cur["nF"], new["F"])]

        fnorm = _backtrack(active, fnorm, trial, take)
        px, py = new["px"], new["py"]
        Fx, Fy, zx, zy, zn, sx, sy = new["F"]
        newton += active
        res = np.max(np.hypot(Fx, Fy), axis=(1, 2)) / gscale
        history.append(float(res.max()))
        active = res > tol
    n_products = [op.count]
    flag = inside & (zn > g)
    info = dict(newton_iterations=newton, gmres_iterations=lin_its, products=np.full(n, n_products[0]))
    return plan, px, py, flag, newton, res, history, wx, wy, info


def _solve_tangential_device(x, y, dx, dy, pn, creep, mu, G, nu, *, tol, max_iter, gmres_m, device):
    """The same semi-smooth Newton / GMRES method with every array on a Warp
    device (meant for CUDA): tile-FFT products (DeviceRollingPlan, kernels'
    spectra built on the device), element kernels that read the product's field
    rows directly, batched classical Gram-Schmidt (twice) for the Arnoldi basis
    with the projections kept on the device. One small readback per GMRES
    iteration (the Hessenberg column of every patch) and two per residual."""
    from .._warp import get_device, warp
    from ..kernels import normal as kn
    from .influence import DeviceRollingPlan, influence_coefficients

    wp = warp()
    dev = get_device(device)
    f64 = wp.float64
    n, nx, ny = pn.shape
    L = 2 * nx * ny
    shp = (n, 2, nx, ny)
    dplan = DeviceRollingPlan(nx, ny, dx, dy, G, nu, dev)
    # near-field diagonal of the rolling operator: (Kxx, Kyy) at offsets 0 and 1 along x
    Gb = np.broadcast_to(np.asarray(G, dtype=np.float64), (n,))[:, None]
    nub = np.broadcast_to(np.asarray(nu, dtype=np.float64), (n,))[:, None]
    _, kxx, kyy, _ = influence_coefficients(np.array([[0, 1]]), 0, dx[:, None], dy[:, None], Gb, nub)
    D = np.stack([kxx[:, 0] - kxx[:, 1], kyy[:, 0] - kyy[:, 1]], axis=1) / dx[:, None]
    inside, wx, wy, g, gscale, rr = _element_inputs(x, y, pn, creep, mu, D)

    def arr(a, dt=f64):
        return wp.array(np.ascontiguousarray(a), dtype=dt, device=dev)

    def zeros(s, dt=f64):
        return wp.zeros(s, dtype=dt, device=dev)

    ins_w, wx_w, wy_w, g_w, r_w = arr(inside.astype(np.int32), wp.int32), arr(wx), arr(wy), arr(g), arr(rr)
    d_w = arr(D)
    idx = dplan.inv_dx
    p = zeros((n, L)); trial = zeros((n, L)); dp = zeros((n, L))
    F = zeros((n, L)); w = zeros((n, L))
    st_w = zeros(pn.shape, wp.int32); ex_w = zeros(pn.shape); ey_w = zeros(pn.shape); ka_w = zeros(pn.shape)
    st2 = zeros(pn.shape, wp.int32); ex2 = zeros(pn.shape); ey2 = zeros(pn.shape); ka2 = zeros(pn.shape)
    F2 = zeros((n, L))
    sumsq = zeros(n); fmax = zeros((n, ny))
    m = int(gmres_m)
    V = zeros((m + 1, n, L)); Z = zeros((m, n, L))
    hb = zeros((3, n, m + 1))            # CGS pass 1, pass 2, squared norm: one readback
    vec_w = zeros((n,))
    yv_w = zeros((n, m))
    nseg = 256

    def v4(a):
        return a.reshape(shp)

    def residual(src, Fd, st, e0, e1, ka):
        cb = dplan.apply(v4(src), ins_w)
        wp.launch(kn.ssn_residual, dim=pn.shape, inputs=[v4(src), cb, idx, wx_w, wy_w, g_w, r_w, ins_w],
                  outputs=[v4(Fd), st, e0, e1, ka], device=dev)
        sumsq.zero_()
        wp.launch(kn.strip_norms, dim=(n, ny), inputs=[v4(Fd)], outputs=[sumsq, fmax], device=dev)
        return np.sqrt(sumsq.numpy()), fmax.numpy().max(axis=1) / gscale

    def dots(Vs, nv, vec, out):
        wp.launch(kn.multi_dot, dim=(n, nv, nseg), inputs=[Vs, vec, nseg], outputs=[out], device=dev)

    def per_patch(a):
        vec_w.assign(np.ascontiguousarray(a, dtype=np.float64))
        return vec_w

    def jac(src, dst):
        cb = dplan.apply(v4(src), ins_w)
        wp.launch(kn.jacobian_elements, dim=pn.shape, inputs=[v4(src), cb, idx, st_w, ex_w, ey_w, ka_w, r_w],
                  outputs=[v4(dst)], device=dev)

    def precond(src, dst):
        wp.launch(kn.precond_march, dim=(n, ny), inputs=[v4(src), st_w, ex_w, ey_w, ka_w, r_w, d_w],
                  outputs=[v4(dst)], device=dev)

    fnorm, res = residual(p, F, st_w, ex_w, ey_w, ka_w)
    newton = np.zeros(n, dtype=np.int64)
    lin_its = np.zeros(n, dtype=np.int64)
    history = [float(res.max())]
    active = res > tol
    w3 = w.reshape((1, n, L))
    for _it in range(max_iter):
        if not active.any():
            break
        # GMRES(m) on J dp = -F, x0 = 0, right preconditioning, CGS2 orthogonalisation
        eta_k = float(np.clip(_ETA[0] * res[active].max(), _ETA[1], _ETA[2]))
        beta = fnorm * active
        bsafe = np.where(beta > 0, beta, 1.0)
        wp.launch(kn.scale_rows, dim=(n, L), inputs=[F, per_patch(-active.astype(np.float64) / bsafe)],
                  outputs=[V[0]], device=dev)
        H = np.zeros((n, m + 1, m))
        cs = np.zeros((n, m)); sn = np.zeros((n, m))
        gv = np.zeros((n, m + 1)); gv[:, 0] = beta
        act = active.copy()
        kk = 0
        for k in range(m):
            precond(V[k], Z[k])
            jac(Z[k], w)
            hb.zero_()
            dots(V, k + 1, w, hb[0])
            wp.launch(kn.multi_axpy, dim=(n, L), inputs=[V, hb[0], k + 1, f64(-1.0)], outputs=[w], device=dev)
            dots(V, k + 1, w, hb[1])
            wp.launch(kn.multi_axpy, dim=(n, L), inputs=[V, hb[1], k + 1, f64(-1.0)], outputs=[w], device=dev)
            dots(w3, 1, w, hb[2])
            wp.launch(kn.normalize_rows, dim=(n, L), inputs=[w, hb[2]], outputs=[V[k + 1]], device=dev)
            hh = hb.numpy()
            H[:, : k + 1, k] = hh[0, :, : k + 1] + hh[1, :, : k + 1]
            H[:, k + 1, k] = np.sqrt(np.maximum(hh[2, :, 0], 0.0))
            _givens_column(H, cs, sn, gv, k)
            lin_its += act
            kk = k + 1
            act = act & (np.abs(gv[:, k + 1]) > eta_k * bsafe)
            if not act.any():
                break
        yv = _back_substitute(H, gv, kk)
        yv_w.assign(np.ascontiguousarray(np.pad(yv, ((0, 0), (0, m - kk)))))
        dp.zero_()
        wp.launch(kn.multi_axpy, dim=(n, L), inputs=[Z, yv_w, kk, f64(1.0)], outputs=[dp], device=dev)

        # backtracking line search on ||F||
        def trial_norm(alpha):
            wp.launch(kn.axpy_rows, dim=(n, L), inputs=[p, dp, per_patch(alpha)], outputs=[trial], device=dev)
            return residual(trial, F2, st2, ex2, ey2, ka2)[0]

        def take(mask, ls):
            if mask.any():
                wp.launch(kn.select_rows, dim=(n, L), inputs=[arr(mask.astype(np.int32), wp.int32), trial],
                          outputs=[p], device=dev)

        _backtrack(active, fnorm, trial_norm, take)
        fnorm, res = residual(p, F, st_w, ex_w, ey_w, ka_w)
        newton += active
        history.append(float(res.max()))
        active = res > tol
    ph = p.numpy().reshape(shp)
    flag = st_w.numpy() == 2
    info = dict(newton_iterations=newton, gmres_iterations=lin_its, products=np.full(n, dplan.count))
    # the final state stays on the device for the solution's slip fields (_finish)
    dplan.final = dict(p=v4(p), state=st_w, inside=ins_w, wx=wx_w, wy=wy_w, g=g_w)
    return dplan, ph[:, 0].copy(), ph[:, 1].copy(), flag, newton, res, history, wx, wy, info


def _slip_fields_host(patch, pn, V, mu, plan, px, py, flag, wx, wy, wy_c):
    """Slip velocities, power density, forces and the residual checks of the final
    tractions (host arrays; ``plan`` a ConvolutionPlan; ``flag`` the slip area)."""
    inside = pn > 0.0
    ux, uy = plan.tangential(px, py)
    inv = (1.0 / patch.dx)[:, None, None]
    sux = wx + (ux[:, 1:-1] - ux[:, 2:]) * inv          # upwind slip (the discretised problem)
    suy = wy + (uy[:, 1:-1] - uy[:, 2:]) * inv
    scx = wx + (ux[:, :-2] - ux[:, 2:]) * (0.5 * inv)    # centred slip at the element centre
    scy = wy_c + (uy[:, :-2] - uy[:, 2:]) * (0.5 * inv)
    Vb = V[:, None, None]
    # centred slip inside the contact; where its pairing with the traction would give a
    # (tiny, O(dx)) negative power -- stick cells, or slip cells beside the stick zone --
    # it is set to zero, so that power_density = -(q . s) >= 0 holds everywhere
    keep = inside & (px * scx + py * scy <= 0.0)
    sx = np.where(keep, scx, 0.0) * Vb
    sy = np.where(keep, scy, 0.0) * Vb
    g = mu[:, None, None] * pn
    smag = np.hypot(sux, suy)
    dirx = px + g * sux / np.where(smag > 0, smag, 1.0)
    diry = py + g * suy / np.where(smag > 0, smag, 1.0)
    return dict(
        sx=sx, sy=sy, power=-(px * sx + py * sy),
        slip_upwind=np.stack([sux, suy], axis=-1) * V[:, None, None, None],
        sums=np.stack([px.sum(axis=(1, 2)), py.sum(axis=(1, 2)),
                       (patch.x[:, :, None] * py - patch.y[:, None, :] * px).sum(axis=(1, 2))], axis=1),
        n_inside=inside.sum(axis=(1, 2)), n_stick=(inside & ~flag).sum(axis=(1, 2)),
        stick_max=np.max(np.where(inside & ~flag, smag, 0.0), axis=(1, 2)),
        slip_max=np.max(np.where(flag, np.hypot(dirx, diry), 0.0), axis=(1, 2)),
        bound_max=np.max(np.maximum(np.hypot(px, py) - g, 0.0), axis=(1, 2)),
    )


def _slip_fields_device(patch, V, plan, wy_c):
    """The same as :func:`_slip_fields_host` on the device, from the final state the
    device solver left on ``plan`` (``plan.final``: tractions, stick/slip state and
    the element data, all device arrays); one kernel, one download of each field."""
    from ..kernels import normal as kn

    wp, dev, st = plan.wp, plan.dev, plan.final
    n, nx, ny = plan.n, plan.nx, plan.ny

    def arr(a):
        return wp.array(np.ascontiguousarray(a, dtype=np.float64), dtype=wp.float64, device=dev)

    cb = plan.field_rows(st["p"])
    s = wp.zeros((n, 2, nx, ny), dtype=wp.float64, device=dev)
    sup = wp.zeros((n, 2, nx, ny), dtype=wp.float64, device=dev)
    power = wp.zeros((n, nx, ny), dtype=wp.float64, device=dev)
    part = wp.zeros((n, ny, 8), dtype=wp.float64, device=dev)
    wp.launch(kn.slip_fields, dim=(n, ny),
              inputs=[st["p"], cb, plan.inv_dx, st["wx"], st["wy"], arr(wy_c), st["g"], st["inside"], st["state"],
                      arr(V), arr(patch.x), arr(patch.y)],
              outputs=[s, power, sup, part], device=dev)
    s, sup, pw, part = s.numpy(), sup.numpy(), power.numpy(), part.numpy()
    return dict(
        sx=s[:, 0], sy=s[:, 1], power=pw, slip_upwind=np.moveaxis(sup, 1, -1),
        sums=part[:, :, :3].sum(axis=1), n_inside=np.rint(part[:, :, 3].sum(axis=1)).astype(np.int64),
        n_stick=np.rint(part[:, :, 4].sum(axis=1)).astype(np.int64), stick_max=part[:, :, 5].max(axis=1),
        slip_max=part[:, :, 6].max(axis=1), bound_max=np.maximum(part[:, :, 7].max(axis=1), 0.0),
    )


def _finish(patch, pn, creep, V, mu, plan, px, py, flag, iters, res, history, wx, wy, method, extra, wy_c=None):
    wy_c = wy if wy_c is None else wy_c
    flag = flag & (pn > 0.0)
    if getattr(plan, "final", None) is not None:
        f = _slip_fields_device(patch, V, plan, wy_c)
    else:
        f = _slip_fields_host(patch, pn, V, mu, plan, px, py, flag, wx, wy, wy_c)
    dA = patch.dx * patch.dy
    Fx, Fy, Mz = (f["sums"] * dA[:, None]).T
    stick = f["n_stick"] / np.maximum(f["n_inside"], 1)
    # residuals of the discretised conditions with the final tractions
    gs = np.maximum((mu[:, None, None] * pn).max(axis=(1, 2)), 1e-300)
    wscale = np.maximum(np.maximum(np.abs(wx).max(axis=(1, 2)), np.abs(wy).max(axis=(1, 2))), 1e-300)
    info = dict(method=method, iterations=iters, residual=res, history=np.asarray(history),
                stick_residual=f["stick_max"] / wscale, slip_direction_residual=f["slip_max"] / gs,
                bound_residual=f["bound_max"] / gs, slip_upwind=f["slip_upwind"])
    info.update(extra)
    return PatchSolution(
        patch=patch, creepage=creep, V=V, qx=px, qy=py, sx=f["sx"], sy=f["sy"], slip=flag, Fx=Fx, Fy=Fy,
        Mz=Mz, stick_fraction=stick, power_density=f["power"], info=info,
    )


def _default_chunk(backend, device, nx, ny, gmres_m):
    """Patches solved together: 4 on the CPU (all patches of a chunk iterate until
    the slowest converges); on CUDA as many as a quarter of the free device memory
    holds (GMRES basis, its preconditioned copy and the padded FFT arrays: about
    20 MB a patch at 100 x 100 with gmres_m = 40), at most 1024."""
    from .._warp import get_device, is_cuda

    if not is_cuda(device):
        return 4
    if backend != "device":
        return max(1, int(2.0e6 // (nx * ny)))
    L = 2 * nx * ny
    px, py = _device_fft_sizes(nx, ny)
    per_patch = 8.0 * L * (2 * int(gmres_m) + 12) + 16.0 * 5 * px * py
    try:
        free = float(get_device(device).free_memory)
    except Exception:                     # pragma: no cover - driver without memory queries
        free = 8e9
    return int(np.clip(0.25 * free // per_patch, 1, 1024))


def exact(patch_or_geometry, creepage, *, mu, G=8.203e10, nu=0.28, V=1.0, normal="hertz",
          tol=1e-8, max_iter=60, gmres_m=40, normal_tol=1e-10, spin_offset=1.0 / 6.0, device=None, chunk=None,
          backend=None,
          raise_on_failure=True) -> PatchSolution:
    """Exact steady-rolling solution (Kalker's theory, CONTACT's discretisation) on a batch of patches.

    Parameters
    ----------
    patch_or_geometry : Patch, or tuple ``(h, dx, dy, N)``
        A :class:`Patch` (grid, pressure, a, b, N), or an undeformed distance
        ``h`` (nx, ny) or (n, nx, ny) [m] on a centred grid of cells ``dx, dy``
        [m] pressed by the force ``N`` [N] (then the normal problem is solved
        from ``h``, whatever ``normal`` says).
    creepage : (3,) or (n, 3)  (xi [-], eta [-], phi [rad/m]).
    mu : friction coefficient [-] (scalar or (n,)).
    G, nu : combined shear modulus [Pa] and Poisson ratio (identical bodies).
    V : rolling speed [m/s] (slip velocity = V x slip).
    normal : "hertz" uses Hertz's elliptic pressure from the patch's a, b, N on
        its grid; "nonhertz" solves the discretised normal problem on the
        patch grid (for a Patch: from the Hertz distance ``A x^2 + B y^2`` of its
        a, b, N — CONTACT's normal solution for Hertzian geometries);
        "patch" takes ``patch.pressure`` as it is (e.g. a 2D or measured pressure).
    tol : stopping tolerance: ``max_I |F_I| <= tol mu max(pn)`` with F the
        Coulomb residual ``p - Proj(p - r s)`` (zero iff all conditions hold).
    max_iter : Newton iterations; gmres_m : GMRES restart length.
    spin_offset : the spin part ``phi x`` of the rigid slip in the discretised
        problem is evaluated at ``x + spin_offset dq`` (CONTACT uses dq/6,
        ``set_tang_rhs`` in its m_sdis.f90; 0 = the element centre). It changes
        spin-dominated forces by O(dx) (the ``fastsim`` example, 44 x 44:
        Fy/(mu Fn) = -0.607 with 1/6, -0.593 with 0); the reported slip and
        power density use the rigid slip at the element centres.
    chunk : patches solved together (default: 4 on the CPU; on CUDA, as many as a
        quarter of the free device memory holds, at most 1024).
    backend : None (default: "device" on a CUDA device, else "warp"); "warp":
        scipy.fft products on the host, the preconditioner march as a Warp
        kernel; "numpy": the same march vectorised in numpy (benchmark
        baseline); "device": everything on the Warp device (tile-FFT products,
        Warp GMRES kernels, the solution's fields; also runs, slowly, on the
        CPU device). On a GPU the first call at a new grid size compiles its
        tile FFTs (about 10 s with cuFFTDx; cached on disk by Warp after that).
    device : Warp device for the element-wise march (None = Warp's default).
    """
    _check_elastic(G, nu)
    if normal not in ("hertz", "nonhertz", "patch"):
        raise ParameterError(f"normal must be 'hertz', 'nonhertz' or 'patch' (got {normal!r})")
    nsol = None
    if isinstance(patch_or_geometry, Patch):
        patch = patch_or_geometry
        if normal == "hertz":
            pn = _hertz_pressure(patch)
        elif normal == "patch":
            pn = np.where(patch.inside, np.asarray(patch.pressure, dtype=np.float64), 0.0)
            if not np.all(np.isfinite(pn)) or np.any(pn < 0):
                raise ContactError("patch.pressure must be finite and >= 0 [Pa]")
        else:
            h = hertz_gap(patch, G=G, nu=nu)
            nsol = solve_normal(h, patch.dx, patch.dy, N=patch.N, G=G, nu=nu, tol=normal_tol,
                                x=patch.x, y=patch.y)
            pn = nsol.pressure
    elif isinstance(patch_or_geometry, tuple) and len(patch_or_geometry) == 4:
        h, dx, dy, N = patch_or_geometry
        patch, nsol = patch_from_gap(h, dx, dy, N, G=G, nu=nu, tol=normal_tol)
        pn = nsol.pressure
        normal = "nonhertz"
    else:
        raise ContactError("exact() takes a Patch or a tuple (h, dx, dy, N); build a Patch with "
                           "railwear.contact.normal.hertz_patch or patches_from_geometry")
    n, nx, ny = pn.shape
    if nx < 2:
        raise ContactError("the patch grid needs at least 2 cells along x (rolling direction)")
    if np.any(pn.sum(axis=(1, 2)) <= 0):
        raise ContactError("a patch has no pressure (no contact); drop it or check a, b, N")
    creep = _creepage(creepage, n)
    mu = _per_patch(mu, n, "mu")
    Vv = _per_patch(V, n, "V")
    if backend is None:
        from .._warp import is_cuda

        backend = "device" if is_cuda(device) else "warp"
    if backend not in ("warp", "numpy", "device"):
        raise ParameterError(f"backend must be 'warp', 'numpy' or 'device' (got {backend!r})")
    if chunk is None:
        chunk = _default_chunk(backend, device, nx, ny, gmres_m)
    sols = []
    for c0 in range(0, n, chunk):
        sl = slice(c0, min(n, c0 + chunk))
        sub = patch[sl]
        solver = _solve_tangential_device if backend == "device" else _solve_tangential
        kw = {} if backend == "device" else dict(backend=backend)
        # the spin part of the rigid slip is evaluated at x + spin_offset dq (CONTACT: dq/6)
        xw = sub.x + spin_offset * sub.dx[:, None]
        plan, px, py, flag, iters, res_c, hist, wx, wy, sinfo = solver(
            xw, sub.y, sub.dx, sub.dy, pn[sl], creep[sl], mu[sl], G, nu,
            tol=tol, max_iter=max_iter, gmres_m=gmres_m, device=device, **kw)
        wy_c = wy - (creep[sl, 2] * spin_offset * sub.dx)[:, None, None]     # rigid slip at the centres
        used = Patch(x=sub.x, y=sub.y, dx=sub.dx, dy=sub.dy, inside=pn[sl] > 0, pressure=pn[sl],
                     a=sub.a, b=sub.b, N=pn[sl].sum(axis=(1, 2)) * sub.dx * sub.dy)
        extra = dict(normal=normal, tol=tol, backend=backend, **sinfo)
        if nsol is not None:
            extra.update(normal_iterations=nsol.iterations[sl], normal_residual=nsol.residual[sl],
                         approach=nsol.approach[sl], normal_gap_residual=nsol.gap_residual[sl])
        sols.append(_finish(used, pn[sl], creep[sl], Vv[sl], mu[sl], plan, px, py, flag, iters, res_c, hist,
                            wx, wy, "semi-smooth Newton + preconditioned GMRES (FFT products)", extra, wy_c=wy_c))
    sol = sols[0] if len(sols) == 1 else _concatenate(sols)
    res = sol.info["residual"]
    if raise_on_failure and np.any(res > tol):
        bad = np.flatnonzero(res > tol)
        raise ConvergenceError(
            f"exact tangential solver did not reach tol={tol:g} in {max_iter} sweeps for patches "
            f"{bad[:10].tolist()} (residual {res[bad[:3]]}); raise max_iter or tol")
    return sol


def _concatenate(sols):
    """Join the PatchSolutions of consecutive chunks of one batch."""
    def cat(name, objs):
        return np.concatenate([getattr(o, name) for o in objs])

    pfields = ("x", "y", "dx", "dy", "inside", "pressure", "a", "b", "N")
    patch = Patch(**{f: cat(f, [s.patch for s in sols]) for f in pfields})
    info = {}
    for k, v in sols[0].info.items():
        if k == "history":
            info[k] = [s.info[k] for s in sols]
        elif isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == sols[0].patch.n:
            info[k] = np.concatenate([s.info[k] for s in sols])
        else:
            info[k] = v
    sfields = ("creepage", "V", "qx", "qy", "sx", "sy", "slip", "Fx", "Fy", "Mz", "stick_fraction", "power_density")
    return PatchSolution(patch=patch, info=info, **{f: cat(f, sols) for f in sfields})


def shift(patch, *, mu, force_x=None, shift=None, G=8.203e10, nu=0.28, normal="hertz", tol=1e-9,
          max_iter=60, gmres_m=40, device=None):
    """Cattaneo's shift problem on one patch: the bodies, pressed together, are shifted
    tangentially from the unloaded state by the rigid distance ``W = (Wx, Wy)`` [m];
    local slip distance ``S = W + u`` [m], Coulomb's law with ``S``.

    Give ``shift=(Wx, Wy)`` [m], or ``force_x`` [N] (with ``|force_x| < mu N``, ``Wy = 0``):
    then ``Wx`` is found by Brent's method on the monotone ``Fx(Wx)``.
    Returns a PatchSolution whose ``creepage`` holds ``(Wx, Wy, 0)`` [m] and whose
    ``sx, sy`` are slip distances [m] (``V = 1``); ``info["shift"] = (Wx, Wy)``.
    Same solver as :func:`exact` with the shift operator ``A`` (the influence
    matrix itself) instead of the rolling operator.
    """
    from scipy.optimize import brentq

    if not isinstance(patch, Patch) or patch.n != 1:
        raise ContactError("shift() takes a Patch with one patch (patch[i])")
    if (force_x is None) == (shift is None):
        raise ContactError("pass exactly one of shift=(Wx, Wy) [m] or force_x= [N]")
    _check_elastic(G, nu)
    if normal == "hertz":
        pn = _hertz_pressure(patch)
    elif normal == "patch":
        pn = np.where(patch.inside, patch.pressure, 0.0)
    elif normal == "nonhertz":
        h = hertz_gap(patch, G=G, nu=nu)
        pn = solve_normal(h, patch.dx, patch.dy, N=patch.N, G=G, nu=nu, x=patch.x, y=patch.y).pressure
    else:
        raise ParameterError(f"normal must be 'hertz', 'nonhertz' or 'patch' (got {normal!r})")
    mu_a = _per_patch(mu, 1, "mu")
    N = float(pn.sum() * patch.dx[0] * patch.dy[0])

    def solve(W):
        creep = np.array([[W[0], W[1], 0.0]])
        out = _solve_tangential(patch.x, patch.y, patch.dx, patch.dy, pn, creep, mu_a, G, nu, tol=tol,
                                max_iter=max_iter, gmres_m=gmres_m, device=device, mode="shift")
        return out

    if shift is not None:
        W = (float(shift[0]), float(shift[1]))
    else:
        Ft = float(force_x)
        if not abs(Ft) < mu_a[0] * N:
            raise ContactError(f"|force_x| must be below mu N = {mu_a[0] * N:.6g} N for a shift solution")
        dA = patch.dx[0] * patch.dy[0]

        def fx(Wx):
            return solve((Wx, 0.0))[1].sum() * dA - Ft

        # all-stick (linear) estimate, then widen the bracket (slip only lowers |Fx| at a given W)
        Wl = 1e-9 * patch.a[0]
        slope = fx(Wl) + Ft
        W0 = Ft / slope * Wl
        lo, hi = 0.0, W0
        while np.sign(fx(hi)) == np.sign(fx(lo)):
            lo, hi = hi, 2.0 * hi
        Wx = brentq(fx, lo, hi, xtol=1e-12 * abs(W0), rtol=1e-10)
        W = (Wx, 0.0)
    plan, px, py, flag, iters, res, hist, wx, wy, sinfo = solve(W)
    inside = pn > 0
    ux, uy = plan.tangential(np.where(inside, px, 0.0), np.where(inside, py, 0.0))
    Sx = np.where(flag, wx + ux[:, 1:-1], 0.0)
    Sy = np.where(flag, wy + uy[:, 1:-1], 0.0)
    dA = patch.dx * patch.dy
    used = Patch(x=patch.x, y=patch.y, dx=patch.dx, dy=patch.dy, inside=inside, pressure=pn, a=patch.a,
                 b=patch.b, N=np.array([N]))
    ncont = max(int(inside.sum()), 1)
    info = dict(method="shift: semi-smooth Newton + GMRES", shift=W, iterations=iters, residual=res, **sinfo)
    return PatchSolution(
        patch=used, creepage=np.array([[W[0], W[1], 0.0]]), V=np.ones(1), qx=px, qy=py, sx=Sx, sy=Sy,
        slip=flag, Fx=px.sum(axis=(1, 2)) * dA, Fy=py.sum(axis=(1, 2)) * dA,
        Mz=(patch.x[:, :, None] * py - patch.y[:, None, :] * px).sum(axis=(1, 2)) * dA,
        stick_fraction=np.array([(inside & ~flag).sum() / ncont]), power_density=-(px * Sx + py * Sy), info=info,
    )


def gap_from_distance(distance, case, wheel, s_contact, angle, radius, *, nx, ny, half_x, half_y):
    """Undeformed distance on a patch grid from the geometry stage's distance function.

    ``distance`` is a :class:`railwear.geometry.DistanceFunction` (from
    ``WheelRailGeometry.distance(y, yaw, ...)``): the vertical gap ``gap[case,
    wheel, :]`` [m] at the wheel-profile stations ``s_wheel`` [m]. Around the
    contact point at arc length ``s_contact`` [m] with contact angle ``angle``
    [rad] and rolling radius ``radius`` [m], the patch's lateral axis runs
    along the profile (``s = s_contact + y``) and::

        h(x, y) = cos(angle) [gap(s_contact + y) - min gap] + cos(angle) x^2 / (2 radius)

    (normal distance ~ vertical gap x cos(angle); rolling curvature
    ``cos(angle)/radius`` as in Hertz's A). Worn, non-elliptic profiles and two
    close contacts inside the window come out of the sampled gap as they are.

    Returns ``(h, dx, dy, x, y)``: h (nx, ny) [m] on cells covering
    ``[-half_x, half_x] x [-half_y, half_y]`` [m], for ``exact((h, dx, dy, N), ...)``.
    """
    s_w = np.asarray(distance.s_wheel, dtype=np.float64)
    gap = np.asarray(distance.gap, dtype=np.float64)[case, wheel]
    if not (half_x > 0 and half_y > 0) or int(nx) < 2 or int(ny) < 2:
        raise ContactError("half_x, half_y must be > 0 [m] and nx, ny >= 2")
    if not (radius > 0):
        raise ContactError(f"rolling radius must be > 0 (got {radius})")
    dx, dy = 2.0 * half_x / nx, 2.0 * half_y / ny
    x = -half_x + (np.arange(nx) + 0.5) * dx
    y = -half_y + (np.arange(ny) + 0.5) * dy
    s = s_contact + y
    if s.min() < s_w.min() or s.max() > s_w.max():
        raise ContactError("the patch window leaves the wheel profile grid; reduce half_y")
    g = np.interp(s, s_w, gap)
    if np.any(g > 1.0):
        raise ContactError("no rail below part of the patch window (gap sentinel); reduce half_y")
    c = np.cos(angle)
    h = c * (g - g.min())[None, :] + c * x[:, None] ** 2 / (2.0 * radius)
    return h, dx, dy, x, y

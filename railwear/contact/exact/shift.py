"""Cattaneo's shift problem on one patch (:func:`shift`), solved with the
semi-smooth Newton method of :mod:`.rolling` and the shift operator (the
influence matrix itself) instead of the rolling operator.
Theory: ``docs/theory/exact.md``.
"""

from __future__ import annotations

import numpy as np

from ...errors import ContactError, ParameterError
from ..hertz import hertz_gap, hertz_pressure
from ..patch import Patch, PatchSolution
from .backends import HostBackend
from .inputs import check_normal, elastic, ellipse_cut, flag_edge_contact, per_patch
from .normal import normal_problem
from .rolling import newton

__all__ = ["shift"]


def shift(patch, *, mu, force_x=None, shift=None, G=None, nu=None, normal="hertz", tol=1e-9, max_iter=60,
          gmres_m=40, device=None):
    """Cattaneo's shift problem on one patch.

    The bodies, pressed together, are shifted tangentially from the unloaded
    state by the rigid distance ``W = (Wx, Wy)`` [m]; local slip distance
    ``S = W + u`` [m], Coulomb's law with ``S``.

    Parameters
    ----------
    patch : Patch
        One patch (``patch[i]``).
    mu : float
        Friction coefficient [-].
    force_x : float, optional
        Tangential force [N] (``|force_x| < mu N``, ``Wy = 0``): then ``Wx`` is
        found by Brent's method on the monotone ``Fx(Wx)``; or
    shift : (Wx, Wy), optional
        The rigid shift [m] (exactly one of the two).
    G, nu : float, optional
        Shear modulus [Pa] and Poisson ratio [-] (None: the default steel).
    normal : {"hertz", "numerical", "patch"}
        Normal pressure, as in :func:`railwear.contact.solve_exact`.
    tol, max_iter, gmres_m : Newton tolerance, Newton iterations, GMRES restart length.
    device : Warp device, optional (None: Warp's default device).

    Returns
    -------
    PatchSolution
        ``creepage`` holds ``(Wx, Wy, 0)`` [m], ``sx, sy`` are slip distances
        [m] (``V = 1``); ``info["shift"] = (Wx, Wy)``, ``info["edge_contact"]``.

    Raises
    ------
    ParameterError
        Not one patch, both or neither of ``force_x`` and ``shift``, bad ``mu``,
        ``G``, ``nu`` or ``normal``.
    ContactError
        ``|force_x| >= mu N`` (the contact cannot carry it without sliding).
    """
    from scipy.optimize import brentq

    if not isinstance(patch, Patch) or patch.n != 1:
        raise ParameterError("shift() takes a Patch with one patch (patch[i])")
    if (force_x is None) == (shift is None):
        raise ParameterError("pass exactly one of shift=(Wx, Wy) [m] or force_x= [N]")
    G, nu = elastic(G, nu)
    check_normal(normal)
    if normal == "hertz":
        pn = hertz_pressure(patch)
    elif normal == "patch":
        pn = np.where(patch.inside, patch.pressure, 0.0)
    else:
        h = hertz_gap(patch, G=G, nu=nu)
        pn = normal_problem(h, patch.dx, patch.dy, N=patch.N, G=G, nu=nu, x=patch.x, y=patch.y,
                           device=device).pressure
    mu_a = per_patch(mu, 1, "mu")
    N = float(pn.sum() * patch.dx[0] * patch.dy[0])
    edge = flag_edge_contact(pn > 0, "shift", ellipse_cut(patch) if normal == "hertz" else None)

    def solve(W):
        creep = np.array([[W[0], W[1], 0.0]])
        bk = HostBackend(patch.x, patch.y, patch.dx, patch.dy, pn, creep, mu_a, G, nu, device=device, mode="shift")
        iters, lin_its, res, _hist = newton(bk, tol=tol, max_iter=max_iter, gmres_m=gmres_m)
        return bk, iters, lin_its, res

    if shift is not None:
        W = (float(shift[0]), float(shift[1]))
    else:
        Ft = float(force_x)
        if not abs(Ft) < mu_a[0] * N:
            raise ContactError(f"|force_x| must be below mu N = {mu_a[0] * N:.6g} N for a shift solution")
        dA = patch.dx[0] * patch.dy[0]

        def fx(Wx):
            return solve((Wx, 0.0))[0].px.sum() * dA - Ft

        # all-stick (linear) estimate, then widen the bracket (slip only lowers |Fx| at a given W)
        Wl = 1e-9 * patch.a[0]
        slope = fx(Wl) + Ft
        W0 = Ft / slope * Wl
        lo, hi = 0.0, W0
        while np.sign(fx(hi)) == np.sign(fx(lo)):
            lo, hi = hi, 2.0 * hi
        Wx = brentq(fx, lo, hi, xtol=1e-12 * abs(W0), rtol=1e-10)
        W = (Wx, 0.0)
    bk, iters, lin_its, res = solve(W)
    px, py, flag, counts = bk.result()
    wx, wy = bk.wx, bk.wy
    inside = pn > 0
    ux, uy = bk.displacements(np.where(inside, px, 0.0), np.where(inside, py, 0.0))
    Sx = np.where(flag, wx + ux[:, 1:-1], 0.0)
    Sy = np.where(flag, wy + uy[:, 1:-1], 0.0)
    dA = patch.dx * patch.dy
    used = Patch(x=patch.x, y=patch.y, dx=patch.dx, dy=patch.dy, inside=inside, pressure=pn, a=patch.a,
                 b=patch.b, N=np.array([N]))
    ncont = max(int(inside.sum()), 1)
    info = dict(method="shift: semi-smooth Newton + GMRES", shift=W, iterations=iters, residual=res,
                newton_iterations=iters, gmres_iterations=lin_its, **counts, edge_contact=edge)
    return PatchSolution(
        patch=used, creepage=np.array([[W[0], W[1], 0.0]]), V=np.ones(1), qx=px, qy=py, sx=Sx, sy=Sy,
        slip=flag, Fx=px.sum(axis=(1, 2)) * dA, Fy=py.sum(axis=(1, 2)) * dA,
        Mz=(patch.x[:, :, None] * py - patch.y[:, None, :] * px).sum(axis=(1, 2)) * dA,
        stick_fraction=np.array([(inside & ~flag).sum() / ncont]), power_density=-(px * Sx + py * Sy), info=info,
    )

"""Kalker's exact theory of steady rolling contact, discretised as in CONTACT,
for quasi-identical bodies (normal and tangential problems decoupled):
:func:`solve_exact`.

Traction ``p_t`` on the contact area with, per element ``I``,
``s_I = w_I + (u_I - u_I')/dq``, ``dq = dx``, ``u_I'`` the displacement at the
element on the leading side (x + dx), rigid slip ``w = (xi - phi y, eta + phi x)``,
Coulomb's law ``|p_t| <= mu p_n``, stick ``s = 0``, slip ``p_t = -mu p_n s/|s|``
(``docs/theory/exact.md``). Method: semi-smooth Newton on the projection form of
Coulomb's law (Alart & Curnier 1991), ``F(p) = p - Proj_{|q| <= mu pn}(p - r s(p)) = 0``
with the element scaling ``r = 2/(Dxx + Dyy)`` (D the self-influence of the
rolling operator); each Newton step is solved by GMRES whose products with the
influence matrix are batched DC-FFTs (O(N log N)), right-preconditioned by the
exact inverse of the strip-bidiagonal near field of the Jacobian (one Warp
kernel thread marches each strip from the leading to the trailing edge), then a
backtracking line search on ``||F||``. Stopping test: ``max_I |F_I| <= tol mu max(pn)``
per patch (``F = 0`` iff every element satisfies the stick or slip conditions
exactly). The Newton loop (:func:`newton`) is written once, over a backend
object (:mod:`.backends`: host arrays, or every array on a Warp device).

Local power density: the upwind slip of the discretised problem paired with the
element tractions sums to only 0.86-0.94 of the global power
``-V (xi Fx + eta Fy + phi Mz)`` on 40-100 cells (as CONTACT's manual reports for
its own output). The slip reported in the solution is the centred slip
``w_I + (u_{I-e} - u_{I+e})/(2 dx)`` at the element centre (second order); the
centred rolling operator is antisymmetric, so ``sum q.s dA`` equals ``sum q.w dA``
= the global power exactly, apart from the few cells (in or beside the stick
zone) where the centred slip would pair to a negative power and is set to zero
(changes the sum by ~1e-5 relative). Inside the stick zone the reported slip is
small but not zero (O(dx) of the centred difference); ``slip`` flags the
stick/slip division of the solver. The upwind slip is in ``info["slip_upwind"]``.

Discretisation detail taken from CONTACT: the spin part of the rigid slip is
evaluated at ``x + dq/6`` (``spin_offset``; 0 gives the element centre).
"""

from __future__ import annotations

import numpy as np

from ..._warp import get_device, is_cuda
from ...errors import ContactError, ConvergenceError, ParameterError
from ...units import positive
from ..hertz import hertz_gap, hertz_pressure
from ..patch import Patch, PatchSolution
from .backends import DeviceBackend, HostBackend
from .influence import _device_fft_sizes
from .inputs import check_normal, creepage as as_creepage, elastic, ellipse_cut, flag_edge_contact, per_patch
from .krylov import backtrack
from .normal import gap_patch, normal_problem
from .warm import initial_tractions

_ETA = [0.3, 1e-6, 0.3]   # inexact Newton: GMRES rtol = clip(0.3 * residual, 1e-6, 0.3)
BACKENDS = ("warp", "numpy", "device")
__all__ = ["solve_exact", "newton", "BACKENDS"]


def newton(backend, *, tol, max_iter, gmres_m, initial=None):
    """Semi-smooth Newton iteration with GMRES steps and a backtracking line search,
    batched over patches, on a backend object (:class:`.backends.HostBackend` or
    :class:`.backends.DeviceBackend`).

    Each iteration: the stick/slip state of the Jacobian at the current
    tractions, GMRES on ``J dp = -F`` to the relative residual
    ``eta = clip(0.3 max residual, 1e-6, 0.3)``, then the line search on ``||F||``.
    A patch stops when ``max|F| <= tol max(mu pn)``. ``initial`` (qx, qy) [Pa]: the
    admissible starting tractions (None: zero; see ``backend.start``).

    Returns ``(newton iterations (n,), GMRES iterations (n,), residual (n,), history)``
    with ``history`` the largest residual of the batch after each iteration.
    """
    fnorm, res = backend.start(initial)
    n = res.shape[0]
    iters = np.zeros(n, dtype=np.int64)
    lin_its = np.zeros(n, dtype=np.int64)
    history = [float(res.max())]
    active = res > tol
    for _it in range(max_iter):
        if not active.any():
            break
        backend.linearise()
        eta_k = float(np.clip(_ETA[0] * res[active].max(), _ETA[1], _ETA[2]))
        lin_its += backend.solve_step(active, fnorm, eta_k, gmres_m)
        fnorm = backtrack(active, fnorm, backend.trial, backend.take)
        fnorm, res = backend.accept(fnorm)
        iters += active
        history.append(float(res.max()))
        active = res > tol
    return iters, lin_its, res, history


def _finish(patch, pn, creep, V, mu, backend, px, py, flag, iters, res, history, wy_c, method, extra):
    """The PatchSolution of one chunk: slip fields, forces, residual checks."""
    wx, wy = backend.wx, backend.wy
    flag = flag & (pn > 0.0)
    f = backend.slip_fields(patch, pn, V, mu, px, py, flag, wy_c)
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


def _pressure(patch_or_geometry, normal, G, nu, normal_tol, device):
    """Normal pressure (n, nx, ny) [Pa] of the rolling problem, the patch, the
    NormalSolution where the normal problem was solved (on ``device``, the solver's), and the
    ``normal`` used."""
    if isinstance(patch_or_geometry, Patch):
        patch = patch_or_geometry
        if normal == "hertz":
            return hertz_pressure(patch), patch, None, normal
        if normal == "patch":
            pn = np.where(patch.inside, np.asarray(patch.pressure, dtype=np.float64), 0.0)
            if not np.all(np.isfinite(pn)) or np.any(pn < 0):
                raise ParameterError("patch.pressure must be finite and >= 0 [Pa]")
            return pn, patch, None, normal
        h = hertz_gap(patch, G=G, nu=nu)
        nsol = normal_problem(h, patch.dx, patch.dy, N=patch.N, G=G, nu=nu, tol=normal_tol, x=patch.x, y=patch.y,
                             device=device)
        return nsol.pressure, patch, nsol, normal
    if isinstance(patch_or_geometry, tuple) and len(patch_or_geometry) == 4:
        h, dx, dy, N = patch_or_geometry
        patch, nsol = gap_patch(h, dx, dy, N, G=G, nu=nu, tol=normal_tol, device=device)
        return nsol.pressure, patch, nsol, "numerical"
    raise ParameterError("solve_exact() takes a Patch or a tuple (h, dx, dy, N); build a Patch with "
                         "railwear.contact.hertz_patch or patches_from_geometry")


def _check_solver_options(*, tol, normal_tol, max_iter, gmres_m):
    """The iteration controls of :func:`solve_exact`: tolerances finite and > 0, counts integers >= 1."""
    positive("tol", tol)
    positive("normal_tol", normal_tol)
    for name, v in (("max_iter", max_iter), ("gmres_m", gmres_m)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ParameterError(f"{name} must be an integer >= 1 (got {v!r})")


def solve_exact(patch_or_geometry, creepage, *, mu, G=None, nu=None, V=1.0, normal="hertz", tol=1e-8,
                max_iter=60, gmres_m=40, normal_tol=1e-10, spin_offset=1.0 / 6.0, device=None, chunk=None,
                backend=None, raise_on_failure=True, initial=None) -> PatchSolution:
    """Exact steady-rolling solution (Kalker's theory, CONTACT's discretisation) on a batch of patches.

    Parameters
    ----------
    patch_or_geometry : Patch, or tuple ``(h, dx, dy, N)``
        A :class:`Patch` (grid, pressure, a, b, N), or an undeformed distance
        ``h`` (nx, ny) or (n, nx, ny) [m] on a centred grid of cells ``dx, dy``
        [m] pressed by the force ``N`` [N] (then the normal problem is solved
        from ``h``, whatever ``normal`` says).
    creepage : array (3,) or (n, 3)
        ``(xi [-], eta [-], phi [rad/m])``.
    mu : float or (n,)
        Friction coefficient [-].
    G, nu : float, optional
        Combined shear modulus [Pa] and Poisson ratio [-] (identical bodies;
        None: the default steel, :data:`railwear.contact.STEEL`).
    V : float or (n,)
        Rolling speed [m/s] (slip velocity = V x slip).
    normal : {"hertz", "numerical", "patch"}
        "hertz" uses Hertz's elliptic pressure from the patch's a, b, N on its
        grid; "numerical" solves the discretised normal problem on the patch
        grid (for a Patch: from the Hertz distance ``A x^2 + B y^2`` of its a,
        b, N -- CONTACT's normal solution for Hertzian geometries); "patch"
        takes ``patch.pressure`` as it is (e.g. a 2D or measured pressure).
    tol : float
        Stopping tolerance: ``max_I |F_I| <= tol mu max(pn)`` with F the
        Coulomb residual ``p - Proj(p - r s)`` (zero iff all conditions hold).
    max_iter : int
        Newton iterations.
    gmres_m : int
        GMRES restart length.
    normal_tol : float
        Tolerance of the normal problem (``normal="numerical"``).
    spin_offset : float
        The spin part ``phi x`` of the rigid slip in the discretised problem is
        evaluated at ``x + spin_offset dq`` (CONTACT uses dq/6, ``set_tang_rhs``
        in its m_sdis.f90; 0 = the element centre). It changes spin-dominated
        forces by O(dx) (the ``fastsim`` example, 44 x 44: Fy/(mu Fn) = -0.607
        with 1/6, -0.593 with 0); the reported slip and power density use the
        rigid slip at the element centres.
    device : Warp device, optional
        Device of the Warp kernels (None: Warp's default device).
    chunk : int, optional
        Patches solved together (default: 4 on the CPU; on CUDA, as many as a
        quarter of the free device memory holds, at most 1024).
    backend : {None, "warp", "numpy", "device"}
        None: "device" on a CUDA device, else "warp". "warp": scipy.fft
        products on the host, the preconditioner march as a Warp kernel;
        "numpy": the same with the march vectorised in numpy (benchmark
        baseline); "device": everything on the Warp device (tile-FFT products,
        Warp GMRES kernels, the solution's fields; also runs, slowly, on the CPU
        device). On a GPU the first call at a new grid size compiles its tile
        FFTs (about 10 s with cuFFTDx; cached on disk by Warp after that).
    raise_on_failure : bool
        Raise :class:`railwear.ConvergenceError` where ``tol`` is not reached.
    initial : PatchSolution or (qx, qy), optional
        Warm start: tractions [Pa] (n, nx, ny) on this batch's grid to start the
        Newton iteration from (e.g. the solution of a neighbouring sample carried
        over by :func:`railwear.contact.exact.carry_tractions`), made admissible
        (zero outside the contact, projected on ``|q| <= mu pn``). A patch whose
        initial residual norm exceeds that of the zero traction starts from zero
        (``info["warm"]`` says which started warm). The solution is the same as
        from zero to the tolerance; only the work changes.

    Returns
    -------
    PatchSolution
        With ``info``: ``iterations``, ``residual``, ``history``,
        ``newton_iterations``, ``gmres_iterations``, ``products``, ``warm``, the residual
        checks, ``slip_upwind`` and ``edge_contact`` ((n,) elements in contact on
        the grid's outermost rows and columns).

    Raises
    ------
    ParameterError
        Bad shapes or values (creepage, mu, V, G, nu, normal, backend, the iteration controls
        tol, normal_tol, max_iter and gmres_m, grid with
        fewer than 2 cells along x, negative pressure, ``initial`` of the wrong
        shape or not finite).
    ContactError
        A patch carries no pressure, or the contact covers the whole edge of
        the grid (the grid lies inside the contact).
    ConvergenceError
        ``tol`` not reached within ``max_iter`` (with ``raise_on_failure``).

    Warns
    -----
    ContactWarning
        The contact reaches the edge of the patch grid (``info["edge_contact"] > 0``)
        and is cut off there (with ``normal="hertz"``: where the ellipse leaves the
        grid; an ellipse that fits the grid and touches its edge is not cut off).
    """
    G, nu = elastic(G, nu)
    check_normal(normal)
    _check_solver_options(tol=tol, normal_tol=normal_tol, max_iter=max_iter, gmres_m=gmres_m)
    pn, patch, nsol, normal = _pressure(patch_or_geometry, normal, G, nu, normal_tol, device)
    n, nx, ny = pn.shape
    if nx < 2:
        raise ParameterError("the patch grid needs at least 2 cells along x (rolling direction)")
    if np.any(pn.sum(axis=(1, 2)) <= 0):
        raise ContactError("a patch has no pressure (no contact); drop it or check a, b, N")
    creep = as_creepage(creepage, n)
    mu = per_patch(mu, n, "mu")
    Vv = per_patch(V, n, "V")
    if backend is None:
        backend = "device" if is_cuda(device) else "warp"
    if backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {BACKENDS} (got {backend!r})")
    # a prescribed Hertz pressure is cut off only where its ellipse leaves the grid
    cut = ellipse_cut(patch) if normal == "hertz" else None
    edge = flag_edge_contact(pn > 0.0, "solve_exact", cut)
    q0 = None if initial is None else initial_tractions(initial, pn, mu)
    if chunk is None:
        chunk = _default_chunk(backend, device, nx, ny, gmres_m)
    sols = []
    for c0 in range(0, n, chunk):
        sl = slice(c0, min(n, c0 + chunk))
        sub = patch[sl]
        # the spin part of the rigid slip is evaluated at x + spin_offset dq (CONTACT: dq/6)
        xw = sub.x + spin_offset * sub.dx[:, None]
        args = (xw, sub.y, sub.dx, sub.dy, pn[sl], creep[sl], mu[sl], G, nu)
        if backend == "device":
            bk = DeviceBackend(*args, device=device)
        else:
            bk = HostBackend(*args, device=device, march="numpy" if backend == "numpy" else "warp")
        iters, lin_its, res_c, hist = newton(bk, tol=tol, max_iter=max_iter, gmres_m=gmres_m,
                                             initial=None if q0 is None else (q0[0][sl], q0[1][sl]))
        px, py, flag, counts = bk.result()
        wy_c = bk.wy - (creep[sl, 2] * spin_offset * sub.dx)[:, None, None]     # rigid slip at the centres
        used = Patch(x=sub.x, y=sub.y, dx=sub.dx, dy=sub.dy, inside=pn[sl] > 0, pressure=pn[sl],
                     a=sub.a, b=sub.b, N=pn[sl].sum(axis=(1, 2)) * sub.dx * sub.dy)
        extra = dict(normal=normal, tol=tol, backend=backend, newton_iterations=iters, gmres_iterations=lin_its,
                     warm=bk.warm, **counts, edge_contact=edge[sl])
        if nsol is not None:
            extra.update(normal_iterations=nsol.iterations[sl], normal_residual=nsol.residual[sl],
                         approach=nsol.approach[sl], normal_gap_residual=nsol.gap_residual[sl])
        sols.append(_finish(used, pn[sl], creep[sl], Vv[sl], mu[sl], bk, px, py, flag, iters, res_c, hist, wy_c,
                            "semi-smooth Newton + preconditioned GMRES (FFT products)", extra))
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

"""Exact (half-space) contact solver against analytic solutions and CONTACT's
published outputs.

References: docs/theory/hertz.md (Hertz formulas), docs/theory/exact.md (the
discretised theory); data in ../shared/reference/contact: carter_2d.md +
contact_carter2d_tractions.csv (Carter 1926; CONTACT example carter2d),
kalker_coefficients.csv (Kalker 1990 Table E.3), fastsim_reference.md §4 (CONTACT
exact-theory outputs of the `fastsim` and `tractcurv` examples).
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from railwear.contact import Patch
from railwear.errors import ContactError, ContactWarning, ParameterError

G = 8.203e10
NU = 0.28


# ---------------------------------------------------------------------------
# helpers (independent of the code under test)
# ---------------------------------------------------------------------------
def hertz_ref(A, B, N, G=G, nu=NU):
    """Hertz semi-axes (a along x, b along y), p0 and approach from the
    elliptic-integral formulas of docs/theory/hertz.md (scipy: parameter m = k^2)."""
    Es = G / (1.0 - nu)
    r = max(A, B) / min(A, B)
    if r == 1.0:
        g = 1.0
    else:
        f = lambda g: (ellipe(1 - g * g) / g**2 - ellipk(1 - g * g)) / (ellipk(1 - g * g) - ellipe(1 - g * g)) - r
        g = brentq(f, 1e-4, 1 - 1e-12)
    K, E = ellipk(1 - g * g), ellipe(1 - g * g)
    rho = 2.0 / (A + B)
    c = (3 * N * rho * E / (4 * np.pi * Es * np.sqrt(g))) ** (1 / 3)
    major, minor = c / np.sqrt(g), c * np.sqrt(g)
    a, b = (major, minor) if A <= B else (minor, major)
    delta = 2 * minor**2 * K / (rho * E)
    return a, b, 1.5 * N / (np.pi * a * b), delta


def grid_patch(a, b, N, nx, ny, scale=1.0, pressure=None):
    """Hertz-pressure patches on nx x ny cells covering scale*[-a,a] x scale*[-b,b]."""
    a = np.atleast_1d(np.asarray(a, dtype=float))
    n = a.shape[0]
    b = np.broadcast_to(np.asarray(b, dtype=float), (n,)).copy()
    N = np.broadcast_to(np.asarray(N, dtype=float), (n,)).copy()
    dx = 2 * scale * a / nx
    dy = 2 * scale * b / ny
    x = -scale * a[:, None] + (np.arange(nx) + 0.5) * dx[:, None]
    y = -scale * b[:, None] + (np.arange(ny) + 0.5) * dy[:, None]
    r = 1 - (x / a[:, None])[:, :, None] ** 2 - (y / b[:, None])[:, None, :] ** 2
    p0 = 1.5 * N / (np.pi * a * b)
    p = p0[:, None, None] * np.sqrt(np.maximum(r, 0.0)) if pressure is None else pressure
    return Patch(x=x, y=y, dx=dx, dy=dy, inside=p > 0, pressure=p, a=a, b=b, N=N)


@pytest.fixture(scope="module")
def ex():
    import railwear.contact as contact

    return contact


# ---------------------------------------------------------------------------
# influence coefficients
# ---------------------------------------------------------------------------
def test_element_integrals_match_quadrature():
    """Closed forms (Love 1929) against adaptive quadrature of the integrands."""
    from scipy import integrate

    from railwear.contact.exact import element_integrals

    dx, dy = 1.0, 2.0
    fs = [lambda X, Y: 1 / np.hypot(X, Y), lambda X, Y: X * X / np.hypot(X, Y) ** 3,
          lambda X, Y: Y * Y / np.hypot(X, Y) ** 3, lambda X, Y: X * Y / np.hypot(X, Y) ** 3]
    for x, y in [(2.5, -1.7), (0.0, 3.0), (-4.0, 0.5)]:
        num = [integrate.dblquad(lambda e, xi: f(x - xi, y - e), -dx / 2, dx / 2, -dy / 2, dy / 2,
                                 epsabs=1e-11)[0] for f in fs]
        np.testing.assert_allclose(element_integrals(x, y, dx, dy), num, rtol=1e-8, atol=1e-10)
    # self-influence of a unit square: 4 asinh(1) per unit side (exact)
    assert element_integrals(0.0, 0.0, 1.0, 1.0)[0] == pytest.approx(4 * np.arcsinh(1.0), rel=1e-14)


def test_fft_product_equals_direct_sum():
    from railwear.contact.exact import ConvolutionPlan, influence_coefficients

    rng = np.random.default_rng(1)
    nx, ny = 7, 5
    dx, dy = 1e-3, 2e-3
    px, py = rng.standard_normal((2, 1, nx, ny))
    plan = ConvolutionPlan.build(nx, ny, dx, dy, G, NU, extend_x=True)
    ux, uy = plan.tangential(px, py)
    I, J = np.meshgrid(np.arange(-1, nx + 1), np.arange(ny), indexing="ij")
    a, b = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    _, Kxx, Kyy, Kxy = influence_coefficients(I.ravel()[:, None] - a.ravel()[None], J.ravel()[:, None] - b.ravel()[None],
                                              dx, dy, G, NU)
    dux = Kxx @ px[0].ravel() + Kxy @ py[0].ravel()
    duy = Kxy @ px[0].ravel() + Kyy @ py[0].ravel()
    np.testing.assert_allclose(ux[0].ravel(), dux, rtol=1e-10, atol=1e-12 * np.abs(dux).max())
    np.testing.assert_allclose(uy[0].ravel(), duy, rtol=1e-10, atol=1e-12 * np.abs(duy).max())


@pytest.mark.parametrize("device", __import__("conftest").device_params())
def test_device_product_equals_direct_sum(device):
    """The device DC-FFT product (kernels' spectra built on the device, both
    components in one complex transform, pruned rows, tile transposes) equals the
    dense sum of the closed-form influence coefficients, field rows -1..nx.
    Grids: 7 x 5 (one tile) and 40 x 35 (several 32 x 32 tiles, sizes not multiples
    of 32), two patches with different cells and G. Tolerance 1e-11 of the largest
    displacement: float64 FFTs of <= 128 x 128 points give ~1e-14; the device's
    asinh differs from numpy's in the last bits."""
    from railwear.contact.exact import DeviceRollingPlan, influence_coefficients

    rng = np.random.default_rng(2)
    for nx, ny in ((7, 5), (40, 35)):
        dx, dy, Gs = np.array([1e-3, 0.4e-3]), np.array([2e-3, 0.5e-3]), np.array([G, 2 * G])
        px, py = rng.standard_normal((2, 2, nx, ny))
        ux, uy = DeviceRollingPlan(nx, ny, dx, dy, Gs, NU, device).tangential(px, py)
        I, J = np.meshgrid(np.arange(-1, nx + 1), np.arange(ny), indexing="ij")
        a, b = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        for k in range(2):
            _, Kxx, Kyy, Kxy = influence_coefficients(I.ravel()[:, None] - a.ravel()[None],
                                                      J.ravel()[:, None] - b.ravel()[None], dx[k], dy[k], Gs[k], NU)
            dux = Kxx @ px[k].ravel() + Kxy @ py[k].ravel()
            duy = Kxy @ px[k].ravel() + Kyy @ py[k].ravel()
            tol = 1e-11 * max(np.abs(dux).max(), np.abs(duy).max())
            np.testing.assert_allclose(ux[k].ravel(), dux, rtol=0, atol=tol)
            np.testing.assert_allclose(uy[k].ravel(), duy, rtol=0, atol=tol)


# ---------------------------------------------------------------------------
# normal problem
# ---------------------------------------------------------------------------
def _hertz_gap_grid(A, B, a, b, n, L=1.1):
    dx, dy = 2 * L * a / n, 2 * L * b / n
    x = (np.arange(n) + 0.5) * dx - L * a
    y = (np.arange(n) + 0.5) * dy - L * b
    return x, y, dx, dy, A * x[:, None] ** 2 + B * y[None, :] ** 2


def test_normal_hertz_60x60_and_refinement(ex):
    """Hertzian h gives Hertz's p0, approach, contact ellipse and pressure within 1%
    at 60 x 60 (the pressure compared inside r <= 0.9, where the element-wise
    sqrt profile is resolved; the edge cells carry the O(dx^1/2) error of the
    square-root onset), and the errors decrease from 30 to 60 to 90 cells."""
    A, B, N = 1.0, 2.0, 1.0e5
    a, b, p0, delta = hertz_ref(A, B, N)
    errs = []
    for n in (30, 60, 90):
        x, y, dx, dy, h = _hertz_gap_grid(A, B, a, b, n)
        sol = ex.solve_normal(h, dx, dy, N=N, G=G, nu=NU, tol=1e-10)
        assert sol.residual[0] <= 1e-10
        ae, be = sol.equivalent_semi_axes()
        ph = p0 * np.sqrt(np.maximum(1 - (x[:, None] / a) ** 2 - (y[None, :] / b) ** 2, 0))
        core = (x[:, None] / a) ** 2 + (y[None, :] / b) ** 2 <= 0.81
        e = dict(p0=abs(sol.pressure.max() / p0 - 1), delta=abs(sol.approach[0] / delta - 1),
                 a=abs(ae[0] / a - 1), b=abs(be[0] / b - 1), area=abs(sol.area[0] / (np.pi * a * b) - 1),
                 p=np.abs(sol.pressure[0] - ph)[core].max() / p0,
                 prms=np.sqrt(np.mean((sol.pressure[0] - ph) ** 2)) / p0)
        errs.append(e)
        assert sol.N[0] == pytest.approx(N, rel=1e-12)
        assert sol.penetration[0] < 1e-6 and sol.gap_residual[0] < 1e-6
    e60 = errs[1]
    for k in ("p0", "delta", "a", "b", "area", "p", "prms"):
        assert e60[k] < 0.01, (k, e60)
    for k in ("p0", "delta", "prms"):
        assert errs[2][k] < errs[0][k], (k, errs)


def test_normal_prescribed_approach_matches_force(ex):
    """Approach mode: the Hertz approach gives back the Hertz load (0.1% at 60 x 60)."""
    A, B, N = 1.0, 2.0, 1.0e5
    a, b, p0, delta = hertz_ref(A, B, N)
    x, y, dx, dy, h = _hertz_gap_grid(A, B, a, b, 60)
    sol = ex.solve_normal(np.stack([h, h]), dx, dy, approach=[delta, 0.5 * delta], G=G, nu=NU)
    assert sol.N[0] == pytest.approx(N, rel=1e-3)
    # Hertz: N ~ delta^(3/2)
    assert sol.N[1] / sol.N[0] == pytest.approx(0.5**1.5, rel=5e-3)


def test_normal_bad_input(ex):
    h = np.ones((4, 4))
    with pytest.raises(ParameterError):
        ex.solve_normal(h, 1e-3, 1e-3, G=G, nu=NU)               # neither N nor approach
    with pytest.raises(ParameterError):
        ex.solve_normal(h * np.nan, 1e-3, 1e-3, N=1.0, G=G, nu=NU)
    with pytest.raises(ContactError):
        ex.solve_normal(h, 1e-3, 1e-3, approach=0.5, G=G, nu=NU)  # no contact
    with pytest.raises(ParameterError):
        ex.solve_normal(h, 1e-3, 1e-3, N=1.0, G=G, nu=0.7)


@pytest.mark.parametrize("bad", [{"tol": -1.0}, {"tol": float("nan")}, {"normal_tol": 0.0}, {"max_iter": 0},
                                 {"max_iter": 2.5}, {"gmres_m": 0}, {"gmres_m": True}])
def test_exact_iteration_controls_refused(ex, bad):
    # a negative tolerance or a zero iteration count is a caller's error, named as such (not a ConvergenceError)
    patch = ex.hertz_patch(6e-3, 4e-3, 8e4, nx=8, ny=8)
    name = next(iter(bad))
    with pytest.raises(ParameterError, match=name):
        ex.solve_exact(patch, (1e-3, 0.0, 0.0), mu=0.3, **bad)


# ---------------------------------------------------------------------------
# Carter's 2D rolling problem (long strip in y: the 3D kernel integrated over a
# strip of length 200 a tends to the plane-strain log kernel, as CONTACT does)
# ---------------------------------------------------------------------------
R_C, A_C, G_C, NU_C, MU_C, L_C = 0.5, 1.0e-3, 8.2e10, 0.28, 0.3, 0.2


def _carter_patch(nx, scale, solve_normal=False, ex=None, x0=None):
    Fp = np.pi * A_C**2 * G_C / (4 * R_C * (1 - NU_C))     # N/m
    p0 = 2 * Fp / (np.pi * A_C)
    dx = 2 * scale * A_C / nx
    x = (-scale * A_C + 0.5 * dx if x0 is None else x0) + np.arange(nx) * dx
    if solve_normal:
        h = (x**2 / (2 * R_C))[:, None]
        sol = ex.solve_normal(h, dx, L_C, N=Fp * L_C, G=G_C, nu=NU_C)
        p = sol.pressure
    else:
        p = (p0 * np.sqrt(np.maximum(1 - (x / A_C) ** 2, 0.0)))[None, :, None]
    patch = Patch(x=x[None], y=np.zeros((1, 1)), dx=np.array([dx]), dy=np.array([L_C]), inside=p > 0,
                  pressure=p, a=np.array([A_C]), b=np.array([L_C / 2]), N=np.array([Fp * L_C]))
    return patch, Fp, p0


def test_carter_2d_creep_law_and_traction(ex):
    """dx = a/100: F/(mu F') = 2k - k^2 within 0.5%; traction within 1% of mu p0
    (for a'/a >= 0.6, away from the transition cell; RMS within 0.5% for all k);
    stick zone at the leading edge of length 2a' = 2a(1 - k)."""
    patch, Fp, p0 = _carter_patch(220, 1.1)
    kap = np.array([0.1, 0.4, 0.7, 0.95])
    xi = -kap * MU_C * A_C / R_C
    n = len(kap)
    P = Patch(x=np.repeat(patch.x, n, 0), y=np.repeat(patch.y, n, 0), dx=np.repeat(patch.dx, n),
              dy=np.repeat(patch.dy, n), inside=np.repeat(patch.inside, n, 0),
              pressure=np.repeat(patch.pressure, n, 0), a=np.repeat(patch.a, n), b=np.repeat(patch.b, n),
              N=np.repeat(patch.N, n))
    cr = np.stack([xi, 0 * xi, 0 * xi], 1)
    s = ex.solve_exact(P, cr, mu=MU_C, G=G_C, nu=NU_C, normal="patch")
    F = s.Fx / (MU_C * Fp * L_C)
    np.testing.assert_allclose(F, 2 * kap - kap**2, rtol=5e-3)
    x = patch.x[0]
    for k in range(n):
        ap = A_C * (1 - kap[k])
        d = A_C - ap
        q = MU_C * p0 * np.sqrt(np.maximum(1 - x**2 / A_C**2, 0))
        st = x >= A_C - 2 * ap
        q = np.where(st, q - MU_C * p0 * (ap / A_C) * np.sqrt(np.maximum(1 - (x - d) ** 2 / ap**2, 0)), q)
        err = np.abs(s.qx[k, :, 0] - q) / (MU_C * p0)
        # the analytic traction has a square-root onset at the stick/slip
        # transition x_t = a - 2a' (and at the leading edge when a' is small):
        # the cell beside it converges like dx^1/2 (1.6% at dx = a/100 for
        # a' = 0.6a, 1.2% at a/200), the others like dx.
        far = np.abs(x - (A_C - 2 * ap)) > 1.5 * patch.dx[0]
        if kap[k] <= 0.4:
            assert err[far].max() < 0.01, (kap[k], err[far].max())
        assert np.sqrt(np.mean(err[s.patch.inside[k, :, 0]] ** 2)) < 0.005
        assert err.max() < 0.03
        # stick zone: contiguous, at the leading edge, length 2a' within 2 cells
        stick = s.patch.inside[k, :, 0] & ~s.slip[k, :, 0]
        idx = np.flatnonzero(stick)
        # (the leading-edge cell itself, with p_n ~ 0.1 p0, may slip when a' is small)
        assert idx.max() >= np.flatnonzero(s.patch.inside[k, :, 0]).max() - 1
        assert np.all(np.diff(idx) == 1)
        assert abs(len(idx) * patch.dx[0] - 2 * ap) <= 2.01 * patch.dx[0]
    assert np.all(s.info["residual"] <= 1e-8)


def test_carter_normal_solve_2d_limit(ex):
    """The normal solver on the long strip gives the plane-strain Hertz p0 (CONTACT: 113.9 N/mm2)."""
    patch, Fp, p0 = _carter_patch(110, 1.1, solve_normal=True, ex=ex)
    assert p0 / 1e6 == pytest.approx(113.89, abs=0.01)
    assert patch.pressure.max() == pytest.approx(p0, rel=5e-3)


def test_carter_vs_contact_tractions(ex, reference_dir):
    """CONTACT's carter2d example (55 elements, dx = 0.04 mm, its own half-space
    pressure on a 200 mm strip): same discretisation, so the numbers agree to
    CONTACT's print precision: FX/(mu FN) = 0.6480 (4 digits: 1e-4), 30 adhesion
    and 20 slip elements, p_n and |p_t| per element printed with 3 significant
    digits (tolerance: 0.6 units of the third digit)."""
    rows = [r for r in csv.reader(l for l in open(reference_dir / "contact" / "contact_carter2d_tractions.csv")
                                  if not l.startswith("#"))]
    hdr, data = rows[0], np.array(rows[1:], dtype=float)
    X = data[:, hdr.index("X")] * 1e-3
    pt = data[:, hdr.index("ABS_PT")]
    pn = data[:, hdr.index("PN")]
    # CONTACT's element centres: x = -1.09 + 0.04 i mm (see the CSV's X column)
    patch, Fp, p0 = _carter_patch(55, 1.1, solve_normal=True, ex=ex, x0=-1.09e-3)
    s = ex.solve_exact(patch, (-0.00024, 0, 0), mu=MU_C, G=G_C, nu=NU_C, normal="patch")
    assert s.Fx[0] / (MU_C * patch.N[0]) == pytest.approx(0.6480, abs=1.5e-4)
    x = patch.x[0]
    idx = [int(np.argmin(np.abs(x - xv))) for xv in X]
    assert np.allclose(x[idx], X, atol=1e-9)

    def unit(v):
        return 10.0 ** (np.floor(np.log10(np.abs(v))) - 2)

    mine_t = np.abs(s.qx[0, idx, 0]) / 1e6
    mine_n = patch.pressure[0, idx, 0] / 1e6
    assert np.all(np.abs(mine_t - pt) <= 0.6 * unit(pt)), np.abs(mine_t - pt) / unit(pt)
    assert np.all(np.abs(mine_n - pn) <= 0.6 * unit(pn)), np.abs(mine_n - pn) / unit(pn)
    assert int((s.patch.inside[0] & ~s.slip[0]).sum()) == 30
    assert int(s.slip[0].sum()) == 20


# ---------------------------------------------------------------------------
# linear theory, symmetry, energy
# ---------------------------------------------------------------------------
def test_small_creepage_kalker_coefficients(ex, reference_dir):
    """60 x 60, nu = 0.25 (table rows directly): C11, C22, C23 within 2% for a/b = 0.5, 1, 2.
    (Discretised exact theory at 40-60 cells carries 1-2% of discretisation error.)"""
    rows = list(csv.DictReader(l for l in open(reference_dir / "contact" / "kalker_coefficients.csv")
                               if not l.startswith("#")))
    table = {(float(r["a_over_b"]), float(r["nu"])): r for r in rows}
    nu = 0.25
    ab = [0.5, 1.0, 2.0]
    c = 5e-3
    a = np.array([c * np.sqrt(r) for r in ab for _ in range(3)])
    b = np.array([c / np.sqrt(r) for r in ab for _ in range(3)])
    N = 1e5
    eps = 1e-7
    cr = np.tile(np.array([[eps, 0, 0], [0, eps, 0], [0, 0, eps / c]]), (3, 1))
    P = grid_patch(a, b, N, 60, 60)
    s = ex.solve_exact(P, cr, mu=0.3, G=G, nu=nu, normal="hertz")
    for i, r in enumerate(ab):
        ref = table[(r, nu)]
        C11 = -s.Fx[3 * i] / (G * c**2 * eps)
        C22 = -s.Fy[3 * i + 1] / (G * c**2 * eps)
        C23 = -s.Fy[3 * i + 2] / (G * c**3 * eps / c)
        C32 = s.Mz[3 * i + 1] / (G * c**3 * eps)          # Mz = G c^3 C23 eta
        assert C11 == pytest.approx(float(ref["C11"]), rel=0.02), (r, C11)
        assert C22 == pytest.approx(float(ref["C22"]), rel=0.02), (r, C22)
        assert C23 == pytest.approx(float(ref["C23"]), rel=0.02), (r, C23)
        assert C32 == pytest.approx(float(ref["C23"]), rel=0.03), (r, C32)


def test_symmetry_and_energy(ex):
    """Mirror symmetry y -> -y: (xi, eta, phi) -> (xi, -eta, -phi) gives (Fx, -Fy, -Mz);
    summed local power equals -V(xi Fx + eta Fy + phi Mz) within 2% at 30 and 60 cells
    (the pairing of centred slip and traction is exact up to the stick cells);
    the upwind-slip sum (CONTACT's own local power) is short by a first-order
    amount that shrinks with the grid."""
    cr = np.array([[1e-3, 8e-4, 0.4], [1e-3, -8e-4, -0.4], [0, 1e-3, 0], [0, -1e-3, 0]])
    up = []
    for n in (30, 60):
        P = grid_patch(np.full(4, 6e-3), 5e-3, 8e4, n, n)
        s = ex.solve_exact(P, cr, mu=0.3, G=G, nu=NU, V=20.0)
        assert s.Fx[1] == pytest.approx(s.Fx[0], rel=1e-9)
        assert s.Fy[1] == pytest.approx(-s.Fy[0], rel=1e-9)
        assert s.Mz[1] == pytest.approx(-s.Mz[0], rel=1e-9)
        assert s.Fy[3] == pytest.approx(-s.Fy[2], rel=1e-9)
        assert s.Mz[3] == pytest.approx(-s.Mz[2], rel=1e-9)
        assert abs(s.Fx[2]) < 1e-9 * abs(s.Fy[2])
        glob = s.rigid_slip_power
        assert np.all(glob > 0)
        np.testing.assert_allclose(s.power, glob, rtol=0.02)
        assert np.all(s.power_density >= 0)
        np.testing.assert_allclose(s.power_density, -(s.qx * s.sx + s.qy * s.sy))
        su = s.info["slip_upwind"]
        up.append((-(s.qx * su[..., 0] + s.qy * su[..., 1])).sum(axis=(1, 2)) * s.patch.cell_area / glob)
        # Coulomb: bound respected, slip opposite to traction in slip cells
        g = 0.3 * s.patch.pressure
        assert np.all(np.hypot(s.qx, s.qy) <= g * (1 + 1e-9) + 1e-9 * g.max())
        # F-residual (the stopping test) and the slip-direction misfit, which is
        # ill-conditioned in slip cells with vanishing slip next to the stick zone
        assert s.info["residual"].max() <= 1e-8
        assert s.info["slip_direction_residual"].max() < 1e-4
    assert np.all(up[1] > up[0]) and np.all(up[1] < 1.0)


# ---------------------------------------------------------------------------
# CONTACT published exact-theory outputs (fastsim_reference.md §4)
# ---------------------------------------------------------------------------
def test_contact_tractcurv_creep_curve(ex):
    """tractcurv: pure xi, a = 6.304, b = 12.61 mm, Fn = 106.7 kN, mu = 0.33, 48 x 44 cells
    on 1.1 x the ellipse, half-space pressure: Fx/(mu Fn) within 1% of CONTACT's."""
    ref = {1e-5: 0.007015, 4e-4: 0.2588, 8e-4: 0.4742, 1.2e-3: 0.6482, 2e-3: 0.8816, 2.8e-3: 0.9832}
    xs = np.array(list(ref))
    P = grid_patch(np.full(len(xs), 6.304e-3), 12.61e-3, 106.7e3, 48, 44, scale=1.1)
    s = ex.solve_exact(P, np.stack([-xs, 0 * xs, 0 * xs], 1), mu=0.33, G=8.2e10, nu=0.28, normal="numerical")
    np.testing.assert_allclose(s.Fx / (0.33 * 106.7e3), list(ref.values()), rtol=0.01)


def test_contact_fastsim_example_spin(ex):
    """`fastsim` example: a = 8, b = 4 mm, 82 kN, eta = -6.25e-4, phi = 0.625 1/m, 44 x 44
    on 1.1 x the ellipse, half-space pressure. CONTACT: Fy/(mu Fn) = -0.6074, Mz = -48.21 N m.
    With CONTACT's discretisation (spin rigid slip at x + dq/6) the numbers agree to the
    printed digits; tolerance 0.5% (brief: 1% Fy, 3% Mz). With the spin slip at the
    element centres (spin_offset = 0) Fy is 2.4% lower at this grid: large spin makes
    Fy sensitive to O(dx) details (-0.607, -0.617, -0.619 at 44, 88, 132 cells)."""
    P = grid_patch(8e-3, 4e-3, 82e3, 44, 44, scale=1.1)
    s = ex.solve_exact(P, (0.0, -6.25e-4, 0.625), mu=0.3, G=8.2e10, nu=0.28, normal="numerical")
    assert s.Fy[0] / (0.3 * 82e3) == pytest.approx(-0.6074, rel=0.005)
    assert s.Mz[0] == pytest.approx(-48.21, rel=0.005)
    s0 = ex.solve_exact(P, (0.0, -6.25e-4, 0.625), mu=0.3, G=8.2e10, nu=0.28, normal="numerical", spin_offset=0.0)
    assert s0.Fy[0] / (0.3 * 82e3) == pytest.approx(-0.6074, rel=0.03)


def test_exact_from_gap_tuple_and_errors(ex):
    """(h, dx, dy, N) input solves the normal problem; bad input raises."""
    A, B, N = 1.0, 1.0, 5e4
    a, b, p0, delta = hertz_ref(A, B, N)
    x, y, dx, dy, h = _hertz_gap_grid(A, B, a, b, 30)
    s = ex.solve_exact((h, dx, dy, N), (1e-3, 0, 0), mu=0.3, G=G, nu=NU)
    assert s.patch.N[0] == pytest.approx(N, rel=1e-9)
    assert s.patch.a[0] == pytest.approx(a, rel=0.03)       # second-moment estimate at 30 cells
    assert 0 < s.Fx[0] * -1 < 0.3 * N
    P = grid_patch(a, b, N, 10, 10, scale=1.2)
    with pytest.raises(ParameterError):
        ex.solve_exact(P, (1e-3, 0), mu=0.3)
    with pytest.raises(ParameterError):
        ex.solve_exact(P, (1e-3, 0, 0), mu=-1.0)
    with pytest.raises(ParameterError):
        ex.solve_exact(P, (1e-3, 0, 0), mu=0.3, normal="elliptic")
    with pytest.raises(ParameterError, match="numerical"):
        ex.solve_exact(P, (1e-3, 0, 0), mu=0.3, normal="nonhertz")     # the former name
    with pytest.raises(ParameterError):
        ex.solve_exact(P, (1e-3, 0, 0), mu=0.3, backend="cuda")
    with pytest.raises(ParameterError):
        ex.solve_exact("patch", (1e-3, 0, 0), mu=0.3)
    with pytest.raises(ContactError):
        ex.solve_exact(grid_patch(a, b, N, 10, 10, pressure=np.zeros((1, 10, 10))), (1e-3, 0, 0), mu=0.3,
                       normal="patch")                                    # no pressure


def test_batch_chunks_and_numpy_backend_agree(ex):
    """Batched solve = per-chunk solve; the Warp preconditioner kernel = its numpy twin."""
    rng = np.random.default_rng(3)
    n = 5
    P = grid_patch(rng.uniform(4e-3, 8e-3, n), rng.uniform(4e-3, 8e-3, n), 6e4, 24, 20)
    cr = np.c_[rng.uniform(-2e-3, 2e-3, n), rng.uniform(-2e-3, 2e-3, n), rng.uniform(-1, 1, n)]
    s1 = ex.solve_exact(P, cr, mu=0.3, G=G, nu=NU)
    s2 = ex.solve_exact(P, cr, mu=0.3, G=G, nu=NU, chunk=2)
    s3 = ex.solve_exact(P, cr, mu=0.3, G=G, nu=NU, backend="numpy")
    for s in (s2, s3):
        for f in ("Fx", "Fy", "Mz"):
            np.testing.assert_allclose(getattr(s, f), getattr(s1, f), rtol=1e-6, atol=1e-6 * 0.3 * 6e4)
        np.testing.assert_allclose(s.qx, s1.qx, atol=1e-6 * s1.patch.pressure.max())
    assert s2.qx.shape == s1.qx.shape and s2.info["iterations"].shape == (n,)


def test_comparison_figure(ex, tmp_path):
    """The side-by-side figure is written (FASTSIM from the patch stage when present)."""
    from railwear.plots import comparison_figure, save_figure

    P = grid_patch(6e-3, 4e-3, 5e4, 20, 16, scale=1.1)
    e = ex.solve_exact(P, (1e-3, -5e-4, 0.5), mu=0.3, G=G, nu=NU)
    f = ex.fastsim(P, (1e-3, -5e-4, 0.5), mu=0.3, G=G, nu=NU)
    path = tmp_path / "exact_vs_fastsim.png"
    save_figure(comparison_figure(f, e), path)
    assert path.exists() and path.stat().st_size > 10_000


@pytest.mark.parametrize("device", __import__("conftest").device_params())
def test_device_backend_matches_host(ex, device):
    """The all-on-device path (tile-FFT products, Warp GMRES kernels) gives the host
    solution to round-off (run on the CPU device here; on CUDA where present)."""
    rng = np.random.default_rng(4)
    n = 3
    P = grid_patch(rng.uniform(4e-3, 8e-3, n), rng.uniform(4e-3, 8e-3, n), 6e4, 16, 12)
    cr = np.c_[rng.uniform(-2e-3, 2e-3, n), rng.uniform(-2e-3, 2e-3, n), rng.uniform(-1, 1, n)]
    s1 = ex.solve_exact(P, cr, mu=0.3, G=G, nu=NU, backend="warp", device="cpu")
    s2 = ex.solve_exact(P, cr, mu=0.3, G=G, nu=NU, backend="device", device=device)
    for f in ("Fx", "Fy", "Mz"):
        np.testing.assert_allclose(getattr(s2, f), getattr(s1, f), rtol=1e-7, atol=1e-7 * 0.3 * 6e4)
    np.testing.assert_allclose(s2.qx, s1.qx, atol=1e-7 * s1.patch.pressure.max())
    assert np.all(s2.info["residual"] <= 1e-8)
    # the solution's fields, assembled on the device there: slip velocity to 1e-6 of the
    # rigid slip scale (the tractions agree to 1e-7 of mu p0, and the slip is their
    # product with the influence matrix), power density to 1e-6 of its maximum
    vs = np.abs(cr[:, :2]).max()
    for f in ("sx", "sy"):
        np.testing.assert_allclose(getattr(s2, f), getattr(s1, f), rtol=0, atol=1e-6 * vs)
    np.testing.assert_allclose(s2.info["slip_upwind"], s1.info["slip_upwind"], rtol=0, atol=1e-6 * vs)
    np.testing.assert_allclose(s2.power_density, s1.power_density, rtol=0, atol=1e-6 * s1.power_density.max())
    assert np.mean(s2.slip != s1.slip) < 0.01           # a cell on the stick/slip boundary may flip
    np.testing.assert_allclose(s2.stick_fraction, s1.stick_fraction, atol=0.01)
    for k in ("stick_residual", "slip_direction_residual", "bound_residual"):
        assert np.all(s2.info[k] < 1e-6), k


def test_cattaneo_shift(ex):
    """CONTACT's `cattaneo` example (carter_2d.md): sphere R = 50 mm on a plane, G = 200 MPa,
    nu = 0.42, a = 1 mm (Fn = 9.1954 N), mu = 0.4, Fx = -7/8 mu Fn -> stick radius
    theta a = 0.5 mm. Shift W_x: theory 8.17e-3 mm, CONTACT (19 x 19) 8.155e-3 mm.
    Tolerances: W within 0.3% of CONTACT and 0.5% of the theory at 19 x 19; at 40 x 40
    the area-equivalent stick radius within half a cell of 0.5 mm."""
    Gc, nuc, a, Fn, mu = 200e6, 0.42, 1e-3, 9.1954, 0.4
    for n in (19, 40):
        P = grid_patch(a, a, Fn, n, n)
        with pytest.warns(ContactWarning):          # CONTACT's grid: the contact reaches its edge
            s = ex.shift(P, mu=mu, force_x=-7 / 8 * mu * Fn, G=Gc, nu=nuc, normal="numerical")
        assert s.info["edge_contact"][0] > 0
        W = s.info["shift"][0]
        assert s.Fx[0] == pytest.approx(-7 / 8 * mu * s.patch.N[0], rel=1e-6)
        assert s.patch.pressure.max() == pytest.approx(4.3905e6, rel=0.005)
        if n == 19:
            assert W == pytest.approx(8.155e-6, rel=3e-3)
            assert W == pytest.approx(8.17e-6, rel=5e-3)
        else:
            stick = s.patch.inside[0] & ~s.slip[0]
            r_st = np.sqrt(stick.sum() * P.dx[0] * P.dy[0] / np.pi)
            assert abs(r_st - 0.5e-3) < 0.5 * P.dx[0]
            # slip only outside, stick only inside the Cattaneo circle (one cell of slack)
            R = np.hypot(P.x[0][:, None], P.y[0][None, :])
            assert np.all(R[stick] < 0.5e-3 + P.dx[0])
            assert np.all(R[s.slip[0]] > 0.5e-3 - P.dx[0])
    with pytest.raises(ContactError):
        ex.shift(P, mu=mu, force_x=2 * mu * Fn, G=Gc, nu=nuc)


def test_gap_from_distance_hertzian_profile(ex):
    """A distance function with a parabolic lateral gap gives the Hertz gap
    A x^2 + B y^2 with A = cos(angle)/(2 r), and then the Hertz contact."""
    from types import SimpleNamespace

    s_w = np.linspace(-0.05, 0.05, 2001)
    Blat, s0, angle, r = 2.0, 0.004, 0.03, 0.46
    gap = (Blat / np.cos(angle)) * (s_w - s0) ** 2 + 1e-5
    dist = SimpleNamespace(s_wheel=s_w, gap=np.broadcast_to(gap, (1, 2, s_w.size)))
    h, dx, dy, x, y = ex.gap_from_distance(dist, 0, 1, s0, angle, r, nx=40, ny=40, half_x=8e-3, half_y=8e-3)
    A = np.cos(angle) / (2 * r)
    href = A * x[:, None] ** 2 + Blat * y[None, :] ** 2
    assert np.abs(h - (href - href.min())).max() < 1e-3 * href.max()
    N = 8e4
    a, b, p0, _ = hertz_ref(A, Blat, N)
    sol = ex.solve_normal(h, dx, dy, N=N, G=G, nu=NU)
    assert sol.pressure.max() == pytest.approx(p0, rel=0.01)
    with pytest.raises(ContactError):
        ex.gap_from_distance(dist, 0, 1, s0, angle, r, nx=40, ny=40, half_x=8e-3, half_y=0.1)


def test_edge_contact_flagged(ex):
    """A contact that reaches the grid's edge is counted in info["edge_contact"] and,
    where it is cut off there, warned about. 20 x 20 cells over +-1.05 a: the
    numerical normal problem's contact spreads to 16 elements of the outermost rows
    and columns (warning); Hertz's prescribed ellipse touches the edge with 8 but
    fits the grid (counted, no warning); over +-0.9 a the ellipse is cut off
    (warning); over +-1.2 a the contact stays inside (0); a grid that lies inside
    the contact (every edge element in contact) is refused."""
    import warnings

    P = grid_patch(6e-3, 4e-3, 5e4, 20, 20, scale=1.05)
    with pytest.warns(ContactWarning, match="edge of the patch grid"):
        s = ex.solve_exact(P, (1e-3, 0, 0), mu=0.3, G=G, nu=NU, normal="numerical")
    assert s.info["edge_contact"].tolist() == [16]
    with pytest.warns(ContactWarning):
        sol = ex.solve_normal(ex.hertz_gap(P, G=G, nu=NU), P.dx, P.dy, N=P.N, G=G, nu=NU, x=P.x, y=P.y)
    assert sol.edge_contact.tolist() == [16]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s1 = ex.solve_exact(P, (1e-3, 0, 0), mu=0.3, G=G, nu=NU, normal="hertz")
        s2 = ex.solve_exact(grid_patch(6e-3, 4e-3, 5e4, 20, 20, scale=1.2), (1e-3, 0, 0), mu=0.3, G=G, nu=NU,
                            normal="numerical")
    assert s1.info["edge_contact"].tolist() == [8]
    assert s2.info["edge_contact"].tolist() == [0]
    with pytest.warns(ContactWarning, match="cut off"):
        s3 = ex.solve_exact(grid_patch(6e-3, 4e-3, 5e4, 20, 20, scale=0.9), (1e-3, 0, 0), mu=0.3, G=G, nu=NU)
    assert s3.info["edge_contact"][0] > 8
    with pytest.raises(ContactError, match="whole edge"):
        ex.solve_exact(grid_patch(6e-3, 4e-3, 5e4, 20, 20, scale=0.6), (1e-3, 0, 0), mu=0.3, G=G, nu=NU)


def test_default_elastic_constants_are_steel(ex):
    """G=None, nu=None mean the default steel (G = E/(2(1+nu)), E = 210 GPa, nu = 0.28):
    the same numbers as passing those constants, and not those of the former G = 8.203e10."""
    P = grid_patch(6e-3, 4e-3, 5e4, 16, 16, scale=1.1)
    G_steel = 2.1e11 / (2 * 1.28)
    assert ex.STEEL.G == G_steel
    s0 = ex.solve_exact(P, (1e-3, 0, 0.2), mu=0.3, normal="numerical")
    s1 = ex.solve_exact(P, (1e-3, 0, 0.2), mu=0.3, normal="numerical", G=G_steel, nu=0.28)
    np.testing.assert_array_equal(s0.qx, s1.qx)
    np.testing.assert_array_equal(s0.patch.pressure, s1.patch.pressure)
    s2 = ex.solve_exact(P, (1e-3, 0, 0.2), mu=0.3, normal="numerical", G=8.203e10, nu=0.28)
    assert not np.array_equal(s0.patch.pressure, s2.patch.pressure)

"""Hertz normal contact against closed forms, CONTACT's printed check values,
a derived wheel-rail case and the classical table of Hertz coefficients."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from railwear.contact.kalker import kalker_coefficients
from railwear.contact import (
    STEEL,
    Material,
    hertz,
    hertz_curvatures,
    hertz_gap,
    hertz_patch,
    hertz_pressure,
    patches_from_geometry,
)
from railwear.errors import ContactError, ParameterError


def test_circle_closed_form():
    # identical bodies, A = B: a^3 = (3/2) N (1 - nu^2) / (E (A + B)), delta = a^2 (A + B)
    E, nu, A, N = 2.1e11, 0.28, np.array([1.0, 10.0, 0.5]), np.array([1e3, 5e4, 1e5])
    h = hertz(A, A, N, E=E, nu=nu)
    a = (1.5 * N * (1 - nu**2) / (E * 2 * A)) ** (1 / 3)
    np.testing.assert_allclose(h.a, a, rtol=1e-12)
    np.testing.assert_allclose(h.b, a, rtol=1e-12)
    np.testing.assert_allclose(h.p0, 3 * N / (2 * np.pi * a * a), rtol=1e-12)
    np.testing.assert_allclose(h.approach, a * a * 2 * A, rtol=1e-12)


def test_contact_cattaneo_case():
    # CONTACT user guide (Cattaneo example): G = 200 N/mm^2, nu = 0.42, A = B = 0.01/mm,
    # a = 1 mm for F_n = 9.1954 N, p_max = 4.3905 N/mm^2 (5 printed digits -> rtol 1e-4)
    G, nu = 200e6, 0.42
    h = hertz(10.0, 10.0, 9.1954, E=2 * G * (1 + nu), nu=nu)
    assert h.a == pytest.approx(1e-3, rel=1e-4)
    assert h.p0 == pytest.approx(4.3905e6, rel=1e-4)


@pytest.mark.parametrize("A1, B1, N, a, b, c, p0", [
    # fastsim.inp: AA = 8, BB = 4 mm, printed A1, B1 [1/mm], c = 5.657 mm, continuous p0 = 1223.50 N/mm^2
    (0.8464e-3, 0.2406e-2, 82e3, 8e-3, 4e-3, 5.657e-3, 1223.50e6),
    # tractcurv.inp: A1 = 0.0008, B1 = 0.2814e-3 1/mm, AA = 6.304, BB = 12.61 mm, c = 8.915 mm
    (0.8e-3, 0.2814e-3, 106.7e3, 6.304e-3, 12.61e-3, 8.915e-3, None),
])
def test_contact_printed_values(A1, B1, N, a, b, c, p0):
    # CONTACT prints A1, B1 with 4 significant digits: the semi-axes follow to ~3e-4
    G, nu = 82e9, 0.28
    h = hertz(A1 * 1e3, B1 * 1e3, N, E=2 * G * (1 + nu), nu=nu)
    assert h.a == pytest.approx(a, rel=5e-4)
    assert h.b == pytest.approx(b, rel=5e-4)
    assert h.c == pytest.approx(c, rel=5e-4)
    if p0 is not None:
        assert h.p0 == pytest.approx(p0, rel=5e-4)


def test_wheel_rail_example():
    # docs/theory/hertz.md: wheel R = 0.46 m, rail crown R = 0.30 m, N = 100 kN, E = 210 GPa,
    # nu = 0.3: a = 7.1617 mm, b = 5.3872 mm, p0 = 1237.6 MPa, delta = 0.10412 mm (5 digits)
    h = hertz(1 / (2 * 0.46), 1 / (2 * 0.30), 1e5, E=210e9, nu=0.3)
    assert h.a == pytest.approx(7.1617e-3, rel=1e-4)
    assert h.b == pytest.approx(5.3872e-3, rel=1e-4)
    assert h.p0 == pytest.approx(1237.6e6, rel=1e-4)
    assert h.approach == pytest.approx(0.10412e-3, rel=1e-4)
    # different-body form with the same materials gives the same answer
    h2 = hertz(1 / (2 * 0.46), 1 / (2 * 0.30), 1e5, E1=210e9, nu1=0.3, E2=210e9, nu2=0.3)
    assert h2.a == pytest.approx(h.a, rel=1e-14)


# Timoshenko & Goodier, Theory of Elasticity, 2nd ed. (1951), Art. 140, table of the
# Hertz coefficients m, n against theta, cos(theta) = |B - A| / (A + B). Three printed
# decimals; the entries carry rounding/computation errors of up to ~0.002 (Cooper,
# J. Appl. Mech. 36 (1969) 296, notes errors in the historical tables). The 10 and 20
# degree entries of that table (m = 6.612, 3.778; n = 0.319, 0.408) are off by up to
# 0.04 from the exact elliptic-integral values and are not used here.
TIMOSHENKO_MN = [
    (30, 2.731, 0.493), (35, 2.397, 0.530), (40, 2.136, 0.567), (45, 1.926, 0.604),
    (50, 1.754, 0.641), (55, 1.611, 0.678), (60, 1.486, 0.717), (65, 1.378, 0.759),
    (70, 1.284, 0.802), (75, 1.202, 0.846), (80, 1.128, 0.893), (85, 1.061, 0.944),
    (90, 1.000, 1.000),
]


def test_classical_mn_table():
    th, m_t, n_t = (np.array(v, dtype=float) for v in zip(*TIMOSHENKO_MN))
    ct = np.cos(np.radians(th))
    A, B = 1 - ct, 1 + ct   # B >= A: the major axis lies along x
    E, nu, N = 2.1e11, 0.3, 1e4
    h = hertz(A, B, N, E=E, nu=nu)
    k = (1 - nu**2) / (np.pi * E)
    base = (3 * np.pi * N * 2 * k / (4 * (A + B))) ** (1 / 3)
    np.testing.assert_allclose(h.a / base, m_t, atol=2.5e-3)
    np.testing.assert_allclose(h.b / base, n_t, atol=2.5e-3)
    # exact forms m = (2E/(pi g^2))^(1/3), n = (2E g/pi)^(1/3) hold to machine precision
    from scipy.special import ellipe
    g = h.b / h.a
    np.testing.assert_allclose(h.a / base, (2 * ellipe(1 - g**2) / (np.pi * g**2)) ** (1 / 3), rtol=1e-10)


def test_axis_ratio_monotone_and_symmetric():
    r = np.geomspace(1e-3, 1e3, 301)   # B/A
    h = hertz(np.ones_like(r), r, 1e4)
    ab = h.a / h.b
    assert np.all(np.diff(ab) > 0), "a/b must increase with B/A (the ellipse lengthens along the flatter x)"
    h_inv = hertz(r, np.ones_like(r), 1e4)
    np.testing.assert_allclose(ab * (h_inv.a / h_inv.b), 1.0, rtol=1e-10)
    np.testing.assert_allclose(h.c, h_inv.c, rtol=1e-10)


def test_bad_input_raises():
    with pytest.raises(ContactError):
        hertz(-1.0, 1.0, 1e4)
    with pytest.raises(ContactError):
        hertz(1.0, 1.0, 0.0)
    with pytest.raises(ParameterError):
        hertz(1.0, 1.0, 1e4, nu=0.7)
    with pytest.raises(ParameterError):
        hertz(1.0, np.nan, 1e4)


def test_hertz_patch_load_and_shape():
    # discrete sum of the Hertz pressure: midpoint quadrature of sqrt(1 - r^2), error
    # ~ (dx/a)^1.5 at the rim: below 0.5% at 40 x 40 and smaller at 80 x 80
    p40 = hertz_patch([6e-3, 4e-3], [4e-3, 8e-3], 1e5, nx=40, ny=40)
    p80 = hertz_patch([6e-3, 4e-3], [4e-3, 8e-3], 1e5, nx=80, ny=80)
    e40 = np.abs(p40.pressure.sum(axis=(1, 2)) * p40.cell_area / 1e5 - 1)
    e80 = np.abs(p80.pressure.sum(axis=(1, 2)) * p80.cell_area / 1e5 - 1)
    assert np.all(e40 < 5e-3) and np.all(e80 < e40)
    assert p40.pressure.shape == (2, 40, 40) and np.all(p40.pressure[~p40.inside] == 0)


def test_hertz_patch_margin_keeps_the_ellipse_inside():
    a, b, N = [6e-3, 4e-3], [4e-3, 8e-3], 1e5
    p0 = hertz_patch(a, b, N, nx=40, ny=40)
    same = hertz_patch(a, b, N, nx=40, ny=40, margin=0.0)
    for k in ("x", "y", "dx", "dy", "inside", "pressure"):
        np.testing.assert_array_equal(getattr(p0, k), getattr(same, k))
    # without a margin the grid is the ellipse's box: the ellipse touches its edge cells
    assert p0.inside[:, [0, -1], :].any() and p0.inside[:, :, [0, -1]].any()
    for margin in (0.05, 0.1):
        p = hertz_patch(a, b, N, nx=40, ny=40, margin=margin)
        # nx x ny cells over [-(1+margin) a, (1+margin) a] x [-(1+margin) b, (1+margin) b]
        np.testing.assert_allclose(p.dx, 2 * (1 + margin) * np.array(a) / 40, rtol=1e-15)
        np.testing.assert_allclose(p.x[:, 0] - p.dx / 2, -(1 + margin) * np.array(a), rtol=1e-14)
        np.testing.assert_allclose(p.y[:, -1] + p.dy / 2, (1 + margin) * np.array(b), rtol=1e-14)
        # the whole ellipse lies inside: a ring of cells out of contact all round
        assert not p.inside[:, [0, -1], :].any() and not p.inside[:, :, [0, -1]].any()
        # load balance: the discrete load is N within the quadrature error
        err = np.abs(p.pressure.sum(axis=(1, 2)) * p.cell_area / 1e5 - 1)
        assert np.all(err < 2e-3)
        np.testing.assert_array_equal(p.a, p0.a)
    with pytest.raises(ParameterError):
        hertz_patch(a, b, N, margin=-0.1)
    with pytest.raises(ParameterError):
        hertz_patch(a, b, N, nx=1)
    with pytest.raises(ContactError):
        hertz_patch(a, b, 0.0)


def test_hertz_curvatures_gap_and_pressure():
    # hertz_curvatures inverts hertz (identical bodies: E* = G/(1 - nu)); defaults are STEEL's
    assert STEEL == Material(E=2.1e11, nu=0.28) and STEEL.G == 2.1e11 / (2 * 1.28)
    for E, nu in ((-2.1e11, 0.28), (float("nan"), 0.28), (0.0, 0.28), (2.1e11, 0.5), (2.1e11, -0.1), (2.1e11, 0.7)):
        with pytest.raises(ParameterError, match="E must|nu must"):
            Material(E=E, nu=nu)
    a = np.array([6e-3, 4e-3, 5e-3])
    b = np.array([4e-3, 8e-3, 5e-3])
    N = np.array([1e5, 5e4, 8e4])
    A, B = hertz_curvatures(a, b, N)
    A2, B2 = hertz_curvatures(a, b, N, STEEL.G, STEEL.nu)
    np.testing.assert_array_equal(A, A2)
    np.testing.assert_array_equal(B, B2)
    assert A[0] < B[0] and A[1] > B[1] and A[2] == pytest.approx(B[2], rel=1e-12)
    h = hertz(A, B, N)
    np.testing.assert_allclose(h.a, a, rtol=1e-12)
    np.testing.assert_allclose(h.b, b, rtol=1e-12)
    p = hertz_patch(a, b, N, nx=20, ny=16)
    gap = hertz_gap(p)
    np.testing.assert_allclose(gap, A[:, None, None] * p.x[:, :, None] ** 2 + B[:, None, None] * p.y[:, None, :] ** 2,
                               rtol=1e-14)
    np.testing.assert_allclose(hertz_pressure(p), p.pressure, rtol=1e-14, atol=1e-14 * p.pressure.max())


def test_patches_from_geometry():
    n, K = 3, 2
    z = np.zeros((n, 2, K))
    valid = z.astype(bool)
    valid[:, :, 0] = True
    valid[1, 1, 1] = True
    cg = SimpleNamespace(valid=valid, curv_wheel_roll=z + 1 / 0.46, curv_wheel_lat=z + 0.0,
                         curv_rail_lat=z + 1 / 0.3)
    N = np.where(valid, 8e4, 0.0)
    N[2, 0, 0] = 0.0   # unloaded contact: no patch
    patch, idx = patches_from_geometry(cg, N, nx=20, ny=16, E=210e9, nu=0.3)
    assert patch.n == 6 and idx.shape == (6, 3)
    assert [2, 0, 0] not in idx.tolist() and [1, 1, 1] in idx.tolist()
    h = hertz(1 / (2 * 0.46), 1 / (2 * 0.3), 8e4, E=210e9, nu=0.3)
    np.testing.assert_allclose(patch.a, h.a, rtol=1e-12)
    np.testing.assert_allclose(patch.b, h.b, rtol=1e-12)
    cg_bad = SimpleNamespace(valid=valid, curv_wheel_roll=z + 1 / 0.46, curv_wheel_lat=z - 10.0,
                             curv_rail_lat=z + 1 / 0.3)
    with pytest.raises(ContactError, match="non-Hertzian"):
        patches_from_geometry(cg_bad, N)


def test_kalker_coefficients_contact_check_values():
    # docs/theory/kalker.md: CONTACT linrol at nu = 0.28 (4-5 printed digits)
    c = kalker_coefficients(0.5, 0.28)
    np.testing.assert_allclose(c[:3], [3.7335, 3.0256, 0.9435], rtol=1e-4)
    c = kalker_coefficients(2.0, 0.28)
    np.testing.assert_allclose(c[:3], [5.2037, 4.9715, 2.6566], rtol=1e-4)
    # table nodes reproduced exactly, C11 = C22 at nu = 0 (property of the solution)
    c = kalker_coefficients(np.array([0.1, 0.5, 1.0, 2.0, 10.0]), 0.0)
    np.testing.assert_allclose(c[0], c[1], rtol=1e-12)
    np.testing.assert_allclose(kalker_coefficients(1.0, 0.25)[:4], [4.12, 3.67, 1.47, 1.19], rtol=1e-12)
    # tractcurv flexibility: FLX1 = 8a/(3 C11 G) = 5.491e-05 mm^3/N for a = 6.304 mm, G = 82000 N/mm^2
    assert 8 * 6.304 / (3 * kalker_coefficients(0.5, 0.28)[0] * 82000) == pytest.approx(5.491e-5, rel=2e-4)

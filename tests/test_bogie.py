"""Tests of the two-axle bogie (railwear.wheelset.BogieModel and its batched engine;
docs/theory/bogie.md).

The linear checks use a conical wheelset (tan(gamma) = 0.05, no flange) on crowned rails
(crown radius 0.3 m) with Kalker's linear creep law without spin (C11, C22), as the
wheelset's linear curving test (tests/test_curving.py): the steady curving of the bogie is
compared with the closed-form linear solution of docs/theory/bogie.md, the eigenvalues of
the near-rigid bogie at low speed with the quasi-static (kinematic) solution, which for
k_g = 0 is Wickens' rigid-truck wavelength. The batched kernel engine is checked against
the scalar SciPy path (Shen-Hedrick-Elkins law on the same cone, S1002/UIC60 1:40 for the
flange contact).
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from railwear.errors import ParameterError
from railwear.geometry import TrackSetup, WheelRailGeometry
from railwear.wheelset import BogieModel, BogieParams, Curve, WheelsetModel, WheelsetParams
from railwear.wheelset.bogie_batch import BogieBatchResult, bogie_batch_engine
from test_curving import TAN_GAMMA, cone_wheel, crowned_rail, kalker_no_spin
from test_curving import coefficients as curving_coefficients

os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_dynamics")

P = WheelsetParams()
BP = BogieParams()
V = 20.0


@pytest.fixture(scope="module")
def geo():
    """The cone on the crowned rail of tests/test_curving.py."""
    return WheelRailGeometry(cone_wheel(TAN_GAMMA), crowned_rail(), TrackSetup(rail_gauge_point=0.0), grid=2e-4,
                             device="cpu")


def _wheelset(geo, law):
    return WheelsetModel(geo, P, contact_law=law, y_max=0.008, n_y=41, yaw_max=0.004, n_yaw=3, dy_core=0)


@pytest.fixture(scope="module")
def linear_ws(geo):
    return _wheelset(geo, kalker_no_spin)


@pytest.fixture(scope="module")
def she_bogie(geo):
    return BogieModel(_wheelset(geo, "she"))


def coefficients(ws, geo):
    """Linear coefficients of the centred cone (tests/test_curving.py's, which reads only speed-free
    contact fields) in the bogie's form: conicity over r0 ``L``, arm e, f11, f22' = f22 (1 - r0 phi_y)
    / cos^2(delta0), roll factor rho = 1 - r0 phi_y, k_g."""
    c = curving_coefficients(ws, geo)
    rho = 1.0 - c["r0"] * c["phi_y"]
    return dict(L=c["lam"] / c["r0"], e=c["e"], r0=c["r0"], f11=c["f11"], f22=c["f22"] * rho / math.cos(c["d0"]) ** 2,
                rho=rho, phi_y=c["phi_y"], k_g=c["k_g"])


def linear_bogie_curving(c, p, bp, V, curve):
    """(y1, psi1, y2, psi2, y_f, psi_f) of the closed-form linear steady-curving solution
    (docs/theory/bogie.md, eqs. (B1)-(B4))."""
    kap = curve.curvature
    a_y = curve.lateral_acceleration_y(V)
    F_u = p.m * a_y + (p.I_y * V * V * kap * c["phi_y"] / c["r0"] if p.gyro else 0.0)
    S, L, e, f11, kg = 2.0 * c["f22"], c["L"], c["e"], c["f11"], c["k_g"]
    Kp, b = bp.K_py, bp.b
    cc = 2.0 * e * f11 / bp.K_ppsi
    Ke = Kp * bp.K_sy / (2 * Kp + bp.K_sy)
    Fa = Kp * (bp.m_f + bp.m_b) * a_y / (2 * Kp + bp.K_sy)
    Dd = S * cc * L + kg + Kp
    A11, A12 = S * cc * L + kg + Ke, -S
    A21, A22 = 4 * e * f11 * L, 2 * Kp * b * b * (S * cc * L + kg) / Dd + bp.K_spsi
    r1 = -S * cc * e * kap - Ke * kap * b * b / 2 - Fa - F_u
    r2 = -2 * Kp * b * b * S * kap / Dd - 4 * e * e * f11 * kap
    det = A11 * A22 - A12 * A21
    ys = (r1 * A22 - A12 * r2) / det
    pf = (A11 * r2 - A21 * r1) / det
    yd = (Kp * b * pf - S * kap * b) / Dd
    ps = pf - cc * (L * ys + e * kap)
    pd = -kap * b - cc * L * yd
    yf = (2 * Kp * (ys + kap * b * b / 2) - (bp.m_f + bp.m_b) * a_y) / (2 * Kp + bp.K_sy)
    return np.array([ys + yd, ps + pd, ys - yd, ps - pd, yf, pf])


POS = [0, 1, 4, 5, 8, 9]       # y, psi of the wheelsets and the frame in the state


@pytest.mark.parametrize("curve", [Curve(3000.0, "right"), Curve(2000.0, "right", 0.03),
                                   Curve(2500.0, "left", 0.06)], ids=["R3000", "R2000-cant", "R2500-left-excess"])
def test_steady_curving_matches_linear_solution(linear_ws, geo, curve):
    """The bogie's steady state in a curve (the zero of its accelerations) is the closed-form linear
    steady-curving solution: lateral offsets and angles of attack of both wheelsets, the frame's
    offset and yaw, within 1 % (the brief's tolerance; the linearisation errors are O(y / e) and
    O(kappa y); observed < 1e-4 but 5e-4 on a near-zero yaw)."""
    bogie = BogieModel(linear_ws)
    ref = linear_bogie_curving(coefficients(linear_ws, geo), P, BP, V, curve)
    q = bogie.steady_state(V, curve)
    np.testing.assert_allclose(q[POS], ref, rtol=0.01)
    assert np.all(q[[2, 3, 6, 7, 10, 11]] == 0)


def test_run_into_curve_settles_on_linear_solution(linear_ws, geo):
    """The steady curving comes out of the dynamics: run from the centred state at rest into a
    curve of 2000 m with 30 mm cant for 7 s (the slowest mode decays as exp(-1.15 t)), the
    positions and the leading wheelset's angle of attack reach the linear solution within 1 %."""
    curve = Curve(2000.0, "right", 0.03)
    bogie = BogieModel(linear_ws)
    ref = linear_bogie_curving(coefficients(linear_ws, geo), P, BP, V, curve)
    res = bogie.simulate(V, (0.0, 7.0), None, dt_out=0.01, curve=curve, rtol=1e-6)
    np.testing.assert_allclose(res.final_state[POS[:3] + POS[4:]], ref[[0, 1, 2, 4, 5]], rtol=0.01)
    assert abs(res.angle_of_attack[-1] / ref[1] - 1) < 0.01
    assert res.y.shape == (2, res.t.size) and res.creepages.shape[:2] == (2, res.t.size)
    w0 = res.wheelset(0)
    np.testing.assert_array_equal(w0.states, res.states[:, :4])


def test_near_rigid_bogie_eigenvalues_are_kinematic(linear_ws, geo):
    """With very stiff primary springs and no secondary suspension the bogie is a rigid truck;
    at low speed (1 m/s, inertia negligible) its slow eigenvalues are V sigma with sigma the
    roots of sigma^2 + B sigma + C = 0 of the quasi-static creep balance (docs/theory/bogie.md,
    the rigid truck), whose frequency without gravitational stiffness is Wickens' kinematic
    wavelength 2 pi sqrt(r0 e / lambda (1 + b^2 f22 / (e^2 f11))). Within 2 % (inertia terms
    O(m V^2 / (f L)) ~ 1e-3, the springs' flexibility ~ f / K ~ 1e-3)."""
    bp = replace(BP, k_px=5e9, k_py=1e9, k_sy=0.0, c_sy=0.0, k_ss=0.0, c_sx=0.0)
    bogie = BogieModel(linear_ws, bp)
    c = coefficients(linear_ws, geo)
    v = 1.0
    lam = bogie.eigenvalues(v)
    slow = lam[np.abs(lam) < 5.0]
    osc = slow[slow.imag > 0]
    assert osc.size == 1, lam
    e, b, f11, f22, kg, rho = c["e"], bp.b, c["f11"], c["f22"], c["k_g"], c["rho"]
    J = e * e * f11 + rho * b * b * f22
    kgh = kg / (2 * f22)
    B = kgh / rho + kg * b * b / (2 * J)
    C = (e * f11 * c["L"] + kg * b * b * kgh / 2) / (J * rho)
    sigma = (-B + 1j * math.sqrt(4 * C - B * B)) / 2
    assert abs(osc[0] / (v * sigma) - 1) < 0.02, (osc[0], v * sigma)
    # the kinematic wavelength alone (k_g = 0) is the frequency's leading term
    L_kin = 2 * math.pi * math.sqrt(e / c["L"] * (1 + b * b * f22 / (e * e * f11)))
    assert abs(2 * math.pi * v / L_kin / osc[0].imag - 1) < 0.15


def test_batched_equals_scalar_over_2s(she_bogie):
    """Two bogies (tangent track from an offset, a right curve with cant) in one launch: the
    kernel's Dormand-Prince path and the scalar LSODA path agree within the integration
    tolerance over 2 s (rtol 1e-8 both: 1e-5 of the state's range), and the kernel's
    right-hand side equals the scalar one to round-off."""
    curves = [None, Curve(2500.0, "right", 0.03)]
    q0 = np.zeros(12)
    q0[0] = 2e-3
    rng = np.random.default_rng(1)
    Q = rng.uniform(-1, 1, (16, 12)) * np.tile([3e-3, 2e-3, 0.05, 0.05], 3)
    d = bogie_batch_engine(she_bogie).derivatives(Q, 30.0, curves[1])
    ref = np.array([she_bogie.rhs(0.0, q, 30.0, curves[1]) for q in Q])
    assert np.all(np.abs(d[:, :12] - ref) <= 1e-12 * np.abs(ref).max(axis=0))
    res = she_bogie.simulate(30.0, (0.0, 2.0), np.array([q0, np.zeros(12)]), dt_out=0.01, rtol=1e-8, curve=curves)
    assert isinstance(res, BogieBatchResult)
    for i, cv in enumerate(curves):
        s = she_bogie.simulate(30.0, (0.0, 2.0), q0 if i == 0 else np.zeros(12), dt_out=0.01, rtol=1e-8,
                               curve=cv)
        span = np.ptp(s.states, axis=0) + 1e-12
        assert np.all(np.abs(res.states[i] - s.states).max(axis=0) < 1e-5 * span), i
        np.testing.assert_allclose(res[i].normal_force, s.normal_force, rtol=1e-4, atol=1e-4 * P.Q)
    assert res.creepages.shape[:3] == (2, 2, res.t.size)
    assert np.all(res.status == np.array(["finished"] * 2))


def test_batched_equals_scalar_on_an_irregular_track(she_bogie):
    """On an ERRI "low" track (alignment and cross-level, seeded) the scalar SciPy path takes the
    same ``track=`` and ``x0`` as the kernel engine and agrees with it within the tolerance of the
    ideal-track comparison above (rtol 1e-8 both: 1e-5 of each state's range over the run), from
    an offset and from rest, the bogie starting 20 m into the track; the contact forces within
    1e-4 of the wheel load."""
    from railwear.track import Irregularities

    tr = Irregularities.erri("low").realise(200.0, 0.25, seed=7)
    q0 = np.zeros(12)
    q0[0] = 2e-3
    T, x0 = 1.0, 20.0
    res = she_bogie.simulate(30.0, (0.0, T), np.array([q0, np.zeros(12)]), dt_out=0.01, rtol=1e-8, track=tr,
                             x0=x0)
    assert isinstance(res, BogieBatchResult)
    ideal = she_bogie.simulate(30.0, (0.0, T), np.zeros(12), dt_out=0.01, rtol=1e-8)
    for i, q in enumerate((q0, np.zeros(12))):
        s = she_bogie.simulate(30.0, (0.0, T), q, dt_out=0.01, rtol=1e-8, track=tr, x0=x0)
        span = np.ptp(s.states, axis=0) + 1e-12
        assert np.all(np.abs(res.states[i] - s.states).max(axis=0) < 1e-5 * span), i
        np.testing.assert_allclose(res[i].normal_force, s.normal_force, rtol=1e-4, atol=1e-4 * P.Q)
    # the track moves the bogie: from rest it runs off the centre line (> 0.1 mm), unlike on the ideal track
    assert np.max(np.abs(s.states[:, 0])) > 1e-4 and np.max(np.abs(ideal.states[:, 0])) < 1e-9
    with pytest.raises(ParameterError, match="track"):        # the scalar path checks the track's range too
        she_bogie.simulate(30.0, (0.0, 10.0), np.zeros(12), track=tr, x0=x0)


def test_identical_trajectories_bit_identical(she_bogie):
    """n identical bogies give bit-identical results on the CPU, equal to the one run alone."""
    q0 = np.zeros(12)
    q0[0], q0[8] = 3e-3, 1e-3
    many = she_bogie.simulate(40.0, (0.0, 0.5), np.tile(q0, (5, 1)), dt_out=0.01, rtol=1e-6, contacts=False)
    one = she_bogie.simulate(40.0, (0.0, 0.5), q0[None], dt_out=0.01, rtol=1e-6, contacts=False)
    for i in range(5):
        np.testing.assert_array_equal(many.states[i], one.states[0])
        np.testing.assert_array_equal(many.W_diss[i], one.W_diss[0])


def test_left_curve_mirrors_right_curve(she_bogie):
    """A left curve is the mirror image (y, psi -> -y, -psi) of the right one: bit for bit in the
    right-hand side (states on table nodes) and along the batched kernel's run into the curve
    (the table's grid is exactly symmetric and its interpolation and the wheelset's force sums
    exactly odd under the mirror: tests/test_sides.py says why); the SciPy path within 1e-6 of
    each state's range (its sums over the contacts run left wheel first, so the two runs take
    slightly different steps: the integration tolerance, rtol 1e-8, amplified)."""
    right, left = Curve(2500.0, "right", 0.05), Curve(2500.0, "left", 0.05)
    for q in (np.zeros(12), np.tile([0.0, 0.0, 0.01, -0.02], 3)):
        np.testing.assert_array_equal(she_bogie.rhs(0.0, q, 30.0, right), -she_bogie.rhs(0.0, -q, 30.0, left))
    r = she_bogie.simulate(30.0, (0.0, 0.5), None, dt_out=0.01, curve=right, rtol=1e-8)
    m = she_bogie.simulate(30.0, (0.0, 0.5), None, dt_out=0.01, curve=left, rtol=1e-8)
    scale = np.abs(r.states).max(axis=0)
    assert np.all(np.abs(r.states + m.states).max(axis=0) <= 1e-6 * scale)
    b = she_bogie.simulate(30.0, (0.0, 0.5), np.zeros((2, 12)), dt_out=0.01, curve=[right, left], rtol=1e-8,
                           contacts=False)
    np.testing.assert_array_equal(b.states[0], -b.states[1])


@pytest.mark.parametrize("call, match", [
    (lambda bg: BogieParams(m_f=-1.0), "BogieParams.m_f"),
    (lambda bg: BogieParams(k_py=float("nan")), "BogieParams.k_py"),
    (lambda bg: BogieParams(b="wide"), "BogieParams.b"),
    (lambda bg: BogieModel("not a model"), "wheelset"),
    (lambda bg: BogieModel(bg.wheelset, params=WheelsetParams()), "params"),
    (lambda bg: bg.simulate(30.0, (0, 0.1), np.zeros(4)), "initial_state"),
    (lambda bg: bg.simulate(30.0, (0, 0.1), np.full(12, np.nan)), "initial_state"),
    (lambda bg: bg.simulate(-3.0, (0, 0.1)), "V"),
    (lambda bg: bg.simulate(30.0, (0.1, 0.0)), "t_span"),
    (lambda bg: bg.simulate(None, (0, 0.1)), "V"),
    (lambda bg: bg.simulate(np.array([30.0, 31.0]), (0, 0.1), np.zeros((3, 12))), "V"),
    (lambda bg: bg.simulate(30.0, (0, 0.1), np.ones((2, 12)) * 0.5), "initial_state"),
    (lambda bg: bg.simulate(30.0, (0, 0.1), curve="tight"), "curve"),
    (lambda bg: bg.linear_critical_speed((50.0, 20.0)), "V_range"),
])
def test_bad_input_raises_parameter_error(she_bogie, call, match):
    with pytest.raises((ParameterError, TypeError), match=match) as err:
        call(she_bogie)
    assert err.type is ParameterError

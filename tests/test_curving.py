"""Tests of the steady curve with superelevation (railwear.wheelset.Curve; docs/theory/curving.md).

A conical wheelset (tan(gamma) = 0.05, railwear.profiles.from_points, check=False)
on crowned rails (crown radius 0.3 m) with Kalker's linear creep law (C11, C22,
no spin coupling, the classical linear curving model) and True's primary
suspension to a frame that follows the curve. The linear steady-curving
solution of docs/theory/curving.md takes its coefficients from the centred
contact (conicity from railwear.geometry.delta_r, Hertz semi-axes, Kalker's
coefficients, roll slope, gravitational stiffness) and is compared with the
simulated steady state. R = 2000-3000 m keeps the creepages below 5e-4 (linear).
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import root

from railwear import profiles
from railwear.contact import kalker_coefficients
from railwear.errors import ParameterError
from railwear.geometry import TrackSetup, WheelRailGeometry, delta_r
from railwear.wheelset import WheelsetModel, WheelsetParams
from railwear.wheelset.batch import batch_engine
from railwear.wheelset.params import GRAVITY, Curve

os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_dynamics")

TAN_GAMMA = 0.05
V = 30.0
P = WheelsetParams()


def cone_wheel(tan_gamma):
    """A purely conical wheel (no flange) from y = -70 mm to +40 mm."""
    y = np.linspace(-0.070, 0.040, 111)
    return profiles.from_points(y, -tan_gamma * y, kind="wheel", name="cone", check=False)


def crowned_rail(rho=0.3, half_angle=0.12):
    """A circular crown of radius rho [m], 72 mm wide."""
    th = np.linspace(-half_angle, half_angle, 181)
    return profiles.from_points(rho * np.sin(th), rho * (np.cos(th) - 1.0), kind="rail", name="crown")


def kalker_no_spin(a, b, N, c):
    """Kalker's linear theory without the spin terms: Fx = -G ab C11 xi, Fy = -G ab C22 eta."""
    c = np.atleast_2d(c)
    c11, c22, _, _ = kalker_coefficients(a / b, P.nu)
    return -P.G * a * b * c11 * c[:, 0], -P.G * a * b * c22 * c[:, 1], np.zeros(len(c))


@pytest.fixture(scope="module")
def geo():
    return WheelRailGeometry(cone_wheel(TAN_GAMMA), crowned_rail(), TrackSetup(rail_gauge_point=0.0),
                             grid=2e-4, device="cpu")


def cone_model(geo, params=P, law=kalker_no_spin):
    return WheelsetModel(geo, params, contact_law=law, y_max=0.008, n_y=41, yaw_max=0.004, n_yaw=3, dy_core=0)


@pytest.fixture(scope="module")
def model(geo):
    return cone_model(geo)


def coefficients(model, geo):
    """The linear coefficients of the centred cone: conicity, arm e, creep coefficients,
    contact angle, roll slope, gravitational stiffness (docs/theory/curving.md)."""
    cs = model.contact_state(np.zeros((1, 4)), V)
    g = cs["g"]
    a, b = cs["a"][0, 1, 0], cs["b"][0, 1, 0]
    c11, c22, _, _ = kalker_coefficients(a / b, P.nu)
    h = 1e-4
    qn = model.contact_state(np.array([[h, 0, 0, 0], [-h, 0, 0, 0]]), V)["Qy_norm"]
    lam = float(delta_r(geo, [1e-3], roll=True)[0]) / 2e-3
    return dict(lam=lam, e=model.e_tape + g["y_wheel"][0, 1, 0], r0=model.r0, f11=P.G * a * b * c11,
                f22=P.G * a * b * c22, d0=g["angle"][0, 1, 0], phi_y=float(g["roll_y"][0]),
                k_g=-(qn[0] - qn[1]) / (2 * h))


def linear_solution(c, p, V, curve):
    """(y, psi) of the linear steady-curving solution (docs/theory/curving.md, eq. (S))."""
    kap = curve.curvature
    f22 = c["f22"] * (1.0 - c["r0"] * c["phi_y"]) / math.cos(c["d0"]) ** 2
    F_u = p.m * curve.lateral_acceleration_y(V) + (p.I_y * V * V * kap * c["phi_y"] / c["r0"] if p.gyro else 0.0)
    A = 4.0 * c["e"] * c["f11"] * f22
    K = p.k_lat + c["k_g"]
    y = -(A * c["e"] * kap + p.k_yaw * F_u) / (A * c["lam"] / c["r0"] + K * p.k_yaw)
    psi = -(2.0 * c["e"] * c["f11"] / p.k_yaw) * (c["lam"] * y / c["r0"] + c["e"] * kap) if p.k_yaw else None
    return y, psi


def steady(model, curve, V=V, T=1.5):
    res = model.simulate(V, (0.0, T), (0.0, 0.0, 0.0, 0.0), dt_out=0.01, curve=curve)
    q = res.final_state
    # settled: the last 0.5 s moved the state by < 1e-5 of its size
    assert np.all(np.abs(res.states[-51:, :2] - q[:2]).max(axis=0) < 1e-5 * np.abs(q[:2])), res.states[-51:, :2]
    return q




@pytest.mark.parametrize("curve", [Curve(3000.0, "right"), Curve(3000.0, "left", 0.05),
                                   Curve(2000.0, "right", 0.1)], ids=["R3000", "R3000-left-cant", "R2000-excess"])
def test_steady_curving_matches_linear_solution(model, geo, curve):
    """Steady lateral offset and yaw of the suspended conical wheelset in a curve: the
    linear steady-curving solution within 1 % (the brief's tolerance; the linearisation
    errors are O(y / e) ~ 2e-3 and O(kappa y); observed ~5e-6). The wheelset lies
    outward (y of the sign opposite to the curve's side) and yaws outward of radial."""
    c = coefficients(model, geo)
    assert abs(c["lam"] / TAN_GAMMA - 1) < 0.08                 # the cone's conicity, raised by the roll
    q = steady(model, curve)
    y, psi = linear_solution(c, P, V, curve)
    assert np.sign(y) == -curve.side and np.sign(psi) == -curve.side
    assert abs(q[0] / y - 1) < 0.01, (q[0], y)
    assert abs(q[1] / psi - 1) < 0.01, (q[1], psi)
    # the free wheelset's pure-rolling line lies further out
    assert abs(q[0]) < model.r0 * c["e"] / (c["lam"] * curve.radius)


@pytest.mark.parametrize("kw", [dict(k_x=0.0), dict(k_x=0.0, k_y=0.0)], ids=["yaw-free", "free"])
def test_free_wheelset_lies_on_the_pure_rolling_line(geo, kw):
    """Without yaw stiffness the steady state has no longitudinal creep: the pure-rolling
    line y = -side r0 e / (lambda R), whatever the lateral spring and the unbalanced
    acceleration. The free wheelset's steady state is an equilibrium that it circles in a
    kinematic oscillation, so it is found as the zero of the right-hand side (ydot = psidot
    = 0) instead of by integration. Within 1 % (second-order terms O(y / e))."""
    m = cone_model(geo, replace(P, **kw))
    c = coefficients(m, geo)
    for curve in (Curve(2500.0, "left"), Curve(2500.0, "right", 0.08)):
        sol = root(lambda x: m.rhs(0.0, (x[0] * 1e-3, x[1] * 1e-3, 0.0, 0.0), V, curve)[2:] * [1.0, 1e-2],
                   [0.0, 0.0], tol=1e-12)
        assert np.abs(sol.fun).max() < 1e-8, sol.fun      # accelerations [m/s^2], [1e2 rad/s^2]
        y_line = -curve.side * m.r0 * c["e"] / (c["lam"] * curve.radius)
        assert abs(sol.x[0] * 1e-3 / y_line - 1) < 0.01, (sol.x[0] * 1e-3, y_line)


def test_balanced_speed_cancels_the_unbalanced_force(model, geo):
    """At the balanced speed sqrt(g R tan(theta)) of a curve with 100 mm cant the net lateral
    force on the wheelset from its suspension and the rails (the force the frame must supply
    beyond the steering of the wheelset) vanishes to the tolerance of the creep forces; cant
    excess and deficiency give forces of opposite sign, m a_u within 1 %. The steady
    suspension force itself is the steering force of the linear solution (it holds the
    wheelset between the centre line and the pure-rolling line) plus the share of m a_u the
    spring takes (docs/theory/curving.md)."""
    curve = Curve(2000.0, "right", 0.1)
    Vb = curve.balanced_speed
    assert abs(curve.lateral_acceleration(Vb)) < 1e-12
    # EN 13803's small-angle form: tan(theta) = sin(theta) (1 + theta^2 / 2): 2.2e-3 of the cant here
    assert abs(curve.cant_deficiency(Vb)) < 0.6 * curve.cant_angle ** 2 * curve.superelevation
    c = coefficients(model, geo)
    net = {}
    for name, v in (("excess", 0.8 * Vb), ("balanced", Vb), ("deficiency", 1.2 * Vb)):
        q = steady(model, curve, v)
        cs = model.contact_state(q[None], v, curve)
        g = cs["g"]
        F_rail = cs["Qy_creep"][0] + cs["Qy_norm"][0]
        F_gyro = -P.I_y * (v / model.r0) * float(g["roll_y"][0]) * (q[3] + v * curve.curvature)
        F_susp = -P.k_lat * q[0]
        net[name] = F_susp + F_rail + F_gyro
        a_u = curve.lateral_acceleration_y(v)
        if name == "balanced":
            assert abs(net[name]) < 1e-4 * abs(F_rail), (net[name], F_rail)
        else:
            assert abs(net[name] / (P.m * a_u) - 1) < 0.01, (name, net[name], P.m * a_u)
        y_lin, _ = linear_solution(c, P, v, curve)
        assert abs(F_susp / (-P.k_lat * y_lin) - 1) < 0.01
    assert net["excess"] * net["deficiency"] < 0
    assert np.sign(net["deficiency"]) == curve.side               # the frame pulls the wheelset inward


def test_mirror_symmetry(model):
    """A left curve is the mirror image (y -> -y, psi -> -psi) of the right one: at the
    centred position bit for bit on the CPU; the batched kernel's trajectories into the curve
    bit for bit (the table's grid is exactly symmetric, the interpolation and the force sums
    exactly odd under the mirror: tests/test_sides.py says why); the scalar SciPy path, whose
    sums over the contacts run left wheel first, to 1e-9 of the offset."""
    right, left = Curve(2000.0, "right", 0.1), Curve(2000.0, "left", 0.1)
    for q in ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.01, -0.02)):
        q = np.array(q)
        np.testing.assert_array_equal(model.rhs(0.0, q, V, right), -model.rhs(0.0, -q, V, left))
        d = batch_engine(model_she(model)).derivatives(np.array([q, -q]), V, [right, left])
        np.testing.assert_array_equal(d[0, :4], -d[1, :4])
    b = batch_engine(model_she(model)).run(V, (0.0, 0.3), np.zeros((2, 4)), dt_out=0.01, rtol=1e-8,
                                           curve=[right, left], contacts=False)
    assert np.abs(b.states[0, :, 0]).max() > 1e-4
    np.testing.assert_array_equal(b.states[0], -b.states[1])
    r = model.simulate(V, (0.0, 0.5), (0, 0, 0, 0), dt_out=0.01, curve=right, rtol=1e-8)
    m = model.simulate(V, (0.0, 0.5), (0, 0, 0, 0), dt_out=0.01, curve=left, rtol=1e-8)
    assert np.abs(r.states[:, 0] + m.states[:, 0]).max() < 1e-9 * np.abs(r.states[:, 0]).max()


_SHE = {}


def model_she(model):
    """The cone model with the Shen-Hedrick-Elkins law (the batched kernel runs no callables)."""
    if id(model) not in _SHE:
        _SHE[id(model)] = WheelsetModel(model.geometry, P, contact_law="she", y_max=0.008, n_y=41,
                                        yaw_max=0.004, n_yaw=3, dy_core=0)
    return _SHE[id(model)]


@pytest.fixture(scope="module")
def s1002_model():
    from railwear.profiles import s1002, uic60
    geo = WheelRailGeometry(s1002(), uic60(), TrackSetup(), device="cpu")
    return WheelsetModel(geo, WheelsetParams(), contact_law="she", n_y=81, n_yaw=3)


def test_kernel_equals_scalar_path_in_curves(s1002_model):
    """S1002/UIC60, Shen-Hedrick-Elkins: the batched kernel's accelerations equal the scalar
    right-hand side in curves of both directions, with and without cant, tangent rows mixed
    in (one curve per row), to 1e-12 relative (as in tangent track, test_batch_dynamics.py);
    the frame's power and the dissipated power equal contact_state's (its own load-sharing
    Newton: 1e-5), and the power identity P_diss = P_drive - (ydot Q_y + psidot Q_psi) holds
    in a curve (the frame's yaw rate does work against the creep yaw moment)."""
    m = s1002_model
    rng = np.random.default_rng(7)
    n = 32
    Q = np.column_stack([rng.uniform(-8e-3, 8e-3, n), rng.uniform(-5e-3, 5e-3, n),
                         rng.uniform(-0.2, 0.2, n), rng.uniform(-0.1, 0.1, n)])
    curves = [Curve(500.0, "right", 0.15), Curve(1000.0, "left", 0.05), Curve(3000.0, "right"), None] * (n // 4)
    Vc = 60.0
    d = batch_engine(m).derivatives(Q, Vc, curves)
    ref = np.array([m.rhs(0.0, q, Vc, c) for q, c in zip(Q, curves)])
    assert np.all(np.abs(d[:, :4] - ref) <= 1e-12 * np.abs(ref).max(axis=0)), np.abs(d[:, :4] - ref).max(axis=0)
    cs = [m.contact_state(q[None], Vc, c) for q, c in zip(Q, curves)]
    P_drive = np.array([s["P_drive"][0] for s in cs])
    P_diss = np.array([s["P_diss"][0] for s in cs])
    np.testing.assert_allclose(d[:, 4], P_drive, rtol=1e-5, atol=1e-6 * np.abs(P_drive).max())
    np.testing.assert_allclose(d[:, 5], P_diss, rtol=1e-5, atol=1e-6 * np.abs(P_diss).max())
    ident = [s["P_drive"][0] - (q[2] * s["Qy_creep"][0] + q[3] * s["Qp_creep"][0]) for q, s in zip(Q, cs)]
    np.testing.assert_allclose(ident, P_diss, rtol=1e-9, atol=1e-9 * np.abs(P_diss).max())


def test_batch_run_in_curves_reaches_the_scalar_steady_state(model):
    """Three curves in one batched run (Dormand-Prince in the kernel, SHE at small creepage)
    settle where the scalar LSODA path settles, within 1e-4 of the offset."""
    m = model_she(model)
    curves = [Curve(3000.0, "right"), Curve(2000.0, "left", 0.1), Curve(2500.0, "right", 0.05)]
    res = m.simulate(V, (0.0, 1.5), (0.0, 0.0, 0.0, 0.0), dt_out=0.05, curve=curves, rtol=1e-8)
    assert res.states.shape[0] == 3
    for i, c in enumerate(curves):
        ref = m.simulate(V, (0.0, 1.5), (0.0, 0.0, 0.0, 0.0), dt_out=0.05, curve=c, rtol=1e-8).final_state
        assert abs(res.final_states[i, 0] / ref[0] - 1) < 1e-4, (i, res.final_states[i], ref)
        assert abs(res.final_states[i, 1] / ref[1] - 1) < 1e-4


def test_tangent_curve_changes_nothing(model):
    """A Curve of infinite radius without cant is tangent track: the same bits as curve=None."""
    q = np.array([1e-3, -2e-4, 0.01, 0.03])
    np.testing.assert_array_equal(model.rhs(0.0, q, V, Curve()), model.rhs(0.0, q, V))
    a = model.simulate(V, (0.0, 0.2), q, dt_out=0.01, curve=Curve())
    b = model.simulate(V, (0.0, 0.2), q, dt_out=0.01)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.P_drive, b.P_drive)


def test_curve_parameters(model):
    """Units, defaults and the checks of Curve; the unbalanced acceleration's signs."""
    c = Curve(1000.0, "left", 0.12)
    assert c.curvature == -1e-3 and c.side == -1.0
    assert c.cant_angle == pytest.approx(math.asin(0.08))
    # 20 m/s is cant excess (negative deficiency), 40 m/s deficiency
    assert c.lateral_acceleration(20.0) < 0 < c.lateral_acceleration(40.0)
    assert c.cant_deficiency(20.0) < 0 < c.cant_deficiency(40.0)
    assert c.lateral_acceleration_y(40.0) == pytest.approx(-c.lateral_acceleration(40.0))
    assert c.lateral_acceleration(40.0) == pytest.approx(1600.0 / 1000.0 * math.cos(c.cant_angle)
                                                         - GRAVITY * 0.08)
    assert Curve.from_angle(1000.0, "left", c.cant_angle).superelevation == pytest.approx(0.12)
    assert Curve().is_tangent and Curve().balanced_speed == math.inf
    for bad in (dict(radius=5.0), dict(radius=float("nan")), dict(direction="up"), dict(superelevation=-0.01),
                dict(radius=math.inf, superelevation=0.1), dict(radius=1000.0, superelevation=0.5),
                dict(radius="wide")):
        with pytest.raises(ParameterError):
            Curve(**bad)
    for call in (lambda: model.rhs(0.0, np.zeros(4), V, curve="left"),
                 lambda: model.simulate(V, (0.0, 0.1), np.zeros(4), curve=1000.0),
                 lambda: model_she(model).simulate(V, (0.0, 0.1), np.zeros((2, 4)), curve=[Curve(900.0)] * 3)):
        with pytest.raises(ParameterError, match="curve"):
            call()

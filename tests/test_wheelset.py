"""Tests of the single-wheelset dynamics (railwear.wheelset) and of its time-mean
wear power (railwear.wear.mean_wear_power).

Stand-ins defined here (test file only): an analytic conical-wheel geometry
exposing ``interpolate(y, yaw) -> ContactGeometry``-like results, and linear
creep laws.  The real S1002/UIC60 geometry is used where available.
"""

from __future__ import annotations

import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from railwear.errors import ConvergenceError, ParameterError
from railwear.units import quantity_of
from railwear.wear import Averaging, mean_wear_power
from railwear.wheelset import WheelsetModel, WheelsetParams, classify_motion

os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_dynamics")


class ConeGeometry:
    """Conical wheels (half-angle gamma) on rails with a lateral crown radius.

    Right wheel: the contact moves toward the flange (wheel y < 0) when the
    wheelset moves right, r = r0 + tan(gamma) y; left wheel the mirror image.
    No roll, no vertical shift, one contact per wheel, contact angle gamma.
    """

    def __init__(self, r0=0.46, gamma=0.05, rail_radius=0.3):
        self.r0, self.gamma, self.rail_radius = r0, gamma, rail_radius
        # a wheel "profile" exposing the arc-length grid (s_wheel = y_wheel + 0.1)
        self.wheel = SimpleNamespace(s=np.linspace(0.0, 0.2, 801))

    def interpolate(self, y, yaw):
        y = np.atleast_1d(np.asarray(y, float))
        yaw = np.broadcast_to(np.asarray(yaw, float), y.shape)
        n = y.size
        lam = math.tan(self.gamma)
        yw = np.stack([y, -y], axis=1)[..., None]           # left, right wheel
        r = self.r0 - lam * yw
        full = lambda v: np.full((n, 2, 1), v, float)        # noqa: E731
        return SimpleNamespace(
            y=y, yaw=yaw, roll=np.zeros(n), dz=np.zeros(n), delta_r=2 * lam * y,
            valid=np.ones((n, 2, 1), bool), gap=full(0.0), y_wheel=yw, s_wheel=yw + 0.1,
            y_rail=full(0.0), s_rail=full(0.02), x_contact=full(0.0), radius=r,
            angle=full(self.gamma), curv_wheel_lat=full(0.0), curv_wheel_roll=math.cos(self.gamma) / r,
            curv_rail_lat=full(1.0 / self.rail_radius))


def linear_law(f=1e7):
    """Linear creep law with equal coefficients f [N] and no spin coupling."""
    def law(a, b, N, c):
        c = np.atleast_2d(c)
        return -f * c[:, 0], -f * c[:, 1], np.zeros(len(c))
    return law


def saturated_law(mu=0.15, f=1e7):
    """Linear law saturated with the Shen-Hedrick-Elkins cubic (spin ignored)."""
    def law(a, b, N, c):
        c = np.atleast_2d(c)
        fx, fy = -f * c[:, 0], -f * c[:, 1]
        F = np.hypot(fx, fy)
        u = F / (mu * N)
        FR = np.where(u < 3, mu * N * (u - u * u / 3 + u ** 3 / 27), mu * N)
        s = np.where(F > 0, FR / np.where(F > 0, F, 1.0), 1.0)
        return fx * s, fy * s, np.zeros(len(c))
    return law


def zero_crossing_times(t, y):
    k = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


# --------------------------------------------------------------------------
def test_klingel_wavelength_cone():
    """Unsuspended wheelset, conical wheels, linear creep, small amplitude:
    wavelength 2 pi sqrt(r0 e / tan gamma) (Klingel).  The inertial correction
    is of order m V^2 / f ~ 1e-4 at V = 5 m/s, f = 1e7 N, far below the 1 %
    tolerance; the amplitude (0.5 mm) keeps second-order terms ~1e-3."""
    geo = ConeGeometry(gamma=0.05)
    p = WheelsetParams(k_y=0.0, k_x=0.0, gyro=False)
    model = WheelsetModel(geo, p, contact_law=linear_law(), y_max=0.01, n_y=41, yaw_max=0.02, n_yaw=5)
    V = 5.0
    lam_k = 2 * math.pi * math.sqrt(0.46 * 0.75 / math.tan(0.05))
    T = 2.5 * lam_k / V
    res = model.simulate(V, (0, T), (5e-4, 0, 0, 0), dt_out=1e-3, max_step=5e-3)
    tz = zero_crossing_times(res.t, res.y)
    assert tz.size >= 2
    wl = np.mean(np.diff(tz)) * V
    assert abs(wl / lam_k - 1) < 0.01, (wl, lam_k)


def test_bad_parameters():
    with pytest.raises(ParameterError, match="m must be > 0"):
        WheelsetParams(m=-1.0)
    with pytest.raises(ParameterError, match="mu"):
        WheelsetParams(mu=0.0)
    with pytest.raises(ParameterError, match="mu"):
        WheelsetParams(mu=1.6)
    with pytest.raises(ParameterError, match="k_y"):
        WheelsetParams(k_y=-5.0)
    with pytest.raises(ParameterError, match="finite"):
        WheelsetParams(Q=float("nan"))
    model = WheelsetModel(ConeGeometry(), WheelsetParams(), contact_law=linear_law(), n_y=21, n_yaw=3)
    with pytest.raises(ParameterError, match="V must be > 0"):
        model.simulate(0.0, (0, 1), (0, 0, 0, 0))
    with pytest.raises(ParameterError, match="V must be > 0"):
        model.eigenvalues(-3.0)
    with pytest.raises(ParameterError, match="initial_state"):
        model.simulate(10.0, (0, 1), (0, 0, 0))
    with pytest.raises(ParameterError, match="outside the geometry table"):
        model.simulate(10.0, (0, 1), (0.5, 0, 0, 0))
    with pytest.raises(ParameterError, match="contact_law"):
        WheelsetModel(ConeGeometry(), contact_law="magic", n_y=21, n_yaw=3)


def test_classify_motion():
    t = np.linspace(0, 2, 2001)
    assert classify_motion(t, 1e-3 * np.sin(2 * np.pi * 3 * t))[0] == "periodic"
    assert classify_motion(t, 1e-6 * np.sin(2 * np.pi * 3 * t))[0] == "steady"
    rng = np.random.default_rng(1)
    irr = 1e-3 * np.sin(2 * np.pi * 3 * t) * (1 + 0.5 * rng.standard_normal(t.size).cumsum() / 40)
    assert classify_motion(t, irr)[0] == "irregular"


def _peaks(y):
    k = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]) & (y[1:-1] > 0))[0] + 1
    return y[k]


def test_linear_critical_speed_matches_time_integration_cone():
    """Hopf point from the eigenvalues vs time integration of the (linear) cone model:
    at 0.97 Vc successive maxima shrink, at 1.03 Vc they grow.  +-3 % is far
    above the root-finding tolerance (1e-3 m/s) and the finite-difference
    Jacobian error (~1e-6 relative), and the eigenvalue real parts there
    (|Re| ~ 0.5 1/s) give a clear trend over 1.5 s."""
    geo = ConeGeometry(gamma=0.05)
    model = WheelsetModel(geo, WheelsetParams(gyro=False), contact_law=linear_law(),
                          y_max=0.012, n_y=25, yaw_max=0.02, n_yaw=5)
    Vc = model.linear_critical_speed((20.0, 400.0))
    lam = model.eigenvalues(Vc)
    assert abs(lam[0].real) < 1e-3 and abs(lam[0].imag) > 1.0
    for f, grows in ((0.97, False), (1.03, True)):
        res = model.simulate(f * Vc, (0, 1.5), (1e-4, 0, 0, 0), dt_out=5e-4)
        pk = _peaks(res.y)
        assert pk.size >= 6
        ratio = pk[-1] / pk[1]
        assert (ratio > 1.0) == grows, (f, ratio)


def test_energy_balance_steady_hunting_cone():
    """Limit cycle (saturated creep, V above the Hopf point): over one period the
    work of the frame (pull at V + axle torque at Omega, P_drive) equals the
    dissipated creep energy within 1 %.  The suspension springs and inertia
    return to their values after a period; the cone's normal forces do no net
    lateral work.  Tolerance 1 %: quadrature (trapezoid, dt = 0.2 ms on a 74 ms
    period) and the residual drift of the cycle are below 1e-3."""
    geo = ConeGeometry(gamma=0.05)
    model = WheelsetModel(geo, WheelsetParams(), contact_law=saturated_law(),
                          y_max=0.03, n_y=25, yaw_max=0.03, n_yaw=5)
    res = model.simulate(300.0, (0, 2.5), (3e-3, 0, 0, 0), dt_out=2e-4, rtol=1e-9, max_step=1e-3)
    tz = zero_crossing_times(res.t, res.y)
    per = np.diff(tz)
    assert abs(per[-1] / per[-2] - 1) < 1e-3          # steady periodic motion
    sel = (res.t >= tz[-2]) & (res.t <= tz[-1])
    W_drive = np.trapezoid(res.P_drive[sel], res.t[sel])
    W_diss = np.trapezoid(res.P_diss[sel], res.t[sel])
    assert W_diss > 0
    assert abs(W_drive / W_diss - 1) < 0.01, (W_drive, W_diss)


@pytest.fixture(scope="module")
def flange_cone_model():
    """True's original set-up: conical wheels with the dead-band flange spring,
    Shen-Hedrick-Elkins creep; Hopf point ~85 m/s, flange hunting above it."""
    geo = ConeGeometry(gamma=0.15)
    return WheelsetModel(geo, WheelsetParams(d=0.5, flange_spring=True), contact_law="she",
                         n_y=41, n_yaw=5, y_max=0.02, yaw_max=0.03)


def test_mean_wear_power_converges_independent_of_initial_state(flange_cone_model):
    """Frischmuth's observation: the time-mean power distribution converges to a
    limit independent of the initial conditions.  Two different starts (one far
    outside the limit cycle, one small with yaw) reach the same flange-hunting
    cycle; their mean distributions agree within 3 tol (the running means are
    each converged to tol = 0.02 in relative L2; the cycle phase at the chunk
    ends differs)."""
    m = flange_cone_model
    V = 95.0
    kw = dict(tol=0.02, t_transient=1.5, t_chunk=0.4, dt_sample=4e-3, t_max=8.0, nx=12, ny=12)
    w1 = mean_wear_power(m, V, initial_state=(0.012, 0, 0, 0), **kw)
    w2 = mean_wear_power(m, V, initial_state=(-2e-3, 3e-3, 0, 0), **kw)
    assert w1.converged and w2.converged
    assert np.all(w1.history[-2:] < 0.02)
    assert np.all(w1.power >= 0) and w1.power.max() > 0
    rel = np.linalg.norm(w1.power - w2.power) / np.linalg.norm(w1.power)
    assert rel < 3 * 0.02, rel
    # the power lies where the contacts ran: |y_wheel| <= amplitude on the cone
    s_c = np.sum(w1.s * w1.power) / np.sum(w1.power)
    assert abs(s_c - 0.1) < 0.012


def test_mean_wear_power_times_out_cleanly(flange_cone_model):
    with pytest.raises(ConvergenceError, match="did not converge"):
        mean_wear_power(flange_cone_model, 95.0, tol=1e-9, t_transient=0.0, t_chunk=0.1,
                        dt_sample=1e-2, t_max=0.3, nx=8, ny=8)


@pytest.fixture(scope="module")
def s1002_model():
    """S1002 on UIC60 1:40, standard gauge, default parameters, SHE creep law,
    on a 0.1 mm x 12 mrad geometry table (the default lateral spacing, with the
    model's 25 um core around y = 0; the yaw spacing does not matter at the
    centre: the geometry is even in yaw there)."""
    geometry = pytest.importorskip("railwear.geometry")
    from railwear.profiles import s1002, uic60

    geo = geometry.WheelRailGeometry(s1002(), uic60(), geometry.TrackSetup())
    return WheelsetModel(geo, WheelsetParams(), contact_law="she", n_y=241, n_yaw=3,
                         y_max=0.012, yaw_max=0.012)


def test_linear_critical_speed_s1002_matches_time_integration(s1002_model):
    """On the real S1002/UIC60 1:40 geometry: the Hopf point from the eigenvalues
    separates decaying from growing small oscillations in time integration
    (0.95 Vc: decay, 1.05 Vc: growth).  The initial amplitude (20 um) stays
    inside |y| < 0.1 mm over the 1.2 s, the range where the centred two-point
    contact persists and the model is the linear one the Jacobian sees; +-5 %
    gives |Re lambda| ~ 1 1/s, a clear trend over ~8 periods."""
    m = s1002_model
    Vc = m.linear_critical_speed((20.0, 250.0))
    assert 40.0 < Vc < 250.0
    for f, grows in ((0.95, False), (1.05, True)):
        res = m.simulate(f * Vc, (0, 1.2), (2e-5, 0, 0, 0), dt_out=5e-4, rtol=1e-6)
        pk = _peaks(res.y)
        assert pk.size >= 5
        assert (pk[-1] / pk[1] > 1.0) == grows, (f, pk[-1] / pk[1])


def test_linear_critical_speed_converges_with_table_resolution(s1002_model):
    """The linear critical speed is a property of the derivatives at y = 0, not of
    the table.  On S1002/UIC60 1:40 the centred wheel touches at two points and
    the load-weighted geometry is smooth only for |y| < ~0.1 mm (the second
    contact of the unloading wheel vanishes there, the contact point jumps at
    0.22 mm).  Independent reference: a plain uniform 0.05 mm table (no core),
    whose centred secants lie inside that range.  The default 0.1 mm and a
    coarse 0.3 mm table (the study's) must give its Hopf point within 1 %
    (the reference's own secant error: 0.1 % against 25 um; without the core
    the 0.3 mm table gave 67 m/s against 133 m/s)."""
    geometry = pytest.importorskip("railwear.geometry")
    geo = s1002_model.geometry
    assert isinstance(geo, geometry.WheelRailGeometry)
    ref = WheelsetModel(geo, WheelsetParams(), contact_law="she", n_y=481, n_yaw=3,
                        y_max=0.012, yaw_max=0.012, dy_core=0.0)
    assert np.allclose(np.diff(ref.table.y), 5e-5)
    V_ref = ref.linear_critical_speed((20.0, 250.0))
    coarse = WheelsetModel(geo, WheelsetParams(), contact_law="she", n_y=81, n_yaw=3,
                           y_max=0.012, yaw_max=0.012)
    for m in (s1002_model, coarse):
        Vc = m.linear_critical_speed((20.0, 250.0))
        assert abs(Vc / V_ref - 1) < 0.01, (Vc, V_ref)


def test_mean_wear_power_s1002_independent_of_initial_state(s1002_model):
    """S1002/UIC60 1:40 hunting 10 % above the Hopf point: two different initial
    states (6 mm to one side; 1 mm to the other with 2 mrad yaw) give the same
    converged time-mean power distribution on the wheel profile within 3 tol
    (each running mean converged to tol = 0.02 relative L2); the power lies on
    the tread (arc length of the tape circle region), and its integral is
    positive and finite."""
    m = s1002_model
    V = 1.1 * m.linear_critical_speed((100.0, 160.0))
    out = [mean_wear_power(m, V, initial_state=q0, tol=0.02, t_max=20.0)
           for q0 in ((6e-3, 0, 0, 0), (-1e-3, 2e-3, 0, 0))]
    assert all(w.converged for w in out)
    p1, p2 = out[0].power, out[1].power
    assert np.all(p1 >= 0) and np.all(np.isfinite(p1)) and p1.max() > 0
    rel = np.linalg.norm(p1 - p2) / np.linalg.norm(p1)
    assert rel < 3 * 0.02, rel
    # hunting, not steady running: the power spreads over more than 4 mm of tread
    s = out[0].s
    c = np.cumsum(p1) / p1.sum()
    assert s[np.searchsorted(c, 0.95)] - s[np.searchsorted(c, 0.05)] > 4e-3


def test_energy_balance_s1002_hunting(s1002_model):
    """Steady hunting on S1002/UIC60 1:40 at 140 m/s (about 4 mm amplitude, tread
    contact jumping between the tread and the flange root, two-point load
    sharing, gyroscopic coupling on): over one period the frame's work (pull at
    V + axle torque at Omega) equals the dissipated creep energy within 1 %.
    The normal forces come from the tabulated contact angles, which are
    conservative only as far as the table is consistent with the rigid-contact
    constraint; measured mismatch ~0.1 %."""
    m = s1002_model
    res = m.simulate(140.0, (0, 2.5), (4e-3, 0, 0, 0), dt_out=2e-4, rtol=1e-5)
    tz = zero_crossing_times(res.t, res.y)
    per = np.diff(tz)
    assert abs(per[-1] / per[-2] - 1) < 2e-3
    assert 0.5 * np.ptp(res.y[res.t > 1.5]) > 2e-3
    sel = (res.t >= tz[-2]) & (res.t <= tz[-1])
    W_drive = np.trapezoid(res.P_drive[sel], res.t[sel])
    W_diss = np.trapezoid(res.P_diss[sel], res.t[sel])
    assert W_diss > 0
    assert abs(W_drive / W_diss - 1) < 0.01, (W_drive, W_diss)


def test_figures_written(tmp_path, flange_cone_model):
    """Smoke test of the figure functions (PNG files written)."""
    from railwear.plots import save_figure
    from railwear.plots.wheelset import plot_bifurcation, plot_hunting, plot_phase

    m = flange_cone_model
    res = m.simulate(95.0, (0, 1.0), (1e-2, 0, 0, 0), dt_out=2e-3)
    sw = m.speed_sweep([80.0, 95.0], t_run=1.0, t_analyse=0.5, linear=False, initial_state=(1e-2, 0, 0, 0))
    assert sw.kind[0] == "steady" and sw.kind[1] != "steady" and sw.flange_contact.dtype == bool
    for f, arg in ((plot_hunting, res), (plot_phase, res), (plot_bifurcation, sw)):
        path = save_figure(f(arg), tmp_path / f"{f.__name__}.png")
        assert path.stat().st_size > 1000


def test_rhs_fast_path_matches_contact_state(s1002_model):
    """The RHS's scalar path (Kalker coefficients from a fine log(a/b) table +
    SHE) and the vectorised contact_state (railwear.contact.laws.shen_hedrick_elkins
    at the same a, b) agree: generalised forces within 1e-4 relative (the
    log(a/b) table has 4000 steps over 1e-3..1e3; linear interpolation error
    of the coefficients ~1e-6)."""
    m = s1002_model
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = np.array([rng.uniform(-8e-3, 8e-3), rng.uniform(-5e-3, 5e-3),
                      rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1)])
        Qy, Qp, _ = m._forces1(q, 100.0)
        cs = m.contact_state(q[None], 100.0)
        ref_y = cs["Qy_creep"][0] + cs["Qy_norm"][0]
        ref_p = cs["Qp_creep"][0]
        assert abs(Qy - ref_y) <= 1e-4 * (abs(ref_y) + 1e3), (q, Qy, ref_y)
        assert abs(Qp - ref_p) <= 1e-4 * (abs(ref_p) + 1e3), (q, Qp, ref_p)


# --------------------------------------------------------------------------
def test_params_fields_carry_units_and_no_rolling_radius():
    """Every WheelsetParams field states its unit in its metadata; the nominal rolling
    radius is the track set-up's (no r0 field); the bounds in the metadata are the
    ones the constructor enforces."""
    import dataclasses

    fs = {f.name: f for f in dataclasses.fields(WheelsetParams)}
    assert "r0" not in fs
    with pytest.raises(TypeError):
        WheelsetParams(r0=0.46)
    units = {name: quantity_of(f).unit for name, f in fs.items()}
    assert units["m"] == "kg" and units["k_y"] == "N/m" and units["Q"] == "N" and units["E"] == "Pa"
    assert units["flange_delta"] == "m" and units["mu"] == "" and units["gyro"] is None
    for name, f in fs.items():
        q = quantity_of(f)
        assert q.doc, name
        if q.positive:
            with pytest.raises(ParameterError, match=f"{name} must be > 0"):
                WheelsetParams(**{name: 0.0})
        if q.nonneg and name != "nu":
            with pytest.raises(ParameterError, match=f"{name} must be >= 0"):
                WheelsetParams(**{name: -1.0})
    assert quantity_of(fs["mu"]).bounds == (0.0, 1.5)


def test_model_takes_its_device_from_the_geometry():
    """The model has no device argument: it uses the geometry's device (None, Warp's
    default, for a geometry object without one)."""
    geo = ConeGeometry()
    assert WheelsetModel(geo, contact_law=linear_law(), n_y=21, n_yaw=3).device is None
    geo.device = "cpu"
    assert WheelsetModel(geo, contact_law=linear_law(), n_y=21, n_yaw=3).device == "cpu"
    with pytest.raises(TypeError):
        WheelsetModel(geo, contact_law=linear_law(), n_y=21, n_yaw=3, device="cpu")


def test_spin_radius_is_the_load_weighted_centred_radius():
    """Omega = V / r0 with r0 the rolling radius of the centred cone (one contact per
    wheel carrying the whole load): exactly the cone's nominal radius."""
    for r0 in (0.43, 0.46, 0.5):
        m = WheelsetModel(ConeGeometry(r0=r0), contact_law=linear_law(), n_y=21, n_yaw=3)
        assert m.r0 == pytest.approx(r0, rel=1e-12)
    m = WheelsetModel(ConeGeometry(), contact_law=linear_law(), n_y=21, n_yaw=3, r0=0.5)
    assert m.r0 == 0.5


def test_averaging_settings():
    """Averaging holds the mean-power settings with units; mean_wear_power takes it or the
    same keywords; bad settings raise ParameterError before any integration."""
    import dataclasses

    a = Averaging()
    assert (a.averaging, a.tol, a.t_transient, a.t_chunk, a.dt_sample, a.t_max) == \
        ("converge", 0.02, 2.0, 0.5, 1e-3, 30.0)
    assert (a.initial_state, a.normal, a.tangential, a.nx, a.ny) == ((2e-3, 0.0, 0.0, 0.0), "hertz", "fastsim", 16, 16)
    units = {f.name: quantity_of(f).unit for f in dataclasses.fields(Averaging)}
    assert all(units[k] == "s" for k in ("t_transient", "t_chunk", "dt_sample", "t_max"))
    assert quantity_of(dataclasses.fields(Averaging)[0]).choices == ("converge", "fixed")
    assert Averaging(initial_state=np.array([1e-3, 0, 0, 0])).initial_state == (1e-3, 0.0, 0.0, 0.0)
    for bad, match in ((dict(averaging="sometimes"), "averaging"), (dict(tol=1.0), "tol"),
                       (dict(t_chunk=0.0), "t_chunk"), (dict(t_transient=-1.0), "t_transient"),
                       (dict(dt_sample=1.0), "dt_sample"), (dict(tangential="magic"), "tangential"),
                       (dict(normal="nonhertz"), "normal"), (dict(solver="magic"), "solver"),
                       (dict(nx=1), "nx"), (dict(initial_state=(0, 0, 0)), "initial_state")):
        with pytest.raises(ParameterError, match=match):
            Averaging(**bad)
    from railwear.wear.averaging import _averaging

    with pytest.raises(ParameterError, match="tangential"):
        _averaging(None, tangential="magic")           # mean_wear_power's keywords, before any integration
    with pytest.raises(ParameterError, match="averaging"):
        mean_wear_power(object(), 10.0, averaging=3)


def test_averaging_object_equals_keywords_and_fixed_mode(flange_cone_model):
    """An Averaging gives the same mean as the same keywords (bit for bit); keywords
    replace its fields; the "fixed" mode averages over t_max and never raises (the
    run of test_mean_wear_power_times_out_cleanly, which raises in "converge" mode)."""
    m = flange_cone_model
    kw = dict(tol=0.05, t_transient=0.2, t_chunk=0.1, dt_sample=1e-2, t_max=0.4, nx=8, ny=8,
              initial_state=(1e-2, 0, 0, 0))
    w1 = mean_wear_power(m, 95.0, raise_on_failure=False, **kw)
    w2 = mean_wear_power(m, 95.0, averaging=Averaging(**kw), raise_on_failure=False)
    w3 = mean_wear_power(m, 95.0, averaging=Averaging(**dict(kw, t_max=5.0)), t_max=0.4,
                         raise_on_failure=False)
    for w in (w2, w3):
        assert np.array_equal(w.power, w1.power) and w.t_total == w1.t_total
    slow = dict(tol=1e-9, t_transient=0.0, t_chunk=0.1, dt_sample=1e-2, t_max=0.3, nx=8, ny=8)
    fixed = mean_wear_power(m, 95.0, averaging="fixed", **slow)
    assert not fixed.converged and fixed.t_total == pytest.approx(0.3)
    same = mean_wear_power(m, 95.0, **dict(slow, tol=1e-12), raise_on_failure=False)
    assert np.array_equal(fixed.power, same.power)

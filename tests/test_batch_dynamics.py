"""Tests of the batched, kernel-backed wheelset dynamics (railwear.wheelset.batch).

The reference is the model's scalar SciPy path (``simulate(method="LSODA")``),
itself tested against the Hopf point, Klingel's wavelength and the energy
balance in tests/test_wheelset.py. S1002 on UIC60 1:40 (standard set-up) on
a coarse table (81 lateral, 3 yaw nodes, with the 25 um core at y = 0);
153 m/s (1.15 times the linear critical speed, 133 m/s) from y = 6 mm is
flange hunting of about 6.5 mm amplitude and 17.9 Hz.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from railwear.errors import ParameterError
from railwear.wheelset import WheelsetModel, WheelsetParams
from railwear.wheelset.batch import BatchSimulationResult, batch_engine

os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_dynamics")

V_HUNT = 153.0
Q0 = (6e-3, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def model():
    geometry = pytest.importorskip("railwear.geometry")
    from railwear.profiles import s1002, uic60

    geo = geometry.WheelRailGeometry(s1002(), uic60(), geometry.TrackSetup(), device="cpu")
    return WheelsetModel(geo, WheelsetParams(), contact_law="she", n_y=81, n_yaw=3)


def _crossings(t, y):
    k = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def _amplitude_frequency(t, y, t_from):
    sel = t >= t_from
    tz = _crossings(t[sel], y[sel])
    return 0.5 * np.ptp(y[sel]), (tz.size - 1) / (tz[-1] - tz[0])


def test_rhs_kernel_equals_scalar_rhs(model):
    """The kernel's right-hand side is the scalar path's, term by term: the
    accelerations at random states (both wheels in one- and two-point contact,
    flange included) agree to round-off (1e-12 relative)."""
    rng = np.random.default_rng(3)
    Q = np.column_stack([rng.uniform(-8e-3, 8e-3, 40), rng.uniform(-5e-3, 5e-3, 40),
                         rng.uniform(-0.2, 0.2, 40), rng.uniform(-0.1, 0.1, 40)])
    d = batch_engine(model).derivatives(Q, 150.0)
    ref = np.array([model.rhs(0.0, q, 150.0) for q in Q])
    assert np.all(np.abs(d[:, :4] - ref) <= 1e-12 * np.abs(ref).max(axis=0)), np.abs(d[:, :4] - ref).max(axis=0)
    # the powers of the kernel are the model's contact_state ones (its own Newton: 1e-6)
    cs = model.contact_state(Q, 150.0)
    np.testing.assert_allclose(d[:, 4], cs["P_drive"], rtol=1e-5, atol=1e-6 * np.abs(cs["P_drive"]).max())
    np.testing.assert_allclose(d[:, 5], cs["P_diss"], rtol=1e-5, atol=1e-6 * np.abs(cs["P_diss"]).max())


def test_one_trajectory_reproduces_lsoda_short(model):
    """0.6 s (about 11 periods) of flange hunting at 153 m/s from y = 6 mm: the
    batched engine (Dormand-Prince 5(4), rtol 1e-6) follows LSODA at rtol 1e-8
    point by point (max |dy| < 0.5 % of the amplitude: on this short horizon
    the trajectories have not yet drifted apart in phase), and amplitude and
    frequency over the second half agree within 0.5 %."""
    ref = model.simulate(V_HUNT, (0.0, 0.6), Q0, method="LSODA", rtol=1e-8, dt_out=2e-4)
    res = model.simulate(V_HUNT, (0.0, 0.6), Q0, method="dopri5", rtol=1e-6, dt_out=2e-4)
    np.testing.assert_array_equal(res.t, ref.t)
    a_ref, f_ref = _amplitude_frequency(ref.t, ref.y, 0.3)
    a, f = _amplitude_frequency(res.t, res.y, 0.3)
    assert a_ref > 5e-3                                   # flange hunting
    assert np.max(np.abs(res.y - ref.y)) < 5e-3 * a_ref
    assert abs(a / a_ref - 1) < 5e-3 and abs(f / f_ref - 1) < 5e-3, (a, a_ref, f, f_ref)
    # the sampled contact state is the scalar model's at the same states (contact_state's
    # vectorised Newton of the load sharing differs from the RHS's per wheel by up to
    # 0.4 % of P_diss where a second contact is appearing; 1e-6 elsewhere)
    cs = model.contact_state(res.states, V_HUNT)
    np.testing.assert_array_equal(res.valid, cs["valid"])
    rel = np.abs(res.P_diss - cs["P_diss"]) / np.abs(cs["P_diss"]).max()
    assert np.median(rel) < 1e-6 and rel.max() < 1e-2, (np.median(rel), rel.max())


@pytest.mark.long
def test_one_trajectory_reproduces_lsoda_10s(model):
    """The issue's test: 10 s of flange hunting at 153 m/s, amplitude and
    frequency of the last 5 s within 0.5 % of LSODA at rtol 1e-8 (the LSODA
    run takes minutes)."""
    ref = model.simulate(V_HUNT, (0.0, 10.0), Q0, method="LSODA", rtol=1e-8, dt_out=2e-4)
    res = model.simulate(V_HUNT, (0.0, 10.0), Q0, method="dopri5", rtol=1e-6, dt_out=2e-4)
    a_ref, f_ref = _amplitude_frequency(ref.t, ref.y, 5.0)
    a, f = _amplitude_frequency(res.t, res.y, 5.0)
    assert abs(a / a_ref - 1) < 5e-3 and abs(f / f_ref - 1) < 5e-3, (a, a_ref, f, f_ref)


def test_energy_balance_per_trajectory(model):
    """Over one period of steady hunting the frame's work equals the
    dissipated creep energy (docs/theory/wheelset.md, power balance): springs,
    inertia and the normal forces return what they take.  Four trajectories
    of one batch (three speeds, two initial states, flange and tread hunting),
    each over its last full period after 2.5 s: within 0.1 % per trajectory.
    The energies are the kernel's quadratures of P_drive and P_diss (a
    trapezoid over 1e-4 s samples adds ~0.1 % of its own at the flange
    impacts); the residual, ~0.03 %, is the non-conservative part of the
    tabulated normal forces (test_wheelset.py)."""
    V = np.array([153.0, 153.0, 145.0, 160.0])
    q0 = np.array([Q0, (-4e-3, 1e-3, 0, 0), Q0, Q0])
    res = model.simulate(V, (0.0, 2.5), q0, rtol=1e-6, dt_out=1e-4)
    assert isinstance(res, BatchSimulationResult) and res.states.shape == (4, res.t.size, 4)
    for i in range(4):
        tz = _crossings(res.t, res.y[i])
        a, b = tz[-2], tz[-1]
        W_drive = np.interp(b, res.t, res.W_drive[i]) - np.interp(a, res.t, res.W_drive[i])
        W_diss = np.interp(b, res.t, res.W_diss[i]) - np.interp(a, res.t, res.W_diss[i])
        assert 0.5 * np.ptp(res.y[i][res.t > 1.5]) > 2e-3     # hunting
        assert W_diss > 0
        assert abs(W_drive / W_diss - 1) < 1e-3, (i, W_drive, W_diss)


def test_identical_trajectories_are_bit_identical(model):
    """n identical trajectories give bit-identical results on the CPU, equal to
    the same trajectory run alone and to a run split into launches of 0.13 s."""
    q0 = np.tile(Q0, (5, 1))
    eng = batch_engine(model)
    res = eng.run(V_HUNT, (0.0, 0.5), q0, rtol=1e-6, dt_out=1e-3)
    one = eng.run(V_HUNT, (0.0, 0.5), Q0, rtol=1e-6, dt_out=1e-3, chunk=0.13)
    for i in range(5):
        for name in ("states", "W_drive", "W_diss", "normal_force", "creep_force", "P_diss"):
            np.testing.assert_array_equal(getattr(res, name)[i], getattr(one, name)[0], err_msg=name)
    assert np.all(res.n_steps == one.n_steps[0])


def test_launch_split_over_cores_is_the_single_launch(model, monkeypatch):
    """On the CPU the integration and the contact-state launches are cut into parts of
    trajectories (samples) launched side by side on the cores; every trajectory is
    independent, so the results are bit-identical to one launch: here 7 trajectories in
    3 parts (contact states in parts of 2 samples), each in its own curve or on its own
    irregular track, against the same run in one launch each."""
    import railwear._warp as rw
    from railwear.track import Irregularities
    from railwear.wheelset import Curve
    from railwear.wheelset import batch as bt

    rng = np.random.default_rng(5)
    q0 = np.column_stack([rng.uniform(-6e-3, 6e-3, 7), rng.uniform(-2e-3, 2e-3, 7), np.zeros((7, 2))])
    V = np.linspace(120.0, 160.0, 7)
    runs = {"curves": dict(curve=[Curve(3000.0, "right"), None, Curve(2500.0, "left", 0.05)] + [None] * 4),
            "tracks": dict(track=[Irregularities.erri("low").realise(100.0, 0.25, seed=s) if s % 2 else None
                                  for s in range(7)], x0=rng.uniform(0.0, 5.0, 7))}
    eng = batch_engine(model)
    for what, kw in runs.items():
        out = {}
        for parts in ("one", "split"):
            if parts == "one":
                monkeypatch.setattr(bt, "_PART_ROWS", {"trajectories": 10**9, "samples": 10**9})
            else:
                monkeypatch.setattr(bt, "_PART_ROWS", {"trajectories": 1, "samples": 2})
                monkeypatch.setattr(rw, "cpu_threads", lambda: 3)
                assert len(rw.launch_parts(7, "cpu", 1)) == 3
            out[parts] = eng.run(V, (0.0, 0.3), q0, rtol=1e-6, dt_out=2e-3, **kw)
        a, b = out["one"], out["split"]
        for name in ("states", "W_drive", "W_diss", "t_stop", "n_steps", "n_rejected", "nfev", "valid", "normal_force",
                     "creepages", "creep_force", "s_wheel", "angle", "a", "b", "P_diss"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"{what}: {name}")
        assert np.any(a.valid) and np.all(np.isfinite(a.states))


def test_batch_result_members_are_simulation_results(model):
    """result[i] is trajectory i as a SimulationResult (the arrays the wear stage samples)."""
    res = model.simulate([140.0, 150.0], (0.0, 0.05), [Q0, (1e-3, 0, 0, 0)], dt_out=1e-3)
    r1 = res[1]
    assert r1.V == 150.0 and r1.states.shape == (51, 4) and r1.valid.shape == (51, 2, model.K)
    np.testing.assert_array_equal(r1.states, res.states[1])
    assert np.all(r1.normal_force[r1.valid] > 0) and np.all(r1.a[~r1.valid] == 0)


@pytest.mark.parametrize("V, q0, match", [
    ([150.0, 140.0, 130.0], np.zeros((2, 4)), "V has 3 speeds but initial_state has 2"),
    (150.0, np.array([[1e-3, 0, 0, 0], [np.nan, 0, 0, 0]]), r"initial_state\[1\] must be finite"),
    ([150.0, 0.0], np.zeros((2, 4)), r"V\[1\] must be > 0"),
    ([150.0, -3.0], np.zeros(4), r"V\[1\] must be > 0"),
    ([150.0, 1e-4], np.zeros(4), r"V\[1\] = 0.0001 m/s must lie in \[0.01, 1000\] m/s"),  # as check_speed
    (150.0, np.zeros((2, 3)), "initial_state must have shape"),
    (np.full((2, 2), 150.0), np.zeros((2, 4)), "V must have shape"),
])
def test_bad_batch_input_raises_parameter_error(model, V, q0, match):
    with pytest.raises(ParameterError, match=match):
        model.simulate(V, (0.0, 0.1), q0)


def test_batch_rejects_scipy_methods_and_callable_laws(model):
    with pytest.raises(ParameterError, match="method='dopri5'"):
        model.simulate([150.0, 140.0], (0.0, 0.1), np.zeros((2, 4)), method="Radau")

    def law(a, b, N, c):
        return -1e7 * c[:, 0], -1e7 * c[:, 1], 0.0 * c[:, 2]

    custom = WheelsetModel(model.geometry, model.params, contact_law=law, n_y=81, n_yaw=3)
    with pytest.raises(ParameterError, match="callable"):
        custom.simulate(150.0, (0.0, 0.1), Q0, method="dopri5")


def test_creep_table_law_in_the_kernel(model):
    """contact_law="fastsim": the kernel evaluates the FASTSIM CreepTable (its
    cubic B-spline and Kalker table) as the scalar path does: accelerations
    within 1e-12 relative at random states."""
    fm = WheelsetModel(model.geometry, model.params, contact_law="fastsim", n_y=81, n_yaw=3)
    rng = np.random.default_rng(5)
    Q = np.column_stack([rng.uniform(-8e-3, 8e-3, 20), rng.uniform(-5e-3, 5e-3, 20),
                         rng.uniform(-0.2, 0.2, 20), rng.uniform(-0.1, 0.1, 20)])
    d = batch_engine(fm).derivatives(Q, 150.0)
    ref = np.array([fm.rhs(0.0, q, 150.0) for q in Q])
    assert np.all(np.abs(d[:, :4] - ref) <= 1e-12 * np.abs(ref).max(axis=0)), np.abs(d[:, :4] - ref).max(axis=0)

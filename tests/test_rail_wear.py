"""The rail side of the wear chain (railwear.wear.rail, railwear.evolution.rail): the rail's
contact position s_rail in the wheelset's contact state, the frictional energy per passage on the
rail profile against full-slip friction and against the wheel's share of the same patches, the
wear of a rail study over a fixed wheel population, the rail measures on profiles of a known
offset, and bad input.

S1002 on UIC60 1:40 (standard set-up) on a coarse table (81 lateral, 3 yaw nodes) as in
tests/test_batch_dynamics.py; 153 m/s from y = 6 mm is flange hunting (both tread and flange of
each wheel touch the rail)."""

from __future__ import annotations

import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from railwear.errors import ParameterError, ProfileError
from railwear.evolution import (GAUGE_FACE_DEPTH, RailWearOperator, mgt_per_passage, rail_measures,
                                run_rail_study)
from railwear.profiles import from_points, s1002, uic60
from railwear.wear import EnergyLaw, USFDTGamma, mean_wear_power, profile_bins, rail_passage_sums, \
    rail_wear_per_passage
from railwear.wear.sampling import _patch_power
from railwear.wheelset import GRAVITY, WheelsetModel, WheelsetParams
from railwear.wheelset.batch import batch_engine

os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_dynamics")

PARAMS = WheelsetParams()
V_HUNT = 153.0
RUN = dict(averaging="fixed", t_transient=0.5, t_chunk=0.25, t_max=0.5, dt_sample=1e-3,
           initial_state=(6e-3, 0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def geo():
    from railwear.geometry import TrackSetup, WheelRailGeometry

    return WheelRailGeometry(s1002(), uic60(), TrackSetup(), device="cpu")


@pytest.fixture(scope="module")
def model(geo):
    return WheelsetModel(geo, PARAMS, contact_law="she", n_y=81, n_yaw=3)


def _samples(wheel, creepage, *, N=8e4, a=6e-3, b=4e-3, s_rail=0.06, s_wheel=0.1, radius=0.47):
    """Contact samples of one patch (one trajectory, one sample, one slot) on ``wheel`` (0 left, 1 right)."""
    f = lambda v: np.full((1, 1, 2, 1), v, float)  # noqa: E731
    smp = {"valid": np.zeros((1, 1, 2, 1), bool), "normal_force": f(0.0), "a": f(a), "b": f(b),
           "creepages": np.zeros((1, 1, 2, 1, 3)), "radius": f(radius), "s_wheel": f(s_wheel), "s_rail": f(s_rail),
           "angle": f(0.0)}
    smp["valid"][0, 0, wheel, 0] = True
    smp["normal_force"][0, 0, wheel, 0] = N
    smp["creepages"][0, 0, wheel, 0] = creepage
    return smp


def _sums(smp, s_grid, V=30.0, **kw):
    m = SimpleNamespace(params=PARAMS, device="cpu")
    acc, n_p, _ = rail_passage_sums(m, V, smp, np.zeros((1, 1), int), 1, s_grid, **kw)
    return acc[0], n_p


S_GRID = np.linspace(0.04, 0.08, 801)
WIDTHS = profile_bins(S_GRID)[1]


# ---------------------------------------------------------------- s_rail in the contact state

def test_s_rail_in_the_contact_state(model, geo):
    """The kernel's s_rail is the table's bilinear interpolation (as s_wheel is: to the bit), the
    table holds the geometry's s_rail at its nodes, and the scalar path's trajectory carries the
    batched one's s_rail within the two integrators' difference (as for s_wheel: 1e-4 m)."""
    rng = np.random.default_rng(3)
    Q = np.column_stack([rng.uniform(-8e-3, 8e-3, 40), rng.uniform(-5e-3, 5e-3, 40),
                         rng.uniform(-0.2, 0.2, 40), rng.uniform(-0.1, 0.1, 40)])
    cs = batch_engine(model).contact_state(Q, 150.0)
    g = model.table.interpolate(Q[:, 0], Q[:, 1])
    assert np.array_equal(cs["s_rail"], np.where(cs["valid"], g["s_rail"], 0.0))
    ty = model.table.y
    y = ty[[np.argmin(np.abs(ty + 3e-3)), np.argmin(np.abs(ty)), np.argmin(np.abs(ty - 3e-3))]]   # nodes
    cg = geo.solve(y, 0.0)
    gn = model.table.interpolate(y, np.zeros(3))
    np.testing.assert_allclose(gn["s_rail"][:, :, 0], cg.s_rail[:, :, 0], atol=1e-12)
    # the rail's arc length runs from the gauge side: a wheelset shifted right touches the right
    # rail (1) nearer its gauge side, the left rail (0) farther from it, than when centred
    assert gn["s_rail"][2, 1, 0] < gn["s_rail"][1, 1, 0] < gn["s_rail"][2, 0, 0]
    t = np.linspace(0.0, 0.05, 6)
    r = model.simulate(150.0, (0.0, 0.05), Q[0], t_eval=t)
    rb = batch_engine(model).run(150.0, (0.0, 0.05), Q[0], t_eval=t)
    assert r.s_rail.shape == r.s_wheel.shape and rb.s_rail.shape == rb.s_wheel.shape
    assert np.abs(r.s_rail - rb.s_rail[0]).max() < 1e-4
    assert np.array_equal(rb[0].s_rail, rb.s_rail[0])


# ---------------------------------------------------------------- one passage of one patch

@pytest.mark.parametrize("creepage", [(0.5, 0.0, 0.0), (0.0, 0.5, 0.0)])
def test_full_slip_passage_energy_is_friction_times_slide(creepage):
    """In full slip the friction force mu N slides at xi V (or eta V) relative to the rail: over
    one passage (the time 1/V per metre of track) the rail takes mu N xi [J/m] per unit track
    length, whatever the shape of the patch. At 40 x 40 cells the discretised patch gives it to
    0.34 % (0.64 % at 16 x 16, converging): a 1 % tolerance."""
    acc, n_p = _sums(_samples(1, creepage), S_GRID, nx=40, ny=40)
    assert n_p == 1
    left, right = acc[0, :S_GRID.size], acc[0, S_GRID.size:]
    assert np.all(left == 0.0)
    expected = PARAMS.mu * 8e4 * 0.5
    assert right @ WIDTHS == pytest.approx(expected, rel=0.01)


def test_wheel_and_rail_take_the_same_energy_and_the_left_rail_is_mirrored():
    """One patch (with spin, so its strip power is not symmetric): the wheel's power per unit wheel
    area integrated over its profile, times the rolling circumference 2 pi r and over V, is the
    rail's energy per passage integrated over its profile (the same frictional energy per unit
    track length on both bodies; round-off: 1e-12). The same patch on the left rail is the right
    rail's distribution mirrored about s_rail. The energy law cell by cell gives beta/rho times the
    energy, and the worn area per passage is beta/rho times the energy per unit length (round-off)."""
    V, r, cr = 30.0, 0.47, (2e-3, 1e-3, 0.5)
    for fused in (True, False):
        smp = _samples(1, cr, s_rail=0.06, radius=r)
        m = SimpleNamespace(params=PARAMS, device="cpu")
        wheel, _, _ = _patch_power(m, V, smp, np.zeros((1, 1), int), 1, S_GRID + 0.04, tangential="fastsim", nx=16,
                                   ny=16, fused=fused)
        wheel_per_length = 2.0 * (wheel[0, 0] @ profile_bins(S_GRID + 0.04)[1]) * 2 * math.pi * r / V
        rail, _ = _sums(smp, S_GRID, V=V)
        rail_r = rail[0, S_GRID.size:]
        assert rail_r @ WIDTHS == pytest.approx(wheel_per_length, rel=1e-12)
    # mirrored: the grid is symmetric about s_rail = 0.06 (node 400)
    left, _ = _sums(_samples(0, cr, s_rail=0.06), S_GRID, V=V)
    left_l = left[0, :S_GRID.size]
    assert np.abs(rail_r - rail_r[::-1]).max() > 0.05 * rail_r.max()   # the spin makes it asymmetric
    np.testing.assert_allclose(left_l, rail_r[::-1], rtol=1e-9, atol=1e-12 * rail_r.max())
    law = EnergyLaw()
    cell, _ = _sums(smp, S_GRID, V=V, law=law)
    np.testing.assert_allclose(cell[1], law.beta / law.density * cell[0], rtol=1e-10, atol=1e-25)
    assert cell[1] @ np.concatenate([WIDTHS, WIDTHS]) == pytest.approx(
        law.volume_coefficient * (cell[0] @ np.concatenate([WIDTHS, WIDTHS])), rel=1e-10)


# ---------------------------------------------------------------- a run of the wheelset

def test_rail_energy_of_a_run_matches_the_wheels_and_lies_in_the_contact_band(model):
    """Flange hunting at 153 m/s over the same samples as the wheel's mean power: the rail's energy per
    passage per unit track length lies between 2 pi r_min / V and 2 pi r_max / V times the wheel's
    mean power integrated over its profile (each patch enters the wheel with 1 / (2 pi r), the rail
    with 1 / V; r_min, r_max over the table's contacts): the same frictional energy on both. The
    energy lies on the rail profile only inside the band the patches covered (s_rail -+ b), and
    nowhere else; the energy law's depth is beta/rho times it."""
    rw = rail_wear_per_passage(model, V_HUNT, **RUN)
    wp = mean_wear_power(model, V_HUNT, **RUN)
    assert rw.n_samples == wp.n_samples and rw.info["n_patches"] == wp.info["n_patches"]
    r = model.table.sl[:, :, model.table.idx["radius"]][model.table.valid > 0]
    line = wp.power @ profile_bins(wp.s)[1]
    E = rw.energy @ profile_bins(rw.s)[1]
    assert 2 * math.pi * r.min() / V_HUNT * line < E < 2 * math.pi * r.max() / V_HUNT * line
    assert E == pytest.approx(rw.energy_per_length.mean(), rel=1e-12)
    assert rw.info["flange_fraction"] > 0.1                       # tread and flange both worn
    lo, hi = rw.band
    edges = np.concatenate([[rw.s[0]], 0.5 * (rw.s[1:] + rw.s[:-1]), [rw.s[-1]]])
    inside = (edges[1:] > lo) & (edges[:-1] < hi)
    assert np.all(rw.rails[:, ~inside] == 0.0)
    nz = np.flatnonzero(rw.rails.max(axis=0) > 0)
    assert rw.s[nz[0]] <= lo + 2e-5 and rw.s[nz[-1]] >= hi - 2e-5      # the band is reached at both ends
    assert np.all(rw.rails[:, nz[0]:nz[-1] + 1].sum(axis=0) > 0)       # and covered without a gap
    assert 0.0 < lo < hi < rw.s[-1]
    np.testing.assert_allclose(rw.depth, EnergyLaw().depth_rate(rw.energy), rtol=1e-12)
    assert rw.law.name == "energy"


def test_rail_study_wears_the_head_where_the_wheels_run(model):
    """A rail study over a fixed population (two new wheels, weights 3:1): an Euler step of 2000
    passages (tens of micrometres). The wear lies inside the band of rail arc lengths the contacts covered and nowhere else;
    the rail's worn area (the area between the new and the worn profile, by the shoelace formula)
    equals the energy law's volume coefficient times the frictional energy per unit track length of
    the passages (to the O(w kappa) of a normal offset on the head's 13 mm corner radius, < 1 %); the
    traffic in Mt is passages x 2 Q / g / 1e9; the head loses the wear depth on the centre line and the
    gauge face, below the worn band, nothing."""
    rail = uic60()
    law = EnergyLaw()
    kw = dict(model_kw=dict(n_y=81, n_yaw=3), power_kw=dict(RUN, t_max=0.25), device="cpu")
    h = 2e3
    res = run_rail_study(rail, [s1002(), s1002()], model.geometry.setup, PARAMS, V_HUNT, passages=h, law=law,
                         weights=[3.0, 1.0], method="euler", step=h, operator_kw=kw)
    np.testing.assert_allclose(res.passages, [0.0, h])
    np.testing.assert_allclose(res.mgt, res.passages * 2 * PARAMS.Q / GRAVITY / 1e9, rtol=1e-14)
    assert mgt_per_passage(PARAMS) == pytest.approx(2 * 6.66e4 / 9.80665 / 1e9, rel=1e-14)
    op = RailWearOperator(rail, [s1002()], model.geometry.setup, PARAMS, V_HUNT, law, **kw)
    ev = op.evaluate(0.0, np.zeros(rail.n))
    w1 = res.w[1]
    assert 1e-5 < np.max(w1) < 2e-4                              # tens of micrometres
    np.testing.assert_allclose(w1, h * ev.rate, rtol=1e-12, atol=1e-20)   # the same wheel twice: its rate
    lo, hi = ev.info["band_lo"], ev.info["band_hi"]
    out = (rail.s < lo - 2e-5) | (rail.s > hi + 2e-5)
    assert np.all(w1[out] == 0.0) and np.all(w1[~out] >= 0.0)
    assert np.any(w1[(rail.s > lo) & (rail.s < hi)] > 0)
    worn = rail.offset(w1)
    area = 0.5 * abs(np.sum(np.concatenate([rail.y, worn.y[::-1]]) * np.roll(np.concatenate([rail.z, worn.z[::-1]]), -1)
                            - np.roll(np.concatenate([rail.y, worn.y[::-1]]), -1) * np.concatenate([rail.z, worn.z[::-1]])))
    expected = law.volume_coefficient * h * ev.info["energy_per_length"].mean()
    assert area == pytest.approx(expected, rel=0.01)
    assert res.energy is not None and res.energy @ profile_bins(rail.s)[1] == pytest.approx(
        h * ev.energy_rate @ profile_bins(rail.s)[1], rel=1e-9)
    assert abs(res.head_loss[0]) < 1e-12 and abs(res.gauge_face_wear[0]) < 1e-12   # the new rail (as a spline)
    assert res.head_loss[-1] == pytest.approx(float(np.interp(0.0, rail.y, w1)), rel=1e-3)   # w on the centre line
    # flange hunting at 153 m/s touches the gauge corner down to 11 mm below the top: above the gauge
    # point (14 mm), where the gauge-face wear is measured, so it stays zero there
    sq = np.linspace(0.0, rail.length, 100001)
    yq, zq = rail.at_s(sq)
    s_gauge = sq[np.argmin(np.abs(zq[sq < 0.066] + GAUGE_FACE_DEPTH))]
    assert lo > s_gauge and res.gauge_face_wear[-1] == 0.0


# ---------------------------------------------------------------- measures

def test_rail_measures_of_known_offsets():
    """Shifted rails: a drop by dz loses dz of height on the centre line and moves the gauge face at
    the fixed height by the reference's own face between z_g and z_g + dz; a shift by dy toward the
    field side is a gauge-face wear of dy and a head loss of z(0) - z(-dy); a uniform normal wear w
    is a head loss of w (the normal at y = 0 is vertical) and a gauge-face wear of w / |n_y| at the
    gauge point (to O(w^2 kappa))."""
    rail = uic60()
    m0 = rail_measures(rail, rail)
    assert m0.head_loss == 0.0 and m0.gauge_face_wear == 0.0
    s = np.linspace(0.0, rail.length, 200001)
    y, z = rail.at_s(s)
    gauge_side = s < s[np.argmin(np.abs(y))]
    zg = -GAUGE_FACE_DEPTH            # the top of UIC60 is z = 0
    face = lambda zq: float(np.interp(zq, z[gauge_side], y[gauge_side]))  # noqa: E731  (z rises toward the top)
    dz, dy, w = 1e-3, 0.7e-3, 1e-4
    m = rail_measures(from_points(rail.y, rail.z - dz, kind="rail", check=False), rail)
    assert m.head_loss == pytest.approx(dz, abs=1e-9)
    assert m.gauge_face_wear == pytest.approx(face(zg + dz) - face(zg), abs=1e-7)
    m = rail_measures(from_points(rail.y + dy, rail.z, kind="rail", check=False), rail)
    assert m.gauge_face_wear == pytest.approx(dy, abs=1e-9)
    assert m.head_loss == pytest.approx(float(rail.z_at(0.0) - rail.z_at(-dy)), abs=1e-9)
    m = rail_measures(rail.offset(w), rail)
    sg = s[gauge_side][np.argmin(np.abs(z[gauge_side] - zg))]
    ny = abs(float(rail.surface_at(np.array([sg]))[2][0, 0]))
    assert m.head_loss == pytest.approx(w, rel=1e-6)
    assert m.gauge_face_wear == pytest.approx(w / ny, rel=1e-3)


# ---------------------------------------------------------------- bad input

def test_bad_input(model):
    rail, wheel = uic60(), s1002()
    setup = model.geometry.setup
    with pytest.raises(ParameterError, match="profile must be a rail"):
        rail_measures(wheel, rail)
    with pytest.raises(ParameterError, match="depth"):
        rail_measures(rail, rail, depth=0.2)
    short = from_points(rail.y[np.abs(rail.y) < 0.02], rail.z[np.abs(rail.y) < 0.02], kind="rail", check=False)
    with pytest.raises(ProfileError, match="gauge side"):
        rail_measures(short, rail)
    with pytest.raises(ParameterError, match="weights"):
        RailWearOperator(rail, [wheel, wheel], setup, PARAMS, 50.0, weights=[1.0])
    with pytest.raises(ParameterError, match="weights"):
        RailWearOperator(rail, [wheel], setup, PARAMS, 50.0, weights=[-1.0])
    with pytest.raises(ParameterError, match=r"wheels\[0\]"):
        RailWearOperator(rail, [rail], setup, PARAMS, 50.0)
    with pytest.raises(ParameterError, match="rail must be a rail"):
        RailWearOperator(wheel, [wheel], setup, PARAMS, 50.0)
    with pytest.raises(ParameterError, match="law"):
        RailWearOperator(rail, [wheel], setup, PARAMS, 50.0, law="energy")
    with pytest.raises(ParameterError, match="power_kw"):
        RailWearOperator(rail, [wheel], setup, PARAMS, 50.0, power_kw={"wear_law": None})
    with pytest.raises(ParameterError, match="passages or as mgt"):
        run_rail_study(rail, [wheel], setup, PARAMS, 50.0, passages=10.0, mgt=1.0)
    with pytest.raises(ParameterError, match="law must be a WearLaw"):
        rail_wear_per_passage(model, 50.0, law="usfd")
    with pytest.raises(ParameterError, match="model.geometry.rail"):
        rail_wear_per_passage(SimpleNamespace(geometry=SimpleNamespace()), 50.0)
    smp = _samples(1, (0.1, 0.0, 0.0))
    smp.pop("s_rail")
    with pytest.raises(ParameterError, match="s_rail"):
        _sums(smp, S_GRID)
    op = RailWearOperator(rail, [wheel], setup, PARAMS, 50.0, model_kw=dict(n_y=81, n_yaw=3))
    with pytest.raises(ParameterError, match="shape"):
        op.evaluate(0.0, np.zeros(3))


def test_other_laws_apply_cell_by_cell():
    """A law other than the energy law is applied cell by cell (a rail point spends dx/V in each cell):
    in the USFD law's mild regime (T gamma/A below 10.4 N/mm^2) its depth is the energy law's of the
    same beta (5.3e-9 kg/J is the default of both), to round-off."""
    smp = _samples(1, (2e-4, 1e-4, 0.0), N=2e4)
    usfd, energy = USFDTGamma(), EnergyLaw()
    a, _ = _sums(smp, S_GRID, law=usfd)
    b, _ = _sums(smp, S_GRID, law=energy)
    assert np.max(a[1]) > 0
    np.testing.assert_allclose(a[1], b[1], rtol=1e-9, atol=1e-12 * np.max(b[1]))


def test_integrator_messages_count_axle_passages():
    """The rail's evolution runs over axle passages: the integrator's variable (PASSAGES) puts its
    unit into the step-size collapse, the max_steps stop and the bad-rate errors; the default is
    the wheel's running distance in metres. A rate that changes with every evaluation has no
    smooth solution, so the error control rejects until the step falls below min_step."""
    from railwear.errors import ConvergenceError, StepSizeError
    from railwear.evolution import DISTANCE, PASSAGES, integrate

    n = 5
    calls = {"k": 0}

    def F(d, w):
        calls["k"] += 1
        return np.full(n, 1e-11 * calls["k"])

    kw = dict(rtol=1e-6, atol=1e-12, first_step=1e4, min_step=1e3)
    with pytest.raises(StepSizeError) as e:
        integrate(F, np.zeros(n), 1e5, "rk12", variable=PASSAGES, **kw)
    msg = str(e.value)
    assert "passages (< min_step 1e+03 passages) at n = 0 passages" in msg and " m (" not in msg
    calls["k"] = 0
    with pytest.raises(StepSizeError, match=r"1e\+03 m\) at d = 0 m"):          # the default: metres
        integrate(F, np.zeros(n), 1e5, "rk12", **kw)
    # the depth cap names the rate per passage
    with pytest.raises(StepSizeError, match=r"peak wear rate 0\.001 m/passage.*= 10 passages"):
        integrate(lambda d, w: np.full(n, 1e-3), np.zeros(n), 1e5, "euler", step=1e4, min_step=100.0,
                  max_depth_per_step=0.01, variable=PASSAGES)
    r = integrate(lambda d, w: np.zeros(n), np.zeros(n), 1e5, "euler", step=1e4, max_steps=2, throw=False,
                  variable=PASSAGES)
    assert r.message == "stopped after max_steps = 2 accepted steps at n = 20000 passages of 100000 passages"
    with pytest.raises(ConvergenceError, match="at n = 0 passages"):
        integrate(lambda d, w: np.full(n, np.nan), np.zeros(n), 1e5, "euler", step=1e4, variable=PASSAGES)
    with pytest.raises(ParameterError, match="traffic in axle passages.*passages"):
        integrate(F, np.zeros(n), -1.0, "euler", step=1e4, variable=PASSAGES)
    with pytest.raises(ParameterError, match="variable"):
        integrate(F, np.zeros(n), 1e5, "euler", step=1e4, variable="passages")
    assert DISTANCE.at(1.5e4) == "d = 15000 m"


def test_rail_study_integrator_counts_passages():
    from railwear.evolution import PASSAGES
    from railwear.study import load_config
    from railwear.study.rail_study import rail_integrator

    integ = rail_integrator(load_config({"study": {"wear": "rail"}}), 2.0e5)
    assert integ.variable is PASSAGES and integ.min_step == pytest.approx(0.2)

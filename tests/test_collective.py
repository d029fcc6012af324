"""Load collectives: the [[case]] config, the CollectiveOperator and its record.

The wear rate of a collective is the distance-weighted sum of its cases' rates
(docs/theory/collective.md). The equalities tested here follow from that
definition and are exact: a collective of one case is the single-case operator
(weight exactly 1 after normalisation: bit for bit), two identical cases with
weights 0.3 and 0.7 are that case (0.3 r + 0.7 r = r to round-off, 1e-15
relative), and with the mean of the two wheels (traffic in both directions) a
left curve wears the symmetric S1002 / UIC60 pair like the right curve (the
mirror image of docs/design.md: the left pair is the right pair with y -> -y).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from railwear.errors import ConfigError, ParameterError
from railwear.evolution import CollectiveOperator, LoadCase, WearOperator, balanced_superelevation
from railwear.study import build_operator, load_config, read_results, run_study
from railwear.wheelset import GRAVITY, Curve

#: a reduced chain (coarse grids, a fixed 0.3 s window): about a second per evaluation
FAST = dict(integrator={"rtol": 0.1, "atol": 0.02}, study={"distance": 20.0}, wheel={"resample": 1.0}, geometry={"n_y": 31, "n_yaw": 3, "grid": 0.2},
            dynamics={"averaging": "fixed", "t_transient": 0.3, "t_chunk": 0.15, "t_max": 0.3, "ensemble": 0},
            contact={"nx": 8, "ny": 8})


def _evaluate(cfg, w=None):
    op = build_operator(cfg, device="cpu")
    op.uniqueness_at = ()
    return op, op.evaluate(0.0, np.zeros_like(op.s) if w is None else w)


# ---------------------------------------------------------------- config


@pytest.mark.parametrize("cases, key", [
    ({"weight": 0.5}, "case"),                                    # a table, not an array of tables
    ([], "case"),
    ([{"weight": 0.0}], "case[0].weight"),
    ([{"weight": -1}], "case[0].weight"),
    ([{"weight": "heavy"}], "case[0].weight"),
    ([{"radius": 5.0}], "case[0].radius"),                        # below Curve's 10 m
    ([{"radius": "straight"}], "case[0].radius"),
    ([{"direction": "up"}], "case[0].direction"),
    ([{"radius": 500, "superelevation": 400.0}], "case[0].superelevation"),   # mm: beyond 0.3 m
    ([{"superelevation": 100.0}], "case[0].superelevation"),      # cant on tangent track
    ([{"superelevation": "steep"}], "case[0].superelevation"),
    ([{"speed": "60 kg"}], "case[0].speed"),
    ([{"speed": 1000.0}], "case[0].speed"),                       # km/h: beyond 200 m/s
    ([{"level": "bumpy"}], "case[0].level"),
    ([{"seed": -2}], "case[0].seed"),
    ([{"mu": 2.0}], "case[0].mu"),
    ([{}, {"radius": 300, "colour": "red"}], "case[1].colour"),
    ([{"name": "a"}, {"name": "a"}], "case[1].name"),
])
def test_case_config_errors_name_the_key(cases, key):
    with pytest.raises(ConfigError) as exc:
        load_config({"case": cases})
    assert str(exc.value).startswith(f"{key}:"), str(exc.value)


def test_case_config_defaults_units_and_round_trip():
    import tomllib

    cfg = load_config({"study": {"speed": "50 m/s"},
                       "case": [{"weight": 60}, {"weight": 5, "radius": "500 m", "direction": "left",
                                                 "superelevation": "balanced", "speed": "30 m/s",
                                                 "level": "erri-low", "seed": 3, "mu": 0.3}]})
    c0, c1 = cfg["case"]
    assert c0["radius"] == "inf" and c0["speed"] == pytest.approx(180.0) and c0["mu"] is None  # study.speed, km/h
    assert c1["radius"] == 500.0 and c1["speed"] == pytest.approx(108.0) and c1["superelevation"] == "balanced"
    assert load_config(tomllib.loads(cfg.to_toml())).digest == cfg.digest
    # no [[case]]: the values (and so the digest of the default study) do not change
    assert "case" not in load_config(None).values


def test_balanced_superelevation():
    # exact balance: V^2 cos(theta) / R = g sin(theta), cut at the 160 mm limit
    h = balanced_superelevation(1000.0, 25.0)
    assert Curve(radius=1000.0, superelevation=h).lateral_acceleration(25.0) == pytest.approx(0.0, abs=1e-12)
    x = 25.0 ** 2 / (GRAVITY * 1000.0)
    # the railway's small-angle b V^2 / (g R) (EN 13803): sin(atan x) = x (1 - x^2 / 2 + ...), 0.2 % here
    assert h == pytest.approx(1.5 * x, rel=0.6 * x * x) and h < 1.5 * x
    assert balanced_superelevation(500.0, 40.0) == 0.16
    assert balanced_superelevation(math.inf, 40.0) == 0.0
    with pytest.raises(ParameterError, match="weight"):
        LoadCase(weight=0.0, V=30.0)


# ---------------------------------------------------------------- the operator


def test_one_case_collective_is_the_single_case_operator():
    cfg = load_config(FAST)
    op0, e0 = _evaluate(cfg)
    assert type(op0) is WearOperator
    # a tangent-only collective at the study's speed (speed left out), weight 2: normalised to exactly 1
    op1, e1 = _evaluate(cfg.replace(case=[{"weight": 2.0}]))
    assert isinstance(op1, CollectiveOperator) and op1.V == op0.V
    np.testing.assert_array_equal(e1.rate, e0.rate)
    np.testing.assert_array_equal(e1.power, e0.power)
    np.testing.assert_array_equal(e1.energy_rate, e0.energy_rate)
    assert e1.info["case_rate"].shape == (1, op1.s.size) and e1.info["case_weight"].tolist() == [1.0]
    np.testing.assert_array_equal(e1.info["case_rate"][0], e0.rate)
    for k in ("motion_code", "amplitude", "flange_fraction", "share_flange", "t_total"):
        assert e1.info[k] == e0.info[k], k
    np.testing.assert_array_equal(e1.info["member_phase"], e0.info["member_phase"])


def test_weights_of_identical_cases_add_up():
    cfg = load_config(FAST)
    case = {"radius": 1000.0, "superelevation": "balanced", "speed": 144.0}
    _, one = _evaluate(cfg.replace(case=[case]))
    op, two = _evaluate(cfg.replace(case=[{**case, "weight": 0.3, "name": "a"},
                                          {**case, "weight": 0.7, "name": "b"}]))
    np.testing.assert_allclose(two.rate, one.rate, rtol=1e-14, atol=0.0)
    np.testing.assert_allclose(two.power, one.power, rtol=1e-14, atol=0.0)
    assert op.weights.tolist() == [0.3, 0.7] and op.V == pytest.approx(40.0)


def test_collective_of_two_speeds_weights_rates_by_distance_and_power_by_time():
    cfg = load_config(FAST)
    fast, slow = {"speed": 216.0, "name": "fast"}, {"speed": 108.0, "name": "slow"}
    _, ef = _evaluate(cfg.replace(case=[fast]))
    _, es = _evaluate(cfg.replace(case=[slow]))
    op, e = _evaluate(cfg.replace(case=[{**fast, "weight": 3.0}, {**slow, "weight": 1.0}]))
    np.testing.assert_allclose(e.rate, 0.75 * ef.rate + 0.25 * es.rate, rtol=1e-13, atol=1e-30)
    # time shares: (0.75 / 60) : (0.25 / 30) = 0.6 : 0.4; the route's mean speed 1 / (0.75/60 + 0.25/30) = 48 m/s
    np.testing.assert_allclose(op.time_shares, [0.6, 0.4], rtol=1e-14)
    assert op.V == pytest.approx(48.0, rel=1e-14)
    np.testing.assert_allclose(e.power, 0.6 * ef.power + 0.4 * es.power, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(e.energy_rate, e.power / op.V, rtol=1e-12, atol=1e-20)


def test_curve_cases_mirror_and_move_outward():
    """R = 500 m at the balanced cant of 25 m/s: the steady wheelset moves outward (y of sign -side,
    the linear steady-curving solution of docs/theory/curving.md), and with the mean of the two
    wheels a left curve wears like the right one (the symmetric pair mirrored, from the centred
    initial state, its own mirror image): the dynamics bit for bit (tests/test_sides.py), the mean
    power to round-off (each accumulation row sums the two wheels' strips in the other order:
    measured 5e-16 of the peak, asked 1e-13)."""
    cfg = load_config({**FAST, "dynamics": {**FAST["dynamics"], "initial_state": [0.0, 0.0, 0.0, 0.0]}})
    curve = {"radius": 500.0, "superelevation": "balanced", "speed": 90.0}
    _, right = _evaluate(cfg.replace(case=[{**curve, "direction": "right"}]))
    _, left = _evaluate(cfg.replace(case=[{**curve, "direction": "left"}]))
    _, tangent = _evaluate(cfg.replace(case=[{"speed": 90.0}]))
    assert right.info["case_y_mean"][0] < -1e-4 and left.info["case_y_mean"][0] > 1e-4
    assert right.info["case_y_mean"][0] == -left.info["case_y_mean"][0]
    np.testing.assert_allclose(left.rate, right.rate, rtol=0, atol=1e-13 * np.max(right.rate))
    # the curve's longitudinal creep (wheels on radii R -+ e) dissipates more than the tangent's spin alone
    assert right.info["case_line_power"][0] > 1.1 * tangent.info["case_line_power"][0]


def test_collective_study_records_cases(tmp_path):
    """A two-case study (one Heun step) writes the cases' records into study.h5 and draws their figures."""
    cfg = load_config(FAST).replace(
        integrator={"method": "heun", "step": 20.0, "max_depth_per_step": 1.0}, output={"stage_figures": False},
        case=[{"name": "tangent", "weight": 0.8, "speed": 144.0},
              {"name": "R 1000", "weight": 0.2, "radius": 1000.0, "superelevation": "balanced", "speed": 108.0}])
    with pytest.warns(Warning):  # the short window: the uniqueness checks' means do not settle
        res = run_study(cfg, outdir=tmp_path, progress=False, device="cpu")
    r = read_results(res.path)
    info = r["info"]
    n_rec, n = r["w"].shape
    assert info["case_power"].shape == (n_rec, 2, n) and info["case_weight"][0].tolist() == [0.8, 0.2]
    assert info["member_case"].shape == (n_rec, 2) and info["member_phase"].shape[:2] == (n_rec, 2)
    assert np.all(np.isfinite(info["case_line_power"])) and np.all(info["case_line_power"] > 0)
    assert "uniqueness_case" in info
    from railwear.plots import study_figures

    figs = study_figures(r)
    for name in ("collective_weights.png", "collective_wear.png", "collective_power_maps.png",
                 "collective_contact.png", "limit_cycles.png", "attractor_shares.png"):
        assert name in figs, name

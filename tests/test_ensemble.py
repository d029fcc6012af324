"""Ensembles of wheelset trajectories and the batched wear power (railwear.wear.mean_wear_power).

The reference of the batched engine is the model's scalar SciPy path (LSODA),
itself tested against the Hopf point, Klingel's wavelength and the energy
balance in tests/test_wheelset.py. S1002 on UIC60 1:40 (standard set-up) on
a coarse table (81 lateral, 3 yaw nodes) as in tests/test_batch_dynamics.py;
its linear critical speed is 133 m/s. At 153 and 170 m/s the wheelset has one
attractor, flange hunting (6.5 mm, 18 Hz, flange contact in about 20 % of the
samples); at 105 m/s, below the linear critical speed, the centred run is
stable and a tread-hunting cycle of 1.5 mm coexists with it (a subcritical
Hopf bifurcation): 0.05 mm decays, 0.5 mm and 8 mm reach the cycle.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from railwear.errors import ParameterError
from railwear.wear import ATTRACTORS, ENSEMBLE_REGION, Averaging, ensemble_states, mean_wear_power
from railwear.wheelset import WheelsetModel, WheelsetParams

os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpcache_dynamics")


@pytest.fixture(scope="module")
def model():
    geometry = pytest.importorskip("railwear.geometry")
    from railwear.profiles import s1002, uic60

    geo = geometry.WheelRailGeometry(s1002(), uic60(), geometry.TrackSetup(), device="cpu")
    return WheelsetModel(geo, WheelsetParams(), contact_law="she", n_y=81, n_yaw=3)


def _l2(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_one_batched_trajectory_equals_scipy_path(model):
    """The same averaging window (1 s after a 0.5 s transient, flange hunting at 153 m/s from
    6 mm) on both integrators: the means differ only by the integrators' errors. At rtol 1e-7
    the two differ by 0.3 % (relative L2 on the profile grid; 0.1 % at 1e-8; at 1e-6 0.8 to 1.5 %,
    depending on the last bits of the contact table's nodes, the batched engine's own error at
    1e-6 against 1e-8 being 1 to 1.4 %; 9 % at 1e-3: the flange-contact peak moves with the
    amplitude), inside the 1 % asked of the batched engine."""
    kw = dict(averaging="fixed", initial_state=(6e-3, 0.0, 0.0, 0.0), t_transient=0.5, t_chunk=0.5, t_max=1.0,
              dt_sample=1e-3)
    ref = mean_wear_power(model, 153.0, engine="scipy", sim_kw={"rtol": 1e-7}, **kw)
    bat = mean_wear_power(model, 153.0, engine="batch", sim_kw={"rtol": 1e-7}, **kw)
    assert ref.info["attractor"] == bat.info["attractor"] == "flange"
    assert bat.n_samples == ref.n_samples
    assert _l2(bat.power, ref.power) < 0.01
    # a single trajectory's ensemble fields
    assert bat.members.shape == (1, bat.s.size) and np.all(bat.spread == 0)
    assert bat.shares == {"centred": 0.0, "tread": 0.0, "flange": 1.0} and bat.info["ensemble"] == 0


def test_ensemble_mean_does_not_depend_on_the_seed(model):
    """170 m/s on the new profile (one attractor): two ensembles of 8 from different seeds.
    Each member's mean is converged to tol = 2 % (relative L2 change over three chunks); the
    members' means lie within 1-2 % of the ensemble mean (measured spread_l2 0.7-0.9 %) and the
    two ensemble means within 0.3 %. The stated tolerance: 2 % (the members' tolerance)."""
    a = mean_wear_power(model, 170.0, ensemble=8, seed=1)
    b = mean_wear_power(model, 170.0, ensemble=8, seed=2)
    assert a.converged and b.converged
    assert not np.allclose(a.initial_states, b.initial_states)
    assert a.shares["flange"] == b.shares["flange"] == 1.0
    assert _l2(a.power, b.power) < 0.02
    assert a.members.shape == (8, a.s.size) and a.info["spread_l2"] < 0.05
    np.testing.assert_allclose(a.members.mean(axis=0), a.power, rtol=1e-12)
    # the members' states lie in the stated region, one per stratum of y
    reg = np.asarray(ENSEMBLE_REGION)
    assert np.all((a.initial_states >= reg[:, 0]) & (a.initial_states <= reg[:, 1]))
    strata = np.floor((a.initial_states[:, 0] - reg[0, 0]) / (reg[0, 1] - reg[0, 0]) * 8)
    assert sorted(strata) == list(range(8))
    # deterministic: the same seed gives the same states
    np.testing.assert_array_equal(ensemble_states(8, 1), a.initial_states)


@pytest.fixture(scope="module")
def two_attractors(model):
    Q = [[0.05e-3, 0.0, 0.0, 0.0], [0.5e-3, 0.0, 0.0, 0.0], [8e-3, 0.0, 0.0, 0.0]]
    return mean_wear_power(model, 105.0, initial_state=Q, t_chunk=0.25, tol=0.05, raise_on_failure=False)


def test_attractor_shares_with_two_attractors(two_attractors):
    """105 m/s (below the linear critical speed 133 m/s): centred running from 0.05 mm, the
    tread-hunting cycle (1.5 mm, no flange contact) from 0.5 mm and 8 mm."""
    w = two_attractors
    assert w.info["ensemble"] == 3
    assert w.attractor.tolist() == [ATTRACTORS.index("centred"), ATTRACTORS.index("tread"),
                                    ATTRACTORS.index("tread")]
    assert w.shares == pytest.approx({"centred": 1 / 3, "tread": 2 / 3, "flange": 0.0})
    assert sum(w.shares.values()) == pytest.approx(1.0)
    amp = w.info["member_amplitude"]
    assert amp[0] < 5e-5 and 1e-3 < amp[1] < 2.5e-3 and amp[2] == pytest.approx(amp[1], rel=0.02)
    assert np.all(w.info["member_flange_fraction"] == 0)
    assert w.info["spread_l2"] > 0.3           # the centred member wears far less
    assert w.phase.shape[0] == 3 and np.nanmax(np.abs(w.phase[1, :, 0])) > 1e-3


@pytest.mark.parametrize("kw, name", [
    ({"ensemble": 0}, "ensemble"), ({"ensemble": -3}, "ensemble"), ({"ensemble": 2.5}, "ensemble"),
    ({"ensemble": True}, "ensemble"), ({"ensemble": 2, "seed": -1}, "seed"),
    ({"ensemble": 3, "initial_state": np.zeros((2, 4))}, "initial_state"),
    ({"initial_state": np.zeros((2, 3))}, "initial_state"),
    ({"initial_state": [[1e-3, 0, 0, 0], [np.nan, 0, 0, 0]]}, "initial_state"),
    ({"initial_state": (np.nan, 0, 0, 0)}, "initial_state"),
    ({"ensemble": 2, "initial_state": (1e-3, 0, 0, 0)}, "initial_state"),
    ({"engine": "gpu"}, "engine"),
])
def test_bad_input_names_the_argument(model, kw, name):
    with pytest.raises(ParameterError, match=name):
        mean_wear_power(model, 170.0, **kw)


def test_bad_speed_and_averaging_fields(model):
    with pytest.raises(ParameterError, match="V"):
        mean_wear_power(model, -1.0, ensemble=2)
    with pytest.raises(ParameterError, match="V"):
        mean_wear_power(model, float("nan"), ensemble=2)
    with pytest.raises(ParameterError, match="ensemble"):
        Averaging(ensemble=0)
    with pytest.raises(ParameterError, match="engine"):
        Averaging(engine="lsoda")
    with pytest.raises(ParameterError, match="region"):
        ensemble_states(4, 0, region=((0, 1), (0, 1)))


def test_ensemble_figures(two_attractors, tmp_path):
    from railwear.plots import attractor_shares_figure, ensemble_phase_figure, save_figure

    fig = ensemble_phase_figure(two_attractors)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("centred" in t for t in labels) and any("tread" in t for t in labels)
    assert save_figure(fig, tmp_path / "phase.png").stat().st_size > 0
    res = {"distance": np.array([0.0, 5e4, 1e5]),
           "info": {"share_centred": np.array([0.0, 0.25, 0.5]), "share_tread": np.array([1.0, 0.75, 0.5]),
                    "share_flange": np.zeros(3), "ensemble": np.full(3, 4.0)}}
    fig = attractor_shares_figure(res)
    assert "4 members" in fig.axes[0].get_title()
    # each state's shares hold over the following step: at 75 km the centred band is the 25 %
    # of the state at 50 km, not a ramp towards the 50 % at 100 km (37.5 % there)
    centred = fig.axes[0].collections[0].get_paths()[0]
    assert centred.contains_point((75.0, 20.0)) and not centred.contains_point((75.0, 30.0))
    assert save_figure(fig, tmp_path / "shares.png").stat().st_size > 0
    # a result file without shares: the figure says so instead of failing
    fig = attractor_shares_figure({"distance": np.array([0.0, 1.0]), "info": {}})
    assert "no attractor shares" in fig.axes[0].texts[0].get_text()

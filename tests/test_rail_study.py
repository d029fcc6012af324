"""The rail wear study of a config (study.wear = "rail" / "both", railwear.study.rail_study).

The physics of the rail's wear (passage energy, mass balance, measures) is tested in
test_rail_wear.py; here: the config keys, the result file and its coordinates, the wheel
population of a wheel study, the folder rules and the figures.
"""

import numpy as np
import pytest

from railwear.errors import CheckpointError, ConfigError
from railwear.study import RAIL_RESULT_NAME, load_config, rail_population, read_rail_results, run_study
from railwear.study.build import _profiles

#: a reduced chain (coarse grids and profile grids, a fixed 0.3 s window): about a second per evaluation
FAST = dict(study={"distance": 20.0, "wear": "rail"}, wheel={"resample": 1.0}, rail={"mgt": 0.2, "resample": 1.0},
            geometry={"n_y": 31, "n_yaw": 3, "grid": 0.2},
            dynamics={"averaging": "fixed", "t_transient": 0.3, "t_chunk": 0.15, "t_max": 0.3},
            contact={"nx": 8, "ny": 8}, output={"figures": False, "stage_figures": False})


@pytest.fixture(scope="module")
def rail_only(tmp_path_factory):
    out = tmp_path_factory.mktemp("rail")
    return run_study(FAST, outdir=out, progress=False, device="cpu")


def test_rail_study_writes_its_result_with_traffic_and_arc_length(rail_only):
    res = rail_only
    assert res.path.name == RAIL_RESULT_NAME and res.rail_path == res.path
    r = read_rail_results(res.path)
    assert r.mgt[0] == 0.0 and r.mgt[-1] == pytest.approx(0.2, rel=1e-12)   # the configured traffic, exactly
    assert r.w.shape == (r.mgt.size, r.s.size) and r.wheels == ["new wheel"]
    assert np.all(r.w[0] == 0.0) and np.max(r.w[-1]) > 0
    # the wear grows with the traffic (the wear rate is >= 0: no state loses wear)
    assert np.all(np.diff(np.max(r.w, axis=1)) >= 0)
    assert np.all(np.diff(r.head_loss) >= -1e-9)
    # the resampled grid: 1 mm spacing
    assert np.allclose(np.diff(r.s), np.diff(r.s)[0], rtol=1e-6) and np.diff(r.s)[0] <= 1.0e-3 + 1e-12
    assert r.worn_rail(-1).kind == "rail"


def test_rail_result_opens_in_xarray_with_coordinates(rail_only):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    with xr.open_dataset(rail_only.path, engine="h5netcdf", phony_dims="sort") as ds:
        assert set(ds["w"].dims) == {"passages", "s"}
        assert "passages" in ds.coords and "s" in ds.coords
        assert ds["mgt"].dims == ("passages",) and ds["w"].attrs["units"] == "m"


def test_rail_study_folder_rules(rail_only):
    with pytest.raises(CheckpointError, match="rail study result"):
        run_study(FAST, outdir=rail_only.outdir, progress=False, device="cpu")
    again = run_study(FAST, outdir=rail_only.outdir, resume=True, progress=False, device="cpu")
    assert again.path == rail_only.path and again.timings == {}           # returned as is, nothing run
    other = {**FAST, "rail": {**FAST["rail"], "mgt": 0.3}}
    with pytest.raises(CheckpointError, match="different config"):
        run_study(other, outdir=rail_only.outdir, resume=True, progress=False, device="cpu")


def _datasets(path):
    """{name: array} of every dataset of an HDF5 file."""
    import h5py

    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def _interrupt_rail_after(monkeypatch, n):
    """The rail operator raises KeyboardInterrupt (as a Ctrl-C would) at its (n+1)-th evaluation."""
    from railwear.evolution import RailWearOperator

    real, count = RailWearOperator.evaluate, [0]

    def evaluate(self, passages, w):
        if count[0] >= n:
            raise KeyboardInterrupt("interrupted by the test")
        count[0] += 1
        return real(self, passages, w)

    monkeypatch.setattr(RailWearOperator, "evaluate", evaluate)


def test_rail_study_is_checkpointed_and_resumes_bit_identically(rail_only, tmp_path, monkeypatch):
    """A rail study interrupted at its 7th operator evaluation (rk12: two per accepted step, so
    after two or three steps of the six) leaves its checkpoint (base file + journal records) and
    no result; the folder rules are the wheel study's; the resumed run ends with rail.h5 datasets
    bit-identical to the uninterrupted run's (CPU), and removes the checkpoint."""
    from railwear.study import journal_path, read_results
    from railwear.study.rail_study import RAIL_CHECKPOINT_NAME

    out = tmp_path / "killed"
    _interrupt_rail_after(monkeypatch, 6)
    with pytest.raises(KeyboardInterrupt):
        run_study(FAST, outdir=out, progress=False, device="cpu")
    monkeypatch.undo()
    ck = out / RAIL_CHECKPOINT_NAME
    assert ck.exists() and journal_path(ck).exists() and not (out / RAIL_RESULT_NAME).exists()
    part = read_results(ck)                      # the journal applied: two steps, in axle passages
    ref = read_rail_results(rail_only.path)
    n = part["steps"]["h"].size                  # (the last step's state is recorded when the run goes on)
    assert 2 <= n < ref.passages.size - 1 and part["distance"].size in (n, n + 1)
    np.testing.assert_array_equal(part["steps"]["distance"], ref.passages[1:n + 1])
    np.testing.assert_array_equal(part["distance"], ref.passages[:part["distance"].size])
    # a fresh start refuses the checkpoint; a changed config may not resume it
    with pytest.raises(CheckpointError, match="checkpoint of this rail study.*--resume"):
        run_study(FAST, outdir=out, progress=False, device="cpu")
    other = {**FAST, "rail": {**FAST["rail"], "mgt": 0.3}}
    with pytest.raises(CheckpointError, match="different study config"):
        run_study(other, outdir=out, resume=True, progress=False, device="cpu")
    res = run_study(FAST, outdir=out, resume=True, progress=False, device="cpu")
    a, b = _datasets(rail_only.path), _datasets(res.path)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape and a[k].tobytes() == b[k].tobytes(), f"{k} differs"
    assert not ck.exists() and not journal_path(ck).exists()
    with pytest.raises(CheckpointError, match="nothing to resume"):
        run_study(FAST, outdir=tmp_path / "empty", resume=True, progress=False, device="cpu")


def test_rail_figures_are_drawn(rail_only, tmp_path):
    from railwear.cli.plot import draw_study

    made = draw_study(rail_only.path, tmp_path)
    assert sorted(p.name for p in made) == ["rail_measures.png", "rail_profiles.png", "rail_wear_map.png"]
    assert all(p.stat().st_size > 1000 for p in made)


#: the wheel study, then the rail under two of its wheels
BOTH = {**FAST, "study": {"distance": 20.0, "wear": "both"}, "rail": {**FAST["rail"], "population": 2}}


@pytest.fixture(scope="module")
def both_run(tmp_path_factory):
    return run_study(BOTH, outdir=tmp_path_factory.mktemp("both"), progress=False, device="cpu")


def test_both_wears_the_rail_under_the_worn_wheels(both_run):
    res = both_run
    assert res.path.name == "study.h5" and res.rail_path == res.outdir / RAIL_RESULT_NAME
    rr = res.read_rail()
    wr = res.read()
    assert len(rr.wheels) == 2 and rr.wheels[0].startswith("wheel worn over 0 km")
    assert rr.wheels[-1] == f"wheel worn over {wr.distance[-1] / 1e3:.0f} km"
    assert np.max(rr.w[-1]) > 0


@pytest.mark.long  # about 15 s: a wheel study and a rail study, interrupted and resumed
def test_both_resumes_the_rail_part_from_its_checkpoint(both_run, tmp_path, monkeypatch):
    """``wear = "both"`` interrupted inside its rail part: the wheel study is finished (its checkpoint
    at the end), the rail study's checkpoint holds its accepted steps; the resumed run continues
    the rail part from there (fewer rail evaluations than a whole rail study) and ends with the
    same rail.h5 and study.h5 datasets as the uninterrupted run, bit for bit (CPU)."""
    from railwear.evolution import RailWearOperator
    from railwear.study import CHECKPOINT_NAME, read_results
    from railwear.study.rail_study import RAIL_CHECKPOINT_NAME

    out = tmp_path / "killed"
    _interrupt_rail_after(monkeypatch, 6)
    with pytest.raises(KeyboardInterrupt):
        run_study(BOTH, outdir=out, progress=False, device="cpu")
    monkeypatch.undo()
    assert (out / CHECKPOINT_NAME).exists() and (out / RAIL_CHECKPOINT_NAME).exists()
    done = read_results(out / RAIL_CHECKPOINT_NAME)["steps"]["h"].size
    assert done >= 2
    real, calls = RailWearOperator.evaluate, []
    monkeypatch.setattr(RailWearOperator, "evaluate", lambda self, n, w: calls.append(n) or real(self, n, w))
    res = run_study(BOTH, outdir=out, resume=True, progress=False, device="cpu")
    assert min(calls) > 0.0                       # continued from the checkpoint, not from the new rail
    for a, b in ((both_run.rail_path, res.rail_path), (both_run.path, res.path)):
        da, db = _datasets(a), _datasets(b)
        assert da.keys() == db.keys()
        for k in da:
            assert da[k].shape == db[k].shape and da[k].tobytes() == db[k].tobytes(), f"{b.name}: {k} differs"
    assert not (out / RAIL_CHECKPOINT_NAME).exists() and not (out / CHECKPOINT_NAME).exists()


def test_population_of_a_wheel_study(tmp_path):
    wheel_cfg = {**FAST, "study": {"distance": 20.0}}
    res = run_study(wheel_cfg, outdir=tmp_path / "wheel", progress=False, device="cpu")
    cfg = load_config({**FAST, "rail": {**FAST["rail"], "wheels": str(res.path), "population": 3}})
    wheel, _ = _profiles(cfg)
    wheels, labels = rail_population(cfg, wheel)
    r = res.read()
    k = min(3, r.distance.size)
    assert len(wheels) == len(labels) == k
    # the first wheel is the new one (no wear recorded at 0 km), the last the study's final worn wheel:
    # its points moved by the recorded wear
    assert r.distance[0] == 0.0 and np.all(r.w[0] == 0)
    assert np.allclose(wheels[0].y, wheel.y, atol=1e-12) and np.allclose(wheels[0].z, wheel.z, atol=1e-12)
    assert np.max(np.hypot(wheels[-1].y - wheel.y, wheels[-1].z - wheel.z)) == pytest.approx(np.max(r.w[-1]),
                                                                                            rel=1e-6)


@pytest.mark.parametrize("rail, match", [
    ({"wheels": "/nonexistent/study.h5"}, "rail.wheels"),
    ({"resample": 0.001}, "rail.resample"),
    ({"mgt": -1.0}, "rail.mgt"),
    ({"population": 0}, "rail.population"),
])
def test_rail_config_errors_name_the_key(rail, match):
    with pytest.raises(ConfigError, match=match):
        load_config({"study": {"wear": "rail"}, "rail": rail})


def test_study_wear_choices():
    with pytest.raises(ConfigError, match="study.wear"):
        load_config({"study": {"wear": "axle"}})
    assert load_config(None)["study"]["wear"] == "wheel"


def test_rail_collective_is_the_traffic_of_one_site():
    # cases on different curves are not one rail: refused, naming [[case]]
    with pytest.raises(ConfigError, match="case: .*one rail site"):
        load_config({"study": {"wear": "rail"}, "case": [{"weight": 1.0}, {"weight": 1.0, "radius": 500.0}]})
    load_config({"study": {"wear": "both"}, "case": [{"weight": 1.0, "radius": 800.0, "superelevation": 50.0},
                                                     {"weight": 2.0, "radius": 800.0, "superelevation": 50.0,
                                                      "speed": 144.0}]})


def test_rail_collective_rate_is_the_weighted_sum_of_its_cases():
    """Two running conditions of one tangent site (other speed and friction), 30 % and 70 % of the
    passages: the rail's wear
    per passage is 0.3 x the first's + 0.7 x the second's (each from a one-case operator)."""
    from railwear.evolution import LoadCase, RailWearOperator
    from railwear.study.build import _profiles, _vehicle, build_law, chain_options
    from railwear.study.config import averaging_of

    cfg = load_config(FAST)
    wheel, rail = _profiles(cfg)
    rail = rail.resampled(1.0e-3)
    setup, gkw, mkw = chain_options(cfg)
    kw = dict(geometry_kw=gkw, model_kw=mkw, power_kw={"averaging": averaging_of(cfg.values)}, device="cpu")
    cases = [LoadCase(weight=3.0, V=40.0), LoadCase(weight=7.0, V=60.0, mu=0.25)]
    rates = []
    for cs in ([cases[0]], [cases[1]], cases):
        op = RailWearOperator(rail, [wheel], setup, _vehicle(cfg), 50.0, build_law(cfg), cases=cs, **kw)
        rates.append(op.evaluate(0.0, np.zeros_like(op.s)).rate)
    a, b, both = rates
    assert np.max(a) > 0 and np.max(b) > 0 and np.max(np.abs(a - b)) > 1e-2 * np.max(a)   # the cases differ
    np.testing.assert_allclose(both, 0.3 * a + 0.7 * b, rtol=1e-12, atol=1e-12 * np.max(both))
    with pytest.raises(Exception, match="one rail site"):
        RailWearOperator(rail, [wheel], setup, _vehicle(cfg), 50.0, build_law(cfg),
                         cases=[cases[0], LoadCase(V=40.0, curve=__import__("railwear").wheelset.Curve(500.0))], **kw)


def test_rail_study_of_a_site_traffic_runs(tmp_path):
    cfg = {**FAST, "rail": {**FAST["rail"], "mgt": 0.1},
           "case": [{"weight": 1.0, "speed": 144.0}, {"weight": 1.0, "speed": 216.0, "mu": 0.25}]}
    res = run_study(cfg, outdir=tmp_path, progress=False, device="cpu")
    r = read_rail_results(res.path)
    assert r.mgt[-1] == pytest.approx(0.1, rel=1e-12) and np.max(r.w[-1]) > 0


def test_rail_study_refuses_the_bogie():
    # the rail operator runs the single wheelset: a bogie config would be ignored, so it is refused
    with pytest.raises(ConfigError, match="vehicle.model"):
        load_config({"study": {"wear": "both"}, "vehicle": {"model": "bogie"}})

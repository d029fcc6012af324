"""The rail wear study of a config (study.wear = "rail" / "both", railwear.study.rail_study).

The physics of the rail's wear (passage energy, mass balance, measures) is tested in
test_rail_wear.py; here: the config keys, the result file and its coordinates, the wheel
population of a wheel study, the folder rules and the figures.
"""

import numpy as np
import pytest
from conftest import run_under_file_limit

from railwear.errors import CheckpointError, ConfigError
from railwear.study import RAIL_RESULT_NAME, load_config, rail_population, read_rail_results, run_study
from railwear.study.build import _profiles

#: a reduced chain (coarse grids and profile grids, a fixed 0.3 s window): about a second per evaluation
FAST = dict(integrator={"rtol": 0.1, "atol": 0.02}, study={"distance": 20.0, "wear": "rail"}, wheel={"resample": 1.0}, rail={"mgt": 0.2, "resample": 1.0},
            geometry={"n_y": 31, "n_yaw": 3, "grid": 0.2},
            dynamics={"averaging": "fixed", "t_transient": 0.3, "t_chunk": 0.15, "t_max": 0.3},
            contact={"nx": 8, "ny": 8}, output={"figures": False, "stage_figures": False})


#: the rail operator's evaluations in the run of ``rail_only`` (counted where the integrator calls it)
RAIL_ONLY_CALLS = []


@pytest.fixture(scope="module")
def rail_only(tmp_path_factory):
    from railwear.evolution import RailWearOperator

    out = tmp_path_factory.mktemp("rail")
    real = RailWearOperator.evaluate

    def evaluate(self, passages, w):
        RAIL_ONLY_CALLS.append(float(passages))
        return real(self, passages, w)

    with pytest.MonkeyPatch.context() as m:
        m.setattr(RailWearOperator, "evaluate", evaluate)
        return run_study(FAST, outdir=out, progress=False, device="cpu")


def test_rail_study_reports_its_steps_and_evaluations(rail_only, capsys):
    """A rail study alone reports the rail integrator's counters (rail.h5 keeps them): its operator
    evaluations as counted at the operator, its accepted steps as recorded states, and so does
    ``railwear run`` for the study found finished (nothing run again)."""
    from railwear.cli import main

    res, r = rail_only, read_rail_results(rail_only.path)
    assert res.n_evals == r.n_evals == len(RAIL_ONLY_CALLS) > 0
    assert res.n_steps == r.n_steps == r.passages.size - 1 > 0    # every accepted step's state is recorded
    assert res.n_rejected == r.n_rejected >= 0
    # rk12 (not FSAL): one evaluation at every accepted state but the last (the run ends there), one
    # stage at the end of every trial step, accepted or rejected
    assert res.n_evals == res.n_steps + (res.n_steps + res.n_rejected)
    cfg_path = res.outdir.parent / f"{res.outdir.name}.toml"
    cfg_path.write_text(load_config(FAST).to_toml())
    n_calls = len(RAIL_ONLY_CALLS)
    assert main(["run", str(cfg_path), "--out", str(res.outdir), "--resume", "--no-progress"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("railwear run: rail"))
    assert (f"{res.n_steps} steps, {res.n_evals} operator evaluations, {res.n_rejected} rejected" in line
            and len(RAIL_ONLY_CALLS) == n_calls)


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
    assert (again.n_steps, again.n_evals) == (rail_only.n_steps, rail_only.n_evals)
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
    # the counters of the whole study, the steps before the interruption included
    assert (res.n_steps, res.n_evals, res.n_rejected) == (rail_only.n_steps, rail_only.n_evals, rail_only.n_rejected)
    a, b = _datasets(rail_only.path), _datasets(res.path)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape and a[k].tobytes() == b[k].tobytes(), f"{k} differs"
    assert not ck.exists() and not journal_path(ck).exists()
    with pytest.raises(CheckpointError, match="nothing to resume"):
        run_study(FAST, outdir=tmp_path / "empty", resume=True, progress=False, device="cpu")


def test_a_step_size_collapse_in_the_rail_study_leaves_its_checkpoint(rail_only, tmp_path, monkeypatch):
    """The rail integrator's step collapses at the third step: the study commits the last accepted
    state to its checkpoint first and raises the StepSizeError again with the checkpoint's path, the
    integrator's error its cause; the checkpoint holds the two accepted steps of the run."""
    from railwear.errors import StepSizeError
    from railwear.study import rail_study, read_results
    from railwear.study.rail_study import RAIL_CHECKPOINT_NAME

    make = rail_study.rail_integrator

    def collapsing(cfg, n_total):
        integ, count = make(cfg, n_total), [0]
        real = integ.step

        def step(op, state, end):
            if count[0] == 2:
                raise StepSizeError("step size collapsed (raised by the test)")
            count[0] += 1
            return real(op, state, end)

        integ.step = step
        return integ

    monkeypatch.setattr(rail_study, "rail_integrator", collapsing)
    out = tmp_path / "collapsed"
    with pytest.raises(StepSizeError, match="checkpoint of the last accepted state: .*" + RAIL_CHECKPOINT_NAME) as e:
        run_study(FAST, outdir=out, progress=False, device="cpu")
    assert "raised by the test" in str(e.value.__cause__)
    part = read_results(out / RAIL_CHECKPOINT_NAME)
    ref = read_rail_results(rail_only.path)
    np.testing.assert_array_equal(part["steps"]["distance"], ref.passages[1:3])
    np.testing.assert_array_equal(part["distance"], ref.passages[:3])
    assert not (out / RAIL_RESULT_NAME).exists()


def test_a_full_disk_in_the_rail_study_says_its_checkpoint_is_valid(rail_only, tmp_path, monkeypatch):
    """The disk fills during the rail study (the journal's third append fails with ENOSPC, half
    written), then while its result file is written, then in its final stage (the figures):
    each time a CheckpointError saying what is left (the checkpoint valid, at which traffic; the
    result complete) and how to go on, as the wheel study's (test_study_folder.py); resumed, the
    rail.h5 datasets are the uninterrupted run's, bit for bit."""
    import errno
    import os

    import railwear.study.rail_study as rs
    from test_study_folder import _enospc_after

    ref = read_rail_results(rail_only.path)
    out = tmp_path / "full"
    with monkeypatch.context() as m:
        _enospc_after(m, 2)     # the base (the first step) and two records (steps 2, 3) are written
        with pytest.raises(CheckpointError, match="rail study's checkpoint .* disk is full") as exc:
            run_study(FAST, outdir=out, progress=False, device="cpu")
    msg = str(exc.value)
    at = f"at {ref.passages[3]:.6g} of {ref.passages[-1]:.6g} axle passages ({ref.mgt[3]:.6g} Mt)"
    assert f"rail_checkpoint.h5 is valid, {at}" in msg, msg
    assert "resume with --resume (resume=True) after freeing space" in msg

    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with monkeypatch.context() as m:
        m.setattr(rs, "_write", full)
        with pytest.raises(CheckpointError, match=r"rail study's result file .* disk is full.*valid, at "
                                                  f"{ref.passages[-1]:.6g} of .*--resume"):
            run_study(FAST, outdir=out, resume=True, progress=False, device="cpu")
    with pytest.raises(CheckpointError, match=r"final stage.*disk is full.*rail\.h5 is complete.*--resume"):
        run_study(FAST, outdir=out, resume=True, progress=False, device="cpu", finalize=full)
    res = run_study(FAST, outdir=out, resume=True, progress=False, device="cpu", finalize=lambda r: None)
    a, b = _datasets(rail_only.path), _datasets(res.path)
    assert a.keys() == b.keys() and all(a[k].tobytes() == b[k].tobytes() for k in a)
    assert (res.n_steps, res.n_evals) == (rail_only.n_steps, rail_only.n_evals)
    assert not (out / rs.RAIL_CHECKPOINT_NAME).exists()


@pytest.mark.skipif(not hasattr(__import__("signal"), "SIGXFSZ"), reason="no file-size limits (RLIMIT_FSIZE) here")
def test_a_file_size_limit_in_the_rail_study_says_its_checkpoint_is_valid(rail_only, tmp_path):
    """``railwear run`` of the rail study under ``ulimit -f`` (RLIMIT_FSIZE, 48 KiB: the checkpoint's
    base (about 41 KB) and rail.h5 (23 KB) fit, its journal (12 KB a record) outgrows it at the
    fourth record): EFBIG from a real write, exit 1 with a railwear error saying the checkpoint
    is valid; resumed without the limit, the datasets are the uninterrupted run's. The Warp
    kernels are compiled already (the fixture's run in this process, the same cache)."""
    cfg_path = tmp_path / "rail.toml"
    cfg_path.write_text(load_config(FAST).to_toml())
    out = tmp_path / "limited"
    p = run_under_file_limit(cfg_path, out, 48 * 1024)
    assert p.returncode == 1, p.stderr[-3000:]
    assert "Traceback" not in p.stderr and "file-size limit" in p.stderr, p.stderr[-3000:]
    ref = read_rail_results(rail_only.path)
    assert (f"rail_checkpoint.h5 is valid, at {ref.passages[4]:.6g} of" in p.stderr
            and "--resume" in p.stderr), p.stderr[-3000:]
    res = run_study(FAST, outdir=out, resume=True, progress=False, device="cpu")
    a, b = _datasets(rail_only.path), _datasets(res.path)
    assert a.keys() == b.keys() and all(a[k].tobytes() == b[k].tobytes() for k in a)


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

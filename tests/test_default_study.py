"""The default study's wear operator: converged time means at a speed with one attractor.

The default study (S1002 / UIC60 1:40, True's wheelset, energy law) takes the
time-mean wear power to convergence (``dynamics.averaging = "converge"``) at a
speed above the band where tread hunting and flange hunting coexist; every
evaluation records its convergence, and the operator checks at the start and
at the end of a study that the mean does not depend on the initial state
(``checks/uniqueness`` in ``study.h5``). The study runner records every
evaluation (``evaluations/*``), runs each check once, and keeps warnings in the
result's messages (tested on the synthetic operator with the wheelset
operator's record, below). The survey behind the choice of speed
is ``benchmarks/attractors.py``: on the new S1002 at 150-180 m/s all seven
initial states it tries (0.5-8 mm, with yaw, with a lateral velocity) reach
the same flange-hunting limit cycle (amplitude 6.5-6.6 mm), their converged
means within 1.0-1.6 % (relative L2) of their average; at 140 m/s the new
profile tread-hunts (4.1 mm) and worn profiles of a study at that speed run
centred from most states but flange-hunt from others (means 15-40 W/m against
3,800-4,400 W/m).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from railwear.errors import RailwearWarning
from railwear.evolution import SyntheticOperator
from railwear.study import EVALUATION_FIELDS, build_operator, load_config, read_results, run_study

#: the reduced tables of these tests (the default: 81 lateral shifts, 0.1 mm geometry grid, 0.5 mm wear grid)
REDUCED = {"wheel": {"resample": 1.0}, "geometry": {"n_y": 41, "grid": 0.2}, "contact": {"nx": 8, "ny": 8}}


def _reduced(**dynamics):
    cfg = load_config(None)
    return cfg.replace(dynamics={**cfg["dynamics"], **dynamics}, **REDUCED)


def test_default_config_takes_converged_means_at_a_speed_above_the_coexistence_band():
    cfg = load_config(None)
    assert cfg["dynamics"]["averaging"] == "converge"
    # above the band (about 110-145 m/s) where tread and flange hunting coexist, below the
    # config's speed bound
    assert 150.0 <= cfg.si("study", "speed") <= 180.0
    # a transient of many hunting periods (0.053 s at 170 m/s); the survey's amplitudes settle
    # within 0.55 s from every initial state
    assert cfg.si("dynamics", "t_transient") >= 1.0
    assert cfg["dynamics"]["tol"] <= 0.05


def test_two_initial_states_give_one_mean_on_the_new_profile():
    """From 0.5 mm and from 8 mm (the two ends of the survey's lateral offsets) the wheelset
    on the new S1002 reaches the same limit cycle at the default speed: the two converged
    means lie within the uniqueness tolerance (0.1, relative L2) of each other. Two means of
    one attractor differ by about their convergence tolerance (the survey: 1.6 % at tol 0.02);
    two attractors at 140-180 m/s differ by a factor of 10-100, so the test can fail."""
    from railwear.geometry import WheelRailGeometry
    from railwear.wear import mean_wear_power
    from railwear.wheelset import WheelsetModel

    cfg = _reduced(tol=0.05, t_chunk=0.25)
    op = build_operator(cfg, device="cpu")
    geo = WheelRailGeometry(op.wheel, op.rail, op.setup, device="cpu", **op.geometry_kw)
    model = WheelsetModel(geo, op.params, contact_law=op.contact_law, **op.model_kw)
    kw = dict(op.power_kw)
    a = mean_wear_power(model, op.V, initial_state=(0.5e-3, 0.0, 0.0, 0.0), **kw)
    b = mean_wear_power(model, op.V, initial_state=(8e-3, 0.0, 0.0, 0.0), **kw)
    assert a.converged and b.converged
    d = np.linalg.norm(a.power - b.power) / np.linalg.norm(a.power)
    assert d < op.uniqueness_tol, f"relative L2 distance {d:.3f}"
    assert a.info["motion"] == b.info["motion"] == "periodic"
    assert a.info["amplitude"] == pytest.approx(b.info["amplitude"], rel=0.02)
    assert a.info["flange_fraction"] > 0.05 and b.info["flange_fraction"] > 0.05  # flange hunting


def test_reduced_default_study_records_convergence_and_the_uniqueness_check(tmp_path):
    """A reduced default study (one Heun step of 20 km, coarse tables, a looser mean-power
    tolerance), killed at its last evaluation (the final state, after the step's checkpoint)
    and resumed: study.h5 records converged = 1 and the convergence entries for every
    recorded state, one row per operator evaluation (``evaluations/*``: the two Heun stages
    and the final state, each converged; the rows before the kill come back from the
    checkpoint equal to the operator's log of them), and the uniqueness check at the start
    and at the end -- run once each, on the states' evaluations, not on the Heun stage at the
    final distance -- is in study.h5 (checks/uniqueness) and passes."""
    import h5py

    cfg = _reduced(tol=0.05, t_chunk=0.25).replace(
        study={"distance": 20.0}, integrator={"method": "heun", "step": 20.0, "max_depth_per_step": 1.0})
    D = cfg.si("study", "distance")
    op = build_operator(cfg, device="cpu")
    assert op.uniqueness_at == (0.0, D)  # build_operator asks for the check at the start and the end
    op.uniqueness_states = np.array([[8e-3, 0.0, 0.0, 0.0]])  # one other state keeps the test short
    checked = []
    check = op.uniqueness_check
    op.uniqueness_check = lambda model, wp, where="": (checked.append(where), check(model, wp, where=where))[1]
    power = op.power

    def killed_at_the_final_state(d, w):
        if len(op.evaluation_log) == 2:
            raise KeyboardInterrupt("killed at the final state's evaluation")
        return power(d, w)

    with warnings.catch_warnings():
        warnings.simplefilter("error", RailwearWarning)  # a failed check would warn
        op.power = killed_at_the_final_state
        with pytest.raises(KeyboardInterrupt):
            run_study(cfg, outdir=tmp_path, progress=False, operator=op)
        op.power = power
        res = run_study(cfg, outdir=tmp_path, resume=True, progress=False, operator=op)
    assert checked == ["d = 0 km", "d = 20 km"]
    r = read_results(res.path)
    info = r["info"]
    assert r["distance"].tolist() == [0.0, D]
    assert np.all(info["converged"] == 1.0)
    assert np.all(info["n_chunks"] >= 4) and np.all(info["rel_change"] < 0.05)
    assert np.all(info["t_total"] >= 1.0) and np.all(info["flange_fraction"] > 0.05)
    log = op.evaluation_log
    assert len(log) == 3 == r["n_evals"][-1]  # two Heun stages and the final state
    assert all(e["converged"] == 1.0 and e["rel_change"] < 0.05 for e in log)
    ev = r["evaluations"]
    assert ev["distance"].tolist() == [0.0, D, D] and ev["role"].tolist() == [0, 1, 0]
    assert set(log[0]) <= set(EVALUATION_FIELDS)  # every entry of the operator's log has its column
    for k in set(log[0]) - {"distance"}:
        assert ev[k].tolist() == [e[k] for e in log], k
    # the states' line powers: their recorded power integrated over s; flange hunting at
    # 170 m/s dissipates some kW/m (the survey: 3,800-4,400 W/m)
    line = np.sum(0.5 * (r["power"][:, 1:] + r["power"][:, :-1]) * np.diff(r["s"]), axis=1)
    np.testing.assert_allclose(ev["line_power"][[0, 2]], line, rtol=1e-12)
    assert np.all((ev["line_power"] > 1e3) & (ev["line_power"] < 1e4))
    assert not res.parted_means() and not [m for m in r["messages"] if "RailwearWarning" in m]
    with h5py.File(res.path, "r") as f:
        g = f["checks/uniqueness"]
        assert g["distance"][()].tolist() == [0.0, D]
        assert g["ok"][()].tolist() == [1.0, 1.0]
        assert g["initial_state"].shape == (2, 2, 4) and g["line_power"].shape == (2, 2)
        assert np.all(g["spread"][()] < g["tol"][()])
        assert g["line_power"].attrs["units"] == "W/m"
        assert f["history/info/rel_change"].attrs["units"] == "1"
        assert f["evaluations/t_total"].attrs["units"] == "s"


def test_the_uniqueness_check_warns_when_the_means_part(monkeypatch):
    """Two attractors (means a factor 100 apart, as tread hunting and centred running on a
    worn profile at 150-180 m/s) give a RailwearWarning and ok = 0 in the record."""
    from railwear.evolution import WearOperator
    from railwear.evolution import wear_operator as ops
    from railwear.geometry import TrackSetup
    from railwear.profiles import s1002, uic60
    from railwear.wear import EnergyLaw, WearPower
    from railwear.wheelset import WheelsetParams

    wheel = s1002().resampled(1e-3)
    s = np.asarray(wheel.s)

    def one(q):
        big = q[0] > 5e-3
        P = np.exp(-((s - 0.05) / 0.01) ** 2) * (100.0 if big else 1.0)
        return P, {"motion_code": 1.0, "amplitude": 6.5e-3 if big else 1e-3, "flange_fraction": 0.2 if big else 0.0,
                   "converged": 1.0}

    def fake_mean(model, V, *, initial_state=None, ensemble=None, **kw):
        """One run, or an ensemble of runs from the rows of ``initial_state`` (its members' means)."""
        states = np.atleast_2d(np.asarray(initial_state, dtype=np.float64))
        runs = [one(q) for q in states]
        members = np.array([P for P, _ in runs])
        info = dict(runs[0][1]) if ensemble is None else {}
        info.update({f"member_{k}": np.array([i[k] for _, i in runs]) for k in runs[0][1]})
        return WearPower(s=s, power=members.mean(axis=0), history=np.zeros(3), converged=True, t_total=2.0,
                         n_samples=10, V=V, info=info, members=members)

    monkeypatch.setattr(ops, "mean_wear_power", fake_mean)
    op = WearOperator(wheel, uic60(), TrackSetup(), WheelsetParams(), 170.0, EnergyLaw(),
                      uniqueness_states=[(0.5e-3, 0, 0, 0), (8e-3, 0, 0, 0)])
    own = fake_mean(None, 170.0, initial_state=(0.5e-3, 0, 0, 0))
    with pytest.warns(RailwearWarning, match="more than one attractor"):
        out = op.uniqueness_check(None, own, where="d = 0 km")
    assert out["uniqueness_ok"] == 0.0 and out["uniqueness_spread"] > 10
    assert out["uniqueness_distance_l2"][1] == pytest.approx(0.0)
    np.testing.assert_allclose(out["uniqueness_amplitude"], [1e-3, 1e-3, 6.5e-3])
    # one attractor: no warning, ok = 1
    op.uniqueness_states = np.array([[0.2e-3, 0, 0, 0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RailwearWarning)
        assert op.uniqueness_check(None, own)["uniqueness_ok"] == 1.0
    # means apart at the same amplitude: unconverged means, not two attractors
    plain = one

    def one(q):  # noqa: F811 (fake_mean reads the name at call time)
        P, i = plain(q)
        return P, {**i, "amplitude": 6.5e-3}

    op.uniqueness_states = np.array([[8e-3, 0, 0, 0]])
    own = fake_mean(None, 170.0, initial_state=(0.5e-3, 0, 0, 0))
    with pytest.warns(RailwearWarning, match="have not converged"):
        assert op.uniqueness_check(None, own)["uniqueness_ok"] == 0.0


def test_the_check_of_an_evaluation_on_other_patches_runs_hertz_fastsim_for_both_rows(monkeypatch):
    """An evaluation on numerical + exact patches: the check's means run on Hertz + FASTSIM
    (CHECK_PATCHES), and the evaluation's own mean runs again on them for row 0, so that a
    systematic difference between the patch chains (here 30 %, far above the tolerance 0.1) is
    not taken for a second attractor; on Hertz + FASTSIM patches, or with uniqueness_kw naming the
    patches, the check runs as before (one run, row 0 the evaluation's own mean)."""
    from railwear.evolution import WearOperator
    from railwear.evolution import wear_operator as ops
    from railwear.geometry import TrackSetup
    from railwear.profiles import s1002, uic60
    from railwear.wear import EnergyLaw, WearPower
    from railwear.wheelset import WheelsetParams

    wheel = s1002().resampled(1e-3)
    s = np.asarray(wheel.s)
    calls = []

    def fake_mean(model, V, *, initial_state=None, ensemble=None, normal=None, tangential=None, **kw):
        calls.append({"normal": normal, "tangential": tangential, "ensemble": ensemble})
        k = 1 if ensemble is None else int(ensemble)
        gain = 1.3 if (normal, tangential) == ("numerical", "exact") else 1.0   # the chains' systematic difference
        members = np.array([np.exp(-((s - 0.05) / 0.01) ** 2) * gain] * k)
        one = {"motion_code": 1.0, "amplitude": 6.5e-3, "flange_fraction": 0.2, "converged": 1.0}
        info = dict(one) if ensemble is None else {}
        info.update({f"member_{key}": np.full(k, v) for key, v in one.items()})
        return WearPower(s=s, power=members.mean(axis=0), history=np.zeros(3), converged=True, t_total=2.0,
                         n_samples=10, V=V, info=info, members=members)

    monkeypatch.setattr(ops, "mean_wear_power", fake_mean)
    states = [(0.5e-3, 0, 0, 0), (8e-3, 0, 0, 0)]
    op = WearOperator(wheel, uic60(), TrackSetup(), WheelsetParams(), 170.0, EnergyLaw(), uniqueness_states=states,
                      power_kw={"normal": "numerical", "tangential": "exact"})
    own = fake_mean(None, 170.0, normal="numerical", tangential="exact")
    calls.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RailwearWarning)
        out = op.uniqueness_check(None, own)
    assert out["uniqueness_ok"] == 1.0 and out["uniqueness_spread"] == pytest.approx(0.0, abs=1e-12)
    assert calls == [{"normal": "hertz", "tangential": "fastsim", "ensemble": 2},
                     {"normal": "hertz", "tangential": "fastsim", "ensemble": None}]
    # the evaluation on Hertz + FASTSIM: one run, compared with its own mean
    op = WearOperator(wheel, uic60(), TrackSetup(), WheelsetParams(), 170.0, EnergyLaw(), uniqueness_states=states)
    plain = fake_mean(None, 170.0)
    calls.clear()
    assert op.uniqueness_check(None, plain)["uniqueness_ok"] == 1.0
    assert calls == [{"normal": None, "tangential": None, "ensemble": 2}]
    # uniqueness_kw naming the patches: the check runs them, row 0 is the evaluation's own mean
    op = WearOperator(wheel, uic60(), TrackSetup(), WheelsetParams(), 170.0, EnergyLaw(), uniqueness_states=states,
                      power_kw={"normal": "numerical", "tangential": "exact"},
                      uniqueness_kw={"tol": 0.05, "tangential": "fastsim"})
    calls.clear()
    with pytest.warns(RailwearWarning, match="depends on the initial state"):
        out = op.uniqueness_check(None, own)
    assert out["uniqueness_spread"] == pytest.approx(0.3 / 1.3) and len(calls) == 1


def test_the_motion_does_not_depend_on_the_patches():
    """What lets the uniqueness check run on the cheapest patches: the patches only post-process
    the sampled contacts, so the members' motion (amplitude, flange contact, motion class) is the
    same, to the bit, on Hertz + FASTSIM and on numerical + exact patches (a short window on the
    default study's model at 170 m/s)."""
    from railwear.wear import mean_wear_power

    cfg = load_config(None)
    op = build_operator(cfg)
    from railwear.geometry import WheelRailGeometry

    geo = WheelRailGeometry(op.wheel, op.rail, op.setup, **op.geometry_kw)
    model = op.vehicle_model(geo)
    kw = dict(averaging="fixed", t_transient=0.3, t_chunk=0.05, t_max=0.05, dt_sample=0.01, nx=8, ny=8,
              initial_state=(3e-3, 0.0, 0.0, 0.0))
    a = mean_wear_power(model, op.V, **kw)
    b = mean_wear_power(model, op.V, normal="numerical", tangential="exact", **kw)
    for k in ("amplitude", "flange_fraction", "motion_code"):
        assert a.info[k] == b.info[k], k
    assert a.n_samples == b.n_samples and not np.array_equal(a.power, b.power)


# ---------------------------------------------------------------- the runner's record, on the synthetic operator

def synth_cfg(distance=10000.0):
    """A study of the synthetic operator (rk12 with a few rejected trial steps; well under a second)."""
    return {
        "study": {"distance": distance, "speed": "40 m/s", "name": "synthetic"},
        "operator": {"kind": "synthetic", "synthetic": {"n": 121}},
        "integrator": {"method": "rk12", "rtol": 0.05, "atol": 0.02, "first_step": 500.0, "max_step": 3000.0},
        "output": {"figures": False},
    }


class _Checked(SyntheticOperator):
    """The synthetic operator with the wheelset operator's per-evaluation record
    (:class:`railwear.evolution.WearOperator`): convergence entries in ``info``, an
    ``evaluation_log`` entry per evaluation, and a uniqueness check at the distances of
    ``uniqueness_at`` whose means part (a RailwearWarning, ``uniqueness_ok`` = 0). Every
    entry is a function of ``(d, w)``, so a resumed run gives the same values."""

    def __init__(self, D, **kw):
        super().__init__(n=121, V=40.0, **kw)
        self.uniqueness_at = (0.0, D)
        self.evaluation_log = []
        self.checked = []

    def power(self, d, w):
        from railwear.errors import RailwearWarning

        P, info = super().power(d, w)
        conv = {"t_total": 1.5 + 1e3 * float(np.max(w)), "converged": 1.0, "n_chunks": float(4 + int(d) % 3),
                "rel_change": 0.01, "motion_code": 1.0, "amplitude": 6.5e-3, "flange_fraction": 0.2}
        info.update(conv)
        self.evaluation_log.append({"distance": float(d), **conv})
        if any(abs(d - x) <= 1e-9 * max(1.0, x) for x in self.uniqueness_at):
            self.checked.append(float(d))
            warnings.warn(f"means parted at d = {float(d):g} m", RailwearWarning, stacklevel=2)
            info.update(uniqueness_line_power=np.array([28.0, 280.0]), uniqueness_spread=9.0, uniqueness_ok=0.0,
                        uniqueness_tol=0.1)
        return P, info


def test_every_evaluation_is_recorded_and_each_check_runs_once(tmp_path):
    """``evaluations/*`` holds one row per operator evaluation (rejected trials included),
    with its role and the convergence entries of the operator's log; the uniqueness check
    runs once per distance of ``uniqueness_at``, on the accepted state's evaluation (rk12
    evaluates a stage at the final distance before the final state: not checked), and its
    warning is in the messages; a run killed at any evaluation and resumed gives the same
    result file, byte for byte (the rows before the kill come from the checkpoint)."""
    import h5py

    from railwear.study import parted_means

    cfg = synth_cfg()
    D = 1e7
    op = _Checked(D)
    with pytest.warns(RailwearWarning, match="means parted"):
        ref = run_study(cfg, outdir=tmp_path / "ref", progress=False, operator=op)
    assert op.checked == [0.0, D]
    r = read_results(ref.path)
    ev, n = r["evaluations"], ref.n_evals
    assert sorted(ev) == sorted(EVALUATION_FIELDS) and all(v.shape == (n,) for v in ev.values())
    assert n == r["n_evals"][-1] == len(op.evaluation_log)
    role = ev["role"]
    assert (role == 0).sum() == r["distance"].size  # the states' evaluations
    assert (role == 1).sum() == r["steps"]["h"].size  # rk12: one stage per accepted step
    assert (role == 2).sum() == r["steps"]["rejected"].sum() == ref.n_rejected > 0  # one per rejected trial
    np.testing.assert_array_equal(ev["distance"][role == 0], r["distance"])
    np.testing.assert_array_equal(ev["distance"], [e["distance"] for e in op.evaluation_log])
    for k in ("t_total", "n_chunks", "converged"):
        np.testing.assert_array_equal(ev[k], [e[k] for e in op.evaluation_log])
        np.testing.assert_array_equal(ev[k][role == 0], r["info"][k])
    # the line power of the states' evaluations is their recorded power density integrated over s
    ds = np.diff(r["s"])
    line = np.sum(0.5 * (r["power"][:, 1:] + r["power"][:, :-1]) * ds, axis=1)
    np.testing.assert_allclose(ev["line_power"][role == 0], line, rtol=1e-12)
    with h5py.File(ref.path, "r") as f:
        assert f["evaluations/line_power"].attrs["units"] == "W/m" and f["evaluations/role"].attrs["description"]
    assert r["checks"]["uniqueness"]["distance"].tolist() == [0.0, D]
    assert [m for m in r["messages"] if "parted" in m] == [
        "d=0 m: RailwearWarning: means parted at d = 0 m", "d=1e+07 m: RailwearWarning: means parted at d = 1e+07 m"]
    parted = parted_means(r)
    assert len(parted) == 2 and all("more than one attractor" in m for m in parted)
    assert "d = 10000 km" in parted[1] and ref.parted_means() == parted
    # killed mid-run, and at the final state's evaluation (after the last step's checkpoint)
    for fail_after in (7, n - 1):
        out = tmp_path / f"k{fail_after}"
        with pytest.raises(KeyboardInterrupt), warnings.catch_warnings():
            warnings.simplefilter("ignore", RailwearWarning)
            run_study(cfg, outdir=out, progress=False, operator=_Checked(D, fail_after=fail_after))
        op = _Checked(D)
        with pytest.warns(RailwearWarning, match="means parted"):
            res = run_study(cfg, outdir=out, resume=True, progress=False, operator=op)
        assert op.checked == [D]
        assert res.path.read_bytes() == ref.path.read_bytes()


def test_averaging_warnings_are_recorded_in_the_result(tmp_path):
    """Legal but untrustworthy averaging settings (a window shorter than a hunting period, no
    transient) are warned about by load_config and kept in the result's messages."""
    from railwear.study import AveragingWarning
    from railwear.study.settings import AveragingWarning as settings_warning

    assert AveragingWarning is settings_warning
    raw = synth_cfg(distance=3000.0)
    raw["operator"] = {"kind": "wheelset"}
    raw["dynamics"] = {"t_max": 0.05, "t_transient": 0.0, "t_chunk": 0.05}
    with pytest.warns(AveragingWarning):
        cfg = load_config(raw)
    res = run_study(cfg, outdir=tmp_path, progress=False, operator=SyntheticOperator(n=121, V=40.0))
    msgs = read_results(res.path)["messages"]
    assert [m.split(" = ")[0] for m in msgs] == ["config: AveragingWarning: dynamics.t_max",
                                                 "config: AveragingWarning: dynamics.t_transient"]


def test_cli_run_prints_the_parted_means(tmp_path, monkeypatch, capsys):
    """Where study.h5 says the means of a uniqueness check parted, ``railwear run`` says so."""
    import railwear.study.runner as runner
    from railwear.cli import main

    cfg = synth_cfg(distance=3000.0)
    p = tmp_path / "s.toml"
    p.write_text(load_config(cfg).to_toml())
    monkeypatch.setattr(runner, "build_operator", lambda cfg, device=None: _Checked(3e6))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RailwearWarning)
        assert main(["run", str(p), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert err.count("railwear run: warning: at d = ") == 2 and "more than one attractor" in err


class _FailingAt(SyntheticOperator):
    """The synthetic operator, raising ConvergenceError at its evaluation number ``k`` (1-based)
    only, as the wheelset operator raises on a trial profile where the mean does not converge."""

    def __init__(self, k):
        super().__init__(n=121, V=40.0)
        self.k, self.count, self.failed = int(k), 0, 0

    def evaluate(self, d, w):
        from railwear.errors import ConvergenceError

        self.count += 1
        if self.count == self.k:
            self.failed += 1
            raise ConvergenceError(f"simulated: no converged mean at d = {float(d):g} m")
        return super().evaluate(d, w)


@pytest.mark.parametrize("method", ["rk12", "rk23"])
def test_a_failed_trial_evaluation_is_retried_and_recorded(tmp_path, method):
    """An operator failure at a trial stage (the evaluation that was the second accepted stage of
    the unperturbed run) is a rejected trial: the study goes on with a shorter step and ends
    within its tolerance of the unperturbed one; the message is recorded; every recorded
    evaluation keeps a known role (the trials after the failure told apart as before)."""
    cfg = synth_cfg()
    cfg["integrator"]["method"] = method
    ref = run_study(cfg, outdir=tmp_path / "ref", progress=False, operator=SyntheticOperator(n=121, V=40.0))
    rr = read_results(ref.path)
    k = int(np.flatnonzero(rr["evaluations"]["role"] == 1)[1]) + 1
    op = _FailingAt(k)
    res = run_study(cfg, outdir=tmp_path / "f", progress=False, operator=op)
    r = read_results(res.path)
    role = r["evaluations"]["role"]
    assert op.failed == 1 and role.size == op.count - 1          # the failed evaluation has no row
    assert set(np.unique(role)) <= {0, 1, 2}                     # no "unknown" role
    assert (role == 0).sum() == r["distance"].size
    per_step = 1 if method == "rk12" else 2                      # stages that are not states
    assert (role == 1).sum() == per_step * r["steps"]["h"].size
    assert r["steps"]["rejected"].sum() >= 1                  # the failed trial counts as rejected
    assert any("trial evaluation failed" in m and "simulated: no converged mean" in m for m in r["messages"])
    # both runs meet rtol 0.05 / atol 0.02 mm: their final profiles agree to the sum of the two
    assert np.max(np.abs(r["w"][-1] - rr["w"][-1])) <= 2 * (0.02e-3 + 0.05 * np.max(rr["w"][-1]))

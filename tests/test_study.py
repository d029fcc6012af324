"""Study runner, config validation, result files, checkpoints and resume, CLI and figures."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from railwear.errors import CheckpointError, ConfigError, RailwearWarning
from railwear.evolution import SyntheticOperator
from railwear.study import CHECKPOINT_NAME, RESULT_NAME, default_config, load_config, read_results, run_study

ROOT = pathlib.Path(__file__).resolve().parents[1]


def synth_cfg(method="rk12", distance=10000.0, **integ):
    it = {"method": method, "rtol": 0.05, "atol": 0.02, "first_step": 500.0, "max_step": 3000.0}
    it.update(integ)
    return {
        "study": {"distance": distance, "speed": "40 m/s", "name": "synthetic"},
        "operator": {"kind": "synthetic", "synthetic": {"n": 121}},
        "integrator": it,
        "output": {"figures": False},
    }


def _arrays(path):
    r = read_results(path)
    out = {"distance": r["distance"], "w": r["w"], "power": r["power"], "n_evals": r["n_evals"],
           "energy": r["energy"]}
    out.update({f"steps/{k}": v for k, v in r["steps"].items()})
    out.update({f"info/{k}": v for k, v in r["info"].items()})
    out.update({f"evaluations/{k}": v for k, v in r["evaluations"].items()})
    return out


def _assert_identical(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].shape == b[k].shape, k
        assert a[k].tobytes() == b[k].tobytes(), f"{k} differs"


# ---------------------------------------------------------------- config

def test_default_config_file_matches_builtin_defaults():
    f = ROOT / "railwear" / "data" / "default_study.toml"
    assert load_config(f).to_dict() == load_config(None).to_dict()
    assert load_config(default_config()).to_dict() == load_config(None).to_dict()
    # round trip through TOML text
    cfg = load_config(synth_cfg())
    import tomllib

    assert load_config(tomllib.loads(cfg.to_toml())).to_dict() == cfg.to_dict()


@pytest.mark.parametrize("cfg, key", [
    ({"studdy": {}}, "studdy"),
    ({"study": {"distanse": 10.0}}, "study.distanse"),
    ({"study": {"distance": -5.0}}, "study.distance"),
    ({"study": {"distance": 0}}, "study.distance"),
    ({"study": {"distance": "100 kg"}}, "study.distance"),
    ({"study": {"speed": "60 m"}}, "study.speed"),
    ({"study": {"speed": "fast"}}, "study.speed"),
    ({"wheel": {"profile": "no/such/file.prw"}}, "wheel.profile"),
    ({"rail": {"profile": "missing_rail.txt"}}, "rail.profile"),
    ({"integrator": {"method": "rk45"}}, "integrator.method"),
    ({"integrator": {"rtol": "0.1 mm"}}, "integrator.rtol"),
    ({"integrator": {"min_step": 1e4, "max_step": 10.0}}, "integrator.min_step"),
    ({"wear": {"beta": True}}, "wear.beta"),
    ({"wear": {"law": "magic"}}, "wear.law"),
    ({"track": {"rail_inclination": "1:x"}}, "track.rail_inclination"),
    ({"track": {"rail_inclination": "1:0"}}, "track.rail_inclination"),
    ({"track": {"cant": 0.025}}, "track.cant"),
    ({"vehicle": {"r0": 0.46}}, "vehicle.r0"),
    ({"vehicle": {"mass": 1000.0}}, "vehicle.mass"),
    ({"vehicle": {"m": -1.0}}, "vehicle.m"),
    ({"dynamics": {"initial_state": [0.0, 0.0]}}, "dynamics.initial_state"),
    ({"operator": {"synthetic": {"foo": 1.0}}}, "operator.synthetic.foo"),
])
def test_bad_configs_name_the_key(cfg, key):
    with pytest.raises(ConfigError) as ei:
        load_config(cfg)
    assert str(ei.value).startswith(key + ":") or str(ei.value).startswith(key + " "), str(ei.value)


def test_units_are_converted():
    cfg = load_config({"study": {"distance": "2e7 m", "speed": "40 m/s"}, "track": {"rail_inclination": "1:40"},
                       "integrator": {"atol": "20 um"}})
    assert cfg["study"]["distance"] == pytest.approx(2e4)
    assert cfg.si("study", "distance") == pytest.approx(2e7)
    assert cfg.si("study", "speed") == pytest.approx(40.0)
    assert cfg["track"]["rail_inclination"] == pytest.approx(0.025)
    assert cfg.si("integrator", "atol") == pytest.approx(2e-5)


def test_renamed_keys_name_their_successor():
    """``track.cant`` is the rail inclination (cant is the superelevation): the old key
    names the new one; the nominal rolling radius is ``track.r0`` only."""
    with pytest.raises(ConfigError, match="track.rail_inclination"):
        load_config({"track": {"cant": "1:40"}})
    with pytest.raises(ConfigError, match="track.r0"):
        load_config({"vehicle": {"r0": 0.5}})
    with pytest.raises(ConfigError, match="N > 0"):
        load_config({"track": {"rail_inclination": "1:0"}})


def test_default_study_file_agrees_with_the_schema():
    """Every key of railwear/data/default_study.toml holds the schema's default, every
    schema default (but the vehicle's, which keep WheelsetParams') is in the file, and the
    schema's defaults are the stage dataclasses' (or the study's own, STUDY_AVERAGING)."""
    import dataclasses
    import tomllib

    from railwear.geometry import TrackSetup
    from railwear.study import SCHEMA, STUDY_AVERAGING
    from railwear.units import factor
    from railwear.wear import ArchardKTH, Averaging, EnergyLaw

    raw = tomllib.loads((ROOT / "railwear" / "data" / "default_study.toml").read_text())
    assert sorted(raw) == sorted(SCHEMA)
    for sec, keys in raw.items():
        for k, v in keys.items():
            assert k in SCHEMA[sec], f"{sec}.{k}"
            assert v == SCHEMA[sec][k].default, f"{sec}.{k}: {v!r} in the file, {SCHEMA[sec][k].default!r} in the schema"
            assert type(v) is type(SCHEMA[sec][k].default), f"{sec}.{k}"
    for sec, keys in SCHEMA.items():
        for k, spec in keys.items():
            if not spec.given_only and spec.default is not None:  # None: absent (TOML has no None)
                assert k in raw[sec], f"{sec}.{k} is missing from default_study.toml"
    # the schema reads the stage dataclasses (numbers in config units: value * factor is the SI default)
    for sec, owner in (("track", TrackSetup), ("wear", EnergyLaw), ("wear", ArchardKTH), ("contact", Averaging),
                       ("dynamics", Averaging)):
        for f in dataclasses.fields(owner):
            spec = SCHEMA[sec].get(f.name)
            if spec is None or spec.source != f"{owner.__name__}.{f.name}":
                continue
            want = STUDY_AVERAGING.get(f.name, f.default) if owner is Averaging else f.default
            got = spec.default * factor(spec.unit) if spec.kind == "float" and spec.unit else spec.default
            assert got == pytest.approx(want if not isinstance(want, tuple) else list(want), rel=1e-15), f"{sec}.{f.name}"
    assert SCHEMA["track"]["gauge"].source == "TrackSetup.gauge"
    assert SCHEMA["vehicle"]["k_y"].source == "WheelsetParams.k_y" and SCHEMA["vehicle"]["k_y"].given_only
    assert SCHEMA["wear"]["hardness"].unit == "GPa" and SCHEMA["study"]["speed"].unit == "km/h"


def test_bad_config_fails_before_any_computation(tmp_path, monkeypatch):
    import railwear.study.runner as st

    def boom(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("the operator was built before the config was validated")

    monkeypatch.setattr(st, "build_operator", boom)
    with pytest.raises(ConfigError, match="study.distance"):
        run_study({"study": {"distance": -1.0}}, outdir=tmp_path)
    assert not any(tmp_path.iterdir())


def test_config_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[study\ndistance = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    # relative profile paths resolve against the config file's folder
    prof = tmp_path / "wheel.txt"
    prof.write_text("0 0\n1 1\n")
    good = tmp_path / "good.toml"
    good.write_text('[wheel]\nprofile = "wheel.txt"\n')
    assert load_config(good)["wheel"]["profile"] == str(prof.resolve())


# ---------------------------------------------------------------- runs and results

def test_synthetic_study_result_file_is_self_describing(tmp_path):
    res = run_study(synth_cfg(), outdir=tmp_path, progress=False)
    assert res.path == tmp_path / RESULT_NAME and res.path.exists()
    assert not (tmp_path / CHECKPOINT_NAME).exists()
    assert res.distance == pytest.approx(1e7) and res.n_steps > 5
    import h5py

    with h5py.File(res.path, "r") as f:  # readable without railwear
        assert f.attrs["format"] == "railwear-study"
        assert "distance = 10000.0" in f.attrs["config_toml"]
        assert json.loads(f.attrs["config_json"])["integrator"]["method"] == "rk12"
        for name in ("history/w", "history/power", "history/distance", "steps/h", "energy", "reference/s"):
            assert f[name].attrs["units"], name
        assert f["history/w"].shape == (res.n_steps + 1, 121)
        assert bool(f.attrs["complete"])
    r = read_results(res.path)
    assert r["complete"] and r["version"]
    # the recorded wear is the integral of the recorded steps, the energy law holds
    from railwear.evolution import cell_weights

    op = SyntheticOperator(n=121, V=40.0)
    vol = op.circumference * np.dot(cell_weights(r["s"]), r["w"][-1])
    E = op.circumference * np.dot(cell_weights(r["s"]), r["energy"])
    assert vol == pytest.approx(5.3e-9 * E / 7800.0, rel=1e-9)
    assert r["attrs"]["summary_worn_volume_m3"] == pytest.approx(vol, rel=1e-12)


def test_same_config_same_result(tmp_path):
    a = run_study(synth_cfg("rk23"), outdir=tmp_path / "a", progress=False)
    b = run_study(synth_cfg("rk23"), outdir=tmp_path / "b", progress=False)
    _assert_identical(_arrays(a.path), _arrays(b.path))


@pytest.mark.parametrize("method", ["rk23", "rk12", "smoothed"])
def test_resume_after_kill_is_bit_identical(tmp_path, method):
    extra = {"step": 2000.0} if method == "smoothed" else {}
    cfg = synth_cfg(method, **extra)
    ref = run_study(cfg, outdir=tmp_path / "ref", progress=False)
    out = tmp_path / "killed"
    op = SyntheticOperator(n=121, V=40.0, fail_after=7)
    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, outdir=out, progress=False, operator=op)
    assert (out / CHECKPOINT_NAME).exists() and not (out / RESULT_NAME).exists()
    part = read_results(out / CHECKPOINT_NAME)
    assert not part["complete"] and 0 < part["distance"][-1] < 1e7
    res = run_study(cfg, outdir=out, resume=True, progress=False)
    _assert_identical(_arrays(ref.path), _arrays(res.path))
    ev = read_results(res.path)["evaluations"]  # one row per evaluation, those before the kill from the checkpoint
    assert ev["distance"].size == res.n_evals == ref.n_evals
    # resuming a finished study returns it unchanged
    again = run_study(cfg, outdir=out, resume=True, progress=False)
    assert again.path == res.path and again.n_evals == res.n_evals


def test_resume_after_sigkill_is_bit_identical(tmp_path):
    """A real process killed with SIGKILL mid-run, then resumed in this process."""
    cfg = synth_cfg("rk12", distance=20000.0)
    cfg_path = tmp_path / "study.toml"
    cfg_path.write_text(load_config(cfg).to_toml())
    ref = run_study(cfg, outdir=tmp_path / "ref", progress=False)
    out = tmp_path / "killed"
    script = textwrap.dedent(f"""
        import time
        from railwear.evolution import SyntheticOperator
        from railwear.study import run_study

        class Slow(SyntheticOperator):
            def power(self, d, w):
                time.sleep(0.02)
                return super().power(d, w)

        run_study({str(cfg_path)!r}, outdir={str(out)!r}, progress=False, operator=Slow(n=121, V=40.0))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ck = out / CHECKPOINT_NAME
    t0 = time.time()
    try:
        while time.time() - t0 < 60:
            if ck.exists():
                try:
                    if read_results(ck)["steps"]["h"].size >= 5:
                        break
                except CheckpointError:  # pragma: no cover - never half-written (atomic)
                    raise
            if proc.poll() is not None:
                pytest.fail(f"the study process ended early: {proc.stderr.read().decode()[-2000:]}")
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / RESULT_NAME).exists()
    leftovers = [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    for name in leftovers:  # a temp file of an interrupted write may remain; it is never read
        assert name.startswith(("." + CHECKPOINT_NAME + ".", CHECKPOINT_NAME + "."))
    res = run_study(cfg_path, outdir=out, resume=True, progress=False)
    _assert_identical(_arrays(ref.path), _arrays(res.path))


def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    cfg = synth_cfg()
    out = tmp_path / "c"
    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, outdir=out, progress=False, operator=SyntheticOperator(n=121, V=40.0, fail_after=6))
    ck = out / CHECKPOINT_NAME
    good = ck.read_bytes()
    # 1. garbage
    ck.write_bytes(b"not an hdf5 file" * 10)
    with pytest.raises(CheckpointError, match="not a readable"):
        run_study(cfg, outdir=out, resume=True, progress=False)
    # 2. truncated
    ck.write_bytes(good[: len(good) // 2])
    with pytest.raises(CheckpointError):
        run_study(cfg, outdir=out, resume=True, progress=False)
    # 3. a value edited in place: the checksum catches it
    ck.write_bytes(good)
    import h5py

    with h5py.File(ck, "r+") as f:
        f["state/w"][3] += 1e-9
    with pytest.raises(CheckpointError, match="checksum"):
        run_study(cfg, outdir=out, resume=True, progress=False)
    # 4. another study's checkpoint
    ck.write_bytes(good)
    other = synth_cfg(distance=30000.0)
    with pytest.raises(CheckpointError, match="different study config"):
        run_study(other, outdir=out, resume=True, progress=False)
    # the checkpoint was not replaced by any of these attempts
    assert ck.read_bytes() == good
    # 5. nothing to resume
    with pytest.raises(CheckpointError, match="nothing to resume"):
        run_study(cfg, outdir=tmp_path / "empty", resume=True, progress=False)


def test_step_size_collapse_leaves_a_checkpoint(tmp_path):
    from railwear.errors import StepSizeError

    cfg = synth_cfg("rk12", rtol=1e-9, atol=1e-9, min_step=400.0)
    with pytest.raises(StepSizeError, match="checkpoint"):
        run_study(cfg, outdir=tmp_path, progress=False)
    assert (tmp_path / CHECKPOINT_NAME).exists()
    assert read_results(tmp_path / CHECKPOINT_NAME)["state"]["distance"] >= 0.0


def test_step_size_collapse_names_the_binding_limit(tmp_path):
    """The StepSizeError says which limit forced the step below min_step: the depth
    cap (max_depth_per_step) or the error tolerance, and suggests the matching fix."""
    from railwear.errors import StepSizeError

    # loose tolerance, a depth cap that allows only ~0.01 mm per step: h_cap << min_step
    cfg = synth_cfg("rk12", rtol=10.0, atol=1.0, min_step=400.0, max_depth_per_step=1e-5)
    with pytest.raises(StepSizeError) as exc:
        run_study(cfg, outdir=tmp_path / "cap", progress=False)
    msg = str(exc.value)
    assert "max_depth_per_step" in msg and "loosen rtol" not in msg and "checkpoint" in msg
    # tight tolerance, no cap: the tolerance is named
    cfg = synth_cfg("rk12", rtol=1e-9, atol=1e-9, min_step=400.0)
    with pytest.raises(StepSizeError) as exc:
        run_study(cfg, outdir=tmp_path / "tol", progress=False)
    msg = str(exc.value)
    assert "error tolerance" in msg and "loosen rtol/atol" in msg and "binding limit is max_depth" not in msg
    # a fixed-step method whose depth cap forces steps below min_step stops too (no endless crawl)
    cfg = synth_cfg("heun", step=2000.0, min_step=400.0, max_depth_per_step=1e-5)
    with pytest.raises(StepSizeError, match="max_depth_per_step") as exc:
        run_study(cfg, outdir=tmp_path / "heun", progress=False)
    assert "after 0 rejections" in str(exc.value)


# ---------------------------------------------------------------- incremental checkpoints

def _committed_bytes(monkeypatch):
    from railwear.study import results

    sizes = []
    orig = results.Checkpoint.commit

    def commit(self, hist, state):
        n = orig(self, hist, state)
        sizes.append(n)
        return n

    monkeypatch.setattr(results.Checkpoint, "commit", commit)
    return sizes


def test_checkpoint_bytes_per_step_do_not_grow(tmp_path, monkeypatch):
    """Every checkpoint after the first writes one journal record of constant size
    (the new history row, the step and the integrator state), so the I/O of a run is
    linear in its steps. The old scheme rewrote the whole history at every step;
    then the last of these ~57 writes is ~5x the first and this fails (sizes are
    exact here: same shapes, same keys at every step; 1% tolerance)."""
    sizes = _committed_bytes(monkeypatch)
    cfg = synth_cfg("rk23", distance=40000.0, max_step=1500.0)
    res = run_study(cfg, outdir=tmp_path, progress=False)
    assert res.n_steps >= 25 and len(sizes) == res.n_steps
    rec = sizes[1:]
    assert max(rec) <= 1.01 * min(rec), (min(rec), max(rec))


def test_checkpoint_journal_read_torn_tail_and_damage(tmp_path):
    """A checkpoint = base file + journal: read_results sees every committed step; a
    torn last record (kill mid-append) is ignored and the resume is still
    bit-identical; a damaged complete record is a clear CheckpointError."""
    from railwear.study import journal_path

    cfg = synth_cfg("rk23")
    ref = read_results(run_study(cfg, outdir=tmp_path / "ref", progress=False).path)
    out = tmp_path / "k"
    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, outdir=out, progress=False, operator=SyntheticOperator(n=121, V=40.0, fail_after=16))
    ck, jr = out / CHECKPOINT_NAME, journal_path(out / CHECKPOINT_NAME)
    assert jr.stat().st_size > 0
    part = read_results(ck)
    k = part["steps"]["h"].size
    assert k >= 3 and part["attrs"]["journal_records"] == k - 1  # the base holds the first step
    # the checkpoint is the prefix of the uninterrupted run
    assert part["w"].tobytes() == ref["w"][: part["w"].shape[0]].tobytes()
    assert part["steps"]["h"].tobytes() == ref["steps"]["h"][:k].tobytes()
    good = jr.read_bytes()
    # torn tail: the last record cut short -> one step fewer, nothing else changes
    jr.write_bytes(good[:-7])
    torn = read_results(ck)
    assert torn["steps"]["h"].size == k - 1
    assert torn["w"].tobytes() == part["w"][: torn["w"].shape[0]].tobytes()
    # a byte flipped inside the first record: damage, not silently dropped
    bad = bytearray(good)
    bad[100] ^= 0xFF
    jr.write_bytes(bytes(bad))
    with pytest.raises(CheckpointError, match="checksum"):
        read_results(ck)
    with pytest.raises(CheckpointError, match="checksum"):
        run_study(cfg, outdir=out, resume=True, progress=False)
    # resume from the torn journal: bit-identical to the uninterrupted run, no journal left
    jr.write_bytes(good[:-7])
    res = run_study(cfg, outdir=out, resume=True, progress=False)
    _assert_identical(_arrays(tmp_path / "ref" / RESULT_NAME), _arrays(res.path))
    assert not ck.exists() and not jr.exists()


def test_resume_auto(tmp_path):
    """resume="auto": start when there is nothing, resume a valid checkpoint of the same
    config, return a finished result as is, restart (with a warning) over another
    config's checkpoint; resume=True still refuses an empty folder."""
    cfg = synth_cfg("rk12")
    ref = run_study(cfg, outdir=tmp_path / "ref", progress=False)
    # nothing there: starts
    a = run_study(cfg, outdir=tmp_path / "a", resume="auto", progress=False)
    _assert_identical(_arrays(ref.path), _arrays(a.path))
    # finished: returned without running anything
    op = SyntheticOperator(n=121, V=40.0, fail_after=0)  # would raise on its first evaluation
    again = run_study(cfg, outdir=tmp_path / "a", resume="auto", progress=False, operator=op)
    assert again.path == a.path and again.n_evals == a.n_evals
    # killed: resumed (fewer evaluations this run than the whole study)
    out = tmp_path / "k"
    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, outdir=out, progress=False, operator=SyntheticOperator(n=121, V=40.0, fail_after=9))
    op = SyntheticOperator(n=121, V=40.0)
    res = run_study(cfg, outdir=out, resume="auto", progress=False, operator=op)
    assert 0 < op.n_evals < ref.n_evals
    _assert_identical(_arrays(ref.path), _arrays(res.path))
    # another config's checkpoint: a warning, then a fresh start of this config
    other = synth_cfg("rk12", distance=30000.0)
    with pytest.raises(KeyboardInterrupt):
        run_study(other, outdir=tmp_path / "o", progress=False,
                  operator=SyntheticOperator(n=121, V=40.0, fail_after=9))
    with pytest.warns(RuntimeWarning, match="different study config"):
        res = run_study(cfg, outdir=tmp_path / "o", resume="auto", progress=False)
    _assert_identical(_arrays(ref.path), _arrays(res.path))
    with pytest.raises(CheckpointError, match="nothing to resume"):
        run_study(cfg, outdir=tmp_path / "empty", resume=True, progress=False)
    with pytest.raises(ConfigError, match="resume"):
        run_study(cfg, outdir=tmp_path / "x", resume="yes", progress=False)


def test_every_study_file_is_written_atomically(tmp_path, monkeypatch):
    """The result file, the checkpoint base and timings.json all go through the
    package's atomic-write helper (temporary file + os.replace)."""
    import railwear.study.results as rs

    written = []
    orig = rs.atomic_write_bytes

    def spy(path, data):
        written.append(pathlib.Path(path).name)
        return orig(path, data)

    monkeypatch.setattr(rs, "atomic_write_bytes", spy)
    run_study(synth_cfg(), outdir=tmp_path, progress=False)
    assert {CHECKPOINT_NAME, RESULT_NAME, "timings.json"} <= set(written)
    assert json.loads((tmp_path / "timings.json").read_text())["wall_total_s"] > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [RESULT_NAME, "timings.json"]


def test_study_files_honour_the_umask(tmp_path):
    """study.h5, timings.json and the checkpoint are created like any file a user writes:
    mode 0o666 less the process umask (the old temporary files made them 0o600)."""
    old = os.umask(0o022)
    try:
        out = tmp_path / "u022"
        with pytest.raises(KeyboardInterrupt):
            run_study(synth_cfg(), outdir=out, progress=False,
                      operator=SyntheticOperator(n=121, V=40.0, fail_after=6))
        assert (out / CHECKPOINT_NAME).stat().st_mode & 0o777 == 0o644
        run_study(synth_cfg(), outdir=out, resume=True, progress=False)
        for name in (RESULT_NAME, "timings.json"):
            assert (out / name).stat().st_mode & 0o777 == 0o644, name
        os.umask(0o077)
        run_study(synth_cfg(), outdir=tmp_path / "u077", progress=False)
        for name in (RESULT_NAME, "timings.json"):
            assert (tmp_path / "u077" / name).stat().st_mode & 0o777 == 0o600, name
    finally:
        os.umask(old)


def test_run_study_computes_only(tmp_path, monkeypatch):
    """run_study draws no figure (even with output.figures) and leaves glibc's allocator
    alone unless asked (bound_heap=True, what ``railwear run`` passes)."""
    import railwear.study.runner as runner

    calls = []
    monkeypatch.setattr(runner, "_bound_c_heap", lambda start=False: calls.append(start))
    cfg = synth_cfg()
    cfg["output"]["figures"] = True
    res = run_study(cfg, outdir=tmp_path / "a", progress=False)
    assert calls == []
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == [RESULT_NAME, "timings.json"]
    assert not hasattr(res, "figures")
    res = run_study(cfg, outdir=tmp_path / "b", progress=False, bound_heap=True)
    assert calls[0] is True and calls.count(False) == res.n_steps


# ---------------------------------------------------------------- CLI and figures

def test_cli_run_and_plot(tmp_path, capsys):
    from railwear.cli import main

    cfg = synth_cfg()
    cfg["output"]["figures"] = True
    p = tmp_path / "s.toml"
    p.write_text(load_config(cfg).to_toml())
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    outtxt = capsys.readouterr().out
    assert "results:" in outtxt
    for name in ("wear_profiles.png", "power_map.png", "conicity.png", "steps.png", "contact_positions.png"):
        assert (tmp_path / "o" / name).stat().st_size > 5000, name
    assert main(["plot", str(tmp_path / "o" / RESULT_NAME), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "power_map.png").exists()
    # bad config through the CLI: exit code 1 and the key in the message
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\ndistance = -3\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "x")]) == 1
    assert "study.distance" in capsys.readouterr().err


# ---------------------------------------------------------------- the real chain, reduced

def test_default_study_end_to_end_reduced(tmp_path):
    """The default study (S1002 / UIC60 1:40, True's wheelset, energy law) at a reduced
    size: a short distance, coarse tables and a loose mean-power tolerance."""
    pytest.importorskip("railwear.geometry")
    pytest.importorskip("railwear.wheelset")
    cfg = load_config(None).replace(
        study={"distance": 20.0},  # flange hunting at 170 m/s: about 5 um/km at the flange root
        wheel={"resample": 1.0},
        geometry={"n_y": 31, "n_yaw": 3, "grid": 0.2},
        dynamics={"averaging": "fixed", "t_transient": 0.3, "t_chunk": 0.15, "t_max": 0.3},
        contact={"nx": 8, "ny": 8},
        integrator={"method": "heun", "step": 20.0, "max_depth_per_step": 1.0},
        output={"figures": True, "stage_figures": True},
    )
    # the 0.3 s window is too short for the means from the uniqueness check's initial states to agree:
    # the check says so (same amplitude: unconverged means, not a second attractor)
    with pytest.warns(RailwearWarning, match="have not converged"):
        res = run_study(cfg, outdir=tmp_path, progress=False, device="cpu")
    from railwear.cli import main

    assert main(["plot", str(res.path)]) == 0  # run_study computes; the CLI draws (into the result's folder)
    r = read_results(res.path)
    assert r["complete"] and r["distance"][-1] == pytest.approx(2e4)
    assert r["steps"]["h"].size == 1 and r["n_evals"][-1] == 3  # two Heun stages + the final state
    w = r["w"][-1]
    assert np.all(np.isfinite(w)) and w.max() > 0 and w.min() >= 0.0  # frictional power >= 0
    # no wear on the flange back (first 10 mm of the profile from y = -70 mm): never in contact
    assert np.all(w[r["s"] < 0.010] == 0.0)
    # mass balance of the energy law on the real chain (stage powers weighted like the stages)
    from railwear.evolution import cell_weights

    C = float(r["attrs"]["circumference_m"])
    vol = C * np.dot(cell_weights(r["s"]), w)
    E = C * np.dot(cell_weights(r["s"]), r["energy"])
    assert vol == pytest.approx(cfg.si("wear", "beta") * E / cfg.si("wear", "density"), rel=1e-9)
    c = r["info"]["conicity"]
    assert np.all(np.isfinite(c)) and np.all((c > 0.01) & (c < 1.0))
    for name in ("wear_profiles.png", "power_map.png", "conicity.png", "geometry_final/delta_r.png",
                 "hunting_initial.png", "phase_final.png"):
        assert (tmp_path / name).exists(), name


def test_diagnostics_only_where_an_evaluation_can_be_a_state(tmp_path, monkeypatch):
    """rk12 is not FSAL: the stage at the end of a trial step only predicts, so the profile's
    diagnostics (conicity here) are computed in the evaluations at the states alone, one per
    recorded state, and the history holds them at every state; the operator's own default
    (``diagnose``) is back on after the run."""
    from railwear.evolution import wear_operator as operators

    calls = []
    real = operators.equivalent_conicity

    def counted(*a, **kw):
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(operators, "equivalent_conicity", counted)
    cfg = load_config(None).replace(
        study={"distance": 30.0}, wheel={"resample": 1.0}, geometry={"n_y": 31, "n_yaw": 3, "grid": 0.2},
        dynamics={"averaging": "fixed", "t_transient": 0.3, "t_chunk": 0.15, "t_max": 0.3, "ensemble": 0},
        contact={"nx": 8, "ny": 8}, output={"figures": False, "stage_figures": False},
        integrator={"method": "rk12", "rtol": 0.1, "atol": 0.02, "first_step": 10.0})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RailwearWarning)
        res = run_study(cfg, outdir=tmp_path, progress=False, device="cpu")
    r = read_results(res.path)
    n_rec, n_evals = r["distance"].size, int(r["n_evals"][-1])
    assert n_rec >= 3 and n_evals > n_rec
    assert len(calls) == n_rec and np.all(np.isfinite(r["info"]["conicity"]))
    assert operators.WearOperator.diagnose is True

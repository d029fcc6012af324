"""Robustness: random and malformed input, kill -9 and resume, numerical faults.

* Property-based tests (hypothesis) on the profile readers
  (:func:`railwear.profiles.load`, :func:`railwear.profiles.from_points`) and
  the study-config parser (:func:`railwear.study.load_config`): whatever the
  input, the result is a valid object with finite arrays or a
  :class:`railwear.RailwearError` subclass -- never another exception, a hang
  or a NaN. Example counts are kept small (suite budget); every test also
  runs under a wall-clock alarm so that a hang fails instead of blocking.
* Faults: a study and a sweep are killed with SIGKILL at random moments
  several times and resumed; the result equals that of an uninterrupted run
  (every array of the result files), and no reader ever sees a half-written
  file under its final name.
* Numerical faults: a wear-power operator that fails to converge, returns
  NaN, or drives the adaptive step to collapse stops the study with a clear
  error and a checkpoint from which it resumes.
"""

from __future__ import annotations

import math
import os
import signal
import string
import sys
import tempfile

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from conftest import assert_same_results, hang_alarm  # noqa: E402
from railwear.errors import ConfigError, ProfileError, RailwearError  # noqa: E402

# small example counts (the whole module shares the suite's 2-core budget) and
# derandomised, so that the suite is reproducible; explore more with e.g.
# RAILWEAR_HYPOTHESIS_EXAMPLES=1000 RAILWEAR_HYPOTHESIS_RANDOM=1 pytest tests/test_robustness.py
N_EXAMPLES = int(os.environ.get("RAILWEAR_HYPOTHESIS_EXAMPLES", "40"))
_RANDOM = bool(os.environ.get("RAILWEAR_HYPOTHESIS_RANDOM"))
FAST = settings(max_examples=N_EXAMPLES, deadline=2000, database=None, derandomize=not _RANDOM,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(autouse=True)
def _alarm():
    """Turn a hang into a test failure (SIGALRM after 90 s, main thread only)."""
    with hang_alarm(90, "test"):
        yield


def _check_profile(p):
    """A profile that was accepted must be finite and consistent."""
    for name in ("y", "z", "s", "normal", "curvature"):
        a = np.asarray(getattr(p, name), dtype=np.float64)
        assert np.all(np.isfinite(a)), f"accepted profile has non-finite {name}"
    assert p.y.shape == p.z.shape == p.s.shape and p.y.size >= 4
    assert np.all(np.diff(p.s) > 0), "arc length must increase"
    assert np.allclose(np.hypot(p.normal[:, 0], p.normal[:, 1]), 1.0)


# --------------------------------------------------------------------------
# profiles.from_points


floats_any = st.floats(allow_nan=True, allow_infinity=True, width=64)


@FAST
@given(st.integers(0, 40).flatmap(lambda n: st.tuples(st.lists(floats_any, min_size=n, max_size=n),
                                                       st.lists(floats_any, min_size=n, max_size=n))),
       st.sampled_from(["wheel", "rail"]), st.sampled_from(["m", "mm"]))
def test_from_points_random_numbers(yz, kind, units):
    from railwear.profiles import from_points

    y, z = yz
    try:
        p = from_points(y, z, kind=kind, units=units)
    except ProfileError:
        return
    _check_profile(p)


@FAST
@given(st.lists(st.floats(-0.07, 0.07), min_size=4, max_size=30),
       st.lists(st.floats(-0.03, 0.03), min_size=4, max_size=30),
       st.sampled_from([math.nan, math.inf, -math.inf]), st.data())
def test_from_points_rejects_nan_and_inf(y, z, bad, data):
    from railwear.profiles import from_points

    n = min(len(y), len(z))
    y, z = np.array(y[:n]), np.array(z[:n])
    i = data.draw(st.integers(0, n - 1))
    (y if data.draw(st.booleans()) else z)[i] = bad
    with pytest.raises(ProfileError):
        from_points(y, z, kind="wheel")


def test_from_points_rejects_shapes_and_junk():
    from railwear.profiles import from_points

    for y, z in [([0, 1, 2], [0, 1, 2]), (np.zeros(5), np.zeros(6)), (["a", "b", "c", "d"], [1, 2, 3, 4]),
                 (np.zeros(10), np.zeros(10)), ([[0, 1], [2, 3]], [[0, 1], [2]])]:
        with pytest.raises(ProfileError):
            from_points(y, z, kind="rail")
    with pytest.raises(ProfileError):
        from_points(np.linspace(0, 1, 10), np.zeros(10), kind="axle")
    with pytest.raises(ProfileError):
        from_points(np.linspace(0, 1, 10), np.zeros(10), kind="rail", units="inch")


@FAST
@given(st.integers(8, 40), st.floats(0.2, 0.8), st.floats(0.05, 0.4))
def test_from_points_rejects_self_crossing_curves(n, frac, back):
    """A curve that folds back over itself (a loop, as from swapped lines in a
    measurement file) is not a profile: ProfileError, never a silent Profile."""
    from railwear.profiles import from_points

    y = np.linspace(-0.06, 0.06, n)
    z = 0.002 * np.sin(40 * y)
    k = max(2, int(frac * n))
    # after point k, jump ahead and come back across the curve (a crossing loop)
    y_loop = np.array([y[k] + 0.03, y[k] - back * 0.05, y[k] - back * 0.05 + 0.001])
    z_loop = np.array([z[k] + 0.004, z[k] - 0.004, z[k] - 0.004])
    yy = np.concatenate([y[: k + 1], y_loop, y[k + 1:]])
    zz = np.concatenate([z[: k + 1], z_loop, z[k + 1:]])
    with pytest.raises(ProfileError):
        from_points(yy, zz, kind="wheel")


@FAST
@given(st.floats(0.5, 2.0))
def test_from_points_wrong_units(scale):
    """A 0.12 m wide wheel read as millimetres is 0.12 mm wide: not a wheel."""
    from railwear.profiles import from_points

    y = np.linspace(-0.07, 0.05, 60) * scale
    z = 0.028 * np.exp(-((y + 0.055) / 0.008) ** 2)
    with pytest.raises(ProfileError):
        from_points(y, z, kind="wheel", units="mm")


# --------------------------------------------------------------------------
# profiles.load (files)


def _write(tmp_dir, name, data):
    path = os.path.join(tmp_dir, name)
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(path, mode) as fh:
        fh.write(data)
    return path


def _load_ok_or_profile_error(path, kind, units="mm"):
    from railwear.profiles import load

    try:
        p = load(path, kind=kind, units=units)
    except ProfileError:
        return None
    _check_profile(p)
    return p


@FAST
@given(st.binary(max_size=2000), st.sampled_from([".prw", ".prr", ".txt", ".csv", ".dat", ""]))
def test_load_random_bytes(data, ext):
    with tempfile.TemporaryDirectory() as d:
        _load_ok_or_profile_error(_write(d, "p" + ext, data), "wheel" if ext != ".prr" else "rail")


@FAST
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True,
                                                                                      allow_infinity=True)),
                max_size=60),
       st.sampled_from([",", " ", "\t", ";"]), st.booleans())
def test_load_random_numeric_text(rows, sep, header):
    text = ("y,z\n" if header else "") + "\n".join(f"{a!r}{sep}{b!r}" for a, b in rows)
    with tempfile.TemporaryDirectory() as d:
        _load_ok_or_profile_error(_write(d, "p.csv", text), "rail")


def test_load_missing_file_and_directory(tmp_path):
    from railwear.profiles import load

    with pytest.raises(ProfileError):
        load(tmp_path / "nope.prw", kind="wheel")
    with pytest.raises(ProfileError):
        load(tmp_path, kind="wheel")


_mutations = st.sampled_from(["truncate", "drop_lines", "garbage", "nan", "no_end", "dup_lines", "swap"])


@settings(FAST, max_examples=max(1, N_EXAMPLES * 3 // 4), deadline=3000)
@given(_mutations, st.data())
def test_load_malformed_simpack(reference_dir, mutation, data):
    """The benchmark's real SIMPACK files, damaged in the ways real files are
    damaged: a valid profile (finite) or a ProfileError, nothing else."""
    name, kind = data.draw(st.sampled_from([("MBench_S1002_v3.prw", "wheel"), ("MBench_UIC60_v3.prr", "rail")]))
    lines = (reference_dir / "profiles" / name).read_text().splitlines()
    n = len(lines)
    if mutation == "truncate":
        lines = lines[: data.draw(st.integers(0, n))]
    elif mutation == "drop_lines":
        drop = set(data.draw(st.lists(st.integers(0, n - 1), max_size=40)))
        lines = [ln for i, ln in enumerate(lines) if i not in drop]
    elif mutation == "garbage":
        for _ in range(data.draw(st.integers(1, 5))):
            i = data.draw(st.integers(0, n - 1))
            lines[i] = data.draw(st.text(alphabet=string.printable, max_size=40))
    elif mutation == "nan":
        idx = [i for i, ln in enumerate(lines) if ln.strip()[:1] and ln.strip()[0] in "0123456789-+"]
        for i in data.draw(st.lists(st.sampled_from(idx), min_size=1, max_size=3)):
            lines[i] = lines[i].replace(lines[i].split()[data.draw(st.integers(0, 1))], data.draw(st.sampled_from(["nan", "inf", "1e999"])))
    elif mutation == "no_end":
        lines = [ln for ln in lines if "point.end" not in ln]
    elif mutation == "dup_lines":
        i = data.draw(st.integers(0, n - 1))
        lines = lines[:i] + [lines[i]] * data.draw(st.integers(2, 20)) + lines[i:]
    elif mutation == "swap":
        idx = [i for i, ln in enumerate(lines) if ln.strip()[:1] and ln.strip()[0] in "0123456789-+"]
        i, j = data.draw(st.sampled_from(idx)), data.draw(st.sampled_from(idx))
        lines[i], lines[j] = lines[j], lines[i]
    with tempfile.TemporaryDirectory() as d:
        p = _load_ok_or_profile_error(_write(d, name, "\n".join(lines)), kind)
    if mutation == "nan" and p is not None:
        # a profile with a NaN point was accepted: allowed only if the reader
        # dropped the point (then every array is finite, checked above)
        assert p.n >= 4


# --------------------------------------------------------------------------
# config parser


_leaf = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12), floats_any,
                  st.text(max_size=12), st.lists(st.floats(allow_nan=True), max_size=4))
_key = st.text(alphabet=string.ascii_lowercase + "_.", min_size=1, max_size=12)
_random_dicts = st.recursive(_leaf, lambda ch: st.dictionaries(_key, ch, max_size=5), max_leaves=20)


def _load_config_or_config_error(cfg):
    from railwear.study import load_config

    try:
        sc = load_config(cfg)
    except ConfigError as exc:
        assert str(exc), "ConfigError without a message"
        return None
    d = sc.to_dict()
    _assert_no_nan(d)
    return sc


def _assert_no_nan(d, where=""):
    if isinstance(d, dict):
        for k, v in d.items():
            _assert_no_nan(v, f"{where}.{k}")
    elif isinstance(d, (list, tuple)):
        for v in d:
            _assert_no_nan(v, where)
    elif isinstance(d, float):
        assert math.isfinite(d), f"accepted config has a non-finite value at {where}"


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _set(d, dotted, value):
    parts = dotted.split(".")
    for p in parts[:-1]:
        d = d[p]
    d[parts[-1]] = value


@settings(FAST, max_examples=max(1, N_EXAMPLES * 5 // 8))
@given(st.dictionaries(_key, _random_dicts, max_size=6))
def test_config_random_dicts(cfg):
    _load_config_or_config_error(cfg)


@FAST
@given(st.data())
def test_config_mutated_default(data):
    """One key of the default config replaced by a random value (NaN, inf,
    negative, wrong type, ...): a valid config or a ConfigError naming the key."""
    import copy

    from railwear.study import default_config

    base = default_config()
    flat = _flat(base)
    key = data.draw(st.sampled_from(sorted(flat)))
    value = data.draw(_random_dicts)
    cfg = copy.deepcopy(base)
    _set(cfg, key, value)
    from railwear.study import load_config

    try:
        sc = load_config(cfg)
    except ConfigError as exc:
        assert key.split(".")[-1] in str(exc), f"ConfigError for {key!r} does not name it: {exc}"
        return
    _assert_no_nan(sc.to_dict())


@FAST
@given(st.data())
def test_config_unknown_key_is_named(data):
    import copy

    from railwear.study import default_config

    cfg = copy.deepcopy(default_config())
    sections = [k for k, v in cfg.items() if isinstance(v, dict)]
    name = "zz_" + data.draw(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=8))
    if sections and data.draw(st.booleans()):
        sec = data.draw(st.sampled_from(sections))
        cfg[sec][name] = 1.0
    else:
        cfg[name] = 1.0
    with pytest.raises(ConfigError, match=name):
        from railwear.study import load_config

        load_config(cfg)


def _config_file_or_config_error(data):
    with tempfile.TemporaryDirectory() as d:
        _load_config_or_config_error(_write(d, "study.toml", data))


@FAST
@given(st.text(max_size=300))
def test_config_random_toml_text(text):
    _config_file_or_config_error(text)


@FAST
@given(st.binary(max_size=300))
def test_config_random_bytes(data):
    _config_file_or_config_error(data)


def test_config_missing_file(tmp_path):
    from railwear.study import load_config

    with pytest.raises(ConfigError):
        load_config(tmp_path / "nope.toml")


# --------------------------------------------------------------------------
# kill -9 and resume


def _synthetic_config(distance_km, **sections):
    """A study with the cheap synthetic operator (railwear.evolution.SyntheticOperator)."""
    from railwear.study import default_config

    cfg = default_config()
    cfg["operator"]["kind"] = "synthetic"
    cfg["output"]["figures"] = False
    cfg["study"]["distance"] = float(distance_km)
    cfg["integrator"].update(rtol=0.1, atol=0.02)   # the step counts below were set at these tolerances
    for sec, kv in sections.items():
        cfg[sec].update(kv)
    return cfg


def _assert_only_complete_files(folder):
    """Every file under its final name is complete: HDF5 files pass read_results
    (checksum of every dataset), JSON parses, CSV has a header. Temporary files
    (``*.tmp``, left by a writer killed mid-write) are not visible to readers."""
    import json

    from railwear.study import SWEEP_FILE_NAME, read_results

    n = 0
    for root, _, files in os.walk(folder):
        for name in files:
            path = os.path.join(root, name)
            if name.endswith(".tmp") or name == ".lock":
                continue
            n += 1
            if name == SWEEP_FILE_NAME:  # the sweep's summary.h5: an HDF5 file whose every dataset reads
                import h5py

                with h5py.File(path, "r") as f:
                    assert f.attrs["format"] == "railwear-sweep"
                    f.visititems(lambda _, obj: obj[()] if isinstance(obj, h5py.Dataset) else None)
            elif name.endswith(".h5"):
                read_results(path)  # raises CheckpointError on a truncated/damaged file
            elif name.endswith(".json"):
                with open(path) as fh:
                    json.load(fh)
            elif name.endswith(".csv"):
                with open(path) as fh:
                    assert fh.readline().startswith("id,"), f"{path} is truncated"
    return n


def _run_and_kill(cmd, delay, *, group=False, started=None, during=None):
    """Start ``cmd``; SIGKILL it (its process group with ``group``) ``delay`` s
    after ``started()`` first returns True (i.e. once the computation is under
    way: a random moment of the run, not of the interpreter start-up);
    ``during(process)`` is called then, while it runs.
    Returns True when it was killed while running, False when it had ended."""
    import subprocess
    import time

    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=group)
    if started is not None:
        t_give_up = time.monotonic() + 60.0
        while p.poll() is None and not started() and time.monotonic() < t_give_up:
            time.sleep(0.005)
    if during is not None and p.poll() is None:
        during(p)
    t_end = time.monotonic() + delay
    while time.monotonic() < t_end and p.poll() is None:
        time.sleep(0.02)
    if p.poll() is not None:
        err = p.stderr.read().decode(errors="replace")
        assert p.returncode == 0, f"{cmd} failed before the kill:\n{err[-3000:]}"
        return False
    if group:
        os.killpg(p.pid, signal.SIGKILL)
    else:
        os.kill(p.pid, signal.SIGKILL)
    p.wait()
    p.stderr.close()
    return True


_STUDY_SCRIPT = """
import sys, pathlib, time
from railwear.study import load_config, build_operator, run_study
cfg = load_config(sys.argv[1])
op = build_operator(cfg)
power = op.power
op.power = lambda d, w: (time.sleep(0.02), power(d, w))[1]  # ~3 s of stepping: room for the kills
run_study(cfg, outdir=pathlib.Path(sys.argv[2]), resume="auto", progress=False, operator=op)
"""


def test_kill_study_at_random_moments_and_resume(tmp_path):
    """A study killed with SIGKILL 4 times at random moments and resumed each
    time ends bit-identical to an uninterrupted run (every array of the
    result file), and after every kill every visible file is complete."""
    import random

    from railwear.study import load_config, to_toml, run_study

    cfg = _synthetic_config(12000.0)  # 61 steps, a checkpoint per step (the script slows the operator)
    cfg_path = tmp_path / "study.toml"
    cfg_path.write_text(to_toml(cfg))
    ref = run_study(load_config(cfg), outdir=tmp_path / "ref", progress=False)

    out = tmp_path / "killed"
    cmd = [sys.executable, "-c", _STUDY_SCRIPT, str(cfg_path), str(out)]
    rng = random.Random(20261213)
    kills = 0
    for _ in range(4):
        if (out / "study.h5").exists():
            break
        # killed 0..0.4 s after its first (or next) checkpoint: anywhere in
        # a step, in a checkpoint write, or between the two
        mtime = (out / "checkpoint.h5").stat().st_mtime_ns if (out / "checkpoint.h5").exists() else 0
        kills += _run_and_kill(cmd, rng.uniform(0.0, 0.4), started=lambda: (out / "checkpoint.h5").exists()
                               and (out / "checkpoint.h5").stat().st_mtime_ns != mtime)
        if out.exists():
            _assert_only_complete_files(out)
    assert kills >= 3, "the kills came too late to interrupt the study: make it longer"
    _run_and_kill(cmd, 120.0)  # to the end
    _assert_only_complete_files(out)
    assert not (out / "checkpoint.h5").exists()
    assert_same_results(out / "study.h5", ref.path)


_RUN_SCRIPT = """
import sys, time
import railwear.plots as plots
from railwear.cli import main
from railwear.evolution import SyntheticOperator
power = SyntheticOperator.power
SyntheticOperator.power = lambda self, d, w: (time.sleep(0.02), power(self, d, w))[1]  # room for the kills
save = plots.save_figure
plots.save_figure = lambda *a, **k: (time.sleep(0.2), save(*a, **k))[1]  # a figure stage to kill in
sys.exit(main(["run", *sys.argv[1:], "--no-progress"]))
"""


def test_kill_run_command_in_every_stage_and_resume(tmp_path):
    """``railwear run`` killed with SIGKILL while stepping, just after the result file is
    written (the figure stage starts), and between two figures; each time a plain
    start is refused, a second run while one is in the folder is refused naming it,
    and ``--resume`` goes on. The end: the complete result, byte-identical to an
    uninterrupted run, every figure (the bytes of figures drawn from that result),
    and no checkpoint, lock or temporary file left."""
    import random
    import socket

    from railwear.cli import main
    from railwear.cli.plot import draw_study
    from railwear.errors import CheckpointError
    from railwear.study import load_config, run_study, to_toml

    cfg = _synthetic_config(3000.0, output={"figures": True})
    cfg_path = tmp_path / "study.toml"
    cfg_path.write_text(to_toml(cfg))
    ref = run_study(load_config(cfg), outdir=tmp_path / "ref", progress=False)
    ref_figures = {p.name: p.read_bytes() for p in draw_study(ref.path, tmp_path / "ref", stages=False)}
    assert len(ref_figures) >= 4

    out = tmp_path / "killed"
    cmd = [sys.executable, "-c", _RUN_SCRIPT, str(cfg_path), "--out", str(out)]
    result, ckpt = out / "study.h5", out / "checkpoint.h5"
    figures = lambda: [p for p in out.glob("*.png")]  # noqa: E731

    def second_run_refused(p):
        with pytest.raises(CheckpointError, match=f"in use by another railwear run .pid {p.pid} on "
                                                  f"{socket.gethostname()}"):
            run_study(load_config(cfg), outdir=out, resume=True, progress=False)

    def after_kill():
        _assert_only_complete_files(out)
        with pytest.raises(CheckpointError, match="--resume"):  # never started over silently
            run_study(load_config(cfg), outdir=out, progress=False)

    rng = random.Random(14)
    # 1. while stepping, a random moment after the first checkpoint
    assert _run_and_kill(cmd, rng.uniform(0.0, 0.3), started=ckpt.exists)
    assert not result.exists()
    after_kill()
    # 2. resumed; killed as soon as the result file is there (the figure stage begins)
    assert _run_and_kill(cmd + ["--resume"], 0.0, started=result.exists, during=second_run_refused)
    assert ckpt.exists() and not figures()
    after_kill()
    # 3. resumed; killed between two figures
    assert _run_and_kill(cmd + ["--resume"], 0.0, started=lambda: bool(figures()))
    assert ckpt.exists() and 0 < len(figures()) < len(ref_figures)
    after_kill()
    # 4. resumed to the end
    assert main(["run", str(cfg_path), "--out", str(out), "--resume", "--no-progress"]) == 0
    assert result.read_bytes() == ref.path.read_bytes()
    assert {p.name: p.read_bytes() for p in figures()} == ref_figures
    assert sorted(p.name for p in out.iterdir()) == sorted([*ref_figures, "study.h5", "timings.json"])


_SWEEP_CASES = [100.0, 150.0, 200.0, 250.0]


def test_kill_sweep_at_random_moments_and_resume(tmp_path):
    """A sweep (CLI, LocalCluster of 2 workers) killed with SIGKILL -- the whole
    process group: client, scheduler, nannies and workers, as when the machine
    dies -- twice at random moments, then run to the end: every case's
    result equals the study run alone; finished cases are never run twice."""
    import json
    import random

    from railwear.study import load_config, to_toml, run_study

    base = _synthetic_config(24000.0)  # ~0.5 s of stepping per case (a checkpoint record per step)
    text = to_toml({"base": base}) + '\n[sweep]\nname = "kill"\nout = "out"\n'
    text += f'"study.speed" = {json.dumps(_SWEEP_CASES)}\n'
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    cmd = [sys.executable, "-m", "railwear.cli", "sweep", str(path), "--workers", "2", "--devices", "cpu",
           "--no-progress"]
    out = tmp_path / "out"
    rng = random.Random(8)
    kills = 0
    def progress():
        """Names, sizes and mtimes of the cases' checkpoint and result files: changes with every step."""
        sig = []
        for p in out.glob("cases/*/*"):
            if p.name in ("checkpoint.h5", "checkpoint.h5.journal", "study.h5"):
                try:
                    st = p.stat()
                except FileNotFoundError:  # removed between glob and stat
                    continue
                sig.append((str(p), st.st_size, st.st_mtime_ns))
        return sorted(sig)

    for i in range(2):
        p0 = progress()
        # killed 0..0.4 s after a case (re)started committing checkpoints
        kills += _run_and_kill(cmd, rng.uniform(0.0, 0.4), group=True, started=lambda: progress() != p0)
        if out.exists():
            _assert_only_complete_files(out)
    assert kills == 2
    _run_and_kill(cmd, 120.0, group=True)
    _assert_only_complete_files(out)
    status = json.loads((out / "status.json").read_text())
    assert status["n_done"] == 4 and status["n_failed"] == 0
    for cid, rec in status["cases"].items():
        cfg = json.loads((out / "cases" / cid / "case.json").read_text())["config"]
        ref = run_study(load_config(cfg), outdir=tmp_path / "ref" / cid, progress=False)
        assert_same_results(rec["result"], ref.path)


# --------------------------------------------------------------------------
# numerical faults: clear error, a checkpoint, never an endless loop


def _patched_power(monkeypatch, fail_at, make_failure):
    """Make the study's (synthetic) operator fail from its ``fail_at``-th evaluation on."""
    from railwear.evolution import SyntheticOperator

    orig = SyntheticOperator.power

    def power(self, d, w):
        if self.n_evals >= fail_at:
            return make_failure(self, d, w, orig)
        return orig(self, d, w)

    monkeypatch.setattr(SyntheticOperator, "power", power)


def _raise_not_converged(self, d, w, orig):
    from railwear.errors import ConvergenceError

    raise ConvergenceError(f"mean wear power did not converge at d = {d:.6g} m (simulated)")


def _return_nan(self, d, w, orig):
    P, info = orig(self, d, w)
    P = P.copy()
    P[len(P) // 2] = np.nan
    return P, info


def _return_noise(self, d, w, orig):
    # a wildly noisy power (as from an unconverged time mean): the adaptive
    # error estimate never drops below tolerance, the step collapses
    P, info = orig(self, d, w)
    rng = np.random.default_rng(self.n_evals)
    return P * rng.uniform(0.0, 1e4, size=P.shape), info


@pytest.mark.parametrize("failure, error", [
    (_raise_not_converged, "ConvergenceError"),
    (_return_nan, "ConvergenceError"),
    (_return_noise, "StepSizeError"),
])
def test_operator_failure_stops_with_error_and_checkpoint(monkeypatch, tmp_path, failure, error):
    import time

    import railwear.errors as errors
    from railwear.study import load_config, read_results, run_study

    cfg = load_config(_synthetic_config(3000.0))
    ref = run_study(cfg, outdir=tmp_path / "ref", progress=False)
    n_ref = read_results(ref.path)["n_evals"][-1]
    fail_at = int(n_ref) // 2

    with monkeypatch.context() as m:
        _patched_power(m, fail_at, failure)
        t0 = time.perf_counter()
        with pytest.raises(getattr(errors, error)) as info:
            run_study(cfg, outdir=tmp_path / "run", progress=False)
        elapsed = time.perf_counter() - t0
    assert isinstance(info.value, RailwearError) and str(info.value)
    assert elapsed < 60.0  # stopped, not looping (the alarm fixture would also catch a hang)
    ckpt = read_results(tmp_path / "run" / "checkpoint.h5")
    assert not ckpt["complete"] and 0 < ckpt["distance"][-1] < 3000e3
    assert not (tmp_path / "run" / "study.h5").exists()
    # the checkpoint holds a state of the uninterrupted trajectory
    full = read_results(ref.path)
    i = int(np.searchsorted(full["distance"], ckpt["distance"][-1]))
    assert full["distance"][i] == ckpt["distance"][-1]
    np.testing.assert_array_equal(full["w"][: i + 1], ckpt["w"])
    if error == "StepSizeError":
        # the noisy operator's last evaluation may be the FSAL stage of the
        # last accepted step, which the checkpoint keeps (a resume continues
        # exactly as the failed run would have): no resume comparison here
        return
    # the operator recovers: resume ends where the uninterrupted run ends, bit for bit
    res = run_study(cfg, outdir=tmp_path / "run", resume=True, progress=False)
    assert_same_results(res.path, ref.path)


@pytest.mark.slow
def test_contact_solver_failure_inside_the_wheelset_operator(monkeypatch, tmp_path):
    """The real operator (geometry -> wheelset -> mean wear power): the mean
    wear power fails to converge at its 2nd evaluation (after one accepted
    explicit step) -> ConvergenceError out of run_study, checkpoint of step 1."""
    import railwear.evolution.wear_operator as ws  # the module that calls mean_wear_power
    from railwear.study import default_config, load_config
    from railwear.errors import ConvergenceError
    from railwear.study import read_results, run_study

    cfg = default_config()
    cfg["study"].update(distance=1000.0, speed=504.0)  # 140 m/s: a step of 500 km stays under the depth cap
    cfg["wheel"].update(resample=1.0)
    cfg["geometry"].update(grid=0.5, n_y=41, n_yaw=3)
    cfg["contact"].update(nx=12, ny=12)
    cfg["dynamics"].update(averaging="fixed", t_max=1.0)
    cfg["integrator"].update(method="euler", step=500.0, max_depth_per_step=1.0)
    cfg["output"].update(figures=False)
    calls = []
    orig = ws.mean_wear_power

    def failing(*args, **kw):
        calls.append(1)
        if len(calls) >= 2:
            raise ConvergenceError("FASTSIM creep solution did not converge (simulated)")
        return orig(*args, **kw)

    monkeypatch.setattr(ws, "mean_wear_power", failing)
    monkeypatch.setattr(ws.WearOperator, "uniqueness_check", lambda self, model, wp, where="": {})  # its own runs
    with pytest.raises(ConvergenceError, match="did not converge"):
        run_study(load_config(cfg), outdir=tmp_path, progress=False)
    assert len(calls) == 2  # stopped at the failure, no retry loop
    ck = read_results(tmp_path / "checkpoint.h5")
    assert not ck["complete"] and float(ck["state"]["distance"]) == pytest.approx(500e3)  # after step 1


@settings(FAST, max_examples=max(1, N_EXAMPLES // 2))
@given(st.dictionaries(st.sampled_from(["base", "sweep", "case", "other"]),
                       st.one_of(_random_dicts, st.lists(_random_dicts, max_size=3)), max_size=3),
       st.dictionaries(st.sampled_from(["study.speed", "wear.mu", "study.distance", "track.rail_inclination", "track.cant", "x.y",
                                        "mode", "name", "x_axis", "out"]),
                       st.one_of(_leaf, st.lists(_leaf, max_size=3)), max_size=4))
def test_sweep_file_random_content(raw, sweep_keys):
    """The sweep-file parser: a valid sweep or a ConfigError, never another exception."""
    from railwear.study import load_sweep

    raw = dict(raw)
    if sweep_keys:
        raw["sweep"] = sweep_keys
    with tempfile.TemporaryDirectory() as d:
        try:
            spec = load_sweep(raw, out=d)
        except ConfigError as exc:
            assert str(exc)
            return
    for c in spec.cases:
        _assert_no_nan(c.config)

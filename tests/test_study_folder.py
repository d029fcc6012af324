"""One study per folder: the folder lock, refusing to start over a study, the final
stage (figures) before completion, stale temporary files, damaged journals, bad
output folders, and full disks -- each a railwear error that says what to do,
never a silent overwrite or a raw traceback.

All studies here use the cheap synthetic operator (3000 km, ~20 steps, well
under a second each).
"""

from __future__ import annotations

import errno
import os
import pathlib
import signal
import socket
import struct
import subprocess
import sys
import threading

import pytest
from conftest import run_under_file_limit

from railwear.errors import CheckpointError, ConfigError
from railwear.evolution import SyntheticOperator
from railwear.study import CHECKPOINT_NAME, RESULT_NAME, journal_path, load_config, read_results, run_study
from railwear.study import folder as sf


def cfg_of(distance=3000.0, figures=False):
    return load_config({
        "study": {"distance": distance, "speed": "40 m/s", "name": "synthetic"},
        "operator": {"kind": "synthetic", "synthetic": {"n": 121}},
        "integrator": {"method": "rk12", "rtol": 0.05, "atol": 0.02, "first_step": 500.0, "max_step": 3000.0},
        "output": {"figures": figures},
    })


def _killed(cfg, out, fail_after=10):
    """A run of ``cfg`` into ``out`` stopped mid-way (KeyboardInterrupt at an operator evaluation)."""
    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, outdir=out, progress=False, operator=SyntheticOperator(n=121, V=40.0, fail_after=fail_after))
    assert (out / CHECKPOINT_NAME).exists()


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """The uninterrupted run (its result file's bytes are what every other run must give)."""
    return run_study(cfg_of(), outdir=tmp_path_factory.mktemp("ref"), progress=False)


# ---------------------------------------------------------------- the lock

_HOLDER = """
import sys, time
from railwear.study.folder import folder_lock
with folder_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(120)
"""


def test_a_second_run_into_a_locked_folder_names_the_first(tmp_path, ref, capsys):
    """Another process holds the folder: run_study and ``railwear run`` refuse, naming it
    (pid, host, start time); once it is killed (-9: its lock file stays behind, stale)
    the next run takes the lock over and leaves no lock file."""
    from railwear.cli import main

    out = tmp_path / "busy"
    p = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], stdout=subprocess.PIPE)
    try:
        assert p.stdout.readline().strip() == b"held"
        who = f"pid {p.pid} on {socket.gethostname()}, started "
        with pytest.raises(CheckpointError, match="in use by another railwear run") as exc:
            run_study(cfg_of(), outdir=out, progress=False)
        assert who in str(exc.value)
        cfg_path = tmp_path / "study.toml"
        cfg_path.write_text(cfg_of().to_toml())
        assert main(["run", str(cfg_path), "--out", str(out), "--no-progress"]) == 1
        assert who in capsys.readouterr().err
        assert not (out / RESULT_NAME).exists()
    finally:
        p.kill()
        p.wait()
    assert (out / sf.LOCK_NAME).exists()  # the dead holder's lock file
    res = run_study(cfg_of(), outdir=out, progress=False)
    assert res.path.read_bytes() == ref.path.read_bytes()
    assert sorted(x.name for x in out.iterdir()) == [RESULT_NAME, "timings.json"]


def test_lock_is_reentrant_in_its_thread_only(tmp_path, ref):
    """The sweep holds a case folder around run_study, which takes the lock again in the
    same thread; another thread of the process is refused."""
    out = tmp_path / "case"
    seen = []
    with sf.folder_lock(out, wait=True):
        def other():
            try:
                with sf.folder_lock(out):
                    seen.append("entered")
            except CheckpointError as exc:
                seen.append(str(exc))

        t = threading.Thread(target=other)
        t.start()
        t.join()
        res = run_study(cfg_of(), outdir=out, progress=False)
        assert (out / sf.LOCK_NAME).exists()  # still held by the outer block
    assert len(seen) == 1 and f"pid {os.getpid()}" in seen[0]
    assert not (out / sf.LOCK_NAME).exists()
    assert res.path.read_bytes() == ref.path.read_bytes()


# ---------------------------------------------------------------- never start over a study silently

def test_start_over_a_checkpoint_or_a_result_only_when_told(tmp_path, ref):
    out = tmp_path / "s"
    cfg = cfg_of()
    _killed(cfg, out)
    ck = out / CHECKPOINT_NAME
    kept = ck.read_bytes(), journal_path(ck).read_bytes()
    with pytest.raises(CheckpointError, match="checkpoint of this study at") as exc:
        run_study(cfg, outdir=out, progress=False)
    assert "--resume" in str(exc.value) and "--overwrite" in str(exc.value)
    with pytest.raises(CheckpointError, match="checkpoint of another study config.*--overwrite"):
        run_study(cfg_of(distance=4000.0), outdir=out, progress=False)
    with pytest.raises(CheckpointError, match="different study config.*--overwrite"):
        run_study(cfg_of(distance=4000.0), outdir=out, resume=True, progress=False)
    with pytest.raises(ConfigError, match="exclude each other"):
        run_study(cfg, outdir=out, resume=True, overwrite=True, progress=False)
    assert (ck.read_bytes(), journal_path(ck).read_bytes()) == kept  # nothing was touched
    # a damaged checkpoint is not started over either
    ck.write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="cannot be used.*--overwrite"):
        run_study(cfg, outdir=out, progress=False)
    # told: discarded, and the new run is the uninterrupted one
    res = run_study(cfg, outdir=out, overwrite=True, progress=False)
    assert res.path.read_bytes() == ref.path.read_bytes() and not ck.exists()
    # a finished study: refused without a word, returned by resume, redone by overwrite
    with pytest.raises(CheckpointError, match="finished result of this study.*--resume.*--overwrite"):
        run_study(cfg, outdir=out, progress=False)
    with pytest.raises(CheckpointError, match="result of another study.*--overwrite"):
        run_study(cfg_of(distance=4000.0), outdir=out, progress=False)
    assert run_study(cfg, outdir=out, resume=True, progress=False).n_steps == res.n_steps
    assert run_study(cfg, outdir=out, overwrite=True, progress=False).path.read_bytes() == ref.path.read_bytes()


def test_the_run_is_complete_only_after_its_final_stage(tmp_path, ref):
    """A kill inside ``finalize`` (the command line draws the figures there) leaves the
    checkpoint: a plain start is refused, --resume rewrites the same result file and
    runs the final stage again, and only then is the checkpoint removed."""
    out = tmp_path / "f"
    cfg = cfg_of()
    calls = []

    def dies(res):
        calls.append(res.path)
        raise KeyboardInterrupt  # as a kill in the figure stage

    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, outdir=out, progress=False, finalize=dies)
    assert (out / CHECKPOINT_NAME).exists() and read_results(out / RESULT_NAME)["complete"]
    with pytest.raises(CheckpointError, match="final stage .* did not finish.*--resume"):
        run_study(cfg, outdir=out, progress=False)
    op = SyntheticOperator(n=121, V=40.0, fail_after=0)  # no evaluation is needed to finish
    res = run_study(cfg, outdir=out, resume=True, progress=False, operator=op, finalize=calls.append)
    assert len(calls) == 2 and not (out / CHECKPOINT_NAME).exists()
    assert not journal_path(out / CHECKPOINT_NAME).exists()
    assert res.path.read_bytes() == ref.path.read_bytes()
    # "auto" (the sweep's) finishes such a folder too
    with pytest.raises(KeyboardInterrupt):
        run_study(cfg, outdir=tmp_path / "g", progress=False, finalize=dies)
    res = run_study(cfg, outdir=tmp_path / "g", resume="auto", progress=False)
    assert res.path.read_bytes() == ref.path.read_bytes() and not (tmp_path / "g" / CHECKPOINT_NAME).exists()


# ---------------------------------------------------------------- stale temporary files, damaged journals

def test_stale_temporary_files_are_removed_at_the_start(tmp_path, ref):
    out = tmp_path / "t"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    tag = sf.temp_path(out / "x").name.split(".")[2].split("-")[1]  # this host's tag
    names = {
        f".checkpoint.h5.{dead.pid}-{tag}-0123abcd.tmp": False,  # a killed writer of this host
        ".study.h5.0123456789ab.tmp": False,                      # an earlier version's name
        f".study.h5.{os.getpid()}-{tag}-0123abcd.tmp": True,      # a live writer (this process)
        ".study.h5.1-ffffffff-0123abcd.tmp": True,                # another host's, fresh
        "notes.tmp": True, ".other.tmp": True,                    # not the atomic-write pattern
    }
    for n in names:
        (out / n).write_bytes(b"x" * 1000)
    run_study(cfg_of(), outdir=out, progress=False)
    for n, stays in names.items():
        assert (out / n).exists() == stays, n


def test_a_damaged_journal_length_is_not_a_torn_record(tmp_path, ref):
    """Only the last record can be torn: a length field that points past the end of the
    file while complete records follow is damage (CheckpointError), not a torn tail
    that silently drops the committed records after it."""
    out = tmp_path / "j"
    cfg = cfg_of()
    _killed(cfg, out, fail_after=16)
    jr = journal_path(out / CHECKPOINT_NAME)
    good = jr.read_bytes()
    n_steps = read_results(out / CHECKPOINT_NAME)["steps"]["h"].size
    head = struct.Struct("<4sQ")
    starts, pos = [], 0
    while pos < len(good):
        starts.append(pos)
        pos += head.size + head.unpack_from(good, pos)[1] + 32
    assert pos == len(good) and len(starts) >= 4
    for i in (0, 1, len(starts) - 2):
        bad = bytearray(good)
        struct.pack_into("<Q", bad, starts[i] + 4, len(good))  # a length far past the end
        jr.write_bytes(bytes(bad))
        with pytest.raises(CheckpointError, match="points past the end"):
            read_results(out / CHECKPOINT_NAME)
        with pytest.raises(CheckpointError, match="points past the end"):
            run_study(cfg, outdir=out, resume=True, progress=False)
    # the last record's length past the end is what a torn append looks like: one step fewer
    bad = bytearray(good)
    struct.pack_into("<Q", bad, starts[-1] + 4, len(good))
    jr.write_bytes(bytes(bad))
    assert read_results(out / CHECKPOINT_NAME)["steps"]["h"].size == n_steps - 1
    res = run_study(cfg, outdir=out, resume=True, progress=False)
    assert res.path.read_bytes() == ref.path.read_bytes()


# ---------------------------------------------------------------- bad output folders

def test_bad_output_folders_are_railwear_errors(tmp_path, monkeypatch, capsys):
    from railwear.cli import main

    cfg = cfg_of()
    cfg_path = tmp_path / "study.toml"
    cfg_path.write_text(cfg.to_toml())
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    cases = {"": "empty", str(a_file): "not a folder", str(a_file / "sub"): "cannot be created",
             "/proc/railwear-study": "under /proc"}
    for out, what in cases.items():
        with pytest.raises(ConfigError, match=what):
            run_study(cfg, outdir=out, progress=False)
        assert main(["run", str(cfg_path), "--out", out, "--no-progress"]) == 1
        err = capsys.readouterr().err
        assert what in err and "Traceback" not in err
    with pytest.raises(ConfigError, match="study.output_dir"):
        run_study(load_config({**cfg.to_dict(), "study": {**cfg.to_dict()["study"], "output_dir": ""}}),
                  progress=False)
    # read-only: for real where permissions bind (not as root), else as the OS would say it
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):  # root: permissions do not bind
            monkeypatch.setattr(sf.os, "access", lambda p, mode: False)
        with pytest.raises(ConfigError, match="not writable"):
            run_study(cfg, outdir=ro, progress=False)
    finally:
        ro.chmod(0o755)
    assert not any(ro.iterdir())


# ---------------------------------------------------------------- full disks and file-size limits

def _enospc_after(monkeypatch, n_ok):
    """The journal's appends fail with ENOSPC after ``n_ok`` of them, half-written (a torn record)."""
    import railwear.study.results as rs

    count = [0]
    real_open = open

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.fh.close()

        def write(self, data):
            count[0] += 1
            if count[0] > n_ok:
                self.fh.write(data[: len(data) // 2])
                self.fh.flush()
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.fh.name))
            return self.fh.write(data)

        def __getattr__(self, name):
            return getattr(self.fh, name)

    monkeypatch.setattr(rs, "open", lambda *a, **k: Full(real_open(*a, **k)), raising=False)


def test_a_full_disk_says_the_checkpoint_is_valid(tmp_path, monkeypatch, ref):
    cfg = cfg_of()
    out = tmp_path / "full"
    with monkeypatch.context() as m:
        _enospc_after(m, 5)
        with pytest.raises(CheckpointError, match="disk is full") as exc:
            run_study(cfg, outdir=out, progress=False)
    msg = str(exc.value)
    assert "checkpoint.h5 is valid" in msg and "resume with --resume (resume=True) after freeing space" in msg
    res = run_study(cfg, outdir=out, resume=True, progress=False)
    assert res.path.read_bytes() == ref.path.read_bytes()
    # full while writing the result file, or in the final stage (the figures)
    import railwear.study.runner as runner

    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    out = tmp_path / "full2"
    with monkeypatch.context() as m:
        m.setattr(runner, "write_results", full)
        with pytest.raises(CheckpointError, match=r"result file .* disk is full.*valid, at 3000 km.*--resume"):
            run_study(cfg, outdir=out, progress=False)
    with pytest.raises(CheckpointError, match=r"final stage.*disk is full.*is complete.*--resume"):
        run_study(cfg, outdir=out, resume=True, progress=False, finalize=full)
    res = run_study(cfg, outdir=out, resume=True, progress=False, finalize=lambda r: None)
    assert res.path.read_bytes() == ref.path.read_bytes() and not (out / CHECKPOINT_NAME).exists()


@pytest.mark.skipif(not hasattr(signal, "SIGXFSZ"), reason="no file-size limits (RLIMIT_FSIZE) here")
def test_a_file_size_limit_says_the_checkpoint_is_valid(tmp_path, ref):
    """``railwear run`` under ``ulimit -f`` (RLIMIT_FSIZE, 48 KiB: the checkpoint's base fits,
    its journal outgrows it): EFBIG from a real write, exit 1 with a railwear error
    saying the checkpoint is valid; resumed without the limit, the result is the
    uninterrupted one."""
    cfg_path = tmp_path / "study.toml"
    cfg_path.write_text(cfg_of().to_toml())
    out = tmp_path / "limited"
    p = run_under_file_limit(cfg_path, out, 48 * 1024)
    assert p.returncode == 1, p.stderr[-3000:]
    assert "Traceback" not in p.stderr and "file-size limit" in p.stderr
    assert "checkpoint.h5 is valid" in p.stderr and "--resume" in p.stderr
    res = run_study(cfg_of(), outdir=out, resume=True, progress=False)
    assert res.path.read_bytes() == ref.path.read_bytes()
    assert not any(pathlib.Path(out).glob(".*.tmp"))

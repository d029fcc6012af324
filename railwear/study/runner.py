"""The wear study: config -> wear-speed operator -> integration -> result file.

:func:`run_study` runs a study (the built-in default study without a config):
the wheel profile evolves by ``dw/dd = F(d, w)`` (see
:mod:`railwear.evolution`) over the configured running distance; only the
wheel wears, the rail stays new. After every accepted step the runner commits
a checkpoint into the output folder (:class:`railwear.study.Checkpoint`:
``checkpoint.h5``, written atomically once, plus one appended, checksummed
record per step in ``checkpoint.h5.journal``, so the bytes written per step
stay constant); ``resume=True`` continues from it and ends with the same
result as an uninterrupted run (bit-identical on the CPU: every stage is
deterministic and the checkpoint holds the complete integrator state). At the
end it writes ``study.h5`` (see :mod:`railwear.study.results`) and
``timings.json`` (wall time per stage, not part of the result), every file
atomically (temporary file + ``os.replace``). The result records every
operator evaluation (``evaluations/*``: its distance, its role -- an accepted
state's, a stage of an accepted step, a rejected trial's --, the convergence
of its time mean and its line power), the operator's uniqueness checks at the
study's start and end (``checks/uniqueness/*``, each run once) and, in its
messages, the config's averaging warnings and every
:class:`railwear.RailwearWarning` of the run. It draws no figure: the
command line (``railwear run``) draws them from the result file
(:mod:`railwear.plots`), as the run's ``finalize`` stage.

One study per folder (:mod:`railwear.study.folder`): the output folder is
locked for the whole run; a run that would start over a checkpoint or a
result file refuses unless told (``resume=True`` or ``overwrite=True``); the
temporary files of killed writes are removed at the start. The run is
complete when ``study.h5`` says so and no checkpoint is beside it: the
checkpoint is removed only after ``finalize`` (the figures), so a kill at any
moment leaves a folder from which ``resume=True`` ends with the complete
result (and figures). A failed write (full disk, file-size limit) raises a
:class:`railwear.CheckpointError` saying whether the checkpoint left is valid.
"""

from __future__ import annotations

import functools
import json
import os
import pathlib
import sys
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from .._timing import timed
from ..errors import CheckpointError, ConfigError, ConvergenceError, RailwearWarning, StepSizeError
from ..evolution import cell_weights, mean_sides, worn_volume
from .build import build_integrator, build_operator
from .checkpoint import Checkpoint, failed_writes, journal_path, load_checkpoint, march
from .config import load_config
from .folder import clean_temp_files, folder_lock, output_folder
from .rail_study import (RAIL_CHECKPOINT_NAME, RAIL_RESULT_NAME, RailResults, rail_folder, read_rail_results,
                         remove_rail_checkpoint, run_rail_part)
from .reading import StudyResults, parted_means, read_results
from .results import History, atomic_write_text, write_results
from .settings import AveragingWarning, averaging_warnings

__all__ = ["run_study", "StudyResult", "RESULT_NAME",
           "CHECKPOINT_NAME", "MMAP_THRESHOLD"]

RESULT_NAME = "study.h5"
CHECKPOINT_NAME = "checkpoint.h5"
TIMINGS_NAME = "timings.json"

#: fixed glibc mmap threshold [bytes] set by :func:`_bound_c_heap` (glibc's static default)
MMAP_THRESHOLD = 128 * 1024
_libc = None


def _glibc():
    global _libc
    if _libc is None:
        _libc = False
        try:
            import ctypes
            import ctypes.util

            lib = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            lib.malloc_trim.argtypes, lib.malloc_trim.restype = [ctypes.c_size_t], ctypes.c_int
            lib.mallopt.argtypes, lib.mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
            _libc = lib
        except (OSError, AttributeError):  # not glibc
            pass
    return _libc


def _bound_c_heap(start: bool = False) -> None:
    """Keep the resident size of a long study flat (glibc; a no-op elsewhere).

    What grew (measured with benchmarks/long_run.py and glibc's ``mallinfo2``):
    neither the Python heap (tracemalloc) nor the C memory in use (constant,
    ~34 MB), but free memory that glibc keeps in its heap. Every operator
    evaluation allocates and frees NumPy/Warp host arrays of 0.1-10 MB whose
    sizes change with the worn profile; glibc's *dynamic* mmap threshold rises
    to the size of the largest freed block, so these arrays move from mmap
    (returned to the OS on free) into the heap, which fragments and grows
    with every new set of sizes. ``start``: fix the threshold at
    :data:`MMAP_THRESHOLD` (``mallopt(M_MMAP_THRESHOLD)``, which also stops
    the dynamic adjustment; skipped when ``MALLOC_MMAP_THRESHOLD_`` is set in
    the environment). After each step: ``malloc_trim(0)`` returns the free
    pages. Process-wide allocator settings; no result changes.
    """
    lib = _glibc()
    if not lib:
        return
    if start:
        if "MALLOC_MMAP_THRESHOLD_" not in os.environ:
            lib.mallopt(-3, int(MMAP_THRESHOLD))  # M_MMAP_THRESHOLD
    else:
        lib.malloc_trim(0)


@dataclass(frozen=True, eq=False)
class StudyResult:
    """A finished study.

    Attributes
    ----------
    path : pathlib.Path
        The HDF5 result file (:func:`railwear.study.read_results`).
    outdir : pathlib.Path
        The output folder.
    distance : float
        Final running distance [m] (0 for a rail study alone: its traffic is in ``rail.h5``).
    max_wear : float
        Largest wear depth of the final profile [m] (of the rail for a rail study alone).
    n_steps, n_evals, n_rejected : int
        Accepted steps, operator evaluations and rejected trial steps (of the wheel study; of
        the rail study for a rail study alone, whose counters ``rail.h5`` keeps), counted from
        the study's start (a resumed study's included).
    wall_time : float
        Wall time of the call [s].
    timings : dict
        Wall time per stage {name: s} (empty for a study found finished).
    """

    path: pathlib.Path
    outdir: pathlib.Path
    distance: float
    max_wear: float
    n_steps: int
    n_evals: int
    n_rejected: int
    wall_time: float
    timings: dict = field(default_factory=dict)
    rail_path: pathlib.Path | None = None

    def read(self) -> StudyResults | RailResults:
        """The result file's contents (:func:`railwear.study.read_results`; for a rail study alone,
        :func:`railwear.study.read_rail_results`)."""
        if self.path.name == RAIL_RESULT_NAME:
            return read_rail_results(self.path)
        return read_results(self.path)

    def read_rail(self) -> RailResults | None:
        """The rail study's contents (``study.wear = "rail"`` or ``"both"``), else None."""
        return None if self.rail_path is None else read_rail_results(self.rail_path)

    def parted_means(self) -> list:
        """The uniqueness checks whose means parted, in words (:func:`railwear.study.parted_means`;
        empty for a rail study alone, which runs no such check)."""
        if self.path.name == RAIL_RESULT_NAME:
            return []
        return parted_means(self.read())


def _reference_arrays(op):
    ref = {}
    wheel = getattr(op, "wheel", None)
    rail = getattr(op, "rail", None)
    rail = rail[1] if isinstance(rail, tuple) else rail    # rails of their own: the right one
    if wheel is not None:
        ref["wheel_y"], ref["wheel_z"] = wheel.y, wheel.z
        left = (getattr(op, "new_wheels", None) or (wheel,))[0]
        if left is not wheel:   # study.wheels = "each" with a new left wheel of its own
            ref["wheel_left_y"], ref["wheel_left_z"] = left.y, left.z
    if rail is not None:
        ref["rail_y"], ref["rail_z"] = rail.y, rail.z
    return ref


def _summary(hist, state, cfg, op):
    w = mean_sides(state.w, hist.s.size)                  # study.wheels = "each": of the mean wheel
    vol = worn_volume(hist.s, w, op.circumference)
    out = {"distance_m": float(state.distance), "max_wear_m": float(np.max(state.w)), "worn_volume_m3": vol,
           "n_steps": int(state.n_steps), "n_evals": int(state.n_evals), "n_rejected": int(state.n_rejected),
           "method": cfg["integrator"]["method"], "wear_law": cfg["wear"]["law"]}
    if hist.energy is not None:
        out["dissipated_energy_J"] = float(op.circumference * np.dot(cell_weights(hist.s),
                                                                     mean_sides(hist.energy, hist.s.size)))
    return out


def _same_distance(a, b) -> bool:
    """The operator's test of a check distance (``WearOperator.uniqueness_at``)."""
    return abs(float(a) - float(b)) <= 1e-9 * max(1.0, abs(float(b)))


class _Recorder:
    """The operator as the integrator sees it: every evaluation gets its row in
    ``hist.evaluations`` (:meth:`History.add_evaluation`, from the operator's
    ``evaluation_log`` entry when it keeps one) and its :class:`railwear.RailwearWarning`
    in ``hist.messages``; the operator's uniqueness check (``uniqueness_at``) runs once per
    distance, on the evaluation of the accepted state there: in the evaluations at the
    states, and in the stages of a step only when the last one becomes the next state's
    (an FSAL method), never in a stage that only predicts (rk12 and Heun evaluate a stage
    at the final distance before the final state). The profile's diagnostics
    (``WearOperator.diagnose``) run in the same evaluations only: the history records them
    at the states."""

    def __init__(self, op, hist, fsal):
        self.op, self.hist, self.fsal = op, hist, bool(fsal)
        self.checks = tuple(getattr(op, "uniqueness_at", None) or ())
        self.in_step = False
        self.open = []  # (row, Evaluation) of the evaluations whose role is not known yet
        self._registry = {}  # of the warnings shown again: each text once, as the warnings module would

    def __getattr__(self, name):
        if name == "op":  # not set yet (a copy being made)
            raise AttributeError(name)
        return getattr(self.op, name)

    def _pending(self):
        done = [d for d, info in zip(self.hist.distance, self.hist.info)
                if np.isfinite(np.asarray(info.get("uniqueness_spread", np.nan), dtype=np.float64)).all()]
        return tuple(x for x in self.checks if not any(_same_distance(d, x) for d in done))

    def evaluate(self, d, w):
        log = getattr(self.op, "evaluation_log", None)
        n_log = len(log) if log is not None else 0
        may_be_state = not self.in_step or self.fsal
        if self.checks:
            self.op.uniqueness_at = self._pending() if may_be_state else ()
        diagnose = getattr(self.op, "diagnose", None)
        if diagnose is not None:
            self.op.diagnose = may_be_state
        caught = []
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                ev = self.op.evaluate(d, w)
        except ConvergenceError as exc:
            if self.in_step:  # a failed trial (the integrator retries shorter): its evaluations are rejected
                self.hist.add_message(f"d={float(d):.6g} m: trial evaluation failed, step retried shorter: {exc}")
                self._settle(["rejected"] * len(self.open))
            raise
        finally:
            if self.checks:
                self.op.uniqueness_at = self.checks
            if diagnose is not None:
                self.op.diagnose = diagnose
            for wr in caught:  # into the record, then shown as they would have been
                if issubclass(wr.category, RailwearWarning):
                    self.hist.add_message(f"d={float(d):.6g} m: {wr.category.__name__}: {wr.message}")
                warnings.warn_explicit(wr.message, wr.category, wr.filename, wr.lineno, registry=self._registry)
        entry = log[-1] if log is not None and len(log) == n_log + 1 else None
        self.open.append((self.hist.add_evaluation(d, ev, entry), ev))
        return ev

    def ensure_f0(self, integ, state):
        """``integ.ensure_f0``: an evaluation made here is the state's."""
        integ.ensure_f0(self, state)
        self._settle(["state"] * len(self.open))

    def step(self, integ, state, d_end):
        """``integ.step``; the evaluations of the rejected trials (as many per trial as in the
        accepted one), the accepted step's stages and the next state's (FSAL) are told apart
        (those before a trial the operator failed in are settled as rejected when it fails)."""
        self.in_step = True
        try:
            out = integ.step(self, state, d_end)
        except StepSizeError:
            self._settle(["rejected"] * len(self.open))
            raise
        finally:
            self.in_step = False
        n, k = len(self.open), out.rejected - out.failed_trials + 1   # the trials after the last failed one
        roles = (["rejected"] * (n - n // k) + ["stage"] * (n // k)) if n % k == 0 else ["unknown"] * n
        if n and out.state.f0 is self.open[-1][1]:
            roles[-1] = "state"
        self._settle(roles)
        return out

    def _settle(self, roles):
        self.hist.set_roles([i for i, _ in self.open], roles)
        self.open = []


def run_study(config=None, *, outdir=None, resume=False, overwrite=False, device=None, progress=True,
              operator=None, bound_heap=False, finalize=None) -> StudyResult:
    """Run a wear study; returns a :class:`StudyResult` (``.path`` of the HDF5 result file).

    Parameters
    ----------
    config : path, dict, StudyConfig or None
        The study config (None: the default study). Validated before any
        computation (:class:`railwear.ConfigError` names a bad key).
    outdir : path, optional
        Output folder (default: ``study.output_dir`` of the config). Checked
        before any computation (:func:`railwear.study.folder.output_folder`:
        not ``""``, not a file, not under ``/proc``, writable) and locked for
        the whole call: a second run into the same folder raises
        :class:`railwear.CheckpointError` naming the running one.
    resume : bool or "auto"
        ``True``: continue from ``outdir/checkpoint.h5`` (a finished study is
        returned as is; one whose ``finalize`` did not end is finished). A
        damaged checkpoint, one of another config, or nothing to resume raises
        :class:`railwear.CheckpointError`; nothing is restarted silently.
        ``False``: start from the beginning, which a folder that holds a
        checkpoint or a result file refuses (:class:`railwear.CheckpointError`
        saying which it holds) unless ``overwrite``. ``"auto"``: resume when a
        valid checkpoint of this config is there, return a complete result
        file of this config as is, else start from the beginning (a damaged
        or foreign checkpoint is replaced, with a warning; sweeps use this).
    overwrite : bool
        With ``resume=False``: discard the checkpoint, result and timings
        files the folder holds and start again (figures are replaced when drawn).
    device : str, optional
        Warp device of the kernel stages (None: Warp's default device).
    progress : bool
        Show a tqdm progress bar (distance, step size, maximum wear depth).
    operator : optional
        A wear-speed operator to use instead of the one the config builds
        (tests, extensions); it must have ``evaluate``, ``s``, ``V`` and
        ``circumference``.
    bound_heap : bool
        Keep the C heap of a long study from growing (glibc only, a no-op
        elsewhere; see :func:`_bound_c_heap`): process-wide allocator
        settings, so off by default; ``railwear run`` turns it on.
    finalize : callable, optional
        ``finalize(result)``: the last stage of the run (``railwear run``
        draws the figures here), called with the :class:`StudyResult` once
        the result file is written, under the folder lock. The checkpoint is
        removed only after it returns, so a run killed (or failing) inside
        it is not complete: ``resume=True`` rewrites the same result file
        and calls it again.

    Returns
    -------
    StudyResult
        The result file ``study.h5`` and ``timings.json`` are in ``outdir``;
        no figure is drawn (``railwear run`` and :mod:`railwear.plots` draw them).

    Notes
    -----
    A full disk (ENOSPC), an exceeded quota or file-size limit (EFBIG) or
    another failed write raises :class:`railwear.CheckpointError` saying
    whether a valid checkpoint is left (then: resume after freeing space).
    """
    t_start = time.perf_counter()
    cfg = load_config(config)
    resume = False if resume is None else resume
    if resume not in (True, False, "auto"):
        raise ConfigError(f"resume must be True, False or 'auto', got {resume!r}")
    if overwrite and resume:
        raise ConfigError("resume and overwrite exclude each other: resume continues the checkpoint of the "
                          "output folder, overwrite discards it")
    if outdir is None:
        outdir = cfg.output_dir() if str(cfg["study"]["output_dir"]).strip() else ""
    out = output_folder(outdir)
    with folder_lock(out):
        _tidy(out)
        wear = cfg["study"]["wear"]
        if wear == "rail":
            return _run_rail_only(cfg, out, resume, overwrite, device, progress, finalize, t_start)
        if wear == "wheel":
            return _run_locked(cfg, out, resume, overwrite, device, progress, operator, bound_heap, finalize,
                               t_start)
        # "both": the rail study under the worn wheels is the wheel study's last stage (before its
        # figures), so that a run killed inside it is resumed there (from the rail study's checkpoint)
        rail_path = out / RAIL_RESULT_NAME
        rail_mode = rail_folder(cfg, out, resume, overwrite)

        def both(res):
            run_rail_part(cfg, out, device=device, progress=progress, wheel_result=res.path,
                          resume=rail_mode != "start")
            if finalize is not None:
                finalize(replace(res, rail_path=rail_path))
            remove_rail_checkpoint(out)

        res = _run_locked(cfg, out, resume, overwrite, device, progress, operator, bound_heap, both, t_start)
        return replace(res, rail_path=rail_path if rail_path.exists() else None)


def _run_rail_only(cfg, out, resume, overwrite, device, progress, finalize, t_start):
    """``study.wear = "rail"``: the rail study alone (:mod:`railwear.study.rail_study`), checkpointed
    as the wheel study is (``rail_checkpoint.h5``, removed after ``finalize``); the folder rules are
    the wheel study's (:func:`railwear.study.rail_study.rail_folder`)."""
    path = out / RAIL_RESULT_NAME
    mode = rail_folder(cfg, out, resume, overwrite)
    if mode == "start" and resume is True:
        raise CheckpointError(f"nothing to resume in {out} (no {RAIL_CHECKPOINT_NAME}); run without --resume")
    done = mode == "done"
    if not done:
        run_rail_part(cfg, out, device=device, progress=progress, resume=mode == "resume")
    r = read_rail_results(path)
    if r.n_evals is None:   # a result file of an earlier version, which did not keep the counters
        raise CheckpointError(f"{path} does not record its steps and operator evaluations (a file of an earlier "
                              "version): run with --overwrite (overwrite=True) to compute it again")
    res = StudyResult(path=path, outdir=out, distance=0.0, max_wear=float(np.max(r.w[-1])) if r.w.size else 0.0,
                      n_steps=r.n_steps, n_evals=r.n_evals, n_rejected=r.n_rejected,
                      wall_time=time.perf_counter() - t_start,
                      timings={} if done else {"wall_total_s": time.perf_counter() - t_start}, rail_path=path)
    if finalize is not None and not done:
        with failed_writes(out, out / RAIL_CHECKPOINT_NAME, "the final stage's files (figures)",
                           done=RAIL_RESULT_NAME):
            finalize(res)
    remove_rail_checkpoint(out)  # after the final stage: a run killed in it is resumed there
    return res


def _tidy(out):
    """Temporary files of killed atomic writes (in the folder and in its figure subfolders), and a journal
    whose base is gone (never read), are removed."""
    clean_temp_files(out)
    for sub in out.iterdir():
        if sub.is_dir() and not sub.is_symlink():
            clean_temp_files(sub)
    ckpt = out / CHECKPOINT_NAME
    if not ckpt.exists():
        journal_path(ckpt).unlink(missing_ok=True)


def _run_locked(cfg, out, resume, overwrite, device, progress, operator, bound_heap, finalize, t_start):
    ckpt = out / CHECKPOINT_NAME
    result_path = out / RESULT_NAME
    D = cfg.si("study", "distance")
    if resume == "auto":
        resume = _auto_resume(ckpt, result_path, cfg)
        if resume == "done":
            return _result_from_file(result_path, out, time.perf_counter() - t_start)
    elif resume and not ckpt.exists():
        if result_path.exists():
            r = read_results(result_path)
            if r.config_digest != cfg.digest:
                raise CheckpointError(f"{result_path} belongs to a different config; run with --overwrite "
                                      "(overwrite=True) to replace it, or choose another output folder")
            if r.complete:
                return _result_from_file(result_path, out, time.perf_counter() - t_start)
        raise CheckpointError(f"nothing to resume in {out} (no {CHECKPOINT_NAME}); run without --resume")
    elif not resume:
        _fresh_start(out, ckpt, result_path, cfg, D, overwrite)

    if bound_heap:
        _bound_c_heap(start=True)
    op = operator if operator is not None else build_operator(cfg, device)
    s = np.asarray(op.s, dtype=np.float64)
    n_state = int(getattr(op, "n_state", s.size))   # 2 n with study.wheels = "each": both wheels' depths
    integ = build_integrator(cfg, s)
    disk = functools.partial(failed_writes, out, ckpt)
    if resume:
        with disk("the checkpoint"):
            checkpoint, state, hist = Checkpoint.open(ckpt, cfg, s=s)
    else:
        checkpoint = Checkpoint(ckpt, cfg)
        state = integ.initial_state(np.zeros(n_state))
        hist = History(s=s, circumference=float(op.circumference), V=float(op.V), reference=_reference_arrays(op),
                       contact_y=getattr(op, "contact_y", None))
        for msg in averaging_warnings(cfg.values):  # legal but untrustworthy settings (warned by load_config)
            hist.add_message(f"config: {AveragingWarning.__name__}: {msg}")
    n_steps0 = state.n_steps
    rec = _Recorder(op, hist, fsal=getattr(integ, "fsal", False))

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=D / 1e3, unit="km", desc="wear study", initial=state.distance / 1e3, file=sys.stderr,
                   mininterval=1.0,
                   bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} km [{elapsed}<{remaining}{postfix}]")
    spent = {"steps": 0.0}   # wall time [s] in the operator's evaluations and the integrator's steps

    def in_steps(fn):
        def run(*args):
            with timed(spent, "steps"):
                return fn(*args)
        return run

    def after(step):
        if bound_heap:
            _bound_c_heap()
        if bar is not None:
            bar.update(step.h / 1e3)
            bar.set_postfix_str(f"step {step.h / 1e3:.0f} km, max wear {np.max(step.state.w) * 1e3:.3f} mm, "
                                f"{step.state.n_evals} F evals")

    try:
        state = march(state, D, hist=hist, checkpoint=checkpoint, disk=disk, what="the checkpoint",
                      first=in_steps(lambda st: rec.ensure_f0(integ, st)),
                      step=in_steps(lambda st, end: rec.step(integ, st, end)), after=after)
    finally:
        if bar is not None:
            bar.close()
    summary = _summary(hist, state, cfg, op)
    wall = time.perf_counter() - t_start
    timings = {"wall_total_s": wall, "operator_and_steps_s": spent["steps"]}
    timings.update({f"{k}_s": v for k, v in getattr(op, "timings", {}).items()})
    timings["n_evals_this_run"] = int(getattr(op, "n_evals", 0))
    with disk("the result file"):
        if finalize is not None:  # the final state with its evaluation: resuming the final stage evaluates nothing
            checkpoint.commit(hist, state)
        write_results(result_path, hist, cfg, state=state, complete=True, summary=summary)
        if state.n_steps > n_steps0 or not (out / TIMINGS_NAME).exists():  # a resume that only finishes keeps them
            atomic_write_text(out / TIMINGS_NAME, json.dumps(timings, indent=2))
    res = StudyResult(path=result_path, outdir=out, distance=summary["distance_m"], max_wear=summary["max_wear_m"],
                      n_steps=summary["n_steps"], n_evals=summary["n_evals"], n_rejected=summary["n_rejected"],
                      wall_time=wall, timings=timings)
    if finalize is not None:
        with disk("the final stage's files (figures)", done=RESULT_NAME):
            finalize(res)
    checkpoint.remove()  # the complete result file holds the final state: the run is complete
    return res


def _fresh_start(out, ckpt, result_path, cfg, D, overwrite):
    """``resume=False``: refuse a folder that holds a checkpoint or a result file, or clear it (``overwrite``)."""
    held = [p for p in (ckpt, result_path) if p.exists()]
    if not held:
        return
    if overwrite:
        for p in (ckpt, journal_path(ckpt), result_path, out / TIMINGS_NAME):
            p.unlink(missing_ok=True)
        return
    both = "--resume (resume=True) {}, or --overwrite (overwrite=True) {}"
    elsewhere = "; or choose another output folder"
    if ckpt.exists():
        try:
            state, _ = load_checkpoint(ckpt, cfg)
        except CheckpointError as exc:
            what = ("a checkpoint of another study config" if "different study config" in str(exc)
                    else f"a checkpoint that cannot be used ({exc})")
            raise CheckpointError(f"{out} holds {what}: --overwrite (overwrite=True) discards it{elsewhere}") from exc
        if state.distance >= D:
            raise CheckpointError(f"{out} holds this study computed to its end, but its final stage (the figures) "
                                  "did not finish: " + both.format("finishes it", "runs it again from the start"))
        raise CheckpointError(f"{out} holds a checkpoint of this study at {state.distance / 1e3:.6g} of "
                              f"{D / 1e3:.6g} km (a run that stopped before its end): "
                              + both.format("continues it", "discards it and starts again"))
    try:
        r = read_results(result_path)
    except CheckpointError as exc:
        raise CheckpointError(f"{out} holds a result file that cannot be read ({exc}): --overwrite "
                              f"(overwrite=True) replaces it{elsewhere}") from exc
    if r.complete and r.config_digest == cfg.digest:
        raise CheckpointError(f"{out} holds the finished result of this study: "
                              + both.format("returns it as it is", "runs it again"))
    raise CheckpointError(f"{out} holds the result of another study: --overwrite (overwrite=True) replaces "
                          f"it{elsewhere}")


def _auto_resume(ckpt, result_path, cfg):
    """``resume="auto"``: True (a valid checkpoint of this config), "done" (a complete
    result of this config and no checkpoint) or False (start from the beginning)."""
    if ckpt.exists():
        try:
            load_checkpoint(ckpt, cfg)
            return True
        except CheckpointError as exc:
            warnings.warn(f"starting the study again: {exc}", RuntimeWarning, stacklevel=3)
            return False
    if result_path.exists():
        try:
            r = read_results(result_path)
        except CheckpointError as exc:
            warnings.warn(f"starting the study again: {exc}", RuntimeWarning, stacklevel=3)
            return False
        if r.complete and r.config_digest == cfg.digest:
            return "done"
    return False


def _result_from_file(path, out, wall):
    a = read_results(path).summary
    return StudyResult(path=path, outdir=out, distance=float(a["distance_m"]), max_wear=float(a["max_wear_m"]),
                       n_steps=int(a["n_steps"]), n_evals=int(a["n_evals"]), n_rejected=int(a["n_rejected"]),
                       wall_time=wall)

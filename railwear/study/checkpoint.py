"""The study's incremental checkpoint: a base result file plus an append-only journal.

The base is a file of the result layout (:mod:`railwear.study.results`),
written atomically, with the attribute ``journal_id``. ``<name>.journal`` next
to it holds one record per commit (an accepted step): magic ``RWJ1``, the
payload length (little-endian uint64), the payload (an ``.npz`` archive of the
history rows, steps, operator evaluations and messages added since the
previous record, plus the whole integrator state) and its SHA-256, the commit
marker. :func:`railwear.study.read_results` and :func:`load_checkpoint` apply
the committed records, so a checkpoint reads like a full file; a torn last
record (a kill mid-append) was never committed and is not seen. Only the last
record can be torn: other damage is a :class:`railwear.CheckpointError`.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import json
import pathlib
import struct
import uuid

import numpy as np

from ..errors import CheckpointError, StepSizeError
from ..evolution import Evaluation, IntegratorState
from .results import EVALUATION_FIELDS, History, _collect, _state_arrays, append_bytes, read_base, write_results

__all__ = ["Checkpoint", "load_checkpoint", "journal_path", "failed_writes", "march", "DISK_FULL"]

#: a journal record: magic, payload length (little-endian uint64), payload (an ``.npz`` archive), SHA-256 of it
_JMAGIC = b"RWJ1"
_JHEAD = struct.Struct("<4sQ")
_JDIGEST = 32


def journal_path(path) -> pathlib.Path:
    """The journal of the checkpoint ``path``: ``<name>.journal`` next to it."""
    path = pathlib.Path(path)
    return path.with_name(path.name + ".journal")


def _marks(hist: History) -> tuple:
    """How far ``hist`` is committed: (records, steps, messages, evaluation rows)."""
    return hist.n_rec, len(hist.h), len(hist.messages), len(hist.evaluations)


def _state_of(st: dict) -> IntegratorState:
    """The integrator state of the ``state/*`` arrays of a file or a journal record (prefix removed)."""
    f0 = None
    if "f0/rate" in st:
        info = {k[len("f0/info/"):]: (np.array(v) if np.ndim(v) else float(v)) for k, v in st.items()
                if k.startswith("f0/info/")}
        for k, v in st.items():
            if k.startswith("f0/info_str/"):
                v = v.item() if isinstance(v, np.ndarray) else v  # a 0-d array from an .npz, bytes from HDF5
                info[k[len("f0/info_str/"):]] = v.decode() if isinstance(v, bytes) else str(v)
        f0 = Evaluation(rate=np.array(st["f0/rate"]), energy_rate=st.get("f0/energy_rate"), power=st.get("f0/power"),
                        info=info)
    return IntegratorState(distance=float(st["distance"]), w=np.array(st["w"], dtype=np.float64), h=float(st["h"]),
                           n_steps=int(st["n_steps"]), n_evals=int(st["n_evals"]), n_rejected=int(st["n_rejected"]),
                           err_prev=float(st["err_prev"]), f0=f0)


def _state_history(path, attrs, data, *, s=None):
    """The integrator state and the :class:`History` held by a file's datasets."""
    try:
        state = _state_of({k[len("state/"):]: v for k, v in data.items() if k.startswith("state/")})
        ref_s = data["reference/s"]
        if s is not None and (ref_s.shape != np.shape(s) or not np.array_equal(ref_s, s)):
            raise CheckpointError(f"{path}: the reference grid differs from this study's profile (its arc-length grid)")
        hist = History(s=ref_s, circumference=float(attrs["circumference_m"]), V=float(attrs["speed_m_s"]))
        hist.reference = {k.split("/", 1)[1]: v for k, v in data.items()
                          if k.startswith("reference/") and k != "reference/s"}
        hist.contact_y = data.get("history/contact_y")
        n_rec = data["history/distance"].size
        hist.distance = [float(x) for x in data["history/distance"]]
        for name in ("w", "power"):  # study.wheels = "each": the state holds both wheels (history/<name>_sides)
            rows = np.asarray(data.get(f"history/{name}_sides", data[f"history/{name}"]))
            setattr(hist, name, [np.array(r) for r in rows.reshape(n_rec, -1)])
        hist.n_evals = [int(x) for x in data["history/n_evals"]]
        infos = {k.rsplit("/", 1)[1]: v for k, v in data.items() if k.startswith("history/info/")}
        hist.info = [{k: np.array(v[i]) for k, v in infos.items()} for i in range(n_rec)]
        hist.h = [float(x) for x in data["steps/h"]]
        hist.err = [float(x) for x in data["steps/err"]]
        hist.rejected = [int(x) for x in data["steps/rejected"]]
        hist.step_distance = [float(x) for x in data["steps/distance"]]
        e = np.asarray(data.get("energy_sides", data["energy"])).reshape(-1)  # "each": both wheels' energy
        hist.energy = None if np.all(np.isnan(e)) else np.array(e)
        hist.messages = json.loads(attrs.get("messages_json", "[]"))
        if "evaluations/distance" in data:  # absent from files of earlier versions
            cols = np.column_stack([np.asarray(data[f"evaluations/{k}"], dtype=np.float64)
                                    for k in EVALUATION_FIELDS])
            hist.evaluations = [row for row in cols]
    except CheckpointError:
        raise
    except Exception as exc:
        raise CheckpointError(f"{path} is incomplete or inconsistent ({type(exc).__name__}: {exc})") from exc
    return state, hist


def load_checkpoint(path, cfg, *, s=None):
    """Load a checkpoint written by the study runner: ``(state, history)`` (journal records applied).

    Raises :class:`CheckpointError` when the file is unreadable, damaged, or
    was written for a different config (digest mismatch).
    """
    attrs, data = read_base(path)
    if attrs.get("config_digest") != cfg.digest:
        raise CheckpointError(f"{path} belongs to a different study config (digest mismatch); use the config it "
                              "was written with, or discard it with --overwrite (overwrite=True), or choose "
                              "another output folder")
    state, hist = _state_history(path, attrs, data, s=s)
    if attrs.get("journal_id"):
        state, hist, _ = _apply_journal(path, attrs, state, hist)
    return state, hist


def _encode_delta(hist: History, state, marks, journal_id: str, seq: int) -> bytes:
    """What changed in ``hist`` since ``marks`` = (records, steps, messages, evaluation rows), plus the
    whole state."""
    n_rec0, n_steps0, n_msg0, n_ev0 = marks
    arrays = {"meta/journal_id": np.str_(journal_id), "meta/seq": np.int64(seq),
              "meta/marks": np.asarray(marks[:3], dtype=np.int64)}
    for j, i in enumerate(range(n_rec0, hist.n_rec)):
        arrays[f"rec/{j}/distance"] = np.float64(hist.distance[i])
        arrays[f"rec/{j}/w"] = np.asarray(hist.w[i], dtype=np.float64)
        arrays[f"rec/{j}/power"] = np.asarray(hist.power[i], dtype=np.float64)
        arrays[f"rec/{j}/n_evals"] = np.int64(hist.n_evals[i])
        for k, v in hist.info[i].items():
            arrays[f"rec/{j}/info/{k}"] = np.asarray(v, dtype=np.float64)
    arrays["meta/n_rec"] = np.int64(hist.n_rec - n_rec0)
    arrays["steps/h"] = np.asarray(hist.h[n_steps0:], dtype=np.float64)
    arrays["steps/err"] = np.asarray(hist.err[n_steps0:], dtype=np.float64)
    arrays["steps/rejected"] = np.asarray(hist.rejected[n_steps0:], dtype=np.int64)
    arrays["steps/distance"] = np.asarray(hist.step_distance[n_steps0:], dtype=np.float64)
    if hist.energy is not None:
        arrays["energy"] = np.asarray(hist.energy, dtype=np.float64)
    arrays["messages"] = np.asarray(hist.messages[n_msg0:], dtype=np.str_)
    # the operator evaluations since the previous record (one row each, EVALUATION_FIELDS)
    arrays["meta/eval_mark"] = np.int64(n_ev0)
    arrays["evals/rows"] = np.asarray(hist.evaluations[n_ev0:], dtype=np.float64).reshape(-1, len(EVALUATION_FIELDS))
    for k, v in _state_arrays(state).items():
        arrays[f"state/{k}"] = v
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    payload = buf.getvalue()
    return _JHEAD.pack(_JMAGIC, len(payload)) + payload + hashlib.sha256(payload).digest()


def _record_after(raw: bytes, start: int) -> bool:
    """Whether a complete record with a matching digest begins anywhere in ``raw[start:]``
    (then a record that seems to run past the end of the file is damage, not a torn last record)."""
    i = raw.find(_JMAGIC, start)
    while i >= 0 and len(raw) - i >= _JHEAD.size + _JDIGEST:
        size = _JHEAD.unpack_from(raw, i)[1]
        end = i + _JHEAD.size + size + _JDIGEST
        if end <= len(raw) and hashlib.sha256(raw[i + _JHEAD.size:end - _JDIGEST]).digest() == raw[end - _JDIGEST:end]:
            return True
        i = raw.find(_JMAGIC, i + 1)
    return False


def _apply_journal(path, attrs, state, hist):
    """Apply the committed records of the journal of checkpoint ``path`` to ``(state, hist)``.

    A record counts once it is complete and its SHA-256 matches (the commit
    marker); a torn last record (a writer killed mid-append) is ignored, and so
    are records of an earlier base file (another ``journal_id``: a journal
    left by a kill between replacing the base and removing the old journal).
    A complete record whose digest does not match is damage:
    :class:`CheckpointError`; so is a record that runs past the end of the
    file while a complete record follows it (a damaged length field: only the
    last record can be torn). Returns ``(state, hist, n_records_applied)``.
    """
    jpath = journal_path(path)
    try:
        raw = jpath.read_bytes()
    except FileNotFoundError:
        return state, hist, 0
    except OSError as exc:
        raise CheckpointError(f"{jpath} cannot be read ({exc})") from exc
    jid = str(attrs["journal_id"])
    base = pathlib.Path(path).name
    pos, n = 0, 0
    while len(raw) - pos >= _JHEAD.size:
        magic, size = _JHEAD.unpack_from(raw, pos)
        end = pos + _JHEAD.size + size + _JDIGEST
        if magic != _JMAGIC:
            raise CheckpointError(f"{jpath} is damaged at byte {pos} (no record header); delete it to resume "
                                  f"from {base} alone (the steps after it are run again)")
        if end > len(raw):
            if _record_after(raw, pos + _JHEAD.size):
                raise CheckpointError(f"{jpath} is damaged at byte {pos} (the length of record {n} points past "
                                      "the end of the file, but committed records follow); delete it to resume "
                                      f"from {base} alone (the steps after it are run again)")
            break  # torn last record (a kill mid-append): never committed
        payload = raw[pos + _JHEAD.size:end - _JDIGEST]
        if hashlib.sha256(payload).digest() != raw[end - _JDIGEST:end]:
            raise CheckpointError(f"{jpath} fails its checksum at record {n} (damaged or edited); delete it to "
                                  f"resume from {base} alone (the steps after it are run again)")
        try:
            z = dict(np.load(io.BytesIO(payload), allow_pickle=False))
        except Exception as exc:
            raise CheckpointError(f"{jpath}: record {n} cannot be decoded ({exc})") from exc
        if str(z["meta/journal_id"]) != jid:
            break  # records of an earlier base file
        marks = tuple(int(x) for x in z["meta/marks"])
        ev_mark = int(z["meta/eval_mark"]) if "meta/eval_mark" in z else len(hist.evaluations)
        if int(z["meta/seq"]) != n or marks + (ev_mark,) != _marks(hist):
            raise CheckpointError(f"{jpath}: record {n} does not continue the checkpoint (sequence "
                                  f"{int(z['meta/seq'])}, marks {marks + (ev_mark,)}); delete it to resume from "
                                  f"{base} alone")
        try:
            for j in range(int(z["meta/n_rec"])):
                hist.distance.append(float(z[f"rec/{j}/distance"]))
                hist.w.append(np.array(z[f"rec/{j}/w"]))
                hist.power.append(np.array(z[f"rec/{j}/power"]))
                hist.n_evals.append(int(z[f"rec/{j}/n_evals"]))
                pre = f"rec/{j}/info/"
                hist.info.append({k[len(pre):]: np.array(v) for k, v in z.items() if k.startswith(pre)})
            hist.h += [float(x) for x in z["steps/h"]]
            hist.err += [float(x) for x in z["steps/err"]]
            hist.rejected += [int(x) for x in z["steps/rejected"]]
            hist.step_distance += [float(x) for x in z["steps/distance"]]
            if "energy" in z:
                hist.energy = np.array(z["energy"])
            hist.messages += [str(x) for x in z["messages"]]
            if "evals/rows" in z:
                rows = np.asarray(z["evals/rows"], dtype=np.float64).reshape(-1, len(EVALUATION_FIELDS))
                hist.evaluations += [row.copy() for row in rows]
            state = _state_of({k[len("state/"):]: v for k, v in z.items() if k.startswith("state/")})
        except Exception as exc:
            raise CheckpointError(f"{jpath}: record {n} is inconsistent ({type(exc).__name__}: {exc})") from exc
        pos, n = end, n + 1
    return state, hist, n


def read_checkpoint(path, attrs, data):
    """``(attrs, data)`` of the checkpoint ``path`` (its base file read as ``attrs, data``) with the
    committed journal records applied (``data`` as :func:`railwear.study.results._collect` gives it)."""
    if not (attrs.get("journal_id") and journal_path(path).is_file()):
        return attrs, data
    state, hist = _state_history(path, attrs, data)
    state, hist, n = _apply_journal(path, attrs, state, hist)
    if n:
        attrs = dict(attrs, messages_json=json.dumps(hist.messages), journal_records=n)
        data = _collect(hist, state, None)
    return attrs, data


class Checkpoint:
    """The study's checkpoint: a base HDF5 file plus an append-only journal.

    The first :meth:`commit` (and a resume, :meth:`open`) writes the whole
    history and state atomically to ``path`` (:func:`railwear.study.write_results`,
    tagged with a fresh ``journal_id``); every later commit appends one record
    to ``<path>.journal``: the history rows, steps, operator evaluations and
    messages added since the previous commit plus the complete integrator
    state, framed by its length and SHA-256 (the commit marker) and fsynced. So
    the bytes written per step do not grow with the number of steps, and a
    kill at any moment leaves the base file complete and the journal with a
    valid prefix of committed records; :func:`railwear.study.read_results` and
    :func:`load_checkpoint` apply them.
    """

    def __init__(self, path, cfg):
        self.path = pathlib.Path(path)
        self.journal = journal_path(self.path)
        self.cfg = cfg
        self._id = None
        self._seq = 0
        self._marks = (0, 0, 0, 0)

    @classmethod
    def open(cls, path, cfg, *, s=None):
        """Resume: ``(checkpoint, state, hist)`` from ``path`` and its journal, compacted into a new base."""
        state, hist = load_checkpoint(path, cfg, s=s)
        ck = cls(path, cfg)
        ck._write_base(hist, state)
        return ck, state, hist

    def _write_base(self, hist, state):
        jid = uuid.uuid4().hex
        n = write_results(self.path, hist, self.cfg, state=state, complete=False, journal_id=jid)
        # records of the old base are ignored from here on (journal_id); remove them before appending
        if self.journal.exists():
            self.journal.unlink()
        self._id, self._seq = jid, 0
        self._marks = _marks(hist)
        return n

    def commit(self, hist: History, state) -> int:
        """Make ``(hist, state)`` the checkpoint; returns the bytes written."""
        if self._id is None:
            return self._write_base(hist, state)
        rec = _encode_delta(hist, state, self._marks, self._id, self._seq)
        append_bytes(self.journal, rec)
        self._seq += 1
        self._marks = _marks(hist)
        return len(rec)

    def remove(self):
        """Delete the checkpoint (base first: a journal without its base is never read)."""
        for p in (self.path, self.journal):
            if p.exists():
                p.unlink()


#: the failed writes that freeing space (or raising a limit) cures, in words
DISK_FULL = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is exceeded",
             errno.EFBIG: "a file would exceed the file-size limit (ulimit -f)"}


def _km(distance) -> str:
    return f"{float(distance) / 1e3:.6g} km"


@contextlib.contextmanager
def failed_writes(out, ckpt, what, *, done=None, at=_km):
    """Turn a failed write inside the block (full disk, quota, file-size limit, ...) into a
    :class:`railwear.CheckpointError` saying what the folder ``out`` is left with.

    ``what``: what was being written, in words. ``done``: the name of the study's complete
    result file when the block is its final stage (the study is computed), else None: then
    the message says whether the checkpoint ``ckpt`` is valid and where it stands
    (``at(distance)`` in words; default km of running distance) and how to go on. An
    OSError that is not a failed write (no errno; an alarm's TimeoutError, an
    InterruptedError) passes unchanged.
    """
    try:
        yield
    except OSError as exc:
        if exc.errno is None or isinstance(exc, (TimeoutError, InterruptedError)):
            raise  # not a failed write (an alarm's TimeoutError is an OSError too)
        ckpt = pathlib.Path(ckpt)
        reason = DISK_FULL.get(exc.errno, exc.strerror or str(exc))
        fix = "freeing space" if exc.errno in DISK_FULL else "fixing this"
        msg = f"writing {what} into {out} failed: {reason} ({exc})"
        try:
            _, data = read_checkpoint(ckpt, *read_base(ckpt))
            if "state/distance" not in data:
                raise CheckpointError(f"{ckpt} holds no integrator state")
            left = (f"the study is computed, its result file {done} is complete" if done else
                    f"the checkpoint {ckpt.name} is valid, at {at(float(data['state/distance']))}")
            msg += f"; {left}: resume with --resume (resume=True) after {fix}"
        except CheckpointError:
            msg += f"; no valid checkpoint is left: run again after {fix}"
        raise CheckpointError(msg) from exc


def march(state, end, *, hist: History, checkpoint: Checkpoint, disk, what: str, first, step, after=None):
    """The step loop of a study (wheel and rail alike), each accepted step committed to ``checkpoint``.

    From ``state`` up to the independent variable ``end`` (running distance [m] or axle passages):
    ``first(state)`` makes the state's own evaluation where the integrator needs one, the state is
    recorded in ``hist`` (once per value of the variable), ``step(state, end)`` returns the next
    accepted step (a :class:`railwear.evolution.StepOutcome`), which goes into ``hist`` and the
    checkpoint, and then to ``after(step)`` (progress, heap bound). ``disk`` is a
    :func:`failed_writes` partial and ``what`` names the checkpoint for its message. A
    :class:`railwear.StepSizeError` commits the last accepted state first and is raised again
    with the checkpoint's path (its cause the original). Returns the final state."""
    while True:
        first(state)
        if hist.n_rec == 0 or hist.distance[-1] != state.distance:
            hist.record(state)
        if state.distance >= end:
            return state
        try:
            out = step(state, end)
        except StepSizeError as exc:
            with disk(what):
                checkpoint.commit(hist, state)
            raise StepSizeError(f"{exc} (checkpoint of the last accepted state: {checkpoint.path})") from exc
        hist.add_step(out)
        state = out.state
        with disk(what):
            checkpoint.commit(hist, state)
        if after is not None:
            after(out)

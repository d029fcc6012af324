"""Study results and checkpoints: one self-describing HDF5 file (h5py).

Layout (every dataset has ``units`` and ``description`` attributes; the file
is readable with h5py alone)::

    /                    attrs: format="railwear-study", format_version, railwear_version,
                                config_toml, config_json, config_digest, complete (bool),
                                checksum (SHA-256 of all datasets), summary values
    /reference/s         (n,)  arc length of the reference (new) wheel profile [m]
    /reference/wheel_y, wheel_z, rail_y, rail_z    profiles [m] (when known; wheel_left_y, wheel_left_z: a
                         new left wheel of its own, wheel.left)
    /history/distance    (n_rec,)     running distance of each recorded state [m]
    /history/w           (n_rec, n)   normal wear depth on the reference grid [m]
    /history/power       (n_rec, n)   time-mean frictional power density [W/m^2]
    /history/w_sides, /history/power_sides (n_rec, 2, n)  study.wheels = "each": each wheel's (0 left,
                         1 right; history/w and history/power are their mean), /energy_sides (2, n) likewise
    /history/n_evals     (n_rec,)     operator evaluations so far
    /history/info/<key>  (n_rec, ...) diagnostics: conicity [-], contact_s [m] (n_rec, n_y, 2), the EN 15313
                         wheel measures of the worn profile (flange_thickness S_d, flange_height S_h,
                         flange_slope q_R, hollow_depth, hollow_wear, diameter_loss [m]; NaN where the
                         profile cannot be measured, the reason in the messages), ...
    /history/contact_y   (n_y,)       lateral shifts of the contact-position diagnostics [m]
    /steps/h, /steps/err, /steps/rejected, /steps/distance   per accepted step
    /evaluations/<field> (n_evals,)   one row per operator evaluation, in evaluation order, rejected trial
                         steps included (EVALUATION_FIELDS): distance [m], role, converged, t_total [s],
                         n_chunks, rel_change, motion_code, amplitude [m], flange_fraction, line_power [W/m]
    /checks/uniqueness/* (n_checks, ...)  the operator's uniqueness checks (the study's start and end)
    /energy              (n,)  dissipated energy per unit wheel-surface area [J/m^2]
    /state/...           integrator state (checkpoints and final files): distance, w, h, counters,
                         f0 (the operator evaluation at the current state, when known)

Labelled axes: every axis of every dataset outside ``/state`` is an HDF5
dimension scale (netCDF-4 coordinates; :func:`_dimensions` says which), so
``xarray.open_dataset(path, group="history", engine="h5netcdf")`` gives the
coordinates ``distance`` and ``s``. A netCDF-4 reader looks a dimension up in
the variable's group and its parents only, so the coordinates a group's
variables need lie in that group (or the root): ``/history/s`` and ``/s``
(the root's, for ``/energy``) repeat ``/reference/s``; ``/steps/step`` and
``/evaluations/evaluation`` index the rows; ``/wheel`` (0 left, 1 right),
``/member`` (ensemble members), ``/run`` (the runs of a uniqueness check) and
``/state_component`` (y, psi, ydot, psidot) index the diagnostics' other axes;
``/rail_point`` the rail profile's points.

Writes are atomic: the file is written under a temporary name in the same
folder, flushed to disk and moved over the target with :func:`os.replace`, so
a reader (or a resumed run) never sees a half-written file (the package's
one helper for this is :func:`atomic_write_bytes`). A checkpoint
that cannot be read, fails its checksum or belongs to another config raises
:class:`railwear.CheckpointError`.

Checkpoints are incremental (:mod:`railwear.study.checkpoint`): a base file of
this layout (attribute ``journal_id``) plus an append-only journal of one
record per accepted step; :func:`railwear.study.read_results` applies the
committed records, so a checkpoint reads like a full file.

This module writes the file; :mod:`railwear.study.reading` reads it
(:func:`~railwear.study.read_results` -> :class:`~railwear.study.StudyResults`).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import pathlib
from dataclasses import dataclass, field

import numpy as np

from .. import __version__
from ..errors import CheckpointError
from ..evolution import mean_sides
from .cases import CASE_UNITS
from .folder import temp_path

__all__ = ["History", "write_results", "atomic_write_bytes", "atomic_write_text", "append_bytes",
           "EVALUATION_FIELDS", "FORMAT", "FORMAT_VERSION"]

#: names that moved to :mod:`railwear.study.checkpoint` and :mod:`railwear.study.reading` (still readable here)
_MOVED = {"Checkpoint": "checkpoint", "load_checkpoint": "checkpoint", "journal_path": "checkpoint",
          "read_results": "reading", "reference_profiles": "reading", "parted_means": "reading",
          "StudyResults": "reading", "_read_all": "reading", "_checks": "reading"}


def __getattr__(name):
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module(f".{_MOVED[name]}", __package__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old or the new file, never a part.

    The data go to a temporary file in the same folder (created like any file a
    user writes: mode ``0o666`` less the process umask), which is flushed to
    disk and moved over ``path`` with :func:`os.replace`; then the folder is
    synced so that the rename itself is durable. The package's one
    atomic-write helper: results, checkpoints, sweep files.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)  # names the writer (pid, host): railwear.study.folder.clean_temp_files
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def atomic_write_text(path, text: str) -> None:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"))


def append_bytes(path, data: bytes) -> None:
    """Append ``data`` to ``path`` and flush it to disk (``fsync``) before returning: the
    checkpoint journal's appends (a kill mid-append leaves a torn last record, never a lost one)."""
    with open(path, "ab") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


FORMAT = "railwear-study"
FORMAT_VERSION = 1

_UNITS = {
    "reference/s": ("m", "arc length of the reference (new) wheel profile"),
    "reference/wheel_y": ("m", "reference wheel profile, lateral coordinate (wheel frame)"),
    "reference/wheel_z": ("m", "reference wheel profile, radius increase (wheel frame)"),
    "reference/wheel_left_y": ("m", "reference left wheel profile (wheel.left, study.wheels = 'each'), lateral "
                                    "coordinate (right-hand wheel frame)"),
    "reference/wheel_left_z": ("m", "reference left wheel profile (wheel.left, study.wheels = 'each'), radius "
                                    "increase (right-hand wheel frame)"),
    "reference/rail_y": ("m", "rail profile, lateral coordinate (rail frame, before the rail inclination)"),
    "reference/rail_z": ("m", "rail profile, height (rail frame, before the rail inclination)"),
    "history/distance": ("m", "running distance of each recorded state"),
    "history/w": ("m", "normal wear depth on the reference grid (along the reference normals, into the wheel)"),
    "history/power": ("W/m^2", "time-mean frictional power per unit wheel-surface area on the reference grid"),
    "history/w_sides": ("m", "study.wheels = 'each': each wheel's normal wear depth (wheel 0 left, 1 right; "
                             "history/w is their mean)"),
    "history/power_sides": ("W/m^2", "study.wheels = 'each': each wheel's time-mean frictional power (wheel 0 "
                                     "left, 1 right; history/power is their mean)"),
    "history/n_evals": ("1", "wear-speed operator evaluations so far"),
    "history/contact_y": ("m", "lateral wheelset shifts of the contact-position diagnostics"),
    "steps/h": ("m", "accepted step sizes (running distance)"),
    "steps/err": ("1", "error norm of each accepted step (nan for fixed-step methods)"),
    "steps/rejected": ("1", "rejected trial steps before each accepted step"),
    "steps/distance": ("m", "running distance at the end of each accepted step"),
    "energy": ("J/m^2", "frictional energy dissipated per unit wheel-surface area"),
    "energy_sides": ("J/m^2", "study.wheels = 'each': each wheel's dissipated frictional energy per unit "
                              "wheel-surface area (wheel 0 left, 1 right; /energy is their mean)"),
    "evaluations/distance": ("m", "running distance of each wear-speed operator evaluation (evaluation order)"),
    "evaluations/role": ("1", "0: the evaluation at an accepted state (recorded in history/*), 1: a stage of an "
                              "accepted step, 2: a stage of a rejected trial step, -1: not known"),
    "evaluations/converged": ("1", "1 when the evaluation's running mean power reached its tolerance (nan: the "
                                   "operator does not average)"),
    "evaluations/t_total": ("s", "simulated time of the evaluation's mean power after the transient"),
    "evaluations/n_chunks": ("1", "averaging chunks of the evaluation's mean power"),
    "evaluations/rel_change": ("1", "relative L2 change of the running mean power after the last chunk"),
    "evaluations/motion_code": ("1", "motion over the averaging window: 0 steady, 1 periodic, 2 irregular, "
                                     "3 growing"),
    "evaluations/amplitude": ("m", "half the peak-to-peak lateral wheelset motion over the averaging window"),
    "evaluations/flange_fraction": ("1", "fraction of the averaging samples with a loaded contact steeper than "
                                         "0.6 rad"),
    "evaluations/ensemble": ("1", "trajectories of the evaluation's ensemble mean (0: one trajectory)"),
    "evaluations/share_centred": ("1", "share of the ensemble's members running centred"),
    "evaluations/share_tread": ("1", "share of the ensemble's members hunting on the tread"),
    "evaluations/share_flange": ("1", "share of the ensemble's members hunting with flange contact"),
    "evaluations/spread_l2": ("1", "largest relative L2 distance of a member's mean from the ensemble mean"),
    "evaluations/attractor_code": ("1", "the commonest attractor of the evaluation: 0 centred, 1 tread hunting, "
                                        "2 flange hunting"),
    "evaluations/line_power": ("W/m", "the evaluation's time-mean power density integrated over the profile's "
                                      "arc length"),
    "checks/uniqueness/distance": ("m", "running distance of each uniqueness check (the study's start and end)"),
    "checks/uniqueness/initial_state": ("m, rad, m/s, rad/s", "initial states (y, psi, ydot, psidot) of the "
                                        "check's means; row 0 is the study's own"),
    "checks/uniqueness/line_power": ("W/m", "each mean power integrated over the profile's arc length"),
    "checks/uniqueness/distance_l2": ("1", "relative L2 distance of each mean from the study's own"),
    "checks/uniqueness/motion_code": ("1", "motion of each run: 0 steady, 1 periodic, 2 irregular, 3 growing"),
    "checks/uniqueness/amplitude": ("m", "half the peak-to-peak lateral motion of each run"),
    "checks/uniqueness/flange_fraction": ("1", "fraction of samples with flange contact (angle > 0.6 rad)"),
    "checks/uniqueness/converged": ("1", "1 when the run's mean reached its tolerance"),
    "checks/uniqueness/spread": ("1", "largest relative L2 distance of a mean from the study's own"),
    "checks/uniqueness/ok": ("1", "1 when every mean and amplitude lies within tol of the study's own"),
    "checks/uniqueness/tol": ("1", "tolerance of the check (relative L2 distance and amplitude spread)"),
}
_INFO_UNITS = {
    "conicity": ("1", "equivalent conicity (EN 15302) of the worn wheel on the rail"),
    "contact_s": ("m", "primary contact position s_wheel on the reference grid, (n_y, wheel 0=left/1=right)"),
    "rolling_radius_difference": ("m", "r_right - r_left at contact_y"),
    "t_total": ("s", "simulated time of the mean-power evaluation"),
    "converged": ("1", "1 when the running mean power reached its tolerance"),
    "band_width": ("m", "width of the contact band (synthetic operator)"),
    "n_chunks": ("1", "averaging chunks of the mean-power evaluation"),
    "rel_change": ("1", "relative L2 change of the running mean power after the last chunk"),
    "motion_code": ("1", "motion over the averaging window: 0 steady, 1 periodic, 2 irregular, 3 growing"),
    "amplitude": ("m", "half the peak-to-peak lateral wheelset motion over the averaging window"),
    "flange_fraction": ("1", "fraction of the averaging samples with a loaded contact steeper than 0.6 rad"),
    # EN 15313 wheel measures of the worn profile (railwear.profiles.wheel_measures)
    "flange_thickness": ("m", "flange thickness S_d (EN 15313): inner face to the flange face 10 mm above the "
                              "tread datum (the worn radius at the tape circle)"),
    "flange_height": ("m", "flange height S_h (EN 15313): tread datum to the flange tip"),
    "flange_slope": ("m", "flange slope q_R (EN 15313): lateral distance from the flange face 2 mm below the tip "
                          "to the S_d point"),
    "hollow_depth": ("m", "depth of the tread below the chord through the profile at y = -20 and +30 mm"),
    "hollow_wear": ("m", "hollow depth less the new profile's"),
    "diameter_loss": ("m", "twice the loss of radius at the tape circle against the new profile"),
}
# the uniqueness checks' entries (history/info/uniqueness_*, also gathered in checks/uniqueness/*)
_INFO_UNITS.update(CASE_UNITS)  # the load collective's entries (railwear.study.cases)
_INFO_UNITS.update({"uniqueness_" + k.rsplit("/", 1)[1]: v for k, v in _UNITS.items()
                    if k.startswith("checks/uniqueness/") and k != "checks/uniqueness/distance"})


#: The columns of ``evaluations/*``, one row per operator evaluation (see ``_UNITS``):
#: ``role`` says what the evaluation was for (:data:`ROLES`), ``line_power`` [W/m] is the
#: mean power integrated over the arc length; the others are the scalar entries of the
#: operator's ``evaluation_log`` (:class:`railwear.evolution.WearOperator`: the convergence
#: of the time mean and, for an ensemble of trajectories, the shares of its attractors),
#: else of ``Evaluation.info``; nan where the operator has none.
EVALUATION_FIELDS = ("distance", "role", "converged", "t_total", "n_chunks", "rel_change", "motion_code",
                     "amplitude", "flange_fraction", "ensemble", "share_centred", "share_tread", "share_flange",
                     "spread_l2", "attractor_code", "line_power")
#: ``evaluations/role``: an accepted state's evaluation, a stage of an accepted step, a stage of a rejected trial
ROLES = {"state": 0, "stage": 1, "rejected": 2, "unknown": -1}


@dataclass
class History:
    """In-memory history of a study (what the result file stores).

    ``evaluations`` holds one float row per operator evaluation
    (:data:`EVALUATION_FIELDS`), ``messages`` the operator's string
    diagnostics and the warnings of the run (``"d=<distance> m: <what>: <text>"``).
    """

    s: np.ndarray
    circumference: float
    V: float
    reference: dict = field(default_factory=dict)
    contact_y: np.ndarray | None = None
    distance: list = field(default_factory=list)
    w: list = field(default_factory=list)
    power: list = field(default_factory=list)
    n_evals: list = field(default_factory=list)
    info: list = field(default_factory=list)
    h: list = field(default_factory=list)
    err: list = field(default_factory=list)
    rejected: list = field(default_factory=list)
    step_distance: list = field(default_factory=list)
    energy: np.ndarray | None = None
    messages: list = field(default_factory=list)
    evaluations: list = field(default_factory=list)

    @property
    def n_rec(self):
        return len(self.distance)

    def record(self, state):
        ev = state.f0
        self.distance.append(float(state.distance))
        self.w.append(np.array(state.w, dtype=np.float64))
        p = ev.power if (ev is not None and ev.power is not None) else np.full(np.shape(state.w), np.nan)
        self.power.append(np.array(p, dtype=np.float64))
        self.n_evals.append(int(state.n_evals))
        info = {}
        if ev is not None:
            for k, v in ev.info.items():
                if isinstance(v, str):
                    self.messages.append(f"d={state.distance:.6g} m: {k}: {v}")
                else:
                    info[k] = np.asarray(v, dtype=np.float64)
        self.info.append(info)

    def add_evaluation(self, d, ev, entry=None) -> int:
        """Append the row of an operator evaluation at distance ``d`` [m] (role unknown until
        :meth:`set_roles`); ``entry``: the operator's log entry of it (default ``ev.info``).
        Returns the row's index."""
        entry = ev.info if entry is None else entry
        row = np.full(len(EVALUATION_FIELDS), np.nan)
        for i, k in enumerate(EVALUATION_FIELDS[2:-1], start=2):
            v = entry.get(k)
            if v is not None and np.ndim(v) == 0 and not isinstance(v, str):
                row[i] = float(v)
        row[0], row[1] = float(d), ROLES["unknown"]
        if ev.power is not None:
            P = mean_sides(ev.power, self.s.size)        # study.wheels = "each": of the mean wheel
            if P.shape == self.s.shape:
                row[-1] = float(np.sum(0.5 * (P[1:] + P[:-1]) * np.diff(self.s)))
        self.evaluations.append(row)
        return len(self.evaluations) - 1

    def set_roles(self, rows, roles) -> None:
        """Set the ``role`` (:data:`ROLES`) of the evaluation rows ``rows``."""
        for i, r in zip(rows, roles):
            self.evaluations[i][1] = ROLES[r]

    def add_message(self, text) -> bool:
        """Append ``text`` to ``messages`` unless it is there already; True when appended."""
        if text in self.messages:
            return False
        self.messages.append(text)
        return True

    def add_step(self, out):
        self.h.append(float(out.h))
        self.err.append(float(out.err))
        self.rejected.append(int(out.rejected))
        self.step_distance.append(float(out.state.distance))
        if out.energy is not None:
            e = np.asarray(out.energy, dtype=np.float64)
            self.energy = e.copy() if self.energy is None else self.energy + e

    def info_arrays(self) -> dict:
        keys = []
        for d in self.info:
            for k in d:
                if k not in keys:
                    keys.append(k)
        out = {}
        for k in keys:
            shapes = {d[k].shape for d in self.info if k in d}
            if len(shapes) != 1:
                continue
            shape = shapes.pop()
            out[k] = np.stack([d[k] if k in d else np.full(shape, np.nan) for d in self.info])
        return out


def _state_arrays(state):
    d = {
        "distance": np.float64(state.distance), "w": np.asarray(state.w, dtype=np.float64),
        "h": np.float64(state.h), "n_steps": np.int64(state.n_steps), "n_evals": np.int64(state.n_evals),
        "n_rejected": np.int64(state.n_rejected), "err_prev": np.float64(state.err_prev),
    }
    if state.f0 is not None:
        d["f0/rate"] = np.asarray(state.f0.rate, dtype=np.float64)
        if state.f0.energy_rate is not None:
            d["f0/energy_rate"] = np.asarray(state.f0.energy_rate, dtype=np.float64)
        if state.f0.power is not None:
            d["f0/power"] = np.asarray(state.f0.power, dtype=np.float64)
        for k, v in state.f0.info.items():
            if isinstance(v, str):
                d[f"f0/info_str/{k}"] = np.bytes_(v.encode())
            else:
                d[f"f0/info/{k}"] = np.asarray(v, dtype=np.float64)
    return d


def _collect(hist: History, state, cfg):
    """All datasets as {path: array} (deterministic order)."""
    data = {"reference/s": np.asarray(hist.s, dtype=np.float64)}
    for k, v in hist.reference.items():
        data[f"reference/{k}"] = np.asarray(v, dtype=np.float64)
    n = hist.s.size
    data["history/distance"] = np.asarray(hist.distance, dtype=np.float64)
    for name, rows in (("w", hist.w), ("power", hist.power)):
        a = np.asarray(rows, dtype=np.float64).reshape(len(rows), -1)
        if a.shape[1] == 2 * n:   # study.wheels = "each": both wheels, one after the other; the mean as history/w
            data[f"history/{name}_sides"] = a.reshape(-1, 2, n)
            a = mean_sides(a, n)
        data[f"history/{name}"] = a.reshape(-1, n)
    data["history/n_evals"] = np.asarray(hist.n_evals, dtype=np.int64)
    if hist.contact_y is not None:
        data["history/contact_y"] = np.asarray(hist.contact_y, dtype=np.float64)
    info = hist.info_arrays()
    for k, v in info.items():
        data[f"history/info/{k}"] = v
    if "uniqueness_spread" in info:  # the operator's uniqueness checks, one row per check
        rows = np.flatnonzero(np.isfinite(info["uniqueness_spread"]))
        data["checks/uniqueness/distance"] = data["history/distance"][rows]
        for k, v in info.items():
            if k.startswith("uniqueness_"):
                data[f"checks/uniqueness/{k[len('uniqueness_'):]}"] = v[rows]
    data["steps/h"] = np.asarray(hist.h, dtype=np.float64)
    data["steps/err"] = np.asarray(hist.err, dtype=np.float64)
    data["steps/rejected"] = np.asarray(hist.rejected, dtype=np.int64)
    data["steps/distance"] = np.asarray(hist.step_distance, dtype=np.float64)
    e = np.asarray(hist.energy, dtype=np.float64) if hist.energy is not None else np.full(n, np.nan)
    if e.shape == (2 * n,):   # study.wheels = "each": both wheels; their mean as /energy
        data["energy_sides"] = e.reshape(2, n)
        e = mean_sides(e, n)
    data["energy"] = e
    if hist.evaluations:
        cols = np.asarray(hist.evaluations, dtype=np.float64).reshape(-1, len(EVALUATION_FIELDS))
        for j, k in enumerate(EVALUATION_FIELDS):
            data[f"evaluations/{k}"] = cols[:, j].astype(np.int64) if k == "role" else cols[:, j].copy()
    if state is not None:
        for k, v in _state_arrays(state).items():
            data[f"state/{k}"] = v
    return data


#: the coordinates that :func:`_dimensions` adds (units, description); index coordinates count from 0
_COORD_UNITS = {
    "s": ("m", "arc length of the reference (new) wheel profile (the axis of /energy; = reference/s)"),
    "history/s": ("m", "arc length of the reference (new) wheel profile (the axis of history/*; = reference/s)"),
    "steps/step": ("1", "index of the accepted step"),
    "evaluations/evaluation": ("1", "index of the operator evaluation, in evaluation order"),
    "wheel": ("1", "wheel of the contact-position diagnostics: 0 left, 1 right"),
    "member": ("1", "member of the evaluation's ensemble of trajectories"),
    "case": ("1", "load case of the collective ([[case]] of the config)"),
    "run": ("1", "run of a uniqueness check: 0 the study's own mean, then one per initial state"),
    "state_component": ("1", "component of an initial state: 0 y [m], 1 psi [rad], 2 ydot [m/s], 3 psidot [rad/s]"),
    "rail_point": ("1", "point of the rail profile"),
}
#: the index coordinates of the ``steps`` and ``evaluations`` groups (not part of StudyResults' dicts of them)
_ROW_INDEX = ("steps/step", "evaluations/evaluation")


def _axes(k, ndim) -> tuple:
    """The scales wanted for the axes of dataset ``k`` (None: an axis of its own)."""
    group, name = k.rsplit("/", 1) if "/" in k else ("", k)
    check = group == "checks/uniqueness" or (group == "history/info" and name.startswith("uniqueness_"))
    name = name[len("uniqueness_"):] if group == "history/info" and check else name
    rows = {"history": "history/distance", "history/info": "history/distance", "steps": "steps/step",
            "evaluations": "evaluations/evaluation", "checks/uniqueness": "checks/uniqueness/distance"}
    want = {"history/w": ("history/distance", "history/s"), "history/power": ("history/distance", "history/s"),
            "history/w_sides": ("history/distance", "wheel", "history/s"),
            "history/power_sides": ("history/distance", "wheel", "history/s"),
            "reference/wheel_y": ("reference/s",), "reference/wheel_z": ("reference/s",),
            "reference/wheel_left_y": ("reference/s",), "reference/wheel_left_z": ("reference/s",),
            "reference/rail_y": ("rail_point",), "reference/rail_z": ("rail_point",), "energy": ("s",),
            "energy_sides": ("wheel", "s")}.get(k)
    if want is None and group in rows:
        if name in ("contact_s", "rolling_radius_difference"):
            extra = ("history/contact_y", "wheel")
        elif name == "initial_state":
            extra = ("run", "state_component")
        elif name in ("case_power", "case_rate"):
            extra = ("case", "history/s")
        else:
            extra = (("member",) if name.startswith("member_") else ("case",) if name.startswith("case_")
                     else ("run",) if check else ())
        want = (rows[group],) + extra
    want = tuple(want or ())[:ndim]
    return want + (None,) * (ndim - len(want))


def _dimensions(data: dict):
    """The dimension scales of the datasets ``data``: ``(coords, dims, scales)``.

    ``coords`` ({path: array}) are the coordinates to add (index coordinates
    and the copies of ``reference/s``: module docstring); ``dims`` ({path:
    scale paths, one per axis}) names the scale of each axis of each dataset
    (:func:`_axes`), ``scales`` the sorted paths of the scales (the
    coordinates of the layout are scales even where no dataset uses them).
    ``/state``, scalars and the scales themselves get none.
    An axis whose scale is missing or of another length gets an index
    coordinate of its own (``<group>_<name>_dim<axis>`` at the root).
    Deterministic: a function of the datasets' names and shapes and of
    ``reference/s``.
    """
    coords, dims = {}, {}
    s = np.asarray(data["reference/s"])
    scales = ("reference/s", "history/distance", "history/contact_y", "checks/uniqueness/distance")

    def scale(path, size):
        a = data.get(path, coords.get(path))
        if a is None and path in ("s", "history/s") and s.size == size:
            a = coords[path] = s.copy()
        elif a is None and ("/" not in path or path in _ROW_INDEX):  # an index coordinate
            a = coords[path] = np.arange(size, dtype=np.int64)
        return path if a is not None and np.shape(a) == (size,) else None

    for k in sorted(data):
        shape = np.shape(data[k])
        if not shape or k.startswith("state/") or k in scales:
            continue
        where = k.replace("/", "_")
        dims[k] = tuple((p is not None and scale(p, n)) or scale(f"{where}_dim{i}", n)
                        for i, (p, n) in enumerate(zip(_axes(k, len(shape)), shape)))
    used = {p for ps in dims.values() for p in ps} | {k for k in scales if np.ndim(data.get(k)) == 1}
    return coords, dims, sorted(used)


def _checksum(data: dict, attrs: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(data):
        a = np.asarray(data[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    for k in sorted(attrs):
        h.update(k.encode())
        h.update(json.dumps(attrs[k], sort_keys=True, default=str).encode())
    return h.hexdigest()


def write_results(path, hist: History, cfg, *, state=None, complete=False, summary=None, journal_id=None):
    """Write the history (and the integrator state) atomically to ``path`` (HDF5).

    ``journal_id`` (checkpoints only) names the journal whose records extend
    this file (:class:`Checkpoint`). Returns the number of bytes written.
    """
    import h5py

    path = pathlib.Path(path)
    data = _collect(hist, state, cfg)
    coords, dims, scales = _dimensions(data)
    data.update(coords)
    attrs = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "railwear_version": __version__,
        "config_toml": cfg.to_toml(), "config_json": cfg.to_json(), "config_digest": cfg.digest,
        "complete": bool(complete), "circumference_m": float(hist.circumference), "speed_m_s": float(hist.V),
        "messages_json": json.dumps(hist.messages),
    }
    if journal_id is not None:
        attrs["journal_id"] = str(journal_id)
    for k, v in (summary or {}).items():
        attrs[f"summary_{k}"] = v
    attrs["checksum"] = _checksum(data, attrs)
    buf = io.BytesIO()
    with h5py.File(buf, "w", track_order=True) as f:
        for k, v in attrs.items():
            f.attrs[k] = v
        for k in sorted(data):  # sorted: the bytes do not depend on how the history was built (resumed or not)
            ds = f.create_dataset(k, data=data[k])
            if k in _UNITS:
                ds.attrs["units"], ds.attrs["description"] = _UNITS[k]
            elif k.startswith("history/info/"):
                ds.attrs["units"], ds.attrs["description"] = _INFO_UNITS.get(k.rsplit("/", 1)[1],
                                                                             ("", "operator diagnostic"))
            elif k in coords:
                ds.attrs["units"], ds.attrs["description"] = _COORD_UNITS.get(k, ("1", "index along this axis"))
        # dimension scales (netCDF-4 coordinates): the scales first, then each dataset's axes, in sorted order
        for p in scales:
            f[p].make_scale(p.rsplit("/", 1)[-1])
        for k in sorted(dims):
            for i, p in enumerate(dims[k]):
                f[k].dims[i].attach_scale(f[p])
    raw = buf.getvalue()
    atomic_write_bytes(path, raw)  # temp file + fsync + os.replace: readers see the old or the new file
    return len(raw)


def read_base(path):
    """A result or checkpoint file's HDF5 file alone (a checkpoint's journal not applied): ``(attrs, {dataset
    path: array})``, its format and checksum verified (:class:`railwear.CheckpointError` otherwise)."""
    import h5py

    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path} does not exist")
    try:
        with h5py.File(path, "r") as f:
            attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
            data = {}

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    data[name] = obj[()]

            f.visititems(visit)
    except CheckpointError:
        raise
    except Exception as exc:  # h5py raises OSError/KeyError/... on damaged files
        raise CheckpointError(f"{path} is not a readable railwear result/checkpoint file ({exc}); "
                              "delete it to start again, or restore it from a backup") from exc
    if attrs.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a railwear study file (format={attrs.get('format')!r})")
    check = attrs.pop("checksum", None)
    plain = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in attrs.items()}
    # attrs come back as numpy scalars; normalise like they were written
    norm = {}
    for k, v in plain.items():
        norm[k] = bool(v) if k == "complete" else v
    if check is None or _checksum(data, norm) != check:
        raise CheckpointError(f"{path} fails its checksum (damaged or edited); delete it to start again")
    attrs["checksum"] = check
    return attrs, data

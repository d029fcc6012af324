"""Reading study result files: :func:`read_results` -> :class:`StudyResults`.

The file layout is :mod:`railwear.study.results`'s (which writes it). A
result or checkpoint file is read whole (checksum verified; a checkpoint's
committed journal records applied, :mod:`railwear.study.checkpoint`) into a
:class:`StudyResults`: numpy arrays in SI units as attributes, the study's
config, and the helpers that build the profiles and open the file's groups
with xarray.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import CheckpointError, RailwearError
from ..profiles import WheelMeasures
from .checkpoint import read_checkpoint
from .results import _ROW_INDEX, read_base

__all__ = ["StudyResults", "read_results", "reference_profiles", "parted_means"]

#: the EN 15313 wheel measures recorded in ``history/info`` (:attr:`StudyResults.measures`) [m]
_MEASURES = tuple(k for k, _ in WheelMeasures.NAMES)


def _read_all(path):
    """``(attrs, data)`` of a result file, or of a checkpoint with its journal records applied."""
    attrs, data = read_base(path)
    return read_checkpoint(path, attrs, data)


def _group(data, prefix, skip=()) -> dict:
    """``{name: array}`` of the datasets ``<prefix>/<name>`` (``skip``: paths left out)."""
    n = len(prefix) + 1
    return {k[n:]: v for k, v in data.items() if k.startswith(prefix + "/") and k not in skip}


def _checks(data) -> dict:
    """``{check: {name: array}}`` of the ``checks/<check>/<name>`` datasets."""
    out = {}
    for k, v in data.items():
        if k.startswith("checks/"):
            _, check, name = k.split("/", 2)
            out.setdefault(check, {})[name] = v
    return out


#: the keys of the dict :func:`read_results` returned before :class:`StudyResults` (still its items)
_KEYS = ("s", "distance", "w", "power", "n_evals", "info", "contact_y", "steps", "energy", "evaluations", "checks",
         "messages", "reference", "config", "config_toml", "version", "complete", "attrs", "state")


def _import_xarray():
    try:
        import xarray

        import h5netcdf  # noqa: F401  (the engine xarray opens the file with)
    except ImportError as exc:
        raise RailwearError(f"opening a result file with xarray needs xarray and h5netcdf: pip install xarray "
                            f"h5netcdf (or pip install -e '.[test]') ({exc})") from exc
    return xarray


@dataclass(eq=False, repr=False)
class StudyResults(Mapping):
    """The contents of a study result (or checkpoint) file, in SI units.

    Made by :func:`read_results`. Also a read-only mapping of the names of its
    attributes below (``r["distance"] is r.distance``), as the plain dict
    read_results returned before.

    Attributes
    ----------
    path : pathlib.Path or None
        The file read.
    s : ndarray, shape (n,)
        Arc length of the reference (new) wheel profile [m]: the grid of the
        wear depth and of the power density.
    distance : ndarray, shape (n_rec,)
        Running distance of each recorded state [m].
    w : ndarray, shape (n_rec, n)
        Normal wear depth of each recorded state on the grid ``s`` [m], along the
        reference profile's normals, into the wheel (also :attr:`wear_depth`).
    power : ndarray, shape (n_rec, n)
        Time-mean frictional power per unit wheel-surface area at each recorded
        state [W/m^2].
    n_evals : ndarray of int, shape (n_rec,)
        Wear-speed operator evaluations made up to each recorded state.
    info : dict of ndarray
        The operator's diagnostics of each recorded state, ``(n_rec, ...)``:
        ``conicity`` [-], ``contact_s`` [m] ``(n_rec, n_y, 2)``, the EN 15313 wheel
        measures [m] (:attr:`measures`), the uniqueness checks, ...; units in the
        file's ``history/info/*`` ``units`` attributes.
    contact_y : ndarray, shape (n_y,), or None
        Lateral wheelset shifts of the contact-position diagnostics [m].
    steps : dict of ndarray
        One entry per accepted step: ``h`` (step size [m]), ``err`` (error norm [-],
        nan for fixed steps), ``rejected`` (rejected trial steps before it),
        ``distance`` (running distance at its end [m]).
    energy : ndarray, shape (n,)
        Frictional energy dissipated per unit wheel-surface area [J/m^2].
    evaluations : dict of ndarray
        One row per operator evaluation, in evaluation order
        (:data:`railwear.study.EVALUATION_FIELDS`: ``distance`` [m], ``role``,
        ``t_total`` [s], ``amplitude`` [m], ``line_power`` [W/m], ...); empty for
        files of earlier versions.
    checks : dict
        ``{"uniqueness": {name: array}}``: the operator's uniqueness checks
        (``distance`` [m], ``spread`` [-], ``ok``, ...); empty when none was made.
    messages : list of str
        The operator's string diagnostics and the run's warnings
        (``"d=<distance> m: <what>: <text>"``).
    reference : dict of ndarray
        The reference profiles: ``s``, ``wheel_y``, ``wheel_z`` (new wheel),
        ``rail_y``, ``rail_z`` [m] (those the study knew; none for a synthetic
        study). :meth:`profiles` builds them.
    config : dict
        The study's config, nested sections, each value in its key's config unit
        (:mod:`railwear.study.config`).
    config_toml : str
        The same as TOML text.
    version : str
        railwear version that wrote the file.
    complete : bool
        Whether the study ran to its end (False for a checkpoint).
    attrs : dict
        The file's root attributes (``speed_m_s``, ``circumference_m``,
        ``config_digest``, ``summary_*``, ...).
    state : dict of ndarray
        The integrator state stored with the file (checkpoints and final files).
    """

    path: pathlib.Path | None
    s: np.ndarray
    distance: np.ndarray
    w: np.ndarray
    power: np.ndarray
    n_evals: np.ndarray
    info: dict
    contact_y: np.ndarray | None
    steps: dict
    energy: np.ndarray
    evaluations: dict
    checks: dict
    messages: list
    reference: dict
    config: dict
    config_toml: str
    version: str
    complete: bool
    attrs: dict = field(default_factory=dict)
    state: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ the old dict's face
    def __getitem__(self, key):
        if key not in _KEYS:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(_KEYS)

    def __len__(self):
        return len(_KEYS)

    def __repr__(self):
        d = f"{self.distance[-1] / 1e3:.6g} km" if self.distance.size else "no state"
        return (f"StudyResults({str(self.path)!r}, {self.distance.size} states to {d}, {self.s.size} grid points, "
                f"complete={self.complete})")

    # ------------------------------------------------------------------ derived quantities
    @property
    def wear_depth(self) -> np.ndarray:
        """:attr:`w`: normal wear depth [m], shape (n_rec, n)."""
        return self.w

    @property
    def measures(self) -> dict:
        """The EN 15313 wheel measures of each recorded state's worn profile [m], ``{name: (n_rec,)}``:
        ``flange_thickness`` (S_d), ``flange_height`` (S_h), ``flange_slope`` (q_R), ``hollow_depth``,
        ``hollow_wear``, ``diameter_loss`` (those the study recorded; NaN where the profile could not be
        measured, the reason in :attr:`messages`)."""
        return {k: self.info[k] for k in _MEASURES if k in self.info}

    @property
    def speed(self) -> float:
        """The study's running speed [m/s] (nan for files that do not say)."""
        return float(self.attrs.get("speed_m_s", float("nan")))

    @property
    def circumference(self) -> float:
        """Rolling circumference of the wheel [m] (nan for files that do not say)."""
        return float(self.attrs.get("circumference_m", float("nan")))

    @property
    def config_digest(self) -> str | None:
        """The SHA-256 of the physics keys of the config (:attr:`railwear.study.StudyConfig.digest`)."""
        return self.attrs.get("config_digest")

    @property
    def summary(self) -> dict:
        """The run's summary numbers (``distance_m``, ``max_wear_m``, ``n_steps``, ...; SI)."""
        return {k[len("summary_"):]: v for k, v in self.attrs.items() if k.startswith("summary_")}

    def profiles(self):
        """``(new wheel, rail)`` :class:`railwear.profiles.Profile` of the file (the rail None where it
        holds none), or None for a synthetic study (:func:`reference_profiles`)."""
        return reference_profiles(self)

    def worn_wheel(self, i: int = -1):
        """The worn wheel of recorded state ``i`` (default the last): the new wheel moved by ``w[i]``
        along its normals (:meth:`railwear.profiles.Profile.offset`); None without a wheel profile."""
        pr = self.profiles()
        if pr is None:
            return None
        if not -self.w.shape[0] <= i < self.w.shape[0]:
            raise IndexError(f"i: the file holds {self.w.shape[0]} recorded states, got {i}")
        return pr[0].offset(self.w[i])

    # ------------------------------------------------------------------ xarray
    def _xarray_path(self):
        if self.path is None:
            raise RailwearError("these results were not read from a file; xarray opens files only")
        if self.attrs.get("journal_records"):
            raise CheckpointError(f"{self.path} is a checkpoint whose last {self.attrs['journal_records']} steps "
                                  "are in its journal, which xarray does not read; use the attributes")
        return self.path

    def dataset(self, group: str | None = "history", **kwargs):
        """One group of the file as an :class:`xarray.Dataset` (h5netcdf engine, opened lazily).

        Parameters
        ----------
        group : str or None
            ``"history"`` (``w``, ``power``, ``n_evals`` on the coordinates
            ``distance`` [m] and ``s`` [m]), ``"history/info"``, ``"steps"``
            (coordinate ``step``), ``"evaluations"`` (``evaluation``),
            ``"reference"``, ``"checks/uniqueness"``; None or ``"/"`` for the
            root (``energy`` on ``s``).
        **kwargs
            Passed to :func:`xarray.open_dataset`.

        Returns
        -------
        xarray.Dataset
            Close it when done (or use it in a ``with`` block): it holds the file open.

        Raises
        ------
        RailwearError
            xarray or h5netcdf is not installed, or these results come from no file.
        CheckpointError
            The file is a checkpoint with journal records (not in the HDF5 file).
        """
        xr = _import_xarray()
        path = self._xarray_path()
        if group in (None, "", "/"):
            return xr.open_dataset(path, engine="h5netcdf", **kwargs)
        return xr.open_dataset(path, group=group, engine="h5netcdf", **kwargs)

    def to_xarray(self, **kwargs):
        """The whole file as an :class:`xarray.DataTree` (one node per group; the integrator state's
        unlabelled axes get phony dimensions). Close it when done. Raises as :meth:`dataset`."""
        xr = _import_xarray()
        kwargs.setdefault("phony_dims", "sort")
        return xr.open_datatree(self._xarray_path(), engine="h5netcdf", **kwargs)


def read_results(path) -> StudyResults:
    """Read a result (or checkpoint) file.

    Parameters
    ----------
    path : path
        A ``study.h5`` (or ``checkpoint.h5``: its committed journal records are applied).

    Returns
    -------
    StudyResults
        The arrays (SI), the config and the file's attributes; also a mapping of the
        old keys (``r["w"]``).

    Raises
    ------
    CheckpointError
        The file does not exist, cannot be read, is no railwear study file or fails its checksum.
    """
    attrs, data = _read_all(path)
    return StudyResults(
        path=pathlib.Path(path), s=data["reference/s"], distance=data["history/distance"], w=data["history/w"],
        power=data["history/power"], n_evals=data["history/n_evals"], info=_group(data, "history/info"),
        contact_y=data.get("history/contact_y"), steps=_group(data, "steps", _ROW_INDEX),
        energy=data["energy"], evaluations=_group(data, "evaluations", _ROW_INDEX), checks=_checks(data),
        messages=json.loads(attrs.get("messages_json", "[]")), reference=_group(data, "reference"),
        config=json.loads(attrs["config_json"]), config_toml=attrs["config_toml"],
        version=attrs["railwear_version"], complete=bool(attrs["complete"]), attrs=attrs,
        state=_group(data, "state"))


def reference_profiles(r):
    """(new wheel, rail) :class:`railwear.profiles.Profile` of the contents ``r`` of a result file
    (:func:`read_results`, or a dict with its ``reference``; the rail None where the file holds none),
    or None when it holds no wheel (a synthetic study). The stored points were accepted when the
    study ran, so the shape checks are not repeated; a worn wheel is ``wheel.offset(r["w"][i])``."""
    from ..profiles import from_points

    ref = r.get("reference", {})
    if not {"wheel_y", "wheel_z"} <= set(ref):
        return None
    wheel = from_points(ref["wheel_y"], ref["wheel_z"], kind="wheel", name="new wheel", check=False)
    rail = (from_points(ref["rail_y"], ref["rail_z"], kind="rail", name="rail", check=False)
            if {"rail_y", "rail_z"} <= set(ref) else None)
    return wheel, rail


def parted_means(r) -> list:
    """The uniqueness checks of a result (``r``: :func:`read_results`) whose means parted, in words.

    A check compares the time-mean wear power of the study's own run with means
    from other initial states (``checks/uniqueness``); where one lies farther
    than the check's tolerance, the wheelset has more than one attractor and the
    study's wear depends on its initial state. Empty when every check passed or
    none was made.
    """
    u = r.get("checks", {}).get("uniqueness")
    if not u or "ok" not in u:
        return []
    V = float(r["attrs"].get("speed_m_s", float("nan")))
    out = []
    for i in np.flatnonzero(np.asarray(u["ok"]) == 0):
        d = float(u["distance"][i]) / 1e3
        out.append(f"at d = {d:.6g} km the time-mean wear power depends on the initial state (largest relative L2 "
                   f"distance {float(u['spread'][i]):.3g} > tolerance {float(u['tol'][i]):.3g}; line powers "
                   f"{np.round(np.asarray(u['line_power'][i]), 1).tolist()} W/m): the wheelset has more than one "
                   f"attractor at V = {V:.4g} m/s and the study's wear depends on its initial state; choose a speed "
                   "with one (benchmarks/attractors.py)")
    return out

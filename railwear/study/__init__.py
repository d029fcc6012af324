"""Wear studies: config, runner, result files and checkpoints, parameter sweeps.

* :mod:`.settings` -- the study's own settings (the keys no stage owns).
* :mod:`.config` -- a study file (TOML) validated into a :class:`StudyConfig`;
  its schema is built from the stage dataclasses' fields; :mod:`.keys` checks one key's value.
* :mod:`.results` -- the self-describing HDF5 result file (the history of the
  worn profile, every operator evaluation, the uniqueness checks, the run's
  messages) and the package's file-writing helpers; :mod:`.reading` reads it
  (:func:`read_results` -> :class:`StudyResults`).
* :mod:`.checkpoint` -- the incremental checkpoint: a base result file plus an
  append-only journal of checksummed records, one per accepted step.
* :mod:`.runner` -- :func:`run_study`: config -> wear-speed operator ->
  integration -> result file (it computes; the command line draws).
* :mod:`.sweep_spec`, :mod:`.sweep`, :mod:`.sweep_file` -- parameter sweeps of studies on Dask
  distributed.
"""

from __future__ import annotations

from .config import RENAMED, SCHEMA, Spec, StudyConfig, config_unit, default_config, load_config, to_toml
from .config import bogie_params
from .checkpoint import Checkpoint, journal_path, load_checkpoint
from .results import (
    EVALUATION_FIELDS,
    FORMAT,
    FORMAT_VERSION,
    History,
    atomic_write_bytes,
    atomic_write_text,
    write_results,
)
from .reading import StudyResults, parted_means, read_results, reference_profiles
from .rail_study import RAIL_CHECKPOINT_NAME, RAIL_RESULT_NAME, RailResults, rail_population, read_rail_results
from .build import build_integrator, build_law, build_operator
from .runner import CHECKPOINT_NAME, RESULT_NAME, StudyResult, run_study
from .settings import STUDY_AVERAGING, AveragingWarning
from .sweep import (
    SUMMARY_NAME,
    MissingDependencyError,
    SweepResult,
    case_metrics,
    read_summary,
    run_sweep,
    summary_data,
    write_summary,
)
from .sweep_file import SWEEP_FILE_NAME, write_sweep_file
from .sweep_spec import OUTPUT_KEYS, Sweep, SweepCase, case_id, load_sweep

__all__ = [
    "run_study", "StudyResult", "build_operator", "build_law", "build_integrator", "RESULT_NAME",
    "CHECKPOINT_NAME", "StudyConfig", "Spec", "SCHEMA", "RENAMED", "STUDY_AVERAGING", "config_unit",
    "load_config", "default_config", "to_toml", "read_results", "reference_profiles", "write_results", "load_checkpoint",
    "Checkpoint", "History", "journal_path", "atomic_write_bytes", "atomic_write_text", "FORMAT",
    "FORMAT_VERSION", "load_sweep", "run_sweep", "Sweep", "SweepCase", "SweepResult", "case_id",
    "case_metrics", "write_summary", "summary_data", "read_summary", "SUMMARY_NAME", "OUTPUT_KEYS",
    "MissingDependencyError", "AveragingWarning", "parted_means", "EVALUATION_FIELDS", "StudyResults", "SWEEP_FILE_NAME",
    "write_sweep_file", "RAIL_RESULT_NAME", "RAIL_CHECKPOINT_NAME", "RailResults", "rail_population", "read_rail_results",
    "bogie_params",
]

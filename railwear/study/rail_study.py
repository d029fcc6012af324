"""The rail wear study of a config: ``study.wear = "rail"`` (the rail under a wheel population)
or ``"both"`` (the wheel study first, then the rail under the wheels it wore).

The rail's wear depth evolves over the traffic in axle passages
(:class:`railwear.evolution.RailWearOperator`, :func:`railwear.evolution.run_rail_study`;
docs/theory/rail_wear.md); the config gives the traffic in million gross tonnes
(``rail.mgt``). The wheel population is the study's new wheel (``rail.wheels = "new"``) or
``rail.population`` wheels taken evenly over the recorded states of a wheel study's result
file (the new and the final wheel included), each with an equal share of the traffic.

The result is ``rail.h5`` in the output folder: the traffic axes ``passages`` and ``mgt``
[Mt] and the rail's arc length ``s`` [m] as HDF5 dimension scales (so that
``xarray.open_dataset(path, engine="h5netcdf")`` gives them as coordinates), the wear depth
``w`` (passages, s) [m], the head height loss and gauge-face wear per state [m], the
frictional energy per unit rail area over the traffic [J/m^2], the new rail's points, the
population's labels and the integrator's counters (attributes ``n_steps``, ``n_evals``,
``n_rejected``). :func:`read_rail_results` reads it back.

With ``[[case]]`` tables the passages are those of the cases, each case's weight its share
of the axle passages: the traffic of one rail site (the cases share its curve; they differ in
speed, friction and irregularity seed).

The rail study is checkpointed as the wheel study is (:class:`railwear.study.Checkpoint`,
one concept for both): after every accepted step it commits ``rail_checkpoint.h5`` (a file of
the study result layout whose "distance" counts axle passages, plus its journal) in the output
folder; a resumed run continues from it and ends with the same ``rail.h5`` datasets as an
uninterrupted run (bit-identical on the CPU). The checkpoint is removed only after the run's
final stage (the figures). A failed write (full disk, file-size limit) raises a
:class:`railwear.CheckpointError` saying whether the checkpoint left is valid and at which
traffic (:func:`railwear.study.checkpoint.failed_writes`, the wheel study's). :func:`rail_folder` applies the folder rules of the wheel study to
the rail study's files (a checkpoint or result is continued with ``resume``, discarded with
``overwrite``, else refused; one of another config is refused).
"""

from __future__ import annotations

import functools
import json
import pathlib
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import CheckpointError, ConfigError
from ..evolution import PASSAGES, RailWearOperator, make_integrator, mgt_per_passage, rail_study_result
from .checkpoint import Checkpoint, failed_writes, journal_path, load_checkpoint, march
from .config import StudyConfig, averaging_of
from .results import History, atomic_write_bytes

__all__ = ["RAIL_RESULT_NAME", "RAIL_CHECKPOINT_NAME", "RailResults", "rail_population", "rail_folder",
           "rail_operator", "rail_integrator", "run_rail_part", "remove_rail_checkpoint", "read_rail_results"]

#: the rail study's result file in the output folder
RAIL_RESULT_NAME = "rail.h5"
#: the rail study's checkpoint in the output folder (:class:`railwear.study.Checkpoint`, plus its journal)
RAIL_CHECKPOINT_NAME = "rail_checkpoint.h5"


def rail_population(cfg: StudyConfig, wheel, wheel_result=None):
    """(wheels, labels): the wheel population of the rail study of ``cfg``.

    ``wheel`` is the study's new (resampled) wheel; ``wheel_result`` a wheel study's result
    file (``study.wear = "both"``: the one just written), else ``rail.wheels`` ("new" or a
    result file). From a result file, ``rail.population`` of its recorded states, evenly
    over the distance (the new and the final wheel included), worn as recorded."""
    from .reading import read_results, reference_profiles

    src = wheel_result if wheel_result is not None else cfg["rail"]["wheels"]
    if str(src).lower() == "new":
        return [wheel], ["new wheel"]
    path = pathlib.Path(src)
    try:
        r = read_results(path)
    except Exception as exc:  # noqa: BLE001 - any failure to read is the config's error here
        raise ConfigError(f"rail.wheels: {path} is not a readable wheel study result file ({exc})") from exc
    ref = reference_profiles(r)
    if ref is None or np.asarray(r.w).ndim != 2 or len(r.w) == 0:
        raise ConfigError(f"rail.wheels: {path} holds no wheel states (a synthetic study?)")
    new = ref[0]
    d = np.asarray(r.distance, float)
    k = min(int(cfg["rail"]["population"]), d.size)
    idx = sorted(set(np.round(np.linspace(0, d.size - 1, k)).astype(int).tolist()))
    wheels = [new.offset(np.asarray(r.w[i], float)) for i in idx]
    labels = [f"wheel worn over {d[i] / 1e3:.0f} km" for i in idx]
    return wheels, labels


@dataclass(frozen=True, eq=False)
class RailResults:
    """Contents of a rail study's result file (:func:`read_rail_results`).

    Attributes
    ----------
    passages : (n_rec,) axle passages of the recorded states
    mgt : (n_rec,) the same traffic [Mt]
    s : (n,) the new rail's arc-length grid [m]
    w : (n_rec, n) rail wear depth [m] (normal to the new rail, into the head)
    head_loss, gauge_face_wear : (n_rec,) [m] (:func:`railwear.evolution.rail_measures`)
    energy : (n,) frictional energy per unit rail area over the traffic [J/m^2] (None if not kept)
    rail_y, rail_z : (m,) the new rail's points [m] (rail profile frame)
    wheels : labels of the wheel population
    speed : running speed [m/s]
    config : the study config as TOML text
    config_digest : the config's digest (:attr:`railwear.study.StudyConfig.digest`)
    n_steps, n_evals, n_rejected : accepted steps, operator evaluations and rejected trial steps of the
        study (a resumed one's counted from its start; None in files of earlier versions)
    """

    passages: np.ndarray
    mgt: np.ndarray
    s: np.ndarray
    w: np.ndarray
    head_loss: np.ndarray
    gauge_face_wear: np.ndarray
    energy: np.ndarray | None
    rail_y: np.ndarray
    rail_z: np.ndarray
    wheels: list
    speed: float
    config: str
    config_digest: str = ""
    n_steps: int | None = None
    n_evals: int | None = None
    n_rejected: int | None = None

    def worn_rail(self, i=-1):
        """The worn rail of recorded state ``i`` (a :class:`railwear.profiles.Profile`)."""
        from ..profiles import from_points

        new = from_points(self.rail_y, self.rail_z, kind="rail", name="new rail", check=False)
        return new.offset(np.asarray(self.w[i], float))


#: the integrator's counters a rail result file keeps (attributes of ``rail.h5``)
_COUNTS = ("n_steps", "n_evals", "n_rejected")


def _write(path, res, cfg, rail, labels, V, wall, state):
    import io

    import h5py

    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        f.attrs["format"] = "railwear rail study"
        f.attrs["speed_m_s"] = float(V)
        f.attrs["config_toml"] = cfg.to_toml()
        f.attrs["config_digest"] = cfg.digest
        f.attrs["wall_time_s"] = float(wall)
        f.attrs["wheels"] = json.dumps(list(labels))
        for k in _COUNTS:
            f.attrs[k] = int(getattr(state, k))
        for name, v, unit, doc in (
                ("passages", res.passages, "1", "axle passages"),
                ("s", res.s, "m", "arc length on the new rail profile")):
            d = f.create_dataset(name, data=np.asarray(v, float))
            d.attrs["units"], d.attrs["long_name"] = unit, doc
            d.make_scale(name)
        for name, v, unit, doc, dims in (
                ("mgt", res.mgt, "Mt", "traffic in million gross tonnes", ("passages",)),
                ("w", res.w, "m", "rail wear depth normal to the new profile", ("passages", "s")),
                ("head_loss", res.head_loss, "m", "head height loss on the rail's centre line", ("passages",)),
                ("gauge_face_wear", res.gauge_face_wear, "m", "gauge-face wear 14 mm below the top",
                 ("passages",)),
                ("energy", res.energy, "J/m^2", "frictional energy per rail area over the traffic", ("s",))):
            if v is None:
                continue
            d = f.create_dataset(name, data=np.asarray(v, float))
            d.attrs["units"], d.attrs["long_name"] = unit, doc
            for axis, dim in enumerate(dims):
                d.dims[axis].attach_scale(f[dim])
        g = f.create_group("reference")
        g.create_dataset("rail_y", data=np.asarray(rail.y, float))
        g.create_dataset("rail_z", data=np.asarray(rail.z, float))
    atomic_write_bytes(path, buf.getvalue())  # readers see the old or the new file, never a part


def read_rail_results(path) -> RailResults:
    """Read a rail study's result file (``rail.h5``) into a :class:`RailResults`."""
    import h5py

    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f"no rail study result file {path}")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != "railwear rail study":
                raise CheckpointError(f"{path} is not a railwear rail study result file")
            get = lambda k: np.asarray(f[k][()], float) if k in f else None  # noqa: E731
            return RailResults(passages=get("passages"), mgt=get("mgt"), s=get("s"), w=get("w"),
                               head_loss=get("head_loss"), gauge_face_wear=get("gauge_face_wear"),
                               energy=get("energy"), rail_y=get("reference/rail_y"), rail_z=get("reference/rail_z"),
                               wheels=json.loads(f.attrs.get("wheels", "[]")), speed=float(f.attrs["speed_m_s"]),
                               config=str(f.attrs.get("config_toml", "")),
                               config_digest=str(f.attrs.get("config_digest", "")),
                               **{k: int(f.attrs[k]) if k in f.attrs else None for k in _COUNTS})
    except (OSError, KeyError) as exc:
        raise CheckpointError(f"{path} cannot be read as a rail study result file ({exc})") from exc


def _traffic(cfg):
    """(axle passages, Mt per passage) of the rail study of ``cfg``."""
    from .build import _vehicle

    per = mgt_per_passage(_vehicle(cfg))
    return float(cfg["rail"]["mgt"]) / per, per


def rail_folder(cfg: StudyConfig, out, resume=False, overwrite=False) -> str:
    """The rail study's folder rules (those of the wheel study, :func:`railwear.study.run_study`).

    Returns ``"resume"`` (``out`` holds a checkpoint of this config and ``resume`` is on),
    ``"done"`` (a rail result of this config and no checkpoint, ``resume`` on: nothing to
    run) or ``"start"``. ``overwrite`` discards the checkpoint and the result; ``resume=False``
    refuses a folder that holds either, ``resume=True`` one of another config
    (:class:`railwear.CheckpointError`, saying what it holds and what to do); ``"auto"``
    starts again over one that cannot be used (with a warning).
    """
    out = pathlib.Path(out)
    ckpt, path = out / RAIL_CHECKPOINT_NAME, out / RAIL_RESULT_NAME
    if not ckpt.exists():
        journal_path(ckpt).unlink(missing_ok=True)  # a journal whose base is gone is never read
    if overwrite:
        for p in (ckpt, journal_path(ckpt), path):
            p.unlink(missing_ok=True)
        return "start"
    both = "--resume (resume=True) {}, or --overwrite (overwrite=True) {}; or choose another output folder"
    if ckpt.exists():
        try:
            state, _ = load_checkpoint(ckpt, cfg)
        except CheckpointError as exc:
            if resume == "auto":
                warnings.warn(f"starting the rail study again: {exc}", RuntimeWarning, stacklevel=3)
                return "start"
            if resume:
                raise
            raise CheckpointError(f"{out} holds a rail study checkpoint that cannot be used ({exc}): --overwrite "
                                  "(overwrite=True) discards it; or choose another output folder") from exc
        if resume:
            return "resume"
        n_total, per = _traffic(cfg)
        raise CheckpointError(f"{out} holds a checkpoint of this rail study at {state.distance * per:.6g} of "
                              f"{n_total * per:.6g} Mt ({state.distance:.6g} of {n_total:.6g} passages): "
                              + both.format("continues it", "discards it and starts again"))
    if path.exists():
        try:
            r = read_rail_results(path)
        except CheckpointError as exc:
            if resume == "auto":
                warnings.warn(f"starting the rail study again: {exc}", RuntimeWarning, stacklevel=3)
                return "start"
            raise CheckpointError(f"{out} holds a rail study result that cannot be read ({exc}): --overwrite "
                                  "(overwrite=True) replaces it; or choose another output folder") from exc
        if r.config_digest != cfg.digest:
            if resume == "auto":
                return "start"
            raise CheckpointError(f"{path} belongs to a different config; run with --overwrite (overwrite=True) "
                                  "to replace it, or choose another output folder")
        if not resume:
            raise CheckpointError(f"{out} holds a rail study result ({path.name}) of this config: "
                                  + both.format("returns it as it is", "runs it again"))
        return "done"
    return "start"


def remove_rail_checkpoint(out) -> None:
    """Delete the rail study's checkpoint in ``out`` (its base first: a journal without its base is never read)."""
    ckpt = pathlib.Path(out) / RAIL_CHECKPOINT_NAME
    for p in (ckpt, journal_path(ckpt)):
        p.unlink(missing_ok=True)


def rail_operator(cfg: StudyConfig, *, device=None, wheel_result=None):
    """(operator, labels): the :class:`railwear.evolution.RailWearOperator` of the rail study of
    ``cfg`` and the labels of its wheel population (:func:`rail_population`)."""
    from .build import _profiles, _vehicle, build_law, case_laws, chain_options  # (build imports the config)

    wheel, rail = _profiles(cfg)
    ds = cfg.si("rail", "resample")
    if ds and ds > 0:
        rail = rail.resampled(ds)
    wheels, labels = rail_population(cfg, wheel, wheel_result)
    setup, geometry_kw, model_kw = chain_options(cfg)
    operator_kw = dict(contact_law=cfg["contact"]["law"], geometry_kw=geometry_kw, model_kw=model_kw,
                       power_kw={"averaging": averaging_of(cfg.values), "cellwise": cfg["wear"]["cellwise"]},
                       device=device)
    if cfg.values.get("case"):  # the traffic of the rail's site: shares of the passages
        from .cases import build_cases

        cases = build_cases(cfg)
        sites = {None if c.curve is None else (c.curve.radius, c.curve.direction, c.curve.superelevation)
                 for c in cases}
        if len(sites) > 1:
            raise ConfigError("case: the [[case]] tables of a rail study must share one curve (radius, direction, "
                              f"superelevation), got {sorted(map(str, sites))} (a 'balanced' superelevation at "
                              "different speeds gives different cants)")
        operator_kw["cases"] = cases
        operator_kw["laws"] = case_laws(cfg, cases)
    op = RailWearOperator(rail, wheels, setup, _vehicle(cfg), cfg.si("study", "speed"), build_law(cfg),
                          **operator_kw)
    return op, labels


def rail_integrator(cfg: StudyConfig, n_total):
    """The rail study's integrator over ``n_total`` axle passages (``integrator.method`` when
    adaptive, else rk23; steps from a tenth of the traffic, at most half, at least 1e-6 of it)."""
    it = cfg["integrator"]
    method = it["method"] if it["method"] in ("rk12", "rk23") else "rk23"
    return make_integrator(method, rtol=it["rtol"], atol=cfg.si("integrator", "atol"), first_step=n_total / 10.0,
                           max_step=n_total / 2.0, min_step=n_total * 1e-6,
                           max_depth_per_step=cfg.si("integrator", "max_depth_per_step"),
                           total_distance=n_total, variable=PASSAGES)


def run_rail_part(cfg: StudyConfig, out, *, device=None, progress=True, wheel_result=None, resume=False):
    """Run the rail study of ``cfg`` into the folder ``out``; returns the path of ``rail.h5``.

    After every accepted step the state is committed to ``out/rail_checkpoint.h5``
    (:class:`railwear.study.Checkpoint`); the caller removes it (:func:`remove_rail_checkpoint`)
    once its final stage is done. ``resume``: continue what ``out`` holds -- the checkpoint
    (one of another config raises :class:`railwear.CheckpointError`), or, without one, a
    complete ``rail.h5`` of this config, returned as is -- else start from the new rail.
    The folder rules are the caller's (:func:`rail_folder`).
    ``wheel_result``: the result file of the wheel study just run (``study.wear = "both"``)."""
    t0 = time.perf_counter()
    out = pathlib.Path(out)
    path, ckpt = out / RAIL_RESULT_NAME, out / RAIL_CHECKPOINT_NAME
    if resume and not ckpt.exists() and path.exists() and read_rail_results(path).config_digest == cfg.digest:
        return path
    op, labels = rail_operator(cfg, device=device, wheel_result=wheel_result)
    n_total, per = _traffic(cfg)
    integ = rail_integrator(cfg, n_total)
    # a failed write (full disk, file-size limit) says whether the checkpoint is valid, as the wheel study's
    disk = functools.partial(failed_writes, out, ckpt,
                             at=lambda n: f"{n:.6g} of {n_total:.6g} axle passages ({n * per:.6g} Mt)")
    if resume and ckpt.exists():
        with disk("the rail study's checkpoint"):
            checkpoint, state, hist = Checkpoint.open(ckpt, cfg, s=op.s)
    else:
        checkpoint = Checkpoint(ckpt, cfg)
        state = integ.initial_state(np.zeros_like(op.s))
        hist = History(s=op.s, circumference=float("nan"), V=op.V,
                       reference={"rail_y": op.rail.y, "rail_z": op.rail.z})
    bar = None
    if progress:
        import sys

        from tqdm.auto import tqdm

        bar = tqdm(total=n_total * per, unit="Mt", desc="rail study", initial=state.distance * per, file=sys.stderr,
                   mininterval=1.0, bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} Mt [{elapsed}<{remaining}{postfix}]")

    def after(step):
        if bar is not None:
            bar.update(step.h * per)
            bar.set_postfix_str(f"step {step.h:.3g} {integ.variable.unit}, max wear {np.max(step.state.w) * 1e3:.3f} mm")

    def first(st):
        if st.distance < n_total:
            integ.ensure_f0(op, st)

    try:
        state = march(state, n_total, hist=hist, checkpoint=checkpoint, disk=disk, what="the rail study's checkpoint",
                      first=first, step=lambda st, end: integ.step(op, st, end), after=after)
    finally:
        if bar is not None:
            bar.close()
    res = rail_study_result(op, hist.distance, hist.w, hist.energy)
    with disk("the rail study's result file"):
        _write(path, res, cfg, op.rail, labels, op.V, time.perf_counter() - t0, state)
    return path

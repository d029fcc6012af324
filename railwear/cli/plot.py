"""Redraw every figure of a wear study from its result file (study.h5).

Writes into the output folder (default: the result file's folder):

  wear_profiles.png      the wheel profile new and worn, and the wear depth w(s)
  power_map.png          time-mean frictional power density along the profile over the life
  wear_power.png         the wheel's frictional power (over the profile) against distance,
                         one point per recorded state (Fig. 11)
  conicity.png           equivalent conicity against distance (when recorded)
  contact_positions.png  contact positions on the wheel against distance
  steps.png              step sizes and wear per step of the integrator
  wheel_measures.png     EN 15313 wheel measures (Sd, Sh, qR) and diameter loss against
                         distance (a wheelset study: the synthetic operator records none)

and, when the file holds the profiles (a wheelset study) and --no-stages is
not given, the earlier stages' figures of the new and of the final worn wheel:
geometry_initial/ and geometry_final/ (the figures of 'railwear geometry')
and hunting_*.png, phase_*.png (Figs. 9-10): a run of the study's vehicle
(vehicle.model: the wheelset, or the bogie, whose figures draw both its
wheelsets, leading and trailing, labelled) at the study's speed from the
study's initial state, drawn after the study's transient
(dynamics.t_transient) over the window the study's mean was taken over (the
recorded averaging time, at most 2 s), flange contact marked.
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from ..errors import RailwearError
from .options import add_device_option

HELP = "redraw all figures from a study's result file"

#: shortest and longest window [s] after the transient drawn by the stage figures' wheelset run
STAGE_WINDOW = (0.5, 2.0)
#: output interval [s] of the stage figures' wheelset run (at most)
STAGE_DT = 1e-3


def add_arguments(parser):
    parser.add_argument("results", help="a study result file (study.h5)")
    parser.add_argument("--out", default=None, help="output folder (default: the result file's folder)")
    parser.add_argument("--no-stages", action="store_true",
                        help="only the study's own figures (not the geometry and wheelset ones)")
    parser.add_argument("--compare", nargs="+", default=None, metavar="STUDY_H5",
                        help="also draw compare_studies.png: the final worn profiles of this study and of these "
                             "(e.g. the same study with hertz+fastsim and with numerical+exact patches)")
    add_device_option(parser)


def _stage_inputs(r):
    """(new wheel, worn wheel, rail, StudyConfig) of a result file that holds the profiles, else None."""
    from ..study import StudyConfig, reference_profiles

    pr = reference_profiles(r)
    if pr is None or pr[1] is None:
        return None
    wheel_new, rail = pr
    wheel_worn = dataclasses.replace(wheel_new.offset(r["w"][-1]), name="worn wheel")
    return wheel_new, wheel_worn, rail, StudyConfig(r["config"])


def stage_window(r, record, cfg) -> tuple:
    """(t_transient, window) [s] of the stage figures' wheelset run for record ``record`` of a study.

    The transient is the study's ``dynamics.t_transient``; the window the time the
    study averaged that record's mean power over (``info["t_total"]``), else
    ``dynamics.t_max``, kept within :data:`STAGE_WINDOW`.
    """
    t_tr = float(cfg.si("dynamics", "t_transient"))
    tt = r["info"].get("t_total")
    window = float(cfg.si("dynamics", "t_max"))
    if tt is not None and np.size(tt) and np.isfinite(np.asarray(tt, dtype=float).reshape(-1)[record]):
        window = float(np.asarray(tt, dtype=float).reshape(-1)[record])
    return t_tr, float(np.clip(window, *STAGE_WINDOW))


def _wheelset_run(wheel, rail, setup, cfg, V, t_transient, window):
    """A run of the study's vehicle over ``t_transient + window`` [s] on a pair, from the study's initial
    state, with the study's wheelset, creep law, table grids and integrator (``dynamics.engine``, at the wear
    chain's tolerance :data:`railwear.wear.ENGINE_RTOL`; output every :data:`STAGE_DT` s at most):
    the wheelset's, or for ``vehicle.model = "bogie"`` the bogie's (both wheelsets in the frame of the
    ``[bogie]`` parameters; a 4-component initial state is that of each of its three bodies, as in the
    wear stage)."""
    from ..geometry import WheelRailGeometry
    from ..study import bogie_params
    from ..wear import ENGINE_RTOL
    from ..wheelset import N_BOGIE_STATE, BogieModel, WheelsetModel, WheelsetParams

    geo = WheelRailGeometry(wheel, rail, setup, grid=cfg.si("geometry", "grid"))
    params = WheelsetParams(**{k: cfg.si("vehicle", k) for k in cfg["vehicle"] if k != "model"})
    model_kw = {k: cfg.si("geometry", k) for k in ("y_max", "n_y", "yaw_max", "n_yaw")
                if cfg["geometry"][k] is not None}
    model = WheelsetModel(geo, params, contact_law=cfg["contact"]["law"], **model_kw)
    x0 = cfg["dynamics"]["initial_state"]
    if cfg["vehicle"].get("model", "wheelset") == "bogie":
        model = BogieModel(model, bogie_params(cfg))
        if np.size(x0) == 4:
            x0 = np.tile(np.asarray(x0, dtype=np.float64), N_BOGIE_STATE // 4)
    t_end = t_transient + window
    dt = min(float(cfg.si("dynamics", "dt_sample")), STAGE_DT)
    engine = cfg["dynamics"]["engine"]        # the study's integrator, at the wear chain's tolerance
    return model.simulate(V, (0.0, t_end), x0, t_eval=np.linspace(0.0, t_end, int(round(t_end / dt)) + 1),
                          method="dopri5" if engine == "batch" else "LSODA", rtol=ENGINE_RTOL[engine])


def stage_figures(r, out) -> list:
    """The earlier stages' figures for the initial and the final profile of a study.

    * contact geometry (:func:`railwear.cli.geometry.draw_geometry`) of the new and of
      the final worn wheel -> ``geometry_initial/``, ``geometry_final/``;
    * wheelset (Figs. 9-10): hunting time history and phase plot of a run of the study's
      vehicle (its wheelset, or its bogie: both wheelsets drawn, labelled leading and
      trailing) at the study's speed from its initial state on each profile, drawn after
      the study's transient over the window of :func:`stage_window`, flange contact marked ->
      ``hunting_initial.png``, ``phase_initial.png``, ``hunting_final.png``,
      ``phase_final.png``.

    ``r``: contents of the result file (:func:`railwear.study.read_results`). Needs
    the profiles in the file (a wheelset study; otherwise nothing is drawn); a stage
    whose computation fails (a railwear error) is reported and skipped, the study's own
    figures are never lost; an I/O error (a full disk) is raised.
    Returns the paths written.
    """
    from .. import plots
    from ..geometry import TrackSetup
    from ..plots import wheelset as wplots
    from .geometry import draw_geometry

    out = pathlib.Path(out)
    try:
        inputs = _stage_inputs(r)
    except RailwearError as exc:
        print(f"railwear plot: the profiles cannot be rebuilt ({exc}); stage figures skipped")
        return []
    if inputs is None:
        return []
    wheel_new, wheel_worn, rail, cfg = inputs
    made = []
    try:
        setup = TrackSetup(**{k: cfg.si("track", k) for k in cfg["track"]})
    except RailwearError as exc:
        print(f"railwear plot: the track set-up of the study cannot be rebuilt ({exc}); stage figures skipped")
        return made
    V = float(r["attrs"].get("speed_m_s", cfg.si("study", "speed")))
    grid = cfg.si("geometry", "grid")
    for tag, wheel, rec in (("initial", wheel_new, 0), ("final", wheel_worn, -1)):
        try:
            made.extend(p for p in draw_geometry(wheel, rail, setup, out / f"geometry_{tag}", grid=grid)
                        if p.suffix == ".png")
        except RailwearError as exc:
            print(f"railwear plot: geometry figures for the {tag} profile failed: {exc}")
        try:
            t_tr, window = stage_window(r, rec, cfg)
            sim = _wheelset_run(wheel, rail, setup, cfg, V, t_tr, window)
            made.append(plots.save_figure(wplots.plot_hunting(sim, t_transient=t_tr), out / f"hunting_{tag}.png",
                                          dpi=wplots.DPI))
            made.append(plots.save_figure(wplots.plot_phase(sim, t_transient=t_tr), out / f"phase_{tag}.png",
                                          dpi=wplots.DPI))
        except RailwearError as exc:
            print(f"railwear plot: wheelset figures for the {tag} profile failed: {exc}")
    return made


def draw_study(path, outdir=None, *, stages=True) -> list:
    """Draw all figures of a study from its result file; returns the paths written.

    Parameters
    ----------
    path : path-like
        The result file (``study.h5``, or a rail study's ``rail.h5``; a ``rail.h5`` beside
        ``study.h5`` is drawn too).
    outdir : path-like, optional
        Output folder (default: the result file's folder).
    stages : bool
        Also the stage figures of :func:`stage_figures`.
    """
    from .. import plots
    from ..plots import study as splots
    from ..study import read_results

    from ..study import RAIL_RESULT_NAME, read_rail_results

    path = pathlib.Path(path)
    out = pathlib.Path(outdir) if outdir is not None else path.parent
    made = []
    if path.name != RAIL_RESULT_NAME:
        r = read_results(path)
        made = [plots.save_figure(fig, out / name, dpi=splots.DPI) for name, fig in plots.study_figures(r).items()]
        if stages:
            made.extend(stage_figures(r, out))
    rail = path if path.name == RAIL_RESULT_NAME else path.parent / RAIL_RESULT_NAME
    if rail.is_file():  # a rail study (study.wear = "rail" or "both"): its figures too
        rr = read_rail_results(rail)
        made.extend(plots.save_figure(fig, out / name, dpi=plots.rail.DPI) for name, fig in
                    plots.rail_figures(rr).items())
    return made


def draw_comparison(paths, outdir) -> pathlib.Path:
    """``compare_studies.png`` (:func:`railwear.plots.fig_compare_studies`) of the result files ``paths``
    into ``outdir``; returns its path."""
    from .. import plots
    from ..plots import study as splots
    from ..study import read_results

    results = [read_results(p) for p in paths]
    return plots.save_figure(plots.fig_compare_studies(results), pathlib.Path(outdir) / "compare_studies.png",
                             dpi=splots.DPI)


def run(args) -> int:
    for p in draw_study(args.results, args.out, stages=not args.no_stages):
        print(p)
    if args.compare:
        out = pathlib.Path(args.out) if args.out is not None else pathlib.Path(args.results).parent
        print(draw_comparison([args.results, *args.compare], out))
    return 0

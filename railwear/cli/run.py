"""Run a wear study: the wheel profile evolves by dw/dd = F(d, w) over the configured
running distance (study.wear = "wheel", the default); with study.wear = "rail" the rail
wears instead, under a wheel population over the traffic rail.mgt [Mt], and with "both"
the wheel study runs first and the rail then wears under its worn wheels (rail.h5).

Without a config file the built-in default study runs (railwear run
--print-config shows it as TOML); --example NAME runs the example study NAME
installed with the package (railwear/data/examples/NAME.toml; --example route: a mixed route of tangent track and curves, a
load collective) into ./railwear-NAME. The output folder receives:

  study.h5           the result file (history of the wear depth, power, diagnostics)
  rail.h5            the rail study's result file (study.wear = "rail" or "both")
  timings.json       wall time per stage (not part of the result)
  *.png              the study's figures (output.figures), and the geometry and
                     wheelset figures of the initial and final profiles
                     (output.stage_figures), drawn from study.h5 as by
                     'railwear plot'

After every accepted step the runner commits a checkpoint (checkpoint.h5
and its journal; the rail study's: rail_checkpoint.h5); --resume continues a
killed run from it and ends with the same result as an uninterrupted run.
The run is complete once its figures are drawn: the checkpoint is removed
only then, so --resume after a kill in the figure stage draws them. The output folder holds one study: it is locked
while a run is in it (a second run into it is refused, naming the first),
and a folder that holds a checkpoint or a result is not started over unless
told: --resume continues (or finishes) it, --overwrite discards it. The
command keeps the C heap of a long run flat (a process-wide allocator setting
of glibc; no result changes).
"""

from __future__ import annotations

import pathlib
import sys

from ..errors import ConfigError
from .options import add_device_option

#: the example studies installed with the package (``railwear run --example NAME``:
#: ``railwear/data/examples/NAME.toml``)
EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "data" / "examples"

HELP = "run a wear study from a TOML config (default: the built-in study)"


def add_arguments(parser):
    parser.add_argument("config", nargs="?", default=None,
                        help="study config (TOML); default: the built-in default study")
    parser.add_argument("--example", default=None, metavar="NAME",
                        help=f"run the example study NAME ({', '.join(example_names()) or 'none found'}); "
                             "its output folder is ./railwear-NAME unless --out is given")
    start = parser.add_mutually_exclusive_group()
    start.add_argument("--resume", action="store_true",
                       help="continue (or finish) the stopped run of the output folder from its checkpoint")
    start.add_argument("--overwrite", action="store_true",
                       help="discard the checkpoint and result the output folder holds and start again")
    parser.add_argument("--out", default=None, help="output folder (default: study.output_dir of the config)")
    add_device_option(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--print-config", action="store_true", help="print the validated config as TOML and exit")


def example_path(name) -> pathlib.Path:
    """The config of the example study ``name`` (``railwear/data/examples/<name>.toml``);
    a :class:`railwear.ConfigError` naming the examples there when it is missing."""
    path = EXAMPLES / f"{name}.toml"
    if not path.is_file():
        raise ConfigError(f"--example: no example study {name!r} (looked for {path}); examples: "
                          f"{', '.join(example_names()) or 'none'}")
    return path


def example_names() -> list:
    """The example studies (``railwear/data/examples/*.toml``) by name."""
    return sorted(p.stem for p in EXAMPLES.glob("*.toml")) if EXAMPLES.is_dir() else []


def run(args) -> int:
    import numpy as np

    from ..study import RAIL_RESULT_NAME, load_config, run_study
    from .plot import draw_study

    if getattr(args, "example", None) is not None:
        if args.config is not None:
            raise ConfigError("give a config file or --example, not both")
        args.config = str(example_path(args.example))
        if args.out is None:
            args.out = str(pathlib.Path.cwd() / f"railwear-{args.example}")
    cfg = load_config(args.config)
    if args.print_config:
        print(cfg.to_toml())
        return 0
    figures = []
    finalize = None
    if cfg["output"]["figures"]:
        def finalize(res):  # the run's last stage: it is complete once its figures are drawn
            figures[:] = draw_study(res.path, res.outdir, stages=cfg["output"]["stage_figures"])

    res = run_study(cfg, outdir=args.out, resume=args.resume, overwrite=args.overwrite,
                    progress=not args.no_progress, bound_heap=True, finalize=finalize)
    if res.path.name != RAIL_RESULT_NAME:
        print(f"railwear run: {res.distance / 1e3:.0f} km, max wear {res.max_wear * 1e3:.3f} mm, {res.n_steps} "
              f"steps, {res.n_evals} operator evaluations, {res.n_rejected} rejected, {res.wall_time:.1f} s")
        print(f"results: {res.path}")
    if res.rail_path is not None:
        rr = res.read_rail()
        print(f"railwear run: rail {rr.mgt[-1]:.3g} Mt, max rail wear {np.max(rr.w[-1]) * 1e3:.3f} mm, head loss "
              f"{rr.head_loss[-1] * 1e3:.3f} mm, gauge-face wear {rr.gauge_face_wear[-1] * 1e3:.3f} mm, "
              f"{rr.n_steps} steps, {rr.n_evals} operator evaluations, {rr.n_rejected} rejected")
        print(f"results: {res.rail_path}")
    for f in figures:
        print(f"figure:  {f}")
    if finalize is not None and not res.timings:
        print(f"the study was complete already (figures included); 'railwear plot {res.path}' redraws them")
    for msg in res.parted_means():  # the uniqueness checks of study.h5 (checks/uniqueness) that failed
        print(f"railwear run: warning: {msg}", file=sys.stderr)
    return 0

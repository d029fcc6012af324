"""How smooth is a load collective's wear operator in the profile? Evidence for the route example.

    python benchmarks/route_sensitivity.py [--study STUDY_H5 --at KM] [--case NAME]
                                           [--windows 4] [--amplitudes 1e-12,1e-7,-1e-7]

Builds the operator of the route example (``railwear/data/examples/route.toml``; with
``--study``, the config recorded in that result file), optionally reduced to one load case
(``--case``), and evaluates its time-mean power on one profile: the new wheel, or with
``--study`` the worn wheel of that study at ``--at`` km (interpolated linearly between the
recorded states), and the same profile plus a smooth bump of each ``--amplitudes`` [m] (a
Gaussian of 10 mm width at the middle of the wheel's grid; 1e-12 m is round-off of the
profile, 1e-7 m a tenth of a micrometre). For each averaging window ``--windows`` [s]
(``dynamics.t_max``; the example's is 4 s) it prints, per case, the relative L2 difference
of the case's power on the profile grid from the unperturbed one, the case's line power
[W/m] and its share of time in flange contact. A smooth operator moves in proportion to the
bump; a trajectory that grazes a contact (touches it or not, depending on the profile) moves
the mean by a fixed amount that falls only as 1 / window.

The last line printed is one JSON object with all numbers.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

from railwear.study import read_results
from railwear.study.build import build_operator
from railwear.study.config import load_config

ROUTE = pathlib.Path(__file__).resolve().parents[1] / "railwear" / "data" / "examples" / "route.toml"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=None, help="a route study's study.h5 (its config and worn wheels)")
    ap.add_argument("--at", type=float, default=0.0, help="running distance of the profile [km] (with --study)")
    ap.add_argument("--case", default=None, help="keep only the load case of this name")
    ap.add_argument("--windows", default="4", help="averaging windows t_max [s], comma-separated")
    ap.add_argument("--amplitudes", default="1e-12,1e-7,-1e-7", help="bump amplitudes [m], comma-separated")
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args(argv)
    if args.study is None:
        cfg, w0 = load_config(ROUTE), None
    else:
        res = read_results(args.study)
        cfg = load_config(json.loads(json.dumps(res.config)), base_dir=pathlib.Path(args.study).parent)
        d, W = np.asarray(res.distance), np.asarray(res.w)
        w0 = np.array([np.interp(args.at * 1e3, d, W[:, k]) for k in range(W.shape[1])])
    if args.case is not None:
        cases = [c for c in cfg.to_dict().get("case", []) if c.get("name") == args.case]
        if not cases:
            raise SystemExit(f"no load case named {args.case!r}")
        cfg = cfg.replace(case=cases)
    amps = [float(a) for a in args.amplitudes.split(",")]
    out = {"study": args.study, "at_km": args.at, "case": args.case, "amplitudes_m": amps, "windows": {}}
    for t_max in (float(t) for t in args.windows.split(",")):
        op = build_operator(cfg.replace(dynamics={"t_max": t_max}), args.device)
        op.uniqueness_at = ()   # the evidence is the operator's value, not its uniqueness check
        s = np.asarray(op.s)
        w = np.zeros_like(s) if w0 is None else w0
        bump = np.exp(-(((s - 0.5 * (s[0] + s[-1])) / 0.01) ** 2))
        runs = []
        for a in [0.0] + amps:
            info = op.evaluate(args.at * 1e3, w + a * bump).info
            runs.append((np.atleast_2d(np.asarray(info["case_power"])), info))
        P0 = runs[0][0]
        rel = [(np.linalg.norm(P - P0, axis=1) / np.linalg.norm(P0, axis=1)).tolist() for P, _ in runs[1:]]
        row = {"rel_l2": rel,
               "line_power_W_per_m": [np.asarray(i["case_line_power"]).ravel().tolist() for _, i in runs],
               "flange_fraction": [np.asarray(i["case_flange_fraction"]).ravel().tolist() for _, i in runs]}
        out["windows"][t_max] = row
        print(f"t_max {t_max:g} s: relative L2 per case for bumps {amps} m: "
              f"{[np.round(r, 4).tolist() for r in rel]}; flange contact share "
              f"{[np.round(f, 4).tolist() for f in row['flange_fraction']]}", flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()

"""Benchmark of the wheelset model's contact table build on the CPU: the geometry launches
cut over the cores (``railwear.geometry.engine._launch_rows``) against one launch each, in
the same process, on the default study's table (new S1002 on UIC60 1:40).

    python benchmarks/bench_table.py [--repeat 5]

Prints the median time of ``op.vehicle_model(geometry)`` (the table over lateral shift and
yaw, roll solved: what every operator evaluation of a study builds) both ways, their ratio,
and checks that the two tables are the same bit for bit. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import railwear.geometry.engine as engine
from railwear._warp import cpu_threads
from railwear.geometry import WheelRailGeometry
from railwear.study import build_operator, load_config


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed builds per variant (median)")
    args = ap.parse_args()
    op = build_operator(load_config(None), device="cpu")
    worn = op.worn_profiles(np.zeros(op.n_state))

    def build():
        geo = WheelRailGeometry(worn, op.rail, op.setup, device=op.device, **op.geometry_kw)
        t = time.perf_counter()
        model = op.vehicle_model(geo)
        return time.perf_counter() - t, model

    build()                                        # compile and warm up
    split_evals = engine._PART_EVALS
    times = {"one launch": [], "split": []}
    tables = {}
    try:
        for _ in range(args.repeat):
            for name, part in (("one launch", 10**15), ("split", split_evals)):
                engine._PART_EVALS = part
                dt, model = build()
                times[name].append(dt)
                tables[name] = model
    finally:
        engine._PART_EVALS = split_evals
    a, b = (tables[k].table for k in ("one launch", "split"))
    same = all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("ws", "flat", "roll", "dz"))
    med = {k: float(np.median(v)) for k, v in times.items()}
    ratio = med["one launch"] / med["split"]
    print(f"table build: one launch {med['one launch']:.3f} s, split {med['split']:.3f} s "
          f"(median of {args.repeat}), x{ratio:.2f}; bit-identical: {same}")
    print(json.dumps({"median_s": med, "ratio": round(ratio, 3), "bit_identical": bool(same),
                      "cores": cpu_threads()}))


if __name__ == "__main__":
    main()

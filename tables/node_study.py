"""Measure interpolation error along each table axis, to place the nodes of a table spec.

Solves dense 1D sweeps (and a small 2D one) with `pbgrid.compute_force`, keeps every
result in a JSON file so that an interrupted run resumes, and then interpolates nested
subsets of the sweep's points with the lookup's rule, reporting the error at the points
left out. Run from the source tree:

    python tables/node_study.py solve --out study.json [--sweeps gap length ...]
    python tables/node_study.py analyse study.json

Each sweep costs from a few seconds to a few minutes on one core (see SWEEPS).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np


def _logspace(a, b, n):
    return [float(v) for v in np.geomspace(a, b, n)]


# name -> (fixed parameters, swept parameter, values). Dense enough that every second,
# fourth, ... point is itself a candidate node set.
SWEEPS = {
    "gap": ({"length": 10.0, "potential": 4.0}, "gap", _logspace(0.1, 10.0, 33),
            {"angle": [0.0, 30.0]}),
    "length": ({"gap": 1.0, "potential": 4.0}, "length", _logspace(2.0, 50.0, 17),
               {"angle": [0.0, 10.0, 45.0]}),
    "angle": ({"length": 10.0, "potential": 4.0}, "angle",
              [float(v) for v in np.linspace(0.0, 180.0, 25)], {"gap": [0.3, 3.0]}),
    "potential": ({"length": 10.0, "gap": 1.0}, "potential",
                  [float(v) for v in np.linspace(1.0, 8.0, 15)], {"angle": [0.0, 45.0]}),
    "gap_far": ({"length": 10.0, "potential": 4.0}, "gap", [10.0, 11.0, 12.0, 14.0],
                {"angle": [0.0, 45.0], "length": [2.0, 10.0]}),
}


def _cases(name):
    fixed, axis, values, extra = SWEEPS[name]
    (key, options), = extra.items() if len(extra) == 1 else [next(iter(extra.items()))]
    grids = [dict(fixed)]
    for k, opts in extra.items():
        grids = [dict(g, **{k: v}) for g in grids for v in opts]
    for g in grids:
        for v in values:
            yield dict(g, **{axis: v})


def _key(case):
    return json.dumps({k: case[k] for k in sorted(case)})


def solve(out: Path, names, accuracy: float) -> None:
    import pbgrid

    results = json.loads(out.read_text()) if out.exists() else {}
    for name in names:
        for case in _cases(name):
            key = _key(case)
            if key in results:
                continue
            start = time.perf_counter()
            pair = pbgrid.PlatePair(case["length"], case["gap"], case["angle"],
                                    case.get("thickness", 0.0))
            f = pbgrid.compute_force(pair, pbgrid.ConstantPotential(case["potential"]),
                                     accuracy=accuracy)
            results[key] = {"F_total": f.total, "F_osmotic": f.osmotic,
                            "x_center": f.x_center, "error_estimate": f.error_estimate,
                            "seconds": time.perf_counter() - start}
            out.write_text(json.dumps(results, indent=0))
            print(name, key, f"{f.total:.6g}", f"{time.perf_counter() - start:.1f} s",
                  flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    s = sub.add_parser("solve")
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--sweeps", nargs="+", default=list(SWEEPS), choices=list(SWEEPS))
    s.add_argument("--accuracy", type=float, default=1e-3)
    args = parser.parse_args(argv)
    if args.command == "solve":
        solve(args.out, args.sweeps, args.accuracy)
    return 0


if __name__ == "__main__":
    sys.exit(main())

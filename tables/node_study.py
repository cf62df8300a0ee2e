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


# name -> (fixed parameters, swept parameter, values, the other parameters: a product of
# value lists, or a list of cases). Dense enough that every second, fourth, ... point is
# itself a candidate node set.
SWEEPS = {
    "gap": ({"length": 10.0, "potential": 4.0}, "gap", _logspace(0.1, 10.0, 33),
            {"angle": [0.0, 30.0]}),
    "length": ({"gap": 1.0, "potential": 4.0}, "length", _logspace(2.0, 50.0, 17),
               {"angle": [0.0, 10.0, 45.0]}),
    "angle": ({"length": 10.0, "potential": 4.0}, "angle",
              [float(v) for v in np.linspace(0.0, 180.0, 25)], {"gap": [0.3, 3.0]}),
    "potential": ({"length": 10.0, "gap": 1.0}, "potential",
                  [float(v) for v in np.linspace(1.0, 8.0, 15)], {"angle": [0.0, 45.0]}),
    # ln F is nearly linear in u0 at small gaps (the mid-plane potential follows u0) and
    # saturates with u0 at large ones (the far field goes as tanh(u0 / 4)).
    "potential_gap": ({"length": 10.0}, "potential",
                      [float(v) for v in np.linspace(1.0, 8.0, 15)],
                      {"gap": [0.1, 0.3, 3.0, 8.0], "angle": [0.0, 30.0]}),
    "potential_fine": ({"length": 10.0, "angle": 0.0}, "potential",
                       [float(v) for v in np.linspace(1.0, 8.0, 29)], {"gap": [0.1, 0.15, 0.5]}),
    "angle_small": ({"gap": 1.0, "potential": 4.0}, "angle",
                    [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0,
                     25.0, 30.0, 37.5, 45.0], {"length": [2.0, 10.0, 50.0]}),
    "angle_tiny": ({"gap": 0.1, "potential": 4.0}, "angle",
                   [0.0, 0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0], {"length": [10.0, 50.0]}),
    "length_far": ({"gap": 1.0, "potential": 4.0}, "length", [50.0, 70.0, 100.0],
                   {"angle": [0.0, 5.0, 30.0]}),
    "gap_far": ({"length": 10.0, "potential": 4.0}, "gap", [10.0, 11.0, 12.0, 14.0],
                {"angle": [0.0, 45.0], "length": [2.0, 10.0]}),
    # Thick constant-charge plates (tables/charge.toml).
    "charge": ({"length": 10.0, "gap": 1.0, "thickness": 0.5}, "charge",
               _logspace(0.5, 100.0, 13), {"angle": [0.0, 45.0]}),
    "charge_gap": ({"length": 10.0, "charge": 10.0, "thickness": 0.5}, "gap",
                   _logspace(0.1, 10.0, 17), {"angle": [0.0]}),
    "charge_thickness": ({"length": 2.0, "gap": 1.0, "charge": 10.0}, "thickness",
                         [0.1, 0.2, 0.5, 1.0, 1.5, 1.9], {"angle": [0.0, 90.0]}),
    # Where the validation of the length-50 slice of charge.toml's first nodes missed
    # (docs/lookup.md, "Node placement"): a list of cases instead of a product.
    "charge_angle": ({"length": 50.0}, "angle",
                     [90.0, 100.0, 110.0, 120.0, 127.5, 135.0, 142.5, 150.0, 155.0, 160.0,
                      165.0, 170.0, 175.0, 180.0],
                     [{"gap": 0.386, "charge": 94.6, "thickness": 1.29},
                      {"gap": 0.28, "charge": 2.48, "thickness": 0.151},
                      {"gap": 1.295, "charge": 0.847, "thickness": 1.035},
                      {"gap": 0.127, "charge": 13.7, "thickness": 0.765}]),
    "charge_thickness_angle": ({"length": 50.0}, "thickness", _logspace(0.1, 1.6, 13),
                               [{"gap": 0.631, "angle": 120.0, "charge": 1.2},
                                {"gap": 0.185, "angle": 180.0, "charge": 2.9},
                                {"gap": 0.631, "angle": 30.0, "charge": 1.2}]),
    "charge_low": ({"length": 50.0}, "charge", _logspace(0.5, 100.0, 13),
                   [{"gap": 0.631, "angle": 45.0, "thickness": 1.6},
                    {"gap": 0.858, "angle": 60.0, "thickness": 0.1}]),
    "charge_length": ({}, "length", _logspace(2.0, 50.0, 11),
                      [{"gap": 0.631, "angle": a, "charge": 1.2, "thickness": 0.65}
                       for a in (0.0, 30.0, 120.0)]
                      + [{"gap": 0.185, "angle": 180.0, "charge": 2.9, "thickness": 0.5},
                         {"gap": 2.15, "angle": 8.0, "charge": 17.0, "thickness": 0.25}]),
}


def _cases(name):
    fixed, axis, values, extra = SWEEPS[name]
    if isinstance(extra, list):
        grids = [dict(fixed, **case) for case in extra]
    else:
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
            surface = (pbgrid.ConstantCharge(case["charge"]) if "charge" in case
                       else pbgrid.ConstantPotential(case["potential"]))
            f = pbgrid.compute_force(pair, surface, accuracy=accuracy)
            results[key] = {"F_total": f.total, "F_osmotic": f.osmotic,
                            "x_center": f.x_center, "error_estimate": f.error_estimate,
                            "seconds": time.perf_counter() - start}
            out.write_text(json.dumps(results, indent=0))
            print(name, key, f"{f.total:.6g}", f"{time.perf_counter() - start:.1f} s",
                  flush=True)


def _lines(name, results):
    """The sweep's solved lines: (fixed parameters, swept values, results per value)."""
    fixed, axis, values, extra = SWEEPS[name]
    lines = {}
    for case in _cases(name):
        r = results.get(_key(case))
        if r is None:
            continue
        rest = tuple(sorted((k, v) for k, v in case.items() if k != axis))
        lines.setdefault(rest, []).append((case[axis], r))
    return axis, lines


def rule_errors(axis, x, F, Fm, xc, lengths, transform, width, order, scale, nodes,
                surface="potential", value=4.0, thickness=0.0):
    """Errors at the points left out when the points at indices `nodes` are the nodes."""
    from pbgrid.interpolate import ForceTable, InterpolationRule

    nodes = np.asarray(nodes)
    others = np.setdiff1d(np.arange(len(x)), nodes)
    others = others[(x[others] > x[nodes[0]]) & (x[others] < x[nodes[-1]])]
    if others.size == 0:
        return None
    fixed = {"length": 10.0, "gap": 1.0, "angle": 0.0, surface: value, "thickness": thickness}
    fixed.pop(axis)
    data = {"F_total": F[nodes], "F_maxwell": Fm[nodes], "x_center": xc[nodes]}
    if axis != "length":
        fixed["length"] = float(lengths[0])
    rule = InterpolationRule((axis,), (transform,), (order,), scales=(width,),
                             force_scale=scale)
    table = ForceTable({axis: x[nodes]}, data, surface, fixed=fixed, rule=rule)
    got = table.force(**{axis: x[others]}, **{k: v for k, v in fixed.items()})
    rel = np.abs(got.total / F[others] - 1.0)
    xerr = np.abs(got.x_center - xc[others]) / lengths[others]
    share = np.abs(got.maxwell / got.total - Fm[others] / F[others])
    worst = float(x[others][np.argmax(rel)])
    return nodes.size, float(np.max(rel)), float(np.median(rel)), float(np.max(xerr)), \
        float(np.max(share)), worst


# (coordinate, its scale, order, force scale a of asinh(F / a)): a = 1e-8 interpolates
# log F, a = 1e8 interpolates F itself.
RULES = [(t, w, o, a) for t, w in (("linear", 1.0), ("log", 1.0), ("reciprocal", 1.0),
                                   ("asinh", 0.3), ("asinh", 1.0), ("asinh", 3.0))
         for o in (1, 3) for a in (1e-8, 1e8)]


def _subsets(x, wanted):
    """Candidate node sets: every k-th point, or (``wanted``) the points nearest given
    values."""
    if wanted:
        return [sorted({int(np.argmin(np.abs(x - v))) for v in wanted})]
    return [list(range(0, x.size, k)) for k in range(2, x.size) if (x.size - 1) % k == 0]


def analyse(path: Path, names, nodes=None, log_force_only=False) -> None:
    results = json.loads(path.read_text())
    for name in names:
        axis, lines = _lines(name, results)
        for rest, points in lines.items():
            points.sort()
            x = np.array([p[0] for p in points])
            F = np.array([p[1]["F_total"] for p in points])
            Fo = np.array([p[1]["F_osmotic"] for p in points])
            xc = np.array([p[1]["x_center"] for p in points])
            est = np.array([p[1]["error_estimate"] for p in points]) / F
            lengths = x if axis == "length" else np.full(x.size, dict(rest)["length"])
            known = dict(rest)
            surface = "charge" if "charge" in known or axis == "charge" else "potential"
            value = known.get(surface, 1.0)
            thickness = known.get("thickness", 0.0)
            print(f"\n== {name}: {axis} from {x[0]:g} to {x[-1]:g} ({x.size} solves), "
                  + ", ".join(f"{k} {v:g}" for k, v in rest)
                  + f"; solve error estimate max {est.max():.1e}")
            print(f"{'coordinate':<16}{'order':>5} {'value':<7}{'nodes':>6}"
                  f"{'max rel':>10}{'median':>10}{'x_c/L':>10}{'share':>10}  worst at")
            for transform, width, order, scale in RULES:
                if transform in ("log", "reciprocal") and x[0] <= 0:
                    continue
                if log_force_only and scale > 1:
                    continue
                for subset in _subsets(x, nodes):
                    r = rule_errors(axis, x, F, F - Fo, xc, lengths, transform, width, order,
                                    scale, subset, surface, value, thickness)
                    if r is None:
                        continue
                    n, mx, med, xe, sh, worst = r
                    what = "log F" if scale < 1 else "F"
                    name_ = transform if transform != "asinh" else f"asinh(x/{width:g})"
                    print(f"{name_:<16}{order:>5} {what:<7}{n:>6}{mx:>10.2e}{med:>10.2e}"
                          f"{xe:>10.2e}{sh:>10.2e}  {worst:g}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    s = sub.add_parser("solve")
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--sweeps", nargs="+", default=list(SWEEPS), choices=list(SWEEPS))
    s.add_argument("--accuracy", type=float, default=1e-3)
    a = sub.add_parser("analyse")
    a.add_argument("results", type=Path)
    a.add_argument("--sweeps", nargs="+", default=list(SWEEPS), choices=list(SWEEPS))
    a.add_argument("--nodes", type=float, nargs="+",
                   help="one candidate node set (the sweep points nearest these values) "
                        "instead of every k-th point")
    a.add_argument("--log-force", action="store_true",
                   help="only rules that interpolate log F")
    args = parser.parse_args(argv)
    if args.command == "solve":
        solve(args.out, args.sweeps, args.accuracy)
    else:
        analyse(args.results, args.sweeps, args.nodes, args.log_force)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The far-field force against full solves across the switch: one JSON line per case.

    python benchmarks/limits/switch.py [--gaps 12 13 15 20] [--full-accuracy 3e-4] [--quick]

For each configuration, compute_force(far_field=False) at --full-accuracy and
farfield.far_force at 1e-3 (and 1e-4), with their error estimates; the relative
difference should be within the sum of the estimates.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import pbgrid
from pbgrid import farfield as FF
from pbgrid.settings import NUMERICS

CONFIGS = [  # length, angle, thickness, surface
    (10.0, 0.0, 0.0, ("u", 4.0)),
    (10.0, 30.0, 0.0, ("u", 4.0)),
    (10.0, 90.0, 0.0, ("u", 4.0)),
    (2.0, 0.0, 0.0, ("u", 4.0)),
    (2.0, 90.0, 0.0, ("u", 4.0)),
    (10.0, 30.0, 0.0, ("u", 2.0)),
    (10.0, 30.0, 0.0, ("u", 8.0)),
    (10.0, 0.0, 1.0, ("u", 4.0)),
    (10.0, 0.0, 0.0, ("s", 5.0)),
    (10.0, 90.0, 0.0, ("s", 5.0)),
]


def surface_of(spec):
    kind, value = spec
    return pbgrid.ConstantPotential(value) if kind == "u" else pbgrid.ConstantCharge(value)


def full(pair, surface, accuracy):
    from pbgrid.refine import compute_force
    return compute_force(pair, surface, accuracy=accuracy, far_field=False)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--gaps", type=float, nargs="+", default=[12.0, 13.0, 15.0, 20.0])
    p.add_argument("--full-accuracy", type=float, default=3e-4)
    p.add_argument("--far-accuracy", type=float, nargs="+", default=[1e-3, 1e-4])
    p.add_argument("--configs", type=int, nargs="+")
    args = p.parse_args()
    configs = [CONFIGS[i] for i in args.configs] if args.configs else CONFIGS
    for L, angle, t, spec in configs:
        surface = surface_of(spec)
        for gap in args.gaps:
            pair = pbgrid.PlatePair(L, gap, angle, t)
            row = {"L": L, "angle": angle, "t": t, spec[0]: spec[1], "gap": gap}
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                start = time.perf_counter()
                f = full(pair, surface, args.full_accuracy)
                row["full"] = [f.total, f.error_estimate, f.x_center, f.unknowns,
                               round(time.perf_counter() - start, 2)]
                for acc in args.far_accuracy:
                    if gap < 2 * (FF.contour_distance(surface, acc) + NUMERICS.far_contour_clearance):
                        continue
                    start = time.perf_counter()
                    g = FF.far_force(pair, surface, accuracy=acc)
                    row[f"far{acc:g}"] = [g.total, g.error_estimate, g.x_center, g.unknowns,
                                         round(time.perf_counter() - start, 2),
                                         g.total / f.total - 1.0]
            row["warnings"] = [str(w.message)[:120] for w in caught]
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()

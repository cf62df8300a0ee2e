"""Extrapolation beyond the longest plate against direct solves: a one-node table at
L 20 (D 1, u0 4, the angle given) looked up at a longer plate, next to compute_force at
that length (accuracy 1e-3, its estimate). Prints one JSON line per case; the table in
docs/lookup.md ("Beyond the longest plate") comes from it.

    python benchmarks/bench_extrapolation.py
"""

from __future__ import annotations

import json

import numpy as np

import pbgrid
from pbgrid.interpolate import ForceTable

CASES = [(2.0, 40.0), (5.0, 30.0), (5.0, 40.0), (10.0, 30.0)]
NODE = 20.0


def solve(length, angle):
    return pbgrid.compute_force(pbgrid.PlatePair(length, 1.0, angle),
                                pbgrid.ConstantPotential(4.0), accuracy=1e-3, atol=0.0)


def main():
    for angle, length in CASES:
        node = solve(NODE, angle)
        table = ForceTable({"length": np.array([NODE])},
                           {"F_total": np.array([node.total]),
                            "F_maxwell": np.array([node.maxwell]),
                            "x_center": np.array([node.x_center])},
                           "potential", fixed={"gap": 1.0, "angle": angle, "potential": 4.0,
                                               "thickness": 0.0})
        got = table.force(length=length, out_of_range="extrapolate")
        want = solve(length, angle)
        print(json.dumps({
            "angle": angle, "length": length, "node_length": NODE,
            "direct": want.total, "direct_estimate": want.error_estimate,
            "extrapolated": float(got.total),
            "relative_error": float(got.total) / want.total - 1.0,
            "maxwell_direct": want.maxwell, "maxwell_extrapolated": float(got.maxwell),
            "x_center_error_over_length": (float(got.x_center) - want.x_center) / length,
        }), flush=True)


if __name__ == "__main__":
    main()

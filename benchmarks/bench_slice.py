"""Lookups in a 5-axis table against the same table at one thickness (`ForceTable.at`).

    python benchmarks/bench_slice.py [--queries N] [--out PATH]

A model force on the nodes of tables/charge.toml (6 lengths, 16 gaps, 19 angles, 9
charges, 7 thicknesses), the same random queries inside it at one thickness between
nodes, timed on one thread: a user's @njit loop calling `pbgrid._kernels.lookup.lookup`
per query and `ForceTable.force` on all of them, on the 5-axis table and on
``table.at(thickness=...)``, which the kernel's 4-axis path serves. Prints the queries
per second, their ratios and the largest difference between the two tables' forces, and
writes them to JSON (default benchmarks/results/bench_slice.json).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "results" / "bench_slice.json"
THICKNESS = 0.5     # between the nodes 0.4 and 0.65


def charge_model():
    """A ForceTable on the charge table's nodes with a smooth model force."""
    from pbgrid.interpolate import ForceTable
    from pbgrid.table.spec import load_spec

    spec = load_spec(Path(__file__).resolve().parents[1] / "tables" / "charge.toml")
    axes = {k: np.asarray(v, dtype=float) for k, v in spec.axes.items()}
    L, D, theta, s, t = np.meshgrid(*axes.values(), indexing="ij")
    alpha = np.radians(theta) / 2
    F = (8 * np.log1p(s) * np.exp(-D) * L / (1 + 2 * L * np.sin(alpha))
         * (1 + 0.2 * t * np.sin(alpha)))
    data = {"F_total": F, "F_maxwell": 0.05 * F * (1 + np.sin(alpha)),
            "x_center": L * (0.5 - 0.4 * np.sin(alpha))}
    return ForceTable(axes, data, "charge")


def main(argv=None) -> int:
    import numba

    from pbgrid.bench.environment import environment
    from pbgrid.bench.harness import measure
    from pbgrid.bench.lookups import numba_loop

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    numba.set_num_threads(1)
    full = charge_model()
    sliced = full.at(thickness=THICKNESS)
    rng = np.random.default_rng(0)
    names = ("length", "gap", "angle", "charge")
    q = np.zeros((args.queries, 5))
    for k, name in enumerate(names):
        nodes = full.axes[name]
        q[:, k] = rng.uniform(nodes[0], nodes[-1], args.queries)
    q[:, 4] = THICKNESS
    columns = {name: q[:, k] for k, name in enumerate(names)}
    loop = numba_loop()
    rows, forces = [], {}
    for label, table in (("5 axes", full), ("at one thickness (4 axes)", sliced)):
        out = np.empty((args.queries, 5))
        policy = table.policy_codes("raise")
        t = measure(lambda: loop(q, out, policy, *table.arrays), args.repeats, warmup=1)
        if t.value != 0:
            raise RuntimeError(f"{label}: the lookup flagged {t.value} in-range queries")
        forces[label] = out[:, 0].copy()
        rows.append({"label": f"numba loop, {label}", **t.record(),
                     "queries_per_second": args.queries / t.best})
        given = dict(columns, thickness=THICKNESS) if table is full else columns
        t = measure(lambda: table.force(**given), args.repeats, warmup=1)
        rows.append({"label": f"table.force, {label}", **t.record(),
                     "queries_per_second": args.queries / t.best})
    a, b = forces.values()
    difference = float(np.max(np.abs(a - b) / np.abs(a)))
    rate = {r["label"]: r["queries_per_second"] for r in rows}
    ratios = {"numba loop": rate["numba loop, at one thickness (4 axes)"]
              / rate["numba loop, 5 axes"],
              "table.force": rate["table.force, at one thickness (4 axes)"]
              / rate["table.force, 5 axes"]}
    shape = {k: int(v.size) for k, v in full.axes.items()}
    for r in rows:
        print(f"{r['label']:40s} {r['queries_per_second']:10.3g} queries/s "
              f"(other CPUs busy {r['other_cores'] or 0:.2f})")
    print(f"at one thickness / 5 axes: numba loop {ratios['numba loop']:.2f}x, "
          f"table.force {ratios['table.force']:.2f}x; largest relative difference of "
          f"F_total {difference:.2g}")
    record = {"environment": environment(), "table": {"nodes": "tables/charge.toml",
                                                       "shape": shape,
                                                       "thickness": THICKNESS},
              "queries": args.queries, "threads": 1, "methods": rows, "ratios": ratios,
              "largest_relative_difference": difference}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

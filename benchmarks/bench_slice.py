"""Lookups in a table against the same table with an axis fixed (`ForceTable.at`).

    python benchmarks/bench_slice.py [--queries N] [--out PATH]

Two comparisons, one thread, random queries inside each table:

- a model force on the nodes of tables/charge.toml (6 lengths, 16 gaps, 19 angles, 9
  charges, 7 thicknesses) at one thickness between nodes, against
  ``table.at(thickness=...)``, which the kernel's 4-axis path serves;
- the lookups suite's model on the default table's nodes (4 axes) against the same
  table at one potential (3 axes, the kernel's general path).

Timed: a user's @njit loop calling `pbgrid._kernels.lookup.lookup` per query and
`ForceTable.force` on all of them. Prints the queries per second, their ratios and the
largest relative difference of F_total between each pair of tables, and writes them to
JSON (default benchmarks/results/bench_slice.json). The 5-axis table gets a fifth of the
queries (N), the others N each, so that every timed run lasts a few tenths of a second.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "results" / "bench_slice.json"
THICKNESS = 0.5     # between the nodes 0.4 and 0.65
POTENTIAL = 3.7     # between the nodes 3 and 4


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


def _time(label, table, columns, q, repeats) -> tuple[list, np.ndarray]:
    from pbgrid.bench.harness import measure
    from pbgrid.bench.lookups import numba_loop

    loop = numba_loop()
    out = np.empty((q.shape[0], 5))
    policy = table.policy_codes("raise")
    t = measure(lambda: loop(q, out, policy, *table.arrays), repeats, warmup=1)
    if t.value != 0:
        raise RuntimeError(f"{label}: the lookup flagged {t.value} in-range queries")
    rows = [{"label": f"numba loop, {label}", **t.record(), "queries": q.shape[0],
             "queries_per_second": q.shape[0] / t.best}]
    given = {name: v for name, v in columns.items() if name in table.axes}
    t = measure(lambda: table.force(**given), repeats, warmup=1)
    rows.append({"label": f"table.force, {label}", **t.record(), "queries": q.shape[0],
                 "queries_per_second": q.shape[0] / t.best})
    return rows, out[:, 0].copy()


def _queries(table, n, fixed, rng):
    names = ("length", "gap", "angle", table.surface, "thickness")
    q = np.zeros((n, 5))
    for k, name in enumerate(names):
        if name in fixed:
            q[:, k] = fixed[name]
        elif name in table.axes:
            nodes = table.axes[name]
            q[:, k] = rng.uniform(nodes[0], nodes[-1], n)
    return q, {name: q[:, k] for k, name in enumerate(names)}


def main(argv=None) -> int:
    import numba

    from pbgrid.bench.environment import environment
    from pbgrid.bench.lookups import model_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    numba.set_num_threads(1)
    rng = np.random.default_rng(0)
    comparisons = []
    for name, full, fixed, small in (
            ("charge table nodes at one thickness", charge_model(),
             {"thickness": THICKNESS}, 5),
            ("default table nodes at one potential", model_table(),
             {"potential": POTENTIAL}, 1)):
        sliced = full.at(**fixed)
        rows, forces = [], []
        for label, table, n in ((f"{len(full.axes)} axes", full, args.queries // small),
                                (f"{len(sliced.axes)} axes", sliced, args.queries)):
            q, columns = _queries(full, n, fixed, rng)
            timed, F = _time(label, table, columns, q, args.repeats)
            rows += timed
            forces.append((q, F))
        # The same points in both tables: the first table's queries, looked up again.
        q, F = forces[0]
        again = sliced.force(**{k: q[:, i] for i, k in enumerate(
            ("length", "gap", "angle", full.surface, "thickness")) if k in sliced.axes})
        rate = [r["queries_per_second"] for r in rows]
        comparisons.append({
            "name": name, "shape": {k: int(v.size) for k, v in full.axes.items()},
            "fixed": fixed, "methods": rows,
            "ratios": {"numba loop": rate[2] / rate[0], "table.force": rate[3] / rate[1]},
            "largest_relative_difference_F_total": float(np.max(np.abs(again.total - F)
                                                                / np.abs(F)))})
    for c in comparisons:
        print(c["name"], c["shape"])
        for r in c["methods"]:
            print(f"  {r['label']:24s} {r['queries_per_second']:10.3g} queries/s over "
                  f"{r['queries']:,} (runs of {r['best_seconds']:.2f} s, other CPUs busy "
                  f"{r['other_cores'] if r['other_cores'] is not None else float('nan'):.2f})")
        print(f"  fixed / full: numba loop {c['ratios']['numba loop']:.2f}x, table.force "
              f"{c['ratios']['table.force']:.2f}x; largest relative difference of F_total "
              f"{c['largest_relative_difference_F_total']:.2g}")
    record = {"environment": environment(), "threads": 1, "comparisons": comparisons}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

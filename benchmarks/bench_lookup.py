"""Time force-table lookups: the numba kernel, ForceTable.force and scipy, in one run.

    python benchmarks/bench_lookup.py [--queries N] [--repeats R] [--table FILE.nc] [--out PATH]

The table is a 4-axis constant-potential table on the default spec's nodes
(tables/default.toml: 7 lengths, 19 gaps, 14 angles, 8 potentials) filled with a smooth
model force, or a real table file with --table. The queries are N random points inside
it (default 1e6), the same for every method:

  numba loop      a user's @njit loop calling pbgrid._kernels.lookup.lookup once per
                  query (one thread): the DEM use
  table.force     ForceTable.force on the N queries as arrays (validation, broadcasting
                  and the kernel's batch loop)
  scipy RGI       scipy.interpolate.RegularGridInterpolator on the same data: the three
                  interpolated quantities on the same transformed coordinates, method
                  "linear" (its fastest); and "cubic" on fewer queries for reference

both pbgrid methods with the default rule (cubic Hermite on every axis) and with a
linear rule, whose work matches RGI "linear". Rates are queries per second, best of R
runs; compile time is reported apart. Writes a table to stdout and JSON to
benchmarks/results/bench_lookup.json.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import (RESULTS, OtherLoad, busy_note, environment, fmt,  # noqa: E402
                     load_average, wait_quiet, write_json)

DEFAULT_OUT = RESULTS / "bench_lookup.json"
SPEC = HERE.parent / "tables" / "default.toml"
PARAMS = ("length", "gap", "angle", "potential", "thickness")


def model_table(rule_orders=None):
    """A table on the default spec's nodes with a smooth model of the force."""
    import tomllib

    from pbgrid.interpolate import ForceTable, InterpolationRule, default_rule

    spec = tomllib.loads(SPEC.read_text())
    axes = {k: np.asarray(spec["axes"][k], dtype=float)
            for k in ("length", "gap", "angle", "potential")}
    L, D, theta, u = np.meshgrid(*axes.values(), indexing="ij")
    alpha = np.radians(theta) / 2
    F = 64 * np.tanh(u / 4) ** 2 * np.exp(-D) * L / (1 + 2 * L * np.sin(alpha))
    data = {"F_total": F, "F_maxwell": 0.05 * F * (1 + np.sin(alpha)),
            "x_center": L * (0.5 - 0.4 * np.sin(alpha))}
    rule = default_rule(tuple(axes))
    if rule_orders is not None:
        rule = InterpolationRule(rule.axes, rule.transforms, rule_orders, rule.scales,
                                 rule.force_scale, rule.decay_rate)
    return ForceTable(axes, data, "potential", fixed={"thickness": 0.0}, rule=rule)


def queries(table, n, seed=0):
    rng = np.random.default_rng(seed)
    q = np.zeros((n, len(PARAMS)))
    for k, name in enumerate(PARAMS):
        if name in table.axes:
            nodes = table.axes[name]
            q[:, k] = rng.uniform(nodes[0], nodes[-1], n)
        else:
            q[:, k] = table.fixed.get(name, 0.0)
    return q


def _numba_loop():
    from pbgrid._kernels._config import njit
    from pbgrid._kernels.lookup import lookup

    @njit
    def loop(q, out, policy, nodes, coords, cells, axes, constants, values, pressure):
        bad = 0
        for i in range(q.shape[0]):
            bad += lookup(q[i], out[i], policy, nodes, coords, cells, axes, constants,
                          values, pressure) != 0
        return bad
    return loop


def best_rate(fn, n, repeats):
    """Queries per second of the fastest run by the wall clock and by this process's CPU
    time (less sensitive to other processes taking turns on the cores), and the
    other-process CPU load during the fastest."""
    best, best_cpu, load = np.inf, np.inf, None
    for _ in range(repeats):
        with OtherLoad() as other:
            start, cpu = time.perf_counter(), time.process_time()
            fn()
            seconds = time.perf_counter() - start
            cpu_seconds = time.process_time() - cpu
        if seconds < best:
            best, load = seconds, other.cores
        best_cpu = min(best_cpu, cpu_seconds)
    return n / best, n / best_cpu, load


def run_pbgrid(table, q, repeats, label):
    loop = _numba_loop()
    policy = table.policy_codes("raise")
    out = np.empty((q.shape[0], 5))
    small = q[:10].copy()
    start = time.perf_counter()
    loop(small, out[:10], policy, *table.arrays)
    compile_s = time.perf_counter() - start
    assert loop(q, out, policy, *table.arrays) == 0
    rows = []
    rate, cpu, load = best_rate(lambda: loop(q, out, policy, *table.arrays), q.shape[0],
                                repeats)
    rows.append({"label": f"numba loop ({label})", "rate": rate, "cpu_rate": cpu,
                 "other_cores": load, "compile_seconds": compile_s})
    columns = {name: q[:, k] for k, name in enumerate(PARAMS) if name in table.axes}
    table.force(**{k: v[:10] for k, v in columns.items()})
    rate, cpu, load = best_rate(lambda: table.force(**columns), q.shape[0], repeats)
    rows.append({"label": f"table.force ({label})", "rate": rate, "cpu_rate": cpu,
                 "other_cores": load})
    got = table.force(**columns)
    assert np.array_equal(got.total, out[:, 0]), "numba loop and table.force differ"
    return rows, out


def run_scipy(table, q, repeats, cubic_queries):
    from scipy.interpolate import RegularGridInterpolator

    arrays = table.arrays
    grid, start = [], 0
    for row in arrays.axes:
        n = int(row[1])
        grid.append(arrays.coords[start:start + n])
        start += n
    shape = tuple(len(g) for g in grid)
    values = arrays.values.reshape(*shape, 3)
    # The same transformed coordinates as the pbgrid rule (the transform is outside
    # the timing, in scipy's favour).
    X = np.empty((q.shape[0], len(grid)))
    from pbgrid._kernels.lookup import SCALES, transform
    for d, row in enumerate(arrays.axes):
        kind, scale = int(row[2]), arrays.constants[SCALES + d]
        x = q[:, int(row[6])]
        X[:, d] = {0: x, 1: np.log(x), 2: 1 / np.maximum(x, 1e-300),
                   3: np.arcsinh(x / scale)}[kind]
        assert np.isclose(X[0, d], transform(float(x[0]), kind, scale))
    rows = []
    for method, n in (("linear", q.shape[0]), ("cubic", cubic_queries)):
        rgi = RegularGridInterpolator(grid, values, method=method)
        rgi(X[:10])
        rate, cpu, load = best_rate(lambda: rgi(X[:n]), n,
                                    repeats if method == "linear" else 1)
        rows.append({"label": f"scipy RGI {method}", "rate": rate, "cpu_rate": cpu,
                     "other_cores": load, "queries": n})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cubic-queries", type=int, default=20_000,
                        help="queries for scipy's (slow) cubic method")
    parser.add_argument("--table", type=Path, help="a table file instead of the model")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)

    import pbgrid
    from pbgrid.interpolate import InterpolationRule, load_table

    env = environment()
    env["waited_for_quiet_seconds"] = wait_quiet(20.0)
    if args.table:
        table = load_table(args.table)
    else:
        table = model_table()
    rule = table.rule
    linear = type(table)(table.axes, table.data, table.surface, fixed=table.fixed,
                         rule=InterpolationRule(rule.axes, rule.transforms,
                                                (1,) * len(rule.axes), rule.scales,
                                                rule.force_scale, rule.decay_rate))
    q = queries(table, args.queries)
    rows, _ = run_pbgrid(table, q, args.repeats, "default rule")
    linear_rows, _ = run_pbgrid(linear, q, args.repeats, "linear rule")
    rows += linear_rows
    rows += run_scipy(table, q, args.repeats, args.cubic_queries)
    ratios = _ratios({r["label"]: r["rate"] for r in rows})
    cpu_ratios = _ratios({r["label"]: r["cpu_rate"] for r in rows})
    shape = " x ".join(f"{k} {v.size}" for k, v in table.axes.items())
    print(f"bench_lookup: pbgrid {pbgrid.__version__}, table {args.table or 'model'} "
          f"({shape}, orders {rule.orders}), {args.queries} queries, best of {args.repeats}")
    print(f"{'method':<30}{'lookups/s':>14}{'per CPU s':>14}{'other cores':>13}")
    for r in rows:
        print(f"{r['label']:<30}{r['rate']:>14.3e}{r['cpu_rate']:>14.3e}"
              f"{fmt(r['other_cores'], '13.2f')}")
    print(f"{'ratio':<50} {'wall':>8} {'CPU':>8}")
    for k, v in ratios.items():
        print(f"{k:<50} {v:7.1f}x {cpu_ratios[k]:7.1f}x")
    compile_s = rows[0]["compile_seconds"]
    print(f"compile (or cache load) of the numba loop: {compile_s:.2f} s")
    note = busy_note(rows, env)
    if note:
        print(note)
    env["load_average_end"] = load_average()
    write_json({"environment": env, "table": {"source": str(args.table or "model"),
                                              "axes": {k: v.tolist()
                                                       for k, v in table.axes.items()},
                                              "orders": list(rule.orders)},
                "queries": args.queries, "repeats": args.repeats, "rows": rows,
                "ratios": ratios, "cpu_ratios": cpu_ratios}, args.out)
    print(f"wrote {args.out}")
    return 0


def _ratios(rates: dict) -> dict:
    rgi = rates["scipy RGI linear"]
    return {
        "numba loop (default rule) / scipy RGI linear": rates["numba loop (default rule)"] / rgi,
        "table.force (default rule) / scipy RGI linear": rates["table.force (default rule)"] / rgi,
        "numba loop (linear rule) / scipy RGI linear": rates["numba loop (linear rule)"] / rgi,
        "numba loop (default rule) / scipy RGI cubic":
            rates["numba loop (default rule)"] / rates["scipy RGI cubic"],
    }


if __name__ == "__main__":
    sys.exit(main())

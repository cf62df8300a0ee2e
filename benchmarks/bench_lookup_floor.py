"""How fast a lookup that meets the default table's accuracy targets can be: the pbgrid
lookup against a minimal multilinear lookup on a grid fine enough for the targets.

    python benchmarks/bench_lookup_floor.py [--refine R] [--queries N] [--repeats K] [--out PATH]

The minimal lookup is the least work an interpolating lookup does: per axis the
coordinate (ln length, asinh angle, ln potential), a bucket index and a step to the cell,
the 16 corners of the cell for the three stored quantities, sinh for the force and a
cosine for the moment; no range checks, no out-of-range policies, no status. It runs on
a grid made from `tables/default.nc` by splitting every cell of every axis into R equal
parts in that axis' coordinate and evaluating the table's spline there: linear
interpolation needs those extra nodes to meet the table's targets (`pbgrid.table.validate`:
median 0.1 %, |error| <= max(1 % |F_total|, floor), 1 % of the length for x_center). The
script measures its errors on the table's stored validation solves as `pbgrid table info`
does for the table itself (`validation_summary`), says whether the targets are met, and
exits 1 when the refined grid misses them. The rows, timed interleaved on one thread over
the same uniform random queries inside the table, each with the CPUs other processes kept
busy meanwhile:

    pbgrid lookup           `pbgrid._kernels.lookup.lookup` called per query (the spline)
    minimal, fine grid      the minimal lookup on the refined grid (meets the targets)
    minimal, table's nodes  the same on the table's own nodes (0.4 MB; misses them)
    minimal, no transforms  the same again, the queries given in the coordinates (the
                            outputs' sinh and cosine kept)
    scipy RGI linear        scipy's RegularGridInterpolator, linear, on the refined grid's
                            three quantities and the queries in the coordinates (one call
                            for all), as the lookups suite measures it

The difference between the minimal rows on the refined grid and on the table's nodes is
what the larger grid's cache misses cost; the "no transforms" row takes the coordinates'
transcendentals away. Writes benchmarks/results/bench_lookup_floor.json; see
docs/lookup.md (Speed).
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (RESULTS, OtherLoad, busy_note, check_out, environment,  # noqa: E402
                     write_json)

OUT = RESULTS / "bench_lookup_floor.json"
TABLE = Path(__file__).resolve().parents[1] / "tables" / "default.nc"
AXES = ("length", "gap", "angle", "potential")
# Buckets per axis of the minimal lookup's cell index (a step or two from the cell).
BUCKETS = 512


def coordinate(kind: str, x, scale: float):
    if kind == "log":
        return np.log(x)
    if kind == "asinh":
        return np.arcsinh(np.asarray(x) / scale)
    if kind == "linear":
        return np.asarray(x, dtype=float)
    raise SystemExit(f"bench_lookup_floor: transform {kind!r} is not one this script knows")


def physical(kind: str, X, scale: float):
    if kind == "log":
        return np.exp(X)
    if kind == "asinh":
        return scale * np.sinh(X)
    return np.asarray(X, dtype=float)


def fine_grid(table, refine: int) -> dict:
    """The refined grid: per axis its coordinates, and per node q0, q1, q2 interleaved
    (the last axis innermost), from the table's own interpolation."""
    rule = table.rule
    coords, xs = [], []
    for name, kind, scale in zip(AXES, rule.transforms, rule.scales):
        X = coordinate(kind, table.axes[name], scale)
        fine = np.concatenate([np.linspace(X[i], X[i + 1], refine, endpoint=False)
                               for i in range(X.size - 1)] + [X[-1:]])
        x = physical(kind, fine, scale)
        x[0], x[-1] = table.axes[name][0], table.axes[name][-1]   # the ends exactly
        fine[0], fine[-1] = X[0], X[-1]
        coords.append(fine)
        xs.append(x)
    mesh = np.meshgrid(*xs, indexing="ij")
    res = table.force(**{name: m.ravel() for name, m in zip(AXES, mesh)})
    q = np.stack([np.arcsinh(res.total / rule.force_scale), res.maxwell / res.total,
                  res.x_center / mesh[0].ravel()], axis=-1)
    return {"coords": coords, "shape": mesh[0].shape, "values": np.ascontiguousarray(q)}


def pack(grid: dict, table) -> tuple:
    """The minimal lookup's arrays: node coordinates, integer columns (start, size,
    stride per axis, then the transform of each), bucket index, reciprocal bucket
    widths and the force scale with each axis' coordinate scale."""
    kinds = {"linear": 0, "log": 1, "asinh": 2}
    coords, shape = grid["coords"], grid["shape"]
    nodes = np.concatenate(coords)
    starts = np.cumsum([0] + [c.size for c in coords[:-1]])
    strides = [3 * int(np.prod(shape[d + 1:])) for d in range(4)]
    ints = np.array(list(starts) + list(shape) + strides
                    + [kinds[k] for k in table.rule.transforms], dtype=np.int64)
    index = np.zeros((4, BUCKETS), dtype=np.int64)
    inverse = np.zeros(4)
    for d, c in enumerate(coords):
        inverse[d] = BUCKETS / (c[-1] - c[0])
        edges = c[0] + np.arange(BUCKETS) / inverse[d]
        index[d] = np.clip(np.searchsorted(c, edges, side="right") - 1, 0, c.size - 2)
    constants = np.array([table.rule.force_scale] + list(table.rule.scales))
    return nodes, ints, index, inverse, constants, grid["values"].ravel()


def kernels():
    from numba import njit

    inline = njit(cache=False, nogil=True, inline="always")
    plain = njit(cache=False, nogil=True, _nrt=False)

    @inline
    def cell(d, X, nodes, ints, index, inverse):
        start, n = ints[d], ints[4 + d]
        k = min(max(int((X - nodes[start]) * inverse[d]), 0), BUCKETS - 1)
        i = index[d, k]
        while i < n - 2 and nodes[start + i + 1] <= X:
            i += 1
        t = (X - nodes[start + i]) / (nodes[start + i + 1] - nodes[start + i])
        return i, min(max(t, 0.0), 1.0)

    @inline
    def coordinate_of(x, kind, scale):
        if kind == 1:
            return math.log(x)
        if kind == 2:
            return math.asinh(x / scale)
        return x

    @plain
    def minimal(q, out, transformed, nodes, ints, index, inverse, constants, values):
        if transformed:
            X0, X1, X2, X3 = q[0], q[1], q[2], q[3]
        else:
            X0 = coordinate_of(q[0], ints[12], constants[1])
            X1 = coordinate_of(q[1], ints[13], constants[2])
            X2 = coordinate_of(q[2], ints[14], constants[3])
            X3 = coordinate_of(q[3], ints[15], constants[4])
        i0, t0 = cell(0, X0, nodes, ints, index, inverse)
        i1, t1 = cell(1, X1, nodes, ints, index, inverse)
        i2, t2 = cell(2, X2, nodes, ints, index, inverse)
        i3, t3 = cell(3, X3, nodes, ints, index, inverse)
        s0, s1, s2 = ints[8], ints[9], ints[10]
        base = i0 * s0 + i1 * s1 + i2 * s2 + 3 * i3
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for c in range(8):
            w = ((t0 if c & 4 else 1.0 - t0) * (t1 if c & 2 else 1.0 - t1)
                 * (t2 if c & 1 else 1.0 - t2))
            o = base + (s0 if c & 4 else 0) + (s1 if c & 2 else 0) + (s2 if c & 1 else 0)
            lo = w * (1.0 - t3)
            hi = w * t3
            a0 += lo * values[o] + hi * values[o + 3]
            a1 += lo * values[o + 1] + hi * values[o + 4]
            a2 += lo * values[o + 2] + hi * values[o + 5]
        length = q[4] if transformed else q[0]
        angle = q[5] if transformed else q[2]
        F = constants[0] * math.sinh(a0)
        xc = a2 * length
        out[0] = F
        out[1] = F - a1 * F
        out[2] = a1 * F
        out[3] = xc
        out[4] = (xc - 0.5 * length * math.cos(math.radians(angle) / 2.0)) * F
        return 0

    @njit(cache=False, nogil=True)
    def minimal_loop(q, out, transformed, nodes, ints, index, inverse, constants, values):
        for k in range(q.shape[0]):
            minimal(q[k], out[k], transformed, nodes, ints, index, inverse, constants,
                    values)

    return minimal_loop


def accuracy(loop, packed) -> dict:
    """The minimal lookup's errors on the table's stored validation solves, computed by
    `pbgrid.table.validate.validation_summary` (the same samples, floor and targets as
    `pbgrid table info`) with the minimal lookup's values in place of the table's."""
    import xarray as xr

    from pbgrid.table.validate import validation_summary

    with xr.open_dataset(TABLE) as ds:
        ds = ds.load()
    q = np.zeros((ds.sizes["sample"], 5))
    for k, name in enumerate(AXES):
        q[:, k] = ds[f"validation_{name}"].values
    out = np.empty((q.shape[0], 5))
    loop(q, out, False, *packed)
    ds["validation_F_total_table"] = ("sample", out[:, 0])
    ds["validation_x_center_error"] = ("sample",
                                       (out[:, 3] - ds["validation_x_center"].values) / q[:, 0])
    summary = validation_summary(ds)
    return {"samples": summary["samples"], "solved": summary["solved"],
            "floor": summary["floor"],
            "F_total_median_relative": summary["F_total"]["median"],
            "F_total_max_relative": summary["F_total"]["max"],
            "F_total_max_of_target": summary["F_total"]["max_of_target"],
            "x_center_max_of_length": summary["x_center"]["max"],
            "targets": summary["targets"], "met": summary["met"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--refine", type=int, default=3,
                   help="parts each cell of each axis is split into (default 3)")
    p.add_argument("--queries", type=int, default=1_000_000)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    if not 1 <= args.refine <= 6:
        p.error(f"--refine {args.refine}: must be 1 to 6 (6 is 0.3 GB of nodes)")
    if args.queries < 1000 or args.repeats < 1:
        p.error("--queries must be at least 1000 and --repeats at least 1")
    check_out(p, args.out)
    import pbgrid
    from scipy.interpolate import RegularGridInterpolator
    from pbgrid.bench.lookups import numba_loop, queries

    table = pbgrid.load_table(TABLE)
    if tuple(table.axes) != AXES:
        raise SystemExit(f"bench_lookup_floor: {TABLE} has axes {tuple(table.axes)}, "
                         f"not {AXES}")
    grids = {"fine": fine_grid(table, args.refine), "nodes": fine_grid(table, 1)}
    packed = {k: pack(g, table) for k, g in grids.items()}
    loop = kernels()
    acc = {k: accuracy(loop, packed[k]) for k in packed}

    q = queries(table, args.queries, seed=1)
    # The coordinates, then the length and angle that the outputs need.
    qX = np.empty((args.queries, 6))
    for k, (kind, scale) in enumerate(zip(table.rule.transforms, table.rule.scales)):
        qX[:, k] = coordinate(kind, q[:, k], scale)
    qX[:, 4], qX[:, 5] = q[:, 0], q[:, 2]
    out = np.empty((args.queries, 5))
    arrays, policy = table.arrays, table.policy_codes("raise")
    user = numba_loop()
    fine = grids["fine"]
    rgi = RegularGridInterpolator(tuple(fine["coords"]),
                                  fine["values"].reshape(*fine["shape"], 3))
    qX4 = np.ascontiguousarray(qX[:, :4])
    rows = {
        "pbgrid lookup": lambda: user(q, out, policy, *arrays),
        "minimal, fine grid": lambda: loop(q, out, False, *packed["fine"]),
        "minimal, table's nodes": lambda: loop(q, out, False, *packed["nodes"]),
        "minimal, no transforms": lambda: loop(qX, out, True, *packed["fine"]),
        "scipy RGI linear": lambda: rgi(qX4),
    }
    compile_seconds = {}
    for name, run in rows.items():
        t0 = time.perf_counter()
        run()
        compile_seconds[name] = time.perf_counter() - t0
    # The minimal lookup gives the same force as itself in both modes (a check that the
    # transformed path computes what the timed one does).
    loop(q[:1000], out, False, *packed["fine"])
    plain = out[:1000, 0].copy()
    loop(qX[:1000], out, True, *packed["fine"])
    if not np.allclose(out[:1000, 0], plain, rtol=1e-12, atol=0):
        raise SystemExit("bench_lookup_floor: the two modes of the minimal lookup disagree")
    seconds = {name: [] for name in rows}
    others = {name: [] for name in rows}
    for _ in range(args.repeats):     # interleaved, so that drift touches every row alike
        for name, run in rows.items():
            with OtherLoad() as load:
                t0 = time.perf_counter()
                run()
                seconds[name].append(time.perf_counter() - t0)
            others[name].append(load.cores)
    result_rows = []
    for name, s in seconds.items():
        k = int(np.argmin(s))
        result_rows.append({"label": name, "ns_per_lookup": 1e9 * s[k] / args.queries,
                            "queries_per_second": args.queries / s[k], "seconds": s,
                            "other_cores": others[name][k],
                            "compile_seconds": compile_seconds[name]})
    rate = {r["label"]: r["queries_per_second"] for r in result_rows}
    ratios = {f"{name} / scipy RGI linear": rate[name] / rate["scipy RGI linear"]
              for name in rate if name != "scipy RGI linear"}
    sizes = {k: {"shape": list(g["shape"]), "megabytes": g["values"].nbytes / 1e6}
             for k, g in grids.items()}
    print(f"refined grid {sizes['fine']['shape']} ({sizes['fine']['megabytes']:.1f} MB); "
          f"the table's nodes {sizes['nodes']['shape']} ({sizes['nodes']['megabytes']:.1f} MB)")
    for k, a in acc.items():
        print(f"  minimal lookup on the {k} grid ({a['solved']} solves): median "
              f"{100 * a['F_total_median_relative']:.3f} %, largest "
              f"{100 * a['F_total_max_relative']:.2f} %, {a['F_total_max_of_target']:.2f} of "
              f"the target, x_center {100 * a['x_center_max_of_length']:.2f} % of the length:"
              f" targets {'met' if a['met'] else 'MISSED'}")
    for r in result_rows:
        ratio = ratios.get(f"{r['label']} / scipy RGI linear")
        extra = f"  {ratio:5.2f} x scipy" if ratio else ""
        print(f"{r['label']:24s} {r['ns_per_lookup']:7.1f} ns  "
              f"{r['queries_per_second'] / 1e6:6.2f} M/s{extra}")
    env = environment()
    note = busy_note(result_rows, env)
    if note:
        print(note)
    write_json({"environment": env, "table": str(TABLE.name),
                "refine": args.refine, "queries": args.queries, "repeats": args.repeats,
                "grids": sizes, "accuracy": acc, "rows": result_rows, "ratios": ratios},
               args.out)
    print(f"wrote {args.out}")
    if not acc["fine"]["met"]:
        print(f"bench_lookup_floor: the grid refined {args.refine} times misses the targets, "
              "so its rows do not bound a lookup that meets them; try --refine 3 or more")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

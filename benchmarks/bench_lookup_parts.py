"""Where the time of one 4-axis lookup goes: the kernel's parts timed one at a time.

    python benchmarks/bench_lookup_parts.py [--queries N] [--repeats R] [--out PATH]

One thread, random queries inside the lookups suite's model on the default table's nodes
(the default rule: cubic splines on four axes). Each row is a loop over the queries that
runs the kernel up to one more part than the row before (the first, what every lookup
pays whatever its stencil), compiled without reference counting like the kernel itself:

    transforms    the transcendentals alone: the four axes' coordinates (ln length,
                  asinh angle, ln value), the sinh of the output and the moment's cosine
    windows       the four axes' windows and weights (`_slots`)
    + sums        and the q0, q2 sums over the 4^4 stencil
    + q1          and the Maxwell share's multilinear sum (`_interpolate4`)
    lookup inline all of `lookup` (range checks, outputs), inlined into the loop
    lookup call   `lookup` called once per query, as a user's loop calls it
    same query    the same, with one query repeated (every cache warm)

Prints nanoseconds per lookup (best of R) and writes them to JSON (default
benchmarks/results/bench_lookup_parts.json). The differences between rows are what each
part adds; "lookup call" minus "same query" is what random queries cost beyond one
query repeated, whose cache lines are all warm and whose branches are all predicted.
Each row's first call (its compilation) is timed too.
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
from _common import RESULTS, check_out, environment, write_json  # noqa: E402

OUT = RESULTS / "bench_lookup_parts.json"


def loops() -> dict:
    from numba import njit

    from pbgrid._kernels import lookup as K

    fast = njit(cache=False, nogil=True, _nrt=False)
    inline = njit(cache=False, nogil=True, _nrt=False, inline="always")
    slots, interpolate4 = K._slots, K._interpolate4
    vector, hermite, half = K._hermite4_vector, K._hermite4, np.uint64(K.ROW_WIDTH // 2)
    lookup = K.lookup
    rows_column, param = K.ROWS, K.PARAM
    lookup_inline = inline(K.lookup.py_func)
    transform, sinh, kind, scales = K._transform, K._sinh, K.TRANSFORM, K.SCALES

    @fast
    def transforms(q, out, policy, nodes, coords, cells, axes, constants, values, pressure,
                   rows):
        for i in range(q.shape[0]):
            x = q[i]
            s = 0.0
            for d in range(4):
                s += transform(x[axes[d, param]], axes[d, kind], constants[scales + d])
            # In the one-exp branch of sinh, as a force well above the scale is.
            out[i, 0] = sinh(abs(s) + 1.0) + math.cos(0.5 * math.radians(x[2]))

    @fast
    def windows(q, out, policy, nodes, coords, cells, axes, constants, values, pressure,
                rows):
        for i in range(q.shape[0]):
            x = q[i]
            # Every output of the windows is stored, so that none can be optimised away.
            o0, w0, e0, l0, r0, _ = slots(0, x[axes[0, param]], nodes, coords, cells, axes,
                                          constants)
            o1, w1, e1, l1, r1, _ = slots(1, x[axes[1, param]], nodes, coords, cells, axes,
                                          constants)
            o2, w2, e2, l2, r2, _ = slots(2, x[axes[2, param]], nodes, coords, cells, axes,
                                          constants)
            o3, w3, e3, l3, _, c3 = slots(3, x[axes[3, param]], nodes, coords, cells, axes,
                                          constants)
            out[i, 0] = ((w0[0] + w0[1]) + (w0[2] + w0[3])) + ((w1[0] + w1[1]) + (w1[2] + w1[3]))
            out[i, 1] = ((w2[0] + w2[1]) + (w2[2] + w2[3])) + ((w3[0] + w3[1]) + (w3[2] + w3[3]))
            out[i, 2] = (l0[0] + l1[0]) + (l2[0] + l3[0]) + (l0[1] + l1[1]) + (l2[1] + l3[1])
            out[i, 3] = float((o0[0] + o0[3] + o1[0] + o1[3] + o2[0] + o2[3] + o3[0] + o3[3])
                              + (e0[1] + e1[1] + e2[1] + e3[1])
                              + (r0[0] + r0[3] + r1[0] + r1[3] + r2[0] + r2[3] + c3))

    @fast
    def sums(q, out, policy, nodes, coords, cells, axes, constants, values, pressure, rows):
        u2 = np.uint64(2) * np.uint64(values.shape[0] // 3)
        for i in range(q.shape[0]):
            x = q[i]
            o0, w0, _, _, r0, _ = slots(0, x[axes[0, param]], nodes, coords, cells, axes,
                                        constants)
            o1, w1, _, _, r1, _ = slots(1, x[axes[1, param]], nodes, coords, cells, axes,
                                        constants)
            o2, w2, _, _, r2, _ = slots(2, x[axes[2, param]], nodes, coords, cells, axes,
                                        constants)
            o3, w3, _, _, _, c3 = slots(3, x[axes[3, param]], nodes, coords, cells, axes,
                                        constants)
            if axes[3, rows_column] != 0:
                a, b = vector(rows, r0, w0, r1, w1, r2, w2, c3, w3, half)
            else:
                a, b = hermite(values, o0, w0, o1, w1, o2, w2, o3, w3, u2)
            out[i, 0] = a
            out[i, 1] = b

    @fast
    def with_q1(q, out, policy, nodes, coords, cells, axes, constants, values, pressure,
                rows):
        for i in range(q.shape[0]):
            x = q[i]
            a, b, c = interpolate4((x[0], x[1], x[2], x[3], x[4]), nodes, coords, cells,
                                   axes, constants, values, rows)
            out[i, 0] = a
            out[i, 1] = b
            out[i, 2] = c

    @fast
    def inlined(q, out, policy, nodes, coords, cells, axes, constants, values, pressure,
                rows):
        for i in range(q.shape[0]):
            lookup_inline(q[i], out[i], policy, nodes, coords, cells, axes, constants,
                          values, pressure, rows)

    @fast
    def called(q, out, policy, nodes, coords, cells, axes, constants, values, pressure,
               rows):
        for i in range(q.shape[0]):
            lookup(q[i], out[i], policy, nodes, coords, cells, axes, constants, values,
                   pressure, rows)

    @fast
    def same(q, out, policy, nodes, coords, cells, axes, constants, values, pressure, rows):
        for i in range(q.shape[0]):
            lookup(q[0], out[i], policy, nodes, coords, cells, axes, constants, values,
                   pressure, rows)

    return {"transforms": transforms, "windows": windows, "+ sums": sums, "+ q1": with_q1,
            "lookup inline": inlined, "lookup call": called, "same query": same}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--queries", type=int, default=1_000_000)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    if args.queries < 1000 or args.repeats < 1:
        p.error("--queries must be at least 1000 and --repeats at least 1")
    check_out(p, args.out)
    from pbgrid.bench.lookups import model_table, queries

    table = model_table()
    arrays, policy = table.arrays, table.policy_codes("raise")
    if arrays.axes.shape[0] != 4:
        raise SystemExit("bench_lookup_parts: the model table is not a 4-axis table")
    q = queries(table, args.queries, seed=1)
    out = np.empty((args.queries, 5))
    parts = loops()
    compile_seconds = {}
    for name, loop in parts.items():
        t0 = time.perf_counter()
        loop(q[:5], out, policy, *arrays)
        compile_seconds[name] = time.perf_counter() - t0
    seconds = {name: [] for name in parts}
    for _ in range(args.repeats):     # interleaved, so that drift touches every row alike
        for name, loop in parts.items():
            t0 = time.perf_counter()
            loop(q, out, policy, *arrays)
            seconds[name].append(time.perf_counter() - t0)
    rows = [{"part": name, "ns_per_lookup": 1e9 * min(s) / args.queries, "seconds": s,
             "compile_seconds": compile_seconds[name]} for name, s in seconds.items()]
    for r in rows:
        print(f"{r['part']:14s} {r['ns_per_lookup']:7.1f} ns per lookup")
    write_json({"environment": environment(), "queries": args.queries,
                "repeats": args.repeats, "table": "model on the default table's nodes",
                "rows": rows}, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Constant-charge solves against constant-potential solves on the same grid.

    python benchmarks/bench_charge.py [--repeats N] [--out PATH]

For each case, pbgrid.solve on one grid (the same Coordinates for both) with
ConstantCharge(s) and with ConstantPotential(u0 = 2 asinh(s/2), the Grahame potential of
the same isolated plate), default tolerance, alternating the two so that load drifts
affect both alike. The grid is the one constant charge gets by default: tips graded to
cells ~h^2 (`make_coordinates(..., neumann=True)`; thick plates' corners are graded
for both conditions). Reports the best and median wall time of each, V-cycles, unknowns
and the ratio charge / potential (the target is at most 1.5x), and, for what a user
sees, the ratio of constant charge on its default grid to constant potential on its
own (ungraded for thin plates, so fewer nodes: "CC/CP default"). Level building (the
Neumann stencil and the second-order boundary fit of inclined plates) is part of each
solve, as it is for a user. JIT compilation is excluded by a warm-up solve per case.
A second table (``--cycles``, default on) gives the V-cycles each needs and the largest
V-cycle factor of constant charge (residual ratios while the residual is 10 times above
its round-off floor, as in tests/measure.py) at spacings 1/16, 1/32 and 1/64, because the
cycle count, not the cost per cycle, decides the ratio.
Writes a table to stdout and JSON to benchmarks/results/bench_charge.json.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import pbgrid
from pbgrid.grid import make_coordinates

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import _common as C  # noqa: E402

# (label, PlatePair, s, nominal spacing)
CASES = [
    ("L10 D1 parallel, s 4", pbgrid.PlatePair(10.0, 1.0), 4.0, 1 / 32),
    ("L10 D1 30 deg, s 4", pbgrid.PlatePair(10.0, 1.0, 30.0), 4.0, 1 / 32),
    ("L10 D1 90 deg, s 4", pbgrid.PlatePair(10.0, 1.0, 90.0), 4.0, 1 / 32),
    ("L4 D0.5 parallel thick 0.2, s 4", pbgrid.PlatePair(4.0, 0.5, thickness=0.2), 4.0,
     1 / 32),
    ("L10 D1 30 deg, s 60", pbgrid.PlatePair(10.0, 1.0, 30.0), 60.0, 1 / 32),
    ("L10 D1 30 deg, s 0.1", pbgrid.PlatePair(10.0, 1.0, 30.0), 0.1, 1 / 32),
    ("L3 D0.5 60 deg thick 0.2, s 3", pbgrid.PlatePair(3.0, 0.5, 60.0, thickness=0.2), 3.0,
     1 / 32),
]


def timed(pair, surface, coords):
    start = time.perf_counter()
    sol = pbgrid.solve(pair, surface, spacing=coords)
    return time.perf_counter() - start, sol


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", type=Path, default=C.RESULTS / "bench_charge.json")
    p.add_argument("--no-cycles", dest="cycles", action="store_false",
                   help="skip the table of V-cycles against spacing")
    args = p.parse_args(argv)
    env = C.environment()
    whole = C.OtherLoad().__enter__()      # other processes' CPU use, for the record
    rows = []
    print(f"{'case':34s} {'unknowns':>9s} {'CP best':>8s} {'CC best':>8s} {'CP med':>8s} "
          f"{'CC med':>8s} {'cycles':>7s} {'ratio best':>10s} {'ratio med':>9s} "
          f"{'CP own grid':>11s} {'CC/CP default':>13s}")
    for label, pair, s, h in CASES:
        coords = make_coordinates(pair, h, neumann=True)
        own = make_coordinates(pair, h)           # constant potential's default grid
        charge = pbgrid.ConstantCharge(s)
        potential = pbgrid.ConstantPotential(charge.isolated_potential)
        timed(pair, charge, coords)
        timed(pair, potential, coords)
        timed(pair, potential, own)
        cc, cp, cp_own = [], [], []
        for _ in range(args.repeats):
            t, sol_cp = timed(pair, potential, coords)
            cp.append(t)
            t, sol_cc = timed(pair, charge, coords)
            cc.append(t)
            t, sol_own = timed(pair, potential, own)
            cp_own.append(t)
        row = {"case": label, "unknowns": sol_cc.unknowns, "cp_best": min(cp),
               "cc_best": min(cc), "cp_median": statistics.median(cp),
               "cc_median": statistics.median(cc), "cp_cycles": sol_cp.iterations,
               "cc_cycles": sol_cc.iterations,
               "ratio_best": min(cc) / min(cp),
               "ratio_median": statistics.median(cc) / statistics.median(cp),
               "cp_own_unknowns": sol_own.unknowns,
               "cp_own_median": statistics.median(cp_own),
               "ratio_default_median": statistics.median(cc) / statistics.median(cp_own)}
        rows.append(row)
        print(f"{label:34s} {row['unknowns']:9d} {row['cp_best']:8.3f} {row['cc_best']:8.3f} "
              f"{row['cp_median']:8.3f} {row['cc_median']:8.3f} "
              f"{sol_cp.iterations:3d}/{sol_cc.iterations:<3d} {row['ratio_best']:10.2f} "
              f"{row['ratio_median']:9.2f} {row['cp_own_unknowns']:11d} "
              f"{row['ratio_default_median']:13.2f}")
    worst = max(r["ratio_median"] for r in rows)
    print(f"largest median ratio constant charge / constant potential: {worst:.2f} "
          f"({'within' if worst <= 1.5 else 'over'} the 1.5x budget)")
    cycles = cycle_table() if args.cycles else []
    whole.__exit__(None, None, None)
    env["numba_threading_layer"] = C.threading_layer()
    env["load_average_end"] = C.load_average()
    C.write_json({"environment": env, "repeats": args.repeats, "rows": rows,
                  "worst_median_ratio": worst, "cycles": cycles,
                  "other_cores": whole.cores}, args.out)
    print(f"JSON written to {args.out}")
    return 0


def max_factor(pair, surface, coords, cycles=16):
    """Largest residual ratio of successive V-cycles while the residual stays 10 times
    above its round-off floor (the smallest residual of a solve run past convergence)."""
    history = []
    try:
        pbgrid.solve(pair, surface, spacing=coords, rtol=1e-16, maxiter=cycles,
                     callback=lambda it, r: history.append(r))
    except pbgrid.ConvergenceError:
        pass
    floor = min(history)
    return max(b / a for a, b in zip(history, history[1:]) if b > 10.0 * floor)


def cycle_table():
    spacings = (1 / 16, 1 / 32, 1 / 64)
    print("\nV-cycles constant potential / constant charge at the default tolerance, and "
          "the constant-charge asymptotic V-cycle factor")
    print(f"{'case':34s} " + " ".join(f"{'h 1/' + str(round(1 / h)):>18s}" for h in spacings))
    out = []
    for label, pair, s, _ in CASES:
        charge = pbgrid.ConstantCharge(s)
        potential = pbgrid.ConstantPotential(charge.isolated_potential)
        cells = []
        for h in spacings:
            coords = make_coordinates(pair, h, neumann=True)
            cp = pbgrid.solve(pair, potential, spacing=coords)
            cc = pbgrid.solve(pair, charge, spacing=coords)
            factor = max_factor(pair, charge, coords)
            out.append({"case": label, "spacing": h, "cp_cycles": cp.iterations,
                        "cc_cycles": cc.iterations, "cc_factor": factor})
            cells.append(f"{cp.iterations}/{cc.iterations} ({factor:.3f})")
        print(f"{label:34s} " + " ".join(f"{c:>18s}" for c in cells), flush=True)
    return out


if __name__ == "__main__":
    raise SystemExit(main())

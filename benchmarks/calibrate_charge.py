"""Calibration of the constant-charge error estimate on the entry benchmark's sample.

    python benchmarks/calibrate_charge.py [--only I,J,..] [--out PATH] [--ladders PATH]

For constant charge `compute_force` takes as its estimate at least a share of the change
between the two finest grids (`Numerics.charge_change_share`). This script solves the 20
charged entries of `pbgrid.bench.sample` with the strictest rule (share 1, the rule before
numerics version 4) and records each ladder: spacings and totals of every grid. Offline,
for each candidate share, it then finds the grid where the ladder would have stopped and
compares that grid's extrapolation with the final one of the strict ladder, which had
one or more finer grids: the difference over the early estimate, and the bound on the true
error over the estimate that an honest judge gives (the difference plus the judge's own
estimate; the strict rule was 10-16x its true error on thick plates, so the bound is
pessimistic). The honest target is a true error of at most twice the estimate. Early stops
the strict ladder cannot judge well are what tests/test_charge.py checks against tighter
solves. One numba thread; about two minutes on an idle core.
Writes the ladders and the evaluation to benchmarks/results/calibrate_charge.json;
--ladders PATH evaluates the ladders of such a file again without solving.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import pbgrid  # noqa: E402
import pbgrid.refine as R  # noqa: E402
from pbgrid.bench.sample import inputs, label, sample  # noqa: E402
from pbgrid.settings import NUMERICS  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "calibrate_charge.json"
SHARES = (1.0, 0.5, 1.0 / 3.0, 0.25, 0.0)
ACCURACY, ATOL = 1e-3, NUMERICS.force_atol


def strict_ladder(entry) -> dict:
    """compute_force with share 1, keeping the ladder it climbed."""
    seen = []
    record = R._Ladder.record

    def keep(ladder, solution):
        record(ladder, solution)
        if not seen or seen[-1] is not ladder:
            seen.append(ladder)

    R._Ladder.record = keep
    saved = R.NUMERICS
    R.NUMERICS = dataclasses.replace(NUMERICS, charge_change_share=1.0)
    try:
        pair, surface = inputs(entry)
        t0 = time.perf_counter()
        force = pbgrid.compute_force(pair, surface, accuracy=ACCURACY, atol=ATOL)
        seconds = time.perf_counter() - t0
    finally:
        R._Ladder.record = record
        R.NUMERICS = saved
    ladder = seen[-1]
    return {"index": entry["index"], "label": label(entry), "thickness": entry["thickness"],
            "total": force.total, "estimate": force.error_estimate, "seconds": seconds,
            "spacings": list(ladder.spacings), "totals": list(ladder.totals)}


def estimate(spacings, totals, share):
    """(extrapolation, estimate) of compute_force's constant-charge rule at ``share``."""
    best = R.extrapolate_second_order(spacings, totals)
    before = R.extrapolate_second_order(spacings[:-1], totals[:-1])
    return best, max(abs(best - before), NUMERICS.estimate_floor * abs(totals[-1] - best),
                     share * abs(totals[-1] - totals[-2]))


def evaluate(ladders, share) -> dict:
    """Where each ladder stops at ``share``, and how the early stops compare."""
    cases, saved = [], 0
    for lad in ladders:
        h, F = lad["spacings"], lad["totals"]
        for n in range(3, len(F) + 1):
            best, est = estimate(h[:n], F[:n], share)
            if est <= max(ACCURACY * abs(best), ATOL):
                break
        if n == len(F):
            continue
        saved += len(F) - n
        diff = abs(best - lad["total"])
        cases.append({"index": lad["index"], "stop": n, "grids": len(F), "ratio": diff / est,
                      "bound": (diff + lad["estimate"]) / est,
                      "error": diff / abs(lad["total"]),
                      "judge_share": lad["estimate"] / est})
    return {"share": share, "grids_saved": saved, "early_stops": len(cases),
            "worst_ratio": max((c["ratio"] for c in cases), default=None),
            "worst_bound": max((c["bound"] for c in cases), default=None),
            "largest_error": max((c["error"] for c in cases), default=None), "cases": cases}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", default=None, help="comma-separated sample indices (40-59)")
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--ladders", type=Path, default=None,
                   help="evaluate the ladders recorded in this JSON file instead of solving")
    args = p.parse_args(argv)
    entries = [e for e in sample() if e["kind"] == "charge"]
    if args.only:
        wanted = {int(v) for v in args.only.split(",")}
        bad = wanted - {e["index"] for e in entries}
        if bad:
            p.error(f"--only: {sorted(bad)} are not charged entries (40-59)")
        entries = [e for e in entries if e["index"] in wanted]
    import numba
    numba.set_num_threads(1)
    ladders = []
    if args.ladders is not None:
        wanted = {e["index"] for e in entries}
        ladders = [lad for lad in json.loads(args.ladders.read_text())["ladders"]
                   if lad["index"] in wanted]
        entries = []
    for entry in entries:
        lad = strict_ladder(entry)
        ladders.append(lad)
        print(f"{lad['index']:3d} {lad['label']:44s} {len(lad['totals'])} grids "
              f"{lad['seconds']:6.2f} s  F {lad['total']:.6g}", flush=True)
    results = [evaluate(ladders, share) for share in SHARES]
    print(f"\n{'share':>6} {'saved':>5} {'early':>5} {'worst diff/est':>14} "
          f"{'worst bound':>11} {'largest diff':>12}")
    for r in results:
        cells = ["-" if r[k] is None else fmt.format(r[k]) for k, fmt in
                 (("worst_ratio", "{:.2f}"), ("worst_bound", "{:.2f}"),
                  ("largest_error", "{:.1e}"))]
        print(f"{r['share']:6.3f} {r['grids_saved']:5d} {r['early_stops']:5d} {cells[0]:>14} "
              f"{cells[1]:>11} {cells[2]:>12}")
        for c in r["cases"]:
            print(f"       {c['index']:3d} stops at {c['stop']}/{c['grids']}: difference "
                  f"{c['ratio']:.2f} of the estimate ({c['error']:.1e} relative), judge's "
                  f"estimate {c['judge_share']:.2f}, bound {c['bound']:.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"accuracy": ACCURACY, "atol": ATOL,
                                    "ladders": ladders, "shares": results}, indent=1) + "\n")
    print(f"\nJSON written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

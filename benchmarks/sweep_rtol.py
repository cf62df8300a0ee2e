"""The ladder's solver tolerance against the entry sample's cost and forces.

    python benchmarks/sweep_rtol.py [--rtol R ...] [--graded] [--only I,J,..] [--out PATH]

`compute_force` solves each grid of its ladder to a tolerance relative to the grid's
truncation-error estimate (`pbgrid.refine.ladder_rtol`): on bisected grids the accuracy,
at most 1e-3; on corner-graded grids a tenth of it, at most 1e-4. This script solves the
40 constant-potential entries of `pbgrid.bench.sample` with the default and with each
given tolerance on the bisected grids (default 1e-2, 3e-2, 0.1; corner-graded ladders
keep theirs and so do not change), or with --graded its 20 constant-charge entries with
each tolerance on the corner-graded grids (all of theirs), one numba thread, the default
first on even entries and last on odd ones. A tolerance of 1e-7 gives the tightly solved
ladder against which the default's algebraic error shows. It
prints per tolerance the mean and worst seconds, and per entry how far the total moved
from the default's in units of the default's error estimate (moved / estimate) and the
ratio of the estimates. A looser tolerance is only a saving if the forces stay put well
inside their estimates and the estimates stay what they were. Writes
benchmarks/results/sweep_rtol.json.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, check_out, environment, write_json  # noqa: E402

OUT = RESULTS / "sweep_rtol.json"


def solve(entry, rtol, graded=False) -> dict:
    """compute_force with ``rtol`` on bisected grids, or on corner-graded ones if
    ``graded`` (None: the default), and whether the ladder's grids were bisected."""
    import pbgrid
    import pbgrid.refine as R

    from pbgrid.bench.sample import inputs

    pair, surface = inputs(entry)
    default = R.ladder_rtol
    seen = []

    def patched(accuracy, nested=True):
        seen.append(nested)
        chosen = rtol is not None and nested != graded
        return rtol if chosen else default(accuracy, nested)
    R.ladder_rtol = patched
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            t0 = time.perf_counter()
            f = pbgrid.compute_force(pair, surface)
            seconds = time.perf_counter() - t0
    finally:
        R.ladder_rtol = default
    return {"seconds": seconds, "total": f.total, "error_estimate": f.error_estimate,
            "unknowns": f.unknowns, "bisected": bool(seen and seen[-1])}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rtol", type=float, nargs="+", default=[1e-2, 3e-2, 0.1])
    p.add_argument("--graded", action="store_true",
                   help="the constant-charge entries, the tolerance on corner-graded grids")
    p.add_argument("--only", default=None, help="comma-separated sample indices")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    if any(not 0 < r < 1 for r in args.rtol):
        p.error(f"--rtol {args.rtol}: each tolerance must lie between 0 and 1")
    check_out(p, args.out)
    import pbgrid
    from pbgrid.bench.sample import label, sample

    kind = "charge" if args.graded else "potential"
    entries = [e for e in sample() if e["kind"] == kind]
    if args.only:
        try:
            keep = {int(i) for i in args.only.split(",")}
        except ValueError:
            p.error(f"--only {args.only}: give comma-separated whole numbers, e.g. 0,5,12")
        entries = [e for e in entries if e["index"] in keep]
        if not entries:
            p.error(f"--only {args.only}: no {kind} entry among them (indices "
                    f"{'40-59' if args.graded else '0-39'})")
    # Compile once, outside the timings.
    pbgrid.compute_force(pbgrid.PlatePair(4.0, 1.0, 30.0), pbgrid.ConstantPotential(2.0))
    if args.graded:
        for thickness in (0.0, 0.3):
            pbgrid.compute_force(pbgrid.PlatePair(3.0, 1.0, 20.0, thickness),
                                 pbgrid.ConstantCharge(2.0), accuracy=1e-2)
    rows = []
    for n, e in enumerate(entries):
        # Alternate which runs first, so that neither always meets a cold cache.
        order = [None, *args.rtol] if n % 2 == 0 else [*args.rtol, None]
        got = {r: solve(e, r, args.graded) for r in order}
        base = got[None]
        rec = {"index": e["index"], "label": label(e), "default": base, "loose": {}}
        # The far field's estimate can be exactly 0; moves are then in absolute units.
        unit = base["error_estimate"] if base["error_estimate"] > 0 else 1.0
        for r in args.rtol:
            g = got[r]
            g["moved_over_estimate"] = abs(g["total"] - base["total"]) / unit
            g["estimate_ratio"] = (g["error_estimate"] / base["error_estimate"]
                                   if base["error_estimate"] > 0 else None)
            rec["loose"][repr(r)] = g
        rows.append(rec)
        print(rec["label"], "  ".join(
            f"{k}: {v['seconds']:.2f} s, moved {v['moved_over_estimate']:.2f} est"
            for k, v in rec["loose"].items()), flush=True)
    summary = {"default": {"seconds_mean": statistics.fmean(r["default"]["seconds"]
                                                             for r in rows),
                           "seconds_worst": max(r["default"]["seconds"] for r in rows)}}
    for k in map(repr, args.rtol):
        got = [r["loose"][k] for r in rows]
        summary[k] = {"seconds_mean": statistics.fmean(g["seconds"] for g in got),
                      "seconds_worst": max(g["seconds"] for g in got),
                      "moved_over_estimate_max": max(g["moved_over_estimate"] for g in got),
                      "estimate_ratio_min": min(g["estimate_ratio"] for g in got
                                                if g["estimate_ratio"] is not None),
                      "estimate_ratio_max": max(g["estimate_ratio"] for g in got
                                                if g["estimate_ratio"] is not None),
                      "bisected_entries": sum(g["bisected"] for g in got)}
    for k, s in summary.items():
        extra = "" if k == "default" else (
            f", moved up to {s['moved_over_estimate_max']:.2f} estimates, estimates "
            f"{s['estimate_ratio_min']:.2f}-{s['estimate_ratio_max']:.2f} times the default's")
        print(f"rtol {k}: mean {s['seconds_mean']:.3f} s, worst {s['seconds_worst']:.2f} s"
              + extra)
    write_json({"environment": environment(), "summary": summary, "entries": rows},
               args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

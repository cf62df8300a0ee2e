"""Time pbgrid.compute_force to its default accuracy and check it where the answer is known.

    python benchmarks/bench_force.py [--quick] [--repeats N] [--out PATH]

Cases (u0 = 4, ConstantPotential, default accuracy 1e-3 and max_unknowns):
  length 10, gap 1, angles 0, 30 and 90; length 1, gap 1; length 50, gap 1;
  length 10, gap 0.1; and unless --quick the hardest corner, length 50, gap 0.1 at
  angles 0 and 90.
For each: wall time (best of the runs, repeated while cheap), finest spacing and
unknowns, F_total, the relative error estimate, and whether the accuracy was met
(compute_force warns with a RuntimeWarning when it is not).

Accuracy checks, against answers known in the same run:
  reference   length 10, gap 1, angle 0 again with accuracy=1e-5 and max_unknowns=20e6
              (fewer unknowns with --quick): the true relative error of the default
              result against it, next to the error estimate.
  Langmuir    F_total / length against the exact parallel-plate pressure
              pbgrid.gallery.parallel_plates_pressure(gap, u0) for length 50. The
              difference is mostly the plates' two ends (an O(1/length) effect), so also
              (F(50) - F(10)) / 40, in which the ends cancel, against the same pressure.

JIT time is the first small compute_force call minus a second identical one, in this
process. The timings of these cases are also the `force` suite of `pbgrid bench`, from
which the docs take them; this script is kept for its accuracy checks (docs/validation.md).
Writes a table to stdout and JSON to benchmarks/results/bench_force.json
(benchmarks/results/quick/ with --quick).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import pbgrid
from pbgrid.gallery import parallel_plates_pressure

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import (RESULTS, OtherLoad, busy_note, disturbed, environment,  # noqa: E402
                     error, fmt, load_average, threading_layer, wait_quiet, write_json)

DEFAULT_OUT = RESULTS / "bench_force.json"
QUICK_OUT = RESULTS / "quick" / "bench_force.json"
U0 = 4.0
# (name, length, gap, angle); the last two only in full mode.
CASES = [
    ("L10 D1 a0", 10.0, 1.0, 0.0),
    ("L10 D1 a30", 10.0, 1.0, 30.0),
    ("L10 D1 a90", 10.0, 1.0, 90.0),
    ("L1 D1 a0", 1.0, 1.0, 0.0),
    ("L50 D1 a0", 50.0, 1.0, 0.0),
    ("L10 D0.1 a0", 10.0, 0.1, 0.0),
]
FULL_ONLY = [
    ("L50 D0.1 a0", 50.0, 0.1, 0.0),
    ("L50 D0.1 a90", 50.0, 0.1, 90.0),
]
REFERENCE_CASE = "L10 D1 a0"
REFERENCE_ACCURACY = 1e-5
REFERENCE_MAX_UNKNOWNS = 20_000_000
# --quick: the reference stops at the 1/128 grid (3.1e6 nodes) instead of 1/256.
QUICK_REFERENCE_MAX_UNKNOWNS = 4_000_000
# Repeat a case only while its runs so far took less than this (seconds).
REPEAT_BUDGET = 20.0
WARMUP = (pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(2.0))


def timed_force(pair, surface, **kwargs):
    """compute_force with its wall time and the warnings it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        force = pbgrid.compute_force(pair, surface, **kwargs)
        seconds = time.perf_counter() - t0
    shortfall = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)
                 and "compute_force" in str(w.message)]
    other = [f"{w.category.__name__}: {w.message}" for w in caught
             if str(w.message) not in shortfall]
    return force, seconds, shortfall, other


def run_case(name, length, gap, angle, repeats, wait=0.0, retries=0, budget=REPEAT_BUDGET,
             **kwargs) -> dict:
    """Best of ``repeats`` runs (fewer once they took ``budget`` seconds), plus up to
    ``retries`` more, each after waiting for quiet, while every run so far was disturbed
    by other processes."""
    pair = pbgrid.PlatePair(length, gap, angle)
    entry = {"name": name, "label": name, "length": length, "gap": gap, "angle": angle,
             "u0": U0, "options": kwargs, "waited_for_quiet_seconds": wait_quiet(wait)}
    print(f"  {name:14s} ", end="", flush=True)
    runs = []

    def once():
        with OtherLoad() as load:
            out = timed_force(pair, pbgrid.ConstantPotential(U0), **kwargs)
        runs.append({"seconds": out[1], "other_cores": load.cores})
        print(f"{out[1]:.2f}s" + ("* " if disturbed(load.cores) else " "), end="", flush=True)
        return out

    def all_disturbed(whole):
        # Runs too short to judge one by one are judged together.
        if all(r["other_cores"] is None for r in runs):
            return disturbed(whole.cores)
        return all(disturbed(r["other_cores"]) for r in runs if r["other_cores"] is not None)

    try:
        with OtherLoad() as whole:
            for _ in range(repeats):
                force, seconds, shortfall, other = once()
                if sum(r["seconds"] for r in runs) > budget:
                    break
        entry["other_cores_all_runs"] = whole.cores
        for _ in range(retries):
            if not all_disturbed(whole):
                break
            entry["waited_for_quiet_seconds"] += wait_quiet(wait)
            with OtherLoad() as whole:
                force, seconds, shortfall, other = once()
    except Exception as exc:  # noqa: BLE001 - the solver may be mid-edit; report, go on
        entry.update(error(exc))
        print("FAILED", flush=True)
        return entry
    best = min(runs, key=lambda r: r["seconds"])
    accuracy = kwargs.get("accuracy", 1e-3)
    entry.update({
        "seconds": best["seconds"], "runs": runs,
        "other_cores": best["other_cores"] if best["other_cores"] is not None
        else entry["other_cores_all_runs"],
        "spacing": force.spacing, "unknowns": force.unknowns,
        "total": force.total, "osmotic": force.osmotic, "maxwell": force.maxwell,
        "x_center": force.x_center, "moment": force.moment,
        "error_estimate": force.error_estimate,
        "error_estimate_relative": force.error_estimate / abs(force.total),
        "accuracy": accuracy,
        "accuracy_met": not shortfall,
        "warning": shortfall[0] if shortfall else None,
        "other_warnings": other,
    })
    print(f"F = {force.total:.6g}, est {entry['error_estimate_relative']:.1e}"
          + ("" if not shortfall else "  (accuracy NOT met)"), flush=True)
    return entry


def accuracy_checks(cases: dict, reference: dict) -> dict:
    checks = {}
    base = cases.get(REFERENCE_CASE, {})
    if "total" in base and "total" in reference:
        true = abs(base["total"] - reference["total"]) / abs(reference["total"])
        checks["reference"] = {
            "case": REFERENCE_CASE, "total": base["total"], "reference_total": reference["total"],
            "reference_error_estimate_relative": reference["error_estimate_relative"],
            "true_relative_error": true,
            "error_estimate_relative": base["error_estimate_relative"],
            # Honest if the true error is within the estimate, give or take the
            # reference's own uncertainty.
            "estimate_covers_error": bool(
                true <= base["error_estimate_relative"]
                + reference["error_estimate_relative"]),
            "within_accuracy": bool(true <= base["accuracy"]),
        }
    langmuir = []
    for gap in sorted({c["gap"] for c in cases.values() if "total" in c}):
        long_ = next((c for c in cases.values() if c.get("gap") == gap and c["length"] == 50.0
                      and c["angle"] == 0.0 and "total" in c), None)
        if long_ is None:
            continue
        p = float(parallel_plates_pressure(gap, U0))
        row = {"gap": gap, "u0": U0, "pressure_exact": p, "length": 50.0,
               "force_per_length": long_["total"] / 50.0,
               "relative_difference": (long_["total"] / 50.0 - p) / p}
        short = next((c for c in cases.values() if c.get("gap") == gap and c["length"] == 10.0
                      and c["angle"] == 0.0 and "total" in c), None)
        if short is not None:
            slope = (long_["total"] - short["total"]) / 40.0
            row["difference_quotient_50_10"] = slope
            row["difference_quotient_relative_difference"] = (slope - p) / p
            # Each end's excess over the Langmuir force, from either length.
            row["end_excess_per_end_L10"] = (short["total"] - 10.0 * p) / 2.0
            row["end_excess_per_end_L50"] = (long_["total"] - 50.0 * p) / 2.0
            row["error_budget_relative"] = (long_["error_estimate"]
                                            + short["error_estimate"]) / 40.0 / p
        langmuir.append(row)
    checks["langmuir"] = langmuir
    return checks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="skip the two hardest cases and use "
                   "a smaller reference (about a minute)")
    p.add_argument("--repeats", type=int, default=None,
                   help="runs per case, best of (default 3, or 1 with --quick); a case is "
                   f"not repeated once its runs took {REPEAT_BUDGET:g} s")
    p.add_argument("--retries", type=int, default=None,
                   help="extra runs of a case while all its runs were disturbed by other "
                   "processes (default 2; 0 with --quick)")
    p.add_argument("--wait", type=float, default=None,
                   help="before each case wait up to this long (seconds) for other processes "
                   "to leave the CPUs idle (default 20, 2 with --quick); 0 = do not wait")
    p.add_argument("--out", type=Path, default=None,
                   help="JSON output path (default benchmarks/results/NAME.json, with --quick "
                   "benchmarks/results/quick/NAME.json)")
    args = p.parse_args(argv)
    if args.out is None:
        args.out = QUICK_OUT if args.quick else DEFAULT_OUT
    if args.wait is None:
        args.wait = 2.0 if args.quick else 20.0
    if args.retries is None:
        args.retries = 0 if args.quick else 2
    repeats = args.repeats or (1 if args.quick else 3)
    np.seterr(all="raise", under="ignore")

    t_start = time.perf_counter()
    whole = OtherLoad().__enter__()
    env = environment()
    result = {"environment": env, "quick": args.quick,
              "settings": {"repeats": repeats, "repeat_budget_seconds": REPEAT_BUDGET,
                           "wait_for_quiet_seconds": args.wait, "retries": args.retries,
                           "u0": U0}}
    print(f"pbgrid {env['pbgrid']}  python {env['python']}  numpy {env['numpy']}  "
          f"scipy {env['scipy']}  numba {env['numba']}")
    print(f"git {str(env['git_commit'])[:10]}, modified: "
          f"{', '.join(m.split()[-1] for m in env['git_modified'] or []) or 'none'}")
    print(f"cpus {env['cpu_count']} (affinity {env['cpu_affinity']})  "
          f"numba threads {env['numba_num_threads']}  {env['platform']}")

    # The first call loads the numba cache (or compiles); time it apart from the runs.
    wait_quiet(args.wait)
    with OtherLoad() as load:
        t = time.perf_counter(); pbgrid.compute_force(*WARMUP); first = time.perf_counter() - t
        t = time.perf_counter(); pbgrid.compute_force(*WARMUP); second = time.perf_counter() - t
    result["jit_in_process"] = {"case": "compute_force(PlatePair(2, 1), ConstantPotential(2))",
                                "first": first, "second": second, "jit_seconds": first - second,
                                "other_cores": load.cores}
    env["numba_threading_layer"] = threading_layer()

    print(f"\nCases, u0 = {U0:g}, accuracy 1e-3 (seconds of each run, * = disturbed by "
          "other processes)", flush=True)
    cases = {}
    for name, length, gap, angle in CASES + ([] if args.quick else FULL_ONLY):
        cases[name] = run_case(name, length, gap, angle, repeats, wait=args.wait,
                               retries=args.retries)
    result["cases"] = list(cases.values())

    max_unknowns = QUICK_REFERENCE_MAX_UNKNOWNS if args.quick else REFERENCE_MAX_UNKNOWNS
    print(f"\nReference: {REFERENCE_CASE}, accuracy {REFERENCE_ACCURACY:g}, "
          f"max_unknowns {max_unknowns:.3g}", flush=True)
    _, length, gap, angle = next(c for c in CASES if c[0] == REFERENCE_CASE)
    reference = run_case(REFERENCE_CASE + " ref", length, gap, angle, 1, wait=args.wait,
                         accuracy=REFERENCE_ACCURACY, max_unknowns=max_unknowns)
    result["reference"] = reference
    result["checks"] = accuracy_checks(cases, reference)

    result["total_seconds"] = time.perf_counter() - t_start
    whole.__exit__(None, None, None)
    result["other_cores"] = whole.cores
    env["load_average_end"] = load_average()
    print()
    print_report(result)
    write_json(result, args.out)
    print(f"\nJSON written to {args.out}")
    return 0


def print_report(result):
    jip = result["jit_in_process"]
    print(f"JIT / first call ({jip['case']}): first {jip['first']:.2f}s, "
          f"second {jip['second']:.3f}s -> JIT {jip['jit_seconds']:.2f}s (not in the times below)")
    print()
    hdr = (f"{'case':14s} {'seconds':>8} {'runs':>4} {'spacing':>9} {'unknowns':>9} "
           f"{'F_total':>11} {'est rel':>8} {'met':>4} {'other':>5}")
    print(f"compute_force(pair, ConstantPotential({U0:g})), default accuracy 1e-3; best of runs; "
          "spacing and unknowns of the finest grid;\n"
          "other = CPUs kept busy by other processes during the best run (0 = quiet machine)")
    print(hdr)
    print("-" * len(hdr))
    for c in result["cases"] + [result["reference"]]:
        if "error" in c:
            print(f"{c['name']:14s} FAILED: {c['error']}")
            continue
        h = c["spacing"]
        label = f"1/{round(1 / h)}" if abs(1 / h - round(1 / h)) < 1e-9 else f"{h:.4g}"
        print(f"{c['name']:14s} {c['seconds']:8.2f} {len(c['runs']):4d} {label:>9} "
              f"{c['unknowns']:9d} {c['total']:11.6g} {c['error_estimate_relative']:8.1e} "
              f"{'yes' if c['accuracy_met'] else 'NO':>4} {fmt(c.get('other_cores'), '5.2f'):>5}")
    for c in result["cases"] + [result["reference"]]:
        if c.get("warning"):
            print(f"  {c['name']}: {c['warning']}")
        for w in c.get("other_warnings", []):
            print(f"  {c['name']}: other warning {w}")

    checks = result["checks"]
    ref = checks.get("reference")
    print("\nAccuracy against a reference (same run):")
    if ref:
        r = result["reference"]
        print(f"  {ref['case']}: F = {ref['total']:.7g} vs reference {ref['reference_total']:.7g} "
              f"(accuracy {r['accuracy']:g}, {r['unknowns']} unknowns, its own estimate "
              f"{ref['reference_error_estimate_relative']:.1e}, "
              f"{'met' if r['accuracy_met'] else 'not met'}, {r['seconds']:.1f}s)")
        print(f"  true relative error {ref['true_relative_error']:.2e}, estimated "
              f"{ref['error_estimate_relative']:.2e}: estimate "
              f"{'covers' if ref['estimate_covers_error'] else 'DOES NOT cover'} the error; "
              f"{'within' if ref['within_accuracy'] else 'OUTSIDE'} the requested 1e-3")
    else:
        print("  not available (a run failed)")
    print("\nLong plates against the Langmuir pressure P = parallel_plates_pressure(gap, u0):")
    for row in checks["langmuir"]:
        line = (f"  gap {row['gap']:g}: P = {row['pressure_exact']:.6g}; F/L at L = 50 "
                f"{row['force_per_length']:.6g} ({row['relative_difference']:+.2%}, the ends)")
        print(line)
        if "difference_quotient_50_10" in row:
            print(f"           (F(50) - F(10)) / 40 = {row['difference_quotient_50_10']:.6g} "
                  f"({row['difference_quotient_relative_difference']:+.2e} relative; estimates "
                  f"allow {row['error_budget_relative']:.1e}); excess per end "
                  f"{row['end_excess_per_end_L10']:.4g} from L = 10, "
                  f"{row['end_excess_per_end_L50']:.4g} from L = 50")
    if not checks["langmuir"]:
        print("  not available")
    env = result["environment"]
    print(f"\ntotal benchmark time {result['total_seconds']:.0f}s; numba threads "
          f"{env['numba_num_threads']} ({env.get('numba_threading_layer')}); load average at "
          f"start {env.get('load_average_start')}, end {env.get('load_average_end')}; other "
          f"processes kept {fmt(result.get('other_cores'), '.2f')} CPUs busy on average")
    note = busy_note(result["cases"] + [result["reference"]], env)
    if note:
        print(note)


if __name__ == "__main__":
    sys.exit(main())

"""The cost of one table entry across a default table's range: compute_force on a seeded sample.

    python benchmarks/bench_entries.py [--quick] [--only I,J,..] [--atol A] [--out PATH]

A force table is thousands of `pbgrid.compute_force` calls, so what matters is the mean
and the worst entry over the range a table covers. The sample (fixed seed, the same in
every run and on every version of the code):
  40 constant-potential entries: thin plates, length 2-50 and gap 0.1-10 (log-uniform),
     angle 0-180 degrees, u0 1-8 (uniform);
  20 constant-charge entries over the same lengths, gaps and angles, s 0.5-100
     (log-uniform), the first 10 thin, the last 10 thick (thickness 0.1-1, log-uniform).
Each entry is one compute_force call at the default accuracy (1e-3; --accuracy, --atol)
on one numba thread, timed in wall and in this process's CPU seconds (on a shared
machine the CPU time is the steadier figure). Printed and written to JSON: mean, median
and worst seconds and finest-grid nodes (per surface kind), the five slowest entries
with their parameters, and for ten entries (every sixth) the true error against a
tighter compute_force
(accuracy and atol a fifth of the entry's estimate, or --reference-accuracy) next to the
error estimate, and the
`pbgrid force --length 10 --gap 1 --angle 30 --potential 4` case timed in-process (best
of 3), and again in a child process on numba's default thread count, as the command
runs. Only the public API is used, so the script runs unchanged on any version of pbgrid.

--quick: six entries (four constant potential, one thin and one thick constant charge)
and two references, about a minute. --only: a comma-separated list of sample indices
(0-39 constant potential, 40-59 constant charge), to compare versions on a subset.
Writes a table to stdout and JSON to benchmarks/results/bench_entries.json.
"""

from __future__ import annotations

import os

# One numba thread unless the caller chose otherwise: entries of a table run one per core.
# Only when run as a script: the tests import the sample from here, and numba refuses a
# thread count changed after its threads have started.
if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

import pbgrid  # noqa: E402
from pbgrid.bench.sample import SEED, inputs, label, sample  # noqa: E402,F401
from pbgrid.settings import NUMERICS  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import (RESULTS, OtherLoad, environment, error, fmt,  # noqa: E402
                     load_average, threading_layer, write_json)

DEFAULT_OUT = RESULTS / "bench_entries.json"
# Every sixth entry gets a reference: 7 constant potential, 2 thin and 1 thick charged.
REFERENCE_EVERY = 6
# The reference is compute_force with accuracy and atol at this share of the entry's own
# estimate (relative and absolute), so it is tighter by construction and costs only the
# grids that takes (tests/test_honesty.py uses the same rule).
REFERENCE_SHARE = 0.2
# A reference judges an entry only if its own estimate is at most this share of the
# entry's (and it used a finer grid).
TIGHTER = 0.25
QUICK = (0, 1, 2, 3, 40, 50)
QUICK_REFERENCES = (0, 40)
PROBE = dict(length=10.0, gap=1.0, angle=30.0, potential=4.0)
WARMUP = ((pbgrid.PlatePair(2.0, 1.0, 30.0), pbgrid.ConstantPotential(2.0)),
          (pbgrid.PlatePair(2.0, 1.0, 30.0), pbgrid.ConstantCharge(2.0)),
          (pbgrid.PlatePair(2.0, 1.0, 30.0, 0.2), pbgrid.ConstantCharge(2.0)))


def run_entry(e: dict, **options) -> dict:
    """One compute_force call: its force, estimate, time, nodes and any shortfall."""
    pair, surface = inputs(e)
    out = {"index": e["index"], "label": label(e), "options": options}
    with warnings.catch_warnings(record=True) as caught, OtherLoad() as load:
        warnings.simplefilter("always")
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            force = pbgrid.compute_force(pair, surface, **options)
        except Exception as exc:  # noqa: BLE001 - report the entry and go on
            out.update(error(exc))
            out["seconds"] = time.perf_counter() - t0
            return out
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    shortfall = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    out.update({"seconds": seconds, "cpu_seconds": cpu, "other_cores": load.cores,
                "total": force.total,
                "error_estimate": force.error_estimate,
                "error_estimate_relative": force.error_estimate / abs(force.total)
                if force.total else float("inf"),
                "spacing": force.spacing, "unknowns": force.unknowns,
                "accuracy_met": not shortfall,
                "warning": shortfall[0] if shortfall else None})
    return out


def reference_options(total: float, estimate: float) -> dict:
    """compute_force options of a reference for an entry with this total and estimate:
    accuracy and atol at `REFERENCE_SHARE` of its estimate."""
    return {"accuracy": min(1e-3, max(1e-7, REFERENCE_SHARE * estimate / abs(total))),
            "atol": REFERENCE_SHARE * estimate}


def summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if "error" not in r]
    if not ok:
        return {"entries": len(rows), "failed": len(rows)}
    sec = [r["seconds"] for r in ok]
    cpu = [r["cpu_seconds"] for r in ok]
    nodes = [r["unknowns"] for r in ok]
    worst = max(ok, key=lambda r: r["seconds"])
    return {"entries": len(rows), "failed": len(rows) - len(ok),
            "accuracy_not_met": sum(not r["accuracy_met"] for r in ok),
            "seconds_mean": statistics.fmean(sec), "seconds_median": statistics.median(sec),
            "seconds_worst": max(sec), "seconds_total": sum(sec),
            "cpu_seconds_mean": statistics.fmean(cpu),
            "cpu_seconds_median": statistics.median(cpu), "cpu_seconds_worst": max(cpu),
            "nodes_mean": statistics.fmean(nodes), "nodes_median": statistics.median(nodes),
            "nodes_worst": max(nodes), "worst_entry": worst["label"]}


# The probe's repeats: its 0.1 s is near what a shared machine's drift moves it by, and a
# best of three still caught slow moments; the median is recorded beside the best.
PROBE_REPEATS = 10


def probe() -> dict:
    """The README's first command, `pbgrid force --length 10 --gap 1 --angle 30
    --potential 4`, as compute_force in this process: best of `PROBE_REPEATS` after
    compilation; and the same in a child process on numba's default thread count, as the
    command runs."""
    pair = pbgrid.PlatePair(PROBE["length"], PROBE["gap"], PROBE["angle"])
    surface = pbgrid.ConstantPotential(PROBE["potential"])
    times, cpu = [], []
    for _ in range(PROBE_REPEATS):
        t0, c0 = time.perf_counter(), time.process_time()
        force = pbgrid.compute_force(pair, surface)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return {"case": "pbgrid force --length 10 --gap 1 --angle 30 --potential 4",
            "seconds_best": min(times), "seconds_median": statistics.median(times),
            "seconds": times, "cpu_seconds_best": min(cpu),
            "cpu_seconds": cpu, "total": force.total,
            "error_estimate": force.error_estimate, "unknowns": force.unknowns,
            "default_threads": probe_default_threads()}


_PROBE_CHILD = """
import json, time, numba, pbgrid
pair = pbgrid.PlatePair({length}, {gap}, {angle})
surface = pbgrid.ConstantPotential({potential})
pbgrid.compute_force(pair, surface)
times = []
for _ in range({repeats}):
    t0 = time.perf_counter()
    force = pbgrid.compute_force(pair, surface)
    times.append(time.perf_counter() - t0)
print(json.dumps({{"threads": numba.get_num_threads(), "seconds": times,
                  "seconds_best": min(times), "total": force.total}}))
"""


def probe_default_threads() -> dict:
    """The probe in a child process whose numba thread count is its default (one per
    core), since this process runs on one thread and numba cannot add threads later."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    code = _PROBE_CHILD.format(**PROBE, repeats=PROBE_REPEATS)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true",
                   help=f"entries {', '.join(map(str, QUICK))} only, two references")
    p.add_argument("--only", default=None,
                   help="comma-separated sample indices (0-39 potential, 40-59 charge)")
    p.add_argument("--accuracy", type=float, default=1e-3)
    p.add_argument("--atol", type=float, default=None,
                   help="absolute floor passed to compute_force (default: its own)")
    p.add_argument("--reference-accuracy", type=float, default=None,
                   help="accuracy of the tighter solves (default: a fifth of each entry's "
                   "estimate, relative and absolute)")
    p.add_argument("--reference-max-unknowns", type=int, default=None,
                   help="max_unknowns of the tighter solves (default: compute_force's)")
    p.add_argument("--no-reference", action="store_true", help="skip the tighter solves")
    p.add_argument("--list", action="store_true", help="print the sample and exit")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON output path")
    args = p.parse_args(argv)
    entries = sample()
    if args.list:
        for e in entries:
            print(f"{e['index']:3d}  {label(e)}")
        return 0
    if args.only:
        try:
            wanted = sorted({int(v) for v in args.only.split(",") if v.strip()})
        except ValueError:
            p.error(f"--only = {args.only!r} must be comma-separated integers")
        if not wanted or wanted[0] < 0 or wanted[-1] >= len(entries):
            p.error(f"--only = {args.only!r}: indices run from 0 to {len(entries) - 1}")
    else:
        wanted = list(QUICK) if args.quick else [e["index"] for e in entries]
    references = ([k for k in (QUICK_REFERENCES if args.quick and not args.only
                               else range(0, len(entries), REFERENCE_EVERY)) if k in wanted]
                  if not args.no_reference else [])
    numba.set_num_threads(1)
    np.seterr(all="raise", under="ignore")
    options = {"accuracy": args.accuracy}
    if args.atol is not None:
        options["atol"] = args.atol

    t_start = time.perf_counter()
    whole = OtherLoad().__enter__()
    env = environment()
    # Which code was timed (the script can time another checkout's): its numerics version.
    env["numerics_version"] = NUMERICS.version
    # Compile (or load from the cache) every kernel before anything is timed.
    t0 = time.perf_counter()
    for pair, surface in WARMUP:
        pbgrid.compute_force(pair, surface, accuracy=1e-2)
    env["warmup_seconds"] = time.perf_counter() - t0
    env["numba_threading_layer"] = threading_layer()
    print(f"pbgrid {env['pbgrid']}  numba {env['numba']} ({env['numba_threading_layer']}, "
          f"{env['numba_num_threads']} thread)  numpy {env['numpy']}  {env['cpu_model']}, "
          f"{env['cpu_count']} cores  {env['date']}")
    print(f"git {str(env['git_commit'])[:10]}, modified: "
          f"{', '.join(m.split()[-1] for m in env['git_modified'] or []) or 'none'}; "
          f"warm-up (compile or cache load) {env['warmup_seconds']:.1f} s")
    print(f"\ncompute_force at accuracy {args.accuracy:g}"
          + (f", atol {args.atol:g}" if args.atol is not None else "")
          + "; wall seconds (* = other processes busy), CPU seconds of this process, "
          "finest-grid nodes, relative estimate")
    rows = []
    for k in wanted:
        row = run_entry(entries[k], **options)
        rows.append(row)
        # A run stopped part-way (the sample takes minutes on a busy machine) still
        # leaves its entries; the complete record below replaces this one.
        write_json({"environment": env, "seed": SEED, "options": options, "partial": True,
                    "entries": rows}, args.out)
        if "error" in row:
            print(f"{k:3d} {row['label']:44s} FAILED: {row['error']}", flush=True)
            continue
        busy = "*" if (row["other_cores"] or 0.0) > 0.2 else " "
        print(f"{k:3d} {row['label']:44s} {row['seconds']:7.2f}{busy} "
              f"{row['cpu_seconds']:7.2f} {row['unknowns']:9d} "
              f"F {row['total']:11.5g}  est {row['error_estimate_relative']:.1e}"
              + ("" if row["accuracy_met"] else "  NOT MET"), flush=True)

    result = {"environment": env, "seed": SEED, "options": options, "sample": entries,
              "entries": rows}
    result["summary"] = {
        kind: summary([r for r in rows if entries[r["index"]]["kind"] == kind])
        for kind in ("potential", "charge")
        if any(entries[r["index"]]["kind"] == kind for r in rows)}
    charged = [r for r in rows if entries[r["index"]]["kind"] == "charge"]
    for name, part in (("charge_thin", [r for r in charged if not entries[r["index"]]["thickness"]]),
                       ("charge_thick", [r for r in charged if entries[r["index"]]["thickness"]])):
        if part:
            result["summary"][name] = summary(part)
    ok = [r for r in rows if "error" not in r]
    result["slowest"] = [{**entries[r["index"]], "seconds": r["seconds"],
                          "cpu_seconds": r["cpu_seconds"], "unknowns": r["unknowns"],
                          "total": r["total"]}
                         for r in sorted(ok, key=lambda r: -r["seconds"])[:5]]

    checks = []
    if references:
        print("\nReferences: compute_force at "
              + (f"accuracy {args.reference_accuracy:g}" if args.reference_accuracy
                 else f"accuracy and atol {REFERENCE_SHARE:g} of the entry's estimate"))
    by_index = {r["index"]: r for r in rows}
    for k in references:
        base = by_index[k]
        if "error" in base:
            checks.append({"index": k, "label": base["label"], "reference": None})
            continue
        ref_options = (reference_options(base["total"], base["error_estimate"])
                       if args.reference_accuracy is None
                       else {"accuracy": args.reference_accuracy})
        if args.reference_max_unknowns is not None:
            ref_options["max_unknowns"] = args.reference_max_unknowns
        ref = run_entry(entries[k], **ref_options)
        check = {"index": k, "label": base["label"], "reference": ref}
        if "error" not in base and "error" not in ref:
            true = abs(base["total"] - ref["total"])
            check.update({"total": base["total"], "reference_total": ref["total"],
                          "true_error": true, "error_estimate": base["error_estimate"],
                          "true_over_estimate": true / base["error_estimate"]
                          if base["error_estimate"] else float("inf"),
                          "reference_error_estimate": ref["error_estimate"],
                          "true_relative_error": true / abs(ref["total"]),
                          # A reference that stopped on the same grid (its budget) or
                          # whose own estimate is not well below the entry's cannot judge it.
                          "reference_tighter": bool(
                              ref["spacing"] < base["spacing"]
                              and ref["error_estimate"] <= TIGHTER * base["error_estimate"])})
            print(f"{k:3d} {base['label']:44s} ref {ref['total']:.8g} ({ref['seconds']:.1f} s, "
                  f"est {ref['error_estimate_relative']:.1e}): true {check['true_relative_error']:.1e}"
                  f" vs est {base['error_estimate_relative']:.1e} -> "
                  f"{check['true_over_estimate']:.2f}x"
                  + ("" if check["reference_tighter"] else "  (reference NOT tighter)"),
                  flush=True)
        else:
            print(f"{k:3d} {base['label']:44s} reference FAILED: "
                  f"{ref.get('error', base.get('error'))}", flush=True)
        checks.append(check)
    result["references"] = checks
    result["probe"] = probe()
    result["total_seconds"] = time.perf_counter() - t_start
    whole.__exit__(None, None, None)
    result["other_cores"] = whole.cores
    env["load_average_end"] = load_average()
    print_report(result)
    write_json(result, args.out)
    print(f"\nJSON written to {args.out}")
    return 0


def print_report(result: dict) -> None:
    print("\nSummary (wall seconds per entry, CPU seconds in brackets; nodes of the finest "
          "grid)")
    print(f"{'kind':13s} {'n':>3} {'mean s':>14} {'median s':>14} {'worst s':>14} "
          f"{'mean nodes':>11} {'median':>9} {'worst':>9} {'not met':>7} {'failed':>6}")
    for kind, s in result["summary"].items():
        if "seconds_mean" not in s:
            print(f"{kind:13s} {s['entries']:3d} all failed")
            continue
        cells = [f"{s['seconds_' + k]:6.2f} ({s['cpu_seconds_' + k]:5.2f})"
                 for k in ("mean", "median", "worst")]
        print(f"{kind:13s} {s['entries']:3d} {cells[0]:>14} {cells[1]:>14} {cells[2]:>14} "
              f"{s['nodes_mean']:11.0f} {s['nodes_median']:9.0f} "
              f"{s['nodes_worst']:9d} {s['accuracy_not_met']:7d} {s['failed']:6d}")
    print("\nSlowest entries (wall)")
    for e in result["slowest"]:
        print(f"  {e['index']:3d} {label(e):44s} {e['seconds']:7.2f} s ({e['cpu_seconds']:.2f}) "
              f"{e['unknowns']:9d} nodes F {e['total']:.4g}")
    checks = [c for c in result["references"] if c.get("reference_tighter")]
    loose = sum(1 for c in result["references"] if not c.get("reference_tighter"))
    if loose:
        print(f"\n{loose} reference(s) failed or were not tighter than their entry "
              "(left out below)")
    if checks:
        worst = max(c["true_over_estimate"] for c in checks)
        print(f"\nTrue error / estimate on {len(checks)} references: largest "
              f"{worst:.2f} ({'honest' if worst <= 2.0 else 'NOT honest'}: at most 2 wanted), "
              f"median {statistics.median(c['true_over_estimate'] for c in checks):.2f}")
    pr = result["probe"]
    print(f"\n{pr['case']}: {pr['seconds_best']:.3f} s (best of {len(pr['seconds'])}, "
          f"median {statistics.median(pr['seconds']):.3f} s; CPU "
          f"{pr['cpu_seconds_best']:.3f} s), F {pr['total']:.6g} "
          f"+- {pr['error_estimate']:.1g}, {pr['unknowns']} nodes")
    if "default_threads" in pr:
        d = pr["default_threads"]
        print(f"  the same as the command runs, on {d['threads']} numba threads: "
              f"{d['seconds_best']:.3f} s (best of {len(d['seconds'])})")
    env = result["environment"]
    print(f"total benchmark time {result['total_seconds']:.0f} s; load average at start "
          f"{env.get('load_average_start')}, end {env.get('load_average_end')}; other "
          f"processes kept {fmt(result.get('other_cores'), '.2f')} CPUs busy on average")


if __name__ == "__main__":
    sys.exit(main())

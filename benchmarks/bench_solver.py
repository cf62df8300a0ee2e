"""Time pbgrid's solvers against each other and against Newton + a sparse direct solver.

    python benchmarks/bench_solver.py [--quick] [--out PATH]

Case: PlatePair(length=10, gap=1, angle=0), ConstantPotential(4) on a refinement series,
plus the default spacing, an inclined plate (30 degrees) and u0 = 10 at one size.

Methods, all on the same discretisation:
  fas       pbgrid.solve(method="fas"), default tolerance (residual vs truncation error),
            timed twice: on all numba threads and on one (numba.set_num_threads)
  sor       pbgrid.solve(method="sor"), same stopping rule, all threads; skipped where it
            would take longer than --sor-limit seconds (predicted from the previous size)
  newton    pbgrid.baseline.newton_direct (Newton + SuperLU, single-threaded), stopped at
            the max-norm residual the FAS solution reached, so both are equally converged
Newton / FAS is reported against both FAS timings: all threads (what a user gets) and one
thread (the like-for-like comparison with the single-threaded SuperLU baseline).
Wall times include building the grid (all levels for FAS/SOR, the finest for Newton);
the level build is also timed on its own ("setup"). FAS takes the best of --repeats runs,
SOR and Newton the best of up to --repeats runs within a few seconds (Newton: ~25 s). Numba JIT time is
measured in fresh processes: with an empty cache (compile) and with the on-disk cache
(load), each as the first small solve minus a second identical one.

Writes a table to stdout and JSON to benchmarks/results/bench_solver.json
(benchmarks/results/quick/ with --quick).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import pbgrid
from pbgrid.baseline import newton_direct
from pbgrid.grid import build_level, build_levels, make_coordinates
from pbgrid.operator import max_residual

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import (RESULTS, OtherLoad, busy_note, disturbed, environment,  # noqa: E402
                     error as _error,
                     fmt as _f, load_average, threading_layer, wait_quiet, write_json)

DEFAULT_OUT = RESULTS / "bench_solver.json"
QUICK_OUT = RESULTS / "quick" / "bench_solver.json"

LENGTH, GAP, U0 = 10.0, 1.0, 4.0
FULL_SPACINGS = [1 / 8, 1 / 16, 1 / 32, 1 / 64, 1 / 128]
QUICK_SPACINGS = [1 / 8, 1 / 16, 1 / 32]
NEAR_UNKNOWNS = 400_000          # the size of the headline FAS-vs-Newton ratio
# Newton + SuperLU is run up to about this many unknowns (its cost grows superlinearly).
NEWTON_MAX_UNKNOWNS = 420_000
QUICK_NEWTON_MAX_UNKNOWNS = 60_000
# Doubling the resolution multiplies SOR's work by about 8 (4x the nodes, 2x the sweeps).
SOR_GROWTH = 8.0
# Repeat SOR runs only while the runs so far took less than this (seconds).
REPEAT_BUDGET = 3.0
# Newton gets more: its time is the numerator of the headline ratio (best of 3 up to ~10 s).
NEWTON_REPEAT_BUDGET = 25.0

# About 34,000 nodes: above multigrid.PARALLEL_NODES, so the first call also compiles (or
# loads) the threaded smoother, not only the serial one used on small grids.
TINY = "pbgrid.solve(pbgrid.PlatePair(4.0, 1.0), pbgrid.ConstantPotential(2.0), spacing=0.0625)"
# All the threads numba was started with; set_num_threads can only lower it.
ALL_THREADS = numba.config.NUMBA_NUM_THREADS


# ------------------------------------------------------------------ environment / JIT
_JIT_SNIPPET = f"""
import json, time
t0 = time.perf_counter()
import pbgrid
t1 = time.perf_counter()
{TINY}
t2 = time.perf_counter()
{TINY}
t3 = time.perf_counter()
print(json.dumps({{"import": t1 - t0, "first": t2 - t1, "second": t3 - t2}}))
"""


def _jit_run(cache_dir: str | None) -> dict:
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    with OtherLoad() as load:           # the child's CPU time counts as our own
        t = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", _JIT_SNIPPET], env=env,
                             capture_output=True, text=True, timeout=600)
        wall = time.perf_counter() - t
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr else "failed"}
    r = json.loads(out.stdout.strip().splitlines()[-1])
    r["jit_seconds"] = r["first"] - r["second"]
    r["process_wall"] = wall
    r["other_cores"] = load.cores
    return r


def jit_times() -> dict:
    """Compile time (empty numba cache) and cache-load time, each in a fresh process."""
    with tempfile.TemporaryDirectory(prefix="pbgrid-numba-") as d:
        cold = _jit_run(d)
    warm = _jit_run(None)
    return {"cold_cache": cold, "warm_cache": warm, "tiny_case": TINY}


# ------------------------------------------------------------------ timing
def time_setup(pair, u0, h, repeats) -> float:
    """Best time to build all levels. Best of several: the first build at a new size
    also pays for fresh memory pages (up to ~3x the later builds at 3e6 nodes)."""
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        build_levels(pair, u0, h)
        best = min(best, time.perf_counter() - t)
    return best


def run_pbgrid(pair, u0, h, method, repeats, budget=None, threads=ALL_THREADS) -> dict:
    """Best wall time of pbgrid.solve on ``threads`` numba threads, with a per-cycle
    breakdown from the callback."""
    best = None
    total = 0.0
    runs = 0
    numba.set_num_threads(threads)
    whole = OtherLoad().__enter__()
    try:
        for _ in range(repeats):
            stamps = []
            with OtherLoad() as load:
                t0 = time.perf_counter()
                sol = pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=h,
                                   method=method,
                                   callback=lambda it, r: stamps.append(time.perf_counter()))
                dt = time.perf_counter() - t0
            runs += 1
            total += dt
            if best is None or dt < best["seconds"]:
                best = {"seconds": dt, "stamps": [s - t0 for s in stamps], "sol": sol,
                        "other_cores": load.cores}
            if budget is not None and total > budget:
                break
    finally:
        numba.set_num_threads(ALL_THREADS)
        whole.__exit__(None, None, None)
    if best["other_cores"] is None:     # runs too short to judge one by one
        best["other_cores"] = whole.cores
    sol = best.pop("sol")
    stamps = best.pop("stamps")
    res = {
        "seconds": best["seconds"],
        "other_cores": best["other_cores"],
        "threads": threads,
        "runs": runs,
        "unknowns": sol.unknowns,
        "iterations": sol.iterations,
        "levels": len(sol.levels),
        "shape": list(sol.grid.shape),
        "residual_l2": sol.residual_history[-1] if sol.residual_history else None,
        "truncation_error": sol.truncation_error,
        "residual_max": max_residual(sol.grid, sol.u),
        "us_per_unknown": best["seconds"] / sol.unknowns * 1e6,
    }
    # Seconds from the call to the end of each cycle/check: the first includes grid
    # setup (and FMG for FAS), the last is followed by building the Solution.
    res["callback_seconds"] = stamps
    if method == "fas" and len(stamps) >= 2:
        per_cycle = float(np.mean(np.diff(stamps)))
        res["vcycle_seconds"] = per_cycle
        res["us_per_unknown_per_vcycle"] = per_cycle / sol.unknowns * 1e6
    return res, sol


def newton_level(pair, u0, h):
    """The finest level only: the same Level as build_levels(pair, u0, h)[0] (level m = 0
    of the same Coordinates), without paying for the coarse levels Newton does not use."""
    c = make_coordinates(pair, h)
    return build_level(pair, c.x, c.y, c.h, u0)


def run_newton(pair, u0, h, atol, repeats, budget=NEWTON_REPEAT_BUDGET) -> dict:
    best = None
    total = 0.0
    runs = 0
    whole = OtherLoad().__enter__()
    for _ in range(repeats):
        with OtherLoad() as load:
            t0 = time.perf_counter()
            level = newton_level(pair, u0, h)
            t1 = time.perf_counter()
            u, steps, history = newton_direct(level, rtol=1e-10, atol=atol)
            t2 = time.perf_counter()
        runs += 1
        total += t2 - t0
        if best is None or t2 - t0 < best["seconds"]:
            best = {"seconds": t2 - t0, "setup_seconds": t1 - t0, "newton_seconds": t2 - t1,
                    "steps": steps, "history": history, "unknowns": level.unknowns,
                    "other_cores": load.cores}
        if total > budget:
            break
    whole.__exit__(None, None, None)
    if best["other_cores"] is None:     # runs too short to judge one by one
        best["other_cores"] = whole.cores
    best["runs"] = runs
    best["atol"] = atol
    best["seconds_per_step"] = best["newton_seconds"] / max(best["steps"], 1)
    best["us_per_unknown"] = best["seconds"] / best["unknowns"] * 1e6
    return best, u


def slope(n, t) -> float | None:
    n, t = np.asarray(n, float), np.asarray(t, float)
    ok = np.isfinite(t) & (t > 0)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(np.log(n[ok]), np.log(t[ok]), 1)[0])


def estimated_unknowns(pair, h) -> int:
    """Interior nodes of the finest grid (plate nodes ignored), from the coordinates alone."""
    c = make_coordinates(pair, h)
    return (c.x.size - 2) * (c.y.size - 1)


def near_spacing(pair, target) -> float:
    """A nominal spacing whose finest grid has about ``target`` unknowns.

    Any positive spacing works (make_coordinates fits the cells to the plate), so this
    just inverts unknowns ~ 1/h^2, refined a few times on the exact node counts.
    """
    h = 1.0 / 32.0
    for _ in range(6):
        h *= math.sqrt(estimated_unknowns(pair, h) / target)
    return h


def spacing_label(h) -> str:
    n = 1.0 / h
    return f"1/{round(n)}" if abs(n - round(n)) < 1e-9 else f"1/{n:.2f}"


# ------------------------------------------------------------------ the benchmark
def run_size(pair, u0, h, args, sor_prediction, newton_max) -> dict:
    row = {"spacing": h, "spacing_label": spacing_label(h)}
    print(f"  spacing {row['spacing_label']}: ", end="", flush=True)
    try:
        row["setup_seconds"] = time_setup(pair, u0, h, args.repeats)
    except Exception as exc:  # noqa: BLE001 - the solver may be mid-edit; report, go on
        row["setup_seconds"] = None
        row["setup_error"] = _error(exc)
    fas_sol = None
    try:
        row["fas"], fas_sol = run_pbgrid(pair, u0, h, "fas", args.repeats)
        row["unknowns"] = row["fas"]["unknowns"]
        print(f"fas {row['fas']['seconds']:.3f}s ({ALL_THREADS} threads)", end="", flush=True)
    except Exception as exc:  # noqa: BLE001
        row["fas"] = _error(exc)
        print("fas FAILED", end="", flush=True)
    try:
        row["fas_1t"], sol_1t = run_pbgrid(pair, u0, h, "fas", args.repeats, threads=1)
        if fas_sol is not None:
            # Red-black ordering: the threaded sweeps should give the serial result.
            row["fas_1t"]["max_diff_vs_threaded"] = float(np.max(np.abs(sol_1t.u - fas_sol.u)))
        print(f", {row['fas_1t']['seconds']:.3f}s (1 thread)", end="", flush=True)
    except Exception as exc:  # noqa: BLE001
        row["fas_1t"] = _error(exc)
        print(", fas 1-thread FAILED", end="", flush=True)
    if sor_prediction is not None and sor_prediction > args.sor_limit:
        row["sor"] = {"skipped": f"predicted {sor_prediction:.0f} s > limit {args.sor_limit:g} s"}
        print(", sor skipped", end="", flush=True)
    else:
        try:
            row["sor"], _ = run_pbgrid(pair, u0, h, "sor", args.repeats, budget=REPEAT_BUDGET)
            row.setdefault("unknowns", row["sor"]["unknowns"])
            print(f", sor {row['sor']['seconds']:.3f}s", end="", flush=True)
        except Exception as exc:  # noqa: BLE001
            row["sor"] = _error(exc)
            print(", sor FAILED", end="", flush=True)
    unknowns = row.get("unknowns")
    if unknowns is not None and unknowns > newton_max:
        row["newton"] = {"skipped": f"{unknowns} unknowns > {newton_max} (baseline limit)"}
        print(", newton skipped", flush=True)
    else:
        try:
            atol = row["fas"]["residual_max"] if "residual_max" in row.get("fas", {}) else 0.0
            row["newton"], u = run_newton(pair, u0, h, atol, args.repeats)
            if fas_sol is not None:
                row["newton"]["max_diff_vs_fas"] = float(np.max(np.abs(u - fas_sol.u)))
            print(f", newton {row['newton']['seconds']:.3f}s", flush=True)
        except Exception as exc:  # noqa: BLE001
            row["newton"] = _error(exc)
            print(", newton FAILED", flush=True)
    return finish_row(row)


METHODS = ("fas", "fas_1t", "sor", "newton")


def finish_row(row) -> dict:
    """Ratios, and the worst disturbance by other processes over the methods' best runs."""
    loads = [row.get(m, {}).get("other_cores") for m in METHODS]
    row["other_cores"] = max((v for v in loads if v is not None), default=None)
    fas_t = row.get("fas", {}).get("seconds")
    fas_1t = row.get("fas_1t", {}).get("seconds")
    for name in ("sor", "newton"):
        t = row.get(name, {}).get("seconds")
        row[f"ratio_{name}_fas"] = t / fas_t if t and fas_t else None
    t = row.get("newton", {}).get("seconds")
    row["ratio_newton_fas_1t"] = t / fas_1t if t and fas_1t else None
    row["fas_thread_speedup"] = fas_1t / fas_t if fas_1t and fas_t else None
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes only (< 1 minute)")
    p.add_argument("--repeats", type=int, default=3, help="runs per FAS timing (best of)")
    p.add_argument("--sor-limit", type=float, default=60.0,
                   help="skip SOR where its predicted time exceeds this (seconds)")
    p.add_argument("--no-jit", action="store_true", help="skip the fresh-process JIT timings")
    p.add_argument("--retries", type=int, default=None,
                   help="measure a size again (up to this often) while other processes "
                   "disturbed it (default 2; 0 with --quick)")
    p.add_argument("--wait", type=float, default=None,
                   help="before each size wait up to this long (seconds) for other processes "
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

    np.seterr(all="raise", under="ignore")
    t_start = time.perf_counter()
    whole = OtherLoad().__enter__()
    result = {"environment": environment(), "quick": args.quick,
              "settings": {"repeats": args.repeats, "sor_limit_seconds": args.sor_limit,
                           "wait_for_quiet_seconds": args.wait, "retries": args.retries}}
    env = result["environment"]
    print(f"pbgrid {env['pbgrid']}  python {env['python']}  numpy {env['numpy']}  "
          f"scipy {env['scipy']}  numba {env['numba']}")
    print(f"git {str(env['git_commit'])[:10]}, modified: "
          f"{', '.join(m.split()[-1] for m in env['git_modified'] or []) or 'none'}")
    print(f"cpus {env['cpu_count']} (affinity {env['cpu_affinity']})  "
          f"numba threads {env['numba_num_threads']} (max {ALL_THREADS})  {env['platform']}")

    if not args.no_jit:
        print("JIT: fresh processes (empty cache, then on-disk cache) ...", flush=True)
        wait_quiet(args.wait)
        result["jit"] = jit_times()
    # In this process: the first call loads the cache (or compiles); time it apart.
    wait_quiet(args.wait)
    with OtherLoad() as load:
        t = time.perf_counter(); eval(TINY); first = time.perf_counter() - t
        t = time.perf_counter(); eval(TINY); second = time.perf_counter() - t
    result["jit_in_process"] = {"first": first, "second": second, "jit_seconds": first - second,
                                "other_cores": load.cores}
    env["numba_threading_layer"] = threading_layer()

    pair = pbgrid.PlatePair(LENGTH, GAP, 0.0)
    spacings = QUICK_SPACINGS if args.quick else FULL_SPACINGS
    newton_max = QUICK_NEWTON_MAX_UNKNOWNS if args.quick else NEWTON_MAX_UNKNOWNS
    series = sorted(set(spacings), reverse=True)
    near = None
    if not args.quick:
        near = near_spacing(pair, NEAR_UNKNOWNS)
        series = sorted(set(series) | {near}, reverse=True)
    result["case"] = {"length": LENGTH, "gap": GAP, "angle": 0.0, "u0": U0,
                      "near_400k_spacing": near,
                      "near_400k_estimated_unknowns":
                          estimated_unknowns(pair, near) if near else None}
    print(f"\nRefinement series: L={LENGTH:g}, D={GAP:g}, angle 0, u0={U0:g}", flush=True)
    rows = []
    prev = None
    for h in series:
        pred = None
        if prev is not None:
            t = prev.get("sor", {}).get("seconds")
            pred_base = t if t else prev.get("sor_predicted")
            if pred_base:
                pred = pred_base * SOR_GROWTH ** math.log2(prev["spacing"] / h)
        waited = wait_quiet(args.wait)
        row = run_size(pair, U0, h, args, pred, newton_max)
        attempts = 1
        # A disturbed row is measured again after waiting; each method keeps its faster
        # result (other work only ever slows a run down).
        while disturbed(row["other_cores"]) and attempts <= args.retries:
            waited += wait_quiet(args.wait)
            print("    (disturbed by other processes; again)", flush=True)
            again = run_size(pair, U0, h, args, pred, newton_max)
            attempts += 1
            for m in METHODS:
                if again.get(m, {}).get("seconds", math.inf) < row.get(m, {}).get(
                        "seconds", math.inf):
                    row[m] = again[m]
            row = finish_row(row)
        row["attempts"] = attempts
        row["waited_for_quiet_seconds"] = waited
        if pred is not None:
            row["sor_predicted"] = pred
        rows.append(row)
        prev = row
    result["sizes"] = rows

    # Fits over all sizes: every spacing now gets the same kind of grid (plate ends on
    # nodes, cells within a few per cent of h), the ~400k point included.
    ok = [r for r in rows if "seconds" in r.get("fas", {})]
    n = [r["unknowns"] for r in ok]
    fits = {
        "fas_all": slope(n, [r["fas"]["seconds"] for r in ok]),
        "fas_1thread_all": slope(n, [r.get("fas_1t", {}).get("seconds", np.nan) for r in ok]),
        "fas_solve_minus_setup": slope(
            n, [r["fas"]["seconds"] - (r["setup_seconds"] or 0.0) for r in ok]),
        "setup": slope(n, [r["setup_seconds"] or np.nan for r in ok]),
    }
    big = [r for r in ok if r["unknowns"] >= 100_000]
    fits["fas_ge_1e5_unknowns"] = slope([r["unknowns"] for r in big],
                                        [r["fas"]["seconds"] for r in big])
    fits["fas_1thread_ge_1e5_unknowns"] = slope(
        [r["unknowns"] for r in big], [r.get("fas_1t", {}).get("seconds", np.nan) for r in big])
    sr = [r for r in rows if "seconds" in r.get("sor", {})]
    fits["sor"] = slope([r["unknowns"] for r in sr], [r["sor"]["seconds"] for r in sr])
    nr = [r for r in rows if "seconds" in r.get("newton", {})]
    fits["newton"] = slope([r["unknowns"] for r in nr], [r["newton"]["seconds"] for r in nr])
    result["fits_loglog_slope_time_vs_unknowns"] = fits

    # Extra cases, one size each.
    h_extra = 1 / 16 if args.quick else 1 / 32
    extras = [
        ("default spacing", pbgrid.PlatePair(LENGTH, GAP, 0.0), U0, None),
        ("angle 30", pbgrid.PlatePair(LENGTH, GAP, 30.0), U0, h_extra),
        ("u0 = 10", pbgrid.PlatePair(LENGTH, GAP, 0.0), 10.0, h_extra),
    ]
    print("\nExtra cases", flush=True)
    result["extra"] = []
    for name, pr, u0, h in extras:
        entry = {"name": name, "length": pr.length, "gap": pr.gap, "angle": pr.angle, "u0": u0}
        print(f"  {name}: ", end="", flush=True)
        entry["waited_for_quiet_seconds"] = wait_quiet(args.wait)
        load = OtherLoad().__enter__()
        try:
            entry["fas"], sol = run_pbgrid(pr, u0, h, "fas", args.repeats)
            entry["spacing"] = sol.spacing
            entry["unknowns"] = sol.unknowns
            print(f"fas {entry['fas']['seconds']:.3f}s", end="", flush=True)
            entry["fas_1t"], _ = run_pbgrid(pr, u0, h, "fas", args.repeats, threads=1)
            print(f", {entry['fas_1t']['seconds']:.3f}s (1 thread)", end="", flush=True)
            entry["newton"], u = run_newton(pr, u0, sol.spacing, entry["fas"]["residual_max"],
                                            args.repeats)
            entry["newton"]["max_diff_vs_fas"] = float(np.max(np.abs(u - sol.u)))
            entry["ratio_newton_fas"] = entry["newton"]["seconds"] / entry["fas"]["seconds"]
            entry["ratio_newton_fas_1t"] = (entry["newton"]["seconds"]
                                            / entry["fas_1t"]["seconds"])
            print(f", newton {entry['newton']['seconds']:.3f}s", flush=True)
        except Exception as exc:  # noqa: BLE001
            entry.setdefault("fas", None)
            entry["error"] = _error(exc)
            print(" FAILED", flush=True)
        load.__exit__(None, None, None)
        entry["other_cores"] = load.cores
        result["extra"].append(entry)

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
    jit = result.get("jit", {})
    jip = result["jit_in_process"]
    threads = result["environment"]["numba_max_threads"]
    print("JIT / first call (small solve, 34k nodes, threaded and serial kernels):")
    for key, label in (("cold_cache", "empty numba cache (compile)"),
                       ("warm_cache", "on-disk cache (load)")):
        r = jit.get(key)
        if r and "jit_seconds" in r:
            print(f"  fresh process, {label:28s}: import {r['import']:.2f}s, first solve "
                  f"{r['first']:.2f}s, second {r['second']:.3f}s -> JIT {r['jit_seconds']:.2f}s"
                  + (f"  (disturbed: {r['other_cores']:.2f} other CPUs busy)"
                     if disturbed(r.get("other_cores")) else ""))
        elif r:
            print(f"  fresh process, {label}: {r.get('error')}")
    print(f"  this process: first {jip['first']:.3f}s, second {jip['second']:.3f}s"
          + (f"  (disturbed: {jip['other_cores']:.2f} other CPUs busy)"
             if disturbed(jip.get("other_cores")) else ""))
    print()
    hdr = (f"{'spacing':>8} {'unknowns':>9} | {'FAS s':>7} {'us/unk':>6} {'cyc':>3} "
           f"{'setup s':>7} {'us/unk/cyc':>10} | {'FAS1 s':>7} {'x thr':>5} | "
           f"{'SOR s':>7} {'us/unk':>6} {'sweeps':>6} {'SOR/FAS':>7} | {'Newton s':>8} "
           f"{'us/unk':>6} {'steps':>5} {'s/step':>6} {'N/FAS':>6} {'N/FAS1':>6} {'other':>5}")
    print("Refinement series: PlatePair(10, 1, angle 0), u0 = 4 "
          "(times include grid setup; best of repeats)")
    print(f"  FAS on {threads} threads, FAS1 on 1 thread (x thr = FAS1/FAS); SOR on "
          f"{threads} threads; Newton+SuperLU single-threaded; other = CPUs busy with other "
          "processes meanwhile")
    print(hdr)
    print("-" * len(hdr))
    for r in result["sizes"]:
        fas, fas1 = r.get("fas", {}), r.get("fas_1t", {})
        sor, nw = r.get("sor", {}), r.get("newton", {})
        line = f"{r['spacing_label']:>8} {_f(r.get('unknowns'), 'd'):>9} | "
        if "seconds" in fas:
            line += (f"{fas['seconds']:7.3f} {fas['us_per_unknown']:6.2f} {fas['iterations']:3d} "
                     f"{_f(r.get('setup_seconds'), '7.3f'):>7} "
                     f"{_f(fas.get('us_per_unknown_per_vcycle'), '10.3f'):>10} | ")
        else:
            line += f"{'FAILED':>38} | "
        if "seconds" in fas1:
            line += f"{fas1['seconds']:7.3f} {_f(r.get('fas_thread_speedup'), '5.2f'):>5} | "
        else:
            line += f"{'FAILED':>13} | "
        if "seconds" in sor:
            line += (f"{sor['seconds']:7.3f} {sor['us_per_unknown']:6.2f} {sor['iterations']:6d} "
                     f"{_f(r.get('ratio_sor_fas'), '7.1f'):>7} | ")
        else:
            line += f"{'skipped' if 'skipped' in sor else 'FAILED':>30} | "
        if "seconds" in nw:
            line += (f"{nw['seconds']:8.3f} {nw['us_per_unknown']:6.2f} {nw['steps']:5d} "
                     f"{nw['seconds_per_step']:6.2f} {_f(r.get('ratio_newton_fas'), '6.1f'):>6} "
                     f"{_f(r.get('ratio_newton_fas_1t'), '6.1f'):>6}")
        else:
            line += f"{'skipped' if 'skipped' in nw else 'FAILED':>43}"
        print(line + f" {_f(r.get('other_cores'), '5.2f'):>5}")
    for r in result["sizes"]:
        for name in ("fas", "fas_1t", "sor", "newton"):
            d = r.get(name, {})
            if "skipped" in d:
                print(f"  {name} at {r['spacing_label']} skipped: {d['skipped']}")
            if "error" in d:
                print(f"  {name} at {r['spacing_label']} failed: {d['error']}")
        diff = r.get("fas_1t", {}).get("max_diff_vs_threaded")
        if diff:
            print(f"  note: at {r['spacing_label']} 1-thread and threaded FAS differ by "
                  f"{diff:.1e} (max |du|)")
    fits = result["fits_loglog_slope_time_vs_unknowns"]
    print("\nlog-log slope of time vs unknowns (1 = linear):")
    print("  FAS " + ", ".join(f"{k}: {_f(fits[k], '.3f')}"
                                for k in ("fas_all", "fas_ge_1e5_unknowns",
                                          "fas_solve_minus_setup")) +
          f"; FAS 1 thread all: {_f(fits['fas_1thread_all'], '.3f')}, "
          f">= 1e5: {_f(fits['fas_1thread_ge_1e5_unknowns'], '.3f')}")
    print(f"  setup {_f(fits['setup'], '.3f')}; SOR {_f(fits['sor'], '.3f')}; "
          f"Newton {_f(fits['newton'], '.3f')}")
    near = result["case"].get("near_400k_spacing")
    for r in result["sizes"]:
        if near is not None and r["spacing"] == near and r.get("ratio_newton_fas"):
            print(f"  headline: at {r['unknowns']} unknowns (spacing {r['spacing_label']}) "
                  f"Newton+SuperLU / FAS = {r['ratio_newton_fas']:.1f} with FAS on "
                  f"{threads} threads, {_f(r.get('ratio_newton_fas_1t'), '.1f')} with FAS on "
                  f"1 thread (Newton {r['newton']['seconds']:.2f}s, FAS "
                  f"{r['fas']['seconds']:.3f}s / {_f(r.get('fas_1t', {}).get('seconds'), '.3f')}s)")
    print("\nExtra cases:")
    for e in result["extra"]:
        if "error" in e:
            print(f"  {e['name']:16s} FAILED: {e['error']['error']}")
            continue
        print(f"  {e['name']:16s} spacing {e['spacing']:.5g} unknowns {e['unknowns']:8d}: "
              f"FAS {e['fas']['seconds']:.3f}s / {e['fas_1t']['seconds']:.3f}s 1 thread "
              f"({e['fas']['iterations']} cycles, {e['fas']['us_per_unknown']:.2f} us/unk), "
              f"Newton {e['newton']['seconds']:.3f}s ({e['newton']['steps']} steps) "
              f"ratio {e['ratio_newton_fas']:.1f} / {e['ratio_newton_fas_1t']:.1f} 1 thread, "
              f"max |u_N - u_FAS| {e['newton']['max_diff_vs_fas']:.1e}")
    env = result["environment"]
    print(f"\ntotal benchmark time {result['total_seconds']:.0f}s; threading layer "
          f"{env.get('numba_threading_layer')}; load average at start "
          f"{env.get('load_average_start')}, end {env.get('load_average_end')}; other "
          f"processes kept {_f(result.get('other_cores'), '.2f')} CPUs busy on average")
    rows = [dict(r, label=r["spacing_label"]) for r in result["sizes"]]
    rows += [dict(e, label=e["name"]) for e in result["extra"]]
    note = busy_note(rows, env)
    if note:
        print(note)


if __name__ == "__main__":
    sys.exit(main())

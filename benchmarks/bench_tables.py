"""Entries per second of `pbgrid table build` on one spec, three ways, in one run.

    python benchmarks/bench_tables.py [--spec SPEC.toml] [--quick] [--out PATH]

Modes, each a complete build of the same spec into a fresh file (no journal reused):
  local-1     the local pool with one worker process
  local-2     the local pool with two worker processes
  dask-2      a dask.distributed LocalCluster (loopback) with two single-threaded workers
Each row gives the wall time of the whole build (starting the workers, which import pbgrid
and load its compiled kernels from the on-disk cache, included), entries per second, the
sum of the entries' own compute times, and the overhead: wall time minus that sum spread
over the workers. Ratios are against local-1 in this run. The builds must give identical
values; the run says so. The JIT cache is warmed in this process first (its time is
reported apart). Default spec: tables/quick.toml; --quick: a 12-entry spec.

Writes a table to stdout and JSON to benchmarks/results/bench_tables.json.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import pbgrid
from pbgrid.table import open_table
from pbgrid.table.build import build_table
from pbgrid.table.spec import load_spec, parse_spec

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import (RESULTS, OtherLoad, busy_note, environment, error, fmt,  # noqa: E402
                     write_json)

SCHEMA = "pbgrid-bench-tables/1"
DEFAULT_SPEC = HERE.parent / "tables" / "quick.toml"
DEFAULT_OUT = RESULTS / "bench_tables.json"
QUICK_SPEC = """\
title = "bench_tables --quick"
surface = "potential"
[axes]
length = [4]
gap = [1, 2]
angle = [0, 45, 90]
potential = [2, 4]
[solver]
accuracy = 1e-2
"""
MODES = (("local-1", {"workers": 1}), ("local-2", {"workers": 2}),
         ("dask-2", {"workers": 2, "cluster": "local"}))
COMPARED = ("F_total", "F_osmotic", "F_maxwell", "x_center", "moment", "error_estimate",
            "unknowns", "status")


def cpu_model() -> str | None:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def warm_up(spec) -> float:
    """Compile (or load) the kernels in this process: the first entry minus a second."""
    from pbgrid.table.entry import compute_entry

    job = spec.job(0)
    start = time.perf_counter()
    compute_entry(*job)
    first = time.perf_counter() - start
    start = time.perf_counter()
    compute_entry(*job)
    return first - (time.perf_counter() - start)


def run_mode(spec, label: str, options: dict, directory: Path) -> tuple[dict, object]:
    out = directory / f"{label}.nc"
    with OtherLoad() as load:
        start = time.perf_counter()
        report = build_table(spec, out, checkpoint=None, progress=False, **options)
        wall = time.perf_counter() - start
    ds = open_table(out)
    compute = float(np.nansum(ds["seconds"].values))
    workers = options["workers"]
    row = {"label": label, **options, "entries": report.entries, "wall_s": wall,
           "entries_per_s": report.entries / wall, "compute_s": compute,
           "overhead_s": wall - compute / workers, "counts": report.counts,
           "other_cores": load.cores}
    return row, ds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", type=Path, default=DEFAULT_SPEC)
    parser.add_argument("--quick", action="store_true", help="a 12-entry spec instead")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    spec = parse_spec(QUICK_SPEC, source="--quick") if args.quick else load_spec(args.spec)
    env = environment()
    env["cpu_model"] = cpu_model()
    result = {"schema": SCHEMA, "environment": env, "spec": spec.source,
              "spec_text": spec.text, "entries": spec.size, "rows": []}
    result["jit_warm_s"] = warm_up(spec)
    tables = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, options in MODES:
            try:
                row, ds = run_mode(spec, label, options, Path(tmp))
                tables[label] = ds
            except Exception as exc:  # noqa: BLE001 - a failed mode is reported, not fatal
                row = {"label": label, **options, **error(exc)}
            result["rows"].append(row)
            print(f"  {label}: {fmt(row.get('wall_s'), '.1f')} s", file=sys.stderr)
    base = next((r for r in result["rows"] if r["label"] == "local-1" and "wall_s" in r), None)
    for row in result["rows"]:
        if base is not None and "wall_s" in row:
            row["speedup_vs_local_1"] = base["wall_s"] / row["wall_s"]
    if tables:
        first = next(iter(tables.values()))
        result["identical_values"] = all(
            np.array_equal(first[n].values, ds[n].values, equal_nan=True)
            for ds in tables.values() for n in COMPARED)
    write_json(result, args.out)

    print(f"bench_tables: {spec.size} entries of {spec.source}; pbgrid {pbgrid.__version__}, "
          f"numba {env['numba']}, {env['cpu_count']} CPUs ({env['cpu_model']}), {env['date']}")
    print(f"JIT warm-up in this process: {result['jit_warm_s']:.2f} s (first entry minus a "
          "second one)")
    print(f"{'mode':<9} {'wall s':>8} {'entries/s':>10} {'vs local-1':>11} {'compute s':>10} "
          f"{'overhead s':>11} {'other cores':>12}")
    for row in result["rows"]:
        if "error" in row:
            print(f"{row['label']:<9} failed: {row['error']}")
            continue
        print(f"{row['label']:<9} {row['wall_s']:8.1f} {row['entries_per_s']:10.3f} "
              f"{fmt(row.get('speedup_vs_local_1'), '11.2f')} {row['compute_s']:10.1f} "
              f"{row['overhead_s']:11.1f} {fmt(row['other_cores'], '12.2f')}")
    if "identical_values" in result:
        print("values identical across modes: " + ("yes" if result["identical_values"]
                                                   else "NO"))
    note = busy_note([r for r in result["rows"] if "wall_s" in r], env)
    if note:
        print(note)
    print(f"wrote {args.out}")
    return 0 if result.get("identical_values", False) else 1


if __name__ == "__main__":
    sys.exit(main())

"""The tables suite: entries per second of `pbgrid table build`, three ways, on one small spec.

Each mode is a complete build of the same spec into a fresh file (no journal reused):
the local pool with one and with two worker processes, and a dask.distributed
LocalCluster with two single-threaded workers (when distributed is importable). The wall
time includes starting the workers (which import pbgrid and load its compiled kernels
from the cache); the overhead is the wall time minus the entries' own compute time spread
over the workers. Speed-ups are against one worker in the same run, and the builds must
give identical values (recorded).
"""

from __future__ import annotations

import importlib.util
import tempfile
import time
from pathlib import Path

import numpy as np

from .harness import OtherLoad, error_record

__all__ = ["run", "SPECS"]

SPECS = {
    "tiny": """\
title = "pbgrid bench tables (tiny)"
surface = "potential"
[axes]
length = [4]
gap = [1, 2]
angle = [0]
potential = [2]
[solver]
accuracy = 1e-2
max_unknowns = 100000
""",
    "quick": """\
title = "pbgrid bench tables (quick)"
surface = "potential"
[axes]
length = [4]
gap = [1, 2]
angle = [0]
potential = [2]
[solver]
accuracy = 1e-2
""",
    "full": """\
title = "pbgrid bench tables"
surface = "potential"
[axes]
length = [4]
gap = [1, 2, 4]
angle = [0, 45, 90]
potential = [2, 4]
[solver]
accuracy = 1e-2
""",
}
MODES = (("local-1", {"workers": 1}), ("local-2", {"workers": 2}),
         ("dask-local-2", {"workers": 2, "cluster": "local"}))
COMPARED = ("F_total", "F_osmotic", "F_maxwell", "x_center", "moment", "error_estimate",
            "unknowns", "status")


def _warm_up(spec) -> float:
    """Compile (or load) the kernels in this process, so the cache is warm for workers."""
    from ..table.entry import compute_entry

    start = time.perf_counter()
    compute_entry(*spec.job(0))
    return time.perf_counter() - start


def run_mode(spec, label: str, options: dict, directory: Path):
    from ..table.build import build_table
    from ..table.schema import open_table

    out = directory / f"{label}.nc"
    with OtherLoad() as load:
        start = time.perf_counter()
        report = build_table(spec, out, checkpoint=None, progress=False, **options)
        wall = time.perf_counter() - start
    ds = open_table(out)
    compute = float(np.nansum(ds["seconds"].values))
    workers = options["workers"]
    row = {"label": label, "workers": workers, "cluster": options.get("cluster"),
           "entries": report.entries, "wall_seconds": wall,
           "entries_per_second": report.entries / wall, "compute_seconds": compute,
           "overhead_seconds": wall - compute / workers, "counts": report.counts,
           "other_cores": load.cores}
    return row, ds.load()


def run(level: str) -> dict:
    from ..table.spec import parse_spec

    spec = parse_spec(SPECS[level], source=f"pbgrid.bench.tables.SPECS[{level!r}]")
    have_dask = importlib.util.find_spec("distributed") is not None
    result = {"spec": SPECS[level], "entries": spec.size, "modes": [], "notes": []}
    result["warmup_seconds"] = _warm_up(spec)
    values = {}
    with tempfile.TemporaryDirectory(prefix="pbgrid-bench-") as tmp:
        for label, options in MODES:
            if options.get("cluster") and not have_dask:
                result["modes"].append({"label": label, **options,
                                        "skipped": "dask.distributed is not installed"})
                continue
            if level == "tiny" and label != "local-1":
                # Each mode starts its own worker processes: the tests' level runs one.
                result["modes"].append({"label": label, **options,
                                        "skipped": "not at the tiny level (worker start-up)"})
                continue
            try:
                row, ds = run_mode(spec, label, options, Path(tmp))
                values[label] = ds
            except Exception as exc:  # noqa: BLE001 - a failed mode is reported, not fatal
                row = {"label": label, **options, **error_record(exc)}
            result["modes"].append(row)
    base = next((r for r in result["modes"] if r["label"] == "local-1" and "wall_seconds" in r),
                None)
    for row in result["modes"]:
        if base is not None and "wall_seconds" in row:
            row["speedup_vs_local_1"] = base["wall_seconds"] / row["wall_seconds"]
    if values:
        first = next(iter(values.values()))
        result["identical_values"] = bool(all(
            np.array_equal(first[n].values, ds[n].values, equal_nan=True)
            for ds in values.values() for n in COMPARED))
    return result

"""``pbgrid bench``: run the suites, write one JSON per suite, a Markdown summary and plots.

    pbgrid bench [--quick] [--out DIR] [--suite NAME ...]

Writes into ``--out`` (default ``./pbgrid-bench`` in the working directory): ``SUITE.json``
for each suite run (schema: `pbgrid.bench.schema`), ``summary.md`` and, with matplotlib,
``solver_time.png``, ``lookup_throughput.png`` and ``entry_cost.png``.
"""

from __future__ import annotations

import datetime as _dt
import importlib
import json
import time
from pathlib import Path

import numpy as np

from .environment import environment, load_average
from .harness import OtherLoad, error_record
from .schema import SCHEMA_VERSION, SUITES

__all__ = ["run_bench", "add_arguments", "json_default", "DEFAULT_OUT"]

DEFAULT_OUT = "pbgrid-bench"


def add_arguments(parser) -> None:
    """The options of ``pbgrid bench`` (also used by the scripts in benchmarks/)."""
    import argparse

    parser.add_argument("--quick", action="store_true",
                        help="small sizes, a few entries (aimed at two minutes on two idle cores)")
    parser.add_argument("--out", type=Path, default=Path(DEFAULT_OUT), metavar="DIR",
                        help=f"folder for the JSON, summary.md and plots (default "
                             f"./{DEFAULT_OUT})")
    parser.add_argument("--suite", nargs="+", action="extend", choices=SUITES, metavar="NAME",
                        help=f"suites to run (default all): {', '.join(SUITES)}")
    # The tests' level: tiny grids, loose accuracies, one worker. Not for figures.
    parser.add_argument("--tiny", action="store_true", help=argparse.SUPPRESS)


def json_default(o):
    """numpy scalars and arrays as JSON numbers and lists; anything else as str."""
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def run_suite(name: str, level: str) -> dict:
    """One suite, wrapped in the schema's envelope (a failure is recorded, not raised)."""
    module = importlib.import_module(f".{name}", __package__)
    record = {"schema_version": SCHEMA_VERSION, "suite": name, "level": level,
              "quick": level != "full",
              "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
    start_load = load_average()
    start = time.perf_counter()
    with OtherLoad() as load:
        try:
            results, status = module.run(level), "ok"
        except Exception as exc:  # noqa: BLE001 - recorded in the JSON, reported by the caller
            results, status = {}, "failed"
            record.update(error_record(exc))
    record.update({"wall_seconds": time.perf_counter() - start, "environment": environment(),
                   "load": {"load_average_start": start_load,
                            "load_average_end": load_average(), "other_cores": load.cores},
                   "status": status, "results": results})
    return record


def run_bench(out=DEFAULT_OUT, suites=None, level: str = "full", log=print) -> dict:
    """Run ``suites`` (default all) at ``level`` and write their outputs into ``out``.

    Parameters
    ----------
    out : str or Path
        Output folder (created).
    suites : sequence of str, optional
        Names from `pbgrid.bench.schema.SUITES`, run in that order.
    level : {"full", "quick", "tiny"}
    log : callable
        Called with one line per suite.

    Returns
    -------
    dict
        Suite name -> its record (as written to ``SUITE.json``).
    """
    from . import report

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} is a file; give a folder")
    names = [s for s in SUITES if s in (suites or SUITES)]
    out.mkdir(parents=True, exist_ok=True)
    records = {}
    for name in names:
        log(f"{name}: running ({level}) ...")
        rec = run_suite(name, level)
        path = out / f"{name}.json"
        path.write_text(json.dumps(rec, indent=1, default=json_default) + "\n")
        records[name] = rec
        status = "" if rec["status"] == "ok" else f" FAILED: {rec['error']}"
        log(f"{name}: {rec['wall_seconds']:.1f} s -> {path}{status}")
    notes = report.plots(records, out)
    (out / "summary.md").write_text(report.summary(records, notes) + "\n")
    for note in notes:
        log(note)
    log(f"summary: {out / 'summary.md'}")
    return records


def main(args) -> int:
    """``pbgrid bench`` after argument parsing: 0, or 1 when a suite failed."""
    level = "tiny" if args.tiny else "quick" if args.quick else "full"
    records = run_bench(args.out, args.suite, level)
    return 0 if all(r["status"] == "ok" for r in records.values()) else 1

"""Shared by the benchmark scripts: the package's harness and environment record
(`pbgrid.bench`), waiting for a quiet machine, JSON output."""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

from pbgrid.bench import environment as _env
from pbgrid.bench.harness import BUSY_CORES, OtherLoad, disturbed  # noqa: F401 - re-exported
from pbgrid.bench.environment import cpu_model, load_average, threading_layer  # noqa: F401
from pbgrid.bench.harness import error_record as error  # noqa: F401
from pbgrid.bench.runner import json_default

RESULTS = Path(__file__).resolve().parent / "results"
# The `pbgrid bench` JSON of the last full run, committed: the docs are written from it.
BENCH_RESULTS = RESULTS / "bench"


def environment() -> dict:
    """`pbgrid.bench.environment.environment` plus the keys older result files used."""
    env = _env.environment()
    env.update({"processor": platform.processor(), "scipy": env["packages"]["scipy"],
                "load_average_start": env["load_average"]})
    return env


def wait_quiet(max_seconds: float, window: float = 1.0) -> float:
    """Wait until other processes leave the CPUs alone for one ``window``, at most
    ``max_seconds``; returns the seconds waited. On a shared machine this keeps a test
    run next door out of most timings (each row still records ``other_cores``)."""
    start = time.perf_counter()
    while time.perf_counter() - start < max_seconds:
        with OtherLoad() as load:
            time.sleep(window)
        if load.cores is None or load.cores < BUSY_CORES / 2:
            break
    return time.perf_counter() - start


def busy_note(rows: list[dict], env: dict) -> str | None:
    """A warning line naming the rows whose (best) timing was disturbed by other work."""
    cpus = env.get("cpu_affinity") or env.get("cpu_count") or 1
    bad = [r for r in rows if disturbed(r.get("other_cores"))]
    if bad:
        names = ", ".join(f"{r['label']} ({r['other_cores']:.2f})" for r in bad)
        return (f"WARNING: other processes kept CPUs busy (of {cpus}) during: {names}; "
                "those timings are upper bounds, threaded ones most of all")
    return None


def check_out(parser, path: Path) -> None:
    """Refuse (parser.error, one line) an output path the results could not be written
    to, before the run rather than after it."""
    existed = path.exists()
    try:
        if path.is_dir():
            raise IsADirectoryError(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a"):
            pass
    except OSError as exc:
        parser.error(f"--out {path}: cannot write a file there ({exc.strerror or exc})")
    if not existed:
        path.unlink()


def write_json(result: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, default=json_default))


def fmt(x, spec: str) -> str:
    """format(x, spec) for numbers, "-" for None and anything else."""
    return format(x, spec) if isinstance(x, (int, float)) and not isinstance(x, bool) else "-"

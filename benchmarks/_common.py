"""Shared by the benchmark scripts: environment record, machine load, JSON output."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import time
import traceback
from pathlib import Path

import numba
import numpy as np

import pbgrid

RESULTS = Path(__file__).resolve().parent / "results"
# A run counts as disturbed when other processes kept more than this many CPUs busy on
# average meanwhile. The threaded kernels suffer most: with numba's OpenMP layer a
# parallel region waits for its slowest thread, and one thread sharing a core with
# another process stretches every region (measured 2x to over 100x on 2 cores).
BUSY_CORES = 0.2
# /proc/stat and os.times() count in 10 ms ticks: shorter windows are too coarse to judge.
MIN_WINDOW = 0.3


def environment() -> dict:
    import scipy
    return {
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
        else None,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "pbgrid": pbgrid.__version__,
        "numba_num_threads": numba.get_num_threads(),
        "numba_max_threads": numba.config.NUMBA_NUM_THREADS,
        "numba_threading_layer_env": os.environ.get("NUMBA_THREADING_LAYER"),
        "omp_num_threads_env": os.environ.get("OMP_NUM_THREADS"),
        "omp_wait_policy_env": os.environ.get("OMP_WAIT_POLICY"),
        "load_average_start": load_average(),
        **git_state(),
    }


def cpu_model() -> str | None:
    """The CPU's model name (Linux /proc/cpuinfo; else what platform reports)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def git_state() -> dict:
    """Commit of the source tree and the files changed since it (the timings are of the
    working tree, edits included)."""
    import subprocess
    root = Path(__file__).resolve().parent.parent

    def git(*args):
        out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True,
                             timeout=30)
        return out.stdout.strip() if out.returncode == 0 else None
    try:
        status = git("status", "--porcelain", "--untracked-files=no")
        return {"git_commit": git("rev-parse", "HEAD"),
                "git_modified": status.splitlines() if status else []}
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "git_modified": None}


def threading_layer() -> str | None:
    """The layer numba picked, once a parallel kernel has run (else None)."""
    try:
        return numba.threading_layer()
    except ValueError:
        return None


def load_average() -> list[float] | None:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def _busy_cpu_seconds() -> float | None:
    """CPU seconds all processes have spent busy since boot (Linux /proc/stat)."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
    except OSError:
        return None
    # user nice system idle iowait irq softirq steal ...: all but idle and iowait.
    ticks = [int(v) for v in fields[1:9]]
    busy = sum(ticks) - ticks[3] - ticks[4]
    return busy / os.sysconf("SC_CLK_TCK")


def _own_cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class OtherLoad:
    """Average number of CPUs kept busy by other processes while the block ran.

    The load average cannot tell other work from this process (whose threads count in
    it); busy CPU time of the whole machine minus this process's own (children
    included) can. ``cores`` is None where /proc/stat is missing or the block took less
    than MIN_WINDOW seconds.

    >>> with OtherLoad() as load:
    ...     pass
    """

    def __enter__(self):
        self._wall = time.perf_counter()
        self._busy = _busy_cpu_seconds()
        self._own = _own_cpu_seconds()
        self.cores = None
        return self

    def __exit__(self, *exc):
        busy = _busy_cpu_seconds()
        wall = time.perf_counter() - self._wall
        if busy is not None and self._busy is not None and wall >= MIN_WINDOW:
            other = (busy - self._busy) - (_own_cpu_seconds() - self._own)
            self.cores = max(0.0, other / wall)
        return False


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


def disturbed(other_cores: float | None) -> bool:
    return other_cores is not None and other_cores > BUSY_CORES


def busy_note(rows: list[dict], env: dict) -> str | None:
    """A warning line naming the rows whose (best) timing was disturbed by other work."""
    cpus = env.get("cpu_affinity") or env.get("cpu_count") or 1
    bad = [r for r in rows if disturbed(r.get("other_cores"))]
    if bad:
        names = ", ".join(f"{r['label']} ({r['other_cores']:.2f})" for r in bad)
        return (f"WARNING: other processes kept CPUs busy (of {cpus}) during: {names}; "
                "those timings are upper bounds, threaded ones most of all")
    return None


def error(exc: BaseException) -> dict:
    return {"error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=3)}


def json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def write_json(result: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, default=json_default))


def fmt(x, spec: str) -> str:
    """format(x, spec) for numbers, "-" for None and anything else."""
    return format(x, spec) if isinstance(x, (int, float)) and not isinstance(x, bool) else "-"

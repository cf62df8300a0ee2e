"""The environment suite: what machine and software a benchmark run measured.

Recorded in every suite's JSON (``environment``) and written on its own as
``environment.json``; the docs name the machine from it.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

__all__ = ["environment", "load_average", "threading_layer", "run"]

PACKAGES = ("pbgrid", "numpy", "scipy", "numba", "xarray", "netCDF4", "dask", "distributed",
            "matplotlib", "pyamg", "tqdm")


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


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where the OS has none)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def threading_layer() -> str | None:
    """The threading layer numba picked, once a parallel kernel has run (else None)."""
    import numba
    try:
        return numba.threading_layer()
    except ValueError:
        return None


def _versions() -> dict:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _git_commit() -> dict:
    """Commit and modified files when pbgrid runs from a git checkout (else None)."""
    root = Path(__file__).resolve().parents[3]
    if not (root / ".git").exists():
        return {"git_commit": None, "git_modified": None}
    try:
        def git(*args):
            out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True,
                                 timeout=30)
            return out.stdout.strip() if out.returncode == 0 else None
        status = git("status", "--porcelain", "--untracked-files=no")
        return {"git_commit": git("rev-parse", "HEAD"),
                "git_modified": status.splitlines() if status else []}
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "git_modified": None}


def environment() -> dict:
    """CPU, cores, numba threads and layer, package versions, date and load.

    Examples
    --------
    >>> env = environment()
    >>> sorted(env["packages"]) == sorted(PACKAGES)
    True
    """
    import numba
    import pbgrid
    packages = _versions()
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "hostname": platform.node(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
        else None,
        "pbgrid": pbgrid.__version__,
        "packages": packages,
        "numba": numba.__version__,
        "numpy": packages["numpy"],
        "numba_num_threads": numba.get_num_threads(),
        "numba_max_threads": numba.config.NUMBA_NUM_THREADS,
        "numba_threading_layer": threading_layer(),
        "numba_threading_layer_env": os.environ.get("NUMBA_THREADING_LAYER"),
        "omp_num_threads_env": os.environ.get("OMP_NUM_THREADS"),
        "load_average": load_average(),
        **_git_commit(),
    }


def run(level: str) -> dict:
    """The environment suite's results (after a parallel kernel ran, so the layer is known)."""
    import pbgrid
    pbgrid.solve(pbgrid.PlatePair(4.0, 1.0), pbgrid.ConstantPotential(2.0), spacing=0.0625)
    return {"environment": environment()}

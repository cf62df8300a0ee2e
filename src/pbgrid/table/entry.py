"""One table entry: `pbgrid.compute_force` for one (PlatePair, surface, options) job.

`compute_entry` is a plain top-level function so that process pools and dask can pickle
it by reference; it never raises for a failed solve (the failure is the entry's status and
message), so one bad entry cannot stop a build. `run_chunk` runs several entries in one
task and tags the results with the worker's provenance, so a build can refuse results
computed by another pbgrid.
"""

from __future__ import annotations

import math
import threading
import time
import warnings

from ..budget import ladder_fine
from .schema import FLOAT_VARIABLES, STATUS

__all__ = ["compute_entry", "run_chunk", "provenance", "expected_cost", "failed_record"]

# numba's parallel kernels must not be entered from two threads of one process at once
# (its workqueue layer aborts), and warnings.catch_warnings is process-wide: a worker with
# several threads (a dask worker started with --nthreads > 1) runs one entry at a time.
_LOCK = threading.Lock()

# Force attribute -> table variable.
_FIELDS = {"F_total": "total", "F_osmotic": "osmotic", "F_maxwell": "maxwell",
           "x_center": "x_center", "moment": "moment", "error_estimate": "error_estimate"}


def provenance() -> tuple[str, str]:
    """(pbgrid version, numerics fingerprint) of this process."""
    import pbgrid
    from pbgrid.settings import NUMERICS

    return pbgrid.__version__, NUMERICS.fingerprint


def failed_record(message: str, seconds: float = math.nan) -> dict:
    """The record of an entry that produced no force."""
    record = {name: math.nan for name in FLOAT_VARIABLES}
    record.update(seconds=seconds, unknowns=0, status=STATUS["failed"], message=message)
    return record


def compute_entry(pair, surface, options: dict) -> dict:
    """Compute one entry.

    Parameters
    ----------
    pair : pbgrid.PlatePair
    surface : pbgrid.ConstantPotential or pbgrid.ConstantCharge
    options : dict
        Keyword arguments of `pbgrid.compute_force` (accuracy, atol, max_unknowns).

    Returns
    -------
    dict
        The table variables (F_total, F_osmotic, F_maxwell, x_center, moment,
        error_estimate, seconds, unknowns), ``status`` (a code of `schema.STATUS`) and
        ``message`` (None, the warning of an entry that missed its accuracy, or the error
        of a failed one).
    """
    import pbgrid

    with _LOCK:
        start = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                force = pbgrid.compute_force(pair, surface, **options)
        except Exception as exc:  # noqa: BLE001 - a failed entry is data, not a crash
            message = " ".join(f"{type(exc).__name__}: {exc}".split())
            return failed_record(message, time.perf_counter() - start)
        seconds = time.perf_counter() - start
    record = {name: float(getattr(force, attr)) for name, attr in _FIELDS.items()}
    record.update(seconds=seconds, unknowns=int(force.unknowns), message=None)
    if not math.isfinite(record["F_total"]):
        record.update(status=STATUS["failed"], message="non-finite force")
        return record
    notes = [" ".join(str(w.message).split()) for w in caught
             if issubclass(w.category, RuntimeWarning)]
    target = max(options.get("accuracy", 1e-3) * abs(record["F_total"]),
                 options.get("atol", 0.0))
    # compute_force warns when the grid budget stops it short of the target; the
    # estimate itself says the same, and is checked too.
    missed = notes or not record["error_estimate"] <= target
    record["status"] = STATUS["accuracy_not_met"] if missed else STATUS["ok"]
    if missed:
        record["message"] = "; ".join(notes) or (
            f"error estimate {record['error_estimate']:.3g} above the target {target:.3g}")
    return record


def run_chunk(chunk: list) -> dict:
    """Compute a chunk of entries in one task.

    Parameters
    ----------
    chunk : list of (key, (pair, surface, options))

    Returns
    -------
    dict
        ``provenance`` (see `provenance`) and ``results``, a list of (key, record).
    """
    results = [(key, compute_entry(*job)) for key, job in chunk]
    return {"provenance": provenance(), "results": results}


def expected_cost(pair, surface, options: dict) -> float:
    """A rough proxy for an entry's run time (the nodes of its finest grid), for ordering.

    compute_force starts from a spacing of min(1/4, length/16) and grades the grid down
    to an eighth of the gap and the surface screening length 1/sqrt(cosh u0) near the
    plate; the box extends about 7 Debye lengths beyond it. Tighter targets add grids.
    """
    h = min(0.25, pair.length / 16.0)
    fine = ladder_fine(pair, surface, h)
    levels = math.log2(h / fine) + 1.0
    tilt = math.radians(pair.angle) / 2.0
    width = pair.length * math.cos(tilt) + 14.0
    height = pair.length * math.sin(tilt) + pair.gap + pair.thickness + 7.0
    nodes = (width / h + 8.0 * levels) * (height / h + 8.0 * levels)
    refinements = max(0.0, math.log10(1e-3 / options.get("accuracy", 1e-3)))
    corners = 2.0 if pair.thickness > 0 else 1.0
    return nodes * corners * 4.0 ** refinements

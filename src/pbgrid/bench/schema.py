"""The JSON written by ``pbgrid bench``: one file per suite, and a checker for it.

Every file ``SUITE.json`` is one object:

``schema_version`` (int, `SCHEMA_VERSION`), ``suite`` (its name), ``level`` ("full",
``--quick``: "quick", or the tests' "tiny"), ``quick`` (bool), ``started`` (ISO date,
UTC), ``wall_seconds`` (the suite's run time), ``environment`` (see below), ``load``
(``load_average_start``, ``load_average_end``: 1/5/15-minute load averages;
``other_cores``: CPUs other processes kept busy on average during the suite), ``status``
("ok" or "failed", then ``error``) and ``results``, the suite's own record:

- a *timing* is ``best_seconds``, ``median_seconds``, ``runs``, ``seconds`` (each run),
  ``cpu_best_seconds``, ``warmup_seconds`` and ``compile_seconds`` (the untimed first
  call and its excess over the best run; null without a warm-up), ``other_cores`` and
  ``disturbed`` (other processes kept more than 0.2 CPUs busy);
- a measurement that did not run is ``{"skipped": reason}`` or ``{"error": message}``.

``solver``: ``case``, ``methods`` (names), ``sizes`` (at least four; each ``spacing``,
``unknowns``, ``methods`` mapping every method name to a timing plus
``seconds_per_unknown``, ``iterations``, ``F_total``, ``force_error_vs_finest``, or to a
skip), ``ratios`` per size (``"sor/fas"``: seconds over seconds), ``fits`` (log-log
slope of seconds against unknowns per method), ``compile_seconds``.

``force``: ``cases`` (each ``name``, ``kind`` "typical" or "hard", the plate and u0, a
timing, ``F_total``, ``error_estimate_relative``, ``unknowns``, ``accuracy_met``) and
``entries`` (``seed``, ``indices`` into the sample, ``rows`` with ``seconds``,
``cpu_seconds``, ``unknowns`` per entry, ``summary`` with ``all`` and per kind:
``seconds_mean``, ``seconds_median``, ``seconds_worst``, ...).

``tables``: ``spec`` (TOML text), ``entries``, ``modes`` (each ``label``, ``workers``,
``wall_seconds``, ``entries_per_second``, ``speedup_vs_local_1``, or a skip) and
``identical_values``.

``lookups``: ``queries``, ``methods`` (each ``label``, a timing, ``queries_per_second``),
``ratios`` and ``interpolation_error`` (``source``, ``samples``,
``F_total_relative_error`` and ``x_center_error``: ``median``, ``p90``, ``p99``, ``max``).

``environment``: ``environment``, the same record every file carries: ``date``,
``hostname``, ``cpu_model``, ``cpu_count``, ``cpu_affinity``, ``python``, ``platform``,
``pbgrid``, ``packages`` (name: version or null), ``numba``, ``numba_num_threads``,
``numba_threading_layer``, ``load_average``, ``git_commit``.
"""

from __future__ import annotations

import json
from numbers import Real
from pathlib import Path

__all__ = ["SCHEMA_VERSION", "SUITES", "check", "check_file"]

SCHEMA_VERSION = 1
SUITES = ("environment", "solver", "force", "tables", "lookups")
LEVELS = ("tiny", "quick", "full")
TIMING = ("best_seconds", "median_seconds", "runs", "seconds", "warmup_seconds",
          "compile_seconds", "other_cores")
ENVIRONMENT = ("date", "cpu_model", "cpu_count", "python", "pbgrid", "packages", "numba",
               "numba_num_threads", "numba_threading_layer", "load_average")


def _missing(record, keys, where, problems) -> bool:
    if not isinstance(record, dict):
        problems.append(f"{where}: expected an object, got {type(record).__name__}")
        return True
    lost = [k for k in keys if k not in record]
    if lost:
        problems.append(f"{where}: missing {', '.join(lost)}")
    return bool(lost)


def _not_run(record) -> bool:
    return isinstance(record, dict) and ("skipped" in record or "error" in record)


def _timing(record, where, problems, extra=()) -> None:
    if _not_run(record):
        return
    if not _missing(record, TIMING + tuple(extra), where, problems):
        if not (isinstance(record["best_seconds"], Real) and record["best_seconds"] >= 0):
            problems.append(f"{where}: best_seconds = {record['best_seconds']!r} is not a "
                            "non-negative number")


def _solver(r, problems) -> None:
    if _missing(r, ("case", "methods", "sizes", "fits", "compile_seconds"), "results",
                problems):
        return
    if len(r["sizes"]) < 4:
        problems.append(f"results.sizes: {len(r['sizes'])} grid sizes, at least 4 needed")
    for i, size in enumerate(r["sizes"]):
        where = f"results.sizes[{i}]"
        if _missing(size, ("spacing", "unknowns", "methods", "ratios"), where, problems):
            continue
        for name in r["methods"]:
            if name not in size["methods"]:
                problems.append(f"{where}.methods: no record of {name!r}")
                continue
            _timing(size["methods"][name], f"{where}.methods.{name}", problems,
                    ("seconds_per_unknown", "iterations", "F_total", "force_error_vs_finest"))


def _force(r, problems) -> None:
    if _missing(r, ("cases", "entries"), "results", problems):
        return
    if not r["cases"]:
        problems.append("results.cases: empty")
    for i, case in enumerate(r["cases"]):
        where = f"results.cases[{i}]"
        if _missing(case, ("name", "kind"), where, problems) or _not_run(case):
            continue
        if case["kind"] not in ("typical", "hard"):
            problems.append(f"{where}.kind = {case['kind']!r}: not 'typical' or 'hard'")
        _timing(case, where, problems, ("F_total", "error_estimate_relative", "unknowns",
                                        "accuracy_met"))
    e = r["entries"]
    if not _missing(e, ("seed", "indices", "rows", "summary"), "results.entries", problems):
        for i, row in enumerate(e["rows"]):
            if not _not_run(row):
                _missing(row, ("index", "seconds", "cpu_seconds", "unknowns"),
                         f"results.entries.rows[{i}]", problems)
        _missing(e["summary"].get("all", {}), ("entries", "seconds_mean", "seconds_median",
                                                "seconds_worst"),
                 "results.entries.summary.all", problems)


def _tables(r, problems) -> None:
    if _missing(r, ("spec", "entries", "modes"), "results", problems):
        return
    for i, mode in enumerate(r["modes"]):
        if not _not_run(mode):
            _missing(mode, ("label", "workers", "wall_seconds", "entries_per_second"),
                     f"results.modes[{i}]", problems)


def _lookups(r, problems) -> None:
    if _missing(r, ("queries", "methods", "ratios", "interpolation_error"), "results",
                problems):
        return
    for i, m in enumerate(r["methods"]):
        _timing(m, f"results.methods[{i}]", problems, ("label", "queries_per_second"))
    err = r["interpolation_error"]
    if not _not_run(err) and not _missing(err, ("source", "samples", "F_total_relative_error",
                                                "x_center_error"),
                                          "results.interpolation_error", problems):
        _missing(err["F_total_relative_error"], ("median", "p90", "p99", "max"),
                 "results.interpolation_error.F_total_relative_error", problems)


def _environment(r, problems) -> None:
    _missing(r.get("environment"), ENVIRONMENT, "results.environment", problems)


_CHECKS = {"solver": _solver, "force": _force, "tables": _tables, "lookups": _lookups,
           "environment": _environment}


def check(data) -> list[str]:
    """The ways a suite's JSON object departs from the schema (empty when it follows it).

    Examples
    --------
    >>> check({"schema_version": 1})[0]
    'top level: missing suite, level, quick, started, wall_seconds, environment, load, status, results'
    """
    problems: list[str] = []
    keys = ("schema_version", "suite", "level", "quick", "started", "wall_seconds",
            "environment", "load", "status", "results")
    if _missing(data, keys, "top level", problems):
        return problems
    if data["schema_version"] != SCHEMA_VERSION:
        problems.append(f"schema_version = {data['schema_version']!r}, expected "
                        f"{SCHEMA_VERSION}")
    if data["suite"] not in SUITES:
        problems.append(f"suite = {data['suite']!r} is not one of {SUITES}")
    if data["level"] not in LEVELS:
        problems.append(f"level = {data['level']!r} is not one of {LEVELS}")
    _missing(data["environment"], ENVIRONMENT, "environment", problems)
    _missing(data["load"], ("load_average_start", "load_average_end", "other_cores"), "load",
             problems)
    if data["status"] == "failed":
        if "error" not in data:
            problems.append("status 'failed' without an error")
    elif data["status"] != "ok":
        problems.append(f"status = {data['status']!r} is not 'ok' or 'failed'")
    elif data["suite"] in _CHECKS:
        _CHECKS[data["suite"]](data["results"], problems)
    return problems


def check_file(path) -> list[str]:
    """`check` of a JSON file; an unreadable file is one problem."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        return [f"{path}: {exc}"]
    return check(data)

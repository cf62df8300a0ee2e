"""The lookups suite: queries per second of three ways to interpolate one table, and how
accurate a table's interpolation is.

Throughput: a 4-axis constant-potential table on the default table's nodes
(tables/default.toml: 7 lengths, 19 gaps, 15 angles, 8 potentials) filled with a smooth
model force; the same random queries inside it for every method:

- ``numba loop``: a user's @njit loop calling `pbgrid._kernels.lookup.lookup` once per
  query on one thread (the DEM use);
- ``table.force``: `ForceTable.force` on all queries as arrays (validation,
  broadcasting and the kernel's batch loop);
- ``scipy RGI``: `scipy.interpolate.RegularGridInterpolator` on the same values and
  transformed coordinates, ``linear`` (its fastest) and ``cubic`` (fewer queries).

Both pbgrid methods run with the default rule (cubic spline on every axis), with a
linear rule (the work of RGI linear), and with rule version 1's cubic Hermite (the same
stencil without the spline's slope slots). Ratios are between methods of this run.

Accuracy: the stored off-node validation of a shipped table (``tables/*.nc`` of the
source tree or the working directory: ``default.nc``, else the first one that carries
``validation_*`` variables), or else of a small table built and validated in the run.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from .harness import OtherLoad, measure

__all__ = ["run", "model_table"]

PARAMS = ("length", "gap", "angle", "potential", "thickness")
# The default table's nodes (tables/default.toml), kept here so that the suite runs from
# an installed package.
AXES = {
    "length": [2, 3, 5.5, 10, 18, 33, 50],
    "gap": [0.1, 0.1334, 0.1778, 0.2371, 0.3162, 0.4217, 0.5623, 0.7499, 1, 1.334, 1.778,
            2.371, 3.162, 4.217, 5.623, 6.494, 7.499, 8.660, 10],
    "angle": [0, 0.25, 0.5, 1, 2, 4, 8, 15, 30, 45, 60, 90, 120, 150, 180],
    "potential": [1, 1.5, 2, 3, 4, 5, 6.5, 8],
}
# level -> (queries, repeats, scipy cubic queries, validation samples of a built table)
PLAN = {"tiny": (20_000, 2, 500, 3), "quick": (200_000, 3, 2_000, 4),
        "full": (1_000_000, 5, 20_000, 20)}
# A small table to validate when none is shipped: level -> spec text.
ERROR_SPECS = {
    "tiny": """\
title = "pbgrid bench lookups (tiny)"
surface = "potential"
[axes]
length = [4]
gap = [1, 2]
angle = [0]
potential = [1, 2]
[solver]
accuracy = 1e-2
max_unknowns = 100000
""",
    "quick": """\
title = "pbgrid bench lookups (quick)"
surface = "potential"
[axes]
length = [4]
gap = [1, 2]
angle = [0]
potential = [2, 4]
[solver]
accuracy = 1e-2
""",
    "full": """\
title = "pbgrid bench lookups"
surface = "potential"
[axes]
length = [4, 8]
gap = [0.5, 1, 2]
angle = [0, 90]
potential = [2, 4]
[solver]
accuracy = 1e-3
""",
}


def model_table(linear: bool = False, cubic: str = "spline"):
    """A `ForceTable` on the default table's nodes holding a smooth model of the force
    (``cubic``: what order 3 means, the spline or rule version 1's Hermite)."""
    import dataclasses

    from ..interpolate import ForceTable, InterpolationRule, default_rule

    axes = {k: np.asarray(v, dtype=float) for k, v in AXES.items()}
    L, D, theta, u = np.meshgrid(*axes.values(), indexing="ij")
    alpha = np.radians(theta) / 2
    F = 64 * np.tanh(u / 4) ** 2 * np.exp(-D) * L / (1 + 2 * L * np.sin(alpha))
    data = {"F_total": F, "F_maxwell": 0.05 * F * (1 + np.sin(alpha)),
            "x_center": L * (0.5 - 0.4 * np.sin(alpha))}
    rule = dataclasses.replace(default_rule(tuple(axes)), cubic=cubic)
    if linear:
        rule = InterpolationRule(rule.axes, rule.transforms, (1,) * len(rule.axes),
                                 rule.scales, rule.force_scale, rule.decay_rate)
    return ForceTable(axes, data, "potential", fixed={"thickness": 0.0}, rule=rule)


def queries(table, n, seed=0) -> np.ndarray:
    """``n`` uniform random points inside the table, one row per query (PARAMS order)."""
    rng = np.random.default_rng(seed)
    q = np.zeros((n, len(PARAMS)))
    for k, name in enumerate(PARAMS):
        if name in table.axes:
            nodes = table.axes[name]
            q[:, k] = rng.uniform(nodes[0], nodes[-1], n)
        else:
            q[:, k] = table.fixed.get(name, 0.0)
    return q


_LOOP = None


def numba_loop():
    """The compiled user loop (compiled once per process)."""
    global _LOOP
    if _LOOP is None:
        from .._kernels._config import njit
        from .._kernels.lookup import lookup

        @njit
        def loop(q, out, policy, nodes, coords, cells, axes, constants, values, pressure,
                 rows):
            bad = 0
            for i in range(q.shape[0]):
                bad += lookup(q[i], out[i], policy, nodes, coords, cells, axes, constants,
                              values, pressure, rows) != 0
            return bad
        _LOOP = loop
    return _LOOP


def _rate(label, timing, n, **extra) -> dict:
    rec = timing.record()
    rec.update({"label": label, "queries": n, "queries_per_second": n / timing.best,
                "queries_per_cpu_second": n / rec["cpu_best_seconds"]
                if rec["cpu_best_seconds"] > 0 else None, **extra})
    return rec


def time_pbgrid(table, q, repeats, rule) -> list[dict]:
    loop = numba_loop()
    policy = table.policy_codes("raise")
    out = np.empty((q.shape[0], 5))
    rows = []
    t = measure(lambda: loop(q, out, policy, *table.arrays), repeats, warmup=1)
    if t.value != 0:
        raise RuntimeError(f"the numba lookup flagged {t.value} in-range queries")
    rows.append(_rate(f"numba loop ({rule} rule)", t, q.shape[0], method="numba", rule=rule))
    columns = {name: q[:, k] for k, name in enumerate(PARAMS) if name in table.axes}
    t = measure(lambda: table.force(**columns), repeats, warmup=1)
    if not np.array_equal(t.value.total, out[:, 0]):
        raise RuntimeError("the numba loop and table.force differ")
    rows.append(_rate(f"table.force ({rule} rule)", t, q.shape[0], method="table.force",
                      rule=rule))
    return rows


def time_scipy(table, q, repeats, cubic_queries) -> list[dict]:
    from scipy.interpolate import RegularGridInterpolator

    from .._kernels import lookup as K

    arrays = table.arrays
    grid, start = [], 0
    for row in arrays.axes:
        n = int(row[K.SIZE])
        grid.append(arrays.coords[start:start + n])
        start += n
    values = table.node_quantities()
    # The pbgrid rule's transformed coordinates, computed outside the timing (in scipy's
    # favour).
    X = np.empty((q.shape[0], len(grid)))
    for d, row in enumerate(arrays.axes):
        kind, scale = int(row[K.TRANSFORM]), arrays.constants[K.SCALES + d]
        x = q[:, int(row[K.PARAM])]
        X[:, d] = {K.LINEAR: x, K.LOG: np.log(x), K.RECIPROCAL: 1 / np.maximum(x, 1e-300),
                   K.ASINH: np.arcsinh(x / scale)}[kind]
    rows = []
    for method, n, reps in (("linear", q.shape[0], repeats), ("cubic", cubic_queries, 1)):
        rgi = RegularGridInterpolator(grid, values, method=method)
        t = measure(lambda: rgi(X[:n]), reps, warmup=1)
        rows.append(_rate(f"scipy RGI {method}", t, n, method="scipy", rule=method))
    return rows


def ratios(rows) -> dict:
    rate = {r["label"]: r["queries_per_second"] for r in rows}
    base = rate.get("scipy RGI linear")
    out = {}
    for label, value in rate.items():
        if base and label != "scipy RGI linear":
            out[f"{label} / scipy RGI linear"] = value / base
    if "scipy RGI cubic" in rate and "numba loop (default rule)" in rate:
        out["numba loop (default rule) / scipy RGI cubic"] = (
            rate["numba loop (default rule)"] / rate["scipy RGI cubic"])
    return out


def shipped_table() -> Path | None:
    """The default table, else the first other ``tables/*.nc`` (source tree, then working
    directory) with validation."""
    from ..table.schema import open_table

    roots = [Path(__file__).resolve().parents[3] / "tables", Path.cwd() / "tables"]
    for root in roots:
        paths = sorted(root.glob("*.nc"), key=lambda p: (p.name != "default.nc", p.name))
        for path in paths if root.is_dir() else []:
            try:
                if "validation_F_total_error" in open_table(path):
                    return path
            except Exception:  # noqa: BLE001 - not a readable table: look further
                continue
    return None


def interpolation_error(level: str) -> dict:
    """The validation error distribution of a shipped table, or of one built now."""
    from ..table.build import build_table
    from ..table.schema import open_table
    from ..table.spec import parse_spec
    from ..table.validate import validate_table

    path = shipped_table()
    out = {}
    with tempfile.TemporaryDirectory(prefix="pbgrid-bench-") as tmp:
        if path is None:
            spec = parse_spec(ERROR_SPECS[level], source=f"pbgrid.bench.lookups ({level})")
            path = Path(tmp) / "error.nc"
            start = time.perf_counter()
            build_table(spec, path, workers=1 if level == "tiny" else 2, checkpoint=None,
                        progress=False)
            validate_table(path, samples=PLAN[level][3], seed=0, workers=1, progress=False)
            out.update({"source": "built in this run", "spec": ERROR_SPECS[level],
                        "build_and_validate_seconds": time.perf_counter() - start})
        else:
            out["source"] = str(path.name)
        ds = open_table(path).load()
    solved = np.asarray(ds["validation_F_total"].values, float)
    rel = np.asarray(ds["validation_F_total_error"].values, float)
    xerr = np.asarray(ds["validation_x_center_error"].values, float)
    floor = float(ds.attrs.get("validation_floor", ds.attrs.get("atol", 0.0)))
    ok = np.isfinite(rel) & (np.abs(solved) > floor)
    err = np.abs(rel[ok])
    out.update({"entries": int(ds["status"].size), "samples": int(rel.size),
                "above_floor": int(ok.sum()), "floor": floor,
                "F_total_relative_error": _quantiles(err),
                "x_center_error": _quantiles(np.abs(xerr[np.isfinite(xerr)])),
                "F_total_relative_errors": err.tolist()})
    return out


def _quantiles(values) -> dict:
    if values.size == 0:
        return {"median": None, "p90": None, "p99": None, "max": None}
    q = np.quantile(values, [0.5, 0.9, 0.99])
    return {"median": float(q[0]), "p90": float(q[1]), "p99": float(q[2]),
            "max": float(values.max())}


def run(level: str) -> dict:
    n, repeats, cubic, _ = PLAN[level]
    table, linear = model_table(), model_table(linear=True)
    q = queries(table, n)
    with OtherLoad() as load:
        start = time.perf_counter()
        numba_loop()(q[:10], np.empty((10, 5)), table.policy_codes("raise"), *table.arrays)
        compile_seconds = time.perf_counter() - start
    rows = time_pbgrid(table, q, repeats, "default")
    rows += time_pbgrid(linear, q, repeats, "linear")
    # Rule version 1: the same stencil over a 16 times smaller array (no slope slots).
    rows += time_pbgrid(model_table(cubic="hermite"), q, repeats, "Hermite")
    rows += time_scipy(table, q, repeats, cubic)
    shape = {k: len(v) for k, v in AXES.items()}
    return {"table": {"source": "model force on the default table's nodes", "shape": shape,
                      "orders": list(table.rule.orders)},
            "queries": n, "repeats": repeats,
            "compile_seconds": compile_seconds, "compile_other_cores": load.cores,
            "methods": rows, "ratios": ratios(rows),
            "interpolation_error": interpolation_error(level)}

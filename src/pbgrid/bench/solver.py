"""The solver suite: FAS, SOR, Newton + sparse direct and Newton + AMG on one refinement series.

One plate pair (L 10, D 1, parallel, u0 4; smaller for the tests' tiny level) on four or
more nominal spacings. Every method solves the same discrete equations of each grid
(`pbgrid.baseline` solves exactly the finest `Level` that FAS uses), so their times are
comparable and their potentials agree to the solvers' tolerances:

- ``fas``: `pbgrid.solve(method="fas")`, default tolerance, all numba threads;
- ``fas_1thread``: the same on one thread (the like-for-like comparison with the
  single-threaded baselines);
- ``sor``: `pbgrid.solve(method="sor")`, same stopping rule;
- ``newton_direct``: `pbgrid.baseline.newton_direct` (Newton + SuperLU), stopped at the
  max-norm residual FAS reached;
- ``newton_amg``: `pbgrid.baseline.newton_amg` (Newton + pyamg), same stop, only when
  pyamg is importable.

Per size and method: best and median seconds, seconds per unknown, iterations (V-cycles
after full multigrid, SOR sweeps, Newton steps) and the relative difference of the
mid-plane force from that of the finest FAS solution (the discretisation error as the
grid is refined). Methods too slow for a size are skipped, with the reason recorded.
"""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np

from .harness import error_record, measure

__all__ = ["run", "METHODS"]

METHODS = ("fas", "fas_1thread", "sor", "newton_direct", "newton_amg")
ITERATIONS = {"fas": "V-cycles", "fas_1thread": "V-cycles", "sor": "sweeps",
              "newton_direct": "Newton steps", "newton_amg": "Newton steps"}
# level -> (length, gap, u0, spacings, repeats, repeat budget in seconds)
SERIES = {
    "tiny": (2.0, 1.0, 2.0, (1 / 2, 1 / 4, 1 / 8, 1 / 16), 1, 0.0),
    "quick": (10.0, 1.0, 4.0, (1 / 4, 1 / 8, 1 / 16, 1 / 32), 2, 2.0),
    "full": (10.0, 1.0, 4.0, (1 / 8, 1 / 16, 1 / 32, 1 / 64, 1 / 128), 3, 10.0),
}
# Largest finest-grid unknowns each slow method is run at, per level: their cost grows
# faster than the unknowns (SOR's sweeps and the direct solver's fill-in).
LIMITS = {
    "tiny": {"sor": 20_000, "newton_direct": 20_000, "newton_amg": 20_000},
    "quick": {"sor": 25_000, "newton_direct": 25_000, "newton_amg": 6_000},
    "full": {"sor": 400_000, "newton_direct": 400_000, "newton_amg": 100_000},
}


def estimated_unknowns(pair, h) -> int:
    """Interior nodes of the finest grid (plate nodes ignored), from the coordinates."""
    from ..grid import make_coordinates

    c = make_coordinates(pair, h)
    return (c.x.size - 2) * (c.y.size - 1)


def _solve(pair, u0, h, method, threads):
    import numba
    import pbgrid

    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        return pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=h, method=method)
    finally:
        numba.set_num_threads(before)


def _newton(pair, u0, h, name, atol):
    from .. import baseline
    from ..grid import build_level, make_coordinates

    c = make_coordinates(pair, h)
    level = build_level(pair, c.x, c.y, c.h, u0)
    return getattr(baseline, name)(level, rtol=1e-10, atol=atol)


def _record(timing, unknowns, iterations, force_total):
    rec = timing.record()
    rec.update({"seconds_per_unknown": timing.best / unknowns, "iterations": iterations,
                "F_total": force_total})
    return rec


def run(level: str) -> dict:
    """Measure the refinement series of ``level`` ("tiny", "quick" or "full")."""
    import numba
    import pbgrid

    length, gap, u0, spacings, repeats, budget = SERIES[level]
    limits = LIMITS[level]
    pair = pbgrid.PlatePair(length, gap)
    threads = numba.config.NUMBA_NUM_THREADS
    have_amg = importlib.util.find_spec("pyamg") is not None
    notes = [] if have_amg else ["newton_amg not run: pyamg is not installed"]
    rows, compile_seconds = [], {}
    for k, h in enumerate(sorted(spacings, reverse=True)):
        warm = 1 if k == 0 else 0            # the first size pays the compilation
        row = {"spacing": h, "estimated_unknowns": estimated_unknowns(pair, h), "methods": {}}
        methods = row["methods"]
        fas_sol = None
        for name, n_threads in (("fas", threads), ("fas_1thread", 1), ("sor", threads)):
            if name in limits and row["estimated_unknowns"] > limits[name]:
                methods[name] = {"skipped": f"{row['estimated_unknowns']} unknowns > "
                                            f"{limits[name]} (limit of the {level} run)"}
                continue
            method = "sor" if name == "sor" else "fas"
            try:
                t = measure(lambda: _solve(pair, u0, h, method, n_threads), repeats,
                            warmup=warm, budget=budget)
            except Exception as exc:  # noqa: BLE001 - a failed method is reported, not fatal
                methods[name] = error_record(exc)
                continue
            sol = t.value
            methods[name] = _record(t, sol.unknowns, sol.iterations,
                                    pbgrid.midplane_force(sol).total)
            methods[name]["threads"] = n_threads
            if name == "fas":
                fas_sol = sol
                row["unknowns"] = sol.unknowns
                row["residual_max"] = _max_residual(sol)
            elif fas_sol is not None:
                methods[name]["max_diff_vs_fas"] = float(np.max(np.abs(sol.u - fas_sol.u)))
            if warm:
                compile_seconds[name] = t.compile_seconds
        for name in ("newton_direct", "newton_amg"):
            if name == "newton_amg" and not have_amg:
                methods[name] = {"skipped": "pyamg is not installed"}
                continue
            if fas_sol is None:
                methods[name] = {"skipped": "no FAS solution to compare with"}
                continue
            if row["unknowns"] > limits[name]:
                methods[name] = {"skipped": f"{row['unknowns']} unknowns > {limits[name]} "
                                            f"(limit of the {level} run)"}
                continue
            try:
                t = measure(lambda: _newton(pair, u0, h, name, row["residual_max"]),
                            repeats, warmup=warm, budget=budget)
            except Exception as exc:  # noqa: BLE001
                methods[name] = error_record(exc)
                continue
            u, steps, _ = t.value
            # The Newton potential on the FAS solution's grid gives its mid-plane force.
            as_solution = dataclasses.replace(fas_sol, u=u)
            methods[name] = _record(t, fas_sol.unknowns, steps,
                                    pbgrid.midplane_force(as_solution).total)
            methods[name].update({"threads": 1,
                                  "max_diff_vs_fas": float(np.max(np.abs(u - fas_sol.u)))})
            if warm:
                compile_seconds[name] = t.compile_seconds
        rows.append(row)
    _force_errors(rows)
    for row in rows:
        row["ratios"] = _ratios(row["methods"])
    return {"case": {"length": length, "gap": gap, "angle": 0.0, "u0": u0,
                     "surface": "potential"},
            "methods": list(METHODS), "iterations": ITERATIONS, "threads": threads,
            "repeats": repeats, "limits": limits, "sizes": rows,
            "compile_seconds": compile_seconds, "fits": _fits(rows), "notes": notes}


def _max_residual(sol) -> float:
    from ..operator import max_residual

    return float(max_residual(sol.grid, sol.u))


def _force_errors(rows) -> None:
    """Relative difference of each method's force from the finest FAS force."""
    finest = next((r["methods"]["fas"]["F_total"] for r in reversed(rows)
                   if "F_total" in r["methods"].get("fas", {})), None)
    for row in rows:
        for rec in row["methods"].values():
            if "F_total" in rec and finest:
                rec["force_error_vs_finest"] = abs(rec["F_total"] - finest) / abs(finest)


def _ratios(methods) -> dict:
    """Seconds of each method over FAS's (all threads and one), from the same run."""
    out = {}
    for base in ("fas", "fas_1thread"):
        b = methods.get(base, {}).get("best_seconds")
        for name, rec in methods.items():
            if name != base and b and "best_seconds" in rec:
                out[f"{name}/{base}"] = rec["best_seconds"] / b
    return out


def _fits(rows) -> dict:
    """log-log slope of best seconds against unknowns per method (1 = linear cost)."""
    out = {}
    for name in METHODS:
        pts = [(r["unknowns"], r["methods"][name]["best_seconds"]) for r in rows
               if "unknowns" in r and "best_seconds" in r["methods"].get(name, {})]
        if len(pts) >= 2:
            n, t = np.log(np.array(pts, float)).T
            out[name] = float(np.polyfit(n, t, 1)[0])
        else:
            out[name] = None
    return out


def spacing_label(h: float) -> str:
    """1/16 for 0.0625."""
    n = 1.0 / h
    return f"1/{round(n)}" if abs(n - round(n)) < 1e-9 else f"{h:.4g}"

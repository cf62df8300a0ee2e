"""`pbgrid bench`: a short timing of the solvers that runs from an installed package.

Times `pbgrid.solve` with full multigrid (FAS) and with SOR, and Newton with a sparse
direct solver (`pbgrid.baseline.newton_direct`, stopped at the residual FAS reached), on
the parallel pair L 10, D 1, u0 4 at a few spacings, in this process, and writes a JSON
record into a directory. The source tree's ``benchmarks/bench_solver.py`` is the full
benchmark behind the documented figures (JIT times, threads, larger grids).
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

__all__ = ["run_bench", "QUICK_SPACINGS", "FULL_SPACINGS", "OUTPUT"]

QUICK_SPACINGS = (1 / 8, 1 / 16)
FULL_SPACINGS = (1 / 8, 1 / 16, 1 / 32)
# SOR and Newton grow faster than FAS; beyond these spacings they would dominate the run.
SOR_FINEST = 1 / 16
NEWTON_FINEST = 1 / 16
OUTPUT = "bench_solver.json"


def _best(function, repeats: int) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def run_bench(out_dir: str | Path = ".", quick: bool = False, repeats: int = 3,
              echo=print) -> Path:
    """Time the solvers, print a table with ``echo`` and write `OUTPUT` into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Existing directory for the JSON record (default the current directory).
    quick : bool
        Spacings `QUICK_SPACINGS` instead of `FULL_SPACINGS`.
    repeats : int
        FAS takes the best of this many runs (SOR and Newton one run each).

    Returns
    -------
    Path
        The JSON file written.
    """
    import numba

    from . import ConstantPotential, PlatePair, solve
    from .baseline import newton_direct
    from .grid import build_levels, make_coordinates
    from .operator import max_residual

    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ValueError(f"out_dir = {str(out_dir)!r} is not an existing directory")
    pair, surface = PlatePair(10.0, 1.0), ConstantPotential(4.0)
    # Compile (or load the cached kernels) before anything is timed.
    solve(pair, surface, spacing=0.25)
    rows = []
    echo(f"{'spacing':>8} {'unknowns':>9} {'fas s':>8} {'sor s':>8} {'newton s':>9} "
         f"{'sor/fas':>8} {'newton/fas':>10}")
    for h in QUICK_SPACINGS if quick else FULL_SPACINGS:
        fas_s, fas = _best(lambda: solve(pair, surface, spacing=h), repeats)
        row = {"spacing": h, "unknowns": fas.unknowns, "fas_seconds": fas_s,
               "sor_seconds": None, "newton_seconds": None}
        if h >= SOR_FINEST:
            row["sor_seconds"] = _best(lambda: solve(pair, surface, spacing=h, method="sor"),
                                       1)[0]
        if h >= NEWTON_FINEST:
            def newton():
                level = build_levels(pair, surface.u0, make_coordinates(pair, h))[0]
                return newton_direct(level, atol=max_residual(fas.levels[0], fas.u))
            row["newton_seconds"] = _best(newton, 1)[0]
        rows.append(row)

        def ratio(key):
            return f"{row[key] / fas_s:.3g}" if row[key] else "-"

        def secs(key):
            return f"{row[key]:.3g}" if row[key] else "-"

        echo(f"{h:>8.4g} {fas.unknowns:>9d} {fas_s:>8.3g} {secs('sor_seconds'):>8} "
             f"{secs('newton_seconds'):>9} {ratio('sor_seconds'):>8} "
             f"{ratio('newton_seconds'):>10}")
    path = out_dir / OUTPUT
    record = {"case": {"length": 10.0, "gap": 1.0, "angle": 0.0, "u0": 4.0},
              "quick": quick, "threads": numba.get_num_threads(),
              "python": platform.python_version(), "machine": platform.machine(),
              "rows": rows}
    path.write_text(json.dumps(record, indent=1) + "\n")
    echo(f"wrote {path}")
    return path

"""FAS vs Newton + SuperLU at ~400,000 unknowns, on the default graded grid and on a
uniform grid.

The default grid grades cells to 4h in the far field, which makes its levels anisotropic
and calls for line relaxation (about 40 % more work per unknown than the point smoother
of a uniform grid, for fewer unknowns at the same accuracy). The comparison is made per
unknown, so both are measured here in one run, on identical discretisations for
FAS and Newton. Usage: python benchmarks/bench_uniform.py [--repeats N] [--out PATH]

Writes a table to stdout and JSON to benchmarks/results/bench_uniform.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numba
import numpy as np

import pbgrid
from pbgrid.baseline import newton_direct
from pbgrid.bench.harness import measure
from pbgrid.grid import build_levels, make_coordinates

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

PAIR = pbgrid.PlatePair(10.0, 1.0)
SURFACE = pbgrid.ConstantPotential(4.0)


def best_of(fn, repeats):
    """Best and median seconds of ``repeats`` runs after no warm-up, and the last result."""
    t = measure(fn, repeats, warmup=0)
    return t.best, t.median, t.value


def measure_grid(label, coords, repeats):
    fas = {}
    for threads in (numba.config.NUMBA_NUM_THREADS, 1):
        numba.set_num_threads(threads)
        pbgrid.solve(PAIR, SURFACE, spacing=coords)          # warm up
        fas[threads] = best_of(lambda: pbgrid.solve(PAIR, SURFACE, spacing=coords), repeats)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    sol = fas[numba.config.NUMBA_NUM_THREADS][2]
    level = build_levels(PAIR, SURFACE.u0, coords)[0]
    newton = best_of(lambda: newton_direct(level, rtol=1e-6), 2)
    u = newton[2][0]
    n = sol.unknowns
    print(f"{label}: {n} unknowns, {sol.iterations} V-cycles, anisotropy "
          f"{sol.grid.anisotropy:.1f}, max |u_Newton - u_FAS| {np.abs(u - sol.u).max():.1e}")
    for threads, (best, median, _) in fas.items():
        print(f"  FAS {threads} thread(s): best {best:.3f} s, median {median:.3f} s, "
              f"{best / n * 1e6:.2f} us/unknown; Newton/FAS best {newton[0] / best:.1f}, "
              f"median {newton[1] / median:.1f}")
    print(f"  Newton + SuperLU: best {newton[0]:.2f} s ({newton[0] / n * 1e6:.1f} us/unknown)")
    return {"grid": label, "unknowns": n, "vcycles": sol.iterations,
            "anisotropy": sol.grid.anisotropy,
            "max_diff_newton_fas": float(np.abs(u - sol.u).max()),
            "fas": [{"threads": threads, "best": best, "median": median,
                     "us_per_unknown": best / n * 1e6,
                     "ratio_newton_fas_best": newton[0] / best,
                     "ratio_newton_fas_median": newton[1] / median}
                    for threads, (best, median, _) in fas.items()],
            "newton_best": newton[0], "newton_median": newton[1]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--out", type=Path, default=C.RESULTS / "bench_uniform.json")
    args = p.parse_args(argv)
    env = C.environment()
    print(f"pbgrid {pbgrid.__version__}, numba {numba.__version__}, threading layer "
          f"{numba.config.THREADING_LAYER}, threads {numba.config.NUMBA_NUM_THREADS}")
    rows = [measure_grid("default graded grid, spacing 1/68.05",
                    make_coordinates(PAIR, 1 / 68.05), args.repeats),
            measure_grid("uniform grid, spacing 1/45", make_coordinates(PAIR, 1 / 45, fine=1 / 45,
                                                                  far_factor=1.0), args.repeats)]
    env["numba_threading_layer"] = C.threading_layer()
    env["load_average_end"] = C.load_average()
    C.write_json({"environment": env, "case": {"length": PAIR.length, "gap": PAIR.gap,
                                               "angle": PAIR.angle, "u0": SURFACE.u0},
                  "repeats": args.repeats, "rows": rows}, args.out)
    print(f"JSON written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

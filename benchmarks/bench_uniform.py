"""FAS vs Newton + SuperLU at ~400,000 unknowns, on the default graded grid and on a
uniform grid.

The default grid grades cells to 4h in the far field, which makes its levels anisotropic
and calls for line relaxation (about 40 % more work per unknown than the point smoother
of a uniform grid, for fewer unknowns at the same accuracy). The goal is a ratio per
unknown, so both are measured here in one run, on identical discretisations for
FAS and Newton. Usage: python benchmarks/bench_uniform.py [--repeats N]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

import pbgrid
from pbgrid.baseline import newton_direct
from pbgrid.grid import build_levels, make_coordinates

PAIR = pbgrid.PlatePair(10.0, 1.0)
SURFACE = pbgrid.ConstantPotential(4.0)


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times)), out


def measure(label, coords, repeats):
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


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args(argv)
    print(f"pbgrid {pbgrid.__version__}, numba {numba.__version__}, threading layer "
          f"{numba.config.THREADING_LAYER}, threads {numba.config.NUMBA_NUM_THREADS}")
    measure("default graded grid, spacing 1/68.05",
            make_coordinates(PAIR, 1 / 68.05), args.repeats)
    measure("uniform grid, spacing 1/45", make_coordinates(PAIR, 1 / 45, fine=1 / 45,
                                                          far_factor=1.0), args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

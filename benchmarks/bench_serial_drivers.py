"""Threaded kernels against their serial twins on one numba thread, interleaved.

    python benchmarks/bench_serial_drivers.py [--repeats R] [--out PATH]

On the finest grid of the first command's ladder (L 10, D 1, 30 degrees, u0 4; 176,001
nodes), with numba set to one thread, each threaded driver of the solver and its serial
twin run in turn, R times each (default 40), on the same arrays. Prints the best
milliseconds of each and their ratio, and writes them to JSON (default
benchmarks/results/bench_serial_drivers.json). The solver runs the serial twins whenever
numba has one thread (`pbgrid._kernels._config.threaded`); this is the measurement
behind that rule. Both give the same bits (tests/test_kernels.py).
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, OtherLoad, check_out, environment, fmt, write_json  # noqa: E402

OUT = RESULTS / "bench_serial_drivers.json"


def pairs():
    """(name, threaded call, serial call) on the probe's finest level and the next one."""
    import pbgrid
    import pbgrid.refine as R
    import pbgrid.solver as S
    from pbgrid._kernels import stencil as K
    from pbgrid._kernels import transfer as T
    from pbgrid.settings import NUMERICS

    pair, surface = pbgrid.PlatePair(10.0, 1.0, 30.0), pbgrid.ConstantPotential(4.0)
    coords = R._plan(pair, surface, R.default_start_spacing(pair), NUMERICS.max_unknowns,
                     NUMERICS.margin, R.crop_height(pair, R.crop_distance(1e-3)))
    for _ in range(3):
        coords = coords.refined()
    fine, coarse = S._levels(pair, surface, coords, NUMERICS.margin, count=2)
    stencil = (fine.cE, fine.cW, fine.cN, fine.cS, fine.cC, fine.b, fine.active)
    transfer = (fine.cE, fine.cW, fine.cN, fine.cS, fine.active, fine.wx, fine.wy)
    rng = np.random.default_rng(0)
    u0 = np.where(fine.active != 0, rng.uniform(0.0, 4.0, fine.shape), fine.fixed)
    u, f, r = u0.copy(), np.zeros(fine.shape), np.empty(fine.shape)
    cp, dp = np.empty(fine.shape), np.empty(fine.shape)
    rc = rng.normal(size=coarse.shape)
    volumes = (fine.vx, fine.vy, coarse.vx, coarse.vy)

    def lines(kernel, *extra):
        def run():
            np.copyto(u, u0)
            kernel(u, f, *stencil, 1, NUMERICS.max_step, cp, dp, *extra)
        return run

    return fine.shape, [
        ("line smoother (one alternation)", lines(K.smooth_lines, 1),
         lines(K.smooth_lines_serial)),
        ("residual", lambda: K.residual(u0, f, *stencil, r),
         lambda: K.residual_serial(u0, f, *stencil, r)),
        ("operator", lambda: K.apply_operator(u0, *stencil, r),
         lambda: K.apply_operator_serial(u0, *stencil, r)),
        ("restriction", lambda: T.restrict(r, *transfer, *volumes, rc),
         lambda: T.restrict_serial(r, *transfer, *volumes, rc)),
        ("prolongation", lambda: T.prolong_add(rc, *transfer, r),
         lambda: T.prolong_add_serial(rc, *transfer, r)),
    ]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=40, help="runs of each (default 40)")
    p.add_argument("--out", type=Path, default=OUT, help="JSON output path")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error(f"--repeats {args.repeats}: give at least 1")
    check_out(p, args.out)
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        shape, calls = pairs()
        for _, threaded, serial in calls:      # compile or load both first
            threaded()
            serial()
        rows = []
        with OtherLoad() as load:
            for name, threaded, serial in calls:
                best = {"threaded": np.inf, "serial": np.inf}
                for _ in range(args.repeats):
                    for kind, run in (("threaded", threaded), ("serial", serial)):
                        start = time.perf_counter()
                        run()
                        best[kind] = min(best[kind], time.perf_counter() - start)
                rows.append({"kernel": name, "threaded_ms": 1e3 * best["threaded"],
                             "serial_ms": 1e3 * best["serial"],
                             "threaded_over_serial": best["threaded"] / best["serial"]})
        env = environment()
    finally:
        numba.set_num_threads(threads)
    print(f"one numba thread, grid {shape[0]} x {shape[1]}, best of {args.repeats}, "
          f"interleaved; other processes kept {fmt(load.cores, '.2f')} CPUs busy")
    for row in rows:
        print(f"  {row['kernel']:32s} threaded {row['threaded_ms']:7.3f} ms  serial "
              f"{row['serial_ms']:7.3f} ms  ratio {row['threaded_over_serial']:.2f}")
    write_json({"environment": env, "numba_threads": 1, "grid": list(shape),
                "repeats": args.repeats, "other_cores": load.cores, "rows": rows}, args.out)
    print(f"JSON written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

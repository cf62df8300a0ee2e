"""Where the time of one `compute_force` goes: its kernels and stages timed in place.

    python benchmarks/bench_force_parts.py [--repeats R] [--only LABEL,...] [--out PATH]

One numba thread, the default accuracy. For each case the numba kernels of the solver
(`pbgrid._kernels.stencil`, `.transfer`, `.accel`) and four Python stages are wrapped in
timers while `compute_force` runs R times after a warm-up:

    levels        building a ladder grid's levels (`pbgrid.solver._levels`)
    solution      the `Solution` of each grid (bounds check, potential array)
    plan          the ladder's first grid (`pbgrid.refine._plan`)
    midplane      the mid-plane force of each grid
    other         the rest: the V-cycle's Python, workspaces, transfers' setup

A call made inside another timed call counts for the outer one only, so the parts add up
to the total. Prints milliseconds per force (mean over R), the share of the total and the
calls per force, and writes them to JSON (default benchmarks/results/bench_force_parts.json).
The wrappers cost about a microsecond a call, well under 1 % of the total.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, OtherLoad, check_out, environment, fmt, write_json  # noqa: E402

OUT = RESULTS / "bench_force_parts.json"

# (label, length, gap, angle, thickness, surface kind, value)
CASES = (
    ("first command: L 10, D 1, 30 deg, u0 4", 10.0, 1.0, 30.0, 0.0, "potential", 4.0),
    ("L 10, D 1, 30 deg, s 4 (thin)", 10.0, 1.0, 30.0, 0.0, "charge", 4.0),
    ("L 5.54, D 3.4, 46.4 deg, s 1.33, thickness 0.281", 5.54, 3.4, 46.4, 0.281, "charge",
     1.33),
)


class Timers:
    """Seconds and calls per part; a call inside another timed call counts for the
    outer one only."""

    def __init__(self):
        self.seconds, self.calls, self.depth = Counter(), Counter(), 0
        self.wrapped = []           # (module, name, the original), to put back

    def wrap(self, module, name: str, part: str) -> None:
        inner = getattr(module, name)
        self.wrapped.append((module, name, inner))

        def timed(*args, **kwargs):
            if self.depth:
                return inner(*args, **kwargs)
            self.depth += 1
            start = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.seconds[part] += time.perf_counter() - start
                self.calls[part] += 1
                self.depth -= 1

        setattr(module, name, timed)

    def clear(self) -> None:
        self.seconds.clear()
        self.calls.clear()

    def remove(self) -> None:
        """Put the original functions back (main may run inside another program)."""
        for module, name, inner in reversed(self.wrapped):
            setattr(module, name, inner)
        self.wrapped.clear()


def install(timers: Timers) -> None:
    """Wrap the solver's kernels and stages (module attributes, looked up per call)."""
    import pbgrid.refine as refine
    import pbgrid.solver as solver
    from pbgrid._kernels import accel, stencil, transfer

    for module in (stencil, transfer, accel):
        for name in dir(module):
            if hasattr(getattr(module, name), "py_func") and not name.startswith("_"):
                timers.wrap(module, name, f"{module.__name__.rsplit('.', 1)[-1]}.{name}")
    timers.wrap(solver, "_levels", "levels")
    timers.wrap(solver, "_solution", "solution")
    timers.wrap(refine, "_plan", "plan")
    timers.wrap(refine, "midplane_force", "midplane")


def measure(case, timers: Timers, repeats: int) -> dict:
    import pbgrid

    label, length, gap, angle, thickness, kind, value = case
    pair = pbgrid.PlatePair(length, gap, angle, thickness=thickness)
    surface = (pbgrid.ConstantPotential(value) if kind == "potential"
               else pbgrid.ConstantCharge(value))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(2):
            force = pbgrid.compute_force(pair, surface)
        timers.clear()
        totals = []
        with OtherLoad() as load:
            for _ in range(repeats):
                start = time.perf_counter()
                force = pbgrid.compute_force(pair, surface)
                totals.append(time.perf_counter() - start)
    mean = statistics.fmean(totals)
    parts = {name: {"ms": 1e3 * s / repeats, "share": s / repeats / mean,
                    "calls": timers.calls[name] / repeats}
             for name, s in timers.seconds.most_common()}
    rest = mean - sum(timers.seconds.values()) / repeats
    parts["other"] = {"ms": 1e3 * rest, "share": rest / mean, "calls": None}
    return {"label": label, "kind": kind, "total_ms_mean": 1e3 * mean,
            "total_ms_best": 1e3 * min(totals), "repeats": repeats,
            "unknowns": force.unknowns, "F_total": force.total,
            "other_cores": load.cores, "parts": parts}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5, help="forces timed per case (default 5)")
    p.add_argument("--only", default=None,
                   help="comma-separated case numbers (0 = the first command)")
    p.add_argument("--out", type=Path, default=OUT, help="JSON output path")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error(f"--repeats {args.repeats}: give at least 1")
    cases = list(CASES)
    if args.only is not None:
        try:
            picked = [int(k) for k in args.only.split(",")]
        except ValueError:
            p.error(f"--only {args.only!r}: give case numbers 0-{len(CASES) - 1}, e.g. 0,2")
        if any(not 0 <= k < len(CASES) for k in picked):
            p.error(f"--only {args.only!r}: case numbers run from 0 to {len(CASES) - 1}")
        cases = [CASES[k] for k in picked]
    check_out(p, args.out)
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    timers, rows = Timers(), []
    try:
        install(timers)
        for case in cases:
            rows.append(measure(case, timers, args.repeats))
        env = environment()
    finally:
        timers.remove()
        numba.set_num_threads(threads)
    for row in rows:
        print(f"\n{row['label']}: {row['total_ms_mean']:.1f} ms mean, "
              f"{row['total_ms_best']:.1f} ms best of {row['repeats']}, finest grid "
              f"{row['unknowns']:,} unknowns; other processes kept "
              f"{fmt(row['other_cores'], '.2f')} CPUs busy")
        for name, part in row["parts"].items():
            calls = "" if part["calls"] is None else f"{part['calls']:8.1f} calls"
            print(f"  {name:28s} {part['ms']:8.2f} ms {100 * part['share']:5.1f} %  {calls}")
    write_json({"environment": env, "numba_threads": 1, "cases": rows}, args.out)
    print(f"\nJSON written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The lookup kernel of this tree against the kernel of an earlier commit, in one process.

    python benchmarks/bench_lookup_ab.py --before REV [--queries N] [--repeats R]
                                         [--out PATH] [--append]

Lookup speed-ups of a few per cent drown in the drift of a shared machine between two
runs, so both kernels run here side by side: the earlier commit's
`src/pbgrid/_kernels/lookup.py` is taken from git into a temporary module (the tables'
arrays of this tree are passed to both, so the change compared must not change their
layout in a way the old kernel would misread) and each runs a user's @njit loop over the
same random queries, R times, in alternating order (before-after, then after-before) so
that neither always runs first. One thread. Tables: the lookups suite's model on the
default table's nodes and tables/default.nc. Prints the best-of-R and median rates,
their ratios and whether the outputs and status codes agree bit for bit, and writes
them to JSON (default benchmarks/results/bench_lookup_ab.json) as a list of runs:
replacing the file, or adding this run to it with --append.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import inspect  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, check_out, environment, write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
KERNEL = "src/pbgrid/_kernels/lookup.py"
OUT = RESULTS / "bench_lookup_ab.json"


def old_kernel(rev: str, folder: Path):
    """The module `lookup.py` as it was at ``rev``, importable beside this tree's."""
    try:
        text = subprocess.run(["git", "show", f"{rev}:{KERNEL}"], cwd=ROOT, check=True,
                              capture_output=True, text=True).stdout
    except subprocess.CalledProcessError as exc:
        raise SystemExit(f"bench_lookup_ab: --before {rev}: git show failed: "
                         f"{exc.stderr.strip()}") from None
    # Its one relative import, made absolute: this tree's compile flags (`_config`).
    text = text.replace("from ._config import", "from pbgrid._kernels._config import")
    path = folder / "lookup_before.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("lookup_before", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if "rows" not in inspect.signature(module.lookup.py_func).parameters:
        raise SystemExit(f"bench_lookup_ab: --before {rev}: its lookup takes other arrays "
                         "than this tree's; compare commits whose kernels share them")
    return module


def user_loop(kernel):
    """A user's loop over the queries, compiled against one kernel's `lookup`."""
    from pbgrid._kernels._config import njit

    lookup = kernel.lookup

    @njit
    def loop(q, out, status, policy, nodes, coords, cells, axes, constants, values, pressure,
             rows):
        for i in range(q.shape[0]):
            status[i] = lookup(q[i], out[i], policy, nodes, coords, cells, axes, constants,
                               values, pressure, rows)
    return loop


def compare(name, table, loops, n, repeats) -> dict:
    from pbgrid.bench.lookups import queries

    arrays, policy = table.arrays, table.policy_codes("raise")
    q = queries(table, n, seed=1)
    outs = {k: np.empty((n, 5)) for k in loops}
    codes = {k: np.empty(n, dtype=np.int64) for k in loops}
    for k, loop in loops.items():
        loop(q[:5], outs[k], codes[k], policy, *arrays)
    seconds = {k: [] for k in loops}
    for r in range(repeats):
        for k in (("before", "after") if r % 2 == 0 else ("after", "before")):
            t0 = time.perf_counter()
            loops[k](q, outs[k], codes[k], policy, *arrays)
            seconds[k].append(time.perf_counter() - t0)
    rec = {"table": name, "queries": n, "repeats": repeats,
           "same_bits": bool(np.array_equal(outs["before"], outs["after"], equal_nan=True)
                             and np.array_equal(codes["before"], codes["after"]))}
    for k, s in seconds.items():
        rec[k] = {"seconds": s, "best_per_second": n / min(s),
                  "median_per_second": n / statistics.median(s)}
    rec["ratio_best"] = min(seconds["before"]) / min(seconds["after"])
    rec["ratio_median"] = statistics.median(seconds["before"]) / statistics.median(
        seconds["after"])
    return rec


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", required=True, metavar="REV",
                   help="the git commit whose kernel is compared (e.g. HEAD~1)")
    p.add_argument("--queries", type=int, default=1_000_000)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--append", action="store_true",
                   help="add this run to the runs already in --out instead of replacing them")
    args = p.parse_args(argv)
    if args.queries < 1000 or args.repeats < 1:
        p.error("--queries must be at least 1000 and --repeats at least 1")
    check_out(p, args.out)
    commit = subprocess.run(["git", "rev-parse", "--verify", "--quiet",
                             f"{args.before}^{{commit}}"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    if not commit:
        p.error(f"--before {args.before}: not a commit of this repository")
    runs = []
    if args.append and args.out.exists():
        try:
            runs = json.loads(args.out.read_text())["runs"]
        except (ValueError, KeyError, TypeError):
            p.error(f"--append: {args.out} is not a file of runs written by this script")
    import pbgrid
    from pbgrid._kernels import lookup as after
    from pbgrid.bench.lookups import model_table

    with tempfile.TemporaryDirectory() as folder:
        before = old_kernel(args.before, Path(folder))
        loops = {"before": user_loop(before), "after": user_loop(after)}
        tables = {"model on the default table's nodes": model_table(),
                  "tables/default.nc": pbgrid.load_table(ROOT / "tables" / "default.nc")}
        rows = [compare(name, t, loops, args.queries, args.repeats)
                for name, t in tables.items()]
    for r in rows:
        print(f"{r['table']:36s} before {r['before']['best_per_second']:.3e}/s  after "
              f"{r['after']['best_per_second']:.3e}/s  ratio {r['ratio_best']:.3f} (median "
              f"{r['ratio_median']:.3f})  same bits: {r['same_bits']}")
    runs.append({"environment": environment(), "before": commit, "rows": rows})
    write_json({"runs": runs}, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

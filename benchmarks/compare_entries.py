"""The entry benchmark's sample on two versions of pbgrid, interleaved entry by entry.

    python benchmarks/compare_entries.py --before SRC [--after SRC] [--quick] [--out PATH]

SRC is the ``src`` directory of a checkout (for example one made with
``git worktree add ../before COMMIT``); --after defaults to this checkout's. Each
version runs in a process of its own, one numba thread, warms its kernels on small
solves, and the two take every entry of `pbgrid.bench.sample` in turn, the order
alternating from entry to entry, so that a machine whose speed drifts (a shared one: the
same code measured an hour apart here differed by 1.7x, and by 2.5x within a day)
slows both alike. Printed and written to JSON (benchmarks/results/compare_entries.json):
per version and surface kind the mean, median and worst seconds of `compute_force` at the
default accuracy, their ratios, the median of the per-entry ratios, the largest
difference in F_total relative to the larger estimate, and the `pbgrid force --length 10
--gap 1 --angle 30 --potential 4` case (best of three, interleaved). --quick takes every
fifth entry.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "results" / "compare_entries.json"
PROBE = (10.0, 1.0, 30.0, 4.0)

# The worker: reads an entry index (or "probe") per line, answers with one JSON line.
WORKER = r"""
import json, os, sys, time, warnings
import numba
numba.set_num_threads(1)
import pbgrid
from pbgrid.bench.sample import inputs, label, sample
from pbgrid.settings import NUMERICS
entries = sample()
# Compilation or cache loading is not an entry's cost: warm every kernel family first
# (a fresh checkout's first charged entry otherwise paid seconds of it).
with warnings.catch_warnings():
    warnings.simplefilter("ignore", RuntimeWarning)
    for warm in (pbgrid.ConstantPotential(2.0), pbgrid.ConstantCharge(2.0)):
        for thickness in (0.0, 0.3):
            pbgrid.compute_force(pbgrid.PlatePair(3.0, 1.0, 20.0, thickness), warm,
                                 accuracy=1e-2)
print(json.dumps({"ready": True, "numerics_version": NUMERICS.version,
                  "labels": [label(e) for e in entries],
                  "kinds": [e["kind"] for e in entries]}), flush=True)
for line in sys.stdin:
    what = line.strip()
    if what == "probe":
        pair = pbgrid.PlatePair(10.0, 1.0, 30.0)
        surface = pbgrid.ConstantPotential(4.0)
    else:
        pair, surface = inputs(entries[int(what)])
    t0, c0 = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        f = pbgrid.compute_force(pair, surface)
    print(json.dumps({"seconds": time.perf_counter() - t0,
                      "cpu_seconds": time.process_time() - c0, "total": f.total,
                      "error_estimate": f.error_estimate, "unknowns": f.unknowns}),
          flush=True)
"""


class Version:
    """One pbgrid checkout in a worker process of its own."""

    def __init__(self, name: str, src: Path):
        if not (src / "pbgrid" / "__init__.py").is_file():
            raise SystemExit(f"compare_entries: {src} is not a src directory holding pbgrid")
        env = dict(os.environ, PYTHONPATH=str(src), NUMBA_NUM_THREADS="1")
        self.name, self.src = name, src
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env)
        self.info = self._read()

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"compare_entries: the {self.name} worker ({self.src}) stopped")
        return json.loads(line)

    def run(self, what) -> dict:
        self.proc.stdin.write(f"{what}\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _commit(src: Path) -> str:
    """The git commit of a src directory ("+dirty" with uncommitted changes), for the record:
    a path would name one machine's directories."""
    def git(*args):
        return subprocess.run(["git", "-C", str(src), *args], capture_output=True,
                              text=True, check=True).stdout.strip()
    try:
        return git("rev-parse", "HEAD") + ("+dirty" if git("status", "--porcelain", ".") else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"


def summary(rows) -> dict:
    s = [r["seconds"] for r in rows]
    return {"entries": len(s), "mean": statistics.fmean(s), "median": statistics.median(s),
            "worst": max(s)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", type=Path, required=True, help="src directory of the old code")
    p.add_argument("--after", type=Path, default=HERE.parent / "src",
                   help="src directory of the new code (default: this checkout's)")
    p.add_argument("--quick", action="store_true", help="every fifth entry only")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    versions = [Version("before", args.before.resolve()), Version("after", args.after.resolve())]
    labels = versions[0].info["labels"]
    if versions[1].info["labels"] != labels:
        raise SystemExit("compare_entries: the two versions draw different samples")
    kinds = versions[0].info["kinds"]
    # Compile or load every kernel before anything is timed.
    for v in versions:
        v.run("probe")
    wanted = range(0, len(labels), 5 if args.quick else 1)
    rows = {v.name: [] for v in versions}
    start = time.perf_counter()
    for n, k in enumerate(wanted):
        for v in (versions if n % 2 == 0 else versions[::-1]):
            rows[v.name].append({"index": k, "kind": kinds[k], **v.run(k)})
        b, a = rows["before"][-1], rows["after"][-1]
        print(f"{k:3d} {labels[k]:44s} {b['seconds']:7.2f} {a['seconds']:7.2f} "
              f"{b['seconds'] / a['seconds']:5.2f}x  F {b['total']:.6g} {a['total']:.6g}",
              flush=True)
    probe = {v.name: [] for v in versions}
    for n in range(3):
        for v in (versions if n % 2 == 0 else versions[::-1]):
            probe[v.name].append(v.run("probe")["seconds"])
    for v in versions:
        v.close()

    result = {"before": _commit(args.before), "after": _commit(args.after),
              "numerics_versions": {v.name: v.info["numerics_version"] for v in versions},
              "rows": rows, "probe": {k: min(t) for k, t in probe.items()},
              "wall_seconds": time.perf_counter() - start, "kinds": {}}
    print(f"\n{'kind':10s} {'n':>3} {'mean before/after':>19} {'median':>15} {'worst':>15} "
          f"{'mean ratio':>10} {'median per entry':>16}")
    for kind in ("potential", "charge"):
        pairs = [(b, a) for b, a in zip(rows["before"], rows["after"]) if b["kind"] == kind]
        if not pairs:
            continue
        sb, sa = summary([b for b, _ in pairs]), summary([a for _, a in pairs])
        per_entry = statistics.median(b["seconds"] / a["seconds"] for b, a in pairs)
        drift = max(abs(b["total"] - a["total"]) / max(b["error_estimate"], a["error_estimate"])
                    for b, a in pairs)
        result["kinds"][kind] = {"before": sb, "after": sa, "mean_ratio": sb["mean"] / sa["mean"],
                                 "median_entry_ratio": per_entry,
                                 "largest_change_over_estimate": drift}
        print(f"{kind:10s} {sb['entries']:3d} {sb['mean']:8.2f} {sa['mean']:8.2f} s "
              f"{sb['median']:6.2f} {sa['median']:6.2f} s {sb['worst']:6.2f} {sa['worst']:6.2f} s "
              f"{sb['mean'] / sa['mean']:9.2f}x {per_entry:15.2f}x")
        print(f"{'':10s}     F_total moved by at most {drift:.2f} of the larger estimate")
    print(f"\npbgrid force --length 10 --gap 1 --angle 30 --potential 4 (best of 3): "
          f"{result['probe']['before']:.3f} s before, {result['probe']['after']:.3f} s after")
    print(f"numerics versions: {result['numerics_versions']}; "
          f"{result['wall_seconds']:.0f} s in all")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"JSON written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""compute_force at large potentials, today's grids against a screening focus at the plate
only (the gap's cells gap/8 instead of the screening length across the whole gap).

    python benchmarks/limits/potentials.py --potentials 8 10 12 15 20 --cases "10,1,0" "10,1,30" \
        [--focus] [--timeout 300] [--memory-gb 6]

One process per case, with its address space limited to --memory-gb.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, math, resource, sys, time, warnings
import pbgrid
import pbgrid.solver as S
from pbgrid.settings import NUMERICS
spec = json.loads(sys.argv[1])
if spec["focus"]:
    # compute_force passes fine = min(h, gap/8, 2/sqrt(cosh u0)) as the cells across the
    # whole gap and at the ends; keep gap/8 there and put the screening cells only on the
    # plate's lines (corner_fine: the ends in x, the plate's height in y).
    original = S.make_coordinates
    def patched(pair, spacing, margin=NUMERICS.margin, fine=None, **kw):
        if fine is not None and kw.get("corner_fine") is None and not kw.get("neumann") \
                and pair.thickness == 0.0:
            gap_fine = min(spacing, pair.gap / 8.0)
            if fine < gap_fine:
                kw["corner_fine"] = fine
                fine = gap_fine
        return original(pair, spacing, margin, fine, **kw)
    S.make_coordinates = patched
pair = pbgrid.PlatePair(spec["L"], spec["D"], spec["a"])
surface = (pbgrid.ConstantCharge(spec["s"]) if "s" in spec else pbgrid.ConstantPotential(spec["u"]))
start = time.perf_counter()
out = dict(spec)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    try:
        # Beyond the stated range on purpose: this is the measurement behind it.
        f = pbgrid.compute_force(pair, surface, check_ranges=False)
        out.update(F=f.total, rel_err=f.error_estimate / f.total, h=f.spacing, nodes=f.unknowns)
    except BaseException as exc:
        out["error"] = f"{type(exc).__name__}: {exc}"[:200]
out["warnings"] = [str(w.message)[:160] for w in caught]
out["seconds"] = round(time.perf_counter() - start, 1)
out["rss_MB"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
print(json.dumps(out))
"""


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--potentials", type=float, nargs="+", default=[8, 10, 12, 15, 20])
    p.add_argument("--charges", type=float, nargs="*", default=[])
    p.add_argument("--cases", nargs="+", default=["10,1,0", "10,1,30"])
    p.add_argument("--focus", action="store_true")
    p.add_argument("--timeout", type=float, default=300)
    p.add_argument("--memory-gb", type=float, default=6)
    args = p.parse_args()
    limit = int(args.memory_gb * 2**30)

    def cap():
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    values = [("u", v) for v in args.potentials] + [("s", v) for v in args.charges]
    for case in args.cases:
        L, D, a = (float(v) for v in case.split(","))
        for kind, v in values:
            spec = {"L": L, "D": D, "a": a, kind: v, "focus": args.focus}
            try:
                r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)],
                                   capture_output=True, text=True, timeout=args.timeout,
                                   preexec_fn=cap)
                line = (r.stdout.strip().splitlines() or [json.dumps(
                    dict(spec, error=f"exit {r.returncode}: {r.stderr.strip()[-200:]}"))])[-1]
            except subprocess.TimeoutExpired:
                line = json.dumps(dict(spec, error=f"timeout {args.timeout:g} s"))
            print(line, flush=True)


if __name__ == "__main__":
    main()

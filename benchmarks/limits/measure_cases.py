"""Run compute_force (or solve) once per case in its own process; print time, peak
memory and the answer as JSON lines.

    python benchmarks/limits/measure_cases.py --cases "L=10,D=5,a=0,u=4" "L=2,D=20,a=90,s=3" \
        [--accuracy 1e-3] [--spacing H] [--timeout 120]

Each case runs in a fresh interpreter (so the peak RSS is the case's own); numba's
compile cache is warm after the first case.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time, warnings
import pbgrid
spec = json.loads(sys.argv[1])
out = dict(spec)
start = time.perf_counter()
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    try:
        pair = pbgrid.PlatePair(spec["L"], spec["D"], spec.get("a", 0.0), spec.get("t", 0.0))
        surface = (pbgrid.ConstantCharge(spec["s"]) if "s" in spec
                   else pbgrid.ConstantPotential(spec["u"]))
        if spec.get("h"):
            sol = pbgrid.solve(pair, surface, spacing=spec["h"])
            f = pbgrid.midplane_force(sol)
        else:
            f = pbgrid.compute_force(pair, surface, accuracy=spec.get("acc", 1e-3))
        out.update(F=f.total, osm=f.osmotic, err=f.error_estimate, xc=f.x_center,
                   nodes=f.unknowns, h=f.spacing,
                   rel=(f.error_estimate / abs(f.total) if f.total else None))
    except Exception as exc:
        out["error"] = f"{type(exc).__name__}: {exc}"[:300]
out["warn"] = [str(w.message)[:200] for w in caught]
out["s_wall"] = round(time.perf_counter() - start, 3)
out["rss_MB"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
print(json.dumps(out))
"""


def parse(text):
    spec = {}
    for item in text.split(","):
        k, v = item.split("=")
        spec[k] = float(v)
    return spec


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--cases", nargs="+", required=True)
    p.add_argument("--accuracy", type=float, default=1e-3)
    p.add_argument("--spacing", type=float)
    p.add_argument("--timeout", type=float, default=300)
    p.add_argument("--memory-gb", type=float, default=6.0,
                   help="address-space limit of each case's process")
    args = p.parse_args()
    limit = int(args.memory_gb * 2**30)

    def cap():
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    for text in args.cases:
        spec = parse(text)
        spec["acc"] = args.accuracy
        if args.spacing:
            spec["h"] = args.spacing
        try:
            r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(spec)],
                               capture_output=True, text=True, timeout=args.timeout,
                               preexec_fn=cap)
            line = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else json.dumps(
                dict(spec, error=f"exit {r.returncode}: {r.stderr.strip()[-300:]}"))
        except subprocess.TimeoutExpired:
            line = json.dumps(dict(spec, error=f"timeout {args.timeout} s"))
        print(line, flush=True)


if __name__ == "__main__":
    main()

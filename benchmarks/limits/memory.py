"""Bytes per grid node of a solve's hierarchy and of compute_force's ladder.

Each case runs in its own process: tracemalloc's peak (numpy registers its buffers with
it) over the call, divided by the finest grid's node count, and the process's peak RSS.

    python benchmarks/limits/memory.py
"""

from __future__ import annotations

import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time, tracemalloc, warnings
import pbgrid
from pbgrid.grid import make_coordinates
spec = json.loads(sys.argv[1])
pair = pbgrid.PlatePair(spec["L"], spec["D"], spec.get("a", 0.0), spec.get("t", 0.0))
surface = (pbgrid.ConstantCharge(spec["s"]) if "s" in spec else pbgrid.ConstantPotential(spec["u"]))
# Warm the kernels outside the measurement.
pbgrid.solve(pbgrid.PlatePair(2.0, 1.0, spec.get("a", 0.0), spec.get("t", 0.0)), surface, spacing=0.25)
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
tracemalloc.start()
start = time.perf_counter()
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    if spec["what"] == "solve":
        sol = pbgrid.solve(pair, surface, spacing=spec["h"])
        nodes = sol.grid.x.size * sol.grid.y.size
        del sol
    else:
        f = pbgrid.compute_force(pair, surface)
        nodes = None
        spacing = f.spacing
_, peak = tracemalloc.get_traced_memory()
out = dict(spec, peak_MB=round(peak / 2**20, 1), seconds=round(time.perf_counter() - start, 2),
           rss_MB=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
           rss_before_MB=round(base / 1024, 1))
if nodes is None:
    out["finest_spacing"] = spacing
    out["finest_nodes"] = f.unknowns
else:
    out["nodes"] = nodes
    out["bytes_per_node"] = round(peak / nodes, 1)
print(json.dumps(out))
"""

CASES = [
    {"what": "solve", "L": 10, "D": 1, "u": 4, "h": 1 / 32},
    {"what": "solve", "L": 10, "D": 1, "u": 4, "h": 1 / 64},
    {"what": "solve", "L": 10, "D": 1, "u": 4, "h": 1 / 128},
    {"what": "solve", "L": 10, "D": 1, "a": 30, "u": 4, "h": 1 / 64},
    {"what": "solve", "L": 10, "D": 1, "a": 30, "s": 4, "h": 1 / 64},
    {"what": "solve", "L": 10, "D": 1, "t": 0.5, "s": 4, "h": 1 / 64},
    {"what": "force", "L": 10, "D": 1, "u": 4},
    {"what": "force", "L": 10, "D": 1, "a": 30, "s": 4},
    {"what": "force", "L": 50, "D": 0.1, "a": 90, "u": 4},
]

for case in CASES:
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(case)], capture_output=True,
                       text=True)
    print(r.stdout.strip() or json.dumps(dict(case, error=r.stderr.strip()[-300:])), flush=True)

"""Time pbgrid's solvers against each other and against Newton with a sparse direct or AMG
solver.

    python benchmarks/bench_solver.py [--quick] [--out DIR]

The `solver` suite of `pbgrid bench` (`pbgrid.bench.solver` says what it measures);
see docs/performance.md.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _suite import script  # noqa: E402

if __name__ == "__main__":
    sys.exit(script("solver", __doc__))

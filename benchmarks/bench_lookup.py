"""Queries per second of the numba lookup, ForceTable.force and scipy's
RegularGridInterpolator, and a table's interpolation error.

    python benchmarks/bench_lookup.py [--quick] [--out DIR]

The `lookups` suite of `pbgrid bench` (`pbgrid.bench.lookups` says what it measures);
see docs/performance.md.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _suite import script  # noqa: E402

if __name__ == "__main__":
    sys.exit(script("lookups", __doc__))

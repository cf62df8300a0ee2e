"""Entries per second of pbgrid table build with 1 and 2 local workers and a dask LocalCluster.

    python benchmarks/bench_tables.py [--quick] [--out DIR]

The `tables` suite of `pbgrid bench` (`pbgrid.bench.tables` says what it measures);
see docs/performance.md.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _suite import script  # noqa: E402

if __name__ == "__main__":
    sys.exit(script("tables", __doc__))

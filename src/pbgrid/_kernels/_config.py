"""The one place that sets numba compile flags for pbgrid's kernels."""

import os

import numba
from numba import njit as _numba_njit

# numba's OpenMP layer lets idle worker threads spin; on a shared or busy machine a
# parallel region then waits for a descheduled thread (2x to 100x slower than serial on
# 2 cores). The workqueue layer is as fast on an idle machine and the fastest with
# another process busy, so it is the default unless the user chose a layer. The layer
# is picked at the first parallel call, so setting it here is in time.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"


# cache=True: compiled code is reused across processes (compile time dominates small
# solves). No fastmath: overflow of exp/sinh must stay visible as inf.
njit = _numba_njit(cache=True, nogil=True)

# Kernels whose outer loop is a prange over rows: red-black ordering (or plain
# independence) makes the rows of one pass independent, so threads give the same result.
pjit = _numba_njit(cache=True, nogil=True, parallel=True)

# Grids smaller than this many nodes run the serial twins of the threaded kernels:
# starting threads would cost more than the work (the results are bit-identical:
# tests/test_kernels.py::test_serial_and_parallel_drivers_agree).
PARALLEL_NODES = 20_000

"""The one place that sets numba compile flags for pbgrid's kernels."""

from numba import njit as _numba_njit

# cache=True: compiled code is reused across processes (compile time dominates small
# solves). No fastmath: overflow of exp/sinh must stay visible as inf.
njit = _numba_njit(cache=True, nogil=True)

# Kernels whose outer loop is a prange over rows: red-black ordering (or plain
# independence) makes the rows of one pass independent, so threads give the same result.
pjit = _numba_njit(cache=True, nogil=True, parallel=True)

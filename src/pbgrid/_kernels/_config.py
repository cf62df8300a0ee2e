"""The one place that sets numba compile flags for pbgrid's kernels."""

import os
from pathlib import Path

import numba
from numba import njit as _numba_njit
from numba.core import caching as _caching

# numba's OpenMP layer lets idle worker threads spin; on a shared or busy machine a
# parallel region then waits for a descheduled thread (2x to 100x slower than serial on
# 2 cores). The workqueue layer is as fast on an idle machine and the fastest with
# another process busy, so it is the default unless the user chose a layer. The layer
# is picked at the first parallel call, so setting it here is in time.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"


KERNELS = Path(__file__).resolve().parent
PACKAGE = KERNELS.parent


def kernel_stamps(directory=KERNELS) -> tuple:
    """(name, mtime, size) of every module in ``directory``: part of the cache key of
    every compiled pbgrid function."""
    return tuple((p.name, p.stat().st_mtime_ns, p.stat().st_size)
                 for p in sorted(Path(directory).glob("*.py")))


def _stamped(base):
    """numba's cache locator ``base``, for pbgrid's own functions only, with the kernel
    modules' stamps added to the source file's. numba checks a function's own file alone,
    so a kernel that calls one in another module (pairs.py calls lookup) kept its compiled
    copy of the callee after only the callee's file changed: after a ``git pull`` of an
    editable install, old code with new data."""

    class Stamped(base):
        def get_source_stamp(self):
            return super().get_source_stamp(), kernel_stamps()

        @classmethod
        def from_function(cls, py_func, py_file):
            if not Path(py_file).resolve().is_relative_to(PACKAGE):
                return None
            return super().from_function(py_func, py_file)

    Stamped.__name__ = Stamped.__qualname__ = f"Stamped{base.__name__}"
    return Stamped


# Tried in numba's own order (a user's NUMBA_CACHE_DIR first, then beside the sources,
# then the user-wide directory), ahead of numba's.
STAMPED_LOCATORS = tuple(_stamped(base) for base in (
    _caching.UserProvidedCacheLocator, _caching.InTreeCacheLocator,
    _caching.UserWideCacheLocator))
_impl = getattr(_caching, "CacheImpl", getattr(_caching, "_CacheImpl", None))
if _impl is not None and isinstance(getattr(_impl, "_locator_classes", None), list):
    _impl._locator_classes[:0] = STAMPED_LOCATORS

# cache=True: compiled code is reused across processes (compile time dominates small
# solves). No fastmath: overflow of exp/sinh must stay visible as inf.
njit = _numba_njit(cache=True, nogil=True)

# Small helpers evaluated per node (one stencil expression, sinh and cosh): inlined into
# their callers by numba itself, since a compiled call that takes arrays increfs and
# decrefs each of them, which cost a line smoother five times its arithmetic.
inline = _numba_njit(cache=True, nogil=True, inline="always")

# Kernels whose outer loop is a prange over rows: red-black ordering (or plain
# independence) makes the rows of one pass independent, so threads give the same result.
pjit = _numba_njit(cache=True, nogil=True, parallel=True)

# Grids smaller than this many nodes run the serial twins of the threaded kernels:
# starting threads would cost more than the work (the results are bit-identical:
# tests/test_kernels.py::test_serial_and_parallel_drivers_agree).
PARALLEL_NODES = 20_000


def threaded(size: int) -> bool:
    """Whether a kernel over ``size`` nodes that has a serial twin (the sweeps, operator,
    residual and transfers) should run its threaded driver: on grids of at least
    `PARALLEL_NODES`, and only with more than one numba thread, since on one thread the
    threaded drivers took 1.08-1.79 times as long as their twins
    (benchmarks/bench_serial_drivers.py)."""
    return size >= PARALLEL_NODES and numba.get_num_threads() > 1

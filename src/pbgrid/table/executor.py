"""Run many entries in parallel: a local pool of worker processes, or a dask cluster.

One code path (`map_entries`) over two backends. Entries are sorted longest expected
first (within each of the caller's groups, if it gives them), one per task unless the
caller asks for chunks of several, and submitted with a bounded number of tasks in flight
(a scheduler holding hundreds of thousands of futures stalls). A chunk whose worker dies
is resubmitted, split into single entries so that an entry that kills its worker only
fails itself; after ``retries`` resubmissions its entries are recorded as failed.

Local pool: processes started with "spawn" (no forked numba or thread state), each with
one numba thread (NUMBA_NUM_THREADS=1) and the same on-disk JIT cache as this process
(numba keeps it beside pbgrid's sources, or in NUMBA_CACHE_DIR, which they inherit), so
kernels compiled once, by any earlier run, are only loaded. Dask: ``scheduler`` is the address of a running
``dask.distributed`` scheduler; ``cluster="local"`` starts a `LocalCluster` on the loopback
interface with one single-threaded worker process per core.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from .entry import expected_cost, failed_record, provenance, run_chunk
from .errors import ExecutorError, TableInputError

__all__ = ["map_entries", "check_options", "default_workers", "close_idle_pools",
           "memory_warning", "warn_memory"]

# Entries per task by default: one. A task's results come back only when all of its
# entries are done, so a chunk of several held finished entries out of the journal for as
# long as the rest took (up to 15 solves per worker lost to a stopped build), while a task
# costs a few milliseconds and a table entry at least a tenth of a second. A scheduler stays
# responsive because the tasks in flight are bounded (`max_in_flight`), not their number.
DEFAULT_CHUNK = 1
WORKER_ENVIRONMENT = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def map_entries(jobs, *, workers: int | None = None, scheduler: str | None = None,
                cluster: str | None = None, chunk_size: int | None = None,
                max_in_flight: int | None = None, retries: int = 2,
                progress: bool | None = None, description: str = "entries", log=None,
                groups=None):
    """Compute entries in parallel and yield them as they finish.

    Parameters
    ----------
    jobs : sequence of (PlatePair, surface, options)
        ``options`` are `pbgrid.compute_force` keyword arguments.
    workers : int, optional
        Worker processes of the local pool, or of ``cluster="local"``; default: one per
        core. Not with ``scheduler``.
    scheduler : str, optional
        Address of a running dask.distributed scheduler (``pip install 'dask[distributed]'``).
    cluster : {"local"}, optional
        Start a dask `LocalCluster` on the loopback interface for this run.
    chunk_size : int, optional
        Entries per task (default 1). A task's entries are yielded, and a build journals
        them, only once all of them are done.
    max_in_flight : int, optional
        Chunks submitted and not yet finished; default twice the worker threads.
    retries : int
        Resubmissions of a chunk whose worker died, before its entries count as failed.
    progress : bool, optional
        A tqdm progress bar on stderr; default: only when stderr is a terminal.
    description : str
        The progress bar's label.
    log : callable, optional
        Called with one-line messages (a worker died, a chunk was resubmitted).
    groups : sequence of int, optional
        Per job, a group number: the jobs are submitted group by group, lowest first
        (each group's longest expected first), and no chunk mixes two groups.

    Returns
    -------
    iterator of (int, dict)
        The job's position in ``jobs`` and its record (`entry.compute_entry`), in the
        order the entries finish. The options are checked at the call; the workers
        start when iteration starts and stop when it ends or the iterator is closed.

    Raises
    ------
    TableInputError
        Bad executor options, or a scheduler that cannot be reached.
    ExecutorError
        A worker runs another pbgrid or other numerics settings, or a task failed for
        a reason other than a dying worker.
    """
    jobs = list(jobs)
    check_options(workers, scheduler, cluster, chunk_size, max_in_flight, retries)
    groups = [0] * len(jobs) if groups is None else list(groups)
    if len(groups) != len(jobs):
        raise TableInputError(f"groups has {len(groups)} numbers for {len(jobs)} jobs")
    # Checked now, run when iterated.
    return _map(jobs, groups, workers, scheduler, cluster, chunk_size, max_in_flight,
                retries, progress, description, log or (lambda message: None))


def _map(jobs, groups, workers, scheduler, cluster, chunk_size, max_in_flight, retries,
         progress, description, log):
    if not jobs:
        return
    order = sorted(range(len(jobs)), key=lambda i: (groups[i], -expected_cost(*jobs[i])))
    expected = provenance()
    with _backend(workers, scheduler, cluster, log) as backend:
        size = chunk_size or DEFAULT_CHUNK
        chunks, start = deque(), 0
        while start < len(order):
            # Up to size entries, ending where their group does.
            end = start + 1
            while (end < len(order) and end - start < size
                   and groups[order[end]] == groups[order[start]]):
                end += 1
            chunks.append(_Chunk([(i, jobs[i]) for i in order[start:end]]))
            start = end
        limit = max_in_flight or 2 * backend.capacity
        with _progress_bar(len(jobs), description, progress) as bar:
            for key, record in _run(backend, chunks, limit, retries, expected, log):
                bar.update(1)
                yield key, record


@dataclass
class _Chunk:
    items: list
    attempts: int = 0


def _run(backend, chunks: deque, limit: int, retries: int, expected, log):
    in_flight = {}
    while chunks or in_flight:
        if backend.broken and not in_flight:
            backend.restart()
        while chunks and len(in_flight) < limit and not backend.broken:
            try:
                future = backend.submit(chunks[0].items)
            except backend.lost_errors:  # the pool broke before a future told us
                backend.lost()
                break
            in_flight[future] = chunks.popleft()
        if not in_flight:  # the pool broke as we submitted: restart it first
            continue
        lost = []
        for future in backend.wait_first(list(in_flight)):
            chunk = in_flight.pop(future)
            try:
                out = future.result()
            except backend.lost_errors as exc:
                lost.append((chunk, exc))
                continue
            except Exception as exc:  # noqa: BLE001 - run_chunk itself never raises
                raise ExecutorError(f"a task failed on the {backend.name}: "
                                    f"{type(exc).__name__}: {exc}") from exc
            if tuple(out["provenance"]) != tuple(expected):
                raise ExecutorError(
                    f"a worker runs pbgrid {out['provenance'][0]} with numerics "
                    f"{out['provenance'][1]}, this build pbgrid {expected[0]} with "
                    f"numerics {expected[1]}: install the same pbgrid on every worker")
            yield from out["results"]
        if lost:
            backend.lost()
            log(f"a worker died ({_reason(lost[0][1])}); resubmitting the {len(lost)} "
                f"chunk{'s' if len(lost) > 1 else ''} it held")
        for chunk, exc in lost:
            if chunk.attempts >= retries:
                for key, _ in chunk.items:
                    yield key, failed_record(f"its worker died {chunk.attempts + 1} times "
                                             f"({_reason(exc)})")
            elif len(chunk.items) > 1:
                chunks.extendleft(_Chunk([item], chunk.attempts + 1)
                                  for item in reversed(chunk.items))
            else:
                chunk.attempts += 1
                chunks.appendleft(chunk)


def _reason(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


# A container's memory limit (cgroup v2, then v1), which is below the machine's there.
CGROUP_LIMITS = ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes")


def physical_memory() -> int | None:
    """The memory this process may use in bytes: the machine's, or its container's limit
    where that is lower; None where the system does not say."""
    try:
        total = int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None
    for path in CGROUP_LIMITS:
        try:
            with open(path) as limit:
                total = min(total, int(limit.read().strip()))   # "max": no limit
        except (OSError, ValueError):
            continue
    return total


def memory_warning(workers=None, max_unknowns=None, scheduler=None,
                   in_process: bool = False) -> str | None:
    """A line saying that this machine's workers at their grid budget could together need
    more memory than it has, or None. Each entry is refused beyond its own budget, but
    several at once are not checked: a worker the system kills for memory is restarted
    and its entry tried again alone, then recorded as failed, which this says first.
    ``in_process``: the solves run one at a time in this process (a validation with one
    worker), which the system would stop instead."""
    from ..budget import BYTES_PER_NODE

    total = physical_memory()
    if scheduler is not None or max_unknowns is None or not total:
        return None   # a running cluster's workers have memory of their own
    count = 1 if in_process else workers or default_workers()
    each = float(max_unknowns) * BYTES_PER_NODE
    if count * each <= total:
        return None
    budget = f"the grid budget of {max_unknowns:,} nodes (about {each / 2**30:.3g} GiB"
    machine = f"this machine's {total / 2**30:.3g} GiB"
    if in_process:
        return (f"warning: a solve at {budget}) could need more than {machine}; the solves "
                "run in this command's own process, which the system would then stop (a "
                "smaller max_unknowns avoids it)")
    return (f"warning: {count} worker{'s' if count > 1 else ''} at {budget} each) could "
            f"need {count * each / 2**30:.3g} GiB, more than {machine}; an entry whose "
            "worker runs out of memory is tried again alone and then recorded as failed "
            "(fewer --workers or a smaller max_unknowns avoid it)")


_WARNED: set = set()


def warn_memory(log, workers=None, max_unknowns=None, scheduler=None,
                in_process: bool = False) -> None:
    """Log `memory_warning`'s line, once per process for the same workers and budget (a
    build and then its validation say it once)."""
    line = memory_warning(workers, max_unknowns, scheduler, in_process)
    if line and line not in _WARNED:
        _WARNED.add(line)
        log(line)


def check_options(workers=None, scheduler=None, cluster=None, chunk_size=None,
                  max_in_flight=None, retries=0) -> None:
    """Raise `TableInputError` for executor options `map_entries` would refuse."""
    if scheduler is not None and cluster is not None:
        raise TableInputError(f"scheduler {scheduler!r} and cluster {cluster!r} exclude each "
                              "other: give one")
    if cluster not in (None, "local"):
        raise TableInputError(f"cluster = {cluster!r}: the only cluster started here is "
                              "'local'; give the address of a running one as scheduler")
    if scheduler is not None and workers is not None:
        raise TableInputError(f"workers = {workers} applies to the local pool or cluster, "
                              "not to a running scheduler (its workers are its own)")
    for name, value, low in (("workers", workers, 1), ("chunk_size", chunk_size, 1),
                             ("max_in_flight", max_in_flight, 1), ("retries", retries, 0)):
        if value is not None and (not isinstance(value, int) or isinstance(value, bool)
                                  or value < low):
            raise TableInputError(f"{name} = {value!r} must be an integer >= {low}")


@contextlib.contextmanager
def _progress_bar(total: int, description: str, progress: bool | None):
    from tqdm import tqdm

    # disable=None: tqdm shows the bar only when stderr is a terminal.
    with tqdm(total=total, desc=description, unit="entry", file=sys.stderr,
              disable=None if progress is None else not progress, smoothing=0.05,
              dynamic_ncols=True) as bar:
        yield bar


# The local pool left idle by the last finished run, by size, for the next run of this
# process: a build followed by its validation, or a session building several tables,
# starts its workers (about two seconds of imports and kernel loads each) once. One pool
# at most: a session that changes its worker count would otherwise keep every size's
# workers, each holding its kernels and grids in memory.
_IDLE_POOLS: dict = {}


@contextlib.contextmanager
def _backend(workers, scheduler, cluster, log):
    local = scheduler is None and cluster is None
    if local:
        size = workers or default_workers()
        backend = _IDLE_POOLS.pop(size, None)
        if backend is not None and not backend.alive():
            # A worker died while idle: this run's chunks are not to pay for it.
            backend.close(cancel=True)
            backend = None
        backend = backend or _LocalPool(size)
    else:
        backend = _Dask(scheduler, workers or default_workers(), log)
    try:
        yield backend
    except BaseException:
        backend.close(cancel=True)
        raise
    if local and not backend.broken and backend.capacity not in _IDLE_POOLS:
        close_idle_pools()
        _IDLE_POOLS[backend.capacity] = backend
    else:
        backend.close(cancel=False)


def close_idle_pools() -> None:
    """Stop the worker processes kept for the next run (also done at exit)."""
    while _IDLE_POOLS:
        _IDLE_POOLS.popitem()[1].close(cancel=False)


atexit.register(close_idle_pools)


@contextlib.contextmanager
def kept_environment(names):
    """Restore these environment variables (or their absence) afterwards."""
    old = {k: os.environ.get(k) for k in names}
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _environment(values: dict):
    """Set environment variables for the processes started meanwhile, then restore."""
    with kept_environment(values):
        os.environ.update(values)
        yield


class _SpawnProcess(multiprocessing.context.SpawnProcess):
    """A spawned process that starts with `WORKER_ENVIRONMENT`. The variables are set
    only while the child is being started: numba in this process rereads them when it
    compiles, and refuses once NUMBA_NUM_THREADS differs from its running thread pool."""

    @staticmethod
    def _Popen(process_obj):
        with _environment(WORKER_ENVIRONMENT):
            return multiprocessing.context.SpawnProcess._Popen(process_obj)


class _SpawnContext(multiprocessing.context.SpawnContext):
    Process = _SpawnProcess


def _init_worker(parent: int) -> None:
    # Ctrl-C reaches the whole process group; the parent stops the build, so the workers
    # leave it to the parent instead of each printing a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with(parent)


def _die_with(parent: int) -> None:
    """End this worker when its parent ends, however it ends (Linux): a worker holds
    both ends of its task queue's pipe, so a parent killed outright would leave it
    waiting for tasks for ever."""
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL),
                                                0, 0, 0)
    except (OSError, AttributeError):   # not Linux
        return
    if os.getppid() != parent:   # the parent ended before the call
        os._exit(1)


def _ended(process) -> bool:
    """Whether a worker process has exited. Its sentinel says so without reaping it:
    `is_alive` can report a dead worker alive while the pool's own thread is reaping it."""
    return bool(multiprocessing.connection.wait([process.sentinel], timeout=0))


class _LocalPool:
    """A pool of spawned worker processes; replaced whole when one of them dies."""

    name = "local pool"
    lost_errors = (BrokenProcessPool,)

    def __init__(self, workers: int):
        self.capacity = workers
        # After a worker died every future of the pool fails: wait for them, then restart.
        self.broken = False
        self._context = _SpawnContext()
        self._pool = self._new_pool()

    def _new_pool(self):
        return ProcessPoolExecutor(self.capacity, mp_context=self._context,
                                   initializer=_init_worker, initargs=(os.getpid(),))

    def alive(self) -> bool:
        """Whether every worker started so far is still running."""
        # A copy: the pool's own thread removes the workers it has reaped.
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        return (not any(_ended(process) for process in processes)
                and not self.broken and not getattr(self._pool, "_broken", False))

    def submit(self, items):
        return self._pool.submit(run_chunk, items)

    @staticmethod
    def wait_first(futures):
        return wait_futures(futures, return_when=FIRST_COMPLETED).done

    def lost(self):
        self.broken = True

    def restart(self):
        self._pool.shutdown(wait=True)
        self._pool = self._new_pool()
        self.broken = False

    def close(self, cancel: bool):
        if cancel:
            # Stop at once (Ctrl-C, an error): queued chunks are dropped and running
            # ones killed; what finished is already journaled.
            processes = list((getattr(self._pool, "_processes", None) or {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                if not _ended(process):
                    process.kill()
        else:
            self._pool.shutdown(wait=True)


class _Dask:
    """A dask.distributed client, on a running scheduler or a LocalCluster of our own."""

    name = "dask cluster"
    broken = False

    def __init__(self, scheduler: str | None, workers: int, log):
        try:
            import dask
            import distributed
        except ImportError:
            raise TableInputError("a dask cluster needs dask.distributed: "
                                  "pip install 'dask[distributed]'") from None
        self.lost_errors = (distributed.KilledWorker,)
        self._distributed = distributed
        self._cluster = None
        if scheduler is None:
            import logging

            # The nannies run in this process and set their pre-spawn variables here
            # too, without restoring them: NUMBA_NUM_THREADS goes to the variables the
            # worker sets in itself (before it imports numba), and what the nannies
            # leave behind is restored (see `_SpawnProcess`).
            before = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
            inside = dict(dask.config.get("distributed.nanny.environ", {}))
            for name, value in WORKER_ENVIRONMENT.items():
                (inside if name == "NUMBA_NUM_THREADS" else before)[name] = value
            with kept_environment(list(WORKER_ENVIRONMENT) + ["PYTHONHASHSEED"]), \
                    dask.config.set({"distributed.nanny.pre-spawn-environ": before,
                                     "distributed.nanny.environ": inside}):
                self._cluster = distributed.LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR)
            self.client = distributed.Client(self._cluster)
        else:
            try:
                self.client = distributed.Client(scheduler, timeout="20s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise TableInputError(f"cannot reach the dask scheduler at {scheduler!r} "
                                      f"({_reason(exc)})") from None
        info = self.client.scheduler_info()["workers"]
        threads = [w.get("nthreads", 1) for w in info.values()]
        if not threads:
            self.close(cancel=True)
            raise ExecutorError(f"the dask scheduler {scheduler!r} has no workers")
        if max(threads) > 1:
            log("dask workers with several threads run one entry at a time (numba's "
                "parallel kernels are not re-entrant); start them with --nthreads 1 and "
                "one worker process per core")
        self.capacity = len(threads)

    def submit(self, items):
        return self.client.submit(run_chunk, items, pure=False)

    def wait_first(self, futures):
        return self._distributed.wait(futures, return_when="FIRST_COMPLETED").done

    def lost(self):  # the scheduler replaces lost workers itself
        pass

    restart = lost

    def close(self, cancel: bool):
        with contextlib.suppress(Exception):
            self.client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()



class Terminated(KeyboardInterrupt):
    """SIGTERM received inside `sigterm_as_interrupt`: stops like Ctrl-C (the command
    line then exits with 143, the shell's status of a SIGTERM)."""


def stopped(stop: KeyboardInterrupt) -> str:
    """How a run was stopped, to begin the line that says what was kept; the command
    line then adds no line of its own."""
    stop.told = True
    return "terminated (SIGTERM)" if isinstance(stop, Terminated) else "interrupted"


@contextlib.contextmanager
def sigterm_as_interrupt():
    """SIGTERM (a batch system's time limit) stops a build or a validation like Ctrl-C:
    what has finished is kept and the workers are shut down. In the main thread only
    (signal handlers can be set nowhere else)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise Terminated

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)

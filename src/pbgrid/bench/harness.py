"""The one timing harness of the benchmarks: warm-up apart, best and median of N runs,
and how busy other processes kept the machine meanwhile.

Every suite times through `measure`, so compile time (numba's first call) is never part
of a figure, and every figure carries the load it was measured under.
"""

from __future__ import annotations

import os
import statistics
import time
import traceback
from dataclasses import dataclass, field
from typing import Callable

__all__ = ["Timing", "measure", "OtherLoad", "BUSY_CORES", "disturbed", "error_record"]

# A timing counts as disturbed when other processes kept more than this many CPUs busy
# on average meanwhile: numba's threaded regions wait for their slowest thread, so one
# thread sharing a core with another process stretches every region.
BUSY_CORES = 0.2
# /proc/stat and os.times() count in 10 ms ticks: shorter windows are too coarse to judge.
MIN_WINDOW = 0.3


def _busy_cpu_seconds() -> float | None:
    """CPU seconds all processes have spent busy since boot (Linux /proc/stat)."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
    except OSError:
        return None
    # user nice system idle iowait irq softirq steal: all but idle and iowait.
    ticks = [int(v) for v in fields[1:9]]
    return (sum(ticks) - ticks[3] - ticks[4]) / os.sysconf("SC_CLK_TCK")


def _own_cpu_seconds() -> float:
    """CPU seconds of this process and of all its children, those still running included:
    os.times() counts a child only once it has ended and been waited for, and the table
    builder's idle worker pools outlive a timed build."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system + _live_descendants()


def _live_descendants() -> float:
    """CPU seconds (their own and their ended children's) of this process's running
    descendants, from Linux /proc; 0 where it is missing."""
    parents = {}
    ticks = {}
    try:
        entries = os.listdir("/proc")
    except OSError:
        return 0.0
    for name in entries:
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                text = fh.read()
        except OSError:
            continue    # ended meanwhile
        # The command name is in parentheses and may hold spaces: split after it.
        fields = text[text.rfind(")") + 2:].split()
        pid = int(name)
        parents[pid] = int(fields[1])
        ticks[pid] = sum(int(v) for v in fields[11:15])    # utime stime cutime cstime
    children = {}
    for pid, parent in parents.items():
        children.setdefault(parent, []).append(pid)
    total = 0
    stack = list(children.get(os.getpid(), []))
    while stack:
        pid = stack.pop()
        total += ticks[pid]
        stack.extend(children.get(pid, []))
    return total / os.sysconf("SC_CLK_TCK")


class OtherLoad:
    """Average number of CPUs kept busy by other processes while the block ran.

    The load average cannot tell other work from this process (whose threads count in
    it); busy CPU time of the whole machine minus this process's own (children included)
    can. ``cores`` is None where /proc/stat is missing or the block was shorter than
    0.3 s.

    >>> with OtherLoad() as load:
    ...     pass
    >>> load.cores is None
    True
    """

    def __enter__(self):
        self._wall = time.perf_counter()
        self._busy = _busy_cpu_seconds()
        self._own = _own_cpu_seconds()
        self.cores = None
        return self

    def __exit__(self, *exc):
        busy = _busy_cpu_seconds()
        wall = time.perf_counter() - self._wall
        if busy is not None and self._busy is not None and wall >= MIN_WINDOW:
            other = (busy - self._busy) - (_own_cpu_seconds() - self._own)
            self.cores = max(0.0, other / wall)
        return False


def disturbed(other_cores: float | None) -> bool:
    """True when other processes kept more than `BUSY_CORES` CPUs busy."""
    return other_cores is not None and other_cores > BUSY_CORES


@dataclass
class Timing:
    """What `measure` found: the seconds of each timed run after the warm-up.

    Attributes
    ----------
    seconds : list of float
        Wall time of each timed run.
    cpu_seconds : list of float
        CPU time of this process in each run (steadier than the wall on a shared machine).
    warmup_seconds : float or None
        The untimed first call(s): compilation or cache loading, first-touch memory.
    other_cores : float or None
        CPUs kept busy by other processes over all timed runs.
    value : object
        What the last run returned.
    """

    seconds: list = field(default_factory=list)
    cpu_seconds: list = field(default_factory=list)
    warmup_seconds: float | None = None
    other_cores: float | None = None
    value: object = None

    @property
    def best(self) -> float:
        return min(self.seconds)

    @property
    def median(self) -> float:
        return statistics.median(self.seconds)

    @property
    def compile_seconds(self) -> float | None:
        """Warm-up minus the best run: the cost of the first call alone."""
        if self.warmup_seconds is None:
            return None
        return max(0.0, self.warmup_seconds - self.best)

    def record(self) -> dict:
        """The JSON form (schema: a *timing* record, see `pbgrid.bench.schema`)."""
        return {"best_seconds": self.best, "median_seconds": self.median,
                "runs": len(self.seconds), "seconds": list(self.seconds),
                "cpu_best_seconds": min(self.cpu_seconds),
                "warmup_seconds": self.warmup_seconds,
                "compile_seconds": self.compile_seconds,
                "other_cores": self.other_cores, "disturbed": disturbed(self.other_cores)}


def measure(fn: Callable[[], object], repeats: int = 3, warmup: int = 1,
            budget: float | None = None) -> Timing:
    """Time ``fn()``: ``warmup`` untimed calls, then up to ``repeats`` timed ones.

    Parameters
    ----------
    fn : callable
        Called without arguments.
    repeats : int
        Largest number of timed runs (at least one is always made).
    warmup : int
        Calls before the timed runs; their total time is reported apart.
    budget : float, optional
        Stop repeating once the timed runs took this many seconds in all.

    Returns
    -------
    Timing

    Examples
    --------
    >>> t = measure(lambda: sum(range(1000)), repeats=3)
    >>> len(t.seconds), t.value
    (3, 499500)
    """
    timing = Timing()
    if warmup > 0:
        start = time.perf_counter()
        for _ in range(warmup):
            fn()
        timing.warmup_seconds = time.perf_counter() - start
    with OtherLoad() as load:
        for _ in range(max(1, int(repeats))):
            start, cpu = time.perf_counter(), time.process_time()
            timing.value = fn()
            timing.seconds.append(time.perf_counter() - start)
            timing.cpu_seconds.append(time.process_time() - cpu)
            if budget is not None and sum(timing.seconds) >= budget:
                break
    timing.other_cores = load.cores
    return timing


def error_record(exc: BaseException) -> dict:
    """A failed measurement as JSON: the message and the last frames."""
    return {"error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=3)}

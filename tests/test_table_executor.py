"""The executor's loop on a scripted backend: chunks of dead workers are redone, entries
whose worker keeps dying fail alone, results of another pbgrid are refused, the number
of chunks in flight stays bounded. (The real pools are exercised in test_table_build.)"""

import multiprocessing.connection
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections import deque
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool

import pytest

import pbgrid
from pbgrid.table import executor
from pbgrid.table.entry import compute_entry, expected_cost, provenance
from pbgrid.table.errors import ExecutorError, TableInputError
from pbgrid.table.schema import STATUS

HERE = provenance()


class Scripted:
    """A backend whose futures finish at once: a chunk holding a key in ``deadly`` kills
    its worker (as many times as ``deadly`` says), and every other chunk in flight then
    fails too, as in a process pool."""

    name = "scripted pool"
    lost_errors = (BrokenProcessPool,)

    def __init__(self, deadly=None, provenance=HERE, break_at_submit=0):
        self.deadly = dict(deadly or {})
        self.provenance = provenance
        self.break_at_submit = break_at_submit
        self.broken = False
        self.restarts = 0
        self.submitted = []
        self.in_flight = 0
        self.most_in_flight = 0
        self.capacity = 2

    def submit(self, items):
        if self.break_at_submit:
            self.break_at_submit -= 1
            raise BrokenProcessPool("broken before submit")
        keys = [key for key, _ in items]
        self.submitted.append(keys)
        self.in_flight += 1
        self.most_in_flight = max(self.most_in_flight, self.in_flight)
        future = Future()
        killer = next((k for k in keys if self.deadly.get(k, 0) > 0), None)
        if killer is not None or self.broken:
            if killer is not None:
                self.deadly[killer] -= 1
            future.set_exception(BrokenProcessPool("a worker was terminated"))
        else:
            future.set_result({"provenance": self.provenance,
                               "results": [(key, {"status": STATUS["ok"], "job": job})
                                           for key, job in items]})
        return future

    def wait_first(self, futures):
        self.in_flight -= len(futures)
        return futures

    def lost(self):
        self.broken = True

    def restart(self):
        self.broken = False
        self.restarts += 1


def run(backend, sizes, limit=4, retries=2):
    chunks, key = deque(), 0
    for size in sizes:
        chunks.append(executor._Chunk([(key + i, f"job{key + i}") for i in range(size)]))
        key += size
    messages = []
    results = dict(executor._run(backend, chunks, limit, retries, HERE, messages.append))
    return results, messages


def test_chunk_of_a_dead_worker_is_redone_entry_by_entry():
    backend = Scripted(deadly={4: 1})
    results, messages = run(backend, [3, 3, 3])
    assert sorted(results) == list(range(9))
    assert all(r["status"] == STATUS["ok"] for r in results.values())
    assert [results[k]["job"] for k in range(9)] == [f"job{k}" for k in range(9)]
    assert [3, 4, 5] in backend.submitted and [3] in backend.submitted  # split on retry
    assert backend.restarts == 1
    assert any("a worker died" in m and "resubmitting" in m for m in messages)


def test_entry_that_keeps_killing_its_worker_fails_alone():
    backend = Scripted(deadly={1: 99})
    results, _ = run(backend, [2, 2], retries=2)
    assert results[1]["status"] == STATUS["failed"]
    assert "died 3 times" in results[1]["message"]
    assert [results[k]["status"] for k in (0, 2, 3)] == [STATUS["ok"]] * 3
    assert backend.submitted.count([1]) == 2  # split after the first death, twice more


def test_pool_broken_at_submit_is_restarted():
    backend = Scripted(break_at_submit=1)
    results, _ = run(backend, [1, 1, 1])
    assert sorted(results) == [0, 1, 2] and backend.restarts == 1


def test_chunks_in_flight_stay_bounded():
    backend = Scripted()

    def wait_one(futures):  # finish one chunk at a time, so the bound is what limits
        backend.in_flight -= 1
        return futures[:1]

    backend.wait_first = wait_one
    results, _ = run(backend, [1] * 20, limit=3)
    assert len(results) == 20 and backend.most_in_flight == 3


def test_groups_are_submitted_in_order_and_never_share_a_chunk(monkeypatch):
    import contextlib

    backend = Scripted()
    monkeypatch.setattr(executor, "_backend",
                        contextlib.contextmanager(lambda *args: (yield backend)))
    monkeypatch.setattr(executor, "expected_cost", lambda cost: cost)
    costs = [5, 1, 9, 3, 7, 2, 8]
    groups = [1, 0, 1, 0, 0, 1, 2]
    results = dict(executor.map_entries([(c,) for c in costs], groups=groups, chunk_size=2,
                                        progress=False))
    assert sorted(results) == list(range(7))
    # Group 0 costliest first (7, 3, 1), then group 1 (9, 5, 2), then group 2; a chunk
    # stops where its group does.
    assert backend.submitted == [[4, 3], [1], [2, 0], [5], [6]]
    with pytest.raises(TableInputError, match="groups has 2 numbers for 7 jobs"):
        executor.map_entries([(c,) for c in costs], groups=[0, 1])


def test_each_entry_is_a_task_of_its_own_by_default(monkeypatch):
    """A task's results come back when all of its entries are done: one entry per task,
    so that a finished entry reaches the build's journal without waiting for others
    (chunks of 16 had held up to 15 finished solves per worker from a stopped build)."""
    import contextlib

    backend = Scripted()
    monkeypatch.setattr(executor, "_backend",
                        contextlib.contextmanager(lambda *args: (yield backend)))
    monkeypatch.setattr(executor, "expected_cost", lambda cost: cost)
    results = dict(executor.map_entries([(c,) for c in range(5000)], progress=False))
    assert sorted(results) == list(range(5000))
    assert all(len(keys) == 1 for keys in backend.submitted)
    assert backend.most_in_flight <= 2 * backend.capacity


def test_results_of_another_pbgrid_are_refused():
    backend = Scripted(provenance=("9.9", "other"))
    with pytest.raises(ExecutorError, match="install the same pbgrid on every worker"):
        run(backend, [1])


def test_a_task_error_that_is_not_a_dead_worker_stops_the_run():
    backend = Scripted()

    def failing(items):
        future = Future()
        future.set_exception(ModuleNotFoundError("No module named 'pbgrid'"))
        return future

    backend.submit = failing
    with pytest.raises(ExecutorError, match="No module named 'pbgrid'"):
        run(backend, [1])


@pytest.mark.parametrize("kwargs, words", [
    ({"workers": 0}, "workers = 0"),
    ({"scheduler": "tcp://x:1", "cluster": "local"}, "exclude each other"),
    ({"cluster": "slurm"}, "only cluster started here is 'local'"),
    ({"scheduler": "tcp://x:1", "workers": 2}, "not to a running scheduler"),
    ({"chunk_size": 0}, "chunk_size = 0"),
])
def test_bad_options_are_refused_at_the_call(kwargs, words):
    with pytest.raises(TableInputError, match=words):
        executor.map_entries([], **kwargs)


def test_expected_cost_ranks_the_expensive_entries_first():
    def cost(length, gap, angle=0.0, u0=2.0, accuracy=1e-3):
        return expected_cost(pbgrid.PlatePair(length, gap, angle),
                             pbgrid.ConstantPotential(u0), {"accuracy": accuracy})

    assert cost(10, 0.1) > cost(10, 1)
    assert cost(50, 1) > cost(10, 1)
    assert cost(10, 1, 90) > cost(10, 1, 0)
    assert cost(10, 1, u0=10) > cost(10, 1, u0=1)
    assert cost(10, 1, accuracy=1e-4) > cost(10, 1, accuracy=1e-3)


def test_compute_entry_records_failures_and_missed_accuracy():
    pair, surface = pbgrid.PlatePair(2.0, 2.0), pbgrid.ConstantPotential(2.0)
    failed = compute_entry(pair, surface, {"accuracy": 1e-2, "max_unknowns": 1000})
    assert failed["status"] == STATUS["failed"] and failed["unknowns"] == 0
    # Refused before any grid is built (pbgrid.budget.BudgetError, a ValueError).
    assert failed["message"].startswith("BudgetError: ")
    assert "more than max_unknowns = 1e+03" in failed["message"]
    # The four-grid ladder fits 20000 nodes; a fifth grid for 1e-6 would not.
    missed = compute_entry(pair, surface, {"accuracy": 1e-6, "max_unknowns": 20000})
    assert missed["status"] == STATUS["accuracy_not_met"]
    assert missed["error_estimate"] > 1e-6 * missed["F_total"] > 0
    assert "compute_force" in missed["message"]


def test_local_workers_get_one_thread_without_changing_this_process():
    """The workers start with NUMBA_NUM_THREADS=1, and this process's environment is
    left alone meanwhile: numba here rereads it when it compiles, and refuses once it
    differs from its running thread pool (a build followed by a compile had failed so)."""
    before = os.environ.get("NUMBA_NUM_THREADS")
    pool = executor._LocalPool(1)
    try:
        seen = pool._pool.submit(os.getenv, "NUMBA_NUM_THREADS").result(timeout=300)
        during = os.environ.get("NUMBA_NUM_THREADS")
    finally:
        pool.close(cancel=False)
    assert seen == "1" and during == before


@pytest.mark.slow
def test_local_dask_workers_get_one_thread_without_changing_this_process():
    pytest.importorskip("distributed")
    before = {k: os.environ.get(k) for k in executor.WORKER_ENVIRONMENT}
    backend = executor._Dask(None, 1, print)
    try:
        seen = backend.client.run(os.getenv, "NUMBA_NUM_THREADS")
        during = {k: os.environ.get(k) for k in executor.WORKER_ENVIRONMENT}
    finally:
        backend.close(cancel=False)
    assert list(seen.values()) == ["1"] and during == before


def test_at_most_one_pool_is_kept_idle(monkeypatch):
    """A run of another size parks its pool in place of the idle one, which stops: a
    session that changes its worker count keeps one set of idle workers, not one per
    size."""
    closed = []

    class Pool:
        broken = False

        def __init__(self, workers):
            self.capacity = workers

        def alive(self):
            return True

        def close(self, cancel):
            closed.append((self.capacity, cancel))

    monkeypatch.setattr(executor, "_LocalPool", Pool)
    monkeypatch.setattr(executor, "_IDLE_POOLS", {})
    for size in (1, 2, 2):
        with executor._backend(size, None, None, log=None):
            pass
    assert list(executor._IDLE_POOLS) == [2] and closed == [(1, False)]
    executor.close_idle_pools()
    assert executor._IDLE_POOLS == {} and closed == [(1, False), (2, False)]


def test_a_finished_runs_workers_serve_the_next_run_and_an_interrupted_runs_stop():
    """A finished run leaves its pool idle for the next run of the same size (a build and
    then its validation start their workers once); a run stopped part way kills its
    workers and keeps nothing."""
    pair = pbgrid.PlatePair(2.0, 1.0, 0.0)
    jobs = [(pair, pbgrid.ConstantPotential(u), {"accuracy": 1e-2, "max_unknowns": 20000})
            for u in (1.0, 2.0, 3.0)]
    executor.close_idle_pools()
    first = dict(executor.map_entries(jobs, workers=1, progress=False))
    pool = executor._IDLE_POOLS[1]
    pids = set(pool._pool._processes)
    second = dict(executor.map_entries(jobs, workers=1, progress=False))
    assert executor._IDLE_POOLS[1] is pool and set(pool._pool._processes) == pids
    assert [first[i]["F_total"] for i in range(3)] == [second[i]["F_total"] for i in range(3)]
    # A worker that died while idle: the next run starts new workers, and its entries
    # do not pay for the death.
    os.kill(next(iter(pids)), signal.SIGKILL)
    assert multiprocessing.connection.wait(
        [next(iter(pool._pool._processes.values())).sentinel], timeout=30)
    said = []
    third = dict(executor.map_entries(jobs, workers=1, progress=False, log=said.append))
    assert not said and [third[i]["F_total"] for i in range(3)] == [
        first[i]["F_total"] for i in range(3)]
    pool = executor._IDLE_POOLS[1]
    processes = list(pool._pool._processes.values())
    assert not pids & set(pool._pool._processes)
    run = executor.map_entries(jobs, workers=1, progress=False, chunk_size=1)
    next(run)
    run.close()
    assert 1 not in executor._IDLE_POOLS
    # A process's sentinel is ready once it has exited; is_alive can say a dead worker is
    # alive while the pool's own thread is reaping it.
    for process in processes:
        assert multiprocessing.connection.wait([process.sentinel], timeout=30)
    executor.close_idle_pools()


def test_the_memory_is_the_machines_or_its_containers_limit(monkeypatch, tmp_path):
    machine = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    v2, v1 = tmp_path / "memory.max", tmp_path / "limit_in_bytes"
    monkeypatch.setattr(executor, "CGROUP_LIMITS", (str(v2), str(v1)))
    assert executor.physical_memory() == machine            # neither file
    v2.write_text("max\n")
    v1.write_text(f"{machine * 4}\n")
    assert executor.physical_memory() == machine            # no limit, or a higher one
    v2.write_text(f"{2**30}\n")
    assert executor.physical_memory() == 2**30


def test_workers_whose_budgets_exceed_the_memory_are_warned_of(monkeypatch, tmp_path):
    """Each entry is held to its grid budget, but not several at once: a build whose
    workers at their budget could need more than the machine has says so first."""
    from pbgrid.budget import BYTES_PER_NODE
    from pbgrid.table.build import build_table
    from pbgrid.table.spec import parse_spec

    monkeypatch.setattr(executor, "physical_memory", lambda: 24 * 2**30)
    assert executor.memory_warning(2, 16_000_000, None) is None     # 9 GiB of 24
    monkeypatch.setattr(executor, "physical_memory", lambda: 8 * 2**30)
    line = executor.memory_warning(4, 16_000_000)
    assert line == ("warning: 4 workers at the grid budget of 16,000,000 nodes (about "
                    f"{16e6 * BYTES_PER_NODE / 2**30:.3g} GiB each) could need "
                    f"{4 * 16e6 * BYTES_PER_NODE / 2**30:.3g} GiB, more than this machine's "
                    "8 GiB; an entry whose worker runs out of memory is tried again alone "
                    "and then recorded as failed (fewer --workers or a smaller max_unknowns "
                    "avoid it)")
    assert executor.memory_warning(1, 16_000_000) is None
    assert executor.memory_warning(4, 16_000_000, scheduler="tcp://x:1") is None
    assert executor.memory_warning(1, 40_000_000, in_process=True) == (
        "warning: a solve at the grid budget of 40,000,000 nodes (about "
        f"{40e6 * BYTES_PER_NODE / 2**30:.3g} GiB) could need more than this machine's 8 "
        "GiB; the solves run in this command's own process, which the system would then "
        "stop (a smaller max_unknowns avoids it)")
    # Said once there is work to do, and once per process: a build's validation does not
    # say it again.
    monkeypatch.setattr(executor, "physical_memory", lambda: 2**20)
    monkeypatch.setattr(executor, "_WARNED", set())
    said = []
    spec = parse_spec('surface = "potential"\n[axes]\nlength = [2]\ngap = [2]\nangle = [0]\n'
                      'potential = [1]\n[solver]\naccuracy = 1e-2\nmax_unknowns = 20000\n')
    out = tmp_path / "t.nc"
    build_table(spec, out, workers=1, checkpoint=None, log=said.append, progress=False)
    warned = [line for line in said if line.startswith("warning: ")]
    assert len(warned) == 1 and warned[0].startswith(
        "warning: 1 worker at the grid budget of 20,000 nodes")
    executor.warn_memory(said.append, 1, 20000)
    assert said.count(warned[0]) == 1
    said.clear()
    executor._WARNED.clear()
    build_table(spec, out, workers=1, checkpoint=None, log=said.append, progress=False)
    assert said and not any(line.startswith("warning: ") for line in said)   # nothing to do
    executor.warn_memory(said.append, 3, 20000)
    assert said[-1].startswith("warning: 3 workers at the grid budget of 20,000 nodes")


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"   # a zombie has ended
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux's parent-death signal")
def test_idle_workers_end_with_their_parent_however_it_ends(tmp_path):
    """A parent killed outright (SIGKILL, the system out of memory) takes its idle
    workers with it; they held their task queue open themselves and waited for ever."""
    script = tmp_path / "idle.py"
    script.write_text(textwrap.dedent("""\
        import time
        import pbgrid
        from pbgrid.table import executor
        if __name__ == "__main__":
            jobs = [(pbgrid.PlatePair(2.0, 1.0, 0.0), pbgrid.ConstantPotential(1.0),
                     {"accuracy": 1e-2, "max_unknowns": 20000})]
            dict(executor.map_entries(jobs, workers=1, progress=False))
            print(*executor._IDLE_POOLS[1]._pool._processes, flush=True)
            time.sleep(300)
        """))
    process = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                               text=True)
    try:
        pids = [int(word) for word in process.stdout.readline().split()]
        assert pids and all(_running(pid) for pid in pids)
    finally:
        process.kill()
        process.wait()
    deadline = time.monotonic() + 30
    while any(_running(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_running(pid) for pid in pids)

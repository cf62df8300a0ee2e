"""`pbgrid bench`: the runner writes every suite's JSON in the documented schema, a summary
and plots. Figures are never asserted (the machine is shared); only that they exist,
parse and follow `pbgrid.bench.schema`."""

import copy
import json

import pytest

from pbgrid.bench import sample
from pbgrid.bench.schema import SCHEMA_VERSION, SUITES, check, check_file
from pbgrid.cli import main

from measure import load_script


def benchmark_script(name: str):
    """The module of benchmarks/NAME.py."""
    return load_script(f"benchmarks/{name}.py")


@pytest.fixture(scope="module")
def bench_out(tmp_path_factory):
    """One tiny run of every suite (the tests' level: tiny grids, one worker)."""
    out = tmp_path_factory.mktemp("bench")
    assert main(["bench", "--quick", "--tiny", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("suite", SUITES)
@pytest.mark.slow
def test_suite_json_follows_the_schema(bench_out, suite):
    path = bench_out / f"{suite}.json"
    data = json.loads(path.read_text())
    assert data["schema_version"] == SCHEMA_VERSION and data["suite"] == suite
    assert data["status"] == "ok", data.get("error")
    assert data["level"] == "tiny"
    assert check_file(path) == []


@pytest.mark.slow
def test_summary_and_plots_written(bench_out):
    text = (bench_out / "summary.md").read_text()
    for title in ("Solvers", "compute_force", "Table builds", "Lookups"):
        assert title in text
    pytest.importorskip("matplotlib")
    for name in ("solver_time.png", "lookup_throughput.png", "entry_cost.png"):
        assert (bench_out / name).stat().st_size > 0


@pytest.mark.slow
def test_solver_methods_agree_on_each_grid(bench_out):
    """Every method that ran solved the same discrete equations as FAS."""
    sizes = json.loads((bench_out / "solver.json").read_text())["results"]["sizes"]
    assert len(sizes) >= 4
    for size in sizes:
        for name, rec in size["methods"].items():
            if "max_diff_vs_fas" in rec:
                assert rec["max_diff_vs_fas"] < 1e-3, (name, size["spacing"])


@pytest.mark.slow
def test_checker_finds_departures(bench_out):
    """The checker is not a rubber stamp: each kind of damage is named."""
    good = json.loads((bench_out / "solver.json").read_text())
    bad = copy.deepcopy(good)
    bad["schema_version"] = 0
    assert any("schema_version" in p for p in check(bad))
    bad = copy.deepcopy(good)
    del bad["results"]["sizes"][1:]
    assert any("at least 4" in p for p in check(bad))
    bad = copy.deepcopy(good)
    del bad["results"]["sizes"][0]["methods"]["fas"]["best_seconds"]
    assert any("best_seconds" in p for p in check(bad))
    bad = copy.deepcopy(good)
    del bad["environment"]["cpu_count"]
    assert any("cpu_count" in p for p in check(bad))
    lookups = json.loads((bench_out / "lookups.json").read_text())
    del lookups["results"]["interpolation_error"]["F_total_relative_error"]["p90"]
    assert any("p90" in p for p in check(lookups))


def test_sample_is_fixed():
    """The seeded sample: 40 constant-potential then 20 constant-charge entries in the
    documented ranges, the same on every call; entry 0 as an independent implementation
    of the same generator printed it."""
    entries = sample.sample()
    assert entries == sample.sample()
    assert [e["kind"] for e in entries] == ["potential"] * 40 + ["charge"] * 20
    assert sample.label(entries[0]) == "L 11.3 D 0.124 178 deg u0 4.97"
    for e in entries:
        assert 2 <= e["length"] <= 50 and 0.1 <= e["gap"] <= 10 and 0 <= e["angle"] <= 180
        if e["kind"] == "potential":
            assert 1 <= e["potential"] <= 8 and e["thickness"] == 0
        else:
            assert 0.5 <= e["charge"] <= 100
            assert (e["thickness"] > 0) == (e["index"] >= 50)


@pytest.mark.slow
def test_the_lookup_floor_benchmark_meets_the_targets_on_its_refined_grid(tmp_path):
    """benchmarks/bench_lookup_floor.py (docs/lookup.md, Speed): its minimal lookup on
    the refined grid meets the default table's targets on the stored validation, on the
    table's own nodes it does not, and every row is timed. Figures are not asserted."""
    module = benchmark_script("bench_lookup_floor")
    out = tmp_path / "floor.json"
    assert module.main(["--queries", "2000", "--repeats", "1", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    fine, nodes = data["accuracy"]["fine"], data["accuracy"]["nodes"]
    assert fine["solved"] >= 900 and fine["met"] and not nodes["met"]
    assert fine["F_total_max_of_target"] <= 1.0 and fine["F_total_median_relative"] <= 1e-3
    assert fine["x_center_max_of_length"] <= 1e-2
    assert nodes["F_total_max_of_target"] > 1.0
    assert {r["label"] for r in data["rows"]} >= {"pbgrid lookup", "minimal, fine grid",
                                                  "scipy RGI linear"}
    assert all(r["queries_per_second"] > 0 for r in data["rows"])


@pytest.mark.slow
def test_the_force_parts_benchmark_counts_each_call_once(tmp_path):
    """benchmarks/bench_force_parts.py: the parts of a constant-charge force are timed,
    a kernel called only while the levels are built (the transfer weights' sums) counts
    for the levels, not for itself, the untimed rest is a fraction of the total, and the
    functions it wrapped are put back."""
    import numba

    import pbgrid.refine
    import pbgrid.solver
    from pbgrid._kernels import accel, stencil, transfer

    module = benchmark_script("bench_force_parts")

    def functions():
        found = {(m.__name__, n): getattr(m, n) for m in (stencil, transfer, accel)
                 for n in dir(m) if hasattr(getattr(m, n), "py_func")}
        found.update({(m.__name__, n): getattr(m, n) for m, n in (
            (pbgrid.solver, "_levels"), (pbgrid.solver, "_solution"),
            (pbgrid.refine, "_plan"), (pbgrid.refine, "midplane_force"))})
        return found

    before, threads = functions(), numba.get_num_threads()
    out = tmp_path / "parts.json"
    assert module.main(["--repeats", "1", "--only", "1", "--out", str(out)]) == 0
    # Every wrapped function is the original again, and the thread count what it was.
    after = functions()
    assert after.keys() == before.keys()
    assert all(after[key] is before[key] for key in before)
    assert numba.get_num_threads() == threads
    (case,) = json.loads(out.read_text())["cases"]
    parts = case["parts"]
    assert case["kind"] == "charge" and case["total_ms_mean"] > 0
    assert {"levels", "solution", "plan", "midplane", "stencil.smooth_lines_serial",
            "stencil.relax_rows", "other"} <= set(parts)
    assert "transfer.weight_sums_at" not in parts
    assert all(0.0 <= part["share"] < 1.0 for name, part in parts.items() if name != "other")
    assert -0.01 < parts["other"]["share"] < 0.5
    assert parts["levels"]["calls"] >= 3


@pytest.mark.slow
def test_the_serial_drivers_benchmark_times_every_pair(tmp_path):
    """benchmarks/bench_serial_drivers.py times each threaded driver and its serial twin
    on the first command's finest grid, and leaves numba's thread count as it found it.
    Figures are not asserted."""
    import numba

    module = benchmark_script("bench_serial_drivers")
    out = tmp_path / "drivers.json"
    threads = numba.get_num_threads()
    assert module.main(["--repeats", "2", "--out", str(out)]) == 0
    assert numba.get_num_threads() == threads
    data = json.loads(out.read_text())
    assert data["grid"] == [609, 289] and data["numba_threads"] == 1
    assert [r["kernel"] for r in data["rows"]] == [
        "line smoother (one alternation)", "residual", "operator", "restriction",
        "prolongation"]
    assert all(r["threaded_ms"] > 0 and r["serial_ms"] > 0 for r in data["rows"])


def test_a_running_childs_cpu_counts_as_this_processs_own():
    """`OtherLoad` subtracts this process's CPU time, its running children's included: a
    table build's idle worker pool outlives the timed block, and os.times() counts a
    child only once it has been waited for (the tables suite had reported its own
    workers as other load)."""
    import subprocess
    import sys
    import time

    from pbgrid.bench import harness

    before = harness._own_cpu_seconds()
    spin = ("import time\nt = time.process_time()\n"
            "while time.process_time() - t < 0.6:\n    pass\ntime.sleep(30)\n")
    child = subprocess.Popen([sys.executable, "-c", spin])
    try:
        deadline = time.monotonic() + 30.0
        while harness._live_descendants() < 0.5 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert child.poll() is None       # still running: os.times() does not count it
        assert harness._own_cpu_seconds() - before >= 0.5
    finally:
        child.kill()
        child.wait()

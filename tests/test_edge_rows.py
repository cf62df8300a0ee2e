"""The inputs at the edges of the physical range, each on the command line as a user types it.

Every row gives the right answer or a one-line refusal (exit status 2) that names the
input, the valid range or what fits, and the option; each test measures the memory the
row takes (tracemalloc: numpy registers its buffers with it) and the processor time it
uses, against the bounds of 3 GB and 30 s (processor time rather than wall time, which
the machine's load decides; the wall times of a quiet machine are printed by
benchmarks/limits/rows.py). Other rows of the same table are tested where their
code lives: the Python API's type errors (tests/test_force.py), the plot's legend
(tests/test_cli.py::test_plot_legend_shows_the_reported_force), the unit conversions
(tests/test_units.py) and ``pbgrid bench`` (tests/test_cli.py::test_bench_*).
"""

import json
import math
import time
import tracemalloc

import pytest

import pbgrid
from pbgrid.cli import main

# What a refusal may allocate: estimates on a few thousand points, never a grid.
REFUSAL_BYTES = 20e6
# Every row's bounds: 30 s of processor time (all threads) and 3 GB.
ROW_SECONDS = 30.0
ROW_BYTES = 3e9


@pytest.fixture(scope="module", autouse=True)
def compiled():
    """One small solve first, so that no row's time includes loading numba's kernels."""
    pbgrid.solve(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(2.0), spacing=0.5)


def measured(capsys, args):
    """(exit status, stdout, stderr, peak traced bytes) of ``pbgrid force ARGS``, which
    must stay within the rows' bounds of processor time and memory."""
    tracemalloc.start()
    start = time.process_time()
    try:
        code = main(["force", *args.split()])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    used = time.process_time() - start
    assert used < ROW_SECONDS and peak < ROW_BYTES, (args, used, peak)
    out, err = capsys.readouterr()
    return code, out, err, peak


@pytest.mark.parametrize("args, needles", [
    # 45 s and 10.4 GB, then a MemoryError; 1e7-1e9 failed at once the same way.
    ("--length 1e6 --gap 1 --potential 4",
     ["length = 1e+06 needs about", "length up to about", "--max-unknowns"]),
    ("--length 1e9 --gap 1 --potential 4", ["length = 1e+09 needs about", "--max-unknowns"]),
    # exit 0 with F_total 4.4e20; now outside the potential range, even for one grid.
    ("--length 10 --gap 1 --potential 100 --spacing 0.125",
     ["potential u0 = 100 (--potential)", "|u0| <= 10"]),
    # MemoryError for 40.9 GiB; 880 TiB; numpy's "Maximum allowed size exceeded"; 140 s.
    ("--length 10 --gap 1 --potential 40", ["potential u0 = 40 (--potential)", "|u0| <= 10"]),
    ("--length 10 --gap 1 --potential 60", ["potential u0 = 60 (--potential)", "|u0| <= 10"]),
    ("--length 10 --gap 1 --potential 100", ["potential u0 = 100 (--potential)", "|u0| <= 10"]),
    ("--length 10 --gap 1 --potential 20", ["potential u0 = 20 (--potential)", "|u0| <= 10"]),
    ("--length 10 --gap 1 --charge 300", ["charge s = 300 (--charge)", "|s| <= 100"]),
    # A max_unknowns message naming a Python-only parameter; 44 s and 2.5 GB.
    ("--length 0.01 --gap 1 --potential 4", ["length = 0.01 (--length)", "length >= 0.5"]),
    ("--length 0.1 --gap 1 --potential 4", ["length = 0.1 (--length)", "length >= 0.5"]),
    # A budget too small for the first ladder: the option that raises it.
    ("--length 10 --gap 1 --potential 4 --max-unknowns 5000",
     ["max_unknowns = 5e+03", "--max-unknowns"]),
])
def test_refused_in_one_line_before_any_grid(capsys, args, needles):
    code, out, err, peak = measured(capsys, args)
    assert code == 2 and out == "" and err.count("\n") == 1 and err.startswith("pbgrid: error:")
    for needle in needles:
        assert needle in err
    assert "Traceback" not in err and peak < REFUSAL_BYTES


@pytest.mark.parametrize("gap", ["1e6", "1000"])
def test_far_apart_is_zero_without_a_grid(capsys, gap):
    """Gap 1e6 took 116 s and 9.4 GB for a max_unknowns message; gap 1000 28 s, 2.7 GB
    and a relative error of 1. exp(-800) is below the smallest float: 0, exactly."""
    code, out, err, peak = measured(capsys, f"--length 10 --gap {gap} --potential 4 --json")
    record = json.loads(out)
    assert code == 0 and err == ""
    assert record["F_total"] == 0.0 and record["error_estimate"] == 0.0
    assert record["moment"] == 0.0 and record["unknowns"] == 0 and peak < REFUSAL_BYTES


def test_uncharged_plates_have_zero_force_and_moment(capsys):
    """``--potential 0`` printed ``moment n/a`` (JSON null): a zero force has moment 0;
    only its line of action is undefined."""
    code, out, err, peak = measured(capsys, "--length 10 --gap 1 --angle 30 --potential 0 --json")
    record = json.loads(out)
    assert code == 0 and record["F_total"] == 0.0 and record["moment"] == 0.0
    assert record["unknowns"] == 0 and peak < REFUSAL_BYTES


def test_zero_force_moment_in_the_api():
    f = pbgrid.compute_force(pbgrid.PlatePair(4.0, 1.0, 30.0), pbgrid.ConstantCharge(0.0))
    assert (f.total, f.moment, f.error_estimate) == (0.0, 0.0, 0.0) and math.isnan(f.x_center)


@pytest.mark.slow
def test_gap_50_keeps_its_osmotic_part(capsys):
    """Gap 50 gave F_osmotic exactly 0 ("100 % Maxwell"), 60x too small under a claimed
    1e-4: 2 (cosh u - 1) cancels below u ~ 1e-8. Now the far field (no grid across the
    gap): a positive osmotic part, and two accuracies agree within their estimates."""
    code, out, _, _ = measured(capsys, "--length 10 --gap 50 --potential 4 --json")
    record = json.loads(out)
    assert code == 0
    total, osmotic = record["F_total"], record["F_osmotic"]
    assert 0.0 < osmotic < total < 1e-18
    # The superposed mid-plane traction 4 phi^2 + 4 phi'^2 of a plate 25 Debye lengths
    # away: far from it phi ~ exp(-r) / sqrt(r), so dphi/dx ~ -phi x / r with |x / r| < 1,
    # and the osmotic part is the larger one (the old form gave exactly 0 here).
    assert osmotic > 0.5 * total
    finer = pbgrid.compute_force(pbgrid.PlatePair(10.0, 50.0), pbgrid.ConstantPotential(4.0),
                                 accuracy=1e-4)
    assert abs(finer.total - total) <= finer.error_estimate + record["error_estimate"]


@pytest.mark.slow
@pytest.mark.parametrize("args", [
    # The largest potential at an angle (the screening layer across inclined grid lines)
    # and the shortest plate (cells of length/16 over the whole box): the costliest
    # corners of the stated ranges, once 165 s and 169 s on a loaded machine.
    "--length 10 --gap 1 --angle 30 --potential 10 --json",
    "--length 0.5 --gap 1 --potential 4 --json",
])
def test_corners_of_the_ranges_meet_the_accuracy_in_bounds(capsys, args):
    code, out, err, _ = measured(capsys, args)
    record = json.loads(out)
    assert code == 0 and err == ""
    assert 0.0 < record["error_estimate"] <= 1e-3 * record["F_total"]

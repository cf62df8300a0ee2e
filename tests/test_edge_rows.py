"""The inputs at the edges of the physical range, each on the command line as a user types it.

Every row gives the right answer or a one-line refusal (exit status 2) that names the
input, the valid range or what fits, and the option; each test measures the memory the
row takes (tracemalloc: numpy registers its buffers with it) and bounds the work by the
grid it builds (the wall times are printed by benchmarks/limits/rows.py, not asserted:
the machine's load decides them). Other rows of the same table are tested where their
code lives: the Python API's type errors (tests/test_force.py), the plot's legend
(tests/test_cli.py::test_plot_legend_shows_the_reported_force), the unit conversions
(tests/test_units.py) and ``pbgrid bench`` (tests/test_cli.py::test_bench_*).
"""

import json
import math
import tracemalloc

import pytest

import pbgrid
from pbgrid.cli import main

# What a refusal may allocate: estimates on a few thousand points, never a grid.
REFUSAL_BYTES = 20e6


def measured(capsys, args):
    """(exit status, stdout, stderr, peak traced bytes) of ``pbgrid force ARGS``."""
    tracemalloc.start()
    try:
        code = main(["force", *args.split()])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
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
    tracemalloc.start()
    try:
        code = main(["force", "--length", "10", "--gap", "50", "--potential", "4", "--json"])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    record = json.loads(capsys.readouterr().out)
    assert code == 0 and peak < 3 * 2**30
    total, osmotic = record["F_total"], record["F_osmotic"]
    assert 0.0 < osmotic < total < 1e-18
    # The superposed mid-plane traction 4 phi^2 + 4 phi'^2 of a plate 25 Debye lengths
    # away: far from it phi ~ exp(-r) / sqrt(r), so dphi/dx ~ -phi x / r with |x / r| < 1,
    # and the osmotic part is the larger one (the old form gave exactly 0 here).
    assert osmotic > 0.5 * total
    finer = pbgrid.compute_force(pbgrid.PlatePair(10.0, 50.0), pbgrid.ConstantPotential(4.0),
                                 accuracy=1e-4)
    assert abs(finer.total - total) <= finer.error_estimate + record["error_estimate"]

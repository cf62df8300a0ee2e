"""The cost of a computation from its geometry, and refusals before any allocation."""

import tracemalloc

import pytest

import pbgrid
from pbgrid import budget
from pbgrid.cli import main
from pbgrid.grid import make_coordinates


@pytest.mark.parametrize("L, D, angle, t, h, fine, tips", [
    (10.0, 1.0, 0.0, 0.0, 0.125, None, False),
    (10.0, 1.0, 30.0, 0.0, 0.0625, None, False),
    (2.0, 0.1, 90.0, 0.0, 0.03125, 0.0125, False),
    (3.0, 0.5, 60.0, 0.2, 0.0625, None, False),
    (50.0, 0.1, 0.0, 0.0, 0.25, 0.0125, False),
    (10.0, 1.0, 30.0, 0.0, 0.125, 0.019, True),
    (10.0, 20.0, 0.0, 0.0, 0.25, None, False),
    (10.0, 1.0, 0.0, 0.0, 0.25, 1e-4, False),
])
def test_line_counts_match_the_grid(L, D, angle, t, h, fine, tips):
    """The estimate integrates the same cell sizes as make_coordinates, on a few thousand
    points; it is within one padding block of the true count on every axis."""
    pair = pbgrid.PlatePair(L, D, angle, t)
    nx, ny = budget.count_lines(pair, h, fine=fine, neumann=tips)
    grid = make_coordinates(pair, h, 7.0, fine, neumann=tips)
    assert 0.85 <= nx * ny / grid.nodes <= 1.1
    assert abs(nx - grid.x.size) <= 16 and abs(ny - grid.y.size) <= 16


@pytest.mark.parametrize("pair, surface, needle", [
    (pbgrid.PlatePair(1e6, 1.0), pbgrid.ConstantPotential(4.0), "length = 1e+06 needs"),
    (pbgrid.PlatePair(1e9, 1.0), pbgrid.ConstantPotential(4.0), "length = 1e+09 needs"),
    (pbgrid.PlatePair(0.01, 1.0), pbgrid.ConstantPotential(4.0), "length = 0.01 needs"),
    (pbgrid.PlatePair(10.0, 1.0), pbgrid.ConstantPotential(40.0), "|potential| = 40 needs"),
    (pbgrid.PlatePair(10.0, 1.0), pbgrid.ConstantPotential(700.0), "|potential| = 700 needs"),
    (pbgrid.PlatePair(10.0, 1.0, 30.0), pbgrid.ConstantCharge(1e6), "charge s = 1e+06"),
])
def test_compute_force_refuses_before_allocating(pair, surface, needle):
    """One line naming the input, what fits and how to raise the budget, with a few MB
    of memory (the count integrates cell sizes; no grid line is built)."""
    tracemalloc.start()
    with pytest.raises(budget.BudgetError) as info:
        # Potentials and charges this large are outside the stated ranges
        # (pbgrid.ranges); past that check the budget still refuses them.
        pbgrid.compute_force(pair, surface, check_ranges=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    message = str(info.value)
    assert needle in message and "max_unknowns" in message and "\n" not in message
    assert "fits" in message
    assert peak < 20e6
    assert isinstance(info.value, ValueError)


def test_nothing_stands_out():
    """A budget too small for an ordinary plate names no input."""
    with pytest.raises(budget.BudgetError, match="^the grid needs about"):
        pbgrid.compute_force(pbgrid.PlatePair(10.0, 1.0), pbgrid.ConstantPotential(4.0),
                             max_unknowns=2000)


def test_solve_refuses_a_grid_too_fine_before_allocating():
    tracemalloc.start()
    with pytest.raises(budget.BudgetError, match=r"spacing = 0.0005 needs .* spacing down "
                                                 r"to about .* fits; a single solve"):
        pbgrid.solve(pbgrid.PlatePair(100.0, 1.0), pbgrid.ConstantPotential(4.0),
                     spacing=0.0005)
    assert tracemalloc.get_traced_memory()[1] < 20e6
    tracemalloc.stop()


@pytest.mark.parametrize("spacing", [1e-7, pytest.param(1e-300, marks=pytest.mark.slow)])
def test_a_given_spacing_far_too_fine_is_coarsened_without_building_its_lines(spacing,
                                                                             monkeypatch):
    """compute_force makes a given spacing coarser until its ladder fits; the doublings
    far over the budget are made on the line count, so the grids it builds stay near the
    budget (it built the lines at the given spacing first: about 10 GB at 1e-7)."""
    from pbgrid import refine

    built = []
    real = refine.ladder_coordinates

    def spy(pair, surface, h, *args, **kw):
        built.append(h)
        return real(pair, surface, h, *args, **kw)

    monkeypatch.setattr(refine, "ladder_coordinates", spy)
    got = pbgrid.compute_force(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(2.0),
                               spacing=spacing, accuracy=0.05, max_unknowns=50_000)
    assert got.unknowns <= 50_000
    # No grid was built below a spacing of 1e-3: a few thousand lines per axis at most.
    assert min(built) > 1e-3


def test_the_doublings_made_on_the_line_count_are_those_the_grids_make(monkeypatch):
    """Where building the lines is affordable, the start (and so the force) is the one
    that doubling on the grids alone reaches."""
    from pbgrid import refine

    pair, surface = pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(2.0)
    args = dict(spacing=1e-4, accuracy=0.05, max_unknowns=50_000)
    counted = pbgrid.compute_force(pair, surface, **args)
    monkeypatch.setattr(refine, "FAR_OVER_BUDGET", float("inf"))
    built = pbgrid.compute_force(pair, surface, **args)
    assert (counted.total, counted.spacing, counted.unknowns) == (built.total, built.spacing,
                                                                  built.unknowns)


def test_ladder_plan_starts_coarser_within_the_budget():
    """A long plate whose default first ladder does not fit starts from a coarser grid
    (as compute_force always did), and the estimate then fits."""
    pair, surface = pbgrid.PlatePair(5000.0, 1.0), pbgrid.ConstantPotential(4.0)
    h0, _ = budget.ladder_start(pair, surface)
    assert budget.ladder_plan(pair, surface, max_unknowns=10**12)[0] == h0
    h, fine, est = budget.ladder_plan(pair, surface, max_unknowns=16_000_000)
    assert h == 2 * h0 and est.nodes <= 16_000_000
    assert fine <= h


@pytest.mark.slow
def test_memory_estimate_bounds_a_measured_solve():
    """BYTES_PER_NODE (the budget's memory figure) is at least what a solve's hierarchy
    takes per finest node, measured with tracemalloc."""
    pair, surface = pbgrid.PlatePair(10.0, 1.0), pbgrid.ConstantPotential(4.0)
    # Compile (and fill every lazily built cache) outside the measurement.
    pbgrid.solve(pair, surface, spacing=1 / 32)
    tracemalloc.start()
    sol = pbgrid.solve(pair, surface, spacing=1 / 32)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    nodes = sol.grid.x.size * sol.grid.y.size
    per_node = peak / nodes
    assert 200 < per_node <= budget.BYTES_PER_NODE
    est = budget.solve_estimate(pair, surface, 1 / 32)
    assert est.nodes == pytest.approx(nodes, rel=0.15)


def run(capsys, *args):
    code = main(["force", *args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("args, needle", [
    (["--length", "1e6", "--gap", "1", "--potential", "4"], "length = 1e+06 needs"),
    (["--length", "1000", "--gap", "0.05", "--angle", "90", "--potential", "4"],
     "length = 1000 needs"),
    (["--length", "10", "--gap", "1", "--potential", "4", "--max-unknowns", "2000"],
     "more than max_unknowns = 2e+03"),
    (["--length", "100", "--gap", "1", "--potential", "4", "--spacing", "0.001"],
     "spacing = 0.001 needs"),
    (["--length", "10", "--gap", "1", "--potential", "4", "--max-unknowns", "12.5"],
     "--max-unknowns 12.5 must be a whole number"),
])
def test_command_line_budget(capsys, args, needle):
    code, out, err = run(capsys, *args)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_help_states_the_budget(capsys):
    assert main(["force", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--max-unknowns" in out and "1.6e+07" in out

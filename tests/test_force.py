"""Force on plate 1: mid-plane vs contour, exact limits, symmetry, honest error estimates."""

import warnings

import numpy as np
import pytest

import pbgrid
from pbgrid import gallery
from pbgrid.refine import extrapolate
from pbgrid.settings import NUMERICS


CONFIGS = [  # length, gap, angle, u0
    (2.0, 1.0, 0.0, 4.0),
    (2.0, 0.5, 30.0, 2.0),
    (3.0, 0.25, 60.0, 4.0),
    (2.0, 3.0, 90.0, 6.0),
]


def rectangles(pair, h):
    xmin, xmax, ymin, ymax = pair.bounds
    yield (xmin - 1.0, xmax + 1.0, 0.0, ymax + 1.0), 0.05              # on the mid-plane
    if ymin / 2.0 < ymin - 1.2 * h:                                    # room between plates
        yield (xmin - 0.5, xmax + 2.0, ymin / 2.0, ymax + 0.5), 0.05
    # Tight: close to the singular plate ends, where the contour's own differences are
    # least accurate.
    yield (xmin - 3 * h, xmax + 3 * h, max(0.0, ymin - 3 * h), ymax + 3 * h), 0.10


@pytest.mark.parametrize("config", CONFIGS[:1] + [pytest.param(c, marks=pytest.mark.slow)
                                                  for c in CONFIGS[1:]])
def test_midplane_force_equals_contour_force(config):
    """Both integrals of the divergence-free stress agree within their discretisation error."""
    L, D, angle, u0 = config
    pair = pbgrid.PlatePair(L, D, angle)
    sols = [pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=h, rtol=1e-6)
            for h in (1 / 32, 1 / 64)]
    mid = [pbgrid.midplane_force(s) for s in sols]
    for rect, bound in rectangles(pair, 1 / 16):
        cont = [pbgrid.contour_force(s, rect) for s in sols]
        discretisation = abs(mid[1].total - mid[0].total) + abs(cont[1].fy - cont[0].fy)
        assert abs(cont[1].fy - mid[1].total) <= discretisation + 1e-9
        assert abs(cont[1].fy - mid[1].total) <= bound * mid[1].total
        # Mirror symmetry makes the force normal to the mid-plane.
        assert abs(cont[1].fx) <= bound * mid[1].total
        # Same moment about the centroid from the contour.
        assert abs(cont[1].moment - mid[1].moment) <= 0.05 * abs(mid[1].total) * L + 1e-9


def test_contour_rejects_bad_rectangles():
    sol = pbgrid.solve(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(1.0), spacing=1 / 8)
    with pytest.raises(ValueError, match="must enclose plate 1"):
        pbgrid.contour_force(sol, (0.5, 3.0, 0.0, 2.0))          # cuts through the plate
    with pytest.raises(ValueError, match="must lie inside the box"):
        pbgrid.contour_force(sol, (-100.0, 3.0, 0.0, 2.0))
    with pytest.raises(TypeError, match="rectangle must be"):
        pbgrid.contour_force(sol, "everything")


@pytest.mark.slow
def test_long_parallel_plates_tend_to_langmuir_pressure():
    """F_total / L -> P, and F_total - L P (the two ends) stays bounded as L grows. The
    estimates are honest against the exact pressure: differencing L and 2 L leaves
    (F(2 L) - F(L)) / L - P, the ends' change over L, within the two estimates over L."""
    u0, gap = 4.0, 1.0
    P = gallery.parallel_plates_pressure(gap, u0)
    ends, forces = [], []
    for L in (5.0, 10.0, 20.0, 40.0):
        f = pbgrid.compute_force(pbgrid.PlatePair(L, gap), pbgrid.ConstantPotential(u0),
                                 accuracy=3e-3)
        ends.append(f.total - L * P)
        forces.append(f)
        assert f.osmotic < f.total
    for L, short, long in zip((5.0, 10.0, 20.0), forces, forces[1:]):
        bound = (short.error_estimate + long.error_estimate) / L
        assert abs((long.total - short.total) / L - P) <= bound
    ends = np.array(ends)
    assert np.all(ends > 0)                               # the ends add repulsion
    assert ends.max() - ends.min() < 0.05 * ends.mean()   # and do not grow with L
    # F/L approaches P like 1/L.
    assert abs(ends[-1] / 40.0) < 0.02 * P


@pytest.mark.parametrize("u0", [2.0, -2.0])
def test_parallel_plates_have_no_moment(u0):
    sol = pbgrid.solve(pbgrid.PlatePair(3.0, 0.5), pbgrid.ConstantPotential(u0), spacing=1 / 16,
                       rtol=1e-8)
    f = pbgrid.midplane_force(sol)
    assert f.x_center == pytest.approx(1.5, abs=1e-10)
    assert abs(f.moment) < 1e-9 * f.total
    # The field itself is symmetric about the plates' centre.
    u = sol.potential
    xs = u.x.values[(u.x.values > -2) & (u.x.values < 5)]
    np.testing.assert_allclose(u.sel(x=xs).values, u.sel(x=3.0 - xs, method="nearest").values,
                               atol=1e-7)


def test_sign_of_potential_does_not_change_force():
    pair = pbgrid.PlatePair(2.0, 0.5, 40.0)
    a = pbgrid.midplane_force(pbgrid.solve(pair, pbgrid.ConstantPotential(3.0), spacing=1 / 16))
    b = pbgrid.midplane_force(pbgrid.solve(pair, pbgrid.ConstantPotential(-3.0), spacing=1 / 16))
    for name in ("total", "osmotic", "maxwell", "x_center", "moment"):
        assert getattr(a, name) == pytest.approx(getattr(b, name), rel=1e-9)


def test_inclined_plates_push_their_near_ends_apart():
    """The traction is largest near the narrow end, so the line of action lies between the
    near end and the centroid and the moment is clockwise (it opens the V further)."""
    pair = pbgrid.PlatePair(4.0, 0.5, 30.0)
    f = pbgrid.midplane_force(pbgrid.solve(pair, pbgrid.ConstantPotential(4.0), spacing=1 / 16))
    assert 0 < f.x_center < pair.centroid[0]
    assert f.moment < 0
    assert 0 < f.maxwell < f.total


def test_extrapolation_model_is_exact_for_its_model():
    hs = [0.25, 0.125, 0.0625]
    values = [3.0 + 2.0 * h - 5.0 * h**2 for h in hs]
    assert extrapolate(hs, values) == pytest.approx(3.0, rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("config", CONFIGS)
def test_error_estimate_is_honest(config):
    """A loose request's true error (against a much finer computation) is within 2x its
    estimate."""
    L, D, angle, u0 = config
    pair, surface = pbgrid.PlatePair(L, D, angle), pbgrid.ConstantPotential(u0)
    loose = pbgrid.compute_force(pair, surface, accuracy=2e-2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)    # may stop at the grid budget
        fine = pbgrid.compute_force(pair, surface, accuracy=1e-7, atol=0.0,
                                     max_unknowns=2_500_000)
    assert fine.spacing <= loose.spacing / 2
    assert fine.error_estimate < loose.error_estimate
    assert abs(loose.total - fine.total) <= 2.0 * loose.error_estimate + fine.error_estimate


def test_compute_force_bad_input():
    pair, surface = pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(1.0)
    with pytest.raises(ValueError, match="accuracy = 0 must be > 0"):
        pbgrid.compute_force(pair, surface, accuracy=0.0)
    with pytest.raises(ValueError, match="more than max_unknowns = 1e\\+03"):
        pbgrid.compute_force(pair, surface, max_unknowns=1000)
    with pytest.raises(TypeError, match="surface must be pbgrid.ConstantPotential"):
        pbgrid.compute_force(pair, 1.0)
    # Refused before the ladder (a spacing the hierarchy cannot coarsen had been an
    # IndexError from inside multigrid).
    with pytest.raises(ValueError, match="spacing = 1 is too coarse for this plate; give "
                                         "at most 0.5"):
        pbgrid.compute_force(pair, surface, spacing=1.0)
    with pytest.raises(TypeError, match="margin must be a real number, got '8'"):
        pbgrid.compute_force(pair, surface, margin="8")
    with pytest.raises(TypeError, match="crop must be True or False, got 'no'"):
        pbgrid.compute_force(pair, surface, crop="no")
    # Also where no grid is solved (the far field from gap 12 or so).
    with pytest.raises(ValueError, match="rtol = -1 must be > 0"):
        pbgrid.compute_force(pbgrid.PlatePair(2.0, 20.0), surface, rtol=-1.0)


def test_absolute_floor_stops_the_ladder_early():
    """A weak force (gap 6) whose first estimate is within the absolute floor stops on
    the first ladder, where the relative target alone goes on refining."""
    pair, surface = pbgrid.PlatePair(2.0, 6.0), pbgrid.ConstantPotential(2.0)
    # One solver tolerance for all three: by default it follows the accuracy.
    first = pbgrid.compute_force(pair, surface, spacing=0.5, accuracy=1.0, rtol=1e-5)
    floored = pbgrid.compute_force(pair, surface, spacing=0.5, accuracy=1e-6,
                                   atol=1.01 * first.error_estimate, rtol=1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)    # stops at the grid budget
        relative = pbgrid.compute_force(pair, surface, spacing=0.5, accuracy=1e-6, atol=0.0,
                                        max_unknowns=300_000, rtol=1e-5)
    assert floored.spacing == first.spacing > relative.spacing
    assert floored.error_estimate <= 1.01 * first.error_estimate
    assert abs(floored.total - relative.total) <= 2.0 * floored.error_estimate
    with pytest.raises(ValueError, match="atol = -1 must be >= 0"):
        pbgrid.compute_force(pair, surface, atol=-1.0)


def _default_and_tight_ladders(monkeypatch, pair, surface):
    """The (nested, rtol) each ladder of the default compute_force was given, its force,
    and the force with rtol 1e-7, on the same grids."""
    from pbgrid import refine

    given, real = [], refine.refinements

    def recording(pair, surface, coords, method, rtol, margin):
        given.append((coords.nested, rtol))
        return real(pair, surface, coords, method, rtol, margin)

    monkeypatch.setattr(refine, "refinements", recording)
    loose = pbgrid.compute_force(pair, surface)
    monkeypatch.setattr(refine, "refinements", real)
    tight = pbgrid.compute_force(pair, surface, rtol=1e-7)
    assert loose.spacing == tight.spacing
    return given, loose, tight


def test_ladder_tolerance_follows_the_accuracy(monkeypatch):
    """On bisected grids the ladder solves to the accuracy (1e-3), not to 1e-5: the force
    stays that of tightly solved grids to 2e-5 and a tenth of the estimate, and the
    estimate to a quarter (on the entry benchmark's 40 constant-potential entries the
    tight estimates were 0.81-1.27 times the default's,
    benchmarks/results/sweep_rtol_tight.json; here 0.89)."""
    given, loose, tight = _default_and_tight_ladders(
        monkeypatch, pbgrid.PlatePair(4.0, 0.5, 30.0), pbgrid.ConstantPotential(4.0))
    assert given == [(True, 1e-3)]
    assert abs(loose.total - tight.total) <= min(2e-5 * tight.total, 0.1 * tight.error_estimate)
    assert abs(loose.error_estimate - tight.error_estimate) <= 0.25 * tight.error_estimate


def test_graded_ladders_solve_to_a_tenth_of_the_accuracy(monkeypatch):
    """On corner-graded grids (a charged plate's) the ladder solves to a tenth of the
    accuracy, 1e-4 at 1e-3, and the force stays that of tightly solved grids to a tenth
    of its estimate."""
    given, loose, tight = _default_and_tight_ladders(
        monkeypatch, pbgrid.PlatePair(2.0, 1.0, 30.0), pbgrid.ConstantCharge(3.0))
    assert given == [(False, 1e-4)]
    assert abs(loose.total - tight.total) <= 0.1 * tight.error_estimate


def test_the_ladder_starts_each_grid_after_the_second_from_the_two_below(monkeypatch):
    """Each bisected grid after the second is started from the solutions of the two grids
    below it (`pbgrid.multigrid.extrapolated_start`), which saves V-cycles on the finer
    grids here against the start from the coarser solution alone, for the same force to
    a tenth of its estimate."""
    from dataclasses import replace

    from pbgrid import multigrid, refine, solver
    from pbgrid.settings import NUMERICS

    pair, surface = pbgrid.PlatePair(4.0, 0.5, 30.0), pbgrid.ConstantPotential(4.0)
    starts, real_start = [], solver.solve_fas_from

    def recording_start(levels, coarse_u, *args, coarser_u=None, **kwargs):
        starts.append((coarse_u, coarser_u, levels[2].shape))
        return real_start(levels, coarse_u, *args, coarser_u=coarser_u, **kwargs)

    def ladder():
        cycles, real = [], refine.refinements

        def recording(*args):
            for coords, sol in real(*args):
                cycles.append(sol.iterations)
                yield coords, sol
        monkeypatch.setattr(refine, "refinements", recording)
        force = pbgrid.compute_force(pair, surface)
        monkeypatch.setattr(refine, "refinements", real)
        return cycles, force

    monkeypatch.setattr(solver, "solve_fas_from", recording_start)
    cycles, force = ladder()
    assert len(starts) == len(cycles) - 1 >= 3
    assert starts[0][1] is None
    for before, (_, coarser, shape) in zip(starts, starts[1:]):
        assert coarser is before[0] and coarser.shape == shape
    monkeypatch.setattr(multigrid, "NUMERICS", replace(NUMERICS, fmg_extrapolation=0.0))
    plain_cycles, plain = ladder()
    assert cycles[:2] == plain_cycles[:2]
    assert all(a <= b for a, b in zip(cycles, plain_cycles)) and sum(cycles) < sum(plain_cycles)
    assert abs(force.total - plain.total) <= 0.1 * plain.error_estimate


@pytest.mark.slow
def test_compute_force_warns_when_budget_runs_out():
    with pytest.warns(RuntimeWarning, match="exceeds accuracy"):
        f = pbgrid.compute_force(pbgrid.PlatePair(2.0, 1.0, 30.0), pbgrid.ConstantPotential(4.0),
                                 accuracy=1e-7, atol=0.0, max_unknowns=300_000)
    assert f.error_estimate > 1e-7 * f.total


def _failing_after(grids, monkeypatch):
    """Make the ladder's solve after ``grids`` grids raise ConvergenceError; return the
    list the solutions before it go into."""
    from pbgrid import refine

    real, seen = refine.refinements, []

    def refinements(*args, **kwargs):
        solutions = real(*args, **kwargs)
        while True:
            if len(seen) == grids:
                raise pbgrid.ConvergenceError("FAS did not converge: injected", residual=6.0,
                                              target=0.01, iterations=60)
            seen.append(next(solutions))
            yield seen[-1]
    monkeypatch.setattr(refine, "refinements", refinements)
    return seen


@pytest.mark.parametrize("charged", [False, True])
def test_a_grid_that_does_not_converge_after_the_estimate_stops_the_ladder(monkeypatch,
                                                                           charged):
    """Like the budget running out: the grids below it stand, with their estimate, which
    is the one compute_force documents, worked out here from the grids' own forces: the
    extrapolation's change when the finest grid is left out, at least 2 % of the finest
    grid's distance from it, and at constant charge at least a third of the last step."""
    from pbgrid.refine import extrapolate_second_order

    pair = pbgrid.PlatePair(2.0, 1.0, 30.0)
    surface = pbgrid.ConstantCharge(2.0) if charged else pbgrid.ConstantPotential(2.0)
    # The estimate is ready on the fourth bisected grid, or the third corner-graded one.
    grids, limit = (3, extrapolate_second_order) if charged else (4, extrapolate)
    seen = _failing_after(grids, monkeypatch)
    with pytest.warns(RuntimeWarning, match="exceeds accuracy.*did not converge.*injected"):
        f = pbgrid.compute_force(pair, surface, accuracy=1e-9, atol=0.0)
    assert len(seen) == grids
    h = [sol.spacing for _, sol in seen]
    F = [pbgrid.midplane_force(sol).total for _, sol in seen]
    best = limit(h, F)
    estimate = max(abs(best - limit(h[:-1], F[:-1])), 0.02 * abs(F[-1] - best))
    if charged:
        estimate = max(estimate, abs(F[-1] - F[-2]) / 3.0)
    assert f.total == best
    assert f.error_estimate == pytest.approx(estimate, rel=1e-12)
    assert f.spacing == seen[-1][1].spacing and f.unknowns == seen[-1][1].unknowns
    assert f.error_estimate > 1e-9 * f.total


def test_a_grid_that_does_not_converge_before_the_estimate_raises(monkeypatch):
    _failing_after(2, monkeypatch)
    with pytest.raises(pbgrid.ConvergenceError, match="injected"):
        pbgrid.compute_force(pbgrid.PlatePair(2.0, 1.0, 30.0), pbgrid.ConstantPotential(2.0),
                             accuracy=1e-9, atol=0.0)


@pytest.mark.parametrize("config", [(10.0, 0.1, 0.0, 4.0), (4.0, 0.2, 60.0, 8.0)])
@pytest.mark.slow
def test_default_accuracy_met_for_small_gaps(config):
    L, D, angle, u0 = config
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        f = pbgrid.compute_force(pbgrid.PlatePair(L, D, angle), pbgrid.ConstantPotential(u0))
    assert f.error_estimate <= max(1e-3 * f.total, NUMERICS.force_atol)


@pytest.mark.slow
@pytest.mark.parametrize("config", [
    (1.0, 0.1, 0.0, 0.5), (1.0, 10.0, 90.0, 10.0), (50.0, 0.1, 0.0, 4.0),
    (50.0, 0.1, 90.0, 4.0), (50.0, 10.0, 45.0, 0.5), (20.0, 1.0, 30.0, 10.0),
    (50.0, 1.0, 45.0, 10.0),
])
@pytest.mark.reference
def test_default_accuracy_met_across_the_range(config):
    """Corners of the usual range (lengths 1-50, gaps 0.1-10, angles 0-90, u0 0.5-10):
    the 0.1 % target is met and the estimate is honest against a finer computation."""
    L, D, angle, u0 = config
    pair, surface = pbgrid.PlatePair(L, D, angle), pbgrid.ConstantPotential(u0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        f = pbgrid.compute_force(pair, surface)
    assert f.error_estimate <= max(1e-3 * f.total, NUMERICS.force_atol)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        finer = pbgrid.compute_force(pair, surface, accuracy=1e-7, atol=0.0,
                                     max_unknowns=20_000_000)
    assert abs(f.total - finer.total) <= 2.0 * f.error_estimate + finer.error_estimate


@pytest.mark.slow
@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_thick_plates(angle):
    """Thick constant-potential plates: the contour force agrees with the mid-plane force,
    the force grows with thickness, and at thickness 0.025 is within 1 % of the thin
    plate's."""
    forces = []
    for t in (0.0, 0.025, 0.1):
        pair = pbgrid.PlatePair(4.0, 0.5, angle, thickness=t)
        sol = pbgrid.solve(pair, pbgrid.ConstantPotential(4.0), spacing=1 / 32, rtol=1e-6)
        mid = pbgrid.midplane_force(sol)
        xmin, xmax, _, ymax = pair.bounds
        cont = pbgrid.contour_force(sol, (xmin - 1.0, xmax + 1.0, 0.0, ymax + 1.0))
        assert abs(cont.fy - mid.total) < 5e-3 * mid.total
        forces.append(mid.total)
    assert forces[0] < forces[1] < forces[2]
    assert forces[1] - forces[0] < 0.01 * forces[0]


def test_second_order_extrapolation_is_exact_for_a_quadratic_error():
    from pbgrid.refine import extrapolate_second_order
    hs = [0.25, 0.1, 0.04]
    values = [3.0 - 7.0 * h**2 for h in hs]
    assert extrapolate_second_order(hs, values) == pytest.approx(3.0, rel=1e-12)
    # Only the last two grids count.
    values[0] = 100.0
    assert extrapolate_second_order(hs, values) == pytest.approx(3.0, rel=1e-12)


def test_osmotic_part_survives_weak_overlap():
    """Plates 45 Debye lengths apart: the mid-plane potential is ~1e-9, where
    2 (cosh u - 1) rounds to exactly 0; the osmotic part must still be u^2 (its
    linearisation, exact to a relative u^2 / 12), not zero."""
    sol = pbgrid.solve(pbgrid.PlatePair(4.0, 45.0), pbgrid.ConstantPotential(4.0),
                       spacing=0.25)
    u, x = sol.u[:, 0], sol.grid.x
    assert 0 < u.max() < 1e-8
    assert np.all(2.0 * (np.cosh(u) - 1.0) == 0.0)      # the cancelling form loses it all
    f = pbgrid.midplane_force(sol)
    assert f.osmotic == pytest.approx(np.trapezoid(u**2, x), rel=1e-10)
    # Far apart the mid-plane profile is broad, so the osmotic part dominates.
    assert 0 < f.maxwell < f.osmotic
    xs, osmotic, _ = pbgrid.force.midplane_traction(sol)
    np.testing.assert_allclose(osmotic, u**2, rtol=1e-10)


@pytest.mark.parametrize("args, match", [
    ((pbgrid.PlatePair(2.0, 1.0), 4.0), r"ConstantPotential\(4.0\)"),
    ((pbgrid.PlatePair(2.0, 1.0), None), "surface must be pbgrid.ConstantPotential"),
    ((pbgrid.ConstantPotential(4.0), pbgrid.PlatePair(2.0, 1.0)), "arguments are swapped"),
    (("pair", pbgrid.ConstantPotential(4.0)), "pair must be a pbgrid.PlatePair, got str"),
])
def test_compute_force_type_errors_at_the_boundary(args, match):
    """The same one-line TypeError as `solve`, before any work."""
    for function in (pbgrid.compute_force, pbgrid.solve):
        with pytest.raises(TypeError, match=match):
            function(*args)


@pytest.mark.parametrize("function, args", [
    (pbgrid.midplane_force, ()),
    (pbgrid.force.midplane_traction, ()),
    (pbgrid.contour_force, ((0.0, 1.0, 0.0, 1.0),)),
])
def test_force_integrals_need_a_solution(function, args):
    with pytest.raises(TypeError, match="solution must be a pbgrid.Solution .* got str"):
        function("x", *args)


def test_zero_force_has_zero_moment():
    """u0 = 0: no force, so no moment; only the line of action is undefined."""
    pair = pbgrid.PlatePair(2.0, 1.0, 30.0)
    f = pbgrid.compute_force(pair, pbgrid.ConstantPotential(0.0))
    assert f.total == 0.0 and f.moment == 0.0 and np.isnan(f.x_center)
    assert isinstance(f.error_estimate, float) and f.unknowns == 0      # no grid needed
    g = pbgrid.midplane_force(pbgrid.solve(pair, pbgrid.ConstantPotential(0.0), spacing=0.125))
    assert g.total == 0.0 and g.moment == 0.0 and np.isnan(g.x_center)

"""The nonlinear solve: exact 1D limits, convergence order, multigrid efficiency."""

import numpy as np
import pytest

import pbgrid
import pbgrid.operator as OP
from pbgrid import gallery
from pbgrid.grid import build_levels, make_coordinates
from pbgrid.solver import solve_levels

from measure import cycle_factors, fitted_order


# --- manufactured solution around an inclined plate -------------------------------
@pytest.mark.parametrize("angle", [60.0, 17.0])
def test_manufactured_second_order(angle):
    """-lap(u) + sinh(u) = f with the manufactured solution's values on the (inclined,
    off-grid) plate and the box: second order."""
    pair = pbgrid.PlatePair(2.0, 0.6, angle)
    hs = [1 / 8, 1 / 16, 1 / 32, 1 / 64]
    errors = []
    coords = make_coordinates(pair, hs[0], margin=2.0)
    for h in hs:
        # A refinement study: every cell bisected (the grid is graded near the plate).
        assert coords.h == h
        exact = gallery.manufactured_potential
        levels = build_levels(pair, exact, coords, margin=2.0, outer_value=exact)
        coords = coords.refined()
        X, Y = np.meshgrid(levels[0].x, levels[0].y, indexing="ij")
        u, *_ = solve_levels(levels, f=gallery.manufactured_source(X, Y), rtol=1e-6)
        errors.append(np.abs(u - exact(X, Y))[levels[0].active != 0].max())
    assert fitted_order(hs, errors) == pytest.approx(2.0, abs=0.2)


# --- exact 1D limits ----------------------------------------------------------------
def richardson_check(h_values, solve_at, exact):
    """Error at the finest grid within the Richardson estimate, and second order."""
    values = [solve_at(h) for h in h_values]
    errors = [abs(v - exact) for v in values]
    estimate = abs(values[-1] - values[-2]) / 3.0
    assert errors[-1] <= 2.0 * estimate + 1e-9
    assert fitted_order(h_values, errors) == pytest.approx(2.0, abs=0.25)


@pytest.mark.parametrize("u0", [1.0, 4.0])
@pytest.mark.slow
def test_single_long_plate_is_gouy_chapman(u0):
    """Far from its ends and from its mirror image, a plate's field is 1D Gouy-Chapman."""
    pair = pbgrid.PlatePair(length=30.0, gap=24.0)
    heights = np.array([0.25, 0.5, 1.0, 2.0])

    def solve_at(h):
        sol = pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=h, rtol=1e-6)
        # Cubic interpolation between nodes is far more accurate than the solution.
        column = sol.potential.sel(x=15.0)
        return column.interp(y=12.0 + heights, method="cubic").values

    hs = [1 / 4, 1 / 8, 1 / 16]
    values = [solve_at(h) for h in hs]
    exact = gallery.gouy_chapman(heights, u0)
    errors = [np.abs(v - exact).max() for v in values]
    assert errors[-1] <= 2.0 * np.abs(values[-1] - values[-2]).max() / 3.0 + 1e-9
    assert fitted_order(hs, errors) == pytest.approx(2.0, abs=0.25)


@pytest.mark.parametrize("u0,gap", [(4.0, 1.0)] + [pytest.param(*c, marks=pytest.mark.slow)
                                                 for c in ((2.0, 1.0), (4.0, 2.0))])
def test_long_parallel_plates_midplane_potential(u0, gap):
    pair = pbgrid.PlatePair(length=30.0, gap=gap)

    def solve_at(h):
        sol = pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=h, rtol=1e-6)
        return sol.potential.sel(x=15.0, y=0.0).item()

    richardson_check([1 / 8, 1 / 16, 1 / 32], solve_at, gallery.parallel_plates_potential(gap, u0))


def test_long_parallel_plates_profile_across_gap():
    u0, gap = 4.0, 1.0
    sol = pbgrid.solve(pbgrid.PlatePair(30.0, gap), pbgrid.ConstantPotential(u0), spacing=1 / 32,
                       rtol=1e-6)
    column = sol.potential.sel(x=15.0).sel(y=slice(0, gap / 2))
    exact = gallery.parallel_plates_profile(column.y.values, gap, u0)
    assert np.abs(column.values - exact).max() < 2e-3


# --- multigrid ----------------------------------------------------------------------
@pytest.mark.parametrize("u0, angle, finest", [(4.0, 30.0, 1 / 16)] + [
    pytest.param(u0, angle, 1 / 32, marks=[pytest.mark.slow, pytest.mark.reference])
    for u0 in (1.0, 4.0, 10.0) for angle in (0.0, 30.0, 90.0)])
def test_multigrid_factor_bounded_and_h_independent(u0, angle, finest):
    pair = pbgrid.PlatePair(4.0, 1.0, angle)
    surface = pbgrid.ConstantPotential(u0)
    worst = [cycle_factors(pair, surface, h, margin=4.0).max() for h in (1 / 8, finest)]
    assert max(worst) <= 0.2
    # "Does not grow": the finest grid is no worse than the coarsest but for a margin.
    assert worst[-1] <= worst[0] + 0.03


@pytest.mark.slow
def test_end_windows_keep_the_factor_from_growing(numerics):
    """The field is singular at the plate ends, so the error there is not smooth and the
    coarse grid cannot remove it; the local sweeps around the ends (`Numerics.end_sweeps`)
    keep the factor from growing with 1/h as it does without them."""
    pair = pbgrid.PlatePair(4.0, 1.0, 30.0)
    surface = pbgrid.ConstantPotential(4.0)

    def worst():
        return [cycle_factors(pair, surface, h, margin=4.0).max() for h in (1 / 8, 1 / 32)]

    with_ends = worst()
    numerics(end_sweeps=0)
    without = worst()
    assert with_ends[-1] < 0.7 * without[-1], (with_ends, without)
    assert with_ends[-1] - with_ends[0] < 0.5 * (without[-1] - without[0])


def test_fas_and_sor_agree():
    pair = pbgrid.PlatePair(2.0, 0.5, 30.0)
    surface = pbgrid.ConstantPotential(3.0)
    fas = pbgrid.solve(pair, surface, spacing=1 / 16, margin=4.0, rtol=1e-7)
    sor = pbgrid.solve(pair, surface, spacing=1 / 16, margin=4.0, rtol=1e-7, method="sor")
    assert sor.iterations > 50                    # really a different iteration
    assert np.abs(fas.u - sor.u).max() < 1e-6


def test_large_potential_converges_with_both_methods():
    pair = pbgrid.PlatePair(2.0, 0.25, 60.0)
    for method in ("fas", "sor"):
        sol = pbgrid.solve(pair, pbgrid.ConstantPotential(12.0), spacing=1 / 16, margin=4.0,
                           method=method, rtol=1e-6)
        assert sol.residual_history[-1] <= 1e-6 * sol.truncation_error
        assert np.isfinite(sol.u).all()
        assert sol.u.max() <= 12.0 + 1e-9 and sol.u.min() >= -1e-12   # maximum principle


def test_box_large_enough():
    """Growing the box leaves the potential near the plates unchanged within tolerance."""
    pair = pbgrid.PlatePair(3.0, 1.0, 45.0)
    surface = pbgrid.ConstantPotential(4.0)
    a = pbgrid.solve(pair, surface, spacing=1 / 8, rtol=1e-8)
    b = pbgrid.solve(pair, surface, spacing=1 / 8, rtol=1e-8, margin=11.0)
    common = b.potential.sel(x=a.potential.x, y=a.potential.y)
    X, Y = np.meshgrid(a.potential.x, a.potential.y, indexing="ij")
    near = (X > -1) & (X < 3.2) & (Y < 3.5)
    assert np.abs(a.u - common.values)[near].max() < 1e-5


def test_symmetric_in_sign_of_potential():
    pair = pbgrid.PlatePair(2.0, 0.5, 20.0)
    a = pbgrid.solve(pair, pbgrid.ConstantPotential(3.0), spacing=1 / 8, rtol=1e-8)
    b = pbgrid.solve(pair, pbgrid.ConstantPotential(-3.0), spacing=1 / 8, rtol=1e-8)
    np.testing.assert_allclose(a.u, -b.u, atol=1e-9)


def test_solution_object():
    sol = pbgrid.solve(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(1.0), spacing=1 / 8)
    assert sol.potential.dims == ("x", "y")
    assert sol.potential.sizes["x"] == sol.grid.x.size
    assert sol.iterations == len(sol.residual_history)
    assert sol.residual_history[-1] <= 1e-3 * sol.truncation_error
    assert sol.residual_history[0] > 1e-3 * sol.truncation_error   # it did iterate
    assert sol.potential.sel(x=1.0, y=0.5).item() == 1.0        # on the plate
    # A summary, not the arrays.
    assert "\n" not in repr(sol) and f"unknowns={sol.unknowns}" in repr(sol)
    assert repr(sol.grid).startswith("Level(h=0.125") and "\n" not in repr(sol.grid)


def test_nonconvergence_raises():
    with pytest.raises(pbgrid.ConvergenceError) as info:
        pbgrid.solve(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(4.0), spacing=1 / 16,
                     rtol=1e-12, maxiter=1)
    assert info.value.residual > info.value.target > 0
    assert "did not converge" in str(info.value)
    with pytest.raises(pbgrid.ConvergenceError):
        pbgrid.solve(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(4.0), spacing=1 / 16,
                     method="sor", rtol=1e-12, maxiter=30)


@pytest.mark.parametrize("kwargs,match", [
    (dict(length=-1.0, gap=1.0), "length = -1 must be > 0"),
    (dict(length=1.0, gap=0.0), "gap = 0 must be > 0"),
    (dict(length=float("nan"), gap=1.0), "length = nan is not finite"),
    (dict(length=1.0, gap=float("inf")), "gap = inf is not finite"),
    (dict(length=1.0, gap=1.0, angle=200.0), r"angle = 200 is outside the valid range \[0, 180\]"),
    (dict(length=1.0, gap=1.0, angle=-5.0), "angle = -5 is outside"),
    (dict(length=1.0, gap=1.0, thickness=1.0), "thickness = 1 must be smaller than length = 1"),
    (dict(length=1.0, gap=1.0, thickness=-0.1), "thickness = -0.1 must be >= 0"),
    (dict(length=1.0, gap=1.0, thickness=1e-300), "thickness = 1e-300 is below 1e-06"),
])
def test_bad_geometry(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pbgrid.PlatePair(**kwargs)


def test_bad_surface_and_options():
    with pytest.raises(ValueError, match="potential u0 = 800 is outside the valid range"):
        pbgrid.ConstantPotential(800.0)
    with pytest.raises(ValueError, match="not finite"):
        pbgrid.ConstantPotential(float("nan"))
    with pytest.raises(TypeError, match="must be a real number"):
        pbgrid.ConstantPotential("4")
    pair, surface = pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(1.0)
    with pytest.raises(ValueError, match="spacing = -0.1 must be > 0"):
        pbgrid.solve(pair, surface, spacing=-0.1)
    with pytest.raises(ValueError, match="spacing = 0.75 is too coarse"):
        pbgrid.solve(pair, surface, spacing=0.75)
    with pytest.raises(ValueError, match="method = 'newton' is not one of"):
        pbgrid.solve(pair, surface, method="newton")
    with pytest.raises(ValueError, match="needs about .* grid nodes"):
        pbgrid.solve(pbgrid.PlatePair(50.0, 1.0), surface, spacing=1e-3)
    # Without a spacing the default one follows the plate: the plate is named, not it.
    with pytest.raises(ValueError, match="length = 1e-06 needs about .* grid nodes"):
        pbgrid.solve(pbgrid.PlatePair(1e-6, 1.0), surface)
    # The sweep counts and the callback, before any work (a million sweeps would hang).
    for options, error, words in (({"presmooth": -1}, ValueError, "presmooth = -1 must be >= 0"),
                                  ({"postsmooth": 2.5}, TypeError, "must be an integer"),
                                  ({"presmooth": 10**6}, ValueError, "give at most 100"),
                                  ({"maxiter": 10**12}, ValueError, "maxiter = 1000000000000 "
                                   "is more than 100 times method 'fas''s default of 60; give "
                                   "at most 6000"),
                                  ({"maxiter": 10**12, "method": "sor"}, ValueError,
                                   "give at most 20000000"),
                                  ({"callback": 5}, TypeError, "callback must be callable")):
        with pytest.raises(error, match=words):
            pbgrid.solve(pair, surface, spacing=0.25, **options)


def test_small_potential_is_linear_regime():
    """For u0 -> 0 the equation linearises: u scales with u0 and the force with u0^2."""
    pair = pbgrid.PlatePair(3.0, 0.5, 30.0)
    sols = [pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=1 / 16, rtol=1e-6)
            for u0 in (0.05, 0.1)]
    ratio = sols[1].u / np.where(sols[0].u == 0, 1, sols[0].u)
    near = np.abs(sols[0].u) > 1e-3
    np.testing.assert_allclose(ratio[near], 2.0, rtol=2e-3)
    forces = [pbgrid.midplane_force(s).total for s in sols]
    assert forces[1] / forces[0] == pytest.approx(4.0, rel=2e-3)


@pytest.mark.parametrize("angle, finest", [(0.0, 1 / 16)] + [
    pytest.param(angle, 1 / 32, marks=pytest.mark.slow) for angle in (0.0, 60.0)])
def test_multigrid_on_graded_grid_for_small_gap(angle, finest, numerics):
    """A gap of 0.1 gets cells of gap/16 across it and elongated cells along it; line
    relaxation keeps the cycle factor small and h-independent there, where the point
    smoother alone (a line_anisotropy no grid reaches) reduces the residual slowly."""
    pair = pbgrid.PlatePair(4.0, 0.1, angle)
    surface = pbgrid.ConstantPotential(4.0)
    coords = [make_coordinates(pair, 1 / 8, margin=4.0)]
    while coords[-1].h > finest:
        coords.append(coords[-1].refined())
    coords = [coords[0], coords[-1]]
    assert all(build_levels(pair, 4.0, c)[0].anisotropy > 2.0 for c in coords)
    lines = [cycle_factors(pair, surface, c, margin=4.0).max() for c in coords]
    numerics(line_anisotropy=np.inf)
    points = cycle_factors(pair, surface, coords[-1], margin=4.0, cycles=6, floor=False)[-1]
    assert lines[-1] <= lines[0] + 0.05                     # does not grow with 1/h
    assert lines[-1] < 0.25 * points


def _acceleration_setup():
    from pbgrid import multigrid as MG
    pair = pbgrid.PlatePair(3.0, 0.8, 35.0)
    levels = build_levels(pair, 1.5, 1 / 8, margin=3.0, charge=3.0)
    u, _, _, _ = solve_levels(levels, rtol=1e-12)
    lev = levels[0]
    X, Y = np.meshgrid(lev.x, lev.y, indexing="ij")
    e = np.where(lev.active != 0, 1e-4 * np.cos(X) * np.exp(-0.2 * Y), 0.0)
    return MG, lev, u, e


def test_acceleration_finds_the_combination_that_removes_an_error_component():
    # Two iterates whose errors are e and e/2: the combination u + beta (u_prev - u)
    # with beta = -1 is the solution, up to the O(e^2) nonlinearity.
    MG, lev, u_star, e = _acceleration_setup()
    f = np.zeros(lev.shape)
    acc = MG.Acceleration(lev, depth=2)
    r = np.zeros(lev.shape)
    for scale in (1.0, 0.5):
        u = u_star + scale * e
        OP.residual(lev, u, f, r)
        before = MG.norm(lev, r)
        after = acc.step(u, f, r, before)
    assert after < 1e-3 * before
    assert np.abs(u - u_star).max() < 1e-3 * np.abs(e).max()
    np.testing.assert_array_equal(u[lev.active == 0], u_star[lev.active == 0])
    check = np.zeros(lev.shape)
    OP.residual(lev, u, f, check)
    assert MG.norm(lev, check) == pytest.approx(after, rel=1e-12)   # r is u's residual


@pytest.mark.parametrize("first, second, noise, taken", [(1.0, 0.5, 0.0, True),
                                                         (1.0, 0.3, 4.0, False)],
                         ids=["helps", "would hurt"])
def test_acceleration_takes_the_combination_only_when_it_lowers_the_residual(
        first, second, noise, taken):
    """The step forms the least-squares combination of the earlier residuals (computed
    here with the numpy twins) and keeps it only if its true residual is smaller; else the
    iterate and its residual stay as they were. An earlier iterate with a large rough
    error (``noise``) makes the linearised prediction wrong: its combination is refused."""
    from pbgrid._kernels import _reference as R
    MG, lev, u_star, e = _acceleration_setup()
    e = e / np.abs(e).max()
    f = np.zeros(lev.shape)
    rough = np.where(lev.active != 0, np.random.default_rng(3).standard_normal(lev.shape), 0.0)
    acc = MG.Acceleration(lev, depth=2)
    r1, r = np.zeros(lev.shape), np.zeros(lev.shape)
    u1 = u_star + first * e + noise * rough
    OP.residual(lev, u1, f, r1)
    acc.step(u1.copy(), f, r1.copy(), MG.norm(lev, r1))
    u = u_star + second * e
    OP.residual(lev, u, f, r)
    before = MG.norm(lev, r)
    g, rhs = R.gram(r, r1[None], [0])
    beta = np.linalg.lstsq(g, rhs, rcond=1e-10)[0]
    trial = R.combine(u, u1[None], [0], beta)
    trial_r = np.zeros(lev.shape)
    OP.residual(lev, trial, f, trial_r)
    assert (MG.norm(lev, trial_r) < before) == taken
    kept_u, kept_r = u.copy(), r.copy()
    after = acc.step(u, f, r, before)
    if taken:
        np.testing.assert_allclose(u, trial, rtol=1e-12, atol=1e-12)
        assert after == pytest.approx(MG.norm(lev, trial_r), rel=1e-9) and after < before
    else:
        np.testing.assert_array_equal(u, kept_u)
        np.testing.assert_array_equal(r, kept_r)
        assert after == before


def test_acceleration_of_depth_zero_does_nothing():
    MG, lev, u_star, e = _acceleration_setup()
    off = MG.Acceleration(lev, depth=0)
    u, r = u_star + e, np.ones(lev.shape)
    kept = u.copy()
    assert off.step(u, np.zeros(lev.shape), r, 1.0) == 1.0
    np.testing.assert_array_equal(u, kept)


def test_a_grids_start_adds_a_share_of_the_change_between_the_two_grids_below():
    """`pbgrid.multigrid.extrapolated_start`: the coarser grid's solution plus the given
    share of its change from the grid below it, the change taken at that grid's nodes and
    interpolated (exact where it is bilinear); nodes that are not unknowns keep theirs."""
    from pbgrid.multigrid import extrapolated_start

    fine = build_levels(pbgrid.PlatePair(2.0, 1.0, 30.0), 2.0, 0.25, margin=2.0, count=2)[0]
    u = np.random.default_rng(0).normal(size=fine.shape)
    x, y = np.meshgrid(fine.x, fine.y, indexing="ij")
    change = 0.3 + 0.2 * x - 0.1 * y + 0.05 * x * y
    out = np.empty(fine.shape)
    extrapolated_start(fine, u, u[::2, ::2] - change[::2, ::2], 0.5, out)
    active = fine.active != 0
    assert 0 < active.sum() < active.size
    np.testing.assert_allclose(out[active], (u + 0.5 * change)[active], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(out[~active], u[~active])


def test_refinements_add_one_level_per_grid_and_agree_with_solve_ladder():
    """`pbgrid.solver.refinements` grows one hierarchy a level at a time, and its grids'
    forces are those of the nested ladder solved in one pass."""
    from pbgrid.solver import coordinates, refinements, solve_ladder

    pair, surface = pbgrid.PlatePair(2.0, 1.0, 30.0), pbgrid.ConstantPotential(2.0)
    grids = refinements(pair, surface, coordinates(pair, surface, 0.25), rtol=1e-7)
    sols = [next(grids)[1] for _ in range(3)]
    assert [len(s.levels) for s in sols] == [len(sols[0].levels) + k for k in range(3)]
    assert sols[1].levels[1] is sols[0].levels[0]
    ladder = solve_ladder(pair, surface, 0.25, count=3, rtol=1e-7)[::-1]
    for grown, whole in zip(sols, ladder):
        assert grown.spacing == whole.spacing
        assert (pbgrid.midplane_force(grown).total
                == pytest.approx(pbgrid.midplane_force(whole).total, rel=1e-7))

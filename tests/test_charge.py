"""Constant-charge plates: the Neumann embedded boundary, its exact limits and its force."""

import math

import numpy as np
import pytest

import pbgrid
import pbgrid.operator as OP
from pbgrid import gallery
from pbgrid.force import midplane_force
from pbgrid.grid import build_levels, make_coordinates
from pbgrid.solver import solve_ladder, solve_levels

from measure import cycle_factors, fitted_order


# --- manufactured solution: the charge on each face is -grad(u) . n ---------------------
def manufactured_errors(pair, hs):
    """Max errors of u and of the reported surface potential on a refinement ladder."""
    exact = gallery.manufactured_potential
    coords = make_coordinates(pair, hs[0], margin=2.0)
    errors, surface = [], []
    for h in hs:
        assert coords.h == h
        levels = build_levels(pair, exact, coords, margin=2.0, outer_value=exact,
                              charge=gallery.manufactured_charge)
        coords = coords.refined()
        X, Y = np.meshgrid(levels[0].x, levels[0].y, indexing="ij")
        u, *_ = solve_levels(levels, f=gallery.manufactured_source(X, Y), rtol=1e-6)
        errors.append(np.abs(u - exact(X, Y))[levels[0].active != 0].max())
        arms = levels[0].charge.arms
        surface.append(np.abs(arms.surface_values(u) - exact(arms.bx, arms.by)).max())
    return errors, surface


# angle, thickness, grids from h 1/8, fitted orders of u and of the surface potential:
# the discretisation's own fits as measured (the README's accuracy table), pinned to
# +-0.15 so that a change of order either way fails. The thick inclined plate starts far from the asymptotic range (its coarsest error is
# 30 times the parallel plate's), so its fit over h 1/8..1/64 is above 2.
MANUFACTURED = [(0.0, 0.0, 3, 1.8, 1.6), (17.0, 0.0, 3, 1.8, 1.9)] + [
    pytest.param(*case, marks=pytest.mark.slow)
    for case in ((0.0, 0.3, 3, 1.9, 1.9), (0.0, 0.0, 4, 1.8, 1.65), (17.0, 0.0, 4, 1.8, 1.95),
                 (90.0, 0.0, 4, 1.9, 2.0), (0.0, 0.3, 4, 1.9, 1.95), (30.0, 0.3, 4, 3.5, 2.3))]


@pytest.mark.parametrize("angle, thickness, grids, order, surface_order", MANUFACTURED)
def test_manufactured_second_order(angle, thickness, grids, order, surface_order):
    """-lap(u) + sinh(u) = f, with the charge on every face (both faces of a thin plate)
    taken from the manufactured solution: the potential and the surface potential
    converge at about second order (fits 1.6-2.0 over two or three steps from h 1/8) for
    parallel, inclined (off-grid) and thick plates."""
    hs = [1 / 8 / 2 ** k for k in range(grids)]
    errors, surface = manufactured_errors(pbgrid.PlatePair(2.0, 0.6, angle, thickness), hs)
    assert fitted_order(hs, errors) == pytest.approx(order, abs=0.15)
    assert fitted_order(hs, surface) == pytest.approx(surface_order, abs=0.15)
    assert errors[-1] < 5e-4 * (64 * hs[-1]) ** 2


# --- exact 1D limits ---------------------------------------------------------------------
def face_potential(sol, x, facing_gap):
    """Mean surface potential of the samples near x on one face of a parallel plate."""
    ds = sol.surface_samples
    near = np.abs(ds.x.values - x) < 0.5
    face = ds.ny.values < 0 if facing_gap else ds.ny.values > 0
    return float(ds.u.values[near & face].mean())


@pytest.mark.slow
@pytest.mark.parametrize("s, order", [(1.0, 2.0), (10.0, 1.7)])
def test_isolated_long_plate_obeys_grahame(s, order):
    """Far from its mirror image and its ends, a plate with charge s sits at
    u0 = 2 asinh(s/2), i.e. s = 2 sinh(u0/2). On grids refined by bisection the error
    falls at second order (s 10: its steep surface layer is not yet resolved at h 1/8,
    hence 1.7). The default grids grade the tips (and with them the rows along the
    faces) to cells ~h^2: more accurate at every h, but not self-similar, so there the
    size of the error is compared with the bisected grid's."""
    u0 = gallery.grahame_potential(s)
    pair = pbgrid.PlatePair(16.0, 16.0)
    surface = pbgrid.ConstantCharge(s)
    coords = make_coordinates(pair, 1 / 8)          # thin plate: bisected by refined()
    hs, bisected = [], []
    for _ in range(3):
        sol = pbgrid.solve(pair, surface, spacing=coords, rtol=1e-6)
        hs.append(coords.h)
        bisected.append(abs(face_potential(sol, 8.0, facing_gap=False) - u0))
        coords = coords.refined()
    assert fitted_order(hs, bisected) == pytest.approx(order, abs=0.15)
    sol = pbgrid.solve(pair, surface, spacing=1 / 32, rtol=1e-6)
    assert np.diff(sol.grid.y).min() < 0.25 / 32           # the default grid is graded
    error = abs(face_potential(sol, 8.0, facing_gap=False) - u0)
    assert error < min(3e-4 * u0, bisected[-1])
    # Both faces see the same isolated double layer.
    assert face_potential(sol, 8.0, True) == pytest.approx(
        face_potential(sol, 8.0, False), abs=1e-4 * u0)
    assert gallery.grahame_charge(face_potential(sol, 8.0, False)) == pytest.approx(
        s, rel=1e-3)


@pytest.mark.parametrize("s, gap", [(2.0, 1.0), pytest.param(10.0, 0.5, marks=pytest.mark.slow)])
def test_long_parallel_plates_match_exact_charge_solution(s, gap):
    """Between long plates the mid-plane and gap-side surface potentials approach the
    exact constant-charge solution (first integral with s^2 = 2 (cosh u0 - cosh um)).
    No order is fitted: from h 1/8, where the surface layer is not resolved (errors of
    1 to 10 %), the errors fall by far more than second order, and on the tip-graded
    grids (not self-similar) they then level off near 1e-4 of the values."""
    um, us = gallery.parallel_plates_charge(gap, s)
    pair = pbgrid.PlatePair(30.0, gap)
    sols = solve_ladder(pair, pbgrid.ConstantCharge(s), 1 / 8, count=3)[::-1]
    mid = [abs(sol.u[np.argmin(np.abs(sol.grid.x - 15.0)), 0] - um) for sol in sols]
    surf = [abs(face_potential(sol, 15.0, facing_gap=True) - us) for sol in sols]
    assert mid[1] < mid[0] / 4 and surf[1] < surf[0] / 4       # at least second order
    assert mid[-1] < 1e-3 * um
    assert surf[-1] < 2e-3 * us


@pytest.mark.slow
def test_far_apart_charge_and_potential_plates_agree():
    """With u0 from Grahame, the force per length of plate (the ends' share removed by
    differencing two lengths) of constant-charge and constant-potential plates agree
    ever better as the plates move apart, and each matches its exact 1D pressure."""
    s = 2.0
    u0 = gallery.grahame_potential(s)
    gaps = (4.0, 8.0)
    diffs = []
    for gap in gaps:
        per_length = {}
        for surface in (pbgrid.ConstantCharge(s), pbgrid.ConstantPotential(u0)):
            f1 = pbgrid.compute_force(pbgrid.PlatePair(10.0, gap), surface, atol=0.0).total
            f2 = pbgrid.compute_force(pbgrid.PlatePair(20.0, gap), surface, atol=0.0).total
            per_length[surface.kind] = (f2 - f1) / 10.0
        cc, cp = per_length["constant_charge"], per_length["constant_potential"]
        assert cc == pytest.approx(gallery.parallel_plates_pressure_charge(gap, s), rel=2e-3)
        assert cp == pytest.approx(gallery.parallel_plates_pressure(gap, u0), rel=2e-3)
        diffs.append(abs(cc - cp) / cp)
    assert diffs[1] < 0.1 * diffs[0]
    assert diffs[1] < 2e-3


# --- the force -----------------------------------------------------------------------
def ladder_differences(pair, surface, grids, rtol=1e-3):
    """Spacings and successive differences of the mid-plane force on a ladder from h 1/8."""
    sols = solve_ladder(pair, surface, 1 / 8, count=grids, rtol=rtol)[::-1]
    hs = np.array([sol.spacing for sol in sols])
    return hs[1:], np.abs(np.diff([midplane_force(sol).total for sol in sols]))


def _slow(*cases):
    return [pytest.param(*case, marks=pytest.mark.slow) for case in cases]


# length, gap, angle, thickness, surface ("charge" s 3, or "potential" of the same
# isolated plate), grids from h 1/8, fitted order of the successive differences (measured
# fits, pinned to +-0.3 either way).
THICK = _slow(
    (3.0, 0.5, 60.0, 0.2, "charge", 4, 2.4), (3.0, 0.5, 60.0, 0.2, "charge", 5, 2.25),
    (4.0, 1.0, 20.0, 0.3, "charge", 5, 2.35), (3.0, 0.5, 60.0, 0.2, "potential", 5, 2.5))


@pytest.mark.parametrize("L, D, angle, t, kind, grids, order", THICK)
def test_thick_inclined_force_converges_at_second_order(L, D, angle, t, kind, grids, order):
    """Thick plates' convex corners make the field singular (r^(2/3)); the grid grades
    their cells like h^2 (`pbgrid.grid.corner_graded`), which makes the force converge
    at second order, monotonically (with corner cells ~h the order was 1.2-1.4)."""
    pair = pbgrid.PlatePair(L, D, angle, thickness=t)
    surface = (pbgrid.ConstantCharge(3.0) if kind == "charge"
               else pbgrid.ConstantPotential(gallery.grahame_potential(3.0)))
    hs, differences = ladder_differences(pair, surface, grids)
    assert np.all(differences[1:] < differences[:-1])          # monotone convergence
    assert fitted_order(hs, differences) == pytest.approx(order, abs=0.3)


# length, gap, angle, charge s, grids from h 1/8, fitted order of the differences
# (measured fits, pinned to +-0.3 either way). At
# 90 degrees the first difference is still pre-asymptotic (the steps' own orders are
# 0.7, 2.4, 2.5), so its fit over h 1/16..1/128 is lower.
THIN = _slow(
    (4.0, 1.0, 60.0, 3.0, 4, 2.6), (4.0, 1.0, 60.0, 3.0, 5, 2.4), (3.0, 0.5, 30.0, 3.0, 5, 2.35),
    (3.0, 0.5, 45.0, 3.0, 5, 2.25), (4.0, 1.0, 90.0, 2.0, 5, 1.9))


@pytest.mark.parametrize("L, D, angle, s, grids, order", THIN)
def test_thin_inclined_force_converges_at_second_order(L, D, angle, s, grids, order):
    """A thin plate's tips are cracks (u ~ r^(1/2)). On grids with tip cells ~h the force
    converged at first order, and constant charge was
    biased besides: the discrete fluxes left a spurious tip charge ~h^(1/2). The default
    grids grade the tips to cells ~h^2 and `pbgrid.grid.couplings.tip_couplings` removes
    that charge (solved tightly: algebraic error would blur the finest differences)."""
    hs, differences = ladder_differences(pbgrid.PlatePair(L, D, angle),
                                         pbgrid.ConstantCharge(s), grids, rtol=1e-7)
    assert np.all(differences[1:] < differences[:-1])          # monotone convergence
    assert fitted_order(hs, differences) == pytest.approx(order, abs=0.3)


CONFIGS = [(4.0, 1.0, 0.0, 0.0), (4.0, 1.0, 30.0, 0.0), (3.0, 0.5, 60.0, 0.0),
           (4.0, 1.0, 20.0, 0.3)]


@pytest.mark.parametrize("config", CONFIGS[:1] + _slow(*((c,) for c in CONFIGS[1:])))
def test_midplane_force_equals_contour_force(config):
    L, D, angle, t = config
    pair = pbgrid.PlatePair(L, D, angle, thickness=t)
    sols = [pbgrid.solve(pair, pbgrid.ConstantCharge(3.0), spacing=h, rtol=1e-6)
            for h in (1 / 32, 1 / 64)]
    mid = [midplane_force(s) for s in sols]
    xmin, xmax, ymin, ymax = pair.bounds
    rect = (xmin - 1.0, xmax + 1.0, ymin / 2.0, ymax + 1.0)
    cont = [pbgrid.contour_force(s, rect) for s in sols]
    discretisation = abs(mid[1].total - mid[0].total) + abs(cont[1].fy - cont[0].fy)
    assert abs(cont[1].fy - mid[1].total) <= discretisation + 1e-9
    assert abs(cont[1].fy - mid[1].total) <= 0.01 * mid[1].total
    assert abs(cont[1].fx) <= 0.01 * mid[1].total


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:compute_force:RuntimeWarning")
@pytest.mark.parametrize("config", [(2.0, 1.0, 30.0, 0.0), (4.0, 1.0, 0.0, 0.25)])
def test_compute_force_meets_accuracy_honestly(config):
    """compute_force's estimate covers the true error (against a finer answer; the
    reference may stop at its node budget short of 2e-4, so its own estimate counts)."""
    L, D, angle, t = config
    pair = pbgrid.PlatePair(L, D, angle, thickness=t)
    surface = pbgrid.ConstantCharge(3.0)
    f = pbgrid.compute_force(pair, surface, accuracy=1e-3)
    ref = pbgrid.compute_force(pair, surface, accuracy=2e-4, atol=0.0)
    assert f.error_estimate <= 1e-3 * f.total
    assert abs(f.total - ref.total) <= 2.0 * f.error_estimate + ref.error_estimate


# Charged entries of the cost benchmark's sample (`pbgrid.bench.sample`) whose ladder
# stops a grid earlier with a third of the finest change as the estimate's floor than
# with the whole change (benchmarks/calibrate_charge.py), apart from those checked by
# tests/test_honesty.py and the thick ones that take minutes.
EARLY_STOPS = (40, 41, 43, 51, 59)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:compute_force:RuntimeWarning")   # the reference's budget
@pytest.mark.parametrize("index", EARLY_STOPS)
def test_estimate_is_honest_where_the_calibrated_floor_saves_a_grid(index):
    """True error at most twice the estimate, against compute_force at a fifth of the
    entry's estimate (relative and absolute), whose own estimate is well below it."""
    from pbgrid.bench.sample import inputs, sample

    pair, surface = inputs(sample()[index])
    f = pbgrid.compute_force(pair, surface)
    share = f.error_estimate / 5.0
    ref = pbgrid.compute_force(pair, surface, accuracy=share / abs(f.total), atol=share)
    assert f.error_estimate <= max(1e-3 * abs(f.total), 1e-4)
    assert ref.error_estimate <= 0.5 * f.error_estimate
    assert abs(f.total - ref.total) <= 2.0 * f.error_estimate


@pytest.mark.slow
def test_compute_force_estimate_covers_a_tightly_solved_finer_grid():
    """Graded grids are not bisections of each other and their force is not
    F* + a h + b h^2: fitting that model to compute_force's ladder (29.903, 29.686,
    29.676 at h 1/8, 1/16, 1/32) gave 29.732 +- 0.019 against 29.676 on finer grids.
    The second-order Richardson step (`pbgrid.force.extrapolate_second_order`) is what
    compute_force uses on them."""
    pair = pbgrid.PlatePair(4.0, 1.0)
    surface = pbgrid.ConstantCharge(3.0)
    f = pbgrid.compute_force(pair, surface)
    sols = solve_ladder(pair, surface, 1 / 32, count=3, rtol=1e-7)
    fine, coarser = (midplane_force(sol).total for sol in sols[:2])
    assert f.error_estimate <= 1e-3 * f.total
    assert abs(f.total - fine) <= f.error_estimate + abs(fine - coarser)


# --- the solver ----------------------------------------------------------------------
def test_a_ladder_too_coarse_for_the_layers_starts_again_finer():
    """Length 50, gap 10, 90 degrees, s 17, thickness 0.1: the default coarsest grid
    (spacing 1/4) leaves the maximum principle's bounds; compute_force starts its ladder
    again at 1/8, which is the ladder a user gets by asking for that spacing."""
    pair, surface = pbgrid.PlatePair(50.0, 10.0, 90.0, 0.1), pbgrid.ConstantCharge(17.0)
    assert pbgrid.refine.default_start_spacing(pair) == 0.25
    with pytest.raises(pbgrid.ConvergenceError, match="screening length"):
        pbgrid.compute_force(pair, surface, spacing=0.25)      # a given spacing is kept
    force = pbgrid.compute_force(pair, surface)
    again = pbgrid.compute_force(pair, surface, spacing=0.125)
    assert force.total == again.total and force.error_estimate == again.error_estimate
    assert force.error_estimate <= 1e-3 * force.total or force.error_estimate <= 1e-4


def test_fas_and_sor_agree():
    pair = pbgrid.PlatePair(2.0, 0.5, 30.0)
    surface = pbgrid.ConstantCharge(3.0)
    fas = pbgrid.solve(pair, surface, spacing=1 / 16, margin=4.0, rtol=1e-7)
    sor = pbgrid.solve(pair, surface, spacing=1 / 16, margin=4.0, rtol=1e-7, method="sor")
    assert sor.iterations > 50
    assert np.abs(fas.u - sor.u).max() < 1e-5


@pytest.mark.parametrize("s", [0.1, 100.0, 300.0])
@pytest.mark.parametrize("angle", [0.0, 45.0])
def test_charge_range_converges_with_both_methods(s, angle):
    pair = pbgrid.PlatePair(2.0, 0.5, angle)
    for method in ("fas", "sor"):
        sol = pbgrid.solve(pair, pbgrid.ConstantCharge(s), spacing=1 / 16, margin=4.0,
                           method=method, rtol=1e-4)
        assert sol.residual_history[-1] <= 1e-4 * sol.truncation_error
        assert np.isfinite(sol.u).all()
        low, high = sol.surface_potential
        # Closer plates raise the potential above the isolated plate's; on this coarse grid,
        # where the layer is not resolved at s 100 and 300, to within 10 % of it at least.
        assert 0.0 < low < high
        assert high > 0.9 * gallery.grahame_potential(s)


@pytest.mark.parametrize("angle, finest", _slow((0.0, 1 / 32), (30.0, 1 / 32), (90.0, 1 / 32)))
def test_multigrid_factor_bounded_for_charge(angle, finest):
    pair = pbgrid.PlatePair(4.0, 1.0, angle)
    surface = pbgrid.ConstantCharge(5.0)
    worst = [cycle_factors(pair, surface, h).max() for h in (1 / 8, finest)]
    assert max(worst) <= 0.2
    assert worst[-1] <= worst[0] + 0.05


@pytest.mark.parametrize("h", _slow((1 / 16,), (1 / 64,)))
def test_acceleration_lowers_the_cycle_factor_near_graded_tips(h, numerics):
    """With the tips graded (cells ~h^2) the error that jumps across the slit near a tip
    converges slowly, and more so on finer grids; the Krylov acceleration of the
    V-cycles (`pbgrid.multigrid.Acceleration`) removes it. Compared without it
    (acceleration depth 0) on the same grid."""
    pair = pbgrid.PlatePair(10.0, 1.0, 90.0)
    surface = pbgrid.ConstantCharge(5.0)
    accelerated = cycle_factors(pair, surface, h).max()
    numerics(acceleration_depth=0)
    plain = cycle_factors(pair, surface, h).max()
    assert accelerated < 0.85 * plain, (accelerated, plain)


THICK_60 = pbgrid.PlatePair(3.0, 0.5, 60.0, thickness=0.2)


def _thick_surface(kind):
    return (pbgrid.ConstantPotential(gallery.grahame_potential(3.0)) if kind == "potential"
            else pbgrid.ConstantCharge(3.0))


@pytest.mark.parametrize("kind, h", _slow(*((kind, h) for h in (1 / 32, 1 / 64)
                                             for kind in ("potential", "charge"))))
def test_crossing_windows_lower_the_factor_on_corner_graded_grids(kind, h, numerics):
    """Thick plates' corners are graded to cells ~h^2; where two corners' lines of tiny
    cells cross away from the plate, the global smoother barely reaches the patch of
    cells ~h^2 in both directions, and the V-cycle factor grows under refinement. Local
    relaxation windows there (`Numerics.ghost_width`) lower it: compared without them
    (ghost_width 0) on the same grid."""
    surface = _thick_surface(kind)
    with_windows = cycle_factors(THICK_60, surface, h).max()
    numerics(ghost_width=0.0)
    without = cycle_factors(THICK_60, surface, h).max()
    assert with_windows < without, (with_windows, without)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["potential", "charge"])
def test_multigrid_factor_on_corner_graded_grid(kind):
    """The factor on corner-graded grids stays bounded and does not grow from h 1/16 to
    1/64 (by more than the crossing windows leave)."""
    worst = [cycle_factors(THICK_60, _thick_surface(kind), h).max()
             for h in (1 / 16, 1 / 32, 1 / 64)]
    assert max(worst) <= 0.2, worst
    assert worst[-1] <= worst[0] + 0.03, worst


def test_band_relaxation_solves_the_band_on_its_full_equations():
    # An inclined plate, so that the band holds rows with extra couplings.
    from pbgrid import multigrid as MG
    pair = pbgrid.PlatePair(3.0, 0.8, 35.0)
    lev = build_levels(pair, 1.5, 1 / 16, margin=3.0, charge=3.0)[0]
    rows = lev.charge.band.rows
    corr = lev.couplings
    assert corr is not None and np.isin(corr.rows, rows).all()
    cut = (lev.tE < 1) | (lev.tW < 1) | (lev.tN < 1) | (lev.tS < 1)
    assert np.isin(np.flatnonzero(cut & (lev.active != 0)), rows).all()
    assert (lev.active.ravel()[rows] != 0).all()
    rng = np.random.default_rng(5)
    u = np.where(lev.active != 0, rng.uniform(0.5, 2.0, lev.shape), lev.fixed)
    f = np.zeros(lev.shape)
    r = np.zeros(lev.shape)
    OP.residual(lev, u, f, r)
    before = np.abs(r.ravel()[rows]).max()
    outside = np.setdiff1d(np.flatnonzero(lev.active != 0), rows)
    kept = u.ravel()[outside].copy()
    MG.relax_band(lev, u, f, sweeps=400)
    OP.residual(lev, u, f, r)
    # The band's equations (extra couplings included) are solved, nothing else moved.
    assert np.abs(r.ravel()[rows]).max() < 1e-8 * before
    np.testing.assert_array_equal(u.ravel()[outside], kept)


def test_surface_potential_report():
    pair = pbgrid.PlatePair(4.0, 1.0, 30.0)
    cp = pbgrid.solve(pair, pbgrid.ConstantPotential(2.5), spacing=1 / 16)
    assert cp.surface_potential == (2.5, 2.5)
    cc = pbgrid.solve(pair, pbgrid.ConstantCharge(3.0), spacing=1 / 16)
    low, high = cc.surface_potential
    samples = cc.surface_samples
    # The far tips, most exposed to the open electrolyte, are the lowest; the near ends,
    # facing each other across the narrowest gap, are within 0.2 of the highest (which lies
    # a little further along the plate).
    assert samples.x.values[np.argmin(samples.u.values)] > samples.x.values.max() - 0.1
    near = samples.x.values < 0.5
    assert samples.u.values[near].max() == pytest.approx(high, abs=0.2)
    assert np.all(np.abs(np.hypot(samples.nx, samples.ny) - 1.0) < 1e-12)
    # The plate nodes in the potential carry surface values, not the starting guess.
    on = cc.grid.on_plate
    assert low - 0.1 <= cc.u[on].min() and cc.u[on].max() <= high + 0.1


def test_sign_of_charge_does_not_change_force():
    pair = pbgrid.PlatePair(3.0, 1.0, 40.0)
    plus = pbgrid.solve(pair, pbgrid.ConstantCharge(4.0), spacing=1 / 16)
    minus = pbgrid.solve(pair, pbgrid.ConstantCharge(-4.0), spacing=1 / 16)
    np.testing.assert_allclose(minus.u, -plus.u, atol=1e-6)
    assert midplane_force(plus).total == pytest.approx(midplane_force(minus).total, rel=1e-6)


@pytest.mark.parametrize("value, match", [(float("nan"), "not finite"),
                                          (1e200, "charge s = 1e\\+200"),
                                          ("2", "must be a real number")])
def test_bad_charge(value, match):
    with pytest.raises((ValueError, TypeError), match=match):
        pbgrid.ConstantCharge(value)


@pytest.mark.parametrize("pair", [pbgrid.PlatePair(10.0, 1.0), pbgrid.PlatePair(10.0, 1.0, 30.0),
                                  pbgrid.PlatePair(3.0, 0.5, 60.0, thickness=0.2),
                                  pbgrid.PlatePair(1.0, 0.1, 175.0)])
def test_patch_build_equals_whole_grid_build(pair, monkeypatch):
    """build_charge_level builds the Neumann stencil on a patch around the plate; built on
    the whole grid (a patch pad no grid fills) every level of the hierarchy is the same,
    bit for bit: stencil, arms, extra couplings, band and transfer corrections. Only the
    control-volume ratio of nodes away from the plate (exactly 1 when pasted, 1 to
    rounding when computed) is not compared bit for bit; no computation reads it."""
    from pbgrid.grid import neumann as N
    c = make_coordinates(pair, 1 / 16)
    levels = [(c.x[::2 ** m], c.y[::2 ** m], c.h * 2 ** m) for m in range(c.coarsenings + 1)]
    patch = [N.build_charge_level(pair, x, y, h, 3.0, 1.0) for x, y, h in levels]
    monkeypatch.setattr(N, "_PATCH_PAD", 10 ** 9)
    whole = [N.build_charge_level(pair, x, y, h, 3.0, 1.0) for x, y, h in levels]
    for p, w in zip(patch, whole):
        for name in ("cE", "cW", "cN", "cS", "cC", "b", "active", "fixed", "on_plate", "tE",
                     "tW", "tN", "tS", "end_windows"):
            np.testing.assert_array_equal(getattr(p, name), getattr(w, name), err_msg=name)
        for name in ("i", "j", "bx", "by", "a", "d0", "c_opp", "opp", "c_across", "across",
                     "width", "on_node", "h_opp", "s", "nx", "ny", "length"):
            np.testing.assert_array_equal(getattr(p.charge.arms, name),
                                          getattr(w.charge.arms, name), err_msg=name)
        pc, wc = p.couplings, w.couplings
        assert (pc is None) == (wc is None)
        if pc is not None:
            for a, b in ((pc.rows, wc.rows), (pc.c0, wc.c0), (pc.matrix.indptr, wc.matrix.indptr),
                         (pc.matrix.indices, wc.matrix.indices), (pc.matrix.data, wc.matrix.data)):
                np.testing.assert_array_equal(a, b)
        for part in ("band", "transfer"):
            for a, b in zip(vars(getattr(p.charge, part)).values(),
                            vars(getattr(w.charge, part)).values()):
                np.testing.assert_array_equal(a, b, err_msg=part)
        np.testing.assert_allclose(p.charge.volume_ratio, w.charge.volume_ratio, rtol=1e-15)


def test_a_layer_too_thin_for_any_float_is_reported_not_divided_by():
    # s = 1e6: the screening length at the surface underflows to 0; the warning says the
    # layer is unresolved (it had been a ZeroDivisionError).
    with pytest.warns(RuntimeWarning, match="inf screening lengths"):
        pbgrid.solve(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantCharge(1e6), spacing=0.25)

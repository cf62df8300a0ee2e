"""The Newton + sparse direct baseline: same discrete problem, same answer as FAS."""

import numpy as np
import pytest

import pbgrid
import pbgrid.operator as OP
from pbgrid.baseline import newton_direct
from pbgrid.grid import build_levels
from pbgrid.solver import solve_levels

SPACING = 1.0 / 8.0
CASES = [
    pytest.param(pbgrid.PlatePair(4.0, 1.0), 2.0, id="parallel"),
    pytest.param(pbgrid.PlatePair(4.0, 1.0, angle=30.0), 2.0, id="inclined-30"),
]


def charge_level():
    """An inclined constant-charge level: its extra couplings are part of the operator."""
    level = build_levels(pbgrid.PlatePair(2.0, 0.5, 40.0), 1.5, SPACING, margin=2.0,
                         charge=3.0)[0]
    assert level.couplings is not None
    return level


@pytest.mark.parametrize("kind", ["potential", "charge"])
def test_linear_matrix_is_the_operators_linear_part(kind):
    """A(u) = M u - b + sinh(u) + c0 at the unknowns, with A from the stencil kernels."""
    if kind == "potential":
        level = build_levels(pbgrid.PlatePair(4.0, 1.0, 30.0), 2.0, SPACING)[0]
    else:
        level = charge_level()
    matrix, nodes = OP.linear_matrix(level)
    u = level.fixed.copy()
    u.flat[nodes] = np.random.default_rng(1).uniform(-1.0, 2.0, nodes.size)
    c0 = np.zeros(u.size)
    if level.couplings is not None:
        c0[level.couplings.rows] = level.couplings.c0
    ours = (matrix @ u.flat[nodes] - level.b.flat[nodes] + np.sinh(u.flat[nodes])
            + c0[nodes])
    kernel = np.empty(level.shape)
    OP.apply(level, u, kernel)
    np.testing.assert_allclose(ours, kernel.flat[nodes], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("pair, u0", CASES)
def test_agrees_with_fas(pair, u0):
    level = build_levels(pair, u0, SPACING)[0]
    u, iterations, history = newton_direct(level)
    assert history[-1] <= 1e-10 * history[0]
    assert len(history) == iterations + 1
    fas = pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=SPACING, method="fas",
                       rtol=1e-8)
    assert u.shape == fas.u.shape
    assert np.max(np.abs(u - fas.u)) < 1e-6
    np.testing.assert_array_equal(u[level.active == 0], level.fixed[level.active == 0])


def test_agrees_with_fas_at_constant_charge():
    level = charge_level()
    u, _, history = newton_direct(level)
    assert history[-1] <= 1e-10 * history[0]
    fas, *_ = solve_levels(
        build_levels(pbgrid.PlatePair(2.0, 0.5, 40.0), 1.5, SPACING, margin=2.0, charge=3.0),
        rtol=1e-9)
    act = level.active != 0
    assert np.max(np.abs(u - fas)[act]) < 1e-6


@pytest.mark.parametrize("pair, u0", CASES)
def test_quadratic_convergence(pair, u0):
    level = build_levels(pair, u0, SPACING)[0]
    _, _, history = newton_direct(level)
    r = np.asarray(history)
    # Quadratic convergence: each contraction factor is about the square of the previous
    # one. Over the last three steps each factor is at most the previous one to the power
    # 1.5 (linear convergence, a constant factor, fails that whatever the factor; the
    # measured margins are 2.5x to 40x).
    q = r[-3:] / r[-4:-1]
    assert q[0] < 1e-1
    assert q[1] <= q[0] ** 1.5 and q[2] <= q[1] ** 1.5, q


def test_large_potential_converges():
    level = build_levels(pbgrid.PlatePair(4.0, 1.0), 10.0, SPACING)[0]
    u, _, history = newton_direct(level)
    assert history[-1] <= 1e-10 * history[0]
    assert np.all(np.isfinite(u)) and u.max() == pytest.approx(10.0)


def test_failure_raises_convergence_error():
    level = build_levels(pbgrid.PlatePair(4.0, 1.0), 10.0, SPACING)[0]
    with pytest.raises(pbgrid.ConvergenceError) as info:
        newton_direct(level, maxiter=1)
    assert info.value.iterations == 1
    assert info.value.residual > info.value.target


@pytest.mark.parametrize("kwargs", [{"rtol": 0.0}, {"atol": -1.0}, {"maxiter": 0}])
def test_bad_options(kwargs):
    level = build_levels(pbgrid.PlatePair(4.0, 1.0), 2.0, SPACING)[0]
    with pytest.raises(ValueError):
        newton_direct(level, **kwargs)


@pytest.mark.parametrize("kind", ["potential", "charge"])
def test_newton_amg_matches_newton_direct(kind):
    """The same Newton steps with AMG linear solves reach the same discrete solution."""
    pytest.importorskip("pyamg")
    from pbgrid.baseline import newton_amg

    level = (build_levels(pbgrid.PlatePair(4.0, 1.0, 30.0), 2.0, SPACING)[0]
             if kind == "potential" else charge_level())
    u_direct, _, _ = newton_direct(level)
    u_amg, steps, history = newton_amg(level)
    assert history[-1] <= 1e-10 * history[0]
    assert steps >= 1
    assert np.max(np.abs(u_amg - u_direct)) < 1e-8

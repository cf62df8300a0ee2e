"""The Newton + sparse direct baseline: same discrete problem, same answer as FAS."""

import numpy as np
import pytest

import pbgrid
from pbgrid.baseline import _linear_part, newton_direct
from pbgrid.grid import build_levels

np.seterr(all="raise", under="ignore")

SPACING = 1.0 / 8.0
CASES = [
    pytest.param(pbgrid.PlatePair(4.0, 1.0), 2.0, id="parallel"),
    pytest.param(pbgrid.PlatePair(4.0, 1.0, angle=30.0), 2.0, id="inclined-30"),
]


def _operator_twin(level, u):
    """A(u) at active nodes, written straight from the stencil formula in pbgrid.grid."""
    uE = np.zeros_like(u); uE[:-1] = u[1:]
    uW = np.zeros_like(u); uW[1:] = u[:-1]
    uN = np.zeros_like(u); uN[:, :-1] = u[:, 1:]
    uS = np.zeros_like(u); uS[:, 1:] = u[:, :-1]
    a = (level.cC * u - (level.cE * uE + level.cW * uW + level.cN * uN + level.cS * uS)
         - level.b + np.sinh(u))
    return a[level.active != 0]


@pytest.mark.parametrize("pair, u0", CASES)
def test_linear_part_matches_stencil(pair, u0):
    level = build_levels(pair, u0, SPACING)[0]
    a0, nodes, _ = _linear_part(level)
    u = level.fixed.copy()
    u.flat[nodes] = np.random.default_rng(1).uniform(-1.0, u0, nodes.size)
    ours = a0 @ u.flat[nodes] - level.b.flat[nodes] + np.sinh(u.flat[nodes])
    np.testing.assert_allclose(ours, _operator_twin(level, u), rtol=1e-13, atol=1e-10)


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


@pytest.mark.parametrize("pair, u0", CASES)
def test_quadratic_convergence(pair, u0):
    level = build_levels(pair, u0, SPACING)[0]
    _, _, history = newton_direct(level)
    r = np.asarray(history)
    # Quadratic convergence: each contraction factor is about the square of the previous
    # one (linear convergence would keep it constant, which this bound rejects once q1
    # is small).
    q1, q2 = r[-2] / r[-3], r[-1] / r[-2]
    assert q1 < 1e-1
    assert q2 <= 100.0 * q1 ** 2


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

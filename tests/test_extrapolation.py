"""Extrapolation beyond a table against direct solves (compute_force), on tables of one
or two real entries along the extrapolated axis."""

import numpy as np
import pytest

import pbgrid
from pbgrid.interpolate import ForceTable

pytestmark = pytest.mark.slow


def solve(length, gap, angle, u0=4.0):
    return pbgrid.compute_force(pbgrid.PlatePair(length, gap, angle),
                                pbgrid.ConstantPotential(u0), accuracy=1e-3, atol=0.0)


def line_table(axis, nodes, fixed):
    forces = [solve(**dict(fixed, **{axis: x})) for x in nodes]
    F = np.array([f.total for f in forces])
    return ForceTable({axis: np.array(nodes)},
                      {"F_total": F, "F_maxwell": np.array([f.maxwell for f in forces]),
                       "x_center": np.array([f.x_center for f in forces])},
                      "potential", fixed=dict(fixed, potential=4.0, thickness=0.0))


@pytest.mark.parametrize("angle", [0.0, 45.0])
def test_beyond_the_largest_gap(angle):
    """Screened decay with the finite plates' algebraic factor, from the last gap cell:
    measured 4e-4 two Debye lengths beyond, against 4 % for exp(-D) alone."""
    fixed = {"length": 2.0, "angle": angle}
    table = line_table("gap", [10.0, 11.0], fixed)
    want = solve(gap=12.0, **fixed)
    got = table.force(gap=12.0, out_of_range="extrapolate")
    assert got.total == pytest.approx(want.total, rel=2e-3)
    assert abs(got.x_center - want.x_center) < 0.01 * 2.0


@pytest.mark.parametrize("angle,rel", [(0.0, 1e-4), (2.0, 1e-3), (5.0, 1e-3), (10.0, 2e-3),
                                       (30.0, 1e-3)])
def test_beyond_the_longest_plate(angle, rel):
    """Parallel plates: F(L) = F(Lmax) + (L - Lmax) P(D), measured to a few 1e-6;
    inclined plates saturate; in between the strip under the 1D pressure of its local
    gap (the pressure of the near end decaying like exp(-(local gap - D)) had given
    138.65 at 5 deg against the direct solve's 135.74 +- 0.13)."""
    fixed = {"gap": 1.0, "angle": angle}
    table = line_table("length", [20.0], fixed)
    want = solve(length=30.0, **fixed)
    got = table.force(length=30.0, out_of_range="extrapolate")
    assert got.total == pytest.approx(want.total, rel=rel)
    assert abs(got.x_center - want.x_center) < 0.01 * 30.0
    assert got.maxwell == pytest.approx(want.maxwell, rel=0.01)

"""Nonlinear red-black SOR on the finest level: the second method, for checks."""

from __future__ import annotations

import math

from .grid import Level


def optimal_omega(lev: Level) -> float:
    """SOR factor from the Jacobi spectral radius of the linearised far-field operator.

    For -laplacian(u) + u on an nx x ny box of spacing h the Jacobi radius is
    rho = (cos(pi/nx) + cos(pi/ny)) / 2 * (4/h^2) / (4/h^2 + 1) (the +1 is sinh'(0)),
    and Young's formula gives omega = 2 / (1 + sqrt(1 - rho^2)); the nominal spacing
    stands in for the nearly uniform one.
    """
    nx, ny = lev.shape
    a = 4.0 / lev.h**2
    rho = 0.5 * (math.cos(math.pi / (nx - 1)) + math.cos(math.pi / (ny - 1))) * a / (a + 1.0)
    return 2.0 / (1.0 + math.sqrt(max(0.0, 1.0 - rho * rho)))

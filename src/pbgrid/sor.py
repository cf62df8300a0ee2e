"""Nonlinear red-black SOR on the finest level: the second method, for checks."""

from __future__ import annotations

import math

from .grid import Level


def optimal_omega(lev: Level) -> float:
    """SOR factor from the Jacobi spectral radius of the linearised far-field operator.

    For -laplacian(u) + u on an nx x ny box the Jacobi radius is
    rho = (2 cos(pi/nx)/hx^2 + 2 cos(pi/ny)/hy^2) / (2/hx^2 + 2/hy^2 + 1) (the +1 is
    sinh'(0)), and Young's formula gives omega = 2 / (1 + sqrt(1 - rho^2)).
    """
    nx, ny = lev.shape
    ax, ay = 2.0 / lev.hx**2, 2.0 / lev.hy**2
    rho = (ax * math.cos(math.pi / (nx - 1)) + ay * math.cos(math.pi / (ny - 1))) / (ax + ay + 1.0)
    return 2.0 / (1.0 + math.sqrt(max(0.0, 1.0 - rho * rho)))

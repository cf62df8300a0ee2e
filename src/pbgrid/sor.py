"""Nonlinear red-black SOR on the finest level: the second method, for checks."""

from __future__ import annotations

import math

import numpy as np

from . import multigrid as MG
from . import operator as OP
from .grid import Level
from .settings import NUMERICS

__all__ = ["optimal_omega", "solve_sor"]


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


def solve_sor(levels: list[Level], f, rtol: float, atol: float, maxiter: int, callback=None):
    """SOR sweeps on ``levels[0]`` until the residual meets the same target as FAS (the
    truncation error is estimated with the next level); every `Numerics.sor_check`
    sweeps the residual is checked. Returns (u, residual history, sweeps, tau)."""
    fine = levels[0]
    u = fine.fixed.copy()
    r = np.zeros(fine.shape)
    omega = optimal_omega(fine)
    history = []
    it = 0
    while it < maxiter:
        n = min(NUMERICS.sor_check, maxiter - it)
        MG.smooth(fine, u, f, n, omega=omega)
        it += n
        OP.residual(fine, u, f, r)
        res = MG.norm(fine, r)
        history.append(res)
        if callback is not None:
            callback(it, res)
        if not np.isfinite(res):
            break
        tau = MG.truncation_norm(levels, u) / NUMERICS.tau_ratio
        if res <= MG.stop_target(tau, rtol, atol):
            return u, history, it, tau
    MG.fail("sor", res, MG.stop_target(MG.truncation_norm(levels, u) / NUMERICS.tau_ratio,
                                       rtol, atol), it)

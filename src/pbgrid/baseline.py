"""Newton's method with a sparse direct solver: the baseline that FAS is timed against.

It solves exactly the discrete equations of a `Level`, A(u) = 0 over the active nodes
(`pbgrid.operator`), so its solution is the one multigrid converges to. Each Newton step
assembles the Jacobian J = M + diag(cosh u), where M is the linear part of A
(`pbgrid.operator.linear_matrix`), and factorises it with SuperLU
(`scipy.sparse.linalg.spsolve`). The cost per step grows faster than the number of
unknowns (fill-in of the factors), which is what the benchmarks compare multigrid's
linear cost against. `newton_amg` takes the same Newton steps with each linear system
solved by algebraic multigrid (pyamg, when installed) instead: the general-purpose
alternative to a purpose-built nonlinear multigrid.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import operator as OP
from .errors import ConvergenceError
from .grid import Level

__all__ = ["newton_direct", "newton_amg"]

# Smallest line-search factor tried before the step is declared a failure: 2**-30.
MAX_HALVINGS = 30
# Fill-reducing column ordering for SuperLU. The five-point pattern is (structurally)
# symmetric, so minimum degree on A^T + A suits it; it factorised these grids ~20 %
# faster than scipy's default COLAMD at 2e5 unknowns, keeping the baseline fair.
ORDERING = "MMD_AT_PLUS_A"
# Relative tolerance of each AMG-preconditioned Krylov solve: inexact Newton steps stay
# quadratic enough while the linear residual is well below the nonlinear one.
AMG_RTOL = 1e-8


def newton_direct(level: Level, rtol: float = 1e-10, atol: float = 0.0,
                  maxiter: int = 50) -> tuple[np.ndarray, int, list[float]]:
    """Solve the discrete Poisson-Boltzmann equations of one level by damped Newton.

    Every step solves J du = -F(u) with SuperLU and then halves the step until the
    Euclidean norm of the residual decreases (a backtracking line search on ||F||,
    along which the Newton direction is a descent direction). That is enough for
    surface potentials up to ~10 from the start u = 0 in the fluid; a trial iterate
    whose sinh overflows counts as "no decrease".

    Parameters
    ----------
    level : Level
        The grid and its discretisation, e.g. ``pbgrid.grid.build_levels(pair, u0, h)[0]``
        (constant charge included: the extra couplings are part of A).
    rtol : float
        Stop when the max-norm residual is at most ``rtol`` times the initial max-norm
        residual (that of u = fixed values). This is not the FAS criterion (residual
        against the truncation error): it asks for a much tighter solve, so the baseline
        is the "exact" discrete solution. Newton converges quadratically, so the extra
        steps this costs over a looser target are few.
    atol : float
        Also stop when the max-norm residual is at most ``atol``.
    maxiter : int
        Largest number of Newton steps (each one sparse LU factorisation).

    Returns
    -------
    u : ndarray, shape level.shape
        The potential, holding ``level.fixed`` at inactive nodes.
    iterations : int
        Newton steps taken.
    residual_history : list of float
        Max-norm residual before the first step and after each step
        (``iterations + 1`` entries).

    Raises
    ------
    ConvergenceError
        If the tolerance is not met within ``maxiter`` steps, or the line search finds
        no decrease.

    Examples
    --------
    >>> import pbgrid
    >>> from pbgrid.grid import build_levels
    >>> level = build_levels(pbgrid.PlatePair(4.0, 1.0), 2.0, 0.125)[0]
    >>> u, iterations, history = newton_direct(level)
    >>> history[-1] <= 1e-10 * history[0]
    True
    """
    return _newton(level, _direct, rtol, atol, maxiter)


def newton_amg(level: Level, rtol: float = 1e-10, atol: float = 0.0,
               maxiter: int = 50) -> tuple[np.ndarray, int, list[float]]:
    """`newton_direct` with each Newton step's linear system solved by pyamg.

    Classical (Ruge-Stuben) AMG V-cycles reduce each step's linear residual by 1e-8; the
    hierarchy is rebuilt every step (the Jacobian's diagonal changes). Ruge-Stuben suits
    the nonsymmetric embedded-boundary stencils and set up about 30 times faster than
    smoothed aggregation on these grids; pyamg's Krylov accelerators are pure Python and
    cost more than the cycles they save. Parameters, returns and errors as `newton_direct`.

    Raises
    ------
    ImportError
        If pyamg is not installed (``pip install pyamg``).
    """
    import pyamg  # noqa: F401 - fail before any work when it is missing

    return _newton(level, _amg, rtol, atol, maxiter)


def _direct(jac, rhs):
    return spla.spsolve(jac, rhs, permc_spec=ORDERING)


def _amg(jac, rhs):
    import pyamg

    # A sparse LU on the coarsest level: pyamg's default dense pseudo-inverse there took
    # seconds per solve.
    ml = pyamg.ruge_stuben_solver(jac, max_coarse=500, coarse_solver="splu")
    return ml.solve(rhs, tol=AMG_RTOL, maxiter=200)


def _newton(level, linear_solve, rtol, atol, maxiter):
    if not (rtol > 0.0 and atol >= 0.0):
        raise ValueError(f"rtol = {rtol!r} must be > 0 and atol = {atol!r} >= 0")
    maxiter = int(maxiter)
    if maxiter < 1:
        raise ValueError(f"maxiter = {maxiter!r} must be a positive integer")
    a0, nodes = OP.linear_matrix(level)
    u_full = level.fixed.astype(float).copy()
    out = np.empty(level.shape)
    v = u_full.ravel()[nodes]

    def residual(w):
        """A(u) at the unknowns for u = w there (a sinh that overflows gives inf)."""
        u_full.ravel()[nodes] = w
        OP.apply(level, u_full, out)
        return out.ravel()[nodes]

    def l2(r):
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.linalg.norm(r))

    r = residual(v)
    res = float(np.max(np.abs(r)))
    history = [res]
    target = max(atol, rtol * res)
    norm = l2(r)
    iterations = 0
    while res > target:
        if iterations == maxiter:
            raise ConvergenceError(
                f"Newton did not converge: residual {res:.3e} after {iterations} steps, "
                f"target {target:.3e}", residual=res, target=target, iterations=iterations)
        jac = (a0 + sp.diags(np.cosh(v), format="csr")).tocsr()
        dv = linear_solve(jac, -r)
        t = 1.0
        for _ in range(MAX_HALVINGS):
            trial = v + t * dv
            r_trial = residual(trial)
            norm_trial = l2(r_trial)
            if np.isfinite(norm_trial) and norm_trial < norm:
                break
            t *= 0.5
        else:
            raise ConvergenceError(
                f"Newton line search found no decrease: residual {res:.3e} after "
                f"{iterations} steps, target {target:.3e}", residual=res, target=target,
                iterations=iterations)
        v, r, norm = trial, r_trial, norm_trial
        res = float(np.max(np.abs(r)))
        history.append(res)
        iterations += 1
    u_full.flat[nodes] = v
    return u_full, iterations, history

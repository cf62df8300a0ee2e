"""Newton's method with a sparse direct solver: the baseline that FAS is timed against.

It solves exactly the discrete equations of a `Level` (see `pbgrid.grid`),

    F(u)_P = cC u_P - (cE u_E + cW u_W + cN u_N + cS u_S) - b + sinh(u_P) = 0,

over the active nodes only, so its solution is the one multigrid converges to. Each
Newton step assembles the Jacobian J = A0 + diag(cosh u), where A0 is the linear
five-point part, and factorises it with SuperLU (`scipy.sparse.linalg.spsolve`).
The cost per step grows faster than the number of unknowns (fill-in of the factors),
which is what the benchmarks compare multigrid's linear cost against.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import ConvergenceError
from .grid import Level

__all__ = ["newton_direct"]

# Smallest line-search factor tried before the step is declared a failure: 2**-30.
MAX_HALVINGS = 30
# Fill-reducing column ordering for SuperLU. The five-point pattern is (structurally)
# symmetric, so minimum degree on A^T + A suits it; it factorised these grids ~20 %
# faster than scipy's default COLAMD (measured at 2e5 unknowns), keeping the baseline fair.
ORDERING = "MMD_AT_PLUS_A"


def _linear_part(level: Level) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """A0 over the active nodes, the flat indices of the unknowns and the node -> row map.

    Neighbour coefficients are zero towards fixed nodes and cut arms (their values are in
    ``b``), so every non-zero coefficient at an active node points to another unknown.
    """
    nx, ny = level.shape
    act = level.active.ravel() != 0
    nodes = np.flatnonzero(act)
    row_of = np.full(nx * ny, -1, dtype=np.int64)
    row_of[nodes] = np.arange(nodes.size)
    rows = [np.arange(nodes.size)]
    cols = [np.arange(nodes.size)]
    vals = [level.cC.ravel()[nodes]]
    # Flat offsets of the E, W, N, S neighbours for arrays indexed [i, j].
    for c, offset in ((level.cE, ny), (level.cW, -ny), (level.cN, 1), (level.cS, -1)):
        cv = c.ravel()[nodes]
        nz = cv != 0.0
        nb = row_of[nodes[nz] + offset]
        if np.any(nb < 0):
            raise ValueError("level has a non-zero stencil coefficient towards a fixed node; "
                             "build it with pbgrid.grid.build_levels")
        rows.append(np.flatnonzero(nz))
        cols.append(nb)
        vals.append(-cv[nz])
    n = nodes.size
    a0 = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(n, n))
    return a0, nodes, row_of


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
        The grid and its discretisation, e.g. ``pbgrid.grid.build_levels(pair, u0, h)[0]``.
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
    if not (rtol > 0.0 and atol >= 0.0):
        raise ValueError(f"rtol = {rtol!r} must be > 0 and atol = {atol!r} >= 0")
    maxiter = int(maxiter)
    if maxiter < 1:
        raise ValueError(f"maxiter = {maxiter!r} must be a positive integer")
    a0, nodes, _ = _linear_part(level)
    b = level.b.ravel()[nodes]
    u_full = level.fixed.astype(float).copy()
    v = u_full.ravel()[nodes]

    def residual(w):
        with np.errstate(over="ignore", invalid="ignore"):
            return a0 @ w - b + np.sinh(w)

    r = residual(v)
    res = float(np.max(np.abs(r)))
    history = [res]
    target = max(atol, rtol * res)
    l2 = float(np.linalg.norm(r))
    iterations = 0
    while res > target:
        if iterations == maxiter:
            raise ConvergenceError(
                f"Newton did not converge: residual {res:.3e} after {iterations} steps, "
                f"target {target:.3e}", residual=res, target=target, iterations=iterations)
        jac = (a0 + sp.diags(np.cosh(v), format="csr")).tocsr()
        dv = spla.spsolve(jac, -r, permc_spec=ORDERING)
        t = 1.0
        for _ in range(MAX_HALVINGS):
            trial = v + t * dv
            r_trial = residual(trial)
            l2_trial = float(np.linalg.norm(r_trial))
            if np.isfinite(l2_trial) and l2_trial < l2:
                break
            t *= 0.5
        else:
            raise ConvergenceError(
                f"Newton line search found no decrease: residual {res:.3e} after "
                f"{iterations} steps, target {target:.3e}", residual=res, target=target,
                iterations=iterations)
        v, r, l2 = trial, r_trial, l2_trial
        res = float(np.max(np.abs(r)))
        history.append(res)
        iterations += 1
    u_full.flat[nodes] = v
    return u_full, iterations, history

"""Numba line smoother: alternating zebra line relaxation with a Newton step per line.

On stretched grids a cell can be much longer than it is wide (along the gap, or above a
refined plate end), and point Gauss-Seidel then stops smoothing the error in the long
direction. Relaxing whole lines at once cures that: each line takes one Newton step,
(cC + cosh u) du - cN du_N - cS du_S = r along a column (or the x analogue along a row),
solved exactly by the Thomas algorithm with the other lines held fixed. Lines of one
parity do not touch each other, so they are relaxed in parallel; the x and y passes
together are robust for stretching in either direction.

Scratch arrays a, d, c, g of the grid's shape hold the tridiagonal systems; column i
uses [i, :] and row j uses [:, j], so parallel lines never share memory.
"""

from __future__ import annotations

import math

from numba import prange

from ._config import njit, pjit

# Rows relaxed together by one thread (see `_rows`): even so several share cache lines.
ROW_BLOCK = 16


@njit
def _residual_diag(u, f, cE, cW, cN, cS, cC, b, i, j):
    s = (cE[i, j] * u[i + 1, j] + cW[i, j] * u[i - 1, j]
         + cN[i, j] * u[i, j + 1] + cS[i, j] * u[i, j - 1])
    e = math.exp(u[i, j])
    ie = 1.0 / e
    r = f[i, j] - (cC[i, j] * u[i, j] - s - b[i, j] + 0.5 * (e - ie))
    return r, cC[i, j] + 0.5 * (e + ie)


@njit
def _column(u, f, cE, cW, cN, cS, cC, b, active, maxstep, i, lo, di, up, rhs):
    ny = u.shape[1]
    for j in range(ny):
        if active[i, j] == 0:
            lo[i, j] = 0.0; di[i, j] = 1.0; up[i, j] = 0.0; rhs[i, j] = 0.0
            continue
        r, dg = _residual_diag(u, f, cE, cW, cN, cS, cC, b, i, j)
        lo[i, j] = -cS[i, j]
        di[i, j] = dg
        up[i, j] = -cN[i, j]
        rhs[i, j] = r
    # Thomas algorithm (the matrix is diagonally dominant: cC >= cN + cS, cosh >= 1).
    for j in range(1, ny):
        m = lo[i, j] / di[i, j - 1]
        di[i, j] -= m * up[i, j - 1]
        rhs[i, j] -= m * rhs[i, j - 1]
    rhs[i, ny - 1] /= di[i, ny - 1]
    for j in range(ny - 2, -1, -1):
        rhs[i, j] = (rhs[i, j] - up[i, j] * rhs[i, j + 1]) / di[i, j]
    for j in range(ny):
        if active[i, j] != 0:
            du = min(max(rhs[i, j], -maxstep), maxstep)
            u[i, j] += du


@njit
def _rows(u, f, cE, cW, cN, cS, cC, b, active, maxstep, j0, j1, parity, lo, di, up, rhs):
    """Relax the rows j0 <= j < j1 of the given parity, all together.

    Row elements are ny apart in memory, so the Thomas sweeps run along x with the rows
    innermost: each cache line then serves several rows.
    """
    nx = u.shape[0]
    js = j0 + (j0 + parity) % 2
    for i in range(nx):
        for j in range(js, j1, 2):
            if active[i, j] == 0:
                lo[i, j] = 0.0; di[i, j] = 1.0; up[i, j] = 0.0; rhs[i, j] = 0.0
                continue
            r, dg = _residual_diag(u, f, cE, cW, cN, cS, cC, b, i, j)
            lo[i, j] = -cW[i, j]
            di[i, j] = dg
            up[i, j] = -cE[i, j]
            rhs[i, j] = r
    for i in range(1, nx):
        for j in range(js, j1, 2):
            m = lo[i, j] / di[i - 1, j]
            di[i, j] -= m * up[i - 1, j]
            rhs[i, j] -= m * rhs[i - 1, j]
    for j in range(js, j1, 2):
        rhs[nx - 1, j] /= di[nx - 1, j]
    for i in range(nx - 2, -1, -1):
        for j in range(js, j1, 2):
            rhs[i, j] = (rhs[i, j] - up[i, j] * rhs[i + 1, j]) / di[i, j]
    for i in range(nx):
        for j in range(js, j1, 2):
            if active[i, j] != 0:
                u[i, j] += min(max(rhs[i, j], -maxstep), maxstep)


@pjit
def smooth_lines(u, f, cE, cW, cN, cS, cC, b, active, sweeps, maxstep, lo, di, up, rhs):
    """``sweeps`` alternating zebra sweeps: even then odd columns, even then odd rows."""
    nx, ny = u.shape
    for _ in range(sweeps):
        for parity in range(2):
            for k in prange((nx - parity + 1) // 2):
                i = 2 * k + parity
                if 0 < i < nx - 1:
                    _column(u, f, cE, cW, cN, cS, cC, b, active, maxstep, i, lo, di, up, rhs)
        # Rows in blocks of ROW_BLOCK (the last row, the box edge, is not solved).
        nblocks = (ny - 1 + ROW_BLOCK - 1) // ROW_BLOCK
        for parity in range(2):
            for k in prange(nblocks):
                j0 = k * ROW_BLOCK
                j1 = min(j0 + ROW_BLOCK, ny - 1)
                _rows(u, f, cE, cW, cN, cS, cC, b, active, maxstep, j0, j1, parity,
                      lo, di, up, rhs)


@njit
def smooth_lines_serial(u, f, cE, cW, cN, cS, cC, b, active, sweeps, maxstep, lo, di, up, rhs):
    """`smooth_lines` on one thread (small grids)."""
    nx, ny = u.shape
    for _ in range(sweeps):
        for parity in range(2):
            for k in range((nx - parity + 1) // 2):
                i = 2 * k + parity
                if 0 < i < nx - 1:
                    _column(u, f, cE, cW, cN, cS, cC, b, active, maxstep, i, lo, di, up, rhs)
        # Rows in blocks of ROW_BLOCK (the last row, the box edge, is not solved).
        nblocks = (ny - 1 + ROW_BLOCK - 1) // ROW_BLOCK
        for parity in range(2):
            for k in range(nblocks):
                j0 = k * ROW_BLOCK
                j1 = min(j0 + ROW_BLOCK, ny - 1)
                _rows(u, f, cE, cW, cN, cS, cC, b, active, maxstep, j0, j1, parity,
                      lo, di, up, rhs)

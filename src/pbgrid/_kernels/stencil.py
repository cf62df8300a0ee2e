"""Numba kernels on one level: operator, residual, nonlinear point smoothers, norm.

Arrays are indexed [i, j] (x, y). At an active node the discrete equation is

    A(u) = cC u - (cE u[i+1,j] + cW u[i-1,j] + cN u[i,j+1] + cS u[i,j-1]) - b + sinh(u) = f

(see pbgrid.grid). Coefficients towards cut arms or fixed neighbours are zero, so the
kernels need no knowledge of the plate. Kernels write into arrays they are given.
"""

from __future__ import annotations

import math

import numpy as np

from numba import prange

from ._config import njit, pjit


@njit
def _sinh_cosh(u):
    # One exp for both; |u| <= ~700 is validated before any kernel runs.
    e = math.exp(u)
    ie = 1.0 / e
    return 0.5 * (e - ie), 0.5 * (e + ie)


@njit
def _apply_row(u, cE, cW, cN, cS, cC, b, active, out, i):
    for j in range(u.shape[1]):
        if active[i, j] == 0:
            out[i, j] = 0.0
            continue
        s = (cE[i, j] * u[i + 1, j] + cW[i, j] * u[i - 1, j]
             + cN[i, j] * u[i, j + 1] + cS[i, j] * u[i, j - 1])
        out[i, j] = cC[i, j] * u[i, j] - s - b[i, j] + math.sinh(u[i, j])


@pjit
def apply_operator(u, cE, cW, cN, cS, cC, b, active, out):
    """out = A(u) at active nodes, 0 elsewhere."""
    for i in prange(u.shape[0]):
        _apply_row(u, cE, cW, cN, cS, cC, b, active, out, i)


@njit
def _residual_row(u, f, cE, cW, cN, cS, cC, b, active, r, i):
    _apply_row(u, cE, cW, cN, cS, cC, b, active, r, i)
    for j in range(u.shape[1]):
        if active[i, j] != 0:
            r[i, j] = f[i, j] - r[i, j]


@pjit
def residual(u, f, cE, cW, cN, cS, cC, b, active, r):
    """r = f - A(u) at active nodes, 0 elsewhere (threaded)."""
    for i in prange(u.shape[0]):
        _residual_row(u, f, cE, cW, cN, cS, cC, b, active, r, i)


@njit
def residual_serial(u, f, cE, cW, cN, cS, cC, b, active, r):
    """`residual` on one thread."""
    for i in range(u.shape[0]):
        _residual_row(u, f, cE, cW, cN, cS, cC, b, active, r, i)


@njit
def apply_operator_serial(u, cE, cW, cN, cS, cC, b, active, out):
    """`apply_operator` on one thread."""
    for i in range(u.shape[0]):
        _apply_row(u, cE, cW, cN, cS, cC, b, active, out, i)


@njit
def _relax_row(u, f, cE, cW, cN, cS, cC, b, active, omega, maxstep, i, ja, jb, colour):
    """Newton-relax the nodes of one colour in row i, ja <= j < jb; returns max |du|."""
    big = 0.0
    for j in range(ja + (i + ja + colour) % 2, jb, 2):
        if active[i, j] == 0:
            continue
        # Active nodes are interior, so every neighbour index exists (on the mid-plane
        # row j - 1 wraps to the top row, where cS = 0).
        s = (cE[i, j] * u[i + 1, j] + cW[i, j] * u[i - 1, j]
             + cN[i, j] * u[i, j + 1] + cS[i, j] * u[i, j - 1])
        uij = u[i, j]
        sh, ch = _sinh_cosh(uij)
        r = f[i, j] - (cC[i, j] * uij - s - b[i, j] + sh)
        du = omega * r / (cC[i, j] + ch)
        if du > maxstep:
            du = maxstep
        elif du < -maxstep:
            du = -maxstep
        u[i, j] = uij + du
        if abs(du) > big:
            big = abs(du)
    return big


@njit
def smooth(u, f, cE, cW, cN, cS, cC, b, active, sweeps, omega, maxstep, i0, i1, j0, j1):
    """Red-black nonlinear Gauss-Seidel (omega = 1) or SOR (omega > 1) sweeps.

    The sweeps cover nodes i0 <= i < i1, j0 <= j < j1 (clipped to the interior), so the
    same kernel does whole-grid sweeps and local ones around the plate ends.
    Each node takes one Newton step on its own equation, du = omega r / (cC + cosh u),
    limited to |du| <= maxstep: for large potentials an early iterate can overshoot,
    and cosh grows fast enough that an unlimited step may not come back.
    Returns the largest |du| of the last sweep.
    """
    nx, ny = u.shape
    ia, ib = max(i0, 1), min(i1, nx - 1)
    ja, jb = max(j0, 0), min(j1, ny - 1)
    big = 0.0
    for _ in range(sweeps):
        big = 0.0
        for colour in range(2):
            for i in range(ia, ib):
                big = max(big, _relax_row(u, f, cE, cW, cN, cS, cC, b, active, omega,
                                          maxstep, i, ja, jb, colour))
    return big


@pjit
def smooth_parallel(u, f, cE, cW, cN, cS, cC, b, active, sweeps, omega, maxstep):
    """`smooth` over the whole grid with the rows of each colour shared among threads.

    Nodes of one colour only read nodes of the other, so the rows are independent and
    the result is identical to `smooth`.
    """
    nx, ny = u.shape
    rows = np.zeros(nx)
    for _ in range(sweeps):
        for colour in range(2):
            for i in prange(1, nx - 1):
                rows[i] = _relax_row(u, f, cE, cW, cN, cS, cC, b, active, omega, maxstep,
                                     i, 0, ny - 1, colour)
    return rows.max()


@njit
def norm2(r, active, h):
    """Discrete L2 norm sqrt(sum r^2 h^2) over active nodes."""
    nx, ny = r.shape
    s = 0.0
    for i in range(nx):
        for j in range(ny):
            if active[i, j] != 0:
                s += r[i, j] * r[i, j]
    return math.sqrt(s) * h


@njit
def row_values(u, indptr, indices, data, c0, out):
    """out[k] = sum(data[q] * u.flat[indices[q]]) + c0[k], q over row k of the CSR arrays:
    the extra couplings of some rows (see `relax_rows`)."""
    src = u.ravel()
    for k in range(out.size):
        v = c0[k]
        for q in range(indptr[k], indptr[k + 1]):
            v += data[q] * src[indices[q]]
        out[k] = v


@njit
def relax_rows(u, f, cE, cW, cN, cS, cC, b, rows, indptr, indices, data, c0, sweeps,
               maxstep):
    """Gauss-Seidel over a list of nodes whose equations have extra couplings.

    Node rows[k] (a flat index) has the equation of the five-point stencil plus
    sum(data[indptr[k]:indptr[k+1]] * u.flat[indices[...]]) + c0[k] (the second-order
    constant-charge boundary rows, `pbgrid.grid`); each is Newton-relaxed on that full
    equation, in order, ``sweeps`` times.
    """
    ny = u.shape[1]
    flat = u.ravel()
    for _ in range(sweeps):
        for k in range(rows.size):
            p = rows[k]
            i, j = p // ny, p % ny
            s = (cE[i, j] * u[i + 1, j] + cW[i, j] * u[i - 1, j]
                 + cN[i, j] * u[i, j + 1] + cS[i, j] * u[i, j - 1])
            extra = c0[k]
            diag = cC[i, j]
            for q in range(indptr[k], indptr[k + 1]):
                extra += data[q] * flat[indices[q]]
                if indices[q] == p:
                    diag += data[q]
            uij = u[i, j]
            sh, ch = _sinh_cosh(uij)
            r = f[i, j] - (cC[i, j] * uij - s - b[i, j] + sh + extra)
            if diag < 0.25 * cC[i, j]:
                diag = 0.25 * cC[i, j]
            du = r / (diag + ch)
            if du > maxstep:
                du = maxstep
            elif du < -maxstep:
                du = -maxstep
            u[i, j] = uij + du

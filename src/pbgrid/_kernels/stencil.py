"""Numba kernels on one level: operator, residual, nonlinear point and line smoothers, norm.

Arrays are indexed [i, j] (x, y). At an active node the discrete equation is

    A(u) = cC u - (cE u[i+1,j] + cW u[i-1,j] + cN u[i,j+1] + cS u[i,j-1]) - b + sinh(u) = f

(see `pbgrid.grid.level`); `_linear` is its five-point part, the one expression every
kernel here evaluates. Coefficients towards cut arms or fixed neighbours are zero, so the
kernels need no knowledge of the plate. Kernels write into arrays they are given.

The line smoother: on stretched grids a cell can be much longer than it is wide (along
the gap, or above a refined plate end), and point Gauss-Seidel then stops smoothing the
error in the long direction. Relaxing whole lines at once cures that: each line takes one
Newton step, (cC + cosh u) du - cN du_N - cS du_S = r along a column (or the x analogue
along a row), solved exactly by the Thomas algorithm with the other lines held fixed.
Lines of one parity do not touch each other, so they are relaxed in parallel; the x and y
passes together are robust for stretching in either direction. Two scratch arrays of the
grid's shape hold the eliminated tridiagonal systems; column i uses [i, :] and row j uses
[:, j], so parallel lines never share memory.

Each threaded driver has a serial twin (small grids: starting threads costs more than
the work; and any grid when numba has one thread, `pbgrid._kernels._config.threaded`).
They are written out twice because numba's cache keys compiled code by the Python
function and its argument types, not by its options: one function compiled both with and
without ``parallel=True`` under ``cache=True`` would load the other's machine code from
the cache. tests/test_kernels.py::test_serial_and_parallel_drivers_agree holds each pair
to the same bits.
"""

from __future__ import annotations

import math

import numpy as np

from numba import prange

from ._config import inline, njit, pjit

@inline
def _sinh_cosh(u):
    # One exp for both; |u| <= ~700 is validated before any kernel runs.
    e = math.exp(u)
    ie = 1.0 / e
    return 0.5 * (e - ie), 0.5 * (e + ie)


# 1/3!, 1/5!, ..., 1/17!: sinh(u) = u + u z (S3 + z (S5 + ...)), z = u^2, for |u| < 1; the
# first term left out, u^19/19!, is below 1e-17 of sinh(u) there.
_S3, _S5, _S7, _S9, _S11, _S13, _S15, _S17 = (1.0 / math.factorial(k) for k in range(3, 19, 2))


@inline
def _sinh(u):
    """sinh(u) to about an ulp, as libm's, at a third of its cost (libm goes through
    expm1): the odd Taylor series below |u| = 1, one exp above."""
    a = abs(u)
    if a < 1.0:
        z = u * u
        p = _S3 + z * (_S5 + z * (_S7 + z * (_S9 + z * (_S11 + z * (_S13 + z * (
            _S15 + z * _S17))))))
        return u + u * (z * p)
    if a > 700.0:
        return math.sinh(u)     # exp overflows from 709.78, sinh only from 710.48
    e = math.exp(a)
    s = 0.5 * (e - 1.0 / e)
    return s if u > 0.0 else -s


@inline
def _linear(u, cE, cW, cN, cS, cC, i, j):
    """cC u_P - (cE u_E + cW u_W + cN u_N + cS u_S) at node (i, j). Active nodes are
    interior, so every neighbour index exists (on the mid-plane row j - 1 wraps to the
    top row, where cS = 0)."""
    return cC[i, j] * u[i, j] - (cE[i, j] * u[i + 1, j] + cW[i, j] * u[i - 1, j]
                                 + cN[i, j] * u[i, j + 1] + cS[i, j] * u[i, j - 1])


@inline
def _apply_row(u, cE, cW, cN, cS, cC, b, active, out, i):
    for j in range(u.shape[1]):
        if active[i, j] == 0:
            out[i, j] = 0.0
            continue
        out[i, j] = _linear(u, cE, cW, cN, cS, cC, i, j) - b[i, j] + _sinh(u[i, j])


@pjit
def apply_operator(u, cE, cW, cN, cS, cC, b, active, out):
    """out = A(u) at active nodes, 0 elsewhere."""
    for i in prange(u.shape[0]):
        _apply_row(u, cE, cW, cN, cS, cC, b, active, out, i)


@njit
def apply_operator_serial(u, cE, cW, cN, cS, cC, b, active, out):
    """`apply_operator` on one thread."""
    for i in range(u.shape[0]):
        _apply_row(u, cE, cW, cN, cS, cC, b, active, out, i)


@njit
def apply_linear(u, cE, cW, cN, cS, cC, active, out):
    """out = the five-point part of A (no b, no sinh) at active nodes, 0 elsewhere; for
    small padded blocks whose outer ring is inactive."""
    for i in range(u.shape[0]):
        for j in range(u.shape[1]):
            out[i, j] = _linear(u, cE, cW, cN, cS, cC, i, j) if active[i, j] != 0 else 0.0


@inline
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


@inline
def _relax_row(u, f, cE, cW, cN, cS, cC, b, active, omega, maxstep, i, ja, jb, colour):
    """Newton-relax the nodes of one colour in row i, ja <= j < jb; returns max |du|."""
    big = 0.0
    for j in range(ja + (i + ja + colour) % 2, jb, 2):
        if active[i, j] == 0:
            continue
        uij = u[i, j]
        sh, ch = _sinh_cosh(uij)
        r = f[i, j] - (_linear(u, cE, cW, cN, cS, cC, i, j) - b[i, j] + sh)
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


@inline
def _residual_diag(u, f, cE, cW, cN, cS, cC, b, i, j):
    sh, ch = _sinh_cosh(u[i, j])
    r = f[i, j] - (_linear(u, cE, cW, cN, cS, cC, i, j) - b[i, j] + sh)
    return r, cC[i, j] + ch


@njit
def _column(u, f, cE, cW, cN, cS, cC, b, active, maxstep, i, cp, dp):
    """Newton-relax column i: the tridiagonal system of its corrections is solved by the
    Thomas algorithm as it is assembled (the matrix is diagonally dominant: cC >= cN + cS,
    cosh >= 1). The forward pass keeps c'_j = up_j / d_j and d'_j = rhs_j / d_j of the
    eliminated rows in cp, dp [i, :]: one division per node."""
    ny = u.shape[1]
    c = 0.0
    d = 0.0
    for j in range(ny):
        if active[i, j] == 0:
            c = 0.0
            d = 0.0
        else:
            r, dg = _residual_diag(u, f, cE, cW, cN, cS, cC, b, i, j)
            lo = -cS[i, j]
            inv = 1.0 / (dg - lo * c)
            c = -cN[i, j] * inv
            d = (r - lo * d) * inv
        cp[i, j] = c
        dp[i, j] = d
    x = 0.0
    for j in range(ny - 1, -1, -1):
        x = dp[i, j] - cp[i, j] * x
        if active[i, j] != 0:
            u[i, j] += min(max(x, -maxstep), maxstep)


@njit
def _rows(u, f, cE, cW, cN, cS, cC, b, active, maxstep, j0, j1, parity, cp, dp):
    """Relax the rows j0 <= j < j1 of the given parity, all together (the Thomas
    algorithm of `_column` along x).

    Row elements are ny apart in memory, so the sweeps run along x with the rows
    innermost, each pass reading whole lines of memory; the corrections are applied as
    the backward pass computes them.
    """
    nx = u.shape[0]
    js = j0 + (j0 + parity) % 2
    for i in range(nx):
        for j in range(js, j1, 2):
            if active[i, j] == 0:
                cp[i, j] = 0.0
                dp[i, j] = 0.0
                continue
            c = cp[i - 1, j] if i > 0 else 0.0
            d = dp[i - 1, j] if i > 0 else 0.0
            r, dg = _residual_diag(u, f, cE, cW, cN, cS, cC, b, i, j)
            lo = -cW[i, j]
            inv = 1.0 / (dg - lo * c)
            cp[i, j] = -cE[i, j] * inv
            dp[i, j] = (r - lo * d) * inv
    for j in range(js, j1, 2):
        if active[nx - 1, j] != 0:
            u[nx - 1, j] += min(max(dp[nx - 1, j], -maxstep), maxstep)
    for i in range(nx - 2, -1, -1):
        for j in range(js, j1, 2):
            x = dp[i, j] - cp[i, j] * dp[i + 1, j]
            dp[i, j] = x
            if active[i, j] != 0:
                u[i, j] += min(max(x, -maxstep), maxstep)


@inline
def _row_block(ny, blocks):
    """Rows per block when the ny - 1 solved rows are shared among ``blocks``: even, so
    that both parities split alike."""
    size = (ny - 1 + blocks - 1) // blocks
    return size + size % 2


@pjit
def smooth_lines(u, f, cE, cW, cN, cS, cC, b, active, sweeps, maxstep, cp, dp, threads):
    """``sweeps`` alternating zebra sweeps: even then odd columns, even then odd rows, the
    rows in one block per thread (``threads``: numba's thread count, given by the caller
    because a compiled function that asks for it cannot be cached)."""
    nx, ny = u.shape
    for _ in range(sweeps):
        for parity in range(2):
            for k in prange((nx - parity + 1) // 2):
                i = 2 * k + parity
                if 0 < i < nx - 1:
                    _column(u, f, cE, cW, cN, cS, cC, b, active, maxstep, i, cp, dp)
        # One block of rows per thread (the last row, the box edge, is not solved).
        size = _row_block(ny, max(1, threads))
        nblocks = (ny - 1 + size - 1) // size
        for parity in range(2):
            for k in prange(nblocks):
                j0 = k * size
                j1 = min(j0 + size, ny - 1)
                _rows(u, f, cE, cW, cN, cS, cC, b, active, maxstep, j0, j1, parity,
                      cp, dp)


# The serial twin of `smooth_lines`, written out again rather than compiled from the same
# function without parallel=True: numba's cache keys compiled code by the function and its
# argument types, not by its options, so the second compilation would load the first's.
@njit
def smooth_lines_serial(u, f, cE, cW, cN, cS, cC, b, active, sweeps, maxstep, cp, dp):
    """`smooth_lines` on one thread (small grids)."""
    nx, ny = u.shape
    for _ in range(sweeps):
        for parity in range(2):
            for k in range((nx - parity + 1) // 2):
                i = 2 * k + parity
                if 0 < i < nx - 1:
                    _column(u, f, cE, cW, cN, cS, cC, b, active, maxstep, i, cp, dp)
        # All rows in one block (the last row, the box edge, is not solved). The first row is
        # ny - ny, not 0: a constant would compile _rows again for the type Literal[int](0).
        for parity in range(2):
            _rows(u, f, cE, cW, cN, cS, cC, b, active, maxstep, ny - ny, ny - 1, parity, cp,
                  dp)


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
    constant-charge boundary rows, `pbgrid.grid.couplings`); each is Newton-relaxed on
    that full equation, in order, ``sweeps`` times.
    """
    ny = u.shape[1]
    flat = u.ravel()
    for _ in range(sweeps):
        for k in range(rows.size):
            p = rows[k]
            i, j = p // ny, p % ny
            extra = c0[k]
            diag = cC[i, j]
            for q in range(indptr[k], indptr[k + 1]):
                extra += data[q] * flat[indices[q]]
                if indices[q] == p:
                    diag += data[q]
            uij = u[i, j]
            sh, ch = _sinh_cosh(uij)
            r = f[i, j] - (_linear(u, cE, cW, cN, cS, cC, i, j) - b[i, j] + sh + extra)
            # The fit's couplings may lower the diagonal; a quarter of the five-point one
            # keeps the Newton step bounded.
            if diag < 0.25 * cC[i, j]:
                diag = 0.25 * cC[i, j]
            du = r / (diag + ch)
            if du > maxstep:
                du = maxstep
            elif du < -maxstep:
                du = -maxstep
            u[i, j] = uij + du

"""Numba kernels on one level: operator, residual, nonlinear smoother, grid transfers.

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


@pjit
def residual(u, f, cE, cW, cN, cS, cC, b, active, r):
    """r = f - A(u) at active nodes, 0 elsewhere."""
    for i in prange(u.shape[0]):
        _apply_row(u, cE, cW, cN, cS, cC, b, active, r, i)
        for j in range(u.shape[1]):
            if active[i, j] != 0:
                r[i, j] = f[i, j] - r[i, j]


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
def _weights(i, j, cE, cW, cN, cS, active, I, J, w):
    """Coarse nodes and weights of bilinear interpolation onto fine node (i, j).

    A weight is dropped where the fine edge towards that coarse node is cut by the plate
    or ends at a fixed node (the correction there is zero), so no correction crosses a
    slit. Writes up to four (I, J, w) into the caller's length-4 arrays; returns the count.
    """
    n = 0
    if active[i, j] == 0:
        return 0
    io, jo = i % 2, j % 2
    if io == 0 and jo == 0:
        I[0] = i // 2; J[0] = j // 2; w[0] = 1.0
        return 1
    if jo == 0:          # between coarse nodes along x
        if cW[i, j] != 0.0:
            I[n] = (i - 1) // 2; J[n] = j // 2; w[n] = 0.5; n += 1
        if cE[i, j] != 0.0:
            I[n] = (i + 1) // 2; J[n] = j // 2; w[n] = 0.5; n += 1
        return n
    if io == 0:          # between coarse nodes along y
        if cS[i, j] != 0.0:
            I[n] = i // 2; J[n] = (j - 1) // 2; w[n] = 0.5; n += 1
        if cN[i, j] != 0.0:
            I[n] = i // 2; J[n] = (j + 1) // 2; w[n] = 0.5; n += 1
        return n
    # Cell centre: along y to the two edge midpoints, each interpolated along x.
    for dj in (-1, 1):
        jj = j + dj
        link = cS[i, j] if dj < 0 else cN[i, j]
        if link == 0.0:
            continue
        if cW[i, jj] != 0.0:
            I[n] = (i - 1) // 2; J[n] = jj // 2; w[n] = 0.25; n += 1
        if cE[i, jj] != 0.0:
            I[n] = (i + 1) // 2; J[n] = jj // 2; w[n] = 0.25; n += 1
    return n


@pjit
def prolong_add(ec, cE, cW, cN, cS, active, uf):
    """uf += P ec: add the coarse correction ec to the fine solution uf.

    The same weights as `_weights`, written out per parity class for speed.
    """
    nx, ny = uf.shape
    for i in prange(1, nx - 1):
        I = i >> 1
        odd_i = i & 1
        for j in range(ny - 1):
            if active[i, j] == 0:
                continue
            J = j >> 1
            if j & 1 == 0:
                if odd_i == 0:
                    uf[i, j] += ec[I, J]
                else:
                    s = 0.0
                    if cW[i, j] != 0.0:
                        s += ec[I, J]
                    if cE[i, j] != 0.0:
                        s += ec[I + 1, J]
                    uf[i, j] += 0.5 * s
            elif odd_i == 0:
                s = 0.0
                if cS[i, j] != 0.0:
                    s += ec[I, J]
                if cN[i, j] != 0.0:
                    s += ec[I, J + 1]
                uf[i, j] += 0.5 * s
            else:
                s = 0.0
                if cS[i, j] != 0.0:
                    if cW[i, j - 1] != 0.0:
                        s += ec[I, J]
                    if cE[i, j - 1] != 0.0:
                        s += ec[I + 1, J]
                if cN[i, j] != 0.0:
                    if cW[i, j + 1] != 0.0:
                        s += ec[I, J + 1]
                    if cE[i, j + 1] != 0.0:
                        s += ec[I + 1, J + 1]
                uf[i, j] += 0.25 * s


@pjit
def restrict(rf, cE, cW, cN, cS, active, rc):
    """rc = P^T rf / 4: full weighting, the transpose of `prolong_add`.

    Written as a gather over coarse nodes: a fine node contributes to coarse node (I, J)
    with the weight `prolong_add` gives (I, J) at that fine node. The fine row j = 1 also
    stands for its mirror image j = -1, which restricts onto the mid-plane row as well,
    so it counts twice there (the transpose in the full-domain inner product).
    """
    nxc, nyc = rc.shape
    nx, ny = rf.shape
    for I in prange(nxc):
        i = 2 * I
        for J in range(nyc):
            j = 2 * J
            if i == 0 or i == nx - 1 or j == ny - 1:
                rc[I, J] = 0.0
                continue
            s = rf[i, j] if active[i, j] != 0 else 0.0
            edge = 0.0
            if cE[i - 1, j] != 0.0:
                edge += rf[i - 1, j]
            if cW[i + 1, j] != 0.0:
                edge += rf[i + 1, j]
            up = 0.0
            if cS[i, j + 1] != 0.0:
                up += rf[i, j + 1]
            if cS[i - 1, j + 1] != 0.0 and cE[i - 1, j] != 0.0:
                up += 0.5 * rf[i - 1, j + 1]
            if cS[i + 1, j + 1] != 0.0 and cW[i + 1, j] != 0.0:
                up += 0.5 * rf[i + 1, j + 1]
            down = 0.0
            if j > 0:
                if cN[i, j - 1] != 0.0:
                    down += rf[i, j - 1]
                if cN[i - 1, j - 1] != 0.0 and cE[i - 1, j] != 0.0:
                    down += 0.5 * rf[i - 1, j - 1]
                if cN[i + 1, j - 1] != 0.0 and cW[i + 1, j] != 0.0:
                    down += 0.5 * rf[i + 1, j - 1]
            else:
                down = up
            rc[I, J] = 0.25 * s + 0.125 * (edge + up + down)


@njit
def restrict_scatter(rf, cE, cW, cN, cS, active, rc):
    """`restrict` written as the literal transpose of `_weights` (slow; for tests)."""
    rc[:, :] = 0.0
    nx, ny = rf.shape
    I = np.zeros(4, dtype=np.int64)
    J = np.zeros(4, dtype=np.int64)
    w = np.zeros(4)
    for i in range(nx):
        for j in range(ny):
            if rf[i, j] == 0.0:
                continue
            n = _weights(i, j, cE, cW, cN, cS, active, I, J, w)
            m = 2.0 if j == 1 else 1.0
            for k in range(n):
                if J[k] == 0:
                    rc[I[k], J[k]] += m * 0.25 * w[k] * rf[i, j]
                else:
                    rc[I[k], J[k]] += 0.25 * w[k] * rf[i, j]


@njit
def inject(uf, uc):
    """uc = uf at the coarse nodes (which coincide with every other fine node)."""
    nxc, nyc = uc.shape
    for I in range(nxc):
        for J in range(nyc):
            uc[I, J] = uf[2 * I, 2 * J]


@njit
def interpolate(uc, uf):
    """uf = plain bilinear interpolation of uc (first guess in full multigrid)."""
    nx, ny = uf.shape
    for i in range(nx):
        for j in range(ny):
            I0, J0 = i // 2, j // 2
            I1 = I0 + (i % 2)
            J1 = J0 + (j % 2)
            uf[i, j] = 0.25 * (uc[I0, J0] + uc[I1, J0] + uc[I0, J1] + uc[I1, J1])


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

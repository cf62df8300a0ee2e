"""Numba grid transfers between a level and the next coarser one (every other line).

The grids are tensor products of nodes x[i], y[j], not necessarily uniform. Weights come
in 1D arrays precomputed per fine level (`pbgrid.grid.level.Level`):
    wx[i]  for odd i: weight of the coarse node at fine index i - 1 in linear
           interpolation along x, (x[i+1] - x[i]) / (x[i+1] - x[i-1]); i + 1 gets 1 - wx[i]
    wy[j]  the same along y
    vx, vy dual-cell widths of the fine nodes ((x[i+1] - x[i-1]) / 2, halved at the ends;
           vy[0] is half a cell: the mid-plane row's dual cell is cut by the mirror)
    vxc, vyc the same for the coarse nodes.
Prolongation drops a weight where the fine edge towards that coarse node is cut by the
plate or ends at a fixed node (the correction there is zero), so no correction crosses a
slit. Restriction is its transpose in the dual-cell inner products,
    R r (I, J) = sum_f P(f, (I, J)) V_f r_f / V_(I, J),
which on a uniform grid is full weighting, and on the mid-plane row accounts for the
mirror image of row j = 1 through the half dual cells.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ._config import inline, njit, pjit


@njit
def _weights(i, j, cE, cW, cN, cS, active, wx, wy, I, J, w):
    """Coarse nodes and weights of the interpolation onto fine node (i, j).

    The readable definition that `prolong_add` and `restrict` unroll. Writes up to four
    (I, J, w) into the caller's length-4 arrays; returns the count.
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
            I[n] = (i - 1) // 2; J[n] = j // 2; w[n] = wx[i]; n += 1
        if cE[i, j] != 0.0:
            I[n] = (i + 1) // 2; J[n] = j // 2; w[n] = 1.0 - wx[i]; n += 1
        return n
    if io == 0:          # between coarse nodes along y
        if cS[i, j] != 0.0:
            I[n] = i // 2; J[n] = (j - 1) // 2; w[n] = wy[j]; n += 1
        if cN[i, j] != 0.0:
            I[n] = i // 2; J[n] = (j + 1) // 2; w[n] = 1.0 - wy[j]; n += 1
        return n
    # Cell centre: along y to the two edge midpoints, each interpolated along x.
    for dj in (-1, 1):
        jj = j + dj
        link = cS[i, j] if dj < 0 else cN[i, j]
        if link == 0.0:
            continue
        wj = wy[j] if dj < 0 else 1.0 - wy[j]
        if cW[i, jj] != 0.0:
            I[n] = (i - 1) // 2; J[n] = jj // 2; w[n] = wj * wx[i]; n += 1
        if cE[i, jj] != 0.0:
            I[n] = (i + 1) // 2; J[n] = jj // 2; w[n] = wj * (1.0 - wx[i]); n += 1
    return n


@inline
def _prolong_row(ec, cE, cW, cN, cS, active, wx, wy, uf, i):
    ny = uf.shape[1]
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
                    s += wx[i] * ec[I, J]
                if cE[i, j] != 0.0:
                    s += (1.0 - wx[i]) * ec[I + 1, J]
                uf[i, j] += s
        elif odd_i == 0:
            s = 0.0
            if cS[i, j] != 0.0:
                s += wy[j] * ec[I, J]
            if cN[i, j] != 0.0:
                s += (1.0 - wy[j]) * ec[I, J + 1]
            uf[i, j] += s
        else:
            s = 0.0
            if cS[i, j] != 0.0:
                t = 0.0
                if cW[i, j - 1] != 0.0:
                    t += wx[i] * ec[I, J]
                if cE[i, j - 1] != 0.0:
                    t += (1.0 - wx[i]) * ec[I + 1, J]
                s += wy[j] * t
            if cN[i, j] != 0.0:
                t = 0.0
                if cW[i, j + 1] != 0.0:
                    t += wx[i] * ec[I, J + 1]
                if cE[i, j + 1] != 0.0:
                    t += (1.0 - wx[i]) * ec[I + 1, J + 1]
                s += (1.0 - wy[j]) * t
            uf[i, j] += s


@pjit
def prolong_add(ec, cE, cW, cN, cS, active, wx, wy, uf):
    """uf += P ec: add the coarse correction ec to the fine solution uf (threaded)."""
    for i in prange(1, uf.shape[0] - 1):
        _prolong_row(ec, cE, cW, cN, cS, active, wx, wy, uf, i)


@njit
def prolong_add_serial(ec, cE, cW, cN, cS, active, wx, wy, uf):
    """`prolong_add` on one thread (small grids: starting threads costs more)."""
    for i in range(1, uf.shape[0] - 1):
        _prolong_row(ec, cE, cW, cN, cS, active, wx, wy, uf, i)


@inline
def _restrict_row(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc, I):
    nyc = rc.shape[1]
    nx, ny = rf.shape
    i = 2 * I
    for J in range(nyc):
        j = 2 * J
        if i == 0 or i == nx - 1 or j == ny - 1:
            rc[I, J] = 0.0
            continue
        s = vx[i] * vy[j] * rf[i, j] if active[i, j] != 0 else 0.0
        # Along x: fine nodes i -/+ 1 on this row.
        if cE[i - 1, j] != 0.0:
            s += (1.0 - wx[i - 1]) * vx[i - 1] * vy[j] * rf[i - 1, j]
        if cW[i + 1, j] != 0.0:
            s += wx[i + 1] * vx[i + 1] * vy[j] * rf[i + 1, j]
        # Rows j -/+ 1: the node above/below and the two cell centres.
        for dj in (-1, 1):
            jj = j + dj
            if jj < 0:
                continue
            wj = (1.0 - wy[jj]) if dj < 0 else wy[jj]
            link_c = cN[i, jj] if dj < 0 else cS[i, jj]
            if link_c != 0.0:
                s += wj * vx[i] * vy[jj] * rf[i, jj]
            link_w = cN[i - 1, jj] if dj < 0 else cS[i - 1, jj]
            if link_w != 0.0 and cE[i - 1, j] != 0.0:
                s += wj * (1.0 - wx[i - 1]) * vx[i - 1] * vy[jj] * rf[i - 1, jj]
            link_e = cN[i + 1, jj] if dj < 0 else cS[i + 1, jj]
            if link_e != 0.0 and cW[i + 1, j] != 0.0:
                s += wj * wx[i + 1] * vx[i + 1] * vy[jj] * rf[i + 1, jj]
        rc[I, J] = s / (vxc[I] * vyc[J])


@pjit
def restrict(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc):
    """rc = R rf, the dual-cell transpose of `prolong_add`, as a gather over coarse nodes."""
    for I in prange(rc.shape[0]):
        _restrict_row(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc, I)


@njit
def restrict_serial(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc):
    """`restrict` on one thread."""
    for I in range(rc.shape[0]):
        _restrict_row(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc, I)


@njit
def restrict_scatter(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc):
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
            n = _weights(i, j, cE, cW, cN, cS, active, wx, wy, I, J, w)
            for k in range(n):
                rc[I[k], J[k]] += w[k] * vx[i] * vy[j] * rf[i, j] / (vxc[I[k]] * vyc[J[k]])


@njit
def inject(uf, uc):
    """uc = uf at the coarse nodes (which coincide with every other fine node)."""
    nxc, nyc = uc.shape
    for I in range(nxc):
        for J in range(nyc):
            uc[I, J] = uf[2 * I, 2 * J]


@njit
def interpolate(uc, wx, wy, uf):
    """uf = plain bilinear interpolation of uc (first guess in full multigrid)."""
    nx, ny = uf.shape
    for i in range(nx):
        I0 = i // 2
        ax = 1.0 if i % 2 == 0 else wx[i]
        I1 = I0 + (i % 2)
        for j in range(ny):
            J0 = j // 2
            ay = 1.0 if j % 2 == 0 else wy[j]
            J1 = J0 + (j % 2)
            uf[i, j] = (ax * ay * uc[I0, J0] + (1.0 - ax) * ay * uc[I1, J0]
                        + ax * (1.0 - ay) * uc[I0, J1] + (1.0 - ax) * (1.0 - ay) * uc[I1, J1])


@njit
def weight_sums_at(cE, cW, cN, cS, active, wx, wy, ii, jj, out):
    """out[k] = sum of the interpolation weights onto fine node (ii[k], jj[k]) (1 away
    from the plate; less where a weight is dropped at the plate)."""
    I = np.zeros(4, dtype=np.int64)
    J = np.zeros(4, dtype=np.int64)
    w = np.zeros(4)
    for k in range(ii.size):
        n = _weights(ii[k], jj[k], cE, cW, cN, cS, active, wx, wy, I, J, w)
        s = 0.0
        for m in range(n):
            s += w[m]
        out[k] = s

"""Numba kernel for the second-order constant-charge boundary fit (see
`pbgrid.grid.couplings.second_order_couplings`).

For each Neumann arm from node (i, j) to its plate point (bx, by) with unit normal
(nx, ny) into the fluid, the nodes of the 5 x 5 block around (i, j) that are unknowns
and lie on the fluid side of the plate are fitted, in the weighted least-squares sense,
by a quadratic with the normal derivative imposed. The fit's tangential derivative at
the plate point is a linear combination of those nodes; ``weights[k, p]`` is the
coefficient of block node p = (di + 2) * 5 + (dj + 2) (in units of 1 / hloc[k], the
arm's local length scale), 0 where the node is not used or the fit is rejected: with
fewer than ``fit_min`` usable nodes, or a Cholesky pivot of its normal equations below
``pivot_min`` times their largest diagonal entry.
"""

from __future__ import annotations

import math

import numpy as np

from ._config import njit


@njit
def tangential_weights(x, y, active, ai, aj, bx, by, nx_, ny_, hloc, fit_min, pivot_min,
                       weights, ok):
    """Fill weights (m, 25) and ok (m,) for the m arms (see the module docstring)."""
    nxg, nyg = x.size, y.size
    M = np.zeros((25, 5))
    w = np.zeros(25)
    N = np.zeros((5, 5))
    L = np.zeros((5, 5))
    z = np.zeros(5)
    for k in range(ai.size):
        i, j = ai[k], aj[k]
        hx = abs(x[min(i + 1, nxg - 1)] - x[max(i - 1, 0)]) / 2.0
        hy = abs(y[min(j + 1, nyg - 1)] - y[max(j - 1, 0)]) / 2.0
        count = 0
        for p in range(25):
            weights[k, p] = 0.0
            ii = i + p // 5 - 2
            jj = j + p % 5 - 2
            w[p] = 0.0
            if ii < 0 or ii >= nxg or jj < 0 or jj >= nyg or active[ii, jj] == 0:
                continue
            dx = x[ii] - bx[k]
            dy = y[jj] - by[k]
            if nx_[k] * dx + ny_[k] * dy <= 1e-9 * hloc[k]:
                continue
            xi, eta = dx / hx, dy / hy
            w[p] = math.exp(-0.25 * (xi * xi + eta * eta))
            M[p, 0] = 1.0
            M[p, 1] = (-ny_[k] * dx + nx_[k] * dy) / hloc[k]
            M[p, 2] = xi * xi
            M[p, 3] = xi * eta
            M[p, 4] = eta * eta
            count += 1
        ok[k] = count >= fit_min
        if not ok[k]:
            continue
        # Normal equations N = (W M)^T (W M), then Cholesky N = L L^T.
        for a in range(5):
            for b in range(5):
                s = 0.0
                for p in range(25):
                    if w[p] != 0.0:
                        s += w[p] * w[p] * M[p, a] * M[p, b]
                N[a, b] = s
        scale = 0.0
        for a in range(5):
            scale = max(scale, N[a, a])
        good = True
        for a in range(5):
            s = N[a, a]
            for c in range(a):
                s -= L[a, c] * L[a, c]
            if s <= pivot_min * scale:
                good = False
                break
            L[a, a] = math.sqrt(s)
            for b in range(a + 1, 5):
                t = N[b, a]
                for c in range(a):
                    t -= L[b, c] * L[a, c]
                L[b, a] = t / L[a, a]
        ok[k] = good
        if not good:
            continue
        # row = N^-1 e_1 (the tangential coefficient's row): L z = e_1, L^T row = z.
        for a in range(5):
            t = 1.0 if a == 1 else 0.0
            for c in range(a):
                t -= L[a, c] * z[c]
            z[a] = t / L[a, a]
        for a in range(4, -1, -1):
            t = z[a]
            for c in range(a + 1, 5):
                t -= L[c, a] * z[c]
            z[a] = t / L[a, a]
        for p in range(25):
            if w[p] != 0.0:
                s = 0.0
                for a in range(5):
                    s += z[a] * M[p, a]
                weights[k, p] = w[p] * w[p] * s

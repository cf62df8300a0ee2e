"""Numba kernels of the V-cycles' Krylov acceleration (`pbgrid.multigrid.Acceleration`).

The earlier iterates and residuals live in arrays of shape (depth, nx, ny); ``slots``
lists the ones in use, newest first. Both kernels make one pass over the grid instead
of the several temporaries that the numpy expressions would need (at 2.6 million nodes
the numpy version of a step cost a fifth of the solve).
"""

from __future__ import annotations

import numpy as np

from numba import prange

from ._config import pjit


@pjit
def gram_rows(r, past_r, slots, partial):
    """Per row i, the sums that the least-squares step needs, with d_a = past_r[slots[a]]
    - r: partial[i, a * k + b] = sum_j d_a d_b and partial[i, k * k + a] = -sum_j d_a r
    (k = len(slots)); the caller adds the rows up."""
    nx, ny = r.shape
    k = slots.size
    for i in prange(nx):
        d = np.empty(k)
        acc = np.zeros(k * k + k)
        for j in range(ny):
            rij = r[i, j]
            for a in range(k):
                d[a] = past_r[slots[a], i, j] - rij
            for a in range(k):
                for b in range(k):
                    acc[a * k + b] += d[a] * d[b]
                acc[k * k + a] -= d[a] * rij
        for q in range(k * k + k):
            partial[i, q] = acc[q]


@pjit
def combine(u, past_u, slots, beta, out):
    """out = u + sum_a beta[a] (past_u[slots[a]] - u)."""
    nx, ny = u.shape
    k = slots.size
    for i in prange(nx):
        for j in range(ny):
            v = u[i, j]
            s = v
            for a in range(k):
                s += beta[a] * (past_u[slots[a], i, j] - v)
            out[i, j] = s

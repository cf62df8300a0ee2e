"""The discrete operator of a level, A(u), defined once.

    A(u)_P = cC u_P - (cE u_E + cW u_W + cN u_N + cS u_S) - b + sinh(u_P) + (C u + c0)_P

The five-point part comes from the level's stencil (`pbgrid.grid.level`; the kernels of
`pbgrid._kernels.stencil` evaluate it, smoothers included, through one expression), the
extra couplings C, c0 (constant charge on inclined plates and at thin tips) from
`pbgrid.grid.couplings`. Multigrid and SOR, the tip correction, the Newton baseline, the
tests and the benchmarks all evaluate A here. ``lev`` is a `pbgrid.grid.Level` (this
module sits below the grid package, which uses it to build the tip correction).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._kernels import stencil as K
from ._kernels._config import threaded

__all__ = ["apply", "residual", "coupling_values", "linear_on_box", "linear_matrix",
           "max_residual"]


def coupling_values(lev, u, corr=None):
    """The extra couplings' contribution C u + c0 on their rows, as (rows, values), or
    None; ``corr`` defaults to the level's own."""
    corr = lev.couplings if corr is None else corr
    if corr is None:
        return None
    m = corr.matrix
    values = np.empty(corr.rows.size)
    K.row_values(u, m.indptr, m.indices, m.data, corr.c0, values)
    return corr.rows, values


def apply(lev, u, out) -> None:
    """out = A(u) at the unknowns, 0 at fixed nodes."""
    kernel = K.apply_operator if threaded(u.size) else K.apply_operator_serial
    kernel(u, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, lev.active, out)
    extra = coupling_values(lev, u)
    if extra is not None:
        out.ravel()[extra[0]] += extra[1]


def residual(lev, u, f, r) -> None:
    """r = f - A(u) at the unknowns, 0 at fixed nodes."""
    kernel = K.residual if threaded(u.size) else K.residual_serial
    kernel(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, lev.active, r)
    extra = coupling_values(lev, u)
    if extra is not None:
        r.ravel()[extra[0]] -= extra[1]


def max_residual(lev, u, f=None) -> float:
    """Max-norm of f - A(u) over the unknowns (f = 0 by default)."""
    r = np.zeros(lev.shape)
    residual(lev, u, np.zeros(lev.shape) if f is None else f, r)
    return float(np.abs(r).max())


def linear_on_box(lev, corr, psi, i0: int, j0: int):
    """The linear part of A (no b, no c0, no sinh) applied to a function that is ``psi``
    on the block of nodes i0 <= i < i0 + psi.shape[0], j0 <= j < j0 + psi.shape[1] and
    zero elsewhere, evaluated on that block; ``corr`` are the extra couplings to include.

    Costs the block, not the grid: the stencil is copied onto the block with a ring of
    inactive nodes (which holds the zeros around psi).
    """
    bi, bj = psi.shape
    block = (slice(i0, i0 + bi), slice(j0, j0 + bj))

    def ringed(a, dtype=float):
        out = np.zeros((bi + 2, bj + 2), dtype=dtype)
        out[1:-1, 1:-1] = a
        return out

    u = ringed(psi)
    out = np.empty_like(u)
    K.apply_linear(u, ringed(lev.cE[block]), ringed(lev.cW[block]), ringed(lev.cN[block]),
                   ringed(lev.cS[block]), ringed(lev.cC[block]),
                   ringed(lev.active[block], np.uint8), out)
    out = out[1:-1, 1:-1]
    if corr is not None:
        _add_couplings_on_block(corr, u, i0, j0, lev.shape[1], out)
    return out


def _add_couplings_on_block(corr, ringed, i0, j0, ny, out) -> None:
    """out += C psi on the block's rows, psi held with its ring in ``ringed`` (whose
    node (0, 0) is the grid's (i0 - 1, j0 - 1)); columns beyond the ring read zero."""
    bi, bj = out.shape
    ri, rj = corr.rows // ny - i0, corr.rows % ny - j0
    keep = np.flatnonzero((ri >= 0) & (ri < bi) & (rj >= 0) & (rj < bj))
    if keep.size == 0:
        return
    m = corr.matrix[keep]
    ci, cj = m.indices // ny - i0 + 1, m.indices % ny - j0 + 1
    inside = (ci >= 0) & (ci < bi + 2) & (cj >= 0) & (cj < bj + 2)
    # Columns off the ringed block point at its corner (0, 0), which is zero.
    local = np.where(inside, ci * (bj + 2) + cj, 0).astype(m.indices.dtype)
    values = np.empty(keep.size)
    K.row_values(ringed, m.indptr, local, m.data, np.zeros(keep.size), values)
    out[ri[keep], rj[keep]] += values


def linear_matrix(lev):
    """The linear part of A over the unknowns as a sparse matrix, with the flat indices of
    the unknowns: A(u) = M u - b + sinh(u) + c0 on them (b, c0 at the unknowns), the
    Jacobian being M + diag(cosh u).

    Neighbour coefficients are zero towards fixed nodes and cut arms (their values are
    in ``b``), so every non-zero coefficient at an unknown points to another unknown; so
    must the extra couplings.
    """
    nx, ny = lev.shape
    act = lev.active.ravel() != 0
    nodes = np.flatnonzero(act)
    row_of = np.full(nx * ny, -1, dtype=np.int64)
    row_of[nodes] = np.arange(nodes.size)
    rows = [np.arange(nodes.size)]
    cols = [np.arange(nodes.size)]
    vals = [lev.cC.ravel()[nodes]]
    # Flat offsets of the E, W, N, S neighbours for arrays indexed [i, j].
    for c, offset in ((lev.cE, ny), (lev.cW, -ny), (lev.cN, 1), (lev.cS, -1)):
        cv = c.ravel()[nodes]
        nz = cv != 0.0
        rows.append(np.flatnonzero(nz))
        cols.append(row_of[nodes[nz] + offset])
        vals.append(-cv[nz])
    corr = lev.couplings
    if corr is not None:
        coo = corr.matrix.tocoo()
        rows.append(row_of[corr.rows[coo.row]])
        cols.append(row_of[coo.col])
        vals.append(coo.data)
    if any(np.any(c < 0) for c in cols) or any(np.any(r < 0) for r in rows):
        raise ValueError("level has a coupling towards a fixed node; build it with "
                         "pbgrid.grid.build_levels")
    n = nodes.size
    matrix = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(n, n))
    return matrix, nodes

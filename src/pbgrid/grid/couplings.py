"""Couplings beyond the five-point stencil that make a constant-charge plate second order.

Two builders, both returning `ExtraCouplings` (the rows' equations gain C u + c0):

- `second_order_couplings`: on an inclined face the five-point arm derivative is first
  order; a weighted least-squares quadratic through the 5 x 5 block around the arm's node
  replaces its tangential part.
- `tip_couplings`: at a thin plate's tips the field is a crack singularity; the tip
  node's equation loses the spurious net charge the discrete fluxes leave there.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse

from .. import operator as OP
from .._kernels import fit as F
from ..geometry import PlatePair
from ..settings import NUMERICS
from .level import ExtraCouplings, Level, NeumannArms

__all__ = ["second_order_couplings", "tip_couplings", "merged"]

# Offsets of the nodes a second-order boundary derivative is fitted to, in the order
# of `pbgrid._kernels.fit` (p = (di + 2) * 5 + (dj + 2)).
_FIT = [(di, dj) for di in range(-2, 3) for dj in range(-2, 3)]


def _compact(rows, cols, vals, c0_full, nodes) -> ExtraCouplings:
    """`ExtraCouplings` of (rows, cols, vals) triplets (duplicates summed) on the rows
    used, with c0 taken from the full-length array ``c0_full``."""
    used, at = np.unique(rows, return_inverse=True)
    m = sparse.csr_matrix((vals, (at, cols)), shape=(used.size, nodes))
    m.sum_duplicates()
    m.sort_indices()
    return ExtraCouplings(rows=used.astype(np.int64), matrix=m, c0=c0_full[used])


def second_order_couplings(pair: PlatePair, x, y, active, arms: NeumannArms):
    """The defect that makes the Neumann arms second order, as `ExtraCouplings`.

    The five-point arm derivative d (see `pbgrid.grid.neumann`) is first order where the
    plate is inclined to the grid. Here d is instead taken from a weighted least-squares
    quadratic through the nodes of the 5 x 5 block around the arm's node that lie on its
    side of the plate, with grad u . n = -s imposed exactly at the plate point. The
    operator with that derivative is A_2(u) = A(u) + C u + c0 (`pbgrid.operator`).
    Within `Numerics.fit_corner` cells of a thick plate's corner the low-order derivative
    is kept (the field is singular there); a thin plate's tips get the fit up to the tip,
    their net charge error being removed by `tip_couplings` (the low-order zone there made
    the 90 degree force converge later; guarded by
    tests/test_charge.py::test_thin_inclined_force_converges_at_second_order). Returns
    None when no arm needs it (plates aligned with the grid, where the two agree).
    """
    # A coarse level's lines are a strided view of the fine ones; the kernel takes C arrays.
    x, y = np.ascontiguousarray(x), np.ascontiguousarray(y)
    nx, ny = x.size, y.size
    te = arms.ex * (-arms.ny) + arms.ey * arms.nx           # tau . e, tau = (-n_y, n_x)
    hloc = arms.length
    near_corner = np.zeros(arms.i.size, dtype=bool)
    fit_corner = NUMERICS.fit_corner if pair.thickness > 0.0 else 0.0
    for cx, cy in pair.corners:
        near_corner |= np.hypot(arms.bx - cx, arms.by - cy) < fit_corner * hloc
    use = (np.abs(te) > 1e-12) & ~near_corner
    if not np.any(use):
        return None
    k = np.nonzero(use)[0]
    m = k.size
    # gamma' = sum_p G[p] (u_p + s n . delta_p) / hloc: the fit's tangential derivative
    # (a weighted least-squares quadratic, `pbgrid._kernels.fit`).
    G = np.empty((m, 25))
    ok = np.empty(m, dtype=np.bool_)
    F.tangential_weights(x, y, active, arms.i[k], arms.j[k], arms.bx[k], arms.by[k],
                         arms.nx[k], arms.ny[k], hloc[k], NUMERICS.fit_min,
                         NUMERICS.fit_pivot, G, ok)
    off = np.array(_FIT)
    Ic = np.clip(arms.i[k, None] + off[None, :, 0], 0, nx - 1)
    Jc = np.clip(arms.j[k, None] + off[None, :, 1], 0, ny - 1)
    ndot = (arms.nx[k, None] * (x[Ic] - arms.bx[k, None])
            + arms.ny[k, None] * (y[Jc] - arms.by[k, None]))
    scale = te[k] / hloc[k]                                   # d_2 = -s n.e + scale gamma'
    w = arms.width[k]
    rows, cols, vals = [], [], []
    # - (d_2 - d_1) / width, the high-order part ...
    flat = (Ic * ny + Jc)
    coef = -(scale / w)[:, None] * G
    keep = (coef != 0.0) & ok[:, None]
    P = (arms.i[k] * ny + arms.j[k])
    rows.append(np.broadcast_to(P[:, None], coef.shape)[keep])
    cols.append(flat[keep])
    vals.append(coef[keep])
    c0 = np.zeros(nx * ny)
    np.add.at(c0, P[ok], (-(scale / w) * (G * (arms.s[k, None] * ndot)).sum(axis=1))[ok])
    # ... minus the low-order tangential part it replaces.
    kk = k[ok]
    Pk = P[ok]
    wk = arms.width[kk]
    opp, c_opp = arms.opp[kk], arms.c_opp[kk]
    acr, c_acr = arms.across[kk], arms.c_across[kk]
    for col, val in ((Pk, c_opp / wk), (opp, -c_opp / wk), (Pk, -c_acr / wk), (acr, c_acr / wk)):
        sel = (col >= 0) & (val != 0.0)
        rows.append(Pk[sel]); cols.append(col[sel]); vals.append(val[sel])
    rows = np.concatenate(rows)
    if rows.size == 0:
        return None
    return _compact(rows, np.concatenate(cols), np.concatenate(vals), c0, nx * ny)


def merged(corr: ExtraCouplings | None, extra, nodes: int) -> ExtraCouplings | None:
    """`ExtraCouplings` with the (rows, cols, vals, [(row, c0)]) of ``extra`` added."""
    if extra is None:
        return corr
    r, c, v, extra_c0 = extra
    c0 = np.zeros(nodes)
    if corr is not None:
        coo = corr.matrix.tocoo()
        r = np.concatenate([corr.rows[coo.row], r])
        c = np.concatenate([coo.col, c])
        v = np.concatenate([coo.data, v])
        c0[corr.rows] = corr.c0
    for P, val in extra_c0:
        c0[P] += val
    return _compact(r, c, v, c0, nodes)


def _tip_psi(pair, k, X, Y):
    """sqrt(r) sin(theta/2) around tip k, theta from the slit's extension beyond the
    tip (the slit at theta = +-pi): harmonic, zero normal derivative on both faces."""
    ex, ey = pair.direction
    cx, cy = pair.corners[k]
    if k == 0:
        ex, ey = -ex, -ey          # extension beyond the near end
    xi = (X - cx) * ex + (Y - cy) * ey
    eta = -(X - cx) * ey + (Y - cy) * ex
    r = np.hypot(xi, eta)
    th = np.arctan2(eta, xi)
    return np.sqrt(r) * np.sin(0.5 * th), xi, eta, r, th


def tip_couplings(pair: PlatePair, level: Level, corr: ExtraCouplings | None, volume,
                  s_of):
    """Couplings on a thin plate's tip nodes that make the discrete charge near each
    tip exact for the crack singularity K sqrt(r) sin(theta/2) (`_tip_psi`).

    Near a tip the gradient grows like r^-1/2, so the O(1) relative flux errors of the
    cells there (size delta) leave a net spurious charge O(K delta^1/2); the Neumann
    problem's adjoint (the force's sensitivity to a charge) is O(1) at the tip, so the
    force error is O(delta^1/2): first order even with tip cells ~h^2, with a constant
    that depends on the local grid pattern. That charge per unit K is Q = sum over a
    smooth radial window chi (radius `Numerics.tip_radius` h) of volume * chi * A(psi)
    (psi has no charge and is harmonic, and the continuum integral of grad chi . grad psi
    vanishes); the tip node's equation loses K(u) Q / volume, with K(u) a least-squares
    fit of u - w ~ c0 + c1 xi + c2 eta + K psi + r^(3/2) sin(3 theta/2), r^2 cos(2 theta),
    r^2 on the nodes of an annulus around the tip (w: the charged slit's own local
    solution). ``level`` is the five-point stencil, ``corr`` its other extra couplings.
    Guarded by tests/test_charge.py::test_thin_inclined_force_converges_at_second_order.
    Returns (rows, cols, vals, [(row, c0)]) for `merged`, or None.
    """
    x, y = level.x, level.y
    nx, ny = x.size, y.size
    act = level.active.astype(bool)
    R = NUMERICS.tip_radius * level.h
    fit, fit_min = NUMERICS.tip_fit, NUMERICS.tip_fit_min
    rows, cols, vals, c0s = [], [], [], []
    for k, (cx, cy) in enumerate(pair.corners):
        ti, tj = int(np.abs(x - cx).argmin()), int(np.abs(y - cy).argmin())
        if math.hypot(x[ti] - cx, y[tj] - cy) >= NUMERICS.on_plate or not act[ti, tj]:
            continue
        i0 = max(1, min(ti - fit, int(np.searchsorted(x, cx - 1.1 * R)) - 2))
        i1 = min(nx - 1, max(ti + fit + 1, int(np.searchsorted(x, cx + 1.1 * R)) + 2))
        j0 = max(0, min(tj - fit, int(np.searchsorted(y, cy - 1.1 * R)) - 2))
        j1 = min(ny - 1, max(tj + fit + 1, int(np.searchsorted(y, cy + 1.1 * R)) + 2))
        X, Y = np.meshgrid(x[i0:i1], y[j0:j1], indexing="ij")
        psi_loc, xi, eta, r, th = _tip_psi(pair, k, X, Y)
        box = act[i0:i1, j0:j1]
        # psi has no charge (zero normal derivative on the faces), so the linear operator
        # alone acts on it; it is zero outside the box.
        A = OP.linear_on_box(level, corr, np.where(box, psi_loc, 0.0), i0, j0)
        rr = r / R
        chi = np.where(rr < 0.5, 1.0, np.where(rr < 1.0, np.cos(np.pi * (rr - 0.5)) ** 2, 0.0))
        if j0 == 0 and cy - R <= 0.0:
            chi[:, 0] = 0.0              # the mirror row sees psi's (absent) image
        chi[~box] = 0.0
        on = (slice(i0, i1), slice(j0, j1))
        vol = volume[on] * level.vx[i0:i1, None] * level.vy[None, j0:j1]
        Q = float(np.sum(vol * A * chi))
        # K from the annulus (or, on coarse grids, the block of tip_fit cells).
        m = box & (r >= NUMERICS.tip_annulus * R) & (r <= R)
        if m.sum() < fit_min:
            m = box.copy()
            m[:max(0, ti - fit - i0), :] = False
            m[ti + fit + 1 - i0:, :] = False
            m[:, :max(0, tj - fit - j0)] = False
            m[:, tj + fit + 1 - j0:] = False
        scale = max(float(np.max(r[m])), 1e-300)
        rs, tm = r[m] / scale, th[m]
        B = np.stack([np.ones(rs.size), xi[m] / scale, eta[m] / scale,
                      psi_loc[m] / math.sqrt(scale), rs ** 1.5 * np.sin(1.5 * tm),
                      rs ** 2 * np.cos(2.0 * tm), rs ** 2], axis=1)
        alpha = np.linalg.pinv(B)[3] / math.sqrt(scale)       # K = alpha . (u - w)
        # w = (s / pi) Re(z log z): -dw/dn = s on both faces (s: the faces' mean charge).
        nnx, nny = pair.normal
        p1, p2 = np.array([cx]), np.array([cy])
        sv = 0.5 * float(s_of(p1, p2, np.array([nnx]), np.array([nny]))[0]
                         + s_of(p1, p2, np.array([-nnx]), np.array([-nny]))[0])
        rm = r[m]
        logr = np.log(np.where(rm > 0.0, rm, 1.0))
        w = sv / math.pi * (rm * logr * np.cos(tm) - rm * tm * np.sin(tm))
        Ib, Jb = np.nonzero(m)
        P = ti * ny + tj
        rows.append(np.full(Ib.size, P))
        cols.append((Ib + i0) * ny + (Jb + j0))
        vals.append(-(Q / vol[ti - i0, tj - j0]) * alpha)
        c0s.append((P, (Q / vol[ti - i0, tj - j0]) * float(alpha @ w)))
    if not rows:
        return None
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), c0s

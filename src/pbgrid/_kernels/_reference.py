"""Slow, plainly written numpy twins of the kernels in `stencil`, for the tests."""

from __future__ import annotations

import numpy as np


def _neighbours(u):
    """u[i+1,j], u[i-1,j], u[i,j+1], u[i,j-1] with the same wrap-around the kernels see."""
    return (np.roll(u, -1, 0), np.roll(u, 1, 0), np.roll(u, -1, 1), np.roll(u, 1, 1))


def apply_operator(u, cE, cW, cN, cS, cC, b, active):
    uE, uW, uN, uS = _neighbours(u)
    out = cC * u - (cE * uE + cW * uW + cN * uN + cS * uS) - b + np.sinh(u)
    return np.where(active != 0, out, 0.0)


def residual(u, f, cE, cW, cN, cS, cC, b, active):
    return np.where(active != 0, f - apply_operator(u, cE, cW, cN, cS, cC, b, active), 0.0)


def smooth(u, f, cE, cW, cN, cS, cC, b, active, sweeps, omega, maxstep, i0, i1, j0, j1):
    """Red-black sweeps: all red nodes at once (they do not touch each other), then black."""
    u = u.copy()
    nx, ny = u.shape
    I, J = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    inside = ((I >= max(i0, 1)) & (I < min(i1, nx - 1)) & (J >= max(j0, 0))
              & (J < min(j1, ny - 1)) & (active != 0))
    for _ in range(sweeps):
        for colour in (0, 1):
            sel = inside & ((I + J) % 2 == colour)
            uE, uW, uN, uS = _neighbours(u)
            r = f - (cC * u - (cE * uE + cW * uW + cN * uN + cS * uS) - b + np.sinh(u))
            du = np.clip(omega * r / (cC + np.cosh(u)), -maxstep, maxstep)
            u = np.where(sel, u + du, u)
    return u


def prolong_weights(i, j, cE, cW, cN, cS, active):
    """Dictionary {(I, J): w} of the interpolation onto fine node (i, j)."""
    if not active[i, j]:
        return {}
    out = {}

    def add(key, w):
        out[key] = out.get(key, 0.0) + w

    if i % 2 == 0 and j % 2 == 0:
        return {(i // 2, j // 2): 1.0}
    if j % 2 == 0:
        if cW[i, j]:
            add(((i - 1) // 2, j // 2), 0.5)
        if cE[i, j]:
            add(((i + 1) // 2, j // 2), 0.5)
        return out
    if i % 2 == 0:
        if cS[i, j]:
            add((i // 2, (j - 1) // 2), 0.5)
        if cN[i, j]:
            add((i // 2, (j + 1) // 2), 0.5)
        return out
    for jj, link in ((j - 1, cS[i, j]), (j + 1, cN[i, j])):
        if not link:
            continue
        if cW[i, jj]:
            add(((i - 1) // 2, jj // 2), 0.25)
        if cE[i, jj]:
            add(((i + 1) // 2, jj // 2), 0.25)
    return out


def prolong_add(ec, cE, cW, cN, cS, active, uf):
    uf = uf.copy()
    for i in range(uf.shape[0]):
        for j in range(uf.shape[1]):
            for (I, J), w in prolong_weights(i, j, cE, cW, cN, cS, active).items():
                uf[i, j] += w * ec[I, J]
    return uf


def restrict(rf, cE, cW, cN, cS, active, coarse_shape):
    """P^T rf / 4, with the fine row j = 1 counted twice onto the mid-plane row."""
    rc = np.zeros(coarse_shape)
    for i in range(rf.shape[0]):
        for j in range(rf.shape[1]):
            for (I, J), w in prolong_weights(i, j, cE, cW, cN, cS, active).items():
                m = 2.0 if (J == 0 and j == 1) else 1.0
                rc[I, J] += 0.25 * m * w * rf[i, j]
    return rc


def inject(uf):
    return uf[::2, ::2].copy()


def interpolate(uc, fine_shape):
    uf = np.zeros(fine_shape)
    uf[::2, ::2] = uc
    uf[1::2, ::2] = 0.5 * (uc[:-1, :] + uc[1:, :])
    uf[::2, 1::2] = 0.5 * (uc[:, :-1] + uc[:, 1:])
    uf[1::2, 1::2] = 0.25 * (uc[:-1, :-1] + uc[1:, :-1] + uc[:-1, 1:] + uc[1:, 1:])
    return uf


def norm2(r, active, h):
    return float(np.sqrt(np.sum(np.where(active != 0, r, 0.0) ** 2)) * h)

"""Slow, plainly written numpy twins of the kernels, for the tests."""

from __future__ import annotations

import numpy as np


def _neighbours(u):
    """u[i+1,j], u[i-1,j], u[i,j+1], u[i,j-1] with the same wrap-around the kernels see."""
    return (np.roll(u, -1, 0), np.roll(u, 1, 0), np.roll(u, -1, 1), np.roll(u, 1, 1))


def apply_linear(u, cE, cW, cN, cS, cC, active):
    uE, uW, uN, uS = _neighbours(u)
    return np.where(active != 0, cC * u - (cE * uE + cW * uW + cN * uN + cS * uS), 0.0)


def apply_operator(u, cE, cW, cN, cS, cC, b, active):
    return np.where(active != 0, apply_linear(u, cE, cW, cN, cS, cC, active) - b + np.sinh(u),
                    0.0)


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
            r = f - apply_operator(u, cE, cW, cN, cS, cC, b, active)
            du = np.clip(omega * r / (cC + np.cosh(u)), -maxstep, maxstep)
            u = np.where(sel, u + du, u)
    return u


def prolong_weights(i, j, cE, cW, cN, cS, active, wx, wy):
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
            add(((i - 1) // 2, j // 2), wx[i])
        if cE[i, j]:
            add(((i + 1) // 2, j // 2), 1 - wx[i])
        return out
    if i % 2 == 0:
        if cS[i, j]:
            add((i // 2, (j - 1) // 2), wy[j])
        if cN[i, j]:
            add((i // 2, (j + 1) // 2), 1 - wy[j])
        return out
    for jj, link, wj in ((j - 1, cS[i, j], wy[j]), (j + 1, cN[i, j], 1 - wy[j])):
        if not link:
            continue
        if cW[i, jj]:
            add(((i - 1) // 2, jj // 2), wj * wx[i])
        if cE[i, jj]:
            add(((i + 1) // 2, jj // 2), wj * (1 - wx[i]))
    return out


def prolong_add(ec, cE, cW, cN, cS, active, wx, wy, uf):
    uf = uf.copy()
    for i in range(uf.shape[0]):
        for j in range(uf.shape[1]):
            for (I, J), w in prolong_weights(i, j, cE, cW, cN, cS, active, wx, wy).items():
                uf[i, j] += w * ec[I, J]
    return uf


def restrict(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc):
    """Dual-cell transpose of the prolongation: sum_f P(f, c) V_f r_f / V_c."""
    rc = np.zeros((vxc.size, vyc.size))
    for i in range(rf.shape[0]):
        for j in range(rf.shape[1]):
            for (I, J), w in prolong_weights(i, j, cE, cW, cN, cS, active, wx, wy).items():
                rc[I, J] += w * vx[i] * vy[j] * rf[i, j] / (vxc[I] * vyc[J])
    return rc


def inject(uf):
    return uf[::2, ::2].copy()


def interpolate(uc, x, y):
    """Bilinear interpolation from the coarse nodes x[::2], y[::2] onto x, y."""
    from scipy.interpolate import RegularGridInterpolator
    f = RegularGridInterpolator((x[::2], y[::2]), uc)
    X, Y = np.meshgrid(x, y, indexing="ij")
    return f(np.stack([X, Y], axis=-1))


def norm2(r, active, h):
    return float(np.sqrt(np.sum(np.where(active != 0, r, 0.0) ** 2)) * h)


def smooth_lines(u, f, cE, cW, cN, cS, cC, b, active, sweeps, maxstep):
    """Zebra line relaxation: all even columns from the same state, then odd, then rows."""
    from scipy.linalg import solve_banded

    u = u.copy()
    nx, ny = u.shape

    def newton_line(u, idx, along_x):
        r = f - apply_operator(u, cE, cW, cN, cS, cC, b, active)
        diag = cC + np.cosh(u)
        out = u.copy()
        for k in idx:
            sl = (slice(None), k) if along_x else (k, slice(None))
            act = active[sl] != 0
            lower = np.where(act, -(cW if along_x else cS)[sl], 0.0)
            upper = np.where(act, -(cE if along_x else cN)[sl], 0.0)
            d = np.where(act, diag[sl], 1.0)
            rhs = np.where(act, r[sl], 0.0)
            ab = np.zeros((3, d.size))
            ab[0, 1:] = upper[:-1]
            ab[1] = d
            ab[2, :-1] = lower[1:]
            du = np.clip(solve_banded((1, 1), ab, rhs), -maxstep, maxstep)
            out[sl] = np.where(act, u[sl] + du, u[sl])
        return out

    for _ in range(sweeps):
        for parity in (0, 1):
            u = newton_line(u, [i for i in range(parity, nx, 2) if 0 < i < nx - 1], False)
        for parity in (0, 1):
            u = newton_line(u, [j for j in range(parity, ny - 1, 2)], True)
    return u


def weight_sums_at(cE, cW, cN, cS, active, wx, wy, ii, jj):
    """Sum of the interpolation weights onto each listed fine node."""
    return np.array([sum(prolong_weights(i, j, cE, cW, cN, cS, active, wx, wy).values())
                     for i, j in zip(ii, jj)])


def row_values(u, matrix, c0):
    """matrix @ u.ravel() + c0 for a scipy CSR matrix."""
    return matrix @ u.ravel() + c0


def relax_rows(u, f, cE, cW, cN, cS, cC, b, active, rows, matrix, c0, sweeps, maxstep):
    """Gauss-Seidel in order over the listed nodes on the five-point equation plus the
    extra couplings matrix @ u.ravel() + c0 (a scipy CSR matrix, one row per node)."""
    u = u.copy()
    ny = u.shape[1]
    dense = matrix.toarray()
    for _ in range(sweeps):
        for k, p in enumerate(rows):
            i, j = divmod(int(p), ny)
            extra = dense[k] @ u.ravel() + c0[k]
            r = f[i, j] - (apply_operator(u, cE, cW, cN, cS, cC, b, active)[i, j] + extra)
            diag = max(cC[i, j] + dense[k, p], 0.25 * cC[i, j])
            u[i, j] += np.clip(r / (diag + np.cosh(u[i, j])), -maxstep, maxstep)
    return u


def tangential_weights(x, y, active, ai, aj, bx, by, nx_, ny_, hloc, fit_min, pivot_min):
    """The boundary fit of `pbgrid._kernels.fit` with numpy's least squares per arm:
    returns (weights (m, 25), ok (m,))."""
    m = ai.size
    weights = np.zeros((m, 25))
    ok = np.zeros(m, dtype=bool)
    for k in range(m):
        i, j = ai[k], aj[k]
        hx = abs(x[min(i + 1, x.size - 1)] - x[max(i - 1, 0)]) / 2
        hy = abs(y[min(j + 1, y.size - 1)] - y[max(j - 1, 0)]) / 2
        rows, w, used = [], [], []
        for p in range(25):
            ii, jj = i + p // 5 - 2, j + p % 5 - 2
            if not (0 <= ii < x.size and 0 <= jj < y.size) or active[ii, jj] == 0:
                continue
            dx, dy = x[ii] - bx[k], y[jj] - by[k]
            if nx_[k] * dx + ny_[k] * dy <= 1e-9 * hloc[k]:
                continue
            xi, eta = dx / hx, dy / hy
            rows.append([1.0, (-ny_[k] * dx + nx_[k] * dy) / hloc[k], xi ** 2, xi * eta,
                         eta ** 2])
            w.append(np.exp(-0.25 * (xi ** 2 + eta ** 2)))
            used.append(p)
        if len(used) < fit_min:
            continue
        WM = np.array(w)[:, None] * np.array(rows)
        N = WM.T @ WM
        ev = np.linalg.eigvalsh(N)
        if ev[0] <= pivot_min * ev[-1]:
            continue
        # The tangential coefficient of the weighted least-squares fit to values v is
        # e_1 . N^-1 (WM)^T W v.
        coef = np.linalg.solve(N, np.eye(5)[1]) @ WM.T * np.array(w)
        weights[k, used] = coef
        ok[k] = True
    return weights, ok


def gram(r, past_r, slots):
    """The least-squares step's Gram matrix and right-hand side (`accel.gram_rows`,
    summed over rows)."""
    d = [past_r[s] - r for s in slots]
    g = np.array([[np.sum(a * b) for b in d] for a in d])
    return g, -np.array([np.sum(a * r) for a in d])


def combine(u, past_u, slots, beta):
    return u + sum(b * (past_u[s] - u) for b, s in zip(beta, slots))


def midplane_field(rx, ry, ex, ey, px, py, nx, ny, w, phi, dphi_dn, rho_min):
    """Twin of `farfield.midplane_field`, with scipy's Bessel functions."""
    from scipy import special

    dx = rx[:, None] - px[None, :]
    dy = ry[:, None] - py[None, :]
    rho = np.hypot(dx, dy)
    scale = np.exp(rho_min - rho) / (2.0 * np.pi)
    k0 = special.k0e(rho) * scale
    k1 = special.k1e(rho) * scale
    k2 = special.kve(2, rho) * scale
    dn = dx * nx + dy * ny
    de = dx * ex + dy * ey
    en = nx * ex + ny * ey
    g_phi = (k0 * dphi_dn - k1 * dn / rho * phi) @ w
    g_dphi = (-k1 * de / rho * dphi_dn - (-k2 * de * dn / rho**2 + k1 * en / rho) * phi) @ w
    return g_phi, g_dphi

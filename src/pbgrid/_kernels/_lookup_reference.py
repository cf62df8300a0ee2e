"""Slow, obviously-correct numpy twin of `pbgrid._kernels.lookup.lookup`, for tests.

Dense weight vectors per axis (slopes from `numpy.polynomial` fits of unit vectors, or
from scipy's not-a-knot splines of unit vectors), tensor contractions over the table's
node values, and the extrapolation integrals by quadrature: the same rule as the kernel,
computed another way.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import polynomial as npoly
from scipy.integrate import quad
from scipy.interpolate import make_interp_spline

from . import lookup as K


def _weights(x, nodes, X, kind, scale, order, spline=False):
    """Dense weights over the axis' nodes of the 1D interpolant at x."""
    n = nodes.size
    w = np.zeros(n)
    if n == 1:
        w[0] = 1.0
        return w
    i = min(int(np.searchsorted(nodes, x, side="right")) - 1, n - 2)
    xq = {K.LINEAR: x, K.LOG: np.log(x), K.RECIPROCAL: 1 / x,
          K.ASINH: np.arcsinh(x / scale)}[int(kind)]
    t = (xq - X[i]) / (X[i + 1] - X[i])
    if order == 1 or n == 2:
        w[i], w[i + 1] = 1.0 - t, t
        return w
    H = X[i + 1] - X[i]

    def slope(k):
        if spline and n >= 4:
            units = np.eye(n)
            return np.array([make_interp_spline(X, units[j], k=3).derivative()(X[k])
                             for j in range(n)])
        k0 = min(max(k - 1, 0), n - 3)
        out = np.zeros(n)
        for j in range(k0, k0 + 3):
            unit = (np.arange(k0, k0 + 3) == j).astype(float)
            coef = npoly.polyfit(X[k0:k0 + 3], unit, 2)
            out[j] = npoly.polyval(X[k], npoly.polyder(coef))
        return out

    w[i] += (1 + 2 * t) * (1 - t) ** 2
    w[i + 1] += t * t * (3 - 2 * t)
    w += H * t * (1 - t) ** 2 * slope(i)
    w += H * t * t * (t - 1) * slope(i + 1)
    return w


def _interpolate(arrays, xe, linear=False):
    """The quantities at xe (q0, q1, q2 with each axis' order, or all linear)."""
    nodes, coords, cells, axes, constants, values, _ = arrays[:7]
    vectors, shape, spans = [], [], []
    for d, row in enumerate(axes):
        start, n, kind, order, stride, param = (int(v) for v in row[:6])
        span = int(row[K.SPAN])
        sl = slice(start, start + n)
        vectors.append(_weights(xe[param], nodes[sl], coords[sl], kind,
                                constants[K.SCALES + d], 1 if linear else order, span == 2))
        shape.append(n * span)
        spans.append(span)
    # The node values only: a spline axis' slope slots are the kernel's business.
    out = np.moveaxis(values.reshape(-1, *shape), 0, -1)[
        tuple(slice(None, None, h) for h in spans)]
    for w in vectors:
        out = np.tensordot(w, out, axes=(0, 0))
    return out


def _pressure(arrays, value):
    """The 1D pressure as a function of the gap at surface value ``value``: the pressure
    grid's rows combined with the surface axis' dense weights, and in ln gap the cubic
    fitted through the four nearest columns; the exp(-gap) law beyond its last real
    column."""
    nodes, coords, cells, axes, constants, values, grid = arrays[:7]
    base = K.SCALES + 2 * len(axes)
    x0, inverse, top_gap = constants[base:base + 3]
    rows = [r for r in axes if r[K.PARAM] == K.SURFACE and r[K.SIZE] > 1]
    if rows:
        r = rows[0]
        d = list(axes[:, K.PARAM]).index(K.SURFACE)
        sl = slice(r[K.START], r[K.START] + r[K.SIZE])
        row = _weights(value, nodes[sl], coords[sl], r[K.TRANSFORM], constants[K.SCALES + d],
                       r[K.ORDER], r[K.SPAN] == 2) @ grid[::r[K.SPAN]]
    else:
        row = grid[0]
    x = x0 + np.arange(row.size) / inverse

    def ln_p(gap):
        xq = math.log(min(gap, top_gap))
        k = int(np.clip(np.searchsorted(x, xq, side="right") - 1, 1, row.size - 3))
        fit = npoly.polyfit(x[k - 1:k + 3] - x[k], row[k - 1:k + 3], 3)
        return float(npoly.polyval(xq - x[k], fit)) - max(gap - top_gap, 0.0)

    return lambda gap: math.exp(ln_p(gap))


def lookup(query, policy, arrays):
    """(outputs, status) for one query, like the kernel."""
    # rows (the last array) is values in the kernel's cache-line layout: not needed here.
    nodes, coords, cells, axes, constants, values, pvalues = arrays[:7]
    q = np.array(query, dtype=float)
    q[K.SURFACE] = abs(q[K.SURFACE])
    L, D, theta, v, t = q
    nan = np.full(K.NOUT, np.nan)
    if not (0 < L <= K.MAX_LENGTH and D > 0 and 0 <= theta <= 180
            and np.isfinite([L, D, v]).all() and not t < 0 and not np.isinf(t)):
        return nan, K.BAD_INPUT
    xe = q.copy()
    status, dl, dd = K.OK, 0.0, 0.0
    for p in range(K.NPARAM):
        rows = [r for r in axes if r[K.PARAM] == p]
        if rows:
            r = rows[0]
            lo, hi = nodes[r[K.START]], nodes[r[K.START] + r[K.SIZE] - 1]
        else:
            lo, hi = constants[K.LOW + p], constants[K.HIGH + p]
        x = q[p]
        if np.isnan(x) and np.isinf(lo):
            continue
        slack = K.range_slack(lo, hi)
        if lo - slack <= x <= hi + slack:
            xe[p] = min(max(x, lo), hi)
            continue
        if policy[p] == K.CLIP:
            xe[p] = min(max(x, lo), hi)
            status = max(status, K.CLIPPED)
        elif policy[p] == K.EXTRAPOLATE and x > hi and p in (K.GAP, K.LENGTH):
            xe[p] = hi
            status = max(status, K.EXTRAPOLATED)
            if p == K.GAP:
                dd = x - hi
            else:
                dl = x - hi
        elif policy[p] == K.EXTRAPOLATE:
            status = max(status, K.NO_EXTRAPOLATION)
        elif policy[p] == K.NAN:
            status = max(status, K.NAN_POLICY)
        else:
            status = max(status, K.OUT_OF_RANGE)
    if status >= K.OUT_OF_RANGE:
        return nan, status
    q0, _, q2 = _interpolate(arrays, xe)
    q1 = _interpolate(arrays, xe, linear=True)[1]
    a = constants[K.FORCE_SCALE]
    F = a * np.sinh(q0)
    Fm = q1 * F
    Lmax = xe[K.LENGTH]
    xc = q2 * Lmax
    alpha = math.radians(xe[K.ANGLE]) / 2
    if dl > 0:
        P = _pressure(arrays, xe[K.SURFACE])
        beta = 2 * math.sin(alpha)
        gap = xe[K.GAP]

        def density(s):  # added force per unit arc length at arc s: the local gap's P
            return P(gap + beta * s) * math.cos(alpha)

        strip_before = quad(density, 0, Lmax, limit=200)[0]
        added = quad(density, Lmax, L, limit=200)[0]
        moment = quad(lambda s: s * math.cos(alpha) * density(s), Lmax, L, limit=200)[0]
        # Each end's share of the end corrections and of the Maxwell part in proportion
        # to the pressure at its local gap; the far end's share moves with it.
        rho0 = P(gap + beta * Lmax) / P(gap)
        rho1 = P(gap + beta * L) / P(gap)
        ends = F - strip_before
        far0, far1 = ends * rho0 / (1 + rho0), ends * rho1 / (1 + rho0)
        M1 = (xc * F + moment
              + math.cos(alpha) * (far1 * L - far0 * Lmax))
        F = F + added + far1 - far0
        Fm = Fm * (1 + rho1) / (1 + rho0)
        xc = M1 / F
    if dd > 0:
        rate = constants[K.DECAY_RATE]
        gap_rows = [r for r in axes if r[K.PARAM] == K.GAP and r[K.SIZE] >= 2]
        c = 0.0
        if gap_rows:
            r = gap_rows[0]
            D1, D2 = nodes[r[K.START] + r[K.SIZE] - 2], xe[K.GAP]
            before = xe.copy()
            before[K.GAP] = D1
            F1 = a * np.sinh(_interpolate(arrays, before)[0])
            F2 = a * np.sinh(q0)
            if F1 > 0 and F2 > 0:
                # d ln F / dD = -(rate + c / D) at the cell's middle
                c = float(np.clip((np.log(F1 / F2) / (D2 - D1) - rate) * (D1 + D2) / 2,
                                  0.0, 0.5))
        factor = math.exp(-rate * dd) * (xe[K.GAP] / (xe[K.GAP] + dd)) ** c
        F *= factor
        Fm *= factor
    if not (np.isfinite(F) and np.isfinite(xc)):
        return nan, K.MISSING
    Lg = L if dl > 0 else Lmax
    tg = 0.0 if math.isnan(xe[K.THICKNESS]) else xe[K.THICKNESS]
    centroid = 0.5 * (Lg * math.cos(alpha) - tg * math.sin(alpha))
    return np.array([F, F - Fm, Fm, xc, (xc - centroid) * F]), status

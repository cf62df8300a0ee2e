"""Force-table lookup as plain numba functions over the table's arrays.

A table is a rectilinear grid over up to five parameters, always addressed in this order:

    0 length, 1 gap, 2 angle (degrees), 3 surface value (|u0| or |s|), 4 thickness

Each parameter is a dimension of the table or fixed (one value). Along a dimension the
interpolation runs in a transformed coordinate X (identity, log or reciprocal) with linear
or cubic Hermite weights, over three quantities stored per node:

    q0 = asinh(F_total / force_scale)      (log-like above the scale, linear below)
    q1 = F_maxwell / F_total
    q2 = x_center / length

from which `lookup` rebuilds the five outputs. The arrays are built once in Python
(`pbgrid.interpolate.ForceTable.arrays`) and passed as arguments: numba bakes global
arrays into compiled code, which then cannot be cached. The functions return a status code
and never raise; `pbgrid.interpolate` turns codes into exceptions.
"""

from __future__ import annotations

import math

import numpy as np

from ._config import njit

# Parameters (query and fixed vectors).
LENGTH, GAP, ANGLE, SURFACE, THICKNESS = 0, 1, 2, 3, 4
NPARAM = 5
# Outputs.
F_TOTAL, F_OSMOTIC, F_MAXWELL, X_CENTER, MOMENT = 0, 1, 2, 3, 4
NOUT = 5
NQUANT = 3
# Coordinate transforms: X = x, ln x, 1/x, asinh(x / scale) (linear below the scale,
# logarithmic above it).
LINEAR, LOG, RECIPROCAL, ASINH = 0, 1, 2, 3
# Columns of the integer `axes` array, one row per dimension: where its nodes start in
# `nodes`/`coords`/`slopes`, how many, the transform, the order (1 or 3), the stride of
# the dimension in `values` (rows) and in `pressure`, and the parameter it holds.
START, SIZE, TRANSFORM, ORDER, STRIDE, PSTRIDE, PARAM = 0, 1, 2, 3, 4, 5, 6
AXIS_COLUMNS = 7
# Entries of the float `constants` array: the force scale of q0, the decay rate of the
# force beyond the largest gap (per Debye length), the five parameters' fixed values (NaN
# for a dimension, or for a parameter the table does not constrain), then one coordinate
# scale per dimension (used by ASINH).
FORCE_SCALE, DECAY_RATE, FIXED = 0, 1, 2
SCALES = FIXED + NPARAM
# Out-of-range policies, one per parameter.
RAISE, CLIP, NAN, EXTRAPOLATE = 0, 1, 2, 3
# Status codes, larger is worse; the outputs are usable below OUT_OF_RANGE and NaN from it.
OK, CLIPPED, EXTRAPOLATED, OUT_OF_RANGE, NAN_POLICY, NO_EXTRAPOLATION, BAD_INPUT, MISSING = (
    0, 1, 2, 3, 4, 5, 6, 7)
# Largest algebraic exponent c of the decay D^-c exp(-D) beyond the table's gaps: two
# plates short against the gap interact like line sources, K0(D) ~ D^-1/2 exp(-D).
MAX_ALGEBRAIC = 0.5
# Below this argument the strip integrals use their Taylor series (see `_strip`).
_SERIES = 1e-3


@njit
def transform(x, kind, scale):
    """The interpolation coordinate X of a parameter value x."""
    if kind == LOG:
        return math.log(x)
    if kind == RECIPROCAL:
        return 1.0 / x
    if kind == ASINH:
        return math.asinh(x / scale)
    return x


@njit
def _interval(nodes, start, n, x):
    """Index i of the cell nodes[i] <= x <= nodes[i + 1], for n >= 2 and x in range."""
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if nodes[start + mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@njit
def _put(w, j, a):
    """The 4-tuple w with a added to slot j (tuples keep the weights off the heap)."""
    if j == 0:
        return (w[0] + a, w[1], w[2], w[3])
    if j == 1:
        return (w[0], w[1] + a, w[2], w[3])
    if j == 2:
        return (w[0], w[1], w[2] + a, w[3])
    return (w[0], w[1], w[2], w[3] + a)


@njit
def stencil(nodes, coords, slopes, start, n, kind, scale, order, x):
    """First node, node count and the four weights of the 1D interpolant at x.

    Linear: weights 1 - t and t on the cell, t = (X - X_i) / (X_i+1 - X_i). Cubic
    Hermite: h00 f_i + h01 f_i+1 + H (h10 m_i + h11 m_i+1) with H = X_i+1 - X_i and the
    slope m_k from the quadratic through three nodes around k (`slope_weights`). It is C1,
    exact at the nodes and on quadratics in X; a 3-node axis uses the one quadratic.
    """
    if n == 1:
        return 0, 1, (1.0, 0.0, 0.0, 0.0)
    i = _interval(nodes, start, n, x)
    X0 = coords[start + i]
    H = coords[start + i + 1] - X0
    t = (transform(x, kind, scale) - X0) / H
    if order == 1 or n == 2:
        return i, 2, (1.0 - t, t, 0.0, 0.0)
    count = 4 if n >= 4 else 3
    first = min(max(i - 1, 0), n - count)
    s = 1.0 - t
    h00 = (1.0 + 2.0 * t) * s * s
    h01 = t * t * (3.0 - 2.0 * t)
    h10 = t * s * s * H
    h11 = -t * t * s * H
    w = _put((0.0, 0.0, 0.0, 0.0), i - first, h00)
    w = _put(w, i + 1 - first, h01)
    for k in range(i, i + 2):
        h = h10 if k == i else h11
        row = start + k
        k0 = min(max(k - 1, 0), n - 3) - first
        w = _put(w, k0, h * slopes[row, 0])
        w = _put(w, k0 + 1, h * slopes[row, 1])
        w = _put(w, k0 + 2, h * slopes[row, 2])
    return first, count, w


def slope_weights(X) -> np.ndarray:
    """Weights of the three-point (quadratic) derivative at each node of coordinates X.

    Row k holds the weights of the values at nodes k0, k0 + 1, k0 + 2, with
    k0 = clip(k - 1, 0, n - 3): the derivative at X_k of the quadratic through them.
    Zeros for fewer than three nodes (such axes are linear).
    """
    X = np.asarray(X, dtype=float)
    n = X.size
    out = np.zeros((n, 3))
    if n < 3:
        return out
    for k in range(n):
        k0 = min(max(k - 1, 0), n - 3)
        a, b, c = X[k0], X[k0 + 1], X[k0 + 2]
        x = X[k]
        out[k, 0] = ((x - b) + (x - c)) / ((a - b) * (a - c))
        out[k, 1] = ((x - a) + (x - c)) / ((b - a) * (b - c))
        out[k, 2] = ((x - a) + (x - b)) / ((c - a) * (c - b))
    return out


@njit
def _dimension(d, axes, nodes, coords, slopes, constants, xe, pressure):
    """Stencil of dimension d (padded dimensions: one node of weight one, stride 0)."""
    if d >= axes.shape[0]:
        return 0, 1, (1.0, 0.0, 0.0, 0.0), 0
    n = axes[d, SIZE]
    first, count, w = stencil(nodes, coords, slopes, axes[d, START], n, axes[d, TRANSFORM],
                              constants[SCALES + d], axes[d, ORDER], xe[axes[d, PARAM]])
    stride = axes[d, PSTRIDE] if pressure else axes[d, STRIDE]
    if pressure and stride == 0:
        # The pressure does not depend on this parameter: one node, weight one.
        return 0, 1, (1.0, 0.0, 0.0, 0.0), 0
    return first, count, w, stride


@njit
def _sum(values, column, axes, nodes, coords, slopes, constants, xe, pressure):
    """Tensor-product interpolation of values[:, column] (up to five dimensions)."""
    f0, c0, w0, s0 = _dimension(0, axes, nodes, coords, slopes, constants, xe, pressure)
    f1, c1, w1, s1 = _dimension(1, axes, nodes, coords, slopes, constants, xe, pressure)
    f2, c2, w2, s2 = _dimension(2, axes, nodes, coords, slopes, constants, xe, pressure)
    f3, c3, w3, s3 = _dimension(3, axes, nodes, coords, slopes, constants, xe, pressure)
    f4, c4, w4, s4 = _dimension(4, axes, nodes, coords, slopes, constants, xe, pressure)
    acc = 0.0
    for j0 in range(c0):
        o0 = (f0 + j0) * s0
        for j1 in range(c1):
            o1 = o0 + (f1 + j1) * s1
            v1 = w0[j0] * w1[j1]
            for j2 in range(c2):
                o2 = o1 + (f2 + j2) * s2
                v2 = v1 * w2[j2]
                for j3 in range(c3):
                    o3 = o2 + (f3 + j3) * s3
                    v3 = v2 * w3[j3]
                    for j4 in range(c4):
                        acc += v3 * w4[j4] * values[o3 + (f4 + j4) * s4, column]
    return acc


@njit
def _sum3(values, axes, nodes, coords, slopes, constants, xe):
    """`_sum` of the three quantities at once (one pass over the stencil)."""
    f0, c0, w0, s0 = _dimension(0, axes, nodes, coords, slopes, constants, xe, False)
    f1, c1, w1, s1 = _dimension(1, axes, nodes, coords, slopes, constants, xe, False)
    f2, c2, w2, s2 = _dimension(2, axes, nodes, coords, slopes, constants, xe, False)
    f3, c3, w3, s3 = _dimension(3, axes, nodes, coords, slopes, constants, xe, False)
    f4, c4, w4, s4 = _dimension(4, axes, nodes, coords, slopes, constants, xe, False)
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    for j0 in range(c0):
        o0 = (f0 + j0) * s0
        for j1 in range(c1):
            o1 = o0 + (f1 + j1) * s1
            v1 = w0[j0] * w1[j1]
            for j2 in range(c2):
                o2 = o1 + (f2 + j2) * s2
                v2 = v1 * w2[j2]
                for j3 in range(c3):
                    o3 = o2 + (f3 + j3) * s3
                    v3 = v2 * w3[j3]
                    for j4 in range(c4):
                        o = o3 + (f4 + j4) * s4
                        v = v3 * w4[j4]
                        a0 += v * values[o, 0]
                        a1 += v * values[o, 1]
                        a2 += v * values[o, 2]
    return a0, a1, a2


@njit
def _policy(x, lo, hi, policy, param):
    """Apply an out-of-range policy: (value to interpolate at, status, excess above hi)."""
    if lo <= x <= hi:
        return x, OK, 0.0
    if policy == CLIP:
        return min(max(x, lo), hi), CLIPPED, 0.0
    if policy == EXTRAPOLATE:
        if x > hi and (param == GAP or param == LENGTH):
            return hi, EXTRAPOLATED, x - hi
        return x, NO_EXTRAPOLATION, 0.0
    if policy == NAN:
        return x, NAN_POLICY, 0.0
    return x, OUT_OF_RANGE, 0.0


@njit
def _strip(beta, dl):
    """Integrals of e^(-beta r) and r e^(-beta r) over 0 <= r <= dl."""
    z = beta * dl
    if z < _SERIES:
        # Taylor series: the closed forms cancel catastrophically as beta -> 0.
        g = dl * (1.0 - z / 2.0 + z * z / 6.0 - z * z * z / 24.0)
        g2 = dl * dl * (0.5 - z / 3.0 + z * z / 8.0 - z * z * z / 30.0)
        return g, g2
    g = -math.expm1(-z) / beta
    g2 = (-math.expm1(-z) - z * math.exp(-z)) / (beta * beta)
    return g, g2


@njit
def _decay(q0, x0, x1, x2, x3, x4, dd, values, axes, nodes, coords, slopes, constants):
    """Factor (Dmax / D)^c exp(-rate (D - Dmax)) of the force beyond the largest gap
    Dmax = x1, with c = (k - rate) D_mid from the decay rate k of the table's last gap
    cell at the query's other parameters, clipped to [0, 1/2]."""
    rate = constants[DECAY_RATE]
    c = 0.0
    for d in range(axes.shape[0]):
        n = axes[d, SIZE]
        if axes[d, PARAM] == GAP and n >= 2:
            before = nodes[axes[d, START] + n - 2]
            p0, _, _ = _sum3(values, axes, nodes, coords, slopes, constants,
                             (x0, before, x2, x3, x4))
            scale = constants[FORCE_SCALE]
            F_before = scale * math.sinh(p0)
            F_last = scale * math.sinh(q0)
            if F_before > 0.0 and F_last > 0.0:
                k = math.log(F_before / F_last) / (x1 - before)
                c = min(max((k - rate) * 0.5 * (x1 + before), 0.0), MAX_ALGEBRAIC)
    return math.exp(-rate * dd) * (x1 / (x1 + dd)) ** c


@njit
def _fill(out, value):
    for k in range(NOUT):
        out[k] = value


@njit
def lookup(query, out, policy, nodes, coords, slopes, axes, constants, values, pressure):
    """Interpolate one entry; write (F_total, F_osmotic, F_maxwell, x_center, moment).

    Parameters
    ----------
    query : float64[5]
        length, gap, angle (degrees), surface value (the sign is ignored) and thickness,
        dimensionless. A fixed parameter must equal the table's value (else it is out of
        range); NaN in a fixed slot the table does not constrain is ignored.
    out : float64[5]
        Receives the outputs, NaN when the status is OUT_OF_RANGE or worse.
    policy : int64[5]
        Out-of-range policy per parameter: RAISE (report), CLIP, NAN, EXTRAPOLATE (beyond
        the largest gap: exponential decay; beyond the longest plate: the long-plate limit).
    nodes, coords, slopes, axes, constants, values, pressure
        The table's arrays, as `ForceTable.arrays` holds them.

    Returns
    -------
    int
        The status: OK, CLIPPED, EXTRAPOLATED, OUT_OF_RANGE, NAN_POLICY, NO_EXTRAPOLATION,
        BAD_INPUT or MISSING (an entry of the stencil was not computed).
    """
    L = query[LENGTH]
    D = query[GAP]
    theta = query[ANGLE]
    v = abs(query[SURFACE])
    t = query[THICKNESS]
    if not (L > 0.0 and D > 0.0 and 0.0 <= theta <= 180.0 and math.isfinite(L)
            and math.isfinite(D) and math.isfinite(v) and not t < 0.0):
        _fill(out, np.nan)
        return BAD_INPUT
    status = OK
    dl = 0.0
    dd = 0.0
    x0 = L
    x1 = D
    x2 = theta
    x3 = v
    x4 = t
    for p in range(NPARAM):
        x = L if p == 0 else D if p == 1 else theta if p == 2 else v if p == 3 else t
        fixed = constants[FIXED + p]
        lo = fixed
        hi = fixed
        if math.isnan(fixed):
            lo = math.inf
            for d in range(axes.shape[0]):
                if axes[d, PARAM] == p:
                    lo = nodes[axes[d, START]]
                    hi = nodes[axes[d, START] + axes[d, SIZE] - 1]
            if lo == math.inf:
                continue  # the table does not constrain this parameter
        if math.isnan(x):
            _fill(out, np.nan)
            return BAD_INPUT
        xe, code, excess = _policy(x, lo, hi, policy[p], p)
        status = max(status, code)
        if p == 0:
            x0 = xe
            dl = excess
        elif p == 1:
            x1 = xe
            dd = excess
        elif p == 2:
            x2 = xe
        elif p == 3:
            x3 = xe
        else:
            x4 = xe
    if status >= OUT_OF_RANGE:
        _fill(out, np.nan)
        return status
    xe = (x0, x1, x2, x3, x4)
    q0, q1, q2 = _sum3(values, axes, nodes, coords, slopes, constants, xe)
    scale = constants[FORCE_SCALE]
    F = scale * math.sinh(q0)
    Fm = q1 * F
    xc = q2 * x0
    if dl > 0.0:
        # Beyond the longest plate (see docs/lookup.md): the added length is a strip
        # whose local gap opens as D + 2 s sin(theta/2) and whose pressure decays from the
        # 1D pressure P(D) like exp(-(local gap - D)); it adds osmotic force only, and
        # the far end's share of the end corrections moves with the far end.
        P = scale * math.sinh(_sum(pressure, 0, axes, nodes, coords, slopes, constants, xe, True))
        half = math.radians(x2) / 2.0
        ca = math.cos(half)
        beta = 2.0 * math.sin(half)
        q = math.exp(-beta * x0)
        g, g2 = _strip(beta, dl)
        gL, _ = _strip(beta, x0)
        dF = P * ca * q * g
        far = 0.5 * q * (F - P * ca * gL)
        first_moment = xc * F + P * ca * ca * q * (x0 * g + g2) + far * dl * ca
        F = F + dF
        xc = first_moment / F
    if dd > 0.0:
        # Beyond the largest gap the double layers overlap weakly and the force decays
        # like D^-c exp(-rate D): screening, with the algebraic factor of finite plates
        # (c = 0 for long plates, up to 1/2 for plates short against the gap, whose far
        # fields decay like K0). c comes from the table's last gap cell; the shape
        # (Maxwell share, line of action) is held.
        decay = _decay(q0, x0, x1, x2, x3, x4, dd, values, axes, nodes, coords, slopes,
                       constants)
        F *= decay
        Fm *= decay
    if math.isnan(F) or math.isnan(xc):
        _fill(out, np.nan)
        return MISSING
    # Geometry of the point asked for: the query itself when extrapolating, the table's
    # nearest point when clipping.
    Lg = L if dl > 0.0 else x0
    half = math.radians(x2) / 2.0
    tg = x4 if not math.isnan(x4) else 0.0
    centroid = 0.5 * (Lg * math.cos(half) - tg * math.sin(half))
    out[F_TOTAL] = F
    out[F_OSMOTIC] = F - Fm
    out[F_MAXWELL] = Fm
    out[X_CENTER] = xc
    out[MOMENT] = (xc - centroid) * F
    return status


@njit
def lookup_many(length, gap, angle, surface, thickness, out, status, policy, nodes, coords,
                slopes, axes, constants, values, pressure):
    """`lookup` over arrays of queries; each input has length n or 1 (broadcast).

    ``out`` is (n, 5), ``status`` (n,) int8; returns the worst status.
    """
    n = out.shape[0]
    query = np.empty(NPARAM)
    row = np.empty(NOUT)
    worst = OK
    for i in range(n):
        query[0] = length[i if length.size > 1 else 0]
        query[1] = gap[i if gap.size > 1 else 0]
        query[2] = angle[i if angle.size > 1 else 0]
        query[3] = surface[i if surface.size > 1 else 0]
        query[4] = thickness[i if thickness.size > 1 else 0]
        code = lookup(query, row, policy, nodes, coords, slopes, axes, constants, values,
                      pressure)
        for k in range(NOUT):
            out[i, k] = row[k]
        status[i] = code
        worst = max(worst, code)
    return worst

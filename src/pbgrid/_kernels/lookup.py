"""Force-table lookup as plain numba functions over the table's arrays.

A table is a rectilinear grid over up to five parameters, always addressed in this order:

    0 length, 1 gap, 2 angle (degrees), 3 surface value (|u0| or |s|), 4 thickness

Each parameter is a dimension of the table or fixed (one value). Along a dimension the
interpolation runs in a transformed coordinate X (identity, log, reciprocal or asinh),
over three quantities stored per node:

    q0 = asinh(F_total / force_scale)      (log-like above the scale, linear below)
    q1 = F_maxwell / F_total
    q2 = x_center / length

q0 and q2 use each dimension's order (1: linear, 3: cubic Hermite); q1, a small share
with no accuracy target of its own, is multilinear. `lookup` rebuilds the five outputs.
The arrays are built once in Python (`pbgrid.interpolate.ForceTable.arrays`) and passed
as arguments: numba bakes global arrays into compiled code, which then cannot be cached.
The functions return a status code and never raise; `pbgrid.interpolate` turns codes into
exceptions.
"""

from __future__ import annotations

import math

import numpy as np

from llvmlite import ir as _ir
from numba import njit as _numba_njit
from numba import prange
from numba import types as _types
from numba.core import cgutils as _cgutils
from numba.extending import intrinsic as _intrinsic

from ._config import njit

# Passing arrays costs reference counting (an atomic update per array per call), which
# measured ~1 us per lookup here, several times the interpolation itself. So the helpers
# are inlined into `lookup` at numba's IR level, and `lookup` and `lookup_many`, which
# never allocate, are compiled without numba's reference-counting runtime (`_nrt=False`;
# they can still be called from any @njit function). Same flags as `njit` otherwise.
_inline = _numba_njit(cache=True, nogil=True, inline="always")
_no_refcount = _numba_njit(cache=True, nogil=True, _nrt=False)
# Large helpers (the unrolled sums of the 4-axis path, the general interpolation that
# three places call) are ordinary functions, also without reference counting: inlining
# hundreds of terms at numba's IR level takes minutes of compile time. So are the general
# path's window and tensor sums and the extrapolations' helpers: numba's IR inliner
# spent a third of the lookup's compile time on them, and called they cost no measurable
# time (the 4-axis path, the one that speed is measured on, does not use them).
_unrolled = _numba_njit(cache=True, nogil=True, _nrt=False)
# `lookup_many` runs contiguous blocks of queries on numba's threads.
_no_refcount_parallel = _numba_njit(cache=True, nogil=True, parallel=True, _nrt=False)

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
# `nodes`/`coords`, how many, the transform, the order (1 or 3), the stride of the
# dimension in `values` (in slots: `values` holds the slots of q0, then q1, then q2), the
# parameter it holds, where its cells start in `cells`, the window of slots a cell's weights span (1 to 4), and the span:
# 1 when `values` holds one slot per node, 2 when it holds the value and the spline slope
# of each node, (f_k, m_k) at slots 2k and 2k + 1 (a cubic-spline axis, `spline_slopes`);
# then the number of buckets of its cell index and, from column BUCKET on, the index
# itself (`buckets`): per bucket of equal width in x, the cell holding its left edge.
# Column ROWS is the dimension's stride in `rows` (in doubles; 0 when `rows` is unused).
START, SIZE, TRANSFORM, ORDER, STRIDE, PARAM, CELLS, WINDOW, SPAN, NBUCKETS, ROWS = range(11)
BUCKET = 11
AXIS_COLUMNS = BUCKET
# `rows`, for a table of four dimensions whose last one has a window of four slots: per
# row of slots of the first three dimensions and per cell of the last, the window's four
# slots of q0 then the same four of q2, eight doubles on one 64-byte cache line. The
# 4^4 stencil then reads 64 lines instead of about 160 (q0 and q2 in separate rows,
# windows straddling lines): random lookups a fifth faster, with the same sums.
ROW_WIDTH = 8
# At most this many buckets per axis: about one per narrowest cell, so a located bucket
# is at most a step from the cell (an axis with a much narrower cell than the rest takes
# a few steps instead).
MAX_BUCKETS = 4096
# Entries of the float `constants` array: the force scale of q0, the decay rate of the
# force beyond the largest gap (per Debye length), each parameter's lowest and highest
# value in the table (equal for a fixed parameter, -inf and inf for one the table does
# not constrain), then one coordinate scale per dimension (used by ASINH), then per
# dimension the reciprocal width of its buckets (at `SCALES + ndim + d`), then the grid
# of the 1D pressure (at `SCALES + 2 ndim`: ln of the gap of its first column, the
# reciprocal of its step in ln gap, the gap of its last column but one).
FORCE_SCALE, DECAY_RATE, LOW = 0, 1, 2
HIGH = LOW + NPARAM
SCALES = HIGH + NPARAM
# Out-of-range policies, one per parameter.
RAISE, CLIP, NAN, EXTRAPOLATE = 0, 1, 2, 3
# Status codes, larger is worse; the outputs are usable below OUT_OF_RANGE and NaN from it.
OK, CLIPPED, EXTRAPOLATED, OUT_OF_RANGE, NAN_POLICY, NO_EXTRAPOLATION, BAD_INPUT, MISSING = (
    0, 1, 2, 3, 4, 5, 6, 7)
# Longest plate a lookup takes, in Debye lengths (about 10 km at 1 mM): a margin far
# beyond any platelet and far below where the long-plate extrapolation overflows
# (force times length, near 1e150).
MAX_LENGTH = 1e12
# Relative slack of the range checks: a fixed thickness of 0.5 given in metres comes back
# from the conversion as 0.5000000000000001.
RANGE_TOLERANCE = 1e-9
# Relative slack of a fixed parameter (a thickness or surface value the table holds at one
# value): a DEM code's float32 value, or one converted from metres in float32, is off the
# float64 value by up to about 1e-7, which moves no force measurably.
FIXED_TOLERANCE = 1e-6
# Largest algebraic exponent c of the decay D^-c exp(-D) beyond the table's gaps: two
# plates short against the gap interact like line sources, K0(D) ~ D^-1/2 exp(-D).
MAX_ALGEBRAIC = 0.5
# Below this argument the strip integrals use their Taylor series (see `_strip`).
_SERIES = 1e-3
_ONE = (1.0, 0.0, 0.0, 0.0)
# Gauss-Legendre rule of the strip integrals beyond the longest plate (`_strip_pressure`).
_GL_X = tuple(float(x) for x in np.polynomial.legendre.leggauss(16)[0])
_GL_W = tuple(float(w) for w in np.polynomial.legendre.leggauss(16)[1])


@_intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c rounded once (llvm.fma). Explicit rather than a fastmath contraction,
    which the compiler makes or not depending on the caller it is inlined into: a
    user's loop and `lookup_many` must give the same bits."""
    sig = _types.float64(_types.float64, _types.float64, _types.float64)

    def codegen(context, builder, signature, args):
        double = _ir.DoubleType()
        fn = _cgutils.get_or_insert_function(
            builder.module, _ir.FunctionType(double, [double] * 3), "llvm.fma.f64")
        return builder.call(fn, args)
    return sig, codegen


@njit
def transform(x, kind, scale):
    """The interpolation coordinate X of a parameter value x."""
    return _transform(x, kind, scale)


@_inline
def _transform(x, kind, scale):
    if kind == LOG:
        return math.log(x)
    if kind == RECIPROCAL:
        return 1.0 / x
    if kind == ASINH:
        return math.asinh(x / scale)
    return x


@_inline
def _locate(d, x, nodes, axes, constants):
    """Index i of the cell nodes[i] <= x <= nodes[i + 1] of dimension d (n >= 2, x in
    range): the bisection's answer, from the bucket of x and a step or two."""
    start = axes[d, START]
    n = axes[d, SIZE]
    m = axes[d, NBUCKETS]
    k = int((x - nodes[start]) * constants[SCALES + axes.shape[0] + d])
    i = axes[d, BUCKET + min(max(k, 0), m - 1)]
    # The usual step as a select: a branch on it would mispredict about every other
    # query, and a lookup is one long dependency chain that a flush exposes. The
    # index's cells are <= n - 2, so node i + 1 exists.
    i = min(i + (nodes[start + i + 1] <= x), n - 2)
    while i < n - 2 and nodes[start + i + 1] <= x:
        i += 1
    while i > 0 and nodes[start + i] > x:
        i -= 1
    return i


def buckets(nodes) -> tuple[np.ndarray, float]:
    """Cell index of an axis for `_locate`: per bucket of width h over the nodes' range,
    the cell of its left edge, and 1 / h (0 for fewer than two nodes)."""
    nodes = np.asarray(nodes, dtype=float)
    if nodes.size < 2:
        return np.zeros(1, dtype=np.int64), 0.0
    span = nodes[-1] - nodes[0]
    count = int(min(MAX_BUCKETS, max(1, math.ceil(span / np.min(np.diff(nodes))))))
    inverse = count / span
    edges = nodes[0] + np.arange(count) / inverse
    cells = np.searchsorted(nodes, edges, side="right") - 1
    return np.clip(cells, 0, nodes.size - 2).astype(np.int64), inverse


def span(n: int, order: int, spline: bool) -> int:
    """Slots per node of an axis: 2 (value and slope) for a cubic spline of three or more
    nodes, else 1."""
    return 2 if spline and order == 3 and n >= 3 else 1


def window(n: int, order: int, spline: bool = False) -> int:
    """Slots a cell's weights span: 1 for one node, 2 linear, up to 4 cubic (always 4 for
    a spline axis: the value and slope of both ends of the cell)."""
    if span(n, order, spline) == 2:
        return 4
    if n == 1:
        return 1
    if order == 1 or n == 2:
        return 2
    return min(4, n)


def first_node(i: int, n: int, width: int, span: int = 1) -> int:
    """First slot of cell i's window (the kernel computes the same inline)."""
    if span == 2:
        return 2 * i
    if width <= 2:
        return i if width == 2 else 0
    return min(max(i - 1, 0), n - width)


def cell_rows(values, last_slots: int, last_nodes: int, last_span: int) -> np.ndarray:
    """`rows` from `values` (q0, q1, q2 one after the other) of a table whose last
    dimension holds ``last_slots`` slots per row and has a window of four: (rows of
    slots, cells of the last dimension, ROW_WIDTH) flattened, on a 64-byte boundary."""
    cells = last_nodes - 1
    first = [first_node(i, last_nodes, 4, last_span) for i in range(cells)]
    window = np.asarray(first)[:, None] + np.arange(4)
    q = values.reshape(NQUANT, -1, last_slots)
    block = np.concatenate([q[0][:, window], q[2][:, window]], axis=-1)
    size = block.size
    # Over-allocate and start the view on a 64-byte boundary.
    raw = np.empty(size + ROW_WIDTH)
    skip = (-raw.ctypes.data % 64) // 8
    out = raw[skip:skip + size]
    out[:] = block.reshape(-1)
    return out


def spline_slopes(X) -> np.ndarray:
    """Slopes at the nodes of the not-a-knot cubic spline through values at coordinates
    X, as a matrix S: m = S f (n >= 4; the quadratic's three-point slopes for n = 3).

    In Hermite form the spline on cell k is fixed by f_k, f_k+1, m_k, m_k+1; continuity
    of the second derivative at each interior node and of the third at the second and
    the last but one (not-a-knot) give n linear equations M m = R f."""
    X = np.asarray(X, dtype=float)
    n = X.size
    if n < 4:
        return slope_matrix(X)
    H = np.diff(X)
    M = np.zeros((n, n))
    R = np.zeros((n, n))

    def delta(k):    # the weights of (f_k+1 - f_k) / H_k
        row = np.zeros(n)
        row[k], row[k + 1] = -1.0 / H[k], 1.0 / H[k]
        return row
    for k in range(1, n - 1):
        a, b = 1.0 / H[k - 1], 1.0 / H[k]
        M[k, k - 1], M[k, k], M[k, k + 1] = a, 2.0 * (a + b), b
        R[k] = 3.0 * (a * delta(k - 1) + b * delta(k))
    # Third derivative 6 (m_k + m_k+1 - 2 delta_k) / H_k^2 equal on the two cells at node
    # 1 and at node n - 2.
    for row, (k, j) in ((0, (0, 1)), (n - 1, (n - 3, n - 2))):
        a, b = 1.0 / H[k] ** 2, 1.0 / H[j] ** 2
        M[row, k] += a
        M[row, k + 1] += a
        M[row, j] -= b
        M[row, j + 1] -= b
        R[row] = 2.0 * (a * delta(k) - b * delta(j))
    return np.linalg.solve(M, R)


def slope_matrix(X) -> np.ndarray:
    """`slope_weights` as a dense n x n matrix: m = S f."""
    X = np.asarray(X, dtype=float)
    n = X.size
    S = np.zeros((n, n))
    if n < 3:
        if n == 2:
            S[:, 0], S[:, 1] = -1.0 / (X[1] - X[0]), 1.0 / (X[1] - X[0])
        return S
    weights = slope_weights(X)
    for k in range(n):
        k0 = min(max(k - 1, 0), n - 3)
        S[k, k0:k0 + 3] = weights[k]
    return S


def with_slopes(q, axis: int, X) -> np.ndarray:
    """q with ``axis`` doubled: slots 2k and 2k + 1 hold q at node k and the slope there
    of the cubic spline along that axis (`spline_slopes`). A line of q with a non-finite
    value takes three-point slopes instead, so that a missing entry spoils only the slots
    within two nodes of it, as in the Hermite rule."""
    q = np.moveaxis(np.asarray(q, dtype=float), axis, -1)
    slopes = q @ spline_slopes(X).T
    bad = ~np.all(np.isfinite(q), axis=-1)
    if bad.any():
        local = slope_matrix(X)
        lines = q[bad]
        finite = np.isfinite(lines)
        local_slopes = np.where(finite, lines, 0.0) @ local.T
        touched = (~finite).astype(float) @ (local != 0).T.astype(float) > 0
        local_slopes[touched] = np.nan
        slopes[bad] = local_slopes
    out = np.empty(q.shape[:-1] + (2 * q.shape[-1],))
    out[..., 0::2] = q
    out[..., 1::2] = slopes
    return np.moveaxis(out, -1, axis)


def cell_polynomials(X, order: int, spline: bool = False) -> np.ndarray:
    """Per cell, the weights of its window's nodes as cubics in X - X_i, and the
    reciprocal width of the cell: (cells, 5, 4).

    Entry [i, j, p] (j < 4) is the coefficient of (X - X_i)^p in the weight of node
    first + j on cell i, and [i, 4, 0] is 1 / (X_i+1 - X_i); `_window` thus evaluates the
    weights without a division. In t = (X - X_i) / (X_i+1 - X_i): linear, 1 - t and t;
    cubic Hermite, h00 f_i + h01 f_i+1 + H (h10 m_i + h11 m_i+1) with H = X_i+1 - X_i and the slope m_k from the
    quadratic through nodes k0, k0 + 1, k0 + 2, k0 = clip(k - 1, 0, n - 3) (`slope_weights`):
    C1, exact at the nodes and on quadratics in X; a 3-node axis uses the one quadratic.
    With ``spline`` (and order 3, n >= 3) the window is the cell's slots (f_i, m_i, f_i+1,
    m_i+1) and the weights are h00, H h10, h01, H h11: the cubic spline, C2 and exact on
    cubics in X (n >= 4).
    """
    X = np.asarray(X, dtype=float)
    n = X.size
    if n == 1:
        out = np.zeros((1, 5, 4))
        out[0, 0, 0] = 1.0
        return out
    if span(n, order, spline) == 2:
        out = np.zeros((n - 1, 5, 4))
        for i in range(n - 1):
            H = X[i + 1] - X[i]
            out[i, 4, 0] = 1.0 / H
            out[i, 0] = (1.0, 0.0, -3.0 / H ** 2, 2.0 / H ** 3)
            out[i, 1] = (0.0, 1.0, -2.0 / H, 1.0 / H ** 2)
            out[i, 2] = (0.0, 0.0, 3.0 / H ** 2, -2.0 / H ** 3)
            out[i, 3] = (0.0, 0.0, -1.0 / H, 1.0 / H ** 2)
        return out
    width = window(n, order)
    slopes = slope_weights(X)
    out = np.zeros((n - 1, 5, 4))
    for i in range(n - 1):
        first = first_node(i, n, width)
        H = X[i + 1] - X[i]
        out[i, 4, 0] = 1.0 / H
        if width == 2:
            out[i, 0, :2] = (1.0, -1.0 / H)
            out[i, 1, :2] = (0.0, 1.0 / H)
            continue
        # Hermite basis in powers of t: h00 = 1 - 3t^2 + 2t^3, h01 = 3t^2 - 2t^3,
        # h10 = t - 2t^2 + t^3, h11 = -t^2 + t^3.
        out[i, i - first] += (1.0, 0.0, -3.0, 2.0)
        out[i, i + 1 - first] += (0.0, 0.0, 3.0, -2.0)
        for k, basis in ((i, (0.0, 1.0, -2.0, 1.0)), (i + 1, (0.0, 0.0, -1.0, 1.0))):
            k0 = min(max(k - 1, 0), n - 3) - first
            for m in range(3):
                out[i, k0 + m] += H * slopes[k, m] * np.asarray(basis)
        out[i, :4] /= H ** np.arange(4)
    return out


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


@_inline
def _window(d, x, nodes, coords, cells, axes, constants):
    """Dimension d at x: (first node, window, its four weights, cell, t)."""
    n = axes[d, SIZE]
    if n == 1:
        return 0, 1, _ONE, 0, 0.0
    start = axes[d, START]
    i = _locate(d, x, nodes, axes, constants)
    # The weights are cubics in X - X_i, so no division waits on the transform.
    e = _transform(x, axes[d, TRANSFORM], constants[SCALES + d]) - coords[start + i]
    width = axes[d, WINDOW]
    if axes[d, SPAN] == 2:
        first = 2 * i
    else:
        first = i if width == 2 else min(max(i - 1, 0), n - width)
    c = axes[d, CELLS] + i
    w = (cells[c, 0, 0] + e * (cells[c, 0, 1] + e * (cells[c, 0, 2] + e * cells[c, 0, 3])),
         cells[c, 1, 0] + e * (cells[c, 1, 1] + e * (cells[c, 1, 2] + e * cells[c, 1, 3])),
         cells[c, 2, 0] + e * (cells[c, 2, 1] + e * (cells[c, 2, 2] + e * cells[c, 2, 3])),
         cells[c, 3, 0] + e * (cells[c, 3, 1] + e * (cells[c, 3, 2] + e * cells[c, 3, 3])))
    return first, width, w, i, e * cells[c, 4, 0]


# The general path's own copy of `_window`, called rather than inlined.
_window_call = _unrolled(_window.py_func)


@_unrolled
def _contract(values, a, b, o0, c0, w0, s0, o1, c1, w1, s1, o2, c2, w2, s2, o3, c3, w3, s3,
              o4, c4, w4, s4):
    """Tensor-product sums of columns a and b of values over five windows (first node o,
    count c, weights w, stride s), contracted one dimension at a time in scalars (no
    temporaries; 4^d + 4^(d-1) + ... products instead of d 4^d). The last window is
    always a real dimension and is summed as a fixed four-term tree, its unused slots
    (zero weight) reading the window's last node: without fastmath a loop would chain
    every addition on the one before."""
    # values holds q0, q1, q2 one after the other.
    rows = values.shape[0] // NQUANT
    r1 = o4 * s4
    r2 = (o4 + min(1, c4 - 1)) * s4
    r3 = (o4 + min(2, c4 - 1)) * s4
    r4 = (o4 + min(3, c4 - 1)) * s4
    a *= rows
    b *= rows
    u0, u1, u2, u3 = w4[0], w4[1], w4[2], w4[3]
    ra = 0.0
    rb = 0.0
    for j0 in range(c0):
        p0 = (o0 + j0) * s0
        a1 = 0.0
        b1 = 0.0
        for j1 in range(c1):
            p1 = p0 + (o1 + j1) * s1
            a2 = 0.0
            b2 = 0.0
            for j2 in range(c2):
                p2 = p1 + (o2 + j2) * s2
                a3 = 0.0
                b3 = 0.0
                for j3 in range(c3):
                    p3 = p2 + (o3 + j3) * s3
                    pa = a + p3
                    pb = b + p3
                    a4 = ((u0 * values[pa + r1] + u1 * values[pa + r2])
                          + (u2 * values[pa + r3] + u3 * values[pa + r4]))
                    b4 = ((u0 * values[pb + r1] + u1 * values[pb + r2])
                          + (u2 * values[pb + r3] + u3 * values[pb + r4]))
                    a3 += w3[j3] * a4
                    b3 += w3[j3] * b4
                a2 += w2[j2] * a3
                b2 += w2[j2] * b3
            a1 += w1[j1] * a2
            b1 += w1[j1] * b2
        ra += w0[j0] * a1
        rb += w0[j0] * b1
    return ra, rb


@_inline
def _linear(n, i, t, span):
    """Cell slot, count and weights of the multilinear interpolant of q1 (on a spline
    axis the slope slot between the corners has weight zero)."""
    if n == 1:
        return 0, 1, _ONE
    if span == 2:
        return 2 * i, 3, (1.0 - t, 0.0, t, 0.0)
    return i, 2, (1.0 - t, t, 0.0, 0.0)


@_inline
def _slot(k, xe, nodes, coords, cells, axes, constants):
    """Window of the dimension in slot k of five, the table's dimensions filling the last
    slots (so slot 4 is always real); an empty slot is one node of weight one."""
    d = k - (NPARAM - axes.shape[0])
    if d < 0:
        return 0, 1, _ONE, 0, 0.0, 0, 1, 1
    o, c, w, i, t = _window_call(d, xe[axes[d, PARAM]], nodes, coords, cells, axes,
                                 constants)
    return o, c, w, i, t, axes[d, STRIDE], axes[d, SIZE], axes[d, SPAN]


@_unrolled
def _interpolate(xe, nodes, coords, cells, axes, constants, values):
    """(q0, q1, q2) at the parameters xe (inside the table)."""
    o0, c0, w0, i0, t0, s0, n0, h0 = _slot(0, xe, nodes, coords, cells, axes, constants)
    o1, c1, w1, i1, t1, s1, n1, h1 = _slot(1, xe, nodes, coords, cells, axes, constants)
    o2, c2, w2, i2, t2, s2, n2, h2 = _slot(2, xe, nodes, coords, cells, axes, constants)
    o3, c3, w3, i3, t3, s3, n3, h3 = _slot(3, xe, nodes, coords, cells, axes, constants)
    o4, c4, w4, i4, t4, s4, n4, h4 = _slot(4, xe, nodes, coords, cells, axes, constants)
    q0, q2 = _contract(values, 0, 2, o0, c0, w0, s0, o1, c1, w1, s1, o2, c2, w2, s2,
                       o3, c3, w3, s3, o4, c4, w4, s4)
    l0, k0, v0 = _linear(n0, i0, t0, h0)
    l1, k1, v1 = _linear(n1, i1, t1, h1)
    l2, k2, v2 = _linear(n2, i2, t2, h2)
    l3, k3, v3 = _linear(n3, i3, t3, h3)
    l4, k4, v4 = _linear(n4, i4, t4, h4)
    q1, _ = _contract(values, 1, 1, l0, k0, v0, s0, l1, k1, v1, s1, l2, k2, v2, s2,
                      l3, k3, v3, s3, l4, k4, v4, s4)
    return q0, q1, q2


# The 4-axis fast path. A table's usual shape (length, gap, angle, surface value) gets
# the same rule with every loop written out: each window padded to four slots (the
# unused ones repeat the window's last node with weight zero) or, when no axis is cubic,
# to two; the values read as one flat array with uint64 offsets (an address is one add,
# with no negative-index wraparound); each sum a chain of fused multiply-adds. The sums
# run in another order than `_contract`'s, so the paths agree to rounding: q0 to about
# 1e-15 absolute, F_total = a sinh(q0) to about 2e-14 relative.
@_inline
def _slots(d, x, nodes, coords, cells, axes, constants):
    """Dimension d at x: offsets (into the flattened values) and weights of its four
    window slots, then of the two corners of its cell (for the multilinear sums), then
    the window's offsets into `rows` and the cell's (used for the last dimension)."""
    s = np.uint64(axes[d, STRIDE])
    r = np.uint64(axes[d, ROWS])
    if axes[d, SIZE] == 1:
        z = np.uint64(0)
        return (z, z, z, z), (1.0, 0.0, 0.0, 0.0), (z, z), (1.0, 0.0), (z, z, z, z), z
    o, c, w, i, t = _window(d, x, nodes, coords, cells, axes, constants)
    last = o + c - 1
    h = axes[d, SPAN]
    k0, k1, k2, k3 = (np.uint64(o), np.uint64(min(o + 1, last)), np.uint64(min(o + 2, last)),
                      np.uint64(min(o + 3, last)))
    return ((k0 * s, k1 * s, k2 * s, k3 * s), w,
            (np.uint64(h * i) * s, np.uint64(h * (i + 1)) * s), (1.0 - t, t),
            (k0 * r, k1 * r, k2 * r, k3 * r), np.uint64(i) * r)


@_inline
def _sum4(w, x0, x1, x2, x3):
    return _fma(w[3], x3, _fma(w[2], x2, _fma(w[1], x1, w[0] * x0)))


@_inline
def _sum2(w, x0, x1):
    return _fma(w[1], x1, w[0] * x0)


@_unrolled
def _row(values, p, a, u, q2):
    """q0 and q2 over one window of the last axis (q2 ``q2`` slots after q0)."""
    p0, p1, p2, p3 = p + a[0], p + a[1], p + a[2], p + a[3]
    return (_sum4(u, values[p0], values[p1], values[p2], values[p3]),
            _sum4(u, values[p0 + q2], values[p1 + q2], values[p2 + q2], values[p3 + q2]))


@_unrolled
def _plane(values, p, b, v, a, u, q2):
    x0, y0 = _row(values, p + b[0], a, u, q2)
    x1, y1 = _row(values, p + b[1], a, u, q2)
    x2, y2 = _row(values, p + b[2], a, u, q2)
    x3, y3 = _row(values, p + b[3], a, u, q2)
    return _sum4(v, x0, x1, x2, x3), _sum4(v, y0, y1, y2, y3)


@_unrolled
def _cube(values, p, c, w, b, v, a, u, q2):
    x0, y0 = _plane(values, p + c[0], b, v, a, u, q2)
    x1, y1 = _plane(values, p + c[1], b, v, a, u, q2)
    x2, y2 = _plane(values, p + c[2], b, v, a, u, q2)
    x3, y3 = _plane(values, p + c[3], b, v, a, u, q2)
    return _sum4(w, x0, x1, x2, x3), _sum4(w, y0, y1, y2, y3)


@_unrolled
def _hermite4(values, o0, w0, o1, w1, o2, w2, o3, w3, q2):
    """q0 and q2 over the 4^4 stencil."""
    x0, y0 = _cube(values, o0[0], o1, w1, o2, w2, o3, w3, q2)
    x1, y1 = _cube(values, o0[1], o1, w1, o2, w2, o3, w3, q2)
    x2, y2 = _cube(values, o0[2], o1, w1, o2, w2, o3, w3, q2)
    x3, y3 = _cube(values, o0[3], o1, w1, o2, w2, o3, w3, q2)
    return _sum4(w0, x0, x1, x2, x3), _sum4(w0, y0, y1, y2, y3)


@_unrolled
def _edge1(values, p, e, l):
    """One quantity along the last axis' cell (two corners)."""
    return _sum2(l, values[p + e[0]], values[p + e[1]])


@_unrolled
def _square1(values, p, f, m, e, l):
    return _sum2(m, _edge1(values, p + f[0], e, l), _edge1(values, p + f[1], e, l))


@_unrolled
def _box1(values, p, g, k, f, m, e, l):
    return _sum2(k, _square1(values, p + g[0], f, m, e, l),
                 _square1(values, p + g[1], f, m, e, l))


@_unrolled
def _multilinear1(values, e0, l0, e1, l1, e2, l2, e3, l3, q):
    """The quantity ``q`` slots on from q0 multilinear over the cell's corners."""
    return _sum2(l0, _box1(values, e0[0] + q, e1, l1, e2, l2, e3, l3),
                 _box1(values, e0[1] + q, e1, l1, e2, l2, e3, l3))


@_unrolled
def _multilinear4(values, e0, l0, e1, l1, e2, l2, e3, l3, q1, q2):
    """q0, q1, q2 multilinear over the 2^4 corners of the cell (q1 and q2 ``q1`` and
    ``q2`` slots on from q0)."""
    zero = np.uint64(0)
    return (_multilinear1(values, e0, l0, e1, l1, e2, l2, e3, l3, zero),
            _multilinear1(values, e0, l0, e1, l1, e2, l2, e3, l3, q1),
            _multilinear1(values, e0, l0, e1, l1, e2, l2, e3, l3, q2))


@_intrinsic
def _hermite4_vector(typingctx, values, o0, w0, o1, w1, o2, w2, p3, w3, q2):
    """q0 and q2 over the 4^4 stencil when the last axis' window is four consecutive
    slots: each of the 64 rows of the first three axes is four consecutive values of q0
    and, ``q2`` slots on, four of q2, read as two 4-wide vectors and accumulated with
    vector fused multiply-adds (four sets of accumulators, one per node of the third
    axis, to shorten the chains); the last axis' weights then sum the lanes. numba does
    not vectorise the written-out scalar sums (`_hermite4`) itself."""
    sig = _types.UniTuple(_types.float64, 2)(values, o0, w0, o1, w1, o2, w2, p3, w3, q2)

    def codegen(context, builder, signature, args):
        data = context.make_array(signature.args[0])(context, builder, args[0]).data
        O0, W0, O1, W1, O2, W2 = [_cgutils.unpack_tuple(builder, a, 4) for a in args[1:7]]
        W3 = _cgutils.unpack_tuple(builder, args[8], 4)
        double = _ir.DoubleType()
        vector = _ir.VectorType(double, 4)
        vfma = _cgutils.get_or_insert_function(
            builder.module, _ir.FunctionType(vector, [vector] * 3), "llvm.fma.v4f64")
        sfma = _cgutils.get_or_insert_function(
            builder.module, _ir.FunctionType(double, [double] * 3), "llvm.fma.f64")
        i32 = _ir.IntType(32)
        undef = _ir.Constant(vector, _ir.Undefined)
        zeros = _ir.Constant(_ir.VectorType(i32, 4), [0, 0, 0, 0])

        def splat(x):
            return builder.shuffle_vector(builder.insert_element(undef, x, i32(0)), undef,
                                          zeros)

        sets = []
        for j2 in range(4):
            acc = [None, None]
            for j0 in range(4):
                for j1 in range(4):
                    c = splat(builder.fmul(builder.fmul(W0[j0], W1[j1]), W2[j2]))
                    base = builder.gep(data, [builder.add(
                        builder.add(builder.add(O0[j0], O1[j1]), O2[j2]), args[7])])
                    for k, at in enumerate((base, builder.gep(base, [args[9]]))):
                        x = builder.load(builder.bitcast(at, vector.as_pointer()), align=8)
                        acc[k] = (builder.fmul(c, x) if acc[k] is None
                                  else builder.call(vfma, [c, x, acc[k]]))
            sets.append(acc)
        total = [builder.fadd(builder.fadd(sets[0][k], sets[1][k]),
                              builder.fadd(sets[2][k], sets[3][k])) for k in range(2)]

        def pick(k):   # sum over the last axis' slots of weight times lane
            r = builder.fmul(W3[0], builder.extract_element(total[k], i32(0)))
            for m in range(1, 4):
                r = builder.call(sfma, [W3[m], builder.extract_element(total[k], i32(m)), r])
            return r
        return context.make_tuple(builder, signature.return_type, [pick(0), pick(1)])
    return sig, codegen


@_inline
def _interpolate4(xe, nodes, coords, cells, axes, constants, values, rows):
    """(q0, q1, q2) at xe (inside the table) for a table of four dimensions."""
    o0, w0, e0, l0, r0, c0 = _slots(0, xe[axes[0, PARAM]], nodes, coords, cells,
                                    axes, constants)
    o1, w1, e1, l1, r1, c1 = _slots(1, xe[axes[1, PARAM]], nodes, coords, cells,
                                    axes, constants)
    o2, w2, e2, l2, r2, c2 = _slots(2, xe[axes[2, PARAM]], nodes, coords, cells,
                                    axes, constants)
    o3, w3, e3, l3, r3, c3 = _slots(3, xe[axes[3, PARAM]], nodes, coords, cells,
                                    axes, constants)
    # values holds q0, q1, q2 one after the other (a reshape here would cost a fifth of
    # a lookup).
    u1 = np.uint64(values.shape[0] // NQUANT)
    u2 = np.uint64(2) * u1
    if max(axes[0, WINDOW], axes[1, WINDOW], axes[2, WINDOW], axes[3, WINDOW]) <= 2:
        return _multilinear4(values, e0, l0, e1, l1, e2, l2, e3, l3, u1, u2)
    # A cubic table interpolates only the Maxwell share q1 multilinearly.
    q1 = _multilinear1(values, e0, l0, e1, l1, e2, l2, e3, l3, u1)
    if axes[3, ROWS] != 0:
        # The last window is four slots (`rows` holds it on one cache line).
        q0, q2 = _hermite4_vector(rows, r0, w0, r1, w1, r2, w2, c3, w3,
                                  np.uint64(ROW_WIDTH // 2))
    else:
        q0, q2 = _hermite4(values, o0, w0, o1, w1, o2, w2, o3, w3, u2)
    return q0, q1, q2


@_inline
def _interpolate3(xe, nodes, coords, cells, axes, constants, values):
    """(q0, q1, q2) at xe (inside the table) for a table of three dimensions (a table at
    one surface value and thickness): the 4-axis path's sums one level shorter."""
    o0, w0, e0, l0, r0, c0 = _slots(0, xe[axes[0, PARAM]], nodes, coords, cells,
                                    axes, constants)
    o1, w1, e1, l1, r1, c1 = _slots(1, xe[axes[1, PARAM]], nodes, coords, cells,
                                    axes, constants)
    o2, w2, e2, l2, r2, c2 = _slots(2, xe[axes[2, PARAM]], nodes, coords, cells,
                                    axes, constants)
    u1 = np.uint64(values.shape[0] // NQUANT)
    u2 = np.uint64(2) * u1
    zero = np.uint64(0)
    q1 = _box1(values, u1, e0, l0, e1, l1, e2, l2)
    if max(axes[0, WINDOW], axes[1, WINDOW], axes[2, WINDOW]) <= 2:
        return (_box1(values, zero, e0, l0, e1, l1, e2, l2), q1,
                _box1(values, u2, e0, l0, e1, l1, e2, l2))
    q0, q2 = _cube(values, zero, o0, w0, o1, w1, o2, w2, u2)
    return q0, q1, q2


def range_slack(lo: float, hi: float) -> float:
    """How far outside [lo, hi] a value still counts as in it (and is taken as the end):
    RANGE_TOLERANCE of the range's scale (rounding in a unit conversion), and for a fixed
    parameter (lo == hi) FIXED_TOLERANCE of its value (single precision)."""
    slack = RANGE_TOLERANCE * max(abs(lo), abs(hi), 1.0)
    return max(slack, FIXED_TOLERANCE * abs(lo)) if lo == hi else slack


# The kernels' copy of the same function (the Python checks call `range_slack` itself).
_slack = _inline(range_slack)


@_inline
def _policy(x, lo, hi, policy, param):
    """Apply an out-of-range policy: (value to interpolate at, status, excess above hi).
    Values within `range_slack` of the range are in it."""
    slack = _slack(lo, hi)
    if lo - slack <= x <= hi + slack:
        return min(max(x, lo), hi), OK, 0.0
    if policy == CLIP:
        return min(max(x, lo), hi), CLIPPED, 0.0
    if policy == EXTRAPOLATE:
        if x > hi and (param == GAP or param == LENGTH):
            return hi, EXTRAPOLATED, x - hi
        return x, NO_EXTRAPOLATION, 0.0
    if policy == NAN:
        return x, NAN_POLICY, 0.0
    return x, OUT_OF_RANGE, 0.0


@_unrolled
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


@_unrolled
def _decay(q0, x0, x1, x2, x3, x4, dd, nodes, coords, cells, axes, constants, values):
    """Factor (Dmax / D)^c exp(-rate (D - Dmax)) of the force beyond the largest gap
    Dmax = x1, with c = (k - rate) D_mid from the decay rate k of the table's last gap
    cell at the query's other parameters, clipped to [0, 1/2]."""
    rate = constants[DECAY_RATE]
    c = 0.0
    for d in range(axes.shape[0]):
        n = axes[d, SIZE]
        if axes[d, PARAM] == GAP and n >= 2:
            before = nodes[axes[d, START] + n - 2]
            p0, _, _ = _interpolate((x0, before, x2, x3, x4), nodes, coords, cells, axes,
                                    constants, values)
            scale = constants[FORCE_SCALE]
            F_before = scale * math.sinh(p0)
            F_last = scale * math.sinh(q0)
            if F_before > 0.0 and F_last > 0.0:
                k = math.log(F_before / F_last) / (x1 - before)
                c = min(max((k - rate) * 0.5 * (x1 + before), 0.0), MAX_ALGEBRAIC)
    return math.exp(-rate * dd) * (x1 / (x1 + dd)) ** c


@_unrolled
def _surface_window(x3, nodes, coords, cells, axes, constants):
    """First node, count and weights of the surface value's window (one node of weight
    one when the table has no surface axis): the rows of the pressure grid to combine."""
    for d in range(axes.shape[0]):
        if axes[d, PARAM] == SURFACE and axes[d, SIZE] > 1:
            o, c, w, _, _ = _window(d, x3, nodes, coords, cells, axes, constants)
            return o, c, w
    return 0, 1, _ONE


@_unrolled
def _ln_pressure(g, so, sc, sw, pressure, constants, base):
    """ln of the exact 1D pressure at gap g, from the table's pressure grid: rows are the
    surface nodes, columns equal steps in ln gap (the cubic through the four nearest
    columns, the surface window's weights across rows); beyond the grid's last real
    column it decays like exp(-gap), the 1D law of weak overlap."""
    columns = pressure.shape[1]
    top = columns - 2
    u = (math.log(g) - constants[base]) * constants[base + 1]
    extra = 0.0
    if u >= top:
        extra = constants[base + 2] - g
        u = float(top)
    k = min(max(int(u), 1), top - 1)
    t = u - k
    # Lagrange weights of columns k - 1 .. k + 2 at k + t.
    a = -t * (t - 1.0) * (t - 2.0) / 6.0
    b = (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0
    c = -(t + 1.0) * t * (t - 2.0) / 2.0
    d = (t + 1.0) * t * (t - 1.0) / 6.0
    total = 0.0
    for j in range(sc):
        r = so + j
        total += sw[j] * (a * pressure[r, k - 1] + b * pressure[r, k]
                          + c * pressure[r, k + 1] + d * pressure[r, k + 2])
    return total + extra


@_unrolled
def _strip_pressure(a, dr, D, beta, so, sc, sw, pressure, constants, base):
    """(G, G1): the integrals of P(D + beta r) and r P(D + beta r) over a <= r <= a + dr,
    P the 1D pressure. Gauss-Legendre in z = exp(-beta (r - a)), in which the integrand
    P / z tends to a constant as the local gap grows; exact (P(D) dr) for beta = 0."""
    h, _ = _strip(beta, dr)         # (1 - exp(-beta dr)) / beta, dr at beta = 0
    G = 0.0
    G1 = 0.0
    for i in range(16):
        y = beta * h * (1.0 - _GL_X[i]) * 0.5          # 1 - z
        # r - a = -ln(z) / beta, without 0/0 as beta -> 0
        ratio = 1.0 if y < 1e-12 else -math.log1p(-y) / y
        r = h * (1.0 - _GL_X[i]) * 0.5 * ratio
        f = (0.5 * h * _GL_W[i] / (1.0 - y)
             * math.exp(_ln_pressure(D + beta * (a + r), so, sc, sw, pressure, constants,
                                     base)))
        G += f
        G1 += f * (a + r)
    return G, G1


@_inline
def _sinh(x):
    """sinh(x) from one exp where that is as accurate (a few ulp for |x| >= 1) and half
    the cost; libm's sinh near 0 (where e - 1/e cancels) and near overflow."""
    y = abs(x)
    if 1.0 <= y <= 700.0:
        e = math.exp(y)
        r = 0.5 * (e - 1.0 / e)
        return r if x > 0.0 else -r
    return math.sinh(x)


@_inline
def _fill(out, value):
    for k in range(NOUT):
        out[k] = value


@_no_refcount
def lookup(query, out, policy, nodes, coords, cells, axes, constants, values, pressure,
           rows):
    """Interpolate one entry; write (F_total, F_osmotic, F_maxwell, x_center, moment).

    Parameters
    ----------
    query : float64[5]
        length, gap, angle (degrees), surface value (the sign is ignored) and thickness,
        dimensionless. A fixed parameter must equal the table's value (else it is out of
        range); a NaN thickness is ignored when the table does not constrain it.
    out : float64[5]
        Receives the outputs, NaN when the status is OUT_OF_RANGE or worse.
    policy : int64[5]
        Out-of-range policy per parameter: RAISE (report), CLIP, NAN, EXTRAPOLATE (beyond
        the largest gap: exponential decay; beyond the longest plate: the long-plate limit).
    nodes, coords, cells, axes, constants, values, pressure, rows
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
    if not (0.0 < L <= MAX_LENGTH and D > 0.0 and 0.0 <= theta <= 180.0
            and math.isfinite(D) and math.isfinite(v) and not t < 0.0
            and not math.isinf(t)):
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
    given = (L, D, theta, v, t)
    for p in range(NPARAM):
        x = given[p]
        if math.isnan(x):
            if math.isinf(constants[LOW + p]):
                continue  # a thickness the table does not constrain
            _fill(out, np.nan)
            return BAD_INPUT
        xe, code, excess = _policy(x, constants[LOW + p], constants[HIGH + p], policy[p], p)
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
    if axes.shape[0] == 4:
        q0, q1, q2 = _interpolate4((x0, x1, x2, x3, x4), nodes, coords, cells, axes,
                                   constants, values, rows)
    elif axes.shape[0] == 3:
        q0, q1, q2 = _interpolate3((x0, x1, x2, x3, x4), nodes, coords, cells, axes,
                                   constants, values)
    else:
        q0, q1, q2 = _interpolate((x0, x1, x2, x3, x4), nodes, coords, cells, axes,
                                  constants, values)
    scale = constants[FORCE_SCALE]
    F = scale * _sinh(q0)
    Fm = q1 * F
    xc = q2 * x0
    if dl > 0.0:
        # Beyond the longest plate (see docs/lookup.md): the added length is a strip
        # whose local gap opens as D + 2 s sin(theta/2), under the exact 1D pressure of
        # that local gap. The end corrections (F minus the strip integral from the near
        # end) and the Maxwell part are split between the two ends in proportion to the
        # pressure at each end's local gap, and the far end's part follows the far end.
        half = math.radians(x2) / 2.0
        ca = math.cos(half)
        beta = 2.0 * math.sin(half)
        so, sc, sw = _surface_window(x3, nodes, coords, cells, axes, constants)
        base = SCALES + 2 * axes.shape[0]
        G0, _ = _strip_pressure(0.0, x0, x1, beta, so, sc, sw, pressure, constants, base)
        dG, dG1 = _strip_pressure(x0, dl, x1, beta, so, sc, sw, pressure, constants, base)
        near = _ln_pressure(x1, so, sc, sw, pressure, constants, base)
        rho0 = math.exp(_ln_pressure(x1 + beta * x0, so, sc, sw, pressure, constants, base)
                        - near)
        rho1 = math.exp(_ln_pressure(x1 + beta * (x0 + dl), so, sc, sw, pressure, constants,
                                     base) - near)
        ends = F - ca * G0
        far0 = ends * rho0 / (1.0 + rho0)
        far1 = ends * rho1 / (1.0 + rho0)
        first_moment = xc * F + ca * ca * dG1 + ca * (far1 * (x0 + dl) - far0 * x0)
        F = F + ca * dG + (far1 - far0)
        Fm = Fm * (1.0 + rho1) / (1.0 + rho0)
        xc = first_moment / F
    if dd > 0.0:
        # Beyond the largest gap the double layers overlap weakly and the force decays
        # like D^-c exp(-rate D): screening, with the algebraic factor of finite plates
        # (c = 0 for long plates, up to 1/2 for plates short against the gap, whose far
        # fields decay like K0). c comes from the table's last gap cell; the shape
        # (Maxwell share, line of action) is held.
        decay = _decay(q0, x0, x1, x2, x3, x4, dd, nodes, coords, cells, axes, constants,
                       values)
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
    # Thin plates skip the sine: 0 * sin(half) is +0, and subtracting it changes no bit.
    centroid = 0.5 * (Lg * math.cos(half) - (tg * math.sin(half) if tg != 0.0 else 0.0))
    out[F_TOTAL] = F
    out[F_OSMOTIC] = F - Fm
    out[F_MAXWELL] = Fm
    out[X_CENTER] = xc
    out[MOMENT] = (xc - centroid) * F
    return status


@_inline
def _lookup_range(lo, hi, length, gap, angle, surface, thickness, out, status, query, row,
                  policy, nodes, coords, cells, axes, constants, values, pressure, rows):
    """`lookup` of queries lo .. hi - 1 into out and status, with scratch query, row."""
    for i in range(lo, hi):
        query[0] = length[i if length.size > 1 else 0]
        query[1] = gap[i if gap.size > 1 else 0]
        query[2] = angle[i if angle.size > 1 else 0]
        query[3] = surface[i if surface.size > 1 else 0]
        query[4] = thickness[i if thickness.size > 1 else 0]
        code = lookup(query, row, policy, nodes, coords, cells, axes, constants, values,
                      pressure, rows)
        for k in range(NOUT):
            out[i, k] = row[k]
        status[i] = code


@_inline
def _worst(status):
    worst = OK
    for i in range(status.size):
        worst = max(worst, status[i])
    return worst


@_no_refcount
def lookup_many(length, gap, angle, surface, thickness, out, status, query, row, policy,
                nodes, coords, cells, axes, constants, values, pressure, rows):
    """`lookup` over arrays of queries; each input has length n or 1 (broadcast).

    ``out`` is (n, 5), ``status`` (n,) int8; ``query`` and ``row`` are scratch float64
    arrays of 5 (this function allocates nothing). Returns the worst status.
    """
    n = out.shape[0]
    _lookup_range(0, n, length, gap, angle, surface, thickness, out, status, query, row,
                  policy, nodes, coords, cells, axes, constants, values, pressure, rows)
    return _worst(status)


@_no_refcount_parallel
def lookup_many_threaded(length, gap, angle, surface, thickness, out, status, query, row,
                         policy, nodes, coords, cells, axes, constants, values, pressure,
                         rows):
    """`lookup_many` on numba's threads: ``query`` and ``row`` are scratch arrays of
    (blocks, 5), and block b takes the b-th of that many contiguous runs of queries.
    Each query's outputs are those of `lookup` alone, bit for bit, whatever the blocks.
    numba's workqueue layer must not be entered from two threads at once (callers hold a
    lock, `pbgrid.interpolate`)."""
    n = out.shape[0]
    blocks = query.shape[0]
    for b in prange(blocks):
        _lookup_range(b * n // blocks, (b + 1) * n // blocks, length, gap, angle, surface,
                      thickness, out, status, query[b], row[b], policy, nodes, coords, cells,
                      axes, constants, values, pressure, rows)
    return _worst(status)

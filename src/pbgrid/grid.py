"""Grid hierarchy with the plate embedded on every level.

Each `Level` stores the discrete operator as five-point stencil coefficients, so the
kernels see only arrays. At an active node P the discrete equation is

    A(u)_P = cC u_P - (cE u_E + cW u_W + cN u_N + cS u_S) - b + sinh(u_P) = f_P

which is -laplacian(u) + sinh(u) = f. Where an edge from P to a neighbour crosses the
plate at distance t*h, the Shortley-Weller arm length t*h is used and the plate value
moves into b (Dirichlet); the neighbour coefficient is then 0, so no stencil couples
across a thin plate (a slit). A neighbour that is itself fixed (outer boundary, on the
plate, inside a thick plate) is folded into b the same way. On the mid-plane row j = 0
the mirror node equals the north node (du/dy = 0), so cN doubles and cS = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import PlatePair

__all__ = ["Level", "Coordinates", "make_coordinates", "build_levels"]

# Distance below which a node counts as lying on the plate (Debye lengths). Absolute,
# so the same node is classified the same way on every level.
ON_PLATE = 1e-7
# Default distance from the plate to the outer boundary (Debye lengths). The error
# from the u = 0 far condition decays like exp(-2 margin) near the plates.
DEFAULT_MARGIN = 7.0
# Half-width, in cells, of the window of extra relaxation around each plate corner.
END_WINDOW = 8


@dataclass
class Level:
    """One grid of the hierarchy with its rediscretised operator."""

    h: float                    # nominal spacing: doubles exactly from level to level
    x: np.ndarray
    y: np.ndarray
    cE: np.ndarray
    cW: np.ndarray
    cN: np.ndarray
    cS: np.ndarray
    cC: np.ndarray
    b: np.ndarray
    active: np.ndarray          # uint8, 1 where u is an unknown
    fixed: np.ndarray           # the value held at inactive nodes
    on_plate: np.ndarray        # bool, inactive nodes on or inside the plate
    tE: np.ndarray = field(repr=False, default=None)   # cut fractions (1 = uncut)
    tW: np.ndarray = field(repr=False, default=None)
    tN: np.ndarray = field(repr=False, default=None)
    tS: np.ndarray = field(repr=False, default=None)
    end_windows: np.ndarray = field(repr=False, default=None)  # (m, 4): i0, i1, j0, j1
    # Transfer weights and dual-cell widths (see pbgrid._kernels.transfer).
    wx: np.ndarray = field(repr=False, default=None)
    wy: np.ndarray = field(repr=False, default=None)
    vx: np.ndarray = field(repr=False, default=None)
    vy: np.ndarray = field(repr=False, default=None)

    @property
    def shape(self) -> tuple[int, int]:
        return self.cC.shape


    @property
    def unknowns(self) -> int:
        return int(self.active.sum())

    @property
    def anisotropy(self) -> float:
        """Largest aspect ratio of a cell (tensor grid: over all pairs of widths)."""
        dx, dy = np.diff(self.x), np.diff(self.y)
        return float(max(dx.max() / dy.min(), dy.max() / dx.min()))


@dataclass(frozen=True)
class Coordinates:
    """Finest-level grid lines of a tensor-product grid and its number of coarsenings.

    The plate ends' coordinates are grid lines; cells are graded from the plate ends and
    the gap outwards (see `make_coordinates`). Level m takes every 2**m-th line, so ``h``
    (the nominal spacing) doubles exactly from level to level; `refined` bisects every
    cell, so a refinement ladder is self-similar and keeps the ends on nodes.
    """

    x: np.ndarray
    y: np.ndarray
    h: float
    coarsenings: int

    def refined(self) -> "Coordinates":
        """The same grid with every cell halved (one more level below it)."""
        def halve(c):
            out = np.empty(2 * c.size - 1)
            out[::2] = c
            out[1::2] = 0.5 * (c[1:] + c[:-1])
            return out
        return Coordinates(halve(self.x), halve(self.y), self.h / 2.0, self.coarsenings + 1)

    @property
    def nodes(self) -> int:
        return self.x.size * self.y.size


def coarsest_spacing_limit(pair: PlatePair) -> float:
    """Largest coarsest-level spacing that still sees the plate as a plate.

    A plate shorter than two cells could fall between grid lines and vanish from a coarse
    level, which stalls multigrid.
    """
    return min(1.0, pair.length / 2.0)


def _breaks(values, minimum):
    """Sorted distinct values, dropping any closer than ``minimum`` to the previous one."""
    out = []
    for v in sorted(values):
        if not out or v - out[-1] >= minimum:
            out.append(float(v))
    return out


# Cells grow away from the plate ends and the gap, and again beyond the plate's extent,
# by this much of the nominal spacing per Debye length: cell size = h g(position) with g
# independent of h, so grids for h and h/2 are refinements of one mapping and
# neighbouring cells differ by a factor 1 + GRADING h at most.
GRADING = 1.0
# Cells in the margins, from FAR_START Debye lengths beyond the plate's extent (where
# its double layer has decayed to exp(-2)), may grow to FAR_FACTOR times the nominal
# spacing: the potential there is small and smooth.
FAR_START = 2.0
FAR_FACTOR = 4.0


def _distance(t, intervals):
    d = np.full(np.shape(t), np.inf)
    for lo, hi in intervals:
        d = np.minimum(d, np.maximum(0.0, np.maximum(lo - t, t - hi)))
    return d


def _spacing(t, h, fine, foci, extent, far_factor=FAR_FACTOR):
    """Target cell size at coordinate(s) t: ``fine`` on the focus intervals (plate ends,
    gap), growing with distance up to h within ``extent`` (the plate's range) and on up
    to FAR_FACTOR h outside it."""
    t = np.asarray(t, dtype=float)
    g = np.minimum(1.0, fine / h + GRADING * _distance(t, foci))
    lo, hi = extent
    far = _distance(t, [(lo - FAR_START, hi + FAR_START)])
    return h * np.minimum(far_factor, g + GRADING * far)


def _lines(breaks, h, fine, foci, extent, far_factor):
    """Grid lines from breaks[0] to breaks[-1] through every break, cells of the target
    size (equal steps in the stretched coordinate xi = integral dt / spacing)."""
    lines = [np.array([breaks[0]])]
    for a, b in zip(breaks[:-1], breaks[1:]):
        t = np.linspace(a, b, 64 * max(1, int(math.ceil((b - a) / fine))) + 1)
        inv = 1.0 / _spacing(t, h, fine, foci, extent, far_factor)
        xi = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(t))])
        n = 2 * max(1, round(xi[-1] / 2))     # even, so the box can be padded symmetrically
        nodes = np.interp(np.linspace(0.0, xi[-1], n + 1), xi, t)
        nodes[-1] = b
        lines.append(nodes[1:])
    return np.concatenate(lines)


def _margin_lines(start, direction, length, h, fine, foci, extent, far_factor):
    """Lines from ``start`` (excluded) outwards over ``length``, cells growing."""
    out = []
    t = start
    while abs(t - start) < length:
        t = t + direction * float(_spacing(t, h, fine, foci, extent, far_factor))
        out.append(t)
    return np.array(out)


def make_coordinates(pair: PlatePair, spacing: float, margin: float = DEFAULT_MARGIN,
                     fine: float | None = None, far_factor: float = FAR_FACTOR) -> Coordinates:
    """Grid lines through the plate's ends, about ``spacing`` apart, ``margin`` around it.

    The near end (0, gap/2) becomes a node and so does the far end (where it is more
    than a cell away from the near end's lines). With an end between grid lines the
    local grid pattern around that singular point changes irregularly from one
    refinement to the next, and so does the O(h) error it spreads (the force then
    converges erratically and cannot be extrapolated); with the ends on nodes the
    pattern is self-similar and the error is a clean a h + b h^2 (see
    `pbgrid.force.extrapolate`); refine with `Coordinates.refined` to keep it so.

    ``fine`` is the cell size across the gap and at the plate ends, by default
    spacing * min(1, 2 gap) (so that refining ``spacing`` refines everything alike);
    from there cells grow (`GRADING`) up to ``spacing``, and beyond the plate's extent up
    to ``far_factor`` (default `FAR_FACTOR`) times it; ``fine`` = ``spacing`` and
    ``far_factor`` = 1 give a uniform grid. A small gap thus costs rows and columns near
    it, not a fine grid everywhere.
    """
    h = float(spacing)
    fine = h * min(1.0, 2.0 * pair.gap) if fine is None else min(h, float(fine))
    hmax = coarsest_spacing_limit(pair)
    # Aligned pieces may have cells a little larger than h, hence 1.25.
    k = max(0, int(math.floor(math.log2(1.25 * hmax / h))))
    corners = pair.corners
    half = 0.5 * fine
    bx = _breaks(corners[:, 0], half)
    # The mid-plane and the near end's height always; higher corners if not too close.
    by = [0.0] + _breaks(corners[:, 1], half)
    foci_x = [(v, v) for v in corners[:, 0]]
    foci_y = [(0.0, pair.gap / 2.0)] + [(v, v) for v in corners[:, 1]]
    extent_x, extent_y = (bx[0], bx[-1]), (0.0, by[-1])
    inner_x = _lines(bx, h, fine, foci_x, extent_x, far_factor)
    inner_y = _lines(by, h, fine, foci_y, extent_y, far_factor)
    block = 2 ** k

    def pad(lines, at_least, both_ends):
        """Repeat the end cells until the cell count is a multiple of ``at_least``
        (equally at both ends if asked, so a symmetric plate keeps a symmetric box)."""
        n = lines.size - 1
        if both_ends:
            extra = ((-n) % at_least) // 2 if n % 2 == 0 else 0
            lo, hi = lines[1] - lines[0], lines[-1] - lines[-2]
            lines = np.concatenate([lines[0] - lo * np.arange(extra, 0, -1), lines,
                                    lines[-1] + hi * np.arange(1, extra + 1)])
        extra = (-(lines.size - 1)) % at_least
        step = lines[-1] - lines[-2]
        return np.concatenate([lines, lines[-1] + step * np.arange(1, extra + 1)])

    left = _margin_lines(inner_x[0], -1.0, margin, h, fine, foci_x, extent_x, far_factor)[::-1]
    right = _margin_lines(inner_x[-1], 1.0, margin, h, fine, foci_x, extent_x, far_factor)
    x = pad(np.concatenate([left, inner_x, right]), block, both_ends=True)
    top = _margin_lines(inner_y[-1], 1.0, margin, h, fine, foci_y, extent_y, far_factor)
    y = pad(np.concatenate([inner_y, top]), block, both_ends=False)
    return Coordinates(x=x, y=y, h=h, coarsenings=k)


def _cuts(pair: PlatePair, x: np.ndarray, y: np.ndarray):
    """Cut fractions of the four edges at every node, and the on/inside-plate mask.

    Returns tE, tW, tN, tS (1 where the edge to the neighbour does not meet the plate,
    else the fraction of h to the first crossing) and a boolean mask of nodes on or
    inside the plate.
    """
    nx, ny = x.size, y.size
    tE = np.ones((nx, ny)); tW = np.ones((nx, ny))
    tN = np.ones((nx, ny)); tS = np.ones((nx, ny))
    on = np.zeros((nx, ny), dtype=bool)
    for x0, y0, x1, y1 in pair.segments:
        # Only nodes in the segment's bounding box can lie on it.
        ia, ib = np.searchsorted(x, [min(x0, x1) - ON_PLATE, max(x0, x1) + ON_PLATE])
        ja, jb = np.searchsorted(y, [min(y0, y1) - ON_PLATE, max(y0, y1) + ON_PLATE])
        X, Y = np.meshgrid(x[ia:ib], y[ja:jb], indexing="ij")
        on[ia:ib, ja:jb] |= _distance_to_segment(X, Y, x0, y0, x1, y1) < ON_PLATE
        # Rows y = y_j (arrays viewed as [j, i]) and columns x = x_i ([i, j]).
        _cut_lines(y, x, (y0, y1), (x0, x1), tE.T, tW.T)
        _cut_lines(x, y, (x0, x1), (y0, y1), tN, tS)
    if pair.thickness > 0:
        X, Y = np.meshgrid(x, y, indexing="ij")
        on |= _inside(pair.corners, X, Y)
    return tE, tW, tN, tS, on


def _cut_lines(lines, along, across_ends, along_ends, t_plus, t_minus):
    """Record where grid lines ``lines[l]`` cross one segment.

    ``across_ends``/``along_ends`` are the segment's end coordinates across and along the
    lines (``along``: the node coordinates on each line); ``t_plus[l, k]`` is the cut
    fraction of the edge from node k towards k + 1, ``t_minus[l, k]`` that of the edge
    towards k - 1. Only the nearest crossing is kept.
    """
    a0, a1 = across_ends
    b0, b1 = along_ends
    n = along.size
    for l, c in enumerate(lines):
        if a1 == a0:
            if abs(c - a0) > ON_PLATE:
                continue
            lo, hi = min(b0, b1), max(b0, b1)   # the segment lies on this line
        else:
            s = (c - a0) / (a1 - a0)
            if s < 0.0 or s > 1.0:
                continue
            lo = hi = b0 + s * (b1 - b0)
        k = int(np.searchsorted(along, lo, side="right")) - 1     # along[k] <= lo
        if 0 <= k < n - 1:
            d = lo - along[k]
            if d >= ON_PLATE:
                t_plus[l, k] = min(t_plus[l, k], d / (along[k + 1] - along[k]))
        k = int(np.searchsorted(along, hi, side="left"))          # hi <= along[k]
        if 0 < k < n:
            d = along[k] - hi
            if d >= ON_PLATE:
                t_minus[l, k] = min(t_minus[l, k], d / (along[k] - along[k - 1]))


def _distance_to_segment(X, Y, x0, y0, x1, y1):
    dx, dy = x1 - x0, y1 - y0
    ll = dx * dx + dy * dy
    s = np.clip(((X - x0) * dx + (Y - y0) * dy) / ll, 0.0, 1.0)
    return np.hypot(X - (x0 + s * dx), Y - (y0 + s * dy))


def _inside(corners, X, Y):
    """Strictly inside a convex polygon given counter-clockwise."""
    inside = np.ones(X.shape, dtype=bool)
    m = len(corners)
    for k in range(m):
        (ax, ay), (bx, by) = corners[k], corners[(k + 1) % m]
        inside &= (bx - ax) * (Y - ay) - (by - ay) * (X - ax) > 0
    return inside


def build_level(pair: PlatePair, x: np.ndarray, y: np.ndarray, h: float, plate_value,
                outer_value=None) -> Level:
    """Rediscretise the operator on the tensor grid ``x`` x ``y`` (nominal spacing h).

    ``plate_value`` is the Dirichlet value on the plate: a number, or a callable g(x, y)
    of arrays (used by manufactured-solution tests). ``outer_value`` is a callable for
    the far boundary, default 0.
    """
    nx, ny = x.size, y.size
    tE, tW, tN, tS, on = _cuts(pair, x, y)
    active = np.ones((nx, ny), dtype=np.uint8)
    active[0, :] = active[-1, :] = 0
    active[:, -1] = 0
    active[on] = 0
    g = plate_value if callable(plate_value) else (lambda xx, yy: np.full(np.shape(xx), float(plate_value)))
    fixed = np.zeros((nx, ny))
    if outer_value is not None:
        i, j = np.nonzero(active == 0)
        fixed[i, j] = outer_value(x[i], y[j])
    i, j = np.nonzero(on)
    fixed[i, j] = g(x[i], y[j])
    # The mirror image of the north arm on the mid-plane row.
    tS[:, 0] = tN[:, 0]

    dx, dy = np.diff(x), np.diff(y)
    # Arm lengths to the four neighbours (boundary nodes get a copy; they are not solved).
    ax_e = np.append(dx, dx[-1])[:, None]
    ax_w = np.insert(dx, 0, dx[0])[:, None]
    ay_n = np.append(dy, dy[-1])[None, :]
    ay_s = np.insert(dy, 0, dy[0])[None, :]
    hE, hW, hN, hS = tE * ax_e, tW * ax_w, tN * ay_n, tS * ay_s
    cE = 2.0 / (hE * (hE + hW)); cW = 2.0 / (hW * (hE + hW))
    cN = 2.0 / (hN * (hN + hS)); cS = 2.0 / (hS * (hN + hS))
    cC = cE + cW + cN + cS
    # Mid-plane: u_S = u_N, so the south weight joins the north one.
    cN[:, 0] += cS[:, 0]
    cS[:, 0] = 0.0
    b = np.zeros((nx, ny))
    arms = ((cE, tE, (-1, 0), (1, 0)), (cW, tW, (1, 0), (-1, 0)),
            (cN, tN, (0, -1), (0, 1)), (cS, tS, (0, 1), (0, -1)))
    for c, t, shift, (ddx, ddy) in arms:
        # Value behind each arm: the plate where the arm is cut, else the neighbour's
        # fixed value if that neighbour is not an unknown.
        nb_fixed = np.roll(fixed, shift, axis=(0, 1))
        nb_active = np.roll(active, shift, axis=(0, 1)).astype(bool)
        cut = t < 1.0
        to_b = cut | ~nb_active
        value = nb_fixed.copy()
        arm = {(1, 0): hE, (-1, 0): hW, (0, 1): hN, (0, -1): hS}[(ddx, ddy)]
        i, j = np.nonzero(cut)
        value[i, j] = g(x[i] + ddx * arm[i, j], y[j] + ddy * arm[i, j])
        b += np.where(to_b, c * value, 0.0)
        c[to_b] = 0.0
    keep = active.astype(bool)
    for c in (cE, cW, cN, cS, cC, b):
        c[~keep] = 0.0
    cC[~keep] = 1.0
    windows = []
    for cx, cy in pair.corners:
        i, j = int(np.abs(x - cx).argmin()), int(np.abs(y - cy).argmin())
        windows.append((i - END_WINDOW, i + END_WINDOW + 1, j - END_WINDOW, j + END_WINDOW + 1))
    wx, vx = _interpolation_weights(x), _dual_widths(x)
    wy, vy = _interpolation_weights(y), _dual_widths(y)
    return Level(wx=wx, wy=wy, vx=vx, vy=vy, h=h, x=x, y=y, cE=cE, cW=cW, cN=cN, cS=cS, cC=cC, b=b, active=active,
                 fixed=fixed, on_plate=on, tE=tE, tW=tW, tN=tN, tS=tS,
                 end_windows=np.array(windows, dtype=np.int64))


def _interpolation_weights(c):
    """w[i] for odd i: weight of node i - 1 in linear interpolation between i - 1, i + 1."""
    w = np.full(c.size, 0.5)
    w[1:-1:2] = (c[2::2] - c[1:-1:2]) / (c[2::2] - c[:-2:2])
    return w


def _dual_widths(c):
    """Widths of the dual cells; the first and last are half cells (the first is the
    mid-plane's, or the box edge's)."""
    v = np.empty(c.size)
    v[1:-1] = 0.5 * (c[2:] - c[:-2])
    v[0] = 0.5 * (c[1] - c[0])
    v[-1] = 0.5 * (c[-1] - c[-2])
    return v


def build_levels(pair: PlatePair, plate_value, spacing, margin: float = DEFAULT_MARGIN,
                 outer_value=None, fine: float | None = None) -> list[Level]:
    """Finest-first list of levels, each with the plate rediscretised on it.

    ``spacing``: a nominal spacing (see `make_coordinates`) or a `Coordinates`.
    """
    c = spacing if isinstance(spacing, Coordinates) else make_coordinates(
        pair, spacing, margin, fine)
    return [build_level(pair, c.x[::2 ** m], c.y[::2 ** m], c.h * 2 ** m, plate_value,
                        outer_value) for m in range(c.coarsenings + 1)]

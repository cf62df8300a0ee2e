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
from functools import partial

import numpy as np

from ._kernels import fit as F
from .geometry import PlatePair

__all__ = ["Level", "Coordinates", "make_coordinates", "build_levels", "build_charge_level"]

# Distance below which a node counts as lying on the plate (Debye lengths). Absolute,
# so the same node is classified the same way on every level.
ON_PLATE = 1e-7
# Default distance from the plate to the outer boundary (Debye lengths). The error
# from the u = 0 far condition decays like exp(-2 margin) near the plates.
DEFAULT_MARGIN = 7.0
# Half-width, in cells, of the window of extra relaxation around each plate corner.
END_WINDOW = 8
# Constant-charge plates leave a slowly converging error over a wider zone around their
# tips (most of the residual after a V-cycle lies 8-32 cells from them at h 1/32): their
# windows reach CHARGE_WINDOW Debye lengths, from END_WINDOW up to CHARGE_END_WINDOW
# cells (measured: 16 cells on the two finest levels saves the cycle at 30 deg; on the
# coarser ones it only costs time).
CHARGE_WINDOW = 1.0
CHARGE_END_WINDOW = 16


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
    # Constant charge only: the arms that end on the plate (see `NeumannArms`).
    neumann: object = field(repr=False, default=None)
    # Constant charge only: each node's control volume over its dual cell's.
    volume_ratio: np.ndarray = field(repr=False, default=None)
    # Constant charge only: couplings beyond the five-point stencil that make the
    # inclined plate's boundary second order (`ExtraCouplings`).
    correction: object = field(repr=False, default=None)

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
    cell, so a refinement ladder is self-similar and keeps the ends on nodes. Corner-graded
    grids are the exception (thick plates' corners; thin plates' tips with ``grade_tips``,
    as constant charge uses): those cells shrink like h^2, so `refined` rebuilds the grid
    for h/2 (``nested`` is False and a ladder is solved grid by grid).
    """

    x: np.ndarray
    y: np.ndarray
    h: float
    coarsenings: int
    # Corner-graded grids (thick plates): remake(h, fine) builds the grid for spacing h;
    # `refined` then rebuilds instead of bisecting (the grid is not self-similar).
    remake: object = field(default=None, repr=False, compare=False)
    fine_ratio: float = field(default=1.0, repr=False, compare=False)

    @property
    def nested(self) -> bool:
        """True when `refined` bisects every cell (the coarser grid is a level of it)."""
        return self.remake is None

    def refined(self) -> "Coordinates":
        """The grid for half the spacing: every cell halved (one more level below it),
        or, for a corner-graded grid, rebuilt with the corner cells quartered."""
        if self.remake is not None:
            h = self.h / 2.0
            return self.remake(h, fine=self.fine_ratio * h)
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
# Thick plates: cells at the corners are fine * min(1, h / CORNER_LENGTH) (~h^2 once h is
# below CORNER_LENGTH Debye lengths) and grow by CORNER_GRADING h per Debye length. A
# convex corner makes the field singular like r^(2/3), which with corner cells ~h spreads
# an O(h^(4/3)) error into the force (measured: order 1.2-1.4, constant charge and
# potential alike); with cells ~h^2 the order is 2 (L 3, D 0.5, 60 deg, thickness 0.2,
# s 3, h 1/8..1/128: fitted 2.25 against 1.23), for about twice the nodes. Thin plates'
# tips (cracks, r^(1/2)) are graded the same way: constant potential goes from order
# 1.05 to 2.1; constant charge needs `_tip_singular_correction` as well (without it the
# tips' O(delta^(1/2)) charge error made it converge erratically, measured).
CORNER_LENGTH = 0.25
CORNER_GRADING = 4.0


def _distance(t, intervals):
    d = np.full(np.shape(t), np.inf)
    for lo, hi in intervals:
        d = np.minimum(d, np.maximum(0.0, np.maximum(lo - t, t - hi)))
    return d


def _spacing(t, h, foci, extent, far_factor=FAR_FACTOR):
    """Target cell size at coordinate(s) t: each focus interval (lo, hi, fine, rate)
    (plate ends, gap) asks for ``fine`` on it, growing by rate h per Debye length away
    from it; at most h within ``extent`` (the plate's range), and on up to FAR_FACTOR h
    outside it."""
    t = np.asarray(t, dtype=float)
    g = np.ones(np.shape(t))
    for lo, hi, fine, rate in foci:
        g = np.minimum(g, fine / h + rate * _distance(t, [(lo, hi)]))
    lo, hi = extent
    far = _distance(t, [(lo - FAR_START, hi + FAR_START)])
    return h * np.minimum(far_factor, g + GRADING * far)


def _samples(a, b, h, foci):
    """Points on [a, b] at which `_lines` integrates 1 / spacing: about 64 per target
    cell. Away from the foci cells are about h; next to a focus (lo, hi, fine, rate)
    they are ``fine`` and grow by rate h per Debye length, so the points there step
    geometrically, d_(k+1) = d_k + (fine + rate h d_k) / 64, until the cells reach h.
    A focus with cells ~h^2 then costs about 64 ln(h / fine) / (rate h) points, not the
    64 (b - a) / fine of uniform sampling (which took minutes for screening-limited
    cells at h 1/128)."""
    pts = [np.linspace(a, b, 64 * max(1, int(math.ceil((b - a) / h))) + 1)]
    for lo, hi, fine, rate in foci:
        if hi > lo:
            pts.append(np.linspace(lo, hi, 64 * max(1, int(math.ceil((hi - lo) / fine))) + 1))
        if fine < h:
            q = rate * h / 64.0
            k = np.arange(int(math.ceil(math.log(h / fine) / math.log1p(q))) + 2)
            d = fine / (rate * h) * np.expm1(k * math.log1p(q))
            pts.extend([lo - d, hi + d])
    t = np.concatenate(pts)
    return np.unique(np.concatenate([[a, b], t[(t > a) & (t < b)]]))


def _lines(breaks, h, foci, extent, far_factor):
    """Grid lines from breaks[0] to breaks[-1] through every break, cells of the target
    size (equal steps in the stretched coordinate xi = integral dt / spacing)."""
    lines = [np.array([breaks[0]])]
    for a, b in zip(breaks[:-1], breaks[1:]):
        t = _samples(a, b, h, foci)
        inv = 1.0 / _spacing(t, h, foci, extent, far_factor)
        xi = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(t))])
        n = 2 * max(1, round(xi[-1] / 2))     # even, so the box can be padded symmetrically
        nodes = np.interp(np.linspace(0.0, xi[-1], n + 1), xi, t)
        nodes[-1] = b
        lines.append(nodes[1:])
    return np.concatenate(lines)


def _margin_lines(start, direction, length, h, foci, extent, far_factor):
    """Lines from ``start`` (excluded) outwards over ``length``, cells growing."""
    out = []
    t = start
    while abs(t - start) < length:
        t = t + direction * float(_spacing(t, h, foci, extent, far_factor))
        out.append(t)
    return np.array(out)


def make_coordinates(pair: PlatePair, spacing: float, margin: float = DEFAULT_MARGIN,
                     fine: float | None = None, far_factor: float = FAR_FACTOR,
                     corner_fine: float | None = None, grade_tips: bool = False) -> Coordinates:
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
    it, not a fine grid everywhere. The corners of a thick plate, and with ``grade_tips``
    the tips of a thin one (constant charge), get cells of ``corner_fine``, by default
    fine * min(1, spacing / `CORNER_LENGTH`), growing by `CORNER_GRADING` spacing per
    Debye length; all corners are then grid lines.
    """
    h = float(spacing)
    fine = h * min(1.0, 2.0 * pair.gap) if fine is None else min(h, float(fine))
    # Thick plates: the convex corners make the field singular (r^(2/3)); with corner
    # cells of size ~h the error they spread is O(h^(4/3)). Corner cells ~h^2 bring it
    # down to O(h^2) (measured: fitted order 1.2-1.4 -> 2.2 for the force). Thin plates'
    # tips likewise (r^(1/2): order 1 -> 2).
    graded = corner_fine is None and (pair.thickness > 0.0 or grade_tips)
    if graded:
        corner_fine = fine * min(1.0, h / CORNER_LENGTH)
    elif corner_fine is None:
        corner_fine = fine
    corner_fine = min(fine, float(corner_fine))
    hmax = coarsest_spacing_limit(pair)
    # Aligned pieces may have cells a little larger than h, hence 1.25.
    k = max(0, int(math.floor(math.log2(1.25 * hmax / h))))
    corners = pair.corners
    half = 0.5 * corner_fine
    bx = _breaks(corners[:, 0], half)
    # The mid-plane and the near end's height always; higher corners if not too close.
    by = [0.0] + _breaks(corners[:, 1], half)
    rate = CORNER_GRADING if corner_fine < fine else GRADING
    ends_x = [(v, v, fine, GRADING) for v in corners[:, 0]]
    ends_y = [(v, v, fine, GRADING) for v in corners[:, 1]]
    foci_x = ends_x + [(v, v, corner_fine, rate) for v in corners[:, 0]]
    foci_y = ([(0.0, pair.gap / 2.0, fine, GRADING)] + ends_y
              + [(v, v, corner_fine, rate) for v in corners[:, 1]])
    extent_x, extent_y = (bx[0], bx[-1]), (0.0, by[-1])
    inner_x = _lines(bx, h, foci_x, extent_x, far_factor)
    inner_y = _lines(by, h, foci_y, extent_y, far_factor)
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

    left = _margin_lines(inner_x[0], -1.0, margin, h, foci_x, extent_x, far_factor)[::-1]
    right = _margin_lines(inner_x[-1], 1.0, margin, h, foci_x, extent_x, far_factor)
    x = pad(np.concatenate([left, inner_x, right]), block, both_ends=True)
    top = _margin_lines(inner_y[-1], 1.0, margin, h, foci_y, extent_y, far_factor)
    y = pad(np.concatenate([inner_y, top]), block, both_ends=False)
    remake = (partial(make_coordinates, pair, margin=margin, far_factor=far_factor,
                      grade_tips=grade_tips) if graded else None)
    return Coordinates(x=x, y=y, h=h, coarsenings=k, remake=remake, fine_ratio=fine / h)


def _cuts(pair: PlatePair, x: np.ndarray, y: np.ndarray):
    """Cut fractions of the four edges at every node, and the on/inside-plate mask.

    Returns tE, tW, tN, tS (1 where the edge to the neighbour does not meet the plate,
    else the fraction of h to the first crossing) and a boolean mask of nodes on or
    inside the plate.
    """
    nx, ny = x.size, y.size
    tE = np.ones((nx, ny)); tW = np.ones((nx, ny))
    tN = np.ones((nx, ny)); tS = np.ones((nx, ny))
    for x0, y0, x1, y1 in pair.segments:
        # Rows y = y_j (arrays viewed as [j, i]) and columns x = x_i ([i, j]).
        _cut_lines(y, x, (y0, y1), (x0, x1), tE.T, tW.T)
        _cut_lines(x, y, (x0, x1), (y0, y1), tN, tS)
    return tE, tW, tN, tS, _on_plate(pair, x, y)


def _on_plate(pair: PlatePair, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Boolean mask of the nodes on the plate's outline or inside it."""
    on = np.zeros((x.size, y.size), dtype=bool)
    for x0, y0, x1, y1 in pair.segments:
        # Only nodes in the segment's bounding box can lie on it.
        ia, ib = np.searchsorted(x, [min(x0, x1) - ON_PLATE, max(x0, x1) + ON_PLATE])
        ja, jb = np.searchsorted(y, [min(y0, y1) - ON_PLATE, max(y0, y1) + ON_PLATE])
        X, Y = np.meshgrid(x[ia:ib], y[ja:jb], indexing="ij")
        on[ia:ib, ja:jb] |= _distance_to_segment(X, Y, x0, y0, x1, y1) < ON_PLATE
    if pair.thickness > 0:
        X, Y = np.meshgrid(x, y, indexing="ij")
        on |= _inside(pair.corners, X, Y)
    return on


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
    wx, vx = _interpolation_weights(x), _dual_widths(x)
    wy, vy = _interpolation_weights(y), _dual_widths(y)
    return Level(wx=wx, wy=wy, vx=vx, vy=vy, h=h, x=x, y=y, cE=cE, cW=cW, cN=cN, cS=cS, cC=cC, b=b, active=active,
                 fixed=fixed, on_plate=on, tE=tE, tW=tW, tN=tN, tS=tS,
                 end_windows=_end_windows(pair, x, y, h))


# Corner-graded grids: where a line of tiny cells through one corner crosses one through
# another, away from the plate, there is a patch of cells ~h^2 in both directions that
# the global smoother (one alternating line sweep) barely reaches; the error left there
# made the V-cycle factor grow under refinement (thin plate with graded tips, L 4, D 1,
# 30 deg, s 5: 0.067, 0.144 at h 1/16, 1/64; thick CP 0.05 -> 0.09). Such crossings get a
# local-relaxation window too: both its cells narrower than GHOST_WIDTH h.
GHOST_WIDTH = 0.25


def _end_windows(pair: PlatePair, x, y, h: float, half: int | None = None) -> np.ndarray:
    """(i0, i1, j0, j1) of the local-relaxation windows, ``half`` (default `END_WINDOW`)
    cells to each side: one around each plate corner, and one around each crossing of
    two corners' grid lines where the cells are tiny in both directions (graded grids,
    see `GHOST_WIDTH`)."""
    half = END_WINDOW if half is None else half
    dx, dy = np.diff(x), np.diff(y)

    def index(t, c):
        return int(np.abs(t - c).argmin())

    def tiny(widths, k):
        return max(widths[max(k - 1, 0)], widths[min(k, widths.size - 1)]) < GHOST_WIDTH * h

    points = [(index(x, cx), index(y, cy), half) for cx, cy in pair.corners]
    corners = {(i, j) for i, j, _ in points}
    ghost = min(half, END_WINDOW)              # no plate there: the plain window size
    for i in sorted({index(x, cx) for cx in pair.corners[:, 0]}):
        for j in sorted({index(y, cy) for cy in pair.corners[:, 1]}):
            if (i, j) not in corners and tiny(dx, i) and tiny(dy, j):
                points.append((i, j, ghost))
    windows = []
    for i, j, size in points:
        box = [i - size, i + size + 1, j - size, j + size + 1]
        # Overlapping windows (the corners at one end of a thick plate) become their
        # bounding box, so that no node is relaxed twice as often as the others.
        for other in windows:
            if (box[0] < other[1] and other[0] < box[1] and box[2] < other[3]
                    and other[2] < box[3]):
                other[:] = [min(box[0], other[0]), max(box[1], other[1]),
                            min(box[2], other[2]), max(box[3], other[3])]
                break
        else:
            windows.append(box)
    return np.array(windows, dtype=np.int64)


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
                 outer_value=None, fine: float | None = None, charge=None) -> list[Level]:
    """Finest-first list of levels, each with the plate rediscretised on it.

    ``spacing``: a nominal spacing (see `make_coordinates`) or a `Coordinates`. With
    ``charge`` (a number or callable s(x, y)) the plate carries that charge
    (`build_charge_level`) and ``plate_value`` is only the guess held on its nodes.
    """
    c = spacing if isinstance(spacing, Coordinates) else make_coordinates(
        pair, spacing, margin, fine, grade_tips=charge is not None)
    if charge is not None:
        return [build_charge_level(pair, c.x[::2 ** m], c.y[::2 ** m], c.h * 2 ** m, charge,
                                   plate_value, outer_value) for m in range(c.coarsenings + 1)]
    return [build_level(pair, c.x[::2 ** m], c.y[::2 ** m], c.h * 2 ** m, plate_value,
                        outer_value) for m in range(c.coarsenings + 1)]


# ---------------------------------------------------------------------------------------
# Constant charge: a Neumann embedded boundary.
#
# Each axis of the five-point operator is the 1D finite-volume difference
#     -u_aa ~ -(flux_+ - flux_-) / (face_+ + face_-)
# over the node's own extent along that axis. A regular arm to a neighbour at distance
# h has flux (u_nb - u_P) / h through a face at h/2. An arm that meets the plate at a
# distance a (a cut edge, or a neighbour on the plate) has its face on the plate, at a,
# and carries the boundary's derivative d = grad u . e along the arm direction e there:
#     d = -s (n . e) + (tau . e) (grad u . tau)
# (n: unit normal into the fluid on the node's side, tau: tangent), with the tangential
# derivative taken at the node from its own arms: along e from the opposite arm, across
# e from the one arm on the side where (tau . e)(tau . g) > 0, so that every coupling
# stays non-negative (an M-matrix, as Gauss-Seidel and the transfers expect). For plates
# aligned with the grid (parallel, perpendicular, and the faces of thick plates at those
# angles) tau . e = 0 and the scheme is exact for quadratics; for inclined plates the
# tangential term is first order. Nodes on the plate carry no unknown (a thin plate's two
# faces have different potentials); the ends of a thin plate are unknowns whose dual
# cell holds a piece of the slit and takes its charge 2 s l from both faces.
# ---------------------------------------------------------------------------------------

# Arms: (name, axis, sign of the step along it).
_ARMS = (("E", 0, 1), ("W", 0, -1), ("N", 1, 1), ("S", 1, -1))
_OPPOSITE = {"E": "W", "W": "E", "N": "S", "S": "N"}
_ACROSS = {"E": ("N", "S"), "W": ("N", "S"), "N": ("E", "W"), "S": ("E", "W")}


@dataclass
class NeumannArms:
    """The arms that end on a constant-charge plate, for the surface potential.

    For arm k from node (i[k], j[k]) the plate point is (bx[k], by[k]) at distance a[k];
    the derivative along the arm there is d0 + c_opp (u_P - u_opp) + c_across
    (u_across - u_P) with the neighbours' flat indices in ``opp`` / ``across`` (-1: not
    used); ``width`` is the node's extent along the arm's axis.
    """

    i: np.ndarray
    j: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    a: np.ndarray
    d0: np.ndarray
    c_opp: np.ndarray
    opp: np.ndarray
    c_across: np.ndarray
    across: np.ndarray
    width: np.ndarray
    on_node: np.ndarray        # flat index of the plate node the arm ends on, else -1
    s: np.ndarray = field(default=None, repr=False)      # charge at the plate point
    nx: np.ndarray = field(default=None, repr=False)     # unit normal into the fluid
    ny: np.ndarray = field(default=None, repr=False)
    ex: np.ndarray = field(default=None, repr=False)     # unit arm direction
    ey: np.ndarray = field(default=None, repr=False)
    length: np.ndarray = field(default=None, repr=False)  # the arm's full length

    def surface_values(self, u: np.ndarray) -> np.ndarray:
        """u at the plate points from a quadratic along each arm through the node."""
        flat = u.ravel()
        uP = u[self.i, self.j]
        u_opp = np.where(self.opp >= 0, flat[np.maximum(self.opp, 0)], uP)
        u_acr = np.where(self.across >= 0, flat[np.maximum(self.across, 0)], uP)
        d = self.d0 + self.c_opp * (uP - u_opp) + self.c_across * (u_acr - uP)
        # Second derivative along the arm from the same 1D difference: the flux into the
        # node from the opposite side is the one-sided difference (0 where there is none).
        dist = np.where(self.opp >= 0, self._h_opp, np.inf)
        d_opp = np.where(self.opp >= 0, (uP - u_opp) / dist, 0.0)
        curvature = (d - d_opp) / self.width
        return uP + self.a * d - 0.5 * self.a ** 2 * curvature

    _h_opp: np.ndarray = field(default=None, repr=False)


def _segment_normals(pair: PlatePair) -> np.ndarray:
    """Unit normals of plate 1's segments: outward for a thick plate, pair.normal for
    a thin one (oriented per node later)."""
    if pair.thickness == 0.0:
        return np.array([pair.normal])
    out = []
    for x0, y0, x1, y1 in pair.segments:
        dx, dy = x1 - x0, y1 - y0
        ln = math.hypot(dx, dy)
        out.append((dy / ln, -dx / ln))
    return np.array(out)


def _charge_cuts(pair: PlatePair, x, y):
    """Cut fractions per arm with the index of the segment that cuts it (-1: uncut)."""
    nx, ny = x.size, y.size
    t = {d: np.ones((nx, ny)) for d in "EWNS"}
    seg = {d: np.full((nx, ny), -1, dtype=np.int64) for d in "EWNS"}
    for k, (x0, y0, x1, y1) in enumerate(pair.segments):
        tk = {d: np.ones((nx, ny)) for d in "EWNS"}
        _cut_lines(y, x, (y0, y1), (x0, x1), tk["E"].T, tk["W"].T)
        _cut_lines(x, y, (x0, x1), (y0, y1), tk["N"], tk["S"])
        for d in "EWNS":
            better = tk[d] < t[d]
            t[d][better] = tk[d][better]
            seg[d][better] = k
    return t, seg


def _slit_length_in_box(p, direction, length, box):
    """Length of the ray p + r direction, 0 <= r <= length, inside box (x0, x1, y0, y1)."""
    r_max = length
    for c, dc, lo, hi in ((p[0], direction[0], box[0], box[1]),
                          (p[1], direction[1], box[2], box[3])):
        if dc > 0:
            r_max = min(r_max, (hi - c) / dc)
        elif dc < 0:
            r_max = min(r_max, (lo - c) / dc)
    return max(0.0, r_max)


# Nodes beyond the plate's bounding box in the patch `build_charge_level` works on, and
# the frame of the patch (nodes next to its artificial edges) whose stencil is not kept.
_PATCH_PAD = 5
_PATCH_FRAME = 2


def build_charge_level(pair: PlatePair, x: np.ndarray, y: np.ndarray, h: float, charge,
                       plate_guess: float = 0.0, outer_value=None) -> Level:
    """Rediscretise the operator with constant-charge plates (-du/dn = s on every face).

    ``charge`` is s, a number or a callable s(x, y, nx, ny) of arrays giving the charge
    at plate points with unit normal (nx, ny) into the fluid (manufactured-solution
    tests; for the two faces of a thin plate it is called with opposite normals).
    ``plate_guess`` fills the nodes on the plate, which are not unknowns; it is only a
    starting value for interpolation.

    Only nodes next to the plate differ from the plain five-point stencil, so the
    Neumann stencil is built on a patch around the plate (`_charge_patch`) and pasted
    into the plain stencil of the whole grid (`_plain_level`); the result is the same as
    building it on the whole grid (tested).
    """
    nx, ny = x.size, y.size
    xmin, xmax, ymin, ymax = pair.bounds
    lo_i = max(0, int(np.searchsorted(x, xmin)) - _PATCH_PAD)
    hi_i = min(nx, int(np.searchsorted(x, xmax)) + _PATCH_PAD + 1)
    lo_j = max(0, int(np.searchsorted(y, ymin)) - _PATCH_PAD)
    hi_j = min(ny, int(np.searchsorted(y, ymax)) + _PATCH_PAD + 1)
    if lo_j <= _PATCH_FRAME:
        lo_j = 0
    if (lo_i, hi_i, lo_j, hi_j) == (0, nx, 0, ny):
        level = _charge_patch(pair, x, y, h, charge, plate_guess, outer_value)
    else:
        level = _plain_level(x, y, h, outer_value)
        patch = _charge_patch(pair, x[lo_i:hi_i], y[lo_j:hi_j], h, charge, plate_guess,
                              outer_value)
        _paste(level, patch, lo_i, hi_i, lo_j, hi_j)
    half = min(CHARGE_END_WINDOW, max(END_WINDOW, int(round(CHARGE_WINDOW / h))))
    level.end_windows = _end_windows(pair, x, y, h, half)
    level.correction = _second_order_correction(pair, x, y, level.active, level.neumann)
    if pair.thickness == 0.0:
        level.correction = _merge_couplings(
            level.correction, _tip_singular_correction(pair, level, charge), x.size * y.size)
    return level


# Thin plates' tip correction (`_tip_singular_correction`): the discrete charge of the
# crack-tip singular function is summed over a smooth radial window of radius
# TIP_RADIUS h around the tip, and its coefficient is fitted on the nodes at distances
# TIP_ANNULUS * TIP_RADIUS h to TIP_RADIUS h (on the block of TIP_FIT cells to each side
# when that annulus holds fewer than TIP_FIT_MIN nodes, on coarse grids).
TIP_RADIUS = 1.0
TIP_ANNULUS = 0.25
TIP_FIT = 3
TIP_FIT_MIN = 20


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


def _tip_singular_correction(pair: PlatePair, level: Level, charge=0.0):
    """Couplings on a thin plate's tip nodes that make the discrete charge near each
    tip exact for the crack singularity K sqrt(r) sin(theta/2) (`_tip_psi`).

    Near a tip the gradient grows like r^-1/2, so the O(1) relative flux errors of the
    cells there (size delta) leave a net spurious charge O(K delta^1/2); the Neumann
    problem's adjoint (the force's sensitivity to a charge) is O(1) at the tip, so the
    force error is O(delta^1/2): first order even with tip cells ~h^2, with a constant
    that depends on the local grid pattern (measured: erratic differences). That charge
    per unit K is Q = sum over a smooth radial window chi of volume * chi * A(psi)
    (psi has no charge and is harmonic, and the continuum integral of grad chi . grad psi
    vanishes); the tip node's equation loses K(u) Q / volume, with K(u) a least-squares
    fit of u - w ~ c0 + c1 xi + c2 eta + K psi + r^(3/2) sin(3 theta/2), r^2 cos(2 theta),
    r^2 on the nodes of an annulus around the tip (w: the charged slit's own local
    solution). Returns (rows, cols, vals, [(row, c0)]) or None.
    """
    x, y = level.x, level.y
    nx, ny = x.size, y.size
    act = level.active.astype(bool)
    R = TIP_RADIUS * level.h
    rows, cols, vals, c0s = [], [], [], []
    for k, (cx, cy) in enumerate(pair.corners):
        ti, tj = int(np.abs(x - cx).argmin()), int(np.abs(y - cy).argmin())
        if math.hypot(x[ti] - cx, y[tj] - cy) >= ON_PLATE or not act[ti, tj]:
            continue
        i0 = max(1, min(ti - TIP_FIT, int(np.searchsorted(x, cx - 1.1 * R)) - 2))
        i1 = min(nx - 1, max(ti + TIP_FIT + 1, int(np.searchsorted(x, cx + 1.1 * R)) + 2))
        j0 = max(0, min(tj - TIP_FIT, int(np.searchsorted(y, cy - 1.1 * R)) - 2))
        j1 = min(ny - 1, max(tj + TIP_FIT + 1, int(np.searchsorted(y, cy + 1.1 * R)) + 2))
        X, Y = np.meshgrid(x[i0:i1], y[j0:j1], indexing="ij")
        psi_loc, xi, eta, r, th = _tip_psi(pair, k, X, Y)
        box = act[i0:i1, j0:j1]
        # The linear operator on psi (no charge: psi has zero normal derivative), on the
        # box only: psi is zero outside it (the ring pad holds those zeros).
        pad = np.zeros((i1 - i0 + 2, j1 - j0 + 2))
        pad[1:-1, 1:-1] = np.where(box, psi_loc, 0.0)
        on = (slice(i0, i1), slice(j0, j1))
        A = level.cC[on] * pad[1:-1, 1:-1]
        A -= level.cE[on] * pad[2:, 1:-1]
        A -= level.cW[on] * pad[:-2, 1:-1]
        A -= level.cN[on] * pad[1:-1, 2:]
        A -= level.cS[on] * pad[1:-1, :-2]
        if level.correction is not None:
            _add_couplings_on_box(level.correction, pad, i0, j0, ny, A)
        rr = r / R
        chi = np.where(rr < 0.5, 1.0, np.where(rr < 1.0, np.cos(np.pi * (rr - 0.5)) ** 2, 0.0))
        if j0 == 0 and cy - R <= 0.0:
            chi[:, 0] = 0.0              # the mirror row sees psi's (absent) image
        chi[~box] = 0.0
        vol = level.volume_ratio[on] * level.vx[i0:i1, None] * level.vy[None, j0:j1]
        Q = float(np.sum(vol * A * chi))
        # K from the annulus (or, on coarse grids, the block of TIP_FIT cells).
        m = box & (r >= TIP_ANNULUS * R) & (r <= R)
        if m.sum() < TIP_FIT_MIN:
            m = box.copy()
            m[:max(0, ti - TIP_FIT - i0), :] = False
            m[ti + TIP_FIT + 1 - i0:, :] = False
            m[:, :max(0, tj - TIP_FIT - j0)] = False
            m[:, tj + TIP_FIT + 1 - j0:] = False
        scale = max(float(np.max(r[m])), 1e-300)
        rs, tm = r[m] / scale, th[m]
        B = np.stack([np.ones(rs.size), xi[m] / scale, eta[m] / scale,
                      psi_loc[m] / math.sqrt(scale), rs ** 1.5 * np.sin(1.5 * tm),
                      rs ** 2 * np.cos(2.0 * tm), rs ** 2], axis=1)
        alpha = np.linalg.pinv(B)[3] / math.sqrt(scale)       # K = alpha . (u - w)
        # w = (s / pi) Re(z log z): -dw/dn = s on both faces (s: the faces' mean charge).
        if callable(charge):
            nnx, nny = pair.normal
            p1, p2 = np.array([cx]), np.array([cy])
            sv = 0.5 * float(charge(p1, p2, np.array([nnx]), np.array([nny]))[0]
                             + charge(p1, p2, np.array([-nnx]), np.array([-nny]))[0])
        else:
            sv = float(charge)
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


def _add_couplings_on_box(corr, pad, i0, j0, ny, out):
    """out += (C psi) on the box's rows, for the extra couplings C of ``corr`` and psi
    held (with a zero ring) in ``pad`` from node (i0 - 1, j0 - 1); zero elsewhere."""
    bi, bj = out.shape
    ri, rj = corr.rows // ny - i0, corr.rows % ny - j0
    keep = (ri >= 0) & (ri < bi) & (rj >= 0) & (rj < bj)
    if not keep.any():
        return
    m = corr.matrix[np.flatnonzero(keep)]
    ci, cj = m.indices // ny - i0 + 1, m.indices % ny - j0 + 1
    inside = (ci >= 0) & (ci < pad.shape[0]) & (cj >= 0) & (cj < pad.shape[1])
    values = np.where(inside, pad[np.clip(ci, 0, pad.shape[0] - 1),
                                  np.clip(cj, 0, pad.shape[1] - 1)], 0.0)
    row = np.repeat(np.arange(m.shape[0]), np.diff(m.indptr))
    sums = np.bincount(row, weights=m.data * values, minlength=m.shape[0])
    out[ri[keep], rj[keep]] += sums


def _merge_couplings(corr, extra, nodes):
    """`ExtraCouplings` with the (rows, cols, vals) triplets of ``extra`` added."""
    from scipy import sparse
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
    used, at = np.unique(r, return_inverse=True)
    m = sparse.csr_matrix((v, (at, c)), shape=(used.size, nodes))
    m.sum_duplicates()
    m.sort_indices()
    return ExtraCouplings(rows=used.astype(np.int64), matrix=m, c0=c0[used])


def _plain_level(x, y, h, outer_value) -> Level:
    """The five-point stencil without a plate, in the form `_charge_patch` gives
    regular nodes (so that pasted and plain nodes agree exactly)."""
    nx, ny = x.size, y.size
    active = np.ones((nx, ny), dtype=np.uint8)
    active[0, :] = active[-1, :] = 0
    active[:, -1] = 0
    act = active.astype(bool)
    fixed = np.zeros((nx, ny))
    if outer_value is not None:
        i, j = np.nonzero(~act)
        fixed[i, j] = outer_value(x[i], y[j])
    dx, dy = np.diff(x), np.diff(y)
    lE, lW = np.append(dx, dx[-1])[:, None], np.insert(dx, 0, dx[0])[:, None]
    lN, lS = np.append(dy, dy[-1])[None, :], np.insert(dy, 0, dy[0])[None, :]
    fS = np.broadcast_to(0.5 * lS, (nx, ny)).copy()
    fS[:, 0] = 0.0                                   # the mirror row
    wx = 0.5 * lE + 0.5 * lW
    wy = 0.5 * lN + fS
    c = {"E": np.broadcast_to(1.0 / (lE * wx), (nx, ny)).copy(),
         "W": np.broadcast_to(1.0 / (lW * wx), (nx, ny)).copy(),
         "N": 1.0 / (lN * wy), "S": 1.0 / (lS * wy)}
    c["S"][:, 0] = 0.0
    cC = ((c["E"] + c["W"]) + c["N"]) + c["S"]
    b = np.zeros((nx, ny))
    _fold_fixed(c, b, active, fixed)
    for arr in (c["E"], c["W"], c["N"], c["S"], cC, b):
        arr[~act] = 0.0
    cC[~act] = 1.0
    ones = np.ones((nx, ny))
    level = Level(wx=_interpolation_weights(x), wy=_interpolation_weights(y),
                  vx=_dual_widths(x), vy=_dual_widths(y), h=h, x=x, y=y,
                  cE=c["E"], cW=c["W"], cN=c["N"], cS=c["S"], cC=cC, b=b, active=active,
                  fixed=fixed, on_plate=np.zeros((nx, ny), dtype=bool), tE=ones,
                  tW=ones.copy(), tN=ones.copy(), tS=ones.copy())
    level.volume_ratio = ones.copy()
    return level


def _fold_fixed(c, b, active, fixed):
    """Move couplings to fixed neighbours into b. Regular arms reach fixed nodes only on
    the outer frame (arms that meet the plate are Neumann arms), so only the columns
    next to i = 0 and i = nx - 1 and the row next to j = ny - 1 are looked at."""
    for d, near, far in (("W", np.s_[1:2, :], np.s_[0:1, :]),
                         ("E", np.s_[-2:-1, :], np.s_[-1:, :]),
                         ("N", np.s_[:, -2:-1], np.s_[:, -1:])):
        cd, bd = c[d][near], b[near]
        to_b = (cd != 0.0) & (active[far] == 0)
        bd[to_b] += cd[to_b] * np.broadcast_to(fixed[far], cd.shape)[to_b]
        cd[to_b] = 0.0


def _paste(level: Level, patch: Level, i0, i1, j0, j1) -> None:
    """Copy the patch's stencil into the whole grid's, but for the frame next to the
    patch's artificial edges; shift the patch's arm indices to the whole grid."""
    nx, ny = level.shape
    f = _PATCH_FRAME
    a0, a1 = (0 if i0 == 0 else f), (i1 - i0 if i1 == nx else i1 - i0 - f)
    b0, b1 = (0 if j0 == 0 else f), (j1 - j0 if j1 == ny else j1 - j0 - f)
    dst = (slice(i0 + a0, i0 + a1), slice(j0 + b0, j0 + b1))
    src = (slice(a0, a1), slice(b0, b1))
    for name in ("cE", "cW", "cN", "cS", "cC", "b", "active", "fixed", "on_plate", "tE",
                 "tW", "tN", "tS", "volume_ratio"):
        getattr(level, name)[dst] = getattr(patch, name)[src]
    arms = patch.neumann
    pny = patch.shape[1]

    def shift(flat):
        return np.where(flat >= 0, (flat // pny + i0) * ny + flat % pny + j0, -1)

    arms.i = arms.i + i0
    arms.j = arms.j + j0
    arms.opp, arms.across, arms.on_node = (shift(arms.opp), shift(arms.across),
                                           shift(arms.on_node))
    level.neumann = arms


def _charge_patch(pair: PlatePair, x: np.ndarray, y: np.ndarray, h: float, charge,
                  plate_guess: float = 0.0, outer_value=None) -> Level:
    """`build_charge_level`'s stencil on the grid x, y (a patch or the whole grid),
    without the end windows and the second-order correction."""
    nx, ny = x.size, y.size
    t, seg = _charge_cuts(pair, x, y)
    on = _on_plate(pair, x, y)
    tips = []
    if pair.thickness == 0.0:
        for cx, cy in pair.corners:
            i, j = int(np.abs(x - cx).argmin()), int(np.abs(y - cy).argmin())
            if math.hypot(x[i] - cx, y[j] - cy) < ON_PLATE:
                on[i, j] = False
                tips.append((i, j))
    s_of = charge if callable(charge) else (
        lambda xx, yy, nnx, nny: np.full(np.shape(xx), float(charge)))

    active = np.ones((nx, ny), dtype=np.uint8)
    active[0, :] = active[-1, :] = 0
    active[:, -1] = 0
    active[on] = 0
    fixed = np.zeros((nx, ny))
    if outer_value is not None:
        i, j = np.nonzero(active == 0)
        fixed[i, j] = outer_value(x[i], y[j])
    i, j = np.nonzero(on)
    fixed[i, j] = plate_guess(x[i], y[j]) if callable(plate_guess) else float(plate_guess)
    act = active.astype(bool)

    dx, dy = np.diff(x), np.diff(y)
    length = {"E": np.broadcast_to(np.append(dx, dx[-1])[:, None], (nx, ny)),
              "W": np.broadcast_to(np.insert(dx, 0, dx[0])[:, None], (nx, ny)),
              "N": np.broadcast_to(np.append(dy, dy[-1])[None, :], (nx, ny)),
              "S": np.broadcast_to(np.insert(dy, 0, dy[0])[None, :], (nx, ny))}
    step = {"E": (1, 0), "W": (-1, 0), "N": (0, 1), "S": (0, -1)}
    nb_on = {d: np.roll(on, (-step[d][0], -step[d][1]), axis=(0, 1)) for d in "EWNS"}
    # Arm kinds: regular, Neumann (meets the plate), none (the mirror side of row 0).
    neumann = {d: act & ((t[d] < 1.0) | nb_on[d]) for d in "EWNS"}
    mirror = np.zeros((nx, ny), dtype=bool)
    mirror[:, 0] = True
    neumann["S"] &= ~mirror
    regular = {d: act & ~neumann[d] for d in "EWNS"}
    regular["S"] &= ~mirror
    a = {d: np.where(neumann[d], t[d] * length[d], 0.0) for d in "EWNS"}

    # The plate normal (into the node's side) at each Neumann arm's plate point.
    normals = _segment_normals(pair)
    ne = {d: np.zeros((nx, ny)) for d in "EWNS"}          # n . e
    te = {d: np.zeros((nx, ny)) for d in "EWNS"}          # tau . e
    tg = {d: np.zeros((nx, ny)) for d in "EWNS"}          # tau . (one across direction)
    bpt = {}
    for d, axis, sgn in _ARMS:
        i, j = np.nonzero(neumann[d])
        ex, ey = (float(sgn), 0.0) if axis == 0 else (0.0, float(sgn))
        px, py = x[i], y[j]
        bx, by = px + ex * a[d][i, j], py + ey * a[d][i, j]
        k = seg[d][i, j]
        # Arms ending on a plate node: the segment through that node whose normal is
        # most opposed to the arm (a corner of a thick plate has two faces).
        at_node = k < 0
        if np.any(at_node):
            best = np.full(at_node.sum(), -1.0)
            kk = np.full(at_node.sum(), 0, dtype=np.int64)
            for m, (x0, y0, x1, y1) in enumerate(pair.segments):
                near = _distance_to_segment(bx[at_node], by[at_node], x0, y0, x1, y1) < ON_PLATE
                # The arm runs against the normal of a face the node is outside of;
                # a thin plate's normal is oriented later, so its sign is free.
                ndote = float(normals[m if len(normals) > 1 else 0] @ np.array([ex, ey]))
                ndote = -ndote if pair.thickness > 0 else abs(ndote)
                score = np.where(near, ndote, -1.0)
                better = score > best
                best[better] = score[better]
                kk[better] = m
            k = k.copy()
            k[at_node] = kk
        n = normals[k if len(normals) > 1 else np.zeros_like(k)]
        if pair.thickness == 0.0:
            # Orient towards the node: n . (P - B) > 0, i.e. n . e < 0.
            flip = (n[:, 0] * ex + n[:, 1] * ey) > 0.0
            n = np.where(flip[:, None], -n, n)
        nex = n[:, 0] * ex + n[:, 1] * ey
        tau = np.stack([-n[:, 1], n[:, 0]], axis=1)
        tex = tau[:, 0] * ex + tau[:, 1] * ey
        gx, gy = (0.0, 1.0) if axis == 0 else (1.0, 0.0)
        ne[d][i, j] = nex
        te[d][i, j] = tex
        bpt[d] = (bx, by, n[:, 0], n[:, 1])
        tg[d][i, j] = tau[:, 0] * gx + tau[:, 1] * gy
    # Arms from a thin plate's end node along the slit (to its neighbour on the plate):
    # the cell keeps its half-way face, and with n . e = 0 the arm's derivative is the
    # opposite arm's one-sided difference (no curvature along the slit at the tip). A
    # zero flux instead, the singular solution's leading behaviour, made the force
    # converge erratically (measured).
    along = {d: neumann[d] & (np.abs(ne[d]) < 1e-12) for d in "EWNS"}

    face = {}
    for d in "EWNS":
        face[d] = np.where(regular[d] | along[d], 0.5 * length[d], a[d])
    face["S"] = np.where(mirror, 0.0, face["S"])
    width = {0: face["E"] + face["W"], 1: face["N"] + face["S"]}

    c = {d: np.zeros((nx, ny)) for d in "EWNS"}
    cC = np.zeros((nx, ny))
    b = np.zeros((nx, ny))
    with np.errstate(divide="ignore", invalid="ignore"):
        for d, axis, sgn in _ARMS:
            c[d] = np.where(regular[d], 1.0 / (length[d] * width[axis]), 0.0)
            cC += c[d]
        for d, axis, sgn in _ARMS:
            w = width[axis]
            nm = neumann[d]
            i, j = np.nonzero(nm)
            if i.size == 0:
                continue
            bx, by, nnx, nny = bpt[d]
            b[i, j] += -s_of(bx, by, nnx, nny) * ne[d][i, j] / w[i, j]
            # Along e, from the opposite arm: (tau . e)^2 (u_P - u_opp) / h_opp.
            o = _OPPOSITE[d]
            use = regular[o][i, j]
            io, jo = i[use], j[use]
            k2 = te[d][io, jo] ** 2 / (length[o][io, jo] * w[io, jo])
            cC[io, jo] -= k2
            c[o][io, jo] -= k2
            # Across e, from the side g with (tau . e)(tau . g) > 0.
            plus, minus = _ACROSS[d]
            k = te[d][i, j] * tg[d][i, j]
            g_plus = k > 0.0
            for g, pick, kg in ((plus, g_plus, k), (minus, ~g_plus, -k)):
                use = pick & regular[g][i, j] & (kg > 0.0)
                ig, jg = i[use], j[use]
                kk = kg[use] / (length[g][ig, jg] * w[ig, jg])
                cC[ig, jg] += kk
                c[g][ig, jg] += kk
    # The ends of a thin plate: the slit's piece inside the dual cell, both faces.
    ex, ey = pair.direction
    for (i, j), sign in zip(tips, (1.0, -1.0)):
        if not act[i, j]:
            continue
        box = (x[i] - 0.5 * (x[i] - x[i - 1]), x[i] + 0.5 * (x[i + 1] - x[i]),
               y[j] - (0.5 * (y[j] - y[j - 1]) if j > 0 else 0.0), y[j] + 0.5 * (y[j + 1] - y[j]))
        ell = _slit_length_in_box((x[i], y[j]), (sign * ex, sign * ey), pair.length, box)
        area = (box[1] - box[0]) * (box[3] - box[2])
        px, py = np.array([x[i]]), np.array([y[j]])
        nnx, nny = pair.normal
        both = (s_of(px, py, np.array([nnx]), np.array([nny]))[0]
                + s_of(px, py, np.array([-nnx]), np.array([-nny]))[0])
        b[i, j] += float(both) * ell / area
    # Fold couplings to fixed neighbours (the outer boundary) into b.
    _fold_fixed(c, b, active, fixed)
    for arr in (c["E"], c["W"], c["N"], c["S"], cC, b):
        arr[~act] = 0.0
    cC[~act] = 1.0
    # Cut fractions as the transfers and plots see them: 0 where an arm meets the plate.
    tf = {d: np.where(neumann[d], np.minimum(t[d], 1.0 - 1e-12), 1.0) for d in "EWNS"}
    level = Level(wx=_interpolation_weights(x), wy=_interpolation_weights(y),
                  vx=_dual_widths(x), vy=_dual_widths(y), h=h, x=x, y=y,
                  cE=c["E"], cW=c["W"], cN=c["N"], cS=c["S"], cC=cC, b=b, active=active,
                  fixed=fixed, on_plate=on, tE=tf["E"], tW=tf["W"], tN=tf["N"], tS=tf["S"])
    level.volume_ratio = np.where(act, width[0] * width[1]
                                  / (level.vx[:, None] * level.vy[None, :]), 1.0)
    level.neumann = _neumann_arms(x, y, neumann, along, a, ne, te, tg, bpt, regular, length,
                                  width, s_of, step, on)
    return level


def _neumann_arms(x, y, neumann, along, a, ne, te, tg, bpt, regular, length, width, s_of,
                  step, on):
    nx, ny = x.size, y.size
    parts = []
    for d, axis, sgn in _ARMS:
        nm = neumann[d] & ~along[d]
        i, j = np.nonzero(nm)
        if i.size == 0:
            continue
        sel = ~along[d][neumann[d]]
        bx, by, nnx, nny = (v[sel] for v in bpt[d])
        o = _OPPOSITE[d]
        so = step[o]
        has_opp = regular[o][i, j]
        opp = np.where(has_opp, (i + so[0]) * ny + (j + so[1]), -1)
        h_opp = length[o][i, j]
        c_opp = np.where(has_opp, te[d][i, j] ** 2 / h_opp, 0.0)
        plus, minus = _ACROSS[d]
        k = te[d][i, j] * tg[d][i, j]
        across = np.full(i.size, -1, dtype=np.int64)
        c_acr = np.zeros(i.size)
        for g, kg in ((plus, k), (minus, -k)):
            use = (kg > 0.0) & regular[g][i, j]
            sg = step[g]
            across[use] = (i[use] + sg[0]) * ny + (j[use] + sg[1])
            c_acr[use] = kg[use] / length[g][i[use], j[use]]
        sx, sy = step[d]
        ends = on[np.clip(i + sx, 0, nx - 1), np.clip(j + sy, 0, ny - 1)] & (a[d][i, j] >= length[d][i, j] * (1 - 1e-9))
        on_node = np.where(ends, (i + sx) * ny + (j + sy), -1)
        s_here = s_of(bx, by, nnx, nny)
        ex, ey = (float(sgn), 0.0) if axis == 0 else (0.0, float(sgn))
        parts.append(dict(i=i, j=j, bx=bx, by=by, a=a[d][i, j],
                          d0=-s_here * ne[d][i, j], c_opp=c_opp, opp=opp,
                          c_across=c_acr, across=across, width=width[axis][i, j],
                          on_node=on_node, _h_opp=h_opp, s=s_here, nx=nnx, ny=nny,
                          ex=np.full(i.size, ex), ey=np.full(i.size, ey),
                          length=length[d][i, j].copy()))
    if not parts:
        empty = np.zeros(0)
        return NeumannArms(*(empty,) * 12, _h_opp=empty, s=empty, nx=empty, ny=empty,
                           ex=empty, ey=empty, length=empty)
    cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    return NeumannArms(**cat)


# Offsets of the nodes a second-order boundary derivative is fitted to, in the order
# of `pbgrid._kernels.fit` (p = (di + 2) * 5 + (dj + 2)).
_FIT = [(di, dj) for di in range(-2, 3) for dj in range(-2, 3)]
# The distance (in cells) from a thick plate's corner inside which the low-order
# derivative is kept (the field is singular there). A thin plate's tips instead get the
# fit up to the tip: their net charge error is removed by `_tip_singular_correction`,
# and the fit's smaller local errors converge earlier (measured: the low-order zone at
# the tips made 90 deg give 7.42, 7.43, 7.354, 7.352 at h 1/8..1/64, the fit 7.262,
# 7.322, 7.345, 7.349, limit ~7.351).
_FIT_CORNER = 2.0


def _second_order_correction(pair: PlatePair, x, y, active, arms: NeumannArms):
    """The defect that makes the Neumann arms second order, as a sparse map.

    The five-point arm derivative d (see the section comment) is first order where the
    plate is inclined to the grid. Here d is instead taken from a weighted least-squares
    quadratic through the nodes of the 5 x 5 block around the arm's node that lie on its
    side of the plate, with grad u . n = -s imposed exactly at the plate point. The
    operator with that derivative is A_2(u) = A(u) + C u + c0, the operator every
    multigrid kernel wrapper applies (`pbgrid.multigrid`). Returns None when no arm needs it (plates
    aligned with the grid, where the two derivatives agree).
    Returns the rows' `ExtraCouplings`.
    """
    from scipy import sparse

    nx, ny = x.size, y.size
    te = arms.ex * (-arms.ny) + arms.ey * arms.nx           # tau . e, tau = (-n_y, n_x)
    hloc = arms.length
    corners = pair.corners
    near_corner = np.zeros(arms.i.size, dtype=bool)
    fit_corner = _FIT_CORNER if pair.thickness > 0.0 else 0.0
    for cx, cy in corners:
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
                         arms.nx[k], arms.ny[k], hloc[k], G, ok)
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
    used, at = np.unique(rows, return_inverse=True)
    compact = sparse.csr_matrix((np.concatenate(vals), (at, np.concatenate(cols))),
                                shape=(used.size, nx * ny))
    compact.sum_duplicates()
    compact.sort_indices()
    return ExtraCouplings(rows=used.astype(np.int64), matrix=compact, c0=c0[used])


@dataclass
class ExtraCouplings:
    """Couplings beyond the five-point stencil on some rows: the equation of node
    rows[k] (flat index) gains (matrix @ u.ravel())[k] + c0[k]."""

    rows: np.ndarray
    matrix: object          # scipy.sparse.csr_matrix, len(rows) x nodes
    c0: np.ndarray

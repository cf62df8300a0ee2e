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

__all__ = ["Level", "Box", "make_box", "build_levels"]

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

    hx: float
    hy: float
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

    @property
    def shape(self) -> tuple[int, int]:
        return self.cC.shape

    @property
    def h(self) -> float:
        """The x spacing; hy / hx is the same on every level and every refinement."""
        return self.hx

    @property
    def unknowns(self) -> int:
        return int(self.active.sum())


@dataclass(frozen=True)
class Box:
    """The half domain [x0, x0 + nx_cells Hx] x [0, ny_cells Hy], Hx, Hy the coarsest spacings."""

    x0: float
    coarse_hx: float
    coarse_hy: float
    nx_cells: int   # on the coarsest level
    ny_cells: int

    @property
    def x1(self) -> float:
        return self.x0 + self.nx_cells * self.coarse_hx

    @property
    def y1(self) -> float:
        return self.ny_cells * self.coarse_hy

    def nodes(self, hx: float, hy: float) -> tuple[int, int]:
        return (self.nx_cells * int(round(self.coarse_hx / hx)) + 1,
                self.ny_cells * int(round(self.coarse_hy / hy)) + 1)


def coarsest_spacing_limit(pair: PlatePair) -> float:
    """Largest coarsest-level spacing that still sees the plate as a plate.

    A plate shorter than two cells could fall between grid lines and vanish from a coarse
    level, which stalls multigrid; a thick plate must span a cell across its thickness or
    be thin enough that its cut distances describe it.
    """
    return min(1.0, pair.length / 2.0)


def aligned_spacings(pair: PlatePair, spacing: float, multiple: int = 1) -> tuple[float, float]:
    """Spacings (hx, hy) <= about ``spacing`` that put both plate ends on grid lines.

    hy divides gap/2, so the near end (0, gap/2) is a node; hx divides the plate's
    x-extent L cos(angle/2), so the far end lies on a vertical grid line, where the cut
    distances see it exactly. With an end between grid lines the unresolved piece of
    plate (up to one cell) changes the force by an irregular O(h) amount from grid to
    grid, which spoils extrapolation. hx is chosen as close to hy as that allows.
    With ``multiple`` = 2**k the ends stay on grid lines after k coarsenings too.
    """
    half_gap = pair.gap / 2.0
    hy = half_gap / (multiple * max(1, math.ceil(half_gap / (spacing * multiple) - 1e-9)))
    extent = pair.length * pair.direction[0]
    cells = multiple * max(1, round(extent / (hy * multiple)))
    hx = extent / cells if extent >= hy * multiple else hy
    return hx, hy


def make_box(pair: PlatePair, spacing, margin: float = DEFAULT_MARGIN) -> tuple[Box, int, tuple]:
    """Box around plate 1, number of coarsenings and the finest (hx, hy).

    ``spacing`` is a nominal spacing (see `aligned_spacings`) or an exact (hx, hy). The
    coarsest spacings are (hx, hy) * 2**k with the largest k that keeps both below
    `coarsest_spacing_limit`, so halving the spacings keeps the box and adds a level.
    """
    hx, hy = (aligned_spacings(pair, spacing) if np.ndim(spacing) == 0
              else (float(spacing[0]), float(spacing[1])))
    hmax = coarsest_spacing_limit(pair)
    # 1.25: aligned spacings may exceed the nominal one by a little.
    k = max(0, int(math.floor(math.log2(1.25 * hmax / max(hx, hy)))))
    Hx, Hy = hx * 2 ** k, hy * 2 ** k
    xmin, xmax, _, ymax = pair.bounds
    ix0 = math.floor((xmin - margin) / Hx)
    ix1 = math.ceil((xmax + margin) / Hx)
    iy1 = math.ceil((ymax + margin) / Hy)
    box = Box(x0=ix0 * Hx, coarse_hx=Hx, coarse_hy=Hy, nx_cells=ix1 - ix0, ny_cells=iy1)
    return box, k, (hx, hy)


def _cuts(pair: PlatePair, x: np.ndarray, y: np.ndarray):
    """Cut fractions of the four edges at every node, and the on/inside-plate mask.

    Returns tE, tW, tN, tS (1 where the edge to the neighbour does not meet the plate,
    else the fraction of h to the first crossing) and a boolean mask of nodes on or
    inside the plate.
    """
    hx, hy = x[1] - x[0], y[1] - y[0]
    nx, ny = x.size, y.size
    X, Y = np.meshgrid(x, y, indexing="ij")
    tE = np.ones((nx, ny)); tW = np.ones((nx, ny))
    tN = np.ones((nx, ny)); tS = np.ones((nx, ny))
    on = np.zeros((nx, ny), dtype=bool)
    for x0, y0, x1, y1 in pair.segments:
        on |= _distance_to_segment(X, Y, x0, y0, x1, y1) < ON_PLATE
        # Rows y = y_j (arrays viewed as [j, i]) and columns x = x_i ([i, j]).
        _cut_lines(y, x, hx, (y0, y1), (x0, x1), tE.T, tW.T)
        _cut_lines(x, y, hy, (x0, x1), (y0, y1), tN, tS)
    if pair.thickness > 0:
        on |= _inside(pair.corners, X, Y)
    return tE, tW, tN, tS, on


def _cut_lines(lines, along, h, across_ends, along_ends, t_plus, t_minus):
    """Record where grid lines ``lines[l]`` cross one segment.

    ``across_ends``/``along_ends`` are the segment's end coordinates across and along the
    lines; ``t_plus[l, k]`` is the cut fraction of the edge from node k towards k + 1,
    ``t_minus[l, k]`` that of the edge towards k - 1. Only the nearest crossing is kept.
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
        k = int(math.floor((lo - along[0]) / h))
        for kk in (k - 1, k):
            if 0 <= kk < n - 1:
                d = lo - along[kk]
                if ON_PLATE <= d <= h:
                    t_plus[l, kk] = min(t_plus[l, kk], d / h)
        k = int(math.floor((hi - along[0]) / h))
        for kk in (k + 1, k + 2):
            if 0 < kk < n:
                d = along[kk] - hi
                if ON_PLATE <= d <= h:
                    t_minus[l, kk] = min(t_minus[l, kk], d / h)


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


def build_level(pair: PlatePair, box: Box, hx: float, hy: float, plate_value,
                outer_value=None) -> Level:
    """Rediscretise the operator on the grid of spacings (hx, hy) inside ``box``.

    ``plate_value`` is the Dirichlet value on the plate: a number, or a callable g(x, y)
    of arrays (used by manufactured-solution tests). ``outer_value`` is a callable for
    the far boundary, default 0.
    """
    nx, ny = box.nodes(hx, hy)
    x = box.x0 + hx * np.arange(nx)
    y = hy * np.arange(ny)
    tE, tW, tN, tS, on = _cuts(pair, x, y)
    active = np.ones((nx, ny), dtype=np.uint8)
    active[0, :] = active[-1, :] = 0
    active[:, -1] = 0
    active[on] = 0
    X, Y = np.meshgrid(x, y, indexing="ij")
    g = plate_value if callable(plate_value) else (lambda xx, yy: np.full(np.shape(xx), float(plate_value)))
    fixed = np.zeros((nx, ny))
    if outer_value is not None:
        fixed[active == 0] = outer_value(X[active == 0], Y[active == 0])
    fixed[on] = g(X[on], Y[on])
    # The mirror image of the north arm on the mid-plane row.
    tS[:, 0] = tN[:, 0]

    hE, hW, hN, hS = tE * hx, tW * hx, tN * hy, tS * hy
    cE = 2.0 / (hE * (hE + hW)); cW = 2.0 / (hW * (hE + hW))
    cN = 2.0 / (hN * (hN + hS)); cS = 2.0 / (hS * (hN + hS))
    cC = cE + cW + cN + cS
    # Mid-plane: u_S = u_N, so the south weight joins the north one.
    cN[:, 0] += cS[:, 0]
    cS[:, 0] = 0.0
    b = np.zeros((nx, ny))
    arms = ((cE, tE, (-1, 0), (1, 0)), (cW, tW, (1, 0), (-1, 0)),
            (cN, tN, (0, -1), (0, 1)), (cS, tS, (0, 1), (0, -1)))
    for c, t, shift, (dx, dy) in arms:
        # Value behind each arm: the plate where the arm is cut, else the neighbour's
        # fixed value if that neighbour is not an unknown.
        nb_fixed = np.roll(fixed, shift, axis=(0, 1))
        nb_active = np.roll(active, shift, axis=(0, 1)).astype(bool)
        cut = t < 1.0
        to_b = cut | ~nb_active
        value = nb_fixed.copy()
        value[cut] = g(X[cut] + dx * t[cut] * hx, Y[cut] + dy * t[cut] * hy)
        b += np.where(to_b, c * value, 0.0)
        c[to_b] = 0.0
    keep = active.astype(bool)
    for c in (cE, cW, cN, cS, cC, b):
        c[~keep] = 0.0
    cC[~keep] = 1.0
    windows = []
    for cx, cy in pair.corners:
        i, j = int(round((cx - box.x0) / hx)), int(round(cy / hy))
        windows.append((i - END_WINDOW, i + END_WINDOW + 1, j - END_WINDOW, j + END_WINDOW + 1))
    return Level(hx=hx, hy=hy, x=x, y=y, cE=cE, cW=cW, cN=cN, cS=cS, cC=cC, b=b, active=active,
                 fixed=fixed, on_plate=on, tE=tE, tW=tW, tN=tN, tS=tS,
                 end_windows=np.array(windows, dtype=np.int64))


def build_levels(pair: PlatePair, plate_value, spacing,
                 margin: float = DEFAULT_MARGIN, outer_value=None) -> list[Level]:
    """Finest-first list of levels, each with the plate rediscretised on it.

    ``spacing``: nominal (aligned to the plate ends, see `aligned_spacings`) or (hx, hy).
    """
    box, k, (hx, hy) = make_box(pair, spacing, margin)
    return [build_level(pair, box, hx * 2 ** m, hy * 2 ** m, plate_value, outer_value)
            for m in range(k + 1)]

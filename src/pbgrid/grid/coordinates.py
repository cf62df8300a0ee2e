"""Grid lines: a tensor-product grid graded towards the plate, and its refinement.

Cells are sized by a target spacing function of position, independent of the nominal
spacing h except through h itself, so the grids for h and h/2 are refinements of one
mapping. The plate's corners are grid lines (a plate end between lines changes the local
pattern around that singular point from one refinement to the next, and the force then
converges erratically); corners where the field is singular can be graded to cells ~h^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from ..geometry import PlatePair
from ..settings import NUMERICS
from .crop import clipped_outline

__all__ = ["Coordinates", "LineFoci", "make_coordinates", "line_foci", "coarsest_spacing_limit",
           "corner_graded"]


@dataclass(frozen=True)
class Coordinates:
    """Finest-level grid lines of a tensor-product grid and its number of coarsenings.

    The plate ends' coordinates are grid lines; cells are graded from the plate ends and
    the gap outwards (see `make_coordinates`). Level m takes every 2**m-th line, so ``h``
    (the nominal spacing) doubles exactly from level to level; `refined` bisects every
    cell, so a refinement ladder is self-similar and keeps the ends on nodes. Corner-graded
    grids are the exception (`corner_graded`): those cells shrink like h^2, so `refined`
    rebuilds the grid for h/2 (``nested`` is False and a ladder is solved grid by grid).
    """

    x: np.ndarray
    y: np.ndarray
    h: float
    coarsenings: int
    # Corner-graded grids: remake(h, fine) builds the grid for spacing h; `refined` then
    # rebuilds instead of bisecting (the grid is not self-similar).
    remake: object = field(default=None, repr=False, compare=False)
    fine_ratio: float = field(default=1.0, repr=False, compare=False)
    # The height the box was cropped at (`make_coordinates`' ``top``), or None.
    top: float | None = field(default=None, repr=False, compare=False)

    @property
    def cropped(self) -> bool:
        """True when the box was cropped above the plate (`make_coordinates`' ``top``)."""
        return self.top is not None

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
        return Coordinates(_halved(self.x), _halved(self.y), self.h / 2.0,
                           self.coarsenings + 1, top=self.top)

    @property
    def nodes(self) -> int:
        return self.x.size * self.y.size


def _halved(c):
    out = np.empty(2 * c.size - 1)
    out[::2] = c
    out[1::2] = 0.5 * (c[1:] + c[:-1])
    return out


def coarsest_spacing_limit(pair: PlatePair) -> float:
    """Largest coarsest-level spacing that still sees the plate as a plate.

    A plate shorter than two cells could fall between grid lines and vanish from a coarse
    level, which stalls multigrid.
    """
    return min(1.0, pair.length / 2.0)


def corner_graded(pair: PlatePair, neumann: bool) -> bool:
    """Whether the plate's corners get cells ~h^2: the one place that decides it.

    A thick plate's convex corners always (the field is singular like r^(2/3) there and
    cells ~h spread an O(h^(4/3)) error into the force; guarded by
    tests/test_charge.py::test_thick_inclined_force_converges_at_second_order). A thin
    plate's tips (cracks, r^(1/2)) only when the plate is a Neumann boundary (constant
    charge): with the crack-tip charge correction (`pbgrid.grid.couplings`) graded tips
    make its force second order (test_thin_inclined_force_converges_at_second_order),
    while a Dirichlet plate's thin tips stay on bisected ladders, whose a h + b h^2 error
    `pbgrid.refine.extrapolate` removes.
    """
    return pair.thickness > 0.0 or bool(neumann)


def _breaks(values, minimum):
    """Sorted distinct values, dropping any closer than ``minimum`` to the previous one."""
    out = []
    for v in sorted(values):
        if not out or v - out[-1] >= minimum:
            out.append(float(v))
    return out


def _distance(t, intervals):
    d = np.full(np.shape(t), np.inf)
    for lo, hi in intervals:
        d = np.minimum(d, np.maximum(0.0, np.maximum(lo - t, t - hi)))
    return d


def _spacing(t, h, foci, extent, far_factor=None):
    """Target cell size at coordinate(s) t: each focus interval (lo, hi, fine, rate)
    (plate ends, gap) asks for ``fine`` on it, growing by rate h per Debye length away
    from it; at most h within ``extent`` (the plate's range), and on up to ``far_factor``
    (default `Numerics.far_factor`) times h outside it."""
    far_factor = NUMERICS.far_factor if far_factor is None else far_factor
    t = np.asarray(t, dtype=float)
    g = np.ones(np.shape(t))
    for lo, hi, fine, rate in foci:
        g = np.minimum(g, fine / h + rate * _distance(t, [(lo, hi)]))
    lo, hi = extent
    far = _distance(t, [(lo - NUMERICS.far_start, hi + NUMERICS.far_start)])
    return h * np.minimum(far_factor, g + NUMERICS.grading * far)


def _spacing_at(t, h, foci, extent, far_factor):
    """`_spacing` at one coordinate in Python floats (the margins step outwards one cell
    at a time, thousands of calls per grid, where numpy's per-call cost dominated), with
    the same operations in the same order, so the same bits."""
    g = 1.0
    for lo, hi, fine, rate in foci:
        g = min(g, fine / h + rate * max(0.0, max(lo - t, t - hi)))
    lo, hi = extent
    far = max(0.0, max((lo - NUMERICS.far_start) - t, t - (hi + NUMERICS.far_start)))
    return h * min(far_factor, g + NUMERICS.grading * far)


def _samples(a, b, h, foci):
    """Points on [a, b] at which `_lines` integrates 1 / spacing: n =
    `Numerics.samples_per_cell` per target cell. Away from the foci cells are about h;
    next to a focus (lo, hi, fine, rate) they are ``fine`` and grow by rate h per Debye
    length, so the points there step geometrically, d_(k+1) = d_k + (fine + rate h d_k)
    / n, until the cells reach h. A focus with cells ~h^2 then costs about n ln(h / fine)
    / (rate h) points, not the n (b - a) / fine of uniform sampling (which took minutes
    for screening-limited cells at h 1/128)."""
    n = NUMERICS.samples_per_cell
    pts = [np.linspace(a, b, n * max(1, int(math.ceil((b - a) / h))) + 1)]
    for lo, hi, fine, rate in foci:
        if hi > lo:
            pts.append(np.linspace(lo, hi, n * max(1, int(math.ceil((hi - lo) / fine))) + 1))
        if fine < h:
            q = rate * h / n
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
    t = float(start)
    far_factor = NUMERICS.far_factor if far_factor is None else far_factor
    while abs(t - start) < length:
        t = t + direction * _spacing_at(t, h, foci, extent, far_factor)
        out.append(t)
    return np.array(out)


def _padded(lines, at_least, both_ends):
    """Repeat the end cells until the cell count is a multiple of ``at_least`` (equally at
    both ends if asked, so a symmetric plate keeps a symmetric box)."""
    n = lines.size - 1
    if both_ends:
        extra = ((-n) % at_least) // 2 if n % 2 == 0 else 0
        lo, hi = lines[1] - lines[0], lines[-1] - lines[-2]
        lines = np.concatenate([lines[0] - lo * np.arange(extra, 0, -1), lines,
                                lines[-1] + hi * np.arange(1, extra + 1)])
    extra = (-(lines.size - 1)) % at_least
    step = lines[-1] - lines[-2]
    return np.concatenate([lines, lines[-1] + step * np.arange(1, extra + 1)])


@dataclass(frozen=True)
class LineFoci:
    """Where `make_coordinates` puts fine cells, for nominal spacing ``h``.

    ``bx``, ``by`` must be grid lines (the plate's corners, and the mid-plane); each focus
    (lo, hi, cell, rate) in ``foci_x``, ``foci_y`` asks for cells ``cell`` on [lo, hi],
    growing by rate * h per Debye length away from it (`_spacing`), within the plate's
    ``extent_x``, ``extent_y``. ``graded`` is True for corner-graded grids. Shared with
    `pbgrid.budget`, which counts the lines without building them.
    """

    h: float
    fine: float
    corner_fine: float
    graded: bool
    bx: list
    by: list
    foci_x: list
    foci_y: list
    extent_x: tuple
    extent_y: tuple


def line_foci(pair: PlatePair, spacing: float, fine: float | None = None,
              corner_fine: float | None = None, neumann: bool = False,
              top: float | None = None) -> LineFoci:
    """The cell sizes and foci of `make_coordinates` (same arguments; ``top`` a crop height
    below the plate's highest point, or None)."""
    h = float(spacing)
    fine = h * min(1.0, 2.0 * pair.gap) if fine is None else min(h, float(fine))
    graded = corner_fine is None and corner_graded(pair, neumann)
    if graded:
        corner_fine = fine * min(1.0, h / NUMERICS.corner_length)
    elif corner_fine is None:
        corner_fine = fine
    corner_fine = min(fine, float(corner_fine))
    corners = outline = pair.corners
    if top is not None:
        top = float(top)
        outline = clipped_outline(pair, top)
        corners = corners[corners[:, 1] < top]
    half = 0.5 * corner_fine
    bx = _breaks(outline[:, 0], half)
    # The mid-plane and the near end's height always; higher corners if not too close.
    by = [0.0] + _breaks(corners[:, 1], half)
    if top is not None:
        by = [v for v in by if v < top - half] + [top]
    grading = NUMERICS.grading
    rate = NUMERICS.corner_grading if corner_fine < fine else grading
    ends_x = [(v, v, fine, grading) for v in corners[:, 0]]
    ends_y = [(v, v, fine, grading) for v in corners[:, 1]]
    foci_x = ends_x + [(v, v, corner_fine, rate) for v in corners[:, 0]]
    foci_y = ([(0.0, pair.gap / 2.0, fine, grading)] + ends_y
              + [(v, v, corner_fine, rate) for v in corners[:, 1]])
    return LineFoci(h=h, fine=fine, corner_fine=corner_fine, graded=graded, bx=bx, by=by,
                    foci_x=foci_x, foci_y=foci_y, extent_x=(bx[0], bx[-1]),
                    extent_y=(0.0, by[-1]))


def make_coordinates(pair: PlatePair, spacing: float, margin: float = NUMERICS.margin,
                     fine: float | None = None, far_factor: float = NUMERICS.far_factor,
                     corner_fine: float | None = None, neumann: bool = False,
                     top: float | None = None) -> Coordinates:
    """Grid lines through the plate's ends, about ``spacing`` apart, ``margin`` around it.

    The near end (0, gap/2) becomes a node and so does the far end (where it is more
    than a cell away from the near end's lines). With an end between grid lines the
    local grid pattern around that singular point changes irregularly from one
    refinement to the next, and so does the O(h) error it spreads (the force then
    converges erratically and cannot be extrapolated); with the ends on nodes the
    pattern is self-similar and the error is a clean a h + b h^2 (see
    `pbgrid.refine.extrapolate`); refine with `Coordinates.refined` to keep it so.

    ``fine`` is the cell size across the gap and at the plate ends, by default
    spacing * min(1, 2 gap) (so that refining ``spacing`` refines everything alike);
    from there cells grow (`Numerics.grading`) up to ``spacing``, and beyond the plate's
    extent up to ``far_factor`` times it; ``fine`` = ``spacing`` and ``far_factor`` = 1
    give a uniform grid. A small gap thus costs rows and columns near it, not a fine grid
    everywhere. Corners that `corner_graded` picks (a thick plate's; a thin plate's tips
    when ``neumann``, the plate being a constant-charge boundary) get cells of
    ``corner_fine``, by default fine * min(1, spacing / `Numerics.corner_length`),
    growing by `Numerics.corner_grading` spacing per Debye length; all corners are then
    grid lines.

    ``top`` crops the box at that height when the plate reaches above it
    (`pbgrid.grid.crop.crop_height`): the box ends there (padded up to a whole
    coarsest cell) instead of ``margin`` above the plate, the corners above it are no
    longer grid lines or foci, and the levels built on these coordinates hold the cut
    part's potential on the frame it faces (`pbgrid.grid.crop.crop_boundary`).

    Examples
    --------
    >>> import pbgrid
    >>> c = make_coordinates(pbgrid.PlatePair(2.0, 1.0), 0.125)
    >>> c.nested, c.coarsenings, bool(abs(c.y - 0.5).min() == 0.0)
    (True, 3, True)
    """
    if top is not None and pair.bounds[3] <= top:
        top = None
    foci = line_foci(pair, spacing, fine, corner_fine, neumann, top)
    h, fine, graded = foci.h, foci.fine, foci.graded
    hmax = coarsest_spacing_limit(pair)
    # Aligned pieces may have cells a little larger than h, hence 1.25.
    k = max(0, int(math.floor(math.log2(1.25 * hmax / h))))
    bx, by, foci_x, foci_y = foci.bx, foci.by, foci.foci_x, foci.foci_y
    extent_x, extent_y = foci.extent_x, foci.extent_y
    inner_x = _lines(bx, h, foci_x, extent_x, far_factor)
    inner_y = _lines(by, h, foci_y, extent_y, far_factor)
    block = 2 ** k
    left = _margin_lines(inner_x[0], -1.0, margin, h, foci_x, extent_x, far_factor)[::-1]
    right = _margin_lines(inner_x[-1], 1.0, margin, h, foci_x, extent_x, far_factor)
    x = _padded(np.concatenate([left, inner_x, right]), block, both_ends=True)
    above = (np.zeros(0) if top is not None else
             _margin_lines(inner_y[-1], 1.0, margin, h, foci_y, extent_y, far_factor))
    y = _padded(np.concatenate([inner_y, above]), block, both_ends=False)
    remake = (partial(make_coordinates, pair, margin=margin, far_factor=far_factor,
                      neumann=neumann, top=top) if graded else None)
    return Coordinates(x=x, y=y, h=h, coarsenings=k, remake=remake, fine_ratio=fine / h,
                       top=top)

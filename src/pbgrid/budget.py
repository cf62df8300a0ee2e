"""What a solve or a force ladder will cost, from the geometry, before any grid exists.

`make_coordinates` builds the grid lines by integrating 1 / (target cell size) along each
axis at about 64 samples per cell, so asking it about a plate a million Debye lengths long
(or a screening length of 1e-9 across a whole gap) already exhausts the memory. Here the
same integral is taken on a few thousand points placed geometrically around each focus
of fine cells (`pbgrid.grid.coordinates.line_foci`), which counts the lines of any input to about a
per cent in well under a second; the node count is the product of the two axes' counts.

Memory is that count times the bytes per node of a solve's hierarchy (all levels, the
multigrid workspace and the acceleration's history), measured with tracemalloc on the
finest grid's node count (`BYTES_PER_NODE`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _validate as V
from .geometry import ConstantCharge, PlatePair
from .settings import NUMERICS

__all__ = ["BudgetError", "Estimate", "count_lines", "solve_estimate", "ladder_start",
           "ladder_fine", "ladder_plan", "ladder_estimate", "check_budget", "check_ladder",
           "DEFAULT_MAX_UNKNOWNS", "BYTES_PER_NODE"]

# Largest finest grid (nodes) by default: about 4.5 GB for a solve's hierarchy.
DEFAULT_MAX_UNKNOWNS = NUMERICS.max_unknowns
# Peak bytes (tracemalloc) per node of the finest grid, for a solve (levels, multigrid
# workspace, acceleration): 282-284 at constant potential (L 10, D 1, parallel and
# 30 degrees, 93k to 1.5M nodes), 294-295 at constant charge (thin 30 degrees, thick);
# compute_force's whole ladder peaks at 287-290 per node of its finest grid (its coarser
# solutions are small beside it). Add about 300 MB for the interpreter and numba.
BYTES_PER_NODE = 300


class BudgetError(ValueError):
    """A computation that would need more grid nodes than allowed (raised before any
    grid is built)."""


@dataclass(frozen=True)
class Estimate:
    """Nodes of the finest grid a computation needs, and its peak memory in bytes."""

    nodes: float
    bytes: float
    what: str

    def __str__(self) -> str:
        return f"{self.what}: about {self.nodes:.3g} grid nodes, {_gb(self.bytes)}"


def _gb(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB" if nbytes < 2**50 else f"{nbytes / 2**50:.3g} PiB"


def _axis_count(lo: float, hi: float, h: float, foci, extent, far_factor: float) -> float:
    """Cells on [lo, hi]: the integral of 1 / `pbgrid.grid.coordinates._spacing` (what
    `_lines` turns into lines), on points that step geometrically away from every focus."""
    from .grid.coordinates import _spacing

    span = hi - lo
    if not math.isfinite(1e4 * span / min([h] + [cell for _, _, cell, _ in foci])):
        return math.inf     # an absurd size: the budget refuses it
    pts = [np.linspace(lo, hi, 1001)]
    for a, b, cell, _rate in foci:
        # Steps of at most 20 % in the distance: the cell size, fine + rate h d, is
        # integrated to about 1 %.
        n = max(2, math.ceil(math.log(max(10.0, 1e4 * span / cell)) / math.log(1.2)))
        d = cell * np.geomspace(1e-3, max(1e-3, 10.0 * span / cell), n)
        pts.append(np.array([a, b]))
        pts.extend([a - d, b + d])
    for e in extent:
        pts.append(np.array([e - NUMERICS.far_start, e + NUMERICS.far_start]))
    t = np.unique(np.concatenate(pts))
    t = t[(t >= lo) & (t <= hi)]
    inv = 1.0 / _spacing(t, h, foci, extent, far_factor)
    return float(np.sum(0.5 * (inv[1:] + inv[:-1]) * np.diff(t)))


def count_lines(pair: PlatePair, spacing: float, margin: float | None = None,
                fine: float | None = None, neumann: bool = False) -> tuple[float, float]:
    """Estimated numbers of grid lines (x, y) of `make_coordinates` with these arguments.

    Examples
    --------
    >>> import pbgrid
    >>> from pbgrid.grid import make_coordinates
    >>> pair = pbgrid.PlatePair(10.0, 1.0, 30.0)
    >>> nx, ny = count_lines(pair, 0.125)
    >>> c = make_coordinates(pair, 0.125)
    >>> abs(nx / c.x.size - 1) < 0.05 and abs(ny / c.y.size - 1) < 0.05
    True
    """
    from .grid.coordinates import coarsest_spacing_limit, line_foci

    margin = NUMERICS.margin if margin is None else margin
    far_factor = NUMERICS.far_factor
    f = line_foci(pair, spacing, fine, None, neumann)
    (x0, x1), (_, y1) = f.extent_x, f.extent_y
    # The cell counts are padded to a multiple of 2^k for k coarsenings, as
    # make_coordinates does (1.25: its allowance for aligned pieces).
    # An absurd size (a length of 1e305, a spacing of 1e-320) counts as infinite lines,
    # which the budget then refuses, rather than overflowing here.
    with np.errstate(over="ignore", invalid="ignore"):
        levels = math.log2(1.25 * coarsest_spacing_limit(pair) / f.h)
        if not math.isfinite(levels):
            return math.inf, math.inf
        block = 2.0 ** min(max(0, math.floor(levels)), 64)
        counts = (_axis_count(x0 - margin, x1 + margin, f.h, f.foci_x, f.extent_x,
                              far_factor),
                  _axis_count(0.0, y1 + margin, f.h, f.foci_y, f.extent_y, far_factor))
    nx, ny = (math.ceil(c / block) * block + 1.0 if math.isfinite(c) else math.inf
              for c in counts)
    return nx, ny


def ladder_fine(pair: PlatePair, surface, h: float) -> float:
    """The cells that `compute_force`'s coarsest grid gives the gap and the plate ends:
    1 / `Numerics.ladder_gap_cells` of the gap, and at most `Numerics.ladder_screening`
    times 1 / sqrt(cosh u) (u the isolated plate's potential; cosh is finite, surfaces
    are validated to |u| <= 700)."""
    return min(h, pair.gap / NUMERICS.ladder_gap_cells,
               NUMERICS.ladder_screening / math.sqrt(math.cosh(surface.isolated_potential)))


def ladder_start(pair: PlatePair, surface) -> tuple[float, float]:
    """(h, fine): the coarsest spacing of `compute_force`'s ladder
    (`pbgrid.refine.default_start_spacing`) and its cells across the gap and at the
    plate ends (`ladder_fine`)."""
    from .refine import default_start_spacing

    h = default_start_spacing(pair)
    return h, ladder_fine(pair, surface, h)


def solve_estimate(pair: PlatePair, surface, spacing: float | None = None,
                   margin: float | None = None, fine: float | None = None) -> Estimate:
    """The grid of one `pbgrid.solve` (default spacing as `solve`'s)."""
    from .solver import default_spacing

    h = default_spacing(pair) if spacing is None else spacing
    nx, ny = count_lines(pair, h, margin, fine, isinstance(surface, ConstantCharge))
    nodes = nx * ny
    return Estimate(nodes=nodes, bytes=nodes * BYTES_PER_NODE,
                    what=f"a solve at spacing {h:g}")


def _ladder_at(pair, surface, h, fine, margin) -> Estimate:
    last = 2.0 ** (NUMERICS.ladder_grids - 1)
    nx, ny = count_lines(pair, h / last, margin, fine / last,
                         isinstance(surface, ConstantCharge))
    nodes = nx * ny
    return Estimate(nodes=nodes, bytes=nodes * BYTES_PER_NODE,
                    what=f"compute_force's first ladder (spacing {h:g} .. {h / last:g})")


def count_ladder_nodes(pair: PlatePair, surface, h: float, fine: float,
                       margin: float | None = None) -> float:
    """Nodes of the finest of `compute_force`'s first grids from spacing ``h`` with cells
    ``fine`` at the gap and the ends, counted without building a line."""
    return _ladder_at(pair, surface, h, fine, margin).nodes


def ladder_plan(pair: PlatePair, surface, spacing: float | None = None,
                max_unknowns: float = DEFAULT_MAX_UNKNOWNS, margin: float | None = None):
    """(h, fine, Estimate): where `compute_force` starts its ladder.

    The first `Numerics.ladder_grids` grids (h .. h/8) are solved whatever the
    accuracy; if they exceed ``max_unknowns`` the start is made coarser (h and its fine
    cells doubled) up to half of `pbgrid.grid.coarsest_spacing_limit`. The Estimate is
    of the finest of them at the chosen start, or at the coarsest allowed one when none
    fits.
    """
    from .grid import coarsest_spacing_limit

    h, fine = ladder_start(pair, surface)
    if spacing is not None:
        h = spacing
        fine = ladder_fine(pair, surface, h)
    hmax = coarsest_spacing_limit(pair) / 2.0
    est = _ladder_at(pair, surface, h, fine, margin)
    while est.nodes > max_unknowns and 2.0 * h <= hmax:
        h *= 2.0
        fine = min(2.0 * fine, h)
        est = _ladder_at(pair, surface, h, fine, margin)
    return h, fine, est


def ladder_estimate(pair: PlatePair, surface, margin: float | None = None,
                    max_unknowns: float = DEFAULT_MAX_UNKNOWNS) -> Estimate:
    """The finest of `compute_force`'s first four grids at the start it would choose
    (`ladder_plan`); finer grids follow only while they fit ``max_unknowns``."""
    return ladder_plan(pair, surface, None, max_unknowns, margin)[2]


# Inputs that make a grid big, each with a value that keeps it small: the culprit is the
# one whose replacement shrinks the estimate most (the spacing only for a single solve).
_TYPICAL = {"length": 10.0, "gap": 1.0, "thickness": 0.0, "potential": 4.0,
            "spacing": 1.0 / 16.0}
# Below this ratio no single input stands out and none is named.
_CULPRIT_RATIO = 2.0


def _with(inputs: dict, name: str, value: float) -> dict:
    """The inputs (pair, surface, spacing) with one of them replaced."""
    from .geometry import ConstantPotential

    pair, surface = inputs["pair"], inputs["surface"]
    out = dict(inputs)
    if name == "spacing":
        out["spacing"] = value
    elif name == "potential":
        out["surface"] = (ConstantCharge(2.0 * math.sinh(0.5 * value))
                          if isinstance(surface, ConstantCharge) else
                          ConstantPotential(math.copysign(value, surface.value or 1.0)))
    else:
        fields = {"length": pair.length, "gap": pair.gap, "angle": pair.angle,
                  "thickness": pair.thickness, name: value}
        if name == "length":
            fields["thickness"] = min(fields["thickness"], 0.5 * value)
        out["pair"] = PlatePair(**fields)
    return out


def _value_of(inputs: dict, name: str) -> float:
    if name == "spacing":
        return inputs["spacing"]
    if name == "potential":
        return abs(inputs["surface"].isolated_potential)
    return getattr(inputs["pair"], name)


def _nodes(estimate, inputs) -> float:
    try:
        return estimate(**inputs).nodes
    except ValueError:
        return math.inf


def _culprit(estimate, inputs: dict) -> str | None:
    base = _nodes(estimate, inputs)
    best, ratio = None, _CULPRIT_RATIO
    for name, typical in _TYPICAL.items():
        if (name == "spacing") != (inputs.get("spacing") is not None) and name == "spacing":
            continue
        if _value_of(inputs, name) == typical:
            continue
        smaller = _nodes(estimate, _with(inputs, name, typical))
        if base / smaller > ratio:
            best, ratio = name, base / smaller
    return best


def _feasible(estimate, inputs: dict, name: str, limit: float) -> float | None:
    """The value of ``name`` nearest the given one (others fixed) that fits ``limit``,
    by bisection (in log; the potential linearly) towards the typical value."""
    given = _value_of(inputs, name)
    typical = 1e-3 * inputs["pair"].length if name == "thickness" else _TYPICAL[name]
    start = 0.0 if name == "thickness" else typical
    if _nodes(estimate, _with(inputs, name, start)) > limit:
        return None
    lo, hi = typical, given
    for _ in range(10):
        mid = 0.5 * (lo + hi) if name == "potential" else math.sqrt(lo * hi)
        lo, hi = (mid, hi) if _nodes(estimate, _with(inputs, name, mid)) <= limit else (lo, mid)
    return lo


_RAISE = ("raise the budget with max_unknowns (--max-unknowns on the command line) if the "
          "memory is there")


def check_budget(pair: PlatePair, surface, spacing: float | None = None,
                 max_unknowns: int = DEFAULT_MAX_UNKNOWNS, margin: float | None = None,
                 remedy: str = _RAISE, spacing_of=None) -> Estimate:
    """Refuse, before any grid is built, a computation whose grid exceeds the budget.

    With ``spacing`` the estimate is of one `pbgrid.solve`; without, of `compute_force`'s
    first ladder (`ladder_plan`), or with ``spacing_of`` of one solve at the spacing
    ``spacing_of(pair)`` (a default the user did not give, so never the one named).
    Returns the `Estimate`; raises `BudgetError` (a ValueError) with one line that names the input making the grid big, the nearest
    value that fits, and ``remedy`` (by default, how to raise the budget).

    Examples
    --------
    >>> import pbgrid
    >>> check_budget(pbgrid.PlatePair(1e6, 1.0), pbgrid.ConstantPotential(4.0))
    Traceback (most recent call last):
    ...
    pbgrid.budget.BudgetError: length = 1e+06 needs about ...
    """
    V.pair_and_surface(pair, surface)
    max_unknowns = V.integer("max_unknowns", max_unknowns, low=1000)
    if spacing is not None:
        spacing = V.real("spacing", spacing, positive=True)
    inputs = {"pair": pair, "surface": surface, "spacing": spacing}

    def estimate(pair, surface, spacing):
        if spacing is None and spacing_of is not None:
            return solve_estimate(pair, surface, spacing_of(pair), margin)
        if spacing is None:
            return ladder_estimate(pair, surface, margin, max_unknowns)
        return solve_estimate(pair, surface, spacing, margin)

    est = estimate(**inputs)
    if est.nodes <= max_unknowns:
        return est
    raise BudgetError(refusal(estimate, inputs, est, max_unknowns, remedy))


def check_ladder(pair: PlatePair, surface, spacing: float | None = None,
                 max_unknowns: int = DEFAULT_MAX_UNKNOWNS,
                 margin: float | None = None) -> Estimate:
    """Refuse, before any grid is built, a `compute_force` ladder that cannot fit.

    The ladder starts at ``spacing`` (default `pbgrid.refine.default_start_spacing`) and
    is made coarser while its first grids exceed ``max_unknowns`` (`ladder_plan`); if
    even the coarsest start does not fit, `BudgetError` names the input that makes the
    grid big. Returns the `Estimate` of the first ladder's finest grid.
    """
    est = ladder_plan(pair, surface, spacing, max_unknowns, margin)[2]
    if est.nodes <= max_unknowns:
        return est
    raise BudgetError(refusal(
        lambda pair, surface, spacing: ladder_estimate(pair, surface, margin, max_unknowns),
        {"pair": pair, "surface": surface, "spacing": None}, est, max_unknowns))


def refusal(estimate, inputs: dict, est: Estimate, max_unknowns: int,
            remedy: str = _RAISE) -> str:
    """The one-line message of a `BudgetError`: the culprit, what fits, how to raise.

    ``estimate(pair=, surface=, spacing=)`` gives the `Estimate` of other inputs."""
    surface = inputs["surface"]
    name = _culprit(estimate, inputs)
    head = f"the grid needs about {est.nodes:.3g} nodes ({_gb(est.bytes)})"
    fit = ""
    if name is not None:
        given = _value_of(inputs, name)
        charged = name == "potential" and isinstance(surface, ConstantCharge)
        shown = (f"charge s = {surface.value:g} (isolated-plate potential {given:.3g})"
                 if charged else f"{'|potential|' if name == 'potential' else name} = {given:g}")
        head = f"{shown} needs about {est.nodes:.3g} grid nodes ({_gb(est.bytes)})"
        feasible = _feasible(estimate, inputs, name, max_unknowns)
        if feasible is not None:
            what = "the isolated-plate potential" if charged else name
            fit = (f"; with the other inputs as given, {what} "
                   f"{'up to' if feasible < given else 'down to'} about {feasible:.3g} fits")
    return f"{head} for {est.what}, more than max_unknowns = {max_unknowns:.3g}{fit}; {remedy}"

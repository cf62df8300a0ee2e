"""`compute_force`: the force to a requested accuracy, from a ladder of grids.

The ladder's grids are planned to fit a node budget and solved one at a time (nested
grids as one growing multigrid hierarchy, `pbgrid.solver.refinements`) until the error
estimate of the force extrapolated to h -> 0 meets the target. The integrals themselves are
`pbgrid.force.midplane_force`.
"""

from __future__ import annotations

import hashlib
import math
import time
import warnings

import numpy as np

from . import _validate as V
from . import budget
from .errors import ConvergenceError
from .force import Force, midplane_force
from .geometry import ConstantCharge, PlatePair
from .grid import coarsest_spacing_limit, crop_height
from .regimes import before_ladder
from .settings import NUMERICS
from .solver import check_inputs, ladder_coordinates, refinements

# A ladder this many times over the budget by the line count is over it on the grids too
# (the count is good to about a per cent; cropping only removes nodes).
FAR_OVER_BUDGET = 64

__all__ = ["compute_force", "extrapolate", "extrapolate_second_order", "default_start_spacing",
           "crop_distance", "ladder_rtol", "cropped_problem_key"]


def extrapolate(spacings, values) -> float:
    """Limit h -> 0 of the last three values under the model F(h) = F* + a h + b h^2.

    The ends of a thin Dirichlet plate make the potential behave like sqrt(distance), and
    the error that this spreads over the grid is first order (the pollution of a crack
    singularity is O(h^(2 * 1/2))), while the smooth part of the error is second order.
    Fitting both terms removes them together (checked against grids down to spacing
    1/256; tests/test_force.py::test_error_estimate_is_honest).

    Examples
    --------
    >>> round(extrapolate([0.25, 0.125, 0.0625], [3.75, 3.3125, 3.140625]), 12)
    3.0
    """
    h = np.asarray(spacings[-3:], dtype=float)
    A = np.vstack([np.ones(3), h, h**2]).T
    return float(np.linalg.solve(A, np.asarray(values, dtype=float)[-3:])[0])


def extrapolate_second_order(spacings, values) -> float:
    """Limit h -> 0 of the last two values under the model F(h) = F* + b h^2
    (Richardson).

    For corner-graded grids (`pbgrid.grid.Coordinates.nested` False: thick plates'
    corners and constant-charge tips with cells ~h^2), whose grids are rebuilt rather
    than bisected: there the force converges at second order or faster, but not as
    a h + b h^2, and the three-term fit is biased
    (tests/test_charge.py::test_compute_force_estimate_covers_a_tightly_solved_finer_grid).

    Examples
    --------
    >>> round(extrapolate_second_order([0.2, 0.1], [2.96, 2.99]), 12)
    3.0
    """
    h = np.asarray(spacings[-2:], dtype=float)
    v = np.asarray(values, dtype=float)[-2:]
    w = (h[0] / h[1]) ** 2
    return float((w * v[1] - v[0]) / (w - 1.0))


def default_start_spacing(pair: PlatePair) -> float:
    """Coarsest nominal spacing of compute_force's ladder: `Numerics.ladder_cells` cells
    along the plate, at most `Numerics.ladder_spacing`, a power of two.

    Examples
    --------
    >>> import pbgrid
    >>> [default_start_spacing(pbgrid.PlatePair(length, 1.0)) for length in (10.0, 1.0)]
    [0.25, 0.0625]
    """
    target = min(NUMERICS.ladder_spacing, pair.length / NUMERICS.ladder_cells)
    return 2.0 ** math.floor(math.log2(target))


def crop_distance(accuracy: float) -> float:
    """How far above the plates' lowest point `compute_force` crops the box at this
    accuracy: `Numerics.crop_distance` at 1e-3, ln(10) / 2 higher per decade tighter
    (the crop moves the force by about exp(-2 distance), tests/test_crop.py), never
    lower than at 1e-3.

    Examples
    --------
    >>> round(crop_distance(1e-3), 3), round(crop_distance(1e-5), 3)
    (5.0, 7.303)
    """
    return NUMERICS.crop_distance + 0.5 * max(0.0, math.log(1e-3 / accuracy))


def ladder_rtol(accuracy: float, nested: bool = True) -> float:
    """The solver tolerance of compute_force's ladder at this accuracy: on nested
    (bisected) grids the accuracy itself, within `Numerics.ladder_rtol` (1e-5) and
    `Numerics.ladder_rtol_max` (1e-3); on corner-graded grids a tenth of it
    (`Numerics.ladder_graded_share`), within 1e-5 and `Numerics.ladder_rtol_graded_max`
    (1e-4), since there the truncation estimate is dominated by the tiny corner cells and
    a tolerance as loose as the accuracy can leave the force as far from converged as the
    discretisation change.

    Examples
    --------
    >>> ladder_rtol(1e-3), ladder_rtol(0.1), ladder_rtol(1e-7)
    (0.001, 0.001, 1e-05)
    >>> ladder_rtol(1e-3, False), ladder_rtol(0.1, False), ladder_rtol(1e-5, False)
    (0.0001, 0.0001, 1e-05)
    """
    if not nested:
        return min(NUMERICS.ladder_rtol_graded_max,
                   max(NUMERICS.ladder_rtol, NUMERICS.ladder_graded_share * accuracy))
    return min(NUMERICS.ladder_rtol_max, max(NUMERICS.ladder_rtol, accuracy))


# The version of what `cropped_problem_key` digests: a build keeps the keys it computed
# beside its journal for the next run (`pbgrid.table.twins.read_keys`), so a change to the
# key must change this, or a resumed build would pair entries by the old key.
KEY_VERSION = 1


def cropped_problem_key(pair: PlatePair, surface, accuracy: float = 1e-3,
                        atol: float = NUMERICS.force_atol,
                        max_unknowns: int = NUMERICS.max_unknowns) -> str | None:
    """A digest of the cropped problem that `compute_force` (default options otherwise)
    solves for this pair, or None when its box is not cropped, the far field serves it,
    or `compute_force` refuses it (its range and budget checks see the whole plate).

    Plates that rise above the crop differ only in the part the box leaves out: two pairs
    with the same key have the same first grid, the same plate outline inside the box and
    the same surface, so the same ladder. Their forces and x_center agree within the
    accuracy target on the same grids, and within each solve's own estimate where one
    ladder stops a grid later (`pbgrid.table.twins`); the moment, taken about each
    plate's own centroid, does not.

    Examples
    --------
    >>> import pbgrid
    >>> s = pbgrid.ConstantCharge(2.0)
    >>> keys = [cropped_problem_key(pbgrid.PlatePair(L, 1.0, 120.0, 0.2), s) for L in (12, 24)]
    >>> keys[0] == keys[1], cropped_problem_key(pbgrid.PlatePair(12, 1.0, 0.0, 0.2), s)
    (True, None)
    """
    from .farfield import switch_gap
    from .grid.crop import clipped_outline

    top = crop_height(pair, crop_distance(accuracy))
    if top is None or pair.gap >= switch_gap(surface, accuracy):
        return None
    try:
        if before_ladder(pair, surface, accuracy, None, None, "fas", max_unknowns, atol,
                         True, True) is not None:
            return None
    except ValueError:
        return None
    # The first grid before `_plan` fits the budget: the budget's choices follow from it
    # and from the plate inside the box, and it costs a tenth of the plan.
    h = default_start_spacing(pair)
    coords = ladder_coordinates(pair, surface, h, 1, NUMERICS.margin,
                                budget.ladder_fine(pair, surface, h), top)[0]
    head = (type(surface).__name__, surface.value, pair.gap, pair.angle, pair.thickness,
            accuracy, atol, max_unknowns, top, coarsest_spacing_limit(pair), coords.h,
            coords.coarsenings, coords.nested, coords.fine_ratio)
    digest = hashlib.sha256(repr(head).encode())
    # Rounded: where the plate crosses the crop is computed from its far end, so the
    # same line lies a few ulps apart for plates of different lengths.
    for array in (coords.x, coords.y, clipped_outline(pair, top)):
        digest.update((np.round(np.asarray(array, dtype=np.float64), 9) + 0.0).tobytes())
    return digest.hexdigest()[:24]


def _plan(pair, surface, h, max_unknowns, margin, top=None):
    """The first ladder's coarsest spacing and its cells at the gap and the plate ends:
    an eighth of the gap (`Numerics.ladder_gap_cells`) and at most twice the local
    screening length at the surface, 1/sqrt(cosh u0) (for u0 = 10 the potential halves
    within 0.03 Debye lengths of the plate; for constant charge u0 is the isolated
    plate's potential); coarser where the ladder's grids would not fit the budget."""
    hmax = coarsest_spacing_limit(pair) / 2.0
    fine = budget.ladder_fine(pair, surface, h)
    count = NUMERICS.ladder_grids
    # A given spacing far too fine for the budget: the doublings that the grids below
    # would certainly make are made on the line count (`pbgrid.budget`), since building
    # those grids' lines could exhaust the memory (at 1e-7, about 10 GB). A doubling
    # divides the count by at most 4 (at most 2 per axis), so log4(excess) of them at
    # once are all certain ones; k doublings of h and fine, one at a time, give h 2^k
    # and min(fine 2^k, h 2^k).
    while 2.0 * h <= hmax:
        excess = (budget.count_ladder_nodes(pair, surface, h, fine, margin)
                  / (FAR_OVER_BUDGET * max_unknowns))
        if not excess > 1.0:
            break
        room = math.floor(math.log2(hmax) - math.log2(h))
        # One short of the certain ones, so that the last doublings go one at a time and
        # stop where the grids' own doublings would start.
        k = int(math.log(excess, 4.0)) - 1 if math.isfinite(excess) else 256
        k = max(1, min(room, k))
        h *= 2.0 ** k
        fine = min(2.0 ** k * fine, h)
    while (ladder_coordinates(pair, surface, h, count, margin, fine, top)[-1].nodes
           > max_unknowns):
        if 2.0 * h > hmax:
            raise ValueError(f"max_unknowns = {max_unknowns} is too small for this plate: "
                             f"even the coarsest ladder of {count} grids needs more nodes")
        h *= 2.0
        fine = min(2.0 * fine, h)
    return ladder_coordinates(pair, surface, h, 1, margin, fine, top)[0]


class _Ladder:
    """The forces on the grids solved so far, coarsest first, and their limits."""

    def __init__(self, limit):
        self.limit = limit
        self.spacings, self.totals, self.osmotics, self.firsts = [], [], [], []

    def record(self, solution) -> None:
        f = midplane_force(solution)
        self.spacings.append(solution.spacing)
        self.totals.append(f.total)
        self.osmotics.append(f.osmotic)
        self.firsts.append(f.x_center * f.total)

    @property
    def ready(self) -> bool:
        """Enough grids for an estimate: the limit, and the limit without the finest
        grid (three grids each for `extrapolate`, two for `extrapolate_second_order`)."""
        return len(self.totals) >= (4 if self.limit is extrapolate else 3)

    def estimate(self, charged: bool) -> tuple[float, float]:
        """(extrapolated total, its error estimate): the larger of its change from the
        previous grids and `Numerics.estimate_floor` of the distance between the finest
        grid and the extrapolation."""
        h, totals = self.spacings, self.totals
        best = self.limit(h, totals)
        estimate = max(abs(best - self.limit(h[:-1], totals[:-1])),
                       NUMERICS.estimate_floor * abs(totals[-1] - best))
        if charged:
            # Constant charge does not always converge monotonically (the cut pattern of
            # an inclined face changes from grid to grid), so the extrapolation is not
            # trusted beyond the finest grid's own error, a third of its change from the
            # grid before under second-order convergence (`Numerics.charge_change_share`;
            # tests/test_charge.py::test_compute_force_meets_accuracy_honestly).
            estimate = max(estimate,
                           NUMERICS.charge_change_share * abs(totals[-1] - totals[-2]))
        return best, estimate


def _climb(ladder: _Ladder, solutions, charged, accuracy, atol, max_unknowns):
    """Record the ladder's grids one at a time from ``solutions`` (`pbgrid.solver.
    refinements`) until the estimate is below max(accuracy |best|, atol) or the next
    grid would exceed ``max_unknowns`` or does not converge once the estimate is ready
    (then warn: the grids below it stand, as when the budget runs out). Returns (best,
    estimate, finest solution)."""
    solutions = iter(solutions)
    while True:
        try:
            coords, sol = next(solutions)
        except ConvergenceError as exc:
            if not ladder.ready:
                raise
            best, estimate = ladder.estimate(charged)
            _warn_short(best, estimate, accuracy, atol, f"did not converge ({exc})")
            return best, estimate, last
        last = sol
        ladder.record(sol)
        if not ladder.ready:
            continue
        best, estimate = ladder.estimate(charged)
        if estimate <= max(accuracy * abs(best), atol):
            return best, estimate, sol
        nodes = coords.refined().nodes
        if nodes > max_unknowns:
            _warn_short(best, estimate, accuracy, atol,
                        f"would need {nodes:.3g} nodes (> max_unknowns = {max_unknowns})")
            return best, estimate, sol


def _warn_short(best, estimate, accuracy, atol, why: str) -> None:
    """Warn that the ladder stopped short of the accuracy, and why its next grid failed."""
    warnings.warn(f"compute_force: estimated relative error {estimate / abs(best):.2g} "
                  f"exceeds accuracy = {accuracy:g} (atol {atol:g}); the next grid {why}",
                  RuntimeWarning, stacklevel=4)


def compute_force(pair, surface, accuracy: float = 1e-3, spacing: float | None = None,
                  method: str = "fas", max_unknowns: int = NUMERICS.max_unknowns,
                  rtol: float | None = None, margin: float | None = None,
                  atol: float = NUMERICS.force_atol, crop: bool = True,
                  far_field: bool = True, check_ranges: bool = True) -> Force:
    """Solve on a ladder of grids and return the extrapolated force with its error.

    Solves on grids h0, h0/2, h0/4, ... one at a time (each grid bisects the cells of
    the one before and is one more level on top of the multigrid hierarchy already
    solved), and extrapolates each force component with `extrapolate` over the last
    three grids (on corner-graded grids, which are rebuilt rather than bisected, with
    `extrapolate_second_order` over the last two), from the fourth grid on (the third on
    corner-graded grids).
    The error estimate of the extrapolated total is the larger of its change from the
    previous grids and 2 % of the distance between the finest grid and the
    extrapolation; for constant charge also at least a third of the change between the
    two finest grids (`Numerics.charge_change_share`). It stops when the estimate is
    below ``max(accuracy * |total|, atol)``, or warns and returns (with the honest
    estimate) when the next grid would exceed ``max_unknowns`` or, once the estimate is
    ready, does not converge (`ConvergenceError` on that grid: the grids below it stand).

    With ``crop`` (the default) a plate that rises more than `crop_distance` above its
    lowest point is cut off there: the box ends at that height, with the cut part's
    Gouy-Chapman potential on the frame it faces (`pbgrid.grid.crop`). That moves the
    force by about exp(-2 distance), a few per cent of ``accuracy`` at most, and shrinks
    the box of long inclined plates several times.

    Parameters
    ----------
    pair : PlatePair
    surface : ConstantPotential or ConstantCharge
    accuracy : float
        Target relative error of the total force (default 0.1 %).
    spacing : float, optional
        Coarsest spacing of the ladder; default `default_start_spacing`.
    method : {"fas", "sor"}
    max_unknowns : int
        Largest finest grid (nodes) to use.
    rtol : float, optional
        Solver tolerance relative to the truncation error; default `ladder_rtol`: the
        accuracy itself within 1e-5 and 1e-3 on bisected grids, a tenth of it within 1e-5
        and 1e-4 on corner-graded ones.
    margin : float, optional
        Distance from the plates to the outer boundary; default `Numerics.margin`.
    atol : float
        Absolute floor of the target, in n0 kT lambda_D per unit depth: the ladder stops
        once the estimate is below ``max(accuracy * |total|, atol)``; default
        `Numerics.force_atol` (1e-4, see docs/numerics.md), 0 for a relative target only.
    crop : bool
        Crop the box above the plates (see above); False keeps the whole plate in it.
    far_field : bool
        From `pbgrid.farfield.switch_gap` on (about 12 Debye lengths at the default
        accuracy) the force comes from `pbgrid.farfield.far_force`, the superposed fields
        of isolated plates, instead of a grid spanning the gap; False always solves the
        pair (as does a given ``spacing`` or ``margin``).
    check_ranges : bool
        Refuse (`pbgrid.ranges.RangeError`) inputs outside the ranges in which the
        accuracy is reached within the default budget (`pbgrid.ranges.RANGES_TEXT`);
        False tries anyway (the budget and the solver's own checks still apply).

    Raises
    ------
    pbgrid.ranges.RangeError, pbgrid.budget.BudgetError
        Before any grid is built: an input outside the ranges, or a ladder whose coarsest
        start exceeds ``max_unknowns`` (one line naming the input; both are ValueErrors).
    pbgrid.ConvergenceError
        A grid did not converge before the ladder had an estimate (after starting again
        finer, `Numerics.ladder_restarts`).

    Returns
    -------
    Force
        With ``error_estimate`` set, plus ``spacing`` (finest), ``unknowns`` (finest) and
        ``seconds`` (all solves).

    Examples
    --------
    >>> import pbgrid
    >>> f = pbgrid.compute_force(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(2.0))
    >>> f.error_estimate < 1e-3 * f.total
    True
    """
    check_inputs(pair, surface)
    accuracy = V.real("accuracy", accuracy, positive=True, high=1.0,
                      hint="a relative error, e.g. 1e-3 for 0.1 %")
    max_unknowns = V.integer("max_unknowns", max_unknowns, low=1000)
    atol = V.real("atol", atol, nonnegative=True,
                  hint="an absolute force in n0 kT lambda_D per unit depth")
    h = default_start_spacing(pair) if spacing is None else V.real("spacing", spacing,
                                                                      positive=True)
    if spacing is not None and h > coarsest_spacing_limit(pair) / 2.0:
        raise ValueError(f"spacing = {h:g} is too coarse for this plate; give at most "
                         f"{coarsest_spacing_limit(pair) / 2.0:g} (half of min(1, length/2))")
    if rtol is not None:
        rtol = V.real("rtol", rtol, positive=True)
    if margin is not None:
        margin = V.real("margin", margin, low=2.0, high=1e3,
                        hint="the distance from the plates to the outer boundary in Debye "
                        "lengths")
    for name, flag in (("crop", crop), ("far_field", far_field),
                       ("check_ranges", check_ranges)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {flag!r}")
    quick = before_ladder(pair, surface, accuracy, spacing, margin, method, max_unknowns, atol,
                          far_field, check_ranges)
    if quick is not None:
        return quick
    margin = NUMERICS.margin if margin is None else margin
    start = time.perf_counter()
    charged = isinstance(surface, ConstantCharge)
    top = crop_height(pair, crop_distance(accuracy)) if crop else None
    coords = _plan(pair, surface, h, max_unknowns, margin, top)
    given_rtol = rtol
    for restart in range(NUMERICS.ladder_restarts + 1):
        ladder = _Ladder(extrapolate if coords.nested else extrapolate_second_order)
        rtol = ladder_rtol(accuracy, coords.nested) if given_rtol is None else given_rtol
        try:
            best, estimate, sol = _climb(ladder, refinements(pair, surface, coords, method,
                                                             rtol, margin),
                                         charged, accuracy, atol, max_unknowns)
            break
        except ConvergenceError:
            # Grids too coarse for the layers at the plate (Numerics.ladder_restarts): start
            # again twice as fine, unless the spacing was given or the estimate was ready.
            if spacing is not None or ladder.ready or restart == NUMERICS.ladder_restarts:
                raise
            finer = _plan(pair, surface, coords.h / 2.0, max_unknowns, margin, top)
            if not finer.h < coords.h:
                raise
            coords = finer
    total = best
    osmotic = ladder.limit(ladder.spacings, ladder.osmotics)
    x_center = ladder.limit(ladder.spacings, ladder.firsts) / total if total else float("nan")
    xg = pair.centroid[0]
    return Force(total=total, osmotic=osmotic, maxwell=total - osmotic, x_center=x_center,
                 moment=(x_center - xg) * total if total else 0.0,
                 error_estimate=float(estimate),
                 spacing=ladder.spacings[-1], unknowns=sol.unknowns,
                 seconds=time.perf_counter() - start)

"""What `pbgrid.refine.compute_force` decides before its ladder: the regime of an input.

In order: an uncharged plate has force 0 (u = 0 exactly); an input outside the ranges
of `pbgrid.ranges` is refused; plates at least `pbgrid.farfield.switch_gap` apart get
the weak-overlap force of `pbgrid.farfield.far_force` instead of a grid spanning the
gap; and a ladder whose grids cannot fit the node budget is refused before any grid is
built (`pbgrid.budget.check_ladder`). Kept apart from the ladder itself so that either
can change without the other.
"""

from __future__ import annotations

from .settings import NUMERICS

__all__ = ["before_ladder"]


def before_ladder(pair, surface, accuracy: float, spacing, margin, method: str,
                  max_unknowns: int, atol: float, far_field: bool, check_ranges: bool):
    """The `pbgrid.Force` of an input that needs no ladder, or None to solve one.

    Raises `pbgrid.ranges.RangeError` or `pbgrid.budget.BudgetError` (both ValueErrors,
    one line naming the input) for an input the ladder cannot serve. ``spacing`` and
    ``margin`` as given to `compute_force` (None: the defaults); a given one keeps the
    pair solve (no far-field hand-over).
    """
    from . import budget, farfield, ranges
    from .force import Force

    if surface.value == 0.0:
        return Force(total=0.0, osmotic=0.0, maxwell=0.0, x_center=float("nan"), moment=0.0,
                     error_estimate=0.0)
    # A gap beyond the cut-off has force 0 whatever the potential (no grid at all).
    if check_ranges and pair.gap < NUMERICS.zero_gap:
        ranges.check_ranges(pair, surface)
    # Weak overlap: the superposition of the isolated plates' fields is exact in the
    # limit and within accuracy / far_safety from the switch gap on.
    if (far_field and spacing is None and margin is None
            and pair.gap >= farfield.switch_gap(surface, accuracy)):
        return farfield.far_force(pair, surface, accuracy=accuracy, method=method,
                                  max_unknowns=max_unknowns, atol=atol)
    budget.check_ladder(pair, surface, spacing, max_unknowns,
                        NUMERICS.margin if margin is None else margin)
    return None

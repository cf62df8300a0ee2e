"""Honest ranges: where the default accuracy is reached within the budget, and the checks
that keep a solve from returning a number its grid cannot support.

Two checks on a solve:

- The maximum principle. The discrete operator is monotone (an M-matrix plus the
  increasing sinh), so at constant potential u0 the discrete solution lies between 0
  and u0 at every node, and at constant charge it has the sign of s. An iterate outside
  those bounds is not the discrete solution, whatever its residual says: a plate at
  u0 = 100 on cells of 0.125 made FAS stop at a mid-plane potential of -48 (F_total
  4.4e20), because its stopping test is relative to a truncation error that was itself
  5.9e23. `check_bounds` turns that into a `ConvergenceError`.
- The screening length next to the plate. Near a surface at potential u the potential
  falls on the length 1 / cosh(u/2) (Gouy-Chapman: u'' / u' = cosh(u/2) at the wall;
  one Debye length for small u, 2 exp(-u/2) for large). A grid whose cells at the plate
  are much larger converges to a discrete solution that is far from the true one (L 10,
  D 1, parallel, spacing 1/8: F_total 12 % high at u0 = 8, cells 3.4 screening lengths;
  20 % at u0 = 10, 9 lengths; 48 % at u0 = 15). `resolution` measures that ratio;
  `solve` warns above `RESOLUTION_LIMIT`.
"""

from __future__ import annotations

import math

import numpy as np

from . import _validate as V

__all__ = ["screening_length", "resolution", "warn_unresolved", "check_bounds", "check_ranges", "RangeError",
           "RESOLUTION_LIMIT", "MAX_POTENTIAL", "MAX_CHARGE", "MIN_POTENTIAL", "MIN_CHARGE",
           "MIN_LENGTH", "RANGES_TEXT"]

# Cells at the plate up to this many screening lengths count as resolving the layer:
# compute_force's fine cells are twice the screening length at the surface.
RESOLUTION_LIMIT = 2.0
# Relative slack of the maximum-principle bounds (rounding, and the few couplings of
# the constant-charge boundary fit that are not M-matrix entries).
BOUND_SLACK = 1e-6
CHARGE_BOUND_SLACK = 0.05


def screening_length(potential: float) -> float:
    """1 / cosh(u/2): the length on which the potential falls next to a surface at u
    (in Debye lengths; computed without overflow up to u = 700)."""
    a = 0.5 * abs(potential)
    return 2.0 * math.exp(-a) / (1.0 + math.exp(-2.0 * a))


def plate_cell(level) -> float:
    """The largest grid cell with a corner on the plate or an edge cut by it."""
    dx = np.diff(level.x)
    dy = np.diff(level.y)
    cells = []
    on = level.on_plate
    # Edges from a node on the plate (or cut by it) to the next node.
    east = on[:-1, :] | on[1:, :] | (level.tE[:-1, :] < 1.0)
    north = on[:, :-1] | on[:, 1:] | (level.tN[:, :-1] < 1.0)
    if east.any():
        cells.append(float(dx[np.nonzero(east)[0]].max()))
    if north.any():
        cells.append(float(dy[np.nonzero(north)[1]].max()))
    return max(cells) if cells else 0.0


def resolution(solution) -> float:
    """Largest cell at the plate over the screening length at the highest surface
    potential of the solution; above `RESOLUTION_LIMIT` the layer is not resolved."""
    low, high = solution.surface_potential
    u = max(abs(low), abs(high))
    layer = screening_length(u)
    return plate_cell(solution.grid) / layer if layer > 0.0 else math.inf


def warn_unresolved(solution) -> None:
    """A RuntimeWarning when the solution's cells at the plate exceed `RESOLUTION_LIMIT`
    screening lengths (the force can then be off by tens of per cent)."""
    import warnings

    ratio = resolution(solution)
    if ratio <= RESOLUTION_LIMIT:
        return
    low, high = solution.surface_potential
    u = max(abs(low), abs(high))
    warnings.warn(
        f"solve: the cells next to the plate are {ratio:.3g} screening lengths "
        f"({plate_cell(solution.grid):.3g} against {screening_length(u):.3g} at surface "
        f"potential {u:.3g}): the layer is not resolved and the force can be off by tens "
        "of per cent; use compute_force" + (
            f", or a spacing below {RESOLUTION_LIMIT / ratio * solution.spacing:.2g}"
            if math.isfinite(ratio) else ""), RuntimeWarning, stacklevel=3)


def check_bounds(surface, u: np.ndarray, level) -> None:
    """Raise `pbgrid.ConvergenceError` if the potential leaves the maximum principle's
    bounds (0..u0 at constant potential; the sign of s at constant charge)."""
    from .errors import ConvergenceError

    active = level.active.astype(bool)
    values = u[active]
    if values.size == 0 or not np.all(np.isfinite(values)):
        bad = "non-finite"
    else:
        if surface.kind == "constant_potential":
            u0 = surface.u0
            lo, hi = min(0.0, u0), max(0.0, u0)
            slack = BOUND_SLACK * max(1.0, abs(u0))
        else:
            scale = float(np.abs(values).max())
            lo, hi = ((-CHARGE_BOUND_SLACK * scale, math.inf) if surface.s >= 0
                      else (-math.inf, CHARGE_BOUND_SLACK * scale))
            slack = 0.0
        vmin, vmax = float(values.min()), float(values.max())
        if vmin >= lo - slack and vmax <= hi + slack:
            return
        bad = f"between {vmin:.4g} and {vmax:.4g}"
    raise ConvergenceError(
        f"the solve stopped at a potential {bad}, outside the bounds the exact and the "
        f"discrete solution obey ({surface.kind.replace('_', ' ')} {surface.value:g}): the "
        "iteration did not converge, most likely because the grid does not resolve the "
        f"screening length {screening_length(surface.isolated_potential):.2g} next to the "
        "plate", residual=math.nan, target=math.nan, iterations=0)


# --------------------------------------------------------------------------- ranges
# Where compute_force reaches its default accuracy (1e-3) within the default budget
# (16 million nodes) in bounded time, measured at the corners (see the documentation's
# table). Long plates and large or small gaps are bounded by the budget itself
# (`pbgrid.budget` names the input when a grid would be too big); these bounds are the
# ones the budget cannot see. Above the potential and charge bounds the screening layer
# must be resolved along the whole of an inclined plate, and the ladder's grids double
# about every 2 kT/e (L 10, D 1, 30 degrees at 1e-3: 2.0 million nodes at u0 10, 4.2
# million and 1.4 GB at u0 12, benchmarks/limits/potentials.py; u0 20 had taken 3.3 GB
# and missed 1e-3): they fit the budget for a while, but not the time and memory one
# force should take. Below the length bound the grids fit but take minutes.
MAX_POTENTIAL = 10.0
MAX_CHARGE = 100.0
# Below these (0 aside, whose force is 0) the potential sinks into the solver's rounding:
# FAS stopped short of its target at |u0| or |s| 1e-12 on three of three close pairs
# (gaps 0.3-2), and at gap 20 already at 1e-10. The force is quadratic in the value
# there (to 1e-6 from 1e-4 down, also at constant charge across small gaps, where the
# potential between the plates is about 2 s / gap), so these bounds cost nothing.
MIN_POTENTIAL = 1e-8
MIN_CHARGE = 1e-8
# A short plate gets cells of length/16 over a box of 14 + length Debye lengths: length
# 0.5 reached 1e-3 on 2.5 million nodes (and at gap 0.05, 90 degrees, on 4.4 million),
# 0.25 needs about 10 million and minutes. Clay platelets are at least about one Debye
# length long (50 nm at 30 nm).
MIN_LENGTH = 0.5
RANGES_TEXT = (f"potential 0 or {V.short(MIN_POTENTIAL)} <= |u0| <= {MAX_POTENTIAL:g}, "
               f"charge 0 or {V.short(MIN_CHARGE)} <= |s| <= {MAX_CHARGE:g}, length >= "
               f"{MIN_LENGTH:g}; measured at the default accuracy within the budget: "
               "length up to 1000 at gap 1 (to about "
               "300 at gap 0.05, 90 degrees), gap from 0.02, and any gap from about 12 on "
               "(far-field asymptote); larger grids are refused naming the input")


class RangeError(ValueError):
    """An input outside the range in which compute_force's accuracy is guaranteed."""


_BEYOND = "pass check_ranges=False to compute_force to try anyway"


def check_ranges(pair, surface, remedy: str | None = _BEYOND,
                 options: dict | None = None) -> None:
    """Raise `RangeError` (one line: the value, the range, why, and ``remedy`` if given)
    outside the ranges. ``options`` maps "length", "potential" and "charge" to the name
    the caller gave the input (e.g. the command line's ``--potential``), shown with it."""
    tail = f"; {remedy}" if remedy else ""
    given = {} if options is None else options

    def named(kind):
        return f" ({given[kind]})" if kind in given else ""

    if pair.length < MIN_LENGTH:
        raise RangeError(
            f"length = {pair.length:g}{named('length')} is below the range length >= "
            f"{MIN_LENGTH:g} in which compute_force reaches its accuracy in bounded time: a "
            f"plate that short needs cells of length/16 over a box of {14 + pair.length:g} "
            f"Debye lengths (about 10 million nodes at length 0.25){tail}")
    if surface.kind == "constant_potential" and abs(surface.u0) > MAX_POTENTIAL:
        u = abs(surface.u0)
        raise RangeError(
            f"potential u0 = {surface.u0:g}{named('potential')} is outside the range "
            f"|u0| <= {MAX_POTENTIAL:g} "
            f"in which compute_force reaches its accuracy in bounded time and memory: the "
            f"screening layer next to the plate, {screening_length(u):.2g} Debye lengths "
            "thick, must be resolved along the whole plate, and an inclined plate's grids "
            "double about every 2 kT/e above 10 (while the force saturates: F(u0) / "
            "F(infinity) - 1 is about -(8 / gap + 4) exp(-u0 / 2) for parallel plates)"
            f"{tail}")
    value = abs(surface.value)
    smallest = MIN_POTENTIAL if surface.kind == "constant_potential" else MIN_CHARGE
    if 0.0 < value < smallest:
        name, symbol = (("potential", "u0") if surface.kind == "constant_potential"
                        else ("charge", "s"))
        raise RangeError(
            f"{name} {symbol} = {V.short(surface.value)}{named(name)} is below the range "
            f"|{symbol}| >= {V.short(smallest)} (or 0) in which compute_force converges: "
            "the potential sinks into the solver's rounding. The force is quadratic in "
            f"{symbol} there: F({symbol}) = ({symbol} / 1e-4)^2 F(1e-4) to about 1e-6 "
            f"relative (solve at 1e-4 with atol = 0 and scale){tail}")
    if surface.kind == "constant_charge" and abs(surface.s) > MAX_CHARGE:
        raise RangeError(
            f"charge s = {surface.s:g}{named('charge')} is outside the range "
            f"|s| <= {MAX_CHARGE:g} in which "
            "compute_force reaches its accuracy within the budget (its isolated-plate "
            f"potential {abs(surface.isolated_potential):.3g} makes a screening layer of "
            f"{screening_length(surface.isolated_potential):.2g} Debye lengths){tail}")

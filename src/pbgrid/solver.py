"""`solve`: the nonlinear Poisson-Boltzmann equation around a plate pair.

The public face of the solvers: it checks the inputs, builds the grid hierarchy
(`pbgrid.grid`), runs full multigrid (`pbgrid.multigrid`) or SOR (`pbgrid.sor`) and wraps
the potential in a `Solution`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

import numpy as np
import xarray as xr

from . import _validate as V
from . import budget, ranges
from .geometry import ConstantCharge, PlatePair, Surface
from .grid import Coordinates, Level, build_levels, coarsest_spacing_limit, make_coordinates
from .multigrid import solve_fas, solve_fas_from
from .settings import NUMERICS
from .sor import solve_sor

__all__ = ["Solution", "solve", "solve_ladder", "refinements", "solve_levels", "default_spacing",
           "coordinates", "ladder_coordinates"]

METHODS = ("fas", "sor")
# Grids above this many nodes would need more memory than a workstation should give
# one solve (about 36 float64 arrays per node over all levels).
MAX_NODES = 60_000_000
# Largest maxiter, in multiples of the method's default (FAS cycles or SOR sweeps).
MAXITER_FACTOR = 100


@dataclass(repr=False)
class Solution:
    """Potential around a plate pair on the half domain y >= 0, with diagnostics.

    Attributes
    ----------
    u : numpy.ndarray
        The potential as a plain array indexed [i, j], in units of kT/(z e).
    potential : xarray.DataArray
        The same, labelled: u(x, y) on the finest grid (dims x, y). Made when first
        asked for, since a ladder's forces need only ``u``.
    pair, surface : the inputs.
    grid : Level
        The finest level (coordinates, stencil, masks).
    method : "fas" or "sor".
    residual_history : list of float
        Nonlinear residual norm after each cycle (FAS) or check (SOR).
    iterations : int
        V-cycles after full multigrid (FAS) or sweeps (SOR).
    converged : bool
        True: a solve that misses its tolerance raises `pbgrid.ConvergenceError`.
    truncation_error : float
        Estimated norm of the truncation error, the yardstick the residual is held to.
    seconds : float
        Wall time of the solve.
    levels : list of Level
        The hierarchy, finest first.
    """

    u: np.ndarray
    pair: PlatePair
    surface: Surface
    grid: Level
    method: str
    residual_history: list = field(default_factory=list)
    iterations: int = 0
    converged: bool = False
    truncation_error: float = float("nan")
    seconds: float = 0.0
    levels: list = field(default_factory=list)

    @property
    def spacing(self) -> float:
        return self.grid.h

    @property
    def unknowns(self) -> int:
        return self.grid.unknowns

    @cached_property
    def potential(self) -> xr.DataArray:
        """u(x, y) on the finest grid, labelled (a view of ``u``, not a copy)."""
        return xr.DataArray(
            self.u, coords={"x": self.grid.x, "y": self.grid.y}, dims=("x", "y"),
            name="potential",
            attrs={"long_name": "dimensionless electric potential z e psi / kT",
                   "units": "1"})

    def __repr__(self) -> str:
        last = self.residual_history[-1] if self.residual_history else float("nan")
        return (f"Solution({self.pair}, {self.surface}, method={self.method!r}, "
                f"spacing={self.spacing:g}, unknowns={self.unknowns}, levels={len(self.levels)}, "
                f"iterations={self.iterations}, residual={last:.3g}, "
                f"truncation_error={self.truncation_error:.3g})")

    @property
    def surface_samples(self) -> xr.Dataset:
        """The surface potential along plate 1 where grid lines meet it.

        For constant potential this is u0 at the plate's nodes. For constant charge the
        potential on the plate varies, and differs between the two faces of a thin
        plate; each sample is where an arm from a fluid node meets the plate, its value
        from a quadratic along that arm (second order, like the solution). Variables
        ``u`` and the face's unit normal into the fluid ``nx``, ``ny`` (which face of a
        thin plate: ``ny < 0`` for the one facing the gap when parallel; NaN at
        constant potential), with coordinates ``x``, ``y`` (dimension ``point``).
        """
        if self.grid.charge is None:
            i, j = np.nonzero(self.grid.on_plate)
            x, y, u = self.grid.x[i], self.grid.y[j], self.u[i, j]
            nx = ny = np.full(x.size, np.nan)
        else:
            arms = self.grid.charge.arms
            x, y, u = arms.bx, arms.by, arms.surface_values(self.u)
            nx, ny = arms.nx, arms.ny
        return xr.Dataset({"u": ("point", u), "nx": ("point", nx), "ny": ("point", ny)},
                          coords={"x": ("point", x), "y": ("point", y)})

    @property
    def surface_potential(self) -> tuple[float, float]:
        """(lowest, highest) surface potential on the plate: (u0, u0) at constant
        potential; the range the charge produces at constant charge."""
        if self.grid.charge is None:
            return (self.surface.value, self.surface.value)
        u = self.surface_samples["u"].values
        return (float(u.min()), float(u.max()))


def default_spacing(pair: PlatePair) -> float:
    """A nominal spacing that resolves the plate: a power of two (in Debye lengths) no
    larger than 1/16 and length/16 (`Numerics.solve_cells`), and a quarter of a thick
    plate's thickness. The gap and the plate ends get finer cells through the grid's
    grading (`pbgrid.grid.make_coordinates`).

    Examples
    --------
    >>> import pbgrid
    >>> default_spacing(pbgrid.PlatePair(2.0, 1.0)), default_spacing(pbgrid.PlatePair(0.5, 1.0))
    (0.0625, 0.03125)
    """
    cells = NUMERICS.solve_cells
    target = min(1.0 / cells, pair.length / cells)
    if pair.thickness > 0:
        target = min(target, pair.thickness / NUMERICS.thickness_cells)
    return 2.0 ** math.floor(math.log2(target))


def coordinates(pair: PlatePair, surface: Surface, spacing: float,
                margin: float = NUMERICS.margin, fine: float | None = None,
                top: float | None = None) -> Coordinates:
    """The finest grid lines for a solve: a constant-charge plate is a Neumann boundary,
    which decides its corner grading (`pbgrid.grid.corner_graded`); ``top`` crops the
    box (`pbgrid.grid.make_coordinates`)."""
    return make_coordinates(pair, spacing, margin, fine,
                            neumann=isinstance(surface, ConstantCharge), top=top)


def ladder_coordinates(pair: PlatePair, surface: Surface, spacing: float, count: int,
                       margin: float = NUMERICS.margin, fine: float | None = None,
                       top: float | None = None) -> list[Coordinates]:
    """``count`` grids from nominal ``spacing`` down, coarsest first, each the
    `Coordinates.refined` of the one before."""
    out = [coordinates(pair, surface, spacing, margin, fine, top)]
    for _ in range(count - 1):
        out.append(out[-1].refined())
    return out


def check_inputs(pair, surface) -> None:
    """TypeError unless ``pair`` is a `PlatePair` and ``surface`` a surface condition
    (with a hint when the two look swapped or the surface is a bare number)."""
    V.pair_and_surface(pair, surface)


def _check_options(pair, surface, spacing, method, rtol, atol, maxiter, margin,
                   presmooth=NUMERICS.presmooth, postsmooth=NUMERICS.postsmooth,
                   callback=None):
    check_inputs(pair, surface)
    defaulted = spacing is None
    # A sweep count is cheap to check and expensive to get wrong (a million sweeps hang).
    for name, sweeps in (("presmooth", presmooth), ("postsmooth", postsmooth)):
        if V.integer(name, sweeps, low=0) > 100:
            raise ValueError(f"{name} = {sweeps} sweeps per V-cycle: give at most 100")
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable(iteration, residual) or None, got "
                        f"{callback!r}")
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not one of {METHODS}")
    if spacing is None:
        spacing = default_spacing(pair)
    elif not isinstance(spacing, Coordinates):
        spacing = V.real("spacing", spacing, positive=True)
        hmax = coarsest_spacing_limit(pair) / 2.0
        if spacing > hmax:
            raise ValueError(f"spacing = {spacing:g} is too coarse for this plate; give at "
                             f"most {hmax:g} (half of min(1, length/2))")
    V.real("rtol", rtol, positive=True)
    V.real("atol", atol, nonnegative=True)
    margin = V.real("margin", margin, low=2.0, high=1e3,
                    hint="the distance from the plates to the outer boundary in Debye lengths")
    if maxiter is not None:
        # An unreachable rtol with a bounded maxiter runs a fixed number of iterations; a
        # boundless maxiter would turn it into a hang.
        default = NUMERICS.max_cycles if method == "fas" else NUMERICS.sor_sweeps
        maxiter = V.integer("maxiter", maxiter, low=1)
        if maxiter > MAXITER_FACTOR * default:
            raise ValueError(f"maxiter = {V.digits(maxiter)} is more than {MAXITER_FACTOR} "
                             f"times method {method!r}'s default of {default}; give at most "
                             f"{MAXITER_FACTOR * default}")
    if isinstance(spacing, Coordinates):
        if spacing.nodes > MAX_NODES:
            raise budget.BudgetError(f"the grid has {spacing.nodes:.3g} nodes, more than the "
                                     f"{MAX_NODES:.3g} a solve allows")
    else:
        # Counted from the geometry before any line is built (pbgrid.budget).
        budget.check_budget(pair, surface, None if defaulted else spacing, MAX_NODES, margin,
                            remedy=f"a single solve allows at most {MAX_NODES:.3g} nodes",
                            spacing_of=default_spacing if defaulted else None)
    return spacing, margin, maxiter


def solve(pair: PlatePair, surface: Surface, spacing: float | None = None, method: str = "fas",
          rtol: float = 1e-3, atol: float = 0.0, maxiter: int | None = None,
          margin: float = NUMERICS.margin, presmooth: int = NUMERICS.presmooth,
          postsmooth: int = NUMERICS.postsmooth,
          callback: Callable[[int, float], None] | None = None) -> Solution:
    """Solve laplacian(u) = sinh(u) around the plate pair.

    Parameters
    ----------
    pair : PlatePair
    surface : ConstantPotential or ConstantCharge
        Constant potential fixes u on the plate; constant charge fixes -du/dn = s on
        every face (both faces of a thin plate), the potential it produces is in
        `Solution.surface_potential`.
    spacing : float, optional
        Nominal finest grid spacing in Debye lengths; default `default_spacing(pair)`.
        The grid is graded towards the plate ends and the gap, with the ends on grid
        lines (`pbgrid.grid.make_coordinates`). A `pbgrid.grid.Coordinates` is used as
        given.
    method : {"fas", "sor"}
        Full multigrid with FAS V(presmooth, postsmooth) cycles and a pointwise Newton
        red-black Gauss-Seidel smoother, or nonlinear red-black SOR.
    rtol : float
        Stop when the nonlinear residual norm is below ``rtol`` times the estimated
        truncation error, i.e. when the algebraic error is a small fraction of the
        discretisation error.
    atol : float
        Also stop when the residual norm is below ``atol``.
    maxiter : int, optional
        Largest number of V-cycles (default `Numerics.max_cycles`) or SOR sweeps
        (default `Numerics.sor_sweeps`).
    margin : float
        Distance in Debye lengths from the plates to the outer boundary, where u = 0.
    callback : callable(iteration, residual), optional
        Called after each V-cycle or SOR check.

    Returns
    -------
    Solution

    Raises
    ------
    ConvergenceError
        If the tolerance is not met within ``maxiter`` (or the iteration diverges).

    Examples
    --------
    >>> import pbgrid
    >>> sol = pbgrid.solve(pbgrid.PlatePair(4.0, 1.0), pbgrid.ConstantPotential(2.0),
    ...                    spacing=0.125)
    >>> sol.residual_history[-1] <= 1e-3 * sol.truncation_error
    True
    """
    spacing, margin, maxiter = _check_options(pair, surface, spacing, method, rtol, atol,
                                              maxiter, margin, presmooth, postsmooth,
                                              callback)
    start = time.perf_counter()
    given = isinstance(spacing, Coordinates)
    if not given:
        spacing = coordinates(pair, surface, spacing, margin)
    levels = _levels(pair, surface, spacing, margin)
    u, history, iterations, tau = solve_levels(levels, method=method, rtol=rtol, atol=atol,
                                               maxiter=maxiter, presmooth=presmooth,
                                               postsmooth=postsmooth, callback=callback)
    solution = _solution(pair, surface, levels, method, u, history, iterations, tau,
                         time.perf_counter() - start)
    if not given:
        # A grid chosen by its spacing alone: say so when its cells at the plate do not
        # resolve the screening layer (compute_force's grids do, and extrapolate).
        ranges.warn_unresolved(solution)
    return solution


def _solution(pair, surface, levels, method, u, history, iterations, tau, seconds):
    """The `Solution` of the finest of ``levels``, its plate nodes filled in; a
    `ConvergenceError` if ``u`` leaves the maximum principle's bounds
    (`pbgrid.ranges.check_bounds`)."""
    fine = levels[0]
    ranges.check_bounds(surface, u, fine)
    _fill_plate(fine, u)
    return Solution(u=u, pair=pair, surface=surface, grid=fine, method=method,
                    residual_history=history, iterations=iterations, converged=True,
                    truncation_error=tau, seconds=seconds, levels=levels)


def _fill_plate(lev: Level, u) -> None:
    """Constant charge: give the nodes on the plate (not unknowns) the mean surface
    potential of the arms that end on them, so plots show a plausible plate."""
    if lev.charge is None or lev.charge.arms.i.size == 0:
        return
    arms = lev.charge.arms
    values = arms.surface_values(u)
    ends = arms.on_node >= 0
    total = np.bincount(arms.on_node[ends], weights=values[ends], minlength=u.size)
    count = np.bincount(arms.on_node[ends], minlength=u.size)
    flat = u.ravel()
    filled = count > 0
    flat[filled] = total[filled] / count[filled]
    rest = lev.on_plate.ravel() & ~filled
    flat[rest] = values.mean()


def _levels(pair, surface, coords: Coordinates, margin, count=None):
    if isinstance(surface, ConstantCharge):
        # The plate nodes are not unknowns; the isolated plate's potential is their guess.
        return build_levels(pair, surface.isolated_potential, coords, margin,
                            charge=surface.s, count=count)
    return build_levels(pair, surface.u0, coords, margin, count=count)


def solve_levels(levels: list[Level], f: np.ndarray | None = None, method: str = "fas",
                 rtol: float = 1e-3, atol: float = 0.0, maxiter: int | None = None,
                 presmooth: int = NUMERICS.presmooth, postsmooth: int = NUMERICS.postsmooth,
                 callback=None):
    """Solve A(u) = f on a prepared hierarchy (f = 0 by default).

    The array-level engine under `solve`, also used with a source term by the
    manufactured-solution tests. Returns (u, residual_history, iterations, tau).
    """
    f = np.zeros(levels[0].shape) if f is None else np.where(levels[0].active != 0, f, 0.0)
    if method == "fas":
        return solve_fas(levels, f, rtol, atol, maxiter or NUMERICS.max_cycles, presmooth,
                         postsmooth, callback)
    return solve_sor(levels, f, rtol, atol, maxiter or NUMERICS.sor_sweeps, callback)


def solve_ladder(pair: PlatePair, surface: Surface, spacing: float, count: int = 3,
                 method: str = "fas", rtol: float = 1e-3, atol: float = 0.0,
                 maxiter: int | None = None, margin: float = NUMERICS.margin,
                 fine: float | None = None) -> list[Solution]:
    """Converged solutions on a refinement ladder, finest first.

    The coarsest grid has nominal ``spacing`` (and ``fine``, see
    `pbgrid.grid.make_coordinates`); each further grid bisects every cell of the one
    before, ``count`` grids in all. With FAS the grids are levels of one hierarchy, each
    converged in turn from the interpolated coarser solution (nested iteration), so the
    whole ladder costs little more than the finest solve. With SOR, and on corner-graded
    grids (which are rebuilt rather than bisected), each grid is solved on its own.
    """
    h, margin, maxiter = _check_options(pair, surface, spacing, method, rtol, atol, maxiter,
                                        margin)
    count = V.integer("count", count, low=1)
    coords = ladder_coordinates(pair, surface, h, count, margin, fine)
    if method == "sor" or not coords[0].nested:
        return [solve(pair, surface, spacing=c, method=method, rtol=rtol, atol=atol,
                      maxiter=maxiter, margin=margin) for c in coords[::-1]]
    start = time.perf_counter()
    levels = _levels(pair, surface, coords[-1], margin)
    results = solve_fas(levels, np.zeros(levels[0].shape), rtol, atol,
                        maxiter or NUMERICS.max_cycles, NUMERICS.presmooth,
                        NUMERICS.postsmooth, None, nested=True)
    seconds = time.perf_counter() - start
    return [_solution(pair, surface, levels[k:], "fas", *results[k], seconds)
            for k in range(count)]


def refinements(pair: PlatePair, surface: Surface, coords: Coordinates, method: str = "fas",
                rtol: float = 1e-3, margin: float = NUMERICS.margin):
    """Converged solutions on ``coords``, ``coords.refined()``, ... as they are asked
    for: a generator of (`Coordinates`, `Solution`), coarsest first, without end.

    With FAS on nested grids each new grid is one more level on top of the hierarchy
    already built and solved: the second started from the first's converged solution
    (the last step of a nested full multigrid), each later one from the two below it
    extrapolated (`pbgrid.multigrid.extrapolated_start`), so stopping after any grid
    costs about what `solve_ladder` would have for the grids so far (which starts from
    the coarser solution alone, so the two agree to the algebraic error left at
    ``rtol``). With SOR, and on corner-graded grids (rebuilt rather than bisected), each
    grid is solved on its own.
    """
    c, margin, _ = _check_options(pair, surface, coords, method, rtol, 0.0, None, margin)
    if not isinstance(c, Coordinates):
        raise TypeError(f"coords must be pbgrid.grid.Coordinates, got {type(c).__name__}")
    if method == "sor" or not c.nested:
        while True:
            yield c, solve(pair, surface, spacing=c, method=method, rtol=rtol, margin=margin)
            c = c.refined()
    start = time.perf_counter()
    levels = _levels(pair, surface, c, margin)
    result = solve_fas(levels, np.zeros(levels[0].shape), rtol, 0.0, NUMERICS.max_cycles,
                       NUMERICS.presmooth, NUMERICS.postsmooth)
    coarser = None
    while True:
        # _solution fills the plate nodes of u in place: hand it a copy, keep the iterate.
        u = result[0]
        yield c, _solution(pair, surface, levels, "fas", u.copy(), *result[1:],
                           time.perf_counter() - start)
        start = time.perf_counter()
        c = c.refined()
        levels = _levels(pair, surface, c, margin, count=1) + levels
        # From the third grid on, the two grids below predict the new one's start.
        result = solve_fas_from(levels, u, rtol, 0.0, NUMERICS.max_cycles,
                                NUMERICS.presmooth, NUMERICS.postsmooth, coarser_u=coarser)
        coarser = u

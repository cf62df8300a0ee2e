"""`solve`: the nonlinear Poisson-Boltzmann equation around a plate pair."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import xarray as xr

from . import _validate as V
from . import multigrid as MG
from .errors import ConvergenceError
from .geometry import ConstantCharge, ConstantPotential, PlatePair, Surface
from .grid import (DEFAULT_MARGIN, Coordinates, Level, build_levels, coarsest_spacing_limit,
                   make_coordinates)
from .sor import optimal_omega

__all__ = ["Solution", "solve", "default_spacing"]

METHODS = ("fas", "sor")
# Grids above this many nodes would need more memory than a workstation should give
# one solve (about 36 float64 arrays per node over all levels).
MAX_NODES = 60_000_000


@dataclass
class Solution:
    """Potential around a plate pair on the half domain y >= 0, with diagnostics.

    Attributes
    ----------
    potential : xarray.DataArray
        u(x, y) in units of kT/(z e) on the finest grid (dims x, y).
    pair, surface : the inputs.
    grid : Level
        The finest level (coordinates, stencil, masks).
    method : "fas" or "sor".
    residual_history : list of float
        Nonlinear residual norm after each cycle (FAS) or check (SOR).
    iterations : int
        V-cycles after full multigrid (FAS) or sweeps (SOR).
    converged : bool
    truncation_error : float
        Estimated norm of the truncation error, the yardstick the residual is held to.
    seconds : float
        Wall time of the solve.
    """

    potential: xr.DataArray
    pair: PlatePair
    surface: Surface
    grid: Level
    method: str
    residual_history: list = field(default_factory=list)
    iterations: int = 0
    converged: bool = False
    truncation_error: float = float("nan")
    seconds: float = 0.0
    levels: list = field(default_factory=list, repr=False)

    @property
    def spacing(self) -> float:
        return self.grid.h

    @property
    def unknowns(self) -> int:
        return self.grid.unknowns

    @property
    def u(self) -> np.ndarray:
        """The potential as a plain array indexed [i, j]."""
        return self.potential.values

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
        arms = self.grid.neumann
        if arms is None:
            i, j = np.nonzero(self.grid.on_plate)
            x, y, u = self.grid.x[i], self.grid.y[j], self.u[i, j]
            nx = ny = np.full(x.size, np.nan)
        else:
            x, y, u = arms.bx, arms.by, arms.surface_values(self.u)
            nx, ny = arms.nx, arms.ny
        return xr.Dataset({"u": ("point", u), "nx": ("point", nx), "ny": ("point", ny)},
                          coords={"x": ("point", x), "y": ("point", y)})

    @property
    def surface_potential(self) -> tuple[float, float]:
        """(lowest, highest) surface potential on the plate: (u0, u0) at constant
        potential; the range the charge produces at constant charge."""
        if self.grid.neumann is None:
            return (self.surface.value, self.surface.value)
        u = self.surface_samples["u"].values
        return (float(u.min()), float(u.max()))


def default_spacing(pair: PlatePair) -> float:
    """A nominal spacing that resolves the plate: a power of two (in Debye lengths) no
    larger than 1/16 and length/16. The gap and the plate ends get finer cells through
    the grid's grading (`pbgrid.grid.make_coordinates`)."""
    target = min(1.0 / 16.0, pair.length / 16.0)
    if pair.thickness > 0:
        target = min(target, pair.thickness / 4.0)
    return 2.0 ** math.floor(math.log2(target))


def _check_options(pair, surface, spacing, method, rtol, atol, maxiter, margin):
    if not isinstance(pair, PlatePair):
        raise TypeError(f"pair must be a pbgrid.PlatePair, got {type(pair).__name__}")
    if not isinstance(surface, (ConstantPotential, ConstantCharge)):
        raise TypeError("surface must be pbgrid.ConstantPotential(u0) or "
                        f"pbgrid.ConstantCharge(s), got {type(surface).__name__}")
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
    h = spacing
    V.real("rtol", rtol, positive=True)
    V.real("atol", atol, nonnegative=True)
    margin = V.real("margin", margin, low=2.0, high=1e3,
                    hint="the distance from the plates to the outer boundary in Debye lengths")
    if maxiter is not None:
        maxiter = V.integer("maxiter", maxiter, low=1)
    xmin, xmax, _, ymax = pair.bounds
    if isinstance(h, Coordinates):
        nodes = h.nodes
    else:
        nodes = ((xmax - xmin + 2 * margin + 2) / h) * ((ymax + margin + 1) / h)
    hx = h.h if isinstance(h, Coordinates) else h
    if nodes > MAX_NODES:
        raise ValueError(f"spacing = {hx:g} needs about {nodes:.3g} grid nodes, more than "
                         f"the {MAX_NODES:.0e} allowed; use a larger spacing")
    return h, margin, maxiter


def solve(pair: PlatePair, surface: Surface, spacing: float | None = None, method: str = "fas",
          rtol: float = 1e-3, atol: float = 0.0, maxiter: int | None = None,
          margin: float = DEFAULT_MARGIN, presmooth: int = 2, postsmooth: int = 2,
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
        The grid is uniform except between the plate's ends, where cells are adjusted
        (by a few per cent) so that both ends are grid nodes
        (`pbgrid.grid.make_coordinates`). A `pbgrid.grid.Coordinates` is used as given.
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
        Largest number of V-cycles (default 60) or SOR sweeps (default 200000).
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
    >>> sol.converged
    True
    """
    h, margin, maxiter = _check_options(pair, surface, spacing, method, rtol, atol, maxiter,
                                        margin)
    start = time.perf_counter()
    levels = _levels(pair, surface, h, margin)
    u, history, iterations, tau = solve_levels(levels, method=method, rtol=rtol, atol=atol,
                                               maxiter=maxiter, presmooth=presmooth,
                                               postsmooth=postsmooth, callback=callback)
    fine = levels[0]
    _fill_plate(fine, u)
    potential = xr.DataArray(
        u, coords={"x": fine.x, "y": fine.y}, dims=("x", "y"), name="potential",
        attrs={"long_name": "dimensionless electric potential z e psi / kT",
               "units": "1"})
    return Solution(potential=potential, pair=pair, surface=surface, grid=fine, method=method,
                    residual_history=history, iterations=iterations, converged=True,
                    truncation_error=tau, seconds=time.perf_counter() - start, levels=levels)


def _fill_plate(lev: Level, u) -> None:
    """Constant charge: give the nodes on the plate (not unknowns) the mean surface
    potential of the arms that end on them, so plots show a plausible plate."""
    arms = lev.neumann
    if arms is None or arms.i.size == 0:
        return
    values = arms.surface_values(u)
    ends = arms.on_node >= 0
    total = np.bincount(arms.on_node[ends], weights=values[ends], minlength=u.size)
    count = np.bincount(arms.on_node[ends], minlength=u.size)
    flat = u.ravel()
    filled = count > 0
    flat[filled] = total[filled] / count[filled]
    rest = lev.on_plate.ravel() & ~filled
    flat[rest] = values.mean()


def _levels(pair, surface, spacing, margin):
    if isinstance(surface, ConstantCharge):
        return build_levels(pair, grahame_potential(surface.s), spacing, margin,
                            charge=surface.s)
    return build_levels(pair, surface.u0, spacing, margin)


def grahame_potential(s: float) -> float:
    """Surface potential of an isolated plate with charge s: 2 asinh(s/2) (Grahame)."""
    return 2.0 * math.asinh(0.5 * s)


def solve_levels(levels: list[Level], f: np.ndarray | None = None, method: str = "fas",
                 rtol: float = 1e-3, atol: float = 0.0, maxiter: int | None = None,
                 presmooth: int = 2, postsmooth: int = 2, callback=None):
    """Solve A(u) = f on a prepared hierarchy (f = 0 by default).

    The array-level engine under `solve`, also used with a source term by the
    manufactured-solution tests. Returns (u, residual_history, iterations, tau).
    """
    f = np.zeros(levels[0].shape) if f is None else np.where(levels[0].active != 0, f, 0.0)
    if method == "fas":
        return _solve_fas(levels, f, rtol, atol, maxiter or 60, presmooth, postsmooth, callback)
    return _solve_sor(levels, f, rtol, atol, maxiter or 200_000, callback)


def solve_ladder(pair: PlatePair, surface: Surface, spacing: float, count: int = 3,
                 method: str = "fas", rtol: float = 1e-3, atol: float = 0.0,
                 maxiter: int | None = None, margin: float = DEFAULT_MARGIN,
                 fine: float | None = None) -> list[Solution]:
    """Converged solutions on a refinement ladder, finest first.

    The coarsest grid has nominal ``spacing`` (and ``fine``, see
    `pbgrid.grid.make_coordinates`); each further grid bisects every cell of the one
    before, ``count`` grids in all. With FAS the grids are levels of one hierarchy, each
    converged in turn from the interpolated coarser solution (nested iteration), so the
    whole ladder costs little more than the finest solve. With SOR each grid is solved
    on its own.
    """
    h, margin, maxiter = _check_options(pair, surface, spacing, method, rtol, atol, maxiter,
                                        margin)
    count = V.integer("count", count, low=1)
    coords = [make_coordinates(pair, h, margin, fine,
                               grade_tips=isinstance(surface, ConstantCharge))]
    for _ in range(count - 1):
        coords.append(coords[-1].refined())
    if method == "sor" or not coords[0].nested:
        # Corner-graded grids (thick plates) are not bisections of each other: solve each.
        return [solve(pair, surface, spacing=c, method=method, rtol=rtol, atol=atol,
                      maxiter=maxiter, margin=margin) for c in coords[::-1]]
    start = time.perf_counter()
    levels = _levels(pair, surface, coords[-1], margin)
    results = _solve_fas(levels, np.zeros(levels[0].shape), rtol, atol, maxiter or 60, 2, 2,
                         None, nested=True)
    seconds = time.perf_counter() - start
    out = []
    for k in range(count):
        u, history, iterations, tau = results[k]
        lev = levels[k]
        _fill_plate(lev, u)
        potential = xr.DataArray(u, coords={"x": lev.x, "y": lev.y}, dims=("x", "y"),
                                 name="potential")
        out.append(Solution(potential=potential, pair=pair, surface=surface, grid=lev,
                            method="fas", residual_history=history, iterations=iterations,
                            converged=True, truncation_error=tau, seconds=seconds,
                            levels=levels[k:]))
    return out


def _target(tau_norm: float, rtol: float, atol: float) -> float:
    return max(atol, rtol * tau_norm)


def _fail(method, r, target, it):
    what = "V-cycles" if method == "fas" else "sweeps"
    raise ConvergenceError(
        f"{method.upper()} did not converge: residual {r:.3e} after {it} {what}, "
        f"target {target:.3e}", residual=r, target=target, iterations=it)


def _solve_fas(levels, f, rtol, atol, maxiter, presmooth, postsmooth, callback,
               nested=False):
    """Full multigrid. With ``nested``, every level is converged in turn (coarse to fine)
    and (u, history, iterations, tau) is returned for each, finest first; otherwise the
    coarser levels get one V-cycle each, as in textbook FMG, and only the finest is
    returned."""
    ws = MG.Workspace(levels)
    ws.f[0][:] = f
    for k in range(len(levels) - 1):
        MG.restrict(levels[k], levels[k + 1], ws.f[k], ws.f[k + 1])
    last = len(levels) - 1
    MG.coarse_solve(levels[last], ws.u[last], ws.f[last], ws.r[last])
    results = []
    for k in range(last - 1, -1, -1):
        lev = levels[k]
        MG.interpolate(lev, ws.u[k + 1], ws.u[k])
        inactive = lev.active == 0
        ws.u[k][inactive] = lev.fixed[inactive]
        MG.relax_band(lev, ws.u[k], ws.f[k],
                      MG.FMG_BAND_SWEEPS if k == 0 or nested else MG.BAND_SWEEPS)
        if k == 0 or nested:
            results.append(_cycle_to_tolerance(levels, ws, k, rtol, atol, maxiter, presmooth,
                                               postsmooth, callback if k == 0 else None))
        else:
            MG.vcycle(levels, ws, k, presmooth, postsmooth)
    return results[::-1] if nested else results[0]


def _cycle_to_tolerance(levels, ws, k, rtol, atol, maxiter, presmooth, postsmooth, callback):
    lev, u, f, r = levels[k], ws.u[k], ws.f[k], ws.r[k]
    history = []
    acceleration = MG.Acceleration(lev)
    for it in range(1, maxiter + 1):
        tau = MG.vcycle(levels, ws, k, presmooth, postsmooth) / 3.0
        MG.residual(lev, u, f, r)
        res = acceleration.step(u, f, r, MG.norm(lev, r))
        history.append(res)
        if callback is not None:
            callback(it, res)
        if not np.isfinite(res):
            _fail("fas", res, _target(tau, rtol, atol), it)
        if res <= _target(tau, rtol, atol):
            return u.copy(), history, it, tau
    _fail("fas", res, _target(tau, rtol, atol), maxiter)


def _solve_sor(levels, f, rtol, atol, maxiter, callback, check_every=25):
    fine = levels[0]
    u = fine.fixed.copy()
    r = np.zeros(fine.shape)
    omega = optimal_omega(fine)
    history = []
    it = 0
    while it < maxiter:
        n = min(check_every, maxiter - it)
        MG.smooth(fine, u, f, n, omega=omega)
        it += n
        MG.residual(fine, u, f, r)
        res = MG.norm(fine, r)
        history.append(res)
        if callback is not None:
            callback(it, res)
        if not np.isfinite(res):
            break
        tau = MG.truncation_norm(levels, u) / 3.0
        if res <= _target(tau, rtol, atol):
            return u, history, it, tau
    _fail("sor", res, _target(MG.truncation_norm(levels, u) / 3.0, rtol, atol), it)

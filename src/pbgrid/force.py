"""Force on plate 1 from the total stress: mid-plane traction and contour integral.

Dimensionless, per unit depth (units n0 kT lambda_D; moments n0 kT lambda_D^2), see
../shared/PHYSICS.md. On the mid-plane du/dy = 0, so the traction is

    p(x) = 2 (cosh u - 1) + (du/dx)^2          (osmotic + Maxwell)

and F_total is its integral. The same force is the flux of the stress tensor
T = -2 (cosh u - 1) I + 2 grad u grad u^T - |grad u|^2 I through any closed curve
around plate 1, which `contour_force` evaluates on a rectangle as an independent check.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .solver import Solution

__all__ = ["Force", "ContourForce", "midplane_force", "midplane_traction", "contour_force",
           "compute_force"]


@dataclass(frozen=True)
class Force:
    """Double-layer force on plate 1, per unit depth, dimensionless.

    Attributes
    ----------
    total : float
        F_total = integral of 2 (cosh u - 1) + (du/dx)^2 over the mid-plane (along +y,
        repulsive when positive).
    osmotic : float
        The osmotic part, integral of 2 (cosh u - 1): what the older literature reports.
    maxwell : float
        total - osmotic, the Maxwell-stress part.
    x_center : float
        Line of action: integral x p dx / total, normal to the mid-plane.
    moment : float
        Torque on plate 1 about its centroid, counter-clockwise positive:
        (x_center - x of the centroid) * total.
    error_estimate : float
        Estimated absolute error of ``total`` (NaN from a single solve; `compute_force`
        fills it in from two resolutions).
    """

    total: float
    osmotic: float
    maxwell: float
    x_center: float
    moment: float
    error_estimate: float = float("nan")
    spacing: float = float("nan")
    unknowns: int = 0
    seconds: float = 0.0

    @property
    def maxwell_fraction(self) -> float:
        """Share of the total force that the osmotic-only formula misses."""
        return self.maxwell / self.total if self.total else float("nan")

    def asdict(self) -> dict:
        return asdict(self)


def midplane_traction(solution: Solution):
    """The mid-plane traction split into its parts, on the grid.

    Returns (x, osmotic, maxwell): osmotic = 2 (cosh u - 1) at the nodes x, and
    maxwell = (du/dx)^2 from central differences at the same nodes.
    """
    u = solution.u[:, 0]
    x = solution.grid.x
    osmotic = 2.0 * (np.cosh(u) - 1.0)
    return x, osmotic, np.gradient(u, x) ** 2


def midplane_force(solution: Solution) -> Force:
    """Integrate the mid-plane traction of a solution (second-order quadrature).

    The osmotic part uses the trapezoidal rule on the nodes; the Maxwell part the
    midpoint rule on the one-sided differences (u_{i+1} - u_i)/dx, which sit at the cell
    midpoints. Both are second order, like the solver. Beyond the box u = 0 is imposed,
    so the tail outside it contributes at the exp(-2 margin) level only.

    Examples
    --------
    >>> import pbgrid
    >>> sol = pbgrid.solve(pbgrid.PlatePair(4.0, 1.0), pbgrid.ConstantPotential(2.0),
    ...                    spacing=0.125)
    >>> force = pbgrid.midplane_force(sol)
    >>> round(force.x_center, 6)
    2.0
    """
    u = solution.u[:, 0]
    x = solution.grid.x
    dx = np.diff(x)
    osm = 2.0 * (np.cosh(u) - 1.0)
    w = np.zeros(u.size)
    w[:-1] += 0.5 * dx
    w[1:] += 0.5 * dx
    osmotic = float(np.sum(w * osm))
    maxwell_cells = np.diff(u) ** 2 / dx          # (du/dx)^2 dx on each cell
    xm = 0.5 * (x[1:] + x[:-1])
    maxwell = float(np.sum(maxwell_cells))
    total = osmotic + maxwell
    first = float(np.sum(w * osm * x) + np.sum(maxwell_cells * xm))
    x_center = first / total if total else float("nan")
    xg = solution.pair.centroid[0]
    return Force(total=total, osmotic=osmotic, maxwell=maxwell, x_center=x_center,
                 moment=(x_center - xg) * total if total else 0.0, spacing=solution.spacing,
                 unknowns=solution.unknowns, seconds=solution.seconds)


@dataclass(frozen=True)
class ContourForce:
    """Force (fx, fy) and moment about plate 1's centroid from a closed contour."""

    fx: float
    fy: float
    moment: float
    rectangle: tuple


def contour_force(solution: Solution, rectangle) -> ContourForce:
    """Force on plate 1 from the stress tensor on a rectangle around it.

    Parameters
    ----------
    solution : Solution
    rectangle : (x0, x1, y0, y1)
        Encloses plate 1 and not plate 2: 0 <= y0 < gap/2, and it must stay two grid
        spacings clear of the plate and inside the box. Edges are snapped to the nearest
        grid lines.

    Returns
    -------
    ContourForce
        fy should equal `midplane_force(solution).total` and fx vanish, both up to the
        discretisation error.
    """
    lev = solution.grid
    x, y = lev.x, lev.y
    try:
        x0, x1, y0, y1 = (float(v) for v in rectangle)
    except (TypeError, ValueError):
        raise TypeError(f"rectangle must be (x0, x1, y0, y1), got {rectangle!r}") from None
    i0, i1 = int(np.abs(x - x0).argmin()), int(np.abs(x - x1).argmin())
    j0, j1 = int(np.abs(y - y0).argmin()), int(np.abs(y - y1).argmin())
    if not (x[0] < x0 < x1 < x[-1] and 0 <= y0 < y1 < y[-1]
            and 0 < i0 < i1 < x.size - 1 and 0 <= j0 < j1 < y.size - 1):
        raise ValueError(f"rectangle = {tuple(rectangle)} must lie inside the box "
                         f"x in ({x[0]:g}, {x[-1]:g}), y in [0, {y[-1]:g}) with x0 < x1, y0 < y1")
    xmin, xmax, ymin, ymax = solution.pair.bounds
    # The central differences on the contour must not reach the plate: the next grid
    # line inside each edge must still be clear of it.
    if not (x[i0 + 1] < xmin and x[i1 - 1] > xmax and y[j0 + 1] < ymin and y[j1 - 1] > ymax):
        raise ValueError(f"rectangle = {tuple(rectangle)} must enclose plate 1 "
                         f"(x {xmin:g}..{xmax:g}, y {ymin:g}..{ymax:g}) with more than one "
                         "grid cell to spare on every side")
    u = solution.u
    # Second-order differences on the tensor grid; on the mid-plane row the mirror node
    # gives du/dy = 0 exactly.
    ux = np.gradient(u, x, axis=0)
    uy = np.gradient(u, y, axis=1)
    uy[:, 0] = 0.0
    osm = 2.0 * (np.cosh(u) - 1.0)
    txx = -osm + ux**2 - uy**2
    tyy = -osm + uy**2 - ux**2
    txy = 2.0 * ux * uy
    xg, yg = solution.pair.centroid

    def trapezoid(values, coords):
        return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(coords)))

    X, Y = np.meshgrid(x, y, indexing="ij")
    fx = fy = mz = 0.0
    # Each edge: traction t = T n with the outward normal n; moment (r - r_g) x t.
    xs, ys = x[i0:i1 + 1], y[j0:j1 + 1]
    for sl, (nx_, ny_), step in (((slice(i0, i1 + 1), j0), (0.0, -1.0), xs),
                                 ((slice(i0, i1 + 1), j1), (0.0, 1.0), xs),
                                 ((i0, slice(j0, j1 + 1)), (-1.0, 0.0), ys),
                                 ((i1, slice(j0, j1 + 1)), (1.0, 0.0), ys)):
        tx = txx[sl] * nx_ + txy[sl] * ny_
        ty = txy[sl] * nx_ + tyy[sl] * ny_
        rx, ry = X[sl] - xg, Y[sl] - yg
        fx += trapezoid(tx, step)
        fy += trapezoid(ty, step)
        mz += trapezoid(rx * ty - ry * tx, step)
    return ContourForce(fx=float(fx), fy=float(fy), moment=float(mz),
                        rectangle=(float(x[i0]), float(x[i1]), float(y[j0]), float(y[j1])))


# --- force to a requested accuracy ---------------------------------------------------
# Largest finest grid compute_force will use by default (nodes); about 4 GB of arrays.
DEFAULT_MAX_UNKNOWNS = 16_000_000


def extrapolate(spacings, values):
    """Limit h -> 0 of the last three values under the model F(h) = F* + a h + b h^2.

    The ends of a thin Dirichlet plate make the potential behave like sqrt(distance), and
    the error that this spreads over the grid is first order (the pollution of a crack
    singularity is O(h^(2 * 1/2))), while the smooth part of the error is second order.
    Fitting both terms removes them together; the model was checked against grids down to
    spacing 1/256 (README, "Accuracy").
    """
    h = np.asarray(spacings[-3:], dtype=float)
    A = np.vstack([np.ones(3), h, h**2]).T
    return np.linalg.solve(A, np.asarray(values, dtype=float)[-3:])[0]


def extrapolate_second_order(spacings, values):
    """Limit h -> 0 of the last two values under the model F(h) = F* + b h^2
    (Richardson). For graded grids (`pbgrid.grid.Coordinates.nested` False: thick plates'
    corners and constant-charge tips with cells ~h^2), whose grids are rebuilt rather
    than bisected: there the force converges at second order or faster, but not as
    a h + b h^2 (measured on L 4, D 1, parallel, s 3: forces 29.903, 29.686, 29.676 at
    h 1/8, 1/16, 1/32 against 29.676 on finer grids; the three-term fit gives 29.732)."""
    h = np.asarray(spacings[-2:], dtype=float)
    v = np.asarray(values, dtype=float)[-2:]
    w = (h[0] / h[1]) ** 2
    return float((w * v[1] - v[0]) / (w - 1.0))


def default_start_spacing(pair) -> float:
    """Coarsest nominal spacing of compute_force's ladder: sixteen cells along the plate,
    at most 1/4. The gap and the plate ends get cells of gap/8 (and at most twice the
    surface screening length) on that grid
    (`pbgrid.grid.make_coordinates`)."""
    target = min(0.25, pair.length / 16.0)
    return 2.0 ** math.floor(math.log2(target))


def compute_force(pair, surface, accuracy: float = 1e-3, spacing: float | None = None,
                  method: str = "fas", max_unknowns: int = DEFAULT_MAX_UNKNOWNS,
                  rtol: float = 1e-5, margin: float | None = None,
                  atol: float = 0.0) -> Force:
    """Solve on a ladder of grids and return the extrapolated force with its error.

    Solves on grids h0, h0/2, h0/4, h0/8 (one nested multigrid solve; each grid bisects
    the cells of the one before), then h0/16, ... as needed; extrapolates each force
    component with `extrapolate` over the last three grids (on graded grids, which are
    rebuilt rather than bisected, with `extrapolate_second_order` over the last two).
    The error estimate of the
    extrapolated total is the larger of its change from the previous grids and
    2 % of the distance between the finest grid and the extrapolation; for constant
    charge also at least the change between the two finest grids. It stops when
    the estimate is below ``accuracy * |total|``, or warns and returns (with the honest
    estimate) when the next grid would exceed ``max_unknowns``.

    Parameters
    ----------
    pair : PlatePair
    surface : ConstantPotential or ConstantCharge
    accuracy : float
        Target relative error of the total force (default 0.1 %).
    atol : float
        Absolute floor of the target, in n0 kT lambda_D: the ladder stops once the
        estimate is below ``max(accuracy * |total|, atol)`` (default 0: relative only).
    spacing : float, optional
        Coarsest spacing of the ladder; default `default_start_spacing`.
    method : {"fas", "sor"}
    max_unknowns : int
        Largest finest grid (nodes) to use.
    rtol : float
        Solver tolerance relative to the truncation error; tight, because the
        extrapolation weights amplify algebraic error.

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
    import time
    import warnings

    from . import _validate as V
    from .grid import DEFAULT_MARGIN, coarsest_spacing_limit, make_coordinates
    from .solver import solve, solve_ladder

    accuracy = V.real("accuracy", accuracy, positive=True, high=1.0,
                      hint="a relative error, e.g. 1e-3 for 0.1 %")
    max_unknowns = V.integer("max_unknowns", max_unknowns, low=1000)
    atol = V.real("atol", atol, nonnegative=True,
                  hint="an absolute force in n0 kT lambda_D per unit depth")
    h = default_start_spacing(pair) if spacing is None else V.real("spacing", spacing,
                                                                      positive=True)
    margin = DEFAULT_MARGIN if margin is None else margin
    start = time.perf_counter()
    charged = getattr(surface, "kind", "") == "constant_charge"
    spacings, totals, osmotics, firsts = [], [], [], []
    sol = None
    estimate = float("inf")

    def record(solution):
        f = midplane_force(solution)
        spacings.append(solution.spacing)
        totals.append(f.total)
        osmotics.append(f.osmotic)
        firsts.append(f.x_center * f.total)

    # The ladder's three grids must fit the budget: start coarser if they do not.
    hmax = coarsest_spacing_limit(pair) / 2.0
    # Cells across the gap and at the plate ends: an eighth of the gap, and at most twice
    # the local screening length at the surface, 1/sqrt(cosh u0) (for u0 = 10 the
    # potential halves within 0.03 Debye lengths of the plate); for constant charge u0
    # is the isolated plate's potential 2 asinh(s/2).
    fine = min(h, pair.gap / 8.0,
               2.0 / math.sqrt(math.cosh(surface.isolated_potential)))
    def finest_of_four(h, fine):
        grid = make_coordinates(pair, h, margin, fine, grade_tips=charged)
        return grid.refined().refined().refined()

    while finest_of_four(h, fine).nodes > max_unknowns:
        if 2.0 * h > hmax:
            raise ValueError(f"max_unknowns = {max_unknowns} is too small for this plate: "
                             "even the coarsest ladder of four grids needs more nodes")
        h *= 2.0
        fine = min(2.0 * fine, h)
    # The first four grids come from one nested multigrid solve.
    ladder = solve_ladder(pair, surface, h, count=4, method=method, rtol=rtol,
                          margin=margin, fine=fine)
    for solution in ladder[:0:-1]:
        record(solution)
    coords = finest_of_four(h, fine)
    limit = extrapolate if coords.nested else extrapolate_second_order
    while True:
        if sol is None:
            sol = ladder[0]
        else:
            coords = coords.refined()
            sol = solve(pair, surface, spacing=coords, method=method, rtol=rtol,
                        margin=margin)
        record(sol)
        best = limit(spacings, totals)
        estimate = max(abs(best - limit(spacings[:-1], totals[:-1])),
                       0.02 * abs(totals[-1] - best))
        if charged:
            # Constant charge converges at order 1.5 to 2 but not always monotonically
            # (the cut pattern of an inclined face changes from grid to grid), so the
            # extrapolation is not trusted beyond the last grid's own change.
            estimate = max(estimate, abs(totals[-1] - totals[-2]))
        if estimate <= max(accuracy * abs(best), atol):
            break
        next_nodes = coords.refined().nodes
        if next_nodes > max_unknowns:
            warnings.warn(f"compute_force: estimated relative error {estimate / abs(best):.2g} "
                          f"exceeds accuracy = {accuracy:g} (atol {atol:g}); the next grid would need "
                          f"{next_nodes:.3g} nodes (> max_unknowns = {max_unknowns})",
                          RuntimeWarning, stacklevel=2)
            break
    total = best
    osmotic = limit(spacings, osmotics)
    x_center = limit(spacings, firsts) / total if total else float("nan")
    xg = pair.centroid[0]
    return Force(total=total, osmotic=osmotic, maxwell=total - osmotic, x_center=x_center,
                 moment=(x_center - xg) * total, error_estimate=estimate,
                 spacing=spacings[-1], unknowns=sol.unknowns,
                 seconds=time.perf_counter() - start)

"""Force on plate 1 from the total stress: mid-plane traction and contour integral.

Dimensionless, per unit depth (units n0 kT lambda_D; moments n0 kT lambda_D^2). On the
mid-plane du/dy = 0, so the traction is

    p(x) = 2 (cosh u - 1) + (du/dx)^2          (osmotic + Maxwell)

and F_total is its integral. The same force is the flux of the stress tensor
T = -2 (cosh u - 1) I + 2 grad u grad u^T - |grad u|^2 I through any closed curve
around plate 1, which `contour_force` evaluates on a rectangle as an independent check.
The force to a requested accuracy, from a ladder of grids, is `pbgrid.refine.compute_force`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .solver import Solution

__all__ = ["Force", "ContourForce", "midplane_force", "midplane_traction", "contour_force",
           "osmotic_pressure"]


def osmotic_pressure(u):
    """The excess osmotic pressure 2 (cosh u - 1), evaluated as 4 sinh^2(u/2).

    Both are equal, but the first form cancels: below |u| ~ 1e-8 it rounds to exactly 0,
    while the pressure is u^2 (plates a few tens of Debye lengths apart have mid-plane
    potentials far below that, and their force would lose its osmotic part).

    Examples
    --------
    >>> float(osmotic_pressure(1e-9))
    1e-18
    """
    return 4.0 * np.sinh(0.5 * np.asarray(u, dtype=float)) ** 2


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


def _check_solution(solution) -> None:
    if not isinstance(solution, Solution):
        raise TypeError("solution must be a pbgrid.Solution (from pbgrid.solve), got "
                        f"{type(solution).__name__}")


def midplane_traction(solution: Solution):
    """The mid-plane traction split into its parts, on the grid.

    Returns (x, osmotic, maxwell): osmotic = 2 (cosh u - 1) at the nodes x (as
    `osmotic_pressure`, without cancellation), and maxwell = (du/dx)^2 from central
    differences at the same nodes.
    """
    _check_solution(solution)
    u = solution.u[:, 0]
    x = solution.grid.x
    osmotic = osmotic_pressure(u)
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
    _check_solution(solution)
    u = solution.u[:, 0]
    x = solution.grid.x
    dx = np.diff(x)
    osm = osmotic_pressure(u)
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
    _check_solution(solution)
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
    osm = osmotic_pressure(u)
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

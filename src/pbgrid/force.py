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

__all__ = ["Force", "ContourForce", "midplane_force", "midplane_traction", "contour_force"]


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
    h = solution.grid.h
    osmotic = 2.0 * (np.cosh(u) - 1.0)
    dudx = np.zeros_like(u)
    dudx[1:-1] = (u[2:] - u[:-2]) / (2.0 * h)
    return x, osmotic, dudx**2


def midplane_force(solution: Solution) -> Force:
    """Integrate the mid-plane traction of a solution (second-order quadrature).

    The osmotic part uses the trapezoidal rule on the nodes; the Maxwell part the
    midpoint rule on the one-sided differences (u_{i+1} - u_i)/h, which sit at the cell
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
    h = solution.grid.h
    osm = 2.0 * (np.cosh(u) - 1.0)
    w = np.full(u.size, h)
    w[0] = w[-1] = 0.5 * h
    osmotic = float(np.sum(w * osm))
    slope = np.diff(u) / h
    xm = 0.5 * (x[1:] + x[:-1])
    maxwell = float(np.sum(h * slope**2))
    total = osmotic + maxwell
    first = float(np.sum(w * osm * x) + np.sum(h * slope**2 * xm))
    x_center = first / total if total else float("nan")
    xg = solution.pair.centroid[0]
    return Force(total=total, osmotic=osmotic, maxwell=maxwell, x_center=x_center,
                 moment=(x_center - xg) * total if total else 0.0)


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
    h = lev.h
    x, y = lev.x, lev.y
    try:
        x0, x1, y0, y1 = (float(v) for v in rectangle)
    except (TypeError, ValueError):
        raise TypeError(f"rectangle must be (x0, x1, y0, y1), got {rectangle!r}") from None
    i0, i1 = int(round((x0 - x[0]) / h)), int(round((x1 - x[0]) / h))
    j0, j1 = int(round(y0 / h)), int(round(y1 / h))
    if not (0 < i0 < i1 < x.size - 1 and 0 <= j0 < j1 < y.size - 1):
        raise ValueError(f"rectangle = {tuple(rectangle)} must lie inside the box "
                         f"x in ({x[0]:g}, {x[-1]:g}), y in [0, {y[-1]:g}) with x0 < x1, y0 < y1")
    xmin, xmax, ymin, ymax = solution.pair.bounds
    clear = 2 * h
    tol = 1e-9
    if not (x[i0] <= xmin - clear + tol and x[i1] >= xmax + clear - tol
            and y[j0] <= ymin - clear + tol and y[j1] >= ymax + clear - tol):
        raise ValueError(f"rectangle = {tuple(rectangle)} must enclose plate 1 "
                         f"(x {xmin:g}..{xmax:g}, y {ymin:g}..{ymax:g}) with a clearance of "
                         f"two grid spacings ({clear:g})")
    u = solution.u
    # Central differences; on the mid-plane row the mirror node gives du/dy = 0.
    ux = np.zeros_like(u)
    uy = np.zeros_like(u)
    ux[1:-1, :] = (u[2:, :] - u[:-2, :]) / (2 * h)
    uy[:, 1:-1] = (u[:, 2:] - u[:, :-2]) / (2 * h)
    osm = 2.0 * (np.cosh(u) - 1.0)
    txx = -osm + ux**2 - uy**2
    tyy = -osm + uy**2 - ux**2
    txy = 2.0 * ux * uy
    xg, yg = solution.pair.centroid

    def trapezoid(values):
        return h * (values.sum() - 0.5 * (values[0] + values[-1]))

    X, Y = np.meshgrid(x, y, indexing="ij")
    fx = fy = mz = 0.0
    # Each edge: traction t = T n with the outward normal n; moment (r - r_g) x t.
    for sl, (nx_, ny_) in (((slice(i0, i1 + 1), j0), (0.0, -1.0)),
                           ((slice(i0, i1 + 1), j1), (0.0, 1.0)),
                           ((i0, slice(j0, j1 + 1)), (-1.0, 0.0)),
                           ((i1, slice(j0, j1 + 1)), (1.0, 0.0))):
        tx = txx[sl] * nx_ + txy[sl] * ny_
        ty = txy[sl] * nx_ + tyy[sl] * ny_
        rx, ry = X[sl] - xg, Y[sl] - yg
        fx += trapezoid(tx)
        fy += trapezoid(ty)
        mz += trapezoid(rx * ty - ry * tx)
    return ContourForce(fx=float(fx), fy=float(fy), moment=float(mz),
                        rectangle=(float(x[i0]), float(x[i1]), float(y[j0]), float(y[j1])))

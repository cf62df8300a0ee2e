"""Weak overlap: the force between plates far apart, from one solve of an isolated plate.

When the plates are many Debye lengths apart, each one's double layer reaches the
mid-plane as a small potential phi that obeys the linearised equation
laplacian(phi) = phi there, and to leading order in the overlap the two layers superpose:
on the mid-plane u = 2 phi (plate 2 is plate 1's mirror image), so the traction is

    p(x) = 2 (cosh u - 1) + (du/dx)^2  ->  4 phi^2 + 4 (dphi/dx)^2,

with relative corrections of order exp(-D) (the nonlinearity at the mid-plane, and each
plate's reflection of the other's field). For two infinite plates this is the classical
64 tanh^2(u0/4) exp(-D), and against the exact 1D pressure its relative error is below
(2 + 4 tanh^2(u0/4) D) exp(-D) for every gap measured (`superposition_error`).

phi outside a closed contour C around plate 1 follows from phi and its normal
derivative on C (Green's representation with the modified Bessel kernel
G = K0(|r - r'|) / (2 pi) of laplacian - 1):

    phi(r) = contour integral over C of [G dphi/dn' - phi dG/dn'] ds'   (n: away from plate 1)

so one solve of the isolated plate gives its mid-plane traction at every larger gap and
every angle: rotate the mid-plane into the plate's frame and sum the kernel. Fields
whose sources lie outside C (the mirror image of the solve's own symmetry plane, the
correction from its outer boundary) contribute nothing to this integral, so the
isolated plate is solved as an ordinary pair at a moderate gap (`isolated_plate`) on the
usual box. C is the curve at distance `contour_distance` from the plate, where phi is
small enough that the linearisation beyond it costs a relative (4/3) (t exp(-c))^2 of
the force (t = tanh(u0/4); the 1D Gouy-Chapman tail), and the grid values are
interpolated onto it with cubic Lagrange polynomials. All kernel sums are scaled by
exp(rho_min) so that nothing underflows before the final product: x_center stays
defined where the force itself is below the smallest float.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import special
from scipy.optimize import brentq, minimize_scalar

from . import _validate as V
from .geometry import ConstantCharge, PlatePair
from .settings import NUMERICS

__all__ = ["superposition_error", "switch_gap", "contour_distance", "IsolatedPlate",
           "isolated_plate", "isolated_estimate", "far_force"]

# The constants (`Numerics.far_*`, `Numerics.zero_gap`) are in `pbgrid.settings`. The
# superposition's relative error against the exact 1D pressure is, to leading order,
# (2 + t^2 (4 D - 10)) exp(-D), t = tanh(u0/4) (fitted to the gallery's exact pressures,
# within 3 % at D 10-30 for u0 0.5-700): the 2 is each plate's reflection of the other's
# field (exact in the linear limit: u0 / cosh(D/2) against 2 u0 exp(-D/2)), the t^2 terms
# the nonlinearity across the gap, whose D exp(-D) part is secular;
# (far_reflection + far_secular t^2 D) exp(-D) bounds it at every gap from 3 on.
_GAUSS = np.polynomial.legendre.leggauss(8)


def _tanh2(surface) -> float:
    return math.tanh(abs(surface.isolated_potential) / 4.0) ** 2


def superposition_error(gap: float, surface) -> float:
    """Bound on the relative error of the superposition force at this gap:
    (2 + 4 tanh^2(u/4) gap) exp(-gap), u the isolated plate's surface potential."""
    return ((NUMERICS.far_reflection + NUMERICS.far_secular * _tanh2(surface) * gap)
            * math.exp(-gap))


def contour_distance(surface, accuracy: float) -> float:
    """Distance of the contour C from the plate: the linearisation beyond it costs a
    relative (4/3) (t exp(-c))^2 of the force, kept `Numerics.far_safety` times below
    ``accuracy``."""
    t2 = _tanh2(surface)
    if t2 == 0.0:
        return NUMERICS.far_min_contour
    return max(NUMERICS.far_min_contour,
               0.5 * math.log(4.0 / 3.0 * t2 * NUMERICS.far_safety / accuracy))


def switch_gap(surface, accuracy: float) -> float:
    """Smallest gap at which `far_force` is accurate to ``accuracy``: the superposition
    error `Numerics.far_safety` times below it, and the mid-plane clear of the contour."""
    # The gap at which superposition_error = accuracy / far_safety (a fixed point of
    # D = log((2 + 4 t^2 D) far_safety / accuracy), reached in a few steps).
    superposition = 0.0
    for _ in range(50):
        previous = superposition
        superposition = math.log(max(1.0, (NUMERICS.far_reflection + NUMERICS.far_secular
                                           * _tanh2(surface) * superposition)
                                     * NUMERICS.far_safety / accuracy))
        if abs(superposition - previous) < 1e-9:
            break
    return max(superposition,
               2.0 * (contour_distance(surface, accuracy) + NUMERICS.far_contour_clearance))


# --------------------------------------------------------------------------- contour
def _offset_contour(corners: np.ndarray, c: float, panel: float = 1.0):
    """Gauss-Legendre nodes, weights and outward normals on the curve at distance c from
    the convex polygon ``corners`` (counter-clockwise; two points for a thin plate):
    each edge shifted out by c, and an arc of radius c around each corner."""
    n = len(corners)
    xg, wg = _GAUSS
    pts, nrm, wts = [], [], []

    def add_segment(a, b, normal):
        length = float(np.hypot(*(b - a)))
        k = max(1, math.ceil(length / panel))
        edges = np.linspace(0.0, 1.0, k + 1)
        s = (0.5 * (edges[:-1] + edges[1:])[:, None] + 0.5 * np.diff(edges)[:, None] * xg)
        s = s.ravel()
        pts.append(a + s[:, None] * (b - a))
        nrm.append(np.repeat(normal[None, :], s.size, axis=0))
        wts.append(np.tile(0.5 * np.diff(edges)[:, None] * wg, 1).ravel() * length)

    def add_arc(center, a0, a1):
        sweep = (a1 - a0) % (2.0 * math.pi)
        k = max(1, math.ceil(c * sweep / panel))
        edges = np.linspace(a0, a0 + sweep, k + 1)
        th = (0.5 * (edges[:-1] + edges[1:])[:, None] + 0.5 * np.diff(edges)[:, None] * xg)
        th = th.ravel()
        normal = np.stack([np.cos(th), np.sin(th)], axis=1)
        pts.append(center + c * normal)
        nrm.append(normal)
        wts.append((0.5 * np.diff(edges)[:, None] * wg).ravel() * c)

    normals = []
    for k in range(n):
        a, b = corners[k], corners[(k + 1) % n]
        d = b - a
        normals.append(np.array([d[1], -d[0]]) / float(np.hypot(*d)))
    for k in range(n):
        a, b = corners[k], corners[(k + 1) % n]
        add_segment(a + c * normals[k], b + c * normals[k], normals[k])
        nxt = normals[(k + 1) % n]
        add_arc(b, math.atan2(normals[k][1], normals[k][0]), math.atan2(nxt[1], nxt[0]))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(wts)


def _lagrange(nodes: np.ndarray, t: np.ndarray):
    """Cubic Lagrange weights and their derivatives at t for four nodes per row."""
    w = np.ones_like(nodes)
    dw = np.zeros_like(nodes)
    for k in range(4):
        for m in range(4):
            if m == k:
                continue
            den = nodes[:, k] - nodes[:, m]
            term = (t - nodes[:, m]) / den
            # d/dt of the product: sum over the factor differentiated.
            dw[:, k] = dw[:, k] * term + w[:, k] / den
            w[:, k] = w[:, k] * term
    return w, dw


def _interpolate(x, y, u, px, py):
    """u and its gradient at the points (px, py), bicubic Lagrange on the tensor grid."""
    i = np.clip(np.searchsorted(x, px) - 2, 0, x.size - 4)
    j = np.clip(np.searchsorted(y, py) - 2, 0, y.size - 4)
    ii = i[:, None] + np.arange(4)
    jj = j[:, None] + np.arange(4)
    wx, dwx = _lagrange(x[ii], px)
    wy, dwy = _lagrange(y[jj], py)
    block = u[ii[:, :, None], jj[:, None, :]]            # (n, 4, 4)
    value = np.einsum("na,nb,nab->n", wx, wy, block)
    ux = np.einsum("na,nb,nab->n", dwx, wy, block)
    uy = np.einsum("na,nb,nab->n", wx, dwy, block)
    return value, ux, uy


@dataclass(frozen=True)
class ContourSamples:
    """phi and its outward normal derivative at the quadrature nodes of C, in the plate's
    frame (origin at the near end, x along the plate)."""

    points: np.ndarray
    normals: np.ndarray
    weights: np.ndarray
    phi: np.ndarray
    dphi_dn: np.ndarray
    spacing: float
    unknowns: int


def _samples(solution, c: float) -> ContourSamples:
    pair = solution.pair
    origin = pair.corners[0]
    local = pair.corners - origin
    pts, nrm, wts = _offset_contour(local, c)
    g = solution.grid
    value, ux, uy = _interpolate(g.x, g.y, solution.u, pts[:, 0] + origin[0],
                                 pts[:, 1] + origin[1])
    return ContourSamples(points=pts, normals=nrm, weights=wts, phi=value,
                          dphi_dn=ux * nrm[:, 0] + uy * nrm[:, 1],
                          spacing=solution.spacing, unknowns=solution.unknowns)


# --------------------------------------------------------------------------- mid-plane
def _frame(gap: float, angle: float):
    """Map of the mid-plane x (pair frame) to the plate frame: xi = A x + B, and the
    unit vector d xi / dx."""
    a = math.radians(angle) / 2.0
    e = np.array([math.cos(a), -math.sin(a)])
    offset = np.array([-0.5 * gap * math.sin(a), -0.5 * gap * math.cos(a)])
    return e, offset


def _distance_to_plate(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    d = np.full(len(points), np.inf)
    n = len(corners)
    for k in range(n if n > 2 else 1):
        a, b = corners[k], corners[(k + 1) % n]
        ab = b - a
        s = np.clip(((points - a) @ ab) / float(ab @ ab), 0.0, 1.0)
        d = np.minimum(d, np.hypot(*(points - a - s[:, None] * ab).T))
    return d


def _midplane_nodes(gap, angle, corners):
    """Gauss-Legendre nodes and weights along the mid-plane over the interval where the
    traction is within exp(-2 `Numerics.far_tail`) of its peak."""
    e, offset = _frame(gap, angle)

    def dist(x):
        return float(_distance_to_plate((offset + x * e)[None, :], corners)[0])

    span = float(np.ptp(corners[:, 0])) + gap
    best = minimize_scalar(dist, bounds=(-span, span), method="bounded",
                           options={"xatol": 1e-10})
    x0, d0 = float(best.x), float(best.fun)
    tail = NUMERICS.far_tail
    reach = d0 + tail

    def edge(direction):
        step = max(1.0, math.sqrt(2.0 * tail * d0))
        far = x0 + direction * step
        while dist(far) < reach:
            step *= 2.0
            far = x0 + direction * step
        return brentq(lambda x: dist(x) - reach, x0, far) if direction > 0 else \
            brentq(lambda x: dist(x) - reach, far, x0)

    lo, hi = edge(-1.0), edge(1.0)
    # The profile's width grows like sqrt(gap); panels of a quarter of that (and at most
    # one Debye length, over which the kernel changes by e) integrate it to rounding.
    width = min(1.0, 0.25 * max(1.0, math.sqrt(d0)))
    width = max(width, (hi - lo) / 4000.0)
    k = max(4, math.ceil((hi - lo) / width))
    edges = np.linspace(lo, hi, k + 1)
    xg, wg = _GAUSS
    x = (0.5 * (edges[:-1] + edges[1:])[:, None] + 0.5 * np.diff(edges)[:, None] * xg).ravel()
    w = (0.5 * np.diff(edges)[:, None] * wg).ravel()
    return x, w, e, offset, d0


# Scaled Bessel functions for the kernel: sqrt(rho) K_nu(rho) exp(rho) is smooth in 1/rho
# on rho >= 1 (it tends to sqrt(pi / 2)), so linear interpolation on this table is
# accurate to 1e-10 (tested against scipy), at a small fraction of scipy's cost.
_TABLE_S = np.linspace(0.0, 1.0, 20001)
_TABLE_K0 = np.concatenate([[math.sqrt(math.pi / 2)],
                            special.k0e(1.0 / _TABLE_S[1:]) / np.sqrt(_TABLE_S[1:])])
_TABLE_K1 = np.concatenate([[math.sqrt(math.pi / 2)],
                            special.k1e(1.0 / _TABLE_S[1:]) / np.sqrt(_TABLE_S[1:])])


def _midplane_moments(samples: ContourSamples, x, w, e, offset):
    """Scaled integrals of the superposed traction over the mid-plane nodes x.

    Returns (log_scale, osmotic, maxwell, first): the force parts are
    exp(log_scale) * (osmotic, maxwell), the first moment exp(log_scale) * first.
    """
    from ._kernels.farfield import midplane_field

    r = offset + x[:, None] * e                          # (m, 2) in the plate frame
    p, n = samples.points, samples.normals
    rho_min = min(float(np.hypot(r[k:k + 512, None, 0] - p[None, :, 0],
                                 r[k:k + 512, None, 1] - p[None, :, 1]).min())
                  for k in range(0, len(r), 512))
    if rho_min < 1.0:
        raise ValueError(f"the mid-plane comes within {rho_min:.3g} of the contour; the "
                         "far-field kernel needs at least one Debye length")
    phi = np.empty(len(r))
    dphi = np.empty(len(r))
    midplane_field(np.ascontiguousarray(r[:, 0]), np.ascontiguousarray(r[:, 1]),
                   float(e[0]), float(e[1]), np.ascontiguousarray(p[:, 0]),
                   np.ascontiguousarray(p[:, 1]), np.ascontiguousarray(n[:, 0]),
                   np.ascontiguousarray(n[:, 1]), samples.weights, samples.phi,
                   samples.dphi_dn, rho_min, _TABLE_K0, _TABLE_K1, phi, dphi)
    osm = 4.0 * phi ** 2
    mx = 4.0 * dphi ** 2
    return (-2.0 * rho_min, float(osm @ w), float(mx @ w), float(((osm + mx) * x) @ w))


# --------------------------------------------------------------------------- the ladder
# The isolated plate is solved as a pair whose gap is twice the contour distance plus
# `Numerics.far_isolation_clearance`: the contour must lie above the solve's mid-plane
# with a cell or two to spare. What the mirror image adds inside the contour is a field
# regular there, which the representation does not see, and its reflection on the plate
# is exp(-gap) smaller. Its grids are graded at the tips (`make_coordinates(neumann=True)`)
# whatever the surface: for constant potential the far field then converges at second
# order (L 10, u0 4, h 1/8..1/64: successive changes 5.9e-4, 1.2e-4, 2.8e-5 of 4.0e-2)
# instead of about 1.5 (2.1e-3, 6.8e-4, 2.3e-4, 8.4e-5), and meets 1e-3 one grid earlier.
# At least `Numerics.far_first_grids` grids, as compute_force's ladder: the coarsest
# (h 1/4, tips not yet graded) is outside the asymptotic range, and an estimate from the
# first three can miss (L 4, u0 7, gap 10.6: 1.7e-3 estimated, 4.7e-3 true; from four:
# 4.3e-4, 4.0e-4).


@dataclass
class IsolatedPlate:
    """One plate's exterior field on a ladder of grids, for `far_force`.

    Build with `isolated_plate`; `refine` adds a grid. ``samples`` holds the contour data
    of each grid, coarsest first, in the plate's frame (origin at its near end).
    """

    pair: PlatePair                 # the pair solved in its place (`_isolation_pair`)
    surface: object
    contour: float
    method: str = "fas"
    samples: list = field(default_factory=list)
    coordinates: object = field(default=None, repr=False)
    seconds: float = 0.0

    @property
    def corners(self) -> np.ndarray:
        return self.pair.corners - self.pair.corners[0]

    def ladder_values(self, gap: float, angle: float):
        """(log_scale, totals, osmotics, firsts), the scaled mid-plane integrals at this
        gap and angle on each grid, coarsest first."""
        x, w, e, offset, _ = _midplane_nodes(gap, angle, self.corners)
        rows = [_midplane_moments(s, x, w, e, offset) for s in self.samples]
        # The kernel scale depends only on the contour and the mid-plane, not on the grid.
        log_scale = rows[0][0]
        return (log_scale, [r[1] + r[2] for r in rows], [r[1] for r in rows],
                [r[3] for r in rows])

    def refine(self) -> None:
        """Solve the next grid (spacing halved, tips and corners regraded)."""
        from .solver import solve

        start = time.perf_counter()
        self.coordinates = (self.coordinates.refined() if self.samples else self.coordinates)
        sol = solve(self.pair, self.surface, spacing=self.coordinates, method=self.method,
                    rtol=NUMERICS.ladder_rtol)
        self.samples.append(_samples(sol, self.contour))
        self.seconds += time.perf_counter() - start

    @property
    def next_nodes(self) -> int:
        return self.coordinates.refined().nodes

    def copy(self) -> "IsolatedPlate":
        """A ladder that can be refined without changing this one."""
        return dataclasses.replace(self, samples=list(self.samples))


def isolated_plate(length: float, thickness: float, surface, accuracy: float = 1e-3,
                   method: str = "fas", max_unknowns: int | None = None) -> IsolatedPlate:
    """The isolated plate's contour data on a ladder of grids from
    `pbgrid.refine.default_start_spacing` down: at least `Numerics.far_first_grids`, then finer until
    the far force at the switch gap, parallel and at 90 degrees, meets ``accuracy``.

    The ladder depends only on the plate, the surface and the accuracy, so every gap and
    angle evaluated on it (`far_force`) is reproducible whatever was computed before."""
    from .grid import make_coordinates
    from .refine import default_start_spacing

    contour = contour_distance(surface, accuracy)
    pair = _isolation_pair(length, thickness, contour)
    h = default_start_spacing(pair)
    plate = IsolatedPlate(pair=pair, surface=surface, contour=contour, method=method,
                          coordinates=make_coordinates(pair, h, _margin(contour),
                                                       neumann=True))
    for _ in range(NUMERICS.far_first_grids):
        plate.refine()
    gap = switch_gap(surface, accuracy)
    for angle in (0.0, 90.0):
        _converge(plate, gap, angle, accuracy, max_unknowns)
    return plate


def _model_error(gap: float, surface, contour: float) -> float:
    """The approximations' own relative errors: superposition and the linearisation
    beyond the contour."""
    return (superposition_error(gap, surface)
            + 4.0 / 3.0 * _tanh2(surface) * math.exp(-2.0 * contour))


def _converge(plate: IsolatedPlate, gap: float, angle: float, accuracy: float,
              max_unknowns: int | None, atol: float = 0.0):
    """Refine ``plate`` until the far force at (gap, angle) meets ``accuracy``, or the
    budget or `Numerics.far_max_grids` stops it (then with a warning). Returns the ladder's result:
    (log_scale, total, osmotic, first, estimate), scaled as in `ladder_values`."""
    from .refine import extrapolate_second_order as limit

    max_unknowns = NUMERICS.max_unknowns if max_unknowns is None else max_unknowns
    model = _model_error(gap, plate.surface, plate.contour)
    charged = isinstance(plate.surface, ConstantCharge)
    while True:
        log_scale, totals, osmotics, firsts = plate.ladder_values(gap, angle)
        hs = [s.spacing for s in plate.samples]
        best = limit(hs, totals)
        ladder = max(abs(best - limit(hs[:-1], totals[:-1])),
                     NUMERICS.estimate_floor * abs(totals[-1] - best))
        if charged:
            ladder = max(ladder, abs(totals[-1] - totals[-2]))
        estimate = ladder + model * abs(best)
        result = (log_scale, best, limit(hs, osmotics), limit(hs, firsts), estimate)
        # atol is absolute, the sums are scaled by exp(-log_scale).
        floor = atol * math.exp(min(700.0, -log_scale)) if atol else 0.0
        if estimate <= max(accuracy * abs(best), floor):
            return result
        if len(hs) >= NUMERICS.far_max_grids or plate.next_nodes > max_unknowns:
            warnings.warn(f"far_force: estimated relative error {estimate / abs(best):.2g} "
                          f"exceeds accuracy = {accuracy:g}; the next isolated-plate grid "
                          f"would need {plate.next_nodes:.3g} nodes (max_unknowns = "
                          f"{max_unknowns}, at most {NUMERICS.far_max_grids} grids)",
                          RuntimeWarning,
                          stacklevel=3)
            return result
        plate.refine()


def isolated_estimate(pair: PlatePair, surface, accuracy: float = 1e-3):
    """`pbgrid.budget.Estimate` of the finest of the isolated plate's first grids."""
    from .budget import BYTES_PER_NODE, Estimate, count_lines
    from .refine import default_start_spacing

    contour = contour_distance(surface, accuracy)
    iso = _isolation_pair(pair.length, pair.thickness, contour)
    h = default_start_spacing(iso) / 2 ** (NUMERICS.far_first_grids - 1)
    nx, ny = count_lines(iso, h, _margin(contour), neumann=True)
    return Estimate(nodes=nx * ny, bytes=nx * ny * BYTES_PER_NODE,
                    what=f"the isolated plate's first grids (down to spacing {h:g})")


def _check_budget(pair, surface, accuracy, max_unknowns):
    from .budget import BudgetError, refusal

    limit = NUMERICS.max_unknowns if max_unknowns is None else max_unknowns
    est = isolated_estimate(pair, surface, accuracy)
    if est.nodes > limit:
        raise BudgetError(refusal(
            lambda pair, surface, spacing: isolated_estimate(pair, surface, accuracy),
            {"pair": pair, "surface": surface, "spacing": None}, est, limit))


def _margin(contour: float) -> float:
    # The cubic interpolation onto C needs grid lines beyond it inside the box.
    return max(NUMERICS.margin, contour + 2.0)


def _isolation_pair(length: float, thickness: float, contour: float) -> PlatePair:
    """The pair solved to stand in for an isolated plate (see `isolated_plate`)."""
    return PlatePair(length, 2.0 * (contour + NUMERICS.far_isolation_clearance), 0.0,
                     thickness)


_CACHE: dict = {}


def far_force(pair: PlatePair, surface, accuracy: float = 1e-3, method: str = "fas",
              max_unknowns: int | None = None, atol: float = 0.0, cache: bool = True):
    """The force on plate 1 in the weak-overlap limit: the isolated plates' fields
    superposed on the mid-plane, extrapolated over a ladder of isolated-plate solves.

    Accurate from `switch_gap` on, where `pbgrid.compute_force` hands over to it. The
    ladder stops once the estimate is below max(accuracy * |total|, atol). The error
    estimate is the ladder's (as in `compute_force`: the change of the
    extrapolation, at least 2 % of the finest grid's distance to it, for constant charge
    at least the last change) plus the superposition's (`superposition_error`) and the
    contour's linearisation ((4/3) tanh^2(u/4) exp(-2 c)), each relative to the force.
    One isolated-plate ladder per (length, thickness, surface, accuracy) serves every gap
    and angle (`isolated_plate`); with ``cache`` it is kept in memory. A gap or angle that
    needs finer grids gets them on a copy, so a result never depends on what was
    computed before it. From `Numerics.zero_gap` on, and for an uncharged plate, the
    force is 0.

    Returns
    -------
    Force
        ``spacing`` and ``unknowns`` of the finest isolated-plate grid; ``x_center`` is
        finite even where the force underflows to 0 (the kernel sums are scaled).

    Examples
    --------
    >>> import pbgrid
    >>> from pbgrid.farfield import far_force
    >>> f = far_force(pbgrid.PlatePair(2.0, 1e6), pbgrid.ConstantPotential(4.0))
    >>> f.total, f.error_estimate
    (0.0, 0.0)
    """
    from .force import Force

    V.pair_and_surface(pair, surface)
    accuracy = V.real("accuracy", accuracy, positive=True, high=1.0)
    atol = V.real("atol", atol, nonnegative=True)
    start = time.perf_counter()
    if pair.gap >= NUMERICS.zero_gap or surface.value == 0.0:
        return Force(total=0.0, osmotic=0.0, maxwell=0.0, x_center=float("nan"), moment=0.0,
                     error_estimate=0.0, seconds=time.perf_counter() - start)
    contour = contour_distance(surface, accuracy)
    least = 2.0 * (contour + NUMERICS.far_contour_clearance)
    if pair.gap < least:
        raise ValueError(f"gap = {pair.gap:g} is too small for the far-field force at "
                         f"accuracy {accuracy:g}: it needs gap >= {least:g}")
    key = (pair.length, pair.thickness, surface, accuracy, method, max_unknowns)
    plate = _CACHE.get(key) if cache else None
    if plate is None:
        _check_budget(pair, surface, accuracy, max_unknowns)
        plate = isolated_plate(pair.length, pair.thickness, surface, accuracy, method=method,
                               max_unknowns=max_unknowns)
        if cache:
            _CACHE[key] = plate
    # A gap or angle that needs more grids than the plate's own ladder refines a copy,
    # so that the cached ladder (and every later result) does not depend on it.
    used = plate.copy()
    log_scale, best, osmotic, first, estimate = _converge(used, pair.gap, pair.angle,
                                                          accuracy, max_unknowns, atol)
    # exp underflows to 0 (not an error) once the force is below the smallest float.
    scale = math.exp(log_scale)
    x_center = first / best
    total = best * scale
    return Force(total=total, osmotic=osmotic * scale, maxwell=(best - osmotic) * scale,
                 x_center=float(x_center), moment=float((x_center - pair.centroid[0]) * total),
                 error_estimate=float(estimate * scale), spacing=used.samples[-1].spacing,
                 unknowns=used.samples[-1].unknowns, seconds=time.perf_counter() - start)

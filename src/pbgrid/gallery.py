"""Problems with known answers: exact 1D solutions of laplacian(u) = sinh(u), and a
manufactured 2D solution.

Everything is in the solver's dimensionless units (docs/physics.md): potentials in
kT/(z e), lengths in Debye lengths, pressures in n0 kT, surface charges as
s = z e sigma lambda_D / (eps kT).

Two infinite parallel plates with half gap d = D/2 and mid-plane potential u_m obey the
first integral (du/dy)^2 = 2 (cosh u - cosh u_m), so

    d = integral from u_m to u0 of du / sqrt(2 (cosh u - cosh u_m)).

The integral is evaluated without cancellation. The substitution
u = u_m + q^2 removes the inverse-square-root singularity at u_m; composing it with
q = sqrt(2 u_m) sinh(tau/2), i.e. u = u_m cosh(tau), also removes the logarithmic
stiffness that the q-integrand has at q ~ sqrt(u_m) when u_m is tiny (large gaps). With
x = (u - u_m)/2 = u_m sinh^2(tau/2), w = (u + u_m)/2 = u_m cosh^2(tau/2) and
cosh u - cosh u_m = 2 sinh(w) sinh(x) the integrand becomes

    du / sqrt(2 (cosh u - cosh u_m)) = g(x) g(w) dtau,    g(z) = sqrt(z / sinh z),

which is smooth, positive and at most 1 on [0, T], T = acosh(u0/u_m). It is integrated
by composite Gauss-Legendre quadrature on panels narrow enough to reach rounding error
(the nearest complex singularity of the integrand is ~2 pi / u0 away in tau).

The manufactured solution (`manufactured_potential`) is smooth and even in y, so the
mid-plane condition du/dy = 0 holds; with the source `manufactured_source` it solves
-laplacian(u) + sinh(u) = f exactly, with its own values on a Dirichlet plate and the box
edges, or its own charge `manufactured_charge` on each face of a Neumann plate.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from . import _validate as V

__all__ = [
    "gouy_chapman",
    "grahame_charge",
    "grahame_potential",
    "parallel_plates_potential",
    "parallel_plates_pressure",
    "parallel_plates_profile",
    "parallel_plates_charge",
    "parallel_plates_pressure_charge",
    "manufactured_potential",
    "manufactured_gradient",
    "manufactured_laplacian",
    "manufactured_source",
    "manufactured_charge",
]

# 16-point Gauss-Legendre on panels of width <= min(1, 4/u0): the integrand's nearest
# singularity (sinh x = 0 or sinh w = 0 off the real axis, |du| = 2 pi, and |du/dtau| <= u)
# is >= pi panel half-widths away: Bernstein ellipse rho ~ 6.4, panel error ~rho^-32 ~ 1e-26.
# (Tests still pass with panels 3x wider; the margin is deliberate.)
_XI, _WEIGHTS = np.polynomial.legendre.leggauss(16)
# Beyond D ~ 1000 the mid-plane potential (~exp(-D/2)) and the pressure underflow.
MAX_GAP = 1000.0
MAX_CHARGE = 1e6
_POTENTIAL_HINT = ("cosh(u0) overflows beyond ~710; potentials above a few tens of kT/e "
                   "are not physical")


# ------------------------------------------------------------------ input and quadrature
def _scalar_or_array(result: np.ndarray, *inputs) -> float | np.ndarray:
    """Return a float when every input was a scalar, else the array."""
    if all(np.ndim(a) == 0 for a in inputs):
        return float(result)
    return result


def _real_array(name: str, value, *, nonnegative: bool = False,
                bound: float | None = None, hint: str = "") -> np.ndarray:
    """Return ``value`` as a float array after checking finiteness and range."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be real numbers, got {value!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} = {value!r} contains non-finite values; give finite numbers")
    if nonnegative and np.any(a < 0):
        raise ValueError(f"{name} = {a[a < 0].flat[0]:g} must be >= 0")
    if bound is not None and np.any(np.abs(a) > bound):
        bad = a[np.abs(a) > bound].flat[0]
        extra = f"; {hint}" if hint else ""
        raise ValueError(f"{name} = {bad:g} is outside the valid range "
                         f"[{-bound:g}, {bound:g}]{extra}")
    return a


def _sqrt_z_over_sinh(z: np.ndarray) -> np.ndarray:
    """g(z) = sqrt(z / sinh z) for z >= 0, with g(0) = 1."""
    z = np.asarray(z, dtype=float)
    small = z < 1e-4
    zs = np.where(small, 1.0, z)  # keeps 0/0 out of the unused branch
    # Series: z / sinh z = 1 - z^2/6 + ..., so g = 1 - z^2/12 + O(z^4) (< 1e-17 here).
    return np.where(small, 1.0 - z * z / 12.0, np.sqrt(zs / np.sinh(zs)))


def _integrand(tau: np.ndarray, um: float) -> np.ndarray:
    """du / sqrt(2 (cosh u - cosh u_m)) per unit tau, with u = u_m cosh(tau)."""
    # (sqrt(um) sinh)^2 rather than um sinh^2: sinh^2 overflows at large gaps, where
    # um ~ exp(-T) keeps the product O(u0).
    x = (math.sqrt(um) * np.sinh(0.5 * tau)) ** 2
    return _sqrt_z_over_sinh(x) * _sqrt_z_over_sinh(um + x)


def _panel_edges(T: float, u_surface: float) -> np.ndarray:
    width = min(1.0, 4.0 / max(u_surface, 1e-300))
    return np.linspace(0.0, T, max(1, math.ceil(T / width)) + 1)


def _panel_integrals(a: np.ndarray, b: np.ndarray, um: float) -> np.ndarray:
    """Gauss-Legendre integrals of the integrand over [a_i, b_i], vectorised over i."""
    mid = 0.5 * (a + b)
    half = 0.5 * (b - a)
    tau = mid[..., None] + half[..., None] * _XI
    return half * (_integrand(tau, um) @ _WEIGHTS)


def _invert_distance(dist: np.ndarray, edges: np.ndarray, cum: np.ndarray, um: float,
                     sign: float) -> np.ndarray:
    """tau at which the distance from one end equals ``dist``, by Newton per panel.

    ``edges`` are panel edges in tau ordered away from that end and ``cum`` the distance
    at each edge (increasing from 0); ``sign`` is d(distance)/d(tau) / f: +1 measuring
    from the mid-plane (tau = 0), -1 from the wall (tau = T).
    """
    k = np.clip(np.searchsorted(cum, dist, side="right") - 1, 0, len(edges) - 2)
    start, end = edges[k], edges[k + 1]
    c0 = cum[k]
    lo, hi = np.minimum(start, end), np.maximum(start, end)
    tau = start + (end - start) * np.clip((dist - c0) / (cum[k + 1] - c0), 0.0, 1.0)
    for _ in range(30):
        # The distance is monotone in tau with slope +-f, f in (0, 1]; Newton converges
        # quadratically from the linear guess and is kept inside the panel.
        step = (c0 + sign * _panel_integrals(start, tau, um) - dist) / (sign * _integrand(tau, um))
        tau = np.clip(tau - step, lo, hi)
        if np.all(np.abs(step) <= 1e-15 * (1.0 + tau)):
            break
    return tau


def _half_gap(um: float, T: float, u_surface: float) -> float:
    """Distance from the mid-plane (potential um) to where u = um cosh(T)."""
    if T <= 0.0:
        return 0.0
    edges = _panel_edges(T, u_surface)
    return float(np.sum(_panel_integrals(edges[:-1], edges[1:], um)))


def _check_gap(gap) -> float:
    return V.real("gap", gap, positive=True, high=MAX_GAP,
                  hint="beyond ~1000 Debye lengths the interaction underflows to 0")


def _check_potential(u0) -> float:
    return V.real("u0", u0, low=-V.MAX_POTENTIAL, high=V.MAX_POTENTIAL, hint=_POTENTIAL_HINT)


def _mid_from_T(u0: float, T: float) -> float:
    # u0 / cosh(T) without overflowing cosh for large T.
    e = math.exp(-T)
    return 2.0 * u0 * e / (1.0 + e * e)


def _solve_potential(gap: float, u0: float) -> tuple[float, float]:
    """(u_m, T) for plates at potential u0 > 0; u0 = u_m cosh(T)."""
    d = 0.5 * gap

    def residual(T: float) -> float:
        return _half_gap(_mid_from_T(u0, T), T, u0) - d

    # The integrand is <= 1, so T >= d, and it is ~1 wherever u << 1, so T - d stays
    # O(log u0): step beyond d with growing strides until the root is bracketed.
    step, hi = 1.0, d + 1.0
    while residual(hi) < 0.0:
        hi += step
        step *= 2.0
    # xtol relative to d (<= T): T, hence u_m, to ~1e-15 relative.
    T = brentq(residual, 0.0, hi, xtol=1e-15 * d, rtol=8.9e-16, maxiter=400)
    return _mid_from_T(u0, T), T


def _surface_excess(um: float, s: float) -> float:
    """x = (u0 - u_m)/2 at the plate, from s^2 = 2 (cosh u0 - cosh u_m).

    With s^2/4 = sinh(x) sinh(u_m + x) and t = tanh(x), dividing by cosh(u_m) cosh^2(x)
    gives (2 + r) t^2 + 2 tanh(u_m) t - r = 0 with r = s^2 / (2 cosh u_m). Its positive
    root and 1 - t are both formed from sums of positive terms, so x = atanh(t) has no
    cancellation (and no overflow while cosh(u_m) is finite).
    """
    r = s * s / (2.0 * math.cosh(um))
    th = math.tanh(um)
    root = math.sqrt(th * th + 2.0 * r + r * r)
    t = r / (th + root)
    one_minus_t = (th + (th * th + 2.0 * r) / (root + r)) / (th + root)
    return 0.5 * math.log1p(2.0 * t / one_minus_t)


def _solve_charge(gap: float, s: float) -> tuple[float, float]:
    """(u_m, u_surface) for plates with charge s > 0."""
    d = 0.5 * gap

    def residual(log_um: float) -> float:
        um = math.exp(log_um)
        x = _surface_excess(um, s)
        T = 2.0 * math.asinh(math.sqrt(x / um))
        return _half_gap(um, T, um + 2.0 * x) - d

    # Gauss: the half gap holds charge s = integral of sinh(u) dy >= d sinh(u_m), so
    # u_m <= asinh(s/d), where the half gap is too short; step down until it is too long.
    hi = math.log(math.asinh(s / d))
    step, lo = 1.0, hi - 1.0
    while residual(lo) < 0.0:
        step *= 2.0
        lo = hi - step
    log_um = brentq(residual, lo, hi, xtol=1e-15, rtol=8.9e-16, maxiter=400)
    um = math.exp(log_um)
    return um, um + 2.0 * _surface_excess(um, s)


# --------------------------------------------------------------------- single plate
def gouy_chapman(X: ArrayLike, u0: ArrayLike) -> float | np.ndarray:
    """Potential at distance X from a flat plate held at potential u0 (Gouy-Chapman).

    Solves tanh(u/4) = tanh(u0/4) exp(-X), the exact solution of u'' = sinh(u) on
    X >= 0 with u(0) = u0 and u -> 0 far away.

    Parameters
    ----------
    X : float or array_like
        Distance from the plate in Debye lengths, >= 0.
    u0 : float or array_like
        Surface potential in kT/(z e), |u0| <= 700; may be negative. Broadcast with X.

    Returns
    -------
    float or ndarray
        The potential u(X); a float when both inputs are scalars.

    Examples
    --------
    >>> round(gouy_chapman(0.0, 4.0), 12)
    4.0
    >>> round(gouy_chapman(1.0, -4.0), 6)
    -1.151487
    """
    x = _real_array("X", X, nonnegative=True)
    u = _real_array("u0", u0, bound=V.MAX_POTENTIAL, hint=_POTENTIAL_HINT)
    x, u = np.broadcast_arrays(x, u)
    a = np.abs(u)
    # z = tanh(|u0|/4) e^-X and 1 - z = (1 - e^-X) + e^-X (1 - tanh(|u0|/4)); both
    # terms are >= 0, so 1 - z keeps full precision even when z -> 1 (near a high-
    # potential plate), where 4 atanh(z) would lose it.
    e = np.exp(-x)
    q = np.exp(-0.5 * a)
    z = np.tanh(0.25 * a) * e
    one_minus_z = -np.expm1(-x) + e * (2.0 * q / (1.0 + q))
    near = z > 0.5
    safe = np.where(near, one_minus_z, 1.0)
    out = np.where(near, 2.0 * (np.log1p(z) - np.log(safe)), 4.0 * np.arctanh(np.minimum(z, 0.5)))
    return _scalar_or_array(np.copysign(out, u), X, u0)


def grahame_charge(u0: ArrayLike) -> float | np.ndarray:
    """Surface charge of an isolated plate at potential u0 (Grahame): s = 2 sinh(u0/2).

    Parameters
    ----------
    u0 : float or array_like
        Surface potential in kT/(z e), |u0| <= 700.

    Returns
    -------
    float or ndarray
        Dimensionless surface charge s = z e sigma lambda_D / (eps kT).

    Examples
    --------
    >>> round(grahame_charge(2.0), 12)
    2.350402387288
    """
    u = _real_array("u0", u0, bound=V.MAX_POTENTIAL, hint=_POTENTIAL_HINT)
    return _scalar_or_array(2.0 * np.sinh(0.5 * u), u0)


def grahame_potential(s: ArrayLike) -> float | np.ndarray:
    """Surface potential of an isolated plate with charge s: u0 = 2 asinh(s/2).

    Inverse of :func:`grahame_charge`.

    Parameters
    ----------
    s : float or array_like
        Dimensionless surface charge, finite.

    Returns
    -------
    float or ndarray
        Surface potential in kT/(z e).

    Examples
    --------
    >>> round(grahame_potential(grahame_charge(3.0)), 12)
    3.0
    """
    q = _real_array("s", s)
    return _scalar_or_array(2.0 * np.arcsinh(0.5 * q), s)


# ------------------------------------------------------------ parallel plates, potential
def _elementwise(func, a, b) -> float | np.ndarray:
    a_arr, b_arr = np.broadcast_arrays(np.asarray(a, dtype=object), np.asarray(b, dtype=object))
    out = np.array([func(p, q) for p, q in zip(a_arr.flat, b_arr.flat)], dtype=float)
    return _scalar_or_array(out.reshape(a_arr.shape), a, b)


def _potential_scalar(gap, u0) -> float:
    D = _check_gap(gap)
    u = _check_potential(u0)
    if u == 0.0:
        return 0.0
    um, _ = _solve_potential(D, abs(u))
    return math.copysign(um, u)


def parallel_plates_potential(gap: ArrayLike, u0: ArrayLike) -> float | np.ndarray:
    """Mid-plane potential between two infinite plates held at potential u0.

    Solves D/2 = integral from u_m to u0 of du / sqrt(2 (cosh u - cosh u_m)) for u_m,
    to ~1e-13 relative accuracy.

    Parameters
    ----------
    gap : float or array_like
        Surface-to-surface distance D in Debye lengths, 0 < D <= 1000.
    u0 : float or array_like
        Plate potential in kT/(z e), |u0| <= 700; the result has its sign.
        Broadcast with ``gap``.

    Returns
    -------
    float or ndarray
        Mid-plane potential u_m, with 0 < u_m / u0 < 1.

    Examples
    --------
    >>> [round(parallel_plates_potential(1.0, u0), 6) for u0 in (4.0, -2.0)]
    [2.772817, -1.662575]
    """
    return _elementwise(_potential_scalar, gap, u0)


def parallel_plates_pressure(gap: ArrayLike, u0: ArrayLike) -> float | np.ndarray:
    """Disjoining pressure between two plates at potential u0 (Langmuir).

    P = 2 (cosh u_m - 1) in units of n0 kT, repulsive; the same for u0 and -u0.

    Parameters
    ----------
    gap : float or array_like
        Surface-to-surface distance D in Debye lengths, 0 < D <= 1000.
    u0 : float or array_like
        Plate potential in kT/(z e), |u0| <= 700.

    Returns
    -------
    float or ndarray
        Pressure P >= 0.

    Examples
    --------
    >>> round(parallel_plates_pressure(1.0, 4.0), 5)
    14.06613
    >>> round(parallel_plates_pressure(2.0, 4.0), 6)
    4.304859
    """
    um = parallel_plates_potential(gap, u0)
    # 4 sinh^2(u/2) is 2 (cosh u - 1) without cancellation at small u_m.
    return _scalar_or_array(4.0 * np.sinh(0.5 * np.asarray(um)) ** 2, gap, u0)


def parallel_plates_profile(y: ArrayLike, gap: float, u0: float) -> float | np.ndarray:
    """Potential across the gap between two plates held at potential u0.

    Inverts y(u) = integral from u_m to u of du' / sqrt(2 (cosh u' - cosh u_m)) by
    Newton's method on the Gauss-Legendre panels; accurate to ~1e-13.

    Parameters
    ----------
    y : float or array_like
        Heights above the mid-plane in Debye lengths, |y| <= gap/2 (the profile is even).
    gap : float
        Surface-to-surface distance D in Debye lengths, 0 < D <= 1000.
    u0 : float
        Plate potential in kT/(z e), |u0| <= 700.

    Returns
    -------
    float or ndarray
        u(y), equal to u_m at y = 0 and u0 at y = +-gap/2.

    Examples
    --------
    >>> u = parallel_plates_profile([0.0, 0.25, 0.5], 1.0, 4.0)
    >>> [round(float(v), 6) for v in u]
    [2.772817, 3.033065, 4.0]
    """
    D = _check_gap(gap)
    u = _check_potential(u0)
    yy = _real_array("y", y)
    d = 0.5 * D
    # Allow rounding when callers build the heights as e.g. linspace(-D/2, D/2).
    if np.any(np.abs(yy) > d * (1.0 + 1e-12)):
        bad = yy[np.abs(yy) > d * (1.0 + 1e-12)].flat[0]
        raise ValueError(f"y = {bad:g} is outside the gap; give |y| <= gap/2 = {d:g}")
    if u == 0.0:
        return _scalar_or_array(np.zeros_like(yy), y)
    a0 = abs(u)
    um, T = _solve_potential(D, a0)
    edges = _panel_edges(T, a0)
    parts = _panel_integrals(edges[:-1], edges[1:], um)
    h = np.abs(yy)
    # Near a wall, where u changes fastest, measure from the wall: d - |y| is exact there
    # (Sterbenz), so u -> u0 at y = +-d instead of inheriting the rounding of d.
    near_wall = h > 0.5 * d
    tau = np.empty_like(h)
    tau[~near_wall] = _invert_distance(h[~near_wall], edges,
                                       np.concatenate(([0.0], np.cumsum(parts))), um, 1.0)
    tau[near_wall] = _invert_distance(np.maximum(d - h[near_wall], 0.0), edges[::-1],
                                      np.concatenate(([0.0], np.cumsum(parts[::-1]))), um, -1.0)
    out = np.copysign(um * np.cosh(tau), u)
    return _scalar_or_array(out, y)


# -------------------------------------------------------------- parallel plates, charge
def _charge_scalar(gap, s) -> tuple[float, float]:
    D = _check_gap(gap)
    q = V.real("s", s, low=-MAX_CHARGE, high=MAX_CHARGE,
               hint="a clay face has |s| of at most a few hundred")
    if q == 0.0:
        return 0.0, 0.0
    um, us = _solve_charge(D, abs(q))
    return math.copysign(um, q), math.copysign(us, q)


def parallel_plates_charge(
    gap: ArrayLike, s: ArrayLike
) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
    """Mid-plane and surface potentials between two plates with charge s per face.

    The surface potential u0 follows from s^2 = 2 (cosh u0 - cosh u_m) (the first
    integral at the wall, -du/dn = s) and the gap from
    D/2 = integral from u_m to u0 of du / sqrt(2 (cosh u - cosh u_m)).

    Parameters
    ----------
    gap : float or array_like
        Surface-to-surface distance D in Debye lengths, 0 < D <= 1000.
    s : float or array_like
        Dimensionless surface charge z e sigma lambda_D / (eps kT), |s| <= 1e6; the
        potentials have its sign. Broadcast with ``gap``.

    Returns
    -------
    u_m, u_surface : float or ndarray
        Mid-plane and surface potentials in kT/(z e).

    Examples
    --------
    >>> um, us = parallel_plates_charge(1.0, 10.0)
    >>> round(us, 6) > round(grahame_potential(10.0), 6)
    True
    >>> abs(parallel_plates_potential(1.0, us) - um) < 1e-12
    True
    """
    a_arr, b_arr = np.broadcast_arrays(np.asarray(gap, dtype=object), np.asarray(s, dtype=object))
    pairs = [_charge_scalar(p, q) for p, q in zip(a_arr.flat, b_arr.flat)]
    um = np.array([p[0] for p in pairs], dtype=float).reshape(a_arr.shape)
    us = np.array([p[1] for p in pairs], dtype=float).reshape(a_arr.shape)
    return _scalar_or_array(um, gap, s), _scalar_or_array(us, gap, s)


def parallel_plates_pressure_charge(gap: ArrayLike, s: ArrayLike) -> float | np.ndarray:
    """Disjoining pressure P = 2 (cosh u_m - 1) between two plates with charge s.

    Parameters
    ----------
    gap : float or array_like
        Surface-to-surface distance D in Debye lengths, 0 < D <= 1000.
    s : float or array_like
        Dimensionless surface charge, |s| <= 1e6.

    Returns
    -------
    float or ndarray
        Pressure in units of n0 kT, >= 0.

    Examples
    --------
    >>> P = parallel_plates_pressure_charge(1.0, 10.0)
    >>> P > parallel_plates_pressure(1.0, grahame_potential(10.0))
    True
    """
    um, _ = parallel_plates_charge(gap, s)
    return _scalar_or_array(4.0 * np.sinh(0.5 * np.asarray(um)) ** 2, gap, s)


# ------------------------------------------------------------------ manufactured solution
def _envelope(x, y):
    return np.exp(-0.1 * ((x - 1) ** 2 + y ** 2))


def manufactured_potential(x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """u = 1 + exp(-0.1 ((x - 1)^2 + y^2)) cos(0.7 x): smooth, even in y.

    Examples
    --------
    >>> round(float(manufactured_potential(1.0, 0.0)), 6)     # 1 + cos(0.7)
    1.764842
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return 1.0 + _envelope(x, y) * np.cos(0.7 * x)


def manufactured_gradient(x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(du/dx, du/dy) of `manufactured_potential`."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    E = _envelope(x, y)
    c, s = np.cos(0.7 * x), np.sin(0.7 * x)
    return -0.2 * (x - 1) * E * c - 0.7 * E * s, -0.2 * y * E * c


def manufactured_laplacian(x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """laplacian(u) of `manufactured_potential`.

    Examples
    --------
    >>> h, x, y = 1e-3, 0.3, 0.4
    >>> fd = (manufactured_potential(x + h, y) + manufactured_potential(x - h, y)
    ...       + manufactured_potential(x, y + h) + manufactured_potential(x, y - h)
    ...       - 4 * manufactured_potential(x, y)) / h**2
    >>> bool(abs(fd - manufactured_laplacian(x, y)) < 1e-6)
    True
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    E = _envelope(x, y)
    c, s = np.cos(0.7 * x), np.sin(0.7 * x)
    Ex, Exx, Eyy = -0.2 * (x - 1) * E, (-0.2 + 0.04 * (x - 1) ** 2) * E, (-0.2 + 0.04 * y**2) * E
    return Exx * c - 1.4 * Ex * s - 0.49 * E * c + Eyy * c


def manufactured_source(x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """f = -laplacian(u) + sinh(u) for u = `manufactured_potential`."""
    return -manufactured_laplacian(x, y) + np.sinh(manufactured_potential(x, y))


def manufactured_charge(x: ArrayLike, y: ArrayLike, nx: ArrayLike, ny: ArrayLike) -> np.ndarray:
    """The charge s = -grad(u) . n of `manufactured_potential` on a face with unit
    normal (nx, ny) into the fluid."""
    gx, gy = manufactured_gradient(x, y)
    return -(gx * np.asarray(nx, dtype=float) + gy * np.asarray(ny, dtype=float))

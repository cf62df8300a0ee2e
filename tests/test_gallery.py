"""The exact 1D oracles, checked against independently derived values.

Independent checks used here: the sample values in docs/physics.md; the half-gap integral in
the form of docs/physics.md (u = u_m + q^2, by adaptive quadrature); finite differences of the
profiles against u'' = sinh u and the first integrals; shooting u'' = sinh u from the
mid-plane; Gauss's law for the constant-charge solution; the Debye-Hueckel and
superposition limits.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from pbgrid import gallery as G


def half_gap_quad(um: float, u: float) -> float:
    """Distance from the mid-plane (potential um) to potential u, as docs/physics.md writes it.

    u = um + q^2 and cosh a - cosh b = 2 sinh((a+b)/2) sinh((a-b)/2) give the regular
    integrand q / sqrt(sinh(um + q^2/2) sinh(q^2/2)), integrated adaptively; the
    breakpoints resolve the knee at q ~ sqrt(um) when um is tiny.
    """
    um, u = abs(um), abs(u)
    if u <= um:
        return 0.0

    def f(q):
        if q == 0.0:
            return math.sqrt(2.0 / math.sinh(um))
        return q / math.sqrt(math.sinh(um + 0.5 * q * q) * math.sinh(0.5 * q * q))

    Q = math.sqrt(u - um)
    pts = [p for p in math.sqrt(um) * np.logspace(-1, 3, 9) if p < Q]
    return quad(f, 0.0, Q, points=pts or None, epsabs=0.0, epsrel=1e-13, limit=500)[0]


def d2(f, x, h):
    """Fourth-order central second derivative."""
    return (-f(x + 2 * h) + 16 * f(x + h) - 30 * f(x) + 16 * f(x - h) - f(x - 2 * h)) / (12 * h * h)


def d1(f, x, h):
    """Fourth-order central first derivative."""
    return (f(x - 2 * h) - 8 * f(x - h) + 8 * f(x + h) - f(x + 2 * h)) / (12 * h)


# ----------------------------------------------------------------- Gouy-Chapman, Grahame
@pytest.mark.parametrize("u0", [0.01, 1.0, 4.0, -4.0, 8.0])
def test_gouy_chapman_solves_pb_and_first_integral(u0):
    X = np.linspace(0.2, 6.0, 30)
    u = lambda x: G.gouy_chapman(x, u0)  # noqa: E731
    h = 2e-3
    scale = np.cosh(u(X))  # sinh u and its FD error both scale like this
    np.testing.assert_allclose(d2(u, X, h), np.sinh(u(X)), atol=1e-8 * scale.max())
    du = d1(u, X, h)
    # 2 (cosh u - 1) written as 4 sinh^2(u/2), exact also where u is tiny.
    np.testing.assert_allclose(du ** 2, 4.0 * np.sinh(u(X) / 2.0) ** 2, rtol=1e-8)
    assert np.all(np.sign(du) == -np.sign(u0))  # decays towards the bulk


@pytest.mark.parametrize("u0", [-30.0, -2.0, 0.5, 3.0, 50.0, 700.0])
def test_gouy_chapman_boundary_values_and_symmetry(u0):
    assert G.gouy_chapman(0.0, u0) == pytest.approx(u0, rel=1e-14)
    assert G.gouy_chapman(1e-300, u0) == pytest.approx(u0, rel=1e-14)
    X = np.array([0.0, 0.1, 1.0, 10.0, 40.0])
    np.testing.assert_allclose(G.gouy_chapman(X, -u0), -G.gouy_chapman(X, u0), rtol=0)
    far = G.gouy_chapman(40.0, u0)
    assert far == pytest.approx(4.0 * math.tanh(u0 / 4.0) * math.exp(-40.0), rel=1e-12)


def test_gouy_chapman_high_potential_keeps_precision_near_the_wall():
    # For u0 >> 1, tanh(u0/4) = 1 in double precision and u = 2 ln coth(X/2): the
    # potential a few Debye lengths from any very highly charged plate.
    X = np.array([1e-30, 1e-12, 1e-5, 0.1, 1.0, 5.0])
    np.testing.assert_allclose(G.gouy_chapman(X, 700.0), 2.0 * np.log(1.0 / np.tanh(X / 2.0)),
                               rtol=1e-14)
    # For finite u0, 1 - tanh(u/4) = 2/(e^(u/2) + 1) must equal 1 - tanh(u0/4) e^-X.
    u0, X = 50.0, np.array([1e-14, 1e-11, 1e-9])
    u = G.gouy_chapman(X, u0)
    np.testing.assert_allclose(2.0 / (np.exp(u / 2) + 1.0),
                               -np.expm1(-X) + np.exp(-X) * 2.0 / (np.exp(u0 / 2) + 1.0),
                               rtol=1e-13)
    assert np.all(np.diff(u) < 0) and u[0] < u0


def test_gouy_chapman_matches_closed_form_and_broadcasts():
    X = np.linspace(0.0, 5.0, 11)[:, None]
    u0 = np.array([-3.0, 0.3, 2.0, 6.0])
    expected = 4.0 * np.arctanh(np.tanh(u0 / 4.0) * np.exp(-X))
    got = G.gouy_chapman(X, u0)
    assert got.shape == (11, 4)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-15)
    assert isinstance(G.gouy_chapman(1.0, 2.0), float)


@pytest.mark.parametrize("u0", [0.2, 2.0, 6.0])
def test_grahame_is_the_wall_slope_of_gouy_chapman(u0):
    # Fourth-order one-sided derivative at the wall: -du/dX(0) = s.
    h = 2e-4
    x = h * np.arange(5)
    c = np.array([-25.0, 48.0, -36.0, 16.0, -3.0]) / (12.0 * h)
    slope = c @ G.gouy_chapman(x, u0)
    assert -slope == pytest.approx(G.grahame_charge(u0), rel=1e-8)


@pytest.mark.parametrize("u0", [-20.0, -1.0, 0.0, 1e-8, 2.0, 11.0, 300.0])
def test_grahame_round_trip(u0):
    s = G.grahame_charge(u0)
    assert s == pytest.approx(2.0 * math.sinh(u0 / 2.0), rel=1e-15)
    assert G.grahame_potential(s) == pytest.approx(u0, rel=1e-14, abs=1e-300)


def test_grahame_values():
    assert G.grahame_charge(2.0) == pytest.approx(2.0 * math.sinh(1.0))
    # Montmorillonite-like s ~ 60 gives an isolated-plate potential of ~8.2.
    assert G.grahame_potential(60.0) == pytest.approx(2.0 * math.log(30.0 + math.sqrt(901.0)))
    np.testing.assert_allclose(G.grahame_potential(np.array([-60.0, 60.0])),
                               [-8.189244, 8.189244], rtol=1e-6)


# -------------------------------------------------------- parallel plates, constant potential
@pytest.mark.parametrize("u0, gap, um, P", [
    (4.0, 1.0, 2.772817, 14.06613),
    (2.0, 1.0, 1.662575, 3.462521),
    (4.0, 2.0, None, 4.304859),
])
def test_physics_md_sample_values(u0, gap, um, P):
    if um is not None:
        assert G.parallel_plates_potential(gap, u0) == pytest.approx(um, abs=5e-7)
        assert G.parallel_plates_potential(gap, -u0) == pytest.approx(-um, abs=5e-7)
    assert G.parallel_plates_pressure(gap, u0) == pytest.approx(P, rel=5e-7)
    assert G.parallel_plates_pressure(gap, -u0) == G.parallel_plates_pressure(gap, u0)


def test_physics_md_charge_sample_values():
    # docs/physics.md: s = 2, D = 1 gives u_m = 1.937155, u0 = 2.397178 and P = 5.083092.
    um, u0 = G.parallel_plates_charge(1.0, 2.0)
    assert um == pytest.approx(1.937155, abs=5e-7) and u0 == pytest.approx(2.397178, abs=5e-7)
    assert G.parallel_plates_pressure_charge(1.0, 2.0) == pytest.approx(5.083092, rel=5e-7)


@pytest.mark.parametrize("gap", [0.01, 0.3, 3.0, 20.0, 50.0])
@pytest.mark.parametrize("u0", [0.01, 1.0, 4.0, 20.0])
def test_midplane_potential_against_quadrature(gap, u0):
    um = G.parallel_plates_potential(gap, u0)
    assert 0.0 < um < u0
    # The half gap decreases with u_m: a 1e-11 relative nudge either way must bracket D/2.
    assert half_gap_quad(um * (1 - 1e-11), u0) > gap / 2 > half_gap_quad(um * (1 + 1e-11), u0)


@pytest.mark.parametrize("u0", [0.01, 1.0, 4.0, 20.0])
def test_superposition_limit_is_approached(u0):
    gaps = np.array([10.0, 20.0, 30.0, 40.0])
    approx = 8.0 * math.tanh(u0 / 4.0) * np.exp(-gaps / 2.0)
    err = np.abs(G.parallel_plates_potential(gaps, u0) / approx - 1.0)
    # The correction is O(D exp(-D)).
    assert np.all(err <= 3.0 * (1.0 + gaps) * np.exp(-gaps) + 1e-13)
    assert np.all(np.diff(err) < 0) or err.max() < 1e-14
    P = G.parallel_plates_pressure(gaps, u0)
    np.testing.assert_allclose(P, approx ** 2, rtol=2e-3)


@pytest.mark.parametrize("gap", [0.01, 1.0, 10.0])
def test_debye_hueckel_limit(gap):
    u0 = 1e-6  # nonlinear corrections ~u0^2
    assert G.parallel_plates_potential(gap, u0) == pytest.approx(u0 / math.cosh(gap / 2), rel=1e-10)


def test_pressure_decreases_with_gap_and_grows_with_potential():
    gaps = np.geomspace(0.01, 50.0, 15)
    P = G.parallel_plates_pressure(gaps, 4.0)
    assert np.all(np.diff(P) < 0)
    Pu = G.parallel_plates_pressure(1.0, np.array([0.5, 1.0, 2.0, 4.0, 8.0]))
    assert np.all(np.diff(Pu) > 0)
    # Small gaps: u_m -> u0 and P -> 2 (cosh u0 - 1).
    P0 = 2 * (math.cosh(4.0) - 1)
    assert G.parallel_plates_pressure(1e-4, 4.0) == pytest.approx(P0, rel=1e-6)


def test_zero_potential_and_broadcasting():
    assert G.parallel_plates_potential(1.0, 0.0) == 0.0
    assert G.parallel_plates_pressure(1.0, 0.0) == 0.0
    out = G.parallel_plates_pressure(np.array([[1.0], [2.0]]), np.array([2.0, 4.0]))
    assert out.shape == (2, 2)
    assert out[0, 1] == G.parallel_plates_pressure(1.0, 4.0)
    assert isinstance(G.parallel_plates_pressure(1.0, 4.0), float)


# ------------------------------------------------------------------------ profile
PROFILE_CASES = [(1.0, 4.0), (2.0, -4.0), (0.05, 2.0), (4.0, 10.0), (20.0, 1.0)]


@pytest.mark.parametrize("gap, u0", PROFILE_CASES)
def test_profile_ends_symmetry_and_first_integral(gap, u0):
    d = gap / 2
    y = np.linspace(-d, d, 41)
    u = G.parallel_plates_profile(y, gap, u0)
    assert u[20] == pytest.approx(G.parallel_plates_potential(gap, u0), rel=1e-15)
    assert u[0] == pytest.approx(u0, rel=1e-14) and u[-1] == pytest.approx(u0, rel=1e-14)
    np.testing.assert_allclose(u, u[::-1], rtol=1e-14)
    assert np.all(np.diff(np.abs(u[20:])) > 0)
    # Independent: y(u) by quadrature of the first integral.
    um = u[20]
    for yi, ui in zip(y[21::4], u[21::4]):
        assert half_gap_quad(um, ui) == pytest.approx(yi, rel=1e-11, abs=1e-13)


@pytest.mark.parametrize("gap, u0", [(1.0, 4.0), (2.0, -4.0), (4.0, 6.0), (20.0, 1.0)])
def test_profile_solves_pb_and_conserves_pressure(gap, u0):
    d = gap / 2
    h = 2e-4
    y = np.linspace(-d + 2 * h, d - 2 * h, 25)
    u = lambda t: G.parallel_plates_profile(t, gap, u0)  # noqa: E731
    uy = u(y)
    scale = np.cosh(uy).max()
    np.testing.assert_allclose(d2(u, y, h), np.sinh(uy), atol=1e-6 * scale)
    P = G.parallel_plates_pressure(gap, u0)
    invariant = 2.0 * (np.cosh(uy) - 1.0) - d1(u, y, h) ** 2
    np.testing.assert_allclose(invariant, P, atol=1e-7 * scale)


@pytest.mark.parametrize("gap, u0", [(1.0, 4.0), (3.0, 2.0), (0.2, 8.0)])
def test_profile_matches_shooting_from_midplane(gap, u0):
    # Integrating u'' = sinh u outward from (u_m, 0) must land on u0 at the wall.
    um = G.parallel_plates_potential(gap, u0)
    y = np.linspace(0.0, gap / 2, 11)
    sol = solve_ivp(lambda t, v: [v[1], math.sinh(v[0])], (0.0, gap / 2), [um, 0.0],
                    method="DOP853", t_eval=y, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(sol.y[0], G.parallel_plates_profile(y, gap, u0), rtol=1e-9)
    assert sol.y[0][-1] == pytest.approx(u0, rel=1e-9)


def test_profile_scalar_zero_and_errors():
    assert isinstance(G.parallel_plates_profile(0.1, 1.0, 4.0), float)
    np.testing.assert_array_equal(G.parallel_plates_profile([0.0, 0.5], 1.0, 0.0), [0.0, 0.0])
    with pytest.raises(ValueError, match="outside the gap"):
        G.parallel_plates_profile([0.0, 0.6], 1.0, 4.0)


# ------------------------------------------------------------ parallel plates, constant charge
@pytest.mark.parametrize("gap", [0.01, 0.1, 1.0, 10.0, 50.0])
@pytest.mark.parametrize("s", [0.01, 1.0, 10.0, 60.0, 200.0])
def test_constant_charge_consistent_with_constant_potential(gap, s):
    um, us = G.parallel_plates_charge(gap, s)
    assert 0.0 < um < us
    # Fed its own surface potential, the constant-potential oracle gives the same u_m.
    assert G.parallel_plates_potential(gap, us) == pytest.approx(um, rel=1e-11)
    # The wall field: s^2 = 2 (cosh us - cosh um), cancellation-free form.
    s2 = 4.0 * math.sinh(0.5 * (us + um)) * math.sinh(0.5 * (us - um))
    assert math.sqrt(s2) == pytest.approx(s, rel=1e-9)
    assert G.parallel_plates_pressure_charge(gap, s) == pytest.approx(
        G.parallel_plates_pressure(gap, us), rel=1e-10)


@pytest.mark.parametrize("gap", [0.2, 1.0, 4.0])
@pytest.mark.parametrize("s", [0.5, 5.0, 30.0])
def test_constant_charge_obeys_gauss_law(gap, s):
    # The half gap holds the face's charge: integral_0^{D/2} sinh(u) dy = s.
    um, us = G.parallel_plates_charge(gap, s)
    xi, w = np.polynomial.legendre.leggauss(64)
    d = gap / 2
    u = G.parallel_plates_profile(0.5 * d * (xi + 1.0), gap, us)
    assert 0.5 * d * (w @ np.sinh(u)) == pytest.approx(s, rel=1e-12)


@pytest.mark.parametrize("s", [0.01, 1.0, 60.0, 200.0])
def test_constant_charge_limits(s):
    # Far apart, each plate is an isolated Grahame plate.
    um, us = G.parallel_plates_charge(50.0, s)
    assert us == pytest.approx(G.grahame_potential(s), rel=1e-9)
    # Close together, the charge sits in the gap at nearly uniform potential: D sinh(u_m) ~ 2 s.
    um, us = G.parallel_plates_charge(1e-6, s)
    assert 1e-6 * math.sinh(um) == pytest.approx(2.0 * s, rel=1e-3)


def test_constant_charge_is_stiffer_than_constant_potential():
    s = 5.0
    gaps = np.geomspace(0.05, 20.0, 10)
    Pq = G.parallel_plates_pressure_charge(gaps, s)
    Pu = G.parallel_plates_pressure(gaps, G.grahame_potential(s))
    assert np.all(np.diff(Pq) < 0)
    assert np.all(Pq > Pu)


def test_constant_charge_sign_zero_and_shapes():
    um, us = G.parallel_plates_charge(1.0, -3.0)
    um2, us2 = G.parallel_plates_charge(1.0, 3.0)
    assert (um, us) == (-um2, -us2)
    P = G.parallel_plates_pressure_charge
    assert P(1.0, -3.0) == P(1.0, 3.0)
    assert G.parallel_plates_charge(2.0, 0.0) == (0.0, 0.0)
    um, us = G.parallel_plates_charge(np.array([1.0, 2.0]), 3.0)
    assert um.shape == us.shape == (2,)
    assert um[0] == um2


# ------------------------------------------------------------------------ errors
@pytest.mark.parametrize("call, match", [
    (lambda: G.parallel_plates_potential(0.0, 4.0), "gap = 0 must be > 0"),
    (lambda: G.parallel_plates_potential(-1.0, 4.0), "gap"),
    (lambda: G.parallel_plates_potential(2000.0, 4.0), "gap = 2000 is outside"),
    (lambda: G.parallel_plates_potential(1.0, float("nan")), "u0 = nan is not finite"),
    (lambda: G.parallel_plates_pressure(1.0, 900.0), "overflows"),
    (lambda: G.parallel_plates_charge(1.0, float("inf")), "s = inf is not finite"),
    (lambda: G.gouy_chapman(-0.5, 1.0), "X = -0.5 must be >= 0"),
    (lambda: G.gouy_chapman(1.0, 800.0), "u0 = 800 is outside"),
    (lambda: G.grahame_potential(float("nan")), "s = nan contains non-finite"),
])
def test_invalid_inputs_raise_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_non_numeric_input_raises_type_error():
    with pytest.raises(TypeError, match="gap must be a real number"):
        G.parallel_plates_potential("wide", 4.0)

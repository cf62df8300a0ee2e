"""Honest ranges and the checks that keep an unresolved solve from returning a number."""

import math
import re
import warnings

import numpy as np
import pytest

import pbgrid
from pbgrid import ranges
from pbgrid.cli import main


@pytest.mark.parametrize("u", [0.0, 0.5, 4.0, 10.0, 100.0, 700.0])
def test_screening_length_is_one_over_cosh(u):
    expected = 1.0 / math.cosh(u / 2) if u < 700 else 2 * math.exp(-u / 2)
    assert ranges.screening_length(u) == pytest.approx(expected, rel=1e-12)
    assert ranges.screening_length(-u) == ranges.screening_length(u)


def test_gouy_chapman_decays_on_the_screening_length():
    """At the wall the Gouy-Chapman profile has u'' / |u'| = cosh(u0/2): the length the
    resolution check compares the cells with."""
    from pbgrid.gallery import gouy_chapman
    for u0 in (2.0, 8.0, 15.0):
        d = 1e-3 * ranges.screening_length(u0)
        u = [gouy_chapman(k * d, u0) for k in range(3)]
        slope = (u[0] - u[1]) / d
        curvature = (u[0] - 2 * u[1] + u[2]) / d**2
        assert slope / curvature == pytest.approx(ranges.screening_length(u0), rel=1e-2)


def test_an_unresolved_layer_is_a_convergence_error_not_a_number():
    """u0 = 100 on cells of 1/8 used to stop at a mid-plane potential of -48 and F_total
    4.4e20; the maximum principle (0 <= u <= u0) catches it."""
    pair = pbgrid.PlatePair(10.0, 1.0)
    with pytest.raises(pbgrid.ConvergenceError, match="outside the bounds"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            pbgrid.solve(pair, pbgrid.ConstantPotential(100.0), spacing=0.125)


def test_solve_says_when_its_cells_do_not_resolve_the_layer():
    pair = pbgrid.PlatePair(10.0, 1.0)
    with pytest.warns(RuntimeWarning, match=r"9.28 screening lengths"):
        sol = pbgrid.solve(pair, pbgrid.ConstantPotential(10.0), spacing=0.125)
    assert ranges.resolution(sol) == pytest.approx(0.125 / ranges.screening_length(10.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        pbgrid.solve(pair, pbgrid.ConstantPotential(4.0), spacing=0.125)


def test_bounds_hold_for_ordinary_solves():
    """The bounds are those of the exact solution: ordinary solves pass them (the check
    runs inside every solve), and the potential indeed stays within them."""
    for surface in (pbgrid.ConstantPotential(-3.0), pbgrid.ConstantCharge(4.0)):
        sol = pbgrid.solve(pbgrid.PlatePair(3.0, 0.5, 45.0), surface, spacing=1 / 8)
        u = sol.u * np.sign(surface.value)
        assert u.min() >= 0.0
        if surface.kind == "constant_potential":
            assert u.max() <= abs(surface.value) + 1e-12


@pytest.mark.parametrize("surface, ok", [
    (pbgrid.ConstantPotential(10.0), True), (pbgrid.ConstantPotential(-10.5), False),
    (pbgrid.ConstantCharge(100.0), True), (pbgrid.ConstantCharge(101.0), False),
])
def test_range_limits(surface, ok):
    pair = pbgrid.PlatePair(10.0, 1.0, 30.0)
    if ok:
        ranges.check_ranges(pair, surface)
        return
    with pytest.raises(ranges.RangeError, match="outside the range") as info:
        ranges.check_ranges(pair, surface)
    assert "\n" not in str(info.value) and "check_ranges=False" in str(info.value)
    with pytest.raises(ranges.RangeError):
        pbgrid.compute_force(pair, surface)


@pytest.mark.parametrize("surface, words", [
    (pbgrid.ConstantPotential(1e-12), "potential u0 = 1e-12 is below the range |u0| >= 1e-8"),
    (pbgrid.ConstantCharge(-1e-9), "charge s = -1e-9 is below the range |s| >= 1e-8"),
])
def test_values_that_sink_into_the_rounding_are_refused(surface, words):
    # Such a solve stopped short of its target (FAS did not converge) instead of naming
    # the input.
    pair = pbgrid.PlatePair(2.0, 1.0)
    with pytest.raises(ranges.RangeError, match=re.escape(words)) as info:
        pbgrid.compute_force(pair, surface)
    assert "quadratic" in str(info.value) and "\n" not in str(info.value)
    assert pbgrid.compute_force(pair, type(surface)(0.0)).total == 0.0
    ranges.check_ranges(pair, type(surface)(1e-8))


@pytest.mark.parametrize("cls, gap", [(pbgrid.ConstantPotential, 1.0),
                                      (pbgrid.ConstantCharge, 0.05)])
def test_the_force_is_quadratic_in_a_small_value_as_the_range_error_says(cls, gap):
    # Constant charge across a small gap is the least linear case (the potential between
    # the plates is about 2 s / gap).
    pair = pbgrid.PlatePair(2.0, gap)
    small, smaller = (pbgrid.compute_force(pair, cls(v), atol=0.0) for v in (1e-4, 1e-5))
    assert small.unknowns == smaller.unknowns
    assert abs((small.total / 1e-4**2) / (smaller.total / 1e-5**2) - 1.0) <= 1e-6


def test_far_apart_is_zero_whatever_the_potential():
    f = pbgrid.compute_force(pbgrid.PlatePair(10.0, 1e6), pbgrid.ConstantPotential(100.0))
    assert f.total == 0.0


@pytest.mark.parametrize("args, needle", [
    (["--potential", "100", "--spacing", "0.125"], "potential u0 = 100 (--potential) is outside the range"),
    (["--charge", "1000"], "charge s = 1000 (--charge) is outside the range"),
])
def test_command_line_states_and_enforces_the_ranges(capsys, args, needle):
    code = main(["force", "--length", "10", "--gap", "1", *args])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1
    assert needle in err and "check_ranges" not in err
    assert main(["force", "--help"]) == 0
    assert "valid ranges" in capsys.readouterr().out


def test_short_plates_are_refused_by_name(capsys):
    """Length 0.01 used to be refused naming a Python-only parameter, and 0.1 took 44 s
    and 2.5 GB; below 0.5 the range check names the length."""
    for length in (0.01, 0.1):
        with pytest.raises(ranges.RangeError, match=f"length = {length:g} is below"):
            pbgrid.compute_force(pbgrid.PlatePair(length, 1.0), pbgrid.ConstantPotential(4.0))
    code = main(["force", "--length", "0.1", "--gap", "1", "--potential", "4"])
    err = capsys.readouterr().err
    assert code == 2 and "length = 0.1 (--length) is below the range length >= 0.5" in err

"""SI scales and the quantity parser, against numbers derived here from raw constants."""

import dataclasses
import math

import numpy as np
import pytest

from pbgrid.units import Electrolyte, parse_quantity

# CODATA 2018 exact/recommended values typed in by hand, independent of scipy.constants.
E = 1.602176634e-19
K_B = 1.380649e-23
N_A = 6.02214076e23
EPS0 = 8.8541878128e-12


@pytest.fixture(autouse=True)
def _raise_on_overflow():
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


def debye_length(c, z=1, T=298.15, er=78.5):
    n0 = 1000 * N_A * c
    return math.sqrt(EPS0 * er * K_B * T / (2 * n0 * (z * E) ** 2))


@pytest.mark.parametrize("c", [1e-4, 1e-3, 1e-2, 1e-1])
@pytest.mark.parametrize("z", [1, 2, 3])
def test_debye_length_formula(c, z):
    el = Electrolyte(c, valence=z)
    assert el.number_density == pytest.approx(1000 * N_A * c, rel=1e-12)
    assert el.debye_length == pytest.approx(debye_length(c, z), rel=1e-8)


@pytest.mark.parametrize("c", [1e-4, 1e-3, 1e-2, 1e-1])
def test_debye_length_rule_of_thumb(c):
    # docs/physics.md: NaCl at 25 C, lambda_D ~ 0.304 nm / sqrt(c).
    assert Electrolyte(c).debye_length == pytest.approx(0.304e-9 / math.sqrt(c), rel=0.01)


def test_debye_length_one_millimolar():
    assert 9.5e-9 < Electrolyte(1e-3).debye_length < 9.7e-9


def test_thermal_voltage_and_dependence_on_parameters():
    assert Electrolyte(1e-3).thermal_voltage == pytest.approx(K_B * 298.15 / E, rel=1e-12)
    assert Electrolyte(1e-3).thermal_voltage == pytest.approx(25.69e-3, rel=1e-3)
    assert Electrolyte(1e-3, valence=2).thermal_voltage == pytest.approx(
        Electrolyte(1e-3).thermal_voltage / 2, rel=1e-14)
    base = Electrolyte(1e-3).debye_length
    assert Electrolyte(1e-3, relative_permittivity=4 * 78.5).debye_length == pytest.approx(2 * base)
    assert Electrolyte(1e-3, temperature=2 * 298.15).debye_length == pytest.approx(
        math.sqrt(2) * base)


@pytest.mark.parametrize("c, z", [(1e-4, 1), (1e-3, 1), (1e-2, 2)])
def test_scales_are_consistent(c, z):
    el = Electrolyte(c, valence=z)
    lam = debye_length(c, z)
    n0kT = 1000 * N_A * c * K_B * 298.15
    assert el.pressure_scale == pytest.approx(n0kT, rel=1e-12)
    assert el.force_scale == pytest.approx(n0kT * lam, rel=1e-8)
    assert el.moment_scale == pytest.approx(n0kT * lam ** 2, rel=1e-8)
    assert el.charge_scale == pytest.approx(EPS0 * 78.5 * K_B * 298.15 / (z * E * lam), rel=1e-8)
    # The Maxwell-term check of docs/physics.md: (eps/2)(kT/(ze))^2 / lambda_D^2 = n0 kT.
    maxwell = 0.5 * el.permittivity * (el.thermal_voltage / el.debye_length) ** 2
    assert maxwell == pytest.approx(el.pressure_scale, rel=1e-12)


def test_montmorillonite_face_charge():
    sigma = 0.1  # C/m^2
    s1 = Electrolyte(1e-3).to_charge(sigma)
    expected = sigma * E * debye_length(1e-3) / (EPS0 * 78.5 * K_B * 298.15)
    assert s1 == pytest.approx(expected, rel=1e-8)
    assert s1 == pytest.approx(53.87, rel=1e-3)
    # The often quoted "s ~ 60 at 1 mM and ~190 at 0.1 mM"; the same formula gives 54 and
    # 170, i.e. the quoted figures are ~11 % high, but the order of magnitude agrees.
    assert 45 < s1 < 65
    s01 = Electrolyte(1e-4).to_charge(sigma)
    assert s01 / s1 == pytest.approx(math.sqrt(10), rel=1e-12)


def test_conversions_round_trip_and_accept_arrays():
    el = Electrolyte(2e-3, valence=2, temperature=310.0, relative_permittivity=74.0)
    assert el.from_length(el.to_length(20e-9)) == pytest.approx(20e-9, rel=1e-15)
    assert el.to_length(el.debye_length) == pytest.approx(1.0, rel=1e-15)
    assert el.to_potential(el.thermal_voltage) == pytest.approx(1.0, rel=1e-15)
    assert el.from_potential(el.to_potential(0.025)) == pytest.approx(0.025, rel=1e-15)
    assert el.from_charge(el.to_charge(0.1)) == pytest.approx(0.1, rel=1e-15)
    assert el.to_potential(0.025) == pytest.approx(2 * E * 0.025 / (K_B * 310.0), rel=1e-12)
    assert el.force_to_si(3.0) == pytest.approx(3.0 * el.force_scale, rel=1e-15)
    assert el.moment_to_si(3.0) == pytest.approx(3.0 * el.moment_scale, rel=1e-15)
    assert el.pressure_to_si(3.0) == pytest.approx(3.0 * el.pressure_scale, rel=1e-15)
    x = el.to_length(np.array([1e-9, 2e-9]))
    assert isinstance(x, np.ndarray) and x.shape == (2,)
    assert x[1] == pytest.approx(2 * x[0])
    assert isinstance(el.to_length(1e-9), float)


def test_electrolyte_is_frozen_and_normalises_types():
    el = Electrolyte(np.float64(1e-3), valence=np.int64(2))
    assert type(el.concentration) is float and type(el.valence) is int
    with pytest.raises(dataclasses.FrozenInstanceError):
        el.concentration = 1.0


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(concentration=0.0), ValueError, "concentration = 0 must be > 0"),
    (dict(concentration=-1e-3), ValueError, "concentration = -0.001 must be > 0"),
    (dict(concentration=float("nan")), ValueError, "concentration = nan is not finite"),
    (dict(concentration=50.0), ValueError, "concentration = 50 .*mol/L"),
    (dict(concentration="1 mM"), TypeError, "concentration must be a real number"),
    (dict(concentration=1e-3, valence=0), ValueError, "valence = 0 must be >= 1"),
    (dict(concentration=1e-3, valence=1.5), TypeError, "valence must be an integer"),
    (dict(concentration=1e-3, valence=True), TypeError, "valence must be an integer"),
    (dict(concentration=1e-3, temperature=-5.0), ValueError, "temperature = -5 must be > 0"),
    (dict(concentration=1e-3, temperature=25.0), ValueError, "temperature = 25 .*kelvin"),
    (dict(concentration=1e-3, temperature=float("inf")), ValueError, "temperature = inf"),
    (dict(concentration=1e-3, relative_permittivity=0.0), ValueError,
     "relative_permittivity = 0 must be > 0"),
    (dict(concentration=1e-3, relative_permittivity=float("inf")), ValueError,
     "relative_permittivity = inf is not finite"),
    (dict(concentration=1e-3, relative_permittivity=1e-300), ValueError,
     r"relative_permittivity = 1e-300 is outside the valid range \[1, 1000\]"),
    # Values whose scales would underflow or overflow.
    (dict(concentration=5e-324), ValueError,
     r"concentration = 4.94066e-324 is outside the valid range \[1e-12, 10\]"),
    (dict(concentration=1e-3, valence=10**400), ValueError,
     r"valence = about 10\^400 must be <= 10"),
    (dict(concentration=10**400), ValueError,
     r"concentration = about 10\^400 is too large for a float"),
    (dict(concentration=10**5000), ValueError, r"concentration = about 10\^5000 is too large"),
    (dict(concentration=1e-13), ValueError, r"\[1e-12, 10\]; .* water alone holds 1e-7"),
])
def test_invalid_electrolyte(kwargs, exc, match):
    with pytest.raises(exc, match=match) as info:
        Electrolyte(**kwargs)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text, kind, expected", [
    ("20nm", "length", 20e-9),
    ("0.5 um", "length", 0.5e-6),
    ("1e-8 m", "length", 1e-8),
    ("2 um", "length", 2e-6),
    ("2 µm", "length", 2e-6),
    ("3.5 A", "length", 3.5e-10),
    ("  .5mm ", "length", 5e-4),
    ("25 mV", "potential", 0.025),
    ("0.1 V", "potential", 0.1),
    ("-25mV", "potential", -0.025),
    ("0.1 C/m^2", "charge", 0.1),
    ("0.1 C/m2", "charge", 0.1),
    ("0.1 C / m**2", "charge", 0.1),
    ("10 uC/cm^2", "charge", 0.1),
    ("10 μC/cm²", "charge", 0.1),
    ("100 mC/m^2", "charge", 0.1),
    ("1 e/nm^2", "charge", 0.1602176634),
])
def test_parse_quantity(text, kind, expected):
    assert parse_quantity(text, kind) == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize("text, kind, match", [
    ("20 furlongs", "length", r"unknown length unit 'furlongs'.*nm"),
    ("25 mV", "length", r"unknown length unit 'mV'.*um"),
    ("20 nm", "potential", r"unknown potential unit 'nm'.*mV"),
    ("0.1 C/m^3", "charge", r"unknown charge unit 'C/m\^3'.*uC/cm\^2"),
    ("20", "length", "has no unit"),
    ("nm", "length", "cannot read"),
    ("inf nm", "length", "cannot read"),
    ("1e999 nm", "length", "not finite"),
    ("20 nm", "mass", "kind = 'mass' is not known"),
])
def test_parse_quantity_errors(text, kind, match):
    with pytest.raises(ValueError, match=match):
        parse_quantity(text, kind)


def test_parse_quantity_needs_a_string():
    with pytest.raises(TypeError, match="string"):
        parse_quantity(20e-9, "length")


def test_conversions_accept_unit_strings_like_the_command_line():
    el = Electrolyte(1e-3)
    assert el.to_length("200nm") == pytest.approx(el.to_length(200e-9), rel=1e-15)
    assert el.to_length("0.2 um") == pytest.approx(200e-9 / el.debye_length, rel=1e-15)
    assert el.to_potential("25mV") == pytest.approx(0.025 / el.thermal_voltage, rel=1e-15)
    assert el.to_potential("-25 mV") == pytest.approx(-0.025 / el.thermal_voltage, rel=1e-15)
    assert el.to_charge("0.1 C/m^2") == pytest.approx(0.1 / el.charge_scale, rel=1e-15)
    with pytest.raises(ValueError, match="unknown length unit 'mV'"):
        el.to_length("5mV")


@pytest.mark.parametrize("value", [-1e-9, [1e-9, -2e-9], "-5nm"])
def test_lengths_must_not_be_negative(value):
    el = Electrolyte(1e-3)
    with pytest.raises(ValueError, match=r"length = -\S+ m is negative$"):
        el.to_length(value)


def test_from_length_converts_positions_of_either_sign():
    # Lines of action and contact points (pbgrid.dem) are positions, not sizes.
    el = Electrolyte(1e-3)
    assert el.from_length(-2.0) == pytest.approx(-2.0 * el.debye_length, rel=1e-15)


@pytest.mark.parametrize("value", [None, object(), {"a": 1}])
def test_conversions_reject_non_numbers(value):
    with pytest.raises(TypeError, match="must be a number"):
        Electrolyte(1e-3).to_length(value)


@pytest.mark.parametrize("convert, value, exc, words", [
    ("to_length", float("nan"), ValueError, "length = nan is not finite"),
    ("to_potential", float("inf"), ValueError, "potential = inf is not finite"),
    ("to_charge", [0.1, float("nan")], ValueError, "charge = nan is not finite"),
    ("to_length", True, TypeError, "length must be a number"),
    ("force_to_si", None, TypeError, "force must be a number"),         # not NaN
    ("force_to_si", "10", TypeError, "force must be a number"),         # not 10 N/m
    ("moment_to_si", [1.0, None], TypeError, "moment must be a number"),
])
def test_conversions_refuse_what_is_no_quantity(convert, value, exc, words):
    with pytest.raises(exc, match=words):
        getattr(Electrolyte(1e-3), convert)(value)


def test_conversions_refuse_results_that_overflow_and_masked_values():
    with pytest.raises(ValueError, match=r"length = 1e\+308 is too large to convert"):
        Electrolyte(1e-3).to_length(1e308)
    masked = np.ma.masked_array([1e-9, 2e-9], mask=[False, True])
    with pytest.raises(ValueError, match="length has masked values"):
        Electrolyte(1e-3).to_length(masked)
    assert np.isnan(Electrolyte(1e-3).from_length(np.nan))


def test_conversions_refuse_integers_too_large_for_a_float():
    for n, words in ((10**400, "about 10\\^400"), ([10**5000], "a number too long to print")):
        with pytest.raises(ValueError, match=f"length = {words} is too large for a float"):
            Electrolyte(1e-3).to_length(n)


def test_conversions_of_results_keep_nan():
    # A lookup outside the table with the "nan" policy gives NaN: converted, it stays NaN.
    out = Electrolyte(1e-3).force_to_si(np.array([1.0, np.nan]))
    assert out[0] > 0 and np.isnan(out[1])

"""SI <-> dimensionless conversions for a z:z electrolyte.

The solver works in u = z e psi / kT with lengths in Debye lengths (docs/physics.md);
:class:`Electrolyte` holds the scales that take its results back to SI, and
:func:`parse_quantity` reads quantities such as "20nm" or "25 mV" typed on a command line.
Constants are CODATA values from :mod:`scipy.constants`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import constants as C

from . import _validate as V

__all__ = ["Electrolyte", "parse_quantity"]


MAX_CONCENTRATION = 10.0  # mol/L
# Far below the ions of water itself (1e-7 mol/L): a smaller value is a unit slip, and
# near 1e-300 the scales underflow.
MIN_CONCENTRATION = 1e-12  # mol/L
# Multivalent ions go up to about 4; the scales overflow far beyond.
MAX_VALENCE = 10
MIN_TEMPERATURE, MAX_TEMPERATURE = 150.0, 1000.0  # K
# Vacuum to the most polar liquids (water 78.5, formamide 110, N-methylformamide ~190).
MIN_PERMITTIVITY, MAX_PERMITTIVITY = 1.0, 1000.0


def _scaled(value: ArrayLike, factor: float, name: str = "value") -> float | np.ndarray:
    """value * factor, keeping floats as floats and array-likes as arrays; only integer and
    float values (`pbgrid._validate.real_array`)."""
    x = V.real_array(name, value, "a number or an array of numbers")
    with np.errstate(over="ignore"):
        out = x * factor
    overflow = np.isinf(out) & np.isfinite(x)
    if np.any(overflow):
        raise ValueError(f"{name} = {float(np.asarray(x)[overflow].flat[0]):g} is too large "
                         "to convert: the result overflows")
    return float(out) if out.ndim == 0 else out


def _si_value(value, kind: str, name: str, nonnegative: bool = False):
    """A conversion's input as float(s): a string with a unit ("200nm", "25 mV") is read
    with `parse_quantity`; a number or array is taken as given. Lengths must be >= 0."""
    if isinstance(value, str):
        value = parse_quantity(value, kind)
    try:
        if value is None:
            raise TypeError
        a = np.asarray(value, dtype=float)
    except OverflowError:
        raise ValueError(f"{name} = {V.digits(value)} is too large for a float") from None
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, an array of numbers or a string with a "
                        f"unit such as {_EXAMPLES[kind]!r}, got {value!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} = {float(a[~np.isfinite(a)].flat[0])} is not finite")
    if nonnegative and np.any(a < 0):
        bad = float(a[a < 0].flat[0])
        raise ValueError(f"{name} = {bad:g} m is negative")
    return value


@dataclass(frozen=True)
class Electrolyte:
    """A symmetric z:z electrolyte and the scales of the dimensionless problem.

    Parameters
    ----------
    concentration : float
        Bulk salt concentration c in mol/L, 1e-12 <= c <= 10 (each ion has
        n0 = 1000 N_A c).
    valence : int
        Ion valence z, an integer 1 to 10 (1 for NaCl, 2 for CaSO4-like salts).
    temperature : float
        Temperature in kelvin, 150 to 1000.
    relative_permittivity : float
        Relative permittivity of the solvent, 1 to 1000 (78.5 for water at 25 C).

    Examples
    --------
    >>> nacl = Electrolyte(1e-3)
    >>> round(nacl.debye_length * 1e9, 2)
    9.62
    >>> round(nacl.to_length(20e-9), 3)
    2.079
    >>> round(nacl.to_potential(0.025), 4)
    0.973
    """

    concentration: float
    valence: int = 1
    temperature: float = 298.15
    relative_permittivity: float = 78.5

    def __post_init__(self):
        c = V.real("concentration", self.concentration, positive=True)
        # Catch unit slips (mM given as mol/L, Celsius as kelvin) with a hint; the bounds
        # are far outside where Poisson-Boltzmann theory is used.
        V.real("concentration", c, low=MIN_CONCENTRATION, high=MAX_CONCENTRATION,
               hint="concentration is in mol/L (1 mM = 1e-3); " + (
                   "no salt dissolves that far" if c > MAX_CONCENTRATION
                   else "water alone holds 1e-7 of ions"))
        z = V.integer("valence", self.valence, low=1, high=MAX_VALENCE)
        T = V.real("temperature", self.temperature, positive=True)
        V.real("temperature", T, low=MIN_TEMPERATURE, high=MAX_TEMPERATURE,
               hint="temperature is in kelvin (25 C = 298.15 K)")
        er = V.real("relative_permittivity", self.relative_permittivity, positive=True)
        V.real("relative_permittivity", er, low=MIN_PERMITTIVITY, high=MAX_PERMITTIVITY,
               hint="relative to vacuum (water: 78.5)")
        for name, value in (("concentration", c), ("valence", z), ("temperature", T),
                            ("relative_permittivity", er)):
            object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ scales
    @property
    def permittivity(self) -> float:
        """Absolute permittivity eps = eps0 epsr, in F/m."""
        return C.epsilon_0 * self.relative_permittivity

    @property
    def thermal_energy(self) -> float:
        """kT in J, the energy that the dimensionless potential u = z e psi / kT is
        measured against."""
        return C.k * self.temperature

    @property
    def number_density(self) -> float:
        """Bulk number density of each ion species, n0 = 1000 N_A c, in 1/m^3."""
        return 1000.0 * C.N_A * self.concentration

    @property
    def debye_length(self) -> float:
        """Debye length lambda_D = 1/kappa, kappa^2 = 2 n0 z^2 e^2 / (eps kT), in m."""
        ze = self.valence * C.e
        return math.sqrt(self.permittivity * self.thermal_energy
                         / (2.0 * self.number_density * ze * ze))

    @property
    def thermal_voltage(self) -> float:
        """Potential scale kT/(z e), in V (25.7 mV for z = 1 at 25 C)."""
        return self.thermal_energy / (self.valence * C.e)

    @property
    def pressure_scale(self) -> float:
        """Pressure scale n0 kT, in Pa."""
        return self.number_density * self.thermal_energy

    @property
    def force_scale(self) -> float:
        """Force per unit depth n0 kT lambda_D, in N/m: the unit of the dimensionless
        forces of `pbgrid.Force`."""
        return self.pressure_scale * self.debye_length

    @property
    def moment_scale(self) -> float:
        """Moment per unit depth n0 kT lambda_D^2, in N (N m per m of depth)."""
        return self.pressure_scale * self.debye_length ** 2

    @property
    def charge_scale(self) -> float:
        """Surface charge scale eps kT / (z e lambda_D), in C/m^2; s = sigma / charge_scale."""
        return self.permittivity * self.thermal_voltage / self.debye_length

    # ------------------------------------------------------------- conversions
    def to_length(self, value_m: ArrayLike | str) -> float | np.ndarray:
        """Metres (or a string with a unit, e.g. "200nm") to Debye lengths; >= 0.

        Examples
        --------
        >>> e = Electrolyte(1e-3)
        >>> round(e.to_length(e.debye_length), 12)
        1.0
        >>> round(e.to_length("200nm"), 2)
        20.79
        """
        return _scaled(_si_value(value_m, "length", "length", nonnegative=True),
                       1.0 / self.debye_length, "length")

    def from_length(self, dimensionless: ArrayLike) -> float | np.ndarray:
        """Debye lengths to metres (any sign: positions such as a line of action or a
        contact point are converted too; `to_length` takes the inputs and refuses
        negative ones).

        Examples
        --------
        >>> e = Electrolyte(0.1)
        >>> round(e.from_length(1.0) * 1e9, 3)
        0.962
        """
        return _scaled(dimensionless, self.debye_length, "length")

    def to_potential(self, volts: ArrayLike | str) -> float | np.ndarray:
        """Volts (or a string with a unit, e.g. "25mV") to u = z e psi / kT.

        Examples
        --------
        >>> round(Electrolyte(1e-3, valence=2).to_potential(0.1), 3)
        7.784
        """
        return _scaled(_si_value(volts, "potential", "potential"), 1.0 / self.thermal_voltage,
                       "potential")

    def from_potential(self, dimensionless: ArrayLike) -> float | np.ndarray:
        """u = z e psi / kT to volts.

        Examples
        --------
        >>> f"{Electrolyte(1e-3).from_potential(1.0) * 1e3:.2f} mV"   # kT/e at 25 C
        '25.69 mV'
        """
        return _scaled(dimensionless, self.thermal_voltage, "potential")

    def to_charge(self, sigma_C_per_m2: ArrayLike | str) -> float | np.ndarray:
        """Surface charge density in C/m^2 (or a string with a unit, e.g. "0.1 C/m^2") to
        s = z e sigma lambda_D / (eps kT).

        Examples
        --------
        >>> round(Electrolyte(1e-3).to_charge(0.1), 1)
        53.9
        """
        return _scaled(_si_value(sigma_C_per_m2, "charge", "charge"), 1.0 / self.charge_scale,
                       "charge")

    def from_charge(self, dimensionless: ArrayLike) -> float | np.ndarray:
        """s to surface charge density in C/m^2.

        Examples
        --------
        >>> e = Electrolyte(1e-3)
        >>> round(e.from_charge(e.to_charge(0.1)), 12)
        0.1
        """
        return _scaled(dimensionless, self.charge_scale, "charge")

    def pressure_to_si(self, P: ArrayLike) -> float | np.ndarray:
        """Dimensionless pressure (units of n0 kT) to Pa.

        Examples
        --------
        >>> e = Electrolyte(1e-3)
        >>> round(e.pressure_to_si(1.0), 1), e.pressure_to_si(2.0) == 2 * e.pressure_scale
        (2479.0, True)
        """
        return _scaled(P, self.pressure_scale, "pressure")

    def force_to_si(self, F: ArrayLike) -> float | np.ndarray:
        """Dimensionless force per unit depth (units of n0 kT lambda_D) to N/m.

        Examples
        --------
        >>> e = Electrolyte(1e-3)
        >>> bool(abs(e.force_to_si(1.0) - e.pressure_scale * e.debye_length) < 1e-18)
        True
        """
        return _scaled(F, self.force_scale, "force")

    def moment_to_si(self, M: ArrayLike) -> float | np.ndarray:
        """Dimensionless moment per unit depth (units of n0 kT lambda_D^2) to N.

        Examples
        --------
        >>> e = Electrolyte(1e-3)
        >>> arm = e.moment_to_si(1.0) / e.force_to_si(1.0)   # a moment is a force times an arm
        >>> bool(abs(arm - e.debye_length) < 1e-20)
        True
        """
        return _scaled(M, self.moment_scale, "moment")


# ------------------------------------------------------------------ parsing
# Unit -> factor to SI, after _normalise_unit (micro as "u", squares as "^2").
_UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "nm": 1e-9, "pm": 1e-12,
               "A": 1e-10, "angstrom": 1e-10},
    "potential": {"V": 1.0, "mV": 1e-3, "uV": 1e-6},
    "charge": {"C/m^2": 1.0, "mC/m^2": 1e-3, "uC/m^2": 1e-6,
               "C/cm^2": 1e4, "mC/cm^2": 10.0, "uC/cm^2": 1e-2,
               # elementary charges per nm^2, the usual unit for clay faces
               "e/nm^2": C.e * 1e18},
}
_EXAMPLES = {"length": "200nm", "potential": "25mV", "charge": "0.1 C/m^2"}
_NUMBER = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def _normalise_unit(unit: str) -> str:
    unit = unit.replace(" ", "").replace("\u00b5", "u").replace("\u03bc", "u")
    unit = unit.replace("\u00c5", "A").replace("\u00b2", "^2").replace("**", "^")
    return re.sub(r"(?<=m)\^?2$", "^2", unit)


def parse_quantity(text: str, kind: str) -> float:
    """Read a number with a unit, such as "20nm" or "25 mV", and return it in SI.

    Parameters
    ----------
    text : str
        A number followed by a unit; spaces are optional. Micro may be written u, µ or
        μ and squares as ^2, **2, 2 or ².
    kind : {"length", "potential", "charge"}
        What the quantity is: lengths come back in m, potentials in V, surface charge
        densities in C/m^2. Accepted units: length m, cm, mm, um, nm, pm, A (angstrom);
        potential V, mV, uV; charge C/m^2, mC/m^2, uC/m^2, C/cm^2, mC/cm^2, uC/cm^2 and
        e/nm^2 (elementary charges per nm^2).

    Returns
    -------
    float
        The value in SI units.

    Raises
    ------
    ValueError
        If the number cannot be read, the unit is missing or not one of ``kind``'s units.

    Examples
    --------
    >>> parse_quantity("20nm", "length")
    2e-08
    >>> parse_quantity("25 mV", "potential")
    0.025
    >>> round(parse_quantity("10 uC/cm^2", "charge"), 12)
    0.1
    """
    if kind not in _UNITS:
        raise ValueError(f"kind = {kind!r} is not known; use one of {', '.join(_UNITS)}")
    if not isinstance(text, str):
        raise TypeError(f"quantity must be a string such as '20 nm', got {text!r}")
    accepted = ", ".join(_UNITS[kind])
    match = _NUMBER.fullmatch(text)
    if match is None:
        raise ValueError(f"cannot read {text!r} as a {kind}: expected a number followed by "
                         f"a unit, e.g. '20 nm'; units: {accepted}")
    number, unit = match.groups()
    if not unit:
        raise ValueError(f"{kind} {text!r} has no unit; add one of {accepted}")
    factor = _UNITS[kind].get(_normalise_unit(unit))
    if factor is None:
        raise ValueError(f"unknown {kind} unit {unit!r} in {text!r}; use one of {accepted}")
    value = float(number) * factor
    if not math.isfinite(value):
        raise ValueError(f"{kind} {text!r} is not finite; give a finite number")
    return value

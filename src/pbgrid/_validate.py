"""One place for input checks, so every entry point fails the same way, early."""

from __future__ import annotations

import functools
import math
import os
from numbers import Real

# Largest |u| for which cosh(u) stays finite in float64 (cosh overflows near 710.5).
MAX_POTENTIAL = 700.0


@functools.lru_cache(maxsize=1)
def physical_memory() -> float | None:
    """This machine's memory in bytes (None where the system does not say), the bound
    of allocations that inputs ask for (the machine does not change while pbgrid runs)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def real(name: str, value, *, positive: bool = False, nonnegative: bool = False,
         low: float | None = None, high: float | None = None, hint: str = "") -> float:
    """Return ``value`` as a float after checking it is a finite real in range.

    Raises a one-line ``TypeError``/``ValueError`` naming ``name``, the value and
    what would be valid.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        try:
            import numpy as np
            if isinstance(value, np.generic) and np.isrealobj(value):
                value = float(value)
            else:
                raise TypeError
        except TypeError:
            raise TypeError(f"{name} must be a real number, got {value!r}") from None
    try:
        value = float(value)
    except OverflowError:
        raise ValueError(f"{name} = {digits(value)} is too large for a float") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} = {value} is not finite; give a finite number")
    if positive and not value > 0:
        raise ValueError(f"{name} = {value:g} must be > 0")
    if nonnegative and value < 0:
        raise ValueError(f"{name} = {value:g} must be >= 0")
    if low is not None and value < low or high is not None and value > high:
        if positive:
            lo = "(0"
        elif nonnegative:
            lo = "[0"
        else:
            lo = "[-inf" if low is None else f"[{low:g}"
        hi = "inf)" if high is None else f"{high:g}]"
        extra = f"; {hint}" if hint else ""
        raise ValueError(f"{name} = {value:g} is outside the valid range {lo}, {hi}{extra}")
    return value


def real_array(name: str, value, what: str = "a real number or array of them"):
    """``value`` as a float array, refusing what is not of an integer or float kind
    (TypeError naming it): numpy would also turn booleans, strings of digits, dates and
    None into floats, and drop an imaginary part with a mere warning."""
    import numpy as np

    if np.ma.isMaskedArray(value) and np.ma.getmaskarray(value).any():
        raise ValueError(f"{name} has masked values, which a computation would use as "
                         "they are; fill them (numpy.ma.filled) or drop them first")
    try:
        if np.asarray(value).dtype.kind in "iuf":
            return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        pass
    if isinstance(value, int) and not isinstance(value, bool):
        # An integer beyond float64 (numpy holds it as an object).
        raise ValueError(f"{name} = {digits(value)} is too large for a float")
    shown = repr(value)
    raise TypeError(f"{name} must be {what}, got "
                    f"{shown if len(shown) <= 60 else shown[:57] + '...'}")


def integer(name: str, value, *, low: int = 0, high: int | None = None) -> int:
    """Return ``value`` as an int >= ``low`` (and <= ``high`` when given)."""
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            import numpy as np
            if isinstance(value, np.integer):
                value = int(value)
            else:
                raise TypeError
        except TypeError:
            raise TypeError(f"{name} must be an integer, got {value!r}") from None
    if value < low:
        raise ValueError(f"{name} = {digits(value)} must be >= {low}")
    if high is not None and value > high:
        raise ValueError(f"{name} = {digits(value)} must be <= {high}")
    return int(value)


def digits(n) -> str:
    """n for a message: an integer too long to read by its size (str() of one beyond
    4300 digits is itself an error), anything else cut to 40 characters."""
    if isinstance(n, int) and abs(n) >= 10**20:
        return f"about 10^{int(abs(n).bit_length() * 0.30103)}"
    try:
        text = str(n)
    except ValueError:
        return "a number too long to print"
    return text if len(text) <= 40 else text[:37] + "..."


def short(x: float) -> str:
    """x as :g gives it, without a leading zero in the exponent (1e-8, not 1e-08)."""
    return f"{x:g}".replace("e-0", "e-").replace("e+0", "e+")


def pair_and_surface(pair, surface) -> None:
    """Check the two leading arguments of `solve` and `compute_force` (TypeError naming
    what was given, with a hint when they look swapped)."""
    from .geometry import ConstantCharge, ConstantPotential, PlatePair

    surfaces = (ConstantPotential, ConstantCharge)
    if isinstance(pair, surfaces) and isinstance(surface, PlatePair):
        raise TypeError("the arguments are swapped: give the pbgrid.PlatePair first, then "
                        f"the surface (got {type(pair).__name__}, {type(surface).__name__})")
    if not isinstance(pair, PlatePair):
        raise TypeError(f"pair must be a pbgrid.PlatePair, got {type(pair).__name__}")
    if not isinstance(surface, surfaces):
        hint = (f"; for a potential of {surface!r} give pbgrid.ConstantPotential({surface!r})"
                if isinstance(surface, Real) and not isinstance(surface, bool) else "")
        raise TypeError("surface must be pbgrid.ConstantPotential(u0) or "
                        f"pbgrid.ConstantCharge(s), got {type(surface).__name__}{hint}")

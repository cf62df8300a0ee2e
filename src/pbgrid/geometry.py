"""Plate pair and surface conditions, in the solver's dimensionless units.

Conventions (docs/physics.md): the mid-plane is y = 0, plate 1 lies in y > 0 and
plate 2 is its mirror image. Plate 1's near (lowest) corner is at (0, gap/2); the plate
is tilted by angle/2 from the mid-plane and extends towards +x. Lengths are in Debye
lengths, the angle in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _validate as V

__all__ = ["PlatePair", "ConstantPotential", "ConstantCharge", "Surface"]

MAX_ANGLE = 180.0
# Thinner than this a plate is a slit (give 0): its two faces would share grid lines.
MIN_THICKNESS = 1e-6


@dataclass(frozen=True)
class PlatePair:
    """Two identical platelets placed mirror-symmetrically about the mid-plane y = 0.

    Parameters
    ----------
    length : float
        Plate length L in Debye lengths, > 0.
    gap : float
        Minimum surface-to-surface distance D in Debye lengths, > 0.
    angle : float
        Angle between the plates in degrees, 0 (parallel) to 180; each plate is
        tilted by angle/2, opening away from the near ends.
    thickness : float
        Plate thickness t in Debye lengths; 0 is an infinitely thin plate (a slit),
        t > 0 a rectangle L x t, with 0 <= t < L.

    Examples
    --------
    >>> pair = PlatePair(length=10.0, gap=1.0)
    >>> pair.centroid
    (5.0, 0.5)
    """

    length: float
    gap: float
    angle: float = 0.0
    thickness: float = 0.0

    def __post_init__(self):
        L = V.real("length", self.length, positive=True)
        D = V.real("gap", self.gap, positive=True)
        a = V.real("angle", self.angle, low=0.0, high=MAX_ANGLE,
                   hint="the angle between the plates is in degrees, 0 = parallel")
        t = V.real("thickness", self.thickness, nonnegative=True)
        if t >= L:
            raise ValueError(f"thickness = {t:g} must be smaller than length = {L:g}")
        if 0.0 < t < MIN_THICKNESS:
            raise ValueError(f"thickness = {t:g} is below {MIN_THICKNESS:g} Debye lengths; "
                             "give 0 for a thin plate")
        for name, value in (("length", L), ("gap", D), ("angle", a), ("thickness", t)):
            object.__setattr__(self, name, value)

    @property
    def tilt(self) -> float:
        """Tilt of each plate from the mid-plane, in radians (angle / 2)."""
        return math.radians(self.angle) / 2.0

    @property
    def direction(self) -> tuple[float, float]:
        """Unit vector along plate 1, from its near end."""
        return (math.cos(self.tilt), math.sin(self.tilt))

    @property
    def normal(self) -> tuple[float, float]:
        """Unit normal of plate 1 pointing away from the mid-plane (across its thickness)."""
        return (-math.sin(self.tilt), math.cos(self.tilt))

    @property
    def corners(self) -> np.ndarray:
        """Plate 1's outline as an (n, 2) array: 2 points for a thin plate, 4 for a thick one."""
        ex, ey = self.direction
        nx_, ny_ = self.normal
        p0 = np.array([0.0, self.gap / 2.0])
        p1 = p0 + self.length * np.array([ex, ey])
        if self.thickness == 0.0:
            return np.array([p0, p1])
        tn = self.thickness * np.array([nx_, ny_])
        return np.array([p0, p1, p1 + tn, p0 + tn])

    @property
    def segments(self) -> np.ndarray:
        """Boundary segments of plate 1 as an (m, 4) array of (x0, y0, x1, y1)."""
        c = self.corners
        if len(c) == 2:
            return np.array([[c[0, 0], c[0, 1], c[1, 0], c[1, 1]]])
        return np.array([[*c[k], *c[(k + 1) % 4]] for k in range(4)])

    @property
    def centroid(self) -> tuple[float, float]:
        """Centroid of plate 1 (x, y)."""
        c = self.corners.mean(axis=0)
        return (float(c[0]), float(c[1]))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Bounding box of plate 1: (xmin, xmax, ymin, ymax)."""
        c = self.corners
        return (float(c[:, 0].min()), float(c[:, 0].max()),
                float(c[:, 1].min()), float(c[:, 1].max()))


class Surface:
    """Base class of the plate surface conditions."""

    kind: str = ""
    value: float


@dataclass(frozen=True)
class ConstantPotential(Surface):
    """Plate held at the dimensionless potential u0 = z e psi0 / kT.

    Forces depend only on |u0|. Potentials with |u0| above ~700 overflow cosh.

    Examples
    --------
    >>> ConstantPotential(4.0).u0
    4.0
    """

    u0: float
    kind = "constant_potential"

    def __post_init__(self):
        u0 = V.real("potential u0", self.u0, low=-V.MAX_POTENTIAL, high=V.MAX_POTENTIAL,
                    hint="cosh(u0) overflows beyond ~710; potentials above a few tens "
                         "of kT/e are not physical")
        object.__setattr__(self, "u0", u0)

    @property
    def value(self) -> float:
        """The number that defines the condition: u0."""
        return self.u0

    @property
    def isolated_potential(self) -> float:
        """Surface potential of an isolated plate: u0 itself."""
        return self.u0


@dataclass(frozen=True)
class ConstantCharge(Surface):
    """Plate faces carrying the dimensionless charge s = z e sigma lambda_D / (eps kT).

    Each face obeys -du/dn = s with n pointing into the fluid; no field enters the plate.
    Forces depend only on |s|. |s| up to 1e150 is accepted (the isolated-plate potential
    2 asinh(s/2) then stays below 700, where cosh is finite).

    Examples
    --------
    >>> round(ConstantCharge(2.0).isolated_potential, 6)
    1.762747
    """

    s: float
    kind = "constant_charge"

    def __post_init__(self):
        # Grahame: an isolated plate with charge s has u0 = 2 asinh(s/2); cosh(u0) must
        # stay finite, so |s| < 2 sinh(350).
        s = V.real("charge s", self.s, low=-1e150, high=1e150,
                   hint="the surface potential 2 asinh(s/2) must keep cosh finite")
        object.__setattr__(self, "s", s)

    @property
    def isolated_potential(self) -> float:
        """Surface potential of an isolated plate with this charge, 2 asinh(s/2)
        (Grahame); plates closer together reach higher potentials."""
        return 2.0 * math.asinh(0.5 * self.s)

    @property
    def value(self) -> float:
        """The number that defines the condition: s."""
        return self.s

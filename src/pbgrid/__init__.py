"""pbgrid: Poisson-Boltzmann double-layer forces between finite clay platelets."""

from importlib.metadata import PackageNotFoundError, version as _version

from .errors import ConvergenceError
from .force import ContourForce, Force, contour_force, midplane_force
from .geometry import ConstantCharge, ConstantPotential, PlatePair
from .refine import compute_force
from .solver import Solution, solve
from .units import Electrolyte
from .interpolate import ForceTable, load_table
from .dem import DEMForceModel

try:
    __version__ = _version("pbgrid")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

__all__ = [
    "PlatePair", "ConstantPotential", "ConstantCharge",
    "solve", "Solution", "ConvergenceError",
    "midplane_force", "contour_force", "compute_force", "Force", "ContourForce",
    "Electrolyte",
    "load_table", "ForceTable", "DEMForceModel",
    "__version__",
]

"""pbgrid: Poisson-Boltzmann double-layer forces between finite clay platelets."""

from importlib.metadata import PackageNotFoundError, version as _version

from .errors import ConvergenceError
from .geometry import ConstantCharge, ConstantPotential, PlatePair
from .solver import Solution, solve

try:
    __version__ = _version("pbgrid")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

__all__ = [
    "PlatePair", "ConstantPotential", "ConstantCharge",
    "solve", "Solution", "ConvergenceError",
    "__version__",
]

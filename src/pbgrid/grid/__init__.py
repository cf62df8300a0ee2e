"""Grid hierarchy with the plate embedded on every level.

- `coordinates`: grid lines graded towards the plate, and their refinement;
- `crop`: the box cropped above the plates, and the potential on its frame;
- `cuts`: where grid edges meet the plate;
- `level`: the `Level` record and what both stencils share;
- `dirichlet`, `neumann`: the constant-potential and constant-charge stencils;
- `couplings`: the extra couplings that make the constant-charge boundary second order;
- `hierarchy`: `build_levels`, the finest-first list of levels.
"""

from .coordinates import Coordinates, coarsest_spacing_limit, corner_graded, make_coordinates
from .crop import crop_boundary, crop_height
from .dirichlet import build_level
from .hierarchy import build_levels
from .level import ChargeData, ExtraCouplings, Level, NeumannArms
from .neumann import build_charge_level

__all__ = ["Level", "ChargeData", "NeumannArms", "ExtraCouplings", "Coordinates",
           "make_coordinates", "coarsest_spacing_limit", "corner_graded", "build_levels",
           "build_level", "build_charge_level", "crop_height", "crop_boundary"]

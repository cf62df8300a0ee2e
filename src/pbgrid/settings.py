"""The numerics settings record: every constant that changes a computed force.

A table file stores this record (`Numerics.as_dict`) and its `version`, so that each of its
entries can be reproduced, and a resumed build can refuse a journal written under other
settings. Change a value here and the version must change with it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

__all__ = ["Numerics", "NUMERICS"]


@dataclass(frozen=True)
class Numerics:
    """Constants of the grids, the solver and the force ladder (dimensionless units)."""

    version: str = "1"
    # Grid: outer boundary distance, grading of lines towards the plate and beyond it.
    margin: float = 7.0
    on_plate: float = 1e-7
    grading: float = 1.0
    far_start: float = 2.0
    far_factor: float = 4.0
    corner_length: float = 0.25
    corner_grading: float = 4.0
    ghost_width: float = 0.25
    end_window: int = 8
    charge_window: float = 1.0
    charge_end_window: int = 16
    tip_radius: float = 1.0
    tip_annulus: float = 0.25
    tip_fit: int = 3
    tip_fit_min: int = 20
    fit_min: int = 8
    fit_corner: float = 2.0
    # Multigrid.
    coarse_reduction: float = 1e-6
    coarse_sweeps: int = 5000
    end_sweeps: int = 16
    extra_sweeps: int = 1
    band_sweeps: int = 10
    band_width: int = 2
    fmg_band_sweeps: int = 50
    line_anisotropy: float = 1.5
    acceleration_depth: int = 2
    # Force ladder (compute_force).
    ladder_rtol: float = 1e-5
    estimate_floor: float = 0.02
    max_unknowns: int = 16_000_000

    def as_dict(self) -> dict:
        """The record as plain JSON-serialisable values."""
        return asdict(self)

    @property
    def fingerprint(self) -> str:
        """A short hash of the whole record, for journals and file attributes."""
        text = json.dumps(self.as_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


NUMERICS = Numerics()

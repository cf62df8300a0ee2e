"""The hierarchy: a finest-first list of levels, each with the plate rediscretised on it."""

from __future__ import annotations

from ..geometry import PlatePair
from ..settings import NUMERICS
from .coordinates import Coordinates, make_coordinates
from .crop import crop_boundary
from .dirichlet import build_level
from .level import Level
from .neumann import build_charge_level

__all__ = ["build_levels"]


def build_levels(pair: PlatePair, plate_value, spacing, margin: float = NUMERICS.margin,
                 outer_value=None, fine: float | None = None, charge=None,
                 count: int | None = None) -> list[Level]:
    """Finest-first list of levels, each with the plate rediscretised on it.

    ``spacing``: a nominal spacing (see `make_coordinates`) or a `Coordinates`. With
    ``charge`` (a number or callable s(x, y, nx, ny)) the plate is a Neumann boundary
    carrying that charge (`build_charge_level`) and ``plate_value`` is only the guess
    held on its nodes; otherwise ``plate_value`` (a number or callable g(x, y)) is its
    potential (`build_level`). On a cropped box (`Coordinates.cropped`) the frame holds
    `pbgrid.grid.crop.crop_boundary` of the isolated plate's potential ``plate_value``
    unless ``outer_value`` is given. ``count`` builds only the finest ``count`` levels
    (default all: a nested ladder adds one level on top of those it has).

    Examples
    --------
    >>> import pbgrid
    >>> levels = build_levels(pbgrid.PlatePair(2.0, 1.0), 2.0, 0.125)
    >>> [lev.h for lev in levels]
    [0.125, 0.25, 0.5, 1.0]
    """
    c = spacing if isinstance(spacing, Coordinates) else make_coordinates(
        pair, spacing, margin, fine, neumann=charge is not None)
    if c.cropped and outer_value is None:
        outer_value = crop_boundary(pair, plate_value, float(c.y[-1]))
    levels = c.coarsenings + 1 if count is None else min(int(count), c.coarsenings + 1)
    grids = [(c.x[::2 ** m], c.y[::2 ** m], c.h * 2 ** m) for m in range(levels)]
    if charge is not None:
        return [build_charge_level(pair, x, y, h, charge, plate_value, outer_value)
                for x, y, h in grids]
    return [build_level(pair, x, y, h, plate_value, outer_value) for x, y, h in grids]

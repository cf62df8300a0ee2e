"""The constant-potential stencil: a Dirichlet embedded boundary (Shortley-Weller).

Where an edge from node P to a neighbour crosses the plate at distance t*h, the arm
length t*h is used in the three-point formula with unequal arms and the plate value moves
into b; the formula is exact for quadratics in each direction
(tests/test_grid.py::test_shortley_weller_exact_for_quadratics).
"""

from __future__ import annotations

import numpy as np

from .._kernels.assembly import shortley_weller
from ..geometry import PlatePair
from .cuts import cut_fractions, on_plate
from .level import Frame, Level, relaxation_windows

__all__ = ["build_level"]


def build_level(pair: PlatePair, x: np.ndarray, y: np.ndarray, h: float, plate_value,
                outer_value=None) -> Level:
    """Rediscretise the operator on the tensor grid ``x`` x ``y`` (nominal spacing h).

    ``plate_value`` is the Dirichlet value on the plate: a number, or a callable g(x, y)
    of arrays (used by manufactured-solution tests). ``outer_value`` is a callable for
    the far boundary, default 0.
    """
    for name, c in (("x", x), ("y", y)):
        # A repeated line would be an arm of length 0: inf coefficients, not a stencil.
        if np.size(c) < 2 or not np.all(np.diff(c) > 0.0):
            raise ValueError(f"build_level: {name} must be 2 or more strictly increasing "
                             f"coordinates; got {np.size(c)} values, not all increasing")
    t, _ = cut_fractions(pair, x, y, faces=False)
    g = plate_value if callable(plate_value) else None
    frame = Frame.build(x, y, h, on_plate(pair, x, y), g if g is not None else (
        lambda xx, yy: np.full(np.shape(xx), float(plate_value))), outer_value)
    # The mirror image of the north arm on the mid-plane row.
    t["S"][:, 0] = t["N"][:, 0]
    lengths = [frame.lengths[d].ravel() for d in "EWNS"]
    if g is None:
        plate = np.full((4, 1, 1), float(plate_value))
    else:
        # The plate's value where each arm is cut, at the cut.
        plate = np.zeros((4, x.size, y.size))
        for k, (d, (sx, sy)) in enumerate(zip("EWNS", ((1, 0), (-1, 0), (0, 1), (0, -1)))):
            arm = t[d] * frame.lengths[d]
            i, j = np.nonzero(t[d] < 1.0)
            plate[k, i, j] = g(x[i] + sx * arm[i, j], y[j] + sy * arm[i, j])
    c = {d: np.empty(frame.fixed.shape) for d in "EWNS"}
    cC, b = np.empty(frame.fixed.shape), np.empty(frame.fixed.shape)
    shortley_weller(t["E"], t["W"], t["N"], t["S"], *lengths, frame.fixed, frame.active,
                    plate, c["E"], c["W"], c["N"], c["S"], cC, b)
    return frame.level(c, cC, b, t, relaxation_windows(pair, x, y, h))

"""The constant-potential stencil: a Dirichlet embedded boundary (Shortley-Weller).

Where an edge from node P to a neighbour crosses the plate at distance t*h, the arm
length t*h is used in the three-point formula with unequal arms and the plate value moves
into b; the formula is exact for quadratics in each direction
(tests/test_grid.py::test_shortley_weller_exact_for_quadratics).
"""

from __future__ import annotations

import numpy as np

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
    g = plate_value if callable(plate_value) else (
        lambda xx, yy: np.full(np.shape(xx), float(plate_value)))
    t, _ = cut_fractions(pair, x, y)
    frame = Frame.build(x, y, h, on_plate(pair, x, y), g, outer_value)
    # The mirror image of the north arm on the mid-plane row.
    t["S"][:, 0] = t["N"][:, 0]
    arm = {d: t[d] * frame.lengths[d] for d in "EWNS"}
    hE, hW, hN, hS = arm["E"], arm["W"], arm["N"], arm["S"]
    c = {"E": 2.0 / (hE * (hE + hW)), "W": 2.0 / (hW * (hE + hW)),
         "N": 2.0 / (hN * (hN + hS)), "S": 2.0 / (hS * (hN + hS))}
    cC = c["E"] + c["W"] + c["N"] + c["S"]
    # Mid-plane: u_S = u_N, so the south weight joins the north one.
    c["N"][:, 0] += c["S"][:, 0]
    c["S"][:, 0] = 0.0
    b = np.zeros(cC.shape)
    for d, step in (("E", (1, 0)), ("W", (-1, 0)), ("N", (0, 1)), ("S", (0, -1))):
        # Value behind each arm: the plate where the arm is cut, else the neighbour's
        # fixed value if that neighbour is not an unknown.
        shift = (-step[0], -step[1])
        nb_fixed = np.roll(frame.fixed, shift, axis=(0, 1))
        nb_active = np.roll(frame.active, shift, axis=(0, 1)).astype(bool)
        cut = t[d] < 1.0
        to_b = cut | ~nb_active
        value = nb_fixed.copy()
        i, j = np.nonzero(cut)
        value[i, j] = g(x[i] + step[0] * arm[d][i, j], y[j] + step[1] * arm[d][i, j])
        b += np.where(to_b, c[d] * value, 0.0)
        c[d][to_b] = 0.0
    return frame.level(c, cC, b, t, relaxation_windows(pair, x, y, h))

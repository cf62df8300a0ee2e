"""Numba kernel that assembles the constant-potential stencil of one level.

`pbgrid.grid.dirichlet.build_level` describes the discretisation; this is its arithmetic,
node by node, in the order the array formulation used (each coefficient, then their sum,
then the mid-plane fold, then the plate and fixed neighbours moved into b, east, west,
north, south), so the coefficients are the same to the bit
(tests/test_grid.py::test_stencil_kernel_matches_the_array_formulation). As arrays it
was a dozen temporaries of the grid's size for a handful of operations per node, and
building the levels took an eighth of a small constant-potential force.
"""

from __future__ import annotations

from ._config import inline, njit


@inline
def _arm(total, coefficient, t, neighbour_active, neighbour_fixed, plate):
    """(b so far, the arm's coefficient) after one arm: a cut arm or a fixed neighbour
    moves its term into b."""
    cut = t < 1.0
    if cut or neighbour_active == 0:
        value = plate if cut else neighbour_fixed
        return total + coefficient * value, 0.0
    # Adding 0.0, as the array formulation did (it can turn -0.0 into 0.0).
    return total + 0.0, coefficient


@njit
def shortley_weller(tE, tW, tN, tS, lenE, lenW, lenN, lenS, fixed, active, plate, cE, cW,
                    cN, cS, cC, b):
    """Fill cE, cW, cN, cS, cC and b at every node from the cut fractions t (of the arm
    lengths lenE/lenW along x, lenN/lenS along y), the fixed values and the active mask.

    ``plate[k, i, j]`` (k = 0..3 for E, W, N, S) is the plate's value where that arm is
    cut; an array of shape (4, 1, 1) stands for one value per arm everywhere. Where an
    arm is cut or its neighbour is not an unknown, the neighbour's term moves into b and
    its coefficient becomes 0. Neighbours are taken cyclically, as np.roll does: at the
    box's left, right and top edges, whose nodes are fixed and are overwritten by
    `pbgrid.grid.level.Frame.level`, and below the mid-plane row, whose south arm has
    coefficient 0 by then (adding 0 times the top row's value to b).
    """
    nx, ny = fixed.shape
    one = plate.shape[1] == 1 and plate.shape[2] == 1
    for i in range(nx):
        e = i + 1 if i + 1 < nx else 0
        w = i - 1 if i > 0 else nx - 1
        for j in range(ny):
            n = j + 1 if j + 1 < ny else 0
            s = j - 1 if j > 0 else ny - 1
            pi, pj = (0, 0) if one else (i, j)
            aE = tE[i, j] * lenE[i]
            aW = tW[i, j] * lenW[i]
            aN = tN[i, j] * lenN[j]
            aS = tS[i, j] * lenS[j]
            ce = 2.0 / (aE * (aE + aW))
            cw = 2.0 / (aW * (aE + aW))
            cn = 2.0 / (aN * (aN + aS))
            cs = 2.0 / (aS * (aN + aS))
            cC[i, j] = ce + cw + cn + cs
            if j == 0:
                # The mirror node equals the north one: the south weight joins it.
                cn = cn + cs
                cs = 0.0
            total, cE[i, j] = _arm(0.0, ce, tE[i, j], active[e, j], fixed[e, j],
                                   plate[0, pi, pj])
            total, cW[i, j] = _arm(total, cw, tW[i, j], active[w, j], fixed[w, j],
                                   plate[1, pi, pj])
            total, cN[i, j] = _arm(total, cn, tN[i, j], active[i, n], fixed[i, n],
                                   plate[2, pi, pj])
            total, cS[i, j] = _arm(total, cs, tS[i, j], active[i, s], fixed[i, s],
                                   plate[3, pi, pj])
            b[i, j] = total

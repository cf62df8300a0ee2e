"""Cropping the box above inclined plates: what the mid-plane force can feel.

The mid-plane traction depends on the potential near the mid-plane. A plate part at
height Y above it changes that potential by about exp(-Y), and with the cut part's
Gouy-Chapman potential on the cropped box's frame the force moves by about exp(-2 Y).
The tests solve on one grid and on the same grid lines cut at a height, so that the
difference is the crop's alone (not a change of the discretisation).
"""

import math

import numpy as np
import pytest

import pbgrid
from pbgrid.grid import Coordinates, crop_boundary, crop_height, make_coordinates


def cropped_lines(coords, height):
    """``coords`` with the y lines above ``height`` removed (at a multigrid-compatible
    count), flagged as cropped."""
    block = 2 ** coords.coarsenings
    j = int(math.ceil(np.searchsorted(coords.y, height) / block) * block)
    assert j < coords.y.size - 1, "the plate does not reach above the crop"
    return Coordinates(coords.x, coords.y[:j + 1], coords.h, coords.coarsenings,
                       top=float(height))


def forces(pair, surface, h, distances):
    coords = make_coordinates(pair, h, neumann=surface.kind == "constant_charge")
    full = pbgrid.midplane_force(pbgrid.solve(pair, surface, spacing=coords, rtol=1e-7)).total
    out = []
    for d in distances:
        c = cropped_lines(coords, pair.gap / 2.0 + d)
        sol = pbgrid.solve(pair, surface, spacing=c, rtol=1e-7)
        out.append(pbgrid.midplane_force(sol).total)
    return full, np.array(out)


def test_crop_of_a_large_gap_decays_like_exp_minus_two_y():
    """A plate standing up over a large gap (where the mid-plane force is smallest and
    the cut part matters most): 3 and 5 Debye lengths above the near end."""
    pair, surface = pbgrid.PlatePair(20.0, 8.0, 90.0), pbgrid.ConstantPotential(4.0)
    full, cropped = forces(pair, surface, 0.25, (3.0, 5.0))
    error = np.abs(cropped - full) / full
    assert error[1] < 1e-4
    assert error[1] < error[0] / 20.0


@pytest.mark.slow
@pytest.mark.parametrize("pair, surface", [
    (pbgrid.PlatePair(11.3, 0.124, 178.0), pbgrid.ConstantPotential(5.0)),
    (pbgrid.PlatePair(20.0, 8.0, 90.0), pbgrid.ConstantPotential(4.0)),
    (pbgrid.PlatePair(23.2, 1.48, 89.8), pbgrid.ConstantCharge(9.15)),
    (pbgrid.PlatePair(14.1, 0.108, 162.0, 0.63), pbgrid.ConstantCharge(0.85)),
])
@pytest.mark.reference
def test_crop_moves_the_force_less_than_the_accuracy(pair, surface):
    """Cropping 5 Debye lengths above the near end moves F by less than a tenth of the
    default accuracy (1e-4), and 3 and 5 lengths differ by the expected decay (the error
    falls by more than a factor 20 over the two lengths: exp(-2 Y) gives 55)."""
    full, cropped = forces(pair, surface, 0.125, (3.0, 5.0))
    error = np.abs(cropped - full) / full
    assert error[1] < 1e-4
    assert error[1] < error[0] / 20.0 or error[0] < 1e-6


def test_crop_height_only_when_the_plate_reaches_above_it():
    assert crop_height(pbgrid.PlatePair(10.0, 1.0, 0.0), 5.0) is None
    assert crop_height(pbgrid.PlatePair(10.0, 1.0, 90.0), 5.0) == pytest.approx(5.5)


def test_cropped_coordinates_end_at_the_crop():
    pair = pbgrid.PlatePair(20.0, 1.0, 120.0)
    full = make_coordinates(pair, 0.25)
    cut = make_coordinates(pair, 0.25, top=5.5)
    assert cut.cropped and not full.cropped
    assert 5.5 <= cut.y[-1] < 5.5 + 2 ** cut.coarsenings * 0.25
    assert cut.nodes < full.nodes / 3
    # Refinement keeps the crop.
    assert cut.refined().cropped and cut.refined().y[-1] == cut.y[-1]


def test_crop_boundary_is_gouy_chapman_where_the_plate_was_cut():
    """On the top row next to the plate the frame holds the isolated plate's potential;
    far from the cut part, and where the plate inside the box is nearer, it is 0."""
    pair = pbgrid.PlatePair(20.0, 1.0, 180.0)        # plate 1 runs straight up x = 0
    g = crop_boundary(pair, 4.0, top=6.0)
    d = np.array([0.5, 1.0, 3.0])
    expected = 4.0 * np.arctanh(math.tanh(1.0) * np.exp(-d))
    np.testing.assert_allclose(g(d, np.full(3, 6.0)), expected, rtol=1e-12)
    # Beside the part inside the box (the near end is at y = 0.5): u = 0 as uncropped.
    np.testing.assert_array_equal(g(np.array([-7.0]), np.array([1.0])), [0.0])

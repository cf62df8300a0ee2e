"""The weak-overlap force: the representation formula, its kernel, and the switch."""

import json
import math
import tracemalloc

import numpy as np
import pytest
from scipy import special

import pbgrid
import pbgrid.budget
from pbgrid import farfield as FF
from pbgrid import gallery
from pbgrid._kernels import _reference as R
from pbgrid._kernels.farfield import midplane_field
from pbgrid.settings import NUMERICS


def source_field(src, q):
    """K0(|r - src|) / (2 pi), a solution of laplacian - 1 = 0 away from src, and its
    gradient."""
    d = q - src
    r = np.hypot(*d.T)
    return special.k0(r) / (2 * np.pi), -(special.k1(r) / (2 * np.pi) / r)[:, None] * d


def plate_frame(length, thickness=0.0):
    corners = pbgrid.PlatePair(length, 1.0, 0.0, thickness).corners
    return corners - corners[0]


@pytest.mark.parametrize("thickness", [0.0, 0.6])
def test_offset_contour_has_the_right_length(thickness):
    pts, normals, w = FF._offset_contour(plate_frame(10.0, thickness), 5.0)
    assert w.sum() == pytest.approx(2 * 10 + 2 * thickness + 2 * math.pi * 5, rel=1e-13)
    np.testing.assert_allclose(np.hypot(*normals.T), 1.0, rtol=1e-14)
    # Every node is at distance 5 from the plate, its normal pointing away from it.
    corners = plate_frame(10.0, thickness)
    dist = FF._distance_to_plate(pts, corners)
    np.testing.assert_allclose(dist, 5.0, rtol=1e-12)
    outward = FF._distance_to_plate(pts + 1e-3 * normals, corners)
    assert np.all(outward > dist)


@pytest.mark.parametrize("gap, angle", [(14.0, 0.0), (14.0, 60.0), (30.0, 90.0),
                                        (200.0, 30.0)])
@pytest.mark.parametrize("thickness", [0.0, 0.6])
@pytest.mark.slow
@pytest.mark.reference
def test_representation_reproduces_an_exterior_solution(gap, angle, thickness):
    """A field with its source inside the contour is reproduced on the mid-plane (the
    osmotic and Maxwell integrals to 1e-10); one with its source outside contributes
    nothing, which is why the isolated plate may be solved as a pair."""
    corners = plate_frame(10.0, thickness)
    pts, normals, w = FF._offset_contour(corners, 5.0)
    x, wx, e, offset, _ = FF._midplane_nodes(gap, angle, corners)
    r = offset + x[:, None] * e
    for src in (np.array([3.0, 0.5]), np.array([9.9, -0.2])):
        phi, grad = source_field(src, pts)
        samples = FF.ContourSamples(pts, normals, w, phi, (grad * normals).sum(1), 0.1, 0)
        log_scale, osm, mx, _ = FF._midplane_moments(samples, x, wx, e, offset)
        exact_phi, exact_grad = source_field(src, r)
        assert math.exp(log_scale) * osm == pytest.approx((4 * exact_phi**2) @ wx, rel=1e-10)
        assert math.exp(log_scale) * mx == pytest.approx((4 * (exact_grad @ e) ** 2) @ wx,
                                                         rel=1e-10)
    outside = np.array([5.0, -12.0 - thickness])
    phi, grad = source_field(outside, pts)
    samples = FF.ContourSamples(pts, normals, w, phi, (grad * normals).sum(1), 0.1, 0)
    x, wx, e, offset, _ = FF._midplane_nodes(30.0, angle, corners)
    log_scale, osm, _, _ = FF._midplane_moments(samples, x, wx, e, offset)
    exact_phi, _ = source_field(outside, offset + x[:, None] * e)
    assert math.exp(log_scale) * osm < 1e-20 * ((4 * exact_phi**2) @ wx)


def test_kernel_matches_its_twin():
    rng = np.random.default_rng(3)
    pts, normals, w = FF._offset_contour(plate_frame(4.0), 3.0)
    rx, ry = rng.uniform(-5, 10, 40), rng.uniform(-30, -5, 40)
    phi, dphi = rng.standard_normal(len(w)), rng.standard_normal(len(w))
    e = (math.cos(0.3), -math.sin(0.3))
    out_phi, out_dphi = np.empty(40), np.empty(40)
    midplane_field(rx, ry, e[0], e[1], pts[:, 0].copy(), pts[:, 1].copy(),
                   normals[:, 0].copy(), normals[:, 1].copy(), w, phi, dphi, 1.5,
                   FF._TABLE_K0, FF._TABLE_K1, out_phi, out_dphi)
    ref_phi, ref_dphi = R.midplane_field(rx, ry, e[0], e[1], pts[:, 0], pts[:, 1],
                                         normals[:, 0], normals[:, 1], w, phi, dphi, 1.5)
    np.testing.assert_allclose(out_phi, ref_phi, rtol=1e-9, atol=1e-9 * abs(ref_phi).max())
    np.testing.assert_allclose(out_dphi, ref_dphi, rtol=1e-9, atol=1e-9 * abs(ref_dphi).max())


@pytest.mark.parametrize("u0", [0.5, 1.0, 2.0, 4.0, 8.0, 20.0, 700.0])
def test_superposition_error_bounds_the_exact_1d_error(u0):
    """(2 + 4 t^2 D) exp(-D), t = tanh(u0/4), bounds the relative error of the
    superposition pressure 64 t^2 exp(-D) against the exact 1D pressure at every gap from
    3 on; the fitted leading term (2 + t^2 (4 D - 10)) exp(-D) matches it to 5 % from
    gap 10 on (so the bound is not loose)."""
    t2 = math.tanh(u0 / 4) ** 2
    for gap in (3.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 30.0):
        exact = gallery.parallel_plates_pressure(gap, u0)
        error = abs(64 * t2 * math.exp(-gap) / exact - 1)
        assert error <= FF.superposition_error(gap, pbgrid.ConstantPotential(u0))
        if gap >= 10:
            assert error == pytest.approx((2 + t2 * (4 * gap - 10)) * math.exp(-gap),
                                          rel=0.05)


@pytest.mark.parametrize("s", [0.1, 1.0, 5.0, 60.0, 1000.0])
def test_superposition_error_bounds_constant_charge(s):
    surface = pbgrid.ConstantCharge(s)
    t2 = math.tanh(surface.isolated_potential / 4) ** 2
    for gap in (3.0, 6.0, 10.0, 15.0, 20.0, 30.0):
        exact = gallery.parallel_plates_pressure_charge(gap, s)
        assert abs(64 * t2 * math.exp(-gap) / exact - 1) <= FF.superposition_error(gap, surface)


def test_switch_gap_grows_with_the_accuracy_asked():
    u = pbgrid.ConstantPotential(4.0)
    gaps = [FF.switch_gap(u, a) for a in (1e-2, 1e-3, 1e-4, 1e-6)]
    assert gaps == sorted(gaps) and 11.0 < gaps[1] < 13.0
    for a, gap in zip((1e-2, 1e-3, 1e-4, 1e-6), gaps):
        assert FF.superposition_error(gap, u) <= a / NUMERICS.far_safety * (1 + 1e-9)
        assert gap >= 2 * (FF.contour_distance(u, a) + NUMERICS.far_contour_clearance)


def test_far_apart_is_zero_at_once():
    """Gap 1e6: exactly zero (exp(-1e6) underflows), no grid and no solve (the time is
    benchmarks/limits/rows.py's to print, not a test's to assert)."""
    tracemalloc.start()
    f = pbgrid.compute_force(pbgrid.PlatePair(10.0, 1e6), pbgrid.ConstantPotential(4.0))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert f.total == 0.0 and f.error_estimate == 0.0 and f.moment == 0.0
    assert f.unknowns == 0 and peak < 1e6


def test_far_field_budget_names_the_length():
    """A plate too long for the isolated-plate grids is refused before any grid."""
    tracemalloc.start()
    with pytest.raises(pbgrid.budget.BudgetError, match="length = 1e\\+06 needs .* isolated"):
        pbgrid.compute_force(pbgrid.PlatePair(1e6, 50.0), pbgrid.ConstantPotential(4.0))
    assert tracemalloc.get_traced_memory()[1] < 20e6
    tracemalloc.stop()


def test_far_force_refuses_a_gap_inside_its_contour():
    with pytest.raises(ValueError, match="gap = 5 is too small for the far-field force"):
        FF.far_force(pbgrid.PlatePair(4.0, 5.0), pbgrid.ConstantPotential(4.0))


@pytest.mark.slow
def test_long_plates_far_apart_approach_the_superposed_1d_pressure():
    """(F(L 32) - F(L 16)) / 16 is the pressure far from the ends: 64 tanh^2(u0/4) exp(-D)
    (the superposition limit) within the estimates. The plates must be long against the
    mid-plane profile's reach from an end, about sqrt(2 (D/2) ln(1/accuracy))."""
    u0, gap, acc = 4.0, 11.0, 1e-2
    surface = pbgrid.ConstantPotential(u0)
    short = FF.far_force(pbgrid.PlatePair(16.0, gap), surface, accuracy=acc, cache=False)
    long = FF.far_force(pbgrid.PlatePair(32.0, gap), surface, accuracy=acc, cache=False)
    per_length = (long.total - short.total) / 16.0
    exact = 64 * math.tanh(u0 / 4) ** 2 * math.exp(-gap)
    estimate = (short.error_estimate + long.error_estimate) / (long.total - short.total)
    assert abs(per_length / exact - 1) <= estimate
    assert short.x_center == pytest.approx(8.0, abs=1e-9)


@pytest.mark.slow
def test_compute_force_hands_over_at_the_switch_gap():
    pair, surface = pbgrid.PlatePair(2.0, 40.0, 30.0), pbgrid.ConstantPotential(2.0)
    f = pbgrid.compute_force(pair, surface, accuracy=1e-2)
    g = FF.far_force(pair, surface, accuracy=1e-2)
    assert f.total == g.total and f.error_estimate <= 1e-2 * f.total
    # The mid-plane traction at gap 40 is ~exp(-40): the force is finite and positive,
    # with an osmotic part (no cancellation).
    assert 0 < f.osmotic < f.total < 1e-15
    assert 0 < f.x_center < pair.centroid[0]


@pytest.mark.slow
@pytest.mark.parametrize("L, angle, surface", [
    (10.0, 30.0, pbgrid.ConstantPotential(4.0)),
    (2.0, 90.0, pbgrid.ConstantPotential(8.0)),
    (4.0, 0.0, pbgrid.ConstantCharge(5.0)),
])
def test_switch_is_seamless(L, angle, surface):
    """At the switch gap the far-field force and the full solve of the pair agree within
    the sum of their estimates (both at the default accuracy)."""
    gap = math.ceil(FF.switch_gap(surface, 1e-3))
    pair = pbgrid.PlatePair(L, gap, angle)
    far = FF.far_force(pair, surface)
    full = pbgrid.compute_force(pair, surface, far_field=False)
    assert abs(far.total - full.total) <= far.error_estimate + full.error_estimate
    assert far.error_estimate <= 1e-3 * far.total


@pytest.mark.slow
@pytest.mark.parametrize("gap", [11.0, 13.0, 16.0, 20.0])
@pytest.mark.reference
def test_far_field_agrees_with_full_solves_from_gap_11_to_20(gap):
    """Below, at and beyond the switch gap (12.7 here) the far field and the full solve of
    the pair agree within the sum of their estimates; the far field's includes the
    superposition's own error, which is what makes it honest below the switch. (Below
    gap 10 the mid-plane would cross the contour: there only the pair is solved, and
    benchmarks/limits/superposition.py measures how far superposition is off.) The pair's
    box grows with the gap so that it does not cut the mid-plane profile."""
    pair, surface = pbgrid.PlatePair(4.0, gap), pbgrid.ConstantPotential(4.0)
    far = FF.far_force(pair, surface)
    full = pbgrid.compute_force(pair, surface, far_field=False, margin=7.0 + gap / 4.0,
                                atol=0.0)      # a relative target, for forces below atol
    assert abs(far.total - full.total) <= far.error_estimate + full.error_estimate
    assert full.error_estimate <= 1e-3 * full.total
    if gap >= FF.switch_gap(surface, 1e-3):
        assert far.error_estimate <= 1e-3 * far.total


def test_command_line_far_apart(capsys):
    from pbgrid.cli import main
    assert main(["force", "--length", "10", "--gap", "1e6", "--potential", "4"]) == 0
    out = capsys.readouterr().out
    assert "none: from gap 800 on" in out
    assert main(["force", "--length", "10", "--gap", "1e6", "--potential", "4", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["F_total"] == 0.0 and record["moment"] == 0.0 and record["unknowns"] == 0

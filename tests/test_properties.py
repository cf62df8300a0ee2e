"""Property tests over the valid range: invariants that a silently wrong number breaks.

Slow (compute_force on every sample; the seven take about three minutes on two idle
cores, so CI's slow step runs them); a few dozen samples per property, drawn by
hypothesis inside the ranges the documentation states. Comparisons allow for both
results' error estimates, so a property fails only when an answer is wrong by more
than it claims.
"""

import math

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

import pbgrid  # noqa: E402
from pbgrid import farfield  # noqa: E402
from pbgrid.grid import crop_height  # noqa: E402
from pbgrid.refine import crop_distance  # noqa: E402

pytestmark = pytest.mark.slow

# Each sample solves a few ladders; keep the accuracy loose so that a few dozen samples
# take minutes, and the plates short.
ACCURACY = 1e-2
SETTINGS = settings(max_examples=12, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

lengths = st.floats(1.0, 12.0)
gaps = st.floats(0.2, 6.0)
angles = st.floats(0.0, 90.0)
potentials = st.floats(0.5, 10.0)     # the stated range |u0| <= 10


def force(length, gap, angle, u0, **kw):
    return pbgrid.compute_force(pbgrid.PlatePair(length, gap, angle),
                                pbgrid.ConstantPotential(u0), accuracy=ACCURACY, **kw)


def apart(a, b):
    """a - b beyond both error estimates (positive when a is surely larger)."""
    return a.total - b.total - (a.error_estimate + b.error_estimate)


@SETTINGS
@given(lengths, gaps, st.floats(1.2, 3.0), angles, potentials)
def test_force_falls_with_the_gap(length, gap, factor, angle, u0):
    near, far = force(length, gap, angle, u0), force(length, gap * factor, angle, u0)
    assert apart(near, far) > 0


@SETTINGS
@given(lengths, gaps, angles, st.floats(0.5, 5.0), st.floats(1.2, 2.0))
def test_force_grows_with_the_potential(length, gap, angle, u0, factor):
    low, high = force(length, gap, angle, u0), force(length, gap, angle, u0 * factor)
    assert apart(high, low) > 0


@SETTINGS
@given(lengths, gaps, angles, potentials)
def test_line_of_action_lies_on_the_plate(length, gap, angle, u0):
    f = force(length, gap, angle, u0)
    end = length * math.cos(math.radians(angle) / 2)
    assert 0.0 <= f.x_center <= end
    # (The moment is defined from the line of action; test_force.py checks it against the
    # contour integral's.)


@SETTINGS
@given(lengths, gaps, angles, potentials)
def test_force_is_even_in_the_potential(length, gap, angle, u0):
    plus, minus = force(length, gap, angle, u0), force(length, gap, angle, -u0)
    assert minus.total == pytest.approx(plus.total, rel=1e-9)
    assert minus.x_center == pytest.approx(plus.x_center, rel=1e-9)


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(2.0, 10.0), angles, potentials)
def test_continuous_across_the_far_field_switch(length, angle, u0):
    """At the switch gap the far-field force and the full solve of the pair agree within
    their estimates: the hand-over is seamless."""
    surface = pbgrid.ConstantPotential(u0)
    gap = farfield.switch_gap(surface, ACCURACY) + 0.01
    pair = pbgrid.PlatePair(length, gap, angle)
    far = pbgrid.compute_force(pair, surface, accuracy=ACCURACY)
    full = pbgrid.compute_force(pair, surface, accuracy=ACCURACY, far_field=False)
    assert abs(far.total - full.total) <= far.error_estimate + full.error_estimate


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(2.0, 10.0), angles, potentials, st.floats(1.05, 4.0))
def test_far_field_falls_with_the_gap(length, angle, u0, factor):
    surface = pbgrid.ConstantPotential(u0)
    gap = farfield.switch_gap(surface, ACCURACY)
    near = pbgrid.compute_force(pbgrid.PlatePair(length, gap, angle), surface,
                                accuracy=ACCURACY)
    far = pbgrid.compute_force(pbgrid.PlatePair(length, gap * factor, angle), surface,
                               accuracy=ACCURACY)
    assert apart(near, far) > 0
    assert 0.0 <= far.x_center <= length * math.cos(math.radians(angle) / 2)


@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(1.0, 4.0), st.floats(0.5, 4.0), angles, st.floats(0.5, 80.0),
       st.floats(1.2, 1.25))
def test_constant_charge_force_grows_with_the_charge_and_is_even(length, gap, angle, s,
                                                                 factor):
    """Constant charge over the stated range |s| <= 100: more charge, more force, and the
    sign of the charge does not matter."""
    pair = pbgrid.PlatePair(length, gap, angle)

    def charged(value):
        return pbgrid.compute_force(pair, pbgrid.ConstantCharge(value), accuracy=ACCURACY)

    low, high, minus = charged(s), charged(s * factor), charged(-s)
    assert apart(high, low) > 0
    assert minus.total == pytest.approx(low.total, rel=1e-9)


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(11.0, 25.0), st.floats(0.3, 4.0), st.floats(60.0, 150.0), potentials)
def test_continuous_across_the_crop(length, gap, angle, u0):
    """Inclined plates long enough to reach above the crop height (L sin(angle / 2) > 5):
    the cropped box and the whole box give the same force within their estimates."""
    pair = pbgrid.PlatePair(length, gap, angle)
    assert crop_height(pair, crop_distance(ACCURACY)) is not None
    cropped, whole = force(length, gap, angle, u0), force(length, gap, angle, u0, crop=False)
    assert abs(cropped.total - whole.total) <= cropped.error_estimate + whole.error_estimate

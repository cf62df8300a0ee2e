"""DEMForceModel: SI conversion checked by hand; general pairs mapped onto the table."""

import math

import numpy as np
import pytest
from scipy import constants as C

import pbgrid
from pbgrid._kernels import pairs as P
from pbgrid._kernels import lookup as K
from pbgrid._kernels.lookup import OK

from test_interpolate import AXES, smooth_data, table


def hand_scales(c, T=298.15, eps_r=78.5, z=1):
    """The SI scales written out from PHYSICS.md, independently of pbgrid.units."""
    n0 = 1000.0 * C.N_A * c
    kT = C.k * T
    eps = C.epsilon_0 * eps_r
    debye = math.sqrt(eps * kT / (2.0 * n0 * (z * C.e) ** 2))
    return {"debye": debye, "volt": kT / (z * C.e), "force": n0 * kT * debye,
            "moment": n0 * kT * debye ** 2, "charge": eps * kT / (z * C.e * debye)}


@pytest.fixture(scope="module")
def model():
    return pbgrid.DEMForceModel(table(), pbgrid.Electrolyte(1e-3))


def test_si_against_a_hand_computed_conversion(model):
    s = hand_scales(1e-3)
    assert s["debye"] == pytest.approx(9.62e-9, rel=1e-3)  # 0.304 nm / sqrt(c), PHYSICS.md
    L, D, theta, psi = 80e-9, 6e-9, 20.0, 0.075
    got = model.force(length=L, gap=D, angle=theta, potential=psi)
    want = model.table.force(length=L / s["debye"], gap=D / s["debye"], angle=theta,
                             potential=psi / s["volt"])
    assert got.total == pytest.approx(want.total * s["force"], rel=1e-12)
    assert got.osmotic == pytest.approx(want.osmotic * s["force"], rel=1e-12)
    assert got.maxwell == pytest.approx(want.maxwell * s["force"], rel=1e-12)
    assert got.moment == pytest.approx(want.moment * s["moment"], rel=1e-12)
    assert got.x_center == pytest.approx(want.x_center * s["debye"], rel=1e-12)
    arc = want.x_center / math.cos(math.radians(theta) / 2) * s["debye"]
    assert got.application == pytest.approx(arc, rel=1e-12)
    radians = model.force(length=L, gap=D, angle=math.radians(theta), potential=-psi,
                          angle_unit="radian")
    assert radians.total == pytest.approx(got.total, rel=1e-12)
    wide = model.force(length=L, gap=D, angle=theta, potential=psi, width=1e-6)
    assert wide.total == pytest.approx(got.total * 1e-6, rel=1e-12)
    arrays = model.force(length=[L, 2 * L], gap=D, angle=theta, potential=psi)
    assert arrays.total.shape == (2,) and arrays.total[0] == pytest.approx(got.total)


def test_a_clipped_angle_puts_the_point_of_application_on_the_clipped_plates():
    axes = dict(AXES, angle=np.array([0.0, 30.0, 60.0]))
    m = pbgrid.DEMForceModel(table(axes), pbgrid.Electrolyte(1e-3))
    L, D = 40 * m.electrolyte.debye_length, m.electrolyte.debye_length
    got = m.force(length=L, gap=D, angle=120.0, potential=0.1, out_of_range="clip")
    edge = m.force(length=L, gap=D, angle=60.0, potential=0.1)
    assert got.x_center == edge.x_center
    assert got.application == pytest.approx(got.x_center / math.cos(math.radians(30.0)),
                                            rel=1e-12)


def test_charge_table_in_si():
    axes = {"length": AXES["length"], "gap": AXES["gap"], "charge": np.array([1.0, 10.0])}
    t = pbgrid.ForceTable(axes, smooth_data(axes), "charge",
                          fixed={"angle": 0.0, "thickness": 0.5})
    m = pbgrid.DEMForceModel(t, pbgrid.Electrolyte(1e-2))
    s = hand_scales(1e-2)
    sigma = 0.01  # C/m^2
    got = m.force(length=50e-9, gap=3e-9, charge=sigma, thickness=0.5 * s["debye"])
    want = t.force(length=50e-9 / s["debye"], gap=3e-9 / s["debye"],
                   charge=sigma / s["charge"])
    assert got.total == pytest.approx(want.total * s["force"], rel=1e-9)
    with pytest.raises(ValueError, match="pass charge=, not potential="):
        m.force(length=50e-9, gap=3e-9, potential=0.05, thickness=0.5 * s["debye"])


def test_bad_inputs(model):
    with pytest.raises(ValueError, match="angle_unit = 'deg' is not one of"):
        model.force(length=1e-7, gap=1e-8, angle=1, potential=0.05, angle_unit="deg")
    with pytest.raises(TypeError, match="electrolyte must be a pbgrid.Electrolyte"):
        pbgrid.DEMForceModel(model.table, 1e-3)
    with pytest.raises(ValueError, match="give one of potential="):
        model.pair_forces([[0, 0], [0, 1e-8]], [[1, 0], [1, 0]], [[0, 1]], 1e-7)


def test_a_plate_paired_with_itself_is_refused(model):
    d = model.electrolyte.debye_length
    with pytest.raises(ValueError, match=r"pairs\[1\] = \(1, 1\) pairs a plate with itself"):
        model.pair_forces([[0.0, 0.0], [0.0, 2 * d]], [[1.0, 0.0], [1.0, 0.0]],
                          [[0, 1], [1, 1]], 10 * d, potential=0.1)


def test_errors_say_the_tables_units(model):
    e = model.electrolyte
    with pytest.raises(ValueError, match=r"potential = 11.67\d* is outside the table's range "
                                         r"1 to 8; .* \(in the table's units: lengths in Debye "
                                         r"lengths of 9.62e-09 m, potentials in kT/e = 0.02569 "
                                         r"V, angles in degrees\)"):
        model.force(length=100e-9, gap=5e-9, angle=10, potential=0.3)
    below = np.array([[0.0, 0.0], [0.0, 0.05 * e.debye_length + 1e-30]])
    args = (below, np.array([[1.0, 0.0], [1.0, 0.0]]), [[0, 1]], 10 * e.debye_length)
    with pytest.raises(ValueError, match=r"gap = 0.05\d* is outside .*Debye lengths of"):
        model.pair_forces(*args, potential=0.1)
    # Below the smallest gap "extrapolate" has no physics: status 5 and zero force, as
    # documented, rather than an exception in the middle of a DEM step.
    got = model.pair_forces(*args, potential=0.1, out_of_range="extrapolate")
    assert got.status[0] == K.NO_EXTRAPOLATION and np.all(got.force == 0.0)


def symmetric_plates(L, D, theta, rotation=0.0, shift=(0.0, 0.0)):
    """Centres and directions of the table's pair (PHYSICS.md), rotated and shifted."""
    a = math.radians(theta) / 2
    p1 = np.array([0.0, D / 2])
    e1 = np.array([math.cos(a), math.sin(a)])
    p2 = np.array([0.0, -D / 2])
    e2 = np.array([math.cos(a), -math.sin(a)])
    c = np.array([p1 + L / 2 * e1, p2 + L / 2 * e2])
    e = np.array([e1, -e2])  # the second given pointing the other way: sign is free
    R = np.array([[math.cos(rotation), -math.sin(rotation)],
                  [math.sin(rotation), math.cos(rotation)]])
    return c @ R.T + np.asarray(shift), e @ R.T, R


@pytest.mark.parametrize("theta", [0.0, 10.0, 60.0, 150.0])
@pytest.mark.parametrize("rotation", [0.0, 0.7, -2.5])
def test_symmetric_pairs_map_exactly(model, theta, rotation):
    e = model.electrolyte
    L, D, u = 20 * e.debye_length, 1.5 * e.debye_length, 0.1
    centers, directions, R = symmetric_plates(L, D, theta, rotation, shift=(3e-7, -1e-7))
    got = model.pair_forces(centers, directions, [[0, 1], [1, 0]], L, potential=u)
    assert np.all(got.status == OK)
    np.testing.assert_allclose(got.length, L, rtol=1e-12)
    np.testing.assert_allclose(got.gap, D, rtol=1e-9)
    np.testing.assert_allclose(got.angle, theta, atol=1e-6)
    want = model.force(length=L, gap=D, angle=theta, potential=u)
    normal = R @ np.array([0.0, 1.0])
    np.testing.assert_allclose(got.force[0], want.total * normal, rtol=1e-9,
                               atol=1e-12 * want.total)
    np.testing.assert_allclose(got.force[1], -got.force[0], rtol=1e-9,
                               atol=1e-12 * want.total)
    # The torque on plate 1 about its centre is the table's moment about the centroid
    # (parallel plates have no near end: the mapping may take the mirror image, whose
    # moment has the other sign; physically it is zero there).
    torque = got.torque[0, 0] if theta > 0 else abs(got.torque[0, 0])
    moment = want.moment if theta > 0 else abs(want.moment)
    assert torque == pytest.approx(moment, rel=1e-6)
    # Angular momentum: r x F of both forces about the origin plus the torques vanish.
    for k in range(2):
        i, j = ((0, 1), (1, 0))[k]
        lever = sum(centers[p][0] * f[1] - centers[p][1] * f[0] for p, f in
                    ((i, got.force[k]), (j, -got.force[k])))
        assert lever + got.torque[k].sum() == pytest.approx(0.0, abs=1e-9 * want.total * L)


@pytest.mark.parametrize("shift", [5.0, 9.999, 10.001, 15.0])
def test_offset_parallel_plates_use_their_overlap(model, shift):
    """However short the overlap (above the table's shortest plate), down to where each
    plate's longer part lies outside it."""
    e = model.electrolyte
    L, D = 20 * e.debye_length, e.debye_length
    shift = shift * e.debye_length
    centers = np.array([[0.0, D / 2], [shift, -D / 2]])
    directions = np.array([[1.0, 0.0], [-1.0, 0.0]])
    got = model.pair_forces(centers, directions, [[0, 1]], L, potential=0.1)
    assert got.length[0] == pytest.approx(L - shift)
    assert got.angle[0] == pytest.approx(0.0) and got.gap[0] == pytest.approx(D)
    want = model.force(length=L - shift, gap=D, angle=0.0, potential=0.1)
    # Pushed straight apart, at the middle of the overlap (the test table's line of
    # action is the centre up to 1 % noise).
    assert got.force[0, 1] == pytest.approx(want.total, rel=1e-12)
    assert got.force[0, 0] == pytest.approx(0.0, abs=1e-12 * got.force[0, 1])
    assert abs(got.contact[0, 0] - shift / 2) < 0.01 * L


def test_an_overlap_shorter_than_the_table_is_clipped_or_read_the_other_way(model):
    """The overlap of 1 is below the table's shortest plate (2): under "clip" it takes
    the shortest plate's force; otherwise the pair is read the other way, as plates in
    line (its ends' parts beyond the overlap, 19 long, at 180 degrees), not refused."""
    e = model.electrolyte
    L, D = 20 * e.debye_length, e.debye_length
    centers = np.array([[0.0, 0.0], [19 * e.debye_length, D]])
    directions = np.array([[1.0, 0.0], [1.0, 0.0]])
    clipped = model.pair_forces(centers, directions, [[0, 1]], L, potential=0.1,
                                out_of_range="clip")
    assert clipped.status[0] == K.CLIPPED and clipped.angle[0] == pytest.approx(0.0)
    assert clipped.length[0] == pytest.approx(e.debye_length)
    shortest = model.force(length=2 * e.debye_length, gap=D, angle=0.0, potential=0.1)
    assert -clipped.force[0, 1] == pytest.approx(shortest.total, rel=1e-12)
    other = model.pair_forces(centers, directions, [[0, 1]], L, potential=0.1)
    assert other.status[0] == OK and other.angle[0] == pytest.approx(180.0)
    assert other.length[0] == pytest.approx(19 * e.debye_length)
    inline = model.force(length=19 * e.debye_length, gap=D, angle=180.0, potential=0.1)
    assert np.hypot(*other.force[0]) == pytest.approx(inline.total, rel=1e-12)


@pytest.mark.parametrize("tilt", [1e-5, 0.5])
def test_a_slightly_tilted_sheared_pair_keeps_its_overlap(model, tilt):
    """A tilt turns the sheared pair into a narrow V along the overlap, not into plates
    in line (which the longer parts, outside the overlap, would make)."""
    e = model.electrolyte
    L, D, shift = 20 * e.debye_length, e.debye_length, 12 * e.debye_length
    a = math.radians(tilt)
    centers = np.array([[0.0, 0.0], [shift, D]])
    flat = model.pair_forces(centers, [[1.0, 0.0], [1.0, 0.0]], [[0, 1]], L, potential=0.1)
    got = model.pair_forces(centers, [[1.0, 0.0], [math.cos(a), math.sin(a)]], [[0, 1]], L,
                            potential=0.1)
    assert got.angle[0] == pytest.approx(tilt, rel=1e-6)
    assert got.length[0] == pytest.approx(L - shift, rel=1e-2)
    # The closest approach moves to the tilted plate's near end, lower by sin(tilt) L/2.
    assert got.gap[0] == pytest.approx(D - math.sin(a) * L / 2, rel=1e-9)
    want = model.force(length=got.length[0], gap=got.gap[0], angle=tilt, potential=0.1)
    assert -got.force[0, 1] == pytest.approx(want.total * math.cos(a / 2), rel=1e-9)
    if tilt < 1e-3:
        np.testing.assert_allclose(got.force, flat.force, rtol=1e-5,
                                   atol=1e-5 * np.abs(flat.force).max())


def thick_symmetric_plates(L, D, theta, t, rotation):
    """Centres and directions of the table's thick pair (PHYSICS.md: plate 1's inner face
    from its near corner (0, D/2) along e, the plate across it along the normal n), the
    whole rotated."""
    a = math.radians(theta) / 2
    e1, n1 = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    c1 = np.array([0.0, D / 2]) + L / 2 * e1 + t / 2 * n1
    c2 = c1 * np.array([1.0, -1.0])
    R = np.array([[math.cos(rotation), -math.sin(rotation)],
                  [math.sin(rotation), math.cos(rotation)]])
    return np.array([c1, c2]) @ R.T, np.array([e1, e1 * np.array([1.0, -1.0])]) @ R.T, R


@pytest.mark.parametrize("theta", [0.0, 60.0, 150.0])
def test_thick_symmetric_pairs_map_exactly(theta):
    """The table's gap is between the inner faces' near corners: a thick symmetric V maps
    onto its own gap, and its force acts at the table's x_center along the mid-plane."""
    t = 0.5
    m = pbgrid.DEMForceModel(table(fixed={"thickness": t}), pbgrid.Electrolyte(1e-3))
    d = m.electrolyte.debye_length
    L, D = 20.0, 0.3
    centers, directions, R = thick_symmetric_plates(L, D, theta, t, rotation=0.4)
    got = m.pair_forces(centers * d, directions, [[0, 1]], L * d, potential=0.1,
                        thickness=t * d)
    assert got.status[0] == OK
    assert got.gap[0] / d == pytest.approx(D, rel=1e-9)
    assert got.length[0] / d == pytest.approx(L, rel=1e-12)
    assert got.angle[0] == pytest.approx(theta, abs=1e-6)
    want = m.force(length=L * d, gap=D * d, angle=theta, potential=0.1, thickness=t * d)
    np.testing.assert_allclose(got.force[0], want.total * (R @ np.array([0.0, -1.0])) * -1,
                               rtol=1e-9, atol=1e-12 * want.total)
    torque = got.torque[0, 0] if theta > 0 else abs(got.torque[0, 0])
    moment = want.moment if theta > 0 else abs(want.moment)
    assert torque == pytest.approx(moment, rel=1e-9)


def test_a_plates_end_facing_the_others_middle_is_pushed_straight_away(model):
    """A "T": two equal readings, either of which pushes sideways by the sign of a
    direction; their mean pushes along the stem, whatever the signs. Just off the middle
    the sideways part takes a side, and the part normal to the face is unchanged."""
    d = model.electrolyte.debye_length
    L = 10 * d
    forces = []
    for sign in (1.0, -1.0):
        for offset in (0.0, 1e-6 * d, -1e-6 * d):
            got = model.pair_forces(np.array([[0.0, 0.0], [offset, 6 * d]]),
                                    [[sign, 0.0], [0.0, -sign]], [[0, 1]], L, potential=0.1)
            assert got.status[0] == OK and got.angle[0] == pytest.approx(90.0)
            forces.append(got.force[0])
    forces = np.array(forces)
    np.testing.assert_array_equal(forces[0], forces[3])
    assert forces[0, 0] == 0.0 and forces[0, 1] < 0.0
    np.testing.assert_allclose(forces[:, 1], forces[0, 1], rtol=1e-6)
    assert forces[1, 0] == pytest.approx(-forces[2, 0]) and abs(forces[1, 0]) > 0.5 * abs(
        forces[1, 1])


def test_touching_and_crossing_pairs_carry_no_force(model):
    L = 20 * model.electrolyte.debye_length
    centers = np.array([[0.0, 0.0], [0.0, 0.0], [L, 0.0]])
    directions = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    got = model.pair_forces(centers, directions, [[0, 1], [0, 2]], L, potential=0.1,
                            out_of_range="clip")
    assert list(got.status) == [P.TOUCHING, P.TOUCHING]
    assert np.all(got.force == 0) and np.all(got.torque == 0)


@pytest.mark.parametrize("given, error, words", [
    ({"centers": [[0.0, float("nan")], [0.0, 2e-8]]}, ValueError, "centers must be finite"),
    ({"directions": [[1.0, 0.0], [float("inf"), 0.0]]}, ValueError, "directions must be finite"),
    ({"length": float("nan")}, ValueError, "length = nan is not finite"),
    ({"length": 0.0}, ValueError, "length = 0.0 must be positive"),
    ({"length": [4e-8, 5e-8]}, ValueError, "length must be one value for all plates"),
    ({"potential": float("nan")}, ValueError, "potential = nan is not finite"),
    ({"potential": [0.07, 0.08]}, ValueError, "potential must be one value"),
    ({"thickness": float("nan")}, ValueError, "thickness = nan is not finite"),
    ({"pairs": [[0.7, 1.2]]}, ValueError, "whole plate indices, got 0.7"),
    ({"pairs": [[0, 1e20]]}, ValueError, "whole plate indices, got 1e+20"),
    ({"pairs": [[0, "1"]]}, TypeError, "pairs must be an (n, 2) array of plate indices"),
    ({"pairs": [[0, 2]]}, ValueError, "pairs[0] = (0, 2) names a plate outside [0, 2)"),
    ({"pairs": [[0, 1], [-1, 0]]}, ValueError, "pairs[1] = (-1, 0) names a plate outside"),
    ({"pairs": [0, 1]}, ValueError, "pairs must be an (n, 2) array of plate indices in "
                                    "[0, 2), got shape (2,)"),
    ({"pairs": np.array([[0, 2**63 + 5]], dtype=np.uint64)}, ValueError,
     "plate indices below 2**63, got 9223372036854775813"),
    ({"directions": [[1.0, 0.0], [0.6, 0.81]]}, ValueError,
     "directions must be unit vectors: directions[1] has length 1.00801786"),
    ({"charge": 0.01}, ValueError, "give one of potential= (V) or charge= (C/m^2), not both"),
])
def test_pair_forces_input_errors(model, given, error, words):
    # Refused with the value named, never a zero force with a status or a numba error.
    d = model.electrolyte.debye_length
    args = {"centers": [[0.0, 0.0], [0.0, 2 * d]], "directions": [[1.0, 0.0], [1.0, 0.0]],
            "pairs": [[0, 1]], "length": 10 * d, "potential": 0.08, **given}
    with pytest.raises(error) as raised:
        model.pair_forces(**args)
    assert words in str(raised.value) and "\n" not in str(raised.value)


@pytest.mark.parametrize("given, words", [
    ({"angle": "30deg"}, "angle must be a real number or array of them"),
    ({"width": [1e-6, 2e-6]}, "width must be a real number"),
    ({"width": "1e-6"}, "width must be a real number"),
    ({"width": True}, "width must be a real number"),
])
def test_force_input_type_errors(model, given, words):
    args = {"length": 40e-9, "gap": 15e-9, "angle": 30.0, "potential": 0.077, **given}
    with pytest.raises(TypeError, match=words):
        model.force(**args)


def test_pair_forces_take_a_potential_with_its_unit(model):
    d = model.electrolyte.debye_length
    args = ([[0.0, 0.0], [0.0, 2 * d]], [[1.0, 0.0], [1.0, 0.0]], [[0, 1]], 10 * d)
    np.testing.assert_array_equal(model.pair_forces(*args, potential="80mV").force,
                                  model.pair_forces(*args, potential=0.08).force)


def test_far_pairs_follow_the_policy(model):
    L = 20 * model.electrolyte.debye_length
    centers = np.array([[0.0, 0.0], [0.0, 50 * model.electrolyte.debye_length]])
    directions = np.array([[1.0, 0.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match="gap = 50 is outside"):
        model.pair_forces(centers, directions, [[0, 1]], L, potential=0.1)
    got = model.pair_forces(centers, directions, [[0, 1]], L, potential=0.1,
                            out_of_range={"gap": "extrapolate"})
    # Plate 0 is below plate 1: pushed down, by exp(-40) of a close force.
    assert -1e-12 < got.force[0, 1] < 0


def test_pair_forces_look_up_the_table_at_the_calls_thickness_and_potential(monkeypatch):
    # All pairs of a call share the thickness and the potential: a table is looked up at
    # them (ForceTable.at, three axes, the kernel's written-out sums) and gives the full
    # table's forces.
    from test_interpolate import THICK

    m = pbgrid.DEMForceModel(table(THICK), pbgrid.Electrolyte(1e-3))
    debye = m.electrolyte.debye_length
    u = m.electrolyte.to_potential(0.08)
    rng = np.random.default_rng(2)
    centers = rng.uniform(0.0, 40.0, (30, 2)) * debye
    angles = rng.uniform(0.0, math.pi, 30)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    pairs = np.array([(i, j) for i in range(30) for j in range(i + 1, 30)])
    L = 12.0 * debye

    def forces(model, thickness):
        return model.pair_forces(centers, directions, pairs, L, potential=0.08,
                                 thickness=thickness * debye, out_of_range="nan")

    # The number of axes of the table the pair kernel is given (its `axes` rows).
    from pbgrid import dem
    kernel, dims = dem.P.pair_forces, []

    def spy(*args):
        dims.append(args[-5].shape[0])
        return kernel(*args)

    monkeypatch.setattr(dem.P, "pair_forces", spy)
    fixed = [forces(m, t) for t in (0.37, 0.8)]
    assert dims == [3, 3]
    # Both kept, three axes each, and reused.
    kept = list(m._fixed.values())
    assert [tuple(t.axes) for t in kept] == [("length", "gap", "angle")] * 2
    assert [t.fixed["thickness"] for t in kept] == pytest.approx([0.37, 0.8])
    assert [t.fixed["potential"] for t in kept] == pytest.approx([u, u])
    assert m._fixed_table(kept[1].fixed["thickness"], u) is kept[1]
    # Outside the thickness axis only the potential is fixed (the thickness axis' policy
    # applies); outside both the table itself serves.
    assert tuple(m._fixed_table(1.5, u).axes) == ("length", "gap", "angle", "thickness")
    assert m._fixed_table(1.5, 20.0) is m.table
    four = pbgrid.DEMForceModel(table(), pbgrid.Electrolyte(1e-3))
    fixed_four = forces(four, 0.0)
    assert dims[-1] == 3 and [tuple(t.axes) for t in four._fixed.values()] == [
        ("length", "gap", "angle")]
    monkeypatch.setattr(pbgrid.DEMForceModel, "_fixed_table", lambda self, t, v: self.table)
    for model, t, got, axes in ((m, 0.37, fixed[0], 5), (m, 0.8, fixed[1], 5),
                                (four, 0.0, fixed_four, 4)):
        want = forces(model, t)
        assert dims[-1] == axes
        np.testing.assert_array_equal(got.status, want.status)
        assert np.count_nonzero(got.status == OK) > 20
        ok = got.status == OK
        scale = np.max(np.abs(want.force[ok]))
        np.testing.assert_allclose(got.force[ok], want.force[ok], rtol=1e-12,
                                   atol=1e-12 * scale)
        np.testing.assert_allclose(got.torque[ok], want.torque[ok], rtol=1e-12,
                                   atol=1e-12 * scale * L)
    monkeypatch.undo()
    # A table with a missing entry is looked up as it is (the fixed table would spread it).
    data = smooth_data(THICK)
    data["F_total"][0, 0, 0, 0, 0] = np.nan
    partial = pbgrid.DEMForceModel(table(THICK, data=data), pbgrid.Electrolyte(1e-3))
    assert partial._fixed_table(0.5, u) is partial.table


def test_no_pairs_give_empty_results(model):
    """A packing without close pairs: scipy's query_pairs gives an empty set, and
    np.array(sorted(...)) of it has shape (0,)."""
    d = model.electrolyte.debye_length
    for pairs in ([], np.array(sorted(set())), np.empty((0, 2), dtype=np.int64)):
        got = model.pair_forces([[0.0, 0.0], [0.0, 2 * d]], [[1.0, 0.0], [1.0, 0.0]],
                                pairs, 10 * d, potential=0.08)
        assert got.force.shape[0] == 0 and got.status.shape == (0,)


def test_directions_normalised_in_single_precision_are_taken_as_unit(model):
    d = model.electrolyte.debye_length
    a = np.float32(0.3)
    rough = np.array([[1.0, 0.0], [np.cos(a), np.sin(a)]], dtype=np.float32)
    exact = rough.astype(float) / np.hypot(*rough.astype(float).T)[:, None]
    args = (np.array([[0.0, 0.0], [2.0, 3.0]]) * d,)
    got = model.pair_forces(*args, rough, [[0, 1]], 10 * d, potential=0.1)
    np.testing.assert_array_equal(got.force, model.pair_forces(*args, exact, [[0, 1]], 10 * d,
                                                               potential=0.1).force)


def test_an_angle_in_radians_is_refused_in_radians(model):
    with pytest.raises(ValueError, match=r"^angle = 30 rad must be 0 \(parallel\) to pi"):
        model.force(length=1e-7, gap=5e-9, angle=30.0, potential=0.1, angle_unit="radian")


def test_a_pair_out_of_range_is_named(model):
    d = model.electrolyte.debye_length
    with pytest.raises(ValueError, match=r"^pairs\[1\] = \(0, 2\), mapped onto the table's "
                                         r"pair: gap = (29\.9+\d*|30) .* here 'nan' gives "
                                         r"such a pair status 4 and no force$"):
        model.pair_forces(np.array([[0, 0], [0, 2], [0, -30]]) * d, [[1, 0]] * 3,
                          [[0, 1], [0, 2]], 10 * d, potential=0.1)

"""Entries that are the same cropped problem: one solve serves plates of several lengths,
each with its own moment, and agrees with their own solves far within the accuracy."""

import json

import numpy as np
import pytest

import pbgrid
from pbgrid.farfield import switch_gap
from pbgrid.refine import cropped_problem_key
from pbgrid.table import open_table
from pbgrid.table.build import build_table, journal_path
from pbgrid.table.schema import STATUS
from pbgrid.table.spec import parse_spec
from pbgrid.table.twins import twin_plan, twin_record

# Lengths 6 and 8 at 120 and 150 degrees both rise above the crop (5 Debye lengths above
# the near end); length 2 does not.
TWINS = """\
title = "twins test table"
surface = "potential"
[axes]
length = [2, 6, 8]
gap = [1]
angle = [120, 150]
potential = [2]
[solver]
accuracy = 1e-3
"""
U2 = pbgrid.ConstantPotential(2.0)


def key(length, gap=1.0, angle=150.0, thickness=0.0, surface=U2):
    return cropped_problem_key(pbgrid.PlatePair(length, gap, angle, thickness), surface)


def test_key_is_shared_by_the_plates_that_rise_above_the_crop_and_no_others():
    shared = key(6.0)
    assert shared is not None and key(8.0) == key(30.0) == shared
    others = [key(6.0, gap=1.1), key(6.0, angle=160.0), key(6.0, thickness=0.2),
              key(6.0, surface=pbgrid.ConstantPotential(2.1)),
              key(6.0, surface=pbgrid.ConstantCharge(2.0))]
    assert None not in others and len({shared, *others}) == 6
    # Not cropped: the whole plate is in the box, and its length matters.
    assert key(2.0) is None and key(6.0, angle=0.0) is None
    # The far field serves the pair without a ladder.
    assert key(20.0, gap=switch_gap(U2, 1e-3) + 0.5) is None


def test_separate_solves_of_one_cropped_problem_agree_far_within_the_accuracy():
    pairs = [pbgrid.PlatePair(L, 1.0, 150.0) for L in (6.0, 8.0)]
    a, b = (pbgrid.compute_force(pair, U2) for pair in pairs)
    assert a.unknowns == b.unknowns
    # Only the Gouy-Chapman frame values of the part outside the box differ.
    assert abs(a.total - b.total) <= 1e-2 * 1e-3 * abs(a.total)
    assert abs(a.x_center - b.x_center) <= 1e-5
    # The moments are about centroids 2 cos(75 deg) / 2 apart.
    shift = pairs[1].centroid[0] - pairs[0].centroid[0]
    assert a.moment - b.moment == pytest.approx(shift * a.total, rel=1e-5)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The table built with and without twins: (report, dataset) each."""
    folder = tmp_path_factory.mktemp("twins")
    out = {}
    for twins in (True, False):
        path = folder / f"twins_{twins}.nc"
        report = build_table(parse_spec(TWINS), path, workers=1, checkpoint=None,
                             twins=twins)
        out[twins] = report, open_table(path)
    return out


def test_build_solves_each_cropped_problem_once(built):
    report, ds = built[True]
    assert report.twins == 2 and report.computed == 4
    assert "2 entries copied from the same cropped problem" in ds.attrs["history"]
    assert "2 copied from the same cropped problem" in report.summary()
    six, eight = ds.sel(length=6.0), ds.sel(length=8.0)
    for name in ("F_total", "F_osmotic", "x_center", "error_estimate", "unknowns", "status"):
        np.testing.assert_array_equal(six[name].values, eight[name].values, err_msg=name)
    # One of the two is the solve (its seconds), the other the copy (none of its own).
    seconds = np.stack([six["seconds"].values, eight["seconds"].values])
    assert np.all(np.sort(seconds, axis=0)[0] == 0.0) and np.all(seconds.max(axis=0) > 0)
    # Each plate's moment about its own centroid.
    for L, entry in ((6.0, six), (8.0, eight)):
        for angle in (120.0, 150.0):
            e = entry.sel(angle=angle).squeeze()
            centroid = pbgrid.PlatePair(L, 1.0, angle).centroid[0]
            assert float(e["moment"]) == pytest.approx(
                (float(e["x_center"]) - centroid) * float(e["F_total"]), rel=1e-12)


def test_copies_agree_with_a_build_that_solves_every_entry(built):
    (_, ds), (plain, alone) = built[True], built[False]
    assert plain.twins == 0 and plain.computed == 6
    assert "cropped" not in alone.attrs["history"]
    assert np.all(alone["status"].values == STATUS["ok"])
    np.testing.assert_array_equal(ds["status"].values, alone["status"].values)
    # Within a tenth of the accuracy (2.4e-5 at length 8, 120 degrees).
    for name in ("F_total", "moment"):
        np.testing.assert_allclose(ds[name].values, alone[name].values, rtol=1e-4, err_msg=name)
    # 7e-5 Debye lengths at length 8, 120 degrees; the tables' target is 1 % of the length.
    np.testing.assert_allclose(ds["x_center"].values, alone["x_center"].values, atol=1e-3)
    # Length 2 is not cropped: solved on its own either way, the same bits.
    np.testing.assert_array_equal(ds["F_total"].sel(length=2.0).values,
                                  alone["F_total"].sel(length=2.0).values)


def test_a_resumed_build_copies_from_finished_entries(built, tmp_path):
    _, ds = built[True]
    # Only the length-8 entries finished, as if the build had stopped there.
    seed = tmp_path / "seed.nc"
    solved = build_table(parse_spec(TWINS.replace("length = [2, 6, 8]", "length = [8]")),
                         seed, workers=1, checkpoint=None)
    assert solved.computed == 2
    out = tmp_path / "resumed.nc"
    report = build_table(parse_spec(TWINS), out, workers=1, checkpoint=None, reuse=[seed])
    # The two length-6 entries come from the length-8 ones; only length 2 is solved.
    assert report.twins == 2 and report.computed == 2 and not journal_path(out).exists()
    again, eight = open_table(out), open_table(seed).sel(length=8.0)
    for name in ("F_total", "x_center", "status"):
        for L in (6.0, 8.0):
            np.testing.assert_array_equal(again[name].sel(length=L).values,
                                          eight[name].values, err_msg=name)
    assert np.all(again["seconds"].sel(length=6.0).values == 0.0)
    np.testing.assert_allclose(again["moment"].values, ds["moment"].values, rtol=1e-4)


def test_plan_takes_a_solve_rather_than_a_copy_as_the_source():
    spec = parse_spec(TWINS.replace("angle = [120, 150]", "angle = [150]"))
    six, eight = 1, 2  # flat indices of lengths 6 and 8
    record = {"F_total": 2.0, "x_center": 0.25, "moment": 0.0, "status": STATUS["ok"],
              "seconds": 1.5, "message": None}
    copy = twin_record(record, eight, spec.job(six)[0])
    assert copy["twin_of"] == eight and copy["seconds"] == 0.0 and json.dumps(copy)
    centroid = pbgrid.PlatePair(6.0, 1.0, 150.0).centroid[0]
    assert copy["moment"] == (0.25 - centroid) * 2.0 and copy["F_total"] == 2.0
    # Length 2 is not cropped; length 6 takes the solve at 8, not a copy of it.
    copies, waiting = twin_plan(spec, {six: copy, eight: record}, [0])
    assert copies == {} and waiting == {}
    more = parse_spec(TWINS.replace("angle = [120, 150]", "angle = [150]").replace(
        "length = [2, 6, 8]", "length = [2, 6, 8, 12]"))
    copies, waiting = twin_plan(more, {1: copy, 2: record}, [0, 3])
    assert copies == {3: 2} and waiting == {}
    # Nothing finished: the first in the order is solved and the others wait for it.
    copies, waiting = twin_plan(more, {}, [3, 0, 1, 2])
    assert copies == {} and waiting == {3: [1, 2]}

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
# the near end).
TWINS = """\
title = "twins test table"
surface = "potential"
[axes]
length = [6, 8]
gap = [1]
angle = [120, 150]
potential = [2]
[solver]
accuracy = 1e-2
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


def test_twins_plan_the_same_ladder_when_the_budget_coarsens_it():
    # The key is built from the first grid before the budget; the budget's choices must
    # then be the same for every plate of one key.
    from pbgrid.grid import crop_height
    from pbgrid.refine import _plan, crop_distance, default_start_spacing
    from pbgrid.settings import NUMERICS

    s = pbgrid.ConstantCharge(2.0)
    start = default_start_spacing(pbgrid.PlatePair(8.0, 1.0, 120.0, 0.2))
    # 80,000 nodes coarsen the ladder (a start coarser than the default) and still pass
    # compute_force's budget check; the default budget keeps the default start.
    for budget, coarsened in ((16_000_000, False), (80_000, True)):
        plans = []
        for L in (8.0, 12.0):
            pair = pbgrid.PlatePair(L, 1.0, 120.0, 0.2)
            assert key(L, angle=120.0, thickness=0.2, surface=s) is not None
            assert default_start_spacing(pair) == start
            plans.append(_plan(pair, s, start, budget, NUMERICS.margin,
                               crop_height(pair, crop_distance(1e-3))))
        assert plans[0].h == plans[1].h
        assert plans[0].h > start if coarsened else plans[0].h == start
        np.testing.assert_allclose(plans[0].x, plans[1].x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(plans[0].y, plans[1].y, rtol=0, atol=1e-9)
        keys = {cropped_problem_key(pbgrid.PlatePair(L, 1.0, 120.0, 0.2), s,
                                    max_unknowns=budget) for L in (8.0, 12.0)}
        assert len(keys) == 1 and None not in keys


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
    """The table built with twins: (report, dataset)."""
    path = tmp_path_factory.mktemp("twins") / "twins.nc"
    said = []
    report = build_table(parse_spec(TWINS), path, workers=1, checkpoint=None, log=said.append)
    report.said = said
    return report, open_table(path)


def test_build_solves_each_cropped_problem_once(built):
    report, ds = built
    assert report.twins == 2 and report.computed == 2
    assert "2 entries copied from the same cropped problem" in ds.attrs["history"]
    assert "2 copied from the same cropped problem" in report.summary()
    assert any("copying 0 from finished entries of the same cropped problem (and 2 from "
               "solves to come)" in line for line in report.said), report.said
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


def test_a_slice_by_length_holds_its_copies_when_its_slice_is_finished(tmp_path):
    # The second length's inclined entries copy the first's solves, so they are finished
    # with the first slice; its parallel entry is a solve of its own, in its own slice.
    out = tmp_path / "t.nc"
    seen = []

    def log(line):
        if line.startswith("slice "):
            status = open_table(out)["status"].squeeze().values    # (length, angle)
            seen.append((line.split(" (")[0], (status != 0).tolist()))

    spec = parse_spec(TWINS.replace("angle = [120, 150]", "angle = [0, 120, 150]"))
    report = build_table(spec, out, workers=1, checkpoint=None, log=log, progress=False,
                         slice_by="length")
    assert seen == [("slice length = 6 finished", [[True, True, True], [False, True, True]]),
                    ("slice length = 8 finished", [[True, True, True], [False, True, True]])]
    assert report.twins == 2 and report.computed == 4
    from pbgrid.table.info import table_summary

    assert table_summary(out)["whole_slices"] is None       # every entry has its force


def test_copies_agree_with_solves_of_their_own(built):
    _, ds = built
    spec = parse_spec(TWINS)
    for index in range(spec.size):
        pair, surface, options = spec.job(index)
        own = pbgrid.compute_force(pair, surface, **options)
        entry = ds.isel(length=index // 2, angle=index % 2).squeeze()
        assert int(entry["status"]) == STATUS["ok"]
        # Within a tenth of the accuracy; x_center within a hundredth of the tables'
        # target (1 % of the length).
        assert float(entry["F_total"]) == pytest.approx(own.total, rel=1e-3)
        assert float(entry["moment"]) == pytest.approx(own.moment, rel=1e-3)
        assert abs(float(entry["x_center"]) - own.x_center) <= 1e-4 * pair.length


def fake_record(pair) -> dict:
    """An entry's record without a solve (the force is the plate's length)."""
    return {"F_total": pair.length, "F_osmotic": 1.0, "F_maxwell": pair.length - 1.0,
            "x_center": 0.5, "moment": 0.0, "error_estimate": 1e-4, "seconds": 1.0,
            "unknowns": 10, "status": STATUS["ok"], "message": None}


def failing_at_120_first(calls):
    """A map_entries whose first call fails the 120-degree solves (a worker crash, say)
    and gives every other entry `fake_record`; ``calls`` collects each call's
    (length, angle) pairs."""
    from pbgrid.table.entry import failed_record

    def fake_map(jobs, **kwargs):
        calls.append([(pair.length, pair.angle) for pair, _, _ in jobs])
        for position, (pair, _, _) in enumerate(jobs):
            if len(calls) == 1 and pair.angle == 120.0:
                yield position, failed_record("worker lost")
                continue
            yield position, fake_record(pair)

    return fake_map


def test_twins_of_a_failed_solve_are_solved_on_their_own(tmp_path, monkeypatch):
    # The 120-degree solve fails (a worker crash, say): its twin must not take the
    # failure, but be solved in the same build.
    from pbgrid.table import executor as executor_module

    calls = []
    monkeypatch.setattr(executor_module, "map_entries", failing_at_120_first(calls))
    said = []
    report = build_table(parse_spec(TWINS), tmp_path / "t.nc", workers=1, checkpoint=None,
                         log=said.append)
    # The two leaders, then the failed one's twin on its own.
    assert len(calls) == 2 and len(calls[0]) == 2 and len(calls[1]) == 1
    assert calls[1][0][1] == 120.0 and calls[1][0] not in calls[0]
    assert any("solving 1 entries on their own" in line for line in said), said
    assert any("failed: worker lost" in line for line in said), said
    # The failed solve then takes its twin's result, as a resumed build would.
    assert report.twins == 2 and report.computed == 3 and report.failures == []
    ds = open_table(tmp_path / "t.nc")
    assert np.all(ds["status"].values == STATUS["ok"])
    six, eight = (ds.sel(length=L, angle=120.0).squeeze() for L in (6.0, 8.0))
    assert float(six["F_total"]) == float(eight["F_total"])
    assert {float(six["seconds"]), float(eight["seconds"])} == {0.0, 1.0}


def test_a_slice_whose_copy_source_failed_is_whole_when_it_is_said_finished(tmp_path,
                                                                           monkeypatch):
    # As above, by angle: the 120-degree slice waits for its twin's own solve, after the
    # other slice, and ends whole, the failed solve given that result.
    from pbgrid.table import executor as executor_module

    monkeypatch.setattr(executor_module, "map_entries", failing_at_120_first([]))
    out = tmp_path / "t.nc"
    seen = []

    def log(line):
        if line.startswith("slice "):
            status = open_table(out)["status"].sel(angle=120.0).squeeze().values
            seen.append((line.split(" (")[0], status.tolist()))

    build_table(parse_spec(TWINS), out, workers=1, checkpoint=None, log=log,
                slice_by="angle")
    # At the first message the failed solve is in the file, its twin not yet solved; the
    # second is the last slice, left to the build's own write.
    assert [line for line, _ in seen] == ["slice angle = 150 finished",
                                         "slice angle = 120 finished"]
    assert [status for _, status in seen] == [[STATUS["failed"], 0]] * 2
    assert np.all(open_table(out)["status"].values == STATUS["ok"])


def test_a_resumed_build_reads_the_plans_keys_instead_of_computing_them(tmp_path,
                                                                        monkeypatch):
    # Interrupted before any entry: the plan's keys are beside the journal, and the
    # resumed build plans the same copies without computing a key; they go with the
    # journal at the end.
    import pbgrid.refine
    from pbgrid.table import executor as executor_module
    from pbgrid.table.build import _keys_path
    from pbgrid.table.twins import read_keys, write_keys

    def interrupted(jobs, **kwargs):
        raise KeyboardInterrupt
        yield

    monkeypatch.setattr(executor_module, "map_entries", interrupted)
    out = tmp_path / "t.nc"
    with pytest.raises(KeyboardInterrupt):
        build_table(parse_spec(TWINS), out, workers=1, checkpoint=None)
    keys_file = _keys_path(journal_path(out))
    header = json.loads(journal_path(out).read_text().splitlines()[0])
    keys = read_keys(keys_file, header)
    assert len(keys) == 4 and len(set(keys.values())) == 2       # one problem per angle
    assert read_keys(keys_file, {**header, "spec": "another"}) == {}
    # Keys of another version of the key are not used either.
    monkeypatch.setattr(pbgrid.refine, "KEY_VERSION", pbgrid.refine.KEY_VERSION + 1)
    assert read_keys(keys_file, header) == {}
    monkeypatch.undo()
    monkeypatch.setattr(executor_module, "map_entries", interrupted)
    assert len(read_keys(keys_file, header)) == 4

    def no_key(*args, **kwargs):
        raise AssertionError("a key was computed again")

    monkeypatch.setattr(pbgrid.refine, "cropped_problem_key", no_key)
    monkeypatch.setattr(executor_module, "map_entries",
                        lambda jobs, **kwargs: ((k, fake_record(pair))
                                                for k, (pair, _, _) in enumerate(jobs)))
    said = []
    report = build_table(parse_spec(TWINS), out, workers=1, checkpoint=None, log=said.append)
    assert report.computed == 2 and report.twins == 2
    assert any("reading 4 cropped-problem keys from t.nc.journal.keys" in line
               for line in said), said
    assert not keys_file.exists() and not journal_path(out).exists()
    # A file cut short is no keys, not an error.
    write_keys(keys_file, header, keys)
    keys_file.write_text(keys_file.read_text()[:-20])
    assert read_keys(keys_file, header) == {}


def test_checkpoints_pass_over_a_slice_waiting_on_a_failed_solves_twins(tmp_path,
                                                                        monkeypatch):
    from pbgrid.table import executor as executor_module
    from pbgrid.table.entry import failed_record

    def fake_map(jobs, **kwargs):
        for position, (pair, _, _) in enumerate(jobs):
            if pair.angle == 120.0 and pair.length == 6.0:
                yield position, failed_record("worker lost")
            else:
                yield position, fake_record(pair)

    monkeypatch.setattr(executor_module, "map_entries", fake_map)
    lines = []
    build_table(parse_spec(TWINS), tmp_path / "t.nc", workers=1, checkpoint=1e-9,
                log=lines.append, progress=False, slice_by="angle")
    said = [line.split("; slice ")[1].split(" finished")[0] for line in lines
            if line.startswith("checkpoint: ") and "; slice " in line]
    # After the failure the 150-degree slice is the one being solved; the 120-degree
    # one waits for the twin's own solve, after every slice.
    assert said == ["angle = 150: 0 of 2"], lines


def test_a_keys_file_that_cannot_be_written_does_not_stop_the_build(tmp_path, monkeypatch):
    from pbgrid.table import executor as executor_module
    from pbgrid.table.build import _keys_path

    monkeypatch.setattr(executor_module, "map_entries",
                        lambda jobs, **kwargs: ((k, fake_record(pair))
                                                for k, (pair, _, _) in enumerate(jobs)))
    out = tmp_path / "t.nc"
    keys_file = _keys_path(journal_path(out))
    keys_file.mkdir()           # in the way
    from pbgrid.table import build as build_module

    monkeypatch.setattr(build_module, "PLAN_SAID", 3)      # four entries to plan
    said = []
    report = build_table(parse_spec(TWINS), out, workers=1, checkpoint=None,
                         log=said.append)
    assert report.twins == 2 and open_table(out).attrs["complete"] == 1
    assert any(line.startswith(f"could not write {keys_file}") for line in said), said
    assert any(line.startswith("looking for entries of the same cropped problem among the 4 ")
               for line in said), said
    assert not keys_file.with_name(keys_file.name + ".tmp").exists()


@pytest.mark.parametrize("stop", ["ctrl-c", "sigterm"])
def test_keys_found_before_a_stop_in_the_plan_are_kept(tmp_path, monkeypatch, stop):
    """Ctrl-C, or a batch system's time limit (SIGTERM), during the plan (minutes for a
    large table): the keys found so far are written. SIGTERM is handled like Ctrl-C there,
    rather than by the signal's default, which ends the process at once."""
    import os
    import signal

    import pbgrid.refine
    from pbgrid.table.build import _keys_path
    from pbgrid.table.executor import Terminated
    from pbgrid.table.twins import read_keys

    real, calls = pbgrid.refine.cropped_problem_key, []

    def stopped_after_two(*args, **kwargs):
        if len(calls) == 2:
            if stop == "ctrl-c":
                raise KeyboardInterrupt
            os.kill(os.getpid(), signal.SIGTERM)     # delivered before the next bytecode
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(pbgrid.refine, "cropped_problem_key", stopped_after_two)
    out = tmp_path / "t.nc"
    with pytest.raises(KeyboardInterrupt if stop == "ctrl-c" else Terminated):
        build_table(parse_spec(TWINS), out, workers=1, checkpoint=None)
    header = json.loads(journal_path(out).read_text().splitlines()[0])
    assert len(read_keys(_keys_path(journal_path(out)), header)) == 2


def test_a_resumed_journal_keeps_its_copies_and_counts_them(tmp_path, monkeypatch):
    # Interrupted after the first solve (its twin copied into the journal), then resumed:
    # the copy is read back with its source, not solved again, and the history counts
    # both runs' copies.
    from pbgrid.table import executor as executor_module

    calls = []

    def fake_map(jobs, **kwargs):
        calls.append([(pair.length, pair.angle) for pair, _, _ in jobs])
        for position, (pair, _, _) in enumerate(jobs):
            if len(calls) == 1 and position == 1:
                raise KeyboardInterrupt
            yield position, fake_record(pair)

    monkeypatch.setattr(executor_module, "map_entries", fake_map)
    out = tmp_path / "t.nc"
    with pytest.raises(KeyboardInterrupt):
        build_table(parse_spec(TWINS), out, workers=1, checkpoint=None)
    lines = journal_path(out).read_text().splitlines()[1:]
    first = [json.loads(line) for line in lines]
    assert len(first) == 2 and sum("twin_of" in r for r in first) == 1
    report = build_table(parse_spec(TWINS), out, workers=1, checkpoint=None)
    # The resume solves only the other angle's leader, and copies its twin.
    assert len(calls[1]) == 1 and calls[1][0][1] != calls[0][0][1]
    assert report.reused == 2 and report.computed == 1 and report.twins == 1
    ds = open_table(out)
    assert "2 entries copied from the same cropped problem" in ds.attrs["history"]
    assert np.all(ds["status"].values == STATUS["ok"])


def test_no_key_where_compute_force_refuses_the_plate():
    # A budget that fits the cropped ladder of the short plate but not the whole-plate
    # check of the long one: compute_force refuses the long plate, so it is no twin.
    short, long = (pbgrid.PlatePair(L, 1.0, 150.0) for L in (6.0, 50.0))
    options = {"accuracy": 1e-2, "max_unknowns": 100_000}
    pbgrid.compute_force(short, U2, **options)
    with pytest.raises(ValueError, match="max_unknowns"):
        pbgrid.compute_force(long, U2, **options)
    assert cropped_problem_key(short, U2, **options) is not None
    assert cropped_problem_key(long, U2, **options) is None
    spec = parse_spec(TWINS.replace("length = [6, 8]", "length = [6, 50]").replace(
        "angle = [120, 150]", "angle = [150]").replace(
        "accuracy = 1e-2", "accuracy = 1e-2\nmax_unknowns = 100000"))
    assert twin_plan(spec, {}, [0, 1]) == ({}, {})


def test_no_twins_option_reaches_the_build(tmp_path, monkeypatch):
    from pbgrid.cli import main
    from pbgrid.table import build as build_module

    seen = {}

    class Stop(Exception):
        pass

    def fake_build(*args, **kwargs):
        seen.update(kwargs)
        raise Stop

    monkeypatch.setattr(build_module, "build_table", fake_build)
    spec = tmp_path / "twins.toml"
    spec.write_text(TWINS)
    for argv, wanted in (([], True), (["--no-twins"], False)):
        seen.clear()
        try:  # the command may report the stop as an error; only the call matters here
            main(["table", "build", str(spec), "--out", str(tmp_path / "t.nc"), *argv])
        except Stop:
            pass
        assert seen["twins"] is wanted


@pytest.mark.slow
def test_a_resumed_build_copies_from_finished_entries(built, tmp_path):
    _, ds = built
    # Only the length-8 entries finished, as if the build had stopped there.
    seed = tmp_path / "seed.nc"
    solved = build_table(parse_spec(TWINS.replace("length = [6, 8]", "length = [8]")),
                         seed, workers=1, checkpoint=None)
    assert solved.computed == 2
    out = tmp_path / "resumed.nc"
    said = []
    report = build_table(parse_spec(TWINS), out, workers=1, checkpoint=None, reuse=[seed],
                         log=said.append)
    assert any("copying 2 from finished entries" in line for line in said), said
    # The two length-6 entries come from the length-8 ones: nothing is solved.
    assert report.twins == 2 and report.computed == 0 and not journal_path(out).exists()
    again, eight = open_table(out), open_table(seed).sel(length=8.0)
    for name in ("F_total", "x_center", "status"):
        for L in (6.0, 8.0):
            np.testing.assert_array_equal(again[name].sel(length=L).values,
                                          eight[name].values, err_msg=name)
    assert np.all(again["seconds"].sel(length=6.0).values == 0.0)
    np.testing.assert_allclose(again["moment"].values, ds["moment"].values, rtol=1e-3)


def test_plan_takes_a_solve_rather_than_a_copy_as_the_source():
    # Lengths 2, 6, 8 and 12 at 150 degrees: flat indices 0-3; length 2 is not cropped.
    spec = parse_spec(TWINS.replace("angle = [120, 150]", "angle = [150]").replace(
        "length = [6, 8]", "length = [2, 6, 8, 12]"))
    six, eight = 1, 2
    record = {"F_total": 2.0, "x_center": 0.25, "moment": 0.0, "status": STATUS["ok"],
              "seconds": 1.5, "message": None}
    copy = twin_record(record, eight, spec.job(six)[0])
    assert copy["twin_of"] == eight and copy["seconds"] == 0.0 and json.dumps(copy)
    centroid = pbgrid.PlatePair(6.0, 1.0, 150.0).centroid[0]
    assert copy["moment"] == (0.25 - centroid) * 2.0 and copy["F_total"] == 2.0
    # Length 12 takes the solve at 8, not the copy at 6; length 2 is solved on its own.
    copies, waiting = twin_plan(spec, {six: copy, eight: record}, [0, 3])
    assert copies == {3: eight} and waiting == {}
    # Nothing finished: the first in the order is solved and the others wait for it.
    copies, waiting = twin_plan(spec, {}, [3, 0, 1, 2])
    assert copies == {} and waiting == {3: [1, 2]}
    # A failed entry is no source: it is solved again, and its twins wait for it.
    failed = dict(record, status=STATUS["failed"])
    copies, waiting = twin_plan(spec, {eight: failed}, [0, 1, 2, 3])
    assert copies == {} and waiting == {1: [2, 3]}

"""Table validation: off-node samples stored in the file, their summary, real solves."""

import contextlib
import json
import math

import numpy as np
import pytest

import pbgrid
from pbgrid.interpolate import DEFAULT_SCALES, load_table
from pbgrid.table import validate as VAL
from pbgrid.table.schema import STATUS, open_table

from tablefile import write_table

AXES = {"length": np.array([2.0, 4.0, 8.0]), "gap": np.array([0.5, 1.0, 2.0, 4.0]),
        "angle": np.array([0.0, 45.0]), "potential": np.array([2.0, 4.0])}


def exact_force(length, gap, angle, potential):
    """A force the default rule reproduces exactly: log F linear in log L and in the gap,
    log-linear in the angle's coordinate and linear in log u0."""
    X = np.arcsinh(np.asarray(angle) / DEFAULT_SCALES["angle"])
    return 3.0 * length * np.exp(-gap + 0.1 * X) * potential ** 2


@pytest.fixture
def fake_solver(monkeypatch):
    """compute_entry replaced by `exact_force`, perturbed by 2 % where angle > 30, and run
    in this process whatever the workers (the command line's pool would not see it);
    returns the list of the pairs it was given."""
    from pbgrid.table import entry

    seen = []

    def compute_entry(pair, surface, options):
        seen.append(pair)
        F = exact_force(pair.length, pair.gap, pair.angle, surface.value)
        F *= 1.02 if pair.angle > 30 else 1.0
        return {"F_total": F, "F_osmotic": 0.9 * F, "F_maxwell": 0.1 * F,
                "x_center": 0.5 * pair.length, "moment": 0.0, "error_estimate": 1e-6 * F,
                "seconds": 0.01, "unknowns": 1, "status": 1, "message": None}

    monkeypatch.setattr(entry, "compute_entry", compute_entry)
    solve = VAL._solve
    monkeypatch.setattr(VAL, "_solve", lambda jobs, workers, progress, log, book=None:
                        solve(jobs, 1, progress, log, book))
    return seen


def small_table(path, attrs=None, status=None):
    grids = np.meshgrid(*AXES.values(), indexing="ij")
    F = exact_force(*grids)
    L = grids[0]
    return write_table(path, AXES, {"F_total": F, "F_maxwell": 0.1 * F, "x_center": 0.5 * L},
                       fixed={"thickness": 0.0}, attrs={"atol": 1e-3, **(attrs or {})},
                       status=status)


def test_default_samples():
    assert VAL.default_samples(100) == VAL.MIN_SAMPLES
    assert VAL.default_samples(10_000) == 300
    assert VAL.default_samples(10 ** 7) == VAL.MAX_SAMPLES


def test_samples_lie_between_nodes_uniformly_in_the_coordinate():
    from pbgrid.interpolate import ForceTable

    axes = {"length": np.array([2.0, 8.0, 32.0]), "gap": np.array([0.1, 10.0])}
    F = np.ones((3, 2))
    table = ForceTable(axes, {"F_total": F, "F_maxwell": 0 * F, "x_center": F},
                       "potential", fixed={"angle": 0.0, "potential": 1.0, "thickness": 0.0})
    points = VAL.sample_points(table, 4000, seed=1)
    # Length is log: each cell gets half of the samples, uniform in log length.
    u = np.log(points["length"] / 2.0) / np.log(4.0)
    assert np.histogram(u, bins=4, range=(0, 2))[0] == pytest.approx([1000] * 4, rel=0.1)
    assert np.all((points["gap"] >= 0.1) & (points["gap"] <= 10.0))
    assert np.all(points["angle"] == 0.0) and np.all(points["potential"] == 1.0)
    again = VAL.sample_points(table, 4000, seed=1)
    assert all(np.array_equal(points[k], again[k]) for k in points)


def test_validation_is_stored_in_the_file(tmp_path, fake_solver, capsys):
    path = small_table(tmp_path / "t.nc")
    before = open_table(path)
    report = VAL.validate_table(path, samples=40, seed=3, workers=1)
    ds = open_table(path)
    assert ds.sizes["sample"] == 40
    # The entries are untouched, the rule and the validation are added.
    for name in ("F_total", "x_center", "status"):
        np.testing.assert_array_equal(ds[name].values, before[name].values)
    assert ds.attrs["interpolation_axes"] == "length gap angle potential"
    assert ds.attrs["validation_samples"] == 40 and ds.attrs["validation_seed"] == 3
    solved = ds["validation_F_total"].values
    looked = ds["validation_F_total_table"].values
    # The lookup of the same points, and the fake solver's 2 % where angle > 30.
    want = exact_force(ds["validation_length"].values, ds["validation_gap"].values,
                       ds["validation_angle"].values, ds["validation_potential"].values)
    np.testing.assert_allclose(looked, load_table(path).force(
        length=ds["validation_length"].values, gap=ds["validation_gap"].values,
        angle=ds["validation_angle"].values, potential=ds["validation_potential"].values).total)
    inclined = ds["validation_angle"].values > 30
    np.testing.assert_allclose(solved, want * np.where(inclined, 1.02, 1.0), rtol=1e-12)
    np.testing.assert_allclose(ds["validation_F_total_error"].values, looked / solved - 1)
    summary = report.summary
    assert repr(summary) == repr(VAL.validation_summary(path))  # (NaN != NaN)
    assert summary["samples"] == summary["solved"] == 40
    assert inclined.any() and not summary["met"]
    # (asinh(F / a) is log(2 F / a) only to ~(a / 2F)^2 near the smallest forces)
    assert summary["F_total"]["max"] == pytest.approx(1 - 1 / 1.02, rel=1e-6)
    assert "validated" in str(report) and "F_total error  median" in str(report)
    worst = summary["worst"]
    assert worst["parameters"]["angle"] > 30
    assert set(worst["parameters"]) == {"length", "gap", "angle", "potential", "thickness"}
    assert worst["estimate"] == pytest.approx(1e-6) and "worst sample   1.96 % at" in str(report)
    # table info shows the distribution and the worst sample, in text and in JSON.
    import json

    from pbgrid.cli import main
    assert main(["table", "info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "F_total error  median" in text and "90th percentile" in text
    assert "worst sample   1.96 % at" in text and "targets        NOT met" in text
    # The rule in one line, the validation's raw attributes not again beside its summary,
    # and every line after the first indented (the history's too).
    assert "  interpolation  version 2: ln length cubic, gap cubic, asinh(angle/" in text
    assert "validation_samples" not in text and "interpolation_method" not in text
    assert all(line.startswith("  ") for line in text.splitlines()[1:]), text
    assert text.count("table validate") == 1
    assert main(["table", "info", str(path), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)["validation"]
    assert shown["F_total"]["p90"] == pytest.approx(summary["F_total"]["p90"])
    assert shown["worst"]["parameters"] == summary["worst"]["parameters"]
    # Validating again replaces the samples.
    VAL.validate_table(path, samples=12, seed=4, workers=1)
    assert open_table(path).sizes["sample"] == 12


def interrupted_validation(path, solves, fake_solver, monkeypatch, samples=20,
                           failing=None):
    """Validate ``path`` (seed 5) and stop it with Ctrl-C after ``solves``; the solve
    number ``failing`` (from 0), if given, fails."""
    from pbgrid.table import entry

    solve = entry.compute_entry

    def stop(*job):
        if len(fake_solver) == failing:
            fake_solver.append(job[0])
            return entry.failed_record("its worker died 3 times")
        if len(fake_solver) == solves:
            raise KeyboardInterrupt
        return solve(*job)

    monkeypatch.setattr(entry, "compute_entry", stop)
    with pytest.raises(KeyboardInterrupt):
        VAL.validate_table(path, samples=samples, seed=5, workers=1)
    monkeypatch.setattr(entry, "compute_entry", solve)


def test_an_interrupted_validation_resumes_from_its_journal(tmp_path, fake_solver,
                                                           monkeypatch):
    """The solves are journaled as they finish: a validation stopped after 7 of 20 takes
    them up again, solves only the other 13, stores what an uninterrupted one stores,
    and removes its journal."""
    whole = small_table(tmp_path / "whole.nc")
    VAL.validate_table(whole, samples=20, seed=5, workers=1)
    fake_solver.clear()
    path = small_table(tmp_path / "t.nc")
    journal = VAL.validation_journal_path(path)
    interrupted_validation(path, 7, fake_solver, monkeypatch)
    assert journal.name == "t.nc.validation.journal"
    assert len(journal.read_text().splitlines()) == 1 + 7
    assert "validation_F_total" not in open_table(path)
    # table info says so.
    from pbgrid.table.info import format_summary, table_summary

    summary = table_summary(path)
    assert summary["stopped_validation"] == {"journal": "t.nc.validation.journal",
                                             "samples": 20, "solved": 7}
    assert ("validating     stopped part way: 7 of 20 samples solved, in "
            "t.nc.validation.journal") in format_summary(summary)
    said = []
    VAL.validate_table(path, samples=20, seed=5, workers=1, log=said.append)
    assert table_summary(path)["stopped_validation"] is None
    assert len(fake_solver) == 7 + 13
    assert said == ["resuming the validation from t.nc.validation.journal: 7 of 20 samples "
                    "already solved"]
    assert not journal.exists()
    a, b = open_table(whole), open_table(path)
    for name in [v for v in a.variables if str(v).startswith("validation_")]:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


@pytest.mark.parametrize("other", [{"seed": 6}, {"seed": 5, "reference_atol": 1e-6},
                                   {"seed": 5, "reference_accuracy": 1e-4}],
                         ids=["other points", "other atol", "other accuracy"])
def test_a_validation_journal_of_other_samples_or_settings_is_discarded(
        tmp_path, fake_solver, monkeypatch, other):
    path = small_table(tmp_path / "t.nc")
    interrupted_validation(path, 3, fake_solver, monkeypatch)
    said = []
    VAL.validate_table(path, samples=20, workers=1, log=said.append, **other)
    assert len(fake_solver) == 3 + 20
    assert said == ["discarding t.nc.validation.journal: it is not a journal of these "
                    "samples and settings"]
    assert not VAL.validation_journal_path(path).exists()
    assert open_table(path).attrs["validation_seed"] == other["seed"]


def test_the_validation_journal_stays_locked_until_the_file_holds_the_solves(
        tmp_path, fake_solver, monkeypatch):
    from pbgrid.table.errors import JournalBusy
    from pbgrid.table.journal import Journal

    path = small_table(tmp_path / "t.nc")
    write = VAL.write_table
    seen = []

    def writing(ds, where):
        with pytest.raises(JournalBusy):
            Journal(VAL.validation_journal_path(path), {"validation_points": "x"})
        seen.append(where)
        return write(ds, where)

    monkeypatch.setattr(VAL, "write_table", writing)
    VAL.validate_table(path, samples=4, seed=1, workers=1)
    assert seen == [path] and not VAL.validation_journal_path(path).exists()


def test_failed_solves_in_a_validation_journal_are_tried_again(tmp_path, fake_solver,
                                                               monkeypatch):
    """A solve that failed (a worker killed, memory) is solved again on resuming, as a
    resumed build computes its failed entries again."""
    path = small_table(tmp_path / "t.nc")
    interrupted_validation(path, 4, fake_solver, monkeypatch, samples=6, failing=1)
    said = []
    report = VAL.validate_table(path, samples=6, seed=5, workers=1, log=said.append)
    assert said == ["resuming the validation from t.nc.validation.journal: 3 of 6 samples "
                    "already solved"]
    assert len(fake_solver) == 4 + 3          # the failed one and the two never reached
    assert report.summary["solved"] == 6


def test_journaled_solves_land_at_their_samples_whatever_order_the_workers_finish(
        monkeypatch):
    """With a pool, `map_entries` yields (position among the jobs it was given, record)
    in any order; the positions are those of the samples still to solve."""
    from pbgrid.table import executor

    class Book:
        def __init__(self):
            self.entries = {1: {"status": 1, "n": "journal 1"},
                            3: {"status": 3, "n": "journal 3, failed"}}
            self.appended = []

        def append(self, i, record):
            self.appended.append(i)

    def reversed_pool(jobs, **options):
        # A generator, as map_entries is (the caller closes it).
        yield from [(k, {"status": 1, "n": f"solved {job}"}) for k, job in
                    reversed(list(enumerate(jobs)))]

    monkeypatch.setattr(executor, "map_entries", reversed_pool)
    book = Book()
    records = VAL._solve(["a", "b", "c", "d", "e"], 2, False, None, book)
    assert [r["n"] for r in records] == ["solved a", "journal 1", "solved c", "solved d",
                                         "solved e"]
    assert book.appended == [4, 3, 2, 0]


def test_a_validation_running_on_the_same_table_is_refused(tmp_path, fake_solver):
    from pbgrid.table.journal import Journal

    path = small_table(tmp_path / "t.nc")
    with Journal(VAL.validation_journal_path(path), {"validation_points": "x"}):
        with pytest.raises(VAL.TableInputError, match="another validation of this table is "
                                                      "running"):
            VAL.validate_table(path, samples=5, workers=1)
    assert fake_solver == []


def test_stored_samples_are_looked_up_again_under_another_rule(tmp_path, fake_solver,
                                                                monkeypatch):
    import dataclasses

    import netCDF4

    from pbgrid.interpolate import default_rule
    from pbgrid.table import entry

    path = small_table(tmp_path / "t.nc")
    VAL.validate_table(path, samples=30, seed=5, workers=1)
    first = open_table(path)
    assert first.attrs["interpolation_version"] == 2
    # The file names the Hermite rule of version 1, as tables validated before the
    # spline did.
    hermite = dataclasses.replace(default_rule(tuple(AXES), 1e-3, AXES), cubic="hermite")
    with netCDF4.Dataset(path, "a") as nc:
        for key, value in hermite.attributes().items():
            nc.setncattr(key, value)

    def no_solves(*args):
        raise AssertionError("a stored validation must not solve")
    monkeypatch.setattr(entry, "compute_entry", no_solves)
    monkeypatch.setattr(VAL, "_solve", no_solves)     # the fixture solves through it
    points = {k: first[f"validation_{k}"].values for k in AXES}
    for rule, version in (("file", 1), ("default", 2)):
        report = VAL.validate_table(path, rule=rule, stored=True)
        ds = open_table(path)
        assert ds.attrs["interpolation_version"] == version
        assert load_table(path).rule.version == version
        assert ds.sizes["sample"] == 30 and ds.attrs["validation_seed"] == 5
        for name in ("F_total", "F_osmotic", "x_center", "status", "length", "angle"):
            np.testing.assert_array_equal(ds[f"validation_{name}"].values,
                                          first[f"validation_{name}"].values)
        np.testing.assert_array_equal(ds["validation_F_total_table"].values,
                                      load_table(path).force(**points).total)
        assert repr(report.summary) == repr(VAL.validation_summary(path))
    assert "looked up again, interpolation rule version 2" in ds.attrs["history"]
    # Back under the rule of the first validation, its lookups come back bit for bit.
    np.testing.assert_array_equal(ds["validation_F_total_table"].values,
                                  first["validation_F_total_table"].values)


def test_along_one_axis_keeps_the_others_on_nodes_and_stores_nothing(tmp_path, fake_solver,
                                                                      capsys):
    path = small_table(tmp_path / "t.nc")
    VAL.validate_table(path, samples=6, seed=1, workers=1)
    before = open_table(path)
    fake_solver.clear()
    report = VAL.validate_table(path, samples=30, seed=2, workers=1, along="gap")
    # The points solved: off the gap nodes, on the nodes of every other axis.
    solved = {name: np.array([getattr(p, name) for p in fake_solver])
              for name in ("length", "gap", "angle")}
    assert solved["gap"].size == 30 and not np.isin(solved["gap"], AXES["gap"]).any()
    for name in ("length", "angle"):
        assert np.isin(solved[name], AXES[name]).all(), name
    after = open_table(path)
    np.testing.assert_array_equal(after["validation_F_total"].values,
                                  before["validation_F_total"].values)
    assert after.attrs["history"] == before.attrs["history"]
    assert "along gap alone (not stored)" in str(report)
    assert report.summary["samples"] == report.summary["solved"] == 30
    points = VAL.sample_points(load_table(path), 30, 2, "gap")
    for name in ("length", "angle", "potential"):
        assert np.isin(points[name], AXES[name]).all(), name
    assert not np.isin(points["gap"], AXES["gap"]).any()
    assert (points["angle"] == 45.0).any() and (points["angle"] == 0.0).any()
    # The rule is exact for this force, so the only error is the fake solver's 2 % at 45.
    assert report.summary["F_total"]["max"] == pytest.approx(1 - 1 / 1.02, rel=1e-6)
    from pbgrid.cli import main
    fake_solver.clear()
    assert main(["table", "validate", str(path), "--samples", "3", "--along", "angle"]) == 0
    assert "along angle alone (not stored)" in capsys.readouterr().out
    angles = np.array([p.angle for p in fake_solver])
    assert angles.size == 3 and not np.isin(angles, AXES["angle"]).any()
    assert np.isin([p.gap for p in fake_solver], AXES["gap"]).all()
    with pytest.raises(ValueError, match="along = 'charge' is not an axis of .* give one of "
                                         "length, gap, angle, potential"):
        VAL.validate_table(path, samples=3, along="charge")
    with pytest.raises(ValueError, match=r"along = 'gap' \(--along\) .* stored = True "
                                         r"\(--stored\) .* give one or the other"):
        VAL.validate_table(path, stored=True, along="gap")


def test_stored_validation_input_errors(tmp_path, capsys):
    path = small_table(tmp_path / "t.nc")
    with pytest.raises(ValueError, match="no stored validation samples"):
        VAL.validate_table(path, stored=True)
    with pytest.raises(ValueError, match="leave samples and seed out"):
        VAL.validate_table(path, samples=3, stored=True)
    with pytest.raises(ValueError, match="rule = 'newest' must be one of file, default"):
        VAL.validate_table(path, rule="newest")
    from pbgrid.cli import main
    assert main(["table", "validate", str(path), "--stored", "--samples", "4"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--stored" in err and "--samples" in err
    assert main(["table", "validate", str(path), "--stored"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no stored validation samples" in err


def test_tighter_references_reach_the_solves_and_keep_the_tables_floor(
        tmp_path, fake_solver, monkeypatch, capsys):
    path = small_table(tmp_path / "t.nc")           # accuracy 1e-3, atol 1e-3
    given = []
    solve = VAL._solve

    def recording(jobs, workers, progress, log, book=None):
        given.extend(options for _, _, options in jobs)
        return solve(jobs, workers, progress, log, book)

    monkeypatch.setattr(VAL, "_solve", recording)
    report = VAL.validate_table(path, samples=5, seed=3, workers=1,
                                reference_accuracy=1e-4, reference_atol=1e-5)
    assert len(given) == 5
    assert all(o["accuracy"] == 1e-4 and o["atol"] == 1e-5 for o in given)
    ds = open_table(path)
    assert ds.attrs["validation_floor"] == 1e-3            # the target's floor: the table's
    assert ds.attrs["validation_reference_accuracy"] == 1e-4
    assert ds.attrs["validation_reference_atol"] == 1e-5
    assert report.summary["reference"] == {"accuracy": 1e-4, "atol": 1e-5}
    assert "references     solved to accuracy 0.0001, atol 1e-05" in str(report)
    # Looked up again, the stored samples keep the settings they were solved with.
    VAL.validate_table(path, stored=True)
    assert open_table(path).attrs["validation_reference_atol"] == 1e-5
    # By default the references take the table's accuracy and a hundredth of its atol,
    # so that they resolve 1 % at the floor.
    given.clear()
    VAL.validate_table(path, samples=2, seed=4, workers=1)
    assert len(given) == 2 and all(o["accuracy"] == 1e-3 and o["atol"] == 1e-5 for o in given)
    assert VAL.validation_summary(path)["reference"] == {"accuracy": 1e-3, "atol": 1e-5}
    assert open_table(path).attrs["validation_floor"] == 1e-3
    from pbgrid.cli import main
    given.clear()
    assert main(["table", "validate", str(path), "--samples", "2", "--reference-accuracy",
                 "2e-4", "--reference-atol", "1e-3"]) == 0
    assert given and all(o["accuracy"] == 2e-4 and o["atol"] == 1e-3 for o in given)
    capsys.readouterr()
    assert main(["table", "info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["validation"]["reference"] == {"accuracy": 2e-4, "atol": 1e-3}


@pytest.mark.parametrize("options, message", [
    ({"reference_accuracy": 1e-2}, "reference_accuracy = 0.01 is looser than the table's "
                                   "accuracy 0.001; give at most that"),
    ({"reference_atol": 0.1}, "reference_atol = 0.1 is looser than the table's atol 0.001"),
    ({"reference_accuracy": -1.0}, "reference_accuracy = -1"),
    ({"reference_atol": 1e-5, "stored": True}, r"reference_atol = 1e-05 sets new solves; "
                                               r"stored = True \(--stored\) keeps"),
])
def test_reference_settings_input_errors(tmp_path, options, message):
    path = small_table(tmp_path / "t.nc")
    with pytest.raises(ValueError, match=message):
        VAL.validate_table(path, samples=2, workers=1, **options) if not options.get(
            "stored") else VAL.validate_table(path, **options)


def test_reference_flags_are_one_line_errors(tmp_path, capsys):
    from pbgrid.cli import main

    path = small_table(tmp_path / "t.nc")
    for flags, words in ((["--reference-accuracy", "0"], "reference_accuracy = 0"),
                         (["--reference-atol", "nan"], "reference_atol = nan"),
                         (["--samples", str(10**13)],
                          "--samples 10000000000000 must be <= 1,000,000")):
        assert main(["table", "validate", str(path), *flags]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err, err
    assert main(["table", "validate", str(path), "--reference-atol", "tight"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--reference-atol 'tight' is not a number" in err


def test_summary_targets(tmp_path):
    path = small_table(tmp_path / "t.nc")
    assert VAL.validation_summary(path) == {"samples": 0}
    assert "none" in VAL.format_validation({"samples": 0})[0]
    ds = open_table(path)
    # The fourth is below the floor 1e-3; the worst above it (the fifth) comes after it, so
    # that an index into the samples above the floor is not mistaken for a sample's index.
    errors = np.array([1e-4, -2e-4, 2e-4, 3e-3, 5e-4])
    solved = np.array([10.0, 5.0, 1.0, 1e-4, 2.0])
    ds = ds.assign({
        "validation_F_total": ("sample", solved),
        "validation_F_total_table": ("sample", solved * (1 + errors)),
        "validation_status": ("sample", np.ones(5, dtype=np.int8)),
        "validation_x_center_error": ("sample", np.array([1e-3, 0, 0, 0, -2e-3]))})
    ds.attrs["validation_floor"] = 1e-3
    s = VAL.validation_summary(ds)
    assert s["above_floor"] == 4 and s["F_total"]["max"] == pytest.approx(5e-4)
    assert s["F_total"]["median"] == pytest.approx(2e-4)
    assert s["F_total"]["max_below_floor"] == pytest.approx(3e-7)
    assert s["x_center"]["max"] == pytest.approx(2e-3) and s["met"]
    # The worst sample above the floor is the fifth (5e-4); no parameters were stored.
    assert s["worst"] == {"relative": pytest.approx(5e-4), "F_total": 2.0, "parameters": {}}
    assert "worst sample   0.05 % at  (F_total 2)" in "\n".join(VAL.format_validation(s))
    assert s["short"] == 0 and "stopped short" not in "\n".join(VAL.format_validation(s))
    # Two references stopped short of their accuracy: counted and said.
    ds["validation_status"].values[[1, 4]] = 2
    s = VAL.validation_summary(ds)
    assert s["short"] == 2 and s["solved"] == 5
    assert "; 2 stopped short of it\n" in "\n".join(VAL.format_validation(s))
    ds["validation_F_total_table"].values[0] = 10.0 * 1.02
    assert not VAL.validation_summary(ds)["met"]


def test_the_target_allows_the_floor_within_a_hundred_times_it(tmp_path):
    """|error| <= max(1 % |F|, floor): an entry solved to the floor may be off by the floor,
    so 2 % of a force 20 times the floor (0.4 of the floor) meets it, 6 % (1.2) does not."""
    ds = open_table(small_table(tmp_path / "t.nc"))
    solved = np.array([10.0, 5.0, 1.0, 0.02, 2.0])
    errors = np.array([1e-4, -2e-4, 2e-4, 0.02, 5e-4])
    ds = ds.assign({
        "validation_F_total": ("sample", solved),
        "validation_F_total_table": ("sample", solved * (1 + errors)),
        "validation_status": ("sample", np.ones(5, dtype=np.int8)),
        "validation_x_center_error": ("sample", np.zeros(5))})
    ds.attrs["validation_floor"] = 1e-3
    s = VAL.validation_summary(ds)
    assert s["above_floor"] == 5 and s["F_total"]["max"] == pytest.approx(0.02)
    assert s["F_total"]["max_of_target"] == pytest.approx(0.4) and s["met"]
    assert ("of the target  largest |error| / max(1 % |F_total|, 0.001): 0.4"
            in "\n".join(VAL.format_validation(s)))
    ds["validation_F_total_table"].values[3] = 0.02 * 1.06
    s = VAL.validation_summary(ds)
    assert s["F_total"]["max_of_target"] == pytest.approx(1.2) and not s["met"]
    # Far above the floor the target is 1 %: 1.5 % of a force of 1 is 1.5 of it.
    ds["validation_F_total_table"].values[3] = 0.02
    ds["validation_F_total_table"].values[2] = 1.015
    s = VAL.validation_summary(ds)
    assert s["F_total"]["max_of_target"] == pytest.approx(1.5) and not s["met"]
    assert s["worst_of_target"]["F_total"] == 1.0
    assert s["worst_of_target"]["relative"] == pytest.approx(0.015)
    table = ds["validation_F_total_table"].values
    table[:] = solved * (1 + errors)
    assert VAL.validation_summary(ds)["met"]
    # Each of the others alone: the median above the floor, x_center, a sample below the
    # floor off by more than the floor.
    table[:] = solved * 1.002
    s = VAL.validation_summary(ds)
    assert s["F_total"]["max_of_target"] == pytest.approx(0.2) and not s["met"]
    table[:] = solved * (1 + errors)
    ds["validation_x_center_error"].values[0] = 0.011
    assert not VAL.validation_summary(ds)["met"]
    ds["validation_x_center_error"].values[0] = 0.0
    ds["validation_F_total"].values[1] = 5e-4
    table[1] = 5e-4 + 1.1e-3
    s = VAL.validation_summary(ds)
    assert s["above_floor"] == 4 and s["F_total"]["max_of_target"] == pytest.approx(1.1)
    assert not s["met"]
    # A failed or unsolved sample is left out, whatever its numbers.
    ds["validation_status"].values[1] = STATUS["failed"]
    s = VAL.validation_summary(ds)
    assert s["solved"] == 4 and s["met"]
    ds["validation_status"].values[1] = 1
    table[1] = np.nan
    assert VAL.validation_summary(ds)["met"]
    # Without a floor 2 % of 0.02 is 2 of the target, and a force of 0 allows no error.
    ds.attrs["validation_floor"] = 0.0
    assert VAL.validation_summary(ds)["F_total"]["max_of_target"] == pytest.approx(2.0)
    table[3] = solved[3]
    ds["validation_F_total"].values[1] = 0.0
    table[1] = 1e-30
    s = VAL.validation_summary(ds)
    assert s["F_total"]["max_of_target"] == np.inf and not s["met"]
    table[1] = 0.0
    assert VAL.validation_summary(ds)["met"]


@pytest.mark.slow
def test_validation_with_real_solves(tmp_path):
    """A 2 x 3 table of compute_force entries, validated by compute_force off the nodes:
    errors below the 1 % target wherever the ladder's own estimates are small."""
    from pbgrid.table.build import build_table
    from pbgrid.table.spec import parse_spec

    spec = parse_spec('surface = "potential"\nthickness = 0.0\n[axes]\nlength = [2.0, 3.0]\n'
                      'gap = [1.0, 1.5, 2.0]\nangle = [0.0]\npotential = [2.0]\n'
                      '[solver]\naccuracy = 1e-3\n', "tiny.toml")
    out = tmp_path / "tiny.nc"
    build_table(spec, out, workers=1)
    report = VAL.validate_table(out, samples=3, seed=0, workers=1)
    s = report.summary
    assert s["solved"] == 3
    assert s["F_total"]["max"] < 0.01, report
    assert s["x_center"]["max"] < 1e-6  # parallel plates: the centre, exactly
    ds = open_table(out)
    for i in range(3):
        f = pbgrid.compute_force(pbgrid.PlatePair(float(ds["validation_length"][i]),
                                                  float(ds["validation_gap"][i])),
                                 pbgrid.ConstantPotential(2.0), accuracy=1e-3,
                                 atol=float(ds.attrs["validation_reference_atol"]))
        assert float(ds["validation_F_total"][i]) == f.total
        assert math.isfinite(float(ds["validation_F_total_table"][i]))


SPEC = """surface = "potential"
[axes]
length = [2, 4, 8]
gap = [0.5, 1, 2, 4]
angle = [0, 45]
potential = [2, 4]
[solver]
accuracy = 1e-3
atol = 1e-3
"""


def test_a_finished_validated_table_built_again_is_left_as_it_is(tmp_path, fake_solver,
                                                                  capsys):
    """The build command run again over its finished table computes nothing, rewrites
    nothing and solves its validation again only when asked for other samples."""
    from pbgrid.cli import main
    from pbgrid.table.build import _finished_table, build_table

    spec = tmp_path / "t.toml"
    spec.write_text(SPEC)
    path = small_table(tmp_path / "t.nc", attrs={"spec": SPEC})
    VAL.validate_table(path, workers=1)
    solves, content = len(fake_solver), path.read_bytes()
    assert solves == VAL.default_samples(48) and VAL.stored_validation_current(path)
    said = []
    report = build_table(spec, path, workers=1, log=said.append)
    assert report.unchanged and report.computed == 0 and report.counts["ok"] == 48
    assert "already built from this spec" in report.summary()
    assert any("already this spec's finished table" in m for m in said), said
    assert main(["table", "build", str(spec), "--out", str(path)]) == 0
    assert "its validation is already stored" in capsys.readouterr().out
    assert path.read_bytes() == content and len(fake_solver) == solves
    # Other samples than the stored ones: validated again, the entries still untouched.
    assert not VAL.stored_validation_current(path, samples=11)
    assert main(["table", "build", str(spec), "--out", str(path),
                 "--validate-samples", "11"]) == 0
    assert "validated" in capsys.readouterr().out and len(fake_solver) == solves + 11
    assert open_table(path).attrs["validation_samples"] == 11
    # A validation stopped part way (its journal there) is not current.
    VAL.validation_journal_path(path).write_text("")
    assert not VAL.stored_validation_current(path, samples=11)
    VAL.validation_journal_path(path).unlink()
    # Not this spec's finished table: another node, a missing or failed entry, a partial
    # file, other numerics.
    header = {"numerics": open_table(path).attrs["numerics_fingerprint"]}
    from pbgrid.table.spec import parse_spec
    assert _finished_table(parse_spec(SPEC), path, header) is not None
    assert _finished_table(parse_spec(SPEC.replace("[2, 4]", "[2, 5]")), path, header) is None
    assert _finished_table(parse_spec(SPEC), path, {"numerics": "0" * 16}) is None
    for status, complete in ((0, 0), (3, 1), (1, 0)):
        marks = np.ones((3, 4, 2, 2), dtype=np.int8)
        marks[0, 0, 0, 0] = status
        other = small_table(tmp_path / f"s{status}{complete}.nc",
                            attrs={"spec": SPEC, "complete": np.int8(complete)},
                            status=marks)
        assert _finished_table(parse_spec(SPEC), other, header) is None, (status, complete)


@pytest.mark.slow      # a command, its pool and their solves: about 10 s
def test_sigterm_stops_a_validation_like_ctrl_c(tmp_path):
    """A batch system's SIGTERM during the solves: the samples solved so far stay in the
    journal, the workers go with the command, which exits with 143 and says so."""
    import os
    import signal
    import subprocess
    import sys
    import time

    path = small_table(tmp_path / "t.nc", attrs={"accuracy": 1e-2,
                                                 "max_unknowns": np.int64(20000)})
    journal = VAL.validation_journal_path(path)
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "pbgrid", "table", "validate", str(path),
                             "--samples", "200", "--workers", "2"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    children = set()
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            task = f"/proc/{proc.pid}/task/{proc.pid}/children"
            with contextlib.suppress(OSError):
                children |= {int(c) for c in open(task).read().split()}
            if journal.exists() and len(journal.read_text().splitlines()) >= 3:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    # One line, saying how it stopped and what was kept.
    assert "terminated (SIGTERM): the " in err and "samples solved so far are in" in err, err
    assert err.count("terminated") == 1, err
    kept = len(journal.read_text().splitlines()) - 1
    assert 2 <= kept < 200
    assert children
    # The worker processes end with the command (the resource tracker soon after).
    deadline = time.monotonic() + 30
    alive = set(children)
    while alive and time.monotonic() < deadline:
        for pid in list(alive):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                alive.discard(pid)
        time.sleep(0.1)
    assert not alive, alive

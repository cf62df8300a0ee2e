"""Building tables: every entry equals a direct compute_force call, the same values with 1
and 2 workers, interrupted builds resume, the file records its provenance; the commands.

The entries are tiny (length 2, gaps 1-2, accuracy 1e-2, a 20000-node budget under which
the inclined pairs do not fit and fail), so a build is dominated by starting its workers.
"""

import contextlib
import json
import re
import shutil
import subprocess
import warnings

import numpy as np
import pytest

import pbgrid
from pbgrid.cli import main
from pbgrid.settings import NUMERICS
from pbgrid.table import open_table
from pbgrid.table import executor as executor_module
from pbgrid.table.build import build_table, journal_path
from pbgrid.table.errors import TableInputError
from pbgrid.table.schema import REQUIRED_ATTRS, STATUS, VARIABLES
from pbgrid.table.spec import parse_spec

TINY = """\
title = "tiny test table"
surface = "potential"
[axes]
length = [2]
gap = [1, 2]
angle = [0, 30]
potential = [1, 2]
[solver]
accuracy = 1e-2
max_unknowns = 20000
"""
# What every build must reproduce exactly (seconds is a timing, not a result).
COMPARED = ("F_total", "F_osmotic", "F_maxwell", "x_center", "moment", "error_estimate",
            "unknowns", "status")


def direct_values(spec) -> dict:
    """The entries computed here with pbgrid.compute_force, one call each, classified as
    the table documents: an exception is failed, a RuntimeWarning accuracy_not_met."""
    out = {name: np.zeros(spec.shape, dtype=VARIABLES[name][0]) for name in COMPARED}
    for i in range(spec.size):
        p = spec.parameters(i)
        pair = pbgrid.PlatePair(p["length"], p["gap"], p["angle"], p["thickness"])
        surface = pbgrid.ConstantPotential(p["potential"])
        where = np.unravel_index(i, spec.shape)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                force = pbgrid.compute_force(pair, surface, accuracy=spec.accuracy,
                                             atol=spec.atol, max_unknowns=spec.max_unknowns)
        except ValueError:
            for name in COMPARED[:-2]:
                out[name][where] = np.nan
            out["unknowns"][where] = 0
            out["status"][where] = STATUS["failed"]
            continue
        for name, attr in (("F_total", "total"), ("F_osmotic", "osmotic"),
                           ("F_maxwell", "maxwell"), ("x_center", "x_center"),
                           ("moment", "moment"), ("error_estimate", "error_estimate"),
                           ("unknowns", "unknowns")):
            out[name][where] = getattr(force, attr)
        missed = any(issubclass(w.category, RuntimeWarning) for w in caught)
        out["status"][where] = STATUS["accuracy_not_met" if missed else "ok"]
    return out


def assert_same_entries(a, b):
    for name in COMPARED:
        np.testing.assert_array_equal(np.asarray(a[name]), np.asarray(b[name]), err_msg=name)


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def built(spec_file, tmp_path_factory):
    """The tiny table built with two worker processes: (report, path, dataset)."""
    out = tmp_path_factory.mktemp("built") / "tiny.nc"
    report = build_table(spec_file, out, workers=2, checkpoint=None)
    return report, out, open_table(out)


def test_the_history_names_the_spec_by_its_file_name(built, spec_file):
    # Not its directory, which is one machine's.
    history = built[2].attrs["history"]
    assert ": table build tiny.toml" in history and str(spec_file.parent) not in history


def test_every_entry_equals_a_direct_compute_force_call(built):
    report, _, ds = built
    spec = parse_spec(TINY)
    direct = direct_values(spec)
    statuses = set(np.unique(direct["status"]).tolist())
    # Both paths are exercised: if this fails, pick a budget under which some entries fit.
    assert STATUS["ok"] in statuses and STATUS["failed"] in statuses, statuses
    assert_same_entries(ds, direct)
    assert report.entries == 8 and report.reused == 0 and report.computed == 8
    assert report.counts["failed"] == len(report.failures) == int(
        np.count_nonzero(direct["status"] == STATUS["failed"]))
    assert all("max_unknowns" in f["message"] for f in report.failures)


def test_file_records_provenance_and_reads_back(built):
    _, out, ds = built
    for name, (dtype, *_) in VARIABLES.items():
        assert ds[name].dtype == dtype
        assert ds[name].dims == ("length", "gap", "angle", "potential")
    for name in REQUIRED_ATTRS:
        assert name in ds.attrs, name
    attrs = ds.attrs
    assert attrs["pbgrid_version"] == pbgrid.__version__
    assert json.loads(attrs["numerics"]) == NUMERICS.as_dict()
    assert attrs["numerics_fingerprint"] == NUMERICS.fingerprint
    assert attrs["numerics_version"] == NUMERICS.version
    assert attrs["spec"] == TINY and attrs["title"] == "tiny test table"
    # The tiny spec names no atol: the default floor is compute_force's.
    assert (attrs["accuracy"], attrs["atol"], attrs["max_unknowns"]) == (
        1e-2, NUMERICS.force_atol, 20000)
    assert attrs["complete"] == 1 and attrs["surface"] == "potential"
    failures = json.loads(attrs["failures"])
    assert len(failures) == attrs["entries_failed"] > 0
    assert set(failures[0]) == {"length", "gap", "angle", "potential", "thickness", "message"}
    assert attrs["entries_ok"] + attrs["entries_failed"] + attrs["entries_accuracy_not_met"] \
        == 8 and attrs["entries_not_computed"] == 0
    assert float(ds["thickness"]) == 0.0
    ok = ds["status"].values == STATUS["ok"]
    assert np.all(ds["seconds"].values > 0) and np.all(ds["unknowns"].values[ok] > 0)
    # One file, no journal or temporary file left beside it.
    assert sorted(p.name for p in out.parent.iterdir()) == ["tiny.nc"]
    if shutil.which("ncdump") is None:
        pytest.skip("ncdump not installed (Debian: apt-get install netcdf-bin)")
    header = subprocess.run(["ncdump", "-h", str(out)], capture_output=True, text=True,
                            check=True).stdout
    assert "double F_total(length, gap, angle, potential)" in header
    assert ":pbgrid_table_format = 1" in header


@pytest.mark.slow
def stopped_after(count):
    """The executor's map_entries, with a Ctrl-C once ``count`` entries are out."""
    real = executor_module.map_entries

    def stopped(*args, **kwargs):
        with contextlib.closing(real(*args, **kwargs)) as results:
            for k, item in enumerate(results):
                if k == count:
                    raise KeyboardInterrupt
                yield item

    return stopped


def test_interrupted_build_writes_a_partial_file_and_one_worker_resumes(
        built, spec_file, tmp_path, monkeypatch, capsys):
    """Stopped after 6 entries (Ctrl-C), the file says it is incomplete; the same command
    resumes with one worker (and slice by slice: the order may change on resuming), reuses
    the finished entries and ends with the values of the two-worker build."""
    real = executor_module.map_entries
    monkeypatch.setattr(executor_module, "map_entries", stopped_after(6))
    out = tmp_path / "tiny.nc"
    with pytest.raises(KeyboardInterrupt):
        build_table(spec_file, out, workers=1, checkpoint=None)
    partial = open_table(out)
    assert partial.attrs["complete"] == 0
    assert partial.attrs["entries_not_computed"] == 2
    done = partial["status"].values != STATUS["not_computed"]
    for name in COMPARED:
        np.testing.assert_array_equal(partial[name].values[done], built[2][name].values[done])
    assert journal_path(out).exists()
    finished = int(np.count_nonzero(np.isin(partial["status"].values,
                                            [STATUS["ok"], STATUS["accuracy_not_met"]])))

    monkeypatch.setattr(executor_module, "map_entries", real)
    calls = fake_validation(monkeypatch)
    code = main(["table", "build", str(spec_file), "--out", str(out), "--workers", "1",
                 "--validate-samples", "7", "--slice-by", "angle"])
    stdout, stderr = capsys.readouterr()
    # The build validates the finished file with the lookup side's validate_table.
    # (with the build's --workers)
    assert calls == [(str(out), 7, 0, 1, 1)] and "validated" in stdout
    # Failed entries are tried again and fail again; the build says so with status 1.
    assert code == 1
    assert f"reusing {finished} of 8 entries" in stderr
    assert stderr.strip().splitlines()[-1].startswith("pbgrid: error: ")
    assert f"{finished} reused from the journal" in stdout
    final = open_table(out)
    assert final.attrs["complete"] == 1
    assert_same_entries(final, built[2])
    assert not journal_path(out).exists()


def fake_validation(monkeypatch):
    """Stand in for pbgrid.table.validate (the lookup side's module) and record its calls:
    (path, samples, seed, the file's complete flag at the time)."""
    import importlib.machinery
    import sys
    import types
    calls = []

    def validate_table(path, samples=None, seed=0, **options):
        calls.append((str(path), samples, seed, int(open_table(path).attrs["complete"]),
                      *(v for k, v in options.items() if k != "log")))
        return f"validated {path}"

    module = types.ModuleType("pbgrid.table.validate")
    module.__spec__ = importlib.machinery.ModuleSpec("pbgrid.table.validate", None)
    module.validate_table = validate_table
    monkeypatch.setitem(sys.modules, "pbgrid.table.validate", module)
    return calls


def test_validate_command_calls_validate_table(built, monkeypatch, capsys):
    calls = fake_validation(monkeypatch)
    out = built[1]
    assert main(["table", "validate", str(out), "--samples", "5", "--seed", "3"]) == 0
    assert calls == [(str(out), 5, 3, 1, "file", False, None, None, None, None)]
    assert capsys.readouterr().out.strip() == f"validated {out}"
    assert main(["table", "validate", str(out), "--along", "gap"]) == 0
    assert calls[-1] == (str(out), None, 0, 1, "file", False, "gap", None, None, None)
    assert main(["table", "validate", str(out), "--reference-accuracy", "1e-4",
                 "--reference-atol", "1e-6", "--workers", "1"]) == 0
    assert calls[-1] == (str(out), None, 0, 1, "file", False, None, 1e-4, 1e-6, 1)
    assert main(["table", "validate", str(out), "--workers", "0"]) == 2
    assert "--workers 0 must be >= 1" in capsys.readouterr().err


def test_validate_command_without_the_module_exits_1(built, monkeypatch, capsys):
    import pbgrid.table.cli as table_cli
    monkeypatch.setattr(table_cli, "VALIDATE_MODULE", "pbgrid.table.no_such_module")
    assert main(["table", "validate", str(built[1])]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "validation is not available" in err


def test_reuse_copies_the_entries_at_old_nodes_and_equals_a_fresh_build(built, tmp_path):
    _, old, old_ds = built
    finer = TINY.replace("gap = [1, 2]", "gap = [1, 1.5, 2]")
    spec = parse_spec(finer)
    report = build_table(spec, tmp_path / "finer.nc", workers=1, checkpoint=None,
                         reuse=[old])
    ds = open_table(tmp_path / "finer.nc")
    finished = int(np.count_nonzero(np.isin(old_ds["status"].values,
                                            [STATUS["ok"], STATUS["accuracy_not_met"]])))
    assert finished > 0 and report.copied == {str(old): finished}
    assert report.computed == spec.size - finished
    assert f"{finished} entries taken from tiny.nc" in ds.attrs["history"]
    # What a build computes from scratch, bit for bit.
    assert_same_entries(ds, direct_values(spec))
    # The copies carry the old file's timings: they were not computed again.
    kept = ds.sel(gap=[1.0, 2.0])
    ok = old_ds["status"].values == STATUS["ok"]
    np.testing.assert_array_equal(kept["seconds"].values[ok], old_ds["seconds"].values[ok])
    assert not journal_path(tmp_path / "finer.nc").exists()


def test_a_table_already_at_out_is_taken_not_computed_again(built, spec_file, tmp_path):
    """A build run again over its finished table (stopped while validating, say): the
    file's entries are taken, its failed ones tried again; one whose finished entries the
    build would drop (other settings, other nodes, not a table) is refused unless
    --fresh."""
    _, old, old_ds = built
    out = tmp_path / "tiny.nc"
    shutil.copy(old, out)
    said = []
    report = build_table(spec_file, out, workers=1, checkpoint=None, log=said.append)
    finished = int(np.count_nonzero(np.isin(old_ds["status"].values,
                                            [STATUS["ok"], STATUS["accuracy_not_met"]])))
    assert 0 < finished < report.entries
    assert report.copied == {str(out): finished}
    assert report.computed == report.entries - finished
    assert any("taking the entries of the table already at" in m for m in said), said
    assert_same_entries(open_table(out), old_ds)
    # The timings of the first build: nothing finished was solved again.
    ok = old_ds["status"].values == STATUS["ok"]
    np.testing.assert_array_equal(open_table(out)["seconds"].values[ok],
                                  old_ds["seconds"].values[ok])
    # One of other settings, or with entries at nodes this spec lacks: refused, since
    # the build would drop finished entries; --fresh replaces it.
    from pbgrid.table.build import _with_the_table_at_out

    for changed, words in (
            (("accuracy = 1e-2", "accuracy = 2e-2"),
             rf"already holds a table of {finished} finished entries built under other "
             r"settings \(--reuse .*accuracy"),
            (("length = [2]", "length = [2.5]"),
             rf"already holds {finished} finished entries, {finished} of them at nodes this "
             r"spec does not have, which this build would drop")):
        other = parse_spec(TINY.replace(*changed))
        with pytest.raises(TableInputError, match=words + r".*--fresh to replace it"):
            _with_the_table_at_out(other, out, [], said.append)
    # A spec with fewer nodes would drop the others too; --fresh builds it over the file.
    fewer = tmp_path / "fewer.toml"
    fewer.write_text(TINY.replace("gap = [1, 2]", "gap = [1]"))
    with pytest.raises(TableInputError, match="which this build would drop"):
        build_table(fewer, out, workers=1, checkpoint=None)
    assert_same_entries(open_table(out), old_ds)            # untouched
    report = build_table(fewer, out, workers=1, checkpoint=None, fresh=True)
    assert report.entries == open_table(out)["status"].size < old_ds["status"].size
    # A file that is not a table is not overwritten either.
    stray = tmp_path / "stray.nc"
    stray.write_bytes(b"not a table")
    with pytest.raises(TableInputError, match="a file that is not a pbgrid table"):
        build_table(spec_file, stray, workers=1, checkpoint=None)
    assert stray.read_bytes() == b"not a table"


def test_reuse_maps_a_fixed_parameter_onto_an_axis(built, tmp_path):
    _, old, old_ds = built
    spec = parse_spec(TINY.replace("[axes]", "[axes]\nthickness = [0, 0.5]").replace(
        "gap = [1, 2]", "gap = [1]").replace("angle = [0, 30]", "angle = [0]"))
    from pbgrid.table.reuse import reusable_entries
    copies = reusable_entries(spec, [old])
    # thickness 0 of the old table is the first node of the new axis; 0.5 it lacks.
    wanted = {i for i in range(spec.size) if spec.parameters(i)["thickness"] == 0.0}
    assert set(copies) == wanted
    for i, (name, record) in copies.items():
        p = spec.parameters(i)
        here = old_ds.sel(gap=p["gap"], angle=p["angle"], potential=p["potential"],
                          length=p["length"])
        assert name == str(old) and record["F_total"] == float(here["F_total"])


@pytest.mark.parametrize("change, words", [
    (("accuracy = 1e-2", "accuracy = 2e-2"), "built with accuracy 0.01, this build 0.02"),
    (("max_unknowns = 20000", "max_unknowns = 30000"), "max_unknowns 20000, this build 30000"),
    (("surface = \"potential\"", "surface = \"charge\""), "built with surface potential"),
    ("numerics", "built with numerics_fingerprint"),
])
def test_reuse_of_a_table_built_otherwise_is_refused(built, tmp_path, capsys, change, words):
    old = built[1]
    text = TINY
    if change == "numerics":
        import netCDF4
        copy = tmp_path / "other.nc"
        shutil.copy(old, copy)
        with netCDF4.Dataset(copy, "a") as nc:
            nc.numerics_fingerprint = "0123456789abcdef"
        old = copy
    else:
        text = TINY.replace(*change)
        if "charge" in change[1]:
            text = text.replace("potential = [1, 2]", "charge = [1, 2]")
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    out = tmp_path / "t.nc"
    code = main(["table", "build", str(spec), "--out", str(out), "--no-validate",
                 "--reuse", str(old)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and words in err, err
    assert "--reuse" in err and not out.exists() and not journal_path(out).exists()


def test_journal_of_another_spec_is_refused(spec_file, tmp_path, capsys):
    out = tmp_path / "t.nc"
    other = tmp_path / "other.toml"
    other.write_text(TINY.replace("gap = [1, 2]", "gap = [1, 3]"))
    from pbgrid.table.journal import Journal
    Journal(journal_path(out), {"spec": parse_spec(TINY).fingerprint}).close()
    code = main(["table", "build", str(other), "--out", str(out), "--no-validate"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "belongs to another build" in err and "--fresh" in err
    assert "there," not in err      # no table at --out to say how the specs differ
    # With the build's checkpoint file at --out, the refusal names what differs.
    from tablefile import write_table

    first = parse_spec(TINY)
    ones = np.ones(first.shape)
    write_table(out, dict(first.axes), {"F_total": ones, "F_maxwell": ones, "x_center": ones},
                fixed=first.fixed, attrs={"spec": TINY, "complete": np.int8(0)})
    other.write_text(TINY.replace("gap = [1, 2]", "gap = [1, 3]").replace(
        "accuracy = 1e-2", "accuracy = 2e-2"))
    code = main(["table", "build", str(other), "--out", str(out), "--no-validate"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert ("(the table at t.nc, which that build wrote, has another spec: axes.gap: 2 nodes "
            "1-2 there, 2 nodes 1-3 here; solver.accuracy 0.01 there, 0.02 here)") in err, err


def test_info_and_plot(built, tmp_path, capsys):
    _, out, ds = built
    assert main(["table", "info", str(out)]) == 0
    text = capsys.readouterr().out
    failed = ds.attrs["entries_failed"]
    assert f"entries        8: {8 - failed} ok, 0 accuracy not met, {failed} failed" in text
    assert "axis gap       2 values 1 .. 2" in text
    assert f"pbgrid {pbgrid.__version__}" in text and NUMERICS.fingerprint in text
    assert "worst error" in text and "failed         length=2" in text
    assert main(["table", "info", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["entries"]["failed"] == failed and summary["complete"] is True
    assert summary["axes"]["potential"] == [1.0, 2.0]
    ok = ds["status"].values == STATUS["ok"]
    relative = np.abs(ds["error_estimate"].values / ds["F_total"].values)[ok]
    assert summary["worst_error"]["relative"] == pytest.approx(relative.max(), rel=1e-12)
    # The inclined pairs fail, so the parallel ones are the one slice with every force.
    assert np.all(ds["status"].sel(angle=0.0).values == STATUS["ok"]) and failed
    assert summary["whole_slices"] == {"angle": [0.0]}
    assert "whole slices   angle 0\n" in text
    pytest.importorskip("matplotlib")
    figure = tmp_path / "tiny.png"
    assert main(["table", "plot", str(out), "--out", str(figure)]) == 0
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("kind", ["missing", "text", "truncated", "foreign"])
def test_bad_table_files_one_line_exit_2(built, tmp_path, capsys, kind):
    path = tmp_path / "bad.nc"
    if kind == "text":
        path.write_text("not netCDF\n")
    elif kind == "truncated":
        data = built[1].read_bytes()
        path.write_bytes(data[: len(data) * 2 // 3])
    elif kind == "foreign":
        import xarray as xr
        xr.Dataset({"t": ("x", np.arange(3.0))}).to_netcdf(path, engine="netcdf4")
    for command in (["info", str(path)], ["plot", str(path), "--out", str(tmp_path / "f.png")]):
        if command[0] == "plot":
            pytest.importorskip("matplotlib")
        code = main(["table", *command])
        out, err = capsys.readouterr()
        assert code == 2 and out == "" and err.count("\n") == 1, err
        assert err.startswith(f"pbgrid: error: {path}")


@pytest.mark.parametrize("argv, words", [
    (["build", "S", "--out", "t.nc", "--workers", "0"], "--workers 0 must be >= 1"),
    (["build", "S", "--out", "t.nc", "--workers", "two"], "not an integer"),
    (["build", "S", "--out", "t.nc", "--workers", "1" + "0" * 400],
     "--workers about 10^400: each worker process takes about"),
    (["validate", "t.nc", "--workers", "1" + "0" * 400], "--workers about 10^400"),
    (["build", "S", "--out", ""], "--out '.' is a directory"),
    (["build", "S", "--out", "t.nc", "--scheduler", "tcp://x:1", "--workers", "2"],
     "--workers applies to the local pool"),
    (["build", "S", "--out", "t.nc", "--scheduler", "tcp://x:1", "--cluster", "local"],
     "not allowed with argument"),
    (["build", "S", "--out", "nowhere/t.nc"], "does not exist"),
    (["build", "S", "--out", "S"], "must end in .nc"),       # would overwrite the spec
    (["build", "S", "--out", "t.txt"], "must end in .nc"),
    (["build", "S", "--out", "t.nc", "--checkpoint", "soon"], "--checkpoint"),
    (["build", "S", "--out", "t.nc", "--slice-by", "size"], "'size' is not an axis"),
    (["plot", "t.nc", "--out", "t.gif"], "must end in one of"),
    ([], "give a table command"),
])
def test_command_line_errors(spec_file, tmp_path, monkeypatch, capsys, argv, words):
    monkeypatch.chdir(tmp_path)
    argv = [str(spec_file) if a == "S" else a for a in argv]
    spec_text = spec_file.read_text()
    code = main(["table", *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "t.nc.journal").exists() and spec_file.read_text() == spec_text


# ---------------------------------------------------------------- heavier: slow
MEDIUM = TINY.replace("gap = [1, 2]", "gap = [1, 1.5, 2, 3]").replace(
    "angle = [0, 30]", "angle = [0]").replace("potential = [1, 2]", "potential = [1, 2, 4]"
).replace("max_unknowns = 20000", "max_unknowns = 30000")


@pytest.fixture(scope="module")
def medium(tmp_path_factory):
    """A 12-entry spec (all within budget) and its entries computed directly."""
    path = tmp_path_factory.mktemp("medium") / "medium.toml"
    path.write_text(MEDIUM)
    direct = direct_values(parse_spec(MEDIUM))
    assert np.all(direct["status"] == STATUS["ok"])
    return path, direct


def _command(spec, out, *extra):
    import os
    import sys
    from pathlib import Path
    src = str(Path(pbgrid.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [src] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    argv = [sys.executable, "-m", "pbgrid", "table", "build", str(spec), "--out", str(out),
            "--no-validate", "--no-progress", *extra]
    return argv, env


def _wait_for_entries(journal, count, process, timeout=600.0):
    import time
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if journal.exists() and journal.read_bytes().count(b"\n") >= 1 + count:
            return
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError(f"no {count} journaled entries within {timeout} s")


@pytest.mark.slow
def test_sigkilled_build_resumes_with_the_same_values(medium, tmp_path):
    import os
    import re
    import signal
    spec, direct = medium
    out = tmp_path / "m.nc"
    argv, env = _command(spec, out, "--workers", "2")
    process = subprocess.Popen(argv, env=env, start_new_session=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for_entries(journal_path(out), 3, process)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the builder and its workers, no warning
        process.communicate()
    assert not out.exists()
    kept = journal_path(out).read_bytes().count(b"\n") - 1
    assert 3 <= kept < 12
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    reused = int(re.search(r"reusing (\d+) of 12 entries", done.stderr).group(1))
    assert reused >= kept - 1 and reused >= 3  # a line cut by the kill is dropped
    assert f"{reused} reused from the journal; {12 - reused} computed" in done.stdout
    table = open_table(out)
    assert table.attrs["complete"] == 1
    assert_same_entries(table, direct)
    assert not journal_path(out).exists()


def _workers_of(pid):
    """Process ids of the spawned pool workers whose parent is ``pid`` (Linux /proc)."""
    from pathlib import Path
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == pid and b"spawn_main" in cmdline:
            found.append(int(stat.parent.name))
    return found


@pytest.mark.slow
@pytest.mark.skipif(not __import__("os").path.isdir("/proc"), reason="needs Linux /proc")
def test_killed_worker_chunk_is_redone(medium, tmp_path):
    import os
    import signal
    spec, direct = medium
    out = tmp_path / "m.nc"
    argv, env = _command(spec, out, "--workers", "2")
    process = subprocess.Popen(argv, env=env, start_new_session=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_entries(journal_path(out), 1, process)
        workers = _workers_of(process.pid)
        assert workers, "no pool workers found"
        os.kill(workers[0], signal.SIGKILL)
        stdout, stderr = process.communicate(timeout=900)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 0, stderr
    assert "a worker died" in stderr and "resubmitting" in stderr
    assert "12 entries (12 ok)" in stdout
    assert_same_entries(open_table(out), direct)


@pytest.mark.slow
def test_local_dask_cluster_gives_identical_values(built, spec_file, tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "tiny.nc"
    report = build_table(spec_file, out, cluster="local", workers=2, checkpoint=None)
    assert report.computed == 8
    assert_same_entries(open_table(out), built[2])


def test_each_checkpoint_logs_the_entries_finished_and_the_time_left(spec_file, tmp_path):
    lines = []
    build_table(spec_file, tmp_path / "t.nc", workers=1, checkpoint=1e-9, log=lines.append,
                progress=False)
    said = [line for line in lines if line.startswith("checkpoint: ")]
    # A checkpoint after every entry, each counting one more.
    assert [int(line.split()[1]) for line in said] == list(range(1, 9))
    assert all("of 8 entries finished" in line for line in said)
    first = said[0]
    assert first.startswith("checkpoint: 1 of 8 entries finished (1 by this run, ")
    assert "per minute); about " in first and first.endswith(" left at this run's rate")


def test_slice_by_finishes_and_writes_one_node_of_the_axis_at_a_time(built, spec_file,
                                                                     tmp_path):
    out = tmp_path / "t.nc"
    seen = []

    def log(line):
        if line.startswith("slice "):
            # The file as the slice's message is given: that slice and the ones before.
            status = open_table(out)["status"].transpose("gap", ...).values
            seen.append((line, [bool(np.all(status[k] != 0)) for k in range(2)],
                         [bool(np.any(status[k] != 0)) for k in range(2)]))

    build_table(spec_file, out, workers=1, checkpoint=None, log=log, progress=False,
                slice_by="gap", twins=False)
    assert [line.split(" finished")[0] for line, _, _ in seen] == ["slice gap = 1",
                                                                   "slice gap = 2"]
    # A finer spec of the parallel pairs (the others fail), reusing this table, finds the
    # old gaps' slices finished.
    lines = []
    finer = TINY.replace("gap = [1, 2]", "gap = [1, 1.5, 2]").replace("angle = [0, 30]",
                                                                     "angle = [0]")
    build_table(parse_spec(finer), tmp_path / "finer.nc", workers=1, checkpoint=None,
                log=lines.append, progress=False, slice_by="gap", reuse=[out])
    assert "slices of gap finished before this run: 1, 2" in lines
    failed = int(np.count_nonzero(built[2]["status"].sel(gap=1.0).values
                                  == STATUS["failed"]))
    assert seen[0][0].endswith(f"(4 of 8 entries finished; {failed} of the slice failed: "
                               f"not a whole table); written to {out}")
    assert seen[0][1:] == ([True, False], [True, False])
    # The last slice is left to the build's own write, which follows at once.
    assert not seen[1][0].endswith(str(out)) and seen[1][1:] == seen[0][1:]
    assert open_table(out).attrs["complete"] == 1
    # The order changes nothing of what is computed.
    assert_same_entries(open_table(out), built[2])


def test_a_finished_slice_of_an_interrupted_build_is_a_table_of_its_own(tmp_path,
                                                                       monkeypatch):
    """The route docs/tables.md gives: build by thickness, stop after the first slice;
    the partial file's slice is a whole table through `at`, and a spec at that thickness
    built with --reuse of it computes nothing and holds the same entries."""
    sliced = TINY.replace("gap = [1, 2]", "gap = [1]").replace("angle = [0, 30]",
                                                               "angle = [0]")
    real = executor_module.map_entries
    monkeypatch.setattr(executor_module, "map_entries", stopped_after(2))
    full = tmp_path / "full.nc"
    with pytest.raises(KeyboardInterrupt):
        build_table(parse_spec(sliced.replace("[axes]", "[axes]\nthickness = [0, 0.5]")),
                    full, workers=1, checkpoint=None, slice_by="thickness", progress=False)
    monkeypatch.setattr(executor_module, "map_entries", real)
    partial = open_table(full)
    assert partial.attrs["complete"] == 0
    assert np.all(partial["status"].sel(thickness=0.0).values == STATUS["ok"])
    assert np.all(partial["status"].sel(thickness=0.5).values == STATUS["not_computed"])
    report = build_table(parse_spec(sliced), tmp_path / "thin.nc", workers=1,
                         checkpoint=None, reuse=[full], progress=False)
    assert report.computed == 0 and report.copied == {str(full): 2}
    thin = open_table(tmp_path / "thin.nc")
    for name in COMPARED:
        np.testing.assert_array_equal(thin[name].values,
                                      partial[name].sel(thickness=0.0).values, err_msg=name)
    from pbgrid import load_table

    direct = load_table(full, allow_partial=True).at(thickness=0.0)
    table = load_table(tmp_path / "thin.nc")
    for u0 in (1.0, 1.5, 2.0):
        a = direct.force(length=2.0, gap=1.0, angle=0.0, potential=u0)
        b = table.force(length=2.0, gap=1.0, angle=0.0, potential=u0)
        assert a.total == pytest.approx(b.total, rel=1e-14)


def test_a_slice_with_failed_entries_is_said_not_whole(built, spec_file, tmp_path):
    lines = []
    build_table(spec_file, tmp_path / "t.nc", workers=1, checkpoint=None, log=lines.append,
                progress=False, slice_by="angle")
    failed = int(np.count_nonzero(built[2]["status"].sel(angle=30.0).values
                                  == STATUS["failed"]))
    said = [line for line in lines if line.startswith("slice ")]
    assert failed and not np.any(built[2]["status"].sel(angle=0.0).values == STATUS["failed"])
    assert said[0].startswith("slice angle = 0 finished (4 of 8 entries finished); written")
    # The last slice is written by the build's end, at once.
    assert said[1] == (f"slice angle = 30 finished (8 of 8 entries finished; {failed} of the "
                       "slice failed: not a whole table)")


@pytest.mark.parametrize("axis, words", [("charge", "is not an axis of the spec; its axes "
                                                   "are length, gap, angle, potential"),
                                         ("thickness", "(thickness is fixed)"),
                                         (["gap"], "(--slice-by) = ['gap'] is not an axis")])
def test_slice_by_names_an_axis_of_the_spec(spec_file, tmp_path, axis, words):
    from pbgrid.table.errors import TableInputError

    with pytest.raises(TableInputError, match=re.escape(words)):
        build_table(spec_file, tmp_path / "t.nc", workers=1, slice_by=axis)
    assert not journal_path(tmp_path / "t.nc").exists()


def test_a_checkpoint_by_slices_says_where_the_current_slice_stands(spec_file, tmp_path):
    lines = []
    build_table(spec_file, tmp_path / "t.nc", workers=1, checkpoint=1e-9, log=lines.append,
                progress=False, slice_by="gap", twins=False)
    said = [line.split("; slice ")[1] for line in lines if line.startswith("checkpoint: ")
            if "; slice " in line]
    # Four entries per slice: the first slice counts up to 3, the second from 0 (the
    # checkpoint after the last entry of a slice names the next one).
    assert [text.split(" finished")[0] for text in said] == (
        [f"gap = 1: {k} of 4" for k in (1, 2, 3)] + [f"gap = 2: {k} of 4" for k in range(4)])
    assert said[0].endswith(" left at this rate")


def test_progress_line_names_the_time_left_in_sensible_units():
    from pbgrid.table.build import _progress

    assert _progress(10, 100, 10, 90, 20.0) == (
        "checkpoint: 10 of 100 entries finished (10 by this run, 30 per minute); "
        "about 3 min left at this run's rate")
    assert _progress(40, 40320, 30, 36000, 60.0).endswith("about 20.0 h left at this run's rate")
    assert _progress(100, 100, 5, 0, 9.0).endswith("(5 by this run, 33.3 per minute)")


def test_a_reader_that_goes_away_does_not_cancel_the_validation(built, spec_file, tmp_path,
                                                                 monkeypatch, capsys):
    """`pbgrid table build ... | head -c1`: the build still validates its file, and still
    reports its failed entries (the tiny spec has four) on stderr, with status 1."""
    import os
    import sys

    calls = fake_validation(monkeypatch)
    out = tmp_path / "again.nc"
    read, write = os.pipe()
    os.close(read)
    stream = os.fdopen(write, "w")
    try:
        with monkeypatch.context() as m:
            m.setattr(sys, "stdout", stream)
            code = main(["table", "build", str(spec_file), "--out", str(out), "--workers",
                         "1", "--reuse", str(built[1]), "--no-progress"])
    finally:
        try:
            stream.close()
        except BrokenPipeError:
            pass
    assert calls == [(str(out), None, 0, 1, 1)]
    assert code == 1
    assert "4 of 8 entries failed" in capsys.readouterr().err.splitlines()[-1]


def test_an_out_that_cannot_take_the_table_is_refused_before_the_solves(spec_file, tmp_path,
                                                                      monkeypatch, capsys):
    """The table is written beside its name and renamed over it: a directory that takes no
    new file is refused at once (/proc, even for root), and so is a table to validate."""
    import pbgrid.table.schema as schema

    calls = fake_validation(monkeypatch)
    code = main(["table", "build", str(spec_file), "--out", "/proc/pbgrid-never.nc",
                 "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot write it" in err

    path = tmp_path / "t.nc"
    path.write_bytes(b"")

    def refuse(where):
        raise PermissionError(13, "Permission denied", str(where))

    monkeypatch.setattr(schema, "check_writable", refuse)
    assert main(["table", "validate", str(path), "--samples", "5"]) == 2
    err = capsys.readouterr().err
    assert "cannot write the validation into it (Permission denied)" in err and not calls


def test_out_equal_to_the_spec_is_refused_and_reuse_is_checked_on_a_finished_table(
        tmp_path, capsys):
    """--out naming the spec would overwrite it; a --reuse that does not exist is refused
    also when --out already holds the finished table (nothing to compute)."""
    spec = tmp_path / "s.nc"
    spec.write_text(TINY)
    assert main(["table", "build", str(spec), "--out", str(spec), "--workers", "1"]) == 2
    assert "is the spec itself" in capsys.readouterr().err and spec.read_text() == TINY
    from pbgrid.table.build import _finished_table
    from tablefile import write_table

    text = TINY.replace("angle = [0, 30]", "angle = [0]").replace("gap = [1, 2]", "gap = [1]")
    parsed = parse_spec(text)
    axes = dict(parsed.axes)
    ones = np.ones(parsed.shape)
    out = write_table(tmp_path / "t.nc", axes, {"F_total": ones, "F_maxwell": 0.1 * ones,
                                                "x_center": ones},
                      fixed=parsed.fixed, attrs={"spec": text, "accuracy": 1e-2,
                                                 "max_unknowns": np.int64(20000)})
    assert _finished_table(parsed, out, {"numerics": NUMERICS.fingerprint}) is not None
    (tmp_path / "t.toml").write_text(text)
    assert main(["table", "build", str(tmp_path / "t.toml"), "--out", str(out), "--no-validate",
                 "--reuse", str(tmp_path / "none.nc")]) == 2
    assert "none.nc: no such file" in capsys.readouterr().err


def test_ctrl_c_on_the_command_line_says_once_what_was_kept(spec_file, tmp_path, monkeypatch,
                                                           capsys):
    monkeypatch.setattr(executor_module, "map_entries", stopped_after(3))
    out = tmp_path / "t.nc"
    code = main(["table", "build", str(spec_file), "--out", str(out), "--workers", "1",
                 "--no-validate", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 130
    assert "pbgrid: interrupted: wrote the 3 of 8 entries finished so far to" in err, err
    assert err.count("interrupted") == 1, err
    assert open_table(out).attrs["complete"] == 0

"""The `pbgrid` command line: output contract, physical units, one-line errors, exit codes."""

import json
import math
import os
import runpy
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import pbgrid
from pbgrid import cli
from pbgrid.cli import JSON_KEYS, main

SMALL = ["--length", "2", "--gap", "1", "--potential", "2"]
FAST = SMALL + ["--spacing", "0.125"]


def run(capsys, *args):
    code = main(["force", *args] if args and args[0].startswith("--") else list(args))
    out, err = capsys.readouterr()
    return code, out, err


def table_value(out, key, column):
    """Number in a result row of the table: column 1 dimensionless, 2 SI."""
    for line in out.splitlines():
        words = line.split()
        if words and words[0] == key:
            return float(words[column])
    raise AssertionError(f"no row {key!r} in:\n{out}")


# ---------------------------------------------------------------- output contract
def test_json_single_solve_matches_library(capsys):
    code, out, err = run(capsys, *FAST, "--json")
    assert code == 0 and err == ""
    record = json.loads(out)
    assert tuple(record) == JSON_KEYS
    sol = pbgrid.solve(pbgrid.PlatePair(2.0, 1.0), pbgrid.ConstantPotential(2.0), spacing=0.125)
    force = pbgrid.midplane_force(sol)
    assert record["F_total"] == pytest.approx(force.total, rel=1e-12)
    assert record["F_osmotic"] == pytest.approx(force.osmotic, rel=1e-12)
    assert record["F_maxwell"] == pytest.approx(force.maxwell, rel=1e-12)
    assert record["x_center"] == pytest.approx(force.x_center, rel=1e-12)
    assert record["moment"] == pytest.approx(force.moment, abs=1e-9)
    assert record["error_estimate"] is None  # NaN from a single solve
    assert record["unknowns"] == sol.unknowns
    assert record["seconds"] >= 0


@pytest.mark.slow
def test_json_extrapolated_matches_compute_force(capsys):
    code, out, _ = run(capsys, *SMALL, "--angle", "10", "--accuracy", "0.05", "--json")
    assert code == 0
    record = json.loads(out)
    assert tuple(record) == JSON_KEYS
    force = pbgrid.compute_force(pbgrid.PlatePair(2.0, 1.0, angle=10.0),
                                 pbgrid.ConstantPotential(2.0), accuracy=0.05)
    assert record["F_total"] == pytest.approx(force.total, rel=1e-10)
    assert record["x_center"] == pytest.approx(force.x_center, rel=1e-10)
    assert record["error_estimate"] == pytest.approx(force.error_estimate, rel=1e-10)
    assert 0 < record["error_estimate"] <= 0.05 * record["F_total"]


def test_atol_and_no_crop_reach_compute_force(capsys):
    """--atol stops the refinement at the absolute floor (here long before the relative
    target of 1e-4), as compute_force(atol=...) does; --no-crop is crop=False."""
    argv = [*SMALL, "--angle", "60", "--accuracy", "1e-4", "--json"]
    code, out, _ = run(capsys, *argv, "--atol", "0.05", "--no-crop")
    assert code == 0
    record = json.loads(out)
    force = pbgrid.compute_force(pbgrid.PlatePair(2.0, 1.0, angle=60.0),
                                 pbgrid.ConstantPotential(2.0), accuracy=1e-4, atol=0.05,
                                 crop=False)
    assert record["F_total"] == pytest.approx(force.total, rel=1e-10)
    assert 1e-4 * record["F_total"] < record["error_estimate"] <= 0.05


def test_table(capsys):
    code, out, err = run(capsys, *FAST)
    assert code == 0 and err == ""
    for key in JSON_KEYS:
        assert key in out
    total = table_value(out, "F_total", 1)
    maxwell = table_value(out, "F_maxwell", 1)
    assert f"({100 * maxwell / total:.3g} % of F_total)" in out
    assert "SI" not in out.split("results")[1]  # no SI column without a concentration


def test_sign_of_potential_does_not_matter(capsys):
    # "-2" is glued to its flag, so argparse does not take it for an option.
    _, plus, _ = run(capsys, *FAST, "--json")
    code, minus, _ = run(capsys, "--length", "2", "--gap", "1", "--potential", "-2",
                         "--spacing", "0.125", "--json")
    assert code == 0
    assert json.loads(minus)["F_total"] == pytest.approx(json.loads(plus)["F_total"], rel=1e-9)


# ---------------------------------------------------------------- physical units
def test_physical_units_equal_si_of_dimensionless(capsys):
    el = pbgrid.Electrolyte(1e-3)
    length_nm = el.from_length(2.0) * 1e9
    gap_m = el.from_length(1.0)
    potential_mV = el.from_potential(2.0) * 1e3
    physical = ["--concentration", "1e-3", "--length", f"{length_nm!r}nm",
                "--gap", f"{gap_m!r} m", "--potential", f"{potential_mV!r} mV",
                "--spacing", "0.125"]
    _, out, _ = run(capsys, *FAST, "--json")
    reference = json.loads(out)
    code, table, err = run(capsys, *physical)
    assert code == 0 and err == ""
    assert table_value(table, "F_total", 2) == pytest.approx(
        el.force_to_si(reference["F_total"]), rel=1e-5)
    assert table_value(table, "F_osmotic", 2) == pytest.approx(
        el.force_to_si(reference["F_osmotic"]), rel=1e-5)
    assert table_value(table, "x_center", 2) == pytest.approx(
        el.from_length(reference["x_center"]), rel=1e-5)
    assert table_value(table, "F_total", 1) == pytest.approx(reference["F_total"], rel=1e-5)
    assert "N/m" in table and "Debye length" in table and "9.62 nm" in table
    # --json keeps exactly the dimensionless contract keys, also with a concentration.
    code, out, _ = run(capsys, *physical, "--json")
    record = json.loads(out)
    assert code == 0 and tuple(record) == JSON_KEYS
    assert record["F_total"] == pytest.approx(reference["F_total"], rel=1e-9)


def test_salt_options_change_the_scales(capsys):
    code, out, _ = run(capsys, "--concentration", "10mM", "--valence", "2",
                       "--temperature", "310", "--permittivity", "70",
                       "--length", "2 nm", "--gap", "1nm", "--potential", "0.02 V",
                       "--spacing", "0.0625")
    assert code == 0
    el = pbgrid.Electrolyte(0.01, valence=2, temperature=310, relative_permittivity=70)
    assert table_value(out, "length", 1) == pytest.approx(el.to_length(2e-9), rel=1e-5)
    assert table_value(out, "potential", 2) == pytest.approx(el.to_potential(0.02), rel=1e-5)


# ---------------------------------------------------------------- bad input: exit 2
BAD = [
    (["--length", "2", "--gap", "1", "--potential", "2", "--charge", "1"], "--charge"),
    (["--length", "2", "--gap", "1"], "--potential"),
    (["--gap", "1", "--potential", "2"], "--length"),
    (["--length", "2", "--potential", "2"], "--gap"),
    (["--length", "abc", "--gap", "1", "--potential", "2"], "'abc'"),
    (["--length", "nan", "--gap", "1", "--potential", "2"], "nan"),
    (["--length", "inf", "--gap", "1", "--potential", "2"], "inf"),
    (["--length", "-1", "--gap", "1", "--potential", "2"], "-1"),
    (["--length", "-1e-3", "--gap", "1", "--potential", "2"], "-0.001"),
    (["--length", "2", "--gap", "0", "--potential", "2"], "gap = 0"),
    (SMALL + ["--angle", "200"], "200"),
    (SMALL + ["--angle", "-5"], "-5"),
    (SMALL + ["--angle", "30deg"], "30deg"),
    (["--length", "2", "--gap", "1", "--potential", "x1"], "'x1'"),
    (["--length", "2", "--gap", "1", "--potential", "800"], "800"),
    (["--length", "100nm", "--gap", "1", "--potential", "2"], "--concentration"),
    (["--length", "2", "--gap", "1", "--potential", "25mV"], "--concentration"),
    (SMALL + ["--concentration", "1e-3"], "--length 2 needs a unit"),
    # The electrolyte's errors name the option, not the library's keyword.
    (["--length", "20nm", "--gap", "1nm", "--potential", "25mV", "--concentration", "1e-3",
      "--permittivity", "-5"], "--permittivity -5 must be > 0"),
    (["--length", "20nm", "--gap", "1nm", "--potential", "25mV", "--concentration", "1e-3",
      "--valence", "0"], "--valence 0 must be >= 1"),
    (["--length", "20nm", "--gap", "1nm", "--potential", "2", "--concentration", "1e-3"],
     "--potential 2 needs a unit"),
    (["--length", "2parsec", "--gap", "1nm", "--potential", "2mV", "--concentration", "1e-3"],
     "parsec"),
    (["--length", "-20nm", "--gap", "1nm", "--potential", "2mV", "--concentration", "1e-3"],
     "-20nm"),
    (["--length", "20nm", "--gap", "1nm", "--potential", "2mV", "--concentration", "-1"],
     "-1"),
    (["--length", "20nm", "--gap", "1nm", "--potential", "2mV", "--concentration", "lots"],
     "lots"),
    (["--length", "20nm", "--gap", "1nm", "--potential", "2mV", "--concentration", "1e-3",
      "--temperature", "25"], "25"),
    (["--length", "20nm", "--gap", "1nm", "--potential", "2mV", "--concentration", "1e-3",
      "--valence", "1.5"], "1.5"),
    (SMALL + ["--valence", "2"], "--valence"),
    (["--length", "2", "--gap", "1", "--charge", "nan"], "charge s = nan"),
    (["--length", "2", "--gap", "1", "--charge", "1e300"], "charge s = 1e+300"),
    (["--length", "2", "--gap", "1", "--charge", "0.1 C/m^2"], "--charge"),
    (SMALL + ["--thickness", "5"], "thickness = 5 must be smaller than length"),
    (SMALL + ["--thickness", "-1"], "-1"),
    (SMALL + ["--spacing", "0"], "spacing = 0"),
    (SMALL + ["--spacing", "1e-5"], "spacing = 1e-05"),
    # Sizes whose grids would not fit any machine: the budget refuses them, rather than
    # an overflow in estimating them.
    (["--length", "1e305", "--gap", "1", "--potential", "2"], "length = 1e+305 needs about inf"),
    (SMALL + ["--spacing", "1e-320"], "needs about inf grid nodes"),
    (SMALL + ["--accuracy", "2"], "accuracy = 2"),
    (SMALL + ["--accuracy", "1e-3", "--spacing", "0.125"], "--accuracy"),
    (SMALL + ["--atol", "-1"], "atol = -1"),
    (SMALL + ["--atol", "1e-4", "--spacing", "0.125"], "--atol"),
    (SMALL + ["--method", "newton"], "newton"),
    (FAST + ["--plot", "figure.gif"], "figure.gif"),
    (FAST + ["--plot", "/no/such/dir/f.png"], "/no/such/dir"),
    (FAST + ["--bogus"], "--bogus"),
    (["frobnicate"], "frobnicate"),
    ([], "command"),
]


@pytest.mark.parametrize("args, needle", BAD, ids=[" ".join(a[-2:]) or "empty" for a, _ in BAD])
def test_bad_input_is_one_line_exit_2(capsys, args, needle):
    code = main(args if not args or not args[0].startswith("--") else ["force", *args])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pbgrid: error: ")
    assert needle in lines[0]
    assert "Traceback" not in err


def test_a_plot_path_that_is_a_directory_is_refused_before_the_solve(capsys, tmp_path):
    (tmp_path / "f.png").mkdir()
    code = main(["force", *SMALL, "--plot", str(tmp_path / "f.png")])
    err = capsys.readouterr().err
    assert code == 2 and err.endswith("f.png': is a directory; give a file name\n"), err
    code = main(["table", "plot", "t.nc", "--out", str(tmp_path / "f.png")])
    assert code == 2 and "is a directory" in capsys.readouterr().err


def test_plot_without_matplotlib(capsys, monkeypatch):
    monkeypatch.setattr(cli, "_have_matplotlib", lambda: False)
    code, out, err = run(capsys, *FAST, "--plot", "f.png")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "pip install matplotlib" in err


@pytest.mark.slow
def test_plot_writes_png(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    path = tmp_path / "force.png"
    code, out, err = run(capsys, *FAST, "--plot", str(path), "--json")
    assert code == 0, err
    assert tuple(json.loads(out)) == JSON_KEYS
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------- failures: exit 1
@pytest.mark.parametrize("extra", [["--spacing", "0.125"], []], ids=["solve", "compute_force"])
def test_convergence_failure_exit_1(capsys, monkeypatch, extra):
    def fail(*args, **kwargs):
        raise pbgrid.ConvergenceError("FAS did not converge: residual 1 after 3 V-cycles",
                                      1.0, 0.1, 3)

    monkeypatch.setattr(pbgrid, "solve", fail)
    monkeypatch.setattr(pbgrid, "compute_force", fail)
    code, out, err = run(capsys, *SMALL, *extra)
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and "did not converge" in err and "Traceback" not in err


def test_accuracy_warning_is_one_line_and_result_printed(capsys, monkeypatch):
    def warn(pair, surface, **kwargs):
        warnings.warn("compute_force: estimated relative error 0.01 exceeds accuracy = "
                      "0.001; the next grid would need\n1e7 nodes", RuntimeWarning)
        return pbgrid.Force(total=1.0, osmotic=0.75, maxwell=0.25, x_center=1.0, moment=0.0,
                            error_estimate=0.01, spacing=0.0625, unknowns=10, seconds=0.1)

    monkeypatch.setattr(pbgrid, "compute_force", warn)
    code, out, err = run(capsys, *SMALL, "--json")
    assert code == 0
    assert json.loads(out)["error_estimate"] == 0.01
    assert err.count("\n") == 1 and err.startswith("pbgrid: warning: compute_force")


# ---------------------------------------------------------------- other commands
def test_version(capsys):
    code = main(["--version"])
    out = capsys.readouterr().out
    assert code == 0 and out.strip() == f"pbgrid {pbgrid.__version__}"


def test_help_exits_0(capsys):
    code, out, _ = run(capsys, "force", "--help")
    assert code == 0 and "--concentration" in out


def test_bench_unknown_suite(capsys):
    code, out, err = run(capsys, "bench", "--suite", "nosuch")
    assert code == 2 and err.count("\n") == 1 and "nosuch" in err and "solver" in err


def test_bench_out_is_a_file(capsys, tmp_path):
    path = tmp_path / "taken"
    path.write_text("")
    code, out, err = run(capsys, "bench", "--out", str(path), "--suite", "environment")
    assert code == 2 and err.count("\n") == 1 and "is a file" in err


def test_bench_failed_suite_exits_1(capsys, monkeypatch, tmp_path):
    """A suite that raises is recorded as failed in its JSON; the command exits 1."""
    from pbgrid.bench import environment

    def broken(level):
        raise RuntimeError("no machine")
    monkeypatch.setattr(environment, "run", broken)
    code, out, err = run(capsys, "bench", "--out", str(tmp_path), "--suite", "environment")
    assert code == 1 and err.count("\n") == 1 and "suite failed" in err
    record = json.loads((tmp_path / "environment.json").read_text())
    assert record["status"] == "failed" and "no machine" in record["error"]


def test_python_dash_m(capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["pbgrid", "--version"])
    with pytest.raises(SystemExit) as exc:
        runpy.run_module("pbgrid", run_name="__main__")
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("pbgrid ")


def test_console_script_json():
    script = Path(sys.executable).with_name("pbgrid")
    if not script.exists():
        pytest.skip("console script not installed next to this python")
    proc = subprocess.run([str(script), "force", *FAST, "--json"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout)
    assert set(record) == set(JSON_KEYS) and len(record) == len(JSON_KEYS)
    assert math.isfinite(record["F_total"]) and record["F_total"] > 0


def test_constant_charge_thick_plate_json(capsys):
    code, out, err = run(capsys, "--length", "2", "--gap", "1", "--charge", "3",
                         "--thickness", "0.25", "--spacing", "0.0625", "--json")
    assert code == 0, err
    data = json.loads(out)
    sol = pbgrid.solve(pbgrid.PlatePair(2.0, 1.0, thickness=0.25), pbgrid.ConstantCharge(3.0),
                       spacing=0.0625)
    assert data["F_total"] == pytest.approx(pbgrid.midplane_force(sol).total, rel=1e-6)


def test_constant_charge_in_physical_units(capsys):
    """0.01 C/m^2 at 10 mM is s = sigma / charge_scale: the same (dimensionless JSON)
    force as giving that s directly."""
    el = pbgrid.Electrolyte(1e-2)
    s = el.to_charge(0.01)
    code, out, err = run(capsys, "--concentration", "1e-2", "--length", f"{2 * el.debye_length}m",
                         "--gap", f"{el.debye_length}m", "--charge", "0.01 C/m^2",
                         "--spacing", "0.125", "--json")
    assert code == 0, err
    physical = json.loads(out)
    code, out, err = run(capsys, "--length", "2", "--gap", "1", "--charge", repr(s),
                         "--spacing", "0.125", "--json")
    dimensionless = json.loads(out)
    assert physical["F_total"] == pytest.approx(dimensionless["F_total"], rel=1e-6)


def test_zero_potential_reports_zero_moment(capsys):
    code, out, err = run(capsys, "--length", "2", "--gap", "1", "--angle", "30",
                         "--potential", "0", "--json")
    assert code == 0 and err == ""
    record = json.loads(out)
    assert record["F_total"] == 0.0 and record["moment"] == 0.0
    assert record["x_center"] is None          # the line of action of no force


@pytest.mark.slow
def test_plot_legend_shows_the_reported_force(capsys, tmp_path, monkeypatch):
    """Without --spacing the figure draws one grid, but its legend carries the force the
    command printed (extrapolated), not that grid's."""
    pytest.importorskip("matplotlib")
    from pbgrid import plot

    seen = {}
    real = plot.plot_force

    def spy(solution, path, title=None, force=None):
        seen["force"], seen["own"] = force, pbgrid.midplane_force(solution)
        return real(solution, path, title=title, force=force)

    monkeypatch.setattr(plot, "plot_force", spy)
    code, out, err = run(capsys, *SMALL, "--plot", str(tmp_path / "f.png"), "--json")
    assert code == 0, err
    record = json.loads(out)
    assert seen["force"].total == record["F_total"]
    assert seen["own"].total != pytest.approx(record["F_total"], rel=1e-4)


def test_a_closed_pipe_ends_quietly():
    # `pbgrid ... | head`: the reader goes away before the output is flushed (stdout
    # buffered, as in a terminal pipeline); no error line, status 141.
    read, write = os.pipe()
    os.close(read)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    try:
        run = subprocess.run([sys.executable, "-m", "pbgrid", "force", "--length", "2",
                              "--gap", "1", "--potential", "2", "--spacing", "0.125"],
                             stdout=write, stderr=subprocess.PIPE, text=True, env=env,
                             timeout=300)
    finally:
        os.close(write)
    assert run.returncode == 141, run.stderr
    assert run.stderr == ""


def test_another_broken_pipe_is_reported(monkeypatch, capsys):
    # A broken pipe that is not stdout's reader going away is a failure, named.
    def broken(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(cli, "_run_force", broken)
    # stdout a real pipe whose reader is still there (capsys' stdout has no descriptor,
    # which would leave the poll untried).
    read, write = os.pipe()
    out = os.fdopen(write, "w")
    try:
        with monkeypatch.context() as m:
            m.setattr(sys, "stdout", out)
            code = main(["force", "--length", "2", "--gap", "1", "--potential", "2"])
    finally:
        out.close()
        os.close(read)
    assert code == 1
    assert "BrokenPipeError" in capsys.readouterr().err


def test_files_that_cannot_be_used_are_one_line_errors(capsys, tmp_path):
    """Refused before any computing, naming the file and the machine's reason."""
    spec = Path(__file__).resolve().parents[1] / "tables" / "quick.toml"
    long = str(tmp_path / ("a" * 300 + ".nc"))
    code, out, err = run(capsys, "table", "build", str(spec), "--out", long, "--workers", "1")
    assert code == 2 and err.count("\n") == 1 and "cannot write it (File name too long)" in err
    code, out, err = run(capsys, "query", long, "--length", "3", "--gap", "1", "--angle", "0",
                         "--potential", "2")
    assert code == 1 and err.count("\n") == 1 and "File name too long" in err
    assert "a bug" not in err
    code, out, err = run(capsys, "table", "plot", long, "--out", str(tmp_path / "f.png"))
    assert code == 2 and err.count("\n") == 1 and "cannot read" in err
    for flags, words in ((["--seed", str(2**63)], "--seed 9223372036854775808 must be <="),
                         (["--samples", str(10**7)], "--samples 10000000 must be <= 1,000,000")):
        code, out, err = run(capsys, "table", "validate", long, *flags)
        assert code == 2 and err.count("\n") == 1 and words in err


def test_a_reader_that_goes_away_does_not_cancel_the_plot(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    read, write = os.pipe()
    os.close(read)
    stream = os.fdopen(write, "w")
    figure = tmp_path / "f.png"
    try:
        with monkeypatch.context() as m:
            m.setattr(sys, "stdout", stream)
            code = main(["force", "--length", "2", "--gap", "1", "--potential", "2",
                         "--spacing", "0.125", "--plot", str(figure)])
    finally:
        try:
            stream.close()
        except BrokenPipeError:
            pass
    assert code == 141 and figure.stat().st_size > 0


def test_more_workers_than_the_machine_can_hold_are_refused(capsys, tmp_path):
    spec = Path(__file__).resolve().parents[1] / "tables" / "quick.toml"
    out_file = tmp_path / "never.nc"
    code, out, err = run(capsys, "table", "build", str(spec), "--out", str(out_file),
                         "--workers", str(10**9))
    assert code == 2 and err.count("\n") == 1
    assert "--workers 1000000000: each worker process takes about 0.25 GiB" in err
    assert not out_file.exists()


def test_output_that_cannot_be_written_is_said_so(monkeypatch, capsys):
    """stdout closed (`>&-`: Python has none) discards the output as print does; stdout
    on a full device is one line, not a bug report."""
    args = ["force", "--length", "2", "--gap", "1", "--potential", "2", "--spacing", "0.125"]
    monkeypatch.setattr(sys, "stdout", None)
    assert main(args) == 0
    full = open("/dev/full", "w")
    monkeypatch.setattr(sys, "stdout", full)
    assert main(args) == 1
    monkeypatch.undo()
    with pytest.raises(OSError):
        full.close()    # what the command could not write is still in its buffer
    err = capsys.readouterr().err
    assert err == "pbgrid: error: cannot write the output: No space left on device\n"

"""pbgrid query: one lookup from the command line, one-line errors."""

import json

import numpy as np
import pytest

from pbgrid.cli import main
from pbgrid.interpolate import load_table

from tablefile import write_table
from test_interpolate import AXES, smooth_data


@pytest.fixture(scope="module")
def path(tmp_path_factory):
    out = tmp_path_factory.mktemp("query") / "t.nc"
    return write_table(out, AXES, smooth_data(AXES), fixed={"thickness": 0.0})


def test_json_equals_table_force(path, capsys):
    args = ["query", str(path), "--length", "5", "--gap", "1", "--angle", "10",
            "--potential", "-2", "--json"]
    assert main(args) == 0
    got = json.loads(capsys.readouterr().out)
    want = load_table(path).force(length=5, gap=1, angle=10, potential=2)
    assert got["F_total"] == want.total and got["moment"] == want.moment
    assert got["status"] == 0


def test_table_output_and_policies(path, capsys):
    assert main(["query", str(path), "--length", "5", "--gap", "12", "--angle", "10",
                 "--potential", "2", "--out-of-range", "extrapolate"]) == 0
    out = capsys.readouterr().out
    assert "extrapolated" in out and "F_total" in out


@pytest.mark.parametrize("args,message", [
    # The advice names this command's options, not the Python API's keywords.
    (["--gap", "12"], "gap = 12 is outside the table's range 0.1 to 10; pass --out-of-range "
                      "clip, nan or extrapolate to allow it"),
    # Extrapolation is offered only where it has a physical model.
    (["--gap", "0.05"], "gap = 0.05 is outside the table's range 0.1 to 10; pass "
                        "--out-of-range clip or nan to allow it"),
    (["--potential", "20"], "potential = 20 is outside the table's range 1 to 8; pass "
                            "--out-of-range clip or nan to allow it"),
    (["--potential", "20", "--out-of-range", "extrapolate"],
     "potential = 20 is outside the table's range 1 to 8, and --out-of-range extrapolate "
     "has no physical model outside it (only beyond the largest gap and the longest "
     "plate); use --out-of-range clip or nan"),
    (["--charge", "2"], "pass --potential, not --charge"),
    (["--angle", None], "the table has an axis 'angle' (0 to 180): give --angle"),
    (["--gap", "one"], "--gap 'one' is not a number"),
    (["--angle", "-5"], "angle = -5 must be in degrees"),
])
def test_bad_input_is_one_line_exit_2(path, capsys, args, message):
    base = {"--length": "5", "--gap": "1", "--angle": "10", "--potential": "2"}
    if "--charge" in args:
        base.pop("--potential")
    for flag, value in zip(args[::2], args[1::2]):
        base[flag] = value
        if value is None:
            base.pop(flag)
    argv = ["query", str(path)] + [x for kv in base.items() for x in kv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_missing_file(tmp_path, capsys):
    assert main(["query", str(tmp_path / "none.nc"), "--length", "5", "--gap", "1",
                 "--potential", "2"]) == 2
    assert "no such file" in capsys.readouterr().err

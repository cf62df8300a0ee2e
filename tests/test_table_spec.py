"""Build specs: parsed values, every problem reported at once with its key, CLI exit 2."""

import numpy as np
import pytest

from pbgrid.cli import main
from pbgrid.settings import NUMERICS
from pbgrid.table import SpecError
from pbgrid.table.spec import load_spec, parse_spec

GOOD = """
title = "test table"
surface = "potential"
thickness = 0.5
[axes]
length = [2, 5, 10]
gap = {start = 0.1, stop = 10, num = 5, spacing = "log"}
angle = {start = 0, stop = 90, num = 4}
potential = [1, 2.5, 4]
[solver]
accuracy = 1e-2
atol = 0.01
max_unknowns = 200000
"""


def problems(text):
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="s.toml")
    assert "\n" not in str(info.value)
    assert str(info.value).startswith("s.toml: ")
    return info.value.problems


def test_good_spec_values():
    spec = parse_spec(GOOD)
    assert spec.dims == ("length", "gap", "angle", "potential")
    assert spec.shape == (3, 5, 4, 3) and spec.size == 180
    np.testing.assert_allclose(spec.axes["gap"], [0.1, 10 ** -0.5, 1.0, 10 ** 0.5, 10.0],
                               rtol=1e-14)
    assert spec.axes["gap"][0] == 0.1 and spec.axes["gap"][-1] == 10.0
    np.testing.assert_array_equal(spec.axes["angle"], [0, 30, 60, 90])
    assert spec.fixed == {"thickness": 0.5}
    assert spec.options == {"accuracy": 1e-2, "atol": 0.01, "max_unknowns": 200000}
    assert spec.title == "test table"
    # C order over the axes: the last axis varies fastest.
    assert spec.parameters(1) == {"length": 2.0, "gap": 0.1, "angle": 0.0, "potential": 2.5,
                                  "thickness": 0.5}
    pair, surface, options = spec.job(spec.size - 1)
    assert (pair.length, pair.gap, pair.angle, pair.thickness) == (10.0, 10.0, 90.0, 0.5)
    assert surface.u0 == 4.0 and options == spec.options


def test_defaults_and_thickness_axis():
    spec = parse_spec('surface = "charge"\n[axes]\nlength = [4]\ngap = [1]\nangle = [0]\n'
                      'charge = [1, 60]\nthickness = [0, 0.5]\n')
    assert spec.dims == ("length", "gap", "angle", "charge", "thickness")
    assert spec.fixed == {}
    assert spec.options == {"accuracy": 1e-3, "atol": NUMERICS.force_atol,
                            "max_unknowns": NUMERICS.max_unknowns}
    assert type(spec.job(0)[1]).__name__ == "ConstantCharge"


def test_fingerprint_follows_values_not_layout():
    a = parse_spec(GOOD)
    b = parse_spec("# a comment\n" + GOOD.replace("[2, 5, 10]", "[2.0, 5.0, 10.0]"))
    c = parse_spec(GOOD.replace("accuracy = 1e-2", "accuracy = 1e-3"))
    assert a.fingerprint == b.fingerprint != c.fingerprint


def test_fingerprint_ignores_the_last_bit_of_a_node():
    # numpy's geomspace gave one gap node an ulp lower on another CPU; the journal must resume
    import dataclasses

    def with_gap_node(spec, value):
        gap = spec.axes["gap"].copy()
        gap[2] = value
        return dataclasses.replace(spec, axes={**spec.axes, "gap": gap})

    a = parse_spec(GOOD)
    node = a.axes["gap"][2]
    b = with_gap_node(a, np.nextafter(node, 0.0))
    c = with_gap_node(a, node * (1 + 1e-9))
    assert b.axes["gap"][2] != node
    assert a.fingerprint == b.fingerprint != c.fingerprint


def test_all_problems_at_once_each_with_its_key():
    text = """
surface = "potential"
colour = "red"
[axes]
length = []
gap = [1, 3, 2]
angle = [0, 30, 30]
charge = [1]
potential = [1, 800]
[solver]
accuracy = 0
tolerance = 1
"""
    found = problems(text)
    keys = [p.split(":")[0].split(" ")[0] for p in found]
    # Structure first, then the values' ranges, then the solver table.
    assert keys == ["colour", "axes.length", "axes.gap", "axes.angle", "axes.charge",
                    "axes.potential", "solver.tolerance", "solver.accuracy"], found
    text_of = dict(zip(keys, found))
    assert "unknown key" in text_of["colour"]
    assert "empty" in text_of["axes.length"]
    assert "not in increasing order (3 before 2)" in text_of["axes.gap"]
    assert "repeated value 30" in text_of["axes.angle"]
    assert 'needs surface = "charge"' in text_of["axes.charge"]
    assert "800" in text_of["axes.potential"]


@pytest.mark.parametrize("axes, key, words", [
    ("length = [0, 2]", "axes.length", "must be > 0"),
    ("gap = [-1, 2]", "axes.gap", "must be > 0"),
    ("angle = [0, 200]", "axes.angle", "outside the valid range"),
    ("potential = [-1, 2]", "axes.potential", "magnitudes"),
    ("gap = {start = 0, stop = 1, num = 3, spacing = 'log'}", "axes.gap", "start > 0"),
    ("gap = {start = 2, stop = 1, num = 3}", "axes.gap", "must be below stop"),
    ("gap = {start = 1, stop = 2, num = 1}", "axes.gap.num", "integer >= 2"),
    ("gap = {start = 1, stop = 2, num = 3, spacing = 'cubic'}", "axes.gap.spacing",
     '"linear" or "log"'),
    ("gap = {start = 1, stop = 2, num = 3, step = 1}", "axes.gap.step", "unknown key"),
    ("gap = {start = 1, num = 3}", "axes.gap.stop", "missing"),
    ("gap = 1", "axes.gap", "must be a list"),
    ("gap = [1, 'two']", "axes.gap[1]", "not a finite number"),
    ("gap = [1, nan]", "axes.gap[1]", "not a finite number"),
    ("gap = [1, 1" + "0" * 400 + "]", "axes.gap[1] = about 10^400", "not a finite number"),
    ("gap = {start = 1, stop = 1" + "0" * 400 + ", num = 3}", "axes.gap.stop = about 10^400",
     "not a finite number"),
    ("gaps = [1]", "axes.gaps", "unknown axis"),
    ("gap = [" + ", ".join(str(1 + k) for k in range(10_001)) + "]", "axes.gap",
     "10001 values; at most 10000 nodes per axis"),
    ("gap = {start = -1.7e308, stop = 1.7e308, num = 3}", "axes.gap", "is not a finite"),
    # Entries without a force, whose missing line of action would spread over lookups.
    ("potential = [0, 2]", "axes.potential", "0 gives no force"),
    ("gap = [1, 601]", "axes.gap", "601 is beyond gap 600, from which the force"),
    ("potential = [1e-9, 2]", "axes.potential", "potential >= 1e-8 in magnitude"),
])
def test_axis_problems(axes, key, words):
    base = {"length": "length = [2]", "gap": "gap = [1]", "angle": "angle = [0]",
            "potential": "potential = [2]"}
    name = axes.split("=")[0].strip()
    if name in base:
        base[name] = axes
    else:
        base["extra"] = axes
    found = problems('surface = "potential"\n[axes]\n' + "\n".join(base.values()))
    assert len(found) == 1 and found[0].startswith(key + " ") or found[0].startswith(key + ":")
    assert words in found[0]


@pytest.mark.parametrize("axis, words", [
    ("gap = [1, 1.0000000000001]", "axes.gap: 1.0 and 1.0000000000001 are closer than 1e-09 "
                                   "of their size; give such a node once"),
    ("gap = {start = 1, stop = 1.000001, num = 10000}", "axes.gap: 1.0 and 1.0000000001"),
])
def test_nodes_closer_than_a_rounding_are_refused(axis, words):
    found = problems(f'surface = "potential"\n[axes]\nlength = [2]\n{axis}\nangle = [0]\n'
                     "potential = [2]\n")
    assert len(found) == 1 and found[0].startswith(words), found
    # Apart by more, they are two nodes.
    spec = parse_spec('surface = "potential"\n[axes]\nlength = [2]\n'
                      "gap = [1, 1.00000001]\nangle = [0]\npotential = [2]\n")
    assert spec.axes["gap"].size == 2


@pytest.mark.parametrize("text, key, words", [
    ('surface = "potential"\nthickness = 3\n', "thickness", "smaller than length"),
    ('surface = "potential"\nthickness = -1\n', "thickness", ">= 0"),
    ('surface = "potential"\nthickness = "thin"\n', "thickness", "must be a number"),
    ('surface = "potential"\n[solver]\nmax_unknowns = 10\n', "solver.max_unknowns",
     "integer from 1000 to 1e+12"),
    # Beyond int64, which the file stores it as (before: every entry solved, then no file).
    ('surface = "potential"\n[solver]\nmax_unknowns = 9223372036854775808\n',
     "solver.max_unknowns", "= 9223372036854775808: must be an integer from 1000 to 1e+12"),
    ('surface = "potential"\n[solver]\natol = -1\n', "solver.atol", ">= 0"),
    ('surface = "potential"\n[solver]\naccuracy = 2\n', "solver.accuracy", "(0, 1]"),
    ('surface = "potassium"\n', "surface", '"potential" or "charge"'),
])
def test_other_problems(text, key, words):
    axes = "\n[axes]\nlength = [2]\ngap = [1]\nangle = [0]\npotential = [2]\n"
    head, _, tail = text.partition("[solver]")
    found = problems(head + axes + ("[solver]" + tail if tail else ""))
    assert any(p.startswith(key) and words in p for p in found), found


def test_missing_pieces_and_bad_toml():
    found = problems("")
    assert found[0].startswith("surface: missing")
    assert {p.split(":")[0] for p in found[1:]} == {"axes.length", "axes.gap", "axes.angle"}
    found = problems("surface = potential")
    assert len(found) == 1 and "not valid TOML" in found[0]


def test_load_spec_missing_file(tmp_path):
    with pytest.raises(SpecError, match="no such file"):
        load_spec(tmp_path / "none.toml")


def test_cli_spec_errors_one_line_exit_2(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('surface = "potential"\n[axes]\nlength = [2]\ngap = [3, 1]\n'
                    'angle = [0]\ncharge = [1]\n')
    code = main(["table", "build", str(spec), "--out", str(tmp_path / "t.nc")])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("pbgrid: error: ")
    assert "axes.gap" in err and "axes.charge" in err and "axes.potential: missing" in err
    assert not (tmp_path / "t.nc").exists() and not (tmp_path / "t.nc.journal").exists()


def test_shipped_specs_load_and_the_charge_spec_keeps_its_first_nodes():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "tables"
    specs = {path.name: load_spec(path) for path in sorted(root.glob("*.toml"))}
    assert {"quick.toml", "default.toml", "charge.toml"} <= set(specs)
    # The entries built under the first placement stay nodes, so --reuse keeps them.
    charge = specs["charge.toml"]
    first = {"angle": [0, 0.25, 0.5, 1, 2, 4, 8, 15, 30, 45, 60, 90, 120, 150, 180],
             "charge": [0.5, 1.2, 2.9, 7.1, 17, 41, 100], "thickness": [0.1, 0.25, 0.65, 1.6],
             "gap": np.geomspace(0.1, 10, 16), "length": np.geomspace(2, 50, 6)}
    for name, values in first.items():
        nodes = charge.axes[name]
        assert all(np.min(np.abs(nodes - v)) <= 1e-12 * max(v, 1.0) for v in values), name
    assert charge.size == 120960
    # Its thin slices, shipped as tables of their own, hold entries of it: their nodes are
    # its nodes (the thinner ones lack the angle 177.5 that only the thickest needs).
    slices = {name: spec for name, spec in specs.items() if name.startswith("charge_t")}
    assert "charge_t0.1.toml" in slices
    for file, slice_ in slices.items():
        thickness = slice_.fixed["thickness"]
        assert file == f"charge_t{thickness:g}.toml" and set(slice_.fixed) == {"thickness"}
        assert thickness in charge.axes["thickness"], file
        assert set(slice_.axes) == set(charge.axes) - {"thickness"}, file
        for name, nodes in slice_.axes.items():
            assert np.isin(nodes, charge.axes[name]).all(), f"{file} {name}"
            assert np.isin(charge.axes[name], nodes).sum() >= charge.axes[name].size - 1, (
                f"{file} {name}")
        assert ((slice_.surface, slice_.accuracy, slice_.atol, slice_.max_unknowns)
                == (charge.surface, charge.accuracy, charge.atol, charge.max_unknowns)), file


@pytest.mark.parametrize("axes, words", [
    ("length = [0.1, 2]\ngap = [1]\nangle = [0]\npotential = [2]",
     "axes.length: 0.1 is outside the range compute_force solves (length >= 0.5"),
    ("length = [2]\ngap = [1]\nangle = [0]\npotential = [4, 20]",
     "axes.potential: 20 is outside the range compute_force solves"),
    ("length = [2]\ngap = {start = 1, stop = 2, num = 10000000000000}\nangle = [0]\n"
     "potential = [2]", "axes.gap.num = 10000000000000: at most 10000 nodes per axis"),
    ("length = {start = 1, stop = 2, num = 2000}\ngap = {start = 1, stop = 2, num = 2000}\n"
     "angle = {start = 0, stop = 90, num = 2000}\npotential = [2]",
     "axes: 8e+09 entries, more than 10,000,000"),
])
def test_spec_refuses_what_every_entry_would_fail_or_no_machine_could_hold(axes, words):
    found = problems(f"[axes]\n{axes}\n")
    assert any(words in p for p in found), found

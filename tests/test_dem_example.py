"""examples/dem_loop.py runs on a small table and packing, and its forces are sound."""

import numpy as np
import pytest

import pbgrid

from measure import load_script
from tablefile import write_table
from test_interpolate import AXES, smooth_data


@pytest.fixture(scope="module")
def example():
    return load_script("examples/dem_loop.py")


@pytest.fixture(scope="module")
def table_path(tmp_path_factory):
    return write_table(tmp_path_factory.mktemp("dem") / "t.nc", AXES, smooth_data(AXES),
                       fixed={"thickness": 0.0})


def test_runs_and_draws(example, table_path, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "net.png"
    assert example.main(["--table", str(table_path), "--plates", "120", "--steps", "2",
                         "--plot", str(out)]) == 0
    text = capsys.readouterr().out
    assert "time per step" in text and "forces (numba lookup)" in text
    assert out.stat().st_size > 10_000


def test_step_conserves_momentum_and_angular_momentum(example, table_path):
    table = pbgrid.load_table(table_path)
    model = pbgrid.DEMForceModel(table, pbgrid.Electrolyte(1e-2))
    length = 10 * model.electrolyte.debye_length
    centers, directions = example.packing(60, length, 3 * model.electrolyte.debye_length, 1)
    force, torque, pairs, result, _ = example.step(
        model, centers, directions, length, 0.05, length + 10 * model.electrolyte.debye_length,
        {"gap": "extrapolate", "length": "clip", "angle": "clip"})
    assert len(pairs) > 50 and np.count_nonzero(result.status < 3) > 50
    scale = np.abs(force).max()
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-9 * scale)
    angular = torque.sum() + np.sum(centers[:, 0] * force[:, 1] - centers[:, 1] * force[:, 0])
    assert abs(angular) < 1e-9 * scale * length


def test_plates_longer_than_the_table_take_the_long_plate_limit(example, table_path):
    table = pbgrid.load_table(table_path)
    longest = table.ranges["length"][1]
    assert example.lookup_policy(table, 0.8 * longest)["length"] == "clip"
    assert example.lookup_policy(table, 2.0 * longest)["length"] == "extrapolate"


def test_one_plate_has_no_pairs_and_says_so(example, table_path, capsys):
    assert example.main(["--table", str(table_path), "--plates", "1", "--steps", "1"]) == 0
    assert "step 1: 0 pairs" in capsys.readouterr().out

"""examples/c/lookup.c reproduces ForceTable.force to 1e-12 (where nc-config exists), for
rule versions 2 (cubic spline) and 1 (cubic Hermite)."""

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pbgrid.interpolate import default_rule, load_table

from tablefile import write_table
from test_interpolate import AXES, THICK, smooth_data

SOURCE = Path(__file__).resolve().parents[1] / "examples" / "c" / "lookup.c"
pytestmark = pytest.mark.skipif(shutil.which("nc-config") is None
                                or shutil.which("cc") is None,
                                reason="needs the netCDF C library (nc-config) and cc")


@pytest.fixture(scope="module")
def program(tmp_path_factory):
    out = tmp_path_factory.mktemp("c") / "lookup"
    flags = subprocess.run(["nc-config", "--cflags", "--libs"], capture_output=True,
                           text=True, check=True).stdout.split()
    subprocess.run(["cc", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-o", str(out),
                    str(SOURCE), *flags, "-lm"], check=True)
    return out


@pytest.mark.parametrize("cubic", ["spline", "hermite"])
@pytest.mark.parametrize("axes", [AXES, THICK], ids=["4 axes", "5 axes"])
def test_c_reproduces_five_lookups(program, tmp_path, axes, cubic):
    fixed = {} if "thickness" in axes else {"thickness": 0.0}
    rule = dataclasses.replace(default_rule(tuple(axes), nodes=axes), cubic=cubic)
    path = write_table(tmp_path / "t.nc", axes, smooth_data(axes), fixed=fixed,
                       attrs=rule.attributes())
    assert load_table(path).rule.cubic == cubic
    table = load_table(path)
    rng = np.random.default_rng(7)
    queries = []
    for _ in range(5):
        q = [rng.uniform(v[0], v[-1]) for v in axes.values()]
        queries.append(q + ([0.0] if "thickness" not in axes else []))
    queries[0][:4] = [2.0, 0.1, 0.0, 1.0]  # a corner node
    text = "\n".join(" ".join(repr(float(v)) for v in q) for q in queries) + "\n"
    run = subprocess.run([str(program), str(path)], input=text, capture_output=True,
                         text=True, check=True)
    got = np.array([[float(v) for v in line.split()] for line in run.stdout.splitlines()])
    q = np.array(queries)
    want = table.force(length=q[:, 0], gap=q[:, 1], angle=q[:, 2], potential=q[:, 3],
                       thickness=q[:, 4])
    for k, name in enumerate(("total", "osmotic", "maxwell", "x_center")):
        np.testing.assert_allclose(got[:, k], getattr(want, name), rtol=1e-12, err_msg=name)
    # The moment (x_center - centroid) F cancels: compare on the scale of F L.
    np.testing.assert_allclose(got[:, 4], want.moment, rtol=0,
                               atol=1e-12 * np.max(np.abs(want.total) * q[:, 0]))


def test_c_refuses_a_file_without_the_rule(program, tmp_path):
    path = write_table(tmp_path / "bare.nc", AXES, smooth_data(AXES), fixed={"thickness": 0.0})
    run = subprocess.run([str(program), str(path)], input="5 1 10 2\n", capture_output=True,
                         text=True)
    assert run.returncode == 1 and "no interpolation rule" in run.stderr

"""The table file: netCDF round trip, the layout of docs/tables.md, one-line errors."""

import json
import shutil
import subprocess

import numpy as np
import pytest

import pbgrid
from pbgrid.settings import NUMERICS
from pbgrid.table import TableFileError, open_table, write_table
from pbgrid.table.schema import AXIS_ATTRS, REQUIRED_ATTRS, STATUS, VARIABLES, table_dataset


def synthetic_table(complete=1):
    """A small table with made-up values (this file tests the file, not the physics)."""
    axes = {"length": np.array([2.0, 4.0]), "gap": np.array([1.0, 2.0, 3.0]),
            "potential": np.array([1.0, 2.0])}
    shape = (2, 3, 2)
    rng = np.random.default_rng(1)
    values = {name: rng.normal(size=shape) for name, (dtype, *_) in VARIABLES.items()
              if dtype == np.float64}
    values["F_total"][0, 0, 0] = np.nan
    values["unknowns"] = rng.integers(1000, 2 ** 40, size=shape)
    status = np.full(shape, STATUS["ok"], dtype=np.int8)
    status[0, 0, 0] = STATUS["not_computed"]
    status[1, 2, 1] = STATUS["failed"]
    status[1, 1, 1] = STATUS["accuracy_not_met"]
    values["status"] = status
    attrs = {"title": "test", "source": f"pbgrid {pbgrid.__version__}", "history": "made up",
             "date_created": "2025-01-01T00:00:00Z", "pbgrid_version": pbgrid.__version__,
             "surface": "potential", "numerics": json.dumps(NUMERICS.as_dict()),
             "numerics_version": NUMERICS.version,
             "numerics_fingerprint": NUMERICS.fingerprint, "accuracy": 1e-2, "atol": 0.0,
             "max_unknowns": np.int64(50000), "spec": 'surface = "potential"\n',
             "formula": "F = ...", "complete": np.int8(complete), "failures": "[]"}
    return table_dataset(axes, {"thickness": 0.0, "angle": 0.0}, values, attrs)


@pytest.fixture
def table_file(tmp_path):
    path = tmp_path / "t.nc"
    write_table(synthetic_table(), path)
    return path


def test_round_trip_keeps_values_dtypes_and_attributes(table_file):
    original = synthetic_table()
    ds = open_table(table_file)
    for name, (dtype, long_name, units, comment) in VARIABLES.items():
        assert ds[name].dtype == dtype, name
        np.testing.assert_array_equal(ds[name].values, original[name].values)
        assert ds[name].attrs["long_name"] == long_name
        assert ds[name].attrs.get("units") == units
        assert ds[name].attrs.get("comment") == comment
        assert ds[name].dims == ("length", "gap", "potential")
    for name in ("length", "gap", "potential"):
        assert ds[name].dtype == np.float64
        np.testing.assert_array_equal(ds[name].values, original[name].values)
        assert {k: ds[name].attrs[k] for k in ("units", "long_name")} == AXIS_ATTRS[name]
    assert ds["thickness"].ndim == 0 and float(ds["thickness"]) == 0.0
    assert ds["thickness"].attrs["long_name"] == AXIS_ATTRS["thickness"]["long_name"]
    for name in REQUIRED_ATTRS:
        assert name in ds.attrs, name
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert ds.attrs["numerics_fingerprint"] == NUMERICS.fingerprint
    assert json.loads(ds.attrs["numerics"]) == NUMERICS.as_dict()
    assert (ds.attrs["entries_ok"], ds.attrs["entries_not_computed"],
            ds.attrs["entries_failed"], ds.attrs["entries_accuracy_not_met"]) == (9, 1, 1, 1)
    assert list(ds["status"].attrs["flag_values"]) == [0, 1, 2, 3]
    assert ds["status"].attrs["flag_meanings"] == "not_computed ok accuracy_not_met failed"


def test_netcdf4_python_reads_the_file(table_file):
    netCDF4 = pytest.importorskip("netCDF4")
    with netCDF4.Dataset(table_file) as nc:
        assert nc.getncattr("Conventions") == "CF-1.10"
        assert nc["status"].dtype == np.int8
        assert "thickness" in nc["F_total"].getncattr("coordinates").split()
        assert np.isnan(nc["F_total"][:].filled(np.nan)[0, 0, 0])


def test_ncdump_reads_the_header(table_file):
    if shutil.which("ncdump") is None:
        pytest.skip("ncdump not installed (Debian: apt-get install netcdf-bin)")
    out = subprocess.run(["ncdump", "-h", str(table_file)], capture_output=True, text=True,
                         check=True).stdout
    assert "double F_total(length, gap, potential)" in out
    assert "byte status(length, gap, potential)" in out
    assert ':Conventions = "CF-1.10"' in out
    assert "status:flag_meanings" in out


def test_written_atomically_without_leftovers(tmp_path):
    path = tmp_path / "t.nc"
    write_table(synthetic_table(complete=0), path)
    write_table(synthetic_table(complete=1), path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.nc"]
    assert open_table(path).attrs["complete"] == 1


@pytest.mark.parametrize("kind", ["missing", "text", "truncated", "foreign", "directory",
                                  "empty"])
def test_bad_files_give_one_line_errors(tmp_path, table_file, kind):
    path = tmp_path / "bad.nc"
    if kind == "text":
        path.write_text("surface = 'potential'\n")
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "truncated":
        data = table_file.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif kind == "foreign":
        import xarray as xr
        xr.Dataset({"t": ("x", np.arange(3.0))}).to_netcdf(path, engine="netcdf4")
    elif kind == "directory":
        path.mkdir()
    with pytest.raises(TableFileError) as info:
        open_table(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path))
    expected = {"missing": "no such file", "text": "not a netCDF file",
                "empty": "not a netCDF file", "truncated": "damaged or truncated",
                "foreign": "not a pbgrid table", "directory": "not a file"}[kind]
    assert expected in message


@pytest.mark.parametrize("change, words", [
    (lambda ds: ds.attrs.update(accuracy="high"), "attribute accuracy = 'high' is not a"),
    (lambda ds: ds.attrs.update(max_unknowns="1.5"), "max_unknowns = '1.5' is not a finite "
                                                     "whole number"),
    (lambda ds: ds.attrs.update(failures="[1, 2]"), "attribute failures is not a list"),
    (lambda ds: ds.isel(gap=0, drop=True), "no gap axis and no fixed gap"),
])
def test_attributes_and_parameters_a_lookup_needs(tmp_path, change, words):
    ds = synthetic_table()
    ds = change(ds) or ds
    path = tmp_path / "m.nc"
    write_table(ds, path)
    with pytest.raises(TableFileError, match=words):
        open_table(path)


def test_malformed_table_names_its_problems(tmp_path):
    ds = synthetic_table()
    ds["status"].values[0, 1, 0] = 7
    del ds.attrs["spec"]
    path = tmp_path / "m.nc"
    write_table(ds, path)
    with pytest.raises(TableFileError, match=r"missing global attributes spec; status has "
                                             r"values \[7\]"):
        open_table(path)

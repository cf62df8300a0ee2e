"""The shipped force tables: complete, validated, and within the interpolation targets.

`pbgrid table build` validates every table it writes: it solves random off-node points
again with `compute_force` and stores them beside the table's own lookups. Here the
stored solves are looked up again with the current interpolation code, so the errors are
recomputed rather than read back, and held to the targets of docs/lookup.md: |F_total|
error at most max(1 % |F_total|, the absolute floor), median relative error at most
0.1 % above the floor, x_center within 1 % of the plate length.
"""

from pathlib import Path

import numpy as np
import pytest

import pbgrid
from pbgrid.table.schema import open_table
from pbgrid.table.validate import TARGETS, target_text, validation_summary

TABLES = Path(__file__).resolve().parents[1] / "tables"
SHIPPED = sorted(TABLES.glob("*.nc"))


@pytest.mark.xfail(not (TABLES / "default.nc").exists(), strict=True,
                   reason="tables/default.nc is not built (tables/default.toml)")
def test_the_default_table_is_shipped():
    assert TABLES / "default.nc" in SHIPPED
    assert (TABLES / "default.nc").stat().st_size <= 10 * 2**20


def test_the_charge_table_is_shipped_whole():
    """tables/charge.toml's table, every entry computed, within the 10 MB a repository
    file may take."""
    assert TABLES / "charge.nc" in SHIPPED
    assert (TABLES / "charge.nc").stat().st_size <= 10 * 2**20
    ds = open_table(TABLES / "charge.nc")
    assert int(ds.attrs["entries_not_computed"]) == 0 and int(ds.attrs["entries_failed"]) == 0
    from pbgrid.table.spec import load_spec

    spec = load_spec(TABLES / "charge.toml")
    assert ds["F_total"].dims == tuple(spec.axes)
    assert ds["F_total"].shape == tuple(nodes.size for nodes in spec.axes.values())


# Known shortfalls, each with its measured figures: strict, so that a table rebuilt
# within the targets fails here until its entry is removed.
SHORT: dict[str, str] = {}


@pytest.mark.parametrize("path", [
    pytest.param(p, marks=[pytest.mark.xfail(strict=True, reason=SHORT[p.name])]
                 if p.name in SHORT else []) for p in SHIPPED], ids=lambda p: p.name)
def test_shipped_table_meets_the_interpolation_targets(path):
    table = pbgrid.load_table(path)          # refuses a partial table
    ds = open_table(path)
    summary = validation_summary(ds)
    assert summary["samples"] >= 100 and summary["solved"] == summary["samples"]
    assert summary["met"]
    # The file's own account says the same, in the current targets' terms.
    assert ds.attrs["validation_targets"] == target_text()
    assert bool(ds.attrs["validation_targets_met"]) == summary["met"]
    assert ds.attrs["validation_F_total_max_of_target"] == summary["F_total"]["max_of_target"]
    query = {name: ds[f"validation_{name}"].values
             for name in ("length", "gap", "angle", table.surface, "thickness")
             if f"validation_{name}" in ds}
    looked = table.force(**query)
    solved = ds["validation_F_total"].values
    floor = summary["floor"]
    above = np.abs(solved) > floor
    rel = np.abs(looked.total[above] / solved[above] - 1.0)
    assert np.median(rel) <= TARGETS["median_relative"]
    allowed = np.maximum(TARGETS["max_relative"] * np.abs(solved), floor)
    assert np.all(np.abs(looked.total - solved) <= allowed)
    x_error = np.abs(looked.x_center - ds["validation_x_center"].values) / query["length"]
    assert x_error.max() <= TARGETS["x_center"]


@pytest.mark.skipif(not (TABLES / "charge.nc").exists(), reason="tables/charge.nc not built")
@pytest.mark.parametrize("path", sorted(TABLES.glob("charge_t*.nc")), ids=lambda p: p.name)
def test_each_shipped_thickness_is_the_charge_tables_slice(path):
    """Each one-thickness table is the full charge table's entries at its thickness and
    its nodes, to the bit: one build, so a lookup at a node gives the same force from
    either file."""
    whole, part = open_table(TABLES / "charge.nc"), open_table(path)
    # Nodes computed from the spec on another CPU may differ in the last bit (geomspace).
    slice_ = whole.sel(thickness=float(part["thickness"]),
                       **{name: part[name].values for name in part["F_total"].dims},
                       method="nearest", tolerance=1e-12)
    for name in part["F_total"].dims:
        np.testing.assert_allclose(slice_[name].values, part[name].values, rtol=1e-14)
    for name in ("F_total", "F_osmotic", "x_center", "error_estimate", "status"):
        assert np.array_equal(slice_[name].values, part[name].values, equal_nan=True), name

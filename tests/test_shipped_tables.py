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


@pytest.mark.skipif(not (TABLES / "charge.nc.journal").exists(),
                    reason="no unfinished charge build is shipped")
def test_the_shipped_charge_journal_resumes_with_this_code():
    """The charge table's unfinished build (tables/charge.nc.journal, hours of solves) is
    resumed from its journal, which a build accepts only under the spec and the numerics
    it was written with: a change of either here would make the next run start again."""
    import json

    from pbgrid.settings import NUMERICS
    from pbgrid.table.spec import load_spec

    with open(TABLES / "charge.nc.journal") as fh:
        header = json.loads(fh.readline())
    assert header["spec"] == load_spec(TABLES / "charge.toml").fingerprint
    assert (header["numerics_version"], header["numerics"]) == (NUMERICS.version,
                                                                NUMERICS.fingerprint), (
        "the numerics changed since the charge journal was written: its entries would be "
        "solved again")

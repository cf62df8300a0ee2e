"""A minimal writer of the table file format (docs/tables.md) for lookup tests.

It writes exactly the layout the format describes, so that the lookup can be tested on
files before (and independently of) the table builder.
"""

from __future__ import annotations

import numpy as np
import netCDF4

ORDER = ("length", "gap", "angle", "potential", "charge", "thickness")
LONG_NAMES = {
    "length": ("plate length in Debye lengths", "1"),
    "gap": ("minimum surface-to-surface distance in Debye lengths", "1"),
    "angle": ("angle between the plates", "degree"),
    "potential": ("surface potential z e psi0 / kT", "1"),
    "charge": ("surface charge z e sigma lambda_D / (eps kT)", "1"),
    "thickness": ("plate thickness in Debye lengths", "1"),
}
FLOATS = ("F_total", "F_osmotic", "F_maxwell", "x_center", "moment", "error_estimate",
          "seconds")


def write_table(path, axes, data, surface="potential", fixed=None, attrs=None, status=None):
    """Write a table file: axes {name: nodes}, data {variable: array over the axes}.

    Missing variables are derived (F_osmotic, moment) or filled (error_estimate, seconds);
    ``status`` defaults to ok (1) where F_total is finite, not computed (0) elsewhere.
    """
    fixed = dict(fixed or {})
    names = [n for n in ORDER if n in axes]
    shape = tuple(len(axes[n]) for n in names)
    F = np.asarray(data["F_total"], dtype=float)
    full = dict(data)
    full.setdefault("F_osmotic", F - np.asarray(data["F_maxwell"]))
    grids = np.meshgrid(*[np.asarray(axes[n], float) for n in names], indexing="ij")
    grid = dict(zip(names, grids))
    L = grid.get("length", fixed.get("length"))
    alpha = np.radians(grid.get("angle", fixed.get("angle", 0.0))) / 2
    t = grid.get("thickness", fixed.get("thickness", 0.0))
    centroid = 0.5 * (L * np.cos(alpha) - t * np.sin(alpha))
    full.setdefault("moment", (np.asarray(data["x_center"]) - centroid) * F)
    full.setdefault("error_estimate", 1e-4 * np.abs(F))
    full.setdefault("seconds", np.ones(shape))
    if status is None:
        status = np.where(np.isfinite(F), 1, 0)
    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        for n in names:
            nc.createDimension(n, len(axes[n]))
            var = nc.createVariable(n, "f8", (n,))
            var[:] = np.asarray(axes[n], dtype=float)
            var.long_name, var.units = LONG_NAMES[n]
        scalars = []
        for n, value in fixed.items():
            var = nc.createVariable(n, "f8", ())
            var.assignValue(float(value))
            var.long_name, var.units = LONG_NAMES[n]
            scalars.append(n)
        for name in FLOATS:
            var = nc.createVariable(name, "f8", tuple(names), fill_value=np.nan)
            var[:] = np.broadcast_to(np.asarray(full[name], dtype=float), shape)
            var.units = "s" if name == "seconds" else "1"
            if scalars:
                var.coordinates = " ".join(scalars)
        var = nc.createVariable("unknowns", "i8", tuple(names))
        var[:] = np.zeros(shape, dtype=np.int64)
        var = nc.createVariable("status", "i1", tuple(names))
        var[:] = np.asarray(status, dtype=np.int8)
        var.flag_values = np.array([0, 1, 2, 3], dtype=np.int8)
        var.flag_meanings = "not_computed ok accuracy_not_met failed"
        counts = {k: int(np.count_nonzero(np.asarray(status) == v))
                  for k, v in (("not_computed", 0), ("ok", 1), ("accuracy_not_met", 2),
                               ("failed", 3))}
        base = {"Conventions": "CF-1.10", "title": "test table", "source": "tests",
                "history": "written by tests", "pbgrid_table_format": 1,
                "pbgrid_version": "0", "surface": surface, "numerics": "{}",
                "accuracy": 1e-3, "atol": 0.0, "spec": "", "formula": "",
                "complete": int(counts["not_computed"] == 0),
                **{f"entries_{k}": v for k, v in counts.items()}}
        base.update(attrs or {})
        nc.setncatts(base)
    return path

"""Small table files for lookup tests, written with the table package's own writer."""

from __future__ import annotations

import json

import numpy as np

from pbgrid.settings import NUMERICS
from pbgrid.table.schema import FORMULA, VARIABLES, table_dataset, write_table as _write


def write_table(path, axes, data, surface="potential", fixed=None, attrs=None, status=None):
    """Write a table file: axes {name: nodes}, data {F_total, F_maxwell, x_center: arrays}.

    The other variables are derived (F_osmotic, moment) or filled (error_estimate,
    seconds, unknowns); ``status`` defaults to ok (1) where F_total is finite and not
    computed (0) elsewhere.
    """
    fixed = dict(fixed or {})
    names = list(axes)
    shape = tuple(len(axes[n]) for n in names)
    F = np.asarray(data["F_total"], dtype=float)
    grids = dict(zip(names, np.meshgrid(*[np.asarray(axes[n], float) for n in names],
                                        indexing="ij")))
    L = grids.get("length", fixed.get("length"))
    alpha = np.radians(grids.get("angle", fixed.get("angle", 0.0))) / 2
    t = grids.get("thickness", fixed.get("thickness", 0.0))
    centroid = 0.5 * (L * np.cos(alpha) - t * np.sin(alpha))
    values = {"F_total": F, "F_maxwell": np.asarray(data["F_maxwell"], float),
              "F_osmotic": F - np.asarray(data["F_maxwell"], float),
              "x_center": np.asarray(data["x_center"], float),
              "moment": (np.asarray(data["x_center"]) - centroid) * F,
              "error_estimate": 1e-4 * np.abs(F), "seconds": np.ones(shape),
              "unknowns": np.zeros(shape, dtype=np.int64),
              "status": np.where(np.isfinite(F), 1, 0) if status is None else status}
    values = {k: np.broadcast_to(np.asarray(v, dtype=VARIABLES[k][0]), shape).copy()
              for k, v in values.items()}
    base = {"title": "test table", "source": "tests", "history": "written by tests",
            "date_created": "2026-01-01T00:00:00+00:00", "pbgrid_version": "0",
            "surface": surface, "numerics": json.dumps(NUMERICS.as_dict()),
            "numerics_version": NUMERICS.version,
            "numerics_fingerprint": NUMERICS.fingerprint, "accuracy": 1e-3, "atol": 0.0,
            "max_unknowns": np.int64(16_000_000), "spec": "", "formula": FORMULA,
            "complete": np.int8(1 if np.all(values["status"] != 0) else 0),
            "failures": "[]"}
    base.update(attrs or {})
    _write(table_dataset(axes, fixed, values, base), path)
    return path

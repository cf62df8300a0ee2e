"""Entries of a new spec taken from tables already built under the same settings.

Refining a table (a node added on one axis, a range extended) changes its spec, so its
journal cannot be resumed; but every entry whose parameters are nodes of an existing table
is the same `compute_force` call, and computing it again would give the same bits. A build
given ``reuse`` files copies those entries, provided each file was built with the same
numerics, surface, accuracy, absolute floor and grid budget as the spec asks; any
difference is refused, never mixed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .errors import TableInputError
from .schema import AXES, FINISHED, FLOAT_VARIABLES, STATUS, open_table
from .spec import TableSpec

__all__ = ["reusable_entries"]

# Node values of two files count as the same node within this relative difference (a
# log-spaced axis computed for another spec may differ in the last bit).
SAME_NODE = 1e-12


def reusable_entries(spec: TableSpec, paths) -> dict[int, tuple[str, dict]]:
    """Records of ``spec``'s entries found in the table files ``paths``.

    Parameters
    ----------
    spec : TableSpec
    paths : sequence of str or Path
        Table files (complete or partial); the first file holding an entry wins.

    Returns
    -------
    dict
        Flat entry index of ``spec`` -> (the file, as given, and the record in the
        journal's form: the table variables, ``status`` and ``message``).

    Raises
    ------
    TableInputError
        A file that cannot be read, or that was built under other settings (the message
        names the setting, both values, and that such entries would not be the ones this
        spec computes).
    """
    records: dict[int, tuple[str, dict]] = {}
    for name in paths:
        path = Path(name)
        ds = open_table(path)
        _check_settings(path, ds, spec)
        for index, record in _matching(path, ds, spec):
            records.setdefault(index, (str(name), record))
    return records


def _check_settings(path: Path, ds, spec: TableSpec) -> None:
    from pbgrid.settings import NUMERICS

    attrs = ds.attrs
    wanted = (("numerics_fingerprint", NUMERICS.fingerprint,
               f"numerics version {attrs.get('numerics_version')}, this pbgrid "
               f"{NUMERICS.version}"),
              ("surface", spec.surface, None),
              ("accuracy", spec.accuracy, None),
              ("atol", spec.atol, None),
              ("max_unknowns", spec.max_unknowns, None))
    for key, value, detail in wanted:
        have = attrs.get(key)
        same = (have == value if isinstance(value, str)
                else have is not None and float(have) == float(value))
        if not same:
            detail = f" ({detail})" if detail else ""
            raise TableInputError(
                f"--reuse {path}: built with {key} {have}, this build {value}{detail}; its "
                "entries are not the ones this spec computes")


def _nodes(ds, name: str) -> np.ndarray | None:
    """The values of parameter ``name`` in the file: its axis, its fixed value, or None."""
    if name in ds.dims:
        return np.asarray(ds[name].values, dtype=float)
    if name in ds.coords or name in ds.variables:
        return np.atleast_1d(np.asarray(ds[name].values, dtype=float))
    return None


def _positions(new: np.ndarray, old: np.ndarray) -> np.ndarray:
    """For each new node, the index of the same node among the old ones, or -1."""
    out = np.full(new.size, -1, dtype=np.int64)
    for k, x in enumerate(new):
        close = np.abs(old - x) <= SAME_NODE * np.maximum(np.abs(old), abs(x))
        hits = np.flatnonzero(close)
        if hits.size:
            out[k] = hits[0]
    return out


def _matching(path: Path, ds, spec: TableSpec):
    """(new flat index, record) of every finished entry of ``ds`` at a node of ``spec``."""
    names = [n for n in AXES if n in spec.axes or n in spec.fixed]
    old_dims = [d for d in ds["F_total"].dims]
    # Per parameter of the spec: where each of its values sits in the file.
    where = {}
    for name in names:
        new = np.atleast_1d(np.asarray(spec.axes.get(name, spec.fixed.get(name)), float))
        old = _nodes(ds, name)
        if old is None:
            return
        where[name] = _positions(new, old)
    if any(d not in where for d in old_dims):
        return
    # The file's dimensions, indexed by the spec's entries; entries at a value the file
    # lacks are left out.
    grids = np.meshgrid(*[where[n] if n in spec.axes else where[n][:1] for n in names],
                        indexing="ij")
    along = {n: g.reshape(-1) for n, g in zip(names, grids)}
    found = np.all([along[n] >= 0 for n in names], axis=0)
    if not found.any():
        return
    index = tuple(along[d][found] for d in old_dims)
    data = {name: np.asarray(ds[name].values)[index] for name in (*FLOAT_VARIABLES,
                                                                     "unknowns", "status")}
    relative = spec.accuracy
    for position, flat in enumerate(np.flatnonzero(found)):
        status = int(data["status"][position])
        if status not in FINISHED:
            continue
        record = {name: float(data[name][position]) for name in FLOAT_VARIABLES}
        record.update(unknowns=int(data["unknowns"][position]), status=status, message=None)
        if status == STATUS["accuracy_not_met"]:
            bound = max(relative * abs(record["F_total"]), spec.atol)
            record["message"] = (
                f"error estimate {record['error_estimate']:.3g} above {bound:.3g} within "
                f"max_unknowns {spec.max_unknowns} (taken from {path.name})")
        if not math.isfinite(record["F_total"]):
            continue
        yield int(flat), record

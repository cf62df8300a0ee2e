"""The table file: one CF-1.10 netCDF-4 file, laid out as docs/tables.md describes.

`table_dataset` assembles the layout in memory, `write_table` writes it atomically (a
temporary file in the target's directory, then a rename, so a reader never sees half a
file), and `open_table` reads a file back into memory after checking that it is a pbgrid
table, raising a one-line `TableFileError` otherwise.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .errors import TableFileError

__all__ = ["FORMAT_VERSION", "AXES", "AXIS_ATTRS", "VARIABLES", "STATUS", "STATUS_NAMES",
           "FINISHED", "table_dataset", "write_table", "open_table", "status_counts"]

FORMAT_VERSION = 1

# Axis order of every table; an axis that is not swept is absent as a dimension.
AXES = ("length", "gap", "angle", "potential", "charge", "thickness")
AXIS_ATTRS = {
    "length": {"long_name": "plate length in Debye lengths", "units": "1"},
    "gap": {"long_name": "minimum surface-to-surface distance in Debye lengths",
            "units": "1"},
    "angle": {"long_name": "angle between the plates", "units": "degree"},
    "potential": {"long_name": "surface potential z e psi0 / kT", "units": "1"},
    "charge": {"long_name": "surface charge z e sigma lambda_D / (eps kT)", "units": "1"},
    "thickness": {"long_name": "plate thickness in Debye lengths", "units": "1"},
}

# name -> (dtype, long_name, units, comment: the scale of a dimensionless value)
_FORCE = "dimensionless, in units of n0 kT lambda_D (per unit depth of the plates)"
VARIABLES = {
    "F_total": (np.float64, "total double-layer force on plate 1 (osmotic + Maxwell), per "
                            "unit depth", "1", _FORCE),
    "F_osmotic": (np.float64, "osmotic part, integral of 2 (cosh u - 1) over the mid-plane",
                  "1", _FORCE),
    "F_maxwell": (np.float64, "Maxwell-stress part, F_total - F_osmotic", "1", _FORCE),
    "x_center": (np.float64, "line of action on the mid-plane, from plate 1's near end", "1",
                 "dimensionless, in Debye lengths lambda_D"),
    "moment": (np.float64, "torque on plate 1 about its centroid, counter-clockwise positive",
               "1", "dimensionless, in units of n0 kT lambda_D^2 (per unit depth)"),
    "error_estimate": (np.float64, "estimated absolute error of F_total", "1", _FORCE),
    "seconds": (np.float64, "wall time of the entry's computation", "s", None),
    "unknowns": (np.int64, "nodes of the finest grid used", "1", None),
    "status": (np.int8, "entry status", None, None),
}
FLOAT_VARIABLES = tuple(k for k, v in VARIABLES.items() if v[0] == np.float64)

STATUS = {"not_computed": 0, "ok": 1, "accuracy_not_met": 2, "failed": 3}
STATUS_NAMES = tuple(STATUS)
# Entries with a force: resumed, copied and shared as they are; a failed one is tried again.
FINISHED = (STATUS["ok"], STATUS["accuracy_not_met"])

REQUIRED_ATTRS = ("Conventions", "title", "source", "history", "date_created",
                  "pbgrid_table_format", "pbgrid_version", "surface", "numerics",
                  "numerics_version", "numerics_fingerprint", "accuracy", "atol",
                  "max_unknowns", "spec", "formula", "complete", "failures",
                  *(f"entries_{name}" for name in STATUS_NAMES))

FORMULA = ("F_total = integral over the mid-plane y = 0 of 2 (cosh u - 1) + (du/dx)^2 dx "
           "(osmotic + Maxwell traction; du/dy = 0 there by symmetry), on plate 1 along +y, "
           "repulsive when positive; F_osmotic is the first term alone, F_maxwell = F_total "
           "- F_osmotic; x_center = integral x p dx / F_total; moment = (x_center - x of "
           "plate 1's centroid) F_total. Each entry is pbgrid.compute_force extrapolated "
           "over a ladder of grids to max(accuracy |F_total|, atol)")

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_CLASSIC_SIGNATURES = (b"CDF\x01", b"CDF\x02", b"CDF\x05")


def status_counts(status: np.ndarray) -> dict[str, int]:
    """Entries per status name, for the ``entries_*`` attributes."""
    status = np.asarray(status)
    return {name: int(np.count_nonzero(status == code)) for name, code in STATUS.items()}


def table_dataset(axes: dict, fixed: dict, values: dict, attrs: dict):
    """The table as an xarray Dataset in the file's layout.

    Parameters
    ----------
    axes : dict
        Swept axis name -> strictly increasing values; any of `AXES`, in that order.
    fixed : dict
        Parameters held fixed (e.g. ``{"thickness": 0.0}``): scalar coordinates.
    values : dict
        Variable name -> array of the axes' shape, for every name in `VARIABLES`.
    attrs : dict
        Global attributes; the ``entries_*`` counts are filled in from ``status``.
    """
    import xarray as xr

    dims = tuple(name for name in AXES if name in axes)
    if list(dims) != list(axes):
        raise ValueError(f"axes {list(axes)} must be a subset of {list(AXES)} in that order")
    shape = tuple(len(axes[d]) for d in dims)
    coords = {}
    for name in dims:
        coords[name] = xr.Variable((name,), np.asarray(axes[name], dtype=np.float64),
                                   attrs=dict(AXIS_ATTRS[name]))
    for name, value in fixed.items():
        coords[name] = xr.Variable((), np.float64(value), attrs=dict(AXIS_ATTRS[name]))
    data = {}
    for name, (dtype, long_name, units, comment) in VARIABLES.items():
        array = np.asarray(values[name], dtype=dtype)
        if array.shape != shape:
            raise ValueError(f"{name} has shape {array.shape}, the axes give {shape}")
        var_attrs = {"long_name": long_name}
        if units is not None:
            var_attrs["units"] = units
        if comment is not None:
            var_attrs["comment"] = comment
        if name == "status":
            var_attrs["flag_values"] = np.array(list(STATUS.values()), dtype=np.int8)
            var_attrs["flag_meanings"] = " ".join(STATUS_NAMES)
        data[name] = xr.Variable(dims, array, attrs=var_attrs)
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(attrs)
    ds.attrs["Conventions"] = "CF-1.10"
    ds.attrs["pbgrid_table_format"] = np.int32(FORMAT_VERSION)
    for name, count in status_counts(ds["status"].values).items():
        ds.attrs[f"entries_{name}"] = np.int64(count)
    return ds


def _encoding(ds) -> dict:
    encoding = {}
    for name in ds.variables:
        if name in FLOAT_VARIABLES:
            encoding[name] = {"_FillValue": np.nan}
        else:
            # Coordinates have no missing values (CF); status and unknowns use 0.
            encoding[name] = {"_FillValue": None}
    return encoding


def check_writable(path) -> None:
    """Raise the OSError that `write_table` would meet at ``path``: it writes a file in
    the same directory and renames it over ``path``, so the directory must take a new
    file (whether ``path`` itself is writable does not matter)."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    probe = directory / f".{path.name}.probe-{os.getpid()}"
    with open(probe, "xb"):
        pass
    probe.unlink()


def write_table(ds, path) -> Path:
    """Write ``ds`` to ``path`` atomically: a temporary file beside it, then a rename.

    The entry counts are refreshed from ``status`` first, so they always agree with it.
    """
    path = Path(path)
    for name, count in status_counts(ds["status"].values).items():
        ds.attrs[f"entries_{name}"] = np.int64(count)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=_encoding(ds))
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        sync_directory(path.parent)    # the rename durable before a journal goes
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _unreadable(path: Path, exc: BaseException) -> TableFileError:
    """The one-line error for a file the netCDF library cannot open or read."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as err:
        return TableFileError(f"{path}: cannot read the file ({err.strerror or err})")
    reason = " ".join(str(exc).split()) or type(exc).__name__
    if head.startswith(_HDF5_SIGNATURE) or head[:4] in _CLASSIC_SIGNATURES:
        return TableFileError(f"{path}: the netCDF file is damaged or truncated "
                              f"(the netCDF library says: {reason}); build it again")
    return TableFileError(f"{path}: not a netCDF file (a pbgrid table is a netCDF-4 file "
                          "written by 'pbgrid table build')")


def open_table(path):
    """Read a table file into memory and check its layout.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    xarray.Dataset
        Loaded (the file is closed again), with the variables and attributes of
        docs/tables.md.

    Raises
    ------
    TableFileError
        A one-line message for a missing, unreadable, truncated or foreign file, or one
        that is not laid out as a pbgrid table.

    Examples
    --------
    >>> ds = open_table("quick.nc")  # doctest: +SKIP
    >>> ds["F_total"].sel(gap=1.0, method="nearest")  # doctest: +SKIP
    """
    import xarray as xr

    path = Path(path)
    if not path.exists():
        raise TableFileError(f"{path}: no such file")
    if not path.is_file():
        raise TableFileError(f"{path}: not a file")
    try:
        with xr.open_dataset(path, engine="netcdf4", mask_and_scale=True) as ds:
            ds.load()
    except (OSError, RuntimeError, ValueError, KeyError, IndexError) as exc:
        raise _unreadable(path, exc) from None
    _check_layout(path, ds)
    return ds


def _check_layout(path: Path, ds) -> None:
    if "pbgrid_table_format" not in ds.attrs:
        raise TableFileError(f"{path}: a netCDF file but not a pbgrid table (it has no "
                             "pbgrid_table_format attribute)")
    try:
        version = int(ds.attrs["pbgrid_table_format"])
    except (TypeError, ValueError):
        version = None
    if version != FORMAT_VERSION:
        raise TableFileError(f"{path}: pbgrid table format {ds.attrs['pbgrid_table_format']!r}"
                             f" is not supported; this pbgrid reads format {FORMAT_VERSION}")
    problems = []
    missing = [name for name in REQUIRED_ATTRS if name not in ds.attrs]
    if missing:
        problems.append(f"missing global attributes {', '.join(missing)}")
    missing = [name for name in VARIABLES if name not in ds.data_vars]
    if missing:
        problems.append(f"missing variables {', '.join(missing)}")
    surface = ds.attrs.get("surface")
    if surface not in ("potential", "charge"):
        problems.append(f"surface = {surface!r} must be 'potential' or 'charge'")
    dims = tuple(name for name in AXES if name in ds.dims)
    if set(ds.dims) - set(AXES) - {"sample"}:
        extra = sorted(set(ds.dims) - set(AXES) - {"sample"})
        problems.append(f"unknown dimensions {', '.join(map(str, extra))}")
    other = {"potential": "charge", "charge": "potential"}.get(surface)
    if other is not None and other in ds.dims:
        problems.append(f"a {surface} table cannot have a {other} axis")
    for name in dims:
        if name not in ds.coords:
            problems.append(f"axis {name} has no coordinate variable")
            continue
        values = ds[name].values
        if not (values.size and np.all(np.isfinite(values)) and np.all(np.diff(values) > 0)):
            problems.append(f"axis {name} is not strictly increasing")
    for name in VARIABLES:
        if name in ds.data_vars and ds[name].dims != dims:
            problems.append(f"variable {name} has dimensions {ds[name].dims}, expected {dims}")
    if "status" in ds.data_vars:
        codes = np.unique(ds["status"].values)
        unknown = [int(c) for c in codes if int(c) not in STATUS.values()]
        if unknown:
            problems.append(f"status has values {unknown} outside the flags "
                            f"{list(STATUS.values())}")
    if ds.attrs.get("complete") not in (0, 1):
        problems.append(f"complete = {ds.attrs.get('complete')!r} must be 0 or 1")
    for name in ("numerics", "failures"):
        if name in ds.attrs:
            try:
                value = json.loads(ds.attrs[name])
            except (TypeError, ValueError):
                problems.append(f"attribute {name} is not JSON")
                continue
            if name == "failures" and not (isinstance(value, list)
                                           and all(isinstance(v, dict) for v in value)):
                problems.append("attribute failures is not a list of entries")
    for name in ("accuracy", "atol", "max_unknowns"):
        if name in ds.attrs:
            try:
                value = float(ds.attrs[name])
            except (TypeError, ValueError):
                value = math.nan
            if not math.isfinite(value) or name == "max_unknowns" and value != int(value):
                problems.append(f"attribute {name} = {ds.attrs[name]!r} is not a finite "
                                + ("whole " if name == "max_unknowns" else "") + "number")
    # What a lookup needs: each parameter an axis or one fixed value (thickness may be
    # neither: a thin-plate table).
    for name in ("length", "gap", "angle", surface):
        if name in AXES and name not in dims and not (name in ds.variables
                                                       and ds[name].ndim == 0):
            problems.append(f"no {name} axis and no fixed {name}")
    if problems:
        raise TableFileError(f"{path}: not a valid pbgrid table: {'; '.join(problems)}")


def sync_directory(path) -> None:
    """Make a rename or an unlink in directory ``path`` durable (where the system can)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)

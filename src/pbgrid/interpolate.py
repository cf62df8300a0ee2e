"""Force tables at run time: `load_table` and `ForceTable.force`.

A table file (docs/tables.md) holds forces on the nodes of a rectilinear grid of the
dimensionless parameters; this module interpolates them (docs/lookup.md). The rule is
written in the file as ``interpolation_*`` attributes, so that a reader in another
language reproduces a lookup:

* along each axis, a coordinate X = x, log x, 1/x or asinh(x / scale) and an order, 1
  (linear) or 3 (the not-a-knot cubic spline through the axis' nodes: C2, exact on
  cubics in X; files of rule version 1 use the cubic Hermite with three-point slopes);
* the tensor product of the axes' weights applied to three quantities per node:
  asinh(F_total / force_scale), F_maxwell / F_total and x_center / length;
* outside the table, a policy per call and per axis: raise, clip, nan or extrapolate
  (beyond the largest gap the exponential decay of the double-layer force, beyond the
  longest plate the long-plate limit built on the exact 1D pressure).

The numbers come from one numba kernel (`pbgrid._kernels.lookup`), which a user's own
``@njit`` loop can call with `ForceTable.arrays`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import _validate as V
from ._kernels import lookup as K

__all__ = ["load_table", "ForceTable", "TableForce", "InterpolationRule", "LookupArrays",
           "default_rule", "kernel_array", "POLICIES"]

POLICIES = ("raise", "clip", "nan", "extrapolate")
_POLICY_CODES = {"raise": K.RAISE, "clip": K.CLIP, "nan": K.NAN, "extrapolate": K.EXTRAPOLATE}
TRANSFORMS = ("linear", "log", "reciprocal", "asinh")
_TRANSFORM_CODES = {"linear": K.LINEAR, "log": K.LOG, "reciprocal": K.RECIPROCAL,
                    "asinh": K.ASINH}
SURFACES = ("potential", "charge")
# Parameter names in the kernel's order; index 3 is the table's surface ("potential" or
# "charge").
PARAMETERS = ("length", "gap", "angle", "surface", "thickness")
# Version 1: order 3 is the cubic Hermite with three-point slopes; version 2: the
# not-a-knot cubic spline (at the same nodes 3-5x smaller errors on the default table).
RULE_VERSION = 2
RULE_VERSIONS = (1, 2)
CUBICS = {1: "hermite", 2: "spline"}
QUANTITIES = ("asinh(F_total / interpolation_force_scale)", "F_maxwell / F_total",
              "x_center / length")
# Beyond the largest gap the force decays like exp(-gap): the screening of the
# double-layer overlap (PHYSICS.md, weak overlap: P ~ 64 tanh^2(u0/4) exp(-D)).
DEFAULT_DECAY_RATE = 1.0
# asinh(F / a) is log-like where F >> a; with no absolute floor in the table, a is far
# below any force a table resolves (n0 kT lambda_D per unit depth).
DEFAULT_FORCE_SCALE = 1e-8
# A table's absolute floor over its default force scale. At a = atol the forces just above
# the floor, at the largest gaps, sat where asinh(F / a) bends from log to linear, and a
# cubic in the gap missed them by up to 9 % (a thin charge table: 1.1e-5 at F 1.2e-4);
# two decades below, asinh(F / a) is log(2 F / a) to 1e-5 at the floor.
FLOOR_OVER_FORCE_SCALE = 100.0
# The coordinate and order of each axis unless the file says otherwise (docs/lookup.md).
DEFAULT_TRANSFORMS = {"length": "log", "gap": "linear", "angle": "asinh", "potential": "log",
                      "charge": "log", "thickness": "log"}
# The scale of an asinh coordinate: near-parallel plates lose force over an opening of
# the far end comparable to the gap, an angle ~ gap / length radians, so the angle is
# interpolated in asinh(angle / 1 degree), linear below a degree and logarithmic above
# (docs/lookup.md, measured with tables/node_study.py).
DEFAULT_SCALES = {"angle": 1.0}
# The 1D pressure grid of the strips beyond the longest plate: columns in equal steps of
# ln gap up to this gap, where the pressure has long reached its exp(-gap) law; the
# cubics in ln gap are within 1e-7 of the exact pressure below gap 1 and 2e-6 at 40.
PRESSURE_COLUMNS = 160
PRESSURE_TOP_GAP = 40.0
DEFAULT_ORDERS = {"length": 3, "gap": 3, "angle": 3, "potential": 3, "charge": 3,
                  "thickness": 3}


# From this many queries on, `ForceTable.force` runs them on numba's threads, in blocks
# of at least this many (fewer would cost more in starting the threads than they save).
THREADED_QUERIES = 20_000
# Memory per query of `ForceTable.force`: five inputs, five outputs and a status.
QUERY_BYTES = 8 * (5 + 5) + 1
_THREADED = threading.Lock()


def _lookup_many(flat, out, status, policy, arrays) -> int:
    """Fill out and status for the queries ``flat``: on numba's threads when there are
    many and no other thread of this process is in the threaded kernel at the moment
    (numba's workqueue layer is not re-entrant), else in this thread. Returns the worst
    status."""
    import numba

    blocks = min(numba.get_num_threads(), out.shape[0] // THREADED_QUERIES)
    if blocks > 1 and _THREADED.acquire(blocking=False):
        try:
            return K.lookup_many_threaded(*flat, out, status, np.empty((blocks, K.NPARAM)),
                                          np.empty((blocks, K.NOUT)), policy, *arrays)
        finally:
            _THREADED.release()
    return K.lookup_many(*flat, out, status, np.empty(K.NPARAM), np.empty(K.NOUT), policy,
                         *arrays)


class LookupArrays(NamedTuple):
    """The arrays `pbgrid._kernels.lookup.lookup` takes after (query, out, policy)."""

    nodes: np.ndarray
    coords: np.ndarray
    cells: np.ndarray
    axes: np.ndarray
    constants: np.ndarray
    values: np.ndarray
    pressure: np.ndarray
    rows: np.ndarray


@dataclass(frozen=True)
class TableForce:
    """Interpolated forces per unit depth, dimensionless (PHYSICS.md), broadcast shape.

    Attributes
    ----------
    total, osmotic, maxwell : ndarray or float
        F_total, F_osmotic and F_maxwell in n0 kT lambda_D.
    x_center : ndarray or float
        Line of action on the mid-plane, from plate 1's near end, in lambda_D.
    moment : ndarray or float
        Torque on plate 1 about its centroid, counter-clockwise positive, n0 kT lambda_D^2.
    status : ndarray or int
        Kernel status per query (`pbgrid._kernels.lookup`: 0 in range, 1 clipped,
        2 extrapolated, 4 NaN by the "nan" policy, 7 a missing entry).
    """

    total: np.ndarray | float
    osmotic: np.ndarray | float
    maxwell: np.ndarray | float
    x_center: np.ndarray | float
    moment: np.ndarray | float
    status: np.ndarray | int


@dataclass(frozen=True)
class InterpolationRule:
    """How a table is interpolated: per axis a coordinate transform and an order.

    Parameters
    ----------
    axes : tuple of str
        The table's dimensions, in file order.
    transforms : tuple of str
        Per axis "linear" (X = x), "log" (X = ln x), "reciprocal" (X = 1/x) or "asinh"
        (X = asinh(x / scale)).
    orders : tuple of int
        Per axis 1 (linear) or 3 (cubic).
    scales : tuple of float
        Per axis the scale of an "asinh" coordinate (> 0; ignored by the others).
    force_scale : float
        a in the interpolated quantity asinh(F_total / a), > 0.
    decay_rate : float
        Rate of the exponential decay of the force beyond the largest gap, per Debye
        length, > 0.
    cubic : {"spline", "hermite"}
        What order 3 means: the not-a-knot cubic spline through all the nodes of the
        axis (rule version 2), or the cubic Hermite with slopes from the quadratic
        through three neighbouring nodes (version 1).
    """

    axes: tuple[str, ...]
    transforms: tuple[str, ...]
    orders: tuple[int, ...]
    scales: tuple[float, ...] | None = None
    force_scale: float = DEFAULT_FORCE_SCALE
    decay_rate: float = DEFAULT_DECAY_RATE
    cubic: str = "spline"

    def __post_init__(self):
        if self.scales is None:
            object.__setattr__(self, "scales", (1.0,) * len(self.axes))
        object.__setattr__(self, "scales", tuple(float(v) for v in self.scales))
        if not len(self.axes) == len(self.transforms) == len(self.orders) == len(self.scales):
            raise ValueError(f"interpolation rule: {len(self.axes)} axes {self.axes} but "
                             f"{len(self.transforms)} transforms and {len(self.orders)} orders")
        for axis, kind, order in zip(self.axes, self.transforms, self.orders):
            if kind not in TRANSFORMS:
                raise ValueError(f"interpolation transform {kind!r} of axis {axis!r} is not "
                                 f"one of {', '.join(TRANSFORMS)}")
            if order not in (1, 3):
                raise ValueError(f"interpolation order {order!r} of axis {axis!r} must be 1 "
                                 "(linear) or 3 (cubic)")
        if self.cubic not in CUBICS.values():
            raise ValueError(f"interpolation cubic {self.cubic!r} must be one of "
                             f"{', '.join(CUBICS.values())}")
        for axis, scale in zip(self.axes, self.scales):
            if not (math.isfinite(scale) and scale > 0):
                raise ValueError(f"interpolation scale {scale!r} of axis {axis!r} must be a "
                                 "finite number > 0")
        for name in ("force_scale", "decay_rate"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"interpolation {name} = {value!r} must be a finite number > 0")

    @property
    def version(self) -> int:
        """The rule version that describes this rule in a file."""
        return {cubic: v for v, cubic in CUBICS.items()}[self.cubic]

    def attributes(self) -> dict:
        """The rule as netCDF global attributes (docs/lookup.md, "In the file")."""
        if self.cubic == "spline":
            cubic = ("order 3: on each cell the cubic with the nodal values and slopes "
                     "of the not-a-knot cubic spline through all the nodes of the axis "
                     "(an axis of three nodes: the quadratic through them); the tensor "
                     "product of these 1D splines")
        else:
            cubic = ("order 3: cubic Hermite on the cell with nodal slopes from the "
                     "quadratic through nodes k-1, k, k+1 (the three end nodes at the ends)")
        return {
            "interpolation_version": np.int32(self.version),
            "interpolation_axes": " ".join(self.axes),
            "interpolation_transforms": " ".join(self.transforms),
            "interpolation_orders": np.asarray(self.orders, dtype=np.int32),
            "interpolation_coordinate_scales": np.asarray(self.scales, dtype=np.float64),
            "interpolation_quantities": "; ".join(QUANTITIES),
            "interpolation_force_scale": float(self.force_scale),
            "interpolation_decay_rate": float(self.decay_rate),
            "interpolation_method": (
                "tensor product over the axes of 1D weights in the coordinate X of each "
                "axis (linear: x, log: ln x, reciprocal: 1/x, asinh: asinh(x / scale) with "
                "the axis' coordinate scale); order 1: linear on the cell; "
                f"{cubic}; F_maxwell / F_total is multilinear; outputs "
                "F_total = force_scale sinh(q0), F_maxwell = q1 F_total, F_osmotic = "
                "F_total - F_maxwell, x_center = q2 length, moment = (x_center - x_centroid) "
                "F_total with x_centroid = (length cos(angle/2) - thickness sin(angle/2)) / 2"),
        }

    @classmethod
    def from_attributes(cls, attrs: Mapping, axes: tuple[str, ...],
                        nodes: Mapping | None = None) -> InterpolationRule:
        """Read the rule from a file's attributes; the default rule (`default_rule` of
        the axes and their ``nodes``) if it has none."""
        if "interpolation_version" not in attrs:
            return default_rule(axes, float(attrs.get("atol", 0.0) or 0.0), nodes)
        raw = np.asarray(attrs["interpolation_version"]).item()
        try:
            version = int(raw)
        except (TypeError, ValueError):
            raise ValueError(f"interpolation_version = {raw!r} is not an integer") from None
        if version not in RULE_VERSIONS:
            raise ValueError(f"interpolation_version = {version} is not supported by this "
                             f"pbgrid (it reads versions "
                             f"{', '.join(map(str, RULE_VERSIONS))}); upgrade pbgrid")
        named = tuple(str(attrs["interpolation_axes"]).split())
        if named != tuple(axes):
            raise ValueError(f"interpolation_axes {' '.join(named)!r} do not match the "
                             f"table's dimensions {' '.join(axes)!r}")
        return cls(axes=named,
                   transforms=tuple(str(attrs["interpolation_transforms"]).split()),
                   orders=tuple(int(v) for v in np.atleast_1d(attrs["interpolation_orders"])),
                   scales=tuple(float(v) for v in
                                np.atleast_1d(attrs["interpolation_coordinate_scales"])),
                   force_scale=float(attrs["interpolation_force_scale"]),
                   decay_rate=float(attrs["interpolation_decay_rate"]),
                   cubic=CUBICS[version])


def default_rule(axes, atol: float = 0.0, nodes: Mapping | None = None) -> InterpolationRule:
    """The default interpolation rule for a table with these dimensions.

    Parameters
    ----------
    axes : sequence of str
        The dimensions, in file order (length, gap, angle, potential or charge, thickness).
    atol : float
        The table's absolute floor of F_total; the force scale of asinh(F_total / a) is
        a = atol / FLOOR_OVER_FORCE_SCALE, so that the interpolation is log-like down
        to well below the floor and linear only far below it (DEFAULT_FORCE_SCALE when
        0).
    nodes : mapping, optional
        Axis -> node values: an axis whose first node is not positive (a thickness axis
        from 0) takes a linear coordinate instead of a logarithmic one.

    Examples
    --------
    >>> default_rule(("length", "gap")).transforms
    ('log', 'linear')
    """
    axes = tuple(axes)
    unknown = [a for a in axes if a not in DEFAULT_TRANSFORMS]
    if unknown:
        raise ValueError(f"table axis {unknown[0]!r} is not one of "
                         f"{', '.join(DEFAULT_TRANSFORMS)}")
    nodes = nodes or {}

    def transform(axis):
        kind = DEFAULT_TRANSFORMS[axis]
        if kind in ("log", "reciprocal") and axis in nodes and np.min(nodes[axis]) <= 0:
            return "linear"
        return kind

    return InterpolationRule(axes=axes, transforms=tuple(transform(a) for a in axes),
                             orders=tuple(DEFAULT_ORDERS[a] for a in axes),
                             scales=tuple(DEFAULT_SCALES.get(a, 1.0) for a in axes),
                             force_scale=(atol / FLOOR_OVER_FORCE_SCALE if atol > 0
                                          else DEFAULT_FORCE_SCALE))


# ---------------------------------------------------------------------- the table
class ForceTable:
    """A force table in memory, ready for lookups; made by `load_table`.

    Attributes
    ----------
    path : Path or None
    surface : {"potential", "charge"}
    axes : dict
        Dimension name -> node values (increasing), in file order.
    fixed : dict
        Parameters held at one value (e.g. a fixed thickness) -> value.
    rule : InterpolationRule
    attrs : dict
        The file's global attributes.
    arrays : LookupArrays
        What the numba kernel `pbgrid._kernels.lookup.lookup` takes; made on first
        access (its pressure grid, for the long-plate extrapolation, takes ~1 s on a
        table of eight surface nodes).
    """

    def __init__(self, axes: Mapping[str, np.ndarray], data: Mapping[str, np.ndarray],
                 surface: str, fixed: Mapping[str, float] | None = None,
                 rule: InterpolationRule | None = None, attrs: Mapping | None = None,
                 path: Path | None = None):
        if surface not in SURFACES:
            raise ValueError(f"surface = {surface!r} must be one of {', '.join(SURFACES)}")
        self.surface = surface
        self.path = path
        self.attrs = dict(attrs or {})
        self.axes = {name: np.asarray(v, dtype=float) for name, v in axes.items()}
        self.fixed = {name: float(v) for name, v in (fixed or {}).items()}
        names = self._parameter_names()
        for name in self.axes:
            if name not in names:
                raise ValueError(f"table axis {name!r} is not one of {', '.join(names)}")
        for name, nodes in self.axes.items():
            if nodes.ndim != 1 or nodes.size < 1 or not np.all(np.isfinite(nodes)):
                raise ValueError(f"table axis {name!r} must be a 1D array of finite values")
            if np.any(np.diff(nodes) <= 0):
                raise ValueError(f"table axis {name!r} is not strictly increasing: {nodes}")
            # The interpolation works in ln(length), ln(gap), ln(value): those are > 0.
            if name in ("length", "gap", "potential", "charge") and nodes[0] <= 0.0:
                raise ValueError(f"table axis {name!r} starts at {nodes[0]:g}; its nodes "
                                 "must be > 0")
            if name == "angle" and (nodes[0] < 0.0 or nodes[-1] > 180.0):
                raise ValueError(f"table axis 'angle' runs from {nodes[0]:g} to "
                                 f"{nodes[-1]:g}; its nodes must lie in 0..180 degrees")
            if name == "thickness" and nodes[0] < 0.0:
                raise ValueError(f"table axis 'thickness' starts at {nodes[0]:g}; its "
                                 "nodes must be >= 0")
        for name in names[:4]:
            if name not in self.axes and name not in self.fixed:
                raise ValueError(f"the table has no {name} axis and no fixed {name}: a "
                                 "lookup would ignore the value given for it")
        self.rule = rule or default_rule(tuple(self.axes),
                                         float(self.attrs.get("atol", 0) or 0), self.axes)
        if self.rule.axes != tuple(self.axes):
            raise ValueError(f"interpolation rule axes {self.rule.axes} do not match the table "
                             f"axes {tuple(self.axes)}")
        shape = tuple(v.size for v in self.axes.values())
        self.data = {}
        for name in ("F_total", "F_maxwell", "x_center"):
            value = np.asarray(data[name], dtype=float)
            if value.shape != shape:
                raise ValueError(f"table variable {name} has shape {value.shape}, expected "
                                 f"{shape} from the axes")
            self.data[name] = value
        # Without the pressure grid of the long-plate extrapolation, which costs ~1 ms
        # of exact 1D solves per surface node and gap column: it is made on first use.
        self._bare = self._build_arrays()
        self._full: LookupArrays | None = None

    # --------------------------------------------------------------- building
    def _parameter_names(self) -> tuple[str, ...]:
        return ("length", "gap", "angle", self.surface, "thickness")

    def _build_arrays(self) -> LookupArrays:
        names = self._parameter_names()
        dims = list(self.axes)
        nodes = np.concatenate([self.axes[d] for d in dims])
        coords = np.empty_like(nodes)
        index = [K.buckets(self.axes[d]) for d in dims]
        axes = np.zeros((len(dims), K.BUCKET + max(b.size for b, _ in index)),
                        dtype=np.int64)
        shape = [self.axes[d].size for d in dims]
        spline = self.rule.cubic == "spline"
        spans = [K.span(n, order, spline) for n, order in zip(shape, self.rule.orders)]
        # Strides in slots: a spline axis holds a value and a slope per node.
        slots = [n * h for n, h in zip(shape, spans)]
        strides = np.cumprod([1] + slots[::-1])[:-1][::-1]
        cells = []
        coordinates = []
        start = cell = 0
        for k, d in enumerate(dims):
            n = self.axes[d].size
            kind = _TRANSFORM_CODES[self.rule.transforms[k]]
            if kind in (K.LOG, K.RECIPROCAL) and self.axes[d][0] <= 0:
                raise ValueError(f"axis {d!r} starts at {self.axes[d][0]:g}: a "
                                 f"{self.rule.transforms[k]} coordinate needs values > 0")
            # The kernel's own transform, so that a query at a node lands on it exactly.
            X = np.array([K.transform(float(x), kind, self.rule.scales[k])
                          for x in self.axes[d]])
            coords[start:start + n] = X
            coordinates.append(X)
            polynomials = K.cell_polynomials(X, self.rule.orders[k], spline)
            cells.append(polynomials)
            axes[k, :K.ROWS] = (start, n, kind, self.rule.orders[k], strides[k],
                                names.index(d), cell,
                                K.window(n, self.rule.orders[k], spline), spans[k],
                                index[k][0].size)
            axes[k, K.BUCKET:K.BUCKET + index[k][0].size] = index[k][0]
            start += n
            cell += len(polynomials)
        constants = np.empty(K.SCALES + 2 * len(dims) + 3)
        constants[K.FORCE_SCALE] = self.rule.force_scale
        constants[K.DECAY_RATE] = self.rule.decay_rate
        for p, name in enumerate(names):
            if name in self.axes:
                lo, hi = self.axes[name][0], self.axes[name][-1]
            elif name in self.fixed:
                lo = hi = self.fixed[name]
            else:
                lo, hi = -np.inf, np.inf
            constants[K.LOW + p], constants[K.HIGH + p] = lo, hi
        constants[K.SCALES:K.SCALES + len(dims)] = self.rule.scales
        constants[K.SCALES + len(dims):K.SCALES + 2 * len(dims)] = [
            inverse for _, inverse in index]
        _, grid = self._pressure_columns()
        constants[K.SCALES + 2 * len(dims):] = grid
        values = self.node_quantities()
        for k, d in enumerate(dims):
            if spans[k] == 2:
                values = K.with_slopes(values, k, coordinates[k])
        # NaN until `arrays` fills it in; same shape, so the kernels see one type.
        pressure = np.full(self._pressure_shape(), np.nan)
        # Quantity by quantity, so that a window's four slots of q0 (or q2) are adjacent.
        values = np.ascontiguousarray(values.reshape(-1, K.NQUANT).T).reshape(-1)
        rows = np.zeros(K.ROW_WIDTH)
        if len(dims) == 4 and axes[3, K.WINDOW] == 4:
            rows = K.cell_rows(values, slots[3], shape[3], spans[3])
            width = (shape[3] - 1) * K.ROW_WIDTH
            axes[:3, K.ROWS] = strides[:3] // slots[3] * width
            axes[3, K.ROWS] = K.ROW_WIDTH
        # One layout whatever the rule (`with_slopes` returns a transposed view), so that
        # every table shares the kernels' compiled specialisation.
        return LookupArrays(nodes, coords, np.ascontiguousarray(np.concatenate(cells)), axes,
                            constants, values, np.ascontiguousarray(pressure), rows)

    def node_quantities(self) -> np.ndarray:
        """The interpolated quantities (q0, q1, q2) at the nodes: (*shape, 3)."""
        F = self.data["F_total"]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.stack([np.arcsinh(F / self.rule.force_scale),
                             self.data["F_maxwell"] / F,
                             self.data["x_center"] / self._length_grid()], axis=-1)

    def _length_grid(self) -> np.ndarray:
        """Plate length at every node, broadcast to the table's shape."""
        shape = tuple(v.size for v in self.axes.values())
        if "length" in self.axes:
            k = list(self.axes).index("length")
            view = [1] * len(shape)
            view[k] = shape[k]
            return np.broadcast_to(self.axes["length"].reshape(view), shape)
        if "length" not in self.fixed:
            raise ValueError("the table has no length axis and no fixed length")
        return np.full(shape, self.fixed["length"])

    @property
    def arrays(self) -> LookupArrays:
        """What the numba kernel `pbgrid._kernels.lookup.lookup` takes (made once)."""
        if self._full is None:
            self._full = self._bare._replace(pressure=self._pressure_rows())
        return self._full

    def arrays_for(self, policy="raise") -> LookupArrays:
        """`arrays`, or without the pressure grid when ``policy`` does not extrapolate
        the length, the only lookups that read it: the same forces, without the grid's
        exact 1D solves (~1 ms per surface node and gap column). ``policy``: what
        `policy_codes` takes, or the codes it returns."""
        if not isinstance(policy, np.ndarray):
            policy = self.policy_codes(policy)
        if policy[K.LENGTH] == K.EXTRAPOLATE:
            return self.arrays
        return self._full if self._full is not None else self._bare

    def _pressure_columns(self) -> tuple[np.ndarray | None, tuple[float, float, float]]:
        """ln gap of the pressure grid's columns, `PRESSURE_COLUMNS` in equal steps from
        the table's smallest gap to `PRESSURE_TOP_GAP` and one more at each end for the
        cubic (None for a table without gaps or surface values), and the grid's
        constants for the kernel (`pbgrid._kernels.lookup._ln_pressure`)."""
        gaps, values = self._pressure_axes()
        if not (np.all(np.isfinite(gaps)) and np.all(np.isfinite(values))):
            return None, (0.0, 1.0, 1.0)
        n = PRESSURE_COLUMNS
        low = float(gaps[0])
        high = max(PRESSURE_TOP_GAP, 2.0 * low)
        step = math.log(high / low) / (n - 1)
        ln_gaps = math.log(low) + step * np.arange(-1, n + 1)
        return ln_gaps, (float(ln_gaps[0]), 1.0 / step, high)

    def _pressure_axes(self) -> tuple[np.ndarray, np.ndarray]:
        gaps = self.axes.get("gap", np.array([self.fixed.get("gap", np.nan)]))
        values = self.axes.get(self.surface,
                               np.array([self.fixed.get(self.surface, np.nan)]))
        return gaps, values

    def _pressure_shape(self) -> tuple[int, int]:
        """Rows: one per surface node, two (value and slope) on a spline surface axis,
        also for the grid of NaN of a table without gaps."""
        _, values = self._pressure_axes()
        dims = list(self.axes)
        rows = values.size
        if self.surface in self.axes:
            k = dims.index(self.surface)
            spline = self.rule.cubic == "spline"
            rows *= K.span(values.size, self.rule.orders[k], spline)
        return rows, PRESSURE_COLUMNS + 2

    def _pressure_rows(self) -> np.ndarray:
        """ln of the exact 1D pressure on the table's surface nodes (rows, with the
        spline slopes along the surface axis where it has them) and the gaps of
        `_pressure_columns`: the strips beyond the longest plate integrate it at their
        local gaps."""
        from . import gallery

        ln_gaps, _ = self._pressure_columns()
        if ln_gaps is None:
            return np.full(self._pressure_shape(), np.nan)
        _, values = self._pressure_axes()
        G, S = np.meshgrid(np.exp(ln_gaps), values, indexing="ij")
        oracle = (gallery.parallel_plates_pressure if self.surface == "potential"
                  else gallery.parallel_plates_pressure_charge)
        with np.errstate(divide="ignore"):
            P = np.log(np.asarray(oracle(G, S), dtype=float)).T
        if P.shape[0] != self._pressure_shape()[0]:
            # The pressure grid's rows follow the surface axis' rule.
            k = list(self.axes).index(self.surface)
            start = self._bare.axes[k, K.START]
            P = K.with_slopes(P, 0, self._bare.coords[start:start + values.size])
        return np.ascontiguousarray(P)

    # --------------------------------------------------------------- lookups
    def policy_codes(self, out_of_range="raise") -> np.ndarray:
        """The kernel's per-parameter policy array for ``out_of_range``.

        Parameters
        ----------
        out_of_range : str or mapping
            One of "raise", "clip", "nan", "extrapolate" for every axis, or a mapping
            axis name -> policy (axes not named raise).
        """
        names = self._parameter_names()
        codes = np.full(K.NPARAM, K.RAISE, dtype=np.int64)
        if isinstance(out_of_range, str):
            codes[:] = _policy_code(out_of_range, "out_of_range")
            return codes
        if not isinstance(out_of_range, Mapping):
            raise TypeError(f"out_of_range must be one of {', '.join(POLICIES)} or a mapping "
                            f"axis -> policy, got {out_of_range!r}")
        for axis, policy in out_of_range.items():
            if axis not in names:
                raise ValueError(f"out_of_range names axis {axis!r}; this table's parameters "
                                 f"are {', '.join(names)}")
            codes[names.index(axis)] = _policy_code(policy, f"out_of_range[{axis!r}]")
        return codes

    def force(self, length=None, gap=None, angle=None, potential=None, charge=None,
              thickness=None, out_of_range="raise") -> TableForce:
        """Interpolated force on plate 1, per unit depth, dimensionless.

        Parameters
        ----------
        length, gap, angle, thickness : float or array_like
            Plate length, minimum gap (Debye lengths), angle between the plates (degrees,
            0 to 180) and thickness; broadcast together. Each axis of the table must be
            given; a fixed parameter may be left out (it takes the table's value).
        potential, charge : float or array_like
            The surface value, whichever the table holds; its sign is ignored
            (F(-u0) = F(u0)).
        out_of_range : {"raise", "clip", "nan", "extrapolate"} or mapping
            What to do outside the table, for all axes or per axis (docs/lookup.md):
            raise a ValueError naming the axis, the value and the range; clip to the
            nearest table point; return NaN; or extrapolate with the physics (only beyond
            the largest gap and beyond the longest plate).

        Returns
        -------
        TableForce
            total, osmotic, maxwell, x_center, moment and the kernel status, floats for
            scalar inputs.

        Examples
        --------
        >>> import numpy as np
        >>> from pbgrid.interpolate import ForceTable
        >>> L, D = np.array([2.0, 4.0]), np.array([0.5, 1.0, 2.0])
        >>> F = 3.0 * L[:, None] * np.exp(-D[None, :])
        >>> table = ForceTable({"length": L, "gap": D},
        ...                    {"F_total": F, "F_maxwell": 0.1 * F, "x_center": 0.5 * L[:, None] + 0 * D},
        ...                    "potential", fixed={"angle": 0.0, "potential": 4.0})
        >>> round(table.force(length=3.0, gap=1.5).total, 4)
        2.0082
        """
        names = self._parameter_names()
        given = {"length": length, "gap": gap, "angle": angle, "thickness": thickness}
        if self.surface == "potential":
            if charge is not None:
                raise ValueError("this table is for constant potential (axis 'potential'); "
                                 "pass potential=, not charge=")
            given["potential"] = potential
        else:
            if potential is not None:
                raise ValueError("this table is for constant charge (axis 'charge'); "
                                 "pass charge=, not potential=")
            given["charge"] = charge
        columns = []
        for name in names:
            value = given[name]
            if value is None:
                if name in self.axes:
                    raise ValueError(f"the table has an axis {name!r} "
                                     f"({_range(self.axes[name])}): give {name}=")
                if name not in self.fixed and name != "thickness":
                    raise ValueError(f"the table does not say which {name} it holds: "
                                     f"give {name}=")
                value = self.fixed.get(name, 0.0)
            columns.append(V.real_array(name, value))
        try:
            shape = np.broadcast_shapes(*(c.shape for c in columns))
        except ValueError:
            shapes = ", ".join(f"{name} {c.shape}" for name, c in zip(names, columns))
            raise ValueError(f"the arguments do not broadcast together: {shapes}") from None
        policy = self.policy_codes(out_of_range)
        n = math.prod(shape)
        _check_query_count(n, shape)
        flat = [kernel_array(c.reshape(-1) if c.shape == shape else
                             np.broadcast_to(c, shape).reshape(-1) if c.size != 1 else
                             c.reshape(1)) for c in columns]
        out = np.empty((n, K.NOUT))
        status = np.empty(n, dtype=np.int8)
        worst = _lookup_many(flat, out, status, policy, self.arrays_for(policy))
        # The kernel flags every query these checks would refuse (a thickness the table
        # does not constrain aside), so they run, to name the value, only when it has.
        if worst >= K.OUT_OF_RANGE or not np.isfinite(columns[4]).all():
            _check_domain(names, columns)
            self._check_ranges(names, columns[:3] + [np.abs(columns[3]), columns[4]], policy)
        parts = [out[:, k].reshape(shape) for k in range(K.NOUT)]
        if shape == ():
            return TableForce(*(float(p) for p in parts), int(status[0]))
        return TableForce(*parts, status.reshape(shape))

    def at(self, thickness=None, potential=None, charge=None) -> ForceTable:
        """The table at one thickness or surface value (or both): those axes fixed.

        A DEM run holds its platelets' thickness, and often their charge, fixed. A
        5-axis table at one thickness has four axes, which the kernel's fast path
        serves: its lookups cost about a fourteenth of the 5-axis table's (docs/lookup.md);
        fixed at the surface value too, it has three, whose lookups run at 1.5 times the
        4-axis rate.
        The node values of the new table are this table's interpolation at the value
        (at a node, its entries there as they are, so a partial table whose slice at the
        value is finished gives a whole table), and the tensor-product rule gives the
        same forces there as `ForceTable.force` with that value, to rounding, inside the
        table and beyond it; with the surface value fixed, the long-plate extrapolation
        takes the exact 1D pressure at that value rather than its interpolation between
        the surface nodes.

        Parameters
        ----------
        thickness, potential, charge : float
            The value of an axis of the table (within its range); the surface value by
            whichever name the table holds, its sign ignored.

        Returns
        -------
        ForceTable
            With the value among its fixed parameters; ``path`` None, and none of the
            file's interpolation or validation attributes. A value given at one of the
            table's own fixed values (within a lookup's slack) is left as it is, and the
            table itself is returned when that is all that was given.

        Raises
        ------
        ValueError
            For a name that is not an axis, a value outside its range, or missing
            entries: in the slice at a node value, or anywhere in the table for a value
            between nodes (the interpolation would spread them).
        """
        given = {"thickness": thickness, "potential": potential, "charge": charge}
        given = {name: value for name, value in given.items() if value is not None}
        if not given:
            raise ValueError("give the value of an axis to fix: thickness= or "
                             f"{self.surface}=")
        values = {}
        for name, value in given.items():
            if name not in self.axes and name in self.fixed and _at_fixed(
                    value, self.fixed[name], name == self.surface):
                continue        # already the table's value: nothing to fix
            if name not in self.axes:
                held = (f"holds a fixed {name} {self.fixed[name]:g}" if name in self.fixed
                        else f"has no {name}")
                raise ValueError(f"{name} = {value!r}: the table {held}; its axes are "
                                 f"{', '.join(self.axes)}")
            arr = V.real_array(name, value)
            if arr.ndim:
                raise ValueError(f"{name} must be one number, got an array of shape "
                                 f"{arr.shape}")
            x = abs(float(arr)) if name == self.surface else float(arr)
            if not math.isfinite(x):
                raise ValueError(f"{name} = {x} is not finite")
            nodes = self.axes[name]
            values[name] = snapped(nodes, x)
            if values[name] is None:
                raise ValueError(f"{name} = {x:g} is outside the table's range "
                                 f"{_range(nodes)}")
        if not values:
            return self
        if len(values) == len(self.axes):
            raise ValueError("fixing every axis leaves no table; keep at least one axis")
        on = {}         # values on a node (within a rounding): their slice as it is
        for name, x in values.items():
            nodes = self.axes[name]
            close = np.flatnonzero(np.abs(nodes - x) <= K.RANGE_TOLERANCE * max(abs(x), 1.0))
            if close.size:
                on[name] = float(nodes[close[0]])
        if on:
            # At nodes the table's values are the forces: a slice taken as it is, so a
            # partial table's finished slice is a whole table.
            where = tuple(int(np.flatnonzero(self.axes[name] == on[name])[0])
                          if name in on else slice(None) for name in self.axes)
            data = {name: np.array(v[where]) for name, v in self.data.items()}
            missing = int(np.count_nonzero(~np.all([np.isfinite(v) for v in data.values()],
                                                   axis=0)))
            if missing:
                at = ", ".join(f"{name} = {x:g}" for name, x in on.items())
                raise ValueError(f"the table at {at} has {missing} entries without a force "
                                 "(not computed or failed)")
            sliced = self._fixed(on, data)
            between = {name: x for name, x in values.items() if name not in on}
            return sliced.at(**between) if between else sliced
        if not all(np.isfinite(v).all() for v in self.data.values()):
            raise ValueError("the table has entries without a force (not computed or "
                             "failed): at() between nodes interpolates along the fixed "
                             "axes and would spread each missing entry over its "
                             "neighbours; use the table as it is, or a value on a node")
        kept = [name for name in self.axes if name not in values]
        grids = np.meshgrid(*(self.axes[name] for name in kept), indexing="ij")
        f = self.force(**dict(zip(kept, grids)), **values)
        return self._fixed(values, {"F_total": f.total, "F_maxwell": f.maxwell,
                                    "x_center": f.x_center})

    def _fixed(self, values: dict, data: dict) -> ForceTable:
        """The table with the axes ``values`` fixed and node values ``data`` on the
        others."""
        kept = [name for name in self.axes if name not in values]
        keep = [k for k, name in enumerate(self.rule.axes) if name in kept]
        rule = dataclasses.replace(
            self.rule, axes=tuple(kept),
            transforms=tuple(self.rule.transforms[k] for k in keep),
            orders=tuple(self.rule.orders[k] for k in keep),
            scales=tuple(self.rule.scales[k] for k in keep))
        attrs = {k: v for k, v in self.attrs.items()
                 if not k.startswith(("interpolation_", "validation_"))}
        return ForceTable({name: self.axes[name] for name in kept}, data,
                          self.surface, fixed={**self.fixed, **values}, rule=rule,
                          attrs=attrs)

    def _check_ranges(self, names, columns, policy) -> None:
        """Raise for a value outside the table under "raise", or a side "extrapolate"
        has no physics for; the kernel applies the other policies."""
        for p, (name, x) in enumerate(zip(names, columns)):
            if name in self.axes:
                lo, hi = self.axes[name][0], self.axes[name][-1]
            elif name in self.fixed:
                lo = hi = self.fixed[name]
            else:
                continue
            slack = K.range_slack(lo, hi)
            below, above = x < lo - slack, x > hi + slack
            if not (below.any() or above.any()):
                continue
            bad = float(x[below][0] if below.any() else x[above][0])
            where = (f"outside the table's range {_range(self.axes[name])}"
                     if name in self.axes else f"not the table's fixed {name} {lo:g}")
            physical = name in ("gap", "length")
            if policy[p] == K.RAISE:
                # Extrapolation is offered only where it has a physical model.
                allowed = ("'clip', 'nan' or 'extrapolate'" if physical and not below.any()
                           else "'clip' or 'nan'")
                raise ValueError(f"{name} = {_shown(bad)} is {where}; pass out_of_range="
                                 f"{allowed} (or a mapping per axis) to allow it")
            if policy[p] == K.EXTRAPOLATE:
                if not physical or below.any():
                    side = "below" if (below.any() and physical) else "outside"
                    raise ValueError(
                        f"{name} = {_shown(bad)} is {where}, and out_of_range='extrapolate' "
                        f"has no physical model {side} it (only beyond the largest gap and the "
                        f"longest plate); use 'clip' or 'nan' for {name!r}")

    # --------------------------------------------------------------- info
    @property
    def ranges(self) -> dict:
        """Parameter -> (min, max) over the table (fixed parameters: (value, value))."""
        out = {name: (float(v[0]), float(v[-1])) for name, v in self.axes.items()}
        out.update({name: (v, v) for name, v in self.fixed.items()})
        return out

    def __repr__(self) -> str:
        axes = ", ".join(f"{k}[{v.size}] {_range(v)}" for k, v in self.axes.items())
        fixed = "".join(f", {k}={v:g}" for k, v in self.fixed.items())
        where = f" from {self.path.name}" if self.path else ""
        return f"<ForceTable {self.surface}{where}: {axes}{fixed}>"


def _policy_code(policy, what) -> int:
    if not isinstance(policy, str) or policy not in _POLICY_CODES:
        raise ValueError(f"{what} = {policy!r} is not one of {', '.join(POLICIES)}")
    return _POLICY_CODES[policy]


def _range(nodes) -> str:
    return f"{nodes[0]:g} to {nodes[-1]:g}"


def _shown(x: float) -> str:
    """x in few digits, all of them where fewer would round it onto a valid value
    (50.0000001 is not 50)."""
    short = f"{x:g}"
    return short if float(short) == x else repr(float(x))


def snapped(nodes, x: float) -> float | None:
    """x within an axis' range (a value a rounding outside an end is that end, as the
    kernel's range checks take it), or None outside it."""
    lo, hi = float(nodes[0]), float(nodes[-1])
    slack = K.RANGE_TOLERANCE * max(abs(lo), abs(hi), 1.0)
    return min(max(x, lo), hi) if lo - slack <= x <= hi + slack else None


def _check_query_count(n: int, shape) -> None:
    """Refuse a broadcast whose inputs and outputs would not fit in half this machine's
    memory (about `QUERY_BYTES` per query) before allocating them."""
    memory = V.physical_memory()
    if memory is not None and n * QUERY_BYTES > memory / 2:
        raise ValueError(f"the arguments broadcast to shape {shape}, {n:.3g} queries, "
                         f"about {n * QUERY_BYTES / 2**30:.3g} GiB against "
                         f"{memory / 2**30:.3g} GiB of memory; look them up in chunks")


def kernel_array(a) -> np.ndarray:
    """``a`` as a writeable C-contiguous array, itself where it already is one. The
    kernels' compiled code is specialised on each argument's layout and writeability,
    so a read-only view (``np.broadcast_to`` makes them) would compile the whole lookup
    again, about half a minute, for that mix of arguments."""
    a = np.ascontiguousarray(a)
    return a if a.flags.writeable else a.copy()


def _check_domain(names, columns) -> None:
    """One-line errors for values no plate pair can have, whatever the policy."""
    for name, x in zip(names, columns):
        if not np.all(np.isfinite(x)):
            bad = x[~np.isfinite(x)].flat[0]
            raise ValueError(f"{name} = {bad} is not finite; give finite numbers")
    length, gap, angle, _, thickness = columns
    for name, x, ok, valid in (("length", length, (length > 0) & (length <= K.MAX_LENGTH),
                                f"> 0 and at most {K.MAX_LENGTH:g} Debye lengths"),
                               ("gap", gap, gap > 0, "> 0"),
                               ("angle", angle, (angle >= 0) & (angle <= 180),
                                "in degrees, 0 (parallel) to 180"),
                               ("thickness", thickness, ~(thickness < 0), ">= 0")):
        if not np.all(ok):
            raise ValueError(f"{name} = {_shown(float(x[~ok].flat[0]))} must be {valid}")


# ---------------------------------------------------------------------- files
def load_table(path, allow_partial: bool = False) -> ForceTable:
    """Open a force table file for lookups.

    Parameters
    ----------
    path : str or Path
        A table written by ``pbgrid table build`` (docs/tables.md).
    allow_partial : bool
        Accept a table in which some entries were not computed or failed; lookups that
        touch such an entry return NaN (status 7). Refused by default.

    Returns
    -------
    ForceTable

    Raises
    ------
    ValueError
        If the file is not a readable pbgrid table (`pbgrid.table.TableFileError`), or
        is partial and ``allow_partial`` is False.

    Examples
    --------
    >>> table = load_table("tables/default.nc")  # doctest: +SKIP
    >>> table.force(length=10, gap=1, angle=30, potential=4).total  # doctest: +SKIP
    """
    from .table.schema import open_table

    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise TypeError(f"path must name a table file (a str or Path), got {path!r}")
    if not isinstance(allow_partial, (bool, np.bool_)):
        raise TypeError(f"allow_partial must be True or False, got {allow_partial!r}")
    path = Path(path)
    return table_from_dataset(open_table(path), allow_partial=allow_partial, path=path)


def _at_fixed(value, fixed: float, surface: bool) -> bool:
    """Whether ``value`` (one real number) is a table's fixed value, as a lookup takes it
    (the surface value by its magnitude)."""
    try:
        x = float(V.real_array("value", value))
    except (TypeError, ValueError):
        return False
    x = abs(x) if surface else x
    return math.isfinite(x) and abs(x - fixed) <= K.range_slack(fixed, fixed)


def table_from_dataset(ds, allow_partial: bool = False, path: Path | None = None) -> ForceTable:
    """A `ForceTable` from an open table Dataset (see `load_table`)."""
    surface = str(ds.attrs["surface"])
    order = ("length", "gap", "angle", surface, "thickness")
    dims = tuple(ds["F_total"].dims)
    where = f"{str(path)!r}" if path else "the table"
    for d in dims:
        if d not in order:
            raise ValueError(f"{where} has a dimension {d!r}; a {surface} table's axes are "
                             f"{', '.join(order)}")
    fixed = {}
    for name in order:
        if name not in dims and name in ds.variables and ds[name].ndim == 0:
            fixed[name] = float(ds[name].values)
    axes = {d: np.asarray(ds[d].values, dtype=float) for d in dims}
    status = np.asarray(ds["status"].values)
    F = np.asarray(ds["F_total"].values, dtype=float)
    complete = int(np.asarray(ds.attrs.get("complete", 1)).item())
    # An entry is there only when every interpolated variable is (a force without its
    # line of action would make lookups near it NaN).
    finite = np.isfinite(F)
    for name in ("F_maxwell", "x_center"):
        finite &= np.isfinite(np.asarray(ds[name].values, dtype=float))
    missing = int(np.count_nonzero(~finite))
    if (missing or not complete) and not allow_partial:
        counts = {k: int(np.count_nonzero(~finite & (status == v))) for k, v in
                  (("not computed", 0), ("failed", 3))}
        # Finished entries without a finite value: the file was altered or damaged.
        other = missing - sum(counts.values())
        raise ValueError(f"{where} is partial: {missing} of {F.size} entries have no force "
                         f"({counts['not computed']} not computed, {counts['failed']} failed"
                         + (f", {other} finished but not finite" if other else "")
                         + f"{'; the build did not finish' if not complete else ''}); pass "
                         "allow_partial=True (--allow-partial) to use it, lookups touching "
                         "those entries then give NaN")
    try:
        rule = InterpolationRule.from_attributes(ds.attrs, dims, axes)
    except KeyError as exc:
        raise ValueError(f"{where}: its interpolation rule lacks the attribute {exc.args[0]} "
                         "(docs/lookup.md, \"The interpolation rule\", lists them)") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: its interpolation rule is not readable: {exc}") from None
    data = {name: np.asarray(ds[name].transpose(*dims).values, dtype=float)
            for name in ("F_total", "F_maxwell", "x_center")}
    return ForceTable(axes, data, surface, fixed=fixed, rule=rule, attrs=dict(ds.attrs),
                      path=path)

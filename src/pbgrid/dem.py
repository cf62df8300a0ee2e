"""Force tables in SI units for DEM codes: `DEMForceModel(table, electrolyte)`.

A table is dimensionless (lengths in Debye lengths, potentials in kT/(z e), forces per
unit depth in n0 kT lambda_D); one electrolyte fixes the scales (`pbgrid.Electrolyte`),
so one table serves every salt concentration. `DEMForceModel.force` converts a symmetric
pair given in metres, degrees (or radians) and volts (or C/m^2) and returns SI values;
`DEMForceModel.pair_forces` takes general 2D pairs of platelets, maps each onto the
table's mirror-symmetric pair (`pbgrid._kernels.pairs`, docs/lookup.md) and returns
force vectors and torques for a DEM step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _validate as V
from ._kernels import lookup as K
from ._kernels import pairs as P
from .interpolate import ForceTable, kernel_array, load_table, snapped
from .units import Electrolyte

__all__ = ["DEMForceModel", "DEMForce", "PairForces"]

ANGLE_UNITS = ("degree", "radian")
# Tables at one thickness that a model keeps (one per plate species, say).
FIXED_TABLES = 4
# Slack of a unit direction's length: one normalised in single precision is off by ~1e-7.
DIRECTION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class DEMForce:
    """Forces on plate 1 of a symmetric pair in SI units (per unit depth unless a width
    was given, then for plates of that width).

    Attributes
    ----------
    total, osmotic, maxwell : ndarray or float
        Force along the mid-plane normal, repulsive when positive: N/m (N with a width).
    moment : ndarray or float
        Torque on plate 1 about its centroid, counter-clockwise positive: N (N m).
    x_center : ndarray or float
        Line of action on the mid-plane, from plate 1's near end, in m.
    application : ndarray or float
        Where the line of action meets each plate: the distance along the plate from
        its near end, in m (the same on both plates by symmetry).
    status : ndarray or int
        The lookup's status (`pbgrid.interpolate.TableForce`).
    """

    total: np.ndarray | float
    osmotic: np.ndarray | float
    maxwell: np.ndarray | float
    moment: np.ndarray | float
    x_center: np.ndarray | float
    application: np.ndarray | float
    status: np.ndarray | int


@dataclass(frozen=True)
class PairForces:
    """Forces of general 2D pairs (SI): arrays over the pairs.

    Attributes
    ----------
    force : ndarray (n, 2)
        Force on the first plate of each pair (the second gets minus it), N/m.
    contact : ndarray (n, 2)
        The point both forces act at, m.
    torque : ndarray (n, 2)
        Torque on the first and the second plate about their centres, N (N m per m).
    length, gap, angle : ndarray (n,)
        The symmetric pair each was mapped to: m, m, degrees.
    status : ndarray (n,) int8
        Lookup status, or `pbgrid._kernels.pairs.TOUCHING` (8) for plates whose centre
        lines touch or whose faces overlap; such pairs and those out of range (status
        3 and up) carry zero force.
    """

    force: np.ndarray
    contact: np.ndarray
    torque: np.ndarray
    length: np.ndarray
    gap: np.ndarray
    angle: np.ndarray
    status: np.ndarray


class DEMForceModel:
    """A force table in SI units for one electrolyte.

    Parameters
    ----------
    table : ForceTable, str or Path
        A table, or the path of a table file (`pbgrid.load_table`).
    electrolyte : Electrolyte
        Sets the Debye length and the scales of potential, charge, force and moment.

    Examples
    --------
    >>> import pbgrid
    >>> model = pbgrid.DEMForceModel("tables/default.nc", pbgrid.Electrolyte(1e-3))  # doctest: +SKIP
    >>> f = model.force(length=100e-9, gap=5e-9, angle=10, potential=0.1)  # doctest: +SKIP
    >>> f.total  # N/m  # doctest: +SKIP
    """

    def __init__(self, table, electrolyte: Electrolyte):
        if isinstance(table, (str, Path)):
            table = load_table(table)
        if not isinstance(table, ForceTable):
            raise TypeError(f"table must be a ForceTable or a table file path, got {table!r}")
        if not isinstance(electrolyte, Electrolyte):
            raise TypeError(f"electrolyte must be a pbgrid.Electrolyte, got {electrolyte!r}")
        self.table = table
        self.electrolyte = electrolyte
        self._fixed = {}        # (table, thickness, value) -> the table there, `_fixed_table`

    def __repr__(self) -> str:
        e = self.electrolyte
        return (f"<DEMForceModel {self.table!r}, {e.concentration:g} mol/L z={e.valence}, "
                f"Debye length {e.debye_length:.4g} m>")

    # ------------------------------------------------------------------ inputs
    def _dimensionless(self, length, gap, angle, potential, charge, thickness, angle_unit):
        e = self.electrolyte
        if potential is not None and charge is not None:
            raise ValueError("give one of potential= (V) or charge= (C/m^2), not both")
        if angle_unit not in ANGLE_UNITS:
            raise ValueError(f"angle_unit = {angle_unit!r} is not one of "
                             f"{', '.join(ANGLE_UNITS)}")
        degrees = None
        if angle is not None:
            degrees = _finite_array("angle", angle)
            if angle_unit == "radian":
                # Said in the user's unit (the table's own check would quote degrees).
                outside = (degrees < 0.0) | (degrees > math.pi)
                if np.any(outside):
                    raise ValueError(f"angle = {float(degrees[outside].flat[0]):g} rad must be "
                                     "0 (parallel) to pi (angle_unit='radian')")
                degrees = np.degrees(degrees)
        surface = {}
        if potential is not None:
            surface["potential"] = e.to_potential(potential)
        if charge is not None:
            surface["charge"] = e.to_charge(charge)
        return dict(length=None if length is None else _si_length(e, "length", length),
                    gap=None if gap is None else _si_length(e, "gap", gap), angle=degrees,
                    thickness=None if thickness is None else _si_length(e, "thickness",
                                                                        thickness),
                    **surface)

    # ------------------------------------------------------------------ lookups
    def force(self, length, gap, angle=None, potential=None, charge=None, thickness=None,
              angle_unit: str = "degree", width=None, out_of_range="raise") -> DEMForce:
        """Force on plate 1 of a symmetric pair, in SI units.

        Parameters
        ----------
        length, gap, thickness : float or array_like
            Plate length, minimum surface-to-surface gap and thickness, in m.
        angle : float or array_like
            Angle between the plates, in ``angle_unit`` (0 = parallel, up to 180 deg).
        potential : float or array_like
            Surface potential in V (constant-potential tables); the sign is ignored.
        charge : float or array_like
            Surface charge density in C/m^2 (constant-charge tables).
        angle_unit : {"degree", "radian"}
        width : float, optional
            Plate width in m (out of the plane): forces in N and moments in N m instead
            of per unit depth (plane strain, PHYSICS.md).
        out_of_range : str or mapping
            As for `ForceTable.force`.

        Returns
        -------
        DEMForce
        """
        e = self.electrolyte
        args = self._dimensionless(length, gap, angle, potential, charge, thickness,
                                   angle_unit)
        f = self._table_force(**args, out_of_range=out_of_range)
        depth = 1.0
        if width is not None:
            depth = V.real("width", width, positive=True, hint="the plate width in m")
        angle_deg = args["angle"] if args["angle"] is not None else self.table.fixed.get(
            "angle", 0.0)
        # The angle of the point looked up: the table's nearest one when clipped.
        lo, hi = self.table.ranges.get("angle", (-np.inf, np.inf))
        half = np.radians(np.clip(angle_deg, lo, hi)) / 2.0
        cosine = np.cos(half)
        with np.errstate(divide="ignore", invalid="ignore"):
            arc = np.where(cosine > 1e-9, np.asarray(f.x_center) / cosine, 0.0)
        arc = arc if np.ndim(arc) else float(arc)
        return DEMForce(total=e.force_to_si(f.total) * depth,
                        osmotic=e.force_to_si(f.osmotic) * depth,
                        maxwell=e.force_to_si(f.maxwell) * depth,
                        moment=e.moment_to_si(f.moment) * depth,
                        x_center=e.from_length(f.x_center),
                        application=e.from_length(arc), status=f.status)

    def pair_forces(self, centers, directions, pairs, length, potential=None, charge=None,
                    thickness=0.0, out_of_range="raise") -> PairForces:
        """Forces and torques of general 2D pairs of equal platelets, in SI units.

        Parameters
        ----------
        centers : array_like (m, 2)
            Plate centres, m.
        directions : array_like (m, 2)
            Unit vectors along the plates (either sign).
        pairs : array_like (n, 2) of int
            Indices of the plates of each pair.
        length, thickness : float
            Plate length and thickness, m (the same for all plates).
        potential, charge : float
            Surface potential (V) or charge density (C/m^2), whichever the table holds.
        out_of_range : str or mapping
            As for `ForceTable.force`, except that only "raise" raises (for the first
            pair out of range): a pair for which "extrapolate" has no physics (closer
            than the table's smallest gap) gets status 5 and, like touching pairs, zero
            force, so that one close pair does not stop a DEM step. Check ``status``.

        Returns
        -------
        PairForces
        """
        e = self.electrolyte
        centers = kernel_array(_finite_array("centers", centers) / e.debye_length)
        directions = kernel_array(_finite_array("directions", directions))
        pairs = kernel_array(_index_pairs(pairs))
        if centers.ndim != 2 or centers.shape[1] != 2 or directions.shape != centers.shape:
            raise ValueError(f"centers and directions must both be (m, 2) arrays, got "
                             f"{centers.shape} and {directions.shape}")
        if pairs.ndim != 2 or pairs.shape[1] != 2:
            raise ValueError(f"pairs must be an (n, 2) array of plate indices in "
                             f"[0, {len(centers)}), got shape {pairs.shape}")
        outside = np.flatnonzero(((pairs < 0) | (pairs >= len(centers))).any(axis=1))
        if outside.size:
            k = int(outside[0])
            raise ValueError(f"pairs[{k}] = ({pairs[k, 0]}, {pairs[k, 1]}) names a plate "
                             f"outside [0, {len(centers)}): there are {len(centers)} plates")
        same = np.flatnonzero(pairs[:, 0] == pairs[:, 1])
        if same.size:
            k = int(same[0])
            raise ValueError(f"pairs[{k}] = ({pairs[k, 0]}, {pairs[k, 1]}) pairs a plate with "
                             "itself")
        norms = np.hypot(directions[:, 0], directions[:, 1])
        # Normalised in single precision is unit enough; the kernel gets them exact.
        off = np.flatnonzero(np.abs(norms - 1.0) > DIRECTION_TOLERANCE)
        if off.size:
            k = int(off[0])
            raise ValueError(f"directions must be unit vectors: directions[{k}] has length "
                             f"{norms[k]:.9g}")
        directions = kernel_array(directions / norms[:, None])
        value = self._surface_value(potential, charge)
        # One length and thickness for every plate of the call (the kernel's contract).
        L = _one_value("length", _si_length(e, "length", length), positive=True)
        t = _one_value("thickness", _si_length(e, "thickness", thickness))
        codes = self.table.policy_codes(out_of_range)
        out = np.empty((len(pairs), P.NFORCE))
        status = np.empty(len(pairs), dtype=np.int8)
        P.pair_forces(centers, directions, pairs, L, t, value, out, status,
                      np.empty(K.NPARAM), np.empty(K.NOUT), np.empty(P.NPAIR),
                      np.empty(P.NFORCE), codes,
                      *self._fixed_table(t, value).arrays_for(codes))
        if np.any(codes == K.RAISE) and np.any(status == K.OUT_OF_RANGE):
            k = int(np.flatnonzero(status == K.OUT_OF_RANGE)[0])
            try:
                self._table_force(length=out[k, P.MAPPED_LENGTH], gap=out[k, P.MAPPED_GAP],
                                  angle=out[k, P.MAPPED_ANGLE],
                                  **{self.table.surface: value}, thickness=t,
                                  out_of_range=out_of_range)  # raises with the axis named
            except ValueError as exc:
                raise ValueError(f"pairs[{k}] = ({pairs[k, 0]}, {pairs[k, 1]}), mapped onto "
                                 f"the table's pair: {exc}; here 'nan' gives such a pair "
                                 "status 4 and no force") from None
        return PairForces(force=e.force_to_si(out[:, [P.FX, P.FY]]),
                          contact=e.from_length(out[:, [P.CX, P.CY]]),
                          torque=e.moment_to_si(out[:, [P.TORQUE1, P.TORQUE2]]),
                          length=e.from_length(out[:, P.MAPPED_LENGTH]),
                          gap=e.from_length(out[:, P.MAPPED_GAP]),
                          angle=out[:, P.MAPPED_ANGLE].copy(), status=status)

    def _table_force(self, **args):
        """`ForceTable.force`, its errors saying the table's units: they quote the
        converted values."""
        try:
            return self.table.force(**args)
        except ValueError as exc:
            if str(exc).split(" = ")[0] not in self.table._parameter_names():
                raise       # quotes no converted value
            e = self.electrolyte
            surface = (f"potentials in kT/e = {e.thermal_voltage:.4g} V"
                       if self.table.surface == "potential" else
                       f"charges in {e.charge_scale:.4g} C/m^2")
            raise ValueError(f"{exc} (in the table's units: lengths in Debye lengths of "
                             f"{e.debye_length:.4g} m, {surface}, angles in degrees)"
                             ) from None

    def _fixed_table(self, thickness: float, value: float) -> ForceTable:
        """A complete table at the thickness and surface value that all pairs of a call
        share, where they lie inside those axes (`ForceTable.at`: the same forces to
        rounding, except the long-plate extrapolation, which takes the exact 1D pressure
        at the value; faster lookups, docs/lookup.md); the table itself otherwise. Kept
        for the next calls, since a DEM run asks for the same values every step (a few,
        for runs that alternate plate species)."""
        table = self.table
        fix = {}
        for name, given in (("thickness", thickness), (table.surface, abs(value))):
            x = snapped(table.axes[name], given) if name in table.axes else None
            if x is not None:
                fix[name] = x
        if not fix:
            return table
        key = (table, fix.get("thickness"), fix.get(table.surface))
        fixed = self._fixed.get(key)
        if fixed is None:
            for old in list(self._fixed)[:max(0, len(self._fixed) - FIXED_TABLES + 1)]:
                self._fixed.pop(old, None)      # the oldest
            # A missing entry would spread along a fixed axis in the fixed table.
            complete = all(np.isfinite(v).all() for v in table.data.values())
            fixed = self._fixed[key] = table.at(**fix) if complete else table
        return fixed

    def _surface_value(self, potential, charge) -> float:
        e = self.electrolyte
        if (potential is None) == (charge is None):
            raise ValueError("give one of potential= (V) or charge= (C/m^2)"
                             + (", not both" if potential is not None else ""))
        if self.table.surface == "potential":
            if potential is None:
                raise ValueError("this table is for constant potential: pass potential= "
                                 "(V), not charge=")
            return _one_value("potential", e.to_potential(potential))
        if charge is None:
            raise ValueError("this table is for constant charge: pass charge= (C/m^2), "
                             "not potential=")
        return _one_value("charge", e.to_charge(charge))


def _si_length(e: Electrolyte, name: str, value):
    """`Electrolyte.to_length` of the argument ``name``, its errors naming that argument."""
    try:
        return e.to_length(value)
    except (TypeError, ValueError) as exc:
        raise type(exc)(str(exc).replace("length", name, 1)) from None


def _finite_array(name: str, value) -> np.ndarray:
    """``value`` as a float array of finite numbers, or a ValueError/TypeError naming it."""
    a = V.real_array(name, value)
    if not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)].flat[0]
        raise ValueError(f"{name} must be finite, got {bad} in it")
    return a


def _index_pairs(value) -> np.ndarray:
    """Pairs of plate indices as int64, refusing values that are not whole numbers."""
    a = np.asarray(value)
    if a.size == 0:
        # No close pairs (scipy's query_pairs found none): an empty list is (0, 2).
        return np.empty((0, 2), dtype=np.int64)
    if a.dtype.kind in "iu":
        if a.dtype.kind == "u" and a.max() >= 2**63:
            raise ValueError(f"pairs must hold plate indices below 2**63, got {int(a.max())}")
        return a.astype(np.int64)
    if a.dtype.kind == "f":
        whole = np.isfinite(a) & (a == np.round(a)) & (np.abs(a) < 2.0**62)
        if whole.all():
            return a.astype(np.int64)
        raise ValueError(f"pairs must hold whole plate indices, got {float(a[~whole].flat[0])}")
    raise TypeError(f"pairs must be an (n, 2) array of plate indices, got {value!r}")


def _one_value(name: str, value, positive: bool = False) -> float:
    """A finite scalar (a per-call value shared by every pair), or an error naming it."""
    a = np.asarray(value, dtype=float)
    if a.ndim != 0:
        raise ValueError(f"{name} must be one value for all plates of the call, got an "
                         f"array of shape {a.shape}")
    x = float(a)
    if not math.isfinite(x) or (positive and x <= 0.0):
        raise ValueError(f"{name} = {x} must be {'positive and ' if positive else ''}finite")
    return x

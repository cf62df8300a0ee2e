"""The build spec: a small TOML file naming the axes of a table and the solver's target.

    surface = "potential"            # or "charge"
    thickness = 0.0                  # a number, or an axis under [axes]
    [axes]                           # each: a list, or {start, stop, num, spacing}
    length = [2, 5, 10]
    gap = {start = 0.1, stop = 10, num = 25, spacing = "log"}
    angle = [0, 30, 90]
    potential = [1, 2, 4]
    [solver]
    accuracy = 1e-3                  # relative target of F_total
    atol = 1e-4                      # absolute floor, n0 kT lambda_D (the default)
    max_unknowns = 16000000          # grid budget per entry

`parse_spec` checks everything before any solve and reports all problems at once, each
with its key (`SpecError`). Ranges come from pbgrid itself: every axis value is tried on
`pbgrid.PlatePair` and the surface classes, so a table accepts exactly what the solver does.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from numbers import Real
from pathlib import Path

import numpy as np

from .. import _validate as V
from ..settings import NUMERICS
from .errors import SpecError
from .schema import AXES

__all__ = ["TableSpec", "parse_spec", "load_spec"]

SURFACES = ("potential", "charge")
TOP_KEYS = ("surface", "title", "thickness", "axes", "solver")
SOLVER_KEYS = ("accuracy", "atol", "max_unknowns")
RANGE_KEYS = ("start", "stop", "num", "spacing")
SPACINGS = ("linear", "log")
# Beyond these a spec is a mistake (a node count that would not fit in memory, a build of
# years); a real table of that size would be split into several.
MAX_NODES = 10_000
MAX_ENTRIES = 10_000_000
DEFAULT_ACCURACY = 1e-3
# Neighbouring nodes closer than this (relative) are refused (`_separated`).
NODE_SEPARATION = 1e-9
# compute_force refuses smaller grid budgets than this; a larger one than MAX_UNKNOWNS
# (about 300 TB of grid at 300 bytes a node) is a mistake, and the file stores it as int64.
MIN_UNKNOWNS = 1000
MAX_UNKNOWNS = 10**12


@dataclass(frozen=True, eq=False)
class TableSpec:
    """A validated build spec (compare two by `fingerprint`).

    Attributes
    ----------
    surface : {"potential", "charge"}
    axes : dict
        Swept parameter -> strictly increasing float64 values, in the table's axis order.
    fixed : dict
        Parameters held fixed (the thickness when it is not an axis).
    accuracy, atol, max_unknowns
        The solver's target and grid budget for every entry (`pbgrid.compute_force`).
    title : str
    text : str
        The TOML source, stored in the table file.
    source : str
        Where the spec came from (file name), for messages.
    """

    surface: str
    axes: dict
    fixed: dict
    accuracy: float = DEFAULT_ACCURACY
    atol: float = NUMERICS.force_atol
    max_unknowns: int = 16_000_000
    title: str = ""
    text: str = ""
    source: str = "<spec>"

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.axes.values())

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def options(self) -> dict:
        """Keyword arguments of `pbgrid.compute_force` for every entry."""
        return {"accuracy": self.accuracy, "atol": self.atol,
                "max_unknowns": self.max_unknowns}

    def canonical(self) -> dict:
        """What defines the entries: the values, not the TOML's layout or comments.

        Values are rounded to 12 significant digits: numpy's log spacing can differ in the
        last bit between CPUs, and a journal must resume on any machine.
        """
        return {"surface": self.surface,
                "axes": {k: [_rounded(x) for x in v] for k, v in self.axes.items()},
                "fixed": {k: _rounded(v) for k, v in self.fixed.items()},
                "solver": {"accuracy": self.accuracy, "atol": self.atol,
                           "max_unknowns": self.max_unknowns}}

    @property
    def fingerprint(self) -> str:
        """A short hash of `canonical`, which a build journal must match."""
        text = json.dumps(self.canonical(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def parameters(self, index: int) -> dict:
        """The parameters of the entry at flat (C-order) ``index``."""
        position = np.unravel_index(index, self.shape)
        values = {name: float(self.axes[name][k]) for name, k in zip(self.axes, position)}
        values.update(self.fixed)
        return {name: values[name] for name in AXES if name in values}

    def job(self, index: int):
        """(PlatePair, surface, options) of the entry at flat ``index``."""
        import pbgrid

        p = self.parameters(index)
        pair = pbgrid.PlatePair(p["length"], p["gap"], p["angle"], p["thickness"])
        if self.surface == "potential":
            surface = pbgrid.ConstantPotential(p["potential"])
        else:
            surface = pbgrid.ConstantCharge(p["charge"])
        return pair, surface, self.options


def _rounded(x) -> float:
    return float(f"{float(x):.12g}")


def load_spec(path) -> TableSpec:
    """Read and check a TOML build spec; raises `SpecError` listing every problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(str(path), ["no such file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(str(path), [f"cannot read it ({exc})"]) from None
    return parse_spec(text, source=str(path))


def parse_spec(text: str, source: str = "<spec>") -> TableSpec:
    """Check a TOML build spec given as text; raises `SpecError` listing every problem.

    Examples
    --------
    >>> spec = parse_spec('''
    ... surface = "potential"
    ... [axes]
    ... length = [2]
    ... gap = {start = 1, stop = 3, num = 3}
    ... angle = [0, 30]
    ... potential = [2]
    ... ''')
    >>> spec.shape, spec.size
    ((1, 3, 2, 1), 6)
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(source, [f"not valid TOML ({exc})"]) from None
    problems: list[str] = []
    for key in raw:
        if key not in TOP_KEYS:
            problems.append(f"{key}: unknown key (valid: {', '.join(TOP_KEYS)})")

    surface = raw.get("surface")
    if surface is None:
        problems.append('surface: missing; give surface = "potential" or "charge"')
    elif surface not in SURFACES:
        problems.append(f'surface = {surface!r}: must be "potential" or "charge"')
        surface = None
    title = raw.get("title", "")
    if not isinstance(title, str):
        problems.append(f"title = {title!r}: must be a string")
        title = ""

    axes_raw = _table(raw, "axes", problems)
    axes = {}
    for key, value in axes_raw.items():
        if key not in AXES:
            problems.append(f"axes.{key}: unknown axis (valid: {', '.join(AXES)})")
            continue
        values = _axis(f"axes.{key}", value, problems)
        if values is not None and _separated(f"axes.{key}", values, problems):
            axes[key] = values
    needed = ["length", "gap", "angle"] + ([surface] if surface else [])
    for key in needed:
        if key not in axes_raw:
            problems.append(f"axes.{key}: missing; give a list or {{start, stop, num}}")
    if surface is not None:
        other = SURFACES[1 - SURFACES.index(surface)]
        if other in axes_raw:
            problems.append(f'axes.{other}: a {other} axis needs surface = "{other}" '
                            f'(this spec has surface = "{surface}")')
            axes.pop(other, None)

    fixed = {}
    if "thickness" in raw:
        if "thickness" in axes_raw:
            problems.append("thickness: given both as a number and as axes.thickness; "
                            "keep one")
        else:
            value = raw["thickness"]
            if _is_number(value):
                fixed["thickness"] = float(value)
            else:
                problems.append(f"thickness = {value!r}: must be a number (or put an axis "
                                "under [axes])")
    elif "thickness" not in axes_raw:
        fixed["thickness"] = 0.0

    _check_ranges(axes, fixed, problems)
    entries = math.prod(len(nodes) for nodes in axes.values() if nodes is not None)
    if entries > MAX_ENTRIES:
        problems.append(f"axes: {entries:.3g} entries, more than {MAX_ENTRIES:,} (each is a "
                        "solve of about a second: split the table)")
    solver = _table(raw, "solver", problems)
    options = _solver(solver, problems)
    if problems:
        raise SpecError(source, problems)
    ordered = {name: axes[name] for name in AXES if name in axes}
    for values in ordered.values():
        values.setflags(write=False)
    return TableSpec(surface=surface, axes=ordered, fixed=fixed, title=title, text=text,
                     source=source, **options)


# ------------------------------------------------------------------ pieces
def _is_number(value) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _shown(value) -> str:
    """A spec value as written, a huge integer by its size."""
    if isinstance(value, int) and not isinstance(value, bool):
        return V.digits(value)
    return repr(value)


def _finite_number(value) -> bool:
    """A number that is finite as a float (TOML integers may be beyond float range)."""
    if not _is_number(value):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _table(raw: dict, key: str, problems: list[str]) -> dict:
    value = raw.get(key, {})
    if not isinstance(value, dict):
        problems.append(f"{key}: must be a table ([{key}]), got {value!r}")
        return {}
    return value


def _axis(key: str, value, problems: list[str]) -> np.ndarray | None:
    """An axis from a list or a {start, stop, num, spacing} table; None on a problem."""
    if isinstance(value, dict):
        return _range(key, value, problems)
    if not isinstance(value, list):
        problems.append(f"{key} = {value!r}: must be a list of numbers or a table "
                        "{start, stop, num, spacing}")
        return None
    if not value:
        problems.append(f"{key}: empty; give at least one value")
        return None
    bad = [f"{key}[{i}] = {_shown(v)}" for i, v in enumerate(value)
           if not _finite_number(v)]
    if bad:
        problems.append(f"{bad[0]}: not a finite number")
        return None
    if len(value) > MAX_NODES:
        problems.append(f"{key}: {len(value)} values; at most {MAX_NODES} nodes per axis")
        return None
    values = np.array(value, dtype=np.float64)
    steps = np.diff(values)
    if np.any(steps == 0):
        repeated = sorted({float(values[i]) for i in np.flatnonzero(steps == 0)})
        problems.append(f"{key}: repeated value {', '.join(f'{v:g}' for v in repeated)} "
                        "(each value once)")
        return None
    if np.any(steps < 0):
        i = int(np.flatnonzero(steps < 0)[0])
        problems.append(f"{key}: not in increasing order ({values[i]:g} before "
                        f"{values[i + 1]:g})")
        return None
    return values


def _separated(key: str, values: np.ndarray, problems: list[str]) -> bool:
    """Whether neighbouring nodes are further apart than NODE_SEPARATION of their size:
    closer ones are one node to the journal (12 digits) and the lookups' range checks,
    and a cell that narrow would divide by its width."""
    steps = np.diff(values)
    close = np.flatnonzero(steps <= NODE_SEPARATION * np.maximum(np.abs(values[1:]), 1.0))
    if close.size:
        i = int(close[0])
        problems.append(f"{key}: {float(values[i])!r} and {float(values[i + 1])!r} are closer than "
                        f"{NODE_SEPARATION:g} of their size; give such a node once")
        return False
    return True


def _range(key: str, value: dict, problems: list[str]) -> np.ndarray | None:
    count = len(problems)
    for k in value:
        if k not in RANGE_KEYS:
            problems.append(f"{key}.{k}: unknown key (valid: {', '.join(RANGE_KEYS)})")
    for k in ("start", "stop", "num"):
        if k not in value:
            problems.append(f"{key}.{k}: missing")
    start, stop, num = value.get("start"), value.get("stop"), value.get("num")
    spacing = value.get("spacing", "linear")
    for k, v in (("start", start), ("stop", stop)):
        if v is not None and not _finite_number(v):
            problems.append(f"{key}.{k} = {_shown(v)}: not a finite number")
    if num is not None and (not isinstance(num, int) or isinstance(num, bool) or num < 2):
        problems.append(f"{key}.num = {num!r}: must be an integer >= 2 (a single value is "
                        "a list of one)")
    elif num is not None and num > MAX_NODES:
        problems.append(f"{key}.num = {num}: at most {MAX_NODES} nodes per axis")
    if spacing not in SPACINGS:
        problems.append(f'{key}.spacing = {spacing!r}: must be "linear" or "log"')
    if len(problems) > count:
        return None
    if not start < stop:
        problems.append(f"{key}: start = {start:g} must be below stop = {stop:g}")
        return None
    if spacing == "log":
        if start <= 0:
            problems.append(f'{key}: spacing = "log" needs start > 0, got {start:g}')
            return None
        return np.geomspace(float(start), float(stop), num)
    if not math.isfinite(float(stop) - float(start)):
        problems.append(f"{key}: stop - start = {stop:g} - ({start:g}) is not a finite number")
        return None
    return np.linspace(float(start), float(stop), num)


# The largest gap node: beyond it the force at |u0| or |s| 1e-8 (about 1e-16 exp(-gap))
# nears float64's smallest normal numbers (exp(-708)): its Maxwell part loses digits
# from about gap 660 and the force reads 0 by 720.
MAX_GAP = 600.0


def _check_ranges(axes: dict, fixed: dict, problems: list[str]) -> None:
    """Try every value on pbgrid's own classes, so the table's range is the solver's."""
    import pbgrid

    def first_error(key, values, make):
        for v in values:
            try:
                make(float(v))
            except (TypeError, ValueError) as exc:
                problems.append(f"{key}: {exc}")
                return True
        return False

    if "length" in axes:
        first_error("axes.length", axes["length"], lambda v: pbgrid.PlatePair(v, 1.0))
    if "gap" in axes:
        first_error("axes.gap", axes["gap"], lambda v: pbgrid.PlatePair(1.0, v))
    if "angle" in axes:
        first_error("axes.angle", axes["angle"], lambda v: pbgrid.PlatePair(1.0, 1.0, v))
    for name, cls in (("potential", pbgrid.ConstantPotential),
                      ("charge", pbgrid.ConstantCharge)):
        if name not in axes:
            continue
        negative = axes[name][axes[name] < 0]
        if negative.size:
            problems.append(f"axes.{name}: {negative[0]:g} is negative; tables hold "
                            "magnitudes (the force does not depend on the sign), give "
                            f"|{name}|")
        else:
            first_error(f"axes.{name}", axes[name], cls)
    # The ranges compute_force accepts (pbgrid.ranges): outside them every entry would fail.
    from pbgrid import _validate as V
    from pbgrid.ranges import MAX_CHARGE, MAX_POTENTIAL, MIN_CHARGE, MIN_LENGTH, MIN_POTENTIAL

    for name, bad, limit in (("length", lambda v: v < MIN_LENGTH, f">= {MIN_LENGTH:g}"),
                             ("potential", lambda v: abs(v) > MAX_POTENTIAL,
                              f"<= {MAX_POTENTIAL:g} in magnitude"),
                             ("charge", lambda v: abs(v) > MAX_CHARGE,
                              f"<= {MAX_CHARGE:g} in magnitude"),
                             ("potential", lambda v: 0 < abs(v) < MIN_POTENTIAL,
                              f">= {V.short(MIN_POTENTIAL)} in magnitude"),
                             ("charge", lambda v: 0 < abs(v) < MIN_CHARGE,
                              f">= {V.short(MIN_CHARGE)} in magnitude")):
        outside = [float(v) for v in axes.get(name, ()) if bad(float(v))]
        if outside and not any(p.startswith(f"axes.{name}") for p in problems):
            problems.append(f"axes.{name}: {outside[0]:g} is outside the range compute_force "
                            f"solves ({name} {limit}, docs/limits.md)")
    # Entries without a force have no line of action either, and their NaN would spread
    # over every lookup near them.
    for name in ("potential", "charge"):
        if name in axes and np.any(axes[name] == 0) and not any(
                p.startswith(f"axes.{name}") for p in problems):
            problems.append(f"axes.{name}: 0 gives no force and no line of action to "
                            "interpolate; start the axis above 0, at the smallest value "
                            "the runs need")
    far = [float(g) for g in axes.get("gap", ()) if g > MAX_GAP]
    if far and not any(p.startswith("axes.gap") for p in problems):
        problems.append(f"axes.gap: {far[0]:g} is beyond gap {MAX_GAP:g}, from which the "
                        "force of a weakly charged plate can underflow to 0 (exp(-600) is "
                        "3e-261), with no Maxwell share or line of action to interpolate; "
                        f"end the axis at {MAX_GAP:g} at most (out_of_range='extrapolate' "
                        "follows the exponential decay beyond the largest gap)")
    # The thickness must stay below the shortest length (when the lengths are valid).
    key = "axes.thickness" if "thickness" in axes else "thickness"
    thickness = axes.get("thickness", [fixed.get("thickness", 0.0)])
    lengths = axes.get("length")
    shortest = float(lengths[0]) if lengths is not None and lengths[0] > 0 else None
    first_error(key, thickness,
                lambda t: pbgrid.PlatePair(shortest or 2.0 * t + 1.0, 1.0, 0.0, t))


def _solver(solver: dict, problems: list[str]) -> dict:
    for k in solver:
        if k not in SOLVER_KEYS:
            problems.append(f"solver.{k}: unknown key (valid: {', '.join(SOLVER_KEYS)})")
    options = {}
    accuracy = solver.get("accuracy", DEFAULT_ACCURACY)
    if not _is_number(accuracy) or not 0 < accuracy <= 1:
        problems.append(f"solver.accuracy = {accuracy!r}: must be a number in (0, 1], a "
                        "relative error such as 1e-3")
    else:
        options["accuracy"] = float(accuracy)
    atol = solver.get("atol", NUMERICS.force_atol)
    if not _is_number(atol) or not 0 <= atol < math.inf:
        problems.append(f"solver.atol = {atol!r}: must be a finite number >= 0, an absolute "
                        "force in n0 kT lambda_D")
    else:
        options["atol"] = float(atol)
    if "max_unknowns" in solver:
        value = solver["max_unknowns"]
        if (not isinstance(value, int) or isinstance(value, bool)
                or not MIN_UNKNOWNS <= value <= MAX_UNKNOWNS):
            shown = V.digits(value) if isinstance(value, int) else repr(value)
            problems.append(f"solver.max_unknowns = {shown}: must be an integer "
                            f"from {MIN_UNKNOWNS} to {MAX_UNKNOWNS:.0e} (grid nodes per entry)")
        else:
            options["max_unknowns"] = value
    else:
        options["max_unknowns"] = int(NUMERICS.max_unknowns)
    return options

"""The `Level` record: one grid of the hierarchy with its rediscretised operator.

Each level stores the discrete operator as five-point stencil coefficients, so the
kernels see only arrays. At an active node P the discrete equation is

    A(u)_P = cC u_P - (cE u_E + cW u_W + cN u_N + cS u_S) - b + sinh(u_P) = f_P

which is -laplacian(u) + sinh(u) = f (`pbgrid.operator` applies it). Where an edge from
P to a neighbour meets the plate, the neighbour coefficient is 0 and what the plate
contributes is in b, so no stencil couples across a thin plate (a slit). A neighbour
that is itself fixed (outer boundary, on the plate, inside a thick plate) is folded into
b the same way. On the mid-plane row j = 0 the mirror node equals the north node
(du/dy = 0), so the south arm is folded into the north one and cS = 0.

Both stencils (`pbgrid.grid.dirichlet`, `pbgrid.grid.neumann`) start from a `Frame` (the
masks, fixed values and arm lengths) and end with `Frame.level`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..geometry import PlatePair
from ..settings import NUMERICS

__all__ = ["Level", "ChargeData", "NeumannArms", "ExtraCouplings", "Band", "NeumannTransfer",
           "Frame", "relaxation_windows"]


@dataclass(frozen=True, repr=False)
class Level:
    """One grid of the hierarchy with its rediscretised operator."""

    h: float                    # nominal spacing: doubles exactly from level to level
    x: np.ndarray
    y: np.ndarray
    cE: np.ndarray
    cW: np.ndarray
    cN: np.ndarray
    cS: np.ndarray
    cC: np.ndarray
    b: np.ndarray
    active: np.ndarray          # uint8, 1 where u is an unknown
    fixed: np.ndarray           # the value held at inactive nodes
    on_plate: np.ndarray        # bool, inactive nodes on or inside the plate
    tE: np.ndarray              # cut fractions (1 = uncut)
    tW: np.ndarray
    tN: np.ndarray
    tS: np.ndarray
    end_windows: np.ndarray     # (m, 4): i0, i1, j0, j1 of the local relaxation windows
    # Transfer weights and dual-cell widths (see pbgrid._kernels.transfer).
    wx: np.ndarray
    wy: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    charge: ChargeData | None = None    # constant charge only

    @property
    def shape(self) -> tuple[int, int]:
        return self.cC.shape

    @property
    def unknowns(self) -> int:
        return int(self.active.sum())

    @cached_property
    def anisotropy(self) -> float:
        """Largest aspect ratio of a cell (tensor grid: over all pairs of widths); kept,
        since every smoothing call asks for it."""
        dx, dy = np.diff(self.x), np.diff(self.y)
        return float(max(dx.max() / dy.min(), dy.max() / dx.min()))

    @property
    def couplings(self) -> ExtraCouplings | None:
        """The couplings beyond the five-point stencil (constant charge), or None."""
        return None if self.charge is None else self.charge.couplings

    def __repr__(self) -> str:
        kind = "Dirichlet plate" if self.charge is None else "Neumann plate"
        extra = "" if self.couplings is None else f", {self.couplings.rows.size} coupled rows"
        return (f"Level(h={self.h:g}, shape={self.shape}, unknowns={self.unknowns}, "
                f"{kind}{extra})")


@dataclass
class NeumannArms:
    """The arms that end on a constant-charge plate, for the surface potential.

    For arm k from node (i[k], j[k]) the plate point is (bx[k], by[k]) at distance a[k];
    the derivative along the arm there is d0 + c_opp (u_P - u_opp) + c_across
    (u_across - u_P) with the neighbours' flat indices in ``opp`` / ``across`` (-1: not
    used); ``width`` is the node's extent along the arm's axis, ``h_opp`` the length of
    the opposite arm.
    """

    i: np.ndarray
    j: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    a: np.ndarray
    d0: np.ndarray
    c_opp: np.ndarray
    opp: np.ndarray
    c_across: np.ndarray
    across: np.ndarray
    width: np.ndarray
    on_node: np.ndarray        # flat index of the plate node the arm ends on, else -1
    h_opp: np.ndarray = field(repr=False)
    s: np.ndarray = field(repr=False)        # charge at the plate point
    nx: np.ndarray = field(repr=False)       # unit normal into the fluid
    ny: np.ndarray = field(repr=False)
    ex: np.ndarray = field(repr=False)       # unit arm direction
    ey: np.ndarray = field(repr=False)
    length: np.ndarray = field(repr=False)   # the arm's full length

    def surface_values(self, u: np.ndarray) -> np.ndarray:
        """u at the plate points from a quadratic along each arm through the node."""
        flat = u.ravel()
        uP = u[self.i, self.j]
        u_opp = np.where(self.opp >= 0, flat[np.maximum(self.opp, 0)], uP)
        u_acr = np.where(self.across >= 0, flat[np.maximum(self.across, 0)], uP)
        d = self.d0 + self.c_opp * (uP - u_opp) + self.c_across * (u_acr - uP)
        # Second derivative along the arm from the same 1D difference: the flux into the
        # node from the opposite side is the one-sided difference (0 where there is none).
        dist = np.where(self.opp >= 0, self.h_opp, np.inf)
        d_opp = np.where(self.opp >= 0, (uP - u_opp) / dist, 0.0)
        curvature = (d - d_opp) / self.width
        return uP + self.a * d - 0.5 * self.a ** 2 * curvature


@dataclass(frozen=True)
class ExtraCouplings:
    """Couplings beyond the five-point stencil on some rows: the equation of node
    rows[k] (flat index) gains (matrix @ u.ravel())[k] + c0[k]."""

    rows: np.ndarray
    matrix: object          # scipy.sparse.csr_matrix, len(rows) x nodes
    c0: np.ndarray


@dataclass(frozen=True)
class Band:
    """The nodes along a Neumann plate that `pbgrid.multigrid.relax_band` relaxes, with
    their extra couplings as CSR arrays in the order of ``rows``."""

    rows: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    c0: np.ndarray


@dataclass(frozen=True)
class NeumannTransfer:
    """Corrections of the plain transfers next to a Neumann plate, at the nodes ``flat``:
    prolongation scales the interpolated correction by ``scale`` (1 / the sum of the
    weights kept), restriction weighs the residual by ``restrict_factor`` (that scale
    times ``volume_ratio``) and the coarse side divides by ``volume_ratio``."""

    flat: np.ndarray
    scale: np.ndarray
    restrict_factor: np.ndarray
    volume_ratio: np.ndarray


@dataclass(frozen=True)
class ChargeData:
    """What a constant-charge level has beyond its five-point stencil."""

    arms: NeumannArms
    volume_ratio: np.ndarray     # each node's control volume over its dual cell's
    couplings: ExtraCouplings | None
    band: Band
    transfer: NeumannTransfer


@dataclass
class Frame:
    """What both stencils start from: the unknowns, the fixed values, the arm lengths."""

    x: np.ndarray
    y: np.ndarray
    h: float
    on: np.ndarray             # nodes on or inside the plate (not unknowns)
    active: np.ndarray
    fixed: np.ndarray
    lengths: dict              # "E", "W": shape (nx, 1); "N", "S": shape (1, ny)

    @classmethod
    def build(cls, x, y, h, on, plate_value=None, outer_value=None) -> "Frame":
        """The box's left, right and top edges and the plate's nodes are fixed: at
        ``outer_value(x, y)`` (default 0) and ``plate_value(x, y)``; the mid-plane row
        is solved (its south neighbour is its mirror image)."""
        nx, ny = x.size, y.size
        active = np.ones((nx, ny), dtype=np.uint8)
        active[0, :] = active[-1, :] = 0
        active[:, -1] = 0
        active[on] = 0
        fixed = np.zeros((nx, ny))
        if outer_value is not None:
            i, j = np.nonzero(active == 0)
            fixed[i, j] = outer_value(x[i], y[j])
        if plate_value is not None:
            i, j = np.nonzero(on)
            fixed[i, j] = plate_value(x[i], y[j])
        dx, dy = np.diff(x), np.diff(y)
        # Arm lengths to the four neighbours (boundary nodes get a copy; they are not solved).
        lengths = {"E": np.append(dx, dx[-1])[:, None], "W": np.insert(dx, 0, dx[0])[:, None],
                   "N": np.append(dy, dy[-1])[None, :], "S": np.insert(dy, 0, dy[0])[None, :]}
        return cls(x=x, y=y, h=h, on=on, active=active, fixed=fixed, lengths=lengths)

    def level(self, c: dict, cC, b, t: dict, end_windows, charge=None) -> Level:
        """The `Level` of the coefficients ``c`` ("E", "W", "N", "S"), ``cC`` and ``b``
        (modified in place: the rows of fixed nodes become u = fixed) and the cut
        fractions ``t``."""
        keep = self.active.astype(bool)
        for arr in (c["E"], c["W"], c["N"], c["S"], cC, b):
            arr[~keep] = 0.0
        cC[~keep] = 1.0
        x, y = self.x, self.y
        return Level(h=self.h, x=x, y=y, cE=c["E"], cW=c["W"], cN=c["N"], cS=c["S"], cC=cC,
                     b=b, active=self.active, fixed=self.fixed, on_plate=self.on,
                     tE=t["E"], tW=t["W"], tN=t["N"], tS=t["S"], end_windows=end_windows,
                     wx=interpolation_weights(x), wy=interpolation_weights(y),
                     vx=dual_widths(x), vy=dual_widths(y), charge=charge)


def interpolation_weights(c):
    """w[i] for odd i: weight of node i - 1 in linear interpolation between i - 1, i + 1."""
    w = np.full(c.size, 0.5)
    w[1:-1:2] = (c[2::2] - c[1:-1:2]) / (c[2::2] - c[:-2:2])
    return w


def dual_widths(c):
    """Widths of the dual cells; the first and last are half cells (the first is the
    mid-plane's, or the box edge's)."""
    v = np.empty(c.size)
    v[1:-1] = 0.5 * (c[2:] - c[:-2])
    v[0] = 0.5 * (c[1] - c[0])
    v[-1] = 0.5 * (c[-1] - c[-2])
    return v


def relaxation_windows(pair: PlatePair, x, y, h: float, half: int | None = None) -> np.ndarray:
    """(i0, i1, j0, j1) of the local-relaxation windows, ``half`` (default
    `Numerics.end_window`) cells to each side: one around each plate corner
    (tests/test_solver.py::test_end_windows_keep_the_factor_from_growing), and one
    around each crossing of two corners' grid lines where the cells are tiny in both
    directions (corner-graded grids, `Numerics.ghost_width`;
    tests/test_charge.py::test_crossing_windows_lower_the_factor_on_corner_graded_grids)."""
    plain = NUMERICS.end_window
    half = plain if half is None else half
    dx, dy = np.diff(x), np.diff(y)

    def index(t, c):
        return int(np.abs(t - c).argmin())

    def tiny(widths, k):
        both = max(widths[max(k - 1, 0)], widths[min(k, widths.size - 1)])
        return both < NUMERICS.ghost_width * h

    # Corners above a cropped box (`pbgrid.grid.crop`) are not in it.
    inside = pair.corners[pair.corners[:, 1] <= y[-1]]
    points = [(index(x, cx), index(y, cy), half) for cx, cy in inside]
    corners = {(i, j) for i, j, _ in points}
    ghost = min(half, plain)                   # no plate there: the plain window size
    for i in sorted({index(x, cx) for cx in inside[:, 0]}):
        for j in sorted({index(y, cy) for cy in inside[:, 1]}):
            if (i, j) not in corners and tiny(dx, i) and tiny(dy, j):
                points.append((i, j, ghost))
    windows = []
    for i, j, size in points:
        box = [i - size, i + size + 1, j - size, j + size + 1]
        # Overlapping windows (the corners at one end of a thick plate) become their
        # bounding box, so that no node is relaxed twice as often as the others.
        for other in windows:
            if (box[0] < other[1] and other[0] < box[1] and box[2] < other[3]
                    and other[2] < box[3]):
                other[:] = [min(box[0], other[0]), max(box[1], other[1]),
                            min(box[2], other[2]), max(box[3], other[3])]
                break
        else:
            windows.append(box)
    return np.array(windows, dtype=np.int64)

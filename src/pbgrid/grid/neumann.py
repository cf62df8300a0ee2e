"""The constant-charge stencil: a Neumann embedded boundary.

Each axis of the five-point operator is the 1D finite-volume difference

    -u_aa ~ -(flux_+ - flux_-) / (face_+ + face_-)

over the node's own extent along that axis. A regular arm to a neighbour at distance h
has flux (u_nb - u_P) / h through a face at h/2. An arm that meets the plate at a
distance a (a cut edge, or a neighbour on the plate) has its face on the plate, at a,
and carries the boundary's derivative d = grad u . e along the arm direction e there:

    d = -s (n . e) + (tau . e) (grad u . tau)

(n: unit normal into the fluid on the node's side, tau: tangent), with the tangential
derivative taken at the node from its own arms: along e from the opposite arm, across e
from the one arm on the side where (tau . e)(tau . g) > 0, so that every coupling stays
non-negative (an M-matrix, as Gauss-Seidel and the transfers expect). For plates aligned
with the grid tau . e = 0 and the scheme is exact for quadratics; for inclined plates the
tangential term is first order, and `pbgrid.grid.couplings` adds the couplings that make
it second order. Nodes on the plate carry no unknown (a thin plate's two faces have
different potentials); the ends of a thin plate are unknowns whose dual cell holds a
piece of the slit and takes its charge 2 s l from both faces.

Only nodes next to the plate differ from the plain five-point stencil, so the stencil is
built on a patch around the plate and pasted into the plain stencil of the whole grid;
the result is bit for bit the one built on the whole grid
(tests/test_charge.py::test_patch_build_equals_whole_grid_build).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._kernels import transfer as T
from ..geometry import PlatePair
from ..settings import NUMERICS
from . import couplings as CP
from .cuts import (cut_fractions, distance_to_segment, on_plate, segment_normals,
                   slit_length_in_box)
from .level import (Band, ChargeData, Frame, Level, NeumannArms, NeumannTransfer,
                    relaxation_windows)

__all__ = ["build_charge_level"]

# Arms: (name, axis, sign of the step along it).
_ARMS = (("E", 0, 1), ("W", 0, -1), ("N", 1, 1), ("S", 1, -1))
_OPPOSITE = {"E": "W", "W": "E", "N": "S", "S": "N"}
_ACROSS = {"E": ("N", "S"), "W": ("N", "S"), "N": ("E", "W"), "S": ("E", "W")}
_STEP = {"E": (1, 0), "W": (-1, 0), "N": (0, 1), "S": (0, -1)}
# Nodes beyond the plate's bounding box in the patch the stencil is built on, and the
# frame of the patch (nodes next to its artificial edges) whose stencil is not kept.
_PATCH_PAD = 5
_PATCH_FRAME = 2


def build_charge_level(pair: PlatePair, x: np.ndarray, y: np.ndarray, h: float, charge,
                       plate_guess=0.0, outer_value=None) -> Level:
    """Rediscretise the operator with constant-charge plates (-du/dn = s on every face).

    ``charge`` is s, a number or a callable s(x, y, nx, ny) of arrays giving the charge
    at plate points with unit normal (nx, ny) into the fluid (manufactured-solution
    tests; for the two faces of a thin plate it is called with opposite normals).
    ``plate_guess`` (a number or callable g(x, y)) fills the nodes on the plate, which
    are not unknowns; it is only a starting value for interpolation.
    """
    s_of = charge if callable(charge) else (
        lambda xx, yy, nnx, nny: np.full(np.shape(xx), float(charge)))
    guess = plate_guess if callable(plate_guess) else (
        lambda xx, yy: np.full(np.shape(xx), float(plate_guess)))
    nx, ny = x.size, y.size
    xmin, xmax, ymin, ymax = pair.bounds
    lo_i = max(0, int(np.searchsorted(x, xmin)) - _PATCH_PAD)
    hi_i = min(nx, int(np.searchsorted(x, xmax)) + _PATCH_PAD + 1)
    lo_j = max(0, int(np.searchsorted(y, ymin)) - _PATCH_PAD)
    hi_j = min(ny, int(np.searchsorted(y, ymax)) + _PATCH_PAD + 1)
    if lo_j <= _PATCH_FRAME:
        lo_j = 0
    if (lo_i, hi_i, lo_j, hi_j) == (0, nx, 0, ny):
        level, arms, volume = charge_stencil(pair, x, y, h, s_of, guess, outer_value)
    else:
        level, volume = _plain_stencil(x, y, h, outer_value)
        patch = charge_stencil(pair, x[lo_i:hi_i], y[lo_j:hi_j], h, s_of, guess, outer_value)
        arms = _paste(level, volume, patch, lo_i, hi_i, lo_j, hi_j)
    half = min(NUMERICS.charge_end_window,
               max(NUMERICS.end_window, int(round(NUMERICS.charge_window / h))))
    couplings = CP.second_order_couplings(pair, x, y, level.active, arms)
    if pair.thickness == 0.0:
        tips = CP.tip_couplings(pair, level, couplings, volume, s_of)
        couplings = CP.merged(couplings, tips, nx * ny)
    charge_data = ChargeData(arms=arms, volume_ratio=volume, couplings=couplings,
                             band=_band(level, couplings), transfer=_transfer(level, volume))
    return replace(level, end_windows=relaxation_windows(pair, x, y, h, half),
                   charge=charge_data)


# ------------------------------------------------------------------ arm classification
@dataclass
class _Arms:
    """Per arm direction ("E", "W", "N", "S"), full-grid arrays: what kind of arm each
    node has and, for the arms that meet the plate, the geometry of the plate there."""

    length: dict        # the arm's full length
    neumann: dict       # the arm meets the plate (a cut edge, or a neighbour on it)
    regular: dict       # an ordinary arm to an unknown or fixed neighbour
    along: dict         # a thin plate's end node: the arm runs along the slit
    a: dict             # distance to the plate along a Neumann arm (0 elsewhere)
    ne: dict            # n . e, plate normal (into the node's side) and arm direction
    te: dict            # tau . e, tangent and arm direction
    tg: dict            # tau . g, tangent and one direction across the arm
    points: dict        # (bx, by, nx, ny) of each Neumann arm's plate point
    face: dict          # distance from the node to the arm's face of its control volume
    width: dict         # 0, 1: the control volume's extent along x, y


def _classify(pair: PlatePair, frame: Frame):
    """The arms of every node (`_Arms`) and the raw cut fractions."""
    x, y = frame.x, frame.y
    nx, ny = x.size, y.size
    t, seg = cut_fractions(pair, x, y)
    act = frame.active.astype(bool)
    on = frame.on
    length = {d: np.broadcast_to(frame.lengths[d], (nx, ny)) for d in "EWNS"}
    nb_on = {d: np.roll(on, (-_STEP[d][0], -_STEP[d][1]), axis=(0, 1)) for d in "EWNS"}
    # Arm kinds: regular, Neumann (meets the plate), none (the mirror side of row 0).
    neumann = {d: act & ((t[d] < 1.0) | nb_on[d]) for d in "EWNS"}
    mirror = np.zeros((nx, ny), dtype=bool)
    mirror[:, 0] = True
    neumann["S"] &= ~mirror
    regular = {d: act & ~neumann[d] for d in "EWNS"}
    regular["S"] &= ~mirror
    a = {d: np.where(neumann[d], t[d] * length[d], 0.0) for d in "EWNS"}
    ne, te, tg, points = _plate_normals(pair, x, y, neumann, a, seg)
    # Arms from a thin plate's end node along the slit (to its neighbour on the plate):
    # the cell keeps its half-way face, and with n . e = 0 the arm's derivative is the
    # opposite arm's one-sided difference (no curvature along the slit at the tip). A
    # zero flux instead, the singular solution's leading behaviour, made the force
    # converge erratically (test_thin_inclined_force_converges_at_second_order).
    along = {d: neumann[d] & (np.abs(ne[d]) < 1e-12) for d in "EWNS"}
    face = {d: np.where(regular[d] | along[d], 0.5 * length[d], a[d]) for d in "EWNS"}
    face["S"] = np.where(mirror, 0.0, face["S"])
    width = {0: face["E"] + face["W"], 1: face["N"] + face["S"]}
    return _Arms(length=length, neumann=neumann, regular=regular, along=along, a=a,
                 ne=ne, te=te, tg=tg, points=points, face=face, width=width), t


def _plate_normals(pair: PlatePair, x, y, neumann, a, seg):
    """n . e, tau . e, tau . g and the plate point of every Neumann arm, with n the
    plate's normal on the arm's node's side."""
    nx, ny = x.size, y.size
    normals = segment_normals(pair)
    ne = {d: np.zeros((nx, ny)) for d in "EWNS"}
    te = {d: np.zeros((nx, ny)) for d in "EWNS"}
    tg = {d: np.zeros((nx, ny)) for d in "EWNS"}
    points = {}
    for d, axis, sgn in _ARMS:
        i, j = np.nonzero(neumann[d])
        ex, ey = (float(sgn), 0.0) if axis == 0 else (0.0, float(sgn))
        px, py = x[i], y[j]
        bx, by = px + ex * a[d][i, j], py + ey * a[d][i, j]
        k = seg[d][i, j]
        # Arms ending on a plate node: the segment through that node whose normal is
        # most opposed to the arm (a corner of a thick plate has two faces).
        at_node = k < 0
        if np.any(at_node):
            best = np.full(at_node.sum(), -1.0)
            kk = np.full(at_node.sum(), 0, dtype=np.int64)
            for m, (x0, y0, x1, y1) in enumerate(pair.segments):
                near = (distance_to_segment(bx[at_node], by[at_node], x0, y0, x1, y1)
                        < NUMERICS.on_plate)
                # The arm runs against the normal of a face the node is outside of;
                # a thin plate's normal is oriented later, so its sign is free.
                ndote = float(normals[m if len(normals) > 1 else 0] @ np.array([ex, ey]))
                ndote = -ndote if pair.thickness > 0 else abs(ndote)
                score = np.where(near, ndote, -1.0)
                better = score > best
                best[better] = score[better]
                kk[better] = m
            k = k.copy()
            k[at_node] = kk
        n = normals[k if len(normals) > 1 else np.zeros_like(k)]
        if pair.thickness == 0.0:
            # Orient towards the node: n . (P - B) > 0, i.e. n . e < 0.
            flip = (n[:, 0] * ex + n[:, 1] * ey) > 0.0
            n = np.where(flip[:, None], -n, n)
        tau = np.stack([-n[:, 1], n[:, 0]], axis=1)
        gx, gy = (0.0, 1.0) if axis == 0 else (1.0, 0.0)
        ne[d][i, j] = n[:, 0] * ex + n[:, 1] * ey
        te[d][i, j] = tau[:, 0] * ex + tau[:, 1] * ey
        points[d] = (bx, by, n[:, 0], n[:, 1])
        tg[d][i, j] = tau[:, 0] * gx + tau[:, 1] * gy
    return ne, te, tg, points


# ------------------------------------------------------------------ assembly
def charge_stencil(pair: PlatePair, x: np.ndarray, y: np.ndarray, h: float, s_of, guess,
                   outer_value=None):
    """The Neumann stencil on the grid x, y (a patch or the whole grid), without the
    relaxation windows and the extra couplings: (level, arms, volume ratio)."""
    on = on_plate(pair, x, y)
    tips = []
    if pair.thickness == 0.0:
        # A thin plate's ends are unknowns (their dual cells hold the slit's tip).
        for cx, cy in pair.corners:
            i, j = int(np.abs(x - cx).argmin()), int(np.abs(y - cy).argmin())
            if math.hypot(x[i] - cx, y[j] - cy) < NUMERICS.on_plate:
                on[i, j] = False
                tips.append((i, j))
    frame = Frame.build(x, y, h, on, guess, outer_value)
    arms, t = _classify(pair, frame)
    c, cC, b = _assemble(arms, s_of)
    _tip_sources(pair, frame, tips, s_of, b)
    _fold_fixed(c, b, frame.active, frame.fixed)
    # Cut fractions as the transfers and plots see them: below 1 where an arm meets the
    # plate (also where it ends on a plate node).
    tf = {d: np.where(arms.neumann[d], np.minimum(t[d], 1.0 - 1e-12), 1.0) for d in "EWNS"}
    level = frame.level(c, cC, b, tf, _NO_WINDOWS)
    act = frame.active.astype(bool)
    volume = np.where(act, arms.width[0] * arms.width[1]
                      / (level.vx[:, None] * level.vy[None, :]), 1.0)
    return level, _neumann_arms(x, y, arms, s_of, on), volume


_NO_WINDOWS = np.zeros((0, 4), dtype=np.int64)


def _assemble(arms: _Arms, s_of):
    """Coefficients and right-hand side: regular arms' fluxes, then each Neumann arm's
    charge and tangential-derivative couplings."""
    shape = arms.width[0].shape
    c = {d: np.zeros(shape) for d in "EWNS"}
    cC = np.zeros(shape)
    b = np.zeros(shape)
    length, regular, te, tg = arms.length, arms.regular, arms.te, arms.tg
    with np.errstate(divide="ignore", invalid="ignore"):
        for d, axis, sgn in _ARMS:
            c[d] = np.where(regular[d], 1.0 / (length[d] * arms.width[axis]), 0.0)
            cC += c[d]
        for d, axis, sgn in _ARMS:
            w = arms.width[axis]
            i, j = np.nonzero(arms.neumann[d])
            if i.size == 0:
                continue
            bx, by, nnx, nny = arms.points[d]
            b[i, j] += -s_of(bx, by, nnx, nny) * arms.ne[d][i, j] / w[i, j]
            # Along e, from the opposite arm: (tau . e)^2 (u_P - u_opp) / h_opp.
            o = _OPPOSITE[d]
            use = regular[o][i, j]
            io, jo = i[use], j[use]
            k2 = te[d][io, jo] ** 2 / (length[o][io, jo] * w[io, jo])
            cC[io, jo] -= k2
            c[o][io, jo] -= k2
            # Across e, from the side g with (tau . e)(tau . g) > 0.
            plus, minus = _ACROSS[d]
            k = te[d][i, j] * tg[d][i, j]
            g_plus = k > 0.0
            for g, pick, kg in ((plus, g_plus, k), (minus, ~g_plus, -k)):
                use = pick & regular[g][i, j] & (kg > 0.0)
                ig, jg = i[use], j[use]
                kk = kg[use] / (length[g][ig, jg] * w[ig, jg])
                cC[ig, jg] += kk
                c[g][ig, jg] += kk
    return c, cC, b


def _tip_sources(pair: PlatePair, frame: Frame, tips, s_of, b) -> None:
    """The ends of a thin plate: the slit's piece inside the dual cell, both faces."""
    x, y = frame.x, frame.y
    ex, ey = pair.direction
    for (i, j), sign in zip(tips, (1.0, -1.0)):
        if not frame.active[i, j]:
            continue
        box = (x[i] - 0.5 * (x[i] - x[i - 1]), x[i] + 0.5 * (x[i + 1] - x[i]),
               y[j] - (0.5 * (y[j] - y[j - 1]) if j > 0 else 0.0), y[j] + 0.5 * (y[j + 1] - y[j]))
        ell = slit_length_in_box((x[i], y[j]), (sign * ex, sign * ey), pair.length, box)
        area = (box[1] - box[0]) * (box[3] - box[2])
        px, py = np.array([x[i]]), np.array([y[j]])
        nnx, nny = pair.normal
        both = (s_of(px, py, np.array([nnx]), np.array([nny]))[0]
                + s_of(px, py, np.array([-nnx]), np.array([-nny]))[0])
        b[i, j] += float(both) * ell / area


def _fold_fixed(c, b, active, fixed):
    """Move couplings to fixed neighbours into b. Regular arms reach fixed nodes only on
    the outer frame (arms that meet the plate are Neumann arms), so only the columns
    next to i = 0 and i = nx - 1 and the row next to j = ny - 1 are looked at."""
    for d, near, far in (("W", np.s_[1:2, :], np.s_[0:1, :]),
                         ("E", np.s_[-2:-1, :], np.s_[-1:, :]),
                         ("N", np.s_[:, -2:-1], np.s_[:, -1:])):
        cd, bd = c[d][near], b[near]
        to_b = (cd != 0.0) & (active[far] == 0)
        bd[to_b] += cd[to_b] * np.broadcast_to(fixed[far], cd.shape)[to_b]
        cd[to_b] = 0.0


def _neumann_arms(x, y, arms: _Arms, s_of, on) -> NeumannArms:
    """The `NeumannArms` record of the arms that end on the plate (not along the slit)."""
    nx, ny = x.size, y.size
    parts = []
    for d, axis, sgn in _ARMS:
        nm = arms.neumann[d] & ~arms.along[d]
        i, j = np.nonzero(nm)
        if i.size == 0:
            continue
        sel = ~arms.along[d][arms.neumann[d]]
        bx, by, nnx, nny = (v[sel] for v in arms.points[d])
        o = _OPPOSITE[d]
        so = _STEP[o]
        has_opp = arms.regular[o][i, j]
        opp = np.where(has_opp, (i + so[0]) * ny + (j + so[1]), -1)
        h_opp = arms.length[o][i, j]
        te = arms.te[d][i, j]
        c_opp = np.where(has_opp, te ** 2 / h_opp, 0.0)
        plus, minus = _ACROSS[d]
        k = te * arms.tg[d][i, j]
        across = np.full(i.size, -1, dtype=np.int64)
        c_acr = np.zeros(i.size)
        for g, kg in ((plus, k), (minus, -k)):
            use = (kg > 0.0) & arms.regular[g][i, j]
            sg = _STEP[g]
            across[use] = (i[use] + sg[0]) * ny + (j[use] + sg[1])
            c_acr[use] = kg[use] / arms.length[g][i[use], j[use]]
        sx, sy = _STEP[d]
        ends = (on[np.clip(i + sx, 0, nx - 1), np.clip(j + sy, 0, ny - 1)]
                & (arms.a[d][i, j] >= arms.length[d][i, j] * (1 - 1e-9)))
        on_node = np.where(ends, (i + sx) * ny + (j + sy), -1)
        s_here = s_of(bx, by, nnx, nny)
        ex, ey = (float(sgn), 0.0) if axis == 0 else (0.0, float(sgn))
        parts.append(dict(i=i, j=j, bx=bx, by=by, a=arms.a[d][i, j],
                          d0=-s_here * arms.ne[d][i, j], c_opp=c_opp, opp=opp,
                          c_across=c_acr, across=across, width=arms.width[axis][i, j],
                          on_node=on_node, h_opp=h_opp, s=s_here, nx=nnx, ny=nny,
                          ex=np.full(i.size, ex), ey=np.full(i.size, ey),
                          length=arms.length[d][i, j].copy()))
    if not parts:
        empty = np.zeros(0)
        return NeumannArms(*(empty,) * 19)
    return NeumannArms(**{key: np.concatenate([p[key] for p in parts]) for key in parts[0]})


# ------------------------------------------------------------------ patch and plain grid
def _plain_stencil(x, y, h, outer_value):
    """The five-point stencil without a plate, in the form `charge_stencil` gives regular
    nodes (so that pasted and plain nodes agree bit for bit): (level, volume ratio)."""
    nx, ny = x.size, y.size
    frame = Frame.build(x, y, h, np.zeros((nx, ny), dtype=bool), None, outer_value)
    lE, lW, lN, lS = (frame.lengths[d] for d in "EWNS")
    fS = np.broadcast_to(0.5 * lS, (nx, ny)).copy()
    fS[:, 0] = 0.0                                   # the mirror row
    wx = 0.5 * lE + 0.5 * lW
    wy = 0.5 * lN + fS
    c = {"E": np.broadcast_to(1.0 / (lE * wx), (nx, ny)).copy(),
         "W": np.broadcast_to(1.0 / (lW * wx), (nx, ny)).copy(),
         "N": 1.0 / (lN * wy), "S": 1.0 / (lS * wy)}
    c["S"][:, 0] = 0.0
    cC = ((c["E"] + c["W"]) + c["N"]) + c["S"]
    b = np.zeros((nx, ny))
    _fold_fixed(c, b, frame.active, frame.fixed)
    ones = np.ones((nx, ny))
    t = {"E": ones, "W": ones.copy(), "N": ones.copy(), "S": ones.copy()}
    return frame.level(c, cC, b, t, _NO_WINDOWS), ones.copy()


def _paste(level: Level, volume, patch, i0, i1, j0, j1) -> NeumannArms:
    """Copy the patch's stencil into the whole grid's, but for the frame next to the
    patch's artificial edges; returns the patch's arms with indices of the whole grid."""
    patch_level, arms, patch_volume = patch
    nx, ny = level.shape
    f = _PATCH_FRAME
    a0, a1 = (0 if i0 == 0 else f), (i1 - i0 if i1 == nx else i1 - i0 - f)
    b0, b1 = (0 if j0 == 0 else f), (j1 - j0 if j1 == ny else j1 - j0 - f)
    dst = (slice(i0 + a0, i0 + a1), slice(j0 + b0, j0 + b1))
    src = (slice(a0, a1), slice(b0, b1))
    for name in ("cE", "cW", "cN", "cS", "cC", "b", "active", "fixed", "on_plate", "tE",
                 "tW", "tN", "tS"):
        getattr(level, name)[dst] = getattr(patch_level, name)[src]
    volume[dst] = patch_volume[src]
    pny = patch_level.shape[1]

    def shift(flat):
        return np.where(flat >= 0, (flat // pny + i0) * ny + flat % pny + j0, -1)

    return replace(arms, i=arms.i + i0, j=arms.j + j0, opp=shift(arms.opp),
                   across=shift(arms.across), on_node=shift(arms.on_node))


# ------------------------------------------------------------------ derived data
def _cut_arms(level: Level):
    """Nodes with an arm that ends on the plate."""
    return (level.tE < 1.0) | (level.tW < 1.0) | (level.tN < 1.0) | (level.tS < 1.0)


def _grown(mask, steps: int):
    """``mask`` grown by ``steps`` nodes in every direction, diagonals included."""
    for _ in range(steps):
        grown = mask.copy()
        grown[1:, :] |= mask[:-1, :]
        grown[:-1, :] |= mask[1:, :]
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        mask = grown
    return mask


def _band(level: Level, corr) -> Band:
    """The nodes within `Numerics.band_width` nodes of an arm that ends on the plate, and
    the rows with extra couplings, with those couplings in the band's row order."""
    band = _grown(_cut_arms(level), NUMERICS.band_width)
    if corr is not None:
        band.ravel()[corr.rows] = True
    rows = np.flatnonzero(band & (level.active != 0)).astype(np.int64)
    counts = np.zeros(rows.size, dtype=np.int64)
    c0 = np.zeros(rows.size)
    # The CSR index type of the couplings matrix, so that relax_rows compiles once for both.
    index = np.int32 if corr is None else corr.matrix.indices.dtype
    indices, data = np.zeros(0, dtype=index), np.zeros(0)
    if corr is not None:
        # Both row lists are sorted, so the rows' couplings stay in CSR order.
        at = np.searchsorted(rows, corr.rows)
        counts[at] = np.diff(corr.matrix.indptr)
        c0[at] = corr.c0
        indices = corr.matrix.indices
        data = corr.matrix.data
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(index)
    return Band(rows=rows, indptr=indptr, indices=indices, data=data, c0=c0)


def _transfer(level: Level, volume) -> NeumannTransfer:
    """Transfer corrections for a level whose plate is a Neumann boundary.

    Prolongation: a weight dropped at the plate is made up by the others (1 / the sum of
    the weights kept), so a constant correction stays constant up to the plate; for a
    Dirichlet plate, and at the outer boundary, it falls to zero there instead.
    Restriction: its transpose in the inner product of the nodes' own control volumes,
    which next to the plate differ from the dual cells. Both differ from the plain
    transfers only near the plate, so they are applied as corrections at those nodes.
    """
    ii, jj = np.nonzero(_grown(_cut_arms(level), 1))
    sums = np.zeros(ii.size)
    T.weight_sums_at(level.cE, level.cW, level.cN, level.cS, level.active, level.wx,
                     level.wy, ii, jj, sums)
    scale = np.where(sums > 0.0, 1.0 / np.where(sums > 0.0, sums, 1.0), 0.0)
    # Inactive nodes keep their (zero) correction.
    scale = np.where(level.active[ii, jj] != 0, scale, 1.0)
    ratio = volume[ii, jj]
    return NeumannTransfer(flat=ii * level.shape[1] + jj, scale=scale,
                           restrict_factor=scale * ratio, volume_ratio=ratio)

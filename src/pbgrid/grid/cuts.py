"""Where grid edges meet the plate, and which nodes lie on or inside it.

A cut fraction t of the edge from a node towards a neighbour is the distance to the
first crossing of the plate's outline over the edge's length (1 where the edge does not
meet the plate). Nodes within `Numerics.on_plate` of the outline count as on it; the
threshold is absolute, so the same node is classified the same way on every level.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import PlatePair
from ..settings import NUMERICS

__all__ = ["cut_fractions", "on_plate", "distance_to_segment",
           "segment_normals", "slit_length_in_box"]


def cut_fractions(pair: PlatePair, x: np.ndarray, y: np.ndarray, faces: bool = True):
    """Cut fractions of the four edges at every node, and the face that cuts each.

    Returns two dicts keyed by arm ("E", "W", "N", "S"): the cut fraction of the edge
    towards that neighbour (nearest crossing of any face, 1 where uncut) and the index of
    that face in ``pair.segments`` (-1 where uncut), for boundary conditions that need
    the face's normal; with ``faces=False`` the second is None.
    """
    nx, ny = x.size, y.size
    t = {d: np.ones((nx, ny)) for d in "EWNS"}
    # Face indices are only kept where they are wanted: four more arrays of the grid's size.
    seg = {d: np.full((nx, ny) if faces else (1, 1), -1, dtype=np.int64) for d in "EWNS"}
    for k, (x0, y0, x1, y1) in enumerate(pair.segments):
        # Rows y = y_j, indexed [j, i] (the arrays transposed), and columns x = x_i, [i, j].
        rows = _cut_lines(y, x, (y0, y1), (x0, x1))
        columns = _cut_lines(x, y, (x0, x1), (y0, y1))
        for d, (lines, nodes, fraction), transposed in zip(
                "EWNS", rows + columns, (True, True, False, False)):
            tt, ss = (t[d].T, seg[d].T) if transposed else (t[d], seg[d])
            # The nearest crossing so far wins; on a tie, the earlier face.
            better = fraction < tt[lines, nodes]
            tt[lines[better], nodes[better]] = fraction[better]
            if faces:
                ss[lines[better], nodes[better]] = k
    return t, (seg if faces else None)


def on_plate(pair: PlatePair, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Boolean mask of the nodes on the plate's outline or inside it."""
    tol = NUMERICS.on_plate
    on = np.zeros((x.size, y.size), dtype=bool)
    for x0, y0, x1, y1 in pair.segments:
        # Only nodes in the segment's bounding box can lie on it.
        ia, ib = np.searchsorted(x, [min(x0, x1) - tol, max(x0, x1) + tol])
        ja, jb = np.searchsorted(y, [min(y0, y1) - tol, max(y0, y1) + tol])
        X, Y = np.meshgrid(x[ia:ib], y[ja:jb], indexing="ij")
        on[ia:ib, ja:jb] |= distance_to_segment(X, Y, x0, y0, x1, y1) < tol
    if pair.thickness > 0:
        X, Y = np.meshgrid(x, y, indexing="ij")
        on |= _inside(pair.corners, X, Y)
    return on


def _cut_lines(lines, along, across_ends, along_ends):
    """Where grid lines ``lines[l]`` cross one segment: for the edges from node k towards
    k + 1 and towards k - 1, the (line, node, cut fraction) of each edge it cuts.

    ``across_ends``/``along_ends`` are the segment's end coordinates across and along the
    lines (``along``: the node coordinates on each line). A segment meets a line once
    (or lies on it), so each line has at most one cut edge of either kind.
    """
    tol = NUMERICS.on_plate
    a0, a1 = across_ends
    b0, b1 = along_ends
    line = np.arange(lines.size)
    if a1 == a0:
        hit = np.abs(lines - a0) <= tol          # the segment lies on these lines
        lo = np.full(lines.size, min(b0, b1))
        hi = np.full(lines.size, max(b0, b1))
    else:
        s = (lines - a0) / (a1 - a0)
        hit = (s >= 0.0) & (s <= 1.0)
        lo = hi = b0 + s * (b1 - b0)
    return [_edge_cuts(line[hit], along, lo[hit], 1), _edge_cuts(line[hit], along, hi[hit], -1)]


def _edge_cuts(line, along, at, towards: int):
    """(line, node, cut fraction) of the edges from node k towards k + ``towards`` that
    the crossings ``at`` (one per line) cut, at least `Numerics.on_plate` from node k."""
    n = along.size
    if towards > 0:
        k = np.searchsorted(along, at, side="right") - 1       # along[k] <= at
        ok = (k >= 0) & (k < n - 1)
    else:
        k = np.searchsorted(along, at, side="left")            # at <= along[k]
        ok = (k > 0) & (k < n)
    line, k, at = line[ok], k[ok], at[ok]
    d = at - along[k] if towards > 0 else along[k] - at
    keep = d >= NUMERICS.on_plate
    line, k, d = line[keep], k[keep], d[keep]
    width = along[k + 1] - along[k] if towards > 0 else along[k] - along[k - 1]
    return line, k, np.minimum(1.0, d / width)


def distance_to_segment(X, Y, x0, y0, x1, y1):
    """Euclidean distance of the points (X, Y) to the segment (x0, y0)-(x1, y1)."""
    dx, dy = x1 - x0, y1 - y0
    ll = dx * dx + dy * dy
    s = np.clip(((X - x0) * dx + (Y - y0) * dy) / ll, 0.0, 1.0)
    return np.hypot(X - (x0 + s * dx), Y - (y0 + s * dy))


def _inside(corners, X, Y):
    """Strictly inside a convex polygon given counter-clockwise."""
    inside = np.ones(X.shape, dtype=bool)
    m = len(corners)
    for k in range(m):
        (ax, ay), (bx, by) = corners[k], corners[(k + 1) % m]
        inside &= (bx - ax) * (Y - ay) - (by - ay) * (X - ax) > 0
    return inside


def segment_normals(pair: PlatePair) -> np.ndarray:
    """Unit normals of plate 1's segments: outward for a thick plate, pair.normal for
    a thin one (whose two faces are told apart by the side a node is on)."""
    if pair.thickness == 0.0:
        return np.array([pair.normal])
    out = []
    for x0, y0, x1, y1 in pair.segments:
        dx, dy = x1 - x0, y1 - y0
        ln = math.hypot(dx, dy)
        out.append((dy / ln, -dx / ln))
    return np.array(out)


def slit_length_in_box(p, direction, length, box):
    """Length of the ray p + r direction, 0 <= r <= length, inside box (x0, x1, y0, y1)."""
    r_max = length
    for c, dc, lo, hi in ((p[0], direction[0], box[0], box[1]),
                          (p[1], direction[1], box[2], box[3])):
        if dc > 0:
            r_max = min(r_max, (hi - c) / dc)
        elif dc < 0:
            r_max = min(r_max, (lo - c) / dc)
    return max(0.0, r_max)

"""A general 2D pair of equal platelets mapped onto a table's mirror-symmetric pair, and the
force and torques that the lookup gives it (numba; docs/lookup.md, "General pairs").

Each plate is a segment: centre c, unit direction e (either sign), length L (thickness
enters only through the gap). The mapping:

1. near ends: the closest points p1, p2 of the two segments (among equally close pairs,
   as for overlapping parallel plates, the one leaving the longest plates beyond them);
2. each plate is oriented from its near end towards its longer part (a tie, a plate met
   at its middle, points away from the other plate), and keeps that part's length;
3. the symmetric pair: length min(remaining lengths), gap |p1 - p2| - thickness, angle
   between the oriented directions;
4. the force F_total acts along the normal of the mid-plane, whose direction bisects the
   oriented directions (for collinear plates pointing apart, along p1 - p2), repulsive;
   at one contact point, the midpoint of the two plates' points of application (arc
   x_center / cos(angle/2) from each near end), so that the pair's forces and torques
   cancel (momentum and angular momentum are conserved).

Exact for pairs that are mirror-symmetric; an approximation otherwise (docs/lookup.md).
"""

from __future__ import annotations

import math

from .lookup import (ANGLE, F_TOTAL, GAP, LENGTH, OUT_OF_RANGE, SURFACE, THICKNESS, X_CENTER,
                     _inline, _no_refcount, lookup)

# Entries of a mapped pair (`map_pair`'s out array).
P_LENGTH, P_GAP, P_ANGLE, P1X, P1Y, E1X, E1Y, P2X, P2Y, E2X, E2Y = range(11)
NPAIR = 11
# Entries of a pair's force (`pair_force`'s out array): force on plate 1 (plate 2 gets
# the opposite), the contact point, the torques on each plate about its centre, and the
# mapped length, gap and angle.
FX, FY, CX, CY, TORQUE1, TORQUE2, MAPPED_LENGTH, MAPPED_GAP, MAPPED_ANGLE = range(9)
NFORCE = 9
# Status of a pair whose centre lines touch or cross: no double-layer force is defined.
TOUCHING = 8
# Relative tolerance of "equally close" candidate near ends.
_TIE = 1e-9


@_inline
def _closest_on_segment(px, py, cx, cy, ex, ey, half):
    """Arc position (from the centre, along e, in [-half, half]) of the point of the
    segment closest to (px, py)."""
    s = (px - cx) * ex + (py - cy) * ey
    return min(max(s, -half), half)


@_inline
def _orient(s, ex, ey, half, awayx, awayy):
    """Direction from the near end at arc s towards the plate's longer part, and that
    part's length; a tie points along (awayx, awayy)."""
    forward = half - s
    backward = half + s
    if forward > backward or (forward == backward and ex * awayx + ey * awayy >= 0.0):
        return ex, ey, forward
    return -ex, -ey, backward


@_no_refcount
def map_pair(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, length, out):
    """Map plates (c1, e1), (c2, e2) of one length onto the symmetric pair; fill ``out``
    (P_LENGTH, P_GAP = distance of the centre lines, P_ANGLE in degrees, the near ends
    and oriented directions). Returns 0, or TOUCHING when the centre lines meet."""
    half = 0.5 * length
    best = math.inf
    best_length = -1.0
    # The closest points of two segments that do not cross include an end of one of
    # them; parallel overlapping plates tie, and the longest remaining plates win.
    for k in range(4):
        if k < 2:
            sa = half if k == 0 else -half
            ax, ay = c1x + sa * e1x, c1y + sa * e1y
            sb = _closest_on_segment(ax, ay, c2x, c2y, e2x, e2y, half)
            bx, by = c2x + sb * e2x, c2y + sb * e2y
            s1, s2 = sa, sb
        else:
            sb = half if k == 2 else -half
            bx, by = c2x + sb * e2x, c2y + sb * e2y
            sa = _closest_on_segment(bx, by, c1x, c1y, e1x, e1y, half)
            ax, ay = c1x + sa * e1x, c1y + sa * e1y
            s1, s2 = sa, sb
        d = math.hypot(ax - bx, ay - by)
        o1x, o1y, r1 = _orient(s1, e1x, e1y, half, ax - bx, ay - by)
        o2x, o2y, r2 = _orient(s2, e2x, e2y, half, bx - ax, by - ay)
        remaining = min(r1, r2)
        closer = d < best - _TIE * length
        tie = not closer and abs(d - best) <= _TIE * length
        if closer or tie and remaining > best_length:
            best = d if closer else min(d, best)
            best_length = remaining
            out[P1X], out[P1Y], out[E1X], out[E1Y] = ax, ay, o1x, o1y
            out[P2X], out[P2Y], out[E2X], out[E2Y] = bx, by, o2x, o2y
    out[P_LENGTH] = best_length
    out[P_GAP] = best
    cosine = out[E1X] * out[E2X] + out[E1Y] * out[E2Y]
    out[P_ANGLE] = math.degrees(math.acos(min(1.0, max(-1.0, cosine))))
    if _crossing(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, half) or best <= 0.0:
        return TOUCHING
    return 0


@_inline
def _crossing(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, half):
    """Whether the two centre-line segments cross."""
    cross = e1x * e2y - e1y * e2x
    if cross == 0.0:
        return False
    dx, dy = c2x - c1x, c2y - c1y
    s = (dx * e2y - dy * e2x) / cross
    u = (dx * e1y - dy * e1x) / cross
    return abs(s) <= half and abs(u) <= half


@_no_refcount
def pair_force(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, length, thickness, surface, query,
               row, pair, out, policy, nodes, coords, cells, axes, constants, values,
               pressure, rows):
    """Force and torques of one pair from the table (dimensionless, per unit depth).

    ``query`` (5), ``row`` (5) and ``pair`` (NPAIR) are scratch arrays; ``out`` (NFORCE)
    receives the force on plate 1, the contact point, both torques and the mapped
    parameters. Returns the lookup's status (or TOUCHING); out is zero from
    OUT_OF_RANGE up, so a loop can add it regardless.
    """
    for k in range(NFORCE):
        out[k] = 0.0
    code = map_pair(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, length, pair)
    out[MAPPED_LENGTH] = pair[P_LENGTH]
    out[MAPPED_GAP] = pair[P_GAP] - thickness
    out[MAPPED_ANGLE] = pair[P_ANGLE]
    if code != 0 or pair[P_GAP] <= thickness:
        return TOUCHING
    query[LENGTH] = pair[P_LENGTH]
    query[GAP] = pair[P_GAP] - thickness
    query[ANGLE] = pair[P_ANGLE]
    query[SURFACE] = surface
    query[THICKNESS] = thickness
    status = lookup(query, row, policy, nodes, coords, cells, axes, constants, values,
                    pressure, rows)
    if status >= OUT_OF_RANGE:
        return status
    dx, dy = pair[P1X] - pair[P2X], pair[P1Y] - pair[P2Y]
    mx, my = pair[E1X] + pair[E2X], pair[E1Y] + pair[E2Y]
    norm = math.hypot(mx, my)
    if norm > 1e-8:
        nx, ny = -my / norm, mx / norm
        if nx * dx + ny * dy < 0.0:
            nx, ny = -nx, -ny
    else:
        # Collinear plates pointing apart: the mid-plane is normal to their line.
        d = math.hypot(dx, dy)
        nx, ny = dx / d, dy / d
    half_angle = math.radians(pair[P_ANGLE]) / 2.0
    arc = 0.0
    if math.cos(half_angle) > 1e-9:
        arc = min(max(row[X_CENTER] / math.cos(half_angle), 0.0), pair[P_LENGTH])
    ax = 0.5 * (pair[P1X] + pair[P2X] + arc * (pair[E1X] + pair[E2X]))
    ay = 0.5 * (pair[P1Y] + pair[P2Y] + arc * (pair[E1Y] + pair[E2Y]))
    F = row[F_TOTAL]
    out[FX] = F * nx
    out[FY] = F * ny
    out[CX] = ax
    out[CY] = ay
    out[TORQUE1] = (ax - c1x) * out[FY] - (ay - c1y) * out[FX]
    out[TORQUE2] = -((ax - c2x) * out[FY] - (ay - c2y) * out[FX])
    return status


@_no_refcount
def pair_forces(centers, directions, pairs, length, thickness, surface, out, status, query,
                row, pair, policy, nodes, coords, cells, axes, constants, values, pressure,
                rows):
    """`pair_force` for each row (i, j) of ``pairs`` over plates ``centers`` (m, 2) and
    ``directions`` (m, 2); out (n, NFORCE), status (n,) int8."""
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        status[k] = pair_force(centers[i, 0], centers[i, 1], directions[i, 0],
                               directions[i, 1], centers[j, 0], centers[j, 1],
                               directions[j, 0], directions[j, 1], length, thickness,
                               surface, query, row, pair, out[k], policy, nodes, coords,
                               cells, axes, constants, values, pressure, rows)

"""A general 2D pair of equal platelets mapped onto a table's mirror-symmetric pair, and the
force and torques that the lookup gives it (numba; docs/lookup.md, "General pairs").

Each plate is its centre line: centre c, unit direction e (either sign), length L; the
thickness t enters through the gap and the point of application. The mapping:

1. near ends: the closest points p1, p2 of the two centre lines (among equally close
   pairs, as for overlapping parallel plates, the one leaving the longest plates beyond
   them);
2. a plate whose near end is one of its ends points from it along itself; a plate met
   between its ends (a sheared or a "T" pair) has two readings: the part that runs along
   the other plate (the acute angle) and the part that runs away from it;
3. each reading is a symmetric pair: length the shorter of the two parts, angle between
   the oriented directions, gap |p1 - p2| - t cos(angle/2) (the table's near ends are the
   inner faces' corners, whose centre lines are that much farther apart);
4. the force F_total acts along the normal of the mid-plane, whose direction bisects the
   oriented directions (for collinear plates pointing apart, along p1 - p2), repulsive,
   through the point of the mid-plane x_center from the inner faces' near corner, so that
   the pair's forces and torques cancel (momentum and angular momentum are conserved).
   Of two readings the one with the larger force is taken (one inside the table first);
   two equal ones, as for a plate's end facing the middle of the other, are averaged.

Exact for pairs that are mirror-symmetric; an approximation otherwise (docs/lookup.md).
"""

from __future__ import annotations

import math

from .lookup import (ANGLE, F_TOTAL, GAP, LENGTH, OUT_OF_RANGE, SURFACE, THICKNESS, X_CENTER,
                     _inline, _no_refcount, lookup)

# Entries of a mapped pair (`map_pair`'s out array): the first reading's length, the
# centre lines' distance and the angle in degrees, the near ends and oriented directions;
# which plate was met between its ends (0: neither, 1 or 2) and the length of its other
# part, which gives the second reading.
(P_LENGTH, P_GAP, P_ANGLE, P1X, P1Y, E1X, E1Y, P2X, P2Y, E2X, E2Y, P_INTERIOR,
 P_REST) = range(13)
NPAIR = 13
# Entries of a pair's force (`pair_force`'s out array): force on plate 1 (plate 2 gets
# the opposite), the contact point, the torques on each plate about its centre, and the
# mapped length, gap and angle.
FX, FY, CX, CY, TORQUE1, TORQUE2, MAPPED_LENGTH, MAPPED_GAP, MAPPED_ANGLE = range(9)
NFORCE = 9
# Status of a pair whose centre lines touch or cross, or whose faces do: no double-layer
# force is defined.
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
def _along(s, ex, ey, half, dx, dy):
    """A plate met at arc s, seen from a plate pointing along (dx, dy) from its end:
    the direction of its part that runs along that plate (at a right angle, the longer
    part), that part's length and the other part's (0 when s is an end)."""
    forward = half - s
    backward = half + s
    if forward == 0.0 or backward == 0.0:
        # An end: the plate points from it along itself.
        if forward == 0.0:
            return -ex, -ey, backward, 0.0
        return ex, ey, forward, 0.0
    dot = ex * dx + ey * dy
    if dot > 0.0 or (dot == 0.0 and forward >= backward):
        return ex, ey, forward, backward
    return -ex, -ey, backward, forward


@_no_refcount
def map_pair(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, length, out):
    """Map plates (c1, e1), (c2, e2) of one length onto the symmetric pair; fill ``out``
    (`P_LENGTH` ... `P_REST`: the first reading, and what the second needs). Returns 0,
    or TOUCHING when the centre lines meet."""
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
            o1x, o1y = (-e1x, -e1y) if k == 0 else (e1x, e1y)
            o2x, o2y, r2, rest = _along(sb, e2x, e2y, half, o1x, o1y)
            r1, interior = length, 2
        else:
            sb = half if k == 2 else -half
            bx, by = c2x + sb * e2x, c2y + sb * e2y
            sa = _closest_on_segment(bx, by, c1x, c1y, e1x, e1y, half)
            ax, ay = c1x + sa * e1x, c1y + sa * e1y
            o2x, o2y = (-e2x, -e2y) if k == 2 else (e2x, e2y)
            o1x, o1y, r1, rest = _along(sa, e1x, e1y, half, o2x, o2y)
            r2, interior = length, 1
        d = math.hypot(ax - bx, ay - by)
        remaining = min(r1, r2)
        closer = d < best - _TIE * length
        tie = not closer and abs(d - best) <= _TIE * length
        if closer or tie and remaining > best_length:
            best = d if closer else min(d, best)
            best_length = remaining
            out[P1X], out[P1Y], out[E1X], out[E1Y] = ax, ay, o1x, o1y
            out[P2X], out[P2Y], out[E2X], out[E2Y] = bx, by, o2x, o2y
            out[P_INTERIOR] = interior if rest > 0.0 else 0
            out[P_REST] = rest
    out[P_LENGTH] = best_length
    out[P_GAP] = best
    out[P_ANGLE] = _angle(out[E1X], out[E1Y], out[E2X], out[E2Y])
    if _crossing(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, half) or best <= 0.0:
        return TOUCHING
    return 0


@_inline
def _angle(e1x, e1y, e2x, e2y):
    """Angle between two unit vectors, in degrees (atan2: acos loses the small angles of
    nearly parallel plates to rounding)."""
    return math.degrees(math.atan2(abs(e1x * e2y - e1y * e2x), e1x * e2x + e1y * e2y))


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


@_inline
def _reading(p1x, p1y, o1x, o1y, p2x, p2y, o2x, o2y, mapped, angle, c1x, c1y, c2x, c2y,
             thickness, surface, query, row, out, policy, nodes, coords, cells, axes,
             constants, values, pressure, rows):
    """One reading of a pair as the table's symmetric pair: fill ``out`` and return the
    lookup's status (or TOUCHING when the faces meet)."""
    for k in range(NFORCE):
        out[k] = 0.0
    half_angle = math.radians(angle) / 2.0
    dx, dy = p1x - p2x, p1y - p2y
    gap = math.hypot(dx, dy) - thickness * math.cos(half_angle)
    out[MAPPED_LENGTH] = mapped
    out[MAPPED_GAP] = gap
    out[MAPPED_ANGLE] = angle
    if gap <= 0.0:
        return TOUCHING
    query[LENGTH] = mapped
    query[GAP] = gap
    query[ANGLE] = angle
    query[SURFACE] = surface
    query[THICKNESS] = thickness
    status = lookup(query, row, policy, nodes, coords, cells, axes, constants, values,
                    pressure, rows)
    if status >= OUT_OF_RANGE:
        return status
    mx, my = o1x + o2x, o1y + o2y
    norm = math.hypot(mx, my)
    ax, ay = 0.5 * (p1x + p2x), 0.5 * (p1y + p2y)
    if norm > 1e-8:
        nx, ny = -my / norm, mx / norm
        if nx * dx + ny * dy < 0.0:
            nx, ny = -nx, -ny
        # Along the mid-plane from the centre lines' near ends: the inner faces' near
        # corner lies (t/2) sin(angle/2) beyond them, and x_center is measured from it
        # (kept on plate 1's outline).
        sine = math.sin(half_angle)
        x = min(max(row[X_CENTER], -thickness * sine), mapped * math.cos(half_angle))
        along = x + 0.5 * thickness * sine
        ax += along * mx / norm
        ay += along * my / norm
    else:
        # Collinear plates pointing apart: the mid-plane is normal to their line.
        d = math.hypot(dx, dy)
        nx, ny = dx / d, dy / d
    F = row[F_TOTAL]
    out[FX] = F * nx
    out[FY] = F * ny
    out[CX] = ax
    out[CY] = ay
    out[TORQUE1] = (ax - c1x) * out[FY] - (ay - c1y) * out[FX]
    out[TORQUE2] = -((ax - c2x) * out[FY] - (ay - c2y) * out[FX])
    return status


@_no_refcount
def pair_force(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, length, thickness, surface, query,
               row, pair, out, other, policy, nodes, coords, cells, axes, constants, values,
               pressure, rows):
    """Force and torques of one pair from the table (dimensionless, per unit depth).

    ``query`` (5), ``row`` (5), ``pair`` (NPAIR) and ``other`` (NFORCE) are scratch
    arrays; ``out`` (NFORCE) receives the force on plate 1, the contact point, both
    torques and the mapped parameters. Returns the lookup's status (or TOUCHING); out is
    zero from OUT_OF_RANGE up, so a loop can add it regardless.
    """
    code = map_pair(c1x, c1y, e1x, e1y, c2x, c2y, e2x, e2y, length, pair)
    if code != 0:
        for k in range(NFORCE):
            out[k] = 0.0
        out[MAPPED_LENGTH] = pair[P_LENGTH]
        out[MAPPED_GAP] = pair[P_GAP] - thickness
        out[MAPPED_ANGLE] = pair[P_ANGLE]
        return code
    status = _reading(pair[P1X], pair[P1Y], pair[E1X], pair[E1Y], pair[P2X], pair[P2Y],
                      pair[E2X], pair[E2Y], pair[P_LENGTH], pair[P_ANGLE], c1x, c1y, c2x,
                      c2y, thickness, surface, query, row, out, policy, nodes, coords,
                      cells, axes, constants, values, pressure, rows)
    if pair[P_INTERIOR] == 0 or status == TOUCHING:
        return status
    # The plate met between its ends, read the other way: its other part, at the
    # supplementary angle.
    o1x, o1y, o2x, o2y = pair[E1X], pair[E1Y], pair[E2X], pair[E2Y]
    if pair[P_INTERIOR] == 1:
        o1x, o1y = -o1x, -o1y
    else:
        o2x, o2y = -o2x, -o2y
    second = _reading(pair[P1X], pair[P1Y], o1x, o1y, pair[P2X], pair[P2Y], o2x, o2y,
                      min(pair[P_REST], length), 180.0 - pair[P_ANGLE], c1x, c1y, c2x, c2y,
                      thickness, surface, query, row, other, policy, nodes, coords, cells,
                      axes, constants, values, pressure, rows)
    if second >= OUT_OF_RANGE:
        return status
    if status >= OUT_OF_RANGE:
        for k in range(NFORCE):
            out[k] = other[k]
        return second
    first_force = math.hypot(out[FX], out[FY])
    second_force = math.hypot(other[FX], other[FY])
    if second_force > first_force:
        for k in range(NFORCE):
            out[k] = other[k]
        return second
    if second_force == first_force:
        # Two equal readings (a plate's end facing the other's middle): either one would
        # push the pair sideways, by the sign of a direction; their mean does not.
        for k in (FX, FY, CX, CY, TORQUE1, TORQUE2):
            out[k] = 0.5 * (out[k] + other[k])
        return max(status, second)
    return status


@_no_refcount
def pair_forces(centers, directions, pairs, length, thickness, surface, out, status, query,
                row, pair, other, policy, nodes, coords, cells, axes, constants, values,
                pressure, rows):
    """`pair_force` for each row (i, j) of ``pairs`` over plates ``centers`` (m, 2) and
    ``directions`` (m, 2); out (n, NFORCE), status (n,) int8."""
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        status[k] = pair_force(centers[i, 0], centers[i, 1], directions[i, 0],
                               directions[i, 1], centers[j, 0], centers[j, 1],
                               directions[j, 0], directions[j, 1], length, thickness,
                               surface, query, row, pair, out[k], other, policy, nodes,
                               coords, cells, axes, constants, values, pressure, rows)

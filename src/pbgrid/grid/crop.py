"""Cropping the box above the plates: only what the mid-plane force can feel.

The force is the traction on the mid-plane, so it depends on the potential near the
mid-plane. A part of the plate at height Y above it changes that potential by about
exp(-Y), and the traction (quadratic in the potential's disturbance where the other
plate's field is small) by about exp(-2 Y): the part of a long inclined plate that rises
more than a few Debye lengths above the gap can be cut off the box, with the cut part's
own potential (the isolated plate's Gouy-Chapman profile) held on the frame it faces
(tests/test_crop.py).
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import PlatePair
from ..settings import NUMERICS

__all__ = ["crop_height", "crop_boundary", "clipped_outline"]


def crop_height(pair: PlatePair, distance: float | None) -> float | None:
    """Height at which to crop the box: ``distance`` above the plate's lowest point, or
    None when the plate does not reach that high (or ``distance`` is None); then the
    usual margin above the plate is kept.

    Examples
    --------
    >>> import pbgrid
    >>> crop_height(pbgrid.PlatePair(10.0, 1.0, 90.0), 5.0), crop_height(pbgrid.PlatePair(10.0, 1.0), 5.0)
    (5.5, None)
    """
    if distance is None:
        return None
    top = pair.bounds[2] + float(distance)
    return top if pair.bounds[3] > top else None


def clipped_outline(pair: PlatePair, top: float) -> np.ndarray:
    """Plate 1's corners at or below ``top`` and the points where its outline crosses
    that height, as an (n, 2) array: what of the plate a box cropped at ``top`` holds."""
    points = [tuple(c) for c in pair.corners if c[1] <= top]
    for x0, y0, x1, y1 in pair.segments:
        if (y0 - top) * (y1 - top) < 0.0:
            points.append((x0 + (top - y0) / (y1 - y0) * (x1 - x0), top))
    return np.array(points, dtype=float)


def crop_boundary(pair: PlatePair, potential: float, top: float):
    """g(x, y) for the frame of a box cropped at ``top``: the isolated plate's
    Gouy-Chapman potential 4 artanh(tanh(potential / 4) exp(-d)) at the distance d from
    the plate, on the top row and wherever the plate's nearest point lies above the crop
    (the part left out of the box); 0 elsewhere, as on an uncropped box's frame.

    Near the crop the plate is locally an infinite plate far from the other one, so the
    Gouy-Chapman profile is what the removed part imposes there. Where the plate inside
    the box is nearer, u = 0 at the margin is kept: the Gouy-Chapman value there
    overestimates the two-dimensional decay around the plate's end (3.4e-5 of F at gap 8
    on the side away from the plate's rise).
    """
    g = math.tanh(potential / 4.0)
    segments = pair.segments
    near = top - NUMERICS.on_plate

    def value(x, y):
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        d = np.full(np.shape(x), np.inf)
        foot = np.zeros(np.shape(x))
        for x0, y0, x1, y1 in segments:
            dx, dy = x1 - x0, y1 - y0
            t = np.clip(((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
            dk = np.hypot(x - (x0 + t * dx), y - (y0 + t * dy))
            nearer = dk < d
            d = np.where(nearer, dk, d)
            foot = np.where(nearer, y0 + t * dy, foot)
        removed = (foot > near) | (y >= near)
        return np.where(removed, 4.0 * np.arctanh(g * np.exp(-d)), 0.0)

    return value

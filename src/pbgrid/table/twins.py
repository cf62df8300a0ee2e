"""Entries of one table that are the same cropped problem, solved once.

`pbgrid.compute_force` crops its box `pbgrid.refine.crop_distance` above the plates'
lowest point, so at large angles a long plate is solved without its upper part, and the
plates of several lengths leave the same part in the box: the same problem
(`pbgrid.refine.cropped_problem_key`). A build solves each such problem once and gives
its force, osmotic part, x_center and error estimate to the other lengths; the moment is
taken about each plate's own centroid.

The copy is as good as a solve of its own: separate solves of the same cropped problem
differ only in how far each ladder iterated and in the Gouy-Chapman frame values left by
the part outside the box. Over 1,560 pairs of the charge table's entries built both ways
on the same grids, they agreed to a median of 4e-4 of the accuracy target
(max(accuracy |F|, atol)) and at most half of it (docs/tables.md).
"""

from __future__ import annotations

import contextlib
import json
import os
from collections import defaultdict
from pathlib import Path

from .schema import FINISHED

__all__ = ["twin_plan", "twin_record", "read_keys", "write_keys"]


def twin_plan(spec, finished: dict, todo, keys: dict | None = None) -> tuple[dict, dict]:
    """Which entries of ``todo`` another entry's solve serves.

    Parameters
    ----------
    spec : TableSpec
    finished : dict
        Flat index -> record of the entries already done (a journal's), whose status
        says whether they may be copied.
    todo : sequence of int
        The entries still to compute, in the order they would be computed.
    keys : dict, optional
        Flat index -> `pbgrid.refine.cropped_problem_key` (None for none) of entries
        whose keys are known, as an earlier plan of the same spec and numerics left them
        (`read_keys`); the keys computed here are added to it.

    Returns
    -------
    copies : dict
        Entry of ``todo`` -> a finished entry of the same problem.
    waiting : dict
        Entry of ``todo`` that will be computed -> the other entries of ``todo`` that
        take its result.
    """
    from pbgrid.farfield import switch_gap
    from pbgrid.grid import crop_height
    from pbgrid.refine import crop_distance, cropped_problem_key

    options = spec.options
    accuracy = options.get("accuracy", 1e-3)
    pending = set(todo)
    # Entries that may share a problem: cropped, not far-field, same gap, angle,
    # thickness and surface; the key (a grid plan) is built only where that could pay.
    candidates = defaultdict(list)
    for index in range(spec.size):
        done = index in finished and finished[index]["status"] in FINISHED
        if not (done or index in pending):
            continue
        pair, surface, _ = spec.job(index)
        if (crop_height(pair, crop_distance(accuracy)) is None
                or pair.gap >= switch_gap(surface, accuracy)):
            continue
        candidates[(pair.gap, pair.angle, pair.thickness, surface.value)].append(
            (index, pair, surface))
    groups = defaultdict(list)
    for members in candidates.values():
        if len(members) < 2 or not pending.intersection(i for i, _, _ in members):
            continue
        for index, pair, surface in members:
            if keys is None or index not in keys:
                key = cropped_problem_key(pair, surface, **options)
                if keys is not None:
                    keys[index] = key
            else:
                key = keys[index]
            if key is not None:
                groups[key].append(index)
    order = {index: k for k, index in enumerate(todo)}
    copies, waiting = {}, {}
    for members in groups.values():
        # A solve of its own rather than a copy, where there is one, is the source.
        done = sorted((i for i in members if i not in pending),
                      key=lambda i: "twin_of" in finished[i])
        left = sorted((i for i in members if i in pending), key=order.get)
        if done:
            copies.update({i: done[0] for i in left})
        elif len(left) > 1:
            waiting[left[0]] = left[1:]
    return copies, waiting


def _keyed(header: dict) -> dict:
    """The keys file's header: the journal's and the version of the key itself."""
    from pbgrid.refine import KEY_VERSION

    return {**header, "key_version": KEY_VERSION}


def read_keys(path, header: dict) -> dict:
    """The keys a plan wrote to ``path`` (`write_keys`) under the same ``header`` (the
    journal's: spec, numerics and pbgrid version) and the same key version
    (`pbgrid.refine.KEY_VERSION`), or {} for none or another header."""
    try:
        lines = Path(path).read_text().splitlines()
        if not lines or json.loads(lines[0]) != _keyed(header):
            return {}
        return {int(k): v for k, v in json.loads(lines[1]).items()}
    except (OSError, ValueError, IndexError, AttributeError):
        return {}       # unreadable or cut short: the keys are computed again


def write_keys(path, header: dict, keys: dict) -> bool:
    """Write ``keys`` with ``header`` to ``path``, atomically (a temporary file renamed);
    False, leaving nothing behind, where it cannot be written (a cache, not the build's
    state)."""
    path = Path(path)
    temporary = path.with_name(path.name + ".tmp")
    try:
        temporary.write_text(json.dumps(_keyed(header)) + "\n"
                             + json.dumps({str(k): v for k, v in keys.items()}) + "\n")
        os.replace(temporary, path)
    except OSError:
        with contextlib.suppress(OSError):
            temporary.unlink(missing_ok=True)
        return False
    return True


def twin_record(record: dict, source: int, pair) -> dict:
    """The record of ``pair`` from ``record``, its twin's (flat index ``source``): the same
    force, x_center, estimate and status; the moment about this plate's centroid; no
    seconds of its own."""
    out = dict(record)
    total, x_center = record["F_total"], record["x_center"]
    if total:
        out["moment"] = (x_center - pair.centroid[0]) * total
    out["seconds"] = 0.0
    out["twin_of"] = int(source)
    return out

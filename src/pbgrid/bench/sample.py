"""The entry-cost sample: a fixed, seeded set of table entries across a default table's range.

A force table is thousands of `pbgrid.compute_force` calls, so what a table costs is the
mean and the worst entry over the range it covers. The sample is the same in every run
and on every version of the code (fixed seed, values rounded to three significant
digits so that they print exactly):

- 40 constant-potential entries: thin plates, length 2-50 and gap 0.1-10 (log-uniform),
  angle 0-180 degrees, u0 1-8 (uniform);
- 20 constant-charge entries over the same lengths, gaps and angles, s 0.5-100
  (log-uniform), the first 10 thin, the last 10 thick (thickness 0.1-1, log-uniform).

Indices 0-39 are the constant-potential entries, 40-59 the constant-charge ones.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["SEED", "sample", "label", "inputs"]

SEED = 20261216
POTENTIAL_ENTRIES = 40
CHARGE_ENTRIES = 20
THIN_CHARGE_ENTRIES = 10
LENGTH = (2.0, 50.0)
GAP = (0.1, 10.0)
ANGLE = (0.0, 180.0)
POTENTIAL = (1.0, 8.0)
CHARGE = (0.5, 100.0)
THICKNESS = (0.1, 1.0)


def _round(value: float, digits: int = 3) -> float:
    """``value`` to ``digits`` significant digits, so the sample prints exactly."""
    if value == 0.0:
        return 0.0
    return float(round(value, digits - 1 - int(math.floor(math.log10(abs(value))))))


def sample() -> list[dict]:
    """The fixed sample: 40 constant-potential entries, then 20 constant-charge ones.

    Each entry is a dict with ``index``, ``kind`` ("potential" or "charge"), ``length``,
    ``gap``, ``angle``, ``thickness`` and ``potential`` or ``charge``.

    Examples
    --------
    >>> entries = sample()
    >>> len(entries), entries[0]["kind"], entries[40]["kind"]
    (60, 'potential', 'charge')
    """
    rng = np.random.default_rng(SEED)

    def log_uniform(lo, hi):
        return _round(math.exp(rng.uniform(math.log(lo), math.log(hi))))

    entries = []
    for k in range(POTENTIAL_ENTRIES + CHARGE_ENTRIES):
        charged = k >= POTENTIAL_ENTRIES
        e = {"index": k, "length": log_uniform(*LENGTH), "gap": log_uniform(*GAP),
             "angle": _round(rng.uniform(*ANGLE)), "thickness": 0.0}
        if charged:
            e["kind"] = "charge"
            e["charge"] = log_uniform(*CHARGE)
            if k - POTENTIAL_ENTRIES >= THIN_CHARGE_ENTRIES:
                e["thickness"] = log_uniform(*THICKNESS)
        else:
            e["kind"] = "potential"
            e["potential"] = _round(rng.uniform(*POTENTIAL))
        entries.append(e)
    return entries


def label(e: dict) -> str:
    """A short description, e.g. ``"L 11.3 D 0.124 178 deg u0 4.97"``."""
    value = (f"u0 {e['potential']:g}" if e["kind"] == "potential" else f"s {e['charge']:g}")
    thick = f" t {e['thickness']:g}" if e["thickness"] else ""
    return f"L {e['length']:g} D {e['gap']:g} {e['angle']:g} deg {value}{thick}"


def inputs(e: dict):
    """The (PlatePair, surface) of an entry, for `pbgrid.compute_force`."""
    import pbgrid

    pair = pbgrid.PlatePair(e["length"], e["gap"], e["angle"], e["thickness"])
    surface = (pbgrid.ConstantPotential(e["potential"]) if e["kind"] == "potential"
               else pbgrid.ConstantCharge(e["charge"]))
    return pair, surface

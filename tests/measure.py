"""Shared by the tests: fitted convergence orders and V-cycle convergence factors
measured above the round-off floor, and the loading of the repository's scripts."""

import importlib.util
from pathlib import Path

import numpy as np

import pbgrid
from pbgrid.errors import ConvergenceError

# Factors count only while the residual is this many times above its floor.
ABOVE_FLOOR = 10.0
STALL = 1e-7      # the smallest residual relative to the first that a converging solve reaches


def fitted_order(hs, errors):
    """Slope of log(error) against log(h), least squares."""
    return np.polyfit(np.log(hs), np.log(errors), 1)[0]


def cycle_factors(pair, surface, h, cycles=16, floor=True, **options):
    """Residual ratios of successive V-cycles of `pbgrid.solve` on grid spacing h.

    The solve runs ``cycles`` V-cycles, past convergence, so the history reaches the
    round-off floor (its smallest value); only ratios whose newer residual is still
    `ABOVE_FLOOR` times above that floor are returned. A fixed fraction of the first
    residual is no yardstick: on corner-graded grids the floor grows like h^-4 (cells
    ~h^2), and near it the ratios climb to 1. With ``floor`` False (a solver too slow to
    reach the floor) all ratios are returned.
    """
    history = []
    try:
        pbgrid.solve(pair, surface, spacing=h, rtol=1e-16, maxiter=cycles,
                     callback=lambda it, r: history.append(r), **options)
    except ConvergenceError:
        pass                                   # expected: the target is below round-off
    hist = np.array(history)
    ratios = hist[1:] / hist[:-1]
    if not floor:
        return ratios
    # A solver that stalls early would leave only its good first factors above the floor it
    # stalls at; every case here reaches below 6e-9 of the first residual.
    assert hist.min() <= STALL * hist[0], f"the residual stalled above round-off: {hist}"
    keep = hist[1:] > ABOVE_FLOOR * hist.min()
    assert keep.sum() >= 3, f"too few cycles above the floor: {hist}"
    return ratios[keep]


ROOT = Path(__file__).resolve().parents[1]


def load_script(relative: str):
    """The module of a script of the repository (benchmarks/, examples/: no packages),
    loaded from its file; ``relative`` is its path from the repository's root."""
    path = ROOT / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module

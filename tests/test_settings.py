"""The numerics settings record: one frozen record that the modules read."""

import dataclasses
import json

import numpy as np
import pytest

import pbgrid
from pbgrid.grid.level import relaxation_windows
from pbgrid.settings import NUMERICS, Numerics


def test_record_is_frozen_serialisable_and_fingerprinted():
    with pytest.raises(dataclasses.FrozenInstanceError):
        NUMERICS.margin = 3.0
    record = json.loads(json.dumps(NUMERICS.as_dict()))
    assert Numerics(**record) == NUMERICS and record["version"] == NUMERICS.version
    assert len(NUMERICS.fingerprint) == 16
    assert dataclasses.replace(NUMERICS, end_sweeps=8).fingerprint != NUMERICS.fingerprint


def test_modules_read_their_constants_from_the_record(numerics):
    pair = pbgrid.PlatePair(2.0, 1.0)
    x = y = np.linspace(0.0, 4.0, 81)
    (i0, i1, j0, j1), _ = relaxation_windows(pair, x, y, 0.05)
    assert i1 - i0 == 2 * NUMERICS.end_window + 1
    numerics(end_window=3)
    (i0, i1, j0, j1), _ = relaxation_windows(pair, x, y, 0.05)
    assert i1 - i0 == 7

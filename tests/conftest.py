import dataclasses
import sys

import numpy as np
import pytest

from pbgrid.settings import NUMERICS, Numerics


@pytest.fixture(autouse=True)
def _raise_on_overflow():
    """Overflow or invalid floating-point operations fail the test instead of passing silently."""
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


@pytest.fixture
def numerics(monkeypatch):
    """Set numerics constants for one test, e.g. ``numerics(ghost_width=0.0)`` to compare a
    feature's effect with and without it: every pbgrid module reads its constants from
    its `NUMERICS` at call time, so each gets the changed record."""

    def change(**values):
        changed = dataclasses.replace(NUMERICS, **values)
        for name, module in list(sys.modules.items()):
            record = getattr(module, "NUMERICS", None)
            if name.startswith("pbgrid") and isinstance(record, Numerics):
                monkeypatch.setattr(module, "NUMERICS", changed)
        return changed

    return change

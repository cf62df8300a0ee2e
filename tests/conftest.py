import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _raise_on_overflow():
    """Overflow or invalid floating-point operations fail the test instead of passing silently."""
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)

"""The error estimate against tighter solves on the cost benchmark's sample.

benchmarks/bench_entries.py times compute_force on a seeded sample of a default table's
range; every sixth of its entries (seven constant potential, two thin and one thick
constant charge) is checked here at the default accuracy and floor: the true error,
against compute_force with accuracy and atol a fifth of the entry's estimate, is at most
twice the estimate. The reference's own estimate must be well below the entry's, or it
could not judge it.
"""


import pytest

import pbgrid

from measure import load_script


def bench():
    return load_script("benchmarks/bench_entries.py")


def test_reference_entries_are_the_benchmarks_ten():
    b = bench()
    entries = b.sample()
    picked = [e for e in entries if e["index"] % b.REFERENCE_EVERY == 0]
    kinds = [(e["kind"], e["thickness"] > 0) for e in picked]
    assert len(picked) == 10
    assert kinds.count(("potential", False)) == 7
    assert kinds.count(("charge", False)) == 2 and kinds.count(("charge", True)) == 1


@pytest.mark.slow
@pytest.mark.reference
@pytest.mark.parametrize("index", range(0, 60, 6))
def test_estimate_is_honest_against_tighter_solves(index):
    b = bench()
    pair, surface = b.inputs(b.sample()[index])
    f = pbgrid.compute_force(pair, surface)
    ref = pbgrid.compute_force(pair, surface, **b.reference_options(f.total, f.error_estimate))
    assert ref.error_estimate <= b.TIGHTER * f.error_estimate
    assert abs(f.total - ref.total) <= 2.0 * f.error_estimate

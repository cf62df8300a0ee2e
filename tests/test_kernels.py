"""Each numba kernel against its plain numpy twin, on random grids and on real levels."""

import numba
import numpy as np
import pytest

import pbgrid
from pbgrid._kernels import _reference as R
from pbgrid._kernels import stencil as K
from pbgrid._kernels import transfer as T
from pbgrid.grid import build_levels
from pbgrid.grid.level import dual_widths as _dual_widths
from pbgrid.grid.level import interpolation_weights as _interpolation_weights
from pbgrid.settings import NUMERICS


def random_level(seed, nxc=6, nyc=5):
    """Random stencil with cut-like zero patterns; nodes of a (2 nxc - 1) x (2 nyc - 1) grid."""
    rng = np.random.default_rng(seed)
    nx, ny = 2 * nxc - 1, 2 * nyc - 1
    active = (rng.random((nx, ny)) < 0.85).astype(np.uint8)
    active[0, :] = active[-1, :] = 0
    active[:, -1] = 0
    c = {}
    for name in ("cE", "cW", "cN", "cS"):
        a = rng.uniform(0.5, 5.0, (nx, ny))
        a[rng.random((nx, ny)) < 0.15] = 0.0      # cut arms
        c[name] = a
    # No coefficient towards an inactive neighbour; mid-plane row has no south arm.
    c["cE"][:-1][active[1:] == 0] = 0.0
    c["cW"][1:][active[:-1] == 0] = 0.0
    c["cN"][:, :-1][active[:, 1:] == 0] = 0.0
    c["cS"][:, 1:][active[:, :-1] == 0] = 0.0
    c["cS"][:, 0] = 0.0
    cC = sum(c.values()) + rng.uniform(0.1, 1.0, (nx, ny))
    b = rng.normal(size=(nx, ny))
    for a in list(c.values()) + [b]:
        a[active == 0] = 0.0
    u = rng.uniform(-2.0, 2.0, (nx, ny))
    f = rng.normal(size=(nx, ny))
    # A stretched tensor grid: random cell sizes between 0.5 and 1.5.
    x = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, nx - 1))])
    y = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, ny - 1))])
    return dict(c, cC=cC, b=b, active=active, x=x, y=y), u, f, (nxc, nyc)


def real_level(angle):
    lev = build_levels(pbgrid.PlatePair(2.0, 0.3, angle), 3.0, 0.125, margin=2.0)[0]
    rng = np.random.default_rng(1)
    u = np.where(lev.active != 0, rng.uniform(0, 3, lev.shape), lev.fixed)
    f = np.where(lev.active != 0, rng.normal(size=lev.shape), 0.0)
    st = dict(cE=lev.cE, cW=lev.cW, cN=lev.cN, cS=lev.cS, cC=lev.cC, b=lev.b,
              active=lev.active, x=lev.x, y=lev.y)
    return st, u, f, ((lev.shape[0] + 1) // 2, (lev.shape[1] + 1) // 2)


CASES = [("random", s) for s in range(4)] + [("plate", a) for a in (0.0, 37.0, 90.0)]


def make(case):
    kind, arg = case
    return random_level(arg) if kind == "random" else real_level(arg)


def args(st):
    return st["cE"], st["cW"], st["cN"], st["cS"], st["cC"], st["b"], st["active"]


@pytest.mark.parametrize("case", CASES)
def test_operator_and_residual(case):
    st, u, f, _ = make(case)
    out = np.empty_like(u)
    K.apply_operator(u, *args(st), out)
    np.testing.assert_allclose(out, R.apply_operator(u, *args(st)), rtol=1e-13, atol=1e-12)
    K.residual(u, f, *args(st), out)
    np.testing.assert_allclose(out, R.residual(u, f, *args(st)), rtol=1e-13, atol=1e-12)


def test_the_operators_sinh_is_libms_to_two_ulp():
    """The residual's sinh (series below |u| = 1, one exp above) against numpy's, which
    is libm's, from the smallest normal values to where both overflow."""
    from numba import njit

    sinh = njit(K._sinh.py_func)
    rng = np.random.default_rng(3)
    magnitude = np.concatenate([10.0 ** rng.uniform(-300, 2.85, 20000),
                                rng.uniform(0.0, 2.0, 20000), rng.uniform(2.0, 711.0, 5000),
                                [0.0, 1.0, 1 - 2**-53, 1 + 2**-52, 700.0, 709.9, 710.4, 711.0,
                                 np.inf]])
    u = magnitude * rng.choice([-1.0, 1.0], magnitude.size)
    got = np.array([sinh(x) for x in u])
    with np.errstate(over="ignore"):
        want = np.sinh(u)
    assert np.array_equal(np.signbit(got), np.signbit(want))
    finite = np.isfinite(want)
    assert np.array_equal(got[~finite], want[~finite])      # overflow where libm's does
    ulps = np.abs(got[finite] - want[finite]) / np.spacing(np.abs(want[finite]))
    assert np.max(ulps[want[finite] != 0]) <= 2.0
    assert sinh(-0.0) == 0.0 and np.signbit(sinh(-0.0))
    assert np.isnan(sinh(np.nan))


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("omega,window", [(1.0, None), (1.6, None), (1.0, (2, 7, 1, 5))])
def test_smooth(case, omega, window):
    st, u, f, _ = make(case)
    window = window or (0, 10**9, 0, 10**9)
    expected = R.smooth(u, f, *args(st), 3, omega, 0.5, *window)
    got = u.copy()
    K.smooth(got, f, *args(st), 3, omega, 0.5, *window)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert not np.array_equal(got, u)


def transfer_arrays(st):
    x, y = st["x"], st["y"]
    return (_interpolation_weights(x), _interpolation_weights(y), _dual_widths(x),
            _dual_widths(y), _dual_widths(x[::2]), _dual_widths(y[::2]))


@pytest.mark.parametrize("case", CASES)
def test_transfers(case):
    st, u, f, (nxc, nyc) = make(case)
    cE, cW, cN, cS, _, _, active = args(st)
    wx, wy, vx, vy, vxc, vyc = transfer_arrays(st)
    rng = np.random.default_rng(7)
    ec = rng.normal(size=(nxc, nyc))
    got = u.copy()
    T.prolong_add(ec, cE, cW, cN, cS, active, wx, wy, got)
    np.testing.assert_allclose(got, R.prolong_add(ec, cE, cW, cN, cS, active, wx, wy, u),
                               atol=1e-14)

    rf = np.where(active != 0, f, 0.0)
    rc = np.empty((nxc, nyc))
    T.restrict(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc)
    expected = R.restrict(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc)
    np.testing.assert_allclose(rc, expected, atol=1e-13)
    T.restrict_scatter(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc)
    np.testing.assert_allclose(rc, expected, atol=1e-13)

    uc = np.empty((nxc, nyc))
    T.inject(u, uc)
    np.testing.assert_array_equal(uc, R.inject(u))
    uf = np.empty_like(u)
    T.interpolate(ec, wx, wy, uf)
    np.testing.assert_allclose(uf, R.interpolate(ec, st["x"], st["y"]), atol=1e-13)

    h = 0.3
    assert K.norm2(f, active, h) == pytest.approx(R.norm2(f, active, h), rel=1e-13)


@pytest.mark.parametrize("case", [("random", 1), ("plate", 30.0)])
def test_restriction_is_transpose_of_prolongation(case):
    """<R r, e> over coarse dual cells = <r, P e> over fine dual cells."""
    st, u, f, (nxc, nyc) = make(case)
    cE, cW, cN, cS, _, _, active = args(st)
    wx, wy, vx, vy, vxc, vyc = transfer_arrays(st)
    rng = np.random.default_rng(3)
    rf = np.where(active != 0, rng.normal(size=u.shape), 0.0)
    ec = rng.normal(size=(nxc, nyc))
    rc = np.empty((nxc, nyc))
    T.restrict(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, rc)
    pe = np.zeros_like(u)
    T.prolong_add(ec, cE, cW, cN, cS, active, wx, wy, pe)
    assert np.sum(np.outer(vxc, vyc) * rc * ec) == pytest.approx(
        np.sum(np.outer(vx, vy) * rf * pe), rel=1e-12)


def test_uniform_restriction_is_full_weighting():
    """On a uniform grid away from plates the restriction is [1 2 1; 2 4 2; 1 2 1] / 16,
    and on the mid-plane row the mirror row counts twice."""
    n = 9
    x = np.arange(n, dtype=float)
    one = np.ones((n, n))
    active = np.ones((n, n), dtype=np.uint8)
    active[0, :] = active[-1, :] = 0
    active[:, -1] = 0
    w = _interpolation_weights(x)
    v = _dual_widths(x)
    vc = _dual_widths(x[::2])

    def restrict_spike(i, j):
        rf = np.zeros((n, n))
        rf[i, j] = 16.0
        rc = np.empty((5, 5))
        T.restrict(rf, one, one, one, one, active, w, w, v, v, vc, vc, rc)
        return rc

    assert restrict_spike(4, 4)[2, 2] == pytest.approx(4.0)        # centre 4/16
    assert restrict_spike(5, 4)[2, 2] == pytest.approx(2.0)        # edge 2/16
    assert restrict_spike(5, 5)[2, 2] == pytest.approx(1.0)        # corner 1/16
    assert restrict_spike(4, 1)[2, 0] == pytest.approx(4.0)        # mirror: twice 2/16
    assert restrict_spike(4, 0)[2, 0] == pytest.approx(4.0)


@pytest.mark.parametrize("case", CASES)
def test_parallel_smooth_matches_serial(case):
    st, u, f, _ = make(case)
    expected = R.smooth(u, f, *args(st), 3, 1.3, 0.5, 0, 10**9, 0, 10**9)
    got = u.copy()
    K.smooth_parallel(got, f, *args(st), 3, 1.3, 0.5)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_linear_part(case):
    st, u, f, _ = make(case)
    out = np.empty_like(u)
    K.apply_linear(u, st["cE"], st["cW"], st["cN"], st["cS"], st["cC"], st["active"], out)
    expected = R.apply_linear(u, st["cE"], st["cW"], st["cN"], st["cS"], st["cC"], st["active"])
    np.testing.assert_allclose(out, expected, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_serial_and_parallel_drivers_agree(case):
    """Each threaded driver and its serial twin give the same bits (rows of one pass are
    independent, and each row is computed the same way)."""
    st, u, f, (nxc, nyc) = make(case)
    stencil = args(st)

    for parallel, serial in ((K.apply_operator, K.apply_operator_serial),
                             (K.residual, K.residual_serial)):
        a, b = np.zeros_like(u), np.ones_like(u)
        extra = () if parallel is K.apply_operator else (f,)
        parallel(u, *extra, *stencil, a)
        serial(u, *extra, *stencil, b)
        np.testing.assert_array_equal(a, b)
    a, b = u.copy(), u.copy()
    K.smooth_parallel(a, f, *stencil, 3, 1.3, 0.5)
    K.smooth(b, f, *stencil, 3, 1.3, 0.5, 0, 10**9, 0, 10**9)
    np.testing.assert_array_equal(a, b)
    a, b = u.copy(), u.copy()
    K.smooth_lines_serial(b, f, *stencil, 2, 0.5, *[np.empty_like(u) for _ in range(2)])
    for threads in (1, 2, 3, 8):     # blocks of rows, one per thread
        a = u.copy()
        K.smooth_lines(a, f, *stencil, 2, 0.5, *[np.empty_like(u) for _ in range(2)], threads)
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, u)
    cE, cW, cN, cS, _, _, active = stencil
    wx, wy, vx, vy, vxc, vyc = transfer_arrays(st)
    ec = np.random.default_rng(2).normal(size=(nxc, nyc))
    a, b = u.copy(), u.copy()
    T.prolong_add(ec, cE, cW, cN, cS, active, wx, wy, a)
    T.prolong_add_serial(ec, cE, cW, cN, cS, active, wx, wy, b)
    np.testing.assert_array_equal(a, b)
    rf = np.where(active != 0, f, 0.0)
    a, b = np.empty((nxc, nyc)), np.empty((nxc, nyc))
    T.restrict(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, a)
    T.restrict_serial(rf, cE, cW, cN, cS, active, wx, wy, vx, vy, vxc, vyc, b)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("case", CASES)
def test_line_smoother(case):
    st, u, f, _ = make(case)
    expected = R.smooth_lines(u, f, *args(st), 2, 0.5)
    got = u.copy()
    scratch = [np.empty_like(u) for _ in range(2)]
    K.smooth_lines(got, f, *args(st), 2, 0.5, *scratch, 2)
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11)
    assert not np.array_equal(got, u)


@pytest.fixture(scope="module")
def charge_level():
    """The finest level of an inclined constant-charge plate (with extra couplings)."""
    pair = pbgrid.PlatePair(2.0, 0.5, 40.0)
    lev = build_levels(pair, 1.5, 1 / 8, margin=2.0, charge=3.0)[0]
    assert lev.couplings is not None and lev.couplings.rows.size > 10
    return lev


@pytest.mark.parametrize("pair", [pbgrid.PlatePair(2.0, 0.5, 40.0),
                                  pbgrid.PlatePair(2.0, 0.5, 60.0, thickness=0.2)],
                         ids=["thin 40 deg", "thick 60 deg"])
def test_tangential_weights_match_reference(pair):
    from pbgrid._kernels import fit as F
    lev = build_levels(pair, 1.5, 1 / 8, margin=2.0, charge=3.0)[0]
    a = lev.charge.arms
    args = (lev.x, lev.y, lev.active, a.i, a.j, a.bx, a.by, a.nx, a.ny, a.length,
            NUMERICS.fit_min, NUMERICS.fit_pivot)
    # Every other column inactive: fits with too few nodes are rejected too.
    sparse_active = lev.active.copy()
    sparse_active[::2, :] = 0
    for active in (lev.active, sparse_active):
        args = (lev.x, lev.y, active) + args[3:]
        weights, ok = np.empty((a.i.size, 25)), np.empty(a.i.size, dtype=bool)
        F.tangential_weights(*args, weights, ok)
        expected, expected_ok = R.tangential_weights(*args)
        np.testing.assert_array_equal(ok, expected_ok)
        assert ok.sum() > 10
        np.testing.assert_allclose(weights, expected, rtol=1e-9, atol=1e-9)
    assert (~ok).sum() > 0 and not weights[~ok].any()


def test_row_values_match_reference(charge_level):
    lev = charge_level
    u = np.random.default_rng(4).uniform(0.0, 2.0, lev.shape)
    c = lev.couplings
    got = np.empty(c.rows.size)
    K.row_values(u, c.matrix.indptr, c.matrix.indices, c.matrix.data, c.c0, got)
    np.testing.assert_allclose(got, R.row_values(u, c.matrix, c.c0), rtol=1e-13, atol=1e-13)
    assert np.abs(got).max() > 0.0


def test_relax_rows_matches_reference(charge_level):
    lev = charge_level
    rng = np.random.default_rng(3)
    u = np.where(lev.active != 0, rng.uniform(0.0, 2.0, lev.shape), lev.fixed)
    f = np.where(lev.active != 0, rng.normal(size=lev.shape), 0.0)
    c = lev.couplings
    expected = R.relax_rows(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, lev.active, c.rows,
                            c.matrix, c.c0, 2, 1.0)
    got = u.copy()
    K.relax_rows(got, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, c.rows,
                 c.matrix.indptr, c.matrix.indices, c.matrix.data, c.c0, 2, 1.0)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert not np.allclose(got, u)


def test_weight_sums_match_reference(charge_level):
    lev = charge_level
    ii, jj = np.nonzero(lev.active != 0)
    got = np.zeros(ii.size)
    T.weight_sums_at(lev.cE, lev.cW, lev.cN, lev.cS, lev.active, lev.wx, lev.wy, ii, jj, got)
    expected = R.weight_sums_at(lev.cE, lev.cW, lev.cN, lev.cS, lev.active, lev.wx, lev.wy,
                                ii, jj)
    np.testing.assert_allclose(got, expected, rtol=1e-14)
    # Weights are dropped only next to the plate (or the outer boundary).
    assert (got < 1.0 - 1e-12).sum() < 0.2 * got.size


def test_acceleration_kernels_match_reference():
    from pbgrid._kernels import accel as A
    rng = np.random.default_rng(11)
    nx, ny, depth = 37, 23, 3
    r = rng.standard_normal((nx, ny))
    past_r = rng.standard_normal((depth, nx, ny))
    past_u = rng.standard_normal((depth, nx, ny))
    u = rng.standard_normal((nx, ny))
    for slots in ([2, 0], [1], [0, 2, 1]):
        slots = np.array(slots, dtype=np.int64)
        k = slots.size
        partial = np.empty((nx, depth * depth + depth))
        A.gram_rows(r, past_r, slots, partial)
        sums = partial[:, :k * k + k].sum(axis=0)
        g, rhs = R.gram(r, past_r, slots)
        np.testing.assert_allclose(sums[:k * k].reshape(k, k), g, rtol=1e-12)
        np.testing.assert_allclose(sums[k * k:], rhs, rtol=1e-12)
        beta = rng.standard_normal(k)
        out = np.empty((nx, ny))
        A.combine(u, past_u, slots, beta, out)
        np.testing.assert_allclose(out, R.combine(u, past_u, slots, beta), rtol=1e-12,
                                   atol=1e-14)


def test_compiled_kernels_are_keyed_on_every_kernel_module(tmp_path):
    """numba keys a cached function on its own file only; pbgrid's functions are keyed on
    the kernel modules as well, so that a kernel holding a compiled copy of one in another
    module (pairs.py holds lookup) is recompiled when that module changes."""
    import os

    from pbgrid._kernels import _config, lookup, pairs

    for function in (lookup.lookup, pairs.pair_forces):
        locator = function._cache._impl.locator
        assert isinstance(locator, _config.STAMPED_LOCATORS)
        assert locator.get_source_stamp()[1] == _config.kernel_stamps()
    # Not pbgrid's: numba's own locators.
    assert all(cls.from_function(lookup.lookup.py_func, str(tmp_path / "user.py")) is None
               for cls in _config.STAMPED_LOCATORS)
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    before = _config.kernel_stamps(tmp_path)
    os.utime(tmp_path / "b.py", ns=(0, 10**9))
    assert _config.kernel_stamps(tmp_path) != before and len(before) == 2


def test_threaded_drivers_only_with_more_than_one_thread():
    """Large grids take the threaded drivers only when numba has more than one thread;
    on one thread the serial twins (the same bits, by the test above) are faster."""
    from pbgrid._kernels._config import PARALLEL_NODES, threaded

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        assert not threaded(10 * PARALLEL_NODES)
        if numba.config.NUMBA_NUM_THREADS > 1:
            numba.set_num_threads(2)
            assert threaded(PARALLEL_NODES) and not threaded(PARALLEL_NODES - 1)
    finally:
        numba.set_num_threads(before)

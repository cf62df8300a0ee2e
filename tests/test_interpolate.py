"""Force-table lookups: exactness, the numpy twin, scipy, out-of-range policies, files."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

import pbgrid
from pbgrid import gallery
from pbgrid._kernels import _lookup_reference as R
from pbgrid._kernels import lookup as K
from pbgrid.interpolate import POLICIES, ForceTable, InterpolationRule, default_rule, load_table

from tablefile import write_table

AXES = {"length": np.array([2.0, 5.0, 10.0, 20.0, 50.0]),
        "gap": np.array([0.1, 0.3, 1.0, 2.0, 4.0, 10.0]),
        "angle": np.array([0.0, 30.0, 90.0, 180.0]),
        "potential": np.array([1.0, 4.0, 8.0])}
THICK = dict(AXES, thickness=np.array([0.0, 0.5, 1.0]))
PARAMS = ("length", "gap", "angle", "potential", "thickness")


def smooth_data(axes, seed=0):
    """Positive forces, Maxwell shares in (0, 1) and lines of action, smooth but not
    polynomial in the interpolation variables."""
    rng = np.random.default_rng(seed)
    grids = np.meshgrid(*axes.values(), indexing="ij")
    g = dict(zip(axes, grids))
    L, D = g["length"], g["gap"]
    theta = g.get("angle", 0.0)
    u = g.get("potential", g.get("charge", 4.0))
    F = (L * 64 * np.tanh(u / 4) ** 2 * np.exp(-D) / (1 + np.radians(theta) * L / 3)
         * (1 + 0.05 * rng.standard_normal(L.shape)))
    share = 0.1 + 0.3 * np.sin(np.radians(theta) / 2) + 0.01 * rng.random(L.shape)
    xc = L * (0.5 - 0.3 * np.sin(np.radians(theta) / 2)) + 0.01 * rng.standard_normal(L.shape)
    return {"F_total": F, "F_maxwell": share * F, "x_center": xc}


def table(axes=AXES, data=None, rule=None, surface="potential", fixed=None):
    if fixed is None:
        fixed = {} if "thickness" in axes else {"thickness": 0.0}
    return ForceTable(axes, data or smooth_data(axes), surface, fixed=fixed, rule=rule)


def random_points(axes, n, rng, margin=0.0):
    """Random points inside (or, with margin > 0, partly outside) each axis."""
    out = {}
    for name, nodes in axes.items():
        lo, hi = nodes[0], nodes[-1]
        span = hi - lo
        out[name] = rng.uniform(lo - margin * span, hi + margin * span, n)
    return out


def expected_at_nodes(t, data):
    F = data["F_total"]
    grids = np.meshgrid(*t.axes.values(), indexing="ij")
    g = dict(zip(t.axes, grids))
    alpha = np.radians(g["angle"]) / 2
    thick = g.get("thickness", t.fixed.get("thickness", 0.0))
    centroid = 0.5 * (g["length"] * np.cos(alpha) - thick * np.sin(alpha))
    return {"total": F, "maxwell": data["F_maxwell"], "osmotic": F - data["F_maxwell"],
            "x_center": data["x_center"], "moment": (data["x_center"] - centroid) * F}


def at_grid(t):
    grids = np.meshgrid(*t.axes.values(), indexing="ij")
    return t.force(**dict(zip(t.axes, grids)))


# ---------------------------------------------------------------- exactness
@pytest.mark.parametrize("axes", [AXES, THICK], ids=["4 axes", "5 axes"])
def test_exact_at_nodes(axes):
    data = smooth_data(axes)
    t = table(axes, data)
    got = at_grid(t)
    # The moment (x_center - centroid) F cancels: compare it on the scale of F L.
    scale = np.abs(data["F_total"]).max() * 50.0
    for name, want in expected_at_nodes(t, data).items():
        np.testing.assert_allclose(getattr(got, name), want, rtol=1e-12,
                                   atol=1e-14 * scale if name == "moment" else 1e-12,
                                   err_msg=name)
    assert np.all(got.status == K.OK)


def coordinate(x, kind, scale=1.0):
    return {"linear": lambda: x, "log": lambda: np.log(x), "reciprocal": lambda: 1 / x,
            "asinh": lambda: np.arcsinh(x / scale)}[kind]()


def quadratic_table(axes, rule, rng, quadratic):
    """Data whose three quantities are sums of products of polynomials in the
    interpolation coordinates, a polynomial each rule must reproduce everywhere: per
    axis ``quadratic[k]`` 0 linear, 1 quadratic, 2 cubic."""
    X = {}
    for name, kind, width in zip(axes, rule.transforms, rule.scales):
        X[name] = coordinate(axes[name], kind, width)
    # Coefficients on the scale of each coordinate, so that sinh(q0) stays finite.
    size = np.array([np.abs(Xk).max() for Xk in X.values()])
    coef = rng.uniform(-0.5, 0.5, size=(3, len(axes), 4)) / size[None, :, None] ** np.arange(4)
    pair = rng.uniform(-0.2, 0.2, size=3) / (size[0] * size[1])

    def quantity(q, grid):
        total = 0.2 + pair[q] * grid[0] * grid[1]
        for k, Xk in enumerate(grid):
            # The Maxwell share q1 is multilinear whatever the orders.
            degree = 1 if q == 1 else 1 + quadratic[k]
            for power in range(1, degree + 1):
                total = total + coef[q, k, power] * Xk ** power
        return total

    grids = np.meshgrid(*X.values(), indexing="ij")
    q0 = 5.0 + quantity(0, grids)
    scale = rule.force_scale
    F = scale * np.sinh(q0)
    L = np.meshgrid(*axes.values(), indexing="ij")[0]
    data = {"F_total": F, "F_maxwell": quantity(1, grids) * F,
            "x_center": quantity(2, grids) * L}

    def exact(points):
        Xp = []
        for name, kind, width in zip(axes, rule.transforms, rule.scales):
            Xp.append(coordinate(points[name], kind, width))
        F = scale * np.sinh(5.0 + quantity(0, Xp))
        return F, quantity(1, Xp) * F, quantity(2, Xp) * points["length"]

    return data, exact


@pytest.mark.parametrize("orders,quadratic,cubic", [
    ((1, 1, 1, 1), (0, 0, 0, 0), "spline"),
    # The spline is exact on cubics (on quadratics along the 3-node potential axis).
    ((3, 3, 3, 3), (2, 2, 2, 1), "spline"),
    ((3, 1, 3, 1), (2, 0, 2, 0), "spline"),
    ((3, 3, 3, 3), (1, 1, 1, 1), "hermite"),    # the Hermite rule on quadratics
    ((3, 1, 3, 1), (1, 0, 1, 0), "hermite")])
def test_exact_on_data_polynomial_in_the_interpolation_variables(orders, quadratic, cubic):
    rng = np.random.default_rng(1)
    rule = InterpolationRule(tuple(AXES), ("log", "linear", "asinh", "reciprocal"),
                             orders, scales=(1.0, 1.0, 3.0, 1.0), force_scale=1e-3,
                             cubic=cubic)
    data, exact = quadratic_table(AXES, rule, rng, quadratic)
    t = table(AXES, data, rule)
    points = random_points(AXES, 200, rng)
    got = t.force(**points)
    F, Fm, xc = exact(points)
    np.testing.assert_allclose(got.total, F, rtol=1e-11)
    np.testing.assert_allclose(got.maxwell, Fm, rtol=1e-10, atol=1e-12 * np.abs(F).max())
    np.testing.assert_allclose(got.x_center, xc, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("cubic, want", [("spline", 4.0), ("hermite", 3.0)])
def test_cubic_beats_linear_on_smooth_data(cubic, want):
    """The spline converges at fourth order, the Hermite weights of rule version 1 at
    third and linear at second: halving the cells of a smooth 1D function cuts the error
    by about 16, 8 and 4 (a check of the weights' order)."""
    rng = np.random.default_rng(2)
    errors = {1: [], 3: []}
    for n in (9, 17, 33):
        nodes = np.linspace(1.0, 3.0, n)
        for order in (1, 3):
            rule = InterpolationRule(("gap",), ("linear",), (order,), force_scale=1.0,
                                     cubic=cubic)
            F = np.sinh(np.cos(nodes) + 2.0)
            t = ForceTable({"gap": nodes}, {"F_total": F, "F_maxwell": 0 * F,
                                            "x_center": 0 * F + 1.0},
                           "potential", fixed={"length": 2.0, "angle": 0.0, "potential": 1.0},
                           rule=rule)
            x = rng.uniform(1.0, 3.0, 400)
            got = t.force(gap=x).total
            errors[order].append(np.max(np.abs(np.arcsinh(got) - (np.cos(x) + 2.0))))
    for order, slope in ((1, 2.0), (3, want)):
        slopes = np.log2(np.array(errors[order][:-1]) / np.array(errors[order][1:]))
        assert slopes == pytest.approx([slope, slope], abs=0.3), (order, errors[order])


# ---------------------------------------------------------------- twins


def test_the_default_rule_is_log_like_through_the_floor():
    """A force decaying as exp(-gap) through the table's floor, on the charge table's
    gap nodes (16, ratio 1.36): the default force scale, two decades below atol, keeps
    q0 = asinh(F / a) linear in the gap there, where a scale equal to atol (the rule
    before) put the bend of asinh at the floor and missed the force by about 10 %."""
    atol = 1e-4
    nodes = np.geomspace(0.1, 10.0, 16)

    def force(D):
        return 0.5 * atol * np.exp(10.0 - D)            # atol / 2 at the largest gap

    gaps = np.linspace(2.0, 10.0, 2001)
    errors = {}
    for name, scale in (("default", None), ("at the floor", atol)):
        rule = default_rule(("gap",), atol)
        assert rule.force_scale == pytest.approx(atol / 100)
        if scale is not None:
            rule = dataclasses.replace(rule, force_scale=scale)
        F = force(nodes)
        t = ForceTable({"gap": nodes}, {"F_total": F, "F_maxwell": 0.1 * F,
                                        "x_center": 0 * F + 1.0},
                       "potential", fixed={"length": 2.0, "angle": 0.0, "potential": 1.0,
                                           "thickness": 0.0}, rule=rule)
        errors[name] = np.max(np.abs(t.force(gap=gaps).total / force(gaps) - 1))
    assert errors["default"] < 1e-4, errors
    assert errors["at the floor"] > 0.05, errors
# Each shape has its own path in the kernel (the general loop for 2 and 5 axes, the 4-axis
# sums and their 3-axis variant); the twin has one.
SHAPES = {"5 axes": (THICK, {}), "4 axes": (AXES, {"thickness": 0.0}),
          "3 axes": ({k: AXES[k] for k in ("length", "gap", "angle")},
                     {"potential": 4.0, "thickness": 0.0}),
          "2 axes": ({k: AXES[k] for k in ("length", "gap")},
                     {"angle": 30.0, "potential": 4.0, "thickness": 0.0})}


@pytest.mark.parametrize("shape", list(SHAPES))
@pytest.mark.parametrize("cubic", ["spline", "hermite"])
@pytest.mark.parametrize("policy", ["clip", "nan", "extrapolate"])
def test_kernel_matches_numpy_twin(policy, cubic, shape):
    rng = np.random.default_rng(3)
    axes, fixed = SHAPES[shape]
    rule = dataclasses.replace(default_rule(tuple(axes), nodes=axes), cubic=cubic)
    t = table(axes, rule=rule, fixed=fixed)
    points = random_points(axes, 60, rng, margin=0.15)
    codes = t.policy_codes(policy)
    out = np.empty(K.NOUT)
    seen = set()
    for i in range(60):
        q = np.array([points[p][i] if p in points else fixed[p] for p in PARAMS])
        q[3] *= -1 if i % 2 else 1  # sign symmetry
        status = K.lookup(q, out, codes, *t.arrays)
        want, want_status = R.lookup(q, codes, t.arrays)
        assert status == want_status
        seen.add(status)
        np.testing.assert_allclose(out, want, rtol=1e-9, atol=1e-12)
    assert K.OK in seen and len(seen) > 1


def test_linear_rule_matches_scipy():
    rng = np.random.default_rng(4)
    rule = InterpolationRule(tuple(AXES), ("linear",) * 4, (1,) * 4, force_scale=1e-2)
    data = smooth_data(AXES)
    t = table(AXES, data, rule)
    q0 = np.arcsinh(data["F_total"] / 1e-2)
    rgi = RegularGridInterpolator(tuple(AXES.values()), q0)
    points = random_points(AXES, 300, rng)
    got = t.force(**points).total
    want = 1e-2 * np.sinh(rgi(np.column_stack(list(points.values()))))
    np.testing.assert_allclose(got, want, rtol=1e-12)


@pytest.mark.slow
def test_user_njit_loop_equals_table_force():
    from numba import njit

    @njit
    def dem_loop(queries, policy, nodes, coords, cells, axes, constants, values, pressure,
                 rows):
        out = np.empty((queries.shape[0], 5))
        row = np.empty(5)
        for i in range(queries.shape[0]):
            K.lookup(queries[i], row, policy, nodes, coords, cells, axes, constants,
                     values, pressure, rows)
            out[i] = row
        return out

    rng = np.random.default_rng(5)
    t = table()
    points = random_points(AXES, 100, rng)
    points["thickness"] = np.zeros(100)
    queries = np.column_stack([points[p] for p in PARAMS])
    got = dem_loop(queries, t.policy_codes("raise"), *t.arrays)
    want = t.force(**{k: v for k, v in points.items() if k != "thickness"})
    for k, name in enumerate(("total", "osmotic", "maxwell", "x_center", "moment")):
        np.testing.assert_array_equal(got[:, k], getattr(want, name))


def test_threaded_lookups_equal_the_serial_kernel():
    """Blocks of queries on numba's threads give each query's bits of the serial kernel,
    whatever the number of blocks; ``table.force`` takes that path for many queries."""
    from pbgrid import interpolate

    rng = np.random.default_rng(11)
    t = table()
    n = 2 * interpolate.THREADED_QUERIES + 7
    points = random_points(AXES, n, rng)
    points["gap"][:50] *= 3.0          # some beyond the largest gap, extrapolated
    columns = [points[p] if p in points else np.zeros(1) for p in PARAMS]
    policy = t.policy_codes("extrapolate")
    outs = []
    for blocks in (1, 3):
        out, status = np.empty((n, K.NOUT)), np.empty(n, dtype=np.int8)
        if blocks == 1:
            K.lookup_many(*columns, out, status, np.empty(K.NPARAM), np.empty(K.NOUT),
                          policy, *t.arrays)
        else:
            K.lookup_many_threaded(*columns, out, status, np.empty((3, K.NPARAM)),
                                   np.empty((3, K.NOUT)), policy, *t.arrays)
        outs.append((out, status))
    np.testing.assert_array_equal(outs[0][0], outs[1][0])
    np.testing.assert_array_equal(outs[0][1], outs[1][1])
    assert (outs[0][1] == K.EXTRAPOLATED).sum() >= 1
    got = t.force(**points, out_of_range="extrapolate")
    np.testing.assert_array_equal(got.total, outs[0][0][:, K.F_TOTAL])
    np.testing.assert_array_equal(got.status, outs[0][1])


def test_lookups_compile_once_whatever_the_arguments_and_the_rule(monkeypatch):
    """Scalars and arrays mixed, read-only, strided or 2D queries, tables of either cubic
    rule, and a direct call of the kernel with plain arrays all share one compiled
    specialisation of `lookup_many` (each new one costs about half a minute): every array
    it is handed is writeable and C-contiguous."""
    import numba

    from pbgrid import interpolate

    handed = []
    real = interpolate._lookup_many

    def spy(flat, out, status, policy, arrays):
        handed.extend(numba.typeof(a) for a in (*flat, out, status, policy, *arrays))
        return real(flat, out, status, policy, arrays)

    monkeypatch.setattr(interpolate, "_lookup_many", spy)
    spline = table()
    hermite = table(rule=dataclasses.replace(default_rule(tuple(AXES), nodes=AXES),
                                             cubic="hermite"))
    spline.force(length=3.0, gap=0.5, angle=10.0, potential=2.0)
    compiled = len(K.lookup_many.signatures)
    frozen = np.full(7, 3.0)
    frozen.flags.writeable = False
    strided = np.linspace(0.2, 3.0, 14)[::2]
    for t in (spline, hermite):
        t.force(length=np.full(7, 3.0), gap=0.5, angle=10.0, potential=2.0)
        t.force(length=frozen, gap=strided, angle=np.full(7, 10.0), potential=frozen,
                thickness=np.zeros(7))
        t.force(length=3.0, gap=strided.reshape(7, 1), angle=np.full((1, 3), 5.0),
                potential=np.broadcast_to(2.0, (7, 3)))
    columns = [np.full(3, 3.0), np.full(3, 0.5), np.zeros(1), np.full(1, 2.0), np.zeros(1)]
    K.lookup_many(*columns, np.empty((3, K.NOUT)), np.empty(3, dtype=np.int8),
                  np.empty(K.NPARAM), np.empty(K.NOUT), spline.policy_codes("raise"),
                  *hermite.arrays)
    assert len(K.lookup_many.signatures) == compiled
    assert len(handed) == 7 * 16          # seven calls, sixteen arrays each
    assert all(t.layout == "C" and t.mutable for t in handed), set(handed)


# ---------------------------------------------------------------- out of range
def inside(axes):
    """A point in the middle of every axis."""
    return {k: float(np.sqrt(v[0] * v[-1]) if v[0] > 0 else 0.5 * (v[0] + v[-1]))
            for k, v in axes.items()}


@pytest.mark.parametrize("axis", PARAMS)
@pytest.mark.parametrize("side", ["below", "above"])
def test_raise_names_axis_value_and_range(axis, side):
    t = table(THICK)
    point = inside(THICK)
    nodes = THICK[axis]
    if axis == "angle" and side == "above" or axis == "thickness" and side == "below":
        pytest.skip("outside the physical domain, a plain ValueError (tested below)")
    point[axis] = nodes[0] * 0.5 if side == "below" else nodes[-1] * 1.5
    if axis == "angle":
        t = table(dict(THICK, angle=np.array([10.0, 30.0, 90.0])))
        point["angle"] = 5.0
    with pytest.raises(ValueError, match=rf"{axis} = {point[axis]:g} is outside the "
                                         rf"table's range .* out_of_range="):
        t.force(**point)


@pytest.mark.parametrize("axis", PARAMS)
def test_clip_and_nan_on_every_axis(axis):
    axes = dict(THICK, angle=np.array([10.0, 30.0, 90.0]))
    t = table(axes)
    point = inside(axes)
    for side, value, edge in (("below", axes[axis][0] * 0.5, axes[axis][0]),
                              ("above", axes[axis][-1] * 1.5, axes[axis][-1])):
        if axis == "angle" and side == "above":
            value = 120.0
        if axis == "thickness" and side == "below":
            axes_t = dict(axes, thickness=np.array([0.2, 0.5, 1.0]))
            t2, value, edge = table(axes_t), 0.1, 0.2
        else:
            t2 = t
        q = dict(point, **{axis: value})
        at_edge = t2.force(**dict(point, **{axis: edge}))
        clipped = t2.force(**q, out_of_range={axis: "clip"})
        assert clipped.status == K.CLIPPED
        assert clipped.total == at_edge.total and clipped.moment == at_edge.moment
        nan = t2.force(**q, out_of_range="nan")
        assert nan.status == K.NAN_POLICY and math.isnan(nan.total)
        with pytest.raises(ValueError, match=axis):
            t2.force(**q, out_of_range={a: "clip" for a in PARAMS if a != axis})


@pytest.mark.parametrize("axis", PARAMS)
def test_extrapolate_only_where_there_is_physics(axis):
    axes = dict(THICK, angle=np.array([10.0, 30.0, 90.0]), thickness=np.array([0.2, 1.0]))
    t = table(axes)
    point = inside(axes)
    for side, value in (("below", axes[axis][0] * 0.5), ("above", axes[axis][-1] * 1.5)):
        q = dict(point, **{axis: value})
        if side == "above" and axis in ("gap", "length"):
            got = t.force(**q, out_of_range="extrapolate")
            assert got.status == K.EXTRAPOLATED and got.total > 0
        else:
            with pytest.raises(ValueError, match="no physical model"):
                t.force(**q, out_of_range="extrapolate")


@pytest.mark.parametrize("c", [0.0, 0.3, 0.5])
def test_extrapolation_beyond_gap_is_screened_decay(c):
    """Data F = A(L, theta, u) D^-c exp(-D): the exponent c comes back from the last gap
    cell and the force, its Maxwell share and line of action continue beyond it."""
    axes = dict(AXES, gap=np.array([0.5, 2.0, 5.0, 8.0, 10.0]))
    data = smooth_data(axes)
    D = np.meshgrid(*axes.values(), indexing="ij")[1]
    # smooth_data is A exp(-D) with noise per node: take A from one gap for all.
    amplitude = (data["F_total"] * np.exp(D))[:, :1]
    F = amplitude * D ** -c * np.exp(-D)
    data = {"F_total": F, "F_maxwell": data["F_maxwell"] / data["F_total"] * F,
            "x_center": data["x_center"]}
    t = table(axes, data)
    point = dict(inside(axes), gap=10.0)
    edge = t.force(**point)
    for gap in (11.0, 15.0, 30.0):
        got = t.force(**dict(point, gap=gap), out_of_range="extrapolate")
        want = edge.total * (10.0 / gap) ** c * math.exp(-(gap - 10.0))
        assert got.total == pytest.approx(want, rel=2e-3 if c else 1e-12)
        assert got.maxwell / got.total == pytest.approx(edge.maxwell / edge.total, rel=1e-12)
        assert got.x_center == pytest.approx(edge.x_center, rel=1e-12)


def test_extrapolation_beyond_length_is_the_parallel_plate_limit():
    """At angle 0 the added length carries the exact 1D pressure (from the table's
    pressure grid, within 1e-6 of it below gap 5), the Maxwell part stays at its end
    value, and a centred line of action stays centred."""
    axes = dict(AXES)
    data = smooth_data(axes)
    L = np.meshgrid(*axes.values(), indexing="ij")[0]
    data["x_center"] = 0.5 * L
    t = table(axes, data)
    for D, u in ((0.3, 4.0), (1.0, 8.0), (4.0, 1.0)):
        edge = t.force(length=50.0, gap=D, angle=0.0, potential=u)
        P = gallery.parallel_plates_pressure(D, u)
        for L in (80.0, 500.0):
            got = t.force(length=L, gap=D, angle=0.0, potential=u, out_of_range="extrapolate")
            assert got.total == pytest.approx(edge.total + (L - 50.0) * P, rel=1e-6)
            assert got.maxwell == pytest.approx(edge.maxwell, rel=1e-12)
            assert got.x_center == pytest.approx(L / 2, rel=1e-9)
            assert got.moment == pytest.approx(0.0, abs=1e-9 * got.total * L)


def test_extrapolation_beyond_length_saturates_for_inclined_plates():
    t = table()
    edge = t.force(length=50.0, gap=1.0, angle=90.0, potential=4.0)
    got = t.force(length=500.0, gap=1.0, angle=90.0, potential=4.0, out_of_range="extrapolate")
    # The far end's local gap is 2 * 50 sin(45 deg) larger: the strip adds exp(-70) of it.
    assert got.total == pytest.approx(edge.total, rel=1e-12)
    assert got.x_center == pytest.approx(edge.x_center, rel=1e-12)


@pytest.mark.parametrize("cubic", ["spline", "hermite"])
def test_the_pressure_grid_is_made_once_and_only_for_the_long_plate_extrapolation(
        cubic, monkeypatch):
    """Loading and every lookup that does not extrapolate the length skip the exact 1D
    solves of the pressure grid, with the same bits as the kernel given the full arrays."""
    calls = []
    oracle = gallery.parallel_plates_pressure
    monkeypatch.setattr(gallery, "parallel_plates_pressure",
                        lambda *a: calls.append(1) or oracle(*a))
    t = table(rule=dataclasses.replace(default_rule(tuple(AXES)), cubic=cubic))
    rng = np.random.default_rng(3)
    # Inside and beyond every axis, within what plate pairs can be.
    q = {"length": rng.uniform(1.5, 60.0, 200), "gap": rng.uniform(0.08, 12.0, 200),
         "angle": rng.uniform(0.0, 180.0, 200), "potential": rng.uniform(0.5, 9.0, 200)}
    for policy in ("clip", "nan", {"gap": "extrapolate", "angle": "clip",
                                   "potential": "clip", "length": "clip"}):
        got = t.force(**q, out_of_range=policy)
        assert not calls
        codes = t.policy_codes(policy)
        full = t.arrays
        assert calls == [1] and full.pressure.shape == t.arrays_for(codes).pressure.shape
        assert np.all(np.isfinite(full.pressure))
        for k in range(50):
            query = np.array([q["length"][k], q["gap"][k], q["angle"][k], q["potential"][k],
                              0.0])
            out = np.empty(K.NOUT)
            status = K.lookup(query, out, codes, *full)
            assert status == got.status[k]
            np.testing.assert_array_equal(out, [got.total[k], got.osmotic[k], got.maxwell[k],
                                                got.x_center[k], got.moment[k]])
        t = table(rule=t.rule)
        calls.clear()
    for L in (80.0, 90.0):
        f = t.force(length=L, gap=1.0, angle=0.0, potential=4.0, out_of_range="extrapolate")
        assert f.status == K.EXTRAPOLATED and np.isfinite(f.total)
    assert calls == [1]


def test_domain_errors_and_sign_symmetry():
    t = table()
    point = inside(AXES)
    for name, value, match in (("length", -1.0, "length = -1 must be > 0"),
                               ("length", 1e200, "length = 1e\\+200 must be > 0 and at "
                                                 "most 1e\\+12 Debye lengths"),
                               ("gap", 0.0, "gap = 0 must be > 0"),
                               ("angle", 200.0, "angle = 200 must be in degrees"),
                               ("gap", np.nan, "gap = nan is not finite")):
        with pytest.raises(ValueError, match=match):
            t.force(**dict(point, **{name: value}), out_of_range="clip")
    # The kernel, which does not raise, calls such lengths bad input, also when it would
    # extrapolate them (force times length would overflow).
    out = np.empty(K.NOUT)
    for L in (1e200, math.inf):
        assert K.lookup(np.array([L, 1.0, 0.0, 4.0, 0.0]), out, t.policy_codes("extrapolate"),
                        *t.arrays) == K.BAD_INPUT
    # Nor is an infinite thickness clipped onto the table's (0 here) under any policy.
    for policy in POLICIES:
        for thickness in (math.inf, -math.inf):
            assert K.lookup(np.array([5.0, 1.0, 0.0, 4.0, thickness]), out,
                            t.policy_codes(policy), *t.arrays) == K.BAD_INPUT, policy
    a = t.force(**dict(point, potential=-3.0))
    b = t.force(**dict(point, potential=3.0))
    assert a == b
    with pytest.raises(ValueError, match="pass potential=, not charge="):
        t.force(length=5, gap=1, angle=0, charge=3.0)
    with pytest.raises(ValueError, match="has an axis 'gap'"):
        t.force(length=5, angle=0, potential=3.0)
    with pytest.raises(ValueError, match="out_of_range = 'wrap' is not one of"):
        t.force(**point, out_of_range="wrap")
    with pytest.raises(ValueError, match="names axis 'charge'"):
        t.force(**point, out_of_range={"charge": "clip"})


def test_broadcasting_and_scalars():
    t = table()
    got = t.force(length=np.array([3.0, 7.0])[:, None], gap=np.array([0.5, 1.0, 2.0]),
                  angle=10.0, potential=2.0)
    assert got.total.shape == (2, 3) and got.status.shape == (2, 3)
    one = t.force(length=7.0, gap=1.0, angle=10.0, potential=2.0)
    assert isinstance(one.total, float) and one.total == got.total[1, 1]


def test_empty_and_oversized_broadcasts():
    t = table()
    got = t.force(length=np.empty((0, 1)), gap=[1.0, 2.0, 3.0], angle=30.0, potential=4.0)
    assert got.total.shape == (0, 3) and got.status.shape == (0, 3)
    # 1e10 queries: refused before anything is allocated.
    with pytest.raises(ValueError, match=r"broadcast to shape \(100000, 100000\), 1e\+10 "
                                         r"queries, about .* GiB against .*; look them up"):
        t.force(length=np.full((100000, 1), 10.0), gap=np.full((1, 100000), 1.0),
                angle=30.0, potential=4.0)


def test_errors_show_the_value_that_was_given():
    t = table()
    with pytest.raises(ValueError, match=r"length = 50.0000001 is outside the table's range "
                                         r"2 to 50"):
        t.force(length=50.0000001, gap=1.0, angle=30.0, potential=4.0)
    with pytest.raises(ValueError, match=r"angle = 180.00000000000003 must be in degrees"):
        t.force(length=5.0, gap=1.0, angle=180.00000000000003, potential=4.0)
    with pytest.raises(ValueError, match=r"out_of_range\['gap'\] = \['clip'\] is not one of "
                                         r"raise, clip, nan, extrapolate"):
        t.force(length=5.0, gap=1.0, angle=30.0, potential=4.0,
                out_of_range={"gap": ["clip"]})


def test_a_table_needs_every_parameter_as_an_axis_or_a_fixed_value():
    axes = {"length": AXES["length"], "gap": AXES["gap"]}
    with pytest.raises(ValueError, match="no angle axis and no fixed angle: a lookup would "
                                         "ignore the value given for it"):
        ForceTable(axes, smooth_data(axes), "potential", fixed={"potential": 4.0})


def test_arrays_for_takes_policies_as_force_does():
    for policy in ("extrapolate", {"length": "extrapolate"},
                   table().policy_codes("extrapolate")):
        assert np.all(np.isfinite(table().arrays_for(policy).pressure))
    for policy in ("clip", {"gap": "extrapolate"}, table().policy_codes("nan")):
        assert np.all(np.isnan(table().arrays_for(policy).pressure))
    t = table()
    out = np.empty(K.NOUT)
    codes = t.policy_codes("extrapolate")
    status = K.lookup(np.array([100.0, 1.0, 10.0, 4.0, 0.0]), out, codes,
                      *t.arrays_for("extrapolate"))
    assert status == K.EXTRAPOLATED and np.all(np.isfinite(out))
    with pytest.raises(ValueError, match="out_of_range = 'sideways' is not one of"):
        t.arrays_for("sideways")


# ---------------------------------------------------------------- files
def test_load_table_round_trip(tmp_path):
    data = smooth_data(AXES)
    path = write_table(tmp_path / "t.nc", AXES, data, fixed={"thickness": 0.0})
    t = load_table(path)
    assert t.surface == "potential" and list(t.axes) == list(AXES)
    assert t.fixed == {"thickness": 0.0}
    assert t.rule == default_rule(tuple(AXES))
    got = at_grid(t)
    np.testing.assert_allclose(got.total, data["F_total"], rtol=1e-12)


@pytest.mark.parametrize("cubic, version", [("spline", 2), ("hermite", 1)])
def test_rule_attributes_round_trip(cubic, version):
    rule = InterpolationRule(tuple(AXES), ("log", "linear", "asinh", "reciprocal"),
                             (3, 3, 1, 1), scales=(1.0, 1.0, 2.5, 1.0), force_scale=1e-4,
                             decay_rate=0.9, cubic=cubic)
    attrs = rule.attributes()
    assert attrs["interpolation_version"] == version
    assert cubic in attrs["interpolation_method"].lower()
    assert InterpolationRule.from_attributes(attrs, tuple(AXES)) == rule
    with pytest.raises(ValueError, match="do not match"):
        InterpolationRule.from_attributes(rule.attributes(), ("gap", "length"))


def test_partial_table_refused_unless_allowed(tmp_path):
    data = smooth_data(AXES)
    data["F_total"] = data["F_total"].copy()
    data["F_total"][0, 0, 0, 0] = np.nan
    path = write_table(tmp_path / "p.nc", AXES, data, fixed={"thickness": 0.0})
    with pytest.raises(ValueError, match="is partial: 1 of 360 entries have no force"):
        load_table(path)
    with pytest.raises(TypeError, match="allow_partial must be True or False, got 'no'"):
        load_table(path, allow_partial="no")
    t = load_table(path, allow_partial=True)
    corner = t.force(length=2.1, gap=0.11, angle=1.0, potential=1.1)
    assert corner.status == K.MISSING and math.isnan(corner.total)
    far = t.force(length=40.0, gap=5.0, angle=100.0, potential=6.0)
    assert far.status == K.OK and far.total > 0


def test_a_force_without_its_line_of_action_is_a_missing_entry(tmp_path):
    data = {k: v.copy() for k, v in smooth_data(AXES).items()}
    data["x_center"][1, 2, 0, 1] = np.nan
    path = write_table(tmp_path / "p.nc", AXES, data, fixed={"thickness": 0.0})
    with pytest.raises(ValueError, match="is partial: 1 of 360 entries have no force"):
        load_table(path)


def test_files_with_impossible_axes_or_rule_attributes(tmp_path):
    import netCDF4

    axes = dict(AXES, gap=np.array([0.0, 0.3, 1.0, 2.0, 4.0, 10.0]))
    path = write_table(tmp_path / "g.nc", axes, smooth_data(axes), fixed={"thickness": 0.0})
    with pytest.raises(ValueError, match="table axis 'gap' starts at 0; its nodes must be > 0"):
        load_table(path)
    path = write_table(tmp_path / "v.nc", AXES, smooth_data(AXES), fixed={"thickness": 0.0},
                       attrs=default_rule(tuple(AXES), nodes=AXES).attributes())
    with netCDF4.Dataset(path, "a") as nc:
        nc.setncattr("interpolation_version", "two")
    with pytest.raises(ValueError, match="interpolation_version = 'two' is not an integer"):
        load_table(path)
    # A damaged rule is one line naming the file, on the command line too (exit 2).
    from pbgrid.cli import main

    for change, words in (({"interpolation_version": 2, "interpolation_force_scale": None},
                           "its interpolation rule lacks the attribute "
                           "interpolation_force_scale"),
                          ({"interpolation_version": 2, "interpolation_force_scale": "big"},
                           "its interpolation rule is not readable: could not convert")):
        with netCDF4.Dataset(path, "a") as nc:
            for name, value in change.items():
                if value is None:
                    nc.delncattr(name)
                else:
                    nc.setncattr(name, value)
        with pytest.raises(ValueError, match=f"^'{path}': {words}"):
            load_table(path)
        assert main(["query", str(path), "--length", "5", "--gap", "1", "--angle", "0",
                     "--potential", "2"]) == 2
    # Finished entries without a finite force: said so, not counted as not computed.
    data = smooth_data(AXES)
    data["F_total"][0, 0, 0, 0] = np.inf
    path = write_table(tmp_path / "inf.nc", AXES, data, fixed={"thickness": 0.0},
                       status=np.ones(tuple(v.size for v in AXES.values()), dtype=np.int8))
    with pytest.raises(ValueError, match=r"1 of 360 entries have no force \(0 not computed, "
                                         r"0 failed, 1 finished but not finite\)"):
        load_table(path)


def test_charge_table_and_bad_files(tmp_path):
    axes = {"length": AXES["length"], "gap": AXES["gap"], "charge": np.array([1.0, 10.0])}
    path = write_table(tmp_path / "c.nc", axes, smooth_data(axes), surface="charge",
                       fixed={"angle": 0.0, "thickness": 1.0})
    t = load_table(path)
    assert t.surface == "charge" and t.fixed == {"angle": 0.0, "thickness": 1.0}
    assert t.force(length=3.0, gap=1.0, charge=-2.0).total > 0
    with pytest.raises(ValueError, match="pass charge=, not potential="):
        t.force(length=3.0, gap=1.0, potential=2.0)
    with pytest.raises(ValueError, match="not the table's fixed thickness 1"):
        t.force(length=3.0, gap=1.0, charge=2.0, thickness=2.0)
    for path in (None, 5, ""):
        with pytest.raises(TypeError, match="path must name a table file"):
            load_table(path)
    junk = tmp_path / "junk.nc"
    junk.write_text("not a table")
    with pytest.raises(ValueError, match="not a netCDF file"):
        load_table(junk)
    with pytest.raises(ValueError, match="no such file"):
        load_table(tmp_path / "missing.nc")


# ---------------------------------------------------------------- a table at one value
@pytest.mark.parametrize("cubic", ["spline", "hermite"])
def test_a_table_at_one_thickness_gives_the_full_tables_forces(cubic):
    full = table(THICK, rule=dataclasses.replace(default_rule(tuple(THICK), nodes=THICK),
                                                 cubic=cubic))
    rng = np.random.default_rng(4)
    points = random_points(AXES, 400, rng)
    points["gap"][:40] = rng.uniform(10.5, 15.0, 40)       # beyond the largest gap
    points["length"][40:80] = rng.uniform(51.0, 80.0, 40)  # beyond the longest plate
    for t in (0.5, 0.37):               # on a node and between nodes
        sliced = full.at(thickness=t)
        assert tuple(sliced.axes) == tuple(AXES) and sliced.fixed["thickness"] == t
        assert len(sliced.rule.axes) == 4 and sliced.path is None
        want = full.force(**points, thickness=t, out_of_range="extrapolate")
        got = sliced.force(**points, out_of_range="extrapolate")
        assert (want.status == K.EXTRAPOLATED).sum() >= 40
        np.testing.assert_array_equal(got.status, want.status)
        for name in ("total", "osmotic", "maxwell", "x_center", "moment"):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-12,
                                       atol=1e-12 * np.max(np.abs(want.total)), err_msg=name)
        with pytest.raises(ValueError, match="not the table's fixed thickness"):
            sliced.force(length=5.0, gap=1.0, angle=0.0, potential=2.0, thickness=0.2)


def test_a_table_at_one_surface_value_and_thickness():
    full = table(THICK)
    rng = np.random.default_rng(6)
    points = random_points(AXES, 300, rng)
    del points["potential"]
    sliced = full.at(thickness=0.8, potential=-2.5)      # the sign is ignored
    assert tuple(sliced.axes) == ("length", "gap", "angle")
    assert sliced.fixed == {"potential": 2.5, "thickness": 0.8}
    want = full.force(**points, potential=2.5, thickness=0.8)
    got = sliced.force(**points)
    np.testing.assert_allclose(got.total, want.total, rtol=1e-12)
    np.testing.assert_allclose(got.x_center, want.x_center, rtol=1e-12)


def test_a_table_at_a_surface_value_keeps_the_other_axes_rule():
    # A rule of mixed orders and transforms, the fixed axis not the last: each kept axis
    # must keep its own transform and order.
    rule = InterpolationRule(tuple(THICK), ("reciprocal", "log", "linear", "asinh", "linear"),
                             (1, 3, 3, 1, 3), (1.0, 1.0, 1.0, 2.0, 1.0), cubic="hermite")
    full = table(THICK, rule=rule)
    sliced = full.at(potential=3.3)
    assert sliced.rule.transforms == ("reciprocal", "log", "linear", "linear")
    assert sliced.rule.orders == (1, 3, 3, 3) and sliced.rule.cubic == "hermite"
    rng = np.random.default_rng(8)
    points = random_points(THICK, 300, rng)
    del points["potential"]
    points["gap"][:30] = rng.uniform(10.5, 14.0, 30)      # beyond the largest gap
    want = full.force(**points, potential=3.3, out_of_range="extrapolate")
    got = sliced.force(**points, out_of_range="extrapolate")
    np.testing.assert_array_equal(got.status, want.status)
    np.testing.assert_allclose(got.total, want.total, rtol=1e-12)
    np.testing.assert_allclose(got.x_center, want.x_center, rtol=1e-12)
    # A value a rounding away from the end node is the end node.
    assert full.at(thickness=1.0 + 1e-15).fixed["thickness"] == 1.0


def test_a_table_at_a_value_input_errors():
    full = table(THICK)
    with pytest.raises(ValueError, match="give the value of an axis to fix"):
        full.at()
    with pytest.raises(ValueError, match=r"thickness = 1.5 is outside the table's range "
                                         r"0 to 1"):
        full.at(thickness=1.5)
    with pytest.raises(ValueError, match="charge = 2.0: the table has no charge; its axes "
                                         "are length, gap, angle, potential, thickness"):
        full.at(charge=2.0)
    with pytest.raises(ValueError, match="thickness = 0.5: the table holds a fixed "
                                         "thickness 0"):
        table().at(thickness=0.5)
    # Its own fixed value (a DEM code's, in single precision) leaves the table as it is.
    thin = table(fixed={"thickness": 0.1})
    assert thin.at(thickness=np.float32(0.1)) is thin
    fixed_u = thin.at(potential=4.0, thickness=0.1)
    assert fixed_u.fixed == {"thickness": 0.1, "potential": 4.0}
    with pytest.raises(ValueError, match="must be one number"):
        full.at(thickness=[0.5, 0.6])
    with pytest.raises(TypeError, match="thickness must be a real number"):
        full.at(thickness="thick")
    for value in (np.nan, np.inf):
        with pytest.raises(ValueError, match=f"^potential = {value} is not finite$"):
            full.at(potential=value)
    # An integer beyond float64, and a long repr, are named in few characters.
    with pytest.raises(ValueError, match=r"^length = about 10\^400 is too large for a float$"):
        full.force(length=10**400, gap=1.0, angle=0.0, potential=2.0, thickness=0.0)
    with pytest.raises(TypeError) as raised:
        full.force(length=[object()] * 50, gap=1.0, angle=0.0, potential=2.0, thickness=0.0)
    assert len(str(raised.value)) < 140 and str(raised.value).endswith("...")
    data = smooth_data(THICK)
    data["F_total"][0, 0, 0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="at\\(\\) between nodes interpolates"):
        table(THICK, data=data).at(thickness=0.7)
    with pytest.raises(ValueError, match=r"the table at thickness = 0, potential = 1 has 1 "
                                         r"entries without a force \(not computed or "
                                         r"failed\)"):
        table(THICK, data=data).at(thickness=0.0, potential=1.0)
    data = smooth_data(THICK)
    data["F_maxwell"][0, 0, 0, 0, 0] = np.nan           # a force without its Maxwell part
    with pytest.raises(ValueError, match="the table at thickness = 0 has 1 entries"):
        table(THICK, data=data).at(thickness=0.0)


def test_a_partial_tables_finished_slice_is_a_whole_table():
    # As a build by slices leaves it: thickness 0 finished, the rest missing.
    data = smooth_data(THICK)
    whole = table(THICK, data={k: v.copy() for k, v in data.items()})
    for v in data.values():
        v[..., 1:] = np.nan
    partial = table(THICK, data=data)
    sliced = partial.at(thickness=0.0)
    assert sliced.fixed["thickness"] == 0.0 and tuple(sliced.axes) == tuple(AXES)
    for name in ("F_total", "F_maxwell", "x_center"):     # the entries as they are
        np.testing.assert_array_equal(sliced.data[name], data[name][..., 0], err_msg=name)
    rng = np.random.default_rng(12)
    points = random_points(AXES, 300, rng)
    got = sliced.force(**points)
    want = whole.force(**points, thickness=0.0)
    assert np.all(np.isfinite(got.total)) and np.all(got.status == want.status)
    np.testing.assert_allclose(got.total, want.total, rtol=1e-12)
    np.testing.assert_allclose(got.x_center, want.x_center, rtol=1e-12)
    assert np.all(np.isnan(partial.force(**points, thickness=0.3).total))
    # A rounding off the node is the node.
    for t in (np.nextafter(0.0, 1.0), 1e-17, -1e-17):
        assert partial.at(thickness=t).fixed["thickness"] == 0.0
    # On a node and between nodes at once: the slice, then the interpolation in it.
    both = partial.at(thickness=0.0, potential=2.5)
    assert both.fixed == {"thickness": 0.0, "potential": 2.5}
    del points["potential"]
    want = whole.force(**points, thickness=0.0, potential=2.5)
    np.testing.assert_allclose(both.force(**points).total, want.total, rtol=1e-12)


@pytest.mark.parametrize("gap, words", [
    (np.array([1 + 1j]), "gap must be a real number"),       # not its real part, silently
    ("5", "gap must be a real number"),
    (True, "gap must be a real number"),
    (np.datetime64(1, "D"), "gap must be a real number"),
    ([1.0, None], "gap must be a real number"),
])
def test_force_refuses_what_is_not_a_real_number(gap, words):
    t = table()
    with pytest.raises(TypeError, match=words):
        t.force(length=5.0, gap=gap, angle=30.0, potential=3.0)


def test_force_names_the_arguments_that_do_not_broadcast():
    t = table()
    with pytest.raises(ValueError, match=r"do not broadcast together: length \(3,\), gap "
                                         r"\(2,\), angle \(\)"):
        t.force(length=[3.0, 4.0, 5.0], gap=[1.0, 2.0], angle=30.0, potential=3.0)


def test_a_fixed_parameter_in_single_precision_is_the_tables():
    """A DEM code's float32 thickness (or one converted from metres in float32) is the
    table's fixed thickness, not out of range; a value off by more is still refused."""
    t = table(fixed={"thickness": 0.1})
    point = inside(AXES)
    want = t.force(**point, thickness=0.1)
    for given in (np.float32(0.1), np.full(3, 0.1, dtype=np.float32),
                  np.float32(0.1 * 9.6e-9) / 9.6e-9, 0.1 * (1 + 5e-7)):
        got = t.force(**point, thickness=given)
        np.testing.assert_array_equal(got.total, want.total)
        np.testing.assert_array_equal(got.moment, want.moment)
        assert np.all(got.status == K.OK)
    for given in (0.1 * (1 + 2e-6), 0.1 * (1 - 2e-6)):
        with pytest.raises(ValueError, match="not the table's fixed thickness 0.1"):
            t.force(**point, thickness=given)
    # The slack of an axis' range is not widened.
    assert K.range_slack(2.0, 50.0) == K.RANGE_TOLERANCE * 50.0
    assert K.range_slack(0.1, 0.1) == K.FIXED_TOLERANCE * 0.1
    assert K.range_slack(0.0, 0.0) == K.RANGE_TOLERANCE

"""The embedded-boundary discretisation: cut distances, slits, exactness on quadratics."""

import numpy as np
import pytest

import pbgrid
import pbgrid.operator
from pbgrid.grid import build_levels, make_coordinates


def quadratic(x, y):
    # Even in y, so the mid-plane symmetry condition holds exactly.
    return 0.3 + 0.2 * x - 0.05 * x**2 + 0.1 * y**2 + 0.02 * x * y**2 / (1 + 0 * x)


def quad_laplacian(x, y):
    return -0.1 + 0.2 + 0.04 * x


@pytest.mark.parametrize("angle", [0.0, 20.0, 45.0, 90.0, 150.0])
@pytest.mark.parametrize("gap", [0.3, 0.25, 1.0])
def test_shortley_weller_exact_for_quadratics(angle, gap):
    """With Dirichlet data from a quadratic, -A(u) + sinh(u) is its exact Laplacian.

    The three-point formula with unequal arms is exact for quadratics in each direction,
    so this checks every cut distance and every folded boundary value at once. (x y^2 is
    cubic but linear in x and quadratic in y, so each 1D formula is still exact.)
    """
    lev = assert_exact_for_quadratics(pbgrid.PlatePair(2.0, gap, angle), 0.125)
    assert lev.on_plate.any() or (lev.tE < 1).any() or (lev.tN < 1).any()


def assert_exact_for_quadratics(pair, h):
    """-A(u) + sinh(u) of the quadratic, on its own Dirichlet data, is its Laplacian."""
    lev = build_levels(pair, quadratic, h, margin=1.5, outer_value=quadratic)[0]
    X, Y = np.meshgrid(lev.x, lev.y, indexing="ij")
    u = quadratic(X, Y)
    out = np.empty_like(u)
    pbgrid.operator.apply(lev, u, out)
    act = lev.active != 0
    np.testing.assert_allclose(-(out - np.sinh(u))[act], quad_laplacian(X, Y)[act], atol=1e-9)
    return lev


def test_thin_plate_is_a_slit():
    """No stencil couples nodes on opposite sides of a thin plate."""
    pair = pbgrid.PlatePair(3.0, 0.7, 30.0)
    lev = build_levels(pair, 1.0, 0.0625, margin=1.0)[0]
    X, Y = np.meshgrid(lev.x, lev.y, indexing="ij")
    (x0, y0), (x1, y1) = pair.corners
    side = np.sign((x1 - x0) * (Y - y0) - (y1 - y0) * (X - x0))
    along = ((X - x0) * (x1 - x0) + (Y - y0) * (y1 - y0)) / pair.length**2
    over = (along > 0) & (along < 1)
    for c, di, dj in ((lev.cE, 1, 0), (lev.cW, -1, 0), (lev.cN, 0, 1), (lev.cS, 0, -1)):
        i, j = np.nonzero((c != 0) & over)
        i2, j2 = i + di, j + dj
        ok = (i2 >= 0) & (i2 < X.shape[0]) & (j2 >= 0) & (j2 < X.shape[1])
        i, j, i2, j2 = i[ok], j[ok], i2[ok], j2[ok]
        crosses = side[i, j] * side[i2, j2] < 0
        # A crossing edge over the plate's span would couple the two sides.
        assert not (crosses & over[i2, j2]).any()


def test_midplane_row_mirrors_north_arm():
    lev = build_levels(pbgrid.PlatePair(4.0, 0.2), 2.0, 0.0625, margin=2.0)[0]
    assert np.all(lev.cS[:, 0] == 0)
    # The plate (y = 0.1) is a grid line with graded rows below it; the last row below it
    # has its north neighbour on the plate, folded into b.
    i = np.argmin(abs(lev.x - 2.0))
    j = int(np.argmin(abs(lev.y - 0.1)))
    assert lev.y[j] == pytest.approx(0.1) and lev.on_plate[i, j] and j >= 2
    assert lev.cN[i, j - 1] == 0.0 and lev.b[i, j - 1] > 0
    # On the mid-plane row the mirrored south arm doubles the north weight.
    h0 = lev.y[1]
    assert lev.cN[i, 0] == pytest.approx(2.0 / h0**2)


@pytest.mark.parametrize("angle", [0.0, 30.0, 90.0])
def test_plate_ends_are_nodes_on_every_ladder_grid(angle):
    pair = pbgrid.PlatePair(2.0, 0.5, angle)
    coords = make_coordinates(pair, 1 / 8).refined().refined()
    for m in range(3):                                   # the three grids of a ladder
        x, y = coords.x[::2**m], coords.y[::2**m]
        for cx, cy in pair.corners:
            assert np.abs(x - cx).min() < 1e-12 and np.abs(y - cy).min() < 1e-12
    # Cells between the fine size (gap / 4 at most) and FAR_FACTOR times the spacing,
    # neighbours within the growth factor (up to rounding of the pieces).
    for c in (coords.x, coords.y):
        d = np.diff(c)
        assert d.min() >= 0.9 * min(coords.h, pair.gap / 16)
        assert d.max() <= 4.0 * coords.h * 1.0001
        assert np.all(d[1:] / d[:-1] < 1.25) and np.all(d[:-1] / d[1:] < 1.25)


def test_refinement_nests():
    pair = pbgrid.PlatePair(10.0, 1.0, 30.0)
    c = make_coordinates(pair, 1 / 8)
    r = c.refined()
    np.testing.assert_array_equal(r.x[::2], c.x)
    assert r.h == c.h / 2 and r.coarsenings == c.coarsenings + 1
    levels = build_levels(pair, 1.0, r)
    assert len(levels) == r.coarsenings + 1
    assert all(lev.x.size == (levels[0].x.size - 1) // 2**m + 1 for m, lev in enumerate(levels))


@pytest.mark.parametrize("angle", [0.0, 30.0, 60.0])
def test_thick_plate_corners_are_graded_like_h_squared(angle):
    from pbgrid.settings import NUMERICS
    CORNER_LENGTH = NUMERICS.corner_length
    pair = pbgrid.PlatePair(3.0, 0.5, angle, thickness=0.2)
    grids = [make_coordinates(pair, CORNER_LENGTH / 4)]
    for _ in range(2):
        grids.append(grids[-1].refined())
    assert not any(c.nested for c in grids)

    def corner_cell(c):
        """The smallest cell touching a corner, over both axes and all corners."""
        out = np.inf
        for cx, cy in pair.corners:
            for lines, v in ((c.x, cx), (c.y, cy)):
                k = int(np.abs(lines - v).argmin())
                assert abs(lines[k] - v) < 1e-12          # every corner on grid lines
                out = min(out, np.diff(lines[max(k - 1, 0):k + 2]).min())
        return out

    sizes = [corner_cell(c) for c in grids]
    for coarse, fine, a, b in zip(sizes, sizes[1:], grids, grids[1:]):
        assert b.h == a.h / 2 and b.coarsenings == a.coarsenings + 1
        assert coarse / fine == pytest.approx(4.0, rel=0.2)
    # Away from the corners the cells still halve: the nominal spacing is unchanged.
    assert np.diff(grids[-1].x).max() == pytest.approx(np.diff(grids[0].x).max() / 4, rel=0.2)
    # Thin plates keep the bisected, nested ladder.
    thin = make_coordinates(pbgrid.PlatePair(3.0, 0.5, angle), 1 / 8)
    assert thin.nested and np.array_equal(thin.refined().x[::2], thin.x)


@pytest.mark.parametrize("angle", [0.0, 25.0, 90.0])
def test_shortley_weller_exact_for_quadratics_thick_plate(angle):
    """The same exactness with a rectangular plate: nodes inside it are fixed, and every
    edge crossing one of its four faces carries the true distance."""
    lev = assert_exact_for_quadratics(pbgrid.PlatePair(2.0, 0.4, angle, thickness=0.3), 0.0625)
    assert lev.on_plate.sum() > 20                       # the inside is not solved


def test_stretched_coordinate_sampling_is_geometric_near_fine_foci():
    """`_lines` integrates 1/spacing on points that step geometrically away from a focus
    with tiny cells; uniform sampling at a 64th of the finest cell (what it did before)
    gives the same lines, but needed millions of points for screening-limited cells."""
    import math
    from pbgrid.grid import coordinates as G
    from pbgrid.settings import NUMERICS
    h = 1 / 128
    tiny = 1e-3 * h
    foci = [(0.0, 0.0, tiny, NUMERICS.corner_grading), (4.0, 4.0, tiny, NUMERICS.corner_grading),
            (0.0, 0.5, 0.5 * h, NUMERICS.grading)]
    breaks, extent = [0.0, 4.0], (0.0, 4.0)
    samples = G._samples(0.0, 4.0, h, foci)
    assert samples.size < 100_000                  # uniform: 64 * 4 / tiny = 33 million
    lines = G._lines(breaks, h, foci, extent, NUMERICS.far_factor)
    t = np.linspace(0.0, 4.0, math.ceil(8 * 4.0 / tiny) + 1)   # uniform, 8 per finest cell
    inv = 1.0 / G._spacing(t, h, foci, extent)
    xi = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(t))])
    ref = np.interp(np.linspace(0.0, xi[-1], lines.size), xi, t)
    cells = np.minimum(np.diff(lines)[1:], np.diff(lines)[:-1])
    assert np.all(np.abs(lines - ref)[1:-1] <= 1e-3 * cells)


@pytest.mark.parametrize("thickness", [0.0, 0.2])
def test_one_decision_grades_corners(thickness):
    """`corner_graded` decides for every caller: a thick plate's corners are always graded
    (grids rebuilt, not bisected), a thin plate's tips only as a Neumann (constant-charge)
    boundary; the solver's grids and compute_force's ladders follow it."""
    from pbgrid.grid import corner_graded
    from pbgrid.solver import coordinates, ladder_coordinates
    pair = pbgrid.PlatePair(3.0, 0.5, 30.0, thickness=thickness)
    for surface, neumann in ((pbgrid.ConstantPotential(2.0), False),
                             (pbgrid.ConstantCharge(2.0), True)):
        graded = corner_graded(pair, neumann)
        assert graded == (thickness > 0 or neumann)
        assert make_coordinates(pair, 1 / 8, neumann=neumann).nested is not graded
        assert coordinates(pair, surface, 1 / 8).nested is not graded
        ladder = ladder_coordinates(pair, surface, 1 / 8, 3)
        assert [c.h for c in ladder] == [1 / 8, 1 / 16, 1 / 32]
        assert all(c.nested is not graded for c in ladder)


def test_spacing_at_one_coordinate_equals_the_array_version():
    """The margins' scalar spacing is `_spacing` itself, bit for bit."""
    from pbgrid.grid import coordinates as C

    rng = np.random.default_rng(3)
    foci = [(-0.2, 0.1, 0.02, 0.5), (1.0, 1.0, 0.004, 0.25), (3.0, 4.5, 0.1, 1.0)]
    t = rng.uniform(-20.0, 30.0, 500)
    for h, far in ((0.25, None), (0.0625, 8.0)):
        want = C._spacing(t, h, foci, (0.0, 5.0), far)
        far = C.NUMERICS.far_factor if far is None else far
        got = np.array([C._spacing_at(float(v), h, foci, (0.0, 5.0), far) for v in t])
        np.testing.assert_array_equal(got, want)


def _cut_fractions_by_line(pair, x, y):
    """The cut fractions line by line in plain Python, as pbgrid computed them before its
    vectorised version: the reference that version must equal bit for bit."""
    from pbgrid.settings import NUMERICS
    tol = NUMERICS.on_plate

    def cut_lines(lines, along, across_ends, along_ends, t_plus, t_minus):
        a0, a1 = across_ends
        b0, b1 = along_ends
        n = along.size
        for l, c in enumerate(lines):
            if a1 == a0:
                if abs(c - a0) > tol:
                    continue
                lo, hi = min(b0, b1), max(b0, b1)
            else:
                s = (c - a0) / (a1 - a0)
                if s < 0.0 or s > 1.0:
                    continue
                lo = hi = b0 + s * (b1 - b0)
            k = int(np.searchsorted(along, lo, side="right")) - 1
            if 0 <= k < n - 1 and lo - along[k] >= tol:
                t_plus[l, k] = min(t_plus[l, k], (lo - along[k]) / (along[k + 1] - along[k]))
            k = int(np.searchsorted(along, hi, side="left"))
            if 0 < k < n and along[k] - hi >= tol:
                t_minus[l, k] = min(t_minus[l, k], (along[k] - hi) / (along[k] - along[k - 1]))

    t = {d: np.ones((x.size, y.size)) for d in "EWNS"}
    seg = {d: np.full((x.size, y.size), -1, dtype=np.int64) for d in "EWNS"}
    for k, (x0, y0, x1, y1) in enumerate(pair.segments):
        tk = {d: np.ones((x.size, y.size)) for d in "EWNS"}
        cut_lines(y, x, (y0, y1), (x0, x1), tk["E"].T, tk["W"].T)
        cut_lines(x, y, (x0, x1), (y0, y1), tk["N"], tk["S"])
        for d in "EWNS":
            better = tk[d] < t[d]
            t[d][better] = tk[d][better]
            seg[d][better] = k
    return t, seg


@pytest.mark.parametrize("angle,thickness", [(0.0, 0.0), (0.0, 0.5), (30.0, 0.0), (90.0, 0.3),
                                             (150.0, 1.2), (180.0, 0.0), (7.0, 0.1)])
def test_cut_fractions_equal_the_line_by_line_reference(angle, thickness):
    from pbgrid.grid.cuts import cut_fractions

    rng = np.random.default_rng(int(angle * 10 + thickness * 100))
    pair = pbgrid.PlatePair(3.0, 0.7, angle, thickness)
    # Irregular nodes, then the same with grid lines through the plate's ends and faces,
    # where the cut rules have their special cases (a face lying on a line, a crossing
    # at a node).
    corners = np.asarray(pair.segments).reshape(-1, 2)
    x, y = np.sort(rng.uniform(-3, 6, 60)), np.sort(rng.uniform(0, 5, 50))
    for through in (False, True):
        if through:
            x, y = np.unique(np.r_[x, corners[:, 0]]), np.unique(np.r_[y, corners[:, 1]])
        got_t, got_seg = cut_fractions(pair, x, y)
        want_t, want_seg = _cut_fractions_by_line(pair, x, y)
        for d in "EWNS":
            assert np.array_equal(got_t[d], want_t[d])
            assert np.array_equal(got_seg[d], want_seg[d])
        if not through:
            assert sum((got_t[d] < 1).sum() for d in "EWNS") > 10


def _array_stencil(pair, x, y, h, plate_value, outer_value):
    """The constant-potential stencil as whole-array expressions: the formulation the
    kernel `pbgrid._kernels.assembly.shortley_weller` replaced, kept as its reference."""
    from pbgrid.grid.cuts import cut_fractions, on_plate
    from pbgrid.grid.level import Frame

    g = plate_value if callable(plate_value) else (
        lambda xx, yy: np.full(np.shape(xx), float(plate_value)))
    t, _ = cut_fractions(pair, x, y)
    frame = Frame.build(x, y, h, on_plate(pair, x, y), g, outer_value)
    t["S"][:, 0] = t["N"][:, 0]
    arm = {d: t[d] * frame.lengths[d] for d in "EWNS"}
    hE, hW, hN, hS = arm["E"], arm["W"], arm["N"], arm["S"]
    c = {"E": 2.0 / (hE * (hE + hW)), "W": 2.0 / (hW * (hE + hW)),
         "N": 2.0 / (hN * (hN + hS)), "S": 2.0 / (hS * (hN + hS))}
    cC = c["E"] + c["W"] + c["N"] + c["S"]
    c["N"][:, 0] += c["S"][:, 0]
    c["S"][:, 0] = 0.0
    b = np.zeros(cC.shape)
    for d, step in (("E", (1, 0)), ("W", (-1, 0)), ("N", (0, 1)), ("S", (0, -1))):
        shift = (-step[0], -step[1])
        nb_fixed = np.roll(frame.fixed, shift, axis=(0, 1))
        nb_active = np.roll(frame.active, shift, axis=(0, 1)).astype(bool)
        cut = t[d] < 1.0
        to_b = cut | ~nb_active
        value = nb_fixed.copy()
        i, j = np.nonzero(cut)
        value[i, j] = g(x[i] + step[0] * arm[d][i, j], y[j] + step[1] * arm[d][i, j])
        b += np.where(to_b, c[d] * value, 0.0)
        c[d][to_b] = 0.0
    keep = frame.active.astype(bool)
    for a in (c["E"], c["W"], c["N"], c["S"], cC, b):
        a[~keep] = 0.0
    cC[~keep] = 1.0
    return {"cE": c["E"], "cW": c["W"], "cN": c["N"], "cS": c["S"], "cC": cC, "b": b}


@pytest.mark.parametrize("geometry", [(10.0, 1.0, 30.0, 0.0), (2.0, 0.25, 0.0, 0.0),
                                      (4.0, 1.0, 150.0, 0.5), (3.0, 0.5, 180.0, 1.0)])
@pytest.mark.parametrize("plate", ["number", "callable"])
def test_stencil_kernel_matches_the_array_formulation(geometry, plate):
    """The kernel that assembles the constant-potential stencil gives the coefficients
    of the whole-array formulation to the bit, on every level, for a plate value that is
    a number or a function (whose values at the cuts the kernel is handed)."""
    length, gap, angle, thickness = geometry
    pair = pbgrid.PlatePair(length, gap, angle, thickness=thickness)
    value = 3.0 if plate == "number" else (lambda X, Y: 1.0 + 0.1 * X - 0.2 * Y ** 2)
    outer = None if plate == "number" else (lambda X, Y: 0.01 * X)
    levels = build_levels(pair, value, 0.125, outer_value=outer)
    assert len(levels) >= 3
    for lev in levels:
        want = _array_stencil(pair, lev.x, lev.y, lev.h, value, outer)
        for name, expected in want.items():
            got = getattr(lev, name)
            assert got.dtype == expected.dtype and got.shape == expected.shape, name
            np.testing.assert_array_equal(got.view(np.uint64), expected.view(np.uint64),
                                          err_msg=name)
    # The plate reaches the stencil: cut arms, or plate nodes folded into b.
    assert (levels[0].b != 0).any() and (levels[0].on_plate.any() or (levels[0].tN < 1).any())


def test_a_level_refuses_coordinates_that_do_not_increase():
    """A repeated grid line would be an arm of length 0 (inf coefficients): refused with
    the coordinate's name, before any coefficient is computed."""
    from pbgrid.grid import build_level

    pair = pbgrid.PlatePair(2.0, 1.0)
    x, y = np.linspace(-3.0, 3.0, 25), np.linspace(0.0, 3.0, 13)
    assert build_level(pair, x, y, 0.25, 2.0).shape == (25, 13)
    with pytest.raises(ValueError, match="build_level: x must be 2 or more strictly"):
        build_level(pair, np.concatenate([x[:5], x[4:]]), y, 0.25, 2.0)
    with pytest.raises(ValueError, match="build_level: y must"):
        build_level(pair, x, y[::-1], 0.25, 2.0)

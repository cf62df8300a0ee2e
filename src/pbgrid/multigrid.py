"""Full multigrid with the full approximation scheme (FAS) on a list of `Level` records."""

from __future__ import annotations

import numpy as np

from ._kernels import accel as A
from ._kernels import stencil as K
from ._kernels import line as L
from ._kernels import transfer as T
from .grid import Level

# The coarsest grid is small; it is solved by smoothing until its residual has fallen by
# this factor (or COARSE_SWEEPS run out), so the cycle's quality never hinges on it.
COARSE_REDUCTION = 1e-6
COARSE_SWEEPS = 5000
# Local sweeps around each plate corner, per smoothing step (see `smooth_ends`). The
# level a constant-charge V-cycle starts from had 32 (its tips' error needed more before
# the V-cycles were accelerated: factor at 30 deg, s 0.1, h 1/32 0.035 -> 0.027); with
# `Acceleration` 16 give the same V-cycle counts on the seven cases of
# benchmarks/bench_charge.py at h 1/16, 1/32 and 1/64, for less work.
END_SWEEPS = 16


# Grids smaller than this run on one thread (starting threads would cost more).
PARALLEL_NODES = 20_000


# Gauss-Seidel passes over the rows with extra couplings after each smoothing step.
EXTRA_SWEEPS = 1
# Constant charge: Gauss-Seidel passes over a band of nodes along the plate after each
# prolongation and after the full-multigrid interpolation (see `relax_band`), and the
# band's half-width in nodes from the nodes whose arms end on the plate.
BAND_SWEEPS = 10
BAND_WIDTH = 2
# The same after the full-multigrid interpolation onto the finest level: its error
# along a long plate needs more passes (at 90 deg and h 1/64 the first V-cycle then
# reduces the residual to 0.03 of the truncation error, not 0.75); coarser levels of
# the full-multigrid pass take BAND_SWEEPS.
FMG_BAND_SWEEPS = 50


def _extra(lev: Level, u):
    """The extra couplings' contribution C u + c0 on their rows (see
    `pbgrid.grid.Level.correction`), or None."""
    corr = lev.correction
    if corr is None:
        return None
    m = corr.matrix
    values = np.empty(corr.rows.size)
    K.row_values(u, m.indptr, m.indices, m.data, corr.c0, values)
    return corr.rows, values


def operator(lev: Level, u, out):
    kernel = K.apply_operator if u.size >= PARALLEL_NODES else K.apply_operator_serial
    kernel(u, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, lev.active, out)
    extra = _extra(lev, u)
    if extra is not None:
        out.ravel()[extra[0]] += extra[1]


def residual(lev: Level, u, f, r):
    kernel = K.residual if u.size >= PARALLEL_NODES else K.residual_serial
    kernel(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, lev.active, r)
    extra = _extra(lev, u)
    if extra is not None:
        r.ravel()[extra[0]] -= extra[1]


# Cells more elongated than this get line relaxation instead of point Gauss-Seidel.
LINE_ANISOTROPY = 1.5


def smooth(lev: Level, u, f, sweeps: int, omega: float = 1.0, maxstep: float = 1.0,
           window=None) -> float:
    """Nonlinear smoothing sweeps on a level (the method is picked from the grid).

    Point red-black Gauss-Seidel/SOR on nearly isotropic grids; with omega = 1 on a
    stretched grid, alternating zebra line relaxation (`pbgrid._kernels.line`). Rows
    with extra couplings (constant charge on inclined plates) see them frozen during
    the sweeps and are then relaxed on their full equations (`EXTRA_SWEEPS`).
    """
    return _with_extras(lev, u, f, maxstep,
                        lambda: _smooth(lev, u, f, sweeps, omega, maxstep, window))


def _with_extras(lev: Level, u, f, maxstep, sweep):
    """Run ``sweep()`` (five-point smoothing) with the extra couplings frozen into f,
    then relax their rows on their full equations; returns what ``sweep`` returns."""
    extra = _extra(lev, u)
    if extra is None:
        return sweep()
    rows, value = extra
    flat = f.ravel()
    flat[rows] -= value
    try:
        out = sweep()
    finally:
        flat[rows] += value
    c = lev.correction
    K.relax_rows(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, rows, c.matrix.indptr,
                 c.matrix.indices, c.matrix.data, c.c0, EXTRA_SWEEPS, maxstep)
    return out


def _smooth(lev, u, f, sweeps, omega, maxstep, window):
    if window is None and omega == 1.0 and lev.anisotropy > LINE_ANISOTROPY:
        scratch = lev.__dict__.get("_line_scratch")
        if scratch is None:                   # allocated once per level
            scratch = lev.__dict__["_line_scratch"] = [np.empty(u.shape) for _ in range(4)]
        # One alternating line sweep smooths about as well as two point sweeps.
        kernel = L.smooth_lines if u.size >= PARALLEL_NODES else L.smooth_lines_serial
        kernel(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, lev.active,
                       max(1, sweeps // 2), maxstep, *scratch)
        return 0.0
    if window is None and u.size >= PARALLEL_NODES:
        return K.smooth_parallel(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b,
                                 lev.active, sweeps, omega, maxstep)
    window = window or (0, 1 << 62, 0, 1 << 62)
    return K.smooth(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, lev.active,
                    sweeps, omega, maxstep, *window)


def smooth_ends(lev: Level, u, f, sweeps: int) -> None:
    """Extra sweeps in small windows around the plate's corners.

    The potential is singular at a plate end (like the square root of the distance for a
    thin plate), so the error there is not smooth and the coarse grid cannot remove it;
    without these local sweeps the V-cycle's convergence factor grows under refinement
    (Brandt's local relaxation).
    """
    windows = [tuple(int(v) for v in window) for window in lev.end_windows]
    if not windows:
        return

    def sweep():
        for window in windows:
            _smooth(lev, u, f, sweeps, 1.0, 1.0, window)

    _with_extras(lev, u, f, 1.0, sweep)


def _cut_arms(lev: Level):
    """Nodes with an arm that ends on the plate."""
    return (lev.tE < 1.0) | (lev.tW < 1.0) | (lev.tN < 1.0) | (lev.tS < 1.0)


def _grown(mask, steps: int):
    """``mask`` grown by ``steps`` nodes in every direction, diagonals included."""
    for _ in range(steps):
        grown = mask.copy()
        grown[1:, :] |= mask[:-1, :]
        grown[:-1, :] |= mask[1:, :]
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        mask = grown
    return mask


def _band(lev: Level):
    """The nodes within `BAND_WIDTH` nodes of an arm that ends on a Neumann plate, with
    their extra couplings as CSR arrays (rows, indptr, indices, data, c0), or None.
    Cached on the level."""
    if lev.neumann is None:
        return None
    cached = lev.__dict__.get("_band")
    if cached is None:
        band = _grown(_cut_arms(lev), BAND_WIDTH)
        corr = lev.correction
        if corr is not None:
            band.ravel()[corr.rows] = True
        rows = np.flatnonzero(band & (lev.active != 0)).astype(np.int64)
        counts = np.zeros(rows.size, dtype=np.int64)
        c0 = np.zeros(rows.size)
        indices, data = np.zeros(0, dtype=np.int64), np.zeros(0)
        if corr is not None:
            # Both row lists are sorted, so the rows' couplings stay in CSR order.
            at = np.searchsorted(rows, corr.rows)
            counts[at] = np.diff(corr.matrix.indptr)
            c0[at] = corr.c0
            indices = corr.matrix.indices.astype(np.int64)
            data = corr.matrix.data
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        cached = lev.__dict__["_band"] = (rows, indptr, indices, data, c0)
    return cached


def relax_band(lev: Level, u, f, sweeps: int | None = None) -> None:
    """Constant charge: ``sweeps`` Gauss-Seidel passes over the nodes along the plate.

    Interpolation next to a charged wall is poor: the potential is steep there, its
    slope is fixed by the charge, and the coarse grid's nodes on the plate carry no
    value. What the interpolated correction (or the full-multigrid start) gets wrong is
    a layer a few nodes thick along the plate, which the global smoother reduces only
    slowly; relaxing just that band first halves the V-cycle factor of parallel plates
    (0.12 to 0.06 at h 1/32) for a few per cent of a cycle's work. No-op on other
    levels.
    """
    band = _band(lev)
    if band is None:
        return
    sweeps = BAND_SWEEPS if sweeps is None else sweeps
    rows, indptr, indices, data, c0 = band
    K.relax_rows(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, rows, indptr, indices,
                 data, c0, sweeps, 1.0)


def _neumann_transfer(lev: Level):
    """Transfer corrections for a level whose plate is a Neumann boundary (constant
    charge), or None. Cached on the level.

    Prolongation: a weight dropped at the plate is made up by the others (1 / the sum
    of the weights kept), so a constant correction stays constant up to the plate; for a
    Dirichlet plate, and at the outer boundary, it falls to zero there instead.
    Restriction: its transpose in the inner product of the nodes' own control volumes,
    which next to the plate differ from the dual cells (`Level.volume_ratio`). Both
    differ from the plain transfers only near the plate, so they are applied as
    corrections at those nodes: (flat indices, 1/sum, 1/sum * volume ratio, volume
    ratio).
    """
    if lev.neumann is None:
        return None
    cached = lev.__dict__.get("_neumann_transfer")
    if cached is None:
        ii, jj = np.nonzero(_grown(_cut_arms(lev), 1))
        sums = np.zeros(ii.size)
        T.weight_sums_at(lev.cE, lev.cW, lev.cN, lev.cS, lev.active, lev.wx, lev.wy, ii, jj,
                         sums)
        scale = np.where(sums > 0.0, 1.0 / np.where(sums > 0.0, sums, 1.0), 0.0)
        # Inactive nodes keep their (zero) correction.
        scale = np.where(lev.active[ii, jj] != 0, scale, 1.0)
        flat = ii * lev.shape[1] + jj
        ratio = lev.volume_ratio[ii, jj]
        cached = lev.__dict__["_neumann_transfer"] = (flat, scale, scale * ratio, ratio)
    return cached


def restrict(fine: Level, coarse: Level, rf, rc):
    kernel = T.restrict if rf.size >= PARALLEL_NODES else T.restrict_serial
    nt = _neumann_transfer(fine)
    if nt is not None:
        flat, _, factor, _ = nt
        view = rf.ravel()
        kept = view[flat]
        view[flat] = kept * factor
    try:
        kernel(rf, fine.cE, fine.cW, fine.cN, fine.cS, fine.active, fine.wx, fine.wy,
               fine.vx, fine.vy, coarse.vx, coarse.vy, rc)
    finally:
        if nt is not None:
            view[flat] = kept
    ntc = _neumann_transfer(coarse)
    if ntc is not None:
        rc.ravel()[ntc[0]] /= ntc[3]


def prolong_add(fine: Level, ec, uf):
    kernel = T.prolong_add if uf.size >= PARALLEL_NODES else T.prolong_add_serial
    nt = _neumann_transfer(fine)
    if nt is None:
        kernel(ec, fine.cE, fine.cW, fine.cN, fine.cS, fine.active, fine.wx, fine.wy, uf)
        return
    flat, scale, _, _ = nt
    view = uf.ravel()
    before = view[flat]
    kernel(ec, fine.cE, fine.cW, fine.cN, fine.cS, fine.active, fine.wx, fine.wy, uf)
    view[flat] = before + scale * (view[flat] - before)


def interpolate(fine: Level, uc, uf):
    T.interpolate(uc, fine.wx, fine.wy, uf)


def norm(lev: Level, r) -> float:
    return K.norm2(r, lev.active, lev.h)


class Workspace:
    """Per-level scratch arrays, allocated once per solve."""

    def __init__(self, levels: list[Level]):
        self.u = [lev.fixed.copy() for lev in levels]
        self.f = [np.zeros(lev.shape) for lev in levels]
        self.r = [np.zeros(lev.shape) for lev in levels]
        self.u_start = [np.zeros(lev.shape) for lev in levels]
        self.tmp = [np.zeros(lev.shape) for lev in levels]


# Krylov acceleration of the V-cycles (`Acceleration`): how many earlier iterates the
# new one is combined with. Measured (constant charge, thin plate L 10, D 1, 90 deg, s 5,
# tips graded): V-cycle factor 0.11 / 0.15 at h 1/64 / 1/128 without, 0.03-0.05 /
# 0.05-0.09 with 2 (1 gives 0.06-0.09 at h 1/64, 3 no more than 2).
ACCELERATION_DEPTH = 2


class Acceleration:
    """Nonlinear Krylov acceleration of the V-cycles on one level (Washio & Oosterlee,
    "Krylov subspace acceleration for nonlinear multigrid schemes", ETNA 6, 1997).

    A few error components can converge slowly while all others fall fast: near a graded
    plate tip the error that jumps across the slit (the crack's singular function) is
    one. After each V-cycle the new iterate u is combined with the `ACCELERATION_DEPTH`
    earlier ones, u + sum beta_i (u_i - u), with the beta that minimise the linearised
    residual |r + sum beta_i (r_i - r)|; the combination replaces u only if its true
    (nonlinear) residual is smaller, so a step can never make things worse. Cost per
    cycle: one residual and a few vector operations.
    """

    def __init__(self, lev: Level, depth: int = ACCELERATION_DEPTH):
        self.lev, self.depth = lev, depth
        self.slots: list[int] = []              # slots in use, newest first
        if depth:
            self.past_u = np.empty((depth,) + lev.shape)
            self.past_r = np.empty((depth,) + lev.shape)
            self.partial = np.empty((lev.shape[0], depth * depth + depth))
            self.trial = np.empty(lev.shape)
            self.trial_r = np.empty(lev.shape)

    def step(self, u, f, r, res: float) -> float:
        """Accelerate the iterate u (residual r, norm res) in place; returns the norm of
        the residual u then has."""
        if self.depth == 0:
            return res
        k = len(self.slots)
        if k:
            slots = np.array(self.slots, dtype=np.int64)
            A.gram_rows(r, self.past_r, slots, self.partial)
            sums = self.partial[:, :k * k + k].sum(axis=0)
            beta = np.linalg.lstsq(sums[:k * k].reshape(k, k), sums[k * k:], rcond=1e-10)[0]
            # Zero change at inactive nodes: there every iterate holds the fixed value.
            A.combine(u, self.past_u, slots, beta, self.trial)
            residual(self.lev, self.trial, f, self.trial_r)
            res_trial = norm(self.lev, self.trial_r)
            if res_trial < res:
                np.copyto(u, self.trial)
                np.copyto(r, self.trial_r)
                res = res_trial
        slot = self.slots.pop() if k == self.depth else k   # reuse the oldest slot
        np.copyto(self.past_u[slot], u)
        np.copyto(self.past_r[slot], r)
        self.slots.insert(0, slot)
        return res


def truncation_norm(levels: list[Level], u) -> float:
    """Norm of A_c(I u) - R A(u) on the level below ``levels[0]``.

    This is the tau correction FAS would put on the coarse grid, about 3 times the fine
    truncation error for a second-order scheme once u is near the discrete solution.
    """
    fine, coarse = levels[0], levels[1]
    au = np.zeros(fine.shape)
    operator(fine, u, au)
    rau = np.zeros(coarse.shape)
    restrict(fine, coarse, au, rau)
    uc = np.zeros(coarse.shape)
    T.inject(u, uc)
    acu = np.zeros(coarse.shape)
    operator(coarse, uc, acu)
    return norm(coarse, acu - rau)


def coarse_solve(lev: Level, u, f, r) -> None:
    residual(lev, u, f, r)
    r0 = norm(lev, r)
    for _ in range(COARSE_SWEEPS // 50):
        smooth(lev, u, f, 50)
        residual(lev, u, f, r)
        if norm(lev, r) <= COARSE_REDUCTION * r0 or norm(lev, r) < 1e-300:
            return


def vcycle(levels: list[Level], ws: Workspace, k: int, presmooth: int, postsmooth: int) -> float:
    """One FAS V-cycle on level k; the level's equation is A(u) = f with u, f in ``ws``.

    Returns the norm of the tau correction A_c(I u) - R A(u) that FAS puts on the coarse
    right-hand side: about 3 times the truncation error of level k for a second-order
    scheme (see `pbgrid.solver`); 0 on the coarsest level.
    """
    lev, u, f, r = levels[k], ws.u[k], ws.f[k], ws.r[k]
    if k == len(levels) - 1:
        coarse_solve(lev, u, f, r)
        return 0.0
    coarse = levels[k + 1]
    uc, fc, u_start = ws.u[k + 1], ws.f[k + 1], ws.u_start[k + 1]
    smooth(lev, u, f, presmooth)
    smooth_ends(lev, u, f, END_SWEEPS)
    residual(lev, u, f, r)
    T.inject(u, uc)
    np.copyto(u_start, uc)
    restrict(lev, coarse, r, fc)         # fc = R r
    operator(coarse, uc, ws.tmp[k + 1])
    fc += ws.tmp[k + 1]                  # fc = A_c(I u) + R (f - A u)
    restrict(lev, coarse, f, ws.tmp[k + 1])   # tau = fc - R f
    tau = norm(coarse, fc - ws.tmp[k + 1])
    vcycle(levels, ws, k + 1, presmooth, postsmooth)
    uc -= u_start                        # the coarse correction
    prolong_add(lev, uc, u)
    relax_band(lev, u, f)
    # Global, then local (as before the restriction): the local sweeps around the plate
    # ends come last, so the residual the cycle leaves there is their own. Measured at
    # constant charge: V-cycle factor 0.078 -> 0.060 (parallel), 0.062 -> 0.038 (s 60).
    smooth(lev, u, f, postsmooth)
    smooth_ends(lev, u, f, END_SWEEPS)
    return tau

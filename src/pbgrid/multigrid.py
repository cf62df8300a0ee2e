"""Full multigrid with the full approximation scheme (FAS) on a list of `Level` records.

The pieces of a cycle (smoothing, transfers, the Krylov acceleration of the cycles), one
recursive `vcycle`, and the driver `solve_fas`: full multigrid up the levels, then
V-cycles until the nonlinear residual is a small fraction of the truncation error.
"""

from __future__ import annotations

import numba
import numpy as np

from . import operator as OP
from ._kernels import accel as A
from ._kernels import stencil as K
from ._kernels import transfer as T
from ._kernels._config import threaded
from .errors import ConvergenceError
from .grid import Level
from .settings import NUMERICS

__all__ = ["solve_fas", "solve_fas_from", "extrapolated_start", "vcycle", "smooth", "smooth_ends", "relax_band", "restrict",
           "prolong_add", "interpolate", "norm", "truncation_norm", "coarse_solve",
           "Workspace", "Acceleration", "stop_target", "fail"]


# ------------------------------------------------------------------ smoothing
def smooth(lev: Level, u, f, sweeps: int, omega: float = 1.0, maxstep: float | None = None,
           window=None, scratch=None) -> float:
    """Nonlinear smoothing sweeps on a level (the method is picked from the grid).

    Point red-black Gauss-Seidel/SOR on nearly isotropic grids; with omega = 1 on a
    stretched grid, alternating zebra line relaxation (`pbgrid._kernels.stencil`, two
    arrays of ``scratch``; allocated when not given). Rows with extra couplings (constant
    charge) see them frozen during the sweeps and are then relaxed on their full
    equations (`Numerics.extra_sweeps`).
    """
    maxstep = NUMERICS.max_step if maxstep is None else maxstep
    return _with_extras(lev, u, f, maxstep,
                        lambda: _smooth(lev, u, f, sweeps, omega, maxstep, window, scratch))


def _with_extras(lev: Level, u, f, maxstep, sweep):
    """Run ``sweep()`` (five-point smoothing) with the extra couplings frozen into f,
    then relax their rows on their full equations; returns what ``sweep`` returns."""
    extra = OP.coupling_values(lev, u)
    if extra is None:
        return sweep()
    rows, value = extra
    flat = f.ravel()
    flat[rows] -= value
    try:
        out = sweep()
    finally:
        flat[rows] += value
    c = lev.couplings
    K.relax_rows(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, rows, c.matrix.indptr,
                 c.matrix.indices, c.matrix.data, c.c0, NUMERICS.extra_sweeps, maxstep)
    return out


def _stencil(lev: Level):
    return lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, lev.active


def _smooth(lev, u, f, sweeps, omega, maxstep, window, scratch):
    if window is None and omega == 1.0 and lev.anisotropy > NUMERICS.line_anisotropy:
        scratch = scratch or [np.empty(u.shape) for _ in range(2)]
        # Point sweeps barely smooth along elongated cells (the small gap's rows: see
        # test_multigrid_on_graded_grid_for_small_gap); one alternating line sweep
        # smooths about as well as two point sweeps.
        if threaded(u.size):
            K.smooth_lines(u, f, *_stencil(lev), max(1, sweeps // 2), maxstep, *scratch,
                           numba.get_num_threads())
        else:
            K.smooth_lines_serial(u, f, *_stencil(lev), max(1, sweeps // 2), maxstep, *scratch)
        return 0.0
    if window is None and threaded(u.size):
        return K.smooth_parallel(u, f, *_stencil(lev), sweeps, omega, maxstep)
    window = window or (0, 1 << 62, 0, 1 << 62)
    return K.smooth(u, f, *_stencil(lev), sweeps, omega, maxstep, *window)


def smooth_ends(lev: Level, u, f, sweeps: int) -> None:
    """Extra sweeps in small windows around the plate's corners.

    The potential is singular at a plate end (like the square root of the distance for a
    thin plate), so the error there is not smooth and the coarse grid cannot remove it;
    without these local sweeps the V-cycle's convergence factor grows under refinement
    (Brandt's local relaxation;
    tests/test_solver.py::test_end_windows_keep_the_factor_from_growing).
    """
    windows = [tuple(int(v) for v in window) for window in lev.end_windows]
    if not windows:
        return
    maxstep = NUMERICS.max_step

    def sweep():
        for window in windows:
            _smooth(lev, u, f, sweeps, 1.0, maxstep, window, None)

    _with_extras(lev, u, f, maxstep, sweep)


def relax_band(lev: Level, u, f, sweeps: int | None = None) -> None:
    """Constant charge: ``sweeps`` Gauss-Seidel passes over the nodes along the plate.

    Interpolation next to a charged wall is poor: the potential is steep there, its
    slope is fixed by the charge, and the coarse grid's nodes on the plate carry no
    value. What the interpolated correction (or the full-multigrid start) gets wrong is
    a layer a few nodes thick along the plate, which the global smoother reduces only
    slowly; relaxing just that band, on its full equations, costs a few per cent of a
    cycle (tests/test_charge.py::test_band_relaxation_solves_the_band_on_its_full_equations).
    No-op on other levels.
    """
    if lev.charge is None:
        return
    band = lev.charge.band
    sweeps = NUMERICS.band_sweeps if sweeps is None else sweeps
    K.relax_rows(u, f, lev.cE, lev.cW, lev.cN, lev.cS, lev.cC, lev.b, band.rows,
                 band.indptr, band.indices, band.data, band.c0, sweeps, NUMERICS.max_step)


# ------------------------------------------------------------------ transfers
def _transfer_arrays(lev: Level):
    return lev.cE, lev.cW, lev.cN, lev.cS, lev.active, lev.wx, lev.wy


def restrict(fine: Level, coarse: Level, rf, rc) -> None:
    """rc = R rf: the dual-cell transpose of `prolong_add`, in the control volumes'
    inner product next to a Neumann plate (`pbgrid.grid.level.NeumannTransfer`)."""
    kernel = T.restrict if threaded(rf.size) else T.restrict_serial
    nt = None if fine.charge is None else fine.charge.transfer
    if nt is not None:
        view = rf.ravel()
        kept = view[nt.flat]
        view[nt.flat] = kept * nt.restrict_factor
    try:
        kernel(rf, *_transfer_arrays(fine), fine.vx, fine.vy, coarse.vx, coarse.vy, rc)
    finally:
        if nt is not None:
            view[nt.flat] = kept
    if coarse.charge is not None:
        ntc = coarse.charge.transfer
        rc.ravel()[ntc.flat] /= ntc.volume_ratio


def prolong_add(fine: Level, ec, uf) -> None:
    """uf += P ec; next to a Neumann plate the weights kept are scaled to sum to 1."""
    kernel = T.prolong_add if threaded(uf.size) else T.prolong_add_serial
    if fine.charge is None:
        kernel(ec, *_transfer_arrays(fine), uf)
        return
    nt = fine.charge.transfer
    view = uf.ravel()
    before = view[nt.flat]
    kernel(ec, *_transfer_arrays(fine), uf)
    view[nt.flat] = before + nt.scale * (view[nt.flat] - before)


def interpolate(fine: Level, uc, uf) -> None:
    """uf = bilinear interpolation of uc (the full-multigrid start)."""
    T.interpolate(uc, fine.wx, fine.wy, uf)


def norm(lev: Level, r) -> float:
    return K.norm2(r, lev.active, lev.h)


class Workspace:
    """Per-level arrays of a solve, allocated once: iterate, right-hand side, residual,
    the coarse iterate before the cycle, a temporary, and the line smoother's scratch
    on stretched levels."""

    def __init__(self, levels: list[Level]):
        self.u = [lev.fixed.copy() for lev in levels]
        self.f = [np.zeros(lev.shape) for lev in levels]
        self.r = [np.zeros(lev.shape) for lev in levels]
        self.u_start = [np.zeros(lev.shape) for lev in levels]
        self.tmp = [np.zeros(lev.shape) for lev in levels]
        self.lines = [[np.empty(lev.shape) for _ in range(2)]
                      if lev.anisotropy > NUMERICS.line_anisotropy else None for lev in levels]


class Acceleration:
    """Nonlinear Krylov acceleration of the V-cycles on one level (Washio & Oosterlee,
    "Krylov subspace acceleration for nonlinear multigrid schemes", ETNA 6, 1997).

    A few error components can converge slowly while all others fall fast: near a graded
    plate tip the error that jumps across the slit (the crack's singular function) is
    one. After each V-cycle the new iterate u is combined with the ``depth`` earlier ones
    (default `Numerics.acceleration_depth`), u + sum beta_i (u_i - u), with the beta that
    minimise the linearised residual |r + sum beta_i (r_i - r)|; the combination replaces
    u only if its true (nonlinear) residual is smaller. Cost per cycle: one residual and a
    few vector operations. Guarded by
    tests/test_charge.py::test_acceleration_lowers_the_cycle_factor_near_graded_tips.
    """

    def __init__(self, lev: Level, depth: int | None = None):
        depth = NUMERICS.acceleration_depth if depth is None else depth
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
            beta = np.linalg.lstsq(sums[:k * k].reshape(k, k), sums[k * k:],
                                   rcond=NUMERICS.acceleration_rcond)[0]
            # Zero change at inactive nodes: there every iterate holds the fixed value.
            A.combine(u, self.past_u, slots, beta, self.trial)
            OP.residual(self.lev, self.trial, f, self.trial_r)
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


# ------------------------------------------------------------------ the cycle
def truncation_norm(levels: list[Level], u) -> float:
    """Norm of A_c(I u) - R A(u) on the level below ``levels[0]``.

    This is the tau correction FAS would put on the coarse grid, about
    `Numerics.tau_ratio` times the fine truncation error for a second-order scheme once u
    is near the discrete solution.
    """
    fine, coarse = levels[0], levels[1]
    au = np.zeros(fine.shape)
    OP.apply(fine, u, au)
    rau = np.zeros(coarse.shape)
    restrict(fine, coarse, au, rau)
    uc = np.zeros(coarse.shape)
    T.inject(u, uc)
    acu = np.zeros(coarse.shape)
    OP.apply(coarse, uc, acu)
    return norm(coarse, acu - rau)


def coarse_solve(lev: Level, u, f, r, scratch=None) -> None:
    """Smooth the coarsest level until its residual has fallen by
    `Numerics.coarse_reduction`, or has stalled (fallen by less than a factor
    `Numerics.coarse_stall` over `Numerics.coarse_check` sweeps: round-off, once the
    cycles have converged the coarse problem), or `Numerics.coarse_sweeps` are spent."""
    OP.residual(lev, u, f, r)
    r0 = last = norm(lev, r)
    check = NUMERICS.coarse_check
    for _ in range(NUMERICS.coarse_sweeps // check):
        smooth(lev, u, f, check, scratch=scratch)
        OP.residual(lev, u, f, r)
        now = norm(lev, r)
        if now <= NUMERICS.coarse_reduction * r0 or now < 1e-300:
            return
        if now > NUMERICS.coarse_stall * last:
            return
        last = now


def vcycle(levels: list[Level], ws: Workspace, k: int, presmooth: int, postsmooth: int) -> float:
    """One FAS V-cycle on level k; the level's equation is A(u) = f with u, f in ``ws``.

    Returns the norm of the tau correction A_c(I u) - R A(u) that FAS puts on the coarse
    right-hand side (see `truncation_norm`); 0 on the coarsest level.
    """
    lev, u, f, r = levels[k], ws.u[k], ws.f[k], ws.r[k]
    if k == len(levels) - 1:
        coarse_solve(lev, u, f, r, ws.lines[k])
        return 0.0
    coarse = levels[k + 1]
    uc, fc, u_start = ws.u[k + 1], ws.f[k + 1], ws.u_start[k + 1]
    smooth(lev, u, f, presmooth, scratch=ws.lines[k])
    smooth_ends(lev, u, f, NUMERICS.end_sweeps)
    OP.residual(lev, u, f, r)
    T.inject(u, uc)
    np.copyto(u_start, uc)
    restrict(lev, coarse, r, fc)         # fc = R r
    OP.apply(coarse, uc, ws.tmp[k + 1])
    fc += ws.tmp[k + 1]                  # fc = A_c(I u) + R (f - A u)
    restrict(lev, coarse, f, ws.tmp[k + 1])   # tau = fc - R f
    tau = norm(coarse, fc - ws.tmp[k + 1])
    vcycle(levels, ws, k + 1, presmooth, postsmooth)
    uc -= u_start                        # the coarse correction
    prolong_add(lev, uc, u)
    relax_band(lev, u, f)
    # Global, then local (as before the restriction): the local sweeps around the plate
    # ends come last, so the residual the cycle leaves there is their own, which lowers
    # the factor (test_multigrid_on_graded_grid_for_small_gap).
    smooth(lev, u, f, postsmooth, scratch=ws.lines[k])
    smooth_ends(lev, u, f, NUMERICS.end_sweeps)
    return tau


# ------------------------------------------------------------------ the driver
def stop_target(tau: float, rtol: float, atol: float) -> float:
    """The residual norm a solve stops at: rtol times the truncation-error estimate
    ``tau``, or ``atol`` if larger."""
    return max(atol, rtol * tau)


def fail(method: str, residual: float, target: float, iterations: int):
    what = "V-cycles" if method == "fas" else "sweeps"
    raise ConvergenceError(
        f"{method.upper()} did not converge: residual {residual:.3e} after {iterations} "
        f"{what}, target {target:.3e}", residual=residual, target=target,
        iterations=iterations)


def solve_fas(levels: list[Level], f, rtol: float, atol: float, maxiter: int,
              presmooth: int, postsmooth: int, callback=None, nested: bool = False):
    """Full multigrid for A(u) = f on ``levels`` (finest first).

    Returns (u, residual history, V-cycles, truncation-error estimate) of the finest
    level. With ``nested`` every level is converged in turn, coarse to fine, and a list
    of those tuples is returned, finest first; otherwise the coarser levels get one
    V-cycle each, as in textbook FMG.
    """
    ws = Workspace(levels)
    ws.f[0][:] = f
    for k in range(len(levels) - 1):
        restrict(levels[k], levels[k + 1], ws.f[k], ws.f[k + 1])
    last = len(levels) - 1
    coarse_solve(levels[last], ws.u[last], ws.f[last], ws.r[last], ws.lines[last])
    results = []
    for k in range(last - 1, -1, -1):
        cycled = k == 0 or nested
        _start_from_coarser(levels, ws, k, NUMERICS.fmg_band_sweeps if cycled
                            else NUMERICS.band_sweeps)
        if cycled:
            results.append(_cycle_to_tolerance(levels, ws, k, rtol, atol, maxiter, presmooth,
                                               postsmooth, callback if k == 0 else None))
        else:
            vcycle(levels, ws, k, presmooth, postsmooth)
    return results[::-1] if nested else results[0]


def _start_from_coarser(levels, ws, k: int, band_sweeps: int) -> None:
    """Level k's start: the next coarser level's iterate interpolated, the fixed nodes
    set, the band along a Neumann plate relaxed."""
    lev = levels[k]
    interpolate(lev, ws.u[k + 1], ws.u[k])
    inactive = lev.active == 0
    ws.u[k][inactive] = lev.fixed[inactive]
    relax_band(lev, ws.u[k], ws.f[k], band_sweeps)


def extrapolated_start(lev: Level, u, coarser_u, share: float, out) -> None:
    """out = u + share (u - coarser_u) on the active nodes of ``lev``, the difference taken
    at the coarser level's nodes and interpolated: a prediction of the next finer grid's
    solution, a discretisation error of order p changing by 2^-p of the last change
    (the interpolated coarser solution would put its own interpolation error into the
    difference, which is of the size of the change itself)."""
    change = u[::2, ::2] - coarser_u
    interpolate(lev, change, out)
    active = lev.active != 0
    out[active] = u[active] + share * out[active]
    out[~active] = u[~active]


def solve_fas_from(levels: list[Level], coarse_u, rtol: float, atol: float, maxiter: int,
                   presmooth: int, postsmooth: int, callback=None, coarser_u=None):
    """A(u) = 0 on the finest of ``levels``, started from ``coarse_u``, the converged
    solution of the next coarser level (``levels[1]``): the last step of a nested full
    multigrid, for a ladder that adds one grid at a time on top of a hierarchy it has
    already solved. Given ``coarser_u``, the converged solution of ``levels[2]``, the
    start is extrapolated (`extrapolated_start`). Returns what `solve_fas` returns."""
    ws = Workspace(levels)
    if coarser_u is None:
        np.copyto(ws.u[1], coarse_u)
    else:
        if len(levels) < 3 or np.shape(coarser_u) != levels[2].shape:
            raise ValueError(f"coarser_u has shape {np.shape(coarser_u)}; the solution of "
                             f"levels[2] is wanted, shape "
                             f"{levels[2].shape if len(levels) > 2 else 'none'}")
        extrapolated_start(levels[1], coarse_u, coarser_u, NUMERICS.fmg_extrapolation,
                           ws.u[1])
    _start_from_coarser(levels, ws, 0, NUMERICS.fmg_band_sweeps)
    return _cycle_to_tolerance(levels, ws, 0, rtol, atol, maxiter, presmooth, postsmooth,
                               callback)


def _cycle_to_tolerance(levels, ws, k, rtol, atol, maxiter, presmooth, postsmooth, callback):
    lev, u, f, r = levels[k], ws.u[k], ws.f[k], ws.r[k]
    history = []
    acceleration = Acceleration(lev)
    for it in range(1, maxiter + 1):
        tau = vcycle(levels, ws, k, presmooth, postsmooth) / NUMERICS.tau_ratio
        OP.residual(lev, u, f, r)
        res = acceleration.step(u, f, r, norm(lev, r))
        history.append(res)
        if callback is not None:
            callback(it, res)
        if not np.isfinite(res):
            fail("fas", res, stop_target(tau, rtol, atol), it)
        if res <= stop_target(tau, rtol, atol):
            return u.copy(), history, it, tau
    fail("fas", res, stop_target(tau, rtol, atol), maxiter)

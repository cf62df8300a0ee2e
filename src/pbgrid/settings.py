"""The numerics settings record: every constant that changes a computed force.

A table file stores this record (`Numerics.as_dict`) and its `version`, so that each of its
entries can be reproduced, and a resumed build can refuse a journal written under other
settings. Change a value here and the version must change with it. The modules read
their constants from `NUMERICS` (and from nowhere else); the ones that do not change a
result (thread thresholds, patch sizes whose output is bit-identical) live with their code.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

__all__ = ["Numerics", "NUMERICS"]


@dataclass(frozen=True)
class Numerics:
    """Constants of the grids, the solver and the force ladder (dimensionless units)."""

    version: str = "6"

    # --- grid lines (`pbgrid.grid.coordinates`) ---------------------------------------
    margin: float = 7.0
    """Distance from the plate to the outer boundary, where u = 0: the error of that far
    condition decays like exp(-2 margin) near the plates."""
    on_plate: float = 1e-7
    """Distance below which a node counts as on the plate. Absolute, so the same node is
    classified the same way on every level."""
    grading: float = 1.0
    """Growth of the cells away from the plate ends and the gap, in nominal spacings per
    Debye length: neighbouring cells then differ by a factor 1 + grading h at most."""
    far_start: float = 2.0
    far_factor: float = 4.0
    """Beyond ``far_start`` Debye lengths outside the plate's extent (its double layer has
    decayed to exp(-2) there) cells may grow to ``far_factor`` nominal spacings."""
    corner_length: float = 0.25
    corner_grading: float = 4.0
    """Corner-graded corners (`pbgrid.grid.corner_graded`) get cells of the fine size
    times min(1, h / ``corner_length``), i.e. ~h^2 once h is below it, growing by
    ``corner_grading`` h per Debye length; about twice the nodes for a second-order
    force."""
    samples_per_cell: int = 64
    """Points per target cell at which the stretched coordinate is integrated."""

    # --- relaxation windows and the constant-charge boundary (`pbgrid.grid`) -----------
    end_window: int = 8
    """Half-width, in cells, of the window of extra relaxation around each plate corner."""
    charge_window: float = 1.0
    charge_end_window: int = 16
    """Constant-charge plates leave a slowly converging error over a wider zone around
    their tips, so their windows reach ``charge_window`` Debye lengths, from
    ``end_window`` up to ``charge_end_window`` cells."""
    ghost_width: float = 0.25
    """Where lines of tiny cells through two corners cross away from the plate (cells
    narrower than ghost_width h both ways), a relaxation window of its own: the global
    smoother barely reaches such a patch."""
    tip_radius: float = 1.0
    tip_annulus: float = 0.25
    tip_fit: int = 3
    tip_fit_min: int = 20
    """Thin tips' charge correction: the singular function's charge is summed over a
    smooth window of radius tip_radius h, its coefficient fitted on the nodes from
    tip_annulus tip_radius h to tip_radius h out, or on the block of tip_fit cells
    to each side when that annulus holds fewer than tip_fit_min nodes."""
    fit_min: int = 8
    fit_pivot: float = 1e-12
    fit_corner: float = 2.0
    """The boundary fit of inclined faces needs fit_min usable nodes and a Cholesky pivot
    above fit_pivot times the largest; within fit_corner cells of a thick plate's corner
    the low-order derivative is kept (the field is singular there)."""

    # --- multigrid (`pbgrid.multigrid`) ------------------------------------------------
    presmooth: int = 2
    postsmooth: int = 2
    max_cycles: int = 60
    coarse_reduction: float = 1e-6
    coarse_sweeps: int = 5000
    coarse_check: int = 50
    coarse_stall: float = 0.99
    """The coarsest grid is smoothed, checked every coarse_check sweeps, until its
    residual has fallen by coarse_reduction (or coarse_sweeps run out), so the cycle's
    quality never hinges on it; it stops early when a check finds the residual fallen by
    less than a factor coarse_stall (round-off: late in a solve the coarse residual
    starts near it, and 5000 sweeps were a quarter of a solve's time)."""
    end_sweeps: int = 16
    """Local sweeps around each plate corner per smoothing step (the error at a singular
    plate end is not smooth, so the coarse grid cannot remove it)."""
    extra_sweeps: int = 1
    band_sweeps: int = 10
    band_width: int = 2
    fmg_band_sweeps: int = 50
    """Passes over the rows with extra couplings after each smoothing step; over a band
    of band_width nodes along a Neumann plate after each prolongation, and fmg_band_sweeps
    after the full-multigrid interpolation onto a level that is then cycled (its error
    along a long plate needs more)."""
    fmg_extrapolation: float = 0.5
    """A ladder's grid after its second starts from the grid below it plus this share of
    the change between the two grids below (interpolated from the coarser of them): the
    change the grid will make, for errors of first order (the plate ends); 0.25 would be
    second order's. Measured in docs/numerics.md ("Starting a finer grid")."""
    line_anisotropy: float = 1.5
    """Cells more elongated than this get line relaxation instead of point Gauss-Seidel."""
    max_step: float = 1.0
    """Largest Newton step a smoother takes at a node: an early iterate of a large
    potential can overshoot, and cosh grows fast enough that it may not come back."""
    acceleration_depth: int = 2
    acceleration_rcond: float = 1e-10
    """Earlier iterates each V-cycle is combined with (Krylov acceleration) and the cutoff
    of its least-squares step."""
    tau_ratio: float = 3.0
    """The FAS tau correction is about this many times the truncation error of a
    second-order scheme; the solver's tolerance is relative to tau / tau_ratio."""
    sor_check: int = 25
    sor_sweeps: int = 200_000

    # --- the force ladder (`pbgrid.refine.compute_force`) ------------------------------
    ladder_rtol: float = 1e-5
    ladder_rtol_max: float = 1e-3
    """Solver tolerance on the ladder's grids (relative to the truncation-error estimate):
    on bisected grids the requested accuracy, within ``ladder_rtol`` and
    ``ladder_rtol_max``; ``ladder_rtol`` is also the least tolerance on corner-graded
    grids (``ladder_graded_share``) and the tolerance for the isolated plates of the far
    field. The extrapolation weights amplify algebraic error, but at accuracy 1e-3 a
    tolerance of 1e-3 moved the force by at most 5e-6 relative on five thin
    constant-potential cases across the entry sample's range, for one or two V-cycles
    fewer per grid than 1e-5 (`pbgrid.refine.ladder_rtol`). Looser is not worth it
    (benchmarks/sweep_rtol.py, the 40 constant-potential entries of the entry sample):
    all on bisected grids, 1e-2 cuts their mean time by 22 % but moves totals by up to a
    third of their error estimate, and 3e-2 or 0.1 make the ladder erratic (estimates
    0.08-12 times the default's, totals moved by up to five estimates, no time saved)."""
    ladder_graded_share: float = 0.1
    ladder_rtol_graded_max: float = 1e-4
    """On corner-graded grids the ladder's tolerance is ladder_graded_share of the
    accuracy, within ``ladder_rtol`` and ladder_rtol_graded_max: their truncation estimate
    is dominated by the tiny corner cells, so the tolerance that serves bisected grids is
    too loose there. On the entry benchmark's 20 charged entries, against 1e-5 (the rule
    until numerics version 6), 1e-4 moved the totals by at most 0.02 of their estimates
    and cut the mean time by a fifth; 1e-3 moved one by 0.67 (docs/numerics.md)."""
    estimate_floor: float = 0.02
    """Least error estimate, as a fraction of the distance between the finest grid and
    the extrapolation."""
    charge_change_share: float = 1.0 / 3.0
    """Constant charge: least error estimate, as a fraction of the change between the two
    finest grids. A third is the finest grid's own error under second-order convergence
    at ratio 2 (the Richardson correction), so the extrapolation is not trusted beyond the
    finest grid. Calibrated on the entry benchmark's 20 charged entries
    (benchmarks/calibrate_charge.py): it saves a grid on 8 of them, where the true error
    against solves to a fifth of the estimate is at most 0.48 of it (the six that can be
    solved so, tests/test_charge.py and tests/test_honesty.py); the whole change, the rule
    before, was 10-16x the true error on thick plates."""
    max_unknowns: int = 16_000_000
    ladder_spacing: float = 0.25
    ladder_cells: int = 16
    """The ladder's coarsest nominal spacing is at most ladder_spacing and gives
    ladder_cells cells along the plate."""
    ladder_gap_cells: int = 8
    ladder_screening: float = 2.0
    """The ladder's coarsest grid resolves the gap with ladder_gap_cells cells and the
    surface layer with cells of at most ladder_screening screening lengths 1/sqrt(cosh u0)
    (u0: the isolated plate's potential)."""
    ladder_restarts: int = 2
    """A ladder whose grids leave the maximum principle's bounds before its first estimate
    (a coarse start that does not resolve the screening layer, as for length 50, gap 10,
    90 degrees, s 17, thickness 0.1) starts again on grids twice as fine, at most this
    many times and within the budget."""
    ladder_grids: int = 4
    """Grids the first ladder must fit in the node budget (a bisected ladder's first
    estimate needs four)."""
    crop_distance: float = 5.0
    """At accuracy 1e-3 compute_force crops the box this many Debye lengths above the
    plates' lowest point (`pbgrid.refine.crop_distance`): the force moves by about
    exp(-2 distance), at most 2.4e-5 relative at 5 (tests/test_crop.py)."""
    force_atol: float = 1e-4
    """compute_force's default absolute floor of the target, n0 kT lambda_D per unit
    depth (docs/numerics.md: about 1/1800 of the thermal force kT / lambda_D on a
    platelet 100 nm deep, at any salt concentration)."""
    solve_cells: int = 16
    thickness_cells: int = 4
    """`pbgrid.solver.default_spacing`: solve_cells cells along the plate (at most 1 /
    solve_cells), thickness_cells across a thick plate."""

    # --- weak overlap (`pbgrid.farfield`) --------------------------------------------
    far_reflection: float = 2.0
    far_secular: float = 4.0
    """The superposition force's relative error against the exact 1D pressure is bounded
    by (far_reflection + far_secular tanh^2(u/4) gap) exp(-gap) at every gap from 3 on
    (constant potential u0 0.5-700, constant charge s 0.1-1000): far_reflection is each
    plate's reflection of the other's field, the tanh^2 term the nonlinearity across
    the gap."""
    far_safety: float = 10.0
    """How far below the requested accuracy each far-field approximation's own error
    is kept; it sets the switch gap (`pbgrid.farfield.switch_gap`)."""
    far_min_contour: float = 4.0
    far_contour_clearance: float = 1.0
    far_isolation_clearance: float = 1.0
    """The contour around the isolated plate lies at least far_min_contour Debye lengths
    out; the mid-plane keeps far_contour_clearance beyond it, and the isolated plate is
    solved as a pair whose mid-plane is far_isolation_clearance beyond the contour."""
    far_first_grids: int = 4
    far_max_grids: int = 8
    """Grids of the isolated plate's ladder: at least far_first_grids (an estimate from
    three missed a 4.7e-3 error at accuracy 1e-2), at most far_max_grids."""
    far_tail: float = 12.0
    """The mid-plane is integrated out to far_tail Debye lengths beyond its nearest
    distance from the plate (exp(-2 far_tail) of the peak traction)."""
    zero_gap: float = 800.0
    """From this gap on the force is below the smallest float64 for any plate the budget
    allows (exp(-800) = 3.6e-348) and is 0 without a solve."""

    def as_dict(self) -> dict:
        """The record as plain JSON-serialisable values."""
        return asdict(self)

    @property
    def fingerprint(self) -> str:
        """A short hash of the whole record, for journals and file attributes."""
        text = json.dumps(self.as_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


NUMERICS = Numerics()

"""Accuracy of pbgrid against exact solutions, against itself and between its two integrals.

    python benchmarks/bench_accuracy.py [--quick] [--out PATH]

The figures of the README's accuracy table and of docs/validation.md come from here
(through benchmarks/make_docs.py); nothing in those tables is typed in by hand. Every
check uses the public API (`pbgrid.solve`, `midplane_force`, `contour_force`,
`compute_force`) and the exact 1D solutions of `pbgrid.gallery`, except the manufactured
solutions, which need a source term that the public `solve` does not take (see
`manufactured`).

Checks (each a JSON record with its figures, the test that guards it and its seconds):
  manufactured_*   -lap(u) + sinh(u) = f with a smooth u_exact on the box and the plate
                   (Dirichlet value or charge -du/dn taken from it): max-norm error on
                   grids bisected from h 1/8, and the fitted order.
  gouy_chapman     a single long plate far from its mirror image against Gouy-Chapman.
  parallel_*       the mid-plane potential between long parallel plates against the
                   exact constant-potential and constant-charge solutions.
  grahame          the surface potential of an isolated charged plate against Grahame.
  langmuir_*       (F(20) - F(10)) / 10 from compute_force against the exact pressure of
                   infinite plates (the two ends cancel in the difference).
  force_order_*    the single-grid mid-plane force on the default grids h 1/8 .. 1/128:
                   the fitted order of the successive differences.
  contour_*        the mid-plane force against the contour integral of the full stress.
  honesty_*        compute_force at its default accuracy against a much finer
                   compute_force: the true error next to the reported estimate.

The references of the honesty checks come from the same code on finer grids, which is what
tests the error estimate (not the discretisation); the exact-solution checks are the
independent ones. --quick stops the ladders two grids earlier and skips the costly cases
(about a minute); the full run takes a few minutes on one core. Run it with
NUMBA_NUM_THREADS=1 when timing matters. Writes a table to stdout and JSON to
benchmarks/results/bench_accuracy.json (benchmarks/results/quick/ with --quick).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import pbgrid
from pbgrid import gallery

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import (RESULTS, environment, error, fmt,  # noqa: E402
                     threading_layer, write_json)

DEFAULT_OUT = RESULTS / "bench_accuracy.json"
QUICK_OUT = RESULTS / "quick" / "bench_accuracy.json"


def fitted_order(hs, errors) -> float | None:
    """Slope of log(error) against log(h); None where an error is zero."""
    hs, errors = np.asarray(hs, float), np.asarray(errors, float)
    if hs.size < 2 or np.any(errors <= 0):
        return None
    return float(np.polyfit(np.log(hs), np.log(errors), 1)[0])


def ladder(h0, count):
    return [h0 / 2**k for k in range(count)]


# ----------------------------------------------------------------- manufactured solutions
def manufactured(pair, hs, charged):
    """Max errors of u (and for constant charge of the surface potential) on grids
    bisected from hs[0], with u_exact on the outer boundary 2 Debye lengths away."""
    # The one place here that touches internals: the level hierarchy with the plate's value
    # (or charge) and the outer boundary given as functions, and the array-level solve.
    from pbgrid.grid import build_levels, make_coordinates
    from pbgrid.solver import solve_levels
    exact = gallery.manufactured_potential

    coords = make_coordinates(pair, hs[0], margin=2.0)
    errors, surface = [], []
    for _ in hs:
        levels = build_levels(pair, exact, coords, margin=2.0, outer_value=exact,
                              **({"charge": gallery.manufactured_charge} if charged else {}))
        coords = coords.refined()
        X, Y = np.meshgrid(levels[0].x, levels[0].y, indexing="ij")
        u, *_ = solve_levels(levels, f=gallery.manufactured_source(X, Y), rtol=1e-6)
        errors.append(float(np.abs(u - exact(X, Y))[levels[0].active != 0].max()))
        if charged:
            arms = levels[0].charge.arms
            surface.append(float(np.abs(arms.surface_values(u)
                                        - exact(arms.bx, arms.by)).max()))
    return errors, surface


def check_manufactured(quick, charged):
    hs = ladder(1 / 8, 3 if quick else 4)
    if charged:
        cases = [(0.0, 0.0), (17.0, 0.0), (90.0, 0.0), (0.0, 0.3), (30.0, 0.3)]
    else:
        cases = [(17.0, 0.0), (60.0, 0.0)]
    rows = []
    for angle, thickness in cases:
        pair = pbgrid.PlatePair(2.0, 0.6, angle, thickness)
        errors, surface = manufactured(pair, hs, charged)
        row = {"length": 2.0, "gap": 0.6, "angle": angle, "thickness": thickness,
               "spacings": hs, "errors": errors, "order": fitted_order(hs, errors)}
        if charged:
            row["surface_errors"] = surface
            row["surface_order"] = fitted_order(hs, surface)
        rows.append(row)
    return {"cases": rows,
            "orders": [r["order"] for r in rows],
            "surface_orders": [r["surface_order"] for r in rows] if charged else None,
            "finest_error_max": max(r["errors"][-1] for r in rows)}


# ----------------------------------------------------------------- exact 1D solutions
def check_gouy_chapman(quick):
    """A plate of length 30, 12 Debye lengths above the mid-plane: at its middle the field
    over 0.25 .. 2 Debye lengths is that of an isolated flat plate."""
    u0 = 4.0
    pair = pbgrid.PlatePair(length=30.0, gap=24.0)
    heights = np.array([0.25, 0.5, 1.0, 2.0])
    exact = gallery.gouy_chapman(heights, u0)
    hs = ladder(1 / 4, 3)
    errors = []
    for h in hs:
        sol = pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=h, rtol=1e-6)
        values = sol.potential.sel(x=15.0).interp(y=12.0 + heights, method="cubic").values
        errors.append(float(np.abs(values - exact).max()))
    return {"length": 30.0, "gap": 24.0, "u0": u0, "heights": heights, "spacings": hs,
            "errors": errors, "order": fitted_order(hs, errors)}


def check_parallel_potential(quick):
    u0, gap = 4.0, 1.0
    pair = pbgrid.PlatePair(length=30.0, gap=gap)
    exact = gallery.parallel_plates_potential(gap, u0)
    hs = ladder(1 / 8, 3)
    errors = []
    for h in hs:
        sol = pbgrid.solve(pair, pbgrid.ConstantPotential(u0), spacing=h, rtol=1e-6)
        errors.append(abs(sol.potential.sel(x=15.0, y=0.0).item() - exact))
    return {"length": 30.0, "gap": gap, "u0": u0, "exact_midplane": exact, "spacings": hs,
            "errors": errors, "order": fitted_order(hs, errors)}


def face_potential(sol, x, facing_gap):
    """Mean surface potential of the samples within 0.5 of x on one face of a flat plate."""
    ds = sol.surface_samples
    near = np.abs(ds.x.values - x) < 0.5
    face = ds.ny.values < 0 if facing_gap else ds.ny.values > 0
    return float(ds.u.values[near & face].mean())


def check_parallel_charge(quick):
    """Default (tip-graded) grids: not bisections of each other, so the fitted order is
    indicative only."""
    s, gap = 2.0, 1.0
    um, us = gallery.parallel_plates_charge(gap, s)
    pair = pbgrid.PlatePair(length=30.0, gap=gap)
    hs = ladder(1 / 8, 3 if quick else 4)
    mid, surf = [], []
    for h in hs:
        sol = pbgrid.solve(pair, pbgrid.ConstantCharge(s), spacing=h, rtol=1e-6)
        mid.append(abs(sol.u[np.argmin(np.abs(sol.grid.x - 15.0)), 0] - um))
        surf.append(abs(face_potential(sol, 15.0, facing_gap=True) - us))
    return {"length": 30.0, "gap": gap, "s": s, "exact_midplane": um, "exact_surface": us,
            "spacings": hs, "errors": mid, "order": fitted_order(hs, mid),
            "surface_errors": surf, "surface_order": fitted_order(hs, surf)}


def check_grahame(quick):
    rows = []
    h = 1 / 16 if quick else 1 / 32
    for s in (1.0, 10.0):
        u0 = gallery.grahame_potential(s)
        sol = pbgrid.solve(pbgrid.PlatePair(16.0, 16.0), pbgrid.ConstantCharge(s), spacing=h,
                           rtol=1e-6)
        outer = face_potential(sol, 8.0, facing_gap=False)
        rows.append({"s": s, "exact": u0, "value": outer, "error": abs(outer - u0),
                     "relative_error": abs(outer - u0) / u0})
    return {"length": 16.0, "gap": 16.0, "spacing": h, "cases": rows,
            "relative_error_max": max(r["relative_error"] for r in rows)}


def check_langmuir(quick, charged):
    gap = 1.0
    if charged:
        s = 2.0
        surface, exact = pbgrid.ConstantCharge(s), gallery.parallel_plates_pressure_charge(gap, s)
    else:
        u0 = 4.0
        surface, exact = pbgrid.ConstantPotential(u0), gallery.parallel_plates_pressure(gap, u0)
    forces = {L: pbgrid.compute_force(pbgrid.PlatePair(L, gap), surface) for L in (10.0, 20.0)}
    per_length = (forces[20.0].total - forces[10.0].total) / 10.0
    budget = (forces[20.0].error_estimate + forces[10.0].error_estimate) / 10.0
    return {"gap": gap, "surface": surface.kind, "value": surface.value,
            "lengths": [10.0, 20.0], "totals": [forces[L].total for L in (10.0, 20.0)],
            "error_estimates": [forces[L].error_estimate for L in (10.0, 20.0)],
            "exact_pressure": float(exact), "per_length": per_length,
            "relative_error": abs(per_length - exact) / exact,
            "relative_budget": budget / exact,
            "end_excess_per_end": (forces[10.0].total - 10.0 * exact) / 2.0}


# ----------------------------------------------------------------- the force
FORCE_ORDER_CASES = {
    # name: (PlatePair, surface, the figure expected from the grid's construction)
    "thin_cp_parallel": (pbgrid.PlatePair(10.0, 1.0), pbgrid.ConstantPotential(4.0),
                         "between 1 and 2 (square-root tips on ungraded grids)"),
    "thin_cp_inclined": (pbgrid.PlatePair(4.0, 1.0, 60.0), pbgrid.ConstantPotential(4.0),
                         "about 1 (square-root tips on ungraded grids)"),
    "thin_cc_inclined": (pbgrid.PlatePair(4.0, 1.0, 60.0), pbgrid.ConstantCharge(3.0),
                         "above 2 (graded tips with the tip-charge correction)"),
    "thick_cc_inclined": (pbgrid.PlatePair(3.0, 0.5, 60.0, thickness=0.2),
                          pbgrid.ConstantCharge(3.0), "above 2 (graded corners)"),
}


def check_force_order(quick, name):
    pair, surface, expected = FORCE_ORDER_CASES[name]
    hs = ladder(1 / 8, 4 if quick else 5)
    totals = []
    for h in hs:
        sol = pbgrid.solve(pair, surface, spacing=h, rtol=1e-7)
        totals.append(pbgrid.midplane_force(sol).total)
        unknowns = sol.unknowns
    differences = np.abs(np.diff(totals))
    return {"length": pair.length, "gap": pair.gap, "angle": pair.angle,
            "thickness": pair.thickness, "surface": surface.kind, "value": surface.value,
            "spacings": hs, "totals": totals, "differences": differences,
            "monotone": bool(np.all(differences[1:] < differences[:-1])),
            "order": fitted_order(hs[1:], differences), "expected": expected,
            "finest_unknowns": unknowns}


def check_contour(quick, charged):
    h = 1 / 32 if quick else 1 / 64
    if charged:
        pair, surface = pbgrid.PlatePair(4.0, 1.0, 30.0), pbgrid.ConstantCharge(3.0)
    else:
        pair, surface = pbgrid.PlatePair(2.0, 0.5, 30.0), pbgrid.ConstantPotential(2.0)
    sol = pbgrid.solve(pair, surface, spacing=h, rtol=1e-6)
    mid = pbgrid.midplane_force(sol)
    xmin, xmax, ymin, ymax = pair.bounds
    rectangle = (xmin - 1.0, xmax + 1.0, ymin / 2.0, ymax + 1.0)
    contour = pbgrid.contour_force(sol, rectangle)
    return {"length": pair.length, "gap": pair.gap, "angle": pair.angle,
            "surface": surface.kind, "value": surface.value, "spacing": h,
            "rectangle": contour.rectangle, "midplane": mid.total, "contour_fy": contour.fy,
            "contour_fx": contour.fx,
            "relative_difference": abs(contour.fy - mid.total) / mid.total,
            "relative_fx": abs(contour.fx) / mid.total}


HONESTY_CASES = {
    "honesty_cp_quickstart": (pbgrid.PlatePair(10.0, 1.0, 30.0), pbgrid.ConstantPotential(4.0)),
    "honesty_cc_inclined": (pbgrid.PlatePair(2.0, 1.0, 30.0), pbgrid.ConstantCharge(3.0)),
}
REFERENCE_ACCURACY = 1e-6
REFERENCE_MAX_UNKNOWNS = 4_000_000
# --quick checks only the first case, against a smaller reference.
QUICK_REFERENCE_MAX_UNKNOWNS = 3_000_000


def check_honesty(quick, name):
    pair, surface = HONESTY_CASES[name]
    if quick and name != next(iter(HONESTY_CASES)):
        return {"skipped": "--quick"}
    accuracy = 1e-3
    f = pbgrid.compute_force(pair, surface, accuracy=accuracy)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        ref = pbgrid.compute_force(pair, surface, accuracy=REFERENCE_ACCURACY,
                                   max_unknowns=QUICK_REFERENCE_MAX_UNKNOWNS if quick
                                   else REFERENCE_MAX_UNKNOWNS)
    true = abs(f.total - ref.total)
    return {"length": pair.length, "gap": pair.gap, "angle": pair.angle,
            "thickness": pair.thickness, "surface": surface.kind, "value": surface.value,
            "accuracy": accuracy, "total": f.total, "error_estimate": f.error_estimate,
            "relative_estimate": f.error_estimate / f.total, "spacing": f.spacing,
            "unknowns": f.unknowns,
            "reference_total": ref.total, "reference_error_estimate": ref.error_estimate,
            "reference_spacing": ref.spacing, "reference_unknowns": ref.unknowns,
            "reference_stopped_at_budget": any("compute_force" in str(w.message)
                                               for w in caught),
            # Refinements between the result and its reference (each halves the spacing);
            # a reference on the same grid would check nothing.
            "reference_grids_finer": round(float(np.log2(f.spacing / ref.spacing))),
            "true_error": true, "relative_true_error": true / ref.total,
            "true_over_estimate": true / f.error_estimate,
            # Covered if the true error is within the estimate, give or take the
            # reference's own uncertainty.
            "covered": bool(true <= f.error_estimate + ref.error_estimate),
            "accuracy_met": bool(f.error_estimate <= accuracy * abs(f.total))}


CHECKS = {
    "manufactured_cp": (lambda q: check_manufactured(q, charged=False),
                        "tests/test_solver.py::test_manufactured_second_order"),
    "manufactured_cc": (lambda q: check_manufactured(q, charged=True),
                        "tests/test_charge.py::test_manufactured_second_order"),
    "gouy_chapman": (check_gouy_chapman,
                     "tests/test_solver.py::test_single_long_plate_is_gouy_chapman"),
    "parallel_cp": (check_parallel_potential,
                    "tests/test_solver.py::test_long_parallel_plates_midplane_potential"),
    "parallel_cc": (check_parallel_charge,
                    "tests/test_charge.py::test_long_parallel_plates_match_exact_charge_solution"),
    "grahame": (check_grahame, "tests/test_charge.py::test_isolated_long_plate_obeys_grahame"),
    "langmuir_cp": (lambda q: check_langmuir(q, charged=False),
                    "tests/test_force.py::test_long_parallel_plates_tend_to_langmuir_pressure"),
    "langmuir_cc": (lambda q: check_langmuir(q, charged=True),
                    "tests/test_charge.py::test_far_apart_charge_and_potential_plates_agree"),
    "force_order_thin_cp_parallel": (lambda q: check_force_order(q, "thin_cp_parallel"),
                                     None),
    "force_order_thin_cp_inclined": (lambda q: check_force_order(q, "thin_cp_inclined"),
                                     None),
    "force_order_thin_cc_inclined": (
        lambda q: check_force_order(q, "thin_cc_inclined"),
        "tests/test_charge.py::test_thin_inclined_force_converges_at_second_order"),
    "force_order_thick_cc_inclined": (
        lambda q: check_force_order(q, "thick_cc_inclined"),
        "tests/test_charge.py::test_thick_inclined_force_converges_at_second_order"),
    "contour_cp": (lambda q: check_contour(q, charged=False),
                   "tests/test_force.py::test_midplane_force_equals_contour_force"),
    "contour_cc": (lambda q: check_contour(q, charged=True),
                   "tests/test_charge.py::test_midplane_force_equals_contour_force"),
    **{name: ((lambda q, n=name: check_honesty(q, n)),
              "tests/test_charge.py::test_compute_force_meets_accuracy_honestly"
              if "_cc_" in name else "tests/test_force.py::test_error_estimate_is_honest")
       for name in HONESTY_CASES},
}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true",
                   help="shorter ladders and smaller references (about a minute)")
    p.add_argument("--only", nargs="+", choices=sorted(CHECKS), metavar="CHECK",
                   help="run these checks only")
    p.add_argument("--out", type=Path, default=None,
                   help=f"JSON output path (default {DEFAULT_OUT.relative_to(HERE.parent)}, "
                   f"with --quick {QUICK_OUT.relative_to(HERE.parent)})")
    args = p.parse_args(argv)
    out = args.out or (QUICK_OUT if args.quick else DEFAULT_OUT)
    np.seterr(all="raise", under="ignore")
    env = environment()
    start = time.perf_counter()
    result = {"environment": env, "quick": args.quick, "checks": {}}
    print(f"pbgrid {env['pbgrid']}, numba {env['numba']}, threads {env['numba_num_threads']}, "
          f"{env['cpu_model']}")
    for name, (run, test) in CHECKS.items():
        if args.only and name not in args.only:
            continue
        print(f"  {name:32s} ", end="", flush=True)
        t0 = time.perf_counter()
        try:
            record = run(args.quick)
        except Exception as exc:  # noqa: BLE001 - report the failure, run the rest
            record = error(exc)
        record["seconds"] = time.perf_counter() - t0
        record["guarded_by"] = test
        result["checks"][name] = record
        print(summary(record) + f"  ({record['seconds']:.1f} s)", flush=True)
    env["numba_threading_layer"] = threading_layer()
    result["total_seconds"] = time.perf_counter() - start
    write_json(result, out)
    print(f"total {result['total_seconds']:.0f} s; JSON written to {out}")
    return 0


def summary(r: dict) -> str:
    """One line per check for the console."""
    if "error" in r:
        return "FAILED: " + r["error"]
    if "skipped" in r:
        return "skipped: " + r["skipped"]
    if "orders" in r:
        return "orders " + ", ".join(fmt(o, ".2f") for o in r["orders"])
    if "true_error" in r:
        return (f"F {r['total']:.6g} +- {r['error_estimate']:.2g}, true error "
                f"{r['true_error']:.2g} ({'covered' if r['covered'] else 'NOT covered'}; "
                f"reference {r['reference_grids_finer']} grids finer)")
    if "relative_difference" in r:
        return f"contour vs mid-plane {r['relative_difference']:.1e}"
    if "per_length" in r:
        return f"per length {r['per_length']:.7g} vs {r['exact_pressure']:.7g}"
    if "differences" in r:
        return (f"totals {r['totals'][0]:.6g} .. {r['totals'][-1]:.6g}, order "
                f"{fmt(r['order'], '.2f')}{'' if r['monotone'] else ' (not monotone)'}")
    if "cases" in r:
        return f"largest relative error {r['relative_error_max']:.1e}"
    return f"errors {', '.join(f'{e:.2g}' for e in r['errors'] if e is not None)}" + (
        f"; order {fmt(r.get('order'), '.2f')}" if "order" in r else "")


if __name__ == "__main__":
    sys.exit(main())

"""Total versus osmotic-only repulsion between two finite plates, against the angle.

Reproduces the comparison of the founding paper ("Calculation of the repulsive force
between two clay particles"): the force from the mid-plane traction
p = 2 (cosh u - 1) + (du/dx)^2 against the osmotic part alone, which the older
literature reports, and the Maxwell share 1 - F_osmotic / F_total that it misses.
Plates at constant potential u0, gap D (the near ends' distance), angle 0 to 90 deg.

    python examples/paper_comparison.py                     # compute_force, ~0.1 % each
    python examples/paper_comparison.py --spacing 0.0625    # one grid per case, seconds
    python examples/paper_comparison.py --csv forces.csv --plot forces.png

All quantities are dimensionless: forces per unit depth in n0 kT lambda_D, lengths in
Debye lengths (see docs/physics.md).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import sys
import warnings

import pbgrid

COLUMNS = ("u0", "length", "gap", "angle", "F_total", "F_osmotic", "F_maxwell",
           "maxwell_share", "x_center", "error_estimate", "spacing", "seconds")


def compute_row(u0: float, length: float, gap: float, angle: float,
                spacing: float | None = None, accuracy: float = 1e-3) -> dict:
    """Force on plate 1 for one case, as a row of COLUMNS.

    With ``spacing`` one solve on that grid (``error_estimate`` is NaN); otherwise
    `pbgrid.compute_force`, whose error estimate is recorded (it warns, and the row
    keeps the honest estimate, when its grid budget stops it short of ``accuracy``).
    """
    pair = pbgrid.PlatePair(length=length, gap=gap, angle=angle)
    surface = pbgrid.ConstantPotential(u0)
    if spacing is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            force = pbgrid.compute_force(pair, surface, accuracy=accuracy)
    else:
        force = pbgrid.midplane_force(pbgrid.solve(pair, surface, spacing=spacing))
    return {"u0": u0, "length": length, "gap": gap, "angle": angle,
            "F_total": force.total, "F_osmotic": force.osmotic, "F_maxwell": force.maxwell,
            "maxwell_share": 1.0 - force.osmotic / force.total, "x_center": force.x_center,
            "error_estimate": force.error_estimate, "spacing": force.spacing,
            "seconds": force.seconds}


def format_table(rows) -> str:
    head = (f"{'u0':>4} {'L':>5} {'angle':>5} {'F_total':>10} {'F_osmotic':>10} "
            f"{'F_maxwell':>10} {'Maxwell %':>9} {'rel.err':>8}")
    lines = [head, "-" * len(head)]
    previous = None
    for r in rows:
        if previous is not None and (r["u0"], r["length"]) != previous:
            lines.append("")
        previous = (r["u0"], r["length"])
        rel = r["error_estimate"] / abs(r["F_total"])
        rel_text = "-" if rel != rel else f"{rel:8.1e}"
        lines.append(f"{r['u0']:4g} {r['length']:5g} {r['angle']:5g} {r['F_total']:10.4f} "
                     f"{r['F_osmotic']:10.4f} {r['F_maxwell']:10.4f} "
                     f"{100 * r['maxwell_share']:9.2f} {rel_text:>8}")
    return "\n".join(lines)


def write_csv(rows, path) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: repr(float(r[k])) for k in COLUMNS})


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--potentials", type=float, nargs="+", default=[2.0, 4.0, 8.0],
                   metavar="U0", help="surface potentials u0 = z e psi0 / kT (default 2 4 8)")
    p.add_argument("--lengths", type=float, nargs="+", default=[2.0, 5.0, 10.0],
                   metavar="L", help="plate lengths in Debye lengths (default 2 5 10)")
    p.add_argument("--angles", type=float, nargs="+",
                   default=[0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0], metavar="DEG",
                   help="angles between the plates in degrees (default 0 15 ... 90)")
    p.add_argument("--gap", type=float, default=1.0,
                   help="distance between the near ends in Debye lengths (default 1)")
    p.add_argument("--spacing", type=float, default=None, metavar="H",
                   help="one solve per case on this grid spacing instead of compute_force "
                        "(fast, no error estimate)")
    p.add_argument("--accuracy", type=float, default=1e-3,
                   help="relative accuracy asked of compute_force (default 1e-3)")
    p.add_argument("--csv", metavar="FILE", help="write the table as CSV")
    p.add_argument("--plot", metavar="FILE.png",
                   help="write force and Maxwell share vs angle (needs matplotlib)")
    p.add_argument("--force-plot", metavar="FILE.png",
                   help="write the potential and mid-plane traction of the case with the "
                        "largest Maxwell share (needs matplotlib)")
    p.add_argument("--quiet", action="store_true", help="do not print progress")
    return p.parse_args(argv)


def main(argv=None) -> int:
    """Run the comparison; returns the exit status (0 on success)."""
    args = parse_args(argv)
    if (args.plot or args.force_plot) and importlib.util.find_spec("matplotlib") is None:
        print("error: --plot/--force-plot need matplotlib: pip install matplotlib",
              file=sys.stderr)
        return 2
    rows = []
    try:
        for u0 in args.potentials:
            for length in args.lengths:
                for angle in args.angles:
                    rows.append(compute_row(u0, length, args.gap, angle,
                                            spacing=args.spacing, accuracy=args.accuracy))
                    if not args.quiet:
                        r = rows[-1]
                        print(f"  u0 = {u0:g}, L = {length:g}, angle = {angle:g}: "
                              f"F = {r['F_total']:.4f} ({r['seconds']:.1f} s)",
                              file=sys.stderr, flush=True)
    except (ValueError, TypeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    how = (f"one grid, spacing {args.spacing:g}" if args.spacing is not None
           else f"compute_force, accuracy {args.accuracy:g}")
    print(f"Force on plate 1 per unit depth (n0 kT lambda_D), gap {args.gap:g}, {how}")
    print(format_table(rows))
    best = max(rows, key=lambda r: r["maxwell_share"])
    print(f"\nlargest Maxwell share: {100 * best['maxwell_share']:.2f} % at u0 = "
          f"{best['u0']:g}, L = {best['length']:g}, angle = {best['angle']:g} deg")
    if args.csv:
        write_csv(rows, args.csv)
        print(f"wrote {args.csv}")
    if args.plot:
        from pbgrid.plot import plot_comparison
        plot_comparison(rows, args.plot)
        print(f"wrote {args.plot}")
    if args.force_plot:
        from pbgrid.plot import plot_force
        from pbgrid.solver import default_spacing
        pair = pbgrid.PlatePair(length=best["length"], gap=best["gap"], angle=best["angle"])
        h = args.spacing if args.spacing is not None else default_spacing(pair)
        plot_force(pbgrid.solve(pair, pbgrid.ConstantPotential(best["u0"]), spacing=h),
                   args.force_plot)
        print(f"wrote {args.force_plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The 2D superposition error at moderate gaps, without the contour's linearisation.

One isolated plate (a pair at gap --isolation, so its mirror image is far away) is solved
on a graded ladder; its potential phi1 is read off the grid (cubic interpolation) along
the mid-plane of the target pair at each gap and angle, and F_sup = integral of
4 phi1^2 + 4 (dphi1/dx)^2 is extrapolated over the ladder and compared with
compute_force on the pair itself. The mirror image's own field on the target mid-plane
is exp(-(isolation - gap)) of phi1 there.

    python benchmarks/limits/superposition.py --length 10 --potential 4 --gaps 5 6 8 10 12 \
        --angles 0 90 [--isolation 36] [--full-accuracy 1e-4]
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings

import pbgrid
from pbgrid import farfield as FF
from pbgrid.refine import extrapolate_second_order
from pbgrid.grid import make_coordinates
from pbgrid.solver import solve


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--length", type=float, default=10.0)
    p.add_argument("--thickness", type=float, default=0.0)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--potential", type=float)
    g.add_argument("--charge", type=float)
    p.add_argument("--gaps", type=float, nargs="+", default=[5.0, 6.0, 8.0, 10.0, 12.0])
    p.add_argument("--angles", type=float, nargs="+", default=[0.0, 90.0])
    p.add_argument("--isolation", type=float, default=36.0)
    p.add_argument("--grids", type=float, nargs="+", default=[1 / 8, 1 / 16, 1 / 32])
    p.add_argument("--full-accuracy", type=float, default=1e-4)
    args = p.parse_args()
    surface = (pbgrid.ConstantPotential(args.potential) if args.potential is not None
               else pbgrid.ConstantCharge(args.charge))
    iso = pbgrid.PlatePair(args.length, args.isolation, 0.0, args.thickness)
    origin = iso.corners[0]
    corners = iso.corners - origin
    coords = make_coordinates(iso, args.grids[0], 7.0, neumann=True)
    fields = []
    for k, h in enumerate(args.grids):
        if k:
            coords = coords.refined()
        start = time.perf_counter()
        sol = solve(iso, surface, spacing=coords, rtol=1e-5)
        fields.append(sol)
        print(json.dumps({"isolated_grid": h, "unknowns": sol.unknowns,
                          "seconds": round(time.perf_counter() - start, 2)}), flush=True)
    for gap in args.gaps:
        for angle in args.angles:
            x, w, e, offset, d0 = FF._midplane_nodes(gap, angle, corners)
            pts = offset + x[:, None] * e + origin
            values = []
            for sol in fields:
                gx, gy = sol.grid.x, sol.grid.y
                inside = (pts[:, 1] > gy[1]) & (pts[:, 0] > gx[1]) & (pts[:, 0] < gx[-2])
                phi, ux, uy = FF._interpolate(gx, gy, sol.u, pts[inside, 0], pts[inside, 1])
                dphi = ux * e[0] + uy * e[1]
                values.append(float((4 * phi ** 2 + 4 * dphi ** 2) @ w[inside]))
            sup = extrapolate_second_order(args.grids, values)
            sup_change = abs(sup - extrapolate_second_order(args.grids[:-1], values[:-1]))
            pair = pbgrid.PlatePair(args.length, gap, angle, args.thickness)
            start = time.perf_counter()
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                f = pbgrid.compute_force(pair, surface, accuracy=args.full_accuracy,
                                         far_field=False)
            u_iso = surface.isolated_potential
            estimate = 32 * math.tanh(u_iso / 4) ** 2 * math.exp(-gap)
            print(json.dumps({
                "gap": gap, "angle": angle, "F_sup": sup, "sup_ladder_change": sup_change / sup,
                "F_full": f.total, "full_rel_err": f.error_estimate / f.total,
                "full_seconds": round(time.perf_counter() - start, 2),
                "rel_error": sup / f.total - 1.0, "estimate_32t2exp": estimate,
                "warnings": [str(c.message)[:100] for c in caught]}), flush=True)


if __name__ == "__main__":
    main()

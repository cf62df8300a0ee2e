"""Before/after check for restructurings that must not change any result.

Six cases (thin and thick plates, constant potential and constant charge, 0, 30 and 90
degrees) are run through ``pbgrid force --json`` twice: one solve at a fixed spacing and
the automatic refinement (`pbgrid.compute_force`'s grid ladder and extrapolation). Beside
their F_total the script records SHA-256 digests of what a restructuring could change
silently: every level's stencil, masks, transfer weights and relaxation windows, the
constant-charge data (the Neumann arms, control volumes, extra couplings, the band and the
Neumann transfer corrections) and the solved potential.

    python benchmarks/check_refactor.py --record   # on the code before the change
    python benchmarks/check_refactor.py            # after it: compare, exit 1 on a mismatch

The comparison allows a relative difference of 1e-12 in F_total and reports which digests
still match bit for bit (a digest can differ where an operation was legitimately reordered,
e.g. a sum evaluated in another order, while the forces agree to round-off).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import sys
import time
from pathlib import Path

import numpy as np

import pbgrid
from pbgrid.cli import main as cli_main

REFERENCE = Path(__file__).resolve().parent / "refactor_reference.json"
RTOL = 1e-12

# name: (length, gap, angle, thickness, surface flag, value)
CASES = {
    "thin potential 0 deg": (2.0, 1.0, 0.0, 0.0, "--potential", 4.0),
    "thin charge 30 deg": (2.0, 1.0, 30.0, 0.0, "--charge", 3.0),
    "thin potential 90 deg": (2.0, 0.5, 90.0, 0.0, "--potential", 2.0),
    "thick charge 0 deg": (2.0, 1.0, 0.0, 0.2, "--charge", 3.0),
    "thick potential 30 deg": (2.0, 0.5, 30.0, 0.2, "--potential", 4.0),
    "thick charge 90 deg": (2.0, 1.0, 90.0, 0.25, "--charge", 5.0),
}
SPACING = 1.0 / 16.0
ACCURACY = 3e-3


def force_json(case, *extra) -> dict:
    L, D, angle, t, flag, value = case
    argv = ["force", "--length", str(L), "--gap", str(D), "--angle", str(angle),
            "--thickness", str(t), flag, str(value), "--json", *extra]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = cli_main(argv)
    if status != 0:
        raise RuntimeError(f"pbgrid {' '.join(argv)} exited with status {status}")
    return json.loads(out.getvalue())


def _digest(arrays) -> str:
    """SHA-256 of the arrays' values (integers as int64, so that a dtype change of an
    index array alone does not count), shapes included."""
    h = hashlib.sha256()
    for a in arrays:
        a = np.asarray(a)
        if a.dtype.kind in "iu":
            a = a.astype(np.int64)
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:20]


def level_digests(levels) -> dict:
    """Digests of each level's discretisation, grouped by what they describe."""
    out = {}
    for m, lev in enumerate(levels):
        out[f"level {m} stencil"] = _digest([lev.x, lev.y, lev.cE, lev.cW, lev.cN, lev.cS,
                                             lev.cC, lev.b, lev.active, lev.fixed,
                                             lev.on_plate, lev.tE, lev.tW, lev.tN, lev.tS])
        out[f"level {m} transfer"] = _digest([lev.wx, lev.wy, lev.vx, lev.vy])
        out[f"level {m} windows"] = _digest([lev.end_windows])
        charge = lev.charge
        if charge is None:
            continue
        arms = charge.arms
        out[f"level {m} arms"] = _digest([getattr(arms, name) for name in (
            "i", "j", "bx", "by", "a", "d0", "c_opp", "opp", "c_across", "across", "width",
            "on_node", "s", "nx", "ny", "ex", "ey", "length", "h_opp")])
        out[f"level {m} volume"] = _digest([charge.volume_ratio])
        corr = charge.couplings
        if corr is not None:
            out[f"level {m} couplings"] = _digest([corr.rows, corr.matrix.indptr,
                                                   corr.matrix.indices, corr.matrix.data,
                                                   corr.c0])
        band, nt = charge.band, charge.transfer
        out[f"level {m} band"] = _digest([band.rows, band.indptr, band.indices, band.data,
                                          band.c0])
        out[f"level {m} neumann transfer"] = _digest([nt.flat, nt.scale, nt.restrict_factor,
                                                      nt.volume_ratio])
    return out


def run() -> dict:
    result = {}
    for name, case in CASES.items():
        start = time.perf_counter()
        single = force_json(case, "--spacing", str(SPACING))
        refined = force_json(case, "--accuracy", str(ACCURACY))
        L, D, angle, t, flag, value = case
        surface = (pbgrid.ConstantPotential(value) if flag == "--potential"
                   else pbgrid.ConstantCharge(value))
        sol = pbgrid.solve(pbgrid.PlatePair(L, D, angle, thickness=t), surface,
                           spacing=SPACING)
        digests = level_digests(sol.levels)
        digests["potential"] = _digest([sol.u])
        result[name] = {"single": single["F_total"], "refined": refined["F_total"],
                        "refined_unknowns": refined["unknowns"], "digests": digests}
        print(f"{name:24s} single {single['F_total']!r:22s} refined {refined['F_total']!r:22s}"
              f" ({time.perf_counter() - start:.1f} s)", flush=True)
    return result


def compare(now: dict, before: dict) -> bool:
    ok = True
    worst = 0.0
    for name, ref in before.items():
        got = now[name]
        for key in ("single", "refined"):
            rel = abs(got[key] - ref[key]) / abs(ref[key])
            worst = max(worst, rel)
            same = "identical" if got[key] == ref[key] else f"relative difference {rel:.2e}"
            good = rel <= RTOL
            ok &= good
            print(f"{'ok  ' if good else 'FAIL'} {name:24s} {key:8s} F_total {same}")
        if got["refined_unknowns"] != ref["refined_unknowns"]:
            ok = False
            print(f"FAIL {name:24s} refined ladder ended on {got['refined_unknowns']} "
                  f"unknowns, before {ref['refined_unknowns']}")
        changed = [k for k, v in ref["digests"].items() if got["digests"].get(k) != v]
        print(f"     {name:24s} digests: {len(ref['digests']) - len(changed)} of "
              f"{len(ref['digests'])} bit-identical" + (f"; differ: {', '.join(changed)}"
                                                         if changed else ""))
    print(f"largest relative difference in F_total: {worst:.2e} (allowed {RTOL:g})")
    return ok


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true",
                        help=f"write the reference {REFERENCE.name} instead of comparing")
    args = parser.parse_args(argv)
    now = run()
    if args.record:
        REFERENCE.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
        print(f"wrote {REFERENCE.name}")
        return 0
    return 0 if compare(now, json.loads(REFERENCE.read_text())) else 1


if __name__ == "__main__":
    sys.exit(main())

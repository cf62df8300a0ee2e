"""A 2D DEM step for a few thousand clay platelets with forces from a pbgrid table.

    python examples/dem_loop.py --table tables/default.nc [--plates 3000] [--steps 5]
                                [--concentration 1e-3] [--potential 0.1] [--plot net.png]

The platelets (thin, all of one length) sit in stacks, as in clay tactoids: nearly
parallel neighbours a few Debye lengths apart, each stack turned at random. Every step:

1. close pairs from a k-d tree (scipy.spatial.cKDTree) over the plate centres, within the
   plate length plus the table's largest gap;
2. each pair mapped onto the table's mirror-symmetric pair (near ends, gap, angle, the
   overlapping length; docs/lookup.md) and its force and torques taken from the numba
   lookup (`pbgrid.DEMForceModel.pair_forces`, SI units);
3. forces and torques summed per plate and an overdamped step taken (drag only: this
   example shows the force evaluation, not a DEM integrator).

It prints the time per step of each part and, with --plot, draws the packing and the
force network (line width proportional to the pair force; needs matplotlib).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import pbgrid

DEFAULT_TABLE = Path(__file__).resolve().parents[1] / "tables" / "default.nc"


def packing(n, length, spacing, seed):
    """Centres and unit directions of n plates in stacks of ~10 (m)."""
    rng = np.random.default_rng(seed)
    per_stack = 10
    stacks = math.ceil(n / per_stack)
    side = math.ceil(math.sqrt(stacks))
    pitch = 1.6 * length
    centers, directions = [], []
    for s in range(stacks):
        origin = np.array([(s % side) * pitch, (s // side) * pitch])
        turn = rng.uniform(0, math.pi)
        axis = np.array([math.cos(turn), math.sin(turn)])
        normal = np.array([-axis[1], axis[0]])
        for k in range(per_stack):
            if len(centers) == n:
                break
            tilt = turn + rng.normal(0.0, math.radians(3.0))
            offset = (k - per_stack / 2) * spacing * (1 + 0.2 * rng.random())
            shift = rng.normal(0.0, 0.05 * length)
            centers.append(origin + offset * normal + shift * axis)
            directions.append([math.cos(tilt), math.sin(tilt)])
    return np.array(centers), np.array(directions)


def lookup_policy(table, length):
    """Out-of-range policies for plates of this length (in Debye lengths). Beyond the
    largest gap the force decays (extrapolate). Pairs overlapping along less than the
    shortest tabulated plate take its force (clip), unless the plates are longer than the
    table's longest: then the long-plate limit (extrapolate), under which a reading
    shorter than the shortest plate has no force."""
    longer = length > table.ranges["length"][1]
    return {"gap": "extrapolate", "length": "extrapolate" if longer else "clip",
            "angle": "clip"}


def step(model, centers, directions, length, potential, cutoff, policy):
    """Pair forces and per-plate sums; returns (forces per plate, torques, pairs, result,
    seconds per part)."""
    times = {}
    t0 = time.perf_counter()
    pairs = np.array(sorted(cKDTree(centers).query_pairs(cutoff)), dtype=np.int64)
    pairs = pairs.reshape(-1, 2)
    times["pairs (k-d tree)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = model.pair_forces(centers, directions, pairs, length, potential=potential,
                               out_of_range=policy)
    times["forces (numba lookup)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    force = np.zeros_like(centers)
    torque = np.zeros(len(centers))
    np.add.at(force, pairs[:, 0], result.force)
    np.add.at(force, pairs[:, 1], -result.force)
    np.add.at(torque, pairs[:, 0], result.torque[:, 0])
    np.add.at(torque, pairs[:, 1], result.torque[:, 1])
    times["sums"] = time.perf_counter() - t0
    return force, torque, pairs, result, times


def draw(path, centers, directions, length, pairs, result):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    ends = np.stack([centers - 0.5 * length * directions,
                     centers + 0.5 * length * directions], axis=1)
    magnitude = np.hypot(result.force[:, 0], result.force[:, 1])
    fig, ax = plt.subplots(figsize=(8, 8))
    ax.add_collection(LineCollection(ends * 1e9, colors="0.4", linewidths=0.8))
    if len(pairs) and magnitude.max() > 0:
        links = np.stack([centers[pairs[:, 0]], centers[pairs[:, 1]]], axis=1) * 1e9
        widths = 3.0 * np.sqrt(magnitude / magnitude.max())
        ax.add_collection(LineCollection(links, colors="tab:red", linewidths=widths,
                                         alpha=0.7))
    ax.autoscale()
    ax.set_aspect("equal")
    ax.set_xlabel("x (nm)")
    ax.set_ylabel("y (nm)")
    ax.set_title(f"{len(centers)} platelets, {len(pairs)} close pairs; red: double-layer "
                 "force")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--table", type=Path, default=DEFAULT_TABLE)
    parser.add_argument("--plates", type=int, default=3000)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--concentration", type=float, default=None,
                        help="salt in mol/L (default: the plates are 80 %% of the table's "
                             "longest, i.e. the Debye length follows from --length)")
    parser.add_argument("--length", type=float, default=100e-9, help="plate length, m")
    parser.add_argument("--potential", type=float, default=0.1, help="surface potential, V")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plot", type=Path)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    if not args.table.is_file():
        parser.error(f"table {args.table} not found: build one with 'pbgrid table build "
                     "tables/default.toml --out tables/default.nc' (or pass --table)")

    table = pbgrid.load_table(args.table)
    lo, hi = table.ranges["length"]
    if args.concentration is None:
        # Put the plates inside the table: 80 % of its longest plate.
        debye = args.length / (0.8 * hi)
        concentration = (0.304e-9 / debye) ** 2  # NaCl at 25 C (PHYSICS.md)
    else:
        concentration = args.concentration
    electrolyte = pbgrid.Electrolyte(concentration)
    model = pbgrid.DEMForceModel(table, electrolyte)
    debye = electrolyte.debye_length
    gap_lo, gap_hi = table.ranges["gap"]
    centers, directions = packing(args.plates, args.length, 2.0 * gap_lo * debye
                                  + 0.15 * args.length, args.seed)
    cutoff = args.length + gap_hi * debye
    policy = lookup_policy(table, args.length / debye)
    say = (lambda *a: None) if args.quiet else print
    say(f"{args.plates} platelets of {args.length * 1e9:g} nm, {concentration:.3g} mol/L "
        f"(Debye length {debye * 1e9:.3g} nm), {args.potential * 1e3:g} mV; table "
        f"{args.table.name}")
    totals = {}
    for k in range(args.steps):
        force, torque, pairs, result, times = step(model, centers, directions,
                                                   args.length, args.potential, cutoff,
                                                   policy)
        for key, value in times.items():
            totals[key] = totals.get(key, 0.0) + value
        # Overdamped: the most loaded plate moves a thousandth of its length.
        centers = centers + 1e-3 * args.length * force / (np.abs(force).max() or 1.0)
        turn = 1e-3 * torque / (np.abs(torque).max() or 1.0)
        c, s = np.cos(turn), np.sin(turn)
        directions = np.column_stack([c * directions[:, 0] - s * directions[:, 1],
                                      s * directions[:, 0] + c * directions[:, 1]])
        bad = int(np.count_nonzero(result.status >= 3))
        clipped = int(np.count_nonzero(result.status == 1))
        largest = np.abs(result.force).max() if len(pairs) else 0.0
        say(f"step {k + 1}: {len(pairs)} pairs, {bad} without a force (touching or "
            f"outside the table), {clipped} clipped to its edge, largest pair force "
            f"{largest:.3g} N/m, {sum(times.values()) * 1e3:.1f} ms")
    say("time per step: " + ", ".join(f"{key} {1e3 * v / args.steps:.2f} ms"
                                      for key, v in totals.items()))
    if args.plot:
        draw(args.plot, centers, directions, args.length, pairs, result)
        say(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

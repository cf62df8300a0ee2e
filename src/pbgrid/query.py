"""``pbgrid query FILE.nc``: one lookup in a force table, from the command line.

`add_arguments` fills the sub-parser; `run` performs the lookup and prints a table (or
one JSON object with ``--json``). Bad input raises ValueError (the command line turns it
into one line on stderr and exit status 2).
"""

from __future__ import annotations

import json
import math
import re

__all__ = ["add_arguments", "run", "JSON_KEYS"]

JSON_KEYS = ("F_total", "F_osmotic", "F_maxwell", "x_center", "moment", "status")
_STATUS = {0: "in range", 1: "clipped to the table", 2: "extrapolated",
           4: "outside the table (nan)", 7: "touches entries that were not computed"}


def add_arguments(parser) -> None:
    """The options of ``pbgrid query`` (dimensionless, as in the table)."""
    parser.add_argument("file", metavar="FILE.nc", help="a table built by 'pbgrid table build'")
    parser.add_argument("--length", required=True, metavar="L",
                        help="plate length in Debye lengths")
    parser.add_argument("--gap", required=True, metavar="D",
                        help="minimum surface-to-surface gap in Debye lengths")
    parser.add_argument("--angle", metavar="THETA",
                        help="angle between the plates in degrees (required when the "
                             "table has an angle axis)")
    surface = parser.add_mutually_exclusive_group(required=True)
    surface.add_argument("--potential", metavar="U0",
                         help="surface potential z e psi0 / kT (potential tables)")
    surface.add_argument("--charge", metavar="S",
                         help="surface charge z e sigma lambda_D / (eps kT) (charge tables)")
    parser.add_argument("--thickness", metavar="T",
                        help="plate thickness in Debye lengths (default: the table's)")
    parser.add_argument("--out-of-range", default="raise",
                        choices=("raise", "clip", "nan", "extrapolate"),
                        help="outside the table: report it (default), clip to the nearest "
                             "table point, give NaN, or extrapolate with the physics "
                             "(beyond the largest gap and the longest plate)")
    parser.add_argument("--allow-partial", action="store_true",
                        help="accept a table in which some entries are missing")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object with the keys " + ", ".join(JSON_KEYS))


def _number(flag: str, text):
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{flag} {text!r} is not a number; give a dimensionless value "
                         "(Debye lengths, degrees, kT/(z e))") from None
    if not math.isfinite(value):
        raise ValueError(f"{flag} {text!r} is not finite")
    return value


def _in_options(message: str) -> str:
    """The Python API's advice in the words of this command's options."""
    message = re.sub(r"pass out_of_range=(.*?) \(or a mapping per axis\)",
                     lambda m: "pass --out-of-range " + m.group(1).replace("'", ""), message)
    message = message.replace("out_of_range='extrapolate'", "--out-of-range extrapolate")
    message = re.sub(r"use 'clip' or 'nan' for '\w+'", "use --out-of-range clip or nan",
                     message)
    message = message.replace("allow_partial=True (--allow-partial)", "--allow-partial")
    return re.sub(r"\b(length|gap|angle|potential|charge|thickness)=", r"--\1", message)


def run(args) -> int:
    """Look up one entry and print it; returns the exit status (0)."""
    from .interpolate import load_table

    values = {name: _number(f"--{name}", getattr(args, name)) for name in
              ("length", "gap", "angle", "potential", "charge", "thickness")}
    try:
        table = load_table(args.file, allow_partial=args.allow_partial)
        f = table.force(**values, out_of_range=args.out_of_range)
    except ValueError as exc:
        raise ValueError(_in_options(str(exc))) from None
    record = {"F_total": f.total, "F_osmotic": f.osmotic, "F_maxwell": f.maxwell,
              "x_center": f.x_center, "moment": f.moment, "status": f.status}
    if args.json:
        print(json.dumps({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                          for k, v in record.items()}, allow_nan=False))
        return 0
    given = ", ".join(f"{k} {v:g}" for k, v in values.items() if v is not None)
    print(f"{args.file}: {given} ({_STATUS.get(f.status, f'status {f.status}')})")
    print("per unit depth, dimensionless (n0 kT lambda_D; x_center from plate 1's near end "
          "in lambda_D; moment about its centroid in n0 kT lambda_D^2)")
    for key in JSON_KEYS[:-1]:
        print(f"  {key:<10} {record[key]:.6g}")
    return 0

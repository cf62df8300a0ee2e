"""The ``pbgrid`` command line: ``pbgrid force``, ``pbgrid table ...``, ``query`` and ``bench``.

Contract: bad input gives one line
``pbgrid: error: ...`` on stderr and exit status 2, a failed computation (no
convergence) one line and status 1, never a traceback. ``main`` returns the exit
status so tests can call it in-process.

Inputs are dimensionless (Debye lengths, kT/(z e), degrees) unless ``--concentration``
is given; then lengths, potentials and charges must carry units ("100nm", "25mV",
"0.1 C/m^2") and the table shows SI values too. ``--json`` always prints the
dimensionless contract keys only.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib.util
import json
import math
import os
import re
import sys
import warnings
from importlib.metadata import PackageNotFoundError, version as _version
from pathlib import Path

from .settings import NUMERICS

__all__ = ["main"]

PROG = "pbgrid"
EXIT_FAILURE, EXIT_USAGE = 1, 2
JSON_KEYS = ("F_total", "F_osmotic", "F_maxwell", "x_center", "moment", "error_estimate",
             "unknowns", "seconds")
PLOT_SUFFIXES = (".png", ".pdf", ".svg")

# kind -> (what a bare number means without --concentration, an example with units)
_KINDS = {
    "length": ("Debye lengths", "100nm"),
    "potential": ("kT/(z e)", "25mV"),
    "charge": ("units of eps kT / (z e lambda_D)", "0.1 C/m^2"),
}
_QUANTITY = re.compile(r"\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*(\S.*?)\s*$")
# A value that starts with "-" but is a number ("-1e-3", "-100nm", "-inf"): argparse
# would take it for an option, so it is glued to its flag ("--length=-100nm") first.
_NEGATIVE_VALUE = re.compile(r"-(?:\.?\d|inf|nan)", re.IGNORECASE)
_CONCENTRATION_UNITS = {"M": 1.0, "mol/L": 1.0, "mol/l": 1.0, "mM": 1e-3, "mmol/L": 1e-3,
                        "mmol/l": 1e-3, "uM": 1e-6, "umol/L": 1e-6, "umol/l": 1e-6}


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def _package_version() -> str:
    try:
        return _version("pbgrid")
    except PackageNotFoundError:
        return "0+unknown"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block), raised so `main` can return 2."""

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, allow_abbrev=False,
                     description="Poisson-Boltzmann double-layer forces between finite "
                                 "clay platelets.")
    parser.add_argument("--version", action="version", version=f"{PROG} {_package_version()}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    force = commands.add_parser(
        "force", allow_abbrev=False, formatter_class=argparse.RawDescriptionHelpFormatter,
        help="force and moment on one plate of a symmetric pair",
        description="Force per unit depth on plate 1 of a mirror-symmetric plate pair, "
                    "from the mid-plane traction.\n\n"
                    "Dimensionless by default: lengths in Debye lengths, potential in "
                    "kT/(z e),\ncharge as s = z e sigma lambda_D / (eps kT), angle in "
                    "degrees. With --concentration,\n--length, --gap, --thickness, "
                    "--potential and --charge need units (e.g. 100nm, 25mV,\n0.1 C/m^2) "
                    "and the table shows SI values too; --json stays dimensionless.",
        epilog=_ranges_help() + "\n\nexamples:\n"
               "  pbgrid force --length 10 --gap 1 --potential 4\n"
               "  pbgrid force --length 2 --gap 1 --angle 30 --potential 2 --spacing 0.125 --json\n"
               "  pbgrid force --concentration 1e-3 --length 100nm --gap 5nm --potential 50mV")
    geometry = force.add_argument_group("geometry")
    geometry.add_argument("--length", required=True, metavar="L",
                          help="plate length, > 0 (Debye lengths, or e.g. '100nm')")
    geometry.add_argument("--gap", required=True, metavar="D",
                          help="minimum surface-to-surface distance, > 0")
    geometry.add_argument("--angle", default="0", metavar="THETA",
                          help="angle between the plates in degrees, 0 (parallel) to 180; "
                               "default 0")
    geometry.add_argument("--thickness", default="0", metavar="T",
                          help="plate thickness, 0 = thin plate (default)")
    surface = force.add_argument_group("surface (one of)").add_mutually_exclusive_group(
        required=True)
    surface.add_argument("--potential", metavar="U0",
                         help="constant surface potential (kT/(z e), or e.g. '25mV')")
    surface.add_argument("--charge", metavar="S",
                         help="constant surface charge (dimensionless s, or e.g. '0.1 C/m^2')")
    grid = force.add_argument_group("numerics")
    grid.add_argument("--spacing", metavar="H",
                      help="finest grid spacing in Debye lengths: one solve, no error "
                           "estimate (default: automatic refinement to --accuracy)")
    grid.add_argument("--accuracy", metavar="A",
                      help="target relative error of F_total without --spacing "
                           "(default 1e-3)")
    grid.add_argument("--atol", metavar="F", help="absolute floor of the target in n0 kT "
                      f"lambda_D (default {NUMERICS.force_atol:g}; 0: relative only)")
    grid.add_argument("--no-crop", action="store_true", help="keep the whole plate in the box")
    grid.add_argument("--method", choices=("fas", "sor"), default="fas",
                      help="nonlinear solver: full multigrid (fas, default) or SOR")
    grid.add_argument("--max-unknowns", metavar="N",
                      help="largest grid (nodes) to use; inputs that need more are refused "
                           "before any work, naming the input (default "
                           f"{_default_budget():.3g}, about "
                           f"{_default_budget() * _bytes_per_node() / 2**30:.1f} GiB)")
    salt = force.add_argument_group("physical units")
    salt.add_argument("--concentration", metavar="C",
                      help="salt concentration in mol/L (or e.g. '1mM'); switches to SI "
                           "units")
    salt.add_argument("--valence", metavar="Z", help="ion valence of the z:z salt (default 1)")
    salt.add_argument("--temperature", metavar="K", help="temperature in kelvin "
                                                          "(default 298.15)")
    salt.add_argument("--permittivity", "--relative-permittivity", dest="permittivity",
                      metavar="EPSR", help="relative permittivity of the solvent "
                                           "(default 78.5)")
    out = force.add_argument_group("output")
    out.add_argument("--json", action="store_true",
                     help="print one JSON object with the keys " + ", ".join(JSON_KEYS)
                          + " (dimensionless)")
    out.add_argument("--plot", metavar="FILE.png",
                     help="also write a figure of the potential and the mid-plane traction "
                          "(needs matplotlib)")
    force.set_defaults(run=_run_force)

    from .bench.runner import add_arguments as add_bench_arguments
    add_bench_arguments(commands.add_parser(
        "bench", allow_abbrev=False, help="run the benchmark suites, write JSON and a summary",
        description="Time pbgrid against the alternatives (solvers, compute_force, table "
                    "builds, lookups) and record the machine; --quick takes under two "
                    "minutes."))
    commands.choices["bench"].set_defaults(run=_run_bench)

    from .table.cli import add_table_commands
    add_table_commands(commands).set_defaults(run=_run_table)

    from . import query
    query.add_arguments(commands.add_parser(
        "query", allow_abbrev=False, help="look up one entry of a force table",
        description="Interpolate a force table built by 'pbgrid table build' "
                    "(dimensionless inputs and outputs, as in the table)."))
    commands.choices["query"].set_defaults(run=_run_query)
    return parser


def _ranges_help() -> str:
    from .ranges import RANGES_TEXT
    return ("valid ranges (dimensionless; where --accuracy 1e-3 is reached within the "
            "node budget):\n  " + RANGES_TEXT.replace("; ", ";\n  "))


def _default_budget() -> int:
    from .budget import DEFAULT_MAX_UNKNOWNS
    return DEFAULT_MAX_UNKNOWNS


def _bytes_per_node() -> int:
    from .budget import BYTES_PER_NODE
    return BYTES_PER_NODE


def _value_flags(parser: argparse.ArgumentParser) -> set[str]:
    """Option strings that take a value, in all subcommands."""
    flags = set()
    parsers = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            parsers.extend(action.choices.values())
    for p in parsers:
        for action in p._actions:
            if action.nargs is None and action.option_strings:
                flags.update(action.option_strings)
    return flags


def _glue_negative_values(argv: list[str], flags: set[str]) -> list[str]:
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        if arg in flags and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{arg}={argv[i + 1]}")
            i += 2
        else:
            out.append(arg)
            i += 1
    return out


# ------------------------------------------------------------------ values
def _number(flag: str, text: str, with_unit: str, otherwise: str) -> float:
    """``text`` as a float, else a UsageError: ``with_unit`` continues the message for a
    quantity with a unit, ``otherwise`` the one for anything else."""
    try:
        return float(text)
    except ValueError:
        pass
    match = _QUANTITY.fullmatch(text)
    if match:
        raise UsageError(f"{flag} {text!r} has a unit ({match.group(1)!r}){with_unit}")
    raise UsageError(f"{flag} {text!r} is not a number; {otherwise}")


def _plain(flag: str, text: str, what: str, example: str = "1") -> float:
    """A number without units (the library checks finiteness and ranges)."""
    return _number(flag, text, f" but {flag} takes a plain number in {what}",
                   f"give e.g. {flag} {example}")


def _dimensionless(flag: str, text: str, kind: str) -> float:
    """A bare number in the solver's units; a value with units needs --concentration."""
    what, example = _KINDS[kind]
    return _number(flag, text, "; physical units need --concentration (mol/L) to set the "
                   f"Debye length, e.g. --concentration 1e-3; without it give {flag} as a "
                   f"plain number in {what}",
                   f"give a number in {what}, or a quantity such as {example!r} together "
                   "with --concentration")


def _physical(flag: str, text: str, kind: str) -> float:
    """A quantity with units, in SI (m, V, C/m^2)."""
    from .units import _UNITS, parse_quantity

    example = _KINDS[kind][1]
    accepted = ", ".join(_UNITS[kind])
    try:
        float(text)
    except ValueError:
        pass
    else:
        raise UsageError(f"{flag} {text} needs a unit because --concentration is given, "
                         f"e.g. {flag} {example!r}; {kind} units: {accepted}")
    try:
        return parse_quantity(text, kind)
    except ValueError as exc:
        raise UsageError(f"{flag}: {exc}") from None


def _concentration(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        pass
    match = _QUANTITY.fullmatch(text)
    if match and match.group(1).replace(" ", "") in _CONCENTRATION_UNITS:
        number = float(text.strip()[: len(text.strip()) - len(match.group(1))])
        return number * _CONCENTRATION_UNITS[match.group(1).replace(" ", "")]
    raise UsageError(f"--concentration {text!r} is not a concentration; give mol/L as a "
                     "number (1 mM = 1e-3) or with a unit: M, mM, uM, mol/L, mmol/L")


def _is_zero(text: str) -> bool:
    try:
        return float(text) == 0.0
    except ValueError:
        return False


def _plain_integer(flag: str, text: str) -> int:
    """A count such as 16000000, 1.6e7 or 16_000_000 (a whole number)."""
    try:
        value = float(text.replace("_", ""))
    except ValueError:
        raise UsageError(f"{flag} {text!r} is not a number; give e.g. {flag} 16e6") from None
    if not math.isfinite(value) or value != int(value) or value < 1000:
        raise UsageError(f"{flag} {text} must be a whole number >= 1000, e.g. {flag} 16e6")
    return int(value)


def _integer(flag: str, text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise UsageError(f"{flag} {text!r} is not an integer; give e.g. {flag} 1") from None


class _Inputs:
    """The parsed `force` inputs: dimensionless values plus, with a salt, the SI ones."""

    def __init__(self, args):
        import pbgrid

        self.electrolyte = None  # set first: context() needs it
        self.given = {}  # flag -> the user's text, for the table (physical units only)
        salt_flags = {"--valence": args.valence, "--temperature": args.temperature,
                      "--permittivity": args.permittivity}
        if args.concentration is None:
            for flag, value in salt_flags.items():
                if value is not None:
                    raise UsageError(f"{flag} {value} only applies with --concentration "
                                     "(mol/L), which switches to physical units")
            length = _dimensionless("--length", args.length, "length")
            gap = _dimensionless("--gap", args.gap, "length")
            thickness = _dimensionless("--thickness", args.thickness, "length")
            if args.potential is not None:
                value = _dimensionless("--potential", args.potential, "potential")
            else:
                value = _dimensionless("--charge", args.charge, "charge")
        else:
            kwargs = {"concentration": _concentration(args.concentration)}
            if args.valence is not None:
                kwargs["valence"] = _integer("--valence", args.valence)
            if args.temperature is not None:
                kwargs["temperature"] = _plain("--temperature", args.temperature, "kelvin",
                                               "298.15")
            if args.permittivity is not None:
                kwargs["relative_permittivity"] = _plain("--permittivity", args.permittivity,
                                                         "(relative permittivity)", "78.5")
            try:
                self.electrolyte = el = pbgrid.Electrolyte(**kwargs)
            except (ValueError, TypeError) as exc:
                # Named by the options given, not the library's keywords.
                text = str(exc)
                for keyword, flag in (("relative_permittivity", "--permittivity"),
                                      ("temperature", "--temperature"),
                                      ("valence", "--valence"),
                                      ("concentration", "--concentration")):
                    if text.startswith(f"{keyword} = "):
                        text = f"{flag} {text[len(keyword) + 3:]}"
                        break
                raise UsageError(text) from None
            si = {}
            for flag, text, positive in (("--length", args.length, True),
                                         ("--gap", args.gap, True),
                                         ("--thickness", args.thickness, False)):
                if flag == "--thickness" and _is_zero(text):
                    si[flag] = 0.0  # zero needs no unit
                    continue
                si[flag] = _physical(flag, text, "length")
                self.given[flag] = text
                if positive and not si[flag] > 0:
                    raise UsageError(f"{flag} {text!r} must be > 0")
                if not si[flag] >= 0:
                    raise UsageError(f"{flag} {text!r} must be >= 0")
            length, gap, thickness = (el.to_length(si[f]) for f in
                                      ("--length", "--gap", "--thickness"))
            if args.potential is not None:
                value = el.to_potential(_physical("--potential", args.potential, "potential"))
                self.given["--potential"] = args.potential
            else:
                value = el.to_charge(_physical("--charge", args.charge, "charge"))
                self.given["--charge"] = args.charge
        angle = _plain("--angle", args.angle, "degrees", "30")
        self.spacing = None if args.spacing is None else _plain(
            "--spacing", args.spacing, "Debye lengths", "0.0625")
        if args.accuracy is not None and args.spacing is not None:
            raise UsageError(f"--accuracy {args.accuracy} and --spacing {args.spacing} exclude "
                             "each other: --spacing is one solve without an error estimate, "
                             "--accuracy refines automatically")
        self.accuracy = 1e-3 if args.accuracy is None else _plain(
            "--accuracy", args.accuracy, "(a relative error)", "1e-3")
        if args.atol is not None and args.spacing is not None:
            raise UsageError(f"--atol {args.atol} and --spacing exclude each other")
        self.atol = NUMERICS.force_atol if args.atol is None else _plain(
            "--atol", args.atol, "n0 kT lambda_D", "1e-4")
        self.crop = not args.no_crop
        self.method = args.method
        self.max_unknowns = (_default_budget() if args.max_unknowns is None
                             else _plain_integer("--max-unknowns", args.max_unknowns))
        with self.library_errors():
            self.pair = pbgrid.PlatePair(length=length, gap=gap, angle=angle,
                                         thickness=thickness)
            if args.potential is not None:
                self.surface = pbgrid.ConstantPotential(value)
            else:
                self.surface = pbgrid.ConstantCharge(value)
            # The stated ranges hold for a single --spacing solve too (exit 2, not a
            # number its grid cannot support); a gap beyond the far-field cut-off has
            # force 0 whatever the potential.
            from .ranges import check_ranges

            if self.pair.gap < NUMERICS.zero_gap:
                check_ranges(self.pair, self.surface, remedy=None,
                             options={"length": "--length", "potential": "--potential",
                                      "charge": "--charge"})

    @contextlib.contextmanager
    def library_errors(self):
        """Turn the library's ValueError/TypeError (bad input) into a UsageError."""
        from numpy.linalg import LinAlgError

        try:
            yield
        except LinAlgError:
            raise
        except (ValueError, TypeError) as exc:
            raise UsageError(f"{exc}{self.context()}") from None

    def context(self) -> str:
        """What the library's dimensionless numbers mean, for its error messages."""
        el = self.electrolyte
        if el is None:
            return ""
        return (f" (dimensionless: lengths in Debye lengths of {_si(el.debye_length, 'm')}, "
                f"potentials in kT/(z e) = {_si(el.thermal_voltage, 'V')})")


# ------------------------------------------------------------------ output
_PREFIXES = ((1e-12, "p"), (1e-9, "n"), (1e-6, "u"), (1e-3, "m"), (1.0, ""))


def _si(value: float, unit: str) -> str:
    """A length or potential with a readable prefix: 9.62e-09 m -> '9.62 nm'."""
    if not math.isfinite(value) or value == 0:
        return f"{value:g} {unit}"
    for scale, prefix in reversed(_PREFIXES):
        if abs(value) >= scale:
            return f"{value / scale:.4g} {prefix}{unit}"
    return f"{value:.4g} {unit}"


def _fmt(value) -> str:
    if isinstance(value, int):
        return str(value)
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:.6g}"


def _spacing(value) -> str:
    """A grid spacing, which may be one number or (hx, hy)."""
    try:
        return f"{float(value):g}"
    except TypeError:
        return " x ".join(f"{float(v):g}" for v in value)


def _record(force) -> dict:
    def number(v):
        v = float(v)
        return v if math.isfinite(v) else None
    return {"F_total": number(force.total), "F_osmotic": number(force.osmotic),
            "F_maxwell": number(force.maxwell), "x_center": number(force.x_center),
            "moment": number(force.moment), "error_estimate": number(force.error_estimate),
            "unknowns": int(force.unknowns), "seconds": float(force.seconds)}


def _table(inputs: _Inputs, force, record: dict) -> str:
    pair, surface, el = inputs.pair, inputs.surface, inputs.electrolyte
    lines = ["inputs (dimensionless: lengths in Debye lengths, potential in kT/(z e))"]

    def given(flag):
        return f"   [{inputs.given[flag]}]" if flag in inputs.given else ""

    name = "potential u0" if surface.kind == "constant_potential" else "charge s"
    flag = "--potential" if surface.kind == "constant_potential" else "--charge"
    rows = [("length", _fmt(pair.length) + given("--length")),
            ("gap", _fmt(pair.gap) + given("--gap")),
            ("angle", f"{pair.angle:g} deg"),
            ("thickness", _fmt(pair.thickness) + given("--thickness")),
            (name, _fmt(surface.value) + given(flag))]
    if el is not None:
        rows.append(("electrolyte", f"{el.concentration:g} mol/L, z = {el.valence}, "
                                    f"{el.temperature:g} K, eps_r = {el.relative_permittivity:g}"))
        rows.append(("Debye length", _si(el.debye_length, "m")))
    from .farfield import switch_gap

    if inputs.spacing is None and pair.gap >= NUMERICS.zero_gap:
        rows.append(("grid", f"none: from gap {NUMERICS.zero_gap:g} on the force is below the "
                             "smallest float"))
    elif inputs.spacing is None and pair.gap >= switch_gap(surface, inputs.accuracy):
        rows.append(("grid", f"far-field asymptote to accuracy {inputs.accuracy:g}: one "
                             "isolated plate, finest spacing "
                             f"{_spacing(force.spacing)} ({inputs.method})"))
    elif inputs.spacing is None:
        rows.append(("grid", f"refined to accuracy {inputs.accuracy:g} ({inputs.method}), "
                             f"finest spacing {_spacing(force.spacing)}"))
    else:
        rows.append(("grid", f"spacing {_spacing(force.spacing)}, single solve "
                             f"({inputs.method})"))
    lines += [f"  {k:<15} {v}" for k, v in rows]

    share = force.maxwell_fraction * 100.0
    maxwell_note = f"   ({share:.3g} % of F_total)" if math.isfinite(share) else ""
    if record["error_estimate"] is None:
        error_note = "   (single solve; omit --spacing for an estimate)"
    elif record["F_total"]:
        error_note = f"   ({record['error_estimate'] / abs(record['F_total']):.2g} relative)"
    else:
        error_note = ""
    results = [
        ("F_total", record["F_total"], "force", ""),
        ("F_osmotic", record["F_osmotic"], "force", ""),
        ("F_maxwell", record["F_maxwell"], "force", maxwell_note),
        ("x_center", record["x_center"], "length", ""),
        ("moment", record["moment"], "moment", ""),
        ("error_estimate", record["error_estimate"], "force", error_note),
        ("unknowns", record["unknowns"], None, ""),
        ("seconds", round(record["seconds"], 3), None, ""),
    ]
    lines.append("results per unit depth (units n0 kT lambda_D; x_center from plate 1's near "
                 "end; moment about its centroid, n0 kT lambda_D^2)")
    if el is not None:
        lines.append(f"  {'':<15} {'dimensionless':<14} SI")
    convert = None if el is None else {
        "force": (el.force_to_si, "N/m"),
        "length": (el.from_length, "m"),
        "moment": (el.moment_to_si, "N"),
    }
    for key, value, kind, note in results:
        text = _fmt(value)
        if convert is not None and kind is not None:
            to_si, unit = convert[kind]
            si = "n/a" if value is None else f"{to_si(value):.6g} {unit}"
            text = f"{text:<14} {si}"
        lines.append(f"  {key:<15} {text}{note}")
    return "\n".join(lines)


# ------------------------------------------------------------------ commands
def _have_matplotlib() -> bool:
    return importlib.util.find_spec("matplotlib") is not None


def writable_problem(path: Path) -> str | None:
    """Why a figure could not be written at ``path`` (a directory, or a directory that
    takes no new file: `pbgrid.table.schema.check_writable`'s probe), or None."""
    from .table.schema import check_writable

    if path.is_dir():
        return "is a directory; give a file name"
    try:
        check_writable(path)
    except OSError as exc:
        return f"cannot write it ({exc.strerror or exc})"
    return None


def _check_plot(path_text: str) -> Path:
    path = Path(path_text)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise UsageError(f"--plot {path_text!r} must end in one of {', '.join(PLOT_SUFFIXES)}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"--plot {path_text!r}: directory {str(parent)!r} does not exist")
    # Before the solve, which may take long, rather than after it.
    unwritable = writable_problem(path)
    if unwritable:
        raise UsageError(f"--plot {path_text!r}: {unwritable}")
    if not _have_matplotlib():
        raise UsageError("--plot needs matplotlib, which is not installed: "
                         "pip install matplotlib")
    try:
        from . import plot  # noqa: F401
    except ImportError as exc:
        raise UsageError(f"--plot is not available in this installation ({exc}); "
                         "pip install matplotlib") from None
    return path


def _compute(inputs: _Inputs):
    """The force, and a solution for the figure when one was solved."""
    import pbgrid

    from .budget import check_budget

    if inputs.spacing is None:
        force = pbgrid.compute_force(inputs.pair, inputs.surface, accuracy=inputs.accuracy,
                                     atol=inputs.atol, crop=inputs.crop, method=inputs.method,
                                     max_unknowns=inputs.max_unknowns)
        return force, None
    # One grid: refused up front if it exceeds the budget (BudgetError is a ValueError).
    check_budget(inputs.pair, inputs.surface, inputs.spacing, inputs.max_unknowns)
    solution = pbgrid.solve(inputs.pair, inputs.surface, spacing=inputs.spacing,
                            method=inputs.method)
    return pbgrid.midplane_force(solution), solution


class Output:
    """stdout for a command that has work left after printing (a figure to draw, a
    table to validate): if the reader goes away (`| head`), the work goes on, and the
    broken pipe is raised once it is done, for `main` to end quietly."""

    def __init__(self):
        self.broken: BrokenPipeError | None = None

    def print(self, text: str) -> None:
        if self.broken is not None:
            return
        try:
            print(text, flush=True)
        except BrokenPipeError as exc:
            self.broken = exc

    def close(self) -> None:
        if self.broken is not None:
            raise self.broken


def _run_force(args) -> int:
    inputs = _Inputs(args)
    plot_path = None if args.plot is None else _check_plot(args.plot)
    caught: list = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with inputs.library_errors():
                force, solution = _compute(inputs)
    finally:
        _report_warnings(caught)
    record = _record(force)
    out = Output()
    out.print(json.dumps(record, allow_nan=False) if args.json
              else _table(inputs, force, record))
    if plot_path is not None:
        with inputs.library_errors():
            _plot(inputs, solution, plot_path, force)
    out.close()
    return 0


def _plot(inputs: _Inputs, solution, path: Path, force) -> None:
    import pbgrid
    from . import plot
    from .solver import default_spacing

    if solution is None:
        # compute_force keeps no solution: draw one solve at the default resolution.
        solution = pbgrid.solve(inputs.pair, inputs.surface, spacing=default_spacing(inputs.pair),
                                method=inputs.method)
    pair, surface = inputs.pair, inputs.surface
    value = (f"u0 = {surface.value:g}" if surface.kind == "constant_potential"
             else f"s = {surface.value:g}")
    title = (f"L = {pair.length:g}, D = {pair.gap:g}, angle = {pair.angle:g} deg, {value} "
             f"(spacing {_spacing(solution.spacing)})")
    try:
        # The legend reports the force the table printed (extrapolated without --spacing).
        plot.plot_force(solution, path, title=title, force=force)
    except ImportError:
        raise UsageError("--plot needs matplotlib, which is not installed: "
                         "pip install matplotlib") from None
    except OSError as exc:
        raise _Failure(f"cannot write --plot {str(path)!r}: {exc.strerror or exc}") from None


def _report_warnings(caught) -> None:
    for w in caught:
        if issubclass(w.category, (RuntimeWarning, UserWarning)):
            message = " ".join(str(w.message).split())
            if message.startswith("compute_force:") and "accuracy" in message:
                message += ("; the result below carries that larger error_estimate "
                            "(ask for a larger --accuracy)")
            print(f"{PROG}: warning: {message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _run_bench(args) -> int:
    from .bench.runner import main as run_bench
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {str(args.out)!r} is a file; give a folder")
    if run_bench(args) != 0:
        raise _Failure(f"a benchmark suite failed; see the JSON in {str(args.out)!r}")
    return 0


class _Failure(Exception):
    """A computation or environment failure: one line, exit status 1."""


def _run_table(args) -> int:
    from .table.cli import run_table
    from .table.errors import TableFailure, TableInputError

    try:
        return run_table(args)
    except TableInputError as exc:
        raise UsageError(str(exc)) from None
    except TableFailure as exc:
        raise _Failure(str(exc)) from None


def _run_query(args) -> int:
    from . import query

    try:
        return query.run(args)
    except (ValueError, TypeError) as exc:
        raise UsageError(str(exc)) from None


# ------------------------------------------------------------------ main
def _error(message: str) -> None:
    message = " ".join(str(message).split()) or "unknown error"
    print(f"{PROG}: error: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    Examples
    --------
    >>> main(["force", "--length", "2", "--gap", "1", "--potential", "2",
    ...       "--spacing", "0.125", "--json"])  # doctest: +ELLIPSIS
    {"F_total": 10.05..., "F_osmotic": ...}
    0
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = _build_parser()
    try:
        args = parser.parse_args(_glue_negative_values(argv, _value_flags(parser)))
        if getattr(args, "run", None) is None:
            raise UsageError(f"give a command: force, table, query or bench "
                             f"(see '{PROG} --help')")
        status = args.run(args)
        # Buffered output would otherwise meet a closed pipe only at the interpreter's exit.
        # (No stdout at all, `>&-`: print discards, as here.)
        if sys.stdout is not None:
            sys.stdout.flush()
        return status
    except SystemExit as exc:  # --help and --version print and exit 0
        return exc.code if isinstance(exc.code, int) else 0
    except UsageError as exc:
        _error(exc)
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        from .table.executor import Terminated

        # 128 + the signal's number, as a shell reports a process the signal ended.
        terminated = isinstance(exc, Terminated)
        if not getattr(exc, "told", False):     # else a line said what was kept
            print(f"{PROG}: {'terminated (SIGTERM)' if terminated else 'interrupted'}",
                  file=sys.stderr)
        return 143 if terminated else 130
    except BrokenPipeError as exc:
        if not _reader_gone():
            return _failure(exc)
        # The reader stopped reading (`pbgrid table info FILE | head`): no error to report;
        # stdout goes to /dev/null so that the flush at exit does not fail again.
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (AttributeError, OSError, ValueError):
            pass
        return 141
    except Exception as exc:  # noqa: BLE001 - every failure becomes one line
        return _failure(exc)


def _reader_gone() -> bool:
    """Whether stdout is a pipe whose reader has closed it (poll's POLLERR on Linux,
    POLLHUP elsewhere), rather than some other pipe having broken. Without poll
    (Windows) it cannot tell, and says yes: a quiet end, as before it could."""
    import select

    if not hasattr(select, "poll"):
        return True
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        gone = select.POLLERR | select.POLLHUP
        return any(event & gone for _, event in poller.poll(0))
    except (AttributeError, OSError, ValueError):
        return False


def _failure(exc: Exception) -> int:
    """Report a failure of the computation (or of pbgrid itself) in one line; status 1."""
    from .errors import ConvergenceError

    if isinstance(exc, _Failure):
        _error(exc)
    elif isinstance(exc, ConvergenceError):
        _error(f"{exc}; the computation failed (try --method sor, another --spacing "
               "or a smaller --potential)")
    elif isinstance(exc, (ArithmeticError, MemoryError, RuntimeError, ValueError)):
        _error(f"the computation failed: {type(exc).__name__}: {exc}")
    elif isinstance(exc, OSError) and exc.strerror and exc.filename:
        # A file that cannot be read or written: the machine's answer, not a bug.
        _error(f"cannot use {str(exc.filename)!r}: {exc.strerror}")
    elif isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EBADF, errno.EIO):
        # Output that cannot be written (stdout on /dev/full or a full disk).
        _error(f"cannot write the output: {exc.strerror}")
    else:
        if os.environ.get("PBGRID_TRACEBACK"):
            raise exc
        _error(f"unexpected {type(exc).__name__}: {exc} (a bug, please report it; "
               "PBGRID_TRACEBACK=1 shows the traceback)")
    return EXIT_FAILURE

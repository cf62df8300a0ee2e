"""The ``pbgrid table`` commands: build, info, plot, validate.

`add_table_commands` adds them to the main parser's subcommands; `run_table` runs the one
chosen. Bad input raises `TableInputError` (the main command line prints one line and
exits with status 2), a failure of the machinery `TableFailure` (status 1).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import sys
from pathlib import Path

from .errors import TableFailure, TableInputError

__all__ = ["add_table_commands", "run_table"]

PROG = "pbgrid"
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
VALIDATE_MODULE = "pbgrid.table.validate"


def add_table_commands(commands) -> argparse.ArgumentParser:
    """Add ``table`` with its subcommands to ``commands`` (an argparse subparsers action);
    return the ``table`` parser so the caller can set what runs it."""
    table = commands.add_parser(
        "table", allow_abbrev=False, help="build and inspect force tables for DEM codes",
        description="Force tables: sweeps of compute_force over length, gap, angle, "
                    "potential or charge (and thickness) in one CF netCDF file.")
    sub = table.add_subparsers(dest="table_command", metavar="COMMAND")

    build = sub.add_parser(
        "build", allow_abbrev=False, formatter_class=argparse.RawDescriptionHelpFormatter,
        help="compute every entry of a TOML spec into a netCDF table",
        description="Compute every entry of SPEC.toml in parallel and write FILE.nc.\n\n"
                    "Finished entries go to FILE.nc.journal as they finish: rerun the same "
                    "command after\na crash or a kill and the build resumes from it. Run "
                    "over its finished table, it\nleaves the file as it is.",
        epilog="examples:\n"
               "  pbgrid table build tables/quick.toml --out quick.nc\n"
               "  pbgrid table build big.toml --out big.nc --cluster local --workers 8\n"
               "  pbgrid table build big.toml --out big.nc --scheduler tcp://10.0.0.5:8786\n"
               "  pbgrid table build finer.toml --out finer.nc --reuse old.nc")
    build.add_argument("spec", metavar="SPEC.toml", help="the build spec")
    build.add_argument("--out", required=True, metavar="FILE.nc", help="the table file")
    build.add_argument("--workers", metavar="N",
                       help="worker processes (local pool or --cluster local); default: "
                            "one per core")
    where = build.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing dask.distributed cluster "
                            "(pip install 'dask[distributed]')")
    where.add_argument("--cluster", choices=("local",),
                       help="run on a dask LocalCluster started for this build")
    build.add_argument("--fresh", action="store_true",
                       help="compute every entry again: discard an existing journal "
                            "instead of resuming from it, and take nothing from a table "
                            "already at --out (replacing one that holds other entries)")
    build.add_argument("--reuse", nargs="+", default=[], metavar="FILE.nc",
                       help="copy the entries at these tables' nodes instead of computing "
                            "them (tables built with the same numerics and solver settings)")
    build.add_argument("--no-twins", action="store_true",
                       help="solve every entry on its own, also those whose cropped problem "
                            "another length already solves")
    build.add_argument("--slice-by", metavar="AXIS",
                       help="compute one node of AXIS at a time, in its order, writing the "
                            "file as each slice is finished")
    build.add_argument("--checkpoint", metavar="SECONDS", default="600",
                       help="also write the file, marked incomplete, every SECONDS "
                            "(default 600; 0: only at the end)")
    build.add_argument("--no-validate", action="store_true",
                       help="skip the validation (off-node solves) after the build")
    build.add_argument("--validate-samples", metavar="N",
                       help="off-node samples of the validation (default: its own)")
    build.add_argument("--no-progress", action="store_true",
                       help="no progress bar (it is shown only on a terminal anyway)")

    info = sub.add_parser("info", allow_abbrev=False,
                          help="axes, completeness, worst error, provenance of a table",
                          description="Summarise a table file.")
    info.add_argument("file", metavar="FILE.nc")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")

    plot = sub.add_parser("plot", allow_abbrev=False, help="force against gap, as a figure",
                          description="Draw F_total and F_osmotic against the gap for a few "
                                      "lengths and angles of a table.")
    plot.add_argument("file", metavar="FILE.nc")
    plot.add_argument("--out", required=True, metavar="FIG.png",
                      help="the figure (.png, .pdf or .svg)")

    validate = sub.add_parser("validate", allow_abbrev=False,
                              help="solve random off-node points and store the "
                                   "interpolation error in the file",
                              description="Validate a table against off-node solves.")
    validate.add_argument("file", metavar="FILE.nc")
    validate.add_argument("--samples", metavar="N", help="number of off-node points")
    validate.add_argument("--seed", metavar="S", default="0", help="random seed (default 0)")
    validate.add_argument("--rule", choices=("file", "default"), default="file",
                          help="interpolate with the file's rule (default) or with this "
                               "pbgrid's default rule, which then replaces it")
    validate.add_argument("--stored", action="store_true",
                          help="look up the stored samples again instead of solving new "
                               "ones (after --rule default, say)")
    validate.add_argument("--reference-accuracy", metavar="R",
                          help="accuracy of the reference solves (default the table's)")
    validate.add_argument("--reference-atol", metavar="A",
                          help="absolute floor of the reference solves (default a "
                               "hundredth of the table's atol, so that 1 %% is resolved at "
                               "the floor; the target's floor stays the table's)")
    validate.add_argument("--along", metavar="AXIS",
                          help="points off the nodes of this axis only (the others on "
                               "random nodes): that axis' own error, printed, not stored")
    validate.add_argument("--workers", metavar="N",
                          help="worker processes of the solves (1: in this process); "
                               "default: one per core")
    return table


def run_table(args) -> int:
    """Run the ``table`` subcommand in ``args``; return the exit status."""
    commands = {"build": _build, "info": _info, "plot": _plot, "validate": _validate}
    command = commands.get(getattr(args, "table_command", None))
    if command is None:
        raise TableInputError(f"give a table command: {', '.join(commands)} "
                              f"(see '{PROG} table --help')")
    return command(args)


# The largest seed the file can store with the samples (an int64), checked like the
# sample limit before any solve rather than after them.
SEED_LIMIT = 2**63 - 1
# Memory of a worker process with pbgrid imported, before its first solve (measured
# 0.2-0.3 GB; solves add more): a --workers count this machine cannot hold is refused.
WORKER_BYTES = 0.25 * 2**30


def _integer(flag: str, text: str | None, low: int, high: int | None = None) -> int | None:
    if text is None:
        return None
    try:
        value = int(text)
    except ValueError:
        raise TableInputError(f"{flag} {text!r} is not an integer") from None
    if value < low:
        raise TableInputError(f"{flag} {value} must be >= {low}")
    if high is not None and value > high:
        raise TableInputError(f"{flag} {text} must be <= {high:,}")
    return value


def _check_workers(workers: int | None) -> None:
    from .._validate import digits, physical_memory

    memory = physical_memory()
    # Compared as int and float, exactly: a count beyond float range is refused too.
    if workers is not None and memory is not None and workers > memory // WORKER_BYTES:
        raise TableInputError(f"--workers {digits(workers)}: each worker process takes about "
                              f"{WORKER_BYTES / 2**30:g} GiB before its first solve, and "
                              f"this machine's {memory / 2**30:.3g} GiB hold at most "
                              f"{int(memory // WORKER_BYTES)}")


def _samples_limit() -> int | None:
    """The validation's largest sample count, where the lookup side is installed."""
    if importlib.util.find_spec(VALIDATE_MODULE) is None:
        return None
    return getattr(importlib.import_module(VALIDATE_MODULE), "SAMPLES_LIMIT", None)


def _say(message: str) -> None:
    from tqdm import tqdm

    # Through tqdm, so that a message does not break a progress bar on the terminal.
    tqdm.write(f"{PROG}: {message}", file=sys.stderr)


def _build(args) -> int:
    from ..cli import Output
    from .build import build_table

    workers = _integer("--workers", args.workers, 1)
    samples = _integer("--validate-samples", args.validate_samples, 1, _samples_limit())
    try:
        checkpoint = float(args.checkpoint)
    except ValueError:
        raise TableInputError(f"--checkpoint {args.checkpoint!r} is not a number of "
                              "seconds") from None
    if not checkpoint >= 0:
        raise TableInputError(f"--checkpoint {args.checkpoint} must be >= 0 seconds")
    if args.scheduler is not None and workers is not None:
        raise TableInputError("--workers applies to the local pool and --cluster local; a "
                              "--scheduler's workers are its own")
    _check_workers(workers)
    report = build_table(args.spec, args.out, workers=workers, scheduler=args.scheduler,
                         cluster=args.cluster, fresh=args.fresh,
                         checkpoint=checkpoint or None,
                         progress=False if args.no_progress else None, log=_say,
                         reuse=args.reuse, twins=not args.no_twins,
                         slice_by=args.slice_by)
    # A reader that stops reading (`| head`) does not cancel the validation.
    out = Output()
    out.print(report.summary())
    if report.missed:
        out.print(f"{len(report.missed)} entries stopped short of the accuracy, at the node "
                  "budget or where the next grid did not converge (status accuracy_not_met), "
                  f"e.g.: {report.missed[0]['message']}")
    for failure in report.failures[:10]:
        where = " ".join(f"{k}={v:g}" for k, v in failure.items() if k != "message")
        out.print(f"failed: {where}: {failure['message']}")
    if not args.no_validate and importlib.util.find_spec(VALIDATE_MODULE) is not None:
        validate = importlib.import_module(VALIDATE_MODULE)
        if report.unchanged and validate.stored_validation_current(args.out, samples):
            out.print(f"{args.out}: its validation is already stored, with these samples "
                      "and settings (pbgrid table info shows it); nothing to validate")
        else:
            # The build's pool size; a --scheduler's or --cluster's workers are not
            # this machine's, so the validation then takes one per local core.
            _run_validation(args.out, samples, 0, tell=out.print,
                            workers=workers if args.scheduler is None else None)
    if report.failures:
        raise TableFailure(f"{len(report.failures)} of {report.entries} entries failed; the "
                           f"table {args.out} records them (status failed, attribute "
                           "failures)")
    out.close()
    return 0


def _info(args) -> int:
    from .info import format_summary, table_summary

    summary = table_summary(args.file)
    lines = []
    # The distribution of the stored validation errors, where the lookup side is installed.
    if importlib.util.find_spec(VALIDATE_MODULE) is not None:
        validate = importlib.import_module(VALIDATE_MODULE)
        summary["validation"] = validate.validation_summary(args.file)
        lines = validate.format_validation(summary["validation"])
    if args.json:
        print(json.dumps(_finite(summary)))
    else:
        print("\n".join([format_summary(summary), *lines]))
    return 0


def _finite(value):
    """``value`` with NaN and infinities as None, so that --json writes standard JSON."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _plot(args) -> int:
    path = Path(args.out)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise TableInputError(f"--out {args.out!r} must end in one of "
                              f"{', '.join(FIGURE_SUFFIXES)}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise TableInputError(f"--out {args.out!r}: directory {str(parent)!r} does not exist")
    from ..cli import writable_problem

    unwritable = writable_problem(path)
    if unwritable:
        raise TableInputError(f"--out {args.out!r}: {unwritable}")
    if importlib.util.find_spec("matplotlib") is None:
        raise TableInputError("table plot needs matplotlib, which is not installed: "
                              "pip install matplotlib")
    from .plot import plot_table

    try:
        plot_table(args.file, path)
    except OSError as exc:
        if exc.filename is not None and str(exc.filename) != str(path):
            raise TableInputError(f"cannot read {args.file!r}: {exc.strerror or exc}") from None
        raise TableFailure(f"cannot write --out {args.out!r}: {exc.strerror or exc}") from None
    print(f"wrote {path}")
    return 0


def _validate(args) -> int:
    if importlib.util.find_spec(VALIDATE_MODULE) is None:
        raise TableFailure("table validation is not available in this version of pbgrid")
    if args.stored and (args.samples is not None or args.seed != "0"):
        raise TableInputError("--stored looks up the stored samples again; it takes no "
                              "--samples or --seed")
    samples = _integer("--samples", args.samples, 1, _samples_limit())
    workers = _integer("--workers", args.workers, 1)
    _check_workers(workers)
    seed = _integer("--seed", args.seed, 0, SEED_LIMIT)
    if args.along is None and Path(args.file).is_file():
        # The results are written into the file: refuse it before the solves, not after.
        from .schema import check_writable

        try:
            check_writable(args.file)
        except OSError as exc:
            raise TableInputError(f"{args.file}: cannot write the validation into it "
                                  f"({exc.strerror or exc})") from None
    _run_validation(args.file, samples, seed, rule=args.rule, stored=args.stored,
                    along=args.along,
                    reference_accuracy=_real("--reference-accuracy", args.reference_accuracy),
                    reference_atol=_real("--reference-atol", args.reference_atol),
                    workers=workers)
    return 0


def _real(flag: str, text: str | None) -> float | None:
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise TableInputError(f"{flag} {text!r} is not a number") from None


def _run_validation(path, samples: int | None, seed: int, tell=print, **options) -> None:
    import importlib

    validate_table = importlib.import_module(VALIDATE_MODULE).validate_table
    result = validate_table(path, samples=samples, seed=seed, log=_say, **options)
    if result is not None:
        tell(result)

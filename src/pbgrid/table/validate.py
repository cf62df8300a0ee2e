"""A table's proof of its own accuracy: off-node solves against the interpolated values.

`validate_table` draws random points between the nodes (a random cell of each axis and a
uniform position in its interpolation coordinate), solves each with the public
`pbgrid.compute_force` (at the table's accuracy and grid budget, and a hundredth of its
absolute floor, so that 1 % is resolved at the floor), interpolates the same point,
and stores both, with their differences, in the file as ``validation_*`` variables along
a ``sample`` dimension; the interpolation rule goes in as ``interpolation_*`` attributes,
so the file says how it is to be read and how well that works. The file is rewritten
atomically. `validation_summary` condenses the stored samples for ``pbgrid table info``.

Targets (docs/lookup.md): |error of F_total| at most max(1 % of |F_total|, the absolute
floor), that is 1 % wherever the error is above the floor the entries were solved to;
median relative error at most 0.1 % above the floor; x_center within 1 % of the plate
length.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import TableInputError
from .schema import FINISHED, STATUS, open_table, write_table

__all__ = ["validate_table", "validation_summary", "format_validation", "ValidationReport",
           "default_samples", "TARGETS"]

# Share of the entries to solve again off the nodes, and bounds on the count.
SAMPLE_FRACTION = 0.03
MIN_SAMPLES, MAX_SAMPLES = 10, 2000
# Each sample is a solve of seconds: more than this would run for weeks (and the sample
# arrays alone could exhaust memory), so it is refused as a mistake.
SAMPLES_LIMIT = 1_000_000
TARGETS = {"max_relative": 0.01, "median_relative": 0.001, "x_center": 0.01}
# The table's absolute floor over the references' by default: a solve at the
# table's own atol may be off by atol itself, 100 % of a force at the floor, so it cannot
# tell whether the table holds 1 % there; a hundredth of it can (the thin charge slice:
# at atol a largest "error" of 2.3 % that was the reference's, 0.17 % against a tight
# solve). It costs those references near the floor a grid or two more.
REFERENCE_ATOL_RATIO = 100.0
PARAMETERS = ("length", "gap", "angle", "potential", "charge", "thickness")
# Per sample: the point, the solve, the lookup, and the errors.
_SOLVED = ("F_total", "F_osmotic", "x_center", "error_estimate", "seconds")
_LOOKED_UP = ("F_total", "F_osmotic", "x_center")
RULES = ("file", "default")


def default_samples(entries: int) -> int:
    """A few per cent of the entries, at least MIN_SAMPLES and at most MAX_SAMPLES.

    Examples
    --------
    >>> default_samples(6000)
    180
    """
    return int(min(MAX_SAMPLES, max(MIN_SAMPLES, math.ceil(SAMPLE_FRACTION * entries))))


def sample_points(table, samples: int, seed: int, along: str | None = None) -> dict:
    """Random off-node points: per axis a random cell, and a uniform position in the
    axis' interpolation coordinate within it; fixed parameters keep their value. With
    ``along``, only that axis is off its nodes and the others take random nodes."""
    from .._kernels import lookup as K

    rng = np.random.default_rng(seed)
    points = {}
    for k, (name, nodes) in enumerate(table.axes.items()):
        if nodes.size == 1:
            points[name] = np.full(samples, nodes[0])
            continue
        if along is not None and name != along:
            points[name] = nodes[rng.integers(0, nodes.size, samples)]
            continue
        # The kernel's coordinates (the arrays of any policy hold the same).
        arrays = table.arrays_for(table.policy_codes("raise"))
        kind = arrays.axes[k, K.TRANSFORM]
        start = arrays.axes[k, K.START]
        X = arrays.coords[start:start + nodes.size]
        cell = rng.integers(0, nodes.size - 1, samples)
        t = rng.uniform(0.0, 1.0, samples)
        Xs = X[cell] + t * (X[cell + 1] - X[cell])
        scale = arrays.constants[K.SCALES + k]
        x = {K.LINEAR: Xs, K.LOG: np.exp(Xs), K.RECIPROCAL: 1.0 / Xs,
             K.ASINH: scale * np.sinh(Xs)}[int(kind)]
        # Rounding in the back-transform must not step outside the cell's range.
        points[name] = np.clip(x, nodes[cell], nodes[cell + 1])
    for name, value in table.fixed.items():
        points[name] = np.full(samples, value)
    points.setdefault("thickness", np.zeros(samples))
    return points


@dataclass
class ValidationReport:
    """What `validate_table` found; ``str()`` is the summary that ``table validate`` prints."""

    path: str
    summary: dict = field(default_factory=dict)

    def __str__(self) -> str:
        return "\n".join([f"validated {self.path}"] + format_validation(self.summary))


def validate_table(path, samples: int | None = None, seed: int = 0, *,
                   workers: int | None = None, progress: bool | None = None,
                   log=None, rule: str = "file", stored: bool = False,
                   along: str | None = None, reference_accuracy: float | None = None,
                   reference_atol: float | None = None) -> ValidationReport:
    """Solve random off-node points, compare with the lookup, store the errors in the file.

    Parameters
    ----------
    path : str or Path
        A table file (docs/tables.md); partial tables are validated where their entries
        exist.
    samples : int, optional
        Number of off-node points; default `default_samples` of the entry count.
    seed : int
        Seed of the random points (stored with them).
    workers : int, optional
        1: solve in this process; otherwise a local pool of that many processes (default
        one per core), as ``pbgrid table build`` runs its entries.
    progress : bool, optional
        Progress bar on stderr (default: when it is a terminal).
    log : callable, optional
        Called with one-line messages.
    rule : {"file", "default"}
        Interpolate with the rule the file names ("file", its ``interpolation_*``
        attributes, or the default rule when it has none), or with this pbgrid's default
        rule ("default"), which then replaces the file's.
    stored : bool
        Look up the file's stored samples again instead of drawing and solving new ones
        (after a change of the rule: the solves do not depend on it). ``samples`` and
        ``seed`` must then be left out.
    along : str, optional
        An axis of the table: the points are off the nodes of that axis only, the other
        axes on random nodes, so the errors are that axis' own (for placing its nodes).
        Such a check is reported but not stored: the file keeps its validation.
    reference_accuracy, reference_atol : float, optional
        The accuracy and absolute floor of the reference solves (default: the table's
        accuracy, and its atol over REFERENCE_ATOL_RATIO). References at the table's
        own atol would measure their error rather than the table's where the force is
        near the floor (a solve of force 1e-3 may be off by 10 % at atol 1e-4); the
        target's floor stays the table's atol. Stored with the samples.

    Returns
    -------
    ValidationReport
        Its ``summary`` is `validation_summary` of the rewritten file.

    Raises
    ------
    TableFileError
        If ``path`` is not a readable pbgrid table.
    ValueError
        For a bad ``samples``, ``seed``, ``rule`` or ``along``, or ``stored`` without
        stored samples.
    """
    import pbgrid

    from ..interpolate import table_from_dataset
    from .. import _validate as V

    if rule not in RULES:
        raise TableInputError(f"rule = {rule!r} must be one of {', '.join(RULES)}")
    ds = open_table(path)
    if rule == "default":
        # Without the file's rule the table is read with this pbgrid's default one.
        ds.attrs = {k: v for k, v in ds.attrs.items() if not k.startswith("interpolation_")}
    table = table_from_dataset(ds, allow_partial=True, path=path)
    surface_name = table.surface
    if along is not None:
        swept = [name for name, nodes in table.axes.items() if nodes.size > 1]
        if along not in swept:
            raise TableInputError(f"along = {along!r} is not an axis of {path} with more "
                                  f"than one node; give one of {', '.join(swept)}")
        if stored:
            raise TableInputError(f"along = {along!r} (--along) solves new points off one "
                                  "axis' nodes; stored = True (--stored) looks up the "
                                  "stored ones again: give one or the other")
    options = {"accuracy": float(ds.attrs["accuracy"]), "atol": float(ds.attrs["atol"]),
               "max_unknowns": int(ds.attrs["max_unknowns"])}
    floor = options["atol"]
    given = {"accuracy": reference_accuracy, "atol": reference_atol}
    for key, value in given.items():
        if value is None:
            continue
        if stored:
            raise TableInputError(f"reference_{key} = {value!r} sets new solves; stored = "
                                  "True (--stored) keeps the stored ones")
        try:
            value = V.real(f"reference_{key}", value, positive=key == "accuracy",
                           nonnegative=key == "atol", high=1.0 if key == "accuracy" else None)
        except ValueError as exc:
            raise TableInputError(str(exc)) from None
        if value > options[key]:
            raise TableInputError(f"reference_{key} = {value:g} is looser than the table's "
                                  f"{key} {options[key]:g}; give at most that")
        options[key] = value
    if given["atol"] is None and not stored:
        options["atol"] = floor / REFERENCE_ATOL_RATIO
    reference = ({"accuracy": float(ds.attrs["validation_reference_accuracy"]),
                  "atol": float(ds.attrs["validation_reference_atol"])}
                 if stored and "validation_reference_accuracy" in ds.attrs
                 else {"accuracy": options["accuracy"], "atol": options["atol"]})
    with contextlib.ExitStack() as stack:
        if stored:
            if samples is not None or seed != 0:
                raise TableInputError("stored = True looks up the stored samples again: leave "
                                      "samples and seed out")
            if "validation_F_total" not in ds:
                raise TableInputError(f"{path}: no stored validation samples to look up "
                                      "again; validate it without --stored first")
            count = int(ds.sizes["sample"])
            seed = int(ds.attrs.get("validation_seed", 0))
            points = {name: ds[f"validation_{name}"].values for name in PARAMETERS
                      if f"validation_{name}" in ds}
            records = [{**{name: float(ds[f"validation_{name}"].values[i]) for name in _SOLVED},
                        "status": int(ds["validation_status"].values[i])} for i in range(count)]
        else:
            try:
                count = default_samples(int(ds["status"].size)) if samples is None else V.integer(
                    "samples", samples, low=1, high=SAMPLES_LIMIT)
            except ValueError as exc:
                raise TableInputError(str(exc)) from None
            seed = V.integer("seed", seed, low=0)
            points = sample_points(table, count, seed, along)
            jobs = []
            for i in range(count):
                pair = pbgrid.PlatePair(points["length"][i], points["gap"][i],
                                        points["angle"][i], points["thickness"][i])
                value = points[surface_name][i]
                surface = (pbgrid.ConstantPotential(value) if surface_name == "potential"
                           else pbgrid.ConstantCharge(value))
                jobs.append((pair, surface, options))
            # A validation the file will keep (not --along) journals its solves, so an
            # interrupted one resumes; the journal stays locked until the file holds them.
            book = None if along is not None else _open_journal(path, points, options, log)
            if book is not None:
                stack.callback(book.close)
            from .executor import warn_memory

            warn_memory(log or (lambda line: None), workers, options["max_unknowns"],
                        in_process=workers == 1)
            records = _solve(jobs, workers, progress, log, book)
        looked = table.force(**{name: points[name] for name in
                                ("length", "gap", "angle", surface_name, "thickness")})
        for name in [v for v in ds.variables if str(v).startswith("validation_")]:
            ds = ds.drop_vars(name)
        ds = ds.drop_dims("sample", errors="ignore")
        values = {f"validation_{name}": ("sample", points[name]) for name in PARAMETERS
                  if name in points}
        for name in _SOLVED:
            values[f"validation_{name}"] = ("sample", np.array([r[name] for r in records]))
        for name, attr in zip(_LOOKED_UP, ("total", "osmotic", "x_center")):
            values[f"validation_{name}_table"] = ("sample", np.asarray(getattr(looked, attr)))
        values["validation_status"] = ("sample", np.array([r["status"] for r in records],
                                                          dtype=np.int8))
        solved = values["validation_F_total"][1]
        with np.errstate(divide="ignore", invalid="ignore"):
            values["validation_F_total_error"] = (
                "sample", values["validation_F_total_table"][1] / solved - 1)
            values["validation_x_center_error"] = (
                "sample", (values["validation_x_center_table"][1]
                           - values["validation_x_center"][1]) / points["length"])
        ds = ds.assign(values)
        _describe(ds)
        ds.attrs.update(table.rule.attributes())
        ds.attrs.update({"validation_reference_accuracy": reference["accuracy"],
                         "validation_reference_atol": reference["atol"]})
        now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        summary = validation_summary(ds)
        if along is not None:
            return ValidationReport(f"{path} along {along} alone (not stored)", summary)
        ds.attrs.update({
            "validation_samples": np.int64(count),
            "validation_seed": np.int64(seed),
            "validation_date": now,
            "validation_pbgrid_version": pbgrid.__version__,
            "validation_floor": floor,
            "validation_F_total_max_error": summary["F_total"]["max"],
            "validation_F_total_median_error": summary["F_total"]["median"],
            "validation_x_center_max_error": summary["x_center"]["max"],
            "validation_F_total_max_of_target": summary["F_total"]["max_of_target"],
            "validation_targets": target_text(),
            "validation_targets_met": np.int8(summary["met"]),
        })
        how = "the stored samples looked up again" if stored else f"{count} samples, seed {seed}"
        if rule == "default":
            how += f", interpolation rule version {table.rule.version}"
        ds.attrs["history"] = f"{ds.attrs.get('history', '')}\n{now} pbgrid " \
                              f"{pbgrid.__version__}: table validate, {how}"
        write_table(ds, path)
        if not stored:
            # The file holds the solves now; removed before the lock goes with the close.
            book.path.unlink(missing_ok=True)
        return ValidationReport(str(path), summary)


def stored_validation_current(path, samples: int | None = None, seed: int = 0) -> bool:
    """Whether the table at ``path`` already holds the validation that `validate_table`
    with these samples and seed and the default reference settings would store, with
    none stopped part way (its journal absent): running it again would solve the same
    points again for the same numbers."""
    if validation_journal_path(path).exists():
        return False
    try:
        ds = open_table(path)
    except TableInputError:
        return False
    attrs = ds.attrs
    if "validation_samples" not in attrs or "validation_F_total" not in ds:
        return False
    wanted = samples if samples is not None else default_samples(int(ds["status"].size))
    try:
        reference = (float(attrs["validation_reference_accuracy"]),
                     float(attrs["validation_reference_atol"]))
        expected = (float(attrs["accuracy"]), float(attrs["atol"]) / REFERENCE_ATOL_RATIO)
        return (int(attrs["validation_samples"]) == wanted
                and int(attrs.get("validation_seed", 0)) == seed
                and all(math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
                        for a, b in zip(reference, expected)))
    except (KeyError, TypeError, ValueError):
        return False


def validation_journal_path(path) -> Path:
    """Where the validation of the table at ``path`` journals its solves."""
    path = Path(path)
    return path.with_name(path.name + ".validation.journal")


def _open_journal(path, points: dict, options: dict, log):
    """The validation journal of ``path`` for these points and reference settings; one
    written for other points or settings is discarded (its solves answer nothing asked)."""
    import pbgrid
    from pbgrid.settings import NUMERICS

    from .errors import JournalBusy, JournalError
    from .journal import Journal

    digest = hashlib.sha256()
    for name in sorted(points):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(points[name], dtype=float).tobytes())
    header = {"validation_points": digest.hexdigest()[:16],
              "samples": int(len(next(iter(points.values())))), **options,
              "numerics_version": NUMERICS.version, "numerics": NUMERICS.fingerprint,
              "pbgrid_version": pbgrid.__version__}
    where = validation_journal_path(path)
    say = log or (lambda message: None)
    try:
        book = Journal(where, header)
    except JournalBusy:
        raise TableInputError(f"{path}: another validation of this table is running (its "
                              f"journal {where.name} is locked); wait for it") from None
    except JournalError:
        say(f"discarding {where.name}: it is not a journal of these samples and settings")
        book = Journal(where, header, fresh=True)
    except OSError as exc:
        raise TableInputError(f"{path}: cannot write the validation journal {where} "
                              f"({exc.strerror or exc})") from None
    finished = sum(record["status"] in FINISHED for record in book.entries.values())
    if finished:
        say(f"resuming the validation from {where.name}: {finished} of "
            f"{header['samples']} samples already solved")
    return book


def _solve(jobs, workers, progress, log, book=None) -> list[dict]:
    """Records of `entry.compute_entry` in job order (in this process for workers == 1),
    taken from the journal ``book`` where it has them, and journaled as they finish."""
    from .entry import compute_entry

    records = [None] * len(jobs)
    # Failed solves are tried again, as a resumed build tries its failed entries.
    for i, record in (book.entries if book is not None else {}).items():
        if 0 <= i < len(jobs) and record["status"] in FINISHED:
            records[i] = record
    todo = [i for i in range(len(jobs)) if records[i] is None]

    def keep(i, record):
        records[i] = record
        if book is not None:
            book.append(i, record)

    from .executor import map_entries, sigterm_as_interrupt, stopped

    try:
        # SIGTERM too: the solves so far are journaled and the workers shut down.
        with sigterm_as_interrupt():
            if workers == 1:
                for i in todo:
                    keep(i, compute_entry(*jobs[i]))
                return records
            results = map_entries([jobs[i] for i in todo], workers=workers,
                                  progress=progress, description="validation", log=log)
            with contextlib.closing(results):
                for position, record in results:
                    keep(todo[position], record)
    except KeyboardInterrupt as stop:
        if book is not None and log is not None:
            solved = sum(r is not None and r["status"] in FINISHED for r in records)
            log(f"{stopped(stop)}: the {solved} of {len(jobs)} samples solved so far are in "
                f"{book.path.name}; run the same command again to take them up")
        raise
    return records


_LONG_NAMES = {
    "F_total": "F_total solved at the sample by pbgrid.compute_force",
    "F_osmotic": "F_osmotic solved at the sample",
    "x_center": "x_center solved at the sample",
    "error_estimate": "error estimate of the sample's solve",
    "seconds": "wall time of the sample's solve",
    "F_total_table": "F_total interpolated from the table at the sample",
    "F_osmotic_table": "F_osmotic interpolated from the table at the sample",
    "x_center_table": "x_center interpolated from the table at the sample",
    "F_total_error": "relative interpolation error of F_total, table / solved - 1",
    "x_center_error": "interpolation error of x_center over the plate length",
    "status": "status of the sample's solve",
}


def _describe(ds) -> None:
    for name in PARAMETERS:
        key = f"validation_{name}"
        if key in ds:
            ds[key].attrs = {"long_name": f"{name} of the validation sample", "units":
                             "degree" if name == "angle" else "1"}
    for name, text in _LONG_NAMES.items():
        ds[f"validation_{name}"].attrs = {"long_name": text, "units": "s" if name == "seconds"
                                          else "1"}
    ds["validation_status"].attrs.update(
        flag_values=np.array(list(STATUS.values()), dtype=np.int8),
        flag_meanings=" ".join(STATUS))


def validation_summary(source) -> dict:
    """The distribution of a table's stored validation errors.

    Parameters
    ----------
    source : str, Path or xarray.Dataset
        A table file or its open Dataset.

    Returns
    -------
    dict
        ``samples``, ``solved`` (samples whose solve succeeded), ``floor``,
        ``above_floor``, ``short`` (solved samples that stopped short of their accuracy,
        at the node budget or where the next grid did not converge), ``reference`` (the
        accuracy and atol they were solved to),
        ``F_total`` (``median``, ``p90``, ``max`` of |relative error| over the samples
        above the floor, ``max_below_floor``, the largest absolute error of the others,
        and ``max_of_target``, the largest |error| / max(1 % |F|, floor) over all),
        ``x_center`` (``median``, ``max`` of |error| / length),
        ``targets``, ``met``, ``worst`` (the sample of the largest relative error above
        the floor: ``relative``, ``F_total``, its solve's relative ``estimate`` where
        stored, and its ``parameters``; None without one) and ``worst_of_target`` (the
        sample of ``max_of_target``: ``of_target``, ``F_total``, ``relative``,
        ``parameters``); ``{"samples": 0}`` for a table never validated.
    """
    ds = open_table(source) if not hasattr(source, "data_vars") else source
    if "validation_F_total" not in ds:
        return {"samples": 0}
    solved = np.asarray(ds["validation_F_total"].values, dtype=float)
    table = np.asarray(ds["validation_F_total_table"].values, dtype=float)
    status = np.asarray(ds["validation_status"].values)
    floor = float(ds.attrs.get("validation_floor", ds.attrs.get("atol", 0.0)))
    ok = np.isfinite(solved) & np.isfinite(table) & (status != STATUS["failed"])
    above = ok & (np.abs(solved) > floor)
    rel = np.abs(table[above] / solved[above] - 1.0)
    below = ok & ~above
    xerr = np.abs(np.asarray(ds["validation_x_center_error"].values, dtype=float)[ok])
    # The allowed error is continuous across the floor: 1 % of a force far above it, the
    # floor itself up to 100 times it, since an entry solved to atol may be off by atol.
    allowed = np.maximum(TARGETS["max_relative"] * np.abs(solved[ok]), floor)
    error = np.abs(table[ok] - solved[ok])
    with np.errstate(divide="ignore", invalid="ignore"):   # no floor, F 0: inf, or 0
        of_target = np.where(error > 0, error / allowed, 0.0)

    def stat(values, fn):
        return float(fn(values)) if values.size else float("nan")

    summary = {
        "samples": int(solved.size), "solved": int(np.count_nonzero(ok)), "floor": floor,
        "above_floor": int(np.count_nonzero(above)),
        # References that stopped short of their accuracy (the node budget, or a next
        # grid that did not converge).
        "short": int(np.count_nonzero(ok & (status == STATUS["accuracy_not_met"]))),
        "F_total": {"median": stat(rel, np.median),
                    "p90": stat(rel, lambda v: np.percentile(v, 90)),
                    "max": stat(rel, np.max),
                    "max_below_floor": stat(np.abs(table[below] - solved[below]), np.max),
                    "max_of_target": stat(of_target, np.max)},
        "x_center": {"median": stat(xerr, np.median), "max": stat(xerr, np.max)},
        "targets": dict(TARGETS),
        # The reference solves' settings (files validated before these were stored took
        # the table's own).
        "reference": {key: float(ds.attrs.get(f"validation_reference_{key}",
                                              ds.attrs.get(key, float("nan"))))
                      for key in ("accuracy", "atol")},
    }
    F = summary["F_total"]
    summary["worst"] = None
    if rel.size:
        k = int(np.flatnonzero(above)[int(np.argmax(rel))])
        summary["worst"] = {
            "relative": float(rel.max()), "F_total": float(solved[k]),
            "parameters": _parameters(ds, k)}
        if "validation_error_estimate" in ds:
            summary["worst"]["estimate"] = float(
                ds["validation_error_estimate"].values[k] / abs(solved[k]))
    summary["worst_of_target"] = None
    if of_target.size:
        k = int(np.flatnonzero(ok)[int(np.argmax(of_target))])
        summary["worst_of_target"] = {
            "of_target": float(of_target.max()), "F_total": float(solved[k]),
            "relative": float(abs(table[k] / solved[k] - 1.0)) if solved[k] else float("inf"),
            "parameters": _parameters(ds, k)}
    summary["met"] = bool(
        summary["solved"] > 0
        and F["max_of_target"] <= 1.0
        and (not rel.size or F["median"] <= TARGETS["median_relative"])
        and summary["x_center"]["max"] <= TARGETS["x_center"])
    return summary


def _parameters(ds, k: int) -> dict:
    """The point of sample ``k``, by parameter name."""
    return {name: float(ds[f"validation_{name}"].values[k])
            for name in PARAMETERS if f"validation_{name}" in ds}


def _place(parameters: dict) -> str:
    return " ".join(f"{k}={v:.4g}" for k, v in parameters.items())


def _where(summary: dict) -> str:
    at = summary.get("worst_of_target")
    if not at:
        return ""
    return (f" at {_place(at['parameters'])} (F_total {at['F_total']:.3g}, error "
            f"{100 * at['relative']:.3g} % of it)")


def target_text() -> str:
    """The targets as the file's ``validation_targets`` attribute states them."""
    return (f"|F_total error| <= max({TARGETS['max_relative']:g} |F_total|, floor), "
            f"median |F_total error| / |F_total| <= {TARGETS['median_relative']:g} above "
            f"the floor, |x_center error| / length <= {TARGETS['x_center']:g}")


def _reference_text(reference: dict | None) -> str:
    if not reference:
        return "the table's accuracy"
    return f"accuracy {reference['accuracy']:g}, atol {reference['atol']:g}"


def format_validation(summary: dict) -> list[str]:
    """Readable lines of a `validation_summary`, for ``table info`` and ``table validate``."""
    if not summary.get("samples"):
        return ["  validation     none (run 'pbgrid table validate FILE.nc')"]
    F, x = summary["F_total"], summary["x_center"]
    t = summary["targets"]

    def pct(v):
        return "n/a" if not math.isfinite(v) else f"{100 * v:.3g} %"

    lines = [
        f"  validation     {summary['samples']} off-node samples, {summary['solved']} solved, "
        f"{summary['above_floor']} above the floor {summary['floor']:g}",
        f"  references     solved to {_reference_text(summary.get('reference'))}"
        + (f"; {summary['short']} stopped short of it"
           if summary.get("short") else ""),
        f"  F_total error  median {pct(F['median'])}, 90th percentile {pct(F['p90'])}, "
        f"max {pct(F['max'])} (targets: median {pct(t['median_relative'])}, "
        f"max {pct(t['max_relative'])} or the floor)",
        f"  of the target  largest |error| / max({pct(t['max_relative'])} |F_total|, "
        f"{summary['floor']:g}): {F['max_of_target']:.3g}" + _where(summary),
        f"  x_center error median {pct(x['median'])}, max {pct(x['max'])} of the plate length "
        f"(target {pct(t['x_center'])})",
    ]
    if summary["solved"] > summary["above_floor"]:
        lines.append(f"  below floor    largest absolute error {F['max_below_floor']:.3g}")
    worst = summary.get("worst")
    if worst:
        estimate = (f", its solve's estimate {pct(worst['estimate'])}"
                    if "estimate" in worst else "")
        lines.append(f"  worst sample   {pct(worst['relative'])} at {_place(worst['parameters'])} (F_total "
                     f"{worst['F_total']:.3g}{estimate})")
    lines.append(f"  targets        {'met' if summary['met'] else 'NOT met'}")
    return lines

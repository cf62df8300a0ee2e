"""Build a table: spec -> entries in parallel -> journal -> one netCDF file.

This process is the only writer: workers return records, the journal takes each one as it
arrives, and the table file is written from memory at the end (and, for a long build,
every ``checkpoint`` seconds and on Ctrl-C or SIGTERM, marked ``complete = 0``), always
atomically. Rerunning a killed build resumes from its journal.
"""

from __future__ import annotations

import collections
import contextlib
import datetime as _dt
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import JournalBusy, JournalError, TableInputError
from .journal import Journal
from .reuse import reusable_entries
from .schema import (FINISHED, FORMULA, STATUS, VARIABLES, check_writable, status_counts,
                     table_dataset, write_table)
from .spec import TableSpec, load_spec
from .twins import read_keys, twin_plan, twin_record, write_keys

__all__ = ["build_table", "BuildReport", "journal_path"]

DEFAULT_CHECKPOINT = 600.0
# From this many entries whose twin keys are not known yet, the plan (seconds to minutes)
# is announced.
PLAN_SAID = 1000


@dataclass
class BuildReport:
    """What a build did.

    Attributes
    ----------
    path : Path
        The table file.
    unchanged : bool
        The file at ``out`` was already this spec's finished table: nothing was computed
        and the file, with its validation, was left as it was.
    entries, reused, computed : int
        All entries, those taken from the journal, those computed now.
    copied : dict
        Table file -> entries taken from it (``reuse``); they are in the journal too, so
        a resumed build counts them as reused.
    twins : int
        Entries of this run given the force of the same cropped problem at another length
        instead of a solve of their own (`pbgrid.table.twins`).
    counts : dict
        Entries per status name (see `schema.STATUS`).
    failures, missed : list of dict
        Parameters and message of each failed entry, and of each that missed its accuracy.
    seconds : float
        Wall time of the build.
    """

    path: Path
    entries: int
    reused: int
    computed: int
    counts: dict
    failures: list = field(default_factory=list)
    missed: list = field(default_factory=list)
    seconds: float = 0.0
    copied: dict = field(default_factory=dict)
    twins: int = 0
    unchanged: bool = False

    def summary(self) -> str:
        counts = ", ".join(f"{n} {name.replace('_', ' ')}" for name, n in self.counts.items()
                           if n and name != "not_computed")
        reused = f", {self.reused} reused from the journal" if self.reused else ""
        reused += "".join(f", {n} taken from {Path(name).name}"
                          for name, n in self.copied.items())
        reused += f", {self.twins} copied from the same cropped problem" if self.twins else ""
        if self.unchanged:
            return (f"{self.path}: {self.entries} entries ({counts}), already built from this "
                    "spec; nothing computed, the file is left as it is")
        return (f"{self.path}: {self.entries} entries ({counts}){reused}; "
                f"{self.computed} computed in {self.seconds:.1f} s")


def journal_path(out) -> Path:
    """The journal of the table file ``out``: beside it, named ``<out>.journal``."""
    out = Path(out)
    return out.with_name(out.name + ".journal")


def build_table(spec, out, *, workers: int | None = None, scheduler: str | None = None,
                cluster: str | None = None, journal=None, fresh: bool = False,
                checkpoint: float | None = DEFAULT_CHECKPOINT, progress: bool | None = None,
                log=None, reuse=(), twins: bool = True,
                slice_by: str | None = None) -> BuildReport:
    """Compute every entry of a spec and write the table file.

    Parameters
    ----------
    spec : TableSpec, str or Path
        A spec, or the path of its TOML file.
    out : str or Path
        The table file to write (netCDF-4).
    workers, scheduler, cluster
        Where the entries run; see `executor.map_entries`.
    journal : str or Path, optional
        Default `journal_path(out)`. An existing journal of the same spec and settings is
        resumed; one of another is refused (`JournalError`). Removed once the file is
        written.
    fresh : bool
        Discard an existing journal, and take nothing from a table already at ``out``
        (without ``fresh``, such a table with no journal beside it gives its entries as
        ``reuse`` would).
    checkpoint : float or None
        Also write the file (``complete = 0``) every this many seconds; None: only at the end.
    progress : bool, optional
        Progress bar on stderr (default: when it is a terminal).
    log : callable, optional
        Called with one-line progress messages.
    reuse : sequence of str or Path
        Existing table files built with the same numerics, surface, accuracy, atol and
        max_unknowns (anything else is refused, `TableInputError`): entries at their
        nodes are copied instead of computed (`pbgrid.table.reuse`), so refining an axis
        or extending a range computes only the new entries.
    twins : bool
        Solve each cropped problem that plates of several lengths share once and copy its
        force to the others, with each plate's own moment (`pbgrid.table.twins`); False
        solves every entry on its own.
    slice_by : str, optional
        An axis of the spec: compute the entries one node of it at a time, in the axis's
        order, and write the file (``complete = 0``) as each slice is finished, so that
        a partial table is whole slice by slice. A finished slice is a table of its own
        without a solve: build the spec with that value fixed and ``reuse`` this file.
        Default: the cheapest order for the workers, across the whole table.

    Returns
    -------
    BuildReport

    Examples
    --------
    >>> report = build_table("tables/quick.toml", "quick.nc")  # doctest: +SKIP
    >>> print(report.summary())  # doctest: +SKIP
    """
    import pbgrid
    from pbgrid.settings import NUMERICS

    from .executor import (check_options, map_entries, sigterm_as_interrupt, stopped,
                           warn_memory)

    start = time.perf_counter()
    log = log or (lambda message: None)
    if not isinstance(spec, TableSpec):
        spec = load_spec(spec)
    out = Path(out)
    _check_out(out, journal)
    if spec.source and out.is_file() and Path(spec.source).is_file() and os.path.samefile(
            spec.source, out):
        raise TableInputError(f"--out {str(out)!r} is the spec itself: the table would "
                              "overwrite it; give another file name ending in .nc")
    check_options(workers=workers, scheduler=scheduler, cluster=cluster)  # before a journal
    _check_slice_by(spec, slice_by)
    header = {"spec": spec.fingerprint, "numerics_version": NUMERICS.version,
              "numerics": NUMERICS.fingerprint, "pbgrid_version": pbgrid.__version__}
    values = _empty(spec.shape)
    reuse = list(reuse)
    book_path = Path(journal or journal_path(out))
    had_journal = os.path.lexists(book_path)
    if not fresh and out.is_file() and not had_journal:
        counts = _finished_table(spec, out, header)
        if counts is not None:
            if reuse:
                reusable_entries(spec, reuse)   # refuses a missing or unfit --reuse all the same
            log(f"{out} is already this spec's finished table: nothing to compute (--fresh "
                "builds it again)")
            return BuildReport(path=out, entries=spec.size, reused=0, computed=0,
                               counts=counts, seconds=time.perf_counter() - start,
                               unchanged=True)
        reuse = _with_the_table_at_out(spec, out, reuse, log)
    copies = reusable_entries(spec, reuse) if reuse else {}
    try:
        opened = Journal(book_path, header, fresh=fresh)
    except JournalBusy:
        raise
    except JournalError as exc:
        # Name the settings that differ where the build's own checkpoint file shows them.
        raise JournalError(f"{exc}{_what_differs(spec, out)}") from None
    if had_journal and opened.started and not fresh and out.is_file():
        # The build that held the journal finished (and removed it) after the look above:
        # the table at --out is its finished one, which the checks above must see.
        opened.close(remove=True)
        raise JournalBusy(f"{book_path}: another build just finished {out} (run the command "
                          "again to take its entries)")
    with opened as book:
        reused = [i for i, record in book.entries.items() if record["status"] in FINISHED]
        for i in reused:
            _store(values, i, book.entries[i])
        taken = set(reused)
        # Copies go into the journal as well, so that a resumed build needs no file.
        copied = {str(name): 0 for name in reuse}
        new = {i: record for i, (_, record) in copies.items() if i not in taken}
        book.extend(new)
        for i, record in new.items():
            _store(values, i, record)
            copied[copies[i][0]] += 1
        taken.update(new)
        todo = [i for i in range(spec.size) if i not in taken]
        slice_of = _slicer(spec, slice_by)
        # The plan's keys (a grid each, minutes for a large table) are kept beside the
        # journal, so a resumed build reads them.
        keys_file = _keys_path(book.path)
        keys = {} if fresh or not twins else read_keys(keys_file, book.header)
        known = len(keys)
        if twins and len(todo) - known > PLAN_SAID:
            log(f"looking for entries of the same cropped problem among the {len(todo)} to "
                "compute (a grid plan each, a few ms)")
        try:
            # SIGTERM (a batch system's time limit) too: minutes of plan for a large table.
            with sigterm_as_interrupt():
                copies, waiting = (twin_plan(spec, book.entries, todo, keys) if twins
                                   else ({}, {}))
        finally:
            # Also on Ctrl-C: the keys found so far are not looked for again.
            if len(keys) > known and not write_keys(keys_file, book.header, keys):
                log(f"could not write {keys_file}: a resumed build will plan its copies "
                    "again")
        twinned = len(copies)

        def take_twin(index, source, record):
            twin = twin_record(record, source, spec.job(index)[0])
            book.append(index, twin)
            _store(values, index, twin)

        for index, source in copies.items():
            take_twin(index, source, book.entries[source])
        followers = {i for group in waiting.values() for i in group}
        todo = [i for i in todo if i not in copies and i not in followers]
        # Entries of each slice still to be recorded: solves and the copies waiting on them
        # (twins differ only in length, the first axis, and copy the first of them, so
        # the solve is in their slice or, by length, an earlier one).
        left = collections.Counter(slice_of(i) for i in (*todo, *followers))
        solves = collections.Counter(slice_of(i) for i in todo)     # its solves to come
        sliced = []     # slices whose last entry was just recorded
        said = [f"resuming from {book.path}: reusing {len(reused)}"] if reused else []
        said += [f"reading {known} cropped-problem keys from {keys_file.name}"] if known else []
        said += [f"taking {count} from {name}" for name, count in copied.items()]
        if copies or followers:
            said.append(f"copying {len(copies)} from finished entries of the same cropped "
                        f"problem (and {len(followers)} from solves to come)")
        if said:
            log(f"{', '.join(said)} of {spec.size} entries, {len(todo)} to compute")
        if slice_by is not None and (len(todo) or followers):
            ready = [f"{x:g}" for k, x in enumerate(spec.axes[slice_by]) if not left[k]]
            if ready:
                log(f"slices of {slice_by} finished before this run: {', '.join(ready)}")

        def write(complete: bool):
            # Every copy the journal holds, earlier runs' included.
            attrs = _attributes(spec, values, book.entries, complete, len(reused), copied,
                                sum("twin_of" in r for r in book.entries.values()))
            write_table(table_dataset(spec.axes, spec.fixed, values, attrs), out)

        orphans = {}    # entry that was to copy a solve that failed -> that solve

        def recorded(index):
            k = slice_of(index)
            left[k] -= 1
            if left[k] == 0:
                sliced.append(k)

        def finish(index, record):
            nonlocal twinned
            book.append(index, record)
            _store(values, index, record)
            solves[slice_of(index)] -= 1
            if record["status"] in FINISHED:
                for twin in waiting.get(index, ()):
                    take_twin(twin, index, record)
                    recorded(twin)
                    twinned += 1
            else:
                orphans.update(dict.fromkeys(waiting.get(index, ()), index))
            leader = orphans.get(index)
            if leader is not None and all(i in book.entries for i in waiting[leader]):
                # A failed solve takes the result of the first of its twins that
                # succeeded on their own, as a resumed build would.
                solved = [i for i in waiting[leader] if book.entries[i]["status"] in FINISHED]
                if solved:
                    take_twin(leader, solved[0], book.entries[solved[0]])
                    twinned += 1
            recorded(index)
            if record["status"] == STATUS["failed"]:
                log(f"entry {_describe(spec.parameters(index))} failed: "
                    f"{record['message']}")

        def slices_finished():
            # The last slice is written by the end of the build, at once.
            written = any(left.values())
            if written:
                write(complete=False)
            axis = list(spec.axes).index(slice_by)
            for k in sliced:
                failed = int(np.count_nonzero(np.take(values["status"], k, axis=axis)
                                              == STATUS["failed"]))
                log(f"slice {slice_by} = {spec.axes[slice_by][k]:g} finished "
                    f"({int(np.count_nonzero(values['status']))} of {spec.size} entries "
                    "finished" + (f"; {failed} of the slice failed: not a whole table"
                                  if failed else "")
                    + (f"); written to {out}" if written else ")"))
            sliced.clear()

        def slice_progress():
            # The slice being solved: one whose copies wait on a failed solve's twins
            # (solved after every slice) is passed over.
            k = min((k for k, n in solves.items() if n > 0 and left[k] > 0), default=None)
            if k is None:
                return ""
            size = spec.size // len(spec.axes[slice_by])
            rate = done / (last - began) if last > began else 0.0
            eta = (f", about {_duration(max(solves[k], 0) / rate)} left at this rate"
                   if rate else "")
            return (f"; slice {slice_by} = {spec.axes[slice_by][k]:g}: {size - left[k]} of "
                    f"{size} finished{eta}")

        def run(indices):
            return map_entries([spec.job(i) for i in indices], workers=workers,
                               scheduler=scheduler, cluster=cluster, progress=progress,
                               log=log, groups=[slice_of(i) for i in indices])

        last = began = time.monotonic()
        done = 0

        def take(results, indices):
            nonlocal done, last
            # closing: an interrupt stops the workers at once, not when garbage collected.
            with sigterm_as_interrupt(), contextlib.closing(results):
                for position, record in results:
                    finish(indices[position], record)
                    done += 1
                    if slice_by is not None and sliced:
                        slices_finished()
                    if checkpoint is not None and time.monotonic() - last > checkpoint:
                        write(complete=False)
                        last = time.monotonic()
                        # A line per checkpoint: a build in a batch job has no progress bar.
                        log(_progress(int(np.count_nonzero(values["status"])), spec.size,
                                      done, len(todo) - done, last - began)
                            + (slice_progress() if slice_by is not None else ""))

        if todo:   # said once every refusal is past and there is work to do
            warn_memory(log, workers, spec.max_unknowns, scheduler)
        try:
            take(run(todo), todo)
            if orphans:
                log(f"solving {len(orphans)} entries on their own: the solve they were to "
                    "copy failed")
                again = tuple(orphans)
                solves.update(slice_of(i) for i in again)
                todo += again
                take(run(again), again)
        except KeyboardInterrupt as stop:
            write(complete=False)
            finished = int(np.count_nonzero(values["status"]))
            log(f"{stopped(stop)}: wrote the {finished} of {spec.size} entries finished so far "
                f"to {out} (complete = 0); run the same command again to resume")
            raise
        write(complete=True)
        failures = _listed(spec, values, book.entries, "failed")
        missed = _listed(spec, values, book.entries, "accuracy_not_met")
        # Removed while still locked: a build that opened the journal between an unlock
        # and the unlink would journal into a file no one sees.
        book.close(remove=True)
    keys_file = _keys_path(book.path)
    for name in (keys_file, keys_file.with_name(keys_file.name + ".tmp")):
        with contextlib.suppress(OSError):
            name.unlink(missing_ok=True)
    return BuildReport(path=out, entries=spec.size, reused=len(reused), computed=len(todo),
                       counts=status_counts(values["status"]), failures=failures,
                       missed=missed, seconds=time.perf_counter() - start, copied=copied,
                       twins=twinned)


def _keys_path(journal: Path) -> Path:
    """The twin plan's keys beside the journal: ``<journal>.keys``."""
    return journal.with_name(journal.name + ".keys")


def _check_slice_by(spec: TableSpec, slice_by) -> None:
    if slice_by is None:
        return
    if not isinstance(slice_by, str) or slice_by not in spec.axes:
        fixed = (f" ({slice_by} is fixed)" if isinstance(slice_by, str)
                 and slice_by in spec.fixed else "")
        raise TableInputError(f"slice_by (--slice-by) = {slice_by!r} is not an axis of the "
                              f"spec{fixed}; its axes are {', '.join(spec.axes)}")


def _slicer(spec: TableSpec, slice_by):
    """Flat index -> its node along ``slice_by`` (0 for every entry without one)."""
    if slice_by is None:
        return lambda index: 0
    axis = list(spec.axes).index(slice_by)
    return lambda index: int(np.unravel_index(index, spec.shape)[axis])


def _what_differs(spec: TableSpec, out: Path) -> str:
    """For a journal of another spec: how the spec of the table at ``out`` (the partial
    file a build writes at its checkpoints, so most likely the journal's) differs from
    this one, as a clause to append, or "" when there is no such file to compare."""
    from .schema import open_table
    from .spec import parse_spec

    try:
        other = parse_spec(str(open_table(out).attrs["spec"])).canonical()
    except (TableInputError, KeyError, ValueError, TypeError, OSError):
        return ""
    here = spec.canonical()
    found = []
    if other["surface"] != here["surface"]:
        found.append(f"surface {other['surface']} there, {here['surface']} here")

    def nodes(values):
        return (f"{len(values)} nodes {values[0]:g}-{values[-1]:g}" if len(values) > 1
                else f"the node {values[0]:g}")

    for name in [*here["axes"], *(k for k in other["axes"] if k not in here["axes"])]:
        a, b = other["axes"].get(name), here["axes"].get(name)
        if a != b:
            there = nodes(a) if a is not None else "no such axis"
            found.append(f"axes.{name}: {there} there, "
                         f"{nodes(b) if b is not None else 'no such axis'} here"
                         + (" (other values)" if a and b and nodes(a) == nodes(b) else ""))
    for group in ("fixed", "solver"):
        for key in sorted(set(other[group]) | set(here[group])):
            a, b = other[group].get(key), here[group].get(key)
            if a != b:
                found.append(f"{group}.{key} {a if a is not None else 'unset'} there, "
                             f"{b if b is not None else 'unset'} here")
    if not found:
        return ""
    return (f" (the table at {out.name}, which that build wrote, has another spec: "
            f"{'; '.join(found)})")


def _finished_table(spec: TableSpec, out: Path, header: dict) -> dict | None:
    """The status counts of the table at ``out`` if it is this spec's finished table
    (complete, written from the same entries and numerics, none failed), else None:
    building it again would rewrite the same values and drop its validation."""
    from .schema import open_table
    from .spec import parse_spec

    try:
        ds = open_table(out)
        same = (int(ds.attrs.get("complete", 0)) == 1
                and str(ds.attrs.get("numerics_fingerprint")) == header["numerics"]
                and parse_spec(str(ds.attrs["spec"])).fingerprint == spec.fingerprint)
    except (TableInputError, KeyError, ValueError, TypeError, OSError):
        return None     # not a table this build can keep: the usual path decides
    if not same:
        return None
    status = np.asarray(ds["status"].values)
    if status.shape != spec.shape or not np.isin(status, FINISHED).all():
        return None
    return status_counts(status)


def _with_the_table_at_out(spec: TableSpec, out: Path, reuse: list, log) -> list:
    """``reuse`` and the table already at ``out``, when it has no journal beside it (a
    finished build, or one stopped while validating) and was built under the spec's
    settings: its entries are taken instead of computed again. A file whose finished
    entries this build would not keep (another spec's table, other settings, not a table)
    is refused: replacing it takes ``fresh`` (a mistyped --out had replaced a finished
    table with a line in the log)."""
    if any(Path(name).resolve() == out.resolve() for name in reuse):
        return reuse
    held = _finished_entries(out)
    try:
        found = reusable_entries(spec, [out])
    except TableInputError as exc:
        if held == 0:
            log(f"{out} is replaced: it holds no finished entry")
            return reuse
        what = "a file that is not a pbgrid table" if held is None else (
            f"a table of {held} finished entries built under other settings")
        raise TableInputError(
            f"--out {out} already holds {what} ({exc}); give another --out, or --fresh to "
            "replace it") from None
    dropped = (held or 0) - len(found)
    if dropped > 0:
        raise TableInputError(
            f"--out {out} already holds {held} finished entries, {dropped} of them at nodes "
            f"this spec does not have, which this build would drop; give another --out, or "
            "--fresh to replace it")
    if not found:
        log(f"{out} is replaced: it holds no finished entry")
        return reuse
    log(f"taking the entries of the table already at {out} (no journal beside it); "
        "--fresh computes them again")
    return [out, *reuse]


def _finished_entries(path: Path) -> int | None:
    """Finished entries of the table at ``path``, None for a file that is not one."""
    from .schema import open_table

    try:
        with open_table(path) as ds:
            return int(np.count_nonzero(np.isin(np.asarray(ds["status"].values), FINISHED)))
    except (TableInputError, KeyError, ValueError, TypeError, OSError):
        return None


def _check_out(out: Path, journal) -> None:
    """Refuse an --out that the table or its journal (by default named after it) could
    not be written to, before the computing rather than after it."""
    try:
        _check_out_path(out)
        journal = Path(journal or journal_path(out))
        check_writable(out)
        if os.path.lexists(journal):
            # Appended to in place.
            with open(journal, "ab"):
                pass
        else:
            check_writable(journal)
    except OSError as exc:  # a name too long, a directory that takes no new files, ...
        raise TableInputError(f"--out {str(out)!r}: cannot write it "
                              f"({exc.strerror or exc})") from None


def _check_out_path(out: Path) -> None:
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise TableInputError(f"--out {str(out)!r}: directory {str(parent)!r} does not exist")
    if out.is_dir():
        raise TableInputError(f"--out {str(out)!r} is a directory; give a file name such as "
                              f"{str(out / 'table.nc')!r}")
    if out.suffix != ".nc":
        raise TableInputError(f"--out {str(out)!r} must end in .nc (a netCDF file; the "
                              "journal goes beside it)")


def _empty(shape) -> dict:
    values = {}
    for name, (dtype, *_) in VARIABLES.items():
        fill = np.nan if dtype == np.float64 else 0
        values[name] = np.full(shape, fill, dtype=dtype)
    return values


def _store(values: dict, index: int, record: dict) -> None:
    for name, array in values.items():
        array.reshape(-1)[index] = record[name]


def _listed(spec: TableSpec, values: dict, entries: dict, status: str) -> list[dict]:
    """Parameters and message of every entry of the table with ``status``."""
    indices = np.flatnonzero(values["status"].reshape(-1) == STATUS[status])
    return [{**spec.parameters(int(i)), "message": entries[int(i)]["message"]}
            for i in indices]


def _progress(finished: int, size: int, computed: int, left: int, seconds: float) -> str:
    """The checkpoint's line: entries finished, and the time left at this run's rate."""
    rate = computed / seconds if seconds > 0 else 0.0
    eta = f"; about {_duration(left / rate)} left at this run's rate" if rate and left else ""
    return (f"checkpoint: {finished} of {size} entries finished ({computed} by this run, "
            f"{60 * rate:.3g} per minute){eta}")


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _describe(parameters: dict) -> str:
    return " ".join(f"{k}={v:g}" for k, v in parameters.items())


def _attributes(spec: TableSpec, values: dict, entries: dict, complete: bool,
                reused: int, copied: dict, twinned: int = 0) -> dict:
    import pbgrid
    from pbgrid.settings import NUMERICS

    now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    # The spec's file name, as for the files reused: a directory would name one machine's.
    history = f"{now} pbgrid {pbgrid.__version__}: table build {Path(spec.source).name}"
    if reused:
        history += f", resumed with {reused} entries from its journal"
    for name, count in copied.items():
        history += f", {count} entries taken from {Path(name).name}"
    if twinned:
        history += f", {twinned} entries copied from the same cropped problem"
    return {
        "title": spec.title or f"pbgrid force table (constant {spec.surface})",
        "source": f"pbgrid {pbgrid.__version__} (pbgrid.compute_force)",
        "history": history,
        "date_created": now,
        "pbgrid_version": pbgrid.__version__,
        "surface": spec.surface,
        "numerics": json.dumps(NUMERICS.as_dict(), sort_keys=True),
        "numerics_version": NUMERICS.version,
        "numerics_fingerprint": NUMERICS.fingerprint,
        "accuracy": spec.accuracy,
        "atol": spec.atol,
        "max_unknowns": np.int64(spec.max_unknowns),
        "spec": spec.text,
        "formula": FORMULA,
        "complete": np.int8(1 if complete else 0),
        "failures": json.dumps(_listed(spec, values, entries, "failed")),
    }


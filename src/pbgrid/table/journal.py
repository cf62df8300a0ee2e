"""The build journal: finished entries, one JSON line each, written as they finish.

The first line is a header naming what the entries belong to (the spec's fingerprint,
the numerics settings, the pbgrid version); a journal with another header is refused, so
a resumed build never mixes entries computed under different settings. Every line is
flushed and synced before the next entry is taken, so a build killed at any moment loses
at most the entries in flight; a last line cut short by the kill is dropped on reading.
The journal is locked while a build uses it, so two builds cannot write one journal.
"""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

from .errors import JournalBusy, JournalError
from .schema import sync_directory

__all__ = ["Journal", "JOURNAL_FORMAT"]

JOURNAL_FORMAT = 1


class Journal:
    """Open (or start) the journal at ``path`` for entries belonging to ``header``.

    Parameters
    ----------
    path : Path
    header : dict
        What the entries belong to; compared key by key with an existing journal's.
    fresh : bool
        Discard an existing journal instead of resuming from it.

    Attributes
    ----------
    entries : dict
        Flat entry index -> record, read from an existing journal (the last record of an
        index wins).
    """

    def __init__(self, path, header: dict, fresh: bool = False):
        self.path = Path(path)
        self.header = {"pbgrid_table_journal": JOURNAL_FORMAT, **header}
        self.entries: dict[int, dict] = {}
        self.started = False        # True when this opening wrote the header
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        self._file = os.fdopen(fd, "r+b")
        self._lock()
        if self._unlinked():
            # Locked after the build that held it removed it: this file is gone.
            self._file.close()
            raise JournalBusy(f"{self.path}: another build just finished with this journal "
                              "(run the command again)")
        try:
            if fresh:
                self._file.truncate(0)
            data = self._file.read()
            if b"\n" in data:
                # Resume; a last line cut short when the previous build was killed is
                # dropped (and a journal without one complete line starts again).
                end = self._parse(data)
                self._file.truncate(end)
                self._file.seek(end)
            else:
                self._file.truncate(0)
                self._file.seek(0)
                self._write(self.header)
                self.started = True
        except BaseException:
            self._file.close()
            raise

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            self._file.close()
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise JournalError(
                    f"{self.path}: cannot lock the journal ({exc.strerror or exc}): its "
                    "filesystem may not support locks; give an --out on a local disk"
                ) from None
            raise JournalBusy(f"{self.path}: another build is using this journal (wait for "
                               "it to finish, or give this build another --out)") from None

    def _unlinked(self) -> bool:
        """Whether the locked file is no longer the one at the path."""
        try:
            here = os.stat(self.path)
        except FileNotFoundError:
            return True
        mine = os.fstat(self._file.fileno())
        return (mine.st_nlink == 0 or (here.st_dev, here.st_ino) != (mine.st_dev,
                                                                      mine.st_ino))

    def _parse(self, data: bytes) -> int:
        """Load the entries; return the byte offset after the last complete line."""
        end = data.rfind(b"\n") + 1
        lines = data[:end].splitlines()
        try:
            header = json.loads(lines[0]) if lines else None
        except ValueError:
            header = None
        if not isinstance(header, dict) or "pbgrid_table_journal" not in header:
            raise JournalError(f"{self.path}: not a pbgrid build journal; remove it or give "
                               "another --out")
        different = [k for k in sorted(set(header) | set(self.header))
                     if header.get(k) != self.header.get(k)]
        if different:
            what = ", ".join(f"{k} {header.get(k)!r} (now {self.header.get(k)!r})"
                             for k in different)
            raise JournalError(f"{self.path}: this journal belongs to another build: {what}; "
                               "rerun with --fresh to discard its entries, or build with the "
                               "spec and pbgrid it was written by")
        for number, line in enumerate(lines[1:], start=2):
            try:
                record = json.loads(line)
                self.entries[int(record.pop("index"))] = record
            except (ValueError, KeyError, TypeError, AttributeError):
                raise JournalError(
                    f"{self.path}: line {number} is damaged; delete that line (its entry is "
                    f"computed again) and rerun: --fresh would discard the other "
                    f"{len(lines) - 2} journaled entries too") from None
        return end

    def _write(self, obj: dict) -> None:
        self._file.write(json.dumps(obj).encode() + b"\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, index: int, record: dict) -> None:
        """Journal the finished entry at flat ``index``."""
        self._write({"index": int(index), **record})
        self.entries[int(index)] = dict(record)

    def extend(self, records: dict) -> None:
        """Journal many finished entries (flat index -> record) with one sync."""
        lines = [json.dumps({"index": int(i), **r}).encode() + b"\n" for i, r in records.items()]
        self._file.write(b"".join(lines))
        self._file.flush()
        os.fsync(self._file.fileno())
        self.entries.update({int(i): dict(r) for i, r in records.items()})

    def close(self, remove: bool = False) -> None:
        """Close the journal; ``remove`` deletes it (the table file now holds everything),
        before the lock is let go when the journal is still open."""
        if remove and self.path.exists():
            self.path.unlink()
            sync_directory(self.path.parent)
        if not self._file.closed:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


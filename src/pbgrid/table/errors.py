"""Errors of the table package: bad input a user can fix, each a one-line ValueError."""

from __future__ import annotations

__all__ = ["TableInputError", "SpecError", "TableFileError", "JournalError", "JournalBusy",
           "TableFailure", "ExecutorError"]


class TableInputError(ValueError):
    """Bad input to a table command (the command line exits with status 2)."""


class SpecError(TableInputError):
    """A build spec with problems; the message lists all of them, each with its key."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = list(problems)
        count = f"{len(problems)} problems" if len(problems) > 1 else "1 problem"
        super().__init__(f"{source}: {count}: " + "; ".join(problems))


class TableFileError(TableInputError):
    """A table file that is missing, unreadable, truncated, foreign or malformed."""


class JournalError(TableInputError):
    """A build journal that belongs to another spec or other settings, or is in use."""


class JournalBusy(JournalError):
    """A journal locked by another process that is writing it."""


class TableFailure(RuntimeError):
    """A failure that is not the user's input (the command line exits with status 1)."""


class ExecutorError(TableFailure):
    """The parallel machinery failed: workers running another pbgrid, a lost cluster."""

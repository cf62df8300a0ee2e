"""The build journal: entries survive a reopen, a cut last line is dropped, a journal of
another build or in use is refused."""

import math

import pytest

from pbgrid.table import JournalError
from pbgrid.table.journal import Journal

HEADER = {"spec": "abc", "numerics": "n1", "numerics_version": "1", "pbgrid_version": "0.1"}


def record(value, status=1):
    return {"F_total": value, "F_osmotic": math.nan, "status": status, "message": None}


def test_entries_survive_a_reopen(tmp_path):
    path = tmp_path / "t.nc.journal"
    with Journal(path, HEADER) as book:
        book.append(3, record(1.25))
        book.append(0, record(0.1 + 0.2))
        book.append(3, record(2.5))  # the last record of an index wins
    book = Journal(path, HEADER)
    assert set(book.entries) == {0, 3}
    assert book.entries[0]["F_total"] == 0.1 + 0.2  # floats exactly
    assert book.entries[3]["F_total"] == 2.5
    assert math.isnan(book.entries[0]["F_osmotic"])
    book.close(remove=True)
    assert not path.exists()


def test_a_line_cut_by_a_kill_is_dropped(tmp_path):
    path = tmp_path / "t.nc.journal"
    with Journal(path, HEADER) as book:
        book.append(0, record(1.0))
        book.append(1, record(2.0))
    data = path.read_bytes()
    path.write_bytes(data[:-7])  # the last line loses its end, as under SIGKILL
    with Journal(path, HEADER) as book:
        assert set(book.entries) == {0}
        book.append(2, record(3.0))
    with Journal(path, HEADER) as book:
        assert {i: r["F_total"] for i, r in book.entries.items()} == {0: 1.0, 2: 3.0}


@pytest.mark.parametrize("key", ["spec", "numerics", "pbgrid_version"])
def test_journal_of_another_build_is_refused(tmp_path, key):
    path = tmp_path / "t.nc.journal"
    with Journal(path, HEADER) as book:
        book.append(0, record(1.0))
    other = dict(HEADER, **{key: "different"})
    with pytest.raises(JournalError) as info:
        Journal(path, other)
    message = str(info.value)
    assert "\n" not in message and key in message and "--fresh" in message
    with Journal(path, other, fresh=True) as book:  # --fresh starts over
        assert book.entries == {}
    with Journal(path, other) as book:
        assert book.entries == {}


def test_foreign_or_damaged_journal_is_refused(tmp_path):
    path = tmp_path / "t.nc.journal"
    path.write_text("hello\n")
    with pytest.raises(JournalError, match="not a pbgrid build journal"):
        Journal(path, HEADER)
    with Journal(path, HEADER, fresh=True) as book:
        book.append(0, record(1.0))
    with open(path, "a") as fh:
        fh.write("{broken\n")
        fh.write('{"index": 1, "status": 1}\n')
    with pytest.raises(JournalError, match="line 3 is damaged; delete that line .* --fresh "
                                           "would discard the other 2 journaled entries"):
        Journal(path, HEADER)
    # As the message says: without the damaged line the journal resumes.
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:2] + lines[3:]))
    assert set(Journal(path, HEADER).entries) == {0, 1}


def test_journal_in_use_is_refused(tmp_path):
    pytest.importorskip("fcntl")
    path = tmp_path / "t.nc.journal"
    with Journal(path, HEADER):
        with pytest.raises(JournalError, match="another build is using"):
            Journal(path, HEADER)
    with Journal(path, HEADER):  # free again once closed
        pass


def test_a_journal_removed_as_it_was_locked_is_refused(tmp_path, monkeypatch):
    """A build that opens the journal just before the build holding it finishes (and
    removes it) gets the lock on a file that is gone: refused, so that its entries go
    into a journal that exists. The finishing build removes the journal before it lets
    the lock go."""
    pytest.importorskip("fcntl")
    path = tmp_path / "t.nc.journal"
    first = Journal(path, HEADER)
    real_lock = Journal._lock

    def finish_first_then_lock(self):
        first.close(remove=True)        # the other build ends between open and lock
        real_lock(self)

    monkeypatch.setattr(Journal, "_lock", finish_first_then_lock)
    with pytest.raises(JournalError, match="just finished with this journal"):
        Journal(path, HEADER)
    monkeypatch.undo()
    assert not path.exists()
    with Journal(path, HEADER) as book:     # the next attempt starts a journal that exists
        book.append(1, record(1.0))
    assert path.exists() and set(Journal(path, HEADER).entries) == {1}


def test_a_filesystem_without_locks_is_named_not_taken_for_a_busy_journal(tmp_path,
                                                                         monkeypatch):
    fcntl = pytest.importorskip("fcntl")
    import errno

    def no_locks(fd, operation):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    with pytest.raises(JournalError, match=r"cannot lock the journal \(No locks available\)"
                                           r".*may not support locks"):
        Journal(tmp_path / "t.nc.journal", HEADER)


def test_a_build_finishing_between_the_look_and_the_lock_is_not_overwritten(tmp_path,
                                                                            monkeypatch):
    """Build B looks for a journal beside --out (there is one: build A is running), A then
    finishes, writing its table and removing the journal, and B opens a new one: B must
    not take the table at --out for its own partial file, which it would overwrite."""
    from pbgrid.table import build as build_module
    from pbgrid.table.errors import JournalBusy

    out = tmp_path / "t.nc"
    out.write_bytes(b"A's finished table")
    journal = tmp_path / "t.nc.journal"
    journal.write_text("A's journal\n")
    real = build_module.Journal

    def a_finishes_first(path, header, fresh=False):
        journal.unlink()                    # A's end, just before B's open
        return real(path, header, fresh=fresh)

    monkeypatch.setattr(build_module, "Journal", a_finishes_first)
    spec = tmp_path / "s.toml"
    spec.write_text('title = "t"\nsurface = "potential"\n[axes]\nlength = [2]\ngap = [1]\n'
                    'angle = [0]\npotential = [1]\n[solver]\naccuracy = 1e-2\n')
    with pytest.raises(JournalBusy, match="another build just finished"):
        build_module.build_table(spec, out, workers=1, checkpoint=None)
    assert out.read_bytes() == b"A's finished table" and not journal.exists()

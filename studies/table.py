"""Result tables of a study: the append-only journal written as tasks finish, and the final table.

A study's results are CSV: one header line naming the columns, one record per task.

- The **journal** (:class:`Journal`) is appended to, one record per finished task, each record
  flushed and ``fsync``-ed before the next, so a crash (SIGKILL, power loss) loses at most the
  record being written. It is *not* written atomically — that is its design: it is the run's
  durable memory, read back by :meth:`Journal.done` to resume a study.
- The **final table** (:func:`write_table`) is written atomically (temporary file in the same
  folder, ``fsync``, ``os.replace``), sorted, so it is byte-identical whatever order the tasks
  finished in.

Cell format (one rule for both, see :func:`format_value`): floats with ``repr`` (full precision,
round-trips through ``float``), ``None`` as the empty cell, booleans as ``true`` / ``false``,
lists, tuples and dicts as JSON, strings as they are. :func:`read_table` gives every cell back as
a string; converting back is the caller's business (``float(cell)``, ``json.loads(cell)``;
an empty cell was ``None`` or a missing value).
"""

from __future__ import annotations

import csv
import fcntl
import io
import math
import numbers
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from gljmpa.planner import strict_json
from gljmpa.planner.atomic import atomic_write, commit, temporary_name
from gljmpa.planner.input_file import LIMITS, InputFileError, check_regular, read_input

__all__ = ["Journal", "JournalError", "format_value", "format_row", "write_table", "read_table",
           "cell_number"]


class JournalError(ValueError):
    """A journal that cannot be used: wrong columns, corrupt records, or locked by another run."""


# -- cells -------------------------------------------------------------------------------------


def format_value(value: Any) -> str:
    """The CSV cell of one value.

    ``None`` → ``""``; ``True`` / ``False`` → ``"true"`` / ``"false"``; integers → ``str``;
    other real numbers → ``repr(float(value))`` (``0.30000000000000004``, ``nan``, ``inf``);
    lists, tuples, dicts and numpy arrays → strict JSON (floats inside at full precision, a
    non-finite one null: :mod:`gljmpa.planner.strict_json`);
    strings unchanged. numpy scalars count as the Python number they hold.

    Raises
    ------
    TypeError
        Any other type (say so explicitly: convert it to one of the above first).
    """
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if isinstance(value, bool) or type(value).__name__ == "bool_":  # numpy.bool_ is no bool
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))  # shortest text that float() reads back exactly
    if isinstance(value, list | tuple | dict) or hasattr(value, "tolist"):
        return strict_json.dumps(value)  # a non-finite number inside is null
    raise TypeError(f"cannot write a {type(value).__name__} to a table cell: use a number, "
                    f"a string, a bool, None, a list or a dict")


def format_row(row: Mapping[str, Any], columns: Sequence[str]) -> list[str]:
    """The cells of ``row`` in the order of ``columns``; a missing column is the empty cell.

    Raises
    ------
    ValueError
        ``row`` has a key that is not one of ``columns``.
    TypeError
        A value has no cell format (see :func:`format_value`).
    """
    unknown = [name for name in row if name not in columns]
    if unknown:
        raise ValueError(f"row has columns {unknown} that the table does not have "
                         f"(table columns: {list(columns)})")
    cells = []
    for name in columns:
        try:
            cells.append(format_value(row.get(name)))
        except TypeError as exc:
            raise TypeError(f"column {name!r}: {exc}") from None
    return cells


def _csv_text(records: Iterable[Sequence[str]]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(records)
    return buffer.getvalue()


def _check_columns(columns: Sequence[str]) -> tuple[str, ...]:
    columns = tuple(columns)
    if not columns:
        raise ValueError("a table needs at least one column")
    bad = [name for name in columns if not isinstance(name, str) or not name]
    if bad:
        raise ValueError(f"column names must be non-empty strings, got {bad}")
    duplicated = sorted({name for name in columns if columns.count(name) > 1})
    if duplicated:
        raise ValueError(f"columns {duplicated} appear more than once in {list(columns)}")
    return columns


# -- reading CSV records with their byte offsets -----------------------------------------------


def _records(data: bytes) -> list[tuple[list[str], int]]:
    """The complete records of ``data``, each with the byte offset where it ends.

    A record is complete when it ends with a newline outside quotes: the csv module doubles
    every quote inside a quoted cell, so a newline ends the record exactly when the record so
    far holds an even number of ``"`` (byte 0x22 is never part of a multi-byte UTF-8 character).
    Whatever follows the last complete record is a record cut short by a crash.
    """
    records, start, end = [], 0, 0
    quotes = 0
    while True:
        newline = data.find(b"\n", end)
        if newline < 0:
            break
        quotes += data.count(b'"', end, newline)
        end = newline + 1
        if quotes % 2 == 0:
            text = data[start:end].decode("utf-8")
            parsed = list(csv.reader(io.StringIO(text, newline="")))
            records.append((parsed[0] if parsed else [], end))
            start, quotes = end, 0
    return records


class _Scan:
    """What is in a journal file: its header, its complete rows, the length worth keeping."""

    def __init__(self, data: bytes, path: Path, columns: tuple[str, ...],
                 earlier: tuple[tuple[str, ...], ...] = ()):
        records = _records(data)
        self.header: tuple[str, ...] | None = None
        self.rows: list[dict[str, str]] = []
        self.keep = 0  # bytes holding the header and the complete, valid rows
        if records:
            (header, self.keep), body = records[0], records[1:]
            self.header = tuple(header)
            if self.header != columns and self.header not in earlier:
                raise JournalError(
                    f"journal {str(path)!r} has columns {list(self.header)}, but this run "
                    f"writes columns {list(columns)}: use another journal file (or move this "
                    f"one away) rather than mix the two")
            read = self.header  # an earlier header's rows: the columns it lacks empty
            blank = {name: "" for name in columns}
            for number, (cells, end) in enumerate(body, start=2):
                if len(cells) != len(read):
                    if number == len(records):  # the last record, cut short: drop it
                        break
                    raise JournalError(
                        f"journal {str(path)!r} is corrupt: record {number} has {len(cells)} "
                        f"fields, expected {len(read)} ({list(read)})")
                self.rows.append({**blank, **dict(zip(read, cells, strict=True))})
                self.keep = end
        #: bytes after the last good record: a record cut short by a crash
        self.truncated = len(data) > self.keep


class Journal:
    """An append-only CSV of result rows, one per finished task: what a study has done so far.

    Parameters
    ----------
    path : path-like
        The CSV file. Created (with its header) on the first :meth:`open` / :meth:`append`.
    columns : sequence of str
        The columns, fixed and ordered. An existing file must have exactly this header.
    key : str
        The column holding each row's task key (default ``"key"``); must be in ``columns``.
    earlier : sequence of sequences of str
        Headers of journals written by an earlier gljmpa, whose columns are all among
        ``columns``: their rows are read with the columns they lack empty, and :meth:`open`
        rewrites such a file under ``columns`` (atomically, every row kept) before appending.

    Notes
    -----
    Durability, not atomicity: each :meth:`append` writes one whole record, flushes it and
    ``fsync``-s the file, so a crash loses at most that record, and a record cut short by a crash
    is recognised and dropped (:meth:`done` ignores it; :meth:`open` truncates the file to the
    last complete record before appending). Only one process may append at a time:
    :meth:`open` takes an exclusive ``flock`` on the file, released by :meth:`close` (or by the
    kernel when the process dies). Reading with :meth:`done` needs no lock.

    A key journaled twice (possible only if someone appends by hand) keeps its last row.
    """

    def __init__(self, path: str | os.PathLike, columns: Sequence[str], *, key: str = "key",
                 earlier: Sequence[Sequence[str]] = ()):
        self.path = Path(path)
        self.columns = _check_columns(columns)
        if key not in self.columns:
            raise ValueError(f"key column {key!r} is not one of the columns {list(self.columns)}")
        self.earlier = tuple(_check_columns(header) for header in earlier)
        for header in self.earlier:
            if key not in header or any(name not in self.columns for name in header):
                raise ValueError(f"earlier journal columns {list(header)} must hold the key "
                                 f"and only columns of {list(self.columns)}")
        self.key = key
        self._file: io.BufferedRandom | None = None
        self._rows: dict[str, dict[str, str]] = {}

    def __repr__(self) -> str:
        return f"Journal({str(self.path)!r}, columns={list(self.columns)}, key={self.key!r})"

    # -- opening and closing ---------------------------------------------------------------

    def open(self) -> Journal:
        """Lock the file for appending, drop a record cut short, write the header if new.

        Returns ``self`` (also usable as ``with journal: ...``). Opening an open journal is a
        no-op.

        Raises
        ------
        JournalError
            The file's header differs from ``columns``; a record other than the last one is
            malformed; another process holds the journal open.
        """
        if self._file is not None:
            return self
        new = not self.path.exists()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # kept open (and locked) until close(); never through a symbolic link, and without
        # blocking, so that a FIFO or a device put in its place is refused, not waited on
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW
                         | os.O_NONBLOCK | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            raise JournalError(f"journal {str(self.path)!r} cannot be opened "
                               f"({exc.strerror})") from None
        try:
            check_regular(fd, self.path, "study journal")
        except InputFileError as exc:
            os.close(fd)
            raise JournalError(str(exc)) from None
        handle = os.fdopen(fd, "a+b")
        try:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise JournalError(f"journal {str(self.path)!r} is in use by another run "
                                   f"(it is locked); wait for it to end") from None
            handle.seek(0)
            limit = LIMITS["study journal"]
            data = handle.read(limit + 1)  # at most limit + 1 bytes: never trust st_size
            if len(data) > limit:
                raise JournalError(f"journal {str(self.path)!r} is larger than the limit of "
                                   f"{limit:,} bytes for study journals")
            scan = _Scan(data, self.path, self.columns, self.earlier)
            if scan.header is not None and scan.header != self.columns:
                handle = self._rewritten(handle, scan.rows)
            elif scan.header is None or scan.truncated:
                handle.truncate(scan.keep)  # in place: the lock stays on this very file
            if scan.header is None:
                handle.write(_csv_text([self.columns]).encode("utf-8"))
            handle.flush()
            os.fsync(handle.fileno())
            if new:  # make the new directory entry durable too
                directory = os.open(self.path.parent, os.O_RDONLY)
                try:
                    os.fsync(directory)
                finally:
                    os.close(directory)
        except BaseException:
            handle.close()
            raise
        self._file = handle
        self._rows = {row[self.key]: row for row in scan.rows}
        return self

    def _rewritten(self, handle, rows: list[dict[str, str]]):
        """The journal rewritten under :attr:`columns` with ``rows`` (an earlier header's),
        in a new file locked before it is renamed onto :attr:`path` (so no other run can take
        it in between), the old file's lock held until then; returns the new file's handle."""
        tmp = temporary_name(self.path)
        fd = os.open(tmp, os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW
                     | os.O_CLOEXEC, 0o600)
        new = os.fdopen(fd, "a+b")
        try:
            fcntl.flock(new.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            new.write(_csv_text([self.columns, *(format_row(row, self.columns)
                                                 for row in rows)]).encode("utf-8"))
            new.flush()
            commit(tmp, self.path)  # fsync, the umask's permissions, rename, the folder fsync-ed
        except BaseException:
            new.close()
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        handle.close()
        return new

    def close(self) -> None:
        """Release the lock and the file (a closed journal can be opened again)."""
        if self._file is not None:
            self._file.close()  # closing the descriptor releases the flock
            self._file = None

    def __enter__(self) -> Journal:
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- reading and writing ---------------------------------------------------------------

    def done(self) -> dict[str, dict[str, str]]:
        """The complete rows so far, by key; every cell a string (see :func:`read_table`).

        On an open journal, the rows found by :meth:`open` plus those appended since. On a
        closed one, read from disk without writing anything: a last record cut short is
        ignored, a missing file means no rows.

        Raises
        ------
        JournalError
            The file's header differs from ``columns``, or a record other than the last one
            is malformed.
        """
        if self._file is not None:
            return dict(self._rows)
        try:
            data = read_input(self.path, "study journal")
        except FileNotFoundError:
            return {}
        except InputFileError as exc:
            raise JournalError(str(exc)) from None
        return {row[self.key]: row for row in _Scan(data, self.path, self.columns,
                                                    self.earlier).rows}

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row, flush it and ``fsync`` the file; opens the journal if needed.

        Raises
        ------
        ValueError
            ``row`` lacks the key column or has a column the journal does not have.
        TypeError
            A value has no cell format (:func:`format_value`).
        """
        if row.get(self.key) in (None, ""):
            raise ValueError(f"row has no {self.key!r} (the journal's key column): {dict(row)}")
        cells = format_row(row, self.columns)  # before touching the file: all or nothing
        self.open()
        assert self._file is not None
        self._file.write(_csv_text([cells]).encode("utf-8"))
        self._file.flush()
        os.fsync(self._file.fileno())
        self._rows[cells[self.columns.index(self.key)]] = dict(zip(self.columns, cells,
                                                                   strict=True))


# -- the final table ---------------------------------------------------------------------------


def write_table(path: str | os.PathLike, rows: Iterable[Mapping[str, Any]],
                columns: Sequence[str], sort_key: str | Callable[[Mapping[str, Any]], Any]
                ) -> Path:
    """Write the final table, sorted, atomically.

    Parameters
    ----------
    path : path-like
        The CSV file; replaced atomically (temporary file in the same folder, ``fsync``,
        ``os.replace``), so a reader sees the old table or the new one, never half of one.
    rows : iterable of dict
        The rows, values as Python objects or as the strings :meth:`Journal.done` gives
        (a string is written unchanged, so journal rows come out exactly as journaled).
    columns : sequence of str
        The columns, in order; a row's missing column is the empty cell.
    sort_key : str or callable
        A column name (rows sorted by that cell's text) or ``row -> sortable``. Rows with equal
        keys are ordered by their cells' text, so the output depends only on the set of rows,
        never on the order they came in.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        A row has a column not in ``columns``; ``sort_key`` names no column.
    TypeError
        A value has no cell format (:func:`format_value`).
    """
    columns = _check_columns(columns)
    if isinstance(sort_key, str):
        if sort_key not in columns:
            raise ValueError(f"sort_key {sort_key!r} is not one of the columns {list(columns)}")
        position = columns.index(sort_key)

        def order(item: tuple[Mapping[str, Any], list[str]]) -> tuple:
            return item[1][position], item[1]
    else:
        def order(item: tuple[Mapping[str, Any], list[str]]) -> tuple:
            return sort_key(item[0]), item[1]

    formatted = sorted(((row, format_row(row, columns)) for row in rows), key=order)
    text = _csv_text([columns, *(cells for _, cells in formatted)])

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())

    return atomic_write(path, write)


def cell_number(cell) -> float:
    """A table cell (or a row value) as a float; NaN for an empty or non-numeric cell."""
    try:
        return float(cell)
    except (TypeError, ValueError):
        return math.nan


def read_table(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a table (or journal) CSV, each a dict of *strings* keyed by column.

    No types are recovered: ``"0.1"`` stays a string, the empty cell is ``""`` (it was ``None``
    or missing), ``"true"`` was ``True``, JSON cells need ``json.loads``. A journal's last
    record cut short by a crash is not special here: read journals with :meth:`Journal.done`.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        The file is empty or a record has a different number of fields than the header.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"table {str(path)!r} does not exist")
    text = read_input(path, "study journal").decode("utf-8", errors="strict")
    records = list(csv.reader(io.StringIO(text, newline="")))
    if not records:
        raise ValueError(f"table {str(path)!r} is empty (no header)")
    header, body = records[0], records[1:]
    rows = []
    for number, cells in enumerate(body, start=2):
        if len(cells) != len(header):
            raise ValueError(f"table {str(path)!r}: record {number} has {len(cells)} fields, "
                             f"expected {len(header)} ({header})")
        rows.append(dict(zip(header, cells, strict=True)))
    return rows

"""Every file gljmpa reads from a user or another party, read with a bound.

An MJCF and the files it includes or uses as assets, a robot's example, a study, a plan or
replay archive, a study folder's fingerprint: each goes through :func:`read_input`, which

- reads regular files only: a device (``/dev/zero`` and ``/dev/urandom`` never end, and their
  ``st_size`` is 0), a FIFO (opening it would wait for a writer), a socket or a directory is
  refused; a symbolic link is followed and what it points to checked, before and after opening
  (without blocking, so a FIFO swapped in between cannot hang the run);
- reads at most ``limit + 1`` bytes, never trusting ``st_size``, so a file above its kind's
  limit (:data:`LIMITS`), or one growing while it is read, is refused without being read whole.

Errors are :class:`InputFileError` (a ValueError), one line naming the file and what is wrong;
a missing file is :class:`MissingInputFile`, also a FileNotFoundError.
"""

from __future__ import annotations

import os
import stat

#: Bytes a file of each kind may have at most (archives: their reader's ``max_mib``).
LIMITS = {
    "MJCF": 8_000_000,  # a robot's MJCF, and each file it includes (2e6 characters of UTF-8)
    "MJCF asset": 8_000_000,  # a mesh, texture or height field; also all of a model's, together
    "example": 64_000,  # ROBOT.example.toml
    "study": 4_000_000,  # a study's TOML
    "study fingerprint": 4_000_000,  # a study folder's study.json
    # a study folder's journal or table: up to max_cases rows of a few kB (a λ of s numbers)
    "study journal": 1_000_000_000,
}

_CHUNK = 2**20
_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISSOCK, "a socket"))


class InputFileError(ValueError):
    """An input file that cannot be read: not a regular file, too large, unreadable.

    ``str()`` is ``"<kind> file '<path>': <reason>"``; ``reason`` alone is an attribute.
    """

    def __init__(self, kind: str, path, reason: str):
        self.kind, self.path, self.reason = kind, os.fspath(path), reason
        super().__init__(f"{kind} file {self.path!r}: {reason}")


class MissingInputFile(InputFileError, FileNotFoundError):
    """No file at the path given."""


def size_text(n: int) -> str:
    """``n`` bytes in words: 812 bytes, 64 kB, 8.4 MB."""
    if n < 1000:
        return f"{n} bytes"
    for unit, scale in (("kB", 1e3), ("MB", 1e6), ("GB", 1e9)):
        if n < 1000 * scale or unit == "GB":
            return f"{n / scale:.3g} {unit}"
    raise AssertionError  # pragma: no cover


def _not_regular(mode: int) -> str | None:
    for test, what in _KINDS:
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


def read_input(path: str | os.PathLike, kind: str, *, limit: int | None = None,
               hint: str = "") -> bytes:
    """The bytes of the regular file ``path``, of at most ``limit`` bytes (default: the
    ``kind``'s in :data:`LIMITS`); ``hint`` ends the message of a file above it.

    Raises
    ------
    MissingInputFile
        Nothing at ``path`` (or a dangling link).
    InputFileError
        ``path`` is a directory, a device, a FIFO or a socket; larger than ``limit``; or
        unreadable (permissions, I/O error). The message names the file and the ``kind``.
    """
    limit = LIMITS[kind] if limit is None else int(limit)
    try:
        before = os.stat(path)  # refuse a device or a FIFO without opening it
        what = _not_regular(before.st_mode)
        if what is not None:
            raise InputFileError(kind, path, f"{what}, not a regular file")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except FileNotFoundError:
        raise MissingInputFile(kind, path, "no such file") from None
    except OSError as exc:
        raise InputFileError(kind, path, f"cannot be read ({exc.strerror})") from None
    try:
        opened = check_regular(fd, path, kind)  # should the path have changed meanwhile
        if opened.st_size > limit:
            raise InputFileError(kind, path, _too_large(opened.st_size, kind, limit) + hint)
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(_CHUNK, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:  # grew while read
            raise InputFileError(kind, path, _too_large(None, kind, limit) + hint)
        return b"".join(chunks)
    except OSError as exc:
        raise InputFileError(kind, path, f"cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)


def check_regular(fd: int, path, kind: str) -> os.stat_result:
    """The status of the open descriptor ``fd`` (of ``path``); InputFileError unless it is a
    regular file."""
    opened = os.fstat(fd)
    what = _not_regular(opened.st_mode)
    if what is not None:
        raise InputFileError(kind, path, f"{what}, not a regular file")
    return opened


def _too_large(size: int | None, kind: str, limit: int) -> str:
    """``size`` None: the file had more to read than its ``st_size`` said (a file of /proc,
    one growing)."""
    if size is None:
        return f"more than the limit of {size_text(limit)} for {kind} files"
    return f"{size_text(size)}, above the limit of {size_text(limit)} for {kind} files"


def read_text(path: str | os.PathLike, kind: str, *, limit: int | None = None) -> str:
    """:func:`read_input` decoded as UTF-8 (InputFileError naming the first bad byte)."""
    data = read_input(path, kind, limit=limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(kind, path, f"not UTF-8 text ({exc.reason} at byte "
                             f"{exc.start})") from None

"""Writing files so that no reader sees half of one and a crash loses nothing written before.

A file is written under a temporary name in its own folder (the same file system), flushed to
disk (``fsync``), given the permissions the user's umask asks for (``0o666 & ~umask``, as any
program's output), renamed onto its name, and the folder's entry is flushed too. The temporary
name, ``.<name>.<pid>.<token>.tmp<suffix>``, is created exclusively and never through a
symbolic link, is unique per process and call, and names the writer's process, so that
:func:`remove_stale_temporaries` can remove what a killed run left without touching the files
of a run still going.
"""

from __future__ import annotations

import os
import re
import secrets
import threading
from collections.abc import Callable
from pathlib import Path

from . import strict_json

_STALE = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.(?P<token>[0-9a-f]{8})\.tmp(\.\w+)?$")
_umask_lock = threading.Lock()


def temporary_name(path: str | os.PathLike) -> Path:
    """A fresh temporary name beside ``path``, keeping its suffix (encoders look at it)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp{path.suffix}")


def umask() -> int:
    """The process's umask (read from /proc where it can be, without changing it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    with _umask_lock:  # elsewhere: set and restore, under a lock
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def create_exclusive(path: str | os.PathLike) -> None:
    """Create the empty file ``path``: fails if anything, a symbolic link included, is there."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    os.close(fd)


def commit(tmp: str | os.PathLike, path: str | os.PathLike) -> Path:
    """Flush the written temporary file ``tmp``, give it the umask's permissions, rename it
    onto ``path`` and flush the folder."""
    fd = os.open(tmp, os.O_RDONLY | os.O_NOFOLLOW)
    try:
        os.fchmod(fd, 0o666 & ~umask())
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    try:
        folder = os.open(Path(path).parent, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return Path(path)
    try:
        os.fsync(folder)
    except OSError:
        pass
    finally:
        os.close(folder)
    return Path(path)


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` then rename onto ``path``: readers never see half a file.

    The temporary file is removed if ``write`` fails or is interrupted, so an existing file
    under ``path`` is kept intact.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    create_exclusive(tmp)
    try:
        write(str(tmp))
        return commit(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json(path: str | os.PathLike, data: dict) -> Path:
    """``data`` as indented strict JSON (:mod:`gljmpa.planner.strict_json`: a non-finite
    number is null, noted in its object), atomically."""
    text = strict_json.dumps(data, indent=2)  # before the file is created: all or nothing

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.write("\n")

    return atomic_write(path, write)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files of :func:`atomic_write` (and of videos) in ``folder`` whose
    writing process is gone; returns them."""
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    for entry in folder.iterdir():
        match = _STALE.match(entry.name)
        if match and int(match["pid"]) != os.getpid() and not _alive(int(match["pid"])):
            try:
                entry.unlink()
                removed.append(entry)
            except OSError:
                pass
    return removed

"""The on-disk kernel cache, and what it trusts.

Generated kernel modules and numba's compiled code for them live in one folder,
``$GLJMPA_CACHE_DIR``, else ``$XDG_CACHE_HOME/gljmpa`` or ``~/.cache/gljmpa``. Loading a cached
kernel runs code from that folder: numba's index and data files (``__pycache__/*.nbi``,
``*.nbc``) are pickles, which can execute anything. So the cache is used only when the folder
and its ``__pycache__`` are directories **owned by the user and writable by nobody else**
(created so, mode 0700, when missing); otherwise a warning says why and the kernels are compiled
in memory, as for systems whose functions cannot be imported. The kernel's Python source is
never imported through Python's bytecode cache: the expected text itself is compiled and
executed, and the file on disk (written atomically, through no symbolic link) exists only to
key numba's cache. What the cache still trusts is the user's own account: anyone who can write
as the user can change the cache, as they could change the installed package.
"""

from __future__ import annotations

import os
import stat
import sys
import threading
import types
import warnings
from pathlib import Path

from .atomic import commit, create_exclusive, temporary_name

_warned: set[str] = set()
_lock = threading.Lock()


def cache_dir() -> Path:
    """Where generated kernel modules and their numba caches live."""
    explicit = os.environ.get("GLJMPA_CACHE_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gljmpa"


def _untrusted(folder: Path) -> str | None:
    """Why ``folder`` may not hold code this process runs, or None when it may."""
    try:
        info = os.stat(folder)  # a symbolic link to a private folder of the user is fine
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    if not stat.S_ISDIR(info.st_mode):
        return "is not a folder"
    if info.st_uid != os.geteuid():
        return f"is owned by uid {info.st_uid}, not by you (uid {os.geteuid()})"
    if info.st_mode & 0o022:
        return f"is writable by others (mode {stat.S_IMODE(info.st_mode):o})"
    return None


def _warn(folder: Path, why: str) -> None:
    with _lock:
        if str(folder) in _warned:
            return
        _warned.add(str(folder))
    warnings.warn(f"gljmpa does not use the kernel cache {str(folder)!r}: it {why}, so code "
                  "planted there could run as you; kernels are compiled in memory instead "
                  "(slower start). Use a folder only you can write: chmod 700 it, or set "
                  "GLJMPA_CACHE_DIR", RuntimeWarning, stacklevel=4)


def trusted_cache_dir() -> Path | None:
    """The cache folder if it (and its ``__pycache__``) is private to the user; else None,
    after a warning. Missing folders are created private (mode 0700)."""
    folder = cache_dir()
    # each folder is checked before anything is made in it: nothing is created in a folder
    # that is not the user's own
    for candidate, parents in ((folder, True), (folder / "__pycache__", False)):
        if candidate.is_symlink() and not candidate.exists():
            _warn(candidate, f"is a symbolic link to {os.readlink(candidate)!r}, which does "
                             "not exist")
            return None
        if candidate.exists() and not candidate.is_dir():
            _warn(candidate, "is a file, not a folder")
            return None
        try:
            candidate.mkdir(mode=0o700, parents=parents, exist_ok=True)
        except OSError as exc:
            _warn(candidate, f"cannot be created ({exc.strerror})")
            return None
        why = _untrusted(candidate)
        if why is not None:
            _warn(candidate, why)
            return None
    return folder


def _holds(path: Path, source: str) -> bool:
    """Whether ``path`` is a regular file of the user's, private, holding ``source``."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return False
    try:
        info = os.fstat(fd)
        if (not stat.S_ISREG(info.st_mode) or info.st_uid != os.geteuid()
                or info.st_mode & 0o022):
            return False
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read() == source.encode()
    finally:
        os.close(fd)


def write_source(path: Path, source: str) -> bool:
    """Make ``path`` hold ``source`` (unless it already does: its mtime keys numba's cache),
    atomically and through no symbolic link; False if it cannot be written."""
    if _holds(path, source):
        return True
    tmp = temporary_name(path)
    try:
        create_exclusive(tmp)
        tmp.write_text(source)
        commit(tmp, path)
        return True
    except OSError:
        tmp.unlink(missing_ok=True)
        return False


def load_module(name: str, path: Path, source: str) -> types.ModuleType:
    """The module ``name`` made by executing ``source`` (not the file, nor any bytecode cache)
    with ``path`` as its file, so that numba caches its functions beside ``path``."""
    module = sys.modules.get(name)
    if module is not None:
        return module
    module = types.ModuleType(name)
    module.__file__ = str(path)
    sys.modules[name] = module  # numba's cache names the module when it rebuilds functions
    try:
        exec(compile(source, str(path), "exec"), module.__dict__)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module

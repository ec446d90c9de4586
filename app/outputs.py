"""The output folder of a command: checked before any work, and described by a manifest.

:func:`prepare_output_folder` runs first: it creates ``--out`` if needed, proves a file can be
written there, and removes the temporary files a killed run left (those whose writing process
is gone), and locks it for this run: a second gljmpa run into the same folder is refused
while the first goes on (an advisory ``flock`` on the folder itself, so nothing is added to it;
the kernel drops it when the process ends, however it ends). :class:`RunManifest` writes
``manifest.json`` as the run starts and again as it ends: the command, whether it completed,
the files it wrote, and the output files in the folder that it did not write (``stale``: an
earlier run's), so that a folder mixing two runs is detected.

The folders and manifests in use are remembered, so that :func:`abandon` (the signal watchdog,
:mod:`gljmpa.app.interrupts`) can remove this process's partial files and mark its manifests
interrupted when the main thread cannot do it in time.
"""

from __future__ import annotations

import fcntl
import os
import re
import sys
import threading
import time
import uuid
from pathlib import Path

from gljmpa import __version__
from gljmpa.planner.atomic import (
    create_exclusive,
    remove_stale_temporaries,
    temporary_name,
    write_json,
)

MANIFEST = "manifest.json"
#: Files a gljmpa command writes, by pattern: what else matches is an earlier run's.
OUTPUT_PATTERNS = ("summary.json", "validation.json", "optimal.json", "plan_*.npz",
                   "replay_*.npz", "fig*.png", "mujoco_*.png", "video_*.mp4", "video_*.gif")


#: Output folders this process has locked (real path -> descriptor), and its manifests.
_locked: dict[str, int] = {}
_manifests: list[RunManifest] = []
_registry_lock = threading.Lock()


def _blocking_part(folder: Path) -> str:
    """Why ``folder`` cannot be made: a dangling symbolic link, or a file, on its path."""
    for part in (folder, *folder.parents):
        if part.is_symlink() and not part.exists():
            what = "is" if part == folder else f"has a part, {str(part)!r}, that is"
            return (f"it {what} a symbolic link to {os.readlink(part)!r}, which does not "
                    "exist")
        if part.exists() and not part.is_dir():
            return f"a part of its path is a file ({str(part)!r})"
    return "a part of its path is a file"


def prepare_output_folder(folder: str | os.PathLike, option: str = "--out") -> Path:
    """``folder``, created if needed, writable and locked for this run; ValueError naming the
    problem otherwise (another gljmpa run using it among them)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{option} {str(folder)!r} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise ValueError(f"{option} {str(folder)!r} cannot be created: "
                         f"{_blocking_part(folder)}") from None
    except OSError as exc:
        raise ValueError(f"{option} {str(folder)!r} cannot be created: {exc.strerror}") from None
    probe = temporary_name(folder / ".write-test")
    try:
        create_exclusive(probe)
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"{option} {str(folder)!r} is not writable: {exc.strerror}") from None
    _lock(folder, option)
    remove_stale_temporaries(folder)
    return folder


def _lock(folder: Path, option: str) -> None:
    """Hold an exclusive ``flock`` on ``folder`` until :func:`release_output_folders`; a
    ValueError naming the holder if another process has it."""
    key = os.path.realpath(folder)
    with _registry_lock:
        if key in _locked:  # this process's run already holds it
            return
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _lock_holder(fd)
            os.close(fd)
            raise ValueError(f"{option} {str(folder)!r} is in use by another gljmpa run"
                             f"{f' (pid {holder})' if holder else ''}; wait for it to end or "
                             "choose another folder") from None
        except OSError:  # a file system without flock: unlocked, as before
            os.close(fd)
            return
        _locked[key] = fd


def _lock_holder(fd: int) -> int | None:
    """The process holding the ``flock`` on ``fd``'s file, from /proc/locks (Linux), or None."""
    info = os.fstat(fd)
    inode = f"{os.major(info.st_dev):02x}:{os.minor(info.st_dev):02x}:{info.st_ino}"
    try:
        with open("/proc/locks", encoding="ascii") as locks:
            for line in locks:
                fields = line.split()
                if "FLOCK" in fields and inode in fields:
                    pid = fields[fields.index(inode) - 1]
                    if pid.isdigit() and int(pid) != os.getpid():
                        return int(pid)
    except OSError:
        pass
    return None


def release_output_folders() -> None:
    """Unlock the folders this process's runs locked (the command has returned)."""
    with _registry_lock:
        for fd in _locked.values():
            os.close(fd)  # closing the last descriptor drops the flock
        _locked.clear()
        _manifests.clear()


def abandon() -> None:
    """For the signal watchdog: remove this process's partial (temporary) files from the
    folders it locked and mark its running manifests interrupted. Best effort, never raises."""
    own = re.compile(rf"^\..+\.{os.getpid()}\.[0-9a-f]{{8}}\.tmp(\.\w+)?$")
    for manifest in list(_manifests):
        try:
            manifest.write("interrupted")
        except Exception:  # noqa: BLE001 - the process is ending; the next run cleans up
            pass
    for folder in list(_locked):
        try:
            for entry in os.scandir(folder):
                if own.match(entry.name):
                    os.unlink(entry.path)
        except OSError:
            pass


class RunManifest:
    """``manifest.json`` of one run into ``folder`` (see the module docstring)."""

    def __init__(self, folder: str | os.PathLike, command: str):
        self.folder = Path(folder)
        self.command = command
        self.argv = sys.argv[1:]
        self.run_id = uuid.uuid4().hex[:12]
        self.started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self.files: list[str] = []
        self.write("running")
        with _registry_lock:
            _manifests.append(self)

    def add(self, *paths: str | os.PathLike) -> None:
        """Record files this run wrote (paths in the folder)."""
        for path in paths:
            name = os.path.relpath(path, self.folder)
            if name not in self.files:
                self.files.append(name)

    def stale(self) -> list[str]:
        """Output files in the folder that this run did not write."""
        found = {str(p.relative_to(self.folder)) for pattern in OUTPUT_PATTERNS
                 for p in self.folder.glob(pattern)}
        return sorted(found - set(self.files))

    def write(self, status: str) -> list[str]:
        """Write the manifest with ``status`` (running, complete, interrupted, failed);
        returns the stale files."""
        stale = self.stale()
        write_json(self.folder / MANIFEST, {
            "gljmpa": __version__, "run_id": self.run_id, "command": self.command,
            "argv": self.argv, "started": self.started,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z") if status != "running" else None,
            "status": status, "files": self.files, "stale": stale})
        return stale

    def __enter__(self) -> RunManifest:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        # an Exception failed the run; KeyboardInterrupt and SIGTERM (cli.Terminated) stopped it
        status = ("complete" if kind is None else "failed" if issubclass(kind, Exception)
                  else "interrupted")
        stale = self.write(status)
        with _registry_lock:
            if self in _manifests:
                _manifests.remove(self)
        if stale and kind is None:
            print(f"gljmpa: note: {self.folder} also holds {len(stale)} output files of an "
                  f"earlier run that this one did not write: {', '.join(stale[:6])}"
                  f"{' …' if len(stale) > 6 else ''} (see {MANIFEST})", file=sys.stderr)

"""The output folder of a command: checked before any work, and described by a manifest.

:func:`prepare_output_folder` runs first: it creates ``--out`` if needed, proves a file can be
written there, and removes the temporary files a killed run left (those whose writing process
is gone). :class:`RunManifest` writes ``manifest.json`` as the run starts and again as it ends:
the command, whether it completed, the files it wrote, and the output files in the folder that
it did not write (``stale``: an earlier run's), so that a folder mixing two runs is detected.
"""

from __future__ import annotations

import os
import sys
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


def prepare_output_folder(folder: str | os.PathLike, option: str = "--out") -> Path:
    """``folder``, created if needed and writable; ValueError naming the problem otherwise."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{option} {str(folder)!r} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise ValueError(f"{option} {str(folder)!r} cannot be created: a part of its path is a "
                         "file") from None
    except OSError as exc:
        raise ValueError(f"{option} {str(folder)!r} cannot be created: {exc.strerror}") from None
    probe = temporary_name(folder / ".write-test")
    try:
        create_exclusive(probe)
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"{option} {str(folder)!r} is not writable: {exc.strerror}") from None
    remove_stale_temporaries(folder)
    return folder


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
        if stale and kind is None:
            print(f"gljmpa: note: {self.folder} also holds {len(stale)} output files of an "
                  f"earlier run that this one did not write: {', '.join(stale[:6])}"
                  f"{' …' if len(stale) > 6 else ''} (see {MANIFEST})", file=sys.stderr)

"""Files: atomic writes, the JSON summary, and the NPZ archive of one plan."""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .result import PlanResult

#: Format tag stored in every plan archive; bumped when the layout changes.
PLAN_FORMAT = "gljmpa-plan-1"


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` then rename onto ``path``: readers never see half a file.

    The temporary file lives in the target folder (same file system) and is removed if
    ``write`` fails, so an existing file under ``path`` is kept intact.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json(path: str | os.PathLike, data: dict) -> Path:
    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
            fh.write("\n")

    return atomic_write(path, write)


def save_plan(path: str | os.PathLike, problem, result: PlanResult) -> Path:
    """Write one plan (trajectory, λ, history, problem) to an NPZ archive, atomically."""
    h, tr = result.history, result.trajectory
    arrays = {
        "format": np.array(PLAN_FORMAT),
        "problem": np.array(json.dumps(problem.to_dict())),
        "summary": np.array(json.dumps(result.to_dict())),
        "inverse": np.array(result.inverse),
        "status": np.array(result.status.value),
        "lam": result.lam,
        "t": tr.t, "x": tr.x, "u": tr.u, "y": tr.y,
        "history_error_norm": h.error_norm, "history_length": h.length,
        "history_energy": h.energy, "history_sigma_min": h.sigma_min,
        "history_step_norm": h.step_norm,
    }

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write)


def read_archive(path: str | os.PathLike, kind: str, fmt: str) -> dict:
    """All arrays of a gljmpa NPZ archive of the given ``kind`` and format tag.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        The file is corrupt or truncated, or not a gljmpa ``kind`` file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{kind} file {str(path)!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as archive:
            data = {key: archive[key] for key in archive.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ValueError(f"{kind} file {str(path)!r} is corrupt or truncated: {exc}") from None
    if str(data.get("format", "")) != fmt:
        raise ValueError(f"{str(path)!r} is not a gljmpa {kind} file (format "
                         f"{str(data.get('format', 'missing'))!r}, expected {fmt!r})")
    return data


def load_plan(path: str | os.PathLike) -> dict:
    """Read a plan archive written by :func:`save_plan`.

    Returns a dict with the arrays, ``problem`` and ``summary`` decoded from JSON.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        The file is not a gljmpa plan archive, is truncated or corrupt, or lacks a field.
    """
    data = read_archive(path, "plan", PLAN_FORMAT)
    required = ("problem", "summary", "lam", "t", "x", "u", "y")
    missing = [key for key in required if key not in data]
    if missing:
        raise ValueError(f"plan file {str(path)!r} lacks {', '.join(missing)}")
    try:
        data["problem"] = json.loads(str(data["problem"]))
        data["summary"] = json.loads(str(data["summary"]))
    except json.JSONDecodeError as exc:
        raise ValueError(f"plan file {str(path)!r} has a malformed header: {exc}") from None
    return data

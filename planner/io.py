"""NPZ archives: a plan (this module) and other gljmpa records read through :func:`read_archive`.

Archives are read defensively, as files anyone may have handed over: never with pickle
(``allow_pickle=False``), only the members the format names (any other member is an error, and
nothing is decompressed before the check), each member's declared size summed against a limit
before loading, and each numeric member's type and shape checked by its reader.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Collection
from pathlib import Path

import numpy as np

from . import strict_json
from .atomic import atomic_write
from .result import PlanResult

#: Format tag stored in every plan archive; bumped when the layout changes.
PLAN_FORMAT = "gljmpa-plan-1"

#: The members of a plan archive.
PLAN_MEMBERS = ("format", "problem", "summary", "inverse", "status", "lam", "t", "x", "u", "y",
                "history_error_norm", "history_length", "history_energy", "history_sigma_min",
                "history_step_norm", "history_projected_gradient")

#: Largest total uncompressed size of an archive's members, in MiB (``max_mib`` raises it).
MAX_ARCHIVE_MIB = 512


def save_plan(path: str | os.PathLike, problem, result: PlanResult) -> Path:
    """Write one plan (trajectory, λ, history, problem) to an NPZ archive, atomically."""
    h, tr = result.history, result.trajectory
    arrays = {
        "format": np.array(PLAN_FORMAT),
        "problem": np.array(strict_json.dumps(problem.to_dict())),
        "summary": np.array(strict_json.dumps(result.to_dict())),
        "inverse": np.array(result.inverse),
        "status": np.array(result.status.value),
        "lam": result.lam,
        "t": tr.t, "x": tr.x, "u": tr.u, "y": tr.y,
        "history_error_norm": h.error_norm, "history_length": h.length,
        "history_energy": h.energy, "history_sigma_min": h.sigma_min,
        "history_step_norm": h.step_norm,
        "history_projected_gradient": h.projected_gradient,
    }

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write)


def read_archive(path: str | os.PathLike, kind: str, fmt: str, members: Collection[str], *,
                 max_mib: float = MAX_ARCHIVE_MIB) -> dict:
    """The arrays of a gljmpa NPZ archive of the given ``kind`` and format tag.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        Not an NPZ archive, corrupt or truncated, members the format does not name, a total
        declared size above ``max_mib`` MiB, or not a gljmpa ``kind`` file.
    """
    path = Path(path)
    where = f"{kind} file {str(path)!r}"
    if not path.is_file():
        raise FileNotFoundError(f"{where} does not exist")
    if not zipfile.is_zipfile(path):
        with open(path, "rb") as fh:
            zipped = fh.read(4) == b"PK\x03\x04"  # a zip's start, its directory missing
        raise ValueError(f"{where} is corrupt or truncated" if zipped else
                         f"{where} is not a gljmpa {kind} file (not an NPZ archive)")
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ValueError(f"{where} is corrupt or truncated: {exc}") from None
    names = [info.filename.removesuffix(".npy") for info in infos]
    unknown = sorted(set(names) - set(members))
    if unknown:
        raise ValueError(f"{where} has members a gljmpa {kind} file does not have: "
                         f"{', '.join(unknown[:5])}{' …' if len(unknown) > 5 else ''}")
    declared = sum(info.file_size for info in infos)
    if declared > max_mib * 2**20:
        raise ValueError(f"{where} declares {declared / 2**20:.0f} MiB of data, above the limit "
                         f"of {max_mib:g} MiB (--max-archive-mib raises it)")
    try:
        with np.load(path, allow_pickle=False) as archive:
            data = {key: archive[key] for key in archive.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ValueError(f"{where} is corrupt or truncated: {exc}") from None
    if str(data.get("format", "")) != fmt:
        raise ValueError(f"{str(path)!r} is not a gljmpa {kind} file (format "
                         f"{str(data.get('format', 'missing'))!r}, expected {fmt!r})")
    return data


def real_array(data: dict, key: str, where: str, *, ndim: int) -> np.ndarray:
    """Member ``key`` as a finite float array with ``ndim`` dimensions, or a ValueError naming
    the file, the member and what is wrong (strings, complex numbers, NaN, shape)."""
    value = data[key]
    if value.dtype.kind not in "biuf":
        kind = {"c": "complex numbers", "U": "text", "S": "bytes", "O": "objects"}.get(
            value.dtype.kind, f"dtype {value.dtype}")
        raise ValueError(f"{where}: {key} holds {kind}, not real numbers")
    if value.ndim != ndim:
        raise ValueError(f"{where}: {key} has shape {value.shape}, expected {ndim} dimensions")
    value = value.astype(float)
    if not np.all(np.isfinite(value)):
        raise ValueError(f"{where}: {key} is not finite")
    return value


def json_header(data: dict, key: str, where: str) -> dict:
    """Member ``key`` decoded from JSON: a JSON object, or a ValueError naming the file."""
    try:
        value = json.loads(str(data[key]))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where} has a malformed {key} header: {exc}") from None
    except RecursionError:  # json's decoder recurses once per level of nesting
        raise ValueError(f"{where} has a malformed {key} header: JSON nested too deeply "
                         "to read") from None
    if not isinstance(value, dict):
        raise ValueError(f"{where} has a malformed {key} header: a JSON "
                         f"{type(value).__name__}, not an object")
    return value


def load_plan(path: str | os.PathLike, *, max_mib: float = MAX_ARCHIVE_MIB) -> dict:
    """Read a plan archive written by :func:`save_plan`.

    Returns a dict with the arrays (``lam``, ``t``, ``x``, ``u``, ``y`` real and finite),
    ``problem`` and ``summary`` decoded from JSON.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        The file is not a gljmpa plan archive, is truncated or corrupt, lacks a field, or holds
        a field of the wrong kind.
    """
    data = read_archive(path, "plan", PLAN_FORMAT, PLAN_MEMBERS, max_mib=max_mib)
    where = f"plan file {str(path)!r}"
    required = ("problem", "summary", "lam", "t", "x", "u", "y")
    missing = [key for key in required if key not in data]
    if missing:
        raise ValueError(f"{where} lacks {', '.join(missing)}")
    data["problem"] = json_header(data, "problem", where)
    data["summary"] = json_header(data, "summary", where)
    for key, ndim in (("lam", 1), ("t", 1), ("x", 2), ("u", 2), ("y", 2)):
        data[key] = real_array(data, key, where, ndim=ndim)
    return data

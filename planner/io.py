"""NPZ archives: a plan (this module) and other gljmpa records read through :func:`read_archive`.

Archives are read defensively, as files anyone may have handed over: never with pickle
(``allow_pickle=False``), only the members the format names (any other member is an error, and
nothing is decompressed before the check), each member's declared size summed against a limit
before loading, and each numeric member's type and shape checked by its reader.
"""

from __future__ import annotations

import io
import json
import math
import os
import zipfile
import zlib
from collections.abc import Collection
from pathlib import Path

import numpy as np

from . import strict_json
from .atomic import atomic_write
from .input_file import MissingInputFile, read_input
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

    The file is read through :func:`~gljmpa.planner.input_file.read_input` (a regular file of
    at most about ``max_mib`` MiB); each member's ``.npy`` header is read before its data, and
    its declared shape and dtype checked against the member's size in the archive, which
    bounds what is decompressed: nothing is allocated that the limit does not allow.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    ValueError
        Not a regular file, not an NPZ archive, corrupt or truncated, members the format does
        not name or that are not plain arrays, a total declared size above ``max_mib`` MiB, or
        not a gljmpa ``kind`` file.
    """
    where = f"{kind} file {str(path)!r}"
    hint = " (--max-archive-mib raises it)"
    try:
        raw = read_input(path, kind, limit=_file_limit(max_mib), hint=hint)
    except MissingInputFile:
        raise FileNotFoundError(f"{where} does not exist") from None
    if not zipfile.is_zipfile(io.BytesIO(raw)):
        raise ValueError(f"{where} is corrupt or truncated" if raw[:4] == b"PK\x03\x04" else
                         f"{where} is not a gljmpa {kind} file (not an NPZ archive)")
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as archive:
            infos = archive.infolist()
            names = [info.filename.removesuffix(".npy") for info in infos]
            unknown = sorted(set(names) - set(members))
            if unknown:
                raise ValueError(f"{where} has members a gljmpa {kind} file does not have: "
                                 f"{', '.join(unknown[:5])}{' …' if len(unknown) > 5 else ''}")
            declared = sum(info.file_size for info in infos)
            if declared > max_mib * 2**20:
                raise ValueError(f"{where} declares {declared / 2**20:.0f} MiB of data, above "
                                 f"the limit of {max_mib:g} MiB{hint}")
            for info in infos:
                _check_member(archive, info, where)
        with np.load(io.BytesIO(raw), allow_pickle=False) as archive:
            data = {key: archive[key] for key in archive.files}
    except (zipfile.BadZipFile, OSError, EOFError, zlib.error) as exc:
        raise ValueError(f"{where} is corrupt or truncated: {exc}") from None
    except ValueError as exc:
        if str(exc).startswith(where):
            raise
        raise ValueError(f"{where} is corrupt or truncated: {exc}") from None
    if str(data.get("format", "")) != fmt:
        raise ValueError(f"{str(path)!r} is not a gljmpa {kind} file (format "
                         f"{str(data.get('format', 'missing'))!r}, expected {fmt!r})")
    return data


def _file_limit(max_mib: float) -> int:
    """Bytes an archive of at most ``max_mib`` MiB of members may have: deflate adds at most
    5 bytes per 16 KiB block, a zip's headers some hundred bytes per member."""
    data = max_mib * 2**20
    return int(data + data / 2**14 * 5 + 2**16)


def _check_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, where: str) -> None:
    """ValueError unless member ``info`` is an ``.npy`` array of plain numbers or text whose
    header declares exactly the member's size (read from the header alone)."""
    name = info.filename.removesuffix(".npy")
    with archive.open(info) as fh:
        try:
            version = np.lib.format.read_magic(fh)
            read_header = {(1, 0): np.lib.format.read_array_header_1_0,
                           (2, 0): np.lib.format.read_array_header_2_0}.get(version)
            if read_header is None:
                raise ValueError(f"{where}: member {name} is an .npy of version {version}, "
                                 "which gljmpa does not write")
            shape, _, dtype = read_header(fh)
        except ValueError as exc:
            if str(exc).startswith(where):
                raise
            raise ValueError(f"{where}: member {name} is not an array ({exc})") from None
        header = fh.tell()
    if dtype.hasobject or dtype.fields is not None or dtype.subdtype is not None or (
            dtype.kind not in "biufcUS"):
        raise ValueError(f"{where}: member {name} holds {dtype}, not plain numbers or text")
    nbytes = math.prod(shape) * dtype.itemsize
    if header + nbytes != info.file_size:
        raise ValueError(f"{where}: member {name} declares shape {shape} of {dtype} "
                         f"({nbytes:,} bytes), but holds {info.file_size - header:,} bytes")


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

"""The NPZ archive of a recorded replay (read back by `gljmpa render --replay`)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from gljmpa.models.robot import problem_from_dict
from gljmpa.planner import strict_json
from gljmpa.planner.atomic import atomic_write
from gljmpa.planner.io import MAX_ARCHIVE_MIB, json_header, read_archive, real_array
from gljmpa.planner.problem import PlanningProblem

from .base_state import position_size
from .replay_options import ReplayOptions
from .replay_result import Replay

REPLAY_FORMAT = "gljmpa-replay-1"
_ARRAYS = ("t", "qpos", "ee_base", "torque", "linear_momentum", "angular_momentum", "plan_x",
           "plan_ee")
#: The members of a replay archive.
REPLAY_MEMBERS = (*_ARRAYS, "format", "inverse", "a3", "wall_time", "options", "metrics",
                  "problem")


def save_replay(path: str | os.PathLike, replay: Replay, problem) -> Path:
    """Write a replay (recorded arrays, planner values, metrics, problem), atomically."""
    arrays = {name: getattr(replay, name) for name in _ARRAYS}
    arrays.update(
        format=np.array(REPLAY_FORMAT), inverse=np.array(replay.inverse),
        a3=np.array(replay.a3), wall_time=np.array(replay.wall_time),
        options=np.array(strict_json.dumps(dataclasses.asdict(replay.options))),
        metrics=np.array(strict_json.dumps(replay.metrics())),
        problem=np.array(strict_json.dumps(problem.to_dict())))

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write)


def load_replay(path: str | os.PathLike, *, max_mib: float = MAX_ARCHIVE_MIB
                ) -> tuple[Replay, PlanningProblem]:
    """(Replay, its planning problem) from an archive written by :func:`save_replay`.

    Every array is checked against the problem's robot: real, finite, on one time axis that
    starts at 0, increases, and ends at the problem's horizon T.

    Raises
    ------
    FileNotFoundError, ValueError
        Missing, corrupt, truncated or foreign file; unknown options; arrays of the wrong kind
        or shape (the message names the file and the array).
    """
    where = f"replay file {str(path)!r}"
    data = read_archive(path, "replay", REPLAY_FORMAT, REPLAY_MEMBERS, max_mib=max_mib)
    missing = [k for k in (*_ARRAYS, "options", "problem", "inverse", "a3") if k not in data]
    if missing:
        raise ValueError(f"{where} lacks {', '.join(missing)}")
    try:
        problem = problem_from_dict(json_header(data, "problem", where))
        options = ReplayOptions(**json_header(data, "options", where))
    except TypeError as exc:
        raise ValueError(f"{where}: unknown replay option ({exc})") from None
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    robot = problem.system.model
    spatial = robot.spatial
    vector = position_size(spatial)  # positions and linear momenta
    arrays = {name: real_array(data, name, where, ndim=1 if name == "t" or (
        name == "angular_momentum" and not spatial) else 2) for name in _ARRAYS}
    t = arrays["t"]
    widths = {"qpos": position_size(spatial) + problem.system.n, "ee_base": vector,
              "torque": len(robot.arm_joints), "linear_momentum": vector,
              "angular_momentum": 3, "plan_x": problem.system.n, "plan_ee": vector}
    for name, array in arrays.items():
        want = (t.size,) if array.ndim == 1 else (t.size, widths[name])
        if array.shape != want:
            raise ValueError(f"{where}: {name} has shape {array.shape}, expected {want} "
                             f"({t.size} recorded instants)")
    if t.size < 2 or t[0] != 0.0 or not np.all(np.diff(t) > 0):
        raise ValueError(f"{where}: the time axis must start at 0 and increase")
    if not np.isclose(t[-1], problem.T, rtol=1e-9):
        raise ValueError(f"{where}: the time axis ends at {t[-1]:g} s, but its problem's "
                         f"horizon is T = {problem.T:g} s")
    a3 = real_array(data, "a3", where, ndim=1 if spatial else 0)
    if a3.shape != ((3,) if spatial else ()):
        raise ValueError(f"{where}: a3 has shape {a3.shape}, expected "
                         f"{(3,) if spatial else ()}")
    replay = Replay(inverse=str(data["inverse"]), options=options,
                    a3=a3.copy() if spatial else float(a3),
                    wall_time=float(data.get("wall_time", 0.0)), target=problem.y_d.copy(),
                    spatial=spatial, **arrays)
    return replay, problem

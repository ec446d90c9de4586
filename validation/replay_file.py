"""The NPZ archive of a recorded replay (read back by `gljmpa render --replay`)."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from gljmpa.planner.io import atomic_write, read_archive

from .replay import Replay, ReplayOptions

REPLAY_FORMAT = "gljmpa-replay-1"
_ARRAYS = ("t", "qpos", "ee_base", "torque", "linear_momentum", "angular_momentum", "plan_x",
           "plan_ee")


def save_replay(path: str | os.PathLike, replay: Replay, problem) -> Path:
    """Write a replay (recorded arrays, planner values, metrics, problem), atomically."""
    arrays = {name: getattr(replay, name) for name in _ARRAYS}
    arrays.update(
        format=np.array(REPLAY_FORMAT), inverse=np.array(replay.inverse),
        a3=np.array(replay.a3), wall_time=np.array(replay.wall_time),
        options=np.array(json.dumps(dataclasses.asdict(replay.options))),
        metrics=np.array(json.dumps(replay.metrics())),
        problem=np.array(json.dumps(problem.to_dict())))

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write)


def load_replay(path: str | os.PathLike) -> tuple[Replay, dict]:
    """(Replay, problem dict) from an archive written by :func:`save_replay`.

    Raises
    ------
    FileNotFoundError, ValueError
        Missing, corrupt, truncated or foreign file.
    """
    data = read_archive(path, "replay", REPLAY_FORMAT)
    missing = [k for k in (*_ARRAYS, "options", "problem", "inverse", "a3") if k not in data]
    if missing:
        raise ValueError(f"replay file {str(path)!r} lacks {', '.join(missing)}")
    options = ReplayOptions(**json.loads(str(data["options"])))
    replay = Replay(inverse=str(data["inverse"]), options=options, a3=float(data["a3"]),
                    wall_time=float(data.get("wall_time", 0.0)),
                    **{name: data[name] for name in _ARRAYS})
    return replay, json.loads(str(data["problem"]))

"""Replay a plan in MuJoCo and compare the physics with the planner.

The robot starts at the plan's x0 with the plan's arm joint rates; the base's velocities are
solved so that the linear momentum is (a1, a2) (a spatial robot's (a1, a2, 0)) and the angular
momentum about the centre of mass is the robot's (planar: a3; spatial: L). The arm joints are
driven by internal torques only; the base moves by physics alone. Recorded at a fixed rate:
time, base pose, joint angles, end effector in the base frame, joint torques, linear and angular
momentum (MuJoCo's own), and what the MJCF's constraints saw (joint rates, applied and
commanded torques, contacts: ``ReplayOptions.constraints``,
:mod:`gljmpa.validation.replay_constraints`). Planar and spatial (free-joint) bases alike:
:mod:`gljmpa.validation.base_state` says where each keeps its state.

Two modes drive the arm: ``fast`` (the default, :mod:`gljmpa.validation.fast_replay`) computes
the torques along the plan before the run and lets ``mujoco.rollout`` integrate every replay in
C, in threads; ``exact`` (:mod:`gljmpa.validation.exact_replay`) evaluates computed torque with
PD feedback in MuJoCo's control callback at every RK4 stage, in Python. They agree to 1e-11 rad
on the paper's problem.
"""

from __future__ import annotations

import time

import numpy as np

from gljmpa.models.robot import RobotModel

from .base_state import assumed_momentum, ee_part
from .replay_options import MODES, ReplayOptions
from .replay_result import Replay

__all__ = ["MODES", "Replay", "ReplayOptions", "replay", "replay_many", "robot_of"]


def robot_of(problem) -> RobotModel:
    """The robot model a problem's system was derived from (ValueError if it has none)."""
    robot = problem.system.model
    if not isinstance(robot, RobotModel):
        raise ValueError(f"only plans of a robot model (gljmpa.models) can be replayed in "
                         f"MuJoCo; this one is for the system {problem.system.name!r}")
    return robot


def _checked(problem, lam) -> np.ndarray:
    lam = np.asarray(lam, dtype=float)
    if lam.shape != (problem.s,) or not np.all(np.isfinite(lam)):
        raise ValueError(f"λ must be a finite vector of shape ({problem.s},), got {lam.shape}")
    return lam


def replay(problem, lam: np.ndarray, options: ReplayOptions | None = None, *,
           inverse: str = "plan", progress=None) -> Replay:
    """Replay the plan λ of ``problem`` (a problem of a robot model) in MuJoCo.

    Parameters
    ----------
    progress : callable, optional
        ``progress(fraction_done)``: at every recording instant (exact mode), at the end (fast).

    Raises
    ------
    ValueError
        Bad options, a horizon that is not a whole number of steps, a problem of no robot
        model, a torque above ``options.torque_limit``, or parameters MuJoCo rejects.
    """
    return replay_many([(problem, lam, inverse)], options, progress=progress)[0]


def replay_many(jobs, options: ReplayOptions | None = None, *, threads: int | None = None,
                progress=None) -> list[Replay]:
    """Replay every ``(problem, λ, name)`` of ``jobs``; in fast mode all at once, in
    ``threads`` threads (default one per core). Every job is checked before any runs."""
    options = options or ReplayOptions()
    checked = []
    for problem, lam, name in jobs:
        robot = robot_of(problem)
        checked.append((problem, _checked(problem, lam), name, robot))
        options.steps_for(problem.T)
    if options.mode == "exact":
        from .exact_replay import exact_replay

        out = []
        for k, (problem, lam, name, robot) in enumerate(checked):
            def part(fraction, k=k):
                if progress is not None:
                    progress((k + fraction) / len(checked))
            out.append(exact_replay(problem, lam, options, robot, name, part))
        return out
    from . import fast_replay

    started = time.perf_counter()
    prepared = [fast_replay.prepare(problem, lam, options, robot)
                for problem, lam, _, robot in checked]
    recordings = fast_replay.run(prepared, threads)
    wall = (time.perf_counter() - started) / max(1, len(checked))
    if progress is not None:
        progress(1.0)
    out = []
    for (problem, _, name, robot), p, rec in zip(checked, prepared, recordings, strict=True):
        if not rec["finite"]:
            raise ValueError(f"{name}: the MuJoCo replay became non-finite; try a smaller "
                             "time step or the RK4 integrator")
        out.append(Replay(
            inverse=name, options=options, a3=assumed_momentum(robot), t=rec["t"],
            qpos=rec["qpos"], ee_base=rec["ee_base"], torque=rec["torque"],
            linear_momentum=rec["linear_momentum"], angular_momentum=rec["angular_momentum"],
            plan_x=p.reference.x, plan_ee=ee_part(robot.spatial, p.reference.y),
            wall_time=wall, target=problem.y_d.copy(), spatial=robot.spatial,
            qvel=rec["qvel"], applied_torque=rec["applied_torque"],
            commanded_torque=rec["commanded_torque"], ncon=rec["ncon"]))
    return out

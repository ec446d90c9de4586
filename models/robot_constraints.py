"""A robot problem's constraints: its limits (:mod:`gljmpa.models.limits`) as the planner's
:class:`~gljmpa.planner.constraints.Constraints`, and back to data for plan files."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gljmpa.planner.constraints import Constraints

from .clearance import Clearance, sensed_model
from .limits import (
    CONSTRAINT_MODES,
    RobotLimits,
    input_bounds,
    limits_of,
    state_bounds,
    stored_torques,
    with_overrides,
)


def robot_limits(problem, *, mode: str = "auto", joint_range=None, rate=None, torque=None,
                 clearance=None, example: dict | None = None) -> RobotLimits | None:
    """The limits of ``problem``'s robot: what its MuJoCo model declares, then the example's
    ``[limits]`` (``example``), then the arguments; None for ``mode`` "none" or a system that
    is not a robot. ValueError naming the first bad value."""
    if mode not in CONSTRAINT_MODES:
        raise ValueError(f"unknown constraints mode {mode!r}; choose one of "
                         f"{', '.join(CONSTRAINT_MODES)}")
    robot = problem.system.model
    if mode == "none" or robot is None:
        return None
    mj_model = robot.mujoco_model(target=problem.y_d)
    limits = limits_of(robot, mj_model)
    example = example or {}
    limits = with_overrides(limits, robot, mj_model, joint_range=example.get("joint_range"),
                            rate=example.get("rate"), torque=example.get("torque"),
                            clearance=example.get("clearance"))
    return with_overrides(limits, robot, mj_model, joint_range=joint_range, rate=rate,
                          torque=torque, clearance=clearance)


def constrained_problem(problem, mode: str = "auto", *, joint_range=None, rate=None,
                        torque=None, clearance=None, example: dict | None = None):
    """``problem`` with the constraints ``mode`` asks for, as ``gljmpa plan --constraints``
    builds them (and a study's case): "auto" imposes the robot's declared limits, then the
    example's ``[limits]`` table (``example``), then the arguments (:func:`robot_limits`);
    "none" returns ``problem``. A robot that declares no limits (the SRC), without arguments,
    keeps its problem as it is (and MuJoCo is not loaded for it); so do limits that impose
    nothing. ValueError naming a bad value or a start outside the limits, before planning."""
    import dataclasses

    if mode not in CONSTRAINT_MODES:
        raise ValueError(f"unknown constraints mode {mode!r}; choose one of "
                         f"{', '.join(CONSTRAINT_MODES)}")
    if mode == "none":
        return problem
    robot = problem.system.model
    given = any(value is not None for value in (joint_range, rate, torque, clearance))
    if robot is None or not (given or robot.declares_limits):
        return problem  # nothing to read
    limits = robot_limits(problem, mode=mode, joint_range=joint_range, rate=rate, torque=torque,
                          clearance=clearance, example=example)
    constraints = constraints_of(problem, limits)
    if constraints is None:
        return problem
    constraints = dataclasses.replace(constraints, source={"mode": mode,
                                                           "limits": limits.to_dict()})
    return dataclasses.replace(problem, constraints=constraints)


def limits_from_dict(problem, data: dict) -> RobotLimits:
    """The :class:`RobotLimits` of a plan file (``RobotLimits.to_dict``), checked against the
    problem's robot as a user's values are."""
    robot = problem.system.model
    mj_model = robot.mujoco_model(target=problem.y_d)
    if not isinstance(data, dict):
        raise ValueError("a plan's constraints.limits must be a JSON object")
    base = limits_of(robot, mj_model)
    base = replace(base, joint_range={}, rate={}, torque={})
    limits = with_overrides(base, robot, mj_model,
                            joint_range={k: tuple(v) for k, v in
                                         data.get("joint_range", {}).items()},
                            rate=data.get("rate") or None, clearance=data.get("clearance"))
    return replace(limits, torque=stored_torques(robot, mj_model, data.get("torque") or {}))


def constraints_of(problem, limits: RobotLimits | None) -> Constraints | None:
    """The planner's constraints of ``limits`` for ``problem`` (None when there is nothing to
    impose): joint ranges as state bounds on x's joint coordinates, rate limits as input
    bounds on u = θ', with a clearance the distances of the collision pairs, and torque limits
    as the torques of the robot's dynamics (:class:`~gljmpa.models.joint_torques.JointTorques`,
    with the robot's momentum). A torque range must hold 0 (a joint at rest needs none):
    ValueError naming the joint."""
    if limits is None or limits.empty:
        return None
    robot = problem.system.model
    mj_model = robot.mujoco_model(target=problem.y_d)
    index, lo, hi = state_bounds(robot, limits)
    names = problem.system.state_labels
    u_index, u_limit = input_bounds(robot, limits)
    distance = None
    if limits.clearance is not None and limits.pairs:
        distance = Clearance(robot, sensed_model(robot, problem.y_d, limits.pairs),
                             limits.pairs, np.asarray(problem.x0, dtype=float))
    torque, t_lo, t_hi, t_names = _torque_rows(robot, mj_model, limits)
    constraints = Constraints(state_index=index, state_lo=lo, state_hi=hi,
                              state_names=tuple(str(names[i]) for i in index),
                              input_index=u_index, input_limit=u_limit,
                              input_names=tuple(str(problem.system.input_labels[j])
                                                for j in u_index),
                              distance=distance, clearance=float(limits.clearance or 0.0),
                              torque=torque, torque_lo=t_lo, torque_hi=t_hi,
                              torque_names=t_names)
    _check_start(problem, constraints)
    return constraints


def _torque_rows(robot, mj_model, limits: RobotLimits):
    """(TorqueFunction or None, lo, hi, names) of the torque-limited arm joints."""
    from .joint_torques import JointTorques

    arm = list(robot.arm_joints)
    rows = [i for i, ref in enumerate(arm) if ref in limits.torque]
    if not rows:
        return None, np.zeros(0), np.zeros(0), ()
    lo = np.array([limits.torque[arm[i]][0] for i in rows], dtype=float)
    hi = np.array([limits.torque[arm[i]][1] for i in rows], dtype=float)
    for i, a, b in zip(rows, lo, hi, strict=True):
        if not a < 0.0 < b:
            raise ValueError(f"the torque range of joint {arm[i]}, [{a:g}, {b:g}] N m, must "
                             "hold 0 to be planned")
    return JointTorques(robot, mj_model, rows), lo, hi, tuple(str(arm[i]) for i in rows)


def _check_start(problem, c: Constraints) -> None:
    """A start the constraints exclude is bad input (no plan from it can be admissible): a
    ValueError naming the joint or the pair, before any planning."""
    x0 = np.asarray(problem.x0, dtype=float)
    for i, lo, hi, name in zip(c.state_index, c.state_lo, c.state_hi, c.state_names,
                               strict=True):
        if not lo <= x0[i] <= hi:
            raise ValueError(f"x0 is outside the joint range of {name}: {x0[i]:.6g} rad not "
                             f"in [{lo:.6g}, {hi:.6g}]")
    if c.distance is not None:
        d, _, _ = c.distance.distances(x0[None, :], None, 1e6)
        p = int(np.argmin(d[0]))
        if d[0, p] < c.clearance:
            raise ValueError(f"at x0 the pair {c.distance.names[p]} is {d[0, p]:.4g} m apart, "
                             f"closer than the clearance {c.clearance:g} m")


def constrained_from_dict(problem, data) -> object:
    """``problem`` with the constraints a plan file stores (``{"mode", "limits"}``, the
    ``source`` of its :class:`Constraints`)."""
    import dataclasses

    if not isinstance(data, dict) or data.get("mode") not in CONSTRAINT_MODES:
        raise ValueError("a plan's constraints must be a JSON object with a mode "
                         f"({', '.join(CONSTRAINT_MODES)}) and limits")
    if data["mode"] == "none":
        return problem
    limits = limits_from_dict(problem, data.get("limits", {}))
    constraints = constraints_of(problem, limits)
    if constraints is None:
        return problem
    constraints = dataclasses.replace(constraints, source={"mode": data["mode"],
                                                           "limits": limits.to_dict()})
    return dataclasses.replace(problem, constraints=constraints)

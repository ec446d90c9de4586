"""Options of a MuJoCo replay, checked before any work."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gljmpa.models.names import INTEGRATORS

#: How a replay drives the arm (module docstring).
MODES = ("fast", "exact")
#: What a replay's model keeps of the MJCF's constraints (:mod:`.replay_constraints`); the
#: same words as ``gljmpa.models.limits.CONSTRAINT_MODES`` (not imported: no numerics here).
CONSTRAINTS = ("auto", "none")


@dataclass(frozen=True, kw_only=True)
class ReplayOptions:
    """Options of :func:`replay`; keyword-only, validated on construction."""

    timestep: float = 0.001  # MuJoCo time step [s]; T must be a whole number of steps
    integrator: str = "RK4"  # MuJoCo integrator: RK4, Euler, implicit, implicitfast
    a1: float = 0.0  # total linear momentum, x [kg m/s]
    a2: float = 0.0  # total linear momentum, y [kg m/s]
    kp: float = 100.0  # proportional gain of the joint tracking [1/s²], >= 0
    kd: float = 20.0  # derivative gain [1/s], >= 0
    record_interval: float = 0.01  # recording period [s]; a whole number of time steps
    max_steps: int = 10_000_000  # MuJoCo steps a replay may take at most (memory, time)
    mode: str = "fast"  # "fast": torques precomputed, rollout in C; "exact": callback per stage
    torque_limit: float | None = None  # refuse plans needing more than this torque [N m]
    constraints: str = "auto"  # "auto": contacts, joint and force limits on; "none": off

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"unknown replay mode {self.mode!r}; choose one of "
                             f"{', '.join(MODES)}")
        if self.constraints not in CONSTRAINTS:
            raise ValueError(f"unknown constraints mode {self.constraints!r}; choose one of "
                             f"{', '.join(CONSTRAINTS)}")
        if self.torque_limit is not None and not (
                isinstance(self.torque_limit, int | float) and math.isfinite(self.torque_limit)
                and self.torque_limit > 0):
            raise ValueError(f"torque_limit must be a positive number of N m, got "
                             f"{self.torque_limit!r}")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) or (
                self.max_steps < 1):
            raise ValueError(f"max_steps must be an integer >= 1, got {self.max_steps!r}")
        for name in ("timestep", "record_interval"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        for name in ("a1", "a2", "kp", "kd"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if self.kp < 0 or self.kd < 0:
            raise ValueError(f"gains must be >= 0, got kp = {self.kp}, kd = {self.kd}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"unknown MuJoCo integrator {self.integrator!r}; choose one of "
                             f"{', '.join(INTEGRATORS)}")
        ratio = self.record_interval / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(f"record_interval ({self.record_interval:g} s) must be a whole "
                             f"number of time steps ({self.timestep:g} s)")

    @property
    def linear_momentum(self):
        """The linear momentum p (3,) a replay gives the robot, world frame: (a1, a2, 0)."""
        return np.array([self.a1, self.a2, 0.0])

    def steps_for(self, T: float) -> int:
        """MuJoCo steps over a horizon T, checked: a whole number of time steps and of
        recording intervals, and at most ``max_steps`` (ValueError naming the option)."""
        h = self.timestep
        steps = round(T / h)
        if steps < 1 or not math.isclose(steps * h, T, rel_tol=1e-9):
            raise ValueError(f"the horizon T = {T:g} s is not a whole number of MuJoCo "
                             f"steps of {h:g} s")
        if steps > self.max_steps:
            raise ValueError(f"a replay of T = {T:g} s at time step {h:g} s takes {steps:.3g} "
                             f"MuJoCo steps, above the limit of {self.max_steps:.3g} "
                             "(--max-replay-steps raises it)")
        if steps % round(self.record_interval / h):
            raise ValueError(f"the horizon T = {T:g} s is not a whole number of recording "
                             f"intervals of {self.record_interval:g} s")
        return steps


def robot_timestep(robots) -> float | None:
    """The MuJoCo time step the ``robots`` recommend for a replay (a plan's robot carries its
    example's ``timestep``: :class:`~gljmpa.models.mjcf_robot.MJCFRobot`), None when none
    does; ValueError when they recommend different ones."""
    steps = {getattr(robot, "replay_timestep", None) for robot in robots} - {None}
    if len(steps) > 1:
        raise ValueError(f"the plans' robots are replayed at different MuJoCo time steps "
                         f"({', '.join(f'{h:g} s' for h in sorted(steps))}); give --timestep")
    return steps.pop() if steps else None

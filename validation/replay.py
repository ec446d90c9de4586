"""Replay a plan in MuJoCo and compare the physics with the planner.

The robot starts at the plan's x0 with the plan's arm joint rates; the base's velocities are
solved so that the linear momentum is (a1, a2) and the angular momentum about the centre of mass
is a3. The arm joints are driven by computed torque (internal torques only); the base moves by
physics alone. Recorded at a fixed rate: time, base pose, joint angles, end effector in the base
frame, joint torques, linear and angular momentum (MuJoCo's ``mj_subtreeVel``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from gljmpa.models.robot import INTEGRATORS, RobotModel

from .controller import ComputedTorque
from .momentum import initial_velocities, momenta, qpos_indices
from .reference import ReferenceMotion, reference_motion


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

    def __post_init__(self) -> None:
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


@dataclass(frozen=True)
class Replay:
    """A recorded MuJoCo replay of one plan, and how it compares with the planner.

    Arrays are time-major on the recording grid ``t`` (K,): ``qpos`` (K, 5) in the order
    (base_x, base_y, phi, theta1, theta2); ``ee_base`` (K, 2) the end effector in the base
    frame; ``torque`` (K, 2); ``linear_momentum`` (K, 2); ``angular_momentum`` (K,). The
    planner's values on the same grid: ``plan_x`` (K, 3) = (φ, θ1, θ2) and ``plan_ee`` (K, 2).
    ``target`` (3,) is the problem's y_d = (φ_d, x_e, y_e).
    """

    inverse: str
    options: ReplayOptions
    a3: float
    t: np.ndarray
    qpos: np.ndarray
    ee_base: np.ndarray
    torque: np.ndarray
    linear_momentum: np.ndarray
    angular_momentum: np.ndarray
    plan_x: np.ndarray
    plan_ee: np.ndarray
    wall_time: float
    target: np.ndarray | None = None

    @property
    def phi(self) -> np.ndarray:
        return self.qpos[:, 2]

    @property
    def theta(self) -> np.ndarray:
        return self.qpos[:, 3:]

    def metrics(self) -> dict:
        """Agreement with the planner and momentum audit (all non-negative numbers)."""
        phi_dev = np.abs(self.phi - self.plan_x[:, 0])
        ee_dev = np.linalg.norm(self.ee_base - self.plan_ee, axis=1)
        p_target = np.array([self.options.a1, self.options.a2])
        return {
            "inverse": self.inverse,
            "phi_error": float(phi_dev[-1]),
            "max_phi_deviation": float(phi_dev.max()),
            "ee_error": float(ee_dev[-1]),
            "max_ee_deviation": float(ee_dev.max()),
            "joint_tracking_error": float(np.abs(self.theta - self.plan_x[:, 1:]).max()),
            "angular_momentum_drift": float(np.abs(self.angular_momentum - self.a3).max()),
            "linear_momentum_drift": float(
                np.linalg.norm(self.linear_momentum - p_target, axis=1).max()),
            "timestep": self.options.timestep,
            "integrator": self.options.integrator,
            "wall_time": self.wall_time,
            **self.target_errors(),
        }

    def target_errors(self) -> dict:
        """How far MuJoCo's robot ends from the target y_d: |φ(T) − φ_d| and ‖ee(T) − ee_d‖
        (empty without a target)."""
        if self.target is None:
            return {}
        return {"target_phi_error": float(abs(self.phi[-1] - self.target[0])),
                "target_ee_error": float(np.linalg.norm(self.ee_base[-1] - self.target[1:3]))}


def _ee_in_base_frame(model, data, robot: RobotModel) -> np.ndarray:
    base = model.body(robot.base_body)
    rel = data.site(robot.ee_site).xpos - data.xpos[base.id]
    R = data.xmat[base.id].reshape(3, 3)
    return (R.T @ rel)[:2]


def robot_of(problem) -> RobotModel:
    """The robot model a problem's system was derived from (ValueError if it has none)."""
    robot = problem.system.model
    if not isinstance(robot, RobotModel):
        raise ValueError(f"only plans of a robot model (gljmpa.models) can be replayed in "
                         f"MuJoCo; this one is for the system {problem.system.name!r}")
    return robot


def replay(problem, lam: np.ndarray, options: ReplayOptions | None = None, *,
           inverse: str = "plan", progress=None) -> Replay:
    """Replay the plan λ of ``problem`` (a problem of a robot model) in MuJoCo.

    Parameters
    ----------
    progress : callable, optional
        ``progress(fraction_done)`` called at every recording instant.

    Raises
    ------
    ValueError
        Bad options, a horizon that is not a whole number of steps, a problem of no robot
        model, or parameters MuJoCo rejects.
    """
    options = options or ReplayOptions()
    robot = robot_of(problem)
    a3 = robot.angular_momentum
    lam = np.asarray(lam, dtype=float)
    if lam.shape != (problem.s,) or not np.all(np.isfinite(lam)):
        raise ValueError(f"λ must be a finite vector of shape ({problem.s},), got {lam.shape}")
    h = options.timestep
    steps = options.steps_for(problem.T)
    every = round(options.record_interval / h)
    model = robot.mujoco_model(target=problem.y_d, timestep=h, integrator=options.integrator)
    reference: ReferenceMotion = reference_motion(problem, lam, h / 2)  # RK4 stages at h/2
    data = mujoco.MjData(model)
    qpos0 = np.zeros(model.nq)
    qi = qpos_indices(model, robot.state_joints)
    qpos0[qi] = reference.x[0]
    qvel0 = initial_velocities(model, robot, qpos0, reference.xdot[0, 1:], options.a1,
                               options.a2, a3)
    data.qpos[:] = qpos0
    data.qvel[:] = qvel0
    data.time = 0.0
    order = qpos_indices(model, (*robot.base_joints, *robot.arm_joints))
    controller = ComputedTorque(model, robot, reference, options.kp, options.kd)
    actuators = controller.actuators
    count = steps // every + 1
    rec = {"t": np.empty(count), "qpos": np.empty((count, 5)), "ee": np.empty((count, 2)),
           "tau": np.empty((count, 2)), "p": np.empty((count, 2)), "L": np.empty(count)}
    plan_idx = np.empty(count, dtype=int)

    def record(j: int) -> None:
        p, L = momenta(model, data)  # mj_forward: also refreshes ctrl through the callback
        rec["t"][j] = data.time
        rec["qpos"][j] = data.qpos[order]
        rec["ee"][j] = _ee_in_base_frame(model, data, robot)
        rec["tau"][j] = data.ctrl[actuators]
        rec["p"][j] = p
        rec["L"][j] = L
        plan_idx[j] = reference.index(data.time)

    started = time.perf_counter()
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(controller)
    try:
        record(0)
        for j in range(1, count):
            for _ in range(every):
                mujoco.mj_step(model, data)
            record(j)
            if progress is not None:
                progress(j / (count - 1))
    finally:
        mujoco.set_mjcb_control(previous)
    if not (np.all(np.isfinite(rec["qpos"])) and np.all(np.isfinite(rec["L"]))):
        raise ValueError(f"{inverse}: the MuJoCo replay became non-finite; try a smaller "
                         "time step or the RK4 integrator")
    return Replay(
        inverse=inverse, options=options, a3=a3, t=rec["t"], qpos=rec["qpos"],
        ee_base=rec["ee"], torque=rec["tau"], linear_momentum=rec["p"],
        angular_momentum=rec["L"], plan_x=reference.x[plan_idx],
        plan_ee=reference.y[plan_idx, 1:], wall_time=time.perf_counter() - started,
        target=problem.y_d.copy())

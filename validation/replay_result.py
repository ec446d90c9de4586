"""A recorded MuJoCo replay of one plan, and how it compares with the planner and the target."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base_state import (
    base_angle,
    ee_part,
    orientation_deviation,
    orientation_size,
    orientation_to_target,
    position_size,
)
from .replay_options import ReplayOptions


@dataclass(frozen=True)
class Replay:
    """A recorded MuJoCo replay of one plan, and how it compares with the planner.

    Arrays are time-major on the recording grid ``t`` (K,): ``qpos`` (K, ·) the base joints'
    and then the arm joints' qpos (planar (x, y, φ, θ…); spatial (x, y, z, q_w, q_x, q_y, q_z,
    θ…)); ``ee_base`` (K, 2 | 3) the end effector in the base frame; ``torque`` (K, n_arm);
    ``linear_momentum`` (K, 2 | 3); ``angular_momentum`` about the centre of mass, (K,) its z
    component (planar) or (K, 3) (spatial). The planner's values on the same grid: ``plan_x``
    (K, n) and ``plan_ee`` (K, 2 | 3). ``target`` (r,) is the problem's y_d. ``a3`` is the
    angular momentum the plan assumes: a number (planar, the paper's a3) or L (3,).

    What MuJoCo's constraints saw (None when not recorded): ``qvel`` (K, n_arm) the arm joints'
    rates; ``applied_torque`` (K, n_arm) the actuators' torque at each arm joint after
    MuJoCo's force limits (``qfrc_actuator``), ``commanded_torque`` (K, n_arm) before them;
    ``ncon`` (N + 1,) the contacts MuJoCo's collision pipeline found at each step's start,
    t = k · timestep.
    """

    inverse: str
    options: ReplayOptions
    a3: float | np.ndarray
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
    spatial: bool = False
    qvel: np.ndarray | None = None
    applied_torque: np.ndarray | None = None
    commanded_torque: np.ndarray | None = None
    ncon: np.ndarray | None = None

    @property
    def x(self) -> np.ndarray:
        """MuJoCo's robot in the reduced model's state (K, n): (φ, θ) or (q, θ)."""
        return self.qpos[:, position_size(self.spatial):]

    @property
    def phi(self) -> np.ndarray:
        """The base angle φ (planar), or the angle the base has turned from the identity
        (spatial) [rad]."""
        return base_angle(self.spatial, self.x)

    @property
    def plan_phi(self) -> np.ndarray:
        """:attr:`phi` of the planner's motion."""
        return base_angle(self.spatial, self.plan_x)

    @property
    def theta(self) -> np.ndarray:
        return self.x[:, orientation_size(self.spatial):]

    @property
    def orientation_deviation(self) -> np.ndarray:
        """How far MuJoCo's base orientation is from the planner's (K,) [rad]: |Δφ|, or the
        angle of the rotation between the two."""
        return orientation_deviation(self.spatial, self.x, self.plan_x)

    def metrics(self) -> dict:
        """Agreement with the planner and momentum audit (all non-negative numbers); for a
        spatial robot the "phi" errors are angles of rotation between base orientations."""
        phi_dev = self.orientation_deviation
        ee_dev = np.linalg.norm(self.ee_base - self.plan_ee, axis=1)
        width = self.linear_momentum.shape[1]
        p_target = self.options.linear_momentum[:width]
        L_dev = np.abs(self.angular_momentum - self.a3)
        first = orientation_size(self.spatial)
        return {
            "inverse": self.inverse,
            "phi_error": float(phi_dev[-1]),
            "max_phi_deviation": float(phi_dev.max()),
            "ee_error": float(ee_dev[-1]),
            "max_ee_deviation": float(ee_dev.max()),
            "joint_tracking_error": float(np.abs(self.theta - self.plan_x[:, first:]).max()),
            "angular_momentum_drift": float(
                (np.linalg.norm(L_dev, axis=1) if L_dev.ndim == 2 else L_dev).max()),
            "linear_momentum_drift": float(
                np.linalg.norm(self.linear_momentum - p_target, axis=1).max()),
            "timestep": self.options.timestep,
            "integrator": self.options.integrator,
            "wall_time": self.wall_time,
            **self.target_errors(),
        }

    def target_errors(self) -> dict:
        """How far MuJoCo's robot ends from the target y_d: in base orientation (|φ(T) − φ_d|,
        or the angle between q(T) and the target's) and ‖ee(T) − ee_d‖ (empty without a
        target)."""
        if self.target is None:
            return {}
        ee_d = ee_part(self.spatial, self.target)
        return {"target_phi_error": orientation_to_target(self.spatial, self.x[-1], self.target),
                "target_ee_error": float(np.linalg.norm(self.ee_base[-1] - ee_d))}

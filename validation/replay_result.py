"""A recorded MuJoCo replay of one plan, and how it compares with the planner and the target."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .replay_options import ReplayOptions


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

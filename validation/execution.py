"""A plan executed on the mismatched plant, open loop and with shrinking-horizon replanning.

The plant (:mod:`gljmpa.validation.plant`) is simulated by MuJoCo (RK4, ``timestep``); a digital
controller runs every ``control_period`` (1 kHz) and holds its torques in between. It knows
only the nominal model the planner has, never the plant's:

    τ = τ_ff(t) + H (k_p (θ_d − θ_m) + k_d (θ'_d − θ'_m)),

τ_ff the torques that make the *nominal* robot follow the plan (its inverse dynamics along the
planned motion, :func:`~gljmpa.validation.feedforward.arm_torques`, on a grid of
``reference_dt`` and a cubic spline between), H the nominal arm's free-floating inertia (the PD
acts in the arm's own inertia, as in the replays), θ_m, θ'_m the measured joint angles and
rates (with the plant's noise). H is evaluated every 10 ms at the measured configuration: a
long arm's inertia changes several-fold as it unfolds, and gains fixed at the start that are
stiff where it is heavy are unstable where it is light (the SSRMS-type arm diverged so). The
gains are stiff, ω = 100 rad/s critically damped: the base's turn depends on the path the joints
take (the system is nonholonomic), so the joint tracking error, which the nominal feedforward
leaves at about Δτ/(H k_p), goes straight into the base angle; with the replays' k_p = 100 it
was 2e-2 rad and dominated the closed loop's final error.

Within the motors' limits (docs/conventions.md §19): the arm's angles θ_m are the Kalman
estimate from the measured angles and rates (:mod:`gljmpa.validation.joint_estimator`); on a
robot with limited motors the gains are lowered, k_p r² and k_d r, so that the sensors' noise
cannot saturate them, and a command beyond a limit has its feedback scaled, direction kept,
rather than each motor clipped (:mod:`gljmpa.validation.torque_budget`).

- **Open loop** follows the plan made before the run to the end.
- **Closed loop** replans every ``replan_period`` seconds, t = 0 included
  (:mod:`gljmpa.validation.replanning`): from the measured state over [t, T], warm-started from
  the current plan, with the plant's momentum law learnt from the motion so far: model (17)'s
  coefficients for the SRC (:mod:`gljmpa.validation.identification`), the identifiable
  combinations of the inertial parameters and momentum for any MJCF robot
  (:mod:`gljmpa.validation.tree_identification`), the nominal model until they are determined.
  A replan on the learnt model can fail where the nominal one would not (the learnt model asks
  for a larger correction, and the planner may find it singular or doubt its sweep). One such
  failure keeps the plan in charge, as any rejected replan does; from the
  :data:`FALLBACK_AFTER`-th in a row on, the replan is made again on the nominal model, so a
  run whose learnt model cannot be planned on still replans (its status says both; its time
  is both). Falling back at the first failure was tried: on SPOT it put nominal plans in
  charge between learnt ones, and the end effector ended 2–13 mm off instead of 0.07 mm.
  (Two estimates of the momentum alone were tried on issue 14's plant and dropped, both worse
  than the nominal value: the momentum of the measured velocities on the nominal model, and the
  one that explains the base's last turn. The momentum is a small difference of large terms,
  which the mass errors shift.) The new plan's motion then is the reference. The last replan is the
  last one with at least ``min_horizon`` left (default one replanning period): over a shorter
  horizon the same correction needs controls growing like 1/τ², and the tail of the basis is
  nearly degenerate there (its functions look alike over a short window). A replan that fails,
  does not improve, whose feedforward needs more than the plant's torque limit, or whose rates
  the motors would take more than a tenth of the horizon left to reach (``switch too slow``,
  :mod:`gljmpa.validation.torque_budget`) leaves the current plan in charge; the run goes on.
  An applied replan's plan takes over linearly in
  ``blend_time``, so the command does not step (docs/conventions.md §15). Replans plan with
  the problem's constraints (joint, rate and torque limits, clearance: the robot's).
- **Latency.** A replan takes time to compute; with ``replan_latency`` it is applied only
  after that time has passed in simulated time: a number of seconds, or ``"measured"``, the
  replan's own wall time (planning and its feedforward; not reproducible from run to run, as
  any wall time). Its plan starts at the instant it was planned from, and takes over at the
  first control instant at or after t + latency; until then the controller holds the plan in
  charge, and a replanning instant that comes while one is pending is skipped (the computer
  is busy). A replan that would arrive after T is not applied (status ``too late``). The
  default, 0, applies it at once, as if it took no time.

The result records, every ``record_interval``, the plant's true output y (base orientation, end
effector in the base frame) and the reference's, the commanded torque and the applied one
(MuJoCo's ``actuator_force``: the commanded one clipped to the limit), the plant's momentum
about its centre of mass (MuJoCo's, ``mj_subtreeVel``) and the errors to the target; at T the
final errors against y_d. Over every control period: how long the commanded torque exceeded
the limit and its peak (``saturation``); with learning, how well the learnt momentum law fits
(``identification``). A simulation MuJoCo finds unstable stops the run with status
``diverged`` and no final errors (nan), never a result computed from NaN.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from gljmpa.models import MJCFRobot

from .base_state import (
    angular_momentum_of,
    assumed_momentum,
    ee_part,
    joint_dofs,
    joint_qpos,
    orientation_size,
    orientation_to_target,
    qpos_of_states,
)
from .controller import actuator_indices, motor_limits
from .estimators import check_estimator
from .fast_replay import arm_inertia
from .feedforward import arm_torques
from .identification import MomentumIdentifier, supports
from .joint_estimator import JointEstimator, settled_sigma
from .momentum import initial_velocities, momentum_vectors
from .plant import Perturbation, build_plant
from .reference import reference_motion
from .replanning import LEARNT_FAILED, Replan, replan, warm_up
from .torque_budget import CATCH_UP_SHARE, feedback_scale, gain_scale, switch_time
from .tree_identification import IDENTIFY_PERIOD, TreeIdentifier

__all__ = ["MEASURED", "ExecuteOptions", "Execution", "execute"]

#: Consecutive failed replans on the learnt model after which the nominal model's is made.
FALLBACK_AFTER = 2
#: ``replan_latency`` of a replan applied after its own wall time.
MEASURED = "measured"


def _multiple(value: float, unit: float) -> bool:
    count = round(value / unit)
    return count >= 1 and math.isclose(count * unit, value, rel_tol=1e-9, abs_tol=1e-12)


@dataclass(frozen=True)
class ExecuteOptions:
    """How a plan is executed (module docstring); times in seconds."""

    timestep: float = 0.001  # MuJoCo's step
    control_period: float = 0.001  # the controller's period (1 kHz), a whole number of steps
    reference_dt: float = 0.05  # grid of the reference and its feedforward torques
    record_interval: float = 0.02  # recording period, a whole number of control periods
    kp: float = 10_000.0  # joint PD gains [1/s²], [1/s], in the arm's inertia: ω = 100 rad/s,
    kd: float = 200.0  # critically damped (module docstring: why this stiff)
    replan_period: float = 1.0  # Δt of the closed loop
    min_horizon: float | None = None  # no replan with less left (default: replan_period)
    gamma: float = 1.0  # γ of the replans (module docstring of gljmpa.validation.replanning)
    tol: float = 1e-6  # their ‖e‖ tolerance
    iterations: int = 5  # their iteration cap
    identify: bool = True  # learn the momentum law from the motion (model (17)'s, any tree's)
    linear_momentum: tuple = (0.0, 0.0, 0.0)  # the plant's p [kg m/s]
    blend_time: float = 0.05  # [s] a replan's plan takes over linearly in this time
    # (docs/conventions.md §15); 0: at once
    replan_latency: float | str = 0.0  # [s] a replan applied this long after its instant, or
    # "measured": after its own wall time (module docstring); 0: at once
    estimator: str = "plain"  # the tree identification's least squares (estimators.py)

    def __post_init__(self) -> None:
        for name in ("timestep", "control_period", "reference_dt", "record_interval",
                     "replan_period", "gamma", "tol"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if isinstance(self.blend_time, bool) or not isinstance(self.blend_time, int | float) or (
                not (math.isfinite(self.blend_time) and 0 <= self.blend_time
                     <= self.replan_period)):
            raise ValueError(f"blend_time must lie in [0, replan_period] s, got "
                             f"{self.blend_time!r}")
        if self.gamma > 1:
            raise ValueError(f"gamma must lie in (0, 1], got {self.gamma:g}")
        latency = self.replan_latency
        if latency != MEASURED and (isinstance(latency, bool) or not isinstance(
                latency, int | float) or not (math.isfinite(latency) and latency >= 0)):
            raise ValueError(f"replan_latency must be {MEASURED!r} or a finite number of "
                             f"seconds >= 0, got {latency!r}")
        if self.min_horizon is not None and not (math.isfinite(self.min_horizon)
                                                 and self.min_horizon > 0):
            raise ValueError(f"min_horizon must be > 0 s, got {self.min_horizon!r}")
        check_estimator(self.estimator)
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, int) or (
                self.iterations < 0):
            raise ValueError(f"iterations must be an integer >= 0, got {self.iterations!r}")
        if not _multiple(self.control_period, self.timestep):
            raise ValueError(f"control_period {self.control_period:g} s is not a whole number of "
                             f"MuJoCo steps of {self.timestep:g} s")
        if not _multiple(self.record_interval, self.control_period):
            raise ValueError(f"record_interval {self.record_interval:g} s is not a whole number "
                             f"of control periods of {self.control_period:g} s")

    def check(self, T: float) -> None:
        """ValueError unless the horizon T and the replanning period fit together."""
        if self.replan_period > T * (1 + 1e-12):
            raise ValueError(f"the replanning period {self.replan_period:g} s exceeds the "
                             f"horizon T = {T:g} s")
        if not _multiple(T, self.replan_period):
            raise ValueError(f"the replanning period {self.replan_period:g} s does not divide the "
                             f"horizon T = {T:g} s")
        if self.replan_latency != MEASURED and self.replan_latency >= T:
            raise ValueError(f"the replan latency {self.replan_latency:g} s is not shorter than "
                             f"the horizon T = {T:g} s: no replan would ever be applied")
        for name in ("control_period", "reference_dt", "record_interval"):
            unit = getattr(self, name)
            if not _multiple(self.replan_period, unit):
                raise ValueError(f"{name} {unit:g} s does not divide the replanning period "
                                 f"{self.replan_period:g} s")

    @property
    def horizon_floor(self) -> float:
        return self.replan_period if self.min_horizon is None else self.min_horizon

    def to_dict(self) -> dict:
        return {**asdict(self), "linear_momentum": list(self.linear_momentum)}


@dataclass(frozen=True)
class Execution:
    """One run on the plant. Series are time-major, recorded every ``record_interval``."""

    closed_loop: bool
    t: np.ndarray  # (K,)
    y: np.ndarray  # (K, r): the plant's output
    y_ref: np.ndarray  # (K, r): the reference's (the plan in charge)
    torque: np.ndarray  # (K, n_arm): the commanded torque
    angular_momentum: np.ndarray  # (K, 3): the plant's, about its centre of mass
    ee_error: float  # ‖end effector − target‖ at T [m]
    phi_error: float  # base orientation's distance to the target's at T [rad]
    replans: list[Replan] = field(default_factory=list)
    plant_momentum: tuple = ()  # what the plant carried (a3, or L)
    payload_mass: float = 0.0  # [kg]
    t_errors: np.ndarray | None = None  # (K, 2): end-effector and base errors to y_d over t
    x: np.ndarray | None = None  # (K, n): the plant's reduced state
    qpos: np.ndarray | None = None  # (K, base then arm joints): the plant's joint positions
    plant_model: object = None  # the plant's mujoco.MjModel (for videos)
    status: str = "ok"  # "ok", or "diverged" (MuJoCo's simulation blew up; errors are nan)
    message: str = ""  # what happened, when not ok
    applied_torque: np.ndarray | None = None  # (K, n_arm): MuJoCo's actuator_force
    saturation: dict = field(default_factory=dict)  # the torque limit and how it was met
    identification: dict | None = None  # the learnt law's fit (MomentumIdentifier.fit)
    skipped_replans: int = 0  # replanning instants that came while a replan was pending
    joint_audit: dict = field(default_factory=dict)  # the plant's joints against the problem's
    # joint ranges and rate limits (joint_margin [rad], rate_ratio; None: no such limit)



def _output(model, data, robot, base_id: int, site_id: int, x: np.ndarray, system) -> np.ndarray:
    """The plant's true output (orientation, end effector in the base's body frame)."""
    R = data.xmat[base_id].reshape(3, 3)
    e = R.T @ (data.site_xpos[site_id] - data.xpos[base_id])
    y = np.array(system.k(x), dtype=float)  # the orientation part from the true state
    y[-3 if robot.spatial else -2:] = e if robot.spatial else e[:2]
    return y


class _Reference:
    """The plan in charge, as splines on its grid: θ_d, θ'_d and τ_ff from ``start``."""

    def __init__(self, nominal, robot, problem, lam, start: float, dt: float, momentum: tuple,
                 p: np.ndarray):
        motion = reference_motion(problem, lam, dt)
        torque = arm_torques(nominal, robot, motion, p,
                             angular_momentum_of(robot.spatial, momentum))
        first = orientation_size(robot.spatial)
        stacked = np.hstack([motion.x[:, first:], motion.xdot[:, first:], torque, motion.y])
        self.n = motion.x.shape[1] - first
        self.peaks = np.max(np.abs(torque), axis=0) if torque.size else np.zeros(0)  # per joint
        self.peak = float(np.max(self.peaks, initial=0.0))  # max |τ_ff| [N m]
        self.x = motion.x  # the planned states on the grid
        self.rate_peaks = np.max(np.abs(motion.xdot[:, first:]), axis=0)  # max |θ'_d| per joint
        self.start = start
        self.spline = CubicSpline(motion.t + start, stacked, axis=0)

    def at(self, t: float):
        v = self.spline(t)
        n = self.n
        return v[:n], v[n:2 * n], v[2 * n:3 * n], v[3 * n:]


class _Blend:
    """Two references mixed with a fixed weight w: (1 − w) old + w new (θ_d, θ'_d, τ_ff, y);
    the command is affine in them, so this is the blended command (docs/conventions.md §15)."""

    def __init__(self, old, new, w: float):
        self.old, self.new, self.w = old, new, float(w)

    def at(self, t: float):
        return tuple((1.0 - self.w) * a + self.w * b
                     for a, b in zip(self.old.at(t), self.new.at(t), strict=True))


def _joint_limits(problem, robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per arm joint: the problem's range (lo, hi) and rate limit [rad, rad/s]; ±inf where it
    has none. The rate limit bounds the joint's rate θ' (the plant's, audited)."""
    n = len(robot.arm_joints)
    lo, hi, rate = np.full(n, -math.inf), np.full(n, math.inf), np.full(n, math.inf)
    c = problem.constraints
    if c is not None:
        first = orientation_size(robot.spatial)
        for i, low, high in zip(c.state_index, c.state_lo, c.state_hi, strict=True):
            if i >= first:  # an arm joint's angle
                lo[i - first], hi[i - first] = low, high
        for i, limit in zip(c.input_index, c.input_limit, strict=True):
            rate[i] = limit
    return lo, hi, rate


def execute(problem, lam: np.ndarray, inverse: str, perturbation: Perturbation, seed: int,
            options: ExecuteOptions | None = None, *, closed_loop: bool) -> Execution:
    """Run the plan λ of ``problem`` (a robot model's) on the plant of ``perturbation`` drawn
    with ``seed`` (module docstring).

    Raises
    ------
    ValueError
        Options that do not fit the horizon, a problem of no robot model, a plant MuJoCo
        rejects. A replan that fails does not raise (it is recorded).
    """
    # MuJoCo's warnings (an unstable simulation) are the run's status, not a log file in the
    # current folder and lines on stderr
    caught: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(caught.append)
    try:
        return _execute(problem, lam, inverse, perturbation, seed, options, closed_loop, caught)
    finally:
        mujoco.set_mju_user_warning(previous)


def _execute(problem, lam, inverse, perturbation, seed, options, closed_loop: bool,
             caught: list[str]) -> Execution:
    from .replay import robot_of

    options = options or ExecuteOptions()
    options.check(problem.T)
    robot = robot_of(problem)
    lam = np.asarray(lam, dtype=float)
    rng_plant = np.random.default_rng([int(seed), 0])
    rng_noise = np.random.default_rng([int(seed), 1])
    plant = build_plant(robot, perturbation, rng_plant, target=problem.y_d,
                        timestep=options.timestep)
    model = plant.model
    nominal = robot.mujoco_model(target=problem.y_d, timestep=options.timestep)
    data = mujoco.MjData(model)
    base_dofs = joint_dofs(model, robot.base_joints)
    arm_dofs = joint_dofs(model, robot.arm_joints)
    base_qpos = joint_qpos(model, robot.base_joints)
    arm_qpos = joint_qpos(model, robot.arm_joints)
    motors = actuator_indices(model, robot.arm_joints)
    base_id = int(model.body(robot.base_body).id)
    site_id = int(model.site(robot.ee_site).id)
    p = np.asarray(options.linear_momentum, dtype=float)
    assumed = tuple(float(v) for v in np.atleast_1d(assumed_momentum(robot)))
    reference = _Reference(nominal, robot, problem, lam, 0.0, options.reference_dt, assumed, p)
    qpos0 = qpos_of_states(model, robot, problem.x0[None, :])[0]
    data.qpos[:] = qpos0
    theta_rate0 = reference.at(0.0)[1]
    data.qvel[:] = initial_velocities(model, robot, qpos0, theta_rate0, p,
                                      angular_momentum_of(robot.spatial, plant.momentum))
    pert = perturbation
    substeps = round(options.control_period / options.timestep)
    inertia_every = max(1, round(0.01 / options.control_period))  # H every 10 ms
    scratch = mujoco.MjData(nominal)
    lo, hi, rate_limit = _joint_limits(problem, robot)
    ranged = bool(np.any(np.isfinite(lo) | np.isfinite(hi)))  # what the joint audit watches
    rated = bool(np.any(np.isfinite(rate_limit)))
    joint_margin, rate_ratio = math.inf, 0.0  # over the run, of the plant's true joints

    def inertia_at(qpos: np.ndarray) -> np.ndarray:
        return arm_inertia(nominal, robot, qpos, scratch)

    H = inertia_at(qpos0)  # the nominal model has the plant's joints (the payload has none)

    controls = round(problem.T / options.control_period)
    every = round(options.record_interval / options.control_period)
    replan_every = round(options.replan_period / options.control_period)
    system = robot.system
    current, current_start, current_lam = problem, 0.0, lam
    replans: list[Replan] = []
    identifier = None
    if closed_loop and options.identify and supports(system):  # model (17)
        identifier = MomentumIdentifier(system, angle_noise=pert.angle_noise,
                                        rate_noise=pert.rate_noise)
    elif closed_loop and options.identify and isinstance(robot, MJCFRobot):  # any tree
        identifier = TreeIdentifier(robot, nominal, angle_noise=pert.angle_noise,
                                    rate_noise=pert.rate_noise, estimator=options.estimator)
    identify_every = max(1, round(IDENTIFY_PERIOD / options.control_period))
    if isinstance(identifier, TreeIdentifier):  # its learnt models' kernels compiled before
        warm_up(identifier.robot.system_with(system.params), problem, lam, inverse)  # t = 0
    initial_peak, initial_peaks = reference.peak, reference.peaks

    def _reduced_rate(qvel: np.ndarray) -> np.ndarray:
        return np.concatenate([qvel[base_dofs[2:3]], qvel[arm_dofs]])
    rows_t, rows_y, rows_ref, rows_tau, rows_L, rows_orientation = [], [], [], [], [], []
    rows_applied: list[np.ndarray] = []
    rows_qpos: list[np.ndarray] = []
    rows_x: list[np.ndarray] = []
    order = joint_qpos(model, (*robot.base_joints, *robot.arm_joints))

    def measured() -> tuple[np.ndarray, np.ndarray]:
        qpos, qvel = data.qpos.copy(), data.qvel.copy()
        if pert.angle_noise > 0:
            if robot.spatial:
                q = qpos[base_qpos[3:7]]
                w = rng_noise.normal(scale=pert.angle_noise, size=3)
                dq = np.array([1.0, *(0.5 * w)])
                q = np.array([q[0] * dq[0] - q[1:] @ dq[1:],
                              *(q[0] * dq[1:] + dq[0] * q[1:] + np.cross(q[1:], dq[1:]))])
                qpos[base_qpos[3:7]] = q / np.linalg.norm(q)
            else:
                qpos[base_qpos[2]] += rng_noise.normal(scale=pert.angle_noise)
            qpos[arm_qpos] += rng_noise.normal(scale=pert.angle_noise, size=arm_qpos.size)
        if pert.rate_noise > 0:
            rotational = base_dofs[3:] if robot.spatial else base_dofs[2:]
            qvel[rotational] += rng_noise.normal(scale=pert.rate_noise, size=rotational.size)
            qvel[arm_dofs] += rng_noise.normal(scale=pert.rate_noise, size=arm_dofs.size)
        return qpos, qvel

    def reduced_state(qpos: np.ndarray) -> np.ndarray:
        if robot.spatial:
            return np.concatenate([qpos[base_qpos[3:7]], qpos[arm_qpos]])
        return np.concatenate([qpos[base_qpos[2:3]], qpos[arm_qpos]])

    def record(t: float, tau: np.ndarray) -> None:
        rows_L.append(momentum_vectors(model, data)[1])  # mj_forward: the kinematics too
        rows_applied.append(data.actuator_force[motors].copy())  # MuJoCo's, from data.ctrl
        x = reduced_state(data.qpos)
        rows_t.append(t)
        rows_x.append(x)
        rows_y.append(_output(model, data, robot, base_id, site_id, x, system))
        rows_ref.append(reference.at(t)[3])
        rows_tau.append(tau.copy())
        rows_orientation.append(orientation_to_target(robot.spatial, x, problem.y_d))
        rows_qpos.append(data.qpos[order].copy())

    # every motor's limit: the perturbation's, and what the plant's MJCF declares (MuJoCo
    # clamps to both; inf: none)
    limits = np.minimum(np.inf if pert.torque_limit is None else pert.torque_limit,
                        motor_limits(robot, model))
    limit = float(np.min(limits)) if np.any(np.isfinite(limits)) else None  # the tightest
    # gains the sensors' noise cannot saturate (gljmpa.validation.torque_budget)
    r = 1.0
    if limit is not None and (pert.angle_noise > 0 or pert.rate_noise > 0):
        planned = qpos_of_states(nominal, robot, reference.x)
        norms = np.max([np.linalg.norm(inertia_at(q), axis=1) for q in planned], axis=0)
        r = gain_scale(norms, limits, initial_peaks, options.kp, options.kd,
                       settled_sigma(pert.angle_noise, pert.rate_noise, options.control_period),
                       pert.rate_noise)
    kp, kd = options.kp * r * r, options.kd * r
    estimator = JointEstimator(pert.angle_noise, pert.rate_noise, options.control_period)
    # the plant's joint friction at the plan's peak rates, in each motor's limit (an audit of
    # the plant, never read by the controller): above 1 no controller within the limits follows
    friction = (pert.viscous * reference.rate_peaks + pert.coulomb) / limits
    # the weight's step per control period, Δt_c / T_b (docs/conventions.md §15)
    dw = options.control_period / options.blend_time if options.blend_time > 0 else math.inf
    blend_from, w, switching = None, 1.0, None  # the command blended out, its weight, replan

    def command(ref, t: float, qpos_m: np.ndarray, qvel_m: np.ndarray):
        """(τ_ff, τ_fb) of the reference ``ref``."""
        theta_d, rate_d, tau_ff, _ = ref.at(t)
        return tau_ff, H @ (kp * (theta_d - qpos_m[arm_qpos]) + kd * (rate_d - qvel_m[arm_dofs]))

    tau = np.zeros(len(robot.arm_joints))
    saturated_steps, scaled_steps, peak_commanded, peak_applied = 0, 0, 0.0, 0.0
    status, message = "ok", ""
    pending = None  # a replan computed, not yet applied: (control index, its record's index,
    # tail problem, λ, its reference) (module docstring: latency)
    skipped = 0  # replanning instants skipped while a replan was pending
    learnt_failures = 0  # consecutive replans on the learnt model that failed

    def catch_up(fresh, t_s: float) -> float:
        """[s] the motors need at their limits to bring the joints from the plan in charge's
        rates to ``fresh``'s at t_s (0 without limits; docs/conventions.md §19)."""
        if limit is None:
            return 0.0
        _, rate_new, ff_new, _ = fresh.at(t_s)
        return switch_time(H, rate_new - reference.at(t_s)[1], ff_new, limits)

    def replan_at(k: int, t: float, x_m: np.ndarray):
        """Replan from x_m at t; the replan to apply (a ``pending`` tuple), or None."""
        started = time.perf_counter()
        momentum, model_now = assumed, system
        if identifier is not None:
            model_now = identifier.learnt_system()
            momentum = identifier.momentum_of(model_now)
        record_, tail, new_lam = replan(model_now, current, current_start, t, x_m, momentum,
                                        current_lam, inverse, gamma=options.gamma,
                                        tol=options.tol, iterations=options.iterations)
        record_ = dataclasses.replace(record_, learnt=model_now is not system)
        nonlocal learnt_failures
        failed = tail is None and model_now is not system
        learnt_failures = learnt_failures + 1 if failed else 0
        if failed and learnt_failures >= FALLBACK_AFTER:
            # the learnt model's replans keep failing (a larger correction: singular,
            # inaccurate), and the plan in charge grows stale: the nominal model's replan, as
            # a run without learning would have made
            momentum = assumed
            again, tail, new_lam = replan(system, current, current_start, t, x_m, momentum,
                                          current_lam, inverse, gamma=options.gamma,
                                          tol=options.tol, iterations=options.iterations)
            record_ = dataclasses.replace(
                again, seconds=record_.seconds + again.seconds,
                iterations=record_.iterations + again.iterations,
                sweeps=record_.sweeps + again.sweeps,
                status=f"{again.status} {LEARNT_FAILED} {record_.status})")
        out = None
        if tail is not None:
            fresh = _Reference(nominal, robot, tail, new_lam, t, options.reference_dt,
                               momentum, p)
            record_ = dataclasses.replace(record_, peak_feedforward=fresh.peak)
            latency = (time.perf_counter() - started if options.replan_latency == MEASURED
                       else float(options.replan_latency))
            due = k + math.ceil(latency / options.control_period - 1e-9)
            t_due = due * options.control_period
            slow = catch_up(fresh, t_due) if due < controls else 0.0
            if np.any(fresh.peaks > limits):
                # not applied: its motion needs more than the motors give (§15)
                record_ = dataclasses.replace(record_, status="over the torque limit",
                                              accepted=False, step=0.0)
            elif slow > CATCH_UP_SHARE * (problem.T - t_due):
                # the motors would take too much of what is left to reach its rates (§19)
                record_ = dataclasses.replace(record_, status="switch too slow",
                                              accepted=False, step=0.0, switch_time=slow)
            elif due >= controls:  # it would arrive after T
                record_ = dataclasses.replace(record_, status="too late", accepted=False,
                                              step=0.0, latency=latency)
            else:
                record_ = dataclasses.replace(record_, latency=latency, applied_t=t_due,
                                              switch_time=slow)
                out = (due, len(replans), tail, new_lam, fresh)
        replans.append(record_)
        return out

    def take_over(due) -> None:
        """The pending replan ``due`` becomes the plan in charge, blended in (§15)."""
        nonlocal current, current_start, current_lam, reference, blend_from, w, switching
        _, switching, current, current_lam, fresh = due
        current_start = replans[switching].t  # its plan starts where it was planned from
        blend_from = reference if blend_from is None else _Blend(blend_from, reference, w)
        reference, w = fresh, 0.0

    for k in range(controls):
        t = k * options.control_period
        qpos_m, qvel_m = measured()
        qpos_e = qpos_m.copy()  # the arm's angles estimated from both sensors
        qpos_e[arm_qpos] = estimator.update(qpos_m[arm_qpos], qvel_m[arm_dofs])
        if pending is not None and k >= pending[0]:
            take_over(pending)
            pending = None
        if closed_loop and k % replan_every == 0 and (
                problem.T - t) >= options.horizon_floor * (1 - 1e-9):
            if pending is not None:  # still computing the last one
                skipped += 1
            else:
                pending = replan_at(k, t, reduced_state(qpos_e))
                if pending is not None and pending[0] <= k:  # no latency: at once
                    take_over(pending)
                    pending = None
        if isinstance(identifier, MomentumIdentifier):
            identifier.add(reduced_state(qpos_m), _reduced_rate(qvel_m))
        elif identifier is not None and k % identify_every == 0:
            identifier.add(qpos_m, qvel_m)  # the base's position and velocity too
        if k % inertia_every == 0 and k > 0:  # the gains follow the arm's inertia
            H = inertia_at(qpos_e)
        ff, fb = command(reference, t, qpos_e, qvel_m)
        tau = ff + fb
        if blend_from is not None:  # (§15): τ = τ_old + w (τ_new − τ_old), w += Δt_c / T_b
            ff_old, fb_old = command(blend_from, t, qpos_e, qvel_m)
            tau_old = ff_old + fb_old
            D = float(np.max(np.abs(tau - tau_old)))
            if switching is not None:  # what switching at once would have commanded
                replans[switching] = dataclasses.replace(replans[switching], switch_step=D)
                switching = None
            w = min(1.0, w + dw)
            tau = tau_old + w * (tau - tau_old)
            ff = ff_old + w * (ff - ff_old)
            if w >= 1.0:
                blend_from, w = None, 1.0
        if limit is not None:
            s = feedback_scale(ff, tau - ff, limits)
            if s < 1.0:  # the feedback cut to the motors' limits, its direction kept
                scaled_steps += 1
                tau = ff + s * (tau - ff)
        if np.any(np.abs(tau) > limits * (1 + 1e-12)):
            saturated_steps += 1
        peak_commanded = max(peak_commanded, float(np.max(np.abs(tau))))
        data.ctrl[motors] = tau
        if k % every == 0:
            record(t, tau)
        mujoco.mj_step(model, data, nstep=substeps)
        if not np.all(np.isfinite(data.qpos)) or data.warning[
                mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            status = "diverged"
            said = f" (MuJoCo: {' '.join(caught[0].split())})" if caught else ""
            message = (f"MuJoCo's simulation diverged at t = {t + options.control_period:g} s"
                       f"{said}: no final errors")
            break
        peak_applied = max(peak_applied, float(np.max(np.abs(data.actuator_force[motors]))))
        if ranged:
            theta = data.qpos[arm_qpos]
            joint_margin = min(joint_margin, float(np.min(np.minimum(theta - lo, hi - theta))))
        if rated:
            rate_ratio = max(rate_ratio,
                             float(np.max(np.abs(data.qvel[arm_dofs]) / rate_limit)))
    if status == "ok":
        record(problem.T, tau)
    y = np.array(rows_y)
    errors = np.column_stack([
        np.linalg.norm(ee_part(robot.spatial, y) - ee_part(robot.spatial, problem.y_d), axis=1),
        np.array(rows_orientation)])  # the last row is at T
    final = errors[-1] if status == "ok" else (math.nan, math.nan)
    steps = k + 1
    saturation = {"limit": limit,
                  "limits": [float(v) if math.isfinite(v) else None for v in limits],
                  "plan_over_limit": bool(np.any(initial_peaks > limits)),
                  "seconds": saturated_steps * options.control_period,
                  "scaled_seconds": scaled_steps * options.control_period,
                  "gain_scale": r,
                  "friction_over_limit": float(np.max(friction, initial=0.0)),
                  "fraction": saturated_steps / steps,
                  "peak_commanded": peak_commanded, "peak_applied": peak_applied,
                  "plan_peak_feedforward": initial_peak}
    return Execution(closed_loop=closed_loop, t=np.array(rows_t), y=y, y_ref=np.array(rows_ref),
                     torque=np.array(rows_tau), angular_momentum=np.array(rows_L),
                     ee_error=float(final[0]), phi_error=float(final[1]),
                     replans=replans, plant_momentum=plant.momentum,
                     payload_mass=plant.payload_mass, t_errors=errors, x=np.array(rows_x),
                     qpos=np.array(rows_qpos), plant_model=model, status=status,
                     message=message, applied_torque=np.array(rows_applied),
                     saturation=saturation,
                     identification=identifier.fit() if identifier is not None else None,
                     skipped_replans=skipped,
                     joint_audit={"joint_margin": joint_margin if ranged else None,
                                  "rate_ratio": rate_ratio if rated else None})

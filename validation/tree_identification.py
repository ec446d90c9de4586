"""What a free-floating tree's momentum law is, learnt from the measured motion (any MJCF robot).

No external force acts on a free-floating robot: its linear momentum P and its angular momentum
about the world's origin L_O stay constant. Both are linear in the bodies' **barycentric
parameters** π_b = (m_b, h_b, J_b): the mass, the first moment h_b = m_b s_b (s_b the centre
of mass) and the inertia about the body's origin, six components (xx, yy, zz, xy, xz, yz), all
in the body's frame (Yoshida & Abiko's momentum-based identification). With o_b, R_b the body
frame's origin and rotation, v_b its origin's velocity and ω_b its angular velocity (world
frame), p_b = m_b v_b + ω_b × R_b h_b:

    P   = Σ_b p_b
    L_O = Σ_b o_b × p_b + (R_b h_b) × v_b + R_b J_b R_bᵀ ω_b                          (M)

so every measured instant gives Y(q, q')·π − (P, L_O) = 0: six equations (planar: P_x, P_y,
L_z), linear in the unknowns z = (π, P, L_O). The controller measures the base's position and
velocity as well as its attitude, rate and the joints (a free-flyer's base is tracked, by star
trackers, vision or a motion-capture system); o_b, R_b, v_b, ω_b are the nominal model's
kinematics at those measurements (MuJoCo's ``mj_kinematics`` and ``mj_jacBody``: the plant's
kinematics is the nominal one, only its masses differ).

**Scale.** The equations are homogeneous: (s π, s P, s L_O) fits as well, and changes neither
f nor g of the reduced model (its momentum law A ν = a scales as a whole). The base body's mass
is held at its nominal value, which fixes s.

**What is identifiable.** Some combinations of π never enter (M) (a planar robot's
out-of-plane inertia, a link's mass that only a lumped term feels); which, is the null space of
Y over all configurations and velocities. It is found once per robot from the regressor at
:data:`STRUCTURE_SAMPLES` seeded generic instants, its columns equilibrated: QR with column
pivoting picks r independent parameters π_B (the **base parameters**; r the regressor's rank)
and writes the others' effect through them, Y_D = Y_B K, so that only the combinations
β = π_B + K π_D enter the equations (:meth:`TreeIdentifier.combinations` lists them). β is
found by least squares over every sample so far (a QR factor is kept, not the normal matrix,
whose conditioning is the square), in the singular vectors of the regressor in scaled
combinations. A direction below :data:`SINGULAR_TOL` of the largest is one the motion does not
see (a robot whose centre of mass is at rest hides one combination more than the rank); one
whose standard error σ/s_j (σ from the residual, not below what the noise model leaves) would
move some velocity's momentum column at generic configurations by more than :data:`TRUST` of
the largest column is poorly excited so far; both are held at their nominal values, which
leaves the others unchanged (the directions are orthogonal).

**The learnt model.** Of the parameter vectors with the estimated β, the one nearest the
nominal one (in the equilibrated metric) is taken: the part of the nominal model the motion
cannot see is kept, and since it does not enter (M), it does not change the reduced model
either (a test moves the nominal parameters along the null space and finds the same f and g).
Each body's (m, h, J) becomes its mass, centre of mass and principal inertia about it
(:meth:`Tree.packed`'s rows); the inertia about the centre of mass may come out indefinite (a
point of the unidentifiable set need not be a rigid body, and has the same momentum law), a
mass may not: while one is not positive, the weakest kept direction is held too (up to
:data:`MASS_RETRIES`), then the nominal model stays. The reduced model's momentum is the learnt
angular momentum about the centre of mass, L_O − c × P, c from the learnt parameters at the
last sample (constant: ċ × P = P × P / M = 0); planar: its z part. It runs on the tree-as-data
kernels (:meth:`MJCFRobot.system_with`).

**Errors in variables.** Noise on the measured angles and rates enters the regressor itself,
and plain least squares with noisy regressors is biased: the noise adds E[ΔAᵀ ΔA] to the normal
matrix AᵀA of the rows A = [B | rhs]. With noise, that term is subtracted (corrected least
squares, :meth:`TreeIdentifier._corrected`): it is Σ σ_i² G_iᵀ G_i over the noisy
measurements i (the base's rotation rate and attitude, every joint's rate and angle), G_i the
rows' derivative in i, exact for the rates ((M) is linear in them) and to first order for the
angles, evaluated with the noise model every :data:`NOISE_EVERY` samples. On the SSRMS-type arm
with σ = 1e-4 (the base's 1e-4 rad/s against its 1e-2 rad/s is in every row) plain least
squares learnt a model 1.4–2.8e-2 off the plant's reduced model over 30 s (4 noise draws), the
corrected one 1.1–1.4e-2, the nominal 1.07; on SPOT, where the rows are well conditioned, both
learn to 1e-4, the corrected one 1–3 % worse (the correction's own noise). Replanning SPOT on
the corrected one ended within tolerance on fewer plants than on the plain one: 93 of 105
(corrected alone) and 88 of 100 (the better-predicting of the two) against 97 of 100
(GLJI(AB), the same seeds; paired, p = 0.04). So the estimator is the user's choice
(``estimator``, ``gljmpa execute --estimator``): plain by default, corrected for a robot
whose rows the noise biases (the SSRMS-type arm: 4 of 4 seeded runs within tolerance with it,
seed 0 2.3e-3 rad off without).

**The check.** Before the correction, the learnt g of the SSRMS-type arm was 10 % off where
the nominal one is 2.5 % off, with a residual that the noise explains exactly (χ = 1.0): no
statistic of the fit can tell a biased model. What a replan needs is
the model's prediction of the base's motion, and that can be checked: at each replan both the
learnt and the nominal reduced models are integrated over each of the last
:data:`PREDICTED_SEGMENTS` replanning intervals, from the measured state at its start with the
measured joint rates. The learnt model is used only where its predicted base orientation at
the ends is nearer the measured one than the nominal model's by more than
:data:`CHECK_SIGMAS` √2 σ (what the noise of the two measured orientations compared could do):
the nominal model stays until the motion shows it wrong. (The other way round, the learnt model
unless the nominal one was better by as much, was tried: on the SSRMS-type arm the learnt model
won after 1 s of motion and its replans asked for corrections of 0.7–3.8 where the nominal
model saw 2e-3, and the run ended 3.8e-3 rad off.) :meth:`TreeIdentifier.fit` reports both
errors and how often the learnt model won.

**Fit.** As for model (17) (:mod:`gljmpa.validation.identification`): the residual's RMS
against what the measurement noise alone would leave, χ = (Σ r² / Σ variance)^½. The variance
of a residual is, to first order, σ_r² ‖∂(Yπ)/∂ν_rot‖_F² + σ_θ² ‖∂(Yπ)/∂θ‖_F² (the rates and
angles the noise is on), evaluated with the nominal π every :data:`NOISE_EVERY` samples; a floor
of (1e-5 of the bodies' momenta) stands for the simulation's own error.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import scipy.linalg

from gljmpa.models import floating_kinematics as fk
from gljmpa.models.mjcf_tree import HEADER

from .estimators import ESTIMATORS, check_estimator

__all__ = ["ESTIMATORS", "IDENTIFY_PERIOD", "STRUCTURE_SAMPLES", "TRUST", "TreeIdentifier",
           "regressor"]

#: Generic instants whose regressor decides the identifiable combinations.
STRUCTURE_SAMPLES = 64
#: |R_ii| below this times |R_00| (pivoted QR of the equilibrated regressor): no new combination.
#: Structural zeros are round-off (1e-15 relative); the smallest genuine ones, 1e-6 or more.
RANK_TOL = 1e-9
#: A combination determined to this fraction of its scale is learnt; else held at nominal.
TRUST = 0.01
#: Samples between two evaluations of the noise model of the fit.
NOISE_EVERY = 25
#: Parameters per body: m, h (3), J (xx, yy, zz, xy, xz, yz).
PER_BODY = 10
#: [s] between two samples the executor gives the identifier (a sample costs ~0.1 ms: every
#: control period of 1 ms would double a run's time; the motion's own time scale is seconds).
IDENTIFY_PERIOD = 0.005
#: The rows of (M) a planar robot has: P_x, P_y, L_z.
_PLANAR_ROWS = np.array([0, 1, 5])
#: Singular values of the scaled regressor below this times the largest: directions the
#: motion does not see. A robot whose centre of mass is at rest hides one combination more than
#: the regressor's rank: measured at 3e-13 to 5e-8 of the largest (SPOT, SSRMS, 8 and 20 s of
#: motion, exact measurements), the genuine ones at 4e-4 and above. It is held, and the plant's
#: reduced model with it (the tests compare it with the plant's own).
SINGULAR_TOL = 1e-6
#: Replanning intervals over which the learnt and the nominal models' predictions are compared.
PREDICTED_SEGMENTS = 5
#: σ of the measured angles by which the learnt model must predict better to be used.
CHECK_SIGMAS = 3.0
#: Weakest directions held, one more each time, while a learnt body has no positive mass.
MASS_RETRIES = 3
#: Rows gathered before they are folded into the QR factor.
FOLD_ROWS = 600
#: Samples before any estimate is made.
MIN_SAMPLES = 50
#: Generic configurations at which each velocity's momentum column weighs a combination.
COLUMN_SAMPLES = 8
#: The seed of the generic instants of the structure.
STRUCTURE_SEED = 20260
#: The simulation's own error, relative to the bodies' momenta (the fit's floor).
FLOOR = 1e-5


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]× of each row of v (..., 3) → (..., 3, 3)."""
    out = np.zeros(v.shape + (3,))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def regressor(model, data, bodies: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
              planar: bool, jac: np.ndarray) -> np.ndarray:
    """Y of (M) at (qpos, qvel): rows (P, L_O) (planar: P_x, P_y, L_z), columns each body's
    (m, h, J) in ``bodies``' order, then −I for the unknown (P, L_O) (rows' size). ``data`` and
    ``jac`` (2, 3, nv) are scratch."""
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    nb = len(bodies)
    v, w = np.empty((nb, 3)), np.empty((nb, 3))
    for i, b in enumerate(bodies):
        mujoco.mj_jacBody(model, data, jac[0], jac[1], int(b))
        v[i], w[i] = jac[0] @ qvel, jac[1] @ qvel
    o = data.xpos[bodies]
    R = data.xmat[bodies].reshape(nb, 3, 3)
    W = _skew(w)
    WR = W @ R  # h ↦ ω × R h
    VR = _skew(v) @ R  # h ↦ v × R h
    wb = np.einsum("bji,bj->bi", R, w)  # Rᵀ ω, the body-frame rate
    YJ = np.zeros((nb, 3, 6))  # J ↦ J wb
    YJ[:, 0, 0], YJ[:, 1, 1], YJ[:, 2, 2] = wb[:, 0], wb[:, 1], wb[:, 2]
    YJ[:, 0, 3], YJ[:, 1, 3] = wb[:, 1], wb[:, 0]
    YJ[:, 0, 4], YJ[:, 2, 4] = wb[:, 2], wb[:, 0]
    YJ[:, 1, 5], YJ[:, 2, 5] = wb[:, 2], wb[:, 1]
    blocks = np.zeros((2, nb, 3, PER_BODY))  # (P, L_O) × body × row × its (m, h, J)
    blocks[0, :, :, 0] = v  # (M): P
    blocks[0, :, :, 1:4] = WR
    blocks[1, :, :, 0] = (_skew(o) @ v[:, :, None])[:, :, 0]  # (M): L_O
    blocks[1, :, :, 1:4] = _skew(o) @ WR - VR
    blocks[1, :, :, 4:] = R @ YJ
    Y = np.zeros((6, PER_BODY * nb + 6))
    Y[:, :PER_BODY * nb] = blocks.transpose(0, 2, 1, 3).reshape(6, PER_BODY * nb)
    Y[:, -6:] = -np.eye(6)
    if planar:  # the in-plane rows, and their unknowns P_x, P_y, L_z
        return Y[_PLANAR_ROWS][:, np.r_[:PER_BODY * nb, PER_BODY * nb + _PLANAR_ROWS]]
    return Y


def _barycentric(mass: float, ipos: np.ndarray, iquat: np.ndarray, inertia: np.ndarray
                 ) -> np.ndarray:
    """(m, h, J) of a body from MuJoCo's (mass, ipos, iquat, principal inertia)."""
    Ri = np.empty(9)
    mujoco.mju_quat2Mat(Ri, np.asarray(iquat, dtype=float))
    Ri = Ri.reshape(3, 3)
    Ic = Ri @ np.diag(inertia) @ Ri.T
    s = np.asarray(ipos, dtype=float)
    J = Ic + mass * (s @ s * np.eye(3) - np.outer(s, s))  # parallel axes
    return np.array([mass, *(mass * s), J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])


def _body_row(pi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, bool] | None:
    """(ipos, iquat, principal inertia, mass, whether a rigid body's) of the barycentric
    (m, h, J); None without a positive mass. The inertia about the centre of mass may come out
    indefinite: a point of the unidentifiable set need not be a rigid body, and gives the same
    momentum law all the same (module docstring)."""
    m, h = float(pi[0]), pi[1:4]
    if not (math.isfinite(m) and m > 0):
        return None
    J = np.array([[pi[4], pi[7], pi[8]], [pi[7], pi[5], pi[9]], [pi[8], pi[9], pi[6]]])
    s = h / m
    Ic = J - m * (s @ s * np.eye(3) - np.outer(s, s))
    values, vectors = np.linalg.eigh(Ic)
    a, b, c = values
    rigid = bool(a > 0 and a + b >= c * (1 - 1e-9))
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, vectors.ravel())
    return s, q, values, m, rigid


class TreeIdentifier:
    """Least squares for the identifiable combinations of a free-floating tree's inertial
    parameters and momentum, from measured motion (module docstring).

    Parameters
    ----------
    robot : the nominal :class:`~gljmpa.models.MJCFRobot`
    model : its compiled MuJoCo model (the nominal one the controller has)
    angle_noise, rate_noise : σ of the measured angles [rad] and rates [rad/s]
    estimator : "plain" or "corrected" least squares for the learnt model (ESTIMATORS)
    """

    def __init__(self, robot, model, *, angle_noise: float = 0.0, rate_noise: float = 0.0,
                 estimator: str = "plain"):
        check_estimator(estimator)
        self.robot, self.model = robot, model
        self.system = robot.system
        self.planar = robot.tree.kind == "planar"
        self.angle_noise, self.rate_noise = float(angle_noise), float(rate_noise)
        self.data = mujoco.MjData(model)
        self.jac = np.zeros((2, 3, model.nv))
        rows = robot.tree.body_rows
        nb = len(rows)
        self.bodies = np.arange(1, nb + 1)  # the tree's rows are MuJoCo's bodies 1 … nb
        self.pi_nominal = np.concatenate([_barycentric(r[15], r[8:11], r[11:15], r[16:19])
                                          for r in rows])
        self.n_pi = self.pi_nominal.size
        self.n_momentum = 3 if self.planar else 6
        self.fixed = PER_BODY * (int(model.body(robot.base_body).id) - 1)  # the scale
        self.names = [f"{kind}[{robot.tree.body_names[b]}]" for b in range(nb)
                      for kind in ("m", "h_x", "h_y", "h_z", "J_xx", "J_yy", "J_zz", "J_xy",
                                   "J_xz", "J_yz")]
        self.names += ["P_x", "P_y", "L_z"] if self.planar else [
            "P_x", "P_y", "P_z", "L_x", "L_y", "L_z"]
        self.angles = self._angle_coordinates()
        self._structure()
        r = self.rank
        self.R = np.zeros((0, r + 1))  # R of the QR of every row [B | rhs] so far
        self.pending: list[np.ndarray] = []  # rows not yet folded into R
        self.rows, self.samples = 0, 0
        self.noise_var, self.noise_n, self.size2 = 0.0, 0, 0.0
        # Σ over the noise model's samples of E[ΔAᵀ ΔA], ΔA the noise's part of the rows
        # [B | rhs] (the errors-in-variables correction, _estimate; kept for the corrected
        # estimator only)
        self.correction = np.zeros((r + 1, r + 1))
        self.corrected = estimator == "corrected"  # the learnt model's least squares
        self.last: np.ndarray | None = None  # the last sample's qpos
        self.extra_held = 0  # directions held for the learnt masses' sake (learnt_params)
        self.track: list[tuple[np.ndarray, np.ndarray]] = []  # (x, u) of every sample
        self.marks: list[int] = []  # the samples at which a replan asked for the model
        self.predictions: list[tuple[float, float]] = []  # (learnt, nominal) at each ask
        self.track_dt = IDENTIFY_PERIOD  # the samples' spacing [s] (the executor's)

    # ---- structure -------------------------------------------------------------------------
    def _rows(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        return regressor(self.model, self.data, self.bodies, qpos, qvel, self.planar, self.jac)

    def _structure(self) -> None:
        """The base parameters and K from seeded generic instants (module docstring)."""
        model = self.model
        rng = np.random.default_rng(STRUCTURE_SEED)
        stacked = [self._rows(self._random_qpos(rng), rng.normal(size=model.nv))
                   for _ in range(STRUCTURE_SAMPLES)]
        Phi = np.vstack(stacked)
        unknown = np.delete(np.arange(Phi.shape[1]), self.fixed)
        A = Phi[:, unknown]
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0  # a parameter that never enters (M)
        _, Rq, piv = scipy.linalg.qr(A / scale, mode="economic", pivoting=True)
        d = np.abs(np.diag(Rq))
        r = int(np.sum(d > RANK_TOL * d[0]))
        self.unknown, self.scale = unknown, scale  # the unknowns' columns, their scales
        self.base, self.dependent = piv[:r], piv[r:]
        self.K = scipy.linalg.solve_triangular(Rq[:r, :r], Rq[:r, r:])  # Y_D = Y_B K
        zeta = self._z_nominal()[unknown] * scale  # the unknowns of the equilibrated columns
        self.beta_nominal = zeta[self.base] + self.K @ zeta[self.dependent]
        self.beta_scale = np.array([self._kind_scale(int(unknown[i])) * scale[i]
                                    for i in self.base])
        # each velocity's momentum column at generic configurations, in β, and its RMS size:
        # what a combination's uncertainty is weighed against (_estimate)
        columns = [[] for _ in range(model.nv)]
        for _ in range(COLUMN_SAMPLES):
            qpos = self._random_qpos(rng)
            for k in range(model.nv):
                e = np.zeros(model.nv)
                e[k] = 1.0
                columns[k].append(self._rows(qpos, e))
        self.columns = [np.vstack(c)[:, unknown[self.base]] / scale[self.base] for c in columns]
        self.column_size = max(float(np.sqrt(np.mean((np.vstack(c)[:, :self.n_pi]
                                                      @ self.pi_nominal) ** 2)))
                               for c in columns)  # the largest column's RMS
        self.inertial = unknown[self.base] < self.n_pi  # the combinations led by a π

    def _random_qpos(self, rng) -> np.ndarray:
        """A generic configuration: the base anywhere, any attitude, every hinge anywhere."""
        model = self.model
        qpos = model.qpos0.copy()
        for j in range(model.njnt):
            a = int(model.jnt_qposadr[j])
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                qpos[a:a + 3] = rng.normal(size=3)
                q = rng.normal(size=4)
                qpos[a + 3:a + 7] = q / np.linalg.norm(q)
            elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                qpos[a] = rng.uniform(-math.pi, math.pi)
            else:
                qpos[a] = rng.normal()
        return qpos

    def _z_nominal(self) -> np.ndarray:
        """All parameters' nominal values, the momentum 0 (it is always identifiable)."""
        return np.concatenate([self.pi_nominal, np.zeros(self.n_momentum)])

    def _kind_scale(self, column: int) -> float:
        """The magnitude a parameter of ``column``'s kind has in this robot: its body's mass,
        × the robot's size ℓ (its reach) for a first moment, × ℓ² for an inertia; inf for
        the momentum (its standard error is not held against it)."""
        if column >= self.n_pi:
            return math.inf
        body, kind = divmod(column, PER_BODY)
        mass = float(self.pi_nominal[PER_BODY * body])
        size = max(float(self.robot.reach.outer), 1e-3)
        return mass * (1.0 if kind == 0 else size if kind < 4 else size * size)

    @property
    def rank(self) -> int:
        """The regressor's rank: the identifiable combinations, the momentum's included."""
        return len(self.base)

    def combinations(self) -> list[str]:
        """The identifiable combinations β = π_B + K π_D as text, in the parameters' own units
        (each with its three largest other terms)."""
        out = []
        names = [self.names[i] for i in self.unknown]
        for i, b in enumerate(self.base):
            terms = [(self.K[i, k] * self.scale[d] / self.scale[b], names[d])
                     for k, d in enumerate(self.dependent)
                     if abs(self.K[i, k]) > RANK_TOL]
            shown = sorted(terms, key=lambda t: -abs(t[0]))[:3]
            text = names[b] + "".join(f" {'+' if c > 0 else '-'} {abs(c):.3g} {n}"
                                      for c, n in shown)
            out.append(text + (" + ..." if len(terms) > 3 else ""))
        return out

    def _angle_coordinates(self) -> list[tuple[int, int]]:
        """The measured angles the noise is on, as (kind, address): a hinge's qpos address
        (kind 0; the planar base's and the arm's), or the free joint's quaternion address and
        an axis (kind 1, 2, 3: a small turn of the base about its x, y, z)."""
        model, robot = self.model, self.robot
        out = []
        base = [model.joint(j).id for j in robot.base_joints]
        for j in base:
            a = int(model.jnt_qposadr[j])
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                out += [(axis, a + 3) for axis in (1, 2, 3)]
            elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                out.append((0, a))
        out += [(0, int(model.jnt_qposadr[model.joint(j).id])) for j in robot.arm_joints]
        return out

    def _rate_dofs(self) -> list[int]:
        """The measured rates the noise is on: the base's rotation and the joints'."""
        model, robot = self.model, self.robot
        out = []
        for j in (model.joint(j).id for j in robot.base_joints):
            a = int(model.jnt_dofadr[j])
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                out += [a + 3, a + 4, a + 5]
            elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                out.append(a)
        return out + [int(model.jnt_dofadr[model.joint(j).id]) for j in robot.arm_joints]

    # ---- samples ---------------------------------------------------------------------------
    def add(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """One measured configuration and velocity (MuJoCo's qpos and qvel of the nominal
        model, the base's position and velocity included)."""
        Y = self._rows(qpos, qvel)
        self.pending.append(self._equations(Y))
        self.rows += Y.shape[0]
        if len(self.pending) * Y.shape[0] >= FOLD_ROWS:
            self._fold()
        self.samples += 1
        self.last = np.array(qpos, dtype=float)
        self.track.append(self._reduced(self.last, np.asarray(qvel, dtype=float)))
        if (self.samples - 1) % NOISE_EVERY == 0:
            self._noise(np.array(qpos, dtype=float), np.array(qvel, dtype=float), Y)

    def _equations(self, Y: np.ndarray) -> np.ndarray:
        """[B | rhs] of the regressor's rows Y: B β = −Y_fixed m_base (Y_D = Y_B K), the
        equations in β relative to β_nominal."""
        B = Y[:, self.unknown[self.base]] / self.scale[self.base]
        rhs = -Y[:, self.fixed] * self.pi_nominal[self.fixed] - B @ self.beta_nominal
        return np.column_stack([B, rhs])

    def _momentum(self, Y: np.ndarray) -> np.ndarray:
        """(P, L_O) of the nominal parameters from the regressor's rows Y."""
        return Y[:, :self.n_pi] @ self.pi_nominal

    def _noise(self, qpos: np.ndarray, qvel: np.ndarray, Y: np.ndarray) -> None:
        """The first-order variance of a residual from the measurement noise, and the floor
        (module docstring), with the nominal parameters."""
        variance = 0.0
        correction = np.zeros_like(self.correction)
        if self.rate_noise > 0:
            if self.corrected:
                at_rest = self._equations(self._rows(qpos, np.zeros(self.model.nv)))
            for dof in self._rate_dofs():  # (M) is linear in the rates
                e = np.zeros(self.model.nv)
                e[dof] = 1.0
                rows = self._rows(qpos, e)
                column = self._momentum(rows)
                variance += self.rate_noise ** 2 * float(column @ column)
                if self.corrected:
                    G = self._equations(rows) - at_rest  # ∂[B | rhs]/∂ν_dof
                    correction += self.rate_noise ** 2 * (G.T @ G)
        if self.angle_noise > 0:
            here, eps = self._momentum(Y), 1e-7
            for kind, a in self.angles:
                q = qpos.copy()
                if kind == 0:
                    q[a] += eps
                else:
                    turn = np.zeros(3)
                    turn[kind - 1] = eps
                    dq = np.array([1.0, *(0.5 * turn)])
                    out = np.empty(4)
                    mujoco.mju_mulQuat(out, q[a:a + 4], dq)
                    q[a:a + 4] = out / np.linalg.norm(out)
                moved = self._rows(q, qvel)
                d = (self._momentum(moved) - here) / eps
                variance += self.angle_noise ** 2 * float(d @ d)
                if self.corrected:
                    G = (self._equations(moved) - self._equations(Y)) / eps
                    correction += self.angle_noise ** 2 * (G.T @ G)
        size = 0.0  # Σ_b |the body's (P, L_O)|: the floor's scale
        for b in range(len(self.bodies)):
            cols = slice(PER_BODY * b, PER_BODY * (b + 1))
            size += float(np.linalg.norm(Y[:, cols] @ self.pi_nominal[cols]))
        self.noise_var += variance + (FLOOR * size) ** 2
        self.correction += correction
        self.size2 += size * size
        self.noise_n += 1

    # ---- estimate --------------------------------------------------------------------------
    def _typical(self) -> float:
        """The bodies' typical momentum in this motion: the RMS of Σ_b |their (P, L_O)| at the
        noise model's samples."""
        return math.sqrt(self.size2 / max(self.noise_n, 1))

    def _scales(self) -> np.ndarray:
        """Each combination's scale (module docstring); the momentum's: the bodies' typical
        momentum in this motion (RMS of Σ_b |their (P, L_O)| at the noise model's samples)."""
        typical = self._typical() or 1.0
        return np.where(np.isfinite(self.beta_scale), self.beta_scale,
                        typical * self.scale[self.base])

    def _fold(self) -> None:
        """The pending rows folded into R (a QR of R stacked on them: the least squares
        without forming the normal matrix, whose condition number is the square)."""
        if self.pending:
            stacked = np.vstack([self.R, *self.pending])
            self.R = scipy.linalg.qr(stacked, mode="r")[0][:self.rank + 1]
            self.pending = []

    def _estimate(self, weakest: int = 0, corrected: bool | None = None):
        """(δ = β − β_nominal, the standard errors of β, the directions held, the residual's
        sum of squares), or None
        before :data:`MIN_SAMPLES` (module docstring: the least squares in the singular
        vectors of the regressor in scaled combinations; a direction determined to worse than
        :data:`TRUST` is held at its nominal value, which leaves the others unchanged;
        ``weakest``: that many of the weakest directions kept are held as well)."""
        r = self.rank
        if self.samples < MIN_SAMPLES or self.rows <= r:
            return None
        self._fold()
        S = self._scales()
        R = np.zeros((r + 1, r + 1))
        R[:len(self.R)] = self.R
        corrected = self.corrected if corrected is None else corrected
        if not (corrected and self.correction.any()):
            U, sv, Vt = np.linalg.svd(R[:r, :r] * S)  # in η = δ / scale: ‖R_B S η − d‖
            d = U.T @ R[:r, r]
            base_ssr = float(R[r, r] ** 2)  # what no β explains
        else:
            sv, Vt, d, base_ssr = self._corrected(R, S)
        kept = sv > SINGULAR_TOL * sv[0]
        if weakest:  # the weakest kept directions held too (learnt_params)
            kept[np.nonzero(kept)[0][-weakest:]] = False
        # the residual's variance, not below what the noise and the simulation's error leave
        # (below that the residual is round-off, and a direction it "determines" is not)
        floor = self.noise_var / max(self.noise_n, 1) / (self.rows / max(self.samples, 1))
        # each direction's effect, per unit of η, on every velocity's momentum column at
        # generic configurations, relative to that column's size: its uncertainty σ/s_j
        # there must stay within TRUST of every column (a direction of the momentum alone is
        # always learnt: every sample measures it directly)
        directions = S[:, None] * Vt.T
        reach = np.max([np.sqrt(np.mean((c @ directions) ** 2, axis=0)) for c in self.columns],
                       axis=0) / max(self.column_size, 1e-300)
        inertial = np.abs(Vt[:, ~self.inertial]).max(axis=1, initial=0.0) < 1.0 - 1e-9
        while True:
            ssr = base_ssr + float(np.sum(d[~kept] ** 2))
            sigma2 = max(ssr / (self.rows - int(kept.sum())), floor)
            effect = np.sqrt(sigma2) / np.where(kept, sv, 1.0) * reach
            poor = kept & inertial & ~(effect <= TRUST)
            if not poor.any():
                break
            kept &= ~poor
        eta = Vt.T @ np.where(kept, d / np.where(kept, sv, 1.0), 0.0)
        variance = (Vt[kept].T ** 2) @ (sigma2 / sv[kept] ** 2)
        return S * eta, S * np.sqrt(variance), int((~kept).sum()), ssr

    def _corrected(self, R: np.ndarray, S: np.ndarray):
        """(singular values, Vᵀ, d, the residual no β explains) of the least squares in η with
        the errors-in-variables bias taken out of its normal matrix (corrected least squares,
        Fuller, *Measurement Error Models*, 1987, §2.2; module docstring: the check): the noise
        in the rows adds E[ΔAᵀ ΔA] = Σ_k Σ_i σ_i² G_ikᵀ G_ik to AᵀA, G_ik the rows'
        derivative in the noisy measurement i at sample k (exact for the rates, in which (M)
        is linear; first order for the angles), estimated at the noise model's samples and
        scaled to all of them. The corrected N = AᵀA − E[ΔAᵀ ΔA] replaces (R_B S)ᵀ (R_B S) =
        V Σ² Vᵀ, d = Σ⁻¹ Vᵀ S N_Br; a direction N leaves no positive curvature in has
        singular value 0 (held). The residual no β explains is the uncorrected fit's: the
        noise the standard errors are made of."""
        r = self.rank
        N = R.T @ R - self.correction * (self.samples / max(self.noise_n, 1))
        lam, V = np.linalg.eigh(S[:, None] * N[:r, :r] * S[None, :])
        order = np.argsort(lam)[::-1]
        lam, V = lam[order], V[:, order]
        sv = np.sqrt(np.clip(lam, 0.0, None))
        d = np.where(sv > 0, (V.T @ (S * N[:r, r])) / np.where(sv > 0, sv, 1.0), 0.0)
        return sv, V.T, d, float(R[r, r] ** 2)

    def _unknowns(self, delta: np.ndarray) -> np.ndarray:
        """All parameters with β = β_nominal + δ, nearest the nominal ones (equilibrated)."""
        r, n = self.rank, len(self.unknown)
        M = np.zeros((r, n))
        M[:, self.base] = np.eye(r)
        M[:, self.dependent] = self.K
        z = self._z_nominal()
        z[self.unknown] += M.T @ np.linalg.solve(M @ M.T, delta) / self.scale
        return z

    def learnt_params(self, corrected: bool | None = None
                      ) -> tuple[np.ndarray | None, str | None]:
        """(the reduced model's parameter vector learnt, or None and the reason; or the
        vector and a note that a body of it is not a rigid body's), by the identifier's
        estimator (``corrected`` True or False: the corrected or the plain least squares;
        the corrected ones need an identifier whose estimator is ``corrected``, which alone
        gathers the correction)."""
        found = self._estimate(corrected=corrected)
        if found is None:
            return None, f"fewer than {MIN_SAMPLES} samples"
        tree = self.robot.tree
        for weakest in range(MASS_RETRIES + 1):
            # a body of no positive mass: a direction the noise or the simulation's error only
            # seemed to determine (the one a centre of mass at rest hides, above
            # SINGULAR_TOL); held, weakest first
            z = self._unknowns(self._estimate(weakest, corrected)[0])
            pi = z[:self.n_pi]
            bodies = [_body_row(pi[PER_BODY * b:PER_BODY * (b + 1)]) for b in range(len(
                tree.body_rows))]
            if all(body is not None for body in bodies):
                break
        else:
            b = next(b for b, body in enumerate(bodies) if body is None)
            return None, f"the learnt mass of body {tree.body_names[b]!r} is not positive"
        self.extra_held = weakest
        rows = tree.body_rows.copy()
        note = None
        for b, body in enumerate(bodies):
            rows[b, 8:11], rows[b, 11:15], rows[b, 16:19], rows[b, 15], rigid = body
            if not rigid and note is None:
                note = (f"the learnt parameters of body {tree.body_names[b]!r} are not a rigid "
                        f"body's (the identifiable part is what counts)")
        momentum = z[self.n_pi:]
        if self.planar:
            P, L = np.array([momentum[0], momentum[1], 0.0]), np.array([0.0, 0.0, momentum[2]])
        else:
            P, L = momentum[:3], momentum[3:]
        Lc = L - np.cross(self._centre_of_mass(pi), P)  # about the centre of mass
        a = Lc[2:] if self.planar else Lc
        params = np.array(self.system.params, dtype=float)
        params[HEADER:HEADER + rows.size] = rows.ravel()
        params[-a.size:] = a
        return params, note

    def _centre_of_mass(self, pi: np.ndarray) -> np.ndarray:
        """c = Σ (m_b o_b + R_b h_b) / Σ m_b at the last sample, of the parameters ``pi``."""
        self.data.qpos[:] = self.last
        mujoco.mj_kinematics(self.model, self.data)
        nb = len(self.bodies)
        o = self.data.xpos[self.bodies]
        R = self.data.xmat[self.bodies].reshape(nb, 3, 3)
        P = pi.reshape(nb, PER_BODY)
        first = P[:, :1] * o + np.einsum("bij,bj->bi", R, P[:, 1:4])
        return first.sum(axis=0) / P[:, 0].sum()

    def learnt_system(self):
        """The reduced model with the learnt parameters (:meth:`MJCFRobot.system_with`, by
        the identifier's estimator) when it predicts the measured base motion better than the
        nominal one (module docstring: the check), else the nominal system (also while
        nothing is learnt yet)."""
        self.marks.append(len(self.track))
        params, _ = self.learnt_params()
        if params is None:
            return self.system
        learnt = self._prediction_error(params)
        nominal = self._prediction_error(np.asarray(self.system.params, dtype=float))
        self.predictions.append((learnt, nominal))
        return self.robot.system_with(params) if self._wins(learnt, nominal) else self.system

    def _wins(self, learnt: float, nominal: float) -> bool:
        """Whether the learnt model's prediction error beats the nominal one's by more than the
        noise of the two measured orientations compared could (module docstring: the check)."""
        return learnt < nominal - CHECK_SIGMAS * math.sqrt(2.0) * self.angle_noise

    def _reduced(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the reduced state x, the joint rates u) of a measurement."""
        model, robot = self.model, self.robot
        arm = [model.joint(j).id for j in robot.arm_joints]
        theta = np.array([qpos[model.jnt_qposadr[j]] for j in arm])
        u = np.array([qvel[model.jnt_dofadr[j]] for j in arm])
        first = model.joint(robot.base_joints[-1]).id
        a = int(model.jnt_qposadr[first])
        orientation = qpos[a + 3:a + 7] if not self.planar else qpos[a:a + 1]
        return np.concatenate([orientation, theta]), u

    def _rate(self, x: np.ndarray, rates: np.ndarray, params: np.ndarray) -> np.ndarray:
        """ẋ = f(x) + g(x) u of the reduced model with the measured joint rates: the joints'
        part of f is not zero with a momentum (f = M# a), so u = θ' − f_θ(x)."""
        f = fk.drift(x, params)
        n_arm = rates.size
        return f + fk.input_matrix(x, params) @ (rates - f[-n_arm:])

    def _prediction_error(self, params: np.ndarray) -> float:
        """RMS of the base's orientation at the ends of the last :data:`PREDICTED_SEGMENTS`
        replanning intervals, predicted by the reduced model of ``params`` from the measured
        state at the first one's start with the measured joint rates (Heun's steps between the
        samples; the joints follow their measured rates exactly), against the measured one
        [rad]: one integration, so a model's error grows along it and the measurement's noise
        does not."""
        marks = self.marks[-PREDICTED_SEGMENTS - 1:]
        i0, ends = marks[0], {m - 1 for m in marks[1:]}
        if marks[-1] - i0 < 2:
            return math.inf
        x, errors, h = self.track[i0][0].copy(), [], self.track_dt
        for k in range(i0, marks[-1] - 1):
            (_, r0), (_, r1) = self.track[k], self.track[k + 1]
            k1 = self._rate(x, r0, params)
            k2 = self._rate(x + h * k1, r1, params)
            x = x + 0.5 * h * (k1 + k2)
            if not self.planar:
                x[:4] /= np.linalg.norm(x[:4])
            if k + 1 in ends:
                measured = self.track[k + 1][0]
                if self.planar:
                    errors.append(float(x[0] - measured[0]))
                else:
                    dot = abs(float(x[:4] @ measured[:4])) / float(np.linalg.norm(x[:4]))
                    errors.append(2.0 * math.acos(min(1.0, dot)))
        return math.sqrt(float(np.mean(np.square(errors)))) if errors else math.inf

    def momentum_of(self, system) -> tuple:
        """The momentum ``system`` assumes (a3, or L about the centre of mass)."""
        size = 1 if self.planar else 3
        return tuple(float(v) for v in np.asarray(system.params)[-size:])

    def fit(self) -> dict | None:
        """How the learnt law fits (module docstring), None before any estimate:
        ``residual`` the RMS per equation [kg m/s, kg m²/s], ``relative`` it over the bodies'
        typical momentum in this motion, ``noise`` what the measurement
        noise alone would leave, ``ratio`` χ, ``rank`` of ``parameters`` (the unknowns, the
        base's mass held for the scale among them), ``held`` the combinations the motion has
        not determined to :data:`TRUST`, ``moved``/``moved_max`` each learnt combination's
        change from nominal relative to its scale, ``learnt`` and ``reason`` (why not)."""
        if self._estimate() is None:
            return None
        params, reason = self.learnt_params()  # sets extra_held
        delta, se, held, ssr = self._estimate(self.extra_held)
        noise = self.noise_var / max(self.noise_n, 1) * self.samples
        finite = np.isfinite(self.beta_scale)
        moved = np.where(finite, np.abs(delta) / np.where(finite, self.beta_scale, 1.0), 0.0)
        typical = self._typical()
        residual = math.sqrt(ssr / self.rows)
        return {"samples": self.samples, "rank": self.rank, "parameters": len(self.unknown) + 1,
                "residual": residual,
                "relative": residual / typical if typical > 0 else math.inf,
                "noise": math.sqrt(noise / self.rows),
                "ratio": math.sqrt(ssr / noise) if noise > 0 else math.inf,
                "held": held, "moved_max": float(np.max(moved, initial=0.0)),
                "learnt": params is not None, "reason": reason,
                "prediction_learnt": self.predictions[-1][0] if self.predictions else None,
                "prediction_nominal": self.predictions[-1][1] if self.predictions else None,
                "learnt_chosen": sum(self._wins(a, b) for a, b in self.predictions),
                "asked": len(self.marks),
                "estimator": ESTIMATORS[int(self.corrected)],
                "combinations": self.combinations(),
                "standard_errors": [float(v) if math.isfinite(v) else None
                                    for v in se / self.scale[self.base]]}

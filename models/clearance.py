"""Distances between a robot's collision geoms along reduced states, with exact gradients.

MuJoCo computes the geometry: for a reduced state x the robot is posed in MuJoCo (its base's
position from the fixed centre of mass, below), ``mj_geomDistance`` gives each pair's signed
distance d and witness points p1, p2 (on geoms 1 and 2), and ``mj_jac`` their Jacobians J1, J2
(∂p/∂q' in MuJoCo's velocity coordinates). With n̂ = sign(d) (p2 − p1)/‖p2 − p1‖ the unit
normal that separates the pair (for a penetration the witnesses are swapped, hence the sign),

    ∂d/∂x = n̂ᵀ (J2 − J1) V(x),      ∂d/∂λ = ∂d/∂x Z(t)                                   (D)

V(x) (nv × n) maps ẋ to MuJoCo's q': an arm joint's rate is θ'; a planar base's φ' is its
hinge's; a spatial base's angular velocity in its own frame is ω = 2 (w q̇_v − q̇_w v − v × q̇_v)
for q = (w, v) (the vector part of 2 q̄ ⊗ q̇); the base's translation keeps the robot's centre
of mass c fixed (zero linear momentum): J_c,base v_base + J_c,rest q'_rest = 0, J_c from
``mj_jacSubtreeCom``. Where the robot is: at t = 0 its base sits at the MJCF's position (qpos0),
which fixes c; a static geom of the world (an obstacle) then has a place relative to the robot.
"""

from __future__ import annotations

import threading

import numpy as np

from gljmpa.planner.constraints import FAR

from .spec_names import compile_additions, name_of, unique_name


def sensed_model(robot, target: np.ndarray, pairs):
    """``robot``'s MuJoCo model (:meth:`~gljmpa.models.MJCFRobot.mujoco_model`'s) with one
    distance sensor (``geomdist``: ``mj_geomDistance`` with the cutoff FAR) per geom pair, in
    order: a check then needs one ``mj_sensorPos`` per instant, not one call per pair. The
    sensors add no body, joint or geom (the ids are the robot's), and sensors are switched on
    in it whatever the MJCF says."""
    import mujoco

    spec = robot.mjcf_spec(target=target)
    for a, b in np.asarray(pairs, dtype=int).reshape(-1, 2):
        first, second = name_of(spec, "geom", int(a)), name_of(spec, "geom", int(b))
        spec.add_sensor(name=unique_name(spec, "sensor", "gljmpa_clearance"),
                        type=mujoco.mjtSensor.mjSENS_GEOMDIST,
                        objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=first,
                        reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=second, cutoff=FAR)
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    return compile_additions(spec, f"the clearance model of {robot.name}")


class Clearance:
    """The :class:`~gljmpa.planner.constraints.DistanceFunction` of ``robot``'s geom
    ``pairs`` in its compiled MuJoCo model ``mj_model``, the robot starting at ``x0``."""

    def __init__(self, robot, mj_model, pairs, x0: np.ndarray):
        import mujoco

        from .joint_addresses import joint_dofs, joint_qpos

        self._mujoco = mujoco
        self.robot, self.model = robot, mj_model
        self._local = threading.local()  # an MjData per thread: inverses plan in threads
        self.pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        self.bodies = mj_model.geom_bodyid[self.pairs]
        self.names = tuple(f"{self._body(b1)}/{self._body(b2)}" for b1, b2 in self.bodies)
        self.spatial = robot.spatial
        base = list(robot.base_joints)
        self.arm_dofs = joint_dofs(mj_model, robot.arm_joints)
        self.arm_qpos = joint_qpos(mj_model, robot.arm_joints)
        if self.spatial:
            self.lin_qpos = joint_qpos(mj_model, base)[:3]
            self.ang_qpos = joint_qpos(mj_model, base)[3:7]
            dofs = joint_dofs(mj_model, base)
            self.lin_dofs, self.ang_dofs = dofs[:3], dofs[3:6]
        else:
            self.lin_qpos = joint_qpos(mj_model, base[:2])
            self.ang_qpos = joint_qpos(mj_model, base[2:])
            self.lin_dofs, self.ang_dofs = joint_dofs(mj_model, base[:2]), \
                joint_dofs(mj_model, base[2:])
        self.rest_dofs = np.setdiff1d(np.arange(mj_model.nv), self.lin_dofs)
        self.root = int(mj_model.body(robot.base_body).id)
        self.sensors = self._distance_sensors()
        # a pair with a geom of the world (an obstacle) sees where the robot is: only then is
        # the base moved to keep the centre of mass (for the robot's own pairs it cancels)
        weld = mj_model.body_weldid
        self.obstacles = bool(np.any(weld[self.bodies] == 0))
        # the centre of mass c at x0, the base at its MJCF position (module docstring)
        self.com_rows = slice(0, 3 if self.spatial else 2)
        self.base0 = mj_model.qpos0[self.lin_qpos].copy()
        self._pose(np.asarray(x0, dtype=float), shift=False)
        mujoco.mj_comPos(mj_model, self.data)
        self.c0 = self.data.subtree_com[self.root, self.com_rows].copy()

    def _distance_sensors(self) -> np.ndarray | None:
        """Each pair's address in ``sensordata`` of a distance sensor with the cutoff FAR
        (:func:`sensed_model`), or None when the model lacks one or disables sensors."""
        import mujoco

        m = self.model
        if m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_SENSOR):
            return None
        geom = int(mujoco.mjtObj.mjOBJ_GEOM)
        found = {(int(m.sensor_objid[s]), int(m.sensor_refid[s])): int(m.sensor_adr[s])
                 for s in range(m.nsensor)
                 if int(m.sensor_type[s]) == int(mujoco.mjtSensor.mjSENS_GEOMDIST)
                 and int(m.sensor_objtype[s]) == geom and int(m.sensor_reftype[s]) == geom
                 and m.sensor_cutoff[s] >= FAR}
        rows = [found.get((int(a), int(b))) for a, b in self.pairs]
        return None if any(r is None for r in rows) else np.array(rows, dtype=int)

    @property
    def data(self):
        """This thread's MjData of the model."""
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self._mujoco.MjData(self.model)
        return data

    def _body(self, b: int) -> str:
        name = self.model.body(int(b)).name
        return name or f"#{int(b)}"

    def _qpos(self, xs: np.ndarray) -> np.ndarray:
        """MuJoCo's qpos (K, nq) of the states xs (K, n): qpos0 with the base's orientation
        and the arm's joints from x (the base at qpos0's position)."""
        Q = np.tile(self.model.qpos0, (xs.shape[0], 1))
        if self.spatial:
            Q[:, self.ang_qpos] = xs[:, :4] / np.linalg.norm(xs[:, :4], axis=1, keepdims=True)
            Q[:, self.arm_qpos] = xs[:, 4:]
        else:
            Q[:, self.ang_qpos] = xs[:, :1]
            Q[:, self.arm_qpos] = xs[:, 1:]
        return Q

    def _pose(self, x: np.ndarray, *, shift: bool = True, qpos: np.ndarray | None = None
              ) -> None:
        """Pose the robot at x (kinematics current): qpos from x (``qpos``, its
        :meth:`_qpos`, when known), the base at qpos0's position, then, with obstacles (and
        ``shift``), moved so that the centre of mass is c0 (and the centre of mass current,
        ``mj_comPos``)."""
        mj, m, d = self._mujoco, self.model, self.data
        d.qpos[:] = self._qpos(x[None, :])[0] if qpos is None else qpos
        mj.mj_kinematics(m, d)
        if shift and self.obstacles:
            mj.mj_comPos(m, d)
            c = d.subtree_com[self.root, self.com_rows]
            d.qpos[self.lin_qpos] = self.base0 + (self.c0 - c)
            mj.mj_kinematics(m, d)

    def velocity_map(self, x: np.ndarray) -> np.ndarray:
        """V(x) (nv × n) of (D): q' = V ẋ, at the pose set by :meth:`_pose`."""
        mj, m, d = self._mujoco, self.model, self.data
        n = x.size
        V = np.zeros((m.nv, n))
        o = 4 if self.spatial else 1
        V[self.arm_dofs, np.arange(o, n)] = 1.0
        if self.spatial:
            q = x[:4] / np.linalg.norm(x[:4])
            w, v = q[0], q[1:]
            skew = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
            V[np.ix_(self.ang_dofs, [0])] = -2.0 * v[:, None]  # ω = 2(w q̇_v − q̇_w v − v × q̇_v)
            V[np.ix_(self.ang_dofs, [1, 2, 3])] = 2.0 * (w * np.eye(3) - skew)
        else:
            V[self.ang_dofs[0], 0] = 1.0
        if self.obstacles:  # for the robot's own pairs the base's translation cancels
            jac = np.zeros((3, m.nv))
            mj.mj_jacSubtreeCom(m, d, jac, self.root)
            Jc = jac[self.com_rows]
            # J_c,base v_base = −J_c,rest q'_rest: the base's translation keeps c fixed
            rest = self.rest_dofs
            V[self.lin_dofs] = -np.linalg.solve(Jc[:, self.lin_dofs], Jc[:, rest] @ V[rest])
        return V

    def distances(self, xs: np.ndarray, Zs: np.ndarray | None, band: float,
                  active: float | None = None):
        """(d (K, P), ∂d/∂λ (K, P, s) or None, computed (K, P) bool): pairs farther apart
        than ``band`` get d = band (MuJoCo's ``distmax``); gradients only for distances below
        ``active`` (default ``band``), zero elsewhere. The loop over the samples is MuJoCo's
        calls and little else (a fine check's 2001 samples are most of a replan's time)."""
        mj, m, d = self._mujoco, self.model, self.data
        K, P = xs.shape[0], len(self.pairs)
        band = float(band)
        active = band if active is None else active
        dist = np.empty((K, P))
        grad = np.zeros((K, P, Zs.shape[2])) if Zs is not None else None
        fromto = np.zeros(6)
        jac1, jac2 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        g1, g2 = self.pairs[:, 0].tolist(), self.pairs[:, 1].tolist()
        pairs = tuple(zip(range(P), g1, g2, strict=True))
        Q, qpos = self._qpos(xs), d.qpos
        distance, kinematics = mj.mj_geomDistance, mj.mj_kinematics
        if Zs is None and band >= FAR and self.sensors is not None:
            # every distance, no gradients (a check): one sensor call per instant
            data, sense = np.empty((K, m.nsensordata)), mj.mj_sensorPos
            for k in range(K):
                if self.obstacles:
                    self._pose(xs[k], qpos=Q[k])
                else:
                    qpos[:] = Q[k]
                    kinematics(m, d)
                sense(m, d)
                data[k] = d.sensordata
            dist = np.minimum(data[:, self.sensors], band)
            return dist, None, dist < band
        for k in range(K):
            if self.obstacles:
                self._pose(xs[k], qpos=Q[k])
            else:  # _pose without the shift, inline
                qpos[:] = Q[k]
                kinematics(m, d)
            row = dist[k]
            for p, a, b in pairs:
                row[p] = distance(m, d, a, b, band, None)
            if grad is None or not np.any(row < active):
                continue
            x, V = xs[k], None
            for p in np.flatnonzero(row < active):
                value = row[p]
                distance(m, d, g1[p], g2[p], band, fromto)  # its witnesses
                p1, p2 = fromto[:3].copy(), fromto[3:].copy()
                between = p2 - p1
                length = float(np.linalg.norm(between))
                if length == 0.0:
                    continue  # touching at a point: no direction (a zero gradient)
                if V is None:
                    mj.mj_comPos(m, d)  # cdof and the subtree's centre, for mj_jac
                    V = self.velocity_map(x)
                normal = (1.0 if value >= 0.0 else -1.0) * between / length
                mj.mj_jac(m, d, jac1, None, p1, int(self.bodies[p, 0]))
                mj.mj_jac(m, d, jac2, None, p2, int(self.bodies[p, 1]))
                grad[k, p] = (normal @ (jac2 - jac1)) @ V @ Zs[k]  # (D)
        near = dist < band
        dist[~near] = band
        return dist, grad, near

"""One replay's scene and the frames MuJoCo's offscreen renderer draws of it.

A :class:`Scene` is everything a frame depends on, as plain data (the compiled model, the joint
addresses, the replay's samples, the end-effector trail, the camera distance, the frame size and
title), so that renderer processes (:mod:`gljmpa.validation.frame_pool`) can be handed one and
draw the same pixels this process would. A :class:`SceneRenderer` draws it: a camera follows
the system's centre of mass and keeps the whole workspace in view (top-down for a planar robot,
from above at an angle for a spatial one); the target is marked, the end effector leaves a
trail, and the time, base angle (a spatial base's angle of rotation) and inverse are written on
each frame; where the model's collision filter tests geom pairs, the closest pair (MuJoCo's
``mj_geomDistance``) is named with its distance and its nearest points joined by a red line.
A scene may carry a ghost: a second robot with the same joints (the nominal model, following
the plan as made) drawn translucent into the same picture (``mjv_addGeoms``), so a
run on a mismatched plant shows where the plan meant the robot to be.

A frame depends only on its scene and its time, never on the frames drawn before it, so frames
can be drawn in any order and by any process. One drawing serves several outputs (*views*): the
video's frame, its GIF preview and its tile in the grid are the same image cropped to the
output's aspect and scaled down to its size (area averaging), each captioned at its own size,
so a replay is rendered once per frame time, not once per output.
"""

from __future__ import annotations

import copy
import functools
import math
import os
from dataclasses import dataclass

import numpy as np

from .base_state import joint_qpos, position_size
from .gl import INSTALL_HINT
from .replay_result import Replay

#: Trail length drawn behind the end effector, in recorded samples.
TRAIL_SEGMENTS = 400
TRAIL_RGBA = np.array([1.0, 0.85, 0.2, 1.0], dtype=np.float32)
TRAIL_WIDTH = 3.0  # [px]; lines, not capsules: software GL draws capsules slowly
#: The ghost robot's colour: pale blue, translucent.
GHOST_RGBA = np.array([0.55, 0.75, 1.0, 0.35], dtype=np.float32)
#: The segment between the closest pair's nearest points: red, wide.
CLOSEST_RGBA = np.array([1.0, 0.1, 0.1, 1.0], dtype=np.float32)
CLOSEST_WIDTH = 5.0  # [px]
#: Farthest distance MuJoCo's distance query looks [m] (beyond: the pair is not the closest).
CLOSEST_DISTMAX = 1e3


@dataclass(frozen=True, eq=False)
class Closest:
    """The closest of a model's collision pairs at each recorded sample (``mj_geomDistance``):
    ``names`` one per pair ("body1/body2"), ``pair`` (K,) its index, ``distance`` (K,) [m],
    ``points`` (K, 2, 3) the nearest points on the two geoms, world frame."""

    names: tuple[str, ...]
    pair: np.ndarray
    distance: np.ndarray
    points: np.ndarray

    def at(self, t: np.ndarray, when: float) -> int:
        """The sample shown at ``when``: the nearest recorded one."""
        return int(np.clip(np.rint(np.interp(when, t, np.arange(t.size))), 0, t.size - 1))


def closest_pairs(model, data, order, qpos: np.ndarray) -> Closest | None:
    """The :class:`Closest` of the geom pairs MuJoCo's collision filter would test in
    ``model`` (:func:`gljmpa.models.limits.collision_pairs`) along ``qpos`` (K, len(order));
    None when it tests none (contacts off)."""
    import mujoco

    from gljmpa.models.limits import collision_pairs

    pairs = collision_pairs(model)
    if not pairs:
        return None

    def body(g: int) -> str:
        b = int(model.geom_bodyid[g])
        return model.body(b).name or f"#{b}"

    names = tuple(f"{body(g1)}/{body(g2)}" for g1, g2 in pairs)
    K = qpos.shape[0]
    pair, distance, points = np.empty(K, dtype=int), np.empty(K), np.empty((K, 2, 3))
    fromto = np.empty(6)
    for k, q in enumerate(qpos):
        data.qpos[list(order)] = q
        mujoco.mj_kinematics(model, data)
        best = None
        for p, (g1, g2) in enumerate(pairs):
            d = mujoco.mj_geomDistance(model, data, g1, g2, CLOSEST_DISTMAX, fromto)
            if best is None or d < best[1]:
                best = (p, d, fromto.reshape(2, 3).copy())
        pair[k], distance[k], points[k] = best
    return Closest(names=names, pair=pair, distance=distance, points=points)


@dataclass(frozen=True, eq=False)
class Scene:
    """What a frame of one replay depends on; picklable (``mujoco.MjModel`` pickles)."""

    model: object  # mujoco.MjModel of the robot, the target marked
    order: tuple[int, ...]  # qpos addresses of (base joints…, arm joints…), the replay's order
    t: np.ndarray  # (K,) recorded times [s]
    qpos: np.ndarray  # (K, len(order)) recorded joint positions
    phi: np.ndarray  # (K,) base angle, written on the frame
    trail: np.ndarray  # (K, 3) end effector in the world frame at the recorded times
    distance: float  # of the camera [m]
    width: int
    height: int
    title: str
    spatial: bool = False  # a free-floating base in space: an oblique camera
    ghost_model: object = None  # a second robot drawn translucent (the nominal plan), or None
    ghost_qpos: np.ndarray | None = None  # (K, len(order)) its joint positions
    closest: Closest | None = None  # the closest collision pair, marked and named

    @classmethod
    def of(cls, model, robot, replay: Replay, width: int, height: int, title: str) -> Scene:
        """The scene of ``replay`` on ``model``; ``robot`` names its joints and sites."""
        return cls.of_motion(model, robot, replay.t, replay.qpos, replay.phi, width, height,
                             title)

    @classmethod
    def of_motion(cls, model, robot, t: np.ndarray, qpos: np.ndarray, phi: np.ndarray,
                  width: int, height: int, title: str, *, ghost_model=None,
                  ghost_qpos: np.ndarray | None = None) -> Scene:
        """The scene of the recorded joint positions ``qpos`` (K, base then arm joints) at
        times ``t`` on ``model``, optionally with a ghost robot (``ghost_model``, a model with the
        same joints, at ``ghost_qpos``)."""
        import mujoco

        offw, offh = model.vis.global_.offwidth, model.vis.global_.offheight
        if width > offw or height > offh:
            raise ValueError(f"{width}x{height} exceeds the model's offscreen buffer "
                             f"{offw}x{offh}")
        order = tuple(int(a) for a in joint_qpos(model, (*robot.base_joints, *robot.arm_joints)))
        data = mujoco.MjData(model)
        site = model.site(robot.ee_site).id
        trail = np.empty((t.size, 3))
        for k, q in enumerate(qpos):
            data.qpos[list(order)] = q
            mujoco.mj_kinematics(model, data)
            trail[k] = data.site_xpos[site]
        return cls(model=model, order=order, t=t, qpos=qpos, phi=phi,
                   trail=trail, distance=camera_distance(model, robot), width=width,
                   height=height, title=title, spatial=robot.spatial, ghost_model=ghost_model,
                   ghost_qpos=ghost_qpos, closest=closest_pairs(model, data, order, qpos))

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def caption(self, when: float) -> list[str]:
        """The lines written on the frame at ``when``: title, time, base angle."""
        phi = float(np.interp(when, self.t, self.phi))
        angle = f"base turned {phi:.3f} rad" if self.spatial else f"phi = {phi:+.3f} rad"
        lines = [self.title, f"t = {when:6.2f} s", angle]
        if self.closest is not None:
            k = self.closest.at(self.t, when)
            lines.append(f"closest: {self.closest.names[self.closest.pair[k]]} "
                         f"{self.closest.distance[k]:.3f} m")
        return lines


def view(frame: np.ndarray, size: tuple[int, int], lines: list[str]) -> np.ndarray:
    """``frame`` as an output of ``size`` (width, height): the centre cropped to its aspect,
    scaled down by area averaging, ``lines`` written on it; (height, width, 3) uint8."""
    from PIL import Image

    width, height = size
    h, w, _ = frame.shape
    if (w, h) != (width, height):
        if width * h > w * height:  # the output is wider: keep the full width
            keep = round(w * height / width)
            frame = frame[(h - keep) // 2:(h - keep) // 2 + keep]
        else:
            keep = round(h * width / height)
            frame = frame[:, (w - keep) // 2:(w - keep) // 2 + keep]
        frame = np.asarray(Image.fromarray(np.ascontiguousarray(frame)).resize(
            (width, height), Image.Resampling.BOX))
    return _annotate(frame, lines, _font(max(12, height // 26)))


class SceneRenderer:
    """Draws frames of a :class:`Scene`: camera, trail, target and text overlay.

    ``SceneRenderer(model, robot, replay, width, height, title)`` builds the scene here;
    :meth:`of_scene` draws a scene built elsewhere.
    """

    def __init__(self, model, robot, replay: Replay, width: int, height: int, title: str):
        self._open(Scene.of(model, robot, replay, width, height, title))

    @classmethod
    def of_scene(cls, scene: Scene) -> SceneRenderer:
        self = cls.__new__(cls)
        self._open(scene)
        return self

    def _open(self, scene: Scene) -> None:
        import mujoco

        self.mujoco, self.scene, self.model = mujoco, scene, scene.model
        self.data = mujoco.MjData(scene.model)
        self.renderer = self._renderer(scene.model)
        if scene.model.vis.quality.offsamples and software_gl():
            # Software GL (Mesa's llvmpipe) draws the same image with and without the
            # multisampled buffer (samples 1, 2, 4 identical; 0: ~700 of 921,600 pixels differ
            # slightly at 1280x720) and spends half of each frame resolving it: drop it there.
            self.renderer.close()
            self.model = copy.copy(scene.model)
            self.model.vis.quality.offsamples = 0
            self.renderer = self._renderer(self.model)
        self._open_view(scene)

    def _renderer(self, model):
        mujoco = self.mujoco
        try:
            ghost = self.scene.ghost_model
            extra = 0 if ghost is None else ghost.ngeom + ghost.nsite
            return mujoco.Renderer(model, self.scene.height, self.scene.width,
                                   max_geom=model.ngeom + model.nsite + TRAIL_SEGMENTS + 50
                                   + extra)
        except Exception as exc:  # mujoco.FatalError, PyOpenGL's NullFunctionError, ImportError
            raise RuntimeError(f"{INSTALL_HINT} (MuJoCo: {' '.join(str(exc).split())}; "
                               f"MUJOCO_GL = {os.environ.get('MUJOCO_GL', 'unset')!r})"
                               ) from None

    def _open_view(self, scene: Scene) -> None:
        mujoco = self.mujoco
        self.width, self.height = scene.width, scene.height
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.elevation = -35.0 if scene.spatial else -90.0
        self.camera.azimuth = 135.0 if scene.spatial else 90.0
        self.camera.distance = scene.distance
        self._order = list(scene.order)

    def render(self, when: float) -> np.ndarray:
        """The captioned frame at simulated time ``when``: (height, width, 3) uint8."""
        return view(self.draw(when), (self.width, self.height), self.scene.caption(when))

    def draw(self, when: float) -> np.ndarray:
        """The scene at simulated time ``when``, uncaptioned: (height, width, 3) uint8."""
        mujoco, data, scene = self.mujoco, self.data, self.scene
        data.qpos[self._order] = _interpolated(when, scene.t, scene.qpos)
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        com = data.subtree_com[0]
        self.camera.lookat[:] = com if self.scene.spatial else [com[0], com[1], 0.0]
        self.renderer.update_scene(data, camera=self.camera)
        # The only light is straight overhead, so every shadow falls under the body casting it,
        # hidden from this top-down camera (40 pixels of a 1280x720 frame differ); software GL
        # spends half of each frame on them.
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        if scene.ghost_model is not None:
            self._draw_ghost(when)
        self._draw_trail(when)
        self._draw_closest(when)
        return self.renderer.render()

    def _draw_closest(self, when: float) -> None:
        """The segment between the closest pair's nearest points (``CLOSEST_RGBA``)."""
        closest, scene = self.scene.closest, self.renderer.scene
        if closest is None or scene.ngeom >= scene.maxgeom:
            return
        a, b = closest.points[closest.at(self.scene.t, when)]
        geom = scene.geoms[scene.ngeom]
        zero, eye = np.zeros(3), np.eye(3).ravel()
        self.mujoco.mjv_initGeom(geom, self.mujoco.mjtGeom.mjGEOM_LINE, zero, zero, eye,
                                 CLOSEST_RGBA)
        self.mujoco.mjv_connector(geom, self.mujoco.mjtGeom.mjGEOM_LINE, CLOSEST_WIDTH, a, b)
        scene.ngeom += 1

    def _draw_ghost(self, when: float) -> None:
        """The ghost robot's geoms added to the scene, translucent (``GHOST_RGBA``)."""
        mujoco, scene = self.mujoco, self.scene
        if not hasattr(self, "_ghost_data"):
            self._ghost_data = mujoco.MjData(scene.ghost_model)
            self._ghost_option, self._ghost_perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
        data = self._ghost_data
        data.qpos[self._order] = _interpolated(when, scene.t, scene.ghost_qpos)
        mujoco.mj_kinematics(scene.ghost_model, data)
        first = self.renderer.scene.ngeom
        mujoco.mjv_addGeoms(scene.ghost_model, data, self._ghost_option, self._ghost_perturb,
                            mujoco.mjtCatBit.mjCAT_DYNAMIC, self.renderer.scene)
        for i in range(first, self.renderer.scene.ngeom):
            self.renderer.scene.geoms[i].rgba[:] = GHOST_RGBA

    def _draw_trail(self, when: float) -> None:
        mujoco, scene = self.mujoco, self.renderer.scene
        upto = int(np.searchsorted(self.scene.t, when, side="right"))
        points = self.scene.trail[max(0, upto - TRAIL_SEGMENTS - 1):upto]
        zero, eye = np.zeros(3), np.eye(3).ravel()
        for a, b in zip(points[:-1], points[1:], strict=True):
            if scene.ngeom >= scene.maxgeom:
                break
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, zero, zero, eye, TRAIL_RGBA)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, TRAIL_WIDTH, a, b)
            scene.ngeom += 1

    def close(self) -> None:
        self.renderer.close()


def _interpolated(when: float, t: np.ndarray, qpos: np.ndarray) -> list[float]:
    """The recorded joint positions ``qpos`` (K, j) at ``when``, linearly between samples."""
    return [np.interp(when, t, qpos[:, j]) for j in range(qpos.shape[1])]


@functools.cache
def software_gl() -> bool:
    """Whether the current OpenGL context is Mesa's software rasteriser (llvmpipe, softpipe)."""
    try:
        from OpenGL import GL

        name = (GL.glGetString(GL.GL_RENDERER) or b"").decode("ascii", "replace").lower()
    except Exception:  # noqa: BLE001 — no PyOpenGL or no context: assume hardware, change nothing
        return False
    return any(word in name for word in ("llvmpipe", "softpipe", "swrast"))


def camera_distance(model, robot) -> float:
    """Distance of the camera that keeps the arm's full reach around the centre of mass in view
    (vertically, the narrower side of a landscape frame), with a margin.

    The reach is the end effector's distance from the base (a planar robot's in the plane) with
    every joint at 0, plus the base's half-diagonal."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    base = model.body(robot.base_body).id
    dims = position_size(robot.spatial)
    reach = float(np.linalg.norm((data.site(robot.ee_site).xpos - data.xpos[base])[:dims]))
    sizes = [model.geom_size[g][:dims] for g in range(model.ngeom)
             if model.geom_bodyid[g] == base]
    half = float(np.max(sizes)) * math.sqrt(2) if sizes else 0.0
    # planar: the whole reach around the centre of mass, with a margin; spatial: the oblique
    # view sees the arm foreshortened and the centre of mass sits near the middle of its reach
    radius = (0.75 if robot.spatial else 1.12) * (reach + half)
    fovy = math.radians(model.vis.global_.fovy)
    return radius / math.tan(fovy / 2)


@functools.cache
def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def _annotate(frame: np.ndarray, lines: list[str], font) -> np.ndarray:
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    x = y = max(8, frame.shape[0] // 40)
    for line in lines:
        draw.text((x, y), line, fill=(255, 255, 255), font=font, stroke_width=2,
                  stroke_fill=(0, 0, 0))
        y += int(font.size * 1.25) if hasattr(font, "size") else 14
    return np.asarray(image)

"""Offline rendering of MuJoCo replays to video (H.264 MP4, yuv420p) and GIF previews.

Frames come from MuJoCo's own offscreen renderer (``mujoco.Renderer``), headless (see
:mod:`gljmpa.validation.gl`). A top-down camera follows the system's centre of mass and keeps the
whole workspace in view; the target is marked, the end effector leaves a trail, and the time,
base angle and inverse are written on each frame. Frames are streamed to the encoder
(imageio-ffmpeg's bundled ffmpeg) as they are produced, into a temporary file of a unique name
that is renamed onto the final name only when the video is complete.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from gljmpa.planner.atomic import commit, create_exclusive, temporary_name

from .gl import INSTALL_HINT
from .replay import Replay
from .video_options import RenderOptions

#: Trail length drawn behind the end effector, in recorded samples.
TRAIL_SEGMENTS = 400
TRAIL_RGBA = np.array([1.0, 0.85, 0.2, 1.0], dtype=np.float32)
TRAIL_WIDTH = 3.0  # [px]; lines, not capsules: software GL draws capsules slowly


def frame_times(duration: float, options: RenderOptions, fps: float | None = None
                ) -> np.ndarray:
    """Simulated times of the video frames: every speed/fps seconds over [0, duration]."""
    fps = options.fps if fps is None else fps
    count = int(math.floor(duration * fps / options.speed + 1e-9)) + 1
    return np.arange(count) * options.speed / fps


def _interpolate(t: np.ndarray, values: np.ndarray, when: float) -> np.ndarray:
    return np.array([np.interp(when, t, values[:, j]) for j in range(values.shape[1])])


class SceneRenderer:
    """Renders frames of one replay: camera, trail, target and text overlay.

    ``model`` is the ``mujoco.MjModel``; ``robot`` the :class:`~gljmpa.models.RobotModel` that
    names its joints and end effector.
    """

    def __init__(self, model, robot, replay: Replay, width: int, height: int, title: str):
        import mujoco

        self.mujoco = mujoco
        self.model, self.robot, self.replay, self.title = model, robot, replay, title
        self.data = mujoco.MjData(model)
        offw, offh = model.vis.global_.offwidth, model.vis.global_.offheight
        if width > offw or height > offh:
            raise ValueError(f"{width}x{height} exceeds the model's offscreen buffer "
                             f"{offw}x{offh}")
        try:
            self.renderer = mujoco.Renderer(
                model, height, width, max_geom=model.ngeom + model.nsite + TRAIL_SEGMENTS + 50)
        except Exception as exc:  # mujoco.FatalError, PyOpenGL's NullFunctionError, ImportError
            raise RuntimeError(f"{INSTALL_HINT} (MuJoCo: {' '.join(str(exc).split())}; "
                               f"MUJOCO_GL = {os.environ.get('MUJOCO_GL', 'unset')!r})"
                               ) from None
        self.width, self.height = width, height
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.elevation = -90.0
        self.camera.azimuth = 90.0
        self.camera.distance = camera_distance(model, robot)
        self.order = [int(model.joint(name).qposadr[0]) for name in
                      (*robot.base_joints, *robot.arm_joints)]
        self.trail = self._world_trail()
        self._font = _font(max(12, height // 26))

    def _world_trail(self) -> np.ndarray:
        """End-effector positions in the world frame at the recorded times, (K, 3)."""
        mujoco, data = self.mujoco, self.data
        site = self.model.site(self.robot.ee_site).id
        out = np.empty((self.replay.t.size, 3))
        for k, q in enumerate(self.replay.qpos):
            data.qpos[self.order] = q
            mujoco.mj_kinematics(self.model, data)
            out[k] = data.site_xpos[site]
        return out

    def render(self, when: float) -> np.ndarray:
        """The frame at simulated time ``when``: (height, width, 3) uint8."""
        mujoco, data = self.mujoco, self.data
        rp = self.replay
        data.qpos[self.order] = _interpolate(rp.t, rp.qpos, when)
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        self.camera.lookat[:] = [*data.subtree_com[0, :2], 0.0]
        self.renderer.update_scene(data, camera=self.camera)
        self._draw_trail(when)
        frame = self.renderer.render()
        phi = float(np.interp(when, rp.t, rp.phi))
        return _annotate(frame, [self.title, f"t = {when:6.2f} s", f"phi = {phi:+.3f} rad"],
                         self._font)

    def _draw_trail(self, when: float) -> None:
        mujoco, scene = self.mujoco, self.renderer.scene
        upto = int(np.searchsorted(self.replay.t, when, side="right"))
        points = self.trail[max(0, upto - TRAIL_SEGMENTS - 1):upto]
        for a, b in zip(points[:-1], points[1:], strict=True):
            if scene.ngeom >= scene.maxgeom:
                break
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                                np.eye(3).ravel(), TRAIL_RGBA)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, TRAIL_WIDTH, a, b)
            scene.ngeom += 1

    def close(self) -> None:
        self.renderer.close()


def camera_distance(model, robot) -> float:
    """Distance of the top-down camera that keeps the arm's full reach around the centre of
    mass in view (vertically, the narrower side of a landscape frame), with a margin.

    The reach is the end effector's distance from the base in the plane with every joint at 0
    (the arm stretched), plus the base's half-diagonal."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    base = model.body(robot.base_body).id
    reach = float(np.linalg.norm((data.site(robot.ee_site).xpos - data.xpos[base])[:2]))
    sizes = [model.geom_size[g][:2] for g in range(model.ngeom) if model.geom_bodyid[g] == base]
    half = float(np.max(sizes)) * math.sqrt(2) if sizes else 0.0
    radius = 1.12 * (reach + half)
    fovy = math.radians(model.vis.global_.fovy)
    return radius / math.tan(fovy / 2)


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


def _grid(frames: list[np.ndarray], columns: int) -> np.ndarray:
    rows = math.ceil(len(frames) / columns)
    h, w, _ = frames[0].shape
    canvas = np.zeros((rows * h, columns * w, 3), dtype=np.uint8)
    for i, frame in enumerate(frames):
        r, c = divmod(i, columns)
        canvas[r * h:(r + 1) * h, c * w:(c + 1) * w] = frame
    return canvas


def write_video(path: str | os.PathLike, frames: Iterator[np.ndarray], fps: float,
                size: tuple[int, int], *, gif: bool = False) -> Path:
    """Stream frames into an MP4 (H.264, yuv420p) or a GIF; atomic (temp name, then rename).

    An exception (or Ctrl-C) while rendering leaves no file under ``path``.
    """
    import imageio_ffmpeg

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)  # unique: two renders never share a partial file
    create_exclusive(tmp)
    if gif:
        params = dict(codec="gif", pix_fmt_out="pal8", macro_block_size=1, output_params=[
            "-vf", "split[a][b];[a]palettegen=max_colors=64:stats_mode=diff[p];"
            "[b][p]paletteuse=dither=none:diff_mode=rectangle",
            "-loop", "0"])
    else:
        params = dict(codec="libx264", pix_fmt_out="yuv420p", quality=None, macro_block_size=2,
                      output_params=["-crf", "20", "-preset", "medium",
                                     "-movflags", "+faststart"])
    writer = imageio_ffmpeg.write_frames(str(tmp), size, fps=fps, ffmpeg_log_level="error",
                                         **params)
    try:
        writer.send(None)
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
        writer.close()
        return commit(tmp, path)
    except BaseException:  # Ctrl-C and SIGTERM (gljmpa.app.cli) too: no partial file is left
        writer.close()
        tmp.unlink(missing_ok=True)
        raise


def _gif_size(options: RenderOptions) -> tuple[int, int]:
    """The GIF preview's size: ``gif_width`` wide, the video's aspect, even height."""
    return (options.gif_width,
            max(16, round(options.gif_width * options.height / options.width / 2) * 2))


def render_replay(model, robot, replay: Replay, folder: str | os.PathLike,
                  options: RenderOptions, *, title: str | None = None,
                  progress: Callable[[float], None] | None = None) -> tuple[Path, Path]:
    """video_<inverse>.mp4 and its GIF preview for one replay; returns both paths.

    The preview is rendered at its own size (not downscaled from the video).
    """
    folder = Path(folder)
    name = replay.inverse
    jobs = [(folder / f"video_{name}.mp4", (options.width, options.height), options.fps, False),
            (folder / f"video_{name}.gif", _gif_size(options), options.gif_fps, True)]
    return tuple(_render_jobs(model, robot, replay, jobs, options, title or name, progress))


def write_gif(model, robot, replay: Replay, path: str | os.PathLike,
              options: RenderOptions | None = None, *,
              progress: Callable[[float], None] | None = None) -> Path:
    """Only the GIF preview of a replay (``options.gif_width``, ``options.gif_fps``)."""
    options = options or RenderOptions()
    job = (Path(path), _gif_size(options), options.gif_fps, True)
    return _render_jobs(model, robot, replay, [job], options, replay.inverse, progress)[0]


def _render_jobs(model, robot, replay: Replay, jobs, options: RenderOptions, title: str,
                 progress) -> list[Path]:
    """Render each (path, (width, height), fps, gif) of ``jobs``; one progress over all."""
    duration = float(replay.t[-1])
    total = sum(frame_times(duration, options, fps=fps).size for _, _, fps, _ in jobs)
    done = 0
    written = []
    for path, (width, height), fps, gif in jobs:
        scene = SceneRenderer(model, robot, replay, width, height, title)

        def frames(times, scene=scene):
            nonlocal done
            for when in times:
                yield scene.render(float(when))
                done += 1
                if progress is not None:
                    progress(done / total)

        try:
            written.append(write_video(path, frames(frame_times(duration, options, fps=fps)),
                                       fps, (width, height), gif=gif))
        finally:
            scene.close()
    return written


def render_grid(model, robot, replays: list[Replay], folder: str | os.PathLike,
                options: RenderOptions, *, columns: int = 3,
                progress: Callable[[float], None] | None = None) -> Path:
    """video_grid.mp4: all replays side by side, synchronised in time."""
    columns = min(columns, len(replays))
    rows = math.ceil(len(replays) / columns)
    tile_w = (options.width // columns) // 2 * 2
    tile_h = (options.height // rows) // 2 * 2
    scenes = [SceneRenderer(model, robot, rp, tile_w, tile_h, rp.inverse) for rp in replays]
    duration = max(float(rp.t[-1]) for rp in replays)
    times = frame_times(duration, options)

    def frames():
        for i, when in enumerate(times):
            tiles = [s.render(min(float(when), float(s.replay.t[-1]))) for s in scenes]
            tiles += [np.zeros_like(tiles[0])] * (rows * columns - len(tiles))
            if progress is not None:
                progress((i + 1) / times.size)
            yield _grid(tiles, columns)

    try:
        return write_video(Path(folder) / "video_grid.mp4", frames(), options.fps,
                           (tile_w * columns, tile_h * rows))
    finally:
        for s in scenes:
            s.close()

"""Offline rendering of MuJoCo replays to video (H.264 MP4, yuv420p) and GIF previews.

Frames come from MuJoCo's own offscreen renderer (``mujoco.Renderer``), headless (see
:mod:`gljmpa.validation.gl`), drawn by several renderer processes
(:mod:`gljmpa.validation.frame_pool`) and streamed in order to one encoder (imageio-ffmpeg's
bundled ffmpeg), into a temporary file of a unique name that is renamed onto the final name only
when the video is complete. What a frame shows is :mod:`gljmpa.validation.scene`.

The same input gives the same bytes: the frames do not depend on the number of renderer
processes, and the encoder's thread count, which shapes x264's output, is fixed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

from gljmpa.planner.atomic import commit, create_exclusive, temporary_name

from .frame_pool import FramePool, tile
from .replay_result import Replay
from .scene import Scene, SceneRenderer, camera_distance
from .video_options import RenderOptions

__all__ = ["render_replay", "render_grid", "render_videos", "write_gif", "write_video",
           "Encoder", "frame_times", "SceneRenderer", "camera_distance", "tile"]

#: x264 threads, fixed: x264's output depends on its thread count, which would otherwise follow
#: the machine's core count.
ENCODER_THREADS = 4


def frame_times(duration: float, options: RenderOptions, fps: float | None = None
                ) -> np.ndarray:
    """Simulated times of the video frames: every speed/fps seconds over [0, duration]."""
    fps = options.fps if fps is None else fps
    count = int(math.floor(duration * fps / options.speed + 1e-9)) + 1
    return np.arange(count) * options.speed / fps


class Encoder:
    """One output file fed frame by frame: an MP4 (H.264, yuv420p) or a GIF, written under a
    unique temporary name and renamed onto ``path`` by :meth:`finish`; :meth:`abort` removes it."""

    def __init__(self, path: str | os.PathLike, size: tuple[int, int], fps: float, *,
                 gif: bool = False):
        import imageio_ffmpeg

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = temporary_name(self.path)  # unique: two renders never share a partial file
        create_exclusive(self.tmp)
        if gif:
            params = dict(codec="gif", pix_fmt_out="pal8", macro_block_size=1, output_params=[
                "-vf", "split[a][b];[a]palettegen=max_colors=64:stats_mode=diff[p];"
                "[b][p]paletteuse=dither=none:diff_mode=rectangle",
                "-loop", "0"])
        else:
            params = dict(codec="libx264", pix_fmt_out="yuv420p", quality=None,
                          macro_block_size=2,
                          output_params=["-crf", "20", "-preset", "medium",
                                         "-threads", str(ENCODER_THREADS),
                                         "-movflags", "+faststart"])
        try:
            self._writer = imageio_ffmpeg.write_frames(
                str(self.tmp), size, fps=fps, ffmpeg_log_level="error", **params)
            self._writer.send(None)
        except BaseException:
            self.tmp.unlink(missing_ok=True)
            raise

    def send(self, frame: np.ndarray) -> None:
        self._writer.send(np.ascontiguousarray(frame))

    def finish(self) -> Path:
        self._writer.close()
        return commit(self.tmp, self.path)

    def abort(self) -> None:
        try:
            self._writer.close()
        except Exception:  # noqa: BLE001 — an encoder already broken: its file goes anyway
            pass
        self.tmp.unlink(missing_ok=True)


def write_video(path: str | os.PathLike, frames: Iterator[np.ndarray], fps: float,
                size: tuple[int, int], *, gif: bool = False) -> Path:
    """Stream frames into an MP4 (H.264, yuv420p) or a GIF; atomic (temp name, then rename).

    An exception (or Ctrl-C) while rendering leaves no file under ``path``.
    """
    encoder = Encoder(path, size, fps, gif=gif)
    try:
        for frame in frames:
            encoder.send(frame)
        return encoder.finish()
    except BaseException:  # Ctrl-C and SIGTERM (gljmpa.app.cli) too: no partial file is left
        encoder.abort()
        raise


def _gif_size(options: RenderOptions) -> tuple[int, int]:
    """The GIF preview's size: ``gif_width`` wide but never wider than the video (a preview
    is no larger than what it previews), the video's aspect, even height."""
    width = min(options.gif_width, options.width)
    return width, min(options.height, max(16, round(width * options.height / options.width / 2)
                                          * 2))


def _grid_shape(count: int, columns: int, options: RenderOptions) -> tuple[int, int, int]:
    """(columns, tile width, tile height) of a grid of ``count`` videos in the video's frame."""
    columns = min(columns, count)
    rows = math.ceil(count / columns)
    return columns, (options.width // columns) // 2 * 2, (options.height // rows) // 2 * 2


def render_videos(items: Sequence[tuple[object, object, Replay]], folder: str | os.PathLike,
                  options: RenderOptions, *, videos: bool = True, previews: bool = True,
                  grid: bool = True, columns: int = 3,
                  progress: Callable[[float], None] | None = None) -> list[Path]:
    """The videos of a set of replays, each replay drawn once per frame time.

    ``items`` are ``(model, robot, replay)``: the MuJoCo model to draw, the robot naming its
    joints and sites, the replay. Writes, per replay, video_<inverse>.mp4 (``videos``) and its
    GIF preview video_<inverse>.gif (``previews``), and video_grid.mp4 of all the replays side
    by side (``grid``), each replay's tile holding its last frame once it has ended. Returns the
    paths written, in that order.

    The video frames are drawn at the video's size; the preview and the grid's tiles are those
    drawings cropped to their aspect and scaled down (:func:`gljmpa.validation.scene.view`).
    When the preview's frame rate does not divide the video's, its frames are drawn apart.
    """
    folder = Path(folder)
    scenes = [Scene.of(model, robot, rp, options.width, options.height, rp.inverse)
              for model, robot, rp in items]
    size = (options.width, options.height)
    gif_size = _gif_size(options)
    step = options.fps / options.gif_fps  # video frames per preview frame
    derived = previews and abs(step - round(step)) < 1e-9
    step = round(step) if derived else 0
    cols, tile_w, tile_h = _grid_shape(len(scenes), columns, options) if grid else (1, 0, 0)
    times = [frame_times(s.duration, options) for s in scenes]
    gif_times = [frame_times(s.duration, options, fps=options.gif_fps) for s in scenes]
    steps = max(t.size for t in times)
    encoders: dict[str, Encoder] = {}
    order: list[str] = []

    def encoder(key: str, path: Path, frame_size, fps, gif=False) -> Encoder:
        if key not in encoders:
            encoders[key] = Encoder(path, frame_size, fps, gif=gif)
            order.append(key)
        return encoders[key]

    def requests():
        for k in range(steps):  # frame k of every replay, then the grid's frame k
            for i, scene in enumerate(scenes):
                if k >= times[i].size:
                    continue  # ended: its tile holds
                sizes = [size] if videos else []
                if derived and k % step == 0 and k // step < gif_times[i].size:
                    sizes.append(gif_size)
                if grid:
                    sizes.append((tile_w, tile_h))
                yield i, float(times[i][k]), tuple(sizes)
        if previews and not derived:
            for i in range(len(scenes)):
                yield from ((i, float(t), (gif_size,)) for t in gif_times[i])

    total = sum(1 for _ in requests())
    tiles: list[np.ndarray | None] = [None] * len(scenes)
    done = 0
    try:
        with FramePool(scenes, options.workers) as pool:
            answers = pool.frames(requests())
            for k in range(steps):
                for i, scene in enumerate(scenes):
                    if k >= times[i].size:
                        continue
                    views = list(next(answers))
                    name = scene.title
                    if videos:
                        encoder(f"{i}.mp4", folder / f"video_{name}.mp4", size,
                                options.fps).send(views.pop(0))
                    if derived and k % step == 0 and k // step < gif_times[i].size:
                        encoder(f"{i}.gif", folder / f"video_{name}.gif", gif_size,
                                options.gif_fps, gif=True).send(views.pop(0))
                    if grid:
                        tiles[i] = views.pop(0)
                    done += 1
                    if progress is not None:
                        progress(done / total)
                if grid:
                    encoder("grid", folder / "video_grid.mp4", (tile_w * cols, tile_h *
                            math.ceil(len(scenes) / cols)), options.fps).send(tile(tiles, cols))
            if previews and not derived:
                for i, scene in enumerate(scenes):
                    gif = encoder(f"{i}.gif", folder / f"video_{scene.title}.gif", gif_size,
                                  options.gif_fps, gif=True)
                    for _ in gif_times[i]:
                        gif.send(next(answers)[0])
                        done += 1
                        if progress is not None:
                            progress(done / total)
    except BaseException:  # Ctrl-C and SIGTERM (gljmpa.app.cli) too: no partial file is left
        for enc in encoders.values():
            enc.abort()
        raise
    written = {key: encoders[key].finish() for key in order}
    keys = [f"{i}.{ext}" for i in range(len(scenes)) for ext in ("mp4", "gif")] + ["grid"]
    return [written[key] for key in keys if key in written]


def render_replay(model, robot, replay: Replay, folder: str | os.PathLike,
                  options: RenderOptions, *,
                  progress: Callable[[float], None] | None = None) -> tuple[Path, Path]:
    """video_<inverse>.mp4 and its GIF preview for one replay; returns both paths."""
    mp4, gif = render_videos([(model, robot, replay)], folder, options, grid=False,
                             progress=progress)
    return mp4, gif


def write_gif(model, robot, replay: Replay, path: str | os.PathLike,
              options: RenderOptions | None = None, *,
              progress: Callable[[float], None] | None = None) -> Path:
    """Only a GIF preview of a replay (``options.gif_width``, ``options.gif_fps``), drawn at
    its own size."""
    options = options or RenderOptions()
    size = _gif_size(options)
    scene = Scene.of(model, robot, replay, size[0], size[1], replay.inverse)
    times = frame_times(scene.duration, options, fps=options.gif_fps)
    with FramePool([scene], options.workers) as pool:
        frames = (views[0] for views in pool.frames((0, float(t), (size,)) for t in times))

        def counted():
            for k, frame in enumerate(frames):
                yield frame
                if progress is not None:
                    progress((k + 1) / times.size)

        return write_video(path, counted(), options.gif_fps, size, gif=True)


def render_grid(model, robot, replays: list[Replay], folder: str | os.PathLike,
                options: RenderOptions, *, columns: int = 3,
                progress: Callable[[float], None] | None = None) -> Path:
    """video_grid.mp4 only: all replays side by side, synchronised in time."""
    items = [(model, robot, rp) for rp in replays]
    return render_videos(items, folder, options, videos=False, previews=False,
                         columns=columns, progress=progress)[0]

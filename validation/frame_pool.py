"""Frames drawn by several MuJoCo renderer processes, handed back in order.

Software OpenGL (Mesa's llvmpipe, what a headless machine has) keeps about 1.5 cores busy per
renderer and waits on itself the rest of the time; two renderer processes draw frames ~1.5x as
fast as one, on two cores. A :class:`FramePool` starts ``workers`` renderer processes
(:mod:`gljmpa.validation.worker_process` serving a :class:`Drawer`), gives each every
:class:`~gljmpa.validation.scene.Scene` of the run once, then asks them in turn for chunks of
:data:`CHUNK` requests (a scene, a time, the views wanted), two chunks ahead each;
:meth:`FramePool.frames` yields the views in the order asked, so the encoders can take them as
they come. With ``workers = 1`` the
frames are drawn in this process, by the same :class:`Drawer`.

A frame is a function of its scene and its time only (see :mod:`gljmpa.validation.scene`), so the
frames, and a video encoded from them, are the same bytes whatever the number of workers.
"""

from __future__ import annotations

import collections
import math
import os
from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from .scene import Scene, SceneRenderer, view
from .worker_process import WorkerProcess

#: Frames per request to a worker: enough to amortise the round trip, few enough that memory
#: stays small (8 frames of 1280x720 are 22 MB) and Ctrl-C stops a render promptly.
CHUNK = 8
#: Requests in flight per worker: one drawing, one queued, so that no worker waits on the parent.
AHEAD = 2


#: A request: (scene index, simulated time, the (width, height) of each view wanted).
Request = tuple[int, float, tuple[tuple[int, int], ...]]


class Drawer:
    """The renderers of a run's scenes, each opened when first needed."""

    def __init__(self, scenes: Sequence[Scene]):
        self.scenes, self.renderers = scenes, {}

    def renderer(self, index: int) -> SceneRenderer:
        if index not in self.renderers:
            self.renderers[index] = SceneRenderer.of_scene(self.scenes[index])
        return self.renderers[index]

    def draw(self, requests: Sequence[Request]) -> list[list[np.ndarray]]:
        """For each request, its views of one drawing of the scene at that time."""
        out = []
        for index, when, sizes in requests:
            scene = self.scenes[index]
            frame = self.renderer(index).draw(when)
            lines = scene.caption(when)
            out.append([view(frame, size, lines) for size in sizes])
        return out

    __call__ = draw  # a worker process's request handler

    def close(self) -> None:
        for renderer in self.renderers.values():
            renderer.close()
        self.renderers.clear()


def tile(frames: list[np.ndarray], columns: int) -> np.ndarray:
    """Frames of equal size side by side, ``columns`` per row, black where none is left."""
    rows = math.ceil(len(frames) / columns)
    h, w, _ = frames[0].shape
    canvas = np.zeros((rows * h, columns * w, 3), dtype=np.uint8)
    for i, frame in enumerate(frames):
        r, c = divmod(i, columns)
        canvas[r * h:(r + 1) * h, c * w:(c + 1) * w] = frame
    return canvas


def default_workers() -> int:
    """One renderer process per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class FramePool:
    """Renderer processes for the ``scenes`` of one run; a context manager.

    ``frames(requests)`` yields the views of each request in order. An exception in the caller
    (Ctrl-C too) stops the workers at once.
    """

    def __init__(self, scenes: Sequence[Scene], workers: int | None = None):
        self.scenes = list(scenes)
        self.workers = default_workers() if workers is None else workers
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or (
                self.workers < 1):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self._local = Drawer(self.scenes) if self.workers == 1 else None
        self._pool: list[WorkerProcess] = []
        try:  # start them all, then hand each the scenes (it reads them once it has started)
            for _ in range(self.workers if self._local is None else 0):
                self._pool.append(WorkerProcess("gljmpa.validation.frame_pool:Drawer",
                                                 "renderer process"))
            for worker in self._pool:
                worker.send(self.scenes)
        except BaseException:
            self._kill()
            raise

    def frames(self, requests: Iterable[Request]) -> Iterator[list[np.ndarray]]:
        """The views of each request, in the order of the requests."""
        chunks = _chunks(requests)
        if self._local is not None:
            for chunk in chunks:
                yield from self._local.draw(chunk)
            return
        pool = self._pool
        pending: collections.deque[WorkerProcess] = collections.deque()
        try:
            for k, chunk in enumerate(chunks):  # chunk k goes to worker k mod W, in turn
                worker = pool[k % len(pool)]
                worker.send(chunk)
                pending.append(worker)
                if len(pending) >= AHEAD * len(pool):
                    yield from pending.popleft().answer()
            while pending:
                yield from pending.popleft().answer()
        except BaseException:  # the caller stopped (or a worker failed): no half-read answers
            self._kill()
            raise

    def _kill(self) -> None:
        for worker in self._pool:
            worker.kill()
        self._pool = []

    def close(self) -> None:
        for worker in self._pool:
            worker.stop()
        self._pool = []
        if self._local is not None:
            self._local.close()
            self._local = None

    def __enter__(self) -> FramePool:
        return self

    def __exit__(self, *exc) -> None:
        if exc[0] is not None:
            self._kill()
        self.close()


def _chunks(requests: Iterable[Request]) -> Iterator[list[Request]]:
    chunk: list[Request] = []
    for request in requests:
        chunk.append(request)
        if len(chunk) == CHUNK:
            yield chunk
            chunk = []
    if chunk:
        yield chunk

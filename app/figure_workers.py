"""Figures drawn in helper processes while the command goes on; the files written here.

A command creates a :class:`FigureWriter` when it starts: its helpers
(:class:`~gljmpa.validation.worker_process.WorkerProcess`, fresh interpreters) import matplotlib
and draw a small warm-up figure while the command reads its input and plans.
``submit("gljmpa.app.module:function", args, path)`` asks a helper, in turn, to draw
``function(*args) -> Figure`` and return the PNG's bytes (one thread per helper sends each
request and reads its answer before the next, so that neither side blocks on a full pipe);
:meth:`FigureWriter.finish` writes each file atomically, in the order submitted. The bytes
are those that drawing in this process gives (a test holds the two against each other).
With one worker (or one core), figures are drawn in this process.
"""

from __future__ import annotations

import importlib
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


def drawing(name: str):
    """The function ``"gljmpa.app.module:function"`` names (only gljmpa.app draws)."""
    module, _, function = name.partition(":")
    if not module.startswith("gljmpa.app.") or not function:
        raise ValueError(f"figures are drawn by gljmpa.app functions, not {name!r}")
    return getattr(importlib.import_module(module), function)


class Drawer:
    """A helper's request handler: ``("module:function", args)`` -> PNG bytes. Built at start-up,
    it imports the figure modules and draws one small figure with mathematics (fonts, the TeX
    parser and the PNG writer loaded), so that the first real figure costs only its drawing."""

    def __init__(self, setup=None) -> None:
        from matplotlib.figure import Figure

        from . import paper_figures, validation_figures  # noqa: F401  (their imports, now)
        from .figure_tools import png_bytes

        def warm() -> Figure:
            fig = Figure(figsize=(1, 1), layout="constrained")
            fig.subplots().set_title(r"$J_1^{GLJI\#}$ $\int\|\dot x\|\,dt$ θ")
            return fig

        png_bytes(warm, ())

    def __call__(self, request: tuple) -> bytes:
        from .figure_tools import png_bytes

        name, args = request
        return png_bytes(drawing(name), args)


def _ask(worker, request) -> bytes:
    worker.send(request)
    return worker.answer()


def default_workers() -> int:
    """Two figure processes where there are two cores or more, else none (drawn in-process)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return 2 if cores >= 2 else 1


class FigureWriter:
    """Draw figures in ``workers`` processes (default :func:`default_workers`; 1: in this
    process) and write them atomically on :meth:`finish`. A context manager: leaving it
    stops the helpers and drops figures not yet written."""

    def __init__(self, workers: int | None = None) -> None:
        workers = default_workers() if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 16:
            raise ValueError(f"figure workers must be an integer 1..16, got {workers!r}")
        self._pool: list = []
        self._threads: list[ThreadPoolExecutor] = []
        self._pending: list[tuple[object, Path]] = []  # (bytes or a Future of them, path)
        self._turn = 0
        if workers > 1:
            from gljmpa.validation.worker_process import WorkerProcess

            try:
                for _ in range(workers):
                    self._pool.append(WorkerProcess("gljmpa.app.figure_workers:Drawer",
                                                    "figure process"))
                    self._pool[-1].send(None)
                    self._threads.append(ThreadPoolExecutor(1, "gljmpa-figure"))
            except BaseException:
                self._kill()
                raise

    def submit(self, draw: str, args: tuple, path: str | os.PathLike) -> None:
        """Draw ``function(*args)``, ``draw`` naming it ``"gljmpa.app.module:function"``, as
        the PNG ``path``."""
        path = Path(path)
        if not self._pool:
            from .figure_tools import png_bytes

            self._pending.append((png_bytes(drawing(draw), args), path))
            return
        k = self._turn % len(self._pool)
        self._turn += 1
        self._pending.append((self._threads[k].submit(
            _ask, self._pool[k], (draw, args)), path))

    def finish(self) -> list[Path]:
        """Wait for every figure submitted and write it; returns the paths, in order."""
        from gljmpa.planner.atomic import atomic_write

        written = []
        while self._pending:
            job, path = self._pending[0]
            data = job if isinstance(job, bytes) else job.result()
            self._pending.pop(0)

            def write(tmp: str, data=data) -> None:
                with open(tmp, "wb") as f:
                    f.write(data)

            written.append(atomic_write(path, write))
        return written

    def _kill(self) -> None:
        for worker in self._pool:
            worker.kill()  # a thread waiting on its answer gets an error, not wanted
        self._pool = []

    def close(self) -> None:
        """Stop the helpers (figures submitted and not finished are dropped). A helper holds
        nothing but its drawing stack: it is killed, not left to tear matplotlib down."""
        self._kill()
        for thread in self._threads:
            thread.shutdown(wait=True, cancel_futures=True)
        self._pool, self._threads = [], []
        self._pending.clear()

    def __enter__(self) -> FigureWriter:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is not None:
            self._kill()
        self.close()

"""A helper process that answers requests: MuJoCo renderers, figure drawers.

The process is a fresh interpreter, ``python -c`` of :data:`BOOTSTRAP` with two pipe
descriptors and the parent's ``sys.path`` (so that it imports the same gljmpa). It imports the
handler factory named ``"module:function"``, builds ``handler = factory(setup)`` from the first
message, then answers each request with ``handler(request)`` until it reads ``None`` or its
parent goes away. It never imports the parent's ``__main__`` (a user's script is not run
again, as multiprocessing's spawn would run it), ignores Ctrl-C (the parent's to handle: it
stops its helpers), and writes no file. Messages are pickles between this process and a child
it started, over pipes no one else holds.
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
from multiprocessing.connection import Connection

#: The helper's command line: ``python -c BOOTSTRAP FD_IN FD_OUT SYS_PATH_JSON FACTORY``.
BOOTSTRAP = ("import json, sys; sys.path[:] = json.loads(sys.argv[3]); "
             "from gljmpa.validation.worker_process import serve; "
             "serve(int(sys.argv[1]), int(sys.argv[2]), sys.argv[4])")


def _factory(name: str):
    module, _, attr = name.partition(":")
    if not module.startswith("gljmpa.") or not attr:
        raise ValueError(f"a helper's factory must be a gljmpa function, got {name!r}")
    return getattr(importlib.import_module(module), attr)


def serve(fd_in: int, fd_out: int, factory: str) -> None:
    """Answer the parent's requests until it says stop or goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    requests, answers = Connection(fd_in, writable=False), Connection(fd_out, readable=False)
    try:
        handler = _factory(factory)(requests.recv())
    except EOFError:
        return
    try:
        while True:
            try:
                request = requests.recv()
            except EOFError:
                return
            if request is None:
                return
            try:
                answer = handler(request)
            except Exception as exc:  # reported to the parent, which raises it
                answers.send(("error", f"{type(exc).__name__}: {' '.join(str(exc).split())}"))
                continue
            answers.send(("ok", answer))
    except BrokenPipeError:  # the parent went away
        return
    finally:
        close = getattr(handler, "close", None)
        if close is not None:
            close()


class WorkerProcess:
    """One helper process running ``factory(setup)`` and the two pipes to it."""

    def __init__(self, factory: str, what: str = "helper process"):
        self.what = what
        child_reads, parent_writes = os.pipe()
        parent_reads, child_writes = os.pipe()
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-c", BOOTSTRAP, str(child_reads), str(child_writes),
                 json.dumps(sys.path), factory], pass_fds=(child_reads, child_writes),
                stdin=subprocess.DEVNULL)
        except BaseException:
            for fd in (parent_writes, parent_reads):
                os.close(fd)
            raise
        finally:
            os.close(child_reads)
            os.close(child_writes)
        self.requests = Connection(parent_writes, readable=False)
        self.answers = Connection(parent_reads, writable=False)

    def send(self, message) -> None:
        """The set-up (first message), then one request per answer wanted."""
        self.requests.send(message)

    def answer(self):
        """The answer to the oldest request not yet answered; its error raised here."""
        try:
            kind, detail = self.answers.recv()
        except EOFError:
            code = self.process.wait()
            raise RuntimeError(f"a {self.what} exited (status {code}); its error is "
                               "above") from None
        if kind == "error":
            raise RuntimeError(f"{self.what}: {detail}")
        return detail

    def stop(self) -> None:
        """Ask the helper to finish and wait for it (killed after 10 s)."""
        try:
            self.requests.send(None)
        except OSError:
            pass
        self.requests.close()
        self.answers.close()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()

    def kill(self) -> None:
        """Stop the helper now (on Ctrl-C or an error: its answers are not wanted)."""
        self.process.kill()
        self.process.wait()
        self.requests.close()
        self.answers.close()

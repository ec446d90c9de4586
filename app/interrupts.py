"""Ctrl-C (SIGINT) and SIGTERM stop a command within about a second, whatever it is doing.

Python runs a signal handler only in the main thread, between two bytecodes. A command spends
long stretches in which that does not happen: LLVM optimising a large kernel (numba calls it
through ctypes, one call for minutes), the compiled sweeps (``nogil``, in threads the main
thread waits for), a thread pool's shutdown. And an exception raised inside numba's compiler
or a ctypes callback can be swallowed ("Exception ignored ...") or chained into a
``SystemError``.

So :class:`Guard` does two things:

* the ordinary handlers raise ``KeyboardInterrupt`` (SIGINT) and :class:`Terminated` (SIGTERM)
  in the main thread, which unwinds, removes its partial files and returns 130 / 143; the
  signal is remembered, so that an exception numba made of it, or its loss, still ends the run
  as interrupted, with one line and no traceback;
* with ``watchdog=True`` (the ``gljmpa`` command, never a host program calling ``main``), a
  thread waits on the signal wake-up descriptor (:func:`signal.set_wakeup_fd`: the C-level
  handler writes the signal's number there at once). The long calls above release the GIL, so
  this thread runs; if the main thread has not returned :data:`GRACE` seconds after the
  signal, it removes this process's partial files from the output folders in use
  (:func:`gljmpa.app.outputs.abandon`), prints the line and ends the process with
  ``os._exit(128 + signal)``. Helper processes see their pipes close and stop.

Why a watchdog rather than compiling in a child process: a child would cover the compile only,
not the plan's compiled sweeps nor a replay; the kernels of systems whose functions cannot be
imported are never cached, so a child could not hand them over; and it would add a process's
start-up and memory to every cold run. The watchdog covers every phase at no cost.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading

#: Seconds the main thread has, after a signal, to unwind by itself.
GRACE = 1.0
#: The line printed per signal; files written completely are kept (atomic writes).
LINES = {signal.SIGINT: "gljmpa: interrupted; finished files are kept, partial ones removed",
         signal.SIGTERM: "gljmpa: terminated; finished files are kept, partial ones removed"}


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that partial files are removed as on Ctrl-C."""


class Guard:
    """The signal handling of one command (see the module docstring): a context manager.

    ``signum`` is the first SIGINT / SIGTERM received, or None; :meth:`stopped` prints the one
    line (once per process) and returns the exit status, 130 or 143.
    """

    def __init__(self, *, watchdog: bool = False):
        self.watchdog = watchdog
        self.signum: int | None = None
        self._raised = False
        self._done = threading.Event()
        self._said = threading.Lock()
        self._said_flag = False
        self._previous: dict = {}
        self._sockets: tuple | None = None
        self._previous_fd = -1
        self._previous_hook = None

    # -- the main thread's handlers --------------------------------------------------------

    def _handler(self, signum, frame) -> None:
        if self._raised and self.watchdog:
            return  # already stopping: let the unwinding finish, the watchdog bounds it
        self._raised = True
        self.signum = self.signum or signum
        raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()

    def _unraisable(self, info) -> None:
        """Drop the interrupt that numba's compiler or a ctypes callback could not raise (the
        run still ends as interrupted); pass anything else on."""
        if isinstance(info.exc_value, KeyboardInterrupt | Terminated):
            return
        self._previous_hook(info)

    def __enter__(self) -> Guard:
        if threading.current_thread() is not threading.main_thread():
            return self
        for signum in LINES:
            current = signal.getsignal(signum)
            # SIG_IGN (a background job started so, nohup) stays ignored
            if current is not signal.SIG_IGN:
                self._previous[signum] = signal.signal(signum, self._handler)
        self._previous_hook = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        if self.watchdog and self._previous:
            self._start_watchdog()
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self._done.set()
        if self._sockets is not None:
            signal.set_wakeup_fd(self._previous_fd)
            for sock in self._sockets:
                sock.close()
            self._sockets = None
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous = {}
        if self._previous_hook is not None:
            sys.unraisablehook = self._previous_hook
            self._previous_hook = None

    def caught(self, exc: BaseException) -> bool:
        """Whether ``exc`` ends the command as interrupted: it is KeyboardInterrupt or
        :class:`Terminated` (raised by a signal or by code), or came after a signal."""
        if self.signum is None:
            self.signum = (signal.SIGINT if isinstance(exc, KeyboardInterrupt)
                           else signal.SIGTERM if isinstance(exc, Terminated) else None)
        return self.signum is not None

    def stopped(self) -> int:
        """Print the line of the signal received (once) and return its exit status."""
        self._say(self.signum, watchdog=False)
        return 128 + int(self.signum)

    def _say(self, signum: int, *, watchdog: bool) -> None:
        with self._said:
            if self._said_flag:
                return
            self._said_flag = True
        try:
            if not watchdog:
                print(LINES[signum], file=sys.stderr, flush=True)
                return
            # the watchdog: os.write, since the main thread may hold sys.stderr's lock
            os.write(2, (LINES[signum] + "\n").encode())
        except (OSError, ValueError):
            pass

    # -- the watchdog ----------------------------------------------------------------------

    def _start_watchdog(self) -> None:
        reader, writer = socket.socketpair()
        writer.setblocking(False)
        self._previous_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        self._sockets = (reader, writer)
        threading.Thread(target=self._watch, args=(reader,), name="gljmpa-signals",
                         daemon=True).start()

    def _watch(self, reader: socket.socket) -> None:
        while True:
            try:
                data = reader.recv(64)
            except OSError:
                return
            if not data:  # closed: the command returned
                return
            for signum in data:
                if signum in LINES:
                    self._expire(signum)

    def _expire(self, signum: int) -> None:
        if self.signum is None:
            self.signum = signum
        if self._done.wait(GRACE):
            return
        from . import outputs

        try:
            outputs.abandon()
        finally:
            self._say(self.signum, watchdog=True)
            os._exit(128 + int(self.signum))

"""Ctrl-C and SIGTERM stop every long phase within seconds (issue 24, item 7).

Python runs signal handlers only between bytecodes of the main thread; during a numba/LLVM
compile or a compiled sweep it may not get there for minutes. ``gljmpa`` then stops anyway
(:mod:`gljmpa.app.interrupts`): exit 128 + signal, one line on stderr, no traceback, no partial
file. The bound, :data:`STOP_WITHIN`, is "a second or two" (:data:`~gljmpa.app.interrupts.GRACE`
plus the clean-up) with ample room for a loaded CI machine; the phases interrupted last far
longer than it (a cold compile tens of seconds; the sweep's chunk below about a minute).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from cli_checks import default_sigint

#: Seconds from the signal to the end of the process at most.
STOP_WITHIN = 15.0
#: The phase's first line on stderr (gljmpa.app.plan_command.run_plans).
LOADING = "loading the compiled kernels"
LINES = {signal.SIGINT: "gljmpa: interrupted; finished files are kept, partial ones removed",
         signal.SIGTERM: "gljmpa: terminated; finished files are kept, partial ones removed"}


def _interrupt(argv: list[str], out: Path, signum: int, *, after: float, env=None):
    """Run ``gljmpa argv --out out``, send ``signum`` ``after`` seconds past the line LOADING;
    returns (exit status, stderr lines after LOADING, seconds from the signal to the end)."""
    process = subprocess.Popen([sys.executable, "-m", "gljmpa", *argv, "--out", str(out)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               env=env, preexec_fn=default_sigint)
    lines: list[str] = []
    loading = threading.Event()

    def read() -> None:
        for line in process.stderr:
            lines.append(line.rstrip("\n"))
            if LOADING in line:
                loading.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert loading.wait(120), f"the phase did not start: {lines}"
        time.sleep(after)
        assert process.poll() is None, f"the run ended before the signal: {lines}"
        sent = time.monotonic()
        process.send_signal(signum)
        try:
            process.wait(timeout=STOP_WITHIN + 30)
        except subprocess.TimeoutExpired:
            pass
        elapsed = time.monotonic() - sent
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    reader.join(5)
    after_loading = lines[[i for i, line in enumerate(lines) if LOADING in line][0] + 1:]
    return process.returncode, after_loading, elapsed


def _check_stopped(out: Path, signum: int, code: int, lines: list[str], elapsed: float) -> None:
    assert elapsed < STOP_WITHIN, f"stopped {elapsed:.1f} s after the signal"
    assert code == 128 + signum, lines
    assert lines == [LINES[signum]], lines  # one line: no traceback, no "Exception ignored"
    assert not [p.name for p in out.iterdir() if ".tmp" in p.name], "partial files were left"
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["status"] == "interrupted"
    assert not list(out.glob("plan_*.npz")) and not (out / "summary.json").exists()


def test_ctrl_c_stops_a_cold_compile_at_once(tmp_path):
    """SIGINT one second into the first compile (fresh caches: nothing to load)."""
    env = dict(os.environ, GLJMPA_CACHE_DIR=str(tmp_path / "cache"),
               NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    out = tmp_path / "out"
    code, lines, elapsed = _interrupt(["plan", "--inverse", "GLJI_AB", "--no-figures"], out,
                                      signal.SIGINT, after=1.0, env=env)
    _check_stopped(out, signal.SIGINT, code, lines, elapsed)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_a_long_compiled_sweep_at_once(tmp_path, signum):
    """A signal while the main thread is inside the compiled iteration: 4e5 RK4 steps per
    sweep, about 25 sweeps per compiled chunk (planner.compiled_iteration.CHUNK), a minute or
    more of machine code that never returns to Python in between."""
    out = tmp_path / "out"
    code, lines, elapsed = _interrupt(
        ["plan", "--inverse", "GLJI_AB", "--no-figures", "--integrator", "rk4",
         "--steps", "400000", "--max-steps", "400000"], out, signum, after=4.0)
    _check_stopped(out, signum, code, lines, elapsed)


def test_ctrl_c_on_a_study_stops_its_workers_quietly(tmp_path):
    """Ctrl-C at a terminal signals the whole process group: the Dask nanny and worker
    processes too. They ignore it (the parent stops them): exit 130, one line, no traceback."""
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "gljmpa", "study", "default", "--workers",
                                "1", "--out", str(out)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, start_new_session=True,
                               preexec_fn=default_sigint)
    lines: list[str] = []
    running = threading.Event()

    def read() -> None:
        for line in process.stderr:
            lines.append(line.rstrip("\n"))
            if line.startswith("plans: 1/"):  # a worker has finished a case: it is running
                running.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert running.wait(120), f"no case finished: {lines}"
        sent = time.monotonic()
        os.killpg(process.pid, signal.SIGINT)
        process.wait(timeout=STOP_WITHIN + 30)
        elapsed = time.monotonic() - sent
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    reader.join(5)
    after = lines[[i for i, line in enumerate(lines) if line.startswith("plans: 1/")][0] + 1:]
    after = [line for line in after if not line.startswith("plans: ")]
    assert process.returncode == 130, lines
    assert elapsed < STOP_WITHIN, f"stopped {elapsed:.1f} s after the signal"
    assert after == [LINES[signal.SIGINT]], after  # no traceback, no worker's warning


def test_an_interrupt_does_not_wait_for_the_plans_running_in_threads():
    """plan_many, two plans in threads (here: each waits 60 s, as a compiled sweep would run
    on): Ctrl-C in the main thread, which waits for them, propagates at once."""
    from gljmpa.planner.parallel import plan_many

    release = threading.Event()

    def solve(problem, inverse, options, progress=None):
        release.wait(60)
        return inverse

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    started = time.monotonic()
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            plan_many(solve, None, ["JP", "GLJI_AB"], None, workers=2)
        assert time.monotonic() - started < STOP_WITHIN
    finally:
        release.set()
        timer.cancel()
        signal.signal(signal.SIGINT, previous)


def _signal_then(handle):
    """A command that gets SIGINT and lets ``handle(KeyboardInterrupt)`` decide what of it
    reaches main: what numba's compiler and ctypes callbacks do."""
    def run(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)  # the handler raises here
        except KeyboardInterrupt as exc:
            return handle(exc)
        raise AssertionError("no KeyboardInterrupt")
    return run


def _chained(exc):
    raise SystemError("<built-in function compile> returned a result with an exception set") \
        from exc


@pytest.mark.parametrize("handle", [_chained, lambda exc: 0],
                         ids=["chained into SystemError", "swallowed"])
def test_an_interrupt_numba_chains_or_swallows_still_ends_the_run(monkeypatch, capsys, handle):
    from gljmpa.app import cli, plan_command

    monkeypatch.setattr(plan_command, "run", _signal_then(handle))
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        code = cli.main(["plan"])
    finally:
        signal.signal(signal.SIGINT, previous)
    err = capsys.readouterr().err
    assert code == 130
    assert err.strip() == LINES[signal.SIGINT]  # one line, no traceback


def test_only_distributeds_sync_cancel_race_is_filtered():
    """The filter drops the NameError distributed.utils.sync's cancel callback raises when the
    interrupt comes before its future exists, and nothing else (another NameError, another
    error in a callback named cancel elsewhere)."""
    import logging
    import sys

    from gljmpa.studies.engine import _SYNC_CANCEL_RACE

    def record_of(source: str, filename: str) -> logging.LogRecord:
        namespace: dict = {}
        exec(compile(source, filename, "exec"), namespace)
        try:
            namespace["cancel"]()
        except Exception:  # noqa: BLE001 - the record carries it
            info = sys.exc_info()
        return logging.LogRecord("tornado.application", logging.ERROR, filename, 1,
                                 "Exception in callback", None, info)

    race = "def cancel():\n    if future is not None:\n        pass\n    future = 1\n"
    assert not _SYNC_CANCEL_RACE.filter(record_of(race, "/x/distributed/utils.py"))
    assert _SYNC_CANCEL_RACE.filter(record_of(race, "/x/elsewhere/utils.py"))
    other = "def cancel():\n    raise ValueError('not the race')\n"
    assert _SYNC_CANCEL_RACE.filter(record_of(other, "/x/distributed/utils.py"))

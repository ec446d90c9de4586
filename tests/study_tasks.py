"""Task functions for tests/test_study_engine.py, importable by Dask worker processes.

pytest puts tests/ on ``sys.path`` (its default import mode) and LocalCluster workers inherit
it, so they unpickle these functions by reference. Run as a script (``python study_tasks.py
JOURNAL LOG_DIR N SLEEP WORKERS``) it is the driver of the subprocess tests: its functions are
then in ``__main__``, which cloudpickle sends to the workers by value.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

#: Columns of :func:`arithmetic` rows.
ARITHMETIC_COLUMNS = ("i", "x", "root", "even", "pair", "note")

#: Columns of :func:`logged` rows.
LOGGED_COLUMNS = ("value",)


def arithmetic(payload: dict) -> dict:
    """A row computed from ``payload["i"]`` alone: floats, a bool, a list, a quoted string."""
    i = payload["i"]
    return {"i": i, "x": i / 7, "root": (i / 7) ** 0.5, "even": i % 2 == 0,
            "pair": [i, i / 3], "note": None if i % 3 else f'multiple of 3, "{i}"'}


def log_execution(log_dir: str, name: str) -> None:
    """Append one line to ``log_dir/name.log``, durably: one file per key counts its runs."""
    with open(Path(log_dir) / f"{name}.log", "a", encoding="utf-8") as handle:
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        os.fsync(handle.fileno())


def executions(log_dir: str | os.PathLike, name: str) -> int:
    """How many times :func:`logged` ran for ``name``."""
    path = Path(log_dir) / f"{name}.log"
    return len(path.read_text(encoding="utf-8").splitlines()) if path.exists() else 0


def logged(payload: dict) -> dict:
    """Log the run, sleep ``payload["sleep"]`` s, then raise, kill the process, or return."""
    log_execution(payload["log_dir"], payload["name"])
    time.sleep(payload.get("sleep", 0.0))
    if payload.get("raise"):
        raise ValueError(f"task {payload['name']} was told to raise")
    if payload.get("exit"):
        os._exit(1)  # the worker process dies mid-task, as on a segfault
    if payload.get("interrupt"):
        raise KeyboardInterrupt
    return {"value": payload["value"]}


def logged_tasks(log_dir: str, n: int, sleep: float) -> list[tuple[str, dict]]:
    """``n`` tasks ``t00``, ``t01``, … for :func:`logged`, value ``10 * index``."""
    return [(f"t{index:02d}", {"log_dir": log_dir, "name": f"t{index:02d}", "sleep": sleep,
                               "value": 10 * index}) for index in range(n)]


def run_logged(journal_path: str, log_dir: str, n: int, sleep: float, workers: int) -> None:
    """Driver for the subprocess tests: :func:`logged_tasks` on a LocalCluster."""
    from gljmpa.studies.engine import journal_columns, run_tasks
    from gljmpa.studies.table import Journal

    journal = Journal(journal_path, journal_columns(LOGGED_COLUMNS))
    report = run_tasks(logged_tasks(log_dir, n, sleep), logged, journal=journal,
                       workers=workers, progress=None, label="resume")
    print(report, file=sys.stderr)


if __name__ == "__main__":
    run_logged(sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5]))

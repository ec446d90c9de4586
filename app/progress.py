"""Progress for long runs, on stderr: tqdm bars on a terminal, one line per task otherwise."""

from __future__ import annotations

import math
import sys
import time

from tqdm import tqdm


class _Progress:
    """A 0–100 % tqdm bar; where stderr is no terminal (logs, CI), a line when a task ends."""

    def __init__(self, label: str, *, enabled: bool, bar_format: str,
                 position: int | None = None):
        self.label, self.enabled = label, enabled
        self.started = time.perf_counter()
        # disable=None: tqdm switches itself off when stderr is not a terminal. ``position``
        # gives concurrent bars (plans in threads) a line each.
        self.bar = tqdm(total=100, desc=label, unit="%", disable=None if enabled else True,
                        leave=True, mininterval=0.1, bar_format=bar_format, position=position)

    def _advance(self, fraction: float) -> bool:
        percent = int(100 * min(max(fraction, 0.0), 1.0))
        if percent <= self.bar.n:
            return False
        self.bar.update(percent - self.bar.n)
        return True

    def close(self, status: str = "done") -> None:
        self.bar.set_postfix_str(status, refresh=False)
        self.bar.close()
        if self.enabled and self.bar.disable:
            print(f"{self.label.strip()}: {status} "
                  f"({time.perf_counter() - self.started:.1f} s)", file=sys.stderr, flush=True)


class ErrorProgress(_Progress):
    """Fills as log ‖e‖ falls from ‖e0‖ to tol — the number of iterations is not known ahead."""

    def __init__(self, label: str, tol: float, *, enabled: bool = True,
                 position: int | None = None):
        super().__init__(f"{label:>8}", enabled=enabled, position=position,
                         bar_format="{desc} {bar} {n_fmt}% {postfix}")
        self.tol = tol
        self.e0: float | None = None

    def __call__(self, iteration: int, error_norm: float) -> None:
        if self.e0 is None:
            self.e0 = max(error_norm, self.tol * (1 + 1e-12))
        span = math.log(self.e0 / self.tol)
        done = math.log(self.e0 / max(error_norm, self.tol)) / span if span > 0 else 1.0
        if self._advance(done):
            self.bar.set_postfix_str(f"θ = {iteration}, ‖e‖ = {error_norm:.2e}")


class FractionProgress(_Progress):
    """For work whose done fraction is known (a replay, a render)."""

    def __init__(self, label: str, *, enabled: bool = True):
        super().__init__(label, enabled=enabled, bar_format="{desc} {bar} {n_fmt}% {elapsed}")

    def __call__(self, fraction: float) -> None:
        self._advance(fraction)


class TaskProgress:
    """A tqdm bar over a study's tasks on a terminal; elsewhere (logs, CI) one stderr line per
    finished task. Made by :func:`task_progress` for :func:`gljmpa.studies.engine.run_tasks`."""

    def __init__(self, label: str, total: int, skipped: int, *, enabled: bool = True):
        self.label, self.total, self.enabled = label, total, enabled
        self.done, self.failed = skipped, 0  # a resumed study counts from where it stopped
        self.started = time.perf_counter()
        # disable=None: tqdm switches itself off when stderr is not a terminal.
        self.bar = tqdm(total=total, initial=skipped, desc=label, unit="task",
                        disable=None if enabled else True, leave=True, mininterval=0.1)

    def __call__(self, key: str, status: str) -> None:
        self.done += 1
        self.failed += status != "ok"
        self.bar.update(1)
        if self.failed:
            self.bar.set_postfix_str(f"{self.failed} failed", refresh=False)
        if self.enabled and self.bar.disable:
            print(f"{self.label}: {self.done}/{self.total} {key} {status} "
                  f"({time.perf_counter() - self.started:.1f} s)", file=sys.stderr, flush=True)

    def close(self) -> None:
        self.bar.close()


def task_progress(enabled: bool):
    """The engine's progress factory: a :class:`TaskProgress` per run, or None when off."""
    if not enabled:
        return None
    return lambda label, total, skipped: TaskProgress(label, total, skipped)

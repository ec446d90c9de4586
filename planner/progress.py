"""Progress bars for long runs (tqdm, on stderr)."""

from __future__ import annotations

import math

from tqdm import tqdm


class ErrorProgress:
    """A bar that fills as log ‖e‖ falls from ‖e0‖ to tol — iterations are not known ahead."""

    def __init__(self, label: str, tol: float, *, enabled: bool = True):
        self.tol = tol
        self.e0: float | None = None
        # disable=None: tqdm switches itself off when stderr is not a terminal.
        self.bar = tqdm(total=100, desc=f"{label:>8}", unit="%",
                        disable=None if enabled else True, leave=True, mininterval=0.1,
                        bar_format="{desc} {bar} {n_fmt}% {postfix}")

    def __call__(self, iteration: int, error_norm: float) -> None:
        if self.e0 is None:
            self.e0 = max(error_norm, self.tol * (1 + 1e-12))
        span = math.log(self.e0 / self.tol)
        done = math.log(self.e0 / max(error_norm, self.tol)) / span if span > 0 else 1.0
        percent = int(100 * min(max(done, 0.0), 1.0))
        if percent > self.bar.n:
            self.bar.set_postfix_str(f"θ = {iteration}, ‖e‖ = {error_norm:.2e}", refresh=False)
            self.bar.update(percent - self.bar.n)

    def close(self, status: str) -> None:
        self.bar.set_postfix_str(status, refresh=False)
        self.bar.close()


class FractionProgress:
    """A bar for work whose done fraction is known (a replay, a render)."""

    def __init__(self, label: str, *, enabled: bool = True):
        self.bar = tqdm(total=100, desc=label, unit="%", disable=None if enabled else True,
                        leave=True, mininterval=0.2, bar_format="{desc} {bar} {n_fmt}% {elapsed}")

    def __call__(self, fraction: float) -> None:
        percent = int(100 * min(max(fraction, 0.0), 1.0))
        if percent > self.bar.n:
            self.bar.update(percent - self.bar.n)

    def close(self) -> None:
        self.bar.close()

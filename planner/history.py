"""The per-iteration log of a plan, filled as the iteration (13) or the flow's path goes."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .evaluation import Evaluation
from .glji import sigma_min
from .result import History

#: Called as progress(iteration, error_norm) after every recorded iterate.
ProgressCallback = Callable[[int, float], None]


class HistoryRecorder:
    """Appends one entry per recorded iterate λ_θ and one step norm per step between them."""

    def __init__(self, progress: ProgressCallback | None = None):
        self.progress = progress
        self.clear()

    def clear(self) -> None:
        self.errors: list[float] = []
        self.lengths: list[float] = []
        self.energies: list[float] = []
        self.sigmas: list[float] = []
        self.step_norms: list[float] = []
        self.projected: list[float] = []

    @classmethod
    def continuing(cls, history: History, progress: ProgressCallback | None = None
                   ) -> HistoryRecorder:
        """A recorder holding ``history`` so far, to append to."""
        recorder = cls(progress)
        recorder.errors = history.error_norm.tolist()
        recorder.lengths = history.length.tolist()
        recorder.energies = history.energy.tolist()
        recorder.sigmas = history.sigma_min.tolist()
        recorder.step_norms = history.step_norm.tolist()
        recorder.projected = history.projected_gradient.tolist()
        return recorder

    def record(self, ev: Evaluation, index: int | None = None, *,
               projected_gradient: float | None = None) -> None:
        """Log the iterate ``ev`` (with the norm of its projected gradient, for the descent's
        iterates); report it to ``progress`` under ``index`` if given."""
        self.errors.append(ev.e_norm)
        self.lengths.append(ev.sweep.length)
        self.energies.append(ev.sweep.energy)
        self.sigmas.append(sigma_min(ev.J))
        if projected_gradient is not None:
            self.projected.append(float(projected_gradient))
        if index is not None and self.progress is not None:
            self.progress(index, self.errors[-1])

    def step(self, norm: float) -> None:
        """Log ‖λ_{θ+1} − λ_θ‖₂."""
        self.step_norms.append(float(norm))

    @property
    def first_error(self) -> float:
        return self.errors[0]

    def __len__(self) -> int:
        return len(self.errors)

    def history(self) -> History:
        """The log as arrays; a step norm per pair of consecutive iterates."""
        return History(error_norm=np.array(self.errors), length=np.array(self.lengths),
                       energy=np.array(self.energies), sigma_min=np.array(self.sigmas),
                       step_norm=np.array(self.step_norms[:len(self.errors) - 1]),
                       projected_gradient=np.array(self.projected, dtype=float))

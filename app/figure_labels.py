"""What the paper's figures need of a problem, in a form that pickles to a helper process."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Labels:
    """What the paper's figures need of a problem (a problem may hold closures that do not
    pickle to a helper process)."""

    name: str
    y_d: np.ndarray
    input_labels: tuple
    state_labels: tuple
    output_labels: tuple

    @classmethod
    def of(cls, problem) -> Labels:
        if isinstance(problem, cls):
            return problem
        system = problem.system
        return cls(problem.name, np.array(problem.y_d, dtype=float),
                   tuple(system.input_labels), tuple(system.state_labels),
                   tuple(system.output_labels))

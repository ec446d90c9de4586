"""One inverse planned from several initial guesses, the best converged plan kept.

Each start aims somewhere (e.g. at one inverse-kinematics branch and winding of the joints) and
may carry a lower bound on the score of any plan ending there (the straight-line distance, for
the length). The starts are planned in threads, a batch of ``workers`` at a time in order of
increasing bound; a start whose bound is not below the best score found so far is skipped
(branch and bound: a plan ending where it aims cannot beat the best). The score is the
objective's value when the plan has one, else the trajectory length.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .parallel import default_workers
from .result import PlanResult


@dataclass(frozen=True)
class Start:
    """An initial guess λ0 with its label and a lower bound on the score of plans that end
    where it aims (0: none known)."""

    label: str
    lambda0: np.ndarray
    bound: float = 0.0


@dataclass(frozen=True)
class Tried:
    """What became of one start: its plan's status and score, or ``pruned`` by the bound."""

    label: str
    bound: float
    status: str
    score: float | None
    branch: str | None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def score(result: PlanResult) -> float:
    """The objective's value of a plan with one, else its length."""
    return float(result.objective_value if result.objective_value is not None
                 else result.length)


def plan_best(solve: Callable[..., PlanResult], problem, inverse, options,
              starts: Sequence[Start], *, workers: int | None = None,
              branch_of: Callable[[np.ndarray], str] | None = None
              ) -> tuple[PlanResult, list[Tried]]:
    """``solve(problem, inverse, options, lambda0=start.lambda0)`` for the starts (module
    docstring); returns the best converged plan, or when none converged the plan of the start
    with the smallest bound (``start`` and ``branch`` set, ``wall_time`` the whole search), and
    what became of every start. Its ``sweeps`` and ``wall_time`` are those of the whole
    search."""
    if not starts:
        raise ValueError("plan_best needs at least one start")
    started = time.perf_counter()
    order = sorted(starts, key=lambda s: s.bound)
    workers = default_workers(len(order)) if workers is None else max(1, int(workers))
    best: PlanResult | None = None
    first: PlanResult | None = None
    sweeps = 0
    tried: list[Tried] = []

    def one(start: Start) -> PlanResult:
        return solve(problem, inverse, options, lambda0=start.lambda0)

    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="gljmpa-start") as pool:
        position = 0
        while position < len(order):
            limit = math.inf if best is None else score(best)
            batch = []
            while position < len(order) and len(batch) < workers:
                start = order[position]
                position += 1
                if start.bound >= limit:
                    tried.append(Tried(start.label, start.bound, "pruned", None, None))
                else:
                    batch.append(start)
            for start, result in zip(batch, pool.map(one, batch), strict=True):
                branch = branch_of(result.trajectory.x[-1]) if branch_of is not None else None
                tried.append(Tried(start.label, start.bound, result.status.value,
                                   score(result), branch))
                sweeps += result.sweeps
                labelled = dataclasses.replace(result, start=start.label, branch=branch)
                first = first or labelled
                if result.converged and (best is None or score(result) < score(best)):
                    best = labelled
    chosen = best or first
    return dataclasses.replace(chosen, sweeps=sweeps,
                               wall_time=time.perf_counter() - started), tried

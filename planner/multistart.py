"""One inverse planned from several initial guesses, the best converged plan kept.

Each start aims somewhere (e.g. at one inverse-kinematics branch and winding of the joints) and
may carry a lower bound on the score of any plan ending there (the straight-line distance, for
the length). The starts are planned in threads, a batch of ``workers`` at a time in order of
increasing bound; a start whose bound is not below the best score found so far is skipped
(branch and bound: a plan ending where it aims cannot beat the best). The score is the
objective's value when the plan has one, else the trajectory length.

Where a plan ends is decided by the plan, not by the start: a start aimed at one branch may
converge to an end state of another (which one can turn on the last bits of the arithmetic
for a start far from its end state). Every start's record says both, the branch it aimed at and
the branch its plan ended in. With a ``target`` branch, only plans that *end* in it count: the
best is the best of those, the bound prunes against it alone, and when no plan ends there the
result says so (:attr:`~gljmpa.planner.result.Status.OTHER_BRANCH`) instead of passing off
another branch's plan.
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
from .result import STATUS_MESSAGE, PlanResult, Status


@dataclass(frozen=True)
class Start:
    """An initial guess λ0 with its label, a lower bound on the score of plans that end
    where it aims (0: none known) and the branch it aims at (None: not known)."""

    label: str
    lambda0: np.ndarray
    bound: float = 0.0
    aim: str | None = None


@dataclass(frozen=True)
class Tried:
    """What became of one start: its plan's status and score, or ``pruned`` by the bound;
    ``aim`` the branch the start aimed at, ``branch`` the one its plan ended in (None when
    pruned or unknown), ``counted`` whether the plan was a candidate for the best (converged,
    and ended in the target branch when there is one)."""

    label: str
    bound: float
    status: str
    score: float | None
    branch: str | None
    aim: str | None = None
    counted: bool = False

    def to_dict(self) -> dict:
        """JSON-ready; a non-finite score (a diverged plan: its status says so) is None."""
        data = dataclasses.asdict(self)
        if data["score"] is not None and not math.isfinite(data["score"]):
            data["score"] = None
        return data


def score(result: PlanResult) -> float:
    """The objective's value of a plan with one, else its length."""
    return float(result.objective_value if result.objective_value is not None
                 else result.length)


def in_target(result: PlanResult, branch: str | None, target: str | None,
              detail: str = "") -> PlanResult:
    """``result``, or when it converged to an end outside the ``target`` branch the same plan
    with status OTHER_BRANCH and a message naming both branches (and ``detail``); without a
    target, as it is."""
    if target is None or not result.converged or branch == target:
        return result
    said = f"asked for {target}, x(T) is in {branch}" + (f"; {detail}" if detail else "")
    return dataclasses.replace(result, status=Status.OTHER_BRANCH,
                               message=f"{STATUS_MESSAGE[Status.OTHER_BRANCH]} ({said}; "
                                       f"{result.message})")


def plan_best(solve: Callable[..., PlanResult], problem, inverse, options,
              starts: Sequence[Start], *, workers: int | None = None,
              branch_of: Callable[[np.ndarray], str] | None = None,
              target: str | None = None) -> tuple[PlanResult, list[Tried]]:
    """``solve(problem, inverse, options, lambda0=start.lambda0)`` for the starts (module
    docstring); returns the best counted plan (converged, and ending in ``target`` when given),
    and what became of every start. Without a counted plan it returns the best converged plan
    with status OTHER_BRANCH (it ends outside ``target``; the message says how many starts
    ended where), or when none converged the plan of the start with the smallest bound.
    The returned plan has ``start`` and ``branch`` set; its ``sweeps`` and ``wall_time`` are
    those of the whole search."""
    if not starts:
        raise ValueError("plan_best needs at least one start")
    if target is not None and branch_of is None:
        raise ValueError("plan_best: a target branch needs branch_of")
    started = time.perf_counter()
    order = sorted(starts, key=lambda s: s.bound)
    workers = default_workers(len(order)) if workers is None else max(1, int(workers))
    best: PlanResult | None = None  # the best counted plan
    elsewhere: PlanResult | None = None  # the best converged plan outside the target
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
                    tried.append(Tried(start.label, start.bound, "pruned", None, None,
                                       start.aim))
                else:
                    batch.append(start)
            for start, result in zip(batch, pool.map(one, batch), strict=True):
                branch = branch_of(result.trajectory.x[-1]) if branch_of is not None else None
                counted = result.converged and (target is None or branch == target)
                tried.append(Tried(start.label, start.bound, result.status.value,
                                   score(result), branch, start.aim, counted))
                sweeps += result.sweeps
                labelled = dataclasses.replace(result, start=start.label, branch=branch)
                first = first or labelled
                if counted and (best is None or score(result) < score(best)):
                    best = labelled
                elif (result.converged and not counted
                      and (elsewhere is None or score(result) < score(elsewhere))):
                    elsewhere = labelled
    chosen = best
    if chosen is None and elsewhere is not None:
        ended = ", ".join(sorted({t.branch for t in tried if t.status == "converged"}))
        failed = sum(t.status not in ("converged", "pruned") for t in tried)
        chosen = in_target(elsewhere, elsewhere.branch, target,
                           f"no start's plan ended there: the converged ones ended in {ended}"
                           f", {failed} failed; kept the best of them, from "
                           f"{elsewhere.start!r}")
    chosen = chosen or first
    return dataclasses.replace(chosen, sweeps=sweeps,
                               wall_time=time.perf_counter() - started), tried

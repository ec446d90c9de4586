"""Converged starts grouped by the inverse-kinematics branch their trajectory ends in.

A branch's best and its minima come from the starts that *end* in it, wherever they aimed: a
start aimed at one branch that converges in another counts for the other (and is counted as
``strayed`` in the branch it aimed at).

Within a branch, two minima are the same local minimum when their values agree to
``same_value_rtol`` relative and their λ to ``same_lambda_rtol`` relative; minima are compared
with the representatives of the clusters found so far, in order of increasing value.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from .options import OptimalOptions
from .result import (
    BRANCH_MESSAGE,
    BranchOptimum,
    BranchStatus,
    ObjectiveOptimum,
    StartOutcome,
)

#: A best length below the branch's lower bound by more than this (relative) is flagged.
BOUND_RTOL = 1e-9


def same_minimum(a: StartOutcome, b: StartOutcome, options: OptimalOptions) -> bool:
    """Values within same_value_rtol and λ within same_lambda_rtol (relative, 2-norm)."""
    value_close = abs(a.value - b.value) <= options.same_value_rtol * max(abs(a.value),
                                                                           abs(b.value))
    lam_close = (np.linalg.norm(a.lam - b.lam)
                 <= options.same_lambda_rtol * max(np.linalg.norm(a.lam), np.linalg.norm(b.lam)))
    return bool(value_close and lam_close)


def branch_optima(outcomes: list[StartOutcome], objective: str, options: OptimalOptions,
              lower_bound: Callable[[str], float] | None) -> list[BranchOptimum]:
    groups: dict[str, list[StartOutcome]] = {}
    for o in outcomes:
        if o.converged:
            groups.setdefault(o.branch, []).append(o)
    aimed = {b: sum(o.aim == b for o in outcomes) for b in groups}
    strayed = {b: sum(o.aim == b and o.strayed for o in outcomes) for b in groups}
    result = []
    for branch, members in groups.items():
        members = sorted(members, key=lambda o: o.value)  # stable: ties keep the start order
        representatives: list[StartOutcome] = []
        for o in members:
            if not any(same_minimum(o, rep, options) for rep in representatives):
                representatives.append(o)
        best = members[0]
        bound = 0.0 if lower_bound is None else float(lower_bound(branch))
        if not math.isfinite(bound):
            raise ValueError(f"lower_bound({branch!r}) is not finite: {bound!r}")
        below = best.length < bound * (1.0 - BOUND_RTOL)
        status = BranchStatus.BELOW_BOUND if below else BranchStatus.OK
        message = (f"{BRANCH_MESSAGE[status]} (length {best.length:.9g}, lower bound "
                   f"{bound:.9g}, from start {best.label!r})")
        result.append(BranchOptimum(
            branch=branch, objective=objective, value=best.value, length=best.length,
            lam=best.lam.copy(), lower_bound=bound, starts=len(members),
            distinct_minima=len(representatives), status=status, message=message,
            constraint_violation=best.constraint_violation, energy=best.energy,
            kinetic=best.kinetic, x_T=best.x_T.copy(), best_start=best.label,
            aimed=aimed[branch], strayed=strayed[branch]))
    return sorted(result, key=lambda b: b.value)


def with_also(branch: BranchOptimum, others: list[tuple[str, list[StartOutcome]]]
               ) -> BranchOptimum:
    found = []
    for obj, outcomes in others:
        members = [o for o in outcomes if o.converged and o.branch == branch.branch]
        if members:
            best = min(members, key=lambda o: o.value)
            found.append(ObjectiveOptimum(objective=obj, value=best.value, length=best.length,
                                          energy=best.energy, kinetic=best.kinetic,
                                          lam=best.lam.copy(), starts=len(members)))
    return dataclasses.replace(branch, also=tuple(found))

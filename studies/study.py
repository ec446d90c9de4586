"""Running a study: plans for every case, then the optimizer for every problem, then tables.

Output folder (every file but the journals written atomically)::

    study.json            the study file's settings (studies.fingerprint): a rerun resumes only
                          the same study, unless asked to add to the folder
    cases.journal.csv     plan rows as they finish (append-only; a rerun resumes from it)
    optimal.journal.csv   optimizer rows as they finish
    cases.csv             the final table: one row per case, in expansion order, with the
                          case's parameters, its plan, and its problem's optimizer lengths
    optimal.csv           one row per problem
    summary.json          the verdict on the conjecture (studies.summary), run figures

The figures (``fig_*.png``) are the application layer's (:mod:`gljmpa.app.study_figures`).

Two stages rather than one task graph: the optimizer of a problem starts from every GLJMPA
solution of that problem, so it waits for them; keeping the stages apart keeps each resumable
on its own journal. The same study file gives the same tables in process or on any cluster.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from gljmpa.planner.atomic import write_json

from .cases import Case, expand_cases
from .engine import WORKER_TIMEOUT, ProgressFactory, RunReport, journal_columns, run_tasks
from .fingerprint import check_folder
from .spec import StudySpec
from .table import Journal, write_table
from .table import cell_number as _number
from .tasks import (
    CONSTRAINT_COLUMNS,
    OPTIMAL_COLUMNS,
    PLAN_COLUMNS,
    OptimalTask,
    run_optimal_task,
    run_plan_case,
)

#: Plan results a GLJMPA solution must have to seed the optimizer.
CONVERGED = "converged"


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did: the engine's reports, the final rows and where they are."""

    out: Path
    cases: int
    plans: RunReport
    optimal: RunReport | None
    summary: dict
    rows: list[dict]


def optimal_tasks(spec: StudySpec, cases: list[Case], plans: Mapping[str, Mapping]
                  ) -> list[tuple[str, OptimalTask]]:
    """One optimizer task per problem, started (besides λ0, the branch warm starts and the
    random starts) from the ``plan_starts`` shortest converged GLJMPA solutions of that
    problem in each IK branch they reached (labelled ``weighting/guess/method``; identical
    λ counted once; ties broken by case order). A task's key digests everything that decides
    its row (:attr:`OptimalTask.key`), so a row is reused only for the same work."""
    by_problem: dict[str, list[Case]] = {}
    for case in cases:
        if case.rejected is None:
            by_problem.setdefault(case.problem_key, []).append(case)
    tasks = []
    for key, members in by_problem.items():
        per_branch: dict[str, list] = {}
        for case in members:
            row = plans.get(case.key, {})
            if row.get("plan_status") != CONVERGED or not row.get("lambda"):
                continue
            label = f"{case.weighting_name}/{case.guess}/{case.method}"
            if case.gamma is not None:
                label += f"({case.gamma:g})"
            if case.objective is not None:
                label += f"/{case.objective}"
            per_branch.setdefault(row.get("branch", ""), []).append(
                (_number(row["length"]), case.index, label, tuple(json.loads(row["lambda"]))))
        starts, seen = [], set()
        for branch in sorted(per_branch):
            chosen = 0
            for _, _, label, lam in sorted(per_branch[branch]):
                if chosen >= spec.optimizer.plan_starts:
                    break
                if lam not in seen:
                    seen.add(lam)
                    starts.append((label, lam))
                    chosen += 1
        task = OptimalTask(case=members[0], starts=tuple(starts),
                           random_starts=spec.optimizer.random_starts, seed=spec.study.seed,
                           lifts=spec.optimizer.lifts)
        tasks.append((task.key, task))
    return tasks


def final_rows(cases: list[Case], plans: Mapping[str, Mapping],
               optimal: Mapping[str, Mapping]) -> list[dict]:
    """The case table: parameters, plan results, and the optimizer's lengths for the problem
    (best over branches, and best in the branch the plan reached) with their ratios."""
    rows = []
    for case in cases:
        plan_row = dict(plans.get(case.key, {}))
        row = {"key": case.key, **case.row(), "status": plan_row.pop("status", "missing"),
               "error": plan_row.pop("error", None)}
        plan_row.pop("key", None)
        row.update(plan_row)
        opt = optimal.get(case.problem_key, {})
        best = _number(opt.get("opt_length"))
        branch = plan_row.get("branch") or ""
        same = _number(opt.get(f"opt_{branch}_length".replace("-", "_")))
        length = _number(plan_row.get("length"))
        converged = plan_row.get("plan_status") == CONVERGED
        row.update({
            "opt_length": opt.get("opt_length"), "opt_branch": opt.get("opt_branch"),
            "opt_same_branch_length": None if math.isnan(same) else same,
            "length_over_opt": length / best if converged and best > 0 else None,
            "length_over_same_branch_opt": length / same if converged and same > 0 else None,
        })
        rows.append(row)
    return rows


#: The plan columns of journals written before the constraint figures (tasks.CONSTRAINT_COLUMNS)
#: were added: such a journal resumes, its rows' new cells empty (they had no constraints: the
#: SRC's, or an MJCF robot's unconstrained plans, keyed as constraints = "none" cases are).
EARLIER_PLAN_COLUMNS = tuple(c for c in PLAN_COLUMNS if c not in CONSTRAINT_COLUMNS)

TABLE_COLUMNS = (
    "key", "index", "problem_key", "model", "target_phi", "target_x", "target_y", "target",
    "x0", "a3", "momentum", "T", "harmonics", "weighting_name", "weighting", "method", "gamma",
    "tol", "max_iter", "max_steps", "objective", "guess", "rejected", "constraints", "status",
    "error", *PLAN_COLUMNS,
    "opt_length", "opt_branch", "opt_same_branch_length", "length_over_opt",
    "length_over_same_branch_opt",
)


def run_study(spec: StudySpec, out: str | Path, *, scheduler: str | None = None,
              workers: int | None = None, in_process: bool = False,
              progress: ProgressFactory | None = None, add: bool = False,
              worker_timeout: float = WORKER_TIMEOUT) -> StudyRun:
    """Run (or resume) ``spec`` into the folder ``out``; see the module docstring.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running Dask scheduler; default: a LocalCluster with ``workers``
        processes (one per core).
    in_process : bool
        Run every task here, in turn (the reference; no Dask).
    progress : callable, optional
        The engine's progress factory (:data:`gljmpa.studies.engine.ProgressFactory`).
    add : bool
        Add this study's cases to a folder made by another study (else that is an error).
    worker_timeout : float
        Seconds the cluster may have no worker before the run stops with an error.

    Raises
    ------
    StudyFolderError
        ``out`` was made by a different study (the message names the settings that differ)
        and ``add`` is False.
    """
    from .summary import summarize

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    check_folder(spec, out, add=add)
    cases = expand_cases(spec)
    engine = {"scheduler": scheduler, "workers": workers, "in_process": in_process,
              "progress": progress, "worker_timeout": worker_timeout}
    plan_journal = Journal(out / "cases.journal.csv", journal_columns(PLAN_COLUMNS),
                           earlier=(journal_columns(EARLIER_PLAN_COLUMNS),))
    plans_report = run_tasks([(c.key, c) for c in cases], run_plan_case, journal=plan_journal,
                             label="plans", **engine)
    plans = plan_journal.done()
    optimal_report, optimal = None, {}
    if spec.optimizer.enabled:
        opt_journal = Journal(out / "optimal.journal.csv", journal_columns(OPTIMAL_COLUMNS))
        tasks = optimal_tasks(spec, cases, plans)
        optimal_report = run_tasks(tasks, run_optimal_task, journal=opt_journal,
                                   label="optimizer", **engine)
        done = opt_journal.done()
        optimal = {task.case.problem_key: done[key] for key, task in tasks if key in done}
        write_table(out / "optimal.csv", optimal.values(), journal_columns(OPTIMAL_COLUMNS),
                    "key")
    rows = final_rows(cases, plans, optimal)
    write_table(out / "cases.csv", rows, TABLE_COLUMNS, lambda r: int(r["index"]))
    summary = summarize(rows)
    summary["study"] = {"name": spec.study.name, "seed": spec.study.seed,
                        "source": spec.source, "cases": len(cases)}
    summary["run"] = {
        "wall_seconds": time.perf_counter() - started,
        "plans": _report(plans_report),
        "optimizer": _report(optimal_report) if optimal_report else None,
    }
    write_json(out / "summary.json", summary)
    return StudyRun(out=out, cases=len(cases), plans=plans_report, optimal=optimal_report,
                    summary=summary, rows=rows)


def _report(report: RunReport) -> dict:
    return {"total": report.total, "skipped": report.skipped, "finished": report.finished,
            "failed": report.failed, "wall_seconds": report.wall_time,
            "workers": report.workers, "tasks_per_second": report.tasks_per_second}

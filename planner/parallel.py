"""Several inverses of one problem planned at once, in threads.

The compiled kernels release the GIL (``nogil=True``), and nearly all of a plan's time is
spent in them, so threads run the inverses in parallel on separate cores without the start-up
cost of processes. Results come back in the order asked for, whatever order they finish in.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

from .result import PlanResult

#: solve(problem, inverse, options, progress=callback) -> PlanResult: plan or plan_flow.
Solver = Callable[..., PlanResult]


def default_workers(tasks: int) -> int:
    """One thread per core this process may use, at most one per task."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(tasks, cores))


def plan_many(solve: Solver, problem, inverses: Sequence, options, *,
              workers: int | None = None, progress: Callable | None = None) -> list[PlanResult]:
    """``[solve(problem, inv, options, progress=progress(inv)) for inv in inverses]``, in threads.

    Parameters
    ----------
    solve : callable
        :func:`gljmpa.planner.plan` or :func:`gljmpa.planner.plan_flow` (or a partial of them).
    inverses : sequence of str or LagrangianWeights
    workers : int, optional
        Threads (default: one per available core, at most ``len(inverses)``); 1 runs in turn.
    progress : callable, optional
        ``progress(index, inverse)`` returns that plan's progress callback (or None).

    Raises
    ------
    Exception
        The first error of any plan, after the others have finished.
    KeyboardInterrupt
        At once: the plans running are not waited for.
    """
    workers = default_workers(len(inverses)) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")

    def one(index: int):
        inverse = inverses[index]
        callback = progress(index, inverse) if progress is not None else None
        return solve(problem, inverse, options, progress=callback)

    if workers == 1 or len(inverses) <= 1:
        return [one(i) for i in range(len(inverses))]
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="gljmpa-plan")
    stopped = False
    try:
        futures = [pool.submit(one, i) for i in range(len(inverses))]
        return [future.result() for future in futures]
    except BaseException as exc:
        stopped = not isinstance(exc, Exception)
        raise
    finally:
        # Ctrl-C or SIGTERM: the plans not started are cancelled and those running (in compiled
        # code, which cannot be stopped) are not waited for; the command ends now
        pool.shutdown(wait=not stopped, cancel_futures=stopped)

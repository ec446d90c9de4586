"""Run many independent tasks, in this process or on Dask, journaling each row as it arrives.

The engine knows nothing of what a task computes: a task is ``(key, payload)``, ``fn(payload)``
returns a row (a dict of column → value), and the engine adds three columns of its own:

=========  ======================================================================
``key``    the task's key (a non-empty string, unique within the run)
``status`` ``"ok"``, or ``"failed"`` when ``fn`` raised (after its retries) or its
           worker process died (after its retries)
``error``  ``"<ExceptionType>: message"`` for a failed task (whitespace collapsed to
           single spaces), empty otherwise; the row's other columns are then empty
=========  ======================================================================

Every finished task is appended to a :class:`~gljmpa.studies.table.Journal` at once, so a run killed
at any moment resumes where it stopped: tasks whose key is in the journal are not run again.
The engine adds no randomness of its own: a row depends on its payload only, whichever mode
ran it and in whatever order tasks finished.
"""

from __future__ import annotations

import logging
import os
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from typing import Any

from .table import Journal

__all__ = ["ENGINE_COLUMNS", "RunReport", "SchedulerUnreachableError", "StudyEngineError",
           "journal_columns", "run_tasks"]

#: Columns the engine writes itself, first in every study journal.
ENGINE_COLUMNS = ("key", "status", "error")

#: Seconds to wait for an existing scheduler (``scheduler=``) to answer.
CONNECT_TIMEOUT = 5.0
#: Seconds a cluster may have no worker before a run stops with an error (``worker_timeout``).
WORKER_TIMEOUT = 60.0
#: Seconds between looks at the task queue while no result is ready.
_POLL = 0.02

#: Seconds between looks at the cluster's thread count (it sizes the window of tasks in flight).
_WINDOW_REFRESH = 1.0


class StudyEngineError(RuntimeError):
    """The engine cannot run (bad tasks, bad journal, lost cluster); the message says why."""


class SchedulerUnreachableError(StudyEngineError, ConnectionError):
    """No Dask scheduler answered at the given address."""


@dataclass(frozen=True)
class RunReport:
    """What one :func:`run_tasks` call did."""

    total: int  # tasks given
    skipped: int  # of those, already in the journal: not run
    finished: int  # tasks run to an end this time and journaled (ok or failed)
    failed: int  # of those finished, recorded with status "failed"
    wall_time: float  # s, from the call to the last row journaled (cluster start-up included)
    workers: int  # worker processes (1 in-process; 0 when nothing was left to run)
    tasks_per_second: float  # finished / wall_time

    @property
    def ok(self) -> int:
        """Tasks finished with status ``"ok"``."""
        return self.finished - self.failed


def journal_columns(result_columns: Sequence[str]) -> tuple[str, ...]:
    """The columns of a study journal: :data:`ENGINE_COLUMNS`, then those of ``fn``'s rows.

    Raises
    ------
    ValueError
        ``result_columns`` reuses an engine column name.
    """
    clash = [name for name in result_columns if name in ENGINE_COLUMNS]
    if clash:
        raise ValueError(f"result columns {clash} are reserved by the engine "
                         f"({list(ENGINE_COLUMNS)}); rename them (say 'plan_status')")
    return (*ENGINE_COLUMNS, *result_columns)


# -- progress ----------------------------------------------------------------------------------

#: ``progress(label, total, skipped)`` returns a callable ``(key, status) -> None`` told of
#: every finished task, with a ``close()`` method (the application layer shows it).
ProgressFactory = Callable[[str, int, int], Any]


class _NoProgress:
    def __call__(self, key: str, status: str) -> None:
        pass

    def close(self) -> None:
        pass


# -- rows --------------------------------------------------------------------------------------


def _error_text(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def _failed_row(key: str, error: str) -> dict[str, Any]:
    return {"key": key, "status": "failed", "error": error}


def _result_row(key: str, result: Any, journal: Journal) -> dict[str, Any]:
    """The journal row of a task that returned ``result``; a bad result is a failed row."""
    if not isinstance(result, Mapping):
        return _failed_row(key, f"StudyEngineError: the task returned a "
                                f"{type(result).__name__}, expected a dict (a row)")
    reserved = [name for name in result if name in ENGINE_COLUMNS]
    unknown = [name for name in result if name not in journal.columns]
    if reserved or unknown:
        what = (f"sets the engine's columns {reserved}" if reserved
                else f"has columns {unknown} that the journal does not have")
        return _failed_row(key, f"StudyEngineError: the task's row {what} "
                                f"(journal columns: {list(journal.columns)})")
    return {"key": key, "status": "ok", "error": None, **result}


def _record(journal: Journal, row: dict[str, Any], progress) -> bool:
    """Journal ``row`` (a row whose cells cannot be written becomes a failed row)."""
    try:
        journal.append(row)
    except (TypeError, ValueError) as exc:
        row = _failed_row(row["key"], "StudyEngineError: the task's row cannot be written: "
                          + " ".join(str(exc).split()))
        journal.append(row)
    progress(row["key"], row["status"])
    return row["status"] == "ok"


# -- checks ------------------------------------------------------------------------------------


def _check_tasks(tasks: Sequence[tuple[str, Any]]) -> list[tuple[str, Any]]:
    checked, seen = [], set()
    for index, task in enumerate(tasks):
        try:
            key, payload = task
        except (TypeError, ValueError):
            raise StudyEngineError(f"task {index} is not a (key, payload) pair: {task!r}") from None
        if not isinstance(key, str) or not key:
            raise StudyEngineError(f"task {index} has key {key!r}: keys must be non-empty "
                                   f"strings (they are matched against the journal's text)")
        if key in seen:
            raise StudyEngineError(f"task key {key!r} appears more than once")
        seen.add(key)
        checked.append((key, payload))
    return checked


def _check_journal(journal: Journal) -> None:
    if not isinstance(journal, Journal):
        raise StudyEngineError(f"journal must be a studies.table.Journal, "
                               f"got {type(journal).__name__}")
    if journal.key != "key" or tuple(journal.columns[:3]) != ENGINE_COLUMNS:
        raise StudyEngineError(
            f"journal {str(journal.path)!r} has columns {list(journal.columns)} and key column "
            f"{journal.key!r}; a study journal starts with {list(ENGINE_COLUMNS)}, key 'key' "
            f"(build its columns with journal_columns(...))")


# -- modes -------------------------------------------------------------------------------------


def _run_in_process(todo, fn, journal, retries, progress) -> tuple[int, int]:
    finished = failed = 0
    for key, payload in todo:
        for _attempt in range(retries + 1):
            try:
                row = _result_row(key, fn(payload), journal)
                break
            except Exception as exc:  # a task failing is a row, not a crash
                row = _failed_row(key, _error_text(exc))
        finished += 1
        failed += not _record(journal, row, progress)
    return finished, failed


@contextmanager
def _children_ignore_ctrl_c() -> Iterator[None]:
    """SIGINT ignored while the LocalCluster starts its processes, which inherit that (an
    ignored signal stays ignored across fork and exec, and a nanny's restarted worker inherits
    it from the nanny). Ctrl-C at a terminal reaches every process of the group: the workers
    would each print a KeyboardInterrupt traceback; this process stops them instead. A Ctrl-C
    in the second or two of the cluster's start is lost (the run can be interrupted after)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _SyncCancelRace(logging.Filter):
    """Drops the one record distributed's ``utils.sync`` makes when Ctrl-C lands before its
    future exists: its ``cancel`` callback, run by the event loop's thread, raises NameError
    (``future`` not yet bound) and tornado logs it as an ERROR with a traceback, often before
    :func:`_stop_quietly` has run. Every other record passes."""

    def filter(self, record: logging.LogRecord) -> bool:
        if not record.exc_info or not isinstance(record.exc_info[1], NameError):
            return True
        frames = traceback.extract_tb(record.exc_info[2])
        return not (frames and frames[-1].name == "cancel"
                    and "distributed" in frames[-1].filename)


_SYNC_CANCEL_RACE = _SyncCancelRace()


def _stop_quietly(client, cluster) -> None:
    """Stop the LocalCluster at once, on Ctrl-C or SIGTERM: its nanny processes killed (each
    worker exits with its nanny), then the client and the scheduler closed, with nothing
    logged (the tasks in flight are not wanted, their workers' complaints not either)."""
    import multiprocessing

    # distributed's own loggers, and tornado's and asyncio's, which log an exception raised in
    # a callback of the event loop (distributed.utils.sync's cancel, when the interrupt came
    # while the main thread waited on the loop) as an ERROR with its traceback
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    for process in multiprocessing.active_children():  # the nannies
        process.kill()
    for close in (client.close, cluster.close):
        try:
            close(timeout=2)
        except Exception:  # noqa: BLE001 - stopping anyway; the interrupt propagates
            pass


@contextmanager
def _client(scheduler: str | None, workers: int | None, retries: int) -> Iterator[Any]:
    """A distributed Client: on a new LocalCluster, or connected to ``scheduler``."""
    from distributed import Client, LocalCluster

    if scheduler is None:
        # allowed_failures = retries: the scheduler marks a task KilledWorker when more than
        # allowed_failures workers died running it (Scheduler.remove_worker: suspicious >
        # allowed_failures), so the task runs retries + 1 times, as a task that raises does.
        with _children_ignore_ctrl_c():
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                   threads_per_worker=1, processes=True,
                                   dashboard_address=":0",  # a free port
                                   silence_logs=logging.WARNING,
                                   scheduler_kwargs={"allowed_failures": retries})
        interrupted = False
        try:
            client = Client(cluster, set_as_default=False)
            logging.getLogger("tornado.application").addFilter(_SYNC_CANCEL_RACE)
            try:
                yield client
            except BaseException as exc:
                interrupted = not isinstance(exc, Exception)  # Ctrl-C, SIGTERM
                raise
            finally:
                if interrupted:
                    _stop_quietly(client, cluster)
                else:
                    client.close()
        finally:
            if not interrupted:
                cluster.close()
    else:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise SchedulerUnreachableError(
                f"no Dask scheduler answered at {scheduler!r} within {CONNECT_TIMEOUT:g} s "
                f"({_error_text(exc)}); is it running, and is the address right?") from None
        try:
            yield client
        finally:
            client.close()


def _wait_for_a_worker(client, address: str, timeout: float) -> None:
    """Return once the cluster has a worker; StudyEngineError after ``timeout`` s without."""
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (TimeoutError, OSError):
        raise StudyEngineError(
            f"the Dask scheduler at {address} has {len(client.nthreads())} workers after "
            f"{timeout:g} s; start workers (dask worker {address}) or raise --worker-timeout"
        ) from None


class _WorkerWatch:
    """Raises StudyEngineError when the cluster has had no worker for ``timeout`` seconds."""

    def __init__(self, client, address: str, timeout: float):
        self.client, self.address, self.timeout = client, address, timeout
        self.looked, self.alone_since = time.monotonic(), None

    def check(self, waiting: int, finished: int) -> None:
        now = time.monotonic()
        if now - self.looked < 1.0:
            return
        self.looked = now
        if self.client.nthreads():
            self.alone_since = None
            return
        self.alone_since = self.alone_since or now
        if now - self.alone_since >= self.timeout:
            raise StudyEngineError(
                f"the Dask scheduler at {self.address} has had 0 workers for "
                f"{now - self.alone_since:.0f} s with {waiting} tasks waiting ({finished} rows "
                "were journaled this time; a rerun resumes); start workers (dask worker "
                f"{self.address}) or raise --worker-timeout")


def _run_on_cluster(todo, fn, journal, client, retries, label, progress, address: str,
                    worker_timeout: float) -> tuple[int, int]:
    """Submit the tasks, keeping as many in flight as the cluster has threads; journal each."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    run_id = uuid.uuid4().hex[:12]  # dask keys unique to this run; rows never see it
    pending = iter(todo)
    in_flight: dict[Any, tuple[str, Any]] = {}  # dask key → (task key, future)
    queue = as_completed(loop=client.loop)  # the client is not the default one
    window, looked = 1, -_WINDOW_REFRESH
    finished = failed = 0

    def fill() -> None:
        nonlocal window, looked
        if time.perf_counter() - looked >= _WINDOW_REFRESH:
            window = max(1, sum(client.nthreads().values()))
            looked = time.perf_counter()
        while len(in_flight) < window:
            task = next(pending, None)
            if task is None:
                return
            key, payload = task
            future = client.submit(fn, payload, key=f"{label}-{key}-{run_id}", pure=False,
                                   retries=retries)
            in_flight[future.key] = (key, future)
            queue.add(future)

    lost = []
    watch = _WorkerWatch(client, address, worker_timeout)
    try:
        fill()
        while not queue.is_empty():
            if not queue.has_ready():
                watch.check(len(in_flight), finished)  # no workers for too long: an error
                time.sleep(_POLL)
                continue
            future = next(queue)
            key, _ = in_flight.pop(future.key)
            if future.status == "finished":
                try:
                    row = _result_row(key, future.result(), journal)
                except Exception as exc:  # e.g. a result that does not unpickle
                    row = _failed_row(key, _error_text(exc))
            elif future.status == "error":
                exc = future.exception()
                if isinstance(exc, KilledWorker):  # its text names workers: not reproducible
                    row = _failed_row(key, f"KilledWorker: the worker process died while "
                                           f"running the task, {exc.allowed_failures + 1} "
                                           f"times (crash, os._exit, out of memory?)")
                else:
                    row = _failed_row(key, _error_text(exc))
            else:  # cancelled: the scheduler dropped it; not journaled, so a rerun runs it
                lost.append(key)
                continue
            future.release()
            finished += 1
            failed += not _record(journal, row, progress)
            fill()
    finally:
        if in_flight:  # interrupted: stop what is still queued or running
            with suppress(Exception):  # never hide the reason we are stopping
                client.cancel([future for _, future in in_flight.values()])
    if lost:
        raise StudyEngineError(
            f"{len(lost)} tasks were cancelled by the scheduler (was it shut down?), e.g. "
            f"{lost[:3]}; they are not in the journal {str(journal.path)!r}: run again to "
            f"resume ({finished} rows were journaled this time)")
    return finished, failed


def run_tasks(tasks: Sequence[tuple[str, Any]], fn: Callable[[Any], Mapping[str, Any]], *,
              journal: Journal, scheduler: str | None = None, workers: int | None = None,
              in_process: bool = False, retries: int = 1,
              progress: ProgressFactory | None = None, label: str = "study",
              worker_timeout: float = WORKER_TIMEOUT) -> RunReport:
    """Run ``fn(payload)`` for every task not yet in ``journal``, journaling each row at once.

    Parameters
    ----------
    tasks : sequence of (str, object)
        ``(key, payload)`` pairs; keys non-empty, unique strings. Payloads must pickle.
    fn : callable
        ``fn(payload) -> dict``, a row whose columns are among ``journal.columns`` (but not
        the engine's own ``key``, ``status``, ``error``). Define it at module level in an
        importable module: the workers unpickle it by reference, so its module must be
        importable there (same ``sys.path``: LocalCluster workers inherit this process's).
    journal : Journal
        Where rows go, its columns built with :func:`journal_columns`. Opened (locked against
        other runs, a record cut short by a crash dropped) for the run, closed after.
    scheduler : str, optional
        Address of a running Dask scheduler (``"tcp://host:port"``). Its own
        ``distributed.scheduler.allowed-failures`` then decides how often a task that kills
        its worker is retried (dask's default: 3).
    workers : int, optional
        Worker processes of the LocalCluster started when neither ``scheduler`` nor
        ``in_process`` is given (default ``os.cpu_count()``), one thread each.
    in_process : bool
        Run sequentially in this process: the reference (same rows), no isolation (a task that
        ends its process ends the run).
    retries : int
        Re-runs of a task that raised, and (on the LocalCluster) of a task whose worker process
        died, before it is recorded failed: a task runs at most ``retries + 1`` times.
    progress : callable, optional
        ``progress(label, total, skipped)`` returns the callback told of each finished task
        (:data:`ProgressFactory`); default: none.
    label : str
        Name of the run in the progress output and in Dask's task keys.
    worker_timeout : float
        Seconds the cluster may have no worker (none joined yet, or all of them died) before
        the run stops with an error naming the scheduler (default :data:`WORKER_TIMEOUT`).

    Returns
    -------
    RunReport

    Raises
    ------
    StudyEngineError
        Bad tasks or journal columns; tasks cancelled by the scheduler (rerun to resume).
    SchedulerUnreachableError
        Nothing answered at ``scheduler`` within :data:`CONNECT_TIMEOUT` s (it is also a
        ``ConnectionError``).
    JournalError
        The journal's header differs from its columns, or another run holds it.

    Notes
    -----
    A task that raises is retried by Dask (``submit(..., retries=retries)``), then recorded
    ``failed`` with ``"<ExceptionType>: message"``; the run goes on. A task whose worker
    process dies (segfault, ``os._exit``, the OOM killer) is rerun by the scheduler on a fresh
    worker up to ``allowed-failures`` times, then recorded failed with a ``KilledWorker`` error.
    The engine keeps at most as many tasks in flight as the cluster has worker threads, so
    no task sits queued on a worker that another task crashes: the scheduler would count it
    "suspicious" too, and with ``allowed-failures = 1`` an innocent task could end up
    ``KilledWorker``. (Tasks *running* beside the crashing one, on a worker with several
    threads, are still counted.) The price is one driver round trip (milliseconds) between
    the end of a task and the start of the next on that worker.

    On Ctrl-C or any error in this process the journal keeps every row written so far, tasks
    in flight are cancelled and the LocalCluster is closed; the exception propagates. LocalCluster
    workers are started with ``spawn``: a script calling this must guard its entry point with
    ``if __name__ == "__main__":``.
    """
    started = time.perf_counter()
    tasks = _check_tasks(tasks)
    _check_journal(journal)
    if not isinstance(retries, int) or isinstance(retries, bool) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    if in_process and scheduler is not None:
        raise ValueError("give scheduler= or in_process=True, not both")
    if workers is not None and (in_process or scheduler is not None):
        raise ValueError("workers= sizes the LocalCluster; it does not apply with "
                         "scheduler= or in_process=True")
    if not (isinstance(worker_timeout, int | float) and worker_timeout > 0):
        raise ValueError(f"worker_timeout must be a number of seconds > 0, got "
                         f"{worker_timeout!r}")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None and not isinstance(scheduler, str):
        raise ValueError(f"scheduler must be an address string like 'tcp://host:port', "
                         f"got {scheduler!r}")

    finished = failed = n_workers = 0
    with journal:
        done = journal.done()
        todo = [(key, payload) for key, payload in tasks if key not in done]
        if todo:
            bar = (progress or (lambda *_: _NoProgress()))(label, len(tasks),
                                                          len(tasks) - len(todo))
            try:
                if in_process:
                    n_workers = 1
                    finished, failed = _run_in_process(todo, fn, journal, retries, bar)
                else:
                    _check_picklable(fn)
                    with _client(scheduler, workers, retries) as client:
                        address = scheduler or client.scheduler.address
                        _wait_for_a_worker(client, address, worker_timeout)
                        n_workers = len(client.scheduler_info()["workers"])
                        finished, failed = _run_on_cluster(todo, fn, journal, client, retries,
                                                           label, bar, address, worker_timeout)
            finally:
                bar.close()
    wall = time.perf_counter() - started
    return RunReport(total=len(tasks), skipped=len(tasks) - len(todo), finished=finished,
                     failed=failed, wall_time=wall, workers=n_workers,
                     tasks_per_second=finished / wall if wall > 0 else 0.0)


def _check_picklable(fn: Callable) -> None:
    import cloudpickle

    try:
        cloudpickle.dumps(fn)
    except Exception as exc:
        raise StudyEngineError(f"fn {fn!r} cannot be sent to the workers: it does not pickle "
                               f"({_error_text(exc)}); define it at module level") from None

"""The study engine and its tables: journal, final table, resumable runs on Dask.

Expected values are written out by hand or computed with the standard library (``repr``,
``json``, ``csv``) from the task's formula, never read back from the code under test. Task
functions live in tests/study_tasks.py, sent to Dask workers by value; each run of a
``logged`` task appends a line to its own file, which counts executions independently of the
journal.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import study_tasks as st
from cli_checks import default_sigint
from distributed import LocalCluster

from gljmpa.app.progress import task_progress
from gljmpa.studies.engine import (
    RunReport,
    SchedulerUnreachableError,
    StudyEngineError,
    journal_columns,
    run_tasks,
)
from gljmpa.studies.table import Journal, JournalError, format_value, read_table, write_table

TESTS = Path(__file__).resolve().parent
LOGGED = ("key", "status", "error", "value")  # the journal columns of st.logged, by hand


def csv_text(records) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(records)
    return buffer.getvalue()


@pytest.fixture(scope="module")
def scheduler():
    """One LocalCluster, 2 single-threaded worker processes, shared by the module's tests.

    ``allowed_failures=1`` as :func:`run_tasks` sets on its own cluster: a task that kills
    its worker is retried once.
    """
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.WARNING,
                      scheduler_kwargs={"allowed_failures": 1}) as cluster:
        yield cluster.scheduler_address


def logged_journal(path: Path) -> Journal:
    return Journal(path, journal_columns(st.LOGGED_COLUMNS))


# -- cells and the final table -----------------------------------------------------------------


@pytest.mark.parametrize(("value", "cell"), [
    (None, ""),
    (True, "true"),
    (False, "false"),
    (np.bool_(True), "true"),
    (3, "3"),
    (np.int64(-7), "-7"),
    (0.1 + 0.2, "0.30000000000000004"),  # repr: all 17 significant digits
    (np.float64(0.1), "0.1"),
    (1e-300, "1e-300"),
    (float("nan"), "nan"),
    (float("-inf"), "-inf"),
    ("a, \"b\"", "a, \"b\""),
    ([1, 2.5, None], "[1, 2.5, null]"),
    ((1, "x"), '[1, "x"]'),
    ({"a": 0.1, "b": [True]}, '{"a": 0.1, "b": [true]}'),
    (np.array([0.5, 1.0]), "[0.5, 1.0]"),
])
def test_cell_format(value, cell):
    assert format_value(value) == cell


def test_cell_format_rejects_other_types():
    with pytest.raises(TypeError, match="cannot write a object"):
        format_value(object())


def test_floats_round_trip_exactly(tmp_path):
    values = np.random.default_rng(20240611).normal(size=50) * 10.0 ** np.arange(-25, 25)
    rows = [{"k": f"{i:02d}", "v": float(v)} for i, v in enumerate(values)]
    write_table(tmp_path / "t.csv", rows, ["k", "v"], "k")
    back = read_table(tmp_path / "t.csv")
    assert [float(row["v"]) for row in back] == [float(v) for v in values]


def test_write_table_is_sorted_atomic_and_independent_of_row_order(tmp_path):
    rows = [{"key": "b", "x": 0.5, "tags": [1, 2]}, {"key": "a", "x": None, "note": "p, q"},
            {"key": "c", "x": 1 / 3, "note": "two\nlines"}]
    expected = ('key,x,note,tags\n'
                'a,,"p, q",\n'
                'b,0.5,,"[1, 2]"\n'
                'c,0.3333333333333333,"two\nlines",\n')
    outputs = []
    for order in ([0, 1, 2], [2, 1, 0], [1, 2, 0]):
        path = write_table(tmp_path / "t.csv", [rows[i] for i in order],
                           ["key", "x", "note", "tags"], sort_key=lambda row: row["key"])
        outputs.append(path.read_bytes())
    assert outputs == [expected.encode()] * 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]  # no temporary left
    assert read_table(tmp_path / "t.csv")[2] == {"key": "c", "x": "0.3333333333333333",
                                                 "note": "two\nlines", "tags": ""}


def test_write_table_rejects_unknown_columns(tmp_path):
    with pytest.raises(ValueError, match=r"columns \['y'\] that the table does not have"):
        write_table(tmp_path / "t.csv", [{"key": "a", "y": 1}], ["key", "x"], "key")
    assert not (tmp_path / "t.csv").exists()


# -- the journal -------------------------------------------------------------------------------


HEADER = "key,status,error,value\n"


@pytest.mark.parametrize("tail", [
    "b,ok,,2",  # cut inside the record: no newline
    "b,ok\n",  # wrong number of fields
    'b,failed,"ValueError: two\n',  # cut inside a quoted cell, just after a newline in it
])
def test_journal_ignores_then_drops_a_truncated_last_record(tmp_path, tail):
    path = tmp_path / "j.csv"
    path.write_text(HEADER + "a,ok,,1.5\n" + tail, encoding="utf-8")
    journal = Journal(path, LOGGED)
    assert journal.done() == {"a": {"key": "a", "status": "ok", "error": "", "value": "1.5"}}
    assert path.read_text(encoding="utf-8").endswith(tail)  # reading writes nothing
    with journal:
        assert path.read_text(encoding="utf-8") == HEADER + "a,ok,,1.5\n"
        journal.append({"key": "b", "status": "ok", "value": 2.5})
    assert path.read_text(encoding="utf-8") == HEADER + "a,ok,,1.5\nb,ok,,2.5\n"
    assert set(Journal(path, LOGGED).done()) == {"a", "b"}


def test_journal_with_a_header_cut_short_starts_again(tmp_path):
    path = tmp_path / "j.csv"
    path.write_text("key,sta", encoding="utf-8")
    assert Journal(path, LOGGED).done() == {}
    with Journal(path, LOGGED) as journal:
        journal.append({"key": "a", "status": "ok", "value": 1})
    assert path.read_text(encoding="utf-8") == HEADER + "a,ok,,1\n"


def test_journal_rows_round_trip_quotes_and_newlines(tmp_path):
    with Journal(tmp_path / "j.csv", LOGGED) as journal:
        journal.append({"key": "a", "status": "failed", "error": 'E: "x",\ny'})
    assert Journal(tmp_path / "j.csv", LOGGED).done()["a"]["error"] == 'E: "x",\ny'


def test_journal_with_other_columns_is_an_error_naming_both(tmp_path):
    path = tmp_path / "j.csv"
    path.write_text("key,status,error,other\na,ok,,1\n", encoding="utf-8")
    message = (r"has columns \['key', 'status', 'error', 'other'\], but this run writes "
               r"columns \['key', 'status', 'error', 'value'\]")
    with pytest.raises(JournalError, match=message):
        Journal(path, LOGGED).done()
    with pytest.raises(JournalError, match=message):
        Journal(path, LOGGED).open()
    assert path.read_text(encoding="utf-8") == "key,status,error,other\na,ok,,1\n"


def test_journal_corrupt_inside_is_an_error(tmp_path):
    path = tmp_path / "j.csv"
    path.write_text(HEADER + "a,ok\nb,ok,,2\n", encoding="utf-8")
    with pytest.raises(JournalError, match="record 2 has 2 fields, expected 4"):
        Journal(path, LOGGED).done()


def test_journal_is_locked_while_open(tmp_path):
    with Journal(tmp_path / "j.csv", LOGGED):
        with pytest.raises(JournalError, match="in use by another run"):
            Journal(tmp_path / "j.csv", LOGGED).open()
    Journal(tmp_path / "j.csv", LOGGED).open().close()  # released on close


# -- runs --------------------------------------------------------------------------------------


def arithmetic_expected() -> str:
    """The final table of 12 :func:`study_tasks.arithmetic` tasks, from its formula."""
    header = ["key", "status", "error", "i", "x", "root", "even", "pair", "note"]
    records = [header]
    for i in range(12):
        records.append([f"case-{i:02d}", "ok", "", str(i), repr(i / 7), repr((i / 7) ** 0.5),
                        "true" if i % 2 == 0 else "false", json.dumps([i, i / 3]),
                        "" if i % 3 else f'multiple of 3, "{i}"'])
    return csv_text(records)


def test_in_process_and_cluster_give_identical_tables(tmp_path, scheduler):
    tasks = [(f"case-{i:02d}", {"i": i}) for i in range(12)]
    columns = journal_columns(st.ARITHMETIC_COLUMNS)
    tables = {}
    for mode, options in {"in_process": {"in_process": True},
                          "cluster": {"scheduler": scheduler}}.items():
        journal = Journal(tmp_path / f"{mode}.journal.csv", columns)
        report = run_tasks(tasks, st.arithmetic, journal=journal, progress=None, **options)
        assert (report.total, report.skipped, report.finished, report.failed) == (12, 0, 12, 0)
        assert report.workers == (1 if mode == "in_process" else 2)
        path = write_table(tmp_path / f"{mode}.csv", journal.done().values(), columns, "key")
        tables[mode] = path.read_bytes()
    assert tables["cluster"] == tables["in_process"] == arithmetic_expected().encode()


def test_a_finished_study_is_skipped_without_running(tmp_path):
    tasks = st.logged_tasks(str(tmp_path), 3, 0.0)
    first = run_tasks(tasks, st.logged, journal=logged_journal(tmp_path / "j.csv"),
                      in_process=True, progress=None)
    again = run_tasks(tasks, st.logged, journal=logged_journal(tmp_path / "j.csv"),
                      progress=None)  # no cluster is started: nothing is left to do
    assert (first.finished, again.total, again.skipped, again.finished, again.workers) == \
        (3, 3, 3, 0, 0)
    assert [st.executions(tmp_path, key) for key, _ in tasks] == [1, 1, 1]


@pytest.mark.parametrize("mode", ["in_process", "cluster"])
def test_a_raising_task_is_recorded_failed_after_one_retry(tmp_path, scheduler, mode):
    tasks = st.logged_tasks(str(tmp_path), 3, 0.0)
    tasks[1][1]["raise"] = True
    options = {"in_process": True} if mode == "in_process" else {"scheduler": scheduler}
    journal = logged_journal(tmp_path / "j.csv")
    report = run_tasks(tasks, st.logged, journal=journal, retries=1, progress=None, **options)
    assert (report.finished, report.failed) == (3, 1)
    write_table(tmp_path / "t.csv", journal.done().values(), journal.columns, "key")
    assert (tmp_path / "t.csv").read_text(encoding="utf-8") == (
        HEADER + "t00,ok,,0\n" + "t01,failed,ValueError: task t01 was told to raise,\n"
        + "t02,ok,,20\n")
    assert [st.executions(tmp_path, key) for key in ("t00", "t01", "t02")] == [1, 2, 1]


def test_retries_counts_reruns_in_process(tmp_path):
    for retries in (0, 2):
        log_dir = tmp_path / str(retries)
        log_dir.mkdir()
        tasks = st.logged_tasks(str(log_dir), 1, 0.0)
        tasks[0][1]["raise"] = True
        run_tasks(tasks, st.logged, journal=logged_journal(log_dir / "j.csv"), in_process=True,
                  retries=retries, progress=None)
        assert st.executions(log_dir, "t00") == retries + 1


def test_a_task_killing_its_worker_is_retried_once_then_failed(tmp_path):
    """On run_tasks' own LocalCluster: its allowed-failures = retries = 1."""
    tasks = st.logged_tasks(str(tmp_path), 5, 0.05)
    tasks[2][1]["exit"] = True
    journal = logged_journal(tmp_path / "j.csv")
    report = run_tasks(tasks, st.logged, journal=journal, workers=2, retries=1, progress=None)
    assert (report.total, report.finished, report.failed, report.workers) == (5, 5, 1, 2)
    rows = journal.done()
    assert rows["t02"]["status"] == "failed"
    assert rows["t02"]["error"].startswith("KilledWorker: the worker process died")
    assert rows["t02"]["value"] == ""
    assert {key: (row["status"], row["value"]) for key, row in rows.items() if key != "t02"} \
        == {"t00": ("ok", "0"), "t01": ("ok", "10"), "t03": ("ok", "30"), "t04": ("ok", "40")}
    assert st.executions(tmp_path, "t02") == 2
    # a finished task whose result sat on the dying worker may be recomputed: at least once
    assert all(st.executions(tmp_path, key) >= 1 for key in ("t00", "t01", "t03", "t04"))


def test_an_unreachable_scheduler_is_a_clear_error_within_seconds(tmp_path):
    started = time.monotonic()
    with pytest.raises(SchedulerUnreachableError, match=r"'tcp://127\.0\.0\.1:9'") as caught:
        run_tasks(st.logged_tasks(str(tmp_path), 1, 0.0), st.logged,
                  journal=logged_journal(tmp_path / "j.csv"), scheduler="tcp://127.0.0.1:9",
                  progress=None)
    assert time.monotonic() - started < 10.0
    assert isinstance(caught.value, ConnectionError)
    assert st.executions(tmp_path, "t00") == 0


def test_bad_tasks_and_journals_are_errors(tmp_path):
    journal = logged_journal(tmp_path / "j.csv")
    with pytest.raises(StudyEngineError, match="task key 'a' appears more than once"):
        run_tasks([("a", {}), ("a", {})], st.logged, journal=journal, in_process=True)
    with pytest.raises(StudyEngineError, match="keys must be non-empty strings"):
        run_tasks([(3, {})], st.logged, journal=journal, in_process=True)
    with pytest.raises(StudyEngineError, match="a study journal starts with"):
        run_tasks([], st.logged, journal=Journal(tmp_path / "k.csv", ["key", "value"]),
                  in_process=True)
    with pytest.raises(ValueError, match="reserved by the engine"):
        journal_columns(["status", "x"])


def test_a_row_with_a_foreign_column_is_a_failed_row(tmp_path):
    journal = Journal(tmp_path / "j.csv", journal_columns(["i", "x"]))  # arithmetic has more
    report = run_tasks([("a", {"i": 1})], st.arithmetic, journal=journal, in_process=True,
                       progress=None)
    assert report.failed == 1
    assert "that the journal does not have" in journal.done()["a"]["error"]


def test_ctrl_c_in_process_keeps_the_finished_rows(tmp_path):
    tasks = st.logged_tasks(str(tmp_path), 4, 0.0)
    tasks[2][1]["interrupt"] = True
    with pytest.raises(KeyboardInterrupt):
        run_tasks(tasks, st.logged, journal=logged_journal(tmp_path / "j.csv"),
                  in_process=True, progress=None)
    assert (tmp_path / "j.csv").read_text(encoding="utf-8") == HEADER + "t00,ok,,0\nt01,ok,,10\n"
    logged_journal(tmp_path / "j.csv").open().close()  # the lock was released


# -- a driver killed or interrupted: runs in a subprocess --------------------------------------


def start_driver(tmp_path: Path, n: int, sleep: float) -> subprocess.Popen:
    """``run_logged`` on a 2-worker LocalCluster in a new session (its own process group)."""
    args = [str(tmp_path / "j.csv"), str(tmp_path), str(n), str(sleep), "2"]
    return subprocess.Popen([sys.executable, str(TESTS / "study_tasks.py"), *args],
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, preexec_fn=default_sigint)


def wait_for_rows(tmp_path: Path, driver: subprocess.Popen, count: int) -> set[str]:
    journal = logged_journal(tmp_path / "j.csv")
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        done = set(journal.done())
        if len(done) >= count:
            return done
        if driver.poll() is not None:
            break
        time.sleep(0.02)
    driver.kill()
    pytest.fail(f"the driver journaled {len(journal.done())} rows, not {count}: "
                f"{driver.communicate()[1].decode()[-2000:]}")


def group_is_gone(pgid: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def test_a_killed_run_resumes_without_rerunning_journaled_tasks(tmp_path, scheduler):
    n = 16
    driver = start_driver(tmp_path, n, 0.2)
    before = wait_for_rows(tmp_path, driver, 4)
    os.killpg(driver.pid, signal.SIGKILL)  # the driver and its workers, at once
    driver.communicate()
    assert 4 <= len(before) < n

    journal = logged_journal(tmp_path / "j.csv")
    report = run_tasks(st.logged_tasks(str(tmp_path), n, 0.2), st.logged, journal=journal,
                       scheduler=scheduler, progress=None)
    assert report.skipped >= len(before)
    assert report.skipped + report.finished == n and report.failed == 0

    write_table(tmp_path / "t.csv", journal.done().values(), journal.columns, "key")
    table = read_table(tmp_path / "t.csv")
    assert [row["key"] for row in table] == [f"t{i:02d}" for i in range(n)]  # each once
    assert [row["value"] for row in table] == [str(10 * i) for i in range(n)]
    runs = {f"t{i:02d}": st.executions(tmp_path, f"t{i:02d}") for i in range(n)}
    assert all(runs[key] == 1 for key in before), runs  # journaled: never run again
    rerun = {key for key, count in runs.items() if count > 1}
    # Only tasks in flight at the kill ran twice: with 2 single-threaded workers and at most
    # one task per thread, ≤ 2 were running, plus ≤ 2 finished whose rows were not yet written.
    assert not rerun & before and len(rerun) <= 4, runs
    assert all(count >= 1 for count in runs.values())


def test_ctrl_c_on_a_cluster_run_keeps_rows_and_stops_the_workers(tmp_path):
    driver = start_driver(tmp_path, 16, 0.2)
    before = wait_for_rows(tmp_path, driver, 2)
    os.kill(driver.pid, signal.SIGINT)
    try:
        _, stderr = driver.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(driver.pid, signal.SIGKILL)
        raise
    assert driver.returncode != 0 and b"KeyboardInterrupt" in stderr
    assert group_is_gone(driver.pid, 10), "worker processes outlived the driver"
    text = (tmp_path / "j.csv").read_text(encoding="utf-8")
    assert text.endswith("\n")  # no record cut short
    after = logged_journal(tmp_path / "j.csv").done()
    assert before <= set(after) and len(after) < 16
    assert all(row["value"] == str(10 * int(key[1:])) for key, row in after.items())


def test_progress_without_a_terminal_is_one_line_per_task(tmp_path, capsys):
    tasks = st.logged_tasks(str(tmp_path), 3, 0.0)
    run_tasks(tasks[:1], st.logged, journal=logged_journal(tmp_path / "j.csv"),
              in_process=True, progress=None)
    assert capsys.readouterr().err == ""
    run_tasks(tasks, st.logged, journal=logged_journal(tmp_path / "j.csv"), in_process=True,
              progress=task_progress(True), label="demo")  # stderr is captured: no terminal
    lines = capsys.readouterr().err.splitlines()
    assert [line.split(" (")[0] for line in lines] == ["demo: 2/3 t01 ok", "demo: 3/3 t02 ok"]


def test_run_report_is_frozen():
    report = RunReport(total=1, skipped=0, finished=1, failed=0, wall_time=1.0, workers=1,
                       tasks_per_second=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.total = 2  # type: ignore[misc]
    assert report.ok == 1

"""Output folders and the files written there: checked before any work, atomic writes that
follow the umask, the run manifest and unique names, simulate's target and convergence checks,
study folders, and what Ctrl-C and SIGTERM leave behind.

Expected values come from the behaviour the commands promise (exit status 2 for bad input with
one ``gljmpa: error:`` line on stderr, 1 for a result that fails its check, 130 on Ctrl-C, 143
on SIGTERM), written out here by hand. Runs use a 2 s horizon to stay fast.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from cli_checks import default_sigint, one_error_line, rewrite  # noqa: E402

import gljmpa.planner.atomic  # noqa: E402
from gljmpa.app.cli import Terminated, main  # noqa: E402
from gljmpa.app.outputs import prepare_output_folder  # noqa: E402
from gljmpa.planner.atomic import (  # noqa: E402
    atomic_write,
    remove_stale_temporaries,
    temporary_name,
    write_json,
)
from gljmpa.studies.spec import StudyFileError, load_study  # noqa: E402
from gljmpa.studies.table import read_table  # noqa: E402
from gljmpa.validation.render import write_video  # noqa: E402

#: A pid no process has (checked by :func:`dead_pid`), for the temporaries of a killed run.
DEAD_PID = 999999
#: The quick plan of these tests: the paper's problem over T = 2 s.
QUICK = ["--inverse", "GLJI_AB", "--horizon", "2", "--quiet", "--no-figures"]


def dead_pid() -> int:
    try:
        os.kill(DEAD_PID, 0)
    except ProcessLookupError:
        return DEAD_PID
    except PermissionError:
        pass
    pytest.skip(f"pid {DEAD_PID} is alive on this machine")


def manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """One converged quick plan, planned into a folder holding the temporary files of a killed
    run (pid :data:`DEAD_PID`) and of this process."""
    out = tmp_path_factory.mktemp("planned")
    dead = dead_pid()
    stale = [out / f".summary.json.{dead}.deadbeef.tmp",
             out / f".video_JP.mp4.{dead}.0badcafe.tmp.mp4"]
    mine = out / f".summary.json.{os.getpid()}.cafef00d.tmp"
    for path in (*stale, mine):
        path.write_text("half a file")
    code = main(["plan", *QUICK, "--out", str(out)])
    return SimpleNamespace(code=code, out=out, plan=out / "plan_GLJI_AB.npz", stale=stale,
                           mine=mine)


@pytest.fixture(scope="module")
def early(tmp_path_factory):
    """A quick plan stopped after 3 iterations: not converged, so `gljmpa plan` exits 1."""
    out = tmp_path_factory.mktemp("early")
    code = main(["plan", *QUICK, "--max-iter", "3", "--out", str(out)])
    return SimpleNamespace(code=code, plan=out / "plan_GLJI_AB.npz")


# -- 1. the output folder is checked before any work -------------------------------------------


def test_out_naming_a_file_is_refused_before_planning(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    blocker = tmp_path / "results"
    blocker.write_text("not a folder")
    started = time.perf_counter()
    # all six inverses over T = 20 s take seconds to plan: the check comes first
    code = main(["plan", "--inverse", "all", "--quiet", "--no-figures", "--out", str(blocker)])
    elapsed = time.perf_counter() - started
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "is a file, not a folder" in err and str(blocker) in err
    assert blocker.read_text() == "not a folder"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["results"], "something was written"
    assert elapsed < 2.0, f"took {elapsed:.1f} s: it planned before checking --out"


def test_out_under_a_file_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    blocker = tmp_path / "results"
    blocker.write_text("")
    target = blocker / "run"
    code = main(["plan", *QUICK, "--out", str(target)])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "a part of its path is a file" in err and str(target) in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["results"]


def _as_nobody(folder: Path) -> str:
    """``prepare_output_folder(folder)`` in a child process running as uid/gid 65534 (root
    ignores permission bits): "ok", or the ValueError's text, or another failure.

    A forked child rather than ``subprocess.run(..., user=65534)``: this interpreter lives
    under /root (mode 0700), which uid 65534 cannot enter to start it.
    """
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: drop root, run the check, report through the pipe
        try:
            os.close(read)
            os.setgroups([])
            os.setgid(65534)
            os.setuid(65534)
            try:
                prepare_output_folder(folder)
                text = "ok"
            except ValueError as exc:
                text = f"ValueError: {exc}"
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            text = f"{type(exc).__name__}: {exc}"
        try:
            os.write(write, text.encode())
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read, encoding="utf-8") as pipe:
        text = pipe.read()
    os.waitpid(pid, 0)
    return text


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to switch to uid 65534")
def test_a_read_only_folder_is_refused():
    base = Path(tempfile.mkdtemp())
    try:
        base.chmod(0o755)  # uid 65534 may enter it
        writable, read_only = base / "writable", base / "read-only"
        writable.mkdir(mode=0o777)
        writable.chmod(0o777)
        read_only.mkdir()
        read_only.chmod(0o555)
        assert _as_nobody(writable) == "ok"  # the same user can write where the bits allow
        text = _as_nobody(read_only)
        assert text.startswith("ValueError: ") and "is not writable" in text, text
        assert str(read_only) in text
        assert list(read_only.iterdir()) == []
    finally:
        shutil.rmtree(base)


def test_stale_temporaries_are_removed_and_live_ones_kept(planned):
    assert planned.code == 0
    for path in planned.stale:
        assert not path.exists(), f"{path.name} of a dead process was not removed"
    assert planned.mine.read_text() == "half a file", "the file of a live process was removed"


def test_remove_stale_temporaries_matches_only_its_pattern(tmp_path):
    dead = dead_pid()
    stale = [tmp_path / f".summary.json.{dead}.deadbeef.tmp",
             tmp_path / f".replay_JP.npz.{dead}.01234567.tmp.npz"]
    kept = [tmp_path / f".summary.json.{os.getpid()}.deadbeef.tmp",  # this process: alive
            tmp_path / f".summary.json.{dead}.nothex!!.tmp",  # not 8 hex digits
            tmp_path / "notes.tmp", tmp_path / "summary.json"]
    for path in (*stale, *kept):
        path.write_text("x")
    removed = remove_stale_temporaries(tmp_path)
    assert sorted(removed) == sorted(stale)
    assert sorted(tmp_path.iterdir()) == sorted(kept)


# -- 2. atomic writes follow the umask and reach the disk --------------------------------------


@pytest.mark.parametrize("mask, mode", [(0o027, 0o640), (0o022, 0o644), (0o077, 0o600)])
def test_atomic_files_follow_the_umask(tmp_path, mask, mode):
    previous = os.umask(mask)
    try:
        path = write_json(tmp_path / "summary.json", {"a": 1})
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert json.loads(path.read_text()) == {"a": 1}


def test_the_file_is_flushed_before_its_rename(tmp_path, monkeypatch):
    folder = tmp_path.resolve()
    target = folder / "summary.json"
    calls = []
    real_fsync = os.fsync

    def counting_fsync(fd):
        calls.append((Path(os.readlink(f"/proc/self/fd/{fd}")), target.exists()))
        return real_fsync(fd)

    monkeypatch.setattr(gljmpa.planner.atomic.os, "fsync", counting_fsync)
    write_json(target, {"a": 1})
    of_the_file = [(path, renamed) for path, renamed in calls
                   if path.parent == folder and path.name.startswith(".summary.json.")]
    assert of_the_file, f"fsync was not called for the file (calls: {calls})"
    assert not any(renamed for _, renamed in of_the_file), "fsync came after the rename"
    assert json.loads(target.read_text()) == {"a": 1}


@pytest.mark.parametrize("error", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_a_failing_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, error):
    target = tmp_path / "summary.json"
    target.write_text('{"old": true}\n')

    def failing(tmp):
        with open(tmp, "w") as fh:
            fh.write('{"new": ')
        raise error

    with pytest.raises(type(error)):
        atomic_write(target, failing)
    assert target.read_text() == '{"old": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


# -- 3. the manifest, and unique names --------------------------------------------------------


def test_two_copies_of_one_plan_get_unique_names(planned, tmp_path, capsys):
    a, b, out = tmp_path / "a", tmp_path / "b", tmp_path / "out"
    a.mkdir()
    b.mkdir()
    sources = [shutil.copy(planned.plan, a), shutil.copy(planned.plan, b)]
    capsys.readouterr()
    code = main(["simulate", "--plan", *map(str, sources), "--out", str(out), "--quiet",
                 "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert (out / "replay_GLJI_AB.npz").is_file() and (out / "replay_GLJI_AB-2.npz").is_file()
    rows = json.loads((out / "validation.json").read_text())["results"]
    assert [r["label"] for r in rows] == ["GLJI_AB", "GLJI_AB-2"]
    assert [r["plan_file"] for r in rows] == [str(s) for s in sources]
    assert json.loads(captured.out)["results"] == rows
    m = manifest(out)
    assert m["status"] == "complete" and m["command"] == "simulate"
    assert {"replay_GLJI_AB.npz", "replay_GLJI_AB-2.npz", "validation.json"} <= set(m["files"])
    assert m["stale"] == []


def test_files_of_an_earlier_run_are_listed_stale(tmp_path, capsys):
    out = tmp_path / "run"
    first = main(["plan", *QUICK[2:], "--inverse", "GLJI_AB,JP", "--out", str(out)])
    assert first == 0
    assert set(manifest(out)["files"]) == {"summary.json", "plan_GLJI_AB.npz", "plan_JP.npz"}
    capsys.readouterr()
    second = main(["plan", *QUICK[2:], "--inverse", "JP", "--out", str(out)])
    err = capsys.readouterr().err
    assert second == 0
    m = manifest(out)
    assert m["status"] == "complete"
    assert set(m["files"]) == {"summary.json", "plan_JP.npz"}
    assert m["stale"] == ["plan_GLJI_AB.npz"]
    note = [line for line in err.splitlines() if "plan_GLJI_AB.npz" in line]
    assert len(note) == 1 and note[0].startswith("gljmpa: note:"), err


# -- 4. simulate checks the target and convergence ---------------------------------------------


def simulate(capsys, plan: Path, out: Path, *extra: str):
    capsys.readouterr()
    code = main(["simulate", "--plan", str(plan), "--horizon", "2", "--out", str(out),
                 "--quiet", "--json", *extra])
    captured = capsys.readouterr()
    return code, captured.err, json.loads(captured.out)["results"] if captured.out else None


def test_an_early_stopped_plan_fails_its_replay(early, tmp_path, capsys):
    assert early.code == 1  # it did not converge in 3 iterations
    code, err, rows = simulate(capsys, early.plan, tmp_path)
    assert code == 1
    lines = [line for line in err.splitlines() if "not converged" in line]
    assert lines and "GLJI_AB" in lines[0] and "--no-require-converged" in lines[0], err
    (row,) = rows
    assert row["plan_status"] == "not converged"
    assert row["plan_error"] > 1e-6
    assert {"target_phi_error", "target_ee_error"} <= set(row)


def test_no_require_converged_still_checks_the_target(early, tmp_path, capsys):
    code, err, rows = simulate(capsys, early.plan, tmp_path / "tight", "--no-require-converged")
    assert code == 1, "a replay 3 iterations from the target must miss --target-tol 1e-5"
    assert "--target-tol" in err
    (row,) = rows
    assert max(row["target_phi_error"], row["target_ee_error"]) > 1e-5
    code, err, rows = simulate(capsys, early.plan, tmp_path / "loose", "--no-require-converged",
                               "--target-tol", "10")
    assert code == 0, err
    assert rows[0]["plan_status"] == "not converged"


def test_a_plan_whose_target_was_edited_is_not_converged(planned, tmp_path, capsys):
    with np.load(planned.plan) as archive:
        problem = json.loads(str(archive["problem"]))
    assert problem["y_d"] == [0.0, 0.6, 0.0]
    problem["y_d"] = [0.0, 0.5, 0.2]  # reachable, but not where this plan goes
    edited = rewrite(planned.plan, tmp_path / "plan_GLJI_AB.npz",
                     problem=np.array(json.dumps(problem)))
    code, err, rows = simulate(capsys, edited, tmp_path / "out")
    assert code == 1
    assert rows[0]["plan_status"] == "not converged"
    assert rows[0]["plan_error"] > 1e-2  # the target moved by √(0.1² + 0.2²) m


def test_a_converged_plan_passes(planned, tmp_path, capsys):
    code, err, rows = simulate(capsys, planned.plan, tmp_path)
    assert code == 0, err
    (row,) = rows
    assert row["plan_status"] == "converged" and row["plan_error"] <= 1e-6
    assert row["target_phi_error"] <= 1e-5 and row["target_ee_error"] <= 1e-5


def named(out: str) -> set[str]:
    """The files the ``wrote DIR/: a.json, b_{c,d}.npz`` line of ``out`` names, braces
    expanded."""
    (line,) = [line for line in out.splitlines() if line.startswith("wrote ")]
    names = set()
    for item in line.split(": ", 1)[1].split(", "):
        head, brace, rest = item.partition("{")
        if not brace:
            names.add(item)
            continue
        inside, _, tail = rest.partition("}")
        names.update(f"{head}{part}{tail}" for part in inside.split(","))
    return names


def written(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if not p.name.startswith(".")}


def test_simulate_names_every_file_it_wrote(tmp_path, capsys):
    """The last line listed validation.json, replay_*.npz, mujoco_*.png and the manifest, not
    summary.json, the plan files nor Figs. 3-6."""
    out = tmp_path / "out"
    code = main(["simulate", "--inverse", "GLJI_AB", "--horizon", "2", "--quiet", "--out",
                 str(out)])
    text = capsys.readouterr().out
    assert code == 0
    files = written(out)
    assert {"summary.json", "plan_GLJI_AB.npz", "fig3_controls.png", "fig6_end_effector.png",
            "validation.json", "replay_GLJI_AB.npz", "manifest.json"} <= files
    assert named(text) == files == {*manifest(out)["files"], "manifest.json"}


def test_simulate_no_figures(planned, tmp_path, capsys):
    """`simulate --no-figures`, as `plan --no-figures`: no figure is drawn or written."""
    capsys.readouterr()
    code = main(["simulate", "--plan", str(planned.plan), "--horizon", "2", "--quiet",
                 "--no-figures", "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert code == 0
    assert written(tmp_path) == {"validation.json", "replay_GLJI_AB.npz", "manifest.json"}
    assert named(text) == written(tmp_path)


# -- 5. study folders --------------------------------------------------------------------------

STUDY = """\
[study]
name = "{name}"
seed = 11

[problem]
T = [2.0]

[targets]
kind = "grid"
x = [0.6]
y = [0.0]

[weightings]
named = ["GLJI_AB"]
random = 0

[method]
gamma = [0.1]
tol = 1e-3

[initial_guess]
kinds = ["paper"]

[optimizer]
enabled = true
random_starts = {random_starts}
plan_starts = 1
lifts = 0
"""


def study_file(folder: Path, *, name: str = "tiny", random_starts: int = 0) -> Path:
    path = folder / f"{name.replace('/', '_')}-{random_starts}.toml"
    path.write_text(STUDY.format(name=name, random_starts=random_starts))
    return path


@pytest.fixture(scope="module")
def first_study(tmp_path_factory):
    """The tiny study, run without --out from a fresh working directory."""
    files, cwd = tmp_path_factory.mktemp("study_files"), tmp_path_factory.mktemp("cwd")
    path = study_file(files)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(cwd)
        code = main(["study", str(path), "--in-process", "--quiet"])
    return SimpleNamespace(code=code, cwd=cwd, files=files, out=cwd / "study_tiny")


def test_the_default_study_folder_is_study_name(first_study):
    assert first_study.code == 0
    assert [p.name for p in first_study.cwd.iterdir()] == ["study_tiny"]
    for name in ("study.json", "cases.csv", "optimal.csv", "cases.journal.csv"):
        assert (first_study.out / name).is_file(), name


def test_another_study_is_refused_unless_added(first_study, capsys):
    out = first_study.out
    assert first_study.code == 0
    cases_before = read_table(out / "cases.journal.csv")
    other = study_file(first_study.files, random_starts=1)
    capsys.readouterr()
    code = main(["study", str(other), "--out", str(out), "--in-process", "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "another study" in err and str(out) in err
    assert "[optimizer] random_starts: 1 here, 0 in the folder" in err
    assert "--add" in err
    assert len(read_table(out / "optimal.journal.csv")) == 1, "the refused study ran"

    code = main(["study", str(other), "--out", str(out), "--in-process", "--quiet", "--add"])
    assert code == 0, capsys.readouterr().err
    studies = json.loads((out / "study.json").read_text())["studies"]
    assert [s["optimizer"]["random_starts"] for s in studies] == [0, 1]
    optimal = read_table(out / "optimal.journal.csv")
    assert len(optimal) == 2, "one optimizer row per setting"
    assert len({row["key"] for row in optimal}) == 2
    assert all(row["status"] == "ok" for row in optimal)
    # the plan cases do not depend on the optimizer: shared, not planned again
    assert read_table(out / "cases.journal.csv") == cases_before


@pytest.mark.parametrize("name", ["../../x", "a/b", ".hidden"])
def test_a_study_name_must_be_a_plain_name(tmp_path, monkeypatch, capsys, name):
    folder = tmp_path / "files"
    folder.mkdir()
    path = study_file(folder, name=name)
    with pytest.raises(StudyFileError, match="plain name") as exc:
        load_study(path)
    assert exc.value.line == 2  # name = ... is on line 2 of the file
    monkeypatch.chdir(tmp_path)
    code = main(["study", str(path), "--in-process", "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "plain name" in err
    assert f"{path}, line 2:" in err  # name = ... is on line 2 of the file
    assert [p.name for p in tmp_path.iterdir()] == ["files"]


# -- 9. Ctrl-C and SIGTERM ---------------------------------------------------------------------


@pytest.mark.parametrize("signum, code, word", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, 143, "terminated")])
def test_a_signal_stops_a_plan_cleanly(tmp_path, signum, code, word):
    out = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "gljmpa", "plan", "--inverse", "all",
                                "--out", str(out)], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    try:
        deadline = time.monotonic() + 60
        while not out.exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.6)  # into the planning (it takes seconds)
        assert process.poll() is None, "the plan finished before the signal"
        process.send_signal(signum)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == code, stderr
    assert f"gljmpa: {word}" in stderr
    assert "Traceback" not in stderr
    assert not [p.name for p in out.iterdir() if ".tmp" in p.name], "partial files were left"
    assert manifest(out)["status"] == "interrupted"


def test_a_terminated_video_leaves_no_file(tmp_path):
    def frames():
        for shade in (40, 200):
            yield np.full((48, 64, 3), shade, np.uint8)
        raise Terminated()

    with pytest.raises(Terminated):
        write_video(tmp_path / "video_JP.mp4", frames(), 5, (64, 48))
    assert list(tmp_path.iterdir()) == []


def test_two_partial_names_differ(tmp_path):
    path = tmp_path / "video_JP.mp4"
    first, second = temporary_name(path), temporary_name(path)
    assert first != second
    for name in (first, second):
        assert name.parent == tmp_path
        assert name.name.startswith(f".video_JP.mp4.{os.getpid()}.")
        assert name.name.endswith(".tmp.mp4")

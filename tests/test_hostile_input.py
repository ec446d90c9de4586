"""Hostile input: sizes above their limits refused before any work, malformed plan and replay
files refused with one line naming the file and what is wrong, and a Dask cluster without
workers reported instead of waited on forever.

Every refusal is exit status 2 with ONE line on stderr starting ``gljmpa: error:``; the
expected messages are the ones the commands promise, written out here by hand.
"""

from __future__ import annotations

import ctypes.util
import json
import logging
import os
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import study_tasks as st  # noqa: E402
from cli_checks import one_error_line, rewrite  # noqa: E402
from conftest import SEED  # noqa: E402
from distributed import LocalCluster  # noqa: E402

from gljmpa.app.cli import main  # noqa: E402
from gljmpa.planner import PlanOptions  # noqa: E402
from gljmpa.planner.io import load_plan  # noqa: E402
from gljmpa.studies.engine import StudyEngineError, journal_columns, run_tasks  # noqa: E402
from gljmpa.studies.spec import StudyFileError, parse_study  # noqa: E402
from gljmpa.studies.table import Journal  # noqa: E402
from gljmpa.validation.plan_file import load_plan_file  # noqa: E402
from gljmpa.validation.replay import replay  # noqa: E402
from gljmpa.validation.replay_file import save_replay  # noqa: E402

#: The quick plan of these tests: the paper's problem over T = 2 s.
QUICK = ["--inverse", "GLJI_AB", "--horizon", "2", "--quiet", "--no-figures"]
#: A small, quick video, for the render commands.
VIDEO = ["--size", "64x48", "--fps", "5", "--quiet"]


def members(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


def nothing_written(folder: Path) -> bool:
    return not folder.exists() or not any(folder.iterdir())


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A converged quick plan (`gljmpa plan`) and the replay of it (replay_GLJI_AB.npz)."""
    out = tmp_path_factory.mktemp("plan")
    code = main(["plan", *QUICK, "--out", str(out)])
    assert code == 0
    plan = out / "plan_GLJI_AB.npz"
    problem, lam, inverse = load_plan_file(plan)
    replay_file = save_replay(out / "replay_GLJI_AB.npz", replay(problem, lam, inverse=inverse),
                              problem)
    return SimpleNamespace(plan=plan, replay=replay_file)


def simulate_plan(capsys, plan: Path, tmp_path: Path, *extra: str) -> tuple[int, str]:
    capsys.readouterr()
    out = tmp_path / "out"
    code = main(["simulate", "--plan", str(plan), "--out", str(out), "--quiet", *extra])
    err = capsys.readouterr().err
    assert nothing_written(out), "a rejected plan file must fail before anything is written"
    return code, err


def render_replay(capsys, replay_file: Path, tmp_path: Path, *extra: str) -> tuple[int, str]:
    capsys.readouterr()
    out = tmp_path / "out"
    code = main(["render", "--replay", str(replay_file), "--out", str(out), *VIDEO, *extra])
    err = capsys.readouterr().err
    assert nothing_written(out), "a rejected replay file must fail before anything is written"
    return code, err


# -- 7. sizes and limits: errors before any work ----------------------------------------------


def test_a_huge_basis_is_refused_at_once(tmp_path, capsys):
    out = tmp_path / "run"
    started = time.perf_counter()
    code = main(["plan", "--harmonics", "1000000", "--out", str(out), "--quiet"])
    elapsed = time.perf_counter() - started
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "the basis is too large" in err and "--max-coefficients" in err
    assert elapsed < 2.0, f"took {elapsed:.1f} s"
    assert not out.exists()


STUDY_24 = """\
[study]
name = "big"
seed = 1
max_cases = 10

[targets]
kind = "grid"
x = [0.6, 0.7]
y = [0.0, 0.1]

[weightings]
named = ["JP", "LJI", "GLJI1", "GLJI2", "GLJI3", "GLJI_AB"]
random = 0

[method]
gamma = [0.1]

[initial_guess]
kinds = ["paper"]
"""


def test_a_study_above_max_cases_is_refused():
    with pytest.raises(StudyFileError) as exc:
        parse_study(STUDY_24, "big.toml")
    # 2 × 2 grid targets × 6 named weightings × 1 method × 1 guess
    assert "expands to 24 cases, above the limit of 10" in str(exc.value)
    assert "max_cases" in exc.value.reason
    assert exc.value.line == 4  # max_cases = 10
    assert str(exc.value).startswith("big.toml, line 4: ")


def test_a_study_with_a_huge_basis_is_refused():
    text = STUDY_24.replace("max_cases = 10\n", "").replace(
        "[targets]", "[problem]\nharmonics = 1000000\n\n[targets]")
    with pytest.raises(StudyFileError) as exc:
        parse_study(text, "huge.toml")
    assert "max_coefficients" in str(exc.value)
    assert exc.value.line == 6  # harmonics = 1000000


def test_a_study_file_above_max_cases_fails_on_the_command_line(tmp_path, monkeypatch, capsys):
    path = tmp_path / "big.toml"
    path.write_text(STUDY_24)
    monkeypatch.chdir(tmp_path)
    code = main(["study", str(path), "--in-process", "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "expands to 24 cases, above the limit of 10" in err and str(path) in err
    assert [p.name for p in tmp_path.iterdir()] == ["big.toml"]


def test_too_many_replay_steps_are_refused_before_planning(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "--timestep", "1e-9", "--horizon", "2", "--inverse", "GLJI_AB",
                 "--out", str(out), "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "--max-replay-steps" in err
    assert not list(tmp_path.rglob("plan_*.npz")) and nothing_written(out)


def test_too_many_frames_are_refused_before_planning(tmp_path, capsys):
    out = tmp_path / "run"
    # 2 s at the default 30 fps and speed 2: 31 frames, above 10
    code = main(["render", "--max-frames", "10", "--horizon", "2", "--inverse", "GLJI_AB",
                 "--out", str(out), "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "--max-frames" in err
    assert not list(tmp_path.rglob("plan_*.npz")) and nothing_written(out)


def test_a_plan_file_with_an_unknown_member_is_refused(files, tmp_path, capsys):
    evil = rewrite(files.plan, tmp_path / "plan_GLJI_AB.npz", new_members=True,
                   evil=np.arange(3.0))
    code, err = simulate_plan(capsys, evil, tmp_path)
    one_error_line(err)
    assert code == 2
    assert "has members a gljmpa plan file does not have: evil" in err and str(evil) in err


def test_a_plan_file_above_the_size_limit_is_refused(files, tmp_path, capsys):
    # the plan's arrays (a 2 s trajectory, the history of ~660 iterations) exceed 1 KiB
    with pytest.raises(ValueError, match="above the limit") as exc:
        load_plan(files.plan, max_mib=0.001)
    assert "--max-archive-mib" in str(exc.value) and str(files.plan) in str(exc.value)
    code, err = simulate_plan(capsys, files.plan, tmp_path, "--max-archive-mib", "0.001")
    one_error_line(err)
    assert code == 2
    assert "above the limit" in err and "--max-archive-mib" in err


def test_more_sweep_steps_than_max_steps_are_refused():
    with pytest.raises(ValueError, match="exceeds max_steps"):
        PlanOptions(steps=10**9)


# -- 8. malformed plan files -------------------------------------------------------------------


@pytest.mark.parametrize("member, value, message", [
    ("problem", np.array(json.dumps([1, 2])), "malformed problem header"),
    ("lam", np.array(["a", "b", "c", "d", "e", "f", "g", "h", "i", "j"]), "lam holds text"),
    ("lam", np.arange(10) * (1 + 1j), "lam holds complex numbers"),
])
def test_a_malformed_plan_file_is_named(files, tmp_path, capsys, member, value, message):
    bad = rewrite(files.plan, tmp_path / "plan_GLJI_AB.npz", new_members=True,
                  **{member: value})
    code, err = simulate_plan(capsys, bad, tmp_path)
    one_error_line(err)
    assert code == 2
    assert message in err and str(bad) in err


def test_an_npy_file_is_not_a_plan(tmp_path, capsys):
    npy = tmp_path / "plan.npy"
    np.save(npy, np.arange(10.0))
    code, err = simulate_plan(capsys, npy, tmp_path)
    one_error_line(err)
    assert code == 2
    assert "not an NPZ archive" in err and str(npy) in err


def test_random_bytes_are_not_a_plan(tmp_path, capsys):
    noise = tmp_path / "plan_GLJI_AB.npz"
    noise.write_bytes(np.random.default_rng(SEED).bytes(4096))
    code, err = simulate_plan(capsys, noise, tmp_path)
    one_error_line(err)
    assert code == 2
    assert "not an NPZ archive" in err and str(noise) in err


# -- 8. malformed replay files -----------------------------------------------------------------


def test_a_good_replay_file_renders(files, tmp_path, capsys):
    """The control of the tests below: the unmodified replay file is accepted and rendered."""
    out = tmp_path / "out"
    code = main(["render", "--replay", str(files.replay), "--out", str(out), *VIDEO,
                 "--inverse", "GLJI_AB"])
    assert code == 0, capsys.readouterr().err
    assert (out / "video_GLJI_AB.mp4").stat().st_size > 0


def _qpos_wrong_shape(data):
    return {"qpos": data["qpos"][:, :3]}


def _qpos_nan(data):
    qpos = data["qpos"].copy()
    qpos[len(qpos) // 2, 2] = np.nan
    return {"qpos": qpos}


def _unknown_option(data):
    options = json.loads(str(data["options"]))
    options["evil"] = 1
    return {"options": np.array(json.dumps(options))}


def _stretched_time(data):
    return {"t": data["t"] * 1e6}


@pytest.mark.parametrize("change, message", [
    (_qpos_wrong_shape, "qpos has shape"),
    (_qpos_nan, "qpos is not finite"),
    (_unknown_option, "unknown replay option"),
    (_stretched_time, "time axis ends at"),
])
def test_a_malformed_replay_file_is_named(files, tmp_path, capsys, change, message):
    data = members(files.replay)
    bad = rewrite(files.replay, tmp_path / "replay_GLJI_AB.npz", new_members=True,
                  **change(data))
    code, err = render_replay(capsys, bad, tmp_path)
    one_error_line(err)
    assert code == 2
    assert message in err and str(bad) in err


def test_an_inverse_not_among_the_replays_is_named(files, tmp_path, capsys):
    code, err = render_replay(capsys, files.replay, tmp_path, "--inverse", "JP")
    one_error_line(err)
    assert code == 2
    assert "no replay of JP among the files given" in err
    assert str(files.replay) in err


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None,
                    reason="OSMesa is installed here")
def test_a_missing_gl_backend_says_what_to_install(files, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "gljmpa", "render", "--replay", str(files.replay), "--out",
         str(out), *VIDEO], env=dict(os.environ, MUJOCO_GL="osmesa"), cwd=tmp_path,
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    err = one_error_line(proc.stderr)
    assert "does not work here" in err and "apt-get install" in err
    assert not list(tmp_path.rglob("video_*")), "rendered without a GL backend"


# -- 6. a Dask cluster with no workers ---------------------------------------------------------


def test_a_cluster_without_workers_is_an_error(tmp_path):
    journal = Journal(tmp_path / "j.csv", journal_columns(st.ARITHMETIC_COLUMNS))
    tasks = [(f"case-{i}", {"i": i}) for i in range(3)]
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0",
                      silence_logs=logging.WARNING) as cluster:
        address = cluster.scheduler_address
        started = time.monotonic()
        with pytest.raises(StudyEngineError) as exc:
            run_tasks(tasks, st.arithmetic, journal=journal, scheduler=address,
                      worker_timeout=2, progress=None)
        elapsed = time.monotonic() - started
    message = str(exc.value)
    assert address in message and "0 workers" in message and "--worker-timeout" in message
    assert elapsed < 10, f"took {elapsed:.1f} s"
    assert journal.done() == {}

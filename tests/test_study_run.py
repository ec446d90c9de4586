"""Studies end to end: the same table in process and on a Dask cluster, resuming after a kill,
rejected targets, the verdict's arithmetic, and the command line's errors."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gljmpa.app.cli import main
from gljmpa.app.study_figures import write_figures
from gljmpa.studies.spec import DEFAULT_STUDY, load_study, parse_study
from gljmpa.studies.study import run_study
from gljmpa.studies.summary import summarize
from gljmpa.studies.table import read_table

TINY = """
[study]
name = "tiny"
seed = 11

[targets]
kind = "grid"
x = [0.6, 1.5]          # 1.5 m is beyond the reach l1 + l2 = 1.219 m: rejected
y = [0.0, 0.3]

[weightings]
named = ["JP", "GLJI_AB"]
random = 1

[method]
gamma = [0.1]
tol = 1e-3
max_iter = 400          # bounds the sampled weighting's wandering (below)

[initial_guess]
kinds = ["paper"]

[optimizer]
enabled = true
random_starts = 0
plan_starts = 1
lifts = 0
"""


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("study") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def in_process(tiny_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("in_process")
    return run_study(load_study(tiny_file), out, in_process=True, progress=None)


def test_rejected_targets_are_recorded_and_the_rest_runs(in_process):
    rows = read_table(in_process.out / "cases.csv")
    assert len(rows) == 4 * 3  # 4 grid targets × 3 weightings × 1 guess
    rejected = [r for r in rows if r["plan_status"] == "rejected"]
    assert {(r["target_x"], r["target_y"]) for r in rejected} == {("1.5", "0.0"), ("1.5", "0.3")}
    assert all("reach" in r["rejected"] for r in rejected)
    ran = [r for r in rows if r["plan_status"] != "rejected"]
    assert len(ran) == 6
    named = [r for r in ran if r["weighting_name"] in ("JP", "GLJI_AB")]
    assert all(r["plan_status"] == "converged" for r in named)
    # the sampled weighting (Q = S = 0, an ill-conditioned R, for this seed) drives λ away
    # (‖λ‖ ~ 70): it stops on the sweep's step cap or the iteration cap, which of the two
    # depends on round-off (its iterates amplify a 1e-16 difference ~30× per iteration);
    # either is recorded as a result, not an error
    sampled = [r for r in ran if r["weighting_name"].startswith("random")]
    assert {r["plan_status"] for r in sampled} <= {"converged", "inaccurate", "max_iter"}
    assert all(int(r["iterations"]) <= 400 for r in sampled)
    for r in (r for r in ran if r["plan_status"] == "converged"):
        assert float(r["error_norm"]) <= 1e-3
        # the optimizer's best is no longer than this plan (it started from the shortest
        # plan in each branch), and the ratio column is that quotient
        assert float(r["opt_length"]) <= float(r["length"]) * (1 + 1e-9)
        assert float(r["length_over_opt"]) == pytest.approx(
            float(r["length"]) / float(r["opt_length"]), rel=1e-12)
    optimal = read_table(in_process.out / "optimal.csv")
    assert len(optimal) == 2  # the two reachable targets
    for o in optimal:
        # the best is no shorter than the straight-line bound of the branch it ends in
        stem = "opt_" + o["opt_branch"].replace("-", "_")
        assert float(o["opt_length"]) >= float(o[f"{stem}_lower_bound"]) * (1 - 1e-9)


def test_the_study_figures_are_drawn_from_the_rows(in_process, tmp_path):
    written = write_figures(in_process.rows, tmp_path)
    assert sorted(p.name for p in written) == ["fig_length_ratio.png", "fig_workspace.png"]
    assert all(p.stat().st_size > 0 for p in written)


def test_local_cluster_gives_the_same_tables(in_process, tiny_file, tmp_path):
    clustered = run_study(load_study(tiny_file), tmp_path, workers=2, progress=None)
    assert clustered.plans.workers == 2
    for name in ("cases.csv", "optimal.csv"):
        assert (tmp_path / name).read_bytes() == (in_process.out / name).read_bytes()


def test_a_killed_study_resumes_without_recomputing(in_process, tiny_file, tmp_path):
    driver = subprocess.Popen(
        [sys.executable, "-m", "gljmpa", "study", str(tiny_file), "--out", str(tmp_path),
         "--in-process", "--quiet"], cwd=tmp_path, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL, start_new_session=True)
    journal = tmp_path / "cases.journal.csv"
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and driver.poll() is None:
            if journal.exists() and journal.read_text().count("\n") >= 1 + 5:
                break
            time.sleep(0.05)
    finally:
        os.killpg(driver.pid, signal.SIGKILL)
        driver.wait()
    done_before = journal.read_text().count("\n") - 1
    assert 5 <= done_before < 12, "the driver should be killed half-way"
    resumed = run_study(load_study(tiny_file), tmp_path, in_process=True, progress=None)
    assert resumed.plans.skipped == done_before
    assert resumed.plans.finished == 12 - done_before
    assert (tmp_path / "cases.csv").read_bytes() == (in_process.out / "cases.csv").read_bytes()


def test_summary_arithmetic_by_hand():
    def row(name, length, opt=0.8, branch="elbow-down", guess="paper"):
        return {"problem_key": "p", "method": "euler", "gamma": 0.02, "guess": guess,
                "weighting_name": name, "plan_status": "converged", "length": length,
                "length_over_opt": length / opt, "length_over_same_branch_opt": None,
                "branch": branch, "opt_branch": "elbow-up", "target_phi": 0.0,
                "target_x": 0.6, "target_y": 0.0}

    rows = [row("GLJI_AB", 1.0), row("JP", 2.0), row("random-000", 0.5),
            row("GLJI_AB", 3.0, guess="zero"), row("LJI", 1.5, guess="zero"),
            {**row("JP", 9.0, guess="zero"), "plan_status": "max_iter"}]
    verdict = summarize(rows)["verdict"]
    assert verdict["comparisons"] == 2
    assert verdict["ab_shortest_among_named"] == 0.5  # wins "paper", loses "zero" to LJI
    assert verdict["ab_shortest_among_all"] == 0.0  # random-000 beats it in "paper"
    assert verdict["ab_rank_all"]["max"] == 2 and verdict["ab_rank_named"]["max"] == 2
    assert verdict["ab_over_opt"]["median"] == pytest.approx((1.0 / 0.8 + 3.0 / 0.8) / 2)
    assert verdict["ab_in_optimal_branch"] == 0.0
    assert summarize(rows)["statuses"] == {"converged": 5, "max_iter": 1}


def test_cli_unreachable_scheduler_fails_fast(tiny_file, tmp_path, capsys):
    start = time.monotonic()
    code = main(["study", str(tiny_file), "--out", str(tmp_path), "--scheduler",
                 "tcp://127.0.0.1:9", "--quiet"])
    assert code == 2
    assert time.monotonic() - start < 15
    assert "tcp://127.0.0.1:9" in capsys.readouterr().err


def test_cli_malformed_study_names_the_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("tol = 1e-3", "tol = 1e-3\nspeed = 2"))
    code = main(["study", str(bad), "--out", str(tmp_path / "out"), "--quiet"])
    line = TINY.replace("tol = 1e-3", "tol = 1e-3\nspeed = 2").splitlines().index("speed = 2")
    err = capsys.readouterr().err
    assert code == 2 and f"line {line + 1}" in err and "speed" in err
    assert not (tmp_path / "out").exists()  # nothing written for a bad file


def test_default_study_parses_and_is_about_a_minute_of_work():
    spec = load_study(DEFAULT_STUDY)
    assert spec.optimizer.enabled and spec.study.seed == 2026
    from gljmpa.studies.cases import expand_cases

    cases = expand_cases(spec)
    assert 100 <= len(cases) <= 300 and not any(c.rejected for c in cases)
    assert math.isfinite(cases[0].T)
    assert parse_study(TINY).study.name == "tiny"

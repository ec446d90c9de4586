"""A study plans with the robot's constraints, as ``gljmpa plan`` does: ``[problem]
constraints = "auto"`` (the default) imposes the MJCF's joint ranges and the example's
``[limits]`` (rate, clearance), ``"none"`` plans without them; each row carries the plan's
constraint figures; the SRC, which declares no limits, keeps its problem and its keys."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gljmpa.app.bench_constraints import fine_states
from gljmpa.app.cli import main
from gljmpa.models.mjcf_example import model_path
from gljmpa.planner.options import PlanOptions
from gljmpa.studies.cases import expand_cases
from gljmpa.studies.spec import StudyFileError, parse_study
from gljmpa.studies.study import run_study
from gljmpa.studies.table import read_table
from gljmpa.studies.tasks import CONSTRAINT_COLUMNS

#: A one-case study: one robot's problem, one list point, GLJI_AB with γ = 0.5.
STUDY = """
[study]
name = "{name}"
seed = 1
{problem}
[targets]
kind = "list"
points = [{point}]

[weightings]
named = ["GLJI_AB"]

[method]
gamma = [0.5]
"""


def spot_study(extra: str = "") -> str:
    """SPOT's example problem (models/spot_robot.example.toml: x0, T, momentum), its target as
    a list point, the example's γ = 0.5 (gljmpa plan --model spot's default); ``extra``: lines
    appended to its [problem] table."""
    return STUDY.format(name="spot", problem=f'[problem]\nmodel = "spot"{extra}\n',
                        point="[0.1, 0.0, 0.9]")


def src_study(problem: str = "") -> str:
    """The paper's problem (the SRC's defaults), its target as a list point; ``problem``: a
    [problem] table, or none."""
    return STUDY.format(name="src", problem=problem, point="[0.0, 0.6, 0.0]")


def _arm_ranges() -> np.ndarray:
    """The arm joints' ranges as MuJoCo reads them from the MJCF, (joints, 2)."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(model_path("spot")))
    return np.array([m.jnt_range[j] for j in range(m.njnt) if m.jnt_limited[j]])


def _cli_lambda(capsys, tmp_path, *extra: str) -> np.ndarray:
    out = tmp_path / "cli"
    code = main(["plan", "--model", "spot", "--inverse", "GLJI_AB", "--out", str(out),
                 "--json", "--quiet", *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return np.array(json.loads(captured.out)["results"][0]["lambda"])


def _study_row(tmp_path, extra: str = "") -> tuple[dict, object]:
    spec = parse_study(spot_study(extra))
    run = run_study(spec, tmp_path / "study", in_process=True, progress=None)
    assert run.plans.failed == 0
    (row,) = read_table(tmp_path / "study" / "cases.csv")  # the table, as a reader sees it
    return row, expand_cases(spec)[0]


def test_a_spot_study_plans_within_the_limits_as_gljmpa_plan(tmp_path, capsys):
    row, case = _study_row(tmp_path)
    assert row["plan_status"] == "converged" and row["constraints"] == "auto"
    assert row["constraints_status"] == "met" and row["admissible"] == "true"
    assert float(row["joint_margin"]) >= 0.0 and json.loads(row["violations"]) == []
    assert 0.0 <= float(row["max_rate_ratio"]) <= 1.0 and float(row["min_clearance"]) >= 0.01
    lam = np.array(json.loads(row["lambda"]))
    # the same problem and code path as the command: the same λ, to the bit
    np.testing.assert_array_equal(lam, _cli_lambda(capsys, tmp_path))
    # a fresh sweep of that λ on the fine grid keeps the arm inside MuJoCo's ranges (±π/2)
    ranges = _arm_ranges()
    np.testing.assert_allclose(ranges, [[-math.pi / 2, math.pi / 2]] * 3)
    xs = fine_states(case.problem(), lam, PlanOptions(gamma=0.5))
    assert np.all(xs[:, 1:] >= ranges[:, 0]) and np.all(xs[:, 1:] <= ranges[:, 1])


def test_constraints_none_plans_the_unconstrained_plan(tmp_path, capsys):
    row, case = _study_row(tmp_path, '\nconstraints = "none"')
    assert row["plan_status"] == "converged" and row["constraints"] == "none"
    for column in ("constraints_status", "admissible", "joint_margin", "max_rate_ratio",
                   "min_clearance", "violations"):
        assert row[column] == "", column  # no constraints: the empty (null) cell
    assert case.problem().constraints is None
    lam = np.array(json.loads(row["lambda"]))
    np.testing.assert_array_equal(lam, _cli_lambda(capsys, tmp_path, "--constraints", "none"))
    # the example's unconstrained plan leaves θ1's range (1.987 rad measured, > π/2)
    xs = fine_states(case.problem(), lam, PlanOptions(gamma=0.5))
    assert xs[:, 1].max() > _arm_ranges()[0, 1]


def test_the_mode_is_in_an_mjcf_problems_key():
    auto = expand_cases(parse_study(spot_study("")))[0]
    none = expand_cases(parse_study(spot_study('\nconstraints = "none"')))[0]
    assert auto.problem_key != none.problem_key and auto.key != none.key
    assert "constraints" not in none.problem_parameters()  # the key it had before the mode


def test_a_bad_constraints_mode_names_the_key_and_its_line():
    text = spot_study('\nconstraints = "off"')
    with pytest.raises(StudyFileError, match=r"unknown constraints 'off' in \[problem\]; "
                                             "expected one of auto, none") as info:
        parse_study(text)
    assert info.value.line == text.splitlines().index('constraints = "off"') + 1
    assert "\n" not in str(info.value)


def test_a_start_outside_the_joint_range_is_named_before_planning():
    text = spot_study("\nx0 = [0.0, 2.0, -0.8, -0.4]")
    with pytest.raises(StudyFileError, match="x0 is outside the joint range of theta1") as info:
        parse_study(text)
    assert info.value.line == text.splitlines().index("x0 = [0.0, 2.0, -0.8, -0.4]") + 1
    parse_study(text.replace("x0 =", 'constraints = "none"\nx0 ='))  # no limits to break


def test_an_src_case_keeps_its_problem_and_its_key():
    case = expand_cases(parse_study(src_study("")))[0]
    assert case.constraints == "auto"  # the default, as gljmpa plan's
    assert case.problem().constraints is None
    assert set(case.problem_parameters()) == {"model", "target", "x0", "a3", "T", "harmonics"}
    assert "constraints" not in case.parameters()
    none = expand_cases(parse_study(src_study('[problem]\nconstraints = "none"')))[0]
    assert none.key == case.key and none.problem_key == case.problem_key
    # the SRC's problem is built without MuJoCo (a fresh process: this one may have it)
    code = ("import sys; from gljmpa.studies.cases import expand_cases; "
            "from gljmpa.studies.spec import parse_study; "
            f"c = expand_cases(parse_study({src_study('')!r}))[0]; "
            "assert c.problem().constraints is None; assert 'mujoco' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_an_older_src_study_folder_resumes(tmp_path):
    """A folder written before the constraint columns (its journal's header without them)
    resumes: its row is reused, not planned again, and the journal is rewritten under the new
    header with every row kept."""
    spec = parse_study(src_study(""))
    first = run_study(spec, tmp_path, in_process=True, progress=None)
    assert first.plans.finished == 1
    journal = tmp_path / "cases.journal.csv"
    rows = read_table(journal)
    old = [c for c in rows[0] if c not in CONSTRAINT_COLUMNS]
    with open(journal, "w", encoding="utf-8", newline="") as handle:  # as gljmpa wrote it
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerows([old, *([row[c] for c in old] for row in rows)])
    recorded = json.loads((tmp_path / "study.json").read_text())["studies"][0]["problem"]
    assert "constraints" not in recorded and "limits" not in recorded  # as gljmpa recorded it
    resumed = run_study(spec, tmp_path, in_process=True, progress=None)
    assert resumed.plans.skipped == 1 and resumed.plans.finished == 0
    again = read_table(journal)
    assert list(again[0]) == list(rows[0]) and again == rows  # new header; the row unchanged
    assert not list(tmp_path.glob(".*.tmp*")), "temporary files left behind"

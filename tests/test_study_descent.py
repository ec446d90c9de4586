"""Studies with the null-space descent and the ``auto`` end branch: the objective axis, keys
that plain cases keep, rows and the verdict per setting."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gljmpa.models.src_ik import branch_of, ik_solutions, nearest_lift
from gljmpa.studies.cases import expand_cases
from gljmpa.studies.spec import StudyFileError, parse_study
from gljmpa.studies.study import run_study
from gljmpa.studies.summary import summarize

SMALL = """
[study]
name = "descent"
seed = 5

[targets]
kind = "list"
points = [[0.0, 0.6, 0.0]]

[weightings]
named = ["JP", "GLJI_AB"]

[method]
gamma = [0.05]
tol = 1e-6
{objective}

[initial_guess]
kinds = ["paper", "auto"]
"""


def _spec(objective_line: str):
    return parse_study(SMALL.format(objective=objective_line))


def test_objective_axis_doubles_the_cases_and_keeps_plain_keys():
    plain = expand_cases(_spec(""))
    both = expand_cases(_spec('objective = ["none", "length"]'))
    assert len(both) == 2 * len(plain)
    assert {c.objective for c in both} == {None, "length"}
    # a study folder made before the axis existed is resumed: its cases keep their keys
    assert {c.key for c in both if c.objective is None} == {c.key for c in plain}
    assert not {c.key for c in both if c.objective} & {c.key for c in plain}
    assert all(c.row()["objective"] in ("none", "length") for c in both)


@pytest.mark.parametrize("line, message", [
    ('objective = "speed"', "unknown objective 'speed'"),
    ('objective = ["length", "length"]', "lists 'length' twice"),
])
def test_bad_objective_names_its_line(line, message):
    text = SMALL.format(objective=line)
    with pytest.raises(StudyFileError) as exc:
        parse_study(text)
    number = text.splitlines().index(line) + 1
    assert message in str(exc.value) and f"line {number}" in str(exc.value)


def test_auto_guess_is_refused_for_a_robot_without_known_branches():
    text = SMALL.format(objective="").replace("[targets]", '[problem]\nmodel = "ssrms"\n\n'
                                                           "[targets]")
    text = text.replace("points = [[0.0, 0.6, 0.0]]", "points = [[0, 0, 0, 1.0, 0.5, 0.3]]")
    with pytest.raises(StudyFileError, match="branch"):
        parse_study(text)


@pytest.fixture(scope="module")
def descent_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("descent_study")
    spec = parse_study(SMALL.format(objective='objective = ["length"]').replace(
        'kinds = ["paper", "auto"]', 'kinds = ["paper", "auto", "elbow-up"]'))
    return run_study(spec, out, in_process=True, progress=None)


def _bounds():
    """The straight-line distance from x0 to the nearest lift of each branch's IK solution:
    a lower bound on the length of every plan that ends in that branch."""
    x0 = np.array([0.0, 0.0, np.pi / 8])
    return {b: float(np.linalg.norm(nearest_lift(x0, x) - x0))
            for b, x in ik_solutions([0.0, 0.6, 0.0]).items()}


def test_descent_rows(descent_study):
    rows = descent_study.rows
    assert len(rows) == 6 and all(r["plan_status"] == "converged" for r in rows)
    bounds = _bounds()
    # x(T) is within ‖e‖ <= 1e-6 of y_d, within ~1e-6/σ_min(C) (σ_min = 0.44) of an end state
    slack = 1e-5
    nearest_up = {}
    for row in rows:
        assert float(row["projected_gradient"]) <= 1e-6
        assert float(row["objective_value"]) == pytest.approx(float(row["length"]))
        assert float(row["error_norm"]) <= 1e-6
        assert row["branch"] == branch_of(json.loads(row["x_T"]))
        assert float(row["length"]) >= bounds[row["branch"]] - slack
        if row["guess"] == "elbow-up":  # one start, at the nearest elbow-up end state
            assert row["branch"] == "elbow-up" and not row["start"]
            assert float(row["length"]) < 1.1 * bounds["elbow-up"]
            nearest_up[row["weighting_name"]] = float(row["length"])
        elif row["guess"] == "paper":
            assert not row["start"]
    # the search over every end state keeps its shortest plan, whichever branch and winding
    # it ends in (not asserted: a far start's can turn on round-off): it includes the start of
    # the "elbow-up" case (planned, or pruned by a bound the best is already below)
    for row in rows:
        if row["guess"] == "auto":
            assert row["start"]
            assert float(row["length"]) <= nearest_up[row["weighting_name"]]
    lam = [json.loads(r["lambda"]) for r in rows if r["guess"] == "paper"]
    # from the paper's λ0 both inverses reach one local minimum of the length: their λ differ
    # by ~1e-6 relative, as much as a 1e-7 relative perturbation of λ0 moves either (the
    # length is nearly flat along re-timings), 1000 × inside the bound, on any CPU
    assert np.linalg.norm(np.subtract(*lam)) < 1e-3 * np.linalg.norm(lam[0])


def test_summary_per_setting(descent_study):
    summary = summarize(descent_study.rows)
    assert set(summary["by_setting"]) == {"length/paper", "length/auto", "length/elbow-up"}
    for name, setting in summary["by_setting"].items():
        verdict = setting["verdict"]
        assert verdict["comparisons"] == 1
        if name == "length/auto":  # which minimum each search keeps is not asserted (above)
            continue
        # from one start each, JP and GLJI_AB descend to one minimum: their lengths differ by
        # ~1e-7 relative (the length is nearly flat along re-timings, and the descents stop at
        # ‖g‖ <= 1e-6), far inside the descent's tie 1e-5, so this holds on any CPU
        assert verdict["named_reach_one_minimum"] == 1.0
        assert verdict["ab_shortest_among_named"] == 1.0  # a tie at 1e-5 counts for both


def test_distinct_minima_by_hand():
    def row(name, length, objective="length"):
        return {"problem_key": "p", "method": "euler", "gamma": 0.02, "guess": "paper",
                "objective": objective, "weighting_name": name, "plan_status": "converged",
                "length": length, "length_over_opt": None,
                "length_over_same_branch_opt": None, "branch": "elbow-up",
                "opt_branch": "elbow-up", "target_phi": 0.0, "target_x": 0.6,
                "target_y": 0.0}

    rows = [row("GLJI_AB", 15.181377), row("JP", 15.181388), row("GLJI3", 18.35),
            row("GLJI_AB", 15.181377, "none"), row("JP", 15.181388, "none")]
    by = summarize(rows)["by_setting"]
    descent, plain = by["length/paper"]["verdict"], by["none/paper"]["verdict"]
    assert descent["distinct_minima_named"]["median"] == 2  # 15.18 twice (7e-7 apart), 18.35
    assert plain["distinct_minima_named"]["median"] == 2  # 7e-7 apart is two plain answers
    assert descent["ab_shortest_among_named"] == 1.0 and plain["ab_shortest_among_named"] == 1.0


def test_branch_search_guess_is_one_branchs_windings(tmp_path):
    """``auto-elbow-down``: the windings of elbow-down, the shortest converged plan kept; on the
    paper's target it is shorter than the plan from the nearest lift (guess ``elbow-down``)."""
    text = SMALL.format(objective='objective = ["length"]')
    text = text.replace('named = ["JP", "GLJI_AB"]', 'named = ["JP"]')
    text = text.replace('kinds = ["paper", "auto"]', 'kinds = ["elbow-down", "auto-elbow-down"]')
    study = run_study(parse_study(text), tmp_path / "study", in_process=True, progress=None)
    rows = {r["guess"]: r for r in study.rows}
    assert set(rows) == {"elbow-down", "auto-elbow-down"}
    down = nearest_lift([0.0, 0.0, np.pi / 8], ik_solutions([0.0, 0.6, 0.0])["elbow-down"])
    for row in rows.values():
        assert row["plan_status"] == "converged" and row["branch"] == "elbow-down"
        assert float(row["projected_gradient"]) <= 1e-6
        assert float(row["length"]) >= np.linalg.norm(down - [0.0, 0.0, np.pi / 8])
    # the search keeps the shortest plan that ends in elbow-down; the winding '+0,+1' gives
    # one 0.84 × as long as the nearest lift's, an outcome that stays the same when its λ0 is
    # perturbed by 1e-7 relative (checked when this test was written), so whichever start the
    # search keeps on a CPU (a far winding's branch can turn on round-off), it is that short
    searched = rows["auto-elbow-down"]
    assert searched["start"].startswith("elbow-down")
    assert float(searched["length"]) < 0.9 * float(rows["elbow-down"]["length"])
    (case,) = [c for c in expand_cases(parse_study(text)) if c.guess == "auto-elbow-down"]
    with pytest.raises(ValueError, match="several starts"):
        case.lambda0(case.problem())


@pytest.mark.parametrize("kind, message", [
    ("auto-elbow-sideways", "unknown guess kind 'auto-elbow-sideways'"),
    ("auto-", "unknown guess kind 'auto-'"),
])
def test_unknown_branch_search_names_its_line(kind, message):
    text = SMALL.format(objective="").replace('kinds = ["paper", "auto"]', f'kinds = ["{kind}"]')
    with pytest.raises(StudyFileError, match=message):
        parse_study(text)


def test_branch_search_guess_is_refused_for_a_robot_without_known_branches():
    text = SMALL.format(objective="").replace("[targets]", '[problem]\nmodel = "ssrms"\n\n'
                                                           "[targets]")
    text = text.replace("points = [[0.0, 0.6, 0.0]]", "points = [[0, 0, 0, 1.0, 0.5, 0.3]]")
    text = text.replace('kinds = ["paper", "auto"]', 'kinds = ["auto-elbow-up"]')
    with pytest.raises(StudyFileError, match="'auto-elbow-up'.*branch"):
        parse_study(text)

"""A study expanded into cases (studies.cases): deterministic, complete, seeded by purpose.

Expected counts are the products of the axis lengths written in the texts below; the reach of the
paper's arm is [|l1 − l2|, l1 + l2] = [0.019, 1.219] m (Sec. IV), its λ0 that of Sec. V; random
guesses are redrawn here from np.random.default_rng([seed, 2, k]) as the module documents.
"""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest

from gljmpa.studies.cases import Case, expand_cases, problem_keys
from gljmpa.studies.spec import parse_study

GRID = """\
[study]
name = "grid"
seed = 11

[problem]
x0 = [[0.0, 0.0, 0.39269908169872414], [0.0, 0.5, -0.5]]
a3 = [0.02, 0.0]

[targets]
kind = "grid"
x = [0.3, 0.6, 1.5]        # 1.5: outside the reach for every y
y = [-0.4, 0.0]

[weightings]
named = ["JP", "GLJI_AB"]
random = 2
families = [{ family = "AB", alpha = [0.5] }]

[method]
kind = ["euler", "flow"]
gamma = [0.02, 0.01]

[initial_guess]
kinds = ["paper", "zero", "random", "elbow-up", "elbow-down"]
random = 2
"""

RANDOM = """\
[study]
name = "random"
seed = 2026

[targets]
kind = "random"
count = 400
phi_range = [-0.3, 0.3]

[weightings]
named = ["LJI"]
random = 3

[initial_guess]
kinds = ["paper", "random"]
random = 2
"""

REACH = (0.019, 1.219)


@pytest.fixture(scope="module")
def grid_cases() -> list[Case]:
    return expand_cases(parse_study(GRID))


def test_counts_order_and_indices(grid_cases):
    targets, x0s, a3s = 3 * 2, 2, 2
    weightings = 2 + 2 + 1
    methods = 2 + 1  # two Euler γ, the flow
    guesses = 6  # paper, zero, random-0, random-1, elbow-up, elbow-down
    assert len(grid_cases) == targets * x0s * a3s * weightings * methods * guesses
    assert [c.index for c in grid_cases] == list(range(len(grid_cases)))
    first = grid_cases[0]
    assert first.target == (0.0, 0.3, -0.4) and first.x0 == (0.0, 0.0, math.pi / 8)
    assert first.a3 == 0.02 and first.weighting_name == "JP"
    assert (first.method, first.gamma, first.guess) == ("euler", 0.02, "paper")
    # the innermost axes: guesses, then methods, then weightings
    assert [c.guess for c in grid_cases[:6]] == ["paper", "zero", "random-0", "random-1",
                                                 "elbow-up", "elbow-down"]
    assert [(c.method, c.gamma) for c in grid_cases[:18:6]] == [
        ("euler", 0.02), ("euler", 0.01), ("flow", None)]
    assert [c.weighting_name for c in grid_cases[:90:18]] == [
        "JP", "GLJI_AB", "random-000", "random-001", "AB(alpha=0.5)"]
    # then T, a3, x0 and the target, row-major over phi × x × y
    assert [c.a3 for c in grid_cases[:180:90]] == [0.02, 0.0]
    assert [c.target for c in grid_cases[::360]] == [
        (0.0, 0.3, -0.4), (0.0, 0.3, 0.0), (0.0, 0.6, -0.4), (0.0, 0.6, 0.0),
        (0.0, 1.5, -0.4), (0.0, 1.5, 0.0)]


def test_same_spec_same_cases(grid_cases):
    again = expand_cases(parse_study(GRID))
    assert again == grid_cases
    assert [c.key for c in again] == [c.key for c in grid_cases]
    keys = [c.key for c in grid_cases]
    assert len(set(keys)) == len(keys) and all(len(k) == 16 for k in keys)
    int("".join(keys), 16)  # hex


def test_keys_do_not_depend_on_the_index(grid_cases):
    # one more target in front shifts every index, not a single key
    shifted = expand_cases(parse_study(GRID.replace("x = [0.3,", "x = [0.2, 0.3,")))
    by_key = {c.key: c for c in shifted}
    for case in grid_cases:
        moved = by_key[case.key]
        assert moved.index != case.index
        assert moved.problem_key == case.problem_key and moved.weighting == case.weighting


def test_problem_keys(grid_cases):
    keys = problem_keys(grid_cases)
    assert len(keys) == 3 * 2 * 2 * 2  # targets × x0 × a3 (× one T)
    assert keys == list(dict.fromkeys(c.problem_key for c in grid_cases))
    per_problem = {k: {(c.target, c.x0, c.a3, c.T) for c in grid_cases if c.problem_key == k}
                   for k in keys}
    assert all(len(v) == 1 for v in per_problem.values())


def test_unreachable_grid_targets_are_kept_and_rejected(grid_cases):
    rejected = [c for c in grid_cases if c.rejected is not None]
    assert {c.target[1] for c in rejected} == {1.5}
    assert len(rejected) == len(grid_cases) // 3
    reason = rejected[0].rejected
    assert "outside the arm's reach" in reason and "[0.019, 1.219]" in reason
    assert rejected[0].row()["rejected"] == reason
    with pytest.raises(ValueError, match="is rejected: target end effector"):
        rejected[0].problem()
    assert all(c.rejected is None for c in grid_cases if c.target[1] != 1.5)


def test_random_targets_lie_in_the_reach_annulus():
    cases = expand_cases(parse_study(RANDOM))
    targets = list(dict.fromkeys(c.target for c in cases))
    assert len(targets) == 400
    radii = np.array([math.hypot(x, y) for _, x, y in targets])
    phis = np.array([phi for phi, _, _ in targets])
    assert np.all((radii >= REACH[0]) & (radii <= REACH[1]))
    assert np.all((phis >= -0.3) & (phis <= 0.3))
    assert all(c.rejected is None for c in cases)
    # uniform by area: half the points inside the radius that halves the annulus' area
    # (binomial, n = 400: 0.5 ± 0.025)
    r_half = math.sqrt(0.5 * (REACH[0] ** 2 + REACH[1] ** 2))
    assert abs(np.mean(radii < r_half) - 0.5) < 0.075
    angles = np.array([math.atan2(y, x) for _, x, y in targets])
    assert abs(np.mean(angles > 0) - 0.5) < 0.075
    # seeded: another seed, other targets
    other = expand_cases(parse_study(RANDOM.replace("seed = 2026", "seed = 2027")))
    assert other[0].target != cases[0].target


def test_random_guesses_do_not_move_targets_or_weightings():
    def axes(text):
        cases = expand_cases(parse_study(text))
        targets = list(dict.fromkeys(c.target for c in cases))
        weightings = list(dict.fromkeys(json.dumps(c.weighting) for c in cases))
        return targets, weightings, {c.guess for c in cases}

    targets, weightings, guesses = axes(RANDOM)
    assert guesses == {"paper", "random-0", "random-1"}
    more = axes(RANDOM.replace("random = 2", "random = 5"))
    assert more[0] == targets and more[1] == weightings
    assert more[2] == {"paper"} | {f"random-{k}" for k in range(5)}
    fewer = axes(RANDOM.replace('kinds = ["paper", "random"]\nrandom = 2', 'kinds = ["zero"]'))
    assert fewer[0] == targets and fewer[1] == weightings
    assert sum(json.loads(w)["kind"] == "constant" for w in weightings) == 3


def test_case_builds_its_problem_weights_and_guesses(grid_cases):
    case = next(c for c in grid_cases if c.a3 == 0.0 and c.x0[1] == 0.5 and c.rejected is None
                and c.guess == "paper")
    problem = case.problem()
    np.testing.assert_array_equal(problem.y_d, case.target)
    np.testing.assert_array_equal(problem.x0, case.x0)
    assert problem.T == case.T and problem.basis.harmonics == case.harmonics
    assert problem.system.model.a3 == 0.0
    assert case.weights().name == case.weighting_name
    # the paper's λ0 (Sec. V): u1 = u2 = 0.04 sin ωt
    np.testing.assert_array_equal(case.lambda0(problem), [0, 0.04, 0, 0, 0, 0, 0.04, 0, 0, 0])
    by_guess = {c.guess: c for c in grid_cases if c.problem_key == case.problem_key
                and c.weighting_name == case.weighting_name and c.gamma == case.gamma}
    np.testing.assert_array_equal(by_guess["zero"].lambda0(problem), np.zeros(10))
    # random-k: the same vector for every problem, drawn from default_rng([seed, 2, k])
    other = next(c for c in grid_cases if c.guess == "random-1" and c.problem_key
                 != case.problem_key and c.rejected is None)
    expected = 0.05 * np.random.default_rng([11, 2, 1]).standard_normal(10)
    np.testing.assert_array_equal(by_guess["random-1"].lambda0(problem), expected)
    np.testing.assert_array_equal(other.lambda0(other.problem()), expected)
    assert not np.array_equal(by_guess["random-0"].lambda0(problem), expected)
    # elbow guesses: finite, different per branch
    up = by_guess["elbow-up"].lambda0(problem)
    down = by_guess["elbow-down"].lambda0(problem)
    assert up.shape == down.shape == (10,) and np.all(np.isfinite(up))
    assert not np.allclose(up, down)


def test_rows_are_flat_and_json_able(grid_cases):
    for case in grid_cases[:: 97]:
        row = case.row()
        assert "key" not in row  # the engine's column
        assert all(v is None or isinstance(v, str | int | float) for v in row.values())
        assert json.loads(row["weighting"]) == case.weighting
        assert json.loads(row["x0"]) == list(case.x0)
        assert (row["target_phi"], row["target_x"], row["target_y"]) == case.target
        json.dumps(row)


def test_cases_survive_pickling(grid_cases):
    # cases travel to worker processes
    for case in grid_cases[:: 131]:
        copy = pickle.loads(pickle.dumps(case))
        assert copy == case and hash(copy) == hash(case)
        np.testing.assert_array_equal(copy.weights().omega, case.weights().omega)

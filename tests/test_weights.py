"""Lagrangian weights (8): Table I, admissibility (Sec. III) and its failure messages."""

from __future__ import annotations

import math
import re

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import gljmpa.models as models
import gljmpa.planner as planner
from gljmpa.planner import tableau

I2, I3 = np.eye(2), np.eye(3)
Z32 = np.zeros((3, 2))

#: Table I of the paper, typed in: (Q, S, R) per inverse; J_4 (GLJI(AB)) is state-dependent.
TABLE_I = {
    "JP": (np.zeros((3, 3)), Z32, I2),
    "LJI": (I3, Z32, I2),
    "GLJI1": (I3, np.array([[1.0, 0], [0, 1], [0, 0]]), I2),
    "GLJI2": (np.array([[1.0, 0, 1], [0, 1, 0], [1, 0, 1]]),
              np.array([[1.0, 0], [0, 1], [1, 0]]), I2),
    "GLJI3": (np.array([[1.0, 0, 0], [0, 1, 1], [0, 1, 1]]),
              np.array([[1.0, 0], [0, 1], [0, 1]]), I2),
}


def test_table_i_names():
    assert tuple(planner.TABLE_I) == ("JP", "LJI", "GLJI1", "GLJI2", "GLJI3", "GLJI_AB")


@pytest.mark.parametrize("name", list(TABLE_I))
def test_table_i_constant_weights(name):
    Q, S, R = TABLE_I[name]
    w = planner.named_weights(name, 3, 2)
    assert w.name == name
    np.testing.assert_array_equal(w.Q, Q)
    np.testing.assert_array_equal(w.S, S)
    np.testing.assert_array_equal(w.R, R)
    np.testing.assert_array_equal(w.omega, np.block([[Q, S], [S.T, R]]))
    # admissible (Sec. III), checked here by eigenvalues ...
    schur = Q - S @ np.linalg.solve(R, S.T)
    assert np.linalg.eigvalsh(Q).min() >= -1e-15
    assert np.linalg.eigvalsh(R).min() > 0
    assert np.linalg.eigvalsh(schur).min() >= -1e-15
    # ... and by the planner
    planner.check_admissible(Q, S, R)


def test_glji_ab_is_admissible_along_the_src_linearisation(paper_problem, rng):
    # J_4: Q = AᵀA, S = AᵀB, R = BᵀB; Q − S R⁻¹ Sᵀ = Aᵀ (I − Π_B) A ≥ 0 when B has full rank.
    assert planner.named_weights("GLJI_AB").name == "GLJI_AB"
    system = paper_problem.system
    for _ in range(20):
        x = rng.uniform(-math.pi, math.pi, size=3)
        u = rng.normal(size=2)
        A, B = system.A(x, u), system.g(x)
        planner.check_admissible(A.T @ A, A.T @ B, B.T @ B)


def test_other_dimensions():
    for n, m in ((1, 1), (4, 3), (6, 2)):
        w = planner.named_weights("LJI", n, m)
        np.testing.assert_array_equal(w.Q, np.eye(n))
        np.testing.assert_array_equal(w.S, np.zeros((n, m)))
        np.testing.assert_array_equal(w.R, np.eye(m))
        np.testing.assert_array_equal(planner.named_weights("JP", n, m).Q, np.zeros((n, n)))
    np.testing.assert_array_equal(planner.named_weights("GLJI1", 4, 2).S,
                                  [[1, 0], [0, 1], [0, 0], [0, 0]])


@pytest.mark.parametrize("name, n, m, match", [
    ("GLJI2", 4, 2, r"GLJI2 is defined in Table I for n = 3, m = 2 only, got n = 4, m = 2"),
    ("GLJI3", 3, 1, r"GLJI3 is defined in Table I for n = 3, m = 2 only, got n = 3, m = 1"),
    ("GLJI2", 2, 1, r"n = 3, m = 2 only"),
    ("GLJI1", 1, 2, r"GLJI1 needs n >= m"),
    ("FOO", 3, 2, r"unknown inverse 'FOO'; choose one of JP, LJI, GLJI1, GLJI2, GLJI3, GLJI_AB"),
])
def test_named_weights_that_do_not_exist(name, n, m, match):
    with pytest.raises(ValueError, match=match):
        planner.named_weights(name, n, m)


# -- inadmissible constant weights -------------------------------------------------------------

INADMISSIBLE = [
    pytest.param(np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), Z32, I2,
                 r"Q is not symmetric", id="Q non-symmetric"),
    pytest.param(np.diag([1.0, -0.5, 2.0]), Z32, I2,
                 r"Q >= 0 fails, smallest eigenvalue of Q is -0\.5\b", id="Q indefinite"),
    # eigenvalues of [[1, 2], [2, 1]] are 3 and -1
    pytest.param(np.array([[1.0, 2.0], [2.0, 1.0]]), np.zeros((2, 1)), np.eye(1),
                 r"Q >= 0 fails, smallest eigenvalue of Q is -1\b", id="Q indefinite 2x2"),
    pytest.param(I3, Z32, np.array([[1.0, 1.0], [1.0, 1.0]]),
                 r"R > 0 fails", id="R singular"),
    pytest.param(I3, Z32, -I2, r"R > 0 fails, smallest eigenvalue of R is -1\b",
                 id="R negative"),
    pytest.param(I3, Z32, np.array([[1.0, 0.3], [0.0, 1.0]]), r"R is not symmetric",
                 id="R non-symmetric"),
    # Q − S Sᵀ = diag(−3, 1, 1)
    pytest.param(I3, np.array([[2.0, 0], [0, 0], [0, 0]]), I2,
                 r"Q - S R\^-1 S\^T >= 0 fails, smallest eigenvalue is -3\b", id="Schur"),
    pytest.param(np.diag([1.0, np.nan, 1.0]), Z32, I2, r"Q is not finite", id="Q NaN"),
    pytest.param(I3, np.full((3, 2), np.inf), I2, r"S is not finite", id="S inf"),
]


@pytest.mark.parametrize("Q, S, R, match", INADMISSIBLE)
def test_inadmissible_constant_weights(Q, S, R, match):
    with pytest.raises(ValueError, match=match):
        planner.check_admissible(Q, S, R)
    with pytest.raises(ValueError, match=r"inadmissible weights 'mine': " + match):
        planner.constant_weights(Q, S, R, name="mine")


@pytest.mark.parametrize("Q, S, R, match", [
    (I3, np.zeros((2, 2)), I2, r"S must be 3 x 2 to match Q \(3, 3\) and R \(2, 2\)"),
    (np.ones((3, 2)), Z32, I2, r"Q and R must be square"),
])
def test_inconsistent_weight_shapes(Q, S, R, match):
    with pytest.raises(ValueError, match=match):
        planner.constant_weights(Q, S, R)


# -- admissibility as a property ----------------------------------------------------------------

finite = dict(elements=st.floats(-2, 2, allow_nan=False, allow_infinity=False))


@st.composite
def admissible_blocks(draw):
    n = draw(st.integers(1, 5))
    m = draw(st.integers(1, 4))
    Lr = draw(arrays(float, (m, m), **finite))
    S = draw(arrays(float, (n, m), **finite))
    Lq = draw(arrays(float, (n, n), **finite))
    eps = draw(st.floats(0.05, 1.0))
    R = Lr @ Lr.T + eps * np.eye(m)  # R = Rᵀ > 0
    K = Lq @ Lq.T  # the Schur complement Q − S R⁻¹ Sᵀ, ≥ 0
    Q = K + S @ np.linalg.solve(R, S.T)
    return 0.5 * (Q + Q.T), S, R, K


@settings(max_examples=200, deadline=None)
@given(admissible_blocks())
def test_admissible_constructions_pass(blocks):
    Q, S, R, _ = blocks
    planner.check_admissible(Q, S, R)
    w = planner.constant_weights(Q, S, R)
    w.check_dimensions(*S.shape)


@settings(max_examples=200, deadline=None)
@given(admissible_blocks(), st.floats(0.05, 2.0))
def test_pushing_the_schur_complement_negative_fails(blocks, delta):
    Q, S, R, K = blocks
    eig, vec = np.linalg.eigh(K)
    v = vec[:, 0]
    Q_bad = Q - (eig[0] + delta) * np.outer(v, v)  # Q − S R⁻¹ Sᵀ now has eigenvalue −δ
    with pytest.raises(ValueError, match=r"(Q >= 0|Q - S R\^-1 S\^T >= 0) fails"):
        planner.check_admissible(Q_bad, S, R)


# -- weights along the sweep ---------------------------------------------------------------------

@numba.njit
def _shrinking_R(t, x, u, A, B):
    # R(t) = (1 − t/5) I: positive for t < 5, not for t >= 5
    n, m = x.size, u.size
    return np.zeros((n, n)), np.zeros((n, m)), (1.0 - t / 5.0) * np.eye(m)


@pytest.fixture(scope="module")
def shrinking():
    return planner.function_weights(_shrinking_R, name="shrinking R")


def test_function_weights_inadmissible_along_the_sweep(paper_problem, shrinking):
    assert paper_problem.T == 20.0
    with pytest.raises(ValueError, match=r"'shrinking R' along the sweep: R > 0 fails") as info:
        planner.run_sweep(paper_problem, shrinking, paper_problem.lambda0, steps=64,
                          tableau=tableau.DOP853)
    found = re.search(r"smallest eigenvalue of R is (\S+) at t = (\S+)", str(info.value))
    assert found, str(info.value)
    eigenvalue, t = float(found.group(1)), float(found.group(2))
    # min over [0, 20] of 1 − t/5 is −3, at t = 20
    assert eigenvalue == pytest.approx(-3.0, abs=1e-9)
    assert t == pytest.approx(20.0, abs=1e-9)
    with pytest.raises(ValueError, match=r"R > 0 fails.* at t = "):
        planner.plan(paper_problem, shrinking)


def test_function_weights_admissible_on_a_shorter_horizon(shrinking):
    # the same weights on T = 4 < 5 are admissible everywhere: no error, W = ∫ Pᵀ R P dt > 0
    problem = models.paper_problem(T=4.0)
    sw = planner.run_sweep(problem, shrinking, problem.lambda0, steps=64,
                           tableau=tableau.DOP853)
    assert np.linalg.eigvalsh(sw.W).min() > 0
    # R(t) = (1 − t/5) I and S = Q = 0: W_00 = ∫_0^4 (1 − t/5) dt = 4 − 1.6
    assert sw.W[0, 0] == pytest.approx(4.0 - 16.0 / 10.0, rel=1e-12)


def test_dimension_mismatch_names_the_shapes(singular_system):
    basis = planner.FourierBasis(T=1.0, harmonics=1)
    problem = planner.PlanningProblem(system=singular_system, x0=[0.0, 0.0], y_d=[1.0, 0.0],
                                      basis=basis)
    wrong = planner.named_weights("LJI", 3, 1)
    with pytest.raises(ValueError, match=r"weights 'LJI': Q has shape \(3, 3\), the system "
                                         r"needs \(2, 2\) \(n = 2, m = 1\)"):
        planner.plan(problem, wrong)
    wrong_m = planner.constant_weights(np.eye(2), np.zeros((2, 2)), np.eye(2), name="m=2")
    with pytest.raises(ValueError, match=r"S has shape \(2, 2\), the system needs \(2, 1\)"):
        planner.plan(problem, wrong_m)
    with pytest.raises(ValueError, match=r"GLJI2 is defined in Table I for n = 3, m = 2 only"):
        planner.plan(problem, "GLJI2")


def test_ab_family_refused_with_more_inputs_than_states():
    """R = BᵀB of an n × m input matrix has rank <= n: with m > n it is singular, the weights
    inadmissible (Table I's condition R > 0), whatever the state."""
    with pytest.raises(ValueError, match=r"R = B\^T B is singular .* m = 3 inputs and n = 2"):
        planner.named_weights("GLJI_AB").check_dimensions(2, 3)
    planner.ab_weights(0.5).check_dimensions(3, 3)  # square B may have full rank: accepted
    from gljmpa.planner.weights import defined_inverses

    assert "GLJI_AB" not in defined_inverses(2, 3) and "GLJI_AB" in defined_inverses(3, 2)

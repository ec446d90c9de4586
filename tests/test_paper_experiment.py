"""The paper's experiment (Sec. V): the SRC robot, six Jacobian inverses of Table I, γ = 0.02.

Expected values come from the paper (x0, y_d, T, λ0, a3, γ), from the oracle sweep (replaying
the returned plans), and from the Euler step (13) itself: near a regular point
e_{θ+1} = (1 − γ) e_θ + O(‖Δλ_θ‖²).

The paper's conjecture — GLJI(AB) gives the shortest trajectory — is *not* asserted; the
lengths are reported (``record_property`` and stdout) as an observation only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import gljmpa.models as models
import gljmpa.planner as planner
from gljmpa.planner.oracle import oracle_sweep

# Sec. V of the paper
X0 = np.array([0.0, 0.0, math.pi / 8])
Y_D = np.array([0.0, 0.6, 0.0])
T = 20.0
A3 = 0.02
GAMMA = 0.02
LAMBDA0 = np.array([0, 0.04, 0, 0, 0, 0, 0.04, 0, 0, 0])


def test_the_problem_is_the_papers(paper_problem):
    assert paper_problem.T == T
    np.testing.assert_array_equal(paper_problem.x0, X0)
    np.testing.assert_array_equal(paper_problem.y_d, Y_D)
    np.testing.assert_array_equal(paper_problem.lambda0, LAMBDA0)
    np.testing.assert_array_equal(models.paper_lambda0(), LAMBDA0)
    assert paper_problem.basis.harmonics == 2 and not paper_problem.basis.orthonormal
    assert paper_problem.system.params[4] == A3  # p = (I, B, C, D, a3, l1, l2)
    assert planner.PlanOptions().gamma == GAMMA
    assert planner.PlanOptions().tol == 1e-6  # docs/conventions.md §3


@pytest.mark.parametrize("orthonormal", [False, True])
def test_lambda0_controls_are_0_04_sin_omega_t(orthonormal):
    problem = models.paper_problem(orthonormal=orthonormal)
    t = np.linspace(0.0, T, 1001)
    u = problem.basis.controls(problem.lambda0, t, 2)
    expected = 0.04 * np.sin(2 * math.pi / T * t)
    np.testing.assert_allclose(u, np.column_stack([expected, expected]), rtol=0, atol=1e-15)


def test_first_step_deviation_from_1_minus_gamma_is_second_order(paper_problem):
    # ‖e1‖/‖e0‖ − (1 − γ) = O(γ²) at the regular λ0: the fitted exponent is ≈ 2
    gammas = np.array([0.02, 0.01, 0.005, 0.0025])
    deviations = []
    for gamma in gammas:
        result = planner.plan(paper_problem, "GLJI_AB",
                              planner.PlanOptions(gamma=float(gamma), max_iter=1, steps=256))
        e = result.history.error_norm
        deviations.append(abs(e[1] / e[0] - (1 - gamma)))
    slope, _ = np.polyfit(np.log(gammas), np.log(deviations), 1)
    assert 1.7 <= slope <= 2.3, f"deviation ~ γ^{slope:.2f}"


@pytest.fixture(scope="module")
def experiment(paper_problem):
    return {name: planner.plan(paper_problem, name) for name in planner.TABLE_I}


@pytest.mark.slow
@pytest.mark.parametrize("name", planner.TABLE_I)
def test_every_inverse_converges(experiment, paper_problem, name):
    result = experiment[name]
    assert result.inverse == name
    assert result.status is planner.Status.CONVERGED, result.message
    assert result.gamma == GAMMA
    assert result.error_norm <= 1e-6
    np.testing.assert_allclose(result.trajectory.y[-1], Y_D, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.trajectory.x[0], X0, rtol=0, atol=0)
    assert result.trajectory.t[0] == 0.0 and result.trajectory.t[-1] == T
    assert result.integration_error <= 10 * planner.PlanOptions().sweep_tol
    # replay the plan with the independent oracle sweep
    x_T, *_ = oracle_sweep(paper_problem, planner.named_weights(name), result.lam)
    assert np.linalg.norm(paper_problem.system.k(x_T) - Y_D) <= 1e-6 + 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("name", planner.TABLE_I)
def test_history_is_consistent(experiment, name):
    result = experiment[name]
    h = result.history
    K = result.iterations
    assert K > 0
    for log in (h.error_norm, h.length, h.energy, h.sigma_min):
        assert log.shape == (K + 1,)
        assert np.all(np.isfinite(log))
    assert h.step_norm.shape == (K,)
    assert h.error_norm[-1] == pytest.approx(result.error_norm, rel=1e-12)
    assert np.all(h.error_norm[:-1] > 1e-6)  # stopped at the first iterate with ‖e‖ <= tol
    # result.length comes from the finer sampling sweep; the iteration's sweeps hold the
    # length to 1e-8 relative (planner.steps.LENGTH_SLACK × sweep_tol).
    assert h.length[-1] == pytest.approx(result.length, rel=2e-8)
    assert result.sweeps >= K + 1


@pytest.mark.slow
@pytest.mark.parametrize("name", planner.TABLE_I)
def test_error_decays_like_one_minus_gamma(experiment, name):
    # Euler step (13): e_{θ+1} = (1 − γ) e_θ + O(‖Δλ_θ‖²), so ‖e_{θ+1}‖/‖e_θ‖ ≈ 0.98 while the
    # steps are small. On this problem the first iterate passes close to a singular
    # configuration (σ_min(J) drops to ~0.02 at θ = 1, the step there is ~35× the later ones and
    # ‖e‖ grows by 4–26 %); such large-step iterations are held to the remainder bound only.
    h = experiment[name].history
    e, steps = h.error_norm[:51], h.step_norm[:50]
    small = steps < 0.1
    assert small.sum() >= 40
    np.testing.assert_allclose(e[1:][small] / e[:-1][small], 1 - GAMMA, rtol=0, atol=0.01)
    # | ‖e_{θ+1}‖ − (1 − γ)‖e_θ‖ | <= ‖e_{θ+1} − (1 − γ) e_θ‖ <= κ ‖Δλ_θ‖², κ ~ ½‖D²K‖ (here
    # at most ~1.3; a step 20 % too long or short would show as κ ≈ 8 at ‖Δλ‖ ≈ 0.02)
    remainder = np.abs(e[1:] - (1 - GAMMA) * e[:-1])
    assert np.all(remainder <= 5.0 * steps**2), (remainder / steps**2).max()


@pytest.mark.slow
def test_lengths_observation(experiment, paper_problem, record_property):
    """Fig. 5's lengths l = ∫‖x'‖ dt, reported, not ranked (the paper's conjecture)."""
    lengths = {name: experiment[name].length for name in planner.TABLE_I}
    for name, length in lengths.items():
        x = experiment[name].trajectory.x
        assert length >= np.linalg.norm(x[-1] - x[0])  # no shorter than the chord
        record_property(f"length_{name}", length)
    print("\ntrajectory lengths (gamma = 0.02): " +
          ", ".join(f"{name} {length:.4f}" for name, length in lengths.items()))

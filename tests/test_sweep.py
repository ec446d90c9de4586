"""The compiled sweep against independent references.

References: the slow scipy DOP853 oracle (``gljmpa.planner.oracle``) for x(T), Z(T), W, ℓ, E;
central differences of the end-point map λ ↦ k(x_λ(T)) for J = C(T) Z(T); scipy's adaptive
solver for the recorded states; analytic SRC Jacobians for the numeric ones.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import gljmpa.planner as planner
from gljmpa.models import src_robot
from gljmpa.planner import tableau
from gljmpa.planner.oracle import oracle_sweep
from gljmpa.planner.steps import choose_steps

# -- an admissible state- and time-dependent weighting --------------------------------------
#    Q = a I_3, S = b [I_2; 0], R = r I_2 with a = 1 + θ2² ≥ 1, |b| ≤ 1/2, r = 1 + sin²θ1/2 ≥ 1:
#    Q − S R⁻¹ Sᵀ = a I − (b²/r) diag(1, 1, 0) ≥ (1 − 1/4) I > 0.


@numba.njit
def _state_time_weights(t, x, u, A, B):
    n, m = x.size, u.size
    a = 1.0 + x[2] ** 2
    b = 0.5 * math.cos(0.3 * t)
    r = 1.0 + 0.5 * math.sin(x[1]) ** 2
    return a * np.eye(n), b * np.eye(n, m), r * np.eye(m)



WEIGHTS = {name: planner.named_weights(name) for name in planner.TABLE_I}
WEIGHTS["state-time"] = planner.function_weights(_state_time_weights, name="state-time")


def _random_lambda(rng: np.random.Generator, s: int, scale: float = 0.06) -> np.ndarray:
    return rng.normal(scale=scale, size=s)


@pytest.fixture(scope="module")
def lam(paper_problem):
    return _random_lambda(np.random.default_rng(7), paper_problem.s)


@pytest.mark.parametrize("name", list(WEIGHTS))
def test_sweep_matches_oracle(paper_problem, lam, name):
    weights = WEIGHTS[name]
    steps, estimate, _ = choose_steps(paper_problem, weights, lam, tableau.DOP853, 1e-10)
    assert estimate <= 1e-10
    sw = planner.run_sweep(paper_problem, weights, lam, steps=steps, tableau=tableau.DOP853)
    x_T, Z_T, W, length, energy = oracle_sweep(paper_problem, weights, lam)
    assert sw.steps == steps
    np.testing.assert_allclose(sw.x_T, x_T, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sw.Z_T, Z_T, rtol=0, atol=1e-8)
    assert np.linalg.norm(sw.W - W) <= 1e-8 * np.linalg.norm(W)
    np.testing.assert_array_equal(sw.W, sw.W.T)
    assert sw.energy == pytest.approx(energy, rel=1e-8)


@pytest.mark.parametrize("name", ["JP", "GLJI_AB", "state-time"])
def test_rk4_sweep_matches_oracle(paper_problem, lam, name):
    weights = WEIGHTS[name]
    steps, _, _ = choose_steps(paper_problem, weights, lam, tableau.RK4, 1e-10)
    sw = planner.run_sweep(paper_problem, weights, lam, steps=steps, tableau=tableau.RK4)
    x_T, Z_T, W, *_ = oracle_sweep(paper_problem, weights, lam)
    np.testing.assert_allclose(sw.x_T, x_T, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sw.Z_T, Z_T, rtol=0, atol=1e-8)
    assert np.linalg.norm(sw.W - W) <= 1e-8 * np.linalg.norm(W)


@pytest.mark.parametrize("tab", [tableau.DOP853, tableau.RK4], ids=lambda t: t.name)
def test_length_matches_oracle(paper_problem, lam, tab):
    # ℓ is not part of choose_steps' accuracy criterion (x(T), Z(T) only), so it is checked
    # at a fixed fine step count.
    x_T, Z_T, W, length, energy = oracle_sweep(paper_problem, WEIGHTS["JP"], lam,
                                               rtol=1e-13, atol=1e-15)
    sw = planner.run_sweep(paper_problem, WEIGHTS["JP"], lam, steps=1024, tableau=tab)
    assert sw.length == pytest.approx(length, rel=1e-9)
    assert sw.energy == pytest.approx(energy, rel=1e-9)
    # a curve is no shorter than its chord
    assert sw.length >= np.linalg.norm(sw.x_T - paper_problem.x0)


def test_energy_is_the_control_energy_in_closed_form(paper_problem, lam):
    # E = ∫‖P λ‖² dt = Σ_i λ_iᵀ Gram λ_i with the listed basis' Gram diag(T, T/2, …).
    sw = planner.run_sweep(paper_problem, WEIGHTS["JP"], lam, steps=64, tableau=tableau.DOP853)
    T = paper_problem.T
    gram = np.diag([T, T / 2, T / 2, T / 2, T / 2])
    blocks = lam.reshape(2, 5)
    assert sw.energy == pytest.approx(sum(b @ gram @ b for b in blocks), rel=1e-12)


def test_jacobian_matches_finite_differences_of_the_end_point_map(paper_problem, lam):
    system = paper_problem.system
    weights = WEIGHTS["JP"]
    steps = 256

    def end_point(lam_):
        sw = planner.run_sweep(paper_problem, weights, lam_, steps=steps,
                               tableau=tableau.DOP853, sensitivities=False)
        return system.k(sw.x_T)

    sw = planner.run_sweep(paper_problem, weights, lam, steps=steps, tableau=tableau.DOP853)
    J = system.C(sw.x_T) @ sw.Z_T  # (5): J = C(T) Z(T)
    h = 1e-5
    J_fd = np.empty_like(J)
    for j in range(lam.size):
        dl = np.zeros_like(lam)
        dl[j] = h
        J_fd[:, j] = (end_point(lam + dl) - end_point(lam - dl)) / (2 * h)
    np.testing.assert_allclose(J, J_fd, rtol=0, atol=1e-7 * max(1.0, np.abs(J).max()))


def test_sweep_without_sensitivities(paper_problem, lam):
    weights = WEIGHTS["LJI"]
    full = planner.run_sweep(paper_problem, weights, lam, steps=64, tableau=tableau.DOP853)
    bare = planner.run_sweep(paper_problem, weights, lam, steps=64, tableau=tableau.DOP853,
                             sensitivities=False)
    np.testing.assert_allclose(bare.x_T, full.x_T, rtol=0, atol=1e-15)
    assert bare.length == pytest.approx(full.length, rel=1e-14)
    assert not bare.Z_T.any() and not bare.W.any()  # documented: zeros when not computed


def test_recorded_states_match_scipy(paper_problem, lam):
    system, basis = paper_problem.system, paper_problem.basis
    steps = 128
    sw = planner.run_sweep(paper_problem, WEIGHTS["JP"], lam, steps=steps,
                           tableau=tableau.DOP853, sensitivities=False, record=True)
    assert sw.xs.shape == (steps + 1, 3)
    np.testing.assert_array_equal(sw.xs[0], paper_problem.x0)
    np.testing.assert_array_equal(sw.xs[-1], sw.x_T)
    t = np.linspace(0.0, paper_problem.T, steps + 1)

    def rhs(t_, x):
        return system.f(x) + system.g(x) @ (basis.P(t_, 2) @ lam)

    ref = solve_ivp(rhs, (0.0, paper_problem.T), paper_problem.x0, method="DOP853",
                    t_eval=t, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sw.xs, ref.y.T, rtol=0, atol=1e-9)


def _fit_order(steps: np.ndarray, errors: np.ndarray) -> float:
    slope, _ = np.polyfit(np.log(steps), np.log(errors), 1)
    return -slope


@pytest.mark.parametrize("tab, expected, lo, hi", [
    (tableau.RK4, 4, 3.7, 4.3),
    (tableau.DOP853, 8, 7.5, 9.5),
])
def test_convergence_order_is_fitted(paper_problem, lam, tab, expected, lo, hi):
    weights = WEIGHTS["JP"]
    x_T, Z_T, *_ = oracle_sweep(paper_problem, weights, lam, rtol=1e-13, atol=1e-15)
    steps, errors = [], []
    for N in (4, 8, 16, 32, 64, 128, 256, 512):
        sw = planner.run_sweep(paper_problem, weights, lam, steps=N, tableau=tab)
        err = max(np.abs(sw.x_T - x_T).max(), np.abs(sw.Z_T - Z_T).max())
        # keep the asymptotic range: below 1e-3 (past the pre-asymptotic regime) and above
        # 1e-11 (well clear of the oracle's and the round-off error)
        if 1e-11 < err < 1e-3:
            steps.append(N)
            errors.append(err)
    assert len(steps) >= 3, f"too few points in the asymptotic range: {steps}"
    order = _fit_order(np.array(steps, float), np.array(errors))
    assert lo <= order <= hi, f"{tab.name}: fitted order {order:.2f}, expected {expected}"


def test_choose_steps_meets_its_target(paper_problem, lam):
    weights = WEIGHTS["GLJI_AB"]
    x_T, Z_T, *_ = oracle_sweep(paper_problem, weights, lam, rtol=1e-13, atol=1e-15)
    for tab, target in ((tableau.RK4, 1e-8), (tableau.DOP853, 1e-11)):
        steps, estimate, sweeps = choose_steps(paper_problem, weights, lam, tab, target)
        assert estimate <= target
        assert steps >= 8 and steps & (steps - 1) == 0  # N_MIN · 2^j
        assert sweeps == round(math.log2(steps / 8)) + 2
        sw = planner.run_sweep(paper_problem, weights, lam, steps=steps, tableau=tab)
        actual = max(np.abs(sw.x_T - x_T).max(), np.abs(sw.Z_T - Z_T).max())
        assert actual <= 10 * target


@pytest.fixture(scope="module")
def src_numeric_jacobians(paper_problem):
    """System (17) without its analytic Jacobians: A and C by central differences."""
    return planner.ControlAffineSystem(
        n=3, m=2, r=3, drift=src_robot.drift, input_matrix=src_robot.input_matrix,
        output=src_robot.output, params=paper_problem.system.params, name="SRC, numeric")


def test_numeric_jacobians_match_analytic(paper_problem, src_numeric_jacobians, rng):
    analytic, numeric = paper_problem.system, src_numeric_jacobians
    assert analytic.jacobians_analytic == (True, True)
    assert numeric.jacobians_analytic == (False, False)
    for _ in range(50):
        x = rng.uniform(-4.0, 4.0, size=3)
        u = rng.normal(scale=0.5, size=2)
        np.testing.assert_allclose(numeric.A(x, u), analytic.A(x, u), rtol=0, atol=1e-8)
        np.testing.assert_allclose(numeric.C(x), analytic.C(x), rtol=0, atol=1e-8)


_FRESH_PROCESS_SWEEP = """
import numpy as np
from gljmpa import models, planner
from gljmpa.planner import tableau  # noqa: F401 (planner.tableau below)
problem = models.paper_problem()
sw = planner.run_sweep(problem, planner.named_weights("JP"), problem.lambda0, steps=16,
                       tableau=planner.tableau.DOP853)
assert np.all(np.isfinite(sw.x_T))
"""


@pytest.mark.slow
def test_sweep_compiles_with_a_populated_disk_cache(tmp_path):
    """A sweep must work in a new process whatever earlier processes left in numba's cache.

    Regression: with ``cache=True`` on a kernel that takes compiled functions as arguments, each
    process appended a cache entry that never matched in the next one, and re-saving the index
    re-pickled earlier entries' function types, which failed with "ReferenceError: underlying
    object has vanished" once numba's deque of NUMBA_FUNCTION_CACHE_SIZE (default 128) loaded
    functions no longer held them. A cache size of 2 reaches that state with two processes.
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), NUMBA_FUNCTION_CACHE_SIZE="2")
    for run in (1, 2):
        proc = subprocess.run([sys.executable, "-c", _FRESH_PROCESS_SWEEP], env=env, cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)
        last = proc.stderr.strip().splitlines()[-1:] or [""]
        assert proc.returncode == 0, f"process {run}: {last[0]}"

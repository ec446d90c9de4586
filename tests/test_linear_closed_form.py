"""A linear time-invariant system, where everything has a closed form.

For x' = A x + B u, y = C x and u = P(t) λ the end-point map is affine in λ:
``x_λ(T) = e^{AT} x0 + Z(T) λ`` with ``Z(t) = ∫_0^t e^{A(t−τ)} B P(τ) dτ``; J = C Z(T) and W do
not depend on λ. One GLJI step (13) with γ = 1 therefore solves the problem exactly, and the
step is the W-weighted minimum-norm solution of J μ = −e0 (the KKT system of (8)–(9)).

Reference values are computed here without the sweep kernel: the Fourier basis obeys the linear
ODE φ' = Λ φ, so [vec Z; φ] solves an LTI system and Z(t) is a matrix exponential
(scipy.linalg.expm); W = ∫ [Z; P]ᵀ Ω [Z; P] dt by adaptive quadrature (scipy quad_vec).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from linear_system import linear_system
from scipy.integrate import quad_vec

import gljmpa.planner as planner
from gljmpa.planner import tableau

N, M, R_OUT = 3, 2, 2
A_MAT = np.array([[0.0, 1.0, 0.0], [-1.0, -0.3, 0.5], [0.2, 0.0, -0.4]])
B_MAT = np.array([[0.0, 0.3], [1.0, 0.0], [0.5, 1.0]])
C_MAT = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 1.0]])
T = 3.0
HARMONICS = 2
X0 = np.array([0.5, -0.2, 0.1])
Y_D = np.array([1.0, -0.5])


@pytest.fixture(scope="module")
def lti_system():
    return linear_system(A_MAT, B_MAT, C_MAT, name="LTI")


def _problem(system, orthonormal=False, lambda0=None):
    basis = planner.FourierBasis(T=T, harmonics=HARMONICS, orthonormal=orthonormal)
    return planner.PlanningProblem(system=system, x0=X0, y_d=Y_D, basis=basis,
                                   lambda0=lambda0, name="LTI")


# -- the independent closed form ------------------------------------------------------------

def _basis_ode(orthonormal: bool):
    """Λ and φ(0) with φ' = Λ φ for φ = (1, sin ωt, cos ωt, sin 2ωt, cos 2ωt) (scaled)."""
    omega = 2 * np.pi / T
    nb = 2 * HARMONICS + 1
    Lam = np.zeros((nb, nb))
    phi0 = np.zeros(nb)
    phi0[0] = 1.0
    for j in range(1, HARMONICS + 1):
        s, c = 2 * j - 1, 2 * j
        Lam[s, c] = j * omega  # (sin jωt)' = jω cos jωt
        Lam[c, s] = -j * omega  # (cos jωt)' = −jω sin jωt
        phi0[c] = 1.0
    if orthonormal:
        phi0[0] /= np.sqrt(T)
        phi0[1:] *= np.sqrt(2 / T)
    return Lam, phi0


class ClosedForm:
    """Z(t), P(t), J, W and x_λ(T) of the LTI system from matrix exponentials."""

    def __init__(self, Q, S, R, orthonormal=False):
        Lam, self.phi0 = _basis_ode(orthonormal)
        nb = Lam.shape[0]
        self.nb, self.s = nb, M * nb
        # state w = [vec Z (column-major, n·s); φ (nb)]:  Z[:, c]' = A Z[:, c] + B[:, k] φ_l,
        # c = k·nb + l (λ is input-major), and φ' = Λ φ
        size = N * self.s + nb
        big = np.zeros((size, size))
        for c in range(self.s):
            k, l = divmod(c, nb)
            rows = slice(c * N, (c + 1) * N)
            big[rows, rows] = A_MAT
            big[rows, N * self.s + l] = B_MAT[:, k]
        big[N * self.s:, N * self.s:] = Lam
        self.big = big
        self.w0 = np.concatenate([np.zeros(N * self.s), self.phi0])
        self.Omega = np.block([[Q, S], [S.T, R]])

    def Z_and_P(self, t):
        w = scipy.linalg.expm(self.big * t) @ self.w0
        Z = w[:N * self.s].reshape(self.s, N).T
        phi = w[N * self.s:]
        P = np.kron(np.eye(M), phi[None, :])
        return Z, P

    def J(self):
        Z, _ = self.Z_and_P(T)
        return C_MAT @ Z

    def W(self):
        def integrand(t):
            Z, P = self.Z_and_P(t)
            Y = np.vstack([Z, P])
            return Y.T @ self.Omega @ Y

        W, err = quad_vec(integrand, 0.0, T, epsabs=1e-14, epsrel=1e-13, limit=200)
        return 0.5 * (W + W.T)

    def x_T(self, lam):
        Z, _ = self.Z_and_P(T)
        return scipy.linalg.expm(A_MAT * T) @ X0 + Z @ lam


def _random_admissible(rng):
    """Constant Q, S, R with R > 0 and Q − S R⁻¹ Sᵀ = L Lᵀ ≥ 0 by construction."""
    L_r = rng.normal(size=(M, M))
    R = L_r @ L_r.T + 0.5 * np.eye(M)
    S = rng.normal(scale=0.7, size=(N, M))
    L_q = rng.normal(scale=0.5, size=(N, N))
    Q = S @ np.linalg.solve(R, S.T) + L_q @ L_q.T
    return 0.5 * (Q + Q.T), S, R


# GLJI(AB) of an LTI system is constant: Q = AᵀA, S = AᵀB, R = BᵀB (Table I, J_4).
WEIGHT_CASES = ["JP", "constant QSR", "GLJI_AB"]


@pytest.fixture(scope="module", params=WEIGHT_CASES)
def case(request):
    if request.param == "JP":
        Q, S, R = np.zeros((N, N)), np.zeros((N, M)), np.eye(M)
        weights = planner.named_weights("JP", N, M)
    elif request.param == "GLJI_AB":
        Q, S, R = A_MAT.T @ A_MAT, A_MAT.T @ B_MAT, B_MAT.T @ B_MAT
        weights = planner.named_weights("GLJI_AB", N, M)
    else:
        Q, S, R = _random_admissible(np.random.default_rng(11))
        weights = planner.constant_weights(Q, S, R, name="constant QSR")
    cf = ClosedForm(Q, S, R)
    return weights, cf, cf.J(), cf.W()


LAMBDA0 = np.random.default_rng(5).normal(scale=0.3, size=M * (2 * HARMONICS + 1))


def test_closed_form_self_check():
    # φ(t) from expm(Λ t) is the listed Fourier basis, and P(t) matches the planner's basis.
    cf = ClosedForm(np.zeros((N, N)), np.zeros((N, M)), np.eye(M))
    basis = planner.FourierBasis(T=T, harmonics=HARMONICS)
    w = 2 * np.pi / T
    for t in (0.0, 0.37, 1.9, T):
        _, P = cf.Z_and_P(t)
        phi = [1, np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t)]
        np.testing.assert_allclose(P[0, :5], phi, atol=1e-13)
        np.testing.assert_allclose(P, basis.P(t, M), atol=1e-13)


def test_sweep_matches_closed_form(lti_system, case):
    weights, cf, J, W = case
    problem = _problem(lti_system, lambda0=LAMBDA0)
    steps, _, _ = planner.steps.choose_steps(problem, weights, LAMBDA0, tableau.DOP853, 1e-11)
    sw = planner.run_sweep(problem, weights, LAMBDA0, steps=steps, tableau=tableau.DOP853)
    np.testing.assert_allclose(sw.x_T, cf.x_T(LAMBDA0), rtol=0, atol=1e-10)
    np.testing.assert_allclose(lti_system.C(sw.x_T) @ sw.Z_T, J, rtol=0, atol=1e-10)
    assert np.linalg.norm(sw.W - W) <= 1e-9 * np.linalg.norm(W)


def test_jp_weight_matrix_is_the_gram_matrix(lti_system):
    # JP: W = ∫ Pᵀ P dt = blockdiag(diag(T, T/2, T/2, T/2, T/2), …) for the listed basis,
    # whatever the system.
    gram = np.diag(np.tile([T, T / 2, T / 2, T / 2, T / 2], M))
    cf = ClosedForm(np.zeros((N, N)), np.zeros((N, M)), np.eye(M))
    np.testing.assert_allclose(cf.W(), gram, rtol=0, atol=1e-12)
    problem = _problem(lti_system, lambda0=LAMBDA0)
    sw = planner.run_sweep(problem, planner.named_weights("JP", N, M), LAMBDA0, steps=32,
                           tableau=tableau.DOP853)
    np.testing.assert_allclose(sw.W, gram, rtol=0, atol=1e-12)


def test_one_step_with_gamma_one_solves_the_problem(lti_system, case):
    weights, cf, J, W = case
    problem = _problem(lti_system, lambda0=LAMBDA0)
    e0 = C_MAT @ cf.x_T(LAMBDA0) - Y_D
    assert np.linalg.norm(e0) > 0.1  # a real correction is needed
    Winv_Jt = np.linalg.solve(W, J.T)
    lam1 = LAMBDA0 - Winv_Jt @ np.linalg.solve(J @ Winv_Jt, e0)  # (13) with γ = 1

    result = planner.plan(problem, weights, planner.PlanOptions(gamma=1.0, max_iter=1))
    assert result.iterations == 1
    assert result.status is planner.Status.CONVERGED, result.message
    np.testing.assert_allclose(result.lam, lam1, rtol=0, atol=1e-9 * np.abs(lam1).max())
    assert result.error_norm <= 1e-9
    np.testing.assert_allclose(result.trajectory.y[-1], Y_D, rtol=0, atol=1e-9)
    np.testing.assert_allclose(C_MAT @ cf.x_T(result.lam), Y_D, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.history.error_norm[0], np.linalg.norm(e0), rtol=1e-9)
    assert result.history.error_norm.shape == (2,) and result.history.step_norm.shape == (1,)
    assert result.history.step_norm[0] == pytest.approx(np.linalg.norm(lam1 - LAMBDA0),
                                                        rel=1e-9)


def test_step_is_the_weighted_minimum_norm_solution(lti_system, case, rng):
    weights, cf, J, W = case
    problem = _problem(lti_system, lambda0=LAMBDA0)
    e0 = C_MAT @ cf.x_T(LAMBDA0) - Y_D
    result = planner.plan(problem, weights, planner.PlanOptions(gamma=1.0, max_iter=1))
    mu = result.lam - LAMBDA0
    # KKT of  min ½ μᵀ W μ  s.t.  J μ = −e0:  [[W, Jᵀ], [J, 0]] [μ; ν] = [0; −e0]
    s, r = W.shape[0], J.shape[0]
    kkt = np.block([[W, J.T], [J, np.zeros((r, r))]])
    mu_kkt = np.linalg.solve(kkt, np.concatenate([np.zeros(s), -e0]))[:s]
    np.testing.assert_allclose(mu, mu_kkt, rtol=0, atol=1e-9 * np.abs(mu_kkt).max())
    # no other solution of J μ = −e0 has a smaller W-norm
    null = scipy.linalg.null_space(J)
    for _ in range(20):
        other = mu_kkt + null @ rng.normal(size=null.shape[1])
        assert mu @ W @ mu <= other @ W @ other + 1e-12


def test_orthonormal_jp_step_is_the_moore_penrose_step(lti_system):
    # With ∫ Pᵀ P = I (orthonormal basis), JP's W = I and (13) is the pseudoinverse step.
    cf = ClosedForm(np.zeros((N, N)), np.zeros((N, M)), np.eye(M), orthonormal=True)
    problem = _problem(lti_system, orthonormal=True, lambda0=LAMBDA0)
    e0 = C_MAT @ cf.x_T(LAMBDA0) - Y_D
    result = planner.plan(problem, "JP", planner.PlanOptions(gamma=1.0, max_iter=1))
    np.testing.assert_allclose(result.lam, LAMBDA0 - np.linalg.pinv(cf.J()) @ e0,
                               rtol=0, atol=1e-9)


def test_gamma_scales_the_error_exactly(lti_system):
    # Affine end-point map: e_{θ+1} = (1 − γ) e_θ exactly, for every θ.
    problem = _problem(lti_system, lambda0=LAMBDA0)
    gamma = 0.3
    calls = []
    result = planner.plan(problem, "LJI", planner.PlanOptions(gamma=gamma, max_iter=5),
                          progress=lambda it, err: calls.append((it, err)))
    e = result.history.error_norm
    assert e.shape == (6,)
    np.testing.assert_allclose(e[1:] / e[:-1], 1 - gamma, rtol=1e-8)
    assert result.status is planner.Status.MAX_ITER
    assert result.iterations == 5
    # progress(iteration, ‖e‖) after every evaluated iterate
    assert [it for it, _ in calls] == list(range(6))
    np.testing.assert_array_equal([err for _, err in calls], e)


# -- the step (13) on its own ---------------------------------------------------------------

def _spd(rng, s):
    L = rng.normal(size=(s, s))
    return L @ L.T + 0.1 * np.eye(s)


@pytest.mark.parametrize("r, s", [(1, 3), (3, 10), (4, 4)])
def test_glji_step_closed_form(rng, r, s):
    J = rng.normal(size=(r, s))
    W = _spd(rng, s)
    e = rng.normal(size=r)
    gamma = 0.37
    step = planner.glji_step(J, W, e, gamma, 1e-12)
    Winv_Jt = np.linalg.solve(W, J.T)
    M_ = J @ Winv_Jt
    expected = -gamma * Winv_Jt @ np.linalg.solve(M_, e)
    np.testing.assert_allclose(step.delta, expected, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(J @ step.delta, -gamma * e, rtol=1e-10, atol=1e-12)
    eig = np.linalg.eigvalsh(M_)  # cond(M) = rcond⁻²
    assert step.rcond == pytest.approx(np.sqrt(eig[0] / eig[-1]), rel=1e-8)

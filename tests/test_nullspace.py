"""The projected gradient of planner.nullspace against explicit linear algebra.

For an SPD weight matrix W (s × s), a full-row-rank Jacobian J (r × s) and a gradient ∇F, the
projected gradient is the W-orthogonal projection of W⁻¹∇F onto the null space of J:

    g = (I − W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹J) W⁻¹∇F,    J g = 0,    W g − ∇F ∈ range(Jᵀ),
    gᵀWg = ∇Fᵀg,

and g = 0 exactly when ∇F ∈ range(Jᵀ) (a KKT point). The references here are the formula with
numpy.linalg.inv, least squares for the range test, and scipy's null_space; none of them is the
library's Cholesky/SVD route.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from gljmpa.planner.glji import SingularStepError
from gljmpa.planner.nullspace import ProjectedGradient, projected_gradient

SINGULAR_TOL = 1e-9
SHAPES = [(1, 2), (1, 5), (2, 10), (3, 10), (4, 7), (5, 5)]


def _spd(rng, s):
    """A random SPD matrix with a moderate condition number."""
    L = rng.normal(size=(s, s))
    return L @ L.T + 0.1 * np.eye(s)


def _explicit(J, W, grad):
    """(I − W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹J) W⁻¹ ∇F, with explicit inverses."""
    Winv = np.linalg.inv(W)
    Minv = np.linalg.inv(J @ Winv @ J.T)
    P = np.eye(W.shape[0]) - Winv @ J.T @ Minv @ J
    return P @ Winv @ grad


@pytest.fixture(params=SHAPES, ids=[f"r{r}-s{s}" for r, s in SHAPES])
def case(request, rng):
    r, s = request.param
    J = rng.normal(size=(r, s))
    W = _spd(rng, s)
    grad = rng.normal(size=s)
    return J, W, grad


def test_g_is_the_explicit_formula(case):
    J, W, grad = case
    pg = projected_gradient(J, W, grad, SINGULAR_TOL)
    assert isinstance(pg, ProjectedGradient)
    expected = _explicit(J, W, grad)
    scale = np.linalg.norm(np.linalg.solve(W, grad))
    np.testing.assert_allclose(pg.g, expected, rtol=0, atol=1e-10 * scale)
    assert pg.norm == pytest.approx(np.linalg.norm(expected), rel=1e-9, abs=1e-12 * scale)


def test_g_lies_in_the_null_space_of_J(case):
    J, W, grad = case
    g = projected_gradient(J, W, grad, SINGULAR_TOL).g
    assert np.linalg.norm(J @ g) <= 1e-12 * np.linalg.norm(J) * max(1.0, np.linalg.norm(g))


def test_w_g_differs_from_the_gradient_by_a_combination_of_the_rows_of_J(case):
    J, W, grad = case
    pg = projected_gradient(J, W, grad, SINGULAR_TOL)
    residual = grad - W @ pg.g  # = Jᵀ μ for some μ
    mu, *_ = np.linalg.lstsq(J.T, residual, rcond=None)
    assert np.linalg.norm(J.T @ mu - residual) <= 1e-10 * max(1.0, np.linalg.norm(grad))
    # the multipliers are those W picks: μ = (JW⁻¹Jᵀ)⁻¹ J W⁻¹ ∇F
    Winv = np.linalg.inv(W)
    np.testing.assert_allclose(mu, np.linalg.solve(J @ Winv @ J.T, J @ Winv @ grad),
                               rtol=1e-8, atol=1e-10 * np.linalg.norm(grad))
    # the reported Lagrangian gradient is ∇F − Jᵀμ = W g
    np.testing.assert_allclose(pg.lagrangian, W @ pg.g, rtol=0,
                               atol=1e-10 * max(1.0, np.linalg.norm(grad)))


def test_g_is_the_w_orthogonal_projection_onto_the_null_space(case):
    J, W, grad = case
    g = projected_gradient(J, W, grad, SINGULAR_TOL).g
    null = scipy.linalg.null_space(J)
    # W⁻¹∇F − g is W-orthogonal to every null-space direction
    defect = null.T @ W @ (np.linalg.solve(W, grad) - g)
    assert np.linalg.norm(defect) <= 1e-10 * max(1.0, np.linalg.norm(grad))
    # projecting again changes nothing (P² = P)
    again = projected_gradient(J, W, W @ g, SINGULAR_TOL).g
    np.testing.assert_allclose(again, g, rtol=0, atol=1e-10 * max(1.0, np.linalg.norm(g)))


def test_decrease_is_the_w_norm_and_the_directional_derivative(case):
    J, W, grad = case
    pg = projected_gradient(J, W, grad, SINGULAR_TOL)
    g = _explicit(J, W, grad)
    w_norm = g @ W @ g
    assert pg.decrease == pytest.approx(w_norm, rel=1e-9)
    assert pg.decrease == pytest.approx(grad @ g, rel=1e-9)
    assert pg.decrease >= 0.0


def test_scaling(case):
    J, W, grad = case
    g = projected_gradient(J, W, grad, SINGULAR_TOL).g
    # g is linear in ∇F and inversely proportional to the scale of W; J's row scaling is void
    np.testing.assert_allclose(projected_gradient(J, W, -3.0 * grad, SINGULAR_TOL).g, -3.0 * g,
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(projected_gradient(J, 4.0 * W, grad, SINGULAR_TOL).g, g / 4.0,
                               rtol=1e-10, atol=1e-12)
    D = np.diag(np.linspace(0.5, 2.0, J.shape[0]))
    np.testing.assert_allclose(projected_gradient(D @ J, W, grad, SINGULAR_TOL).g, g,
                               rtol=1e-9, atol=1e-11)


def test_zero_when_the_gradient_is_a_combination_of_the_rows_of_J(case, rng):
    J, W, _ = case
    grad = J.T @ rng.normal(size=J.shape[0])  # ∇F ∈ range(Jᵀ): a KKT point
    pg = projected_gradient(J, W, grad, SINGULAR_TOL)
    scale = np.linalg.norm(np.linalg.solve(W, grad))
    assert pg.norm <= 1e-11 * scale
    assert abs(pg.decrease) <= 1e-20 * scale**2 * np.linalg.norm(W) + 1e-24
    np.testing.assert_allclose(pg.lagrangian, 0.0, atol=1e-11 * np.linalg.norm(grad))


def test_square_invertible_J_leaves_no_null_space(rng):
    J = rng.normal(size=(4, 4))
    pg = projected_gradient(J, _spd(rng, 4), rng.normal(size=4), SINGULAR_TOL)
    assert pg.norm <= 1e-12


def test_identity_metric_is_the_orthogonal_projector(rng):
    J = rng.normal(size=(2, 6))
    grad = rng.normal(size=6)
    pg = projected_gradient(J, np.eye(6), grad, SINGULAR_TOL)
    np.testing.assert_allclose(pg.g, (np.eye(6) - np.linalg.pinv(J) @ J) @ grad, rtol=0,
                               atol=1e-12)


@pytest.mark.parametrize("how", ["repeated row", "zero row", "combination", "more rows"])
def test_rank_deficient_J_raises(rng, how):
    s = 6
    W = _spd(rng, s)
    grad = rng.normal(size=s)
    J = rng.normal(size=(3, s))
    if how == "repeated row":
        J[2] = J[0]
    elif how == "zero row":
        J[1] = 0.0
    elif how == "combination":
        J[2] = 2.0 * J[0] - 0.5 * J[1]
    else:
        J = rng.normal(size=(s + 1, s))
    with pytest.raises(SingularStepError, match="singular"):
        projected_gradient(J, W, grad, SINGULAR_TOL)


def test_ill_conditioning_is_judged_by_singular_tol(rng):
    s = 5
    W = np.eye(s)
    J = np.zeros((2, s))
    J[0, 0], J[1, 1] = 1.0, 1e-6  # σ_min/σ_max of J W^(-1/2) = 1e-6
    grad = rng.normal(size=s)
    pg = projected_gradient(J, W, grad, 1e-7)  # accepted
    np.testing.assert_allclose(pg.g, np.concatenate([[0.0, 0.0], grad[2:]]), atol=1e-12)
    with pytest.raises(SingularStepError, match="1e-06 < 1e-05"):  # names the ratio and tol
        projected_gradient(J, W, grad, 1e-5)


@pytest.mark.parametrize("how", ["negative eigenvalue", "zero matrix", "semidefinite"])
def test_non_positive_definite_W_raises(rng, how):
    s = 5
    J = rng.normal(size=(2, s))
    grad = rng.normal(size=s)
    Q, _ = np.linalg.qr(rng.normal(size=(s, s)))
    if how == "negative eigenvalue":
        W = Q @ np.diag([2.0, 1.0, 0.5, 0.3, -0.1]) @ Q.T
    elif how == "zero matrix":
        W = np.zeros((s, s))
    else:
        W = Q @ np.diag([2.0, 1.0, 0.5, 0.3, 0.0]) @ Q.T
        W[-1, -1] -= 1e-12  # round-off must not make it pass
    with pytest.raises(SingularStepError, match="positive definite"):
        projected_gradient(J, W, grad, SINGULAR_TOL)

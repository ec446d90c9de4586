"""The Fourier control basis (11) and the basis-scaling invariance of GLJMPA
(docs/conventions.md §1).

References: the functions (1, sin ωt, cos ωt, …) written out here; their Gram matrices by
adaptive quadrature and in closed form (∫ sin² = ∫ cos² = T/2 over whole periods). Invariance:
scaling the basis by D (P → P D⁻¹, λ → D λ) maps Z → Z D⁻¹, W → D⁻¹ W D⁻¹, J → J D⁻¹, so the step
Δλ of (13) maps to D Δλ and u_θ(t) = P(t) λ_θ is unchanged at every θ.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad_vec

import gljmpa.models as models
import gljmpa.planner as planner


def _listed(t, T, harmonics):
    """P_b(t) as listed in Sec. V: (1, sin ωt, cos ωt, sin 2ωt, cos 2ωt, …), ω = 2π/T."""
    w = 2 * math.pi / T
    out = [1.0]
    for j in range(1, harmonics + 1):
        out += [math.sin(j * w * t), math.cos(j * w * t)]
    return np.array(out)


@pytest.mark.parametrize("harmonics", [0, 1, 2, 3])
@pytest.mark.parametrize("T", [1.0, 20.0])
def test_evaluate_is_the_listed_basis(T, harmonics):
    literal = planner.FourierBasis(T=T, harmonics=harmonics)
    ortho = planner.FourierBasis(T=T, harmonics=harmonics, orthonormal=True)
    assert literal.size == ortho.size == 2 * harmonics + 1
    scale = np.array([1 / math.sqrt(T)] + [math.sqrt(2 / T)] * (2 * harmonics))
    ts = np.linspace(0.0, T, 13)
    for t in ts:
        np.testing.assert_allclose(literal.evaluate(t), _listed(t, T, harmonics), atol=1e-14)
        np.testing.assert_allclose(ortho.evaluate(t), scale * _listed(t, T, harmonics),
                                   atol=1e-14)
    # array input is time-major
    np.testing.assert_allclose(literal.evaluate(ts), [_listed(t, T, harmonics) for t in ts],
                               atol=1e-14)


@pytest.mark.parametrize("T", [1.0, 20.0])
def test_gram_matrices_by_quadrature(T):
    literal = planner.FourierBasis(T=T, harmonics=2)
    ortho = planner.FourierBasis(T=T, harmonics=2, orthonormal=True)
    for basis, expected in ((literal, np.diag([T, T / 2, T / 2, T / 2, T / 2])),
                            (ortho, np.eye(5))):
        quad, _ = quad_vec(lambda t, b=basis: np.outer(b.evaluate(t), b.evaluate(t)), 0.0, T,
                           epsabs=1e-13, epsrel=1e-13)
        np.testing.assert_allclose(quad, expected, rtol=0, atol=1e-11 * T)
        np.testing.assert_allclose(basis.gram(), expected, rtol=0, atol=1e-13 * T)


def test_P_is_block_diagonal_and_controls_are_input_major(rng):
    basis = planner.FourierBasis(T=20.0, harmonics=2)
    m, size = 3, basis.size
    lam = rng.normal(size=m * size)
    ts = rng.uniform(0.0, 20.0, size=7)
    u = basis.controls(lam, ts, m)
    assert u.shape == (7, m)
    for row, t in zip(u, ts, strict=True):
        phi = _listed(t, 20.0, 2)
        P = basis.P(t, m)
        assert P.shape == (m, m * size)
        for i in range(m):
            for j in range(m):
                block = P[i, j * size:(j + 1) * size]
                np.testing.assert_allclose(block, phi if i == j else 0.0, atol=1e-15)
            # λ[i·size + k] multiplies φ_k in u_i
            assert row[i] == pytest.approx(sum(lam[i * size + k] * phi[k] for k in range(size)),
                                           abs=1e-14)
        np.testing.assert_allclose(P @ lam, row, atol=1e-14)


@pytest.mark.parametrize("bad, match", [
    (dict(T=0.0), "T must be positive"),
    (dict(T=-1.0), "T must be positive"),
    (dict(T=math.inf), "T must be positive and finite"),
    (dict(T=1.0, harmonics=-1), "harmonics must be >= 0"),
    (dict(T=1.0, harmonics=1.5), "harmonics must be an integer"),
])
def test_bad_basis(bad, match):
    with pytest.raises(ValueError, match=match):
        planner.FourierBasis(**bad)


# -- basis-scaling invariance of the iterates ---------------------------------------------------

ITERATIONS = 20
STEPS = 128  # fixed, so both runs integrate on the same grid
GRID = np.linspace(0.0, 20.0, 401)


def _run(problem, inverse, lambda0=None):
    options = planner.PlanOptions(max_iter=ITERATIONS, steps=STEPS)
    return planner.plan(problem, inverse, options, lambda0=lambda0)


def _controls(result, problem):
    return problem.basis.controls(result.lam, GRID, problem.system.m)


@pytest.mark.parametrize("inverse", ["JP", "GLJI3", "GLJI_AB"])
def test_literal_and_orthonormal_bases_give_the_same_iterates(inverse):
    literal = models.paper_problem()
    ortho = models.paper_problem(orthonormal=True)
    # the mapped λ0 gives the paper's u0(t) = (0.04 sin ωt, 0.04 sin ωt) in both bases
    u0 = 0.04 * np.sin(2 * np.pi * GRID / 20.0)
    for problem in (literal, ortho):
        np.testing.assert_allclose(problem.basis.controls(problem.lambda0, GRID, 2),
                                   np.column_stack([u0, u0]), atol=1e-15)
    a, b = _run(literal, inverse), _run(ortho, inverse)
    assert a.iterations == b.iterations == ITERATIONS
    ua, ub = _controls(a, literal), _controls(b, ortho)
    assert np.abs(ua - u0[:, None]).max() > 1e-2  # the iteration did move the controls
    np.testing.assert_allclose(ub, ua, rtol=0, atol=1e-10 * np.abs(ua).max())
    np.testing.assert_allclose(b.trajectory.u, a.trajectory.u, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.trajectory.x, a.trajectory.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.history.error_norm, a.history.error_norm, rtol=1e-9)
    np.testing.assert_allclose(b.history.length, a.history.length, rtol=1e-9)
    # the parameters themselves differ by the scaling: λ_ortho = λ_literal / scale
    np.testing.assert_allclose(b.lam, a.lam / np.tile(ortho.basis.scale, 2), rtol=1e-9,
                               atol=1e-12)


def _scaled_basis(scale: np.ndarray) -> planner.FourierBasis:
    """The paper's basis with each function multiplied by scale[k].

    FourierBasis offers only two scalings; an arbitrary one is made by replacing its (frozen)
    ``scale`` field, which evaluate, gram and the compiled kernel all read.
    """
    basis = planner.FourierBasis(T=20.0, harmonics=2)
    scale = np.array(scale, dtype=float)
    scale.flags.writeable = False
    object.__setattr__(basis, "scale", scale)
    return basis


scales = st.lists(st.floats(min_value=0.05, max_value=20.0), min_size=5, max_size=5)
lambdas = st.lists(st.floats(min_value=-0.06, max_value=0.06), min_size=10, max_size=10)


@settings(max_examples=8, deadline=None)
@given(scale=scales, lam0=lambdas, inverse=st.sampled_from(["JP", "LJI", "GLJI_AB"]))
def test_iterates_do_not_depend_on_the_basis_scaling(paper_problem, scale, lam0, inverse):
    scale = np.array(scale)
    lam0 = np.array(lam0)
    basis = _scaled_basis(scale)
    t = 3.7
    np.testing.assert_allclose(basis.evaluate(t), scale * _listed(t, 20.0, 2), atol=1e-13)
    scaled = planner.PlanningProblem(system=paper_problem.system, x0=paper_problem.x0,
                                     y_d=paper_problem.y_d, basis=basis,
                                     lambda0=lam0 / np.tile(scale, 2))
    a, b = _run(paper_problem, inverse, lambda0=lam0), _run(scaled, inverse)
    assert a.status is b.status and a.iterations == b.iterations
    ua, ub = _controls(a, paper_problem), _controls(b, scaled)
    np.testing.assert_allclose(ub, ua, rtol=0, atol=1e-8 * max(1.0, np.abs(ua).max()))
    np.testing.assert_allclose(b.history.error_norm, a.history.error_norm, rtol=1e-8)


def test_a_tail_bases_gram_matrix_is_the_integral_over_the_tail():
    """TailBasis.gram: from t = 0 the whole basis's closed form diag(T, T/2, …); from a later
    start, scipy's adaptive quadrature of P_i P_j over [start, T]."""
    from scipy.integrate import quad

    from gljmpa.planner.basis import TailBasis

    basis = planner.FourierBasis(T=20.0, harmonics=4)
    np.testing.assert_allclose(TailBasis(basis=basis, start=0.0).gram(), basis.gram(),
                               rtol=0, atol=1e-12)
    tail = TailBasis(basis=basis, start=7.3)
    G = tail.gram()
    for i, j in ((0, 0), (1, 5), (3, 3), (8, 2)):
        want = quad(lambda s, i=i, j=j: basis.evaluate(s)[i] * basis.evaluate(s)[j], 7.3, 20.0,
                    limit=200, epsabs=1e-13)[0]
        assert abs(G[i, j] - want) <= 1e-11

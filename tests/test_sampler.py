"""Study weightings (studies.sampler): random admissible weights, the AB family, JSON specs.

Admissibility (Sec. III) is recomputed here with numpy's eigvalsh, with the tolerance of
planner.weights (ADMISSIBILITY_RTOL relative to max |Ω|): Q = Qᵀ ≥ 0, R = Rᵀ > 0,
Q − S R⁻¹ Sᵀ ≥ 0, and, by the Schur-complement lemma, the equivalent Ω = [[Q, S], [Sᵀ, R]] ≥ 0.
The AB family is checked along a real trajectory of the paper's problem, with A and B taken from
the model and the weights formed here by hand, and by real sweeps: against the same weights as
general function weights, and at α = 1 against the scipy oracle (planner.oracle), which forms
Table I's J_4 = (AᵀA, AᵀB, BᵀB) from its definition and shares no code with the kernel.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import gljmpa.models as models
import gljmpa.planner as planner
from gljmpa.planner.oracle import oracle_sweep
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import get_tableau
from gljmpa.planner.weights import ADMISSIBILITY_RTOL, WeightKind
from gljmpa.studies.sampler import (
    ab_family_function,
    family_weights,
    sample_weights,
    weighting_from_spec,
    weighting_spec,
)


def assert_admissible(Q, S, R):
    omega = np.block([[Q, S], [S.T, R]])
    slack = ADMISSIBILITY_RTOL * max(1.0, np.abs(omega).max())
    np.testing.assert_array_equal(Q, Q.T)
    np.testing.assert_array_equal(R, R.T)
    assert np.linalg.eigvalsh(Q)[0] >= -slack
    assert np.linalg.eigvalsh(R)[0] > slack
    schur = Q - S @ np.linalg.solve(R, S.T)
    assert np.linalg.eigvalsh(0.5 * (schur + schur.T))[0] >= -slack
    assert np.linalg.eigvalsh(omega)[0] >= -slack


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**63 - 1), n=st.integers(1, 5), m=st.integers(1, 4))
def test_sampled_weights_are_admissible(seed, n, m):
    weights = sample_weights(np.random.default_rng(seed), n, m, 6)
    assert [w.name for w in weights] == [f"random-{k:03d}" for k in range(6)]
    for w in weights:
        assert w.kind == WeightKind.CONSTANT
        assert (w.Q.shape, w.S.shape, w.R.shape) == ((n, n), (n, m), (m, m))
        assert_admissible(w.Q, w.S, w.R)


def test_sampler_reaches_far_from_the_identity(rng):
    weights = sample_weights(rng, 3, 2, 300)
    cond_q, cond_r, coupling = [], [], []
    q_zero = q_singular = s_zero = 0
    for w in weights:
        q, r = np.linalg.eigvalsh(w.Q), np.linalg.eigvalsh(w.R)
        cond_r.append(r[-1] / r[0])
        if np.abs(q).max() < 1e-12:
            q_zero += 1  # Q = 0, as JP's
        elif q[0] < 1e-9 * q[-1]:
            q_singular += 1
        else:
            cond_q.append(q[-1] / q[0])
            if np.any(w.S):
                # ‖Q^{-1/2} S R^{-1/2}‖²: the largest generalised eigenvalue of (S R⁻¹ Sᵀ, Q);
                # admissible ⟺ <= 1, and 1 is the boundary of the cone
                coupling.append(scipy.linalg.eigh(w.S @ np.linalg.solve(w.R, w.S.T), w.Q,
                                                  eigvals_only=True)[-1])
        s_zero += not np.any(w.S)
    assert max(cond_q) > 1e4 and min(cond_q) < 1e2
    assert max(cond_r) > 1e4 and min(cond_r) < 1e2
    assert q_zero > 0 and q_singular > 0 and s_zero > 0
    assert max(coupling) > 0.9 and min(coupling) < 0.1
    assert max(coupling) <= 1.0
    # eigenvalues spread over the whole range [1e-3, 1e3]
    eigenvalues = np.concatenate([np.linalg.eigvalsh(w.R) for w in weights])
    assert eigenvalues.min() < 2e-3 and eigenvalues.max() > 5e2


def test_sampler_is_deterministic():
    first = sample_weights(np.random.default_rng(7), 3, 2, 5, prefix="w")
    second = sample_weights(np.random.default_rng(7), 3, 2, 5, prefix="w")
    assert [w.name for w in first] == [f"w-{k:03d}" for k in range(5)]
    for a, b in zip(first, second, strict=True):
        for key in "QSR":
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert sample_weights(np.random.default_rng(7), 3, 2, 0) == []


@pytest.mark.parametrize("n, m, count, match", [(0, 2, 1, "n must be"), (3, 2, -1, "count"),
                                                (3, 1.5, 1, "m must be")])
def test_sampler_bad_arguments(n, m, count, match):
    with pytest.raises(ValueError, match=match):
        sample_weights(np.random.default_rng(0), n, m, count)


# -- the AB family ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trajectory():
    """States and controls of the paper's problem at λ0, with A and B of (3) along them."""
    problem = models.paper_problem()
    sweep = run_sweep(problem, planner.named_weights("LJI"), problem.lambda0, steps=64,
                      tableau=get_tableau("dop853"), record=True)
    t = np.linspace(0, problem.T, 65)
    u = problem.basis.controls(problem.lambda0, t, 2)
    A = [problem.system.A(x, ui) for x, ui in zip(sweep.xs, u, strict=True)]
    B = [problem.system.g(x) for x in sweep.xs]
    return problem, t, sweep.xs, u, A, B


def test_ab_family_is_admissible_along_a_trajectory(trajectory):
    _, t, xs, u, As, Bs = trajectory
    for alpha in np.linspace(0.0, 1.0, 11):
        function = ab_family_function(alpha)  # compiled, as the sweep calls it
        for ti, x, ui, A, B in zip(t, xs, u, As, Bs, strict=True):
            Q, S, R = function(ti, x, ui, A, B)
            # against the family's formula, formed here with numpy
            np.testing.assert_allclose(Q, alpha * A.T @ A, rtol=1e-14, atol=1e-300)
            np.testing.assert_allclose(S, alpha * A.T @ B, rtol=1e-14, atol=1e-300)
            np.testing.assert_allclose(R, B.T @ B, rtol=1e-14)
            assert_admissible(0.5 * (Q + Q.T), S, R)
    # α > 1 is rejected, and rightly: by hand, Q − S R⁻¹ Sᵀ = α Aᵀ(I − α Π_B)A loses
    # positivity on this very trajectory already at α = 1.01, by far more than the sweep's
    # tolerance ADMISSIBILITY_RTOL (planner.sweep._raise_if_inadmissible)
    worst = min(np.linalg.eigvalsh(1.01 * A.T @ A - 1.01**2 * A.T @ B
                                   @ np.linalg.solve(B.T @ B, B.T @ A))[0]
                for A, B in zip(As, Bs, strict=True))
    assert worst < -100 * ADMISSIBILITY_RTOL
    for alpha in (1.01, 2.0, -0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"alpha must lie in \[0, 1\]"):
            family_weights("AB", alpha)


@pytest.mark.slow  # function weights compile their Ω update and a sweep kernel: ~15-25 s
@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_ab_family_on_a_real_sweep(trajectory, alpha):
    problem = trajectory[0]
    tab = get_tableau("dop853")
    family = family_weights("AB", alpha)
    assert family.name == f"AB(alpha={float(alpha)!r})" and family.kind == WeightKind.AB
    assert family_weights("AB", alpha) is family  # cached per α
    sweep = run_sweep(problem, family, problem.lambda0, steps=64, tableau=tab)
    # the second route: the same Ω as general function weights, Ω assembled at every stage
    # (and its admissibility checked there: α = 1 is the edge, Q − S R⁻¹ Sᵀ singular)
    reference = run_sweep(problem, planner.function_weights(ab_family_function(alpha)),
                          problem.lambda0, steps=64, tableau=tab)
    np.testing.assert_allclose(sweep.W, reference.W, rtol=1e-12,
                               atol=1e-12 * np.abs(reference.W).max())
    if alpha == 1.0:
        # α = 1 is GLJI(AB), Table I's J_4: W from the oracle's adaptive DOP853 on the
        # augmented system with Ω = [[AᵀA, AᵀB], [BᵀA, BᵀB]] formed from its definition
        _, _, W_oracle, _, _ = oracle_sweep(problem, planner.named_weights("GLJI_AB"),
                                            problem.lambda0)
        assert np.linalg.norm(sweep.W - W_oracle) <= 1e-10 * np.linalg.norm(W_oracle)


@pytest.mark.parametrize("family, alpha, match", [("XY", 0.5, "unknown weighting family"),
                                                  ("AB", True, "alpha must be a number"),
                                                  ("AB", "0.5", "alpha must be a number")])
def test_family_bad_arguments(family, alpha, match):
    with pytest.raises(ValueError, match=match):
        family_weights(family, alpha)


# -- specs ------------------------------------------------------------------------------------


def through_json(spec: dict) -> dict:
    return json.loads(json.dumps(spec))


@pytest.mark.parametrize("name", planner.TABLE_I)
def test_named_spec_round_trip(name):
    w = planner.named_weights(name)
    spec = weighting_spec(w)
    assert spec == {"kind": "named", "name": name}
    rebuilt = weighting_from_spec(through_json(spec))
    assert rebuilt.name == name and rebuilt.kind == w.kind
    if w.kind == WeightKind.CONSTANT:
        np.testing.assert_array_equal(rebuilt.omega, w.omega)


def test_named_spec_other_dimensions():
    w = planner.named_weights("LJI", 4, 1)
    spec = weighting_spec(w)
    assert spec == {"kind": "named", "name": "LJI", "n": 4, "m": 1}
    np.testing.assert_array_equal(weighting_from_spec(through_json(spec)).omega, w.omega)


def test_constant_spec_round_trip_is_exact(rng):
    for w in sample_weights(rng, 3, 2, 20):
        spec = weighting_spec(w)
        assert spec["kind"] == "constant" and spec["name"] == w.name
        rebuilt = weighting_from_spec(through_json(spec))
        assert rebuilt.name == w.name
        np.testing.assert_array_equal(rebuilt.omega, w.omega)  # bit for bit
    # a constant weighting that borrows a Table I name is not taken for it
    impostor = planner.constant_weights(2 * np.eye(3), np.zeros((3, 2)), np.eye(2), name="LJI")
    assert weighting_spec(impostor)["kind"] == "constant"


def test_family_spec_round_trip():
    w = family_weights("AB", 0.25)
    spec = weighting_spec(w)
    assert spec == {"kind": "family", "family": "AB", "alpha": 0.25}
    assert weighting_from_spec(through_json(spec)) is w


def test_spec_errors():
    other = planner.function_weights(lambda t, x, u, A, B: (A.T @ A, A.T @ B, B.T @ B),
                                     name="mine")
    with pytest.raises(ValueError, match="'mine' .* have no spec"):
        weighting_spec(other)
    with pytest.raises(ValueError, match="unknown kind 'magic'"):
        weighting_from_spec({"kind": "magic"})
    with pytest.raises(ValueError, match=r"unknown keys \['extra'\]"):
        weighting_from_spec({"kind": "named", "name": "JP", "extra": 1})
    with pytest.raises(ValueError, match="unknown inverse 'NOPE'"):
        weighting_from_spec({"kind": "named", "name": "NOPE"})
    with pytest.raises(ValueError, match="R > 0 fails"):
        weighting_from_spec({"kind": "constant", "name": "bad", "Q": [[1.0]], "S": [[0.0]],
                             "R": [[0.0]]})

"""The direct optimiser (planner.optimal) against finite differences, closed forms and GLJMPA.

References, none computed by the code under test:

* gradients: central differences of the values ``run_sweep`` returns; the values and the
  constraint themselves: scipy's DOP853 on the state and the integrands;
* energy of u = P λ: ∫ ‖u‖² dt = λᵀ G λ, G = blockdiag(diag(T, T/2, …, T/2)) for the basis as
  listed (∫ 1 = T, ∫ sin² jωt = ∫ cos² jωt = T/2 over whole periods);
* a linear system x' = A x + B u, y = C x: x(T) = e^{AT} x0 + M' λ is affine in λ, so the
  least-energy λ with C x(T) = y_d is the G-weighted minimum-norm solution
  λ* = G⁻¹ Mᵀ (M G⁻¹ Mᵀ)⁻¹ (y_d − C e^{AT} x0), M = C Z(T), with Z(T) from a matrix
  exponential (the Fourier basis solves φ' = Λ φ, so [vec Z; φ] is an LTI system);
* the driftless integrator x' = u, y = x: the shortest path is the straight segment, of length
  ‖y_d − x0‖, and it is in the control space (u constant is the basis' first function);
* the paper's problem: GLJMPA's six lengths (plan()), the straight-line lower bound of
  models.src_ik, the triangle inequality ∫‖x'‖ ≥ ‖x(T) − x0‖, and scipy's DOP853 oracle
  (planner.oracle) for y(T) and the length at the optimum.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest
import scipy.linalg
from linear_system import linear_problem
from scipy.integrate import solve_ivp

import gljmpa.planner as planner
from gljmpa.app.optimal_command import add_parser
from gljmpa.models.src_ik import branch_of, straight_line_bound
from gljmpa.planner import tableau
from gljmpa.planner.iteration import plan
from gljmpa.planner.optimal import (
    ObjectiveFunctions,
    OptimalOptions,
    StartStatus,
    gram_matrix,
    optimize,
)
from gljmpa.planner.oracle import oracle_sweep
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.weights import TABLE_I

A_LTI = np.array([[-0.3, 1.0], [-1.0, -0.2]])
B_LTI = np.array([[0.0, 0.4], [1.0, 0.3]])
C_LTI = np.array([[1.0, 0.5], [0.0, 1.0]])
X0_LTI = np.array([0.5, -0.2])
Y_LTI = np.array([1.0, -0.5])
T_LTI = 3.0


@pytest.fixture(scope="module")
def lti_problem():
    return linear_problem(A_LTI, B_LTI, C_LTI, X0_LTI, Y_LTI, T_LTI, name="LTI")


def listed_gram(T, m):
    """∫ P_bᵀ P_b dt of (1, sin ωt, cos ωt, sin 2ωt, cos 2ωt) on [0, T], m blocks."""
    return np.kron(np.eye(m), np.diag([T, T / 2, T / 2, T / 2, T / 2]))


def lti_end_point_map(A, B, T):
    """Z(T) = ∫_0^T e^{A(T−τ)} B P(τ) dτ (n, s) and e^{AT}, from one matrix exponential."""
    n, m = B.shape
    nb, omega = 5, 2 * np.pi / T
    Lam = np.zeros((nb, nb))  # φ' = Λ φ for φ = (1, sin ωt, cos ωt, sin 2ωt, cos 2ωt)
    for j in (1, 2):
        Lam[2 * j - 1, 2 * j], Lam[2 * j, 2 * j - 1] = j * omega, -j * omega
    phi0 = np.array([1.0, 0.0, 1.0, 0.0, 1.0])
    s = m * nb
    big = np.zeros((n * s + nb, n * s + nb))
    for c in range(s):  # column c = k·nb + l of Z:  Z_c' = A Z_c + B[:, k] φ_l
        k, l = divmod(c, nb)
        big[c * n:(c + 1) * n, c * n:(c + 1) * n] = A
        big[c * n:(c + 1) * n, n * s + l] = B[:, k]
    big[n * s:, n * s:] = Lam
    w = scipy.linalg.expm(big * T) @ np.concatenate([np.zeros(n * s), phi0])
    return w[:n * s].reshape(s, n).T, scipy.linalg.expm(A * T)


# -- gradients ----------------------------------------------------------------------------------

def _central_difference(fun, lam, h):
    cols = []
    for i in range(lam.size):
        step = np.zeros(lam.size)
        step[i] = h
        cols.append((fun(lam + step) - fun(lam - step)) / (2 * h))
    return np.array(cols).T


def scipy_integrals(problem, lam, smoothing):
    """x(T) and the three objectives' integrals ∫ √(‖x'‖² + ε²), ∫ ‖x'‖², ∫ ‖u‖² dt, by scipy's
    adaptive DOP853 on x' = f(x) + g(x) P(t) λ augmented with the integrands (not the sweep)."""
    system, basis, n = problem.system, problem.basis, problem.system.n

    def rhs(t, z):
        u = basis.P(t, system.m) @ lam
        xdot = system.f(z[:n]) + system.g(z[:n]) @ u
        return [*xdot, math.sqrt(xdot @ xdot + smoothing**2), xdot @ xdot, u @ u]

    sol = solve_ivp(rhs, (0.0, problem.T), [*problem.x0, 0.0, 0.0, 0.0], method="DOP853",
                    rtol=1e-12, atol=1e-13)
    assert sol.success, sol.message
    z = sol.y[:, -1]
    return z[:n], {"length": z[n], "kinetic": z[n + 1], "energy": z[n + 2]}


@pytest.mark.parametrize("objective, smoothing", [("length", 4.7e-6), ("length", 0.02),
                                                  ("energy", 0.0), ("kinetic", 0.0)])
def test_gradients_match_central_differences(paper_problem, objective, smoothing):
    rng = np.random.default_rng(3)
    lam = paper_problem.lambda0 + rng.normal(scale=0.05, size=paper_problem.s)
    steps = 64
    fns = ObjectiveFunctions(paper_problem, objective, steps=steps, tableau=tableau.DOP853,
                             smoothing=smoothing)
    jp = planner.named_weights("JP", 3, 2)

    def sweep(x):
        return run_sweep(paper_problem, jp, x, steps=steps, tableau=tableau.DOP853,
                         smoothing=smoothing)

    field = {"length": "smooth_length", "energy": "energy", "kinetic": "kinetic"}[objective]
    h = 1e-6
    fd = _central_difference(lambda x: np.array(getattr(sweep(x), field)), lam, h)
    ev = fns.evaluate(lam)
    # the value and the constraint against scipy's adaptive integration of the integrands
    x_T, integrals = scipy_integrals(paper_problem, lam, smoothing)
    assert ev.value == pytest.approx(integrals[objective], rel=1e-8)
    np.testing.assert_allclose(fns.constraint(lam), paper_problem.system.k(x_T) - paper_problem.y_d,
                               rtol=0, atol=1e-10)
    assert np.linalg.norm(ev.gradient - fd) <= 1e-5 * np.linalg.norm(fd)
    np.testing.assert_allclose(ev.gradient, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())

    fd_jac = _central_difference(
        lambda x: paper_problem.system.k(sweep(x).x_T) - paper_problem.y_d, lam, h)
    np.testing.assert_allclose(fns.jacobian(lam), fd_jac, rtol=1e-5,
                               atol=1e-5 * np.abs(fd_jac).max())


def test_energy_is_the_gram_form_and_smoothing_brackets_the_length(paper_problem):
    rng = np.random.default_rng(4)
    lam = rng.normal(scale=0.1, size=paper_problem.s)
    G = listed_gram(20.0, 2)
    np.testing.assert_allclose(gram_matrix(paper_problem), G, rtol=1e-15)
    eps = 0.01
    sw = run_sweep(paper_problem, planner.named_weights("JP", 3, 2), lam, steps=64,
                   tableau=tableau.DOP853, smoothing=eps)
    assert sw.energy == pytest.approx(lam @ G @ lam, rel=1e-12)  # the sweep's quadrature
    # ‖x'‖ ≤ √(‖x'‖² + ε²) ≤ ‖x'‖ + ε
    assert sw.length < sw.smooth_length <= sw.length + eps * 20.0


# -- closed forms -------------------------------------------------------------------------------

def test_least_energy_on_a_linear_system_is_the_weighted_minimum_norm_solution(lti_problem):
    Z_T, eAT = lti_end_point_map(A_LTI, B_LTI, T_LTI)
    M = C_LTI @ Z_T
    e = Y_LTI - C_LTI @ eAT @ X0_LTI
    G = listed_gram(T_LTI, 2)
    Ginv_Mt = np.linalg.solve(G, M.T)
    lam_star = Ginv_Mt @ np.linalg.solve(M @ Ginv_Mt, e)  # λ* = G⁻¹Mᵀ(MG⁻¹Mᵀ)⁻¹e

    result = optimize(lti_problem, "energy", random_starts=3, seed=1)
    assert result.failed == 0
    (best,) = result.branches
    assert best.branch == "all" and best.lower_bound == 0.0
    np.testing.assert_allclose(best.lam, lam_star, rtol=0, atol=1e-7 * np.abs(lam_star).max())
    assert best.value == pytest.approx(lam_star @ G @ lam_star, rel=1e-9)
    assert best.constraint_violation <= 1e-10
    # a strictly convex problem: every start reaches the one minimum
    assert best.starts == 4 and best.distinct_minima == 1


def test_trust_constr_agrees_on_the_linear_closed_form(lti_problem):
    slsqp = optimize(lti_problem, "energy").best
    trust = optimize(lti_problem, "energy", OptimalOptions(optimizer="trust-constr")).best
    assert trust.value == pytest.approx(slsqp.value, rel=1e-8)
    np.testing.assert_allclose(trust.lam, slsqp.lam, rtol=0, atol=1e-6)


def test_shortest_path_of_the_integrator_is_the_straight_line():
    x0, y_d, T = np.array([0.1, -0.2]), np.array([0.7, 0.6]), 2.0
    distance = float(np.linalg.norm(y_d - x0))  # 1.0
    problem = linear_problem(np.zeros((2, 2)), np.eye(2), np.eye(2), x0, y_d, T,
                             name="integrator x' = u")
    result = optimize(problem, "length", random_starts=2, seed=0,
                      lower_bound=lambda branch: distance)
    best = result.best
    assert result.failed == 0
    assert distance - 1e-12 <= best.length <= distance + 1e-6
    assert best.status.value == "ok"
    # ... reached at (nearly) constant velocity (y_d − x0)/T: the constant function carries it
    u = problem.basis.controls(best.lam, np.linspace(0, T, 41), 2)
    np.testing.assert_allclose(u, np.tile((y_d - x0) / T, (41, 1)), atol=1e-3)
    # a lower bound above the straight line cannot hold: flagged, not hidden
    wrong = optimize(problem, "length", lower_bound=lambda branch: 1.5 * distance).best
    assert wrong.status.value == "below_bound" and "lower bound" in wrong.message


def test_other_objectives_from_the_same_starts(lti_problem):
    Z_T, eAT = lti_end_point_map(A_LTI, B_LTI, T_LTI)
    M, G = C_LTI @ Z_T, listed_gram(T_LTI, 2)
    e = Y_LTI - C_LTI @ eAT @ X0_LTI
    least_energy = e @ np.linalg.solve(M @ np.linalg.solve(G, M.T), e)  # eᵀ(MG⁻¹Mᵀ)⁻¹e
    result = optimize(lti_problem, "length", starts=[lti_problem.lambda0 + 0.1],
                      also=("energy", "kinetic"))
    assert [o.label for o in result.starts] == ["lambda0", "start 0"]
    assert len(result.also_starts) == 4
    best = result.best
    energy, kinetic = best.also
    assert (energy.objective, kinetic.objective) == ("energy", "kinetic")
    assert energy.value == pytest.approx(least_energy, rel=1e-9)
    assert best.energy >= energy.value and energy.length >= best.length * (1 - 1e-9)
    assert best.kinetic >= kinetic.value * (1 - 1e-9)


# -- the paper's problem ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def paper_plans(paper_problem):
    return {name: plan(paper_problem, name) for name in TABLE_I}


@pytest.fixture(scope="module")
def paper_optimum(paper_problem, paper_plans):
    x0, y_d = paper_problem.x0, paper_problem.y_d
    return optimize(paper_problem, "length",
                    starts={name: r.lam for name, r in paper_plans.items()},
                    random_starts=2, seed=0, branch_of=branch_of,
                    lower_bound=lambda b: straight_line_bound(x0, y_d, b))


def test_optimum_is_no_longer_than_any_gljmpa_plan(paper_problem, paper_plans, paper_optimum):
    # SLSQP from a plan (feasible to tol) descends its merit function, J + ρ‖e‖₁, so it ends
    # no longer than the plan up to ε T (the smoothing: 0 <= ℓ_ε − ℓ <= ε T) and ρ‖e‖₁ at the
    # plan (‖e‖ <= 1e-6, and ρ ~ ‖μ‖ ~ 20 here: 1e-4 covers both with room). Which branch it
    # ends in is not asserted (a start far from a minimum can reach another on another CPU):
    # whichever it is, that branch's best counts it, so is no longer.
    assert all(r.converged for r in paper_plans.values())
    best = paper_optimum.best
    slack = paper_optimum.smoothing * paper_problem.T + 1e-4
    outcomes = {o.label: o for o in paper_optimum.starts}
    for name, r in paper_plans.items():
        from_plan = outcomes[name]
        assert from_plan.converged, from_plan.message
        assert from_plan.aim is None and from_plan.branch == branch_of(from_plan.x_T)
        assert best.length <= from_plan.length <= r.length + slack, name
        assert paper_optimum.branch(from_plan.branch).length <= from_plan.length, name
    # README: GLJI(AB)'s plan is 18.4294 long
    assert paper_plans["GLJI_AB"].length == pytest.approx(18.429449, abs=1e-5)


def test_optimum_respects_the_lower_bounds_and_the_constraint(paper_problem, paper_optimum):
    x0, y_d = paper_problem.x0, paper_problem.y_d
    assert {b.branch for b in paper_optimum.branches} <= {"elbow-up", "elbow-down"}
    for b in paper_optimum.branches:
        assert b.lower_bound == straight_line_bound(x0, y_d, b.branch)
        assert b.length >= b.lower_bound and b.status.value == "ok"
        assert b.constraint_violation <= 1e-8
        assert branch_of(b.x_T) == b.branch
    for o in paper_optimum.starts:
        if o.converged:  # ∫‖x'‖ dt ≥ ‖x(T) − x0‖
            assert o.length >= np.linalg.norm(o.x_T - x0)
            assert o.constraint_violation <= 1e-8
    # the best, re-integrated by scipy's adaptive DOP853 (no shared code with the sweep)
    best = paper_optimum.best
    x_T, _, _, length, energy = oracle_sweep(paper_problem, planner.named_weights("JP", 3, 2),
                                             best.lam)
    assert np.linalg.norm(paper_problem.system.k(x_T) - y_d) <= 1e-8
    assert length == pytest.approx(best.length, rel=1e-8)
    assert energy == pytest.approx(best.energy, rel=1e-8)
    assert sum(b.starts for b in paper_optimum.branches) == len(paper_optimum.starts) - \
        paper_optimum.failed


def test_same_seed_same_result_and_progress(paper_problem):
    calls = []
    first = optimize(paper_problem, "length", random_starts=2, seed=7,
                     progress=lambda done, total, o: calls.append((done, total, o.label)))
    again = optimize(paper_problem, "length", random_starts=2, seed=7)
    other = optimize(paper_problem, "length", random_starts=2, seed=8)
    assert calls == [(1, 3, "lambda0"), (2, 3, "random 0"), (3, 3, "random 1")]
    for a, b in zip(first.starts, again.starts, strict=True):
        assert a.label == b.label and a.status == b.status and a.value == b.value
        np.testing.assert_array_equal(a.lam, b.lam)
    assert first.to_dict()["branches"] == again.to_dict()["branches"]
    assert not np.array_equal(first.starts[1].lam, other.starts[1].lam)


def test_failed_starts_are_counted_not_used(lti_problem):
    result = optimize(lti_problem, "energy", OptimalOptions(max_iter=1), random_starts=2)
    assert result.failed == 3 and result.branches == () and result.best is None
    assert all(o.status is StartStatus.NOT_CONVERGED for o in result.starts)
    json.dumps(result.to_dict(), allow_nan=False)


# -- the command line ---------------------------------------------------------------------------

def _cli(argv):
    parser = argparse.ArgumentParser(prog="gljmpa")
    add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["optimal", *argv])


def test_cli_json_and_file(tmp_path, capsys):
    args = _cli(["--no-plans", "--random-starts", "0", "--lifts", "0", "--json", "--quiet",
                 "--out", str(tmp_path)])
    assert args.func(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert json.loads((tmp_path / "optimal.json").read_text()) == data
    assert not list(tmp_path.glob("*.tmp"))
    # starts: λ0 (aimed nowhere) and one straight-line warm start per branch, each with the
    # branch it aimed at and the branch it ended in (which need not be the same)
    starts = {o["label"]: o for o in data["starts"]}
    assert {label: o["aim"] for label, o in starts.items()} == {
        "lambda0": None, "branch elbow-up": "elbow-up", "branch elbow-down": "elbow-down"}
    converged = [o for o in data["starts"] if o["status"] == "converged"]
    for o in converged:
        assert o["branch"] == branch_of(np.array(o["x_T"]))
    # a branch's entry counts the starts that ended in it, whatever they aimed at
    assert {b["branch"] for b in data["branches"]} == {o["branch"] for o in converged}
    for b in data["branches"]:
        assert set(b) >= {"branch", "length", "lambda", "lower_bound", "starts",
                          "distinct_minima", "aimed", "strayed"}
        assert len(b["lambda"]) == 10 and b["length"] >= b["lower_bound"] > 0
        ended = [o for o in converged if o["branch"] == b["branch"]]
        assert b["starts"] == len(ended) and b["length"] == min(o["length"] for o in ended)
        assert b["aimed"] == 1
        assert b["strayed"] == sum(o["aim"] == b["branch"] != o["branch"] for o in converged)
    assert data["unreached"] == [b for b in ("elbow-up", "elbow-down")
                                 if b not in {o["branch"] for o in converged}]


def test_cli_table_lists_the_gljmpa_lengths_and_every_start(capsys):
    args = _cli(["--inverse", "GLJI_AB", "--random-starts", "0", "--lifts", "0", "--quiet"])
    assert args.func(args) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(line for line in lines if line.startswith("branch"))
    for column in ("best length", "lower bound", "starts", "distinct minima"):
        assert column in header
    # the plain plan's length, to its printed digits (README: 18.4294)
    compared = lines.index(next(line for line in lines if line.startswith("GLJMPA, ")))
    (row,) = [line for line in lines[compared:] if line.startswith("GLJI_AB")]
    assert float(row.split()[2]) == pytest.approx(18.429449, abs=1e-5)
    # per start: where it aimed and where it ended
    header = lines.index(next(line for line in lines if line.startswith("start ")))
    assert lines[header].split() == ["start", "aimed", "at", "status", "ended", "in", "length",
                                     "note"]
    end = lines.index("", header)
    rows = {line.split("  ")[0].strip(): line.split() for line in lines[header + 2:end]}
    assert set(rows) == {"lambda0", "branch elbow-up", "branch elbow-down", "GLJI_AB"}
    assert rows["branch elbow-up"][2] == "elbow-up" and rows["lambda0"][1] == "-"
    for label, cells in rows.items():
        if "converged" in cells:
            ended = cells[cells.index("converged") + 1]
            aim = None if label in ("lambda0", "GLJI_AB") else label.split()[1]
            assert ended in ("elbow-up", "elbow-down")
            assert (cells[-1] == "(strayed)") == (aim is not None and ended != aim)


def test_a_start_is_counted_where_it_ends_not_where_it_aimed():
    """x' = u, y = x1 (x2 free), least energy: the minimum has u2 = 0, so every start ends
    with x2(T) = x0_2 = 0.3 > 0, "up" by the rule below, whatever it aimed at (the problem is
    strictly convex: one minimum, λ* = (y_d − x0_1)/T in the constant of u1, E = T u1²)."""
    problem = linear_problem(np.zeros((2, 2)), np.eye(2), [[1.0, 0.0]], [0.0, 0.3], [0.6],
                             2.0, name="x' = u, y = x1")

    def side(x):
        return "up" if x[1] > 0 else "down"

    def lam(u2):
        out = np.zeros(problem.s)
        out[5] = u2
        return out

    result = optimize(problem, "energy", starts={"lift down": lam(-1.0), "plain": lam(0.2)},
                      aims={"lift down": "down"},
                      branch_starts={"up": lam(0.1), "down": lam(-0.5)}, branch_of=side)
    assert result.failed == 0
    (up,) = result.branches
    assert up.branch == "up" and up.starts == 5  # λ0, plain, lift down, branch up, branch down
    assert up.value == pytest.approx(2.0 * 0.3**2, rel=1e-9)
    assert (up.aimed, up.strayed) == (1, 0)
    assert result.unreached == ("down",)
    with pytest.raises(KeyError, match="no converged start ended in branch 'down'"):
        result.branch("down")
    aims = {o.label: (o.aim, o.branch, o.strayed) for o in result.starts}
    assert aims == {"lambda0": (None, "up", False), "plain": (None, "up", False),
                    "lift down": ("down", "up", True), "branch up": ("up", "up", False),
                    "branch down": ("down", "up", True)}
    assert {o.label for o in result.strays} == {"lift down", "branch down"}
    data = result.to_dict()
    json.dumps(data, allow_nan=False)
    assert {o["label"]: (o["aim"], o["branch"]) for o in data["starts"]} == {
        label: (aim, branch) for label, (aim, branch, _) in aims.items()}
    assert data["unreached"] == ["down"]
    assert (data["branches"][0]["aimed"], data["branches"][0]["strayed"]) == (1, 0)
    with pytest.raises(ValueError, match="aims names no start 'nowhere'"):
        optimize(problem, "energy", aims={"nowhere": "up"}, branch_of=side)


@pytest.mark.parametrize("argv, message", [
    (["--objective", "speed"], "argument --objective: invalid choice: 'speed'"),
    (["--random-starts", "-1"], "argument --random-starts: '-1' must be >= 0"),
    # "--smoothing -1e-3" would be refused as a missing argument ("-1e-3" looks like an
    # option to argparse), never reaching the check of the value
    (["--smoothing=-1e-3"], "argument --smoothing: smoothing must be a finite number >= 0"),
])
def test_cli_rejects_bad_options(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        _cli(argv)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


# -- bad input ----------------------------------------------------------------------------------

def test_bad_input_is_a_value_error(lti_problem):
    s = lti_problem.s
    with pytest.raises(ValueError, match=r"'LTI'.*shape \(10,\)"):
        optimize(lti_problem, starts=[np.zeros(s - 1)])
    with pytest.raises(ValueError, match=r"'LTI'.*finite"):
        optimize(lti_problem, starts={"bad": np.full(s, np.nan)})
    with pytest.raises(ValueError, match=r"'LTI'.*branch start 'up'.*finite"):
        optimize(lti_problem, branch_starts={"up": np.r_[np.inf, np.zeros(s - 1)]})
    with pytest.raises(ValueError, match="unknown objective 'speed'"):
        optimize(lti_problem, "speed")
    with pytest.raises(ValueError, match="unknown objective 'speed'"):
        optimize(lti_problem, "energy", also=["speed"])
    with pytest.raises(ValueError, match="unknown optimizer 'BFGS'"):
        OptimalOptions(optimizer="BFGS")
    with pytest.raises(ValueError, match="smoothing"):
        OptimalOptions(smoothing=-1e-4)
    with pytest.raises(ValueError, match="random_starts"):
        optimize(lti_problem, random_starts=-1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'tolerance'"):
        OptimalOptions(tolerance=1e-3)  # unknown options are an error


def test_problem_whose_sweep_is_not_finite_is_named():
    # x' = 800 x: x(T) = e^{1600} x0 overflows float64 at every step count
    problem = linear_problem(800 * np.eye(2), np.eye(2), np.eye(2), [1.0, 1.0], [0.0, 0.0],
                             2.0, name="blow-up")
    with pytest.raises(ValueError, match=r"problem 'blow-up'.*not finite"):
        optimize(problem)

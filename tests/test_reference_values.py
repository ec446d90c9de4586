"""The README's published tables, pinned: the six inverses at γ = 0.02, the flow's limit, and
the MuJoCo agreement.

Every pinned number comes from ``tests/oracle_reference.py``, the slow path that shares no
numerics with the code under test: scipy's adaptive DOP853 at rtol 1e-12 for every sweep, dense
numpy solves for the step (13), scipy's DOP853 at rtol 1e-10 for the flow's path, and a
written-out system (17) for the physics prediction. They were computed on 2026-12-15 (numpy
2.4.6, scipy 1.17.1) by ``python tests/oracle_reference.py euler flow``; rerun it to
regenerate them. The fast code agrees to 1e-11 (Euler lengths), 5e-10 (flow lengths) and
5e-12 rad (the base-angle prediction); the tolerances below leave a margin of 10–100.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

import gljmpa.planner as planner  # noqa: E402
from gljmpa.validation.replay import ReplayOptions, replay_many  # noqa: E402

#: Iteration (13), γ = 0.02, ‖e‖ ≤ 1e-6: (iterations, length ∫‖x'‖dt, φ shift [rad]). The φ
#: shift is |φ̃(T) − φ(T)| along the plan, φ̃ turning by the momentum law (16) of the robot with
#: the MJCF's 1e-9 kg m² link inertias and φ by that of the point-mass model: all that should
#: separate MuJoCo's base angle from the planner's (docs/conventions.md §4, §12).
EULER = {
    "JP": (678, 19.12987658816389, 2.844242216748505e-09),
    "LJI": (668, 22.138077672031805, 2.6954743445953278e-09),
    "GLJI1": (671, 22.779062451200247, 2.6702362751485076e-09),
    "GLJI2": (670, 22.799081027242803, 2.7215305391237177e-09),
    "GLJI3": (673, 29.03699408948656, 2.676680446733748e-09),
    "GLJI_AB": (676, 18.42944872949216, 2.9174556364502946e-09),
}

#: The flow's limit (12): length ∫‖x'‖dt.
FLOW = {
    "JP": 16.809502698487666,
    "LJI": 25.121402429155694,
    "GLJI1": 25.381584039939618,
    "GLJI2": 26.582813071616687,
    "GLJI3": 23.04028757678397,
    "GLJI_AB": 16.69511038269726,
}


@pytest.fixture(scope="module")
def euler_plans(paper_problem):
    return {name: planner.plan(paper_problem, name) for name in EULER}


@pytest.mark.parametrize("name", list(EULER))
def test_the_papers_table(euler_plans, name):
    iterations, length, _ = EULER[name]
    result = euler_plans[name]
    assert result.status is planner.Status.CONVERGED, result.message
    assert result.iterations == iterations
    assert result.length == pytest.approx(length, rel=1e-9)


@pytest.mark.parametrize("name", list(FLOW))
def test_the_flow_column(paper_problem, name):
    result = planner.plan_flow(paper_problem, name)
    assert result.status is planner.Status.CONVERGED, result.message
    assert result.length == pytest.approx(FLOW[name], rel=1e-8)


#: Agreement bounds per replay mode: the exact mode evaluates the computed torque at every RK4
#: stage; the fast mode holds precomputed torques over each step (validation/fast_replay.py),
#: consistent with RK4 to fourth order, its spline of the torques accurate to 1e-9.
BOUNDS = {"exact": {"phi": 5e-11, "ee": 1e-11, "joint": 1e-11},
          "fast": {"phi": 1e-10, "ee": 1e-9, "joint": 1e-8}}


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["fast", "exact"])
def test_the_mujoco_table(euler_plans, paper_problem, mode):
    """RK4 at 1 ms over 20 s: the base angle differs by the link inertias' shift alone; the
    end effector agrees and the momenta are conserved to round-off."""
    jobs = [(paper_problem, euler_plans[name].lam, name) for name in EULER]
    bound = BOUNDS[mode]
    for rp in replay_many(jobs, ReplayOptions(mode=mode)):
        m = rp.metrics()
        assert abs(m["phi_error"] - EULER[rp.inverse][2]) <= bound["phi"], rp.inverse
        assert m["ee_error"] <= bound["ee"] and m["joint_tracking_error"] <= bound["joint"]
        assert m["angular_momentum_drift"] <= 1e-10 and m["linear_momentum_drift"] <= 1e-10
        assert m["max_phi_deviation"] <= 1e-8

"""Inverse kinematics of the SRC arm (models.src_ik), checked by forward kinematics.

Independent sources: the output map k(x) of the model (models.src_robot.output, the forward
kinematics x_e = l1 cos θ1 + l2 cos(θ1 + θ2), y_e = l1 sin θ1 + l2 sin(θ1 + θ2)); the elbow's
position l1 (cos θ1, sin θ1) and a cross product for the side of the elbow; brute force over
2π shifts for the nearest lift.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import gljmpa.models as models
from gljmpa.models.src_ik import (
    BRANCHES,
    branch_of,
    ik_solutions,
    nearest_lift,
    straight_line_bound,
)
from gljmpa.models.src_robot import output

PAPER = models.SRCParameters()
OTHER = models.SRCParameters(l1=0.4, l2=0.7, d1=0.2, d2=0.3)


def param_vector(params: models.SRCParameters, a3: float = 0.02) -> np.ndarray:
    return np.array([params.I, params.B, params.C, params.D, a3, params.l1, params.l2])


def random_targets(rng: np.random.Generator, params: models.SRCParameters, count: int):
    """Targets (φ, x, y) uniform in the square [−outer, outer]², kept when strictly inside the
    reach annulus (rejection sampling, independent of the code under test)."""
    inner, outer = params.reach
    out = []
    while len(out) < count:
        x, y = rng.uniform(-outer, outer, 2)
        if inner + 1e-6 < math.hypot(x, y) < outer - 1e-6:
            out.append(np.array([rng.uniform(-math.pi, math.pi), x, y]))
    return out


def cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@pytest.mark.parametrize("params", [PAPER, OTHER], ids=["paper", "l1<l2"])
def test_round_trip_through_the_output_map(params, rng):
    p = param_vector(params)
    for y_d in random_targets(rng, params, 200):
        solutions = ik_solutions(y_d, params)
        assert tuple(solutions) == BRANCHES
        for branch, x in solutions.items():
            np.testing.assert_allclose(output(x, p), y_d, rtol=0, atol=1e-12)
            assert x[0] == y_d[0]  # φ is the target's, untouched
            assert np.all((x[1:] > -math.pi) & (x[1:] <= math.pi))
            s2 = math.sin(x[2])
            elbow = params.l1 * np.array([math.cos(x[1]), math.sin(x[1])])
            side = cross(y_d[1:], elbow)  # > 0: elbow left of the line joint θ1 → end effector
            if branch == "elbow-up":
                assert s2 < 0 and side > 0
            else:
                assert s2 > 0 and side < 0
            assert branch_of(x) == branch


@given(radius_fraction=st.floats(0.0, 1.0), angle=st.floats(-math.pi, math.pi),
       phi=st.floats(-10.0, 10.0))
def test_round_trip_property(radius_fraction, angle, phi):
    inner, outer = PAPER.reach
    radius = inner + radius_fraction * (outer - inner)
    y_d = np.array([phi, radius * math.cos(angle), radius * math.sin(angle)])
    assume(inner <= math.hypot(y_d[1], y_d[2]) <= outer)  # round-off may push it out
    p = param_vector(PAPER)
    for x in ik_solutions(y_d, PAPER).values():
        # the IK is √-ill-conditioned at the boundary: 1e-12 relative to the reach there
        np.testing.assert_allclose(output(x, p), y_d, rtol=0, atol=1e-9)


@pytest.mark.parametrize("which", ["outer", "inner"])
def test_branches_coincide_on_the_reach_boundary(which):
    inner, outer = PAPER.reach
    radius = outer if which == "outer" else inner
    for y_d in ([0.0, radius, 0.0], [0.3, 0.0, -radius], [0.0, -radius, 0.0]):
        up, down = ik_solutions(y_d, PAPER).values()
        np.testing.assert_array_equal(up, down)
        np.testing.assert_allclose(output(up, param_vector(PAPER)), y_d, atol=1e-12)
        assert branch_of(up) == "singular"


@pytest.mark.parametrize("y_d, distance", [([0.0, 1.5, 0.0], "1.5"),
                                           ([0.0, 0.01, 0.0], "0.01"),
                                           ([0.2, 1.0, 1.0], "1.41421")])
def test_unreachable_target(y_d, distance):
    with pytest.raises(ValueError, match=rf"distance {distance}.*outside the arm's reach "
                                         r".*\[0\.019, 1\.219\] m"):
        ik_solutions(y_d, PAPER)


@pytest.mark.parametrize("bad, match", [([0.0, 0.6], r"shape \(3,\)"),
                                        ([0.0, math.nan, 0.0], "must be finite")])
def test_malformed_target(bad, match):
    with pytest.raises(ValueError, match=match):
        ik_solutions(bad, PAPER)


def test_branch_of():
    assert branch_of([0.0, 0.3, 0.5]) == "elbow-down"
    assert branch_of([0.0, 0.3, -0.5]) == "elbow-up"
    assert branch_of([0.0, 0.3, 2 * math.pi - 0.5]) == "elbow-up"  # sin θ2 < 0
    assert branch_of([0.0, 0.3, 0.0]) == "singular"
    assert branch_of([0.0, 0.3, math.pi]) == "singular"  # sin π ≈ 1.2e-16
    assert branch_of([0.0, 0.3, 1e-8]) == "elbow-down"


def test_nearest_lift_is_the_brute_force_minimum(rng):
    p = param_vector(PAPER)
    for _ in range(100):
        x0 = rng.uniform(-20, 20, 3)
        x_end = rng.uniform(-math.pi, math.pi, 3)
        lifted = nearest_lift(x0, x_end)
        shifts = itertools.product(range(-6, 7), repeat=2)
        candidates = [x_end + 2 * math.pi * np.array([0.0, k1, k2]) for k1, k2 in shifts]
        best = min(candidates, key=lambda c: np.linalg.norm(c - x0))
        np.testing.assert_allclose(lifted, best, atol=1e-12)
        assert lifted[0] == x_end[0]  # φ is not periodic in the output
        np.testing.assert_allclose(output(lifted, p), output(x_end, p), atol=1e-12)


def test_straight_line_bound(rng):
    x0 = np.array([0.0, 0.0, math.pi / 8])
    for y_d in random_targets(rng, PAPER, 20):
        for branch in BRANCHES:
            bound = straight_line_bound(x0, y_d, branch, PAPER)
            x_end = ik_solutions(y_d, PAPER)[branch]
            # every end state in the branch, any 2π lifts: none is nearer than the bound
            distances = [np.linalg.norm(x_end + 2 * math.pi * np.array([0, k1, k2]) - x0)
                         for k1, k2 in itertools.product(range(-3, 4), repeat=2)]
            assert bound == pytest.approx(min(distances), rel=1e-14)
    # the paper's problem, (0, 0, π/8) → y_d = (0, 0.6, 0): below every length the planner's
    # trajectories reach (README: 16.6951 for the flow's GLJI_AB, the shortest)
    for branch in BRANCHES:
        assert straight_line_bound(x0, [0, 0.6, 0], branch) < 16.6951
    with pytest.raises(ValueError, match="unknown branch 'left'"):
        straight_line_bound(x0, [0, 0.6, 0], "left")

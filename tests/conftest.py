"""Shared fixtures of the test suite.

numba compiles the sweep kernel once per distinct set of system functions (about 10 s each),
so systems are built once per session and shared; the SRC robot's functions are module-level
dispatchers in :mod:`gljmpa.models.src_robot`, so every SRC problem shares one compiled kernel.

The suite tests the installed gljmpa (``pip install .`` or ``-e .``); nothing here puts the
source tree on ``sys.path``. pytest itself puts tests/ there, for the helper modules
(``study_tasks``) and the independent references other test modules share.
"""

from __future__ import annotations

import os

os.environ["MPLBACKEND"] = "Agg"
os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering, before MuJoCo is imported

import numba  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

import gljmpa.models as models  # noqa: E402
import gljmpa.planner as planner  # noqa: E402

#: Seed of every random generator in the suite.
SEED = 20240611

# Hypothesis draws its examples from a fixed seed too, so every run tests the same cases.
settings.register_profile("seeded", derandomize=True)
settings.load_profile("seeded")


@pytest.fixture(scope="session")
def paper_problem() -> planner.PlanningProblem:
    """The paper's problem, Sec. V: SRC robot, x0 = (0, 0, π/8) → y_d = (0, 0.6, 0), T = 20 s."""
    return models.paper_problem()


@pytest.fixture(scope="session")
def src_params() -> models.SRCParameters:
    """The paper's SRC parameters (Sec. IV)."""
    return models.SRCParameters()


@pytest.fixture
def rng() -> np.random.Generator:
    """A freshly seeded generator (each test gets the same stream)."""
    return np.random.default_rng(SEED)


# -- a rank-deficient system, shared by test_bad_input and test_weights ------------------------
#    n = 2, m = 1:  x1' = u1, x2' = 0, y = x.  Z(T) has a zero second row, so J = Z(T) has
#    rank 1 < r = 2 for every λ: M = J W⁻¹ Jᵀ is singular.


@numba.njit
def _singular_g(x, p):
    out = np.zeros((2, 1))
    out[0, 0] = 1.0
    return out


@numba.njit
def _identity_output(x, p):
    return x.copy()


@pytest.fixture(scope="session")
def singular_system() -> planner.ControlAffineSystem:
    """The rank-deficient system above."""
    return planner.ControlAffineSystem(
        n=2, m=1, r=2, drift=None, input_matrix=_singular_g, output=_identity_output,
        name="rank-deficient: x1' = u1, x2' = 0")

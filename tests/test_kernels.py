"""The compiled kernels: cached on disk across processes, invalidated when a model changes,
compiled in memory when they cannot be cached; threads give the same plans as one thread."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import gljmpa.planner as planner
from gljmpa.planner.kernels import kernels_for
from gljmpa.planner.parallel import plan_many

# A toy model in its own module, so a test can edit its source between two processes.
MODEL = """
import math
import numba
import numpy as np

RATE = {rate}

@numba.njit(cache=True)
def drift(x, p):
    return np.array([RATE * math.sin(x[1]), 0.0])

@numba.njit(cache=True)
def input_matrix(x, p):
    return np.array([[1.0], [1.0]])

@numba.njit(cache=True)
def state_jacobian(x, u, p):
    return np.array([[0.0, RATE * math.cos(x[1])], [0.0, 0.0]])

@numba.njit(cache=True)
def output(x, p):
    return x.copy()

@numba.njit(cache=True)
def output_jacobian(x, p):
    return np.eye(2)
"""

SCRIPT = """
import json, sys
import numpy as np
import toymodel
from gljmpa.planner import (ControlAffineSystem, FourierBasis, PlanningProblem, named_weights,
                            run_sweep)
from gljmpa.planner.kernels import kernels_for
from gljmpa.planner.tableau import DOP853
system = ControlAffineSystem(n=2, m=1, r=2, drift=toymodel.drift,
                             input_matrix=toymodel.input_matrix, output=toymodel.output,
                             state_jacobian=toymodel.state_jacobian,
                             output_jacobian=toymodel.output_jacobian)
problem = PlanningProblem(system=system, x0=[0.0, 0.3], y_d=[1.0, 1.0],
                          basis=FourierBasis(T=2.0, harmonics=1))
weights = named_weights("LJI", 2, 1)
sweep = run_sweep(problem, weights, np.array([0.5, 0.1, 0.2]), steps=32, tableau=DOP853)
kernel = kernels_for(system, problem.basis, weights)
stats = kernel.sweep_recorded.stats  # the kernel run_sweep calls
print(json.dumps({"file": getattr(kernel, "__file__", None), "x_T": sweep.x_T.tolist(),
                  "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values())}))
"""


def _run(tmp_path, rate: float, cache_dir) -> dict:
    (tmp_path / "toymodel.py").write_text(MODEL.format(rate=rate))
    # The toy model is a user's module in the working folder (python -c puts it on sys.path);
    # gljmpa is the installed package.
    env = dict(os.environ, GLJMPA_CACHE_DIR=str(cache_dir))
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, timeout=300, check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _rk_reference(rate: float) -> np.ndarray:
    """x(T) of the toy model by scipy's adaptive solver (independent of the kernels)."""
    from scipy.integrate import solve_ivp

    w = 2 * np.pi / 2.0

    def rhs(t, x):
        u = 0.5 + 0.1 * np.sin(w * t) + 0.2 * np.cos(w * t)
        return [rate * np.sin(x[1]) + u, u]

    return solve_ivp(rhs, (0, 2.0), [0.0, 0.3], rtol=1e-12, atol=1e-12).y[:, -1]


def test_second_process_loads_the_kernel_from_disk(tmp_path):
    cache = tmp_path / "cache"
    first = _run(tmp_path, 1.0, cache)
    second = _run(tmp_path, 1.0, cache)
    assert first["file"] is not None and first["file"].startswith(str(cache))
    assert first["misses"] >= 1  # compiled in the first process
    assert second["file"] == first["file"]
    assert second["hits"] >= 1 and second["misses"] == 0  # loaded, not compiled
    assert second["x_T"] == first["x_T"]
    np.testing.assert_allclose(first["x_T"], _rk_reference(1.0), atol=1e-9)


def test_editing_the_model_gives_a_new_kernel_not_stale_code(tmp_path):
    cache = tmp_path / "cache"
    before = _run(tmp_path, 1.0, cache)
    after = _run(tmp_path, -2.0, cache)  # the drift's source changed between processes
    assert after["file"] != before["file"]
    np.testing.assert_allclose(after["x_T"], _rk_reference(-2.0), atol=1e-9)


def test_unwritable_cache_dir_falls_back_to_memory(tmp_path):
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("a file where the cache directory should be")
    result = _run(tmp_path, 1.0, blocker / "cache")
    assert result["file"] is None
    np.testing.assert_allclose(result["x_T"], _rk_reference(1.0), atol=1e-9)


def test_functions_that_cannot_be_imported_are_compiled_in_memory():
    import numba

    @numba.njit
    def drift(x, p):  # a closure: no module-level name to import it by
        return np.array([-x[0]])

    @numba.njit
    def input_matrix(x, p):
        return np.array([[1.0]])

    @numba.njit
    def output(x, p):
        return x.copy()

    system = planner.ControlAffineSystem(n=1, m=1, r=1, drift=drift, input_matrix=input_matrix,
                                         output=output)
    problem = planner.PlanningProblem(system=system, x0=[1.0], y_d=[0.5],
                                      basis=planner.FourierBasis(T=1.0, harmonics=0))
    weights = planner.named_weights("JP", 1, 1)
    assert not hasattr(kernels_for(system, problem.basis, weights), "__file__")
    from gljmpa.planner.tableau import DOP853

    lam = np.array([0.3])
    sw = planner.run_sweep(problem, weights, lam, steps=16, tableau=DOP853)
    # x' = −x + 0.3: x(1) = 0.3 + 0.7 e^{-1}
    assert sw.x_T[0] == pytest.approx(0.3 + 0.7 * np.exp(-1.0), abs=1e-12)


def test_threads_give_the_same_plans_as_one_thread(paper_problem):
    inverses = ["JP", "GLJI_AB", "LJI"]
    options = planner.PlanOptions(tol=1e-4)
    serial = [planner.plan(paper_problem, name, options) for name in inverses]
    threaded = plan_many(planner.plan, paper_problem, inverses, options, workers=2)
    for a, b in zip(serial, threaded, strict=True):
        assert a.inverse == b.inverse
        np.testing.assert_array_equal(a.lam, b.lam)
        assert a.iterations == b.iterations and a.length == b.length


def test_plan_many_rejects_zero_workers(paper_problem):
    with pytest.raises(ValueError, match="workers must be >= 1"):
        plan_many(planner.plan, paper_problem, ["JP"], None, workers=0)


def test_lean_loop_gives_the_sweep_of_the_reference_counted_loop(paper_problem):
    """The SRC's sweep without reference counting (lean_stage) equals, to the bit, the same
    system's sweep compiled with it (a second build of the same loop), for every kind of W."""
    from dataclasses import replace

    from gljmpa.planner.sweep import run_sweep
    from gljmpa.planner.tableau import get_tableau
    from gljmpa.planner.weights import named_weights

    lean_system = paper_problem.system
    assert lean_system.lean_stage
    counted = replace(paper_problem, system=replace(lean_system, lean_stage=False))
    tableau = get_tableau("dop853")
    lam = paper_problem.lambda0 + 0.01
    for inverse in ("JP", "GLJI2", "GLJI_AB"):
        weights = named_weights(inverse)
        assert kernels_for(lean_system, paper_problem.basis, weights).LEAN
        assert not kernels_for(counted.system, counted.basis, weights).LEAN
        for sensitivities in (True, False):
            a, b = (run_sweep(problem, weights, lam, steps=32, tableau=tableau, record=True,
                              sensitivities=sensitivities)
                    for problem in (paper_problem, counted))
            for field in ("x_T", "Z_T", "W", "xs"):
                assert np.array_equal(getattr(a, field), getattr(b, field)), (inverse, field)
            assert (a.length, a.energy) == (b.length, b.energy)


def test_lean_stage_needs_a_stage():
    with pytest.raises(ValueError, match="lean_stage and stage_workspace need a stage"):
        planner.ControlAffineSystem(n=1, m=1, r=1, drift=None,
                                    input_matrix=lambda x, p: np.ones((1, 1)),
                                    output=lambda x, p: x.copy(), lean_stage=True)

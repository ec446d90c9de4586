"""`gljmpa bench`: time per sweep (fast and scipy oracle) and of the paper experiment.

Medians over repeats with min and max; the first (compiling) run is reported separately.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from gljmpa.planner.iteration import plan
from gljmpa.planner.options import PlanOptions
from gljmpa.planner.parallel import default_workers, plan_many
from gljmpa.planner.steps import choose_steps
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import get_tableau
from gljmpa.planner.weights import TABLE_I, named_weights

from .arguments import add_problem_arguments, options_from_args, problem_from_args


def _stats(samples: list[float]) -> dict:
    return {"median": statistics.median(samples), "min": min(samples), "max": max(samples),
            "runs": len(samples)}


def time_sweep(problem, inverse: str = "GLJI_AB", *, repeats: int = 7, calls: int = 200,
               integrator: str = "dop853") -> dict:
    """Seconds per sweep at λ0 (step count chosen for 1e-10), median of ``repeats`` batches."""
    weights = named_weights(inverse, problem.system.n, problem.system.m)
    tableau = get_tableau(integrator)
    lam = problem.lambda0
    steps, estimate, _ = choose_steps(problem, weights, lam, tableau, 1e-10)
    run_sweep(problem, weights, lam, steps=steps, tableau=tableau)  # compile
    batches = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            run_sweep(problem, weights, lam, steps=steps, tableau=tableau)
        batches.append((time.perf_counter() - start) / calls)
    return {"inverse": inverse, "integrator": integrator, "steps": steps,
            "estimated_error": estimate, "seconds": _stats(batches)}


def time_oracle(problem, inverse: str = "GLJI_AB", *, repeats: int = 3,
                integrator: str = "dop853") -> dict:
    """Seconds per sweep of the scipy oracle at λ0, and the fast sweep's error against it."""
    from gljmpa.planner.oracle import oracle_sweep

    weights = named_weights(inverse, problem.system.n, problem.system.m)
    tableau = get_tableau(integrator)
    lam = problem.lambda0
    steps, _, _ = choose_steps(problem, weights, lam, tableau, 1e-10)
    fast = run_sweep(problem, weights, lam, steps=steps, tableau=tableau)
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        x_T, Z_T, *_ = oracle_sweep(problem, weights, lam)
        runs.append(time.perf_counter() - start)
    return {"seconds": _stats(runs),
            "x_T_error": float(np.max(np.abs(fast.x_T - x_T))),
            "Z_T_error": float(np.max(np.abs(fast.Z_T - Z_T)))}


def time_experiment(problem, options: PlanOptions, *, repeats: int = 5,
                    workers: int | None = None) -> dict:
    """Wall time of planning all six Table I inverses (in ``workers`` threads, default one per
    core); the first run in this process (kernels loaded or compiled) apart."""
    workers = default_workers(len(TABLE_I)) if workers is None else workers

    def once() -> tuple[float, int]:
        start = time.perf_counter()
        results = plan_many(plan, problem, TABLE_I, options, workers=workers)
        return time.perf_counter() - start, sum(r.sweeps for r in results)

    first, sweeps = once()
    warm = [once()[0] for _ in range(repeats)]
    start = time.perf_counter()
    for name in TABLE_I:
        plan(problem, name, options)
    serial = time.perf_counter() - start
    return {"first_run_seconds": first, "warm_seconds": _stats(warm), "sweeps": sweeps,
            "workers": workers, "serial_seconds": serial,
            "seconds_per_sweep_in_plan": serial / sweeps}


_COLD_SCRIPT = """
import time
start = time.perf_counter()
from gljmpa.models import paper_problem
from gljmpa.planner import TABLE_I, plan
from gljmpa.planner.parallel import plan_many
plan_many(plan, paper_problem(), TABLE_I, None)
print(time.perf_counter() - start)
"""


def time_cold_start(*, empty_cache: bool = False) -> dict:
    """A new Python process that imports gljmpa and plans the paper experiment.

    Wall time of the whole process (interpreter start, imports, kernels loaded from the disk
    cache, or compiled when ``empty_cache``) and the part inside Python after start-up.
    """
    env = dict(os.environ)
    with tempfile.TemporaryDirectory(prefix="gljmpa-bench-cache-") as tmp:
        if empty_cache:
            env["GLJMPA_CACHE_DIR"] = tmp
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", _COLD_SCRIPT], env=env, check=True,
                              capture_output=True, text=True)
        wall = time.perf_counter() - start
    return {"process_seconds": wall, "python_seconds": float(done.stdout.split()[-1]),
            "empty_kernel_cache": empty_cache}


def bench(problem, options: PlanOptions, *, repeats: int = 5,
          workers: int | None = None) -> dict:
    experiment = time_experiment(problem, options, repeats=repeats, workers=workers)
    experiment["cold_start"] = time_cold_start()
    experiment["cold_start_compiling"] = time_cold_start(empty_cache=True)
    sweep = time_sweep(problem, repeats=max(repeats, 3))
    oracle = time_oracle(problem, repeats=3)
    oracle["ratio_to_fast"] = oracle["seconds"]["median"] / sweep["seconds"]["median"]
    return {"experiment": experiment, "sweep": sweep, "oracle": oracle,
            "numpy": np.__version__}


def format_bench(result: dict) -> str:
    e, s, o = result["experiment"], result["sweep"], result["oracle"]
    w, t = e["warm_seconds"], s["seconds"]
    cold, compiling = e["cold_start"], e["cold_start_compiling"]
    return "\n".join([
        f"paper experiment, six inverses in {e['workers']} thread(s):",
        f"  warm: median {w['median']:.3f} s (min {w['min']:.3f}, max {w['max']:.3f}, "
        f"{w['runs']} runs), {e['sweeps']} sweeps; one thread: {e['serial_seconds']:.3f} s, "
        f"{e['seconds_per_sweep_in_plan'] * 1e3:.3f} ms per sweep inside plan()",
        f"  cold start, new process, kernels from the disk cache: "
        f"{cold['process_seconds']:.2f} s ({cold['python_seconds']:.2f} s after start-up)",
        f"  cold start, new process, empty kernel cache (compiles): "
        f"{compiling['process_seconds']:.2f} s",
        f"  first run in this process: {e['first_run_seconds']:.2f} s",
        f"one sweep ({s['inverse']}, {s['integrator']}, N = {s['steps']}, est. error "
        f"{s['estimated_error']:.1e}): median {t['median'] * 1e3:.4f} ms "
        f"(min {t['min'] * 1e3:.4f}, max {t['max'] * 1e3:.4f}, {t['runs']} batches)",
        f"scipy DOP853 oracle (rtol 1e-12): median {o['seconds']['median'] * 1e3:.1f} ms per "
        f"sweep, {o['ratio_to_fast']:.0f}x the fast sweep; fast vs oracle: |dx(T)| = "
        f"{o['x_T_error']:.1e}, |dZ(T)| = {o['Z_T_error']:.1e}",
    ])


def add_parser(subparsers):
    """Register ``gljmpa bench``."""
    b = subparsers.add_parser("bench", help="time per sweep and of the six-inverse experiment")
    add_problem_arguments(b)
    b.add_argument("--repeats", type=int, default=5, help="timed repeats (default: 5)")
    b.add_argument("--json", action="store_true", help="print the figures as JSON")
    b.set_defaults(func=run)
    return b


def run(args) -> int:
    import json
    import sys

    result = bench(problem_from_args(args), options_from_args(args), repeats=args.repeats,
                   workers=args.workers)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(format_bench(result))
    return 0

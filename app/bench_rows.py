"""The rows `gljmpa bench` measures: each returns a dict with ``seconds`` (median, min, max, runs)
and what else the row reports. Whole-process rows run ``python -m gljmpa ...`` in a subprocess
with the caller's environment (the kernel cache warm from the in-process rows before them)."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gljmpa.planner.iteration import plan
from gljmpa.planner.names import TABLE_I
from gljmpa.planner.options import PlanOptions
from gljmpa.planner.parallel import default_workers, plan_many
from gljmpa.planner.steps import choose_steps
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import get_tableau
from gljmpa.planner.weights import named_weights


def stats(samples: list[float]) -> dict:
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
            "estimated_error": estimate, "seconds": stats(batches)}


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
    return {"seconds": stats(runs),
            "x_T_error": float(np.max(np.abs(fast.x_T - x_T))),
            "Z_T_error": float(np.max(np.abs(fast.Z_T - Z_T)))}


def time_experiment(problem, options: PlanOptions, *, repeats: int = 5,
                    workers: int | None = None) -> dict:
    """Wall time of planning all six Table I inverses (in ``workers`` threads, default one per
    core); the first run in this process (kernels loaded or compiled) apart."""
    workers = default_workers(len(TABLE_I)) if workers is None else workers

    def once() -> tuple[float, list]:
        start = time.perf_counter()
        results = plan_many(plan, problem, TABLE_I, options, workers=workers)
        return time.perf_counter() - start, results

    first, results = once()
    warm = [once()[0] for _ in range(repeats)]
    start = time.perf_counter()
    for name in TABLE_I:
        plan(problem, name, options)
    serial = time.perf_counter() - start
    sweeps = sum(r.sweeps for r in results)
    return {"first_run_seconds": first, "seconds": stats(warm), "sweeps": sweeps,
            "workers": workers, "serial_seconds": serial,
            "seconds_per_sweep_in_plan": serial / sweeps, "results": results}


def time_replays(problem, results, *, repeats: int = 5, threads: int | None = None) -> dict:
    """Wall time of replaying the six plans in MuJoCo at once (fast mode, the default options:
    1 ms RK4), and the worst agreement with the planner over the six."""
    from gljmpa.validation.replay import ReplayOptions, replay_many

    jobs = [(problem, r.lam, r.inverse) for r in results]
    options = ReplayOptions()
    replay_many(jobs, options, threads=threads)  # MuJoCo's first model compilation apart
    runs, replays = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        replays = replay_many(jobs, options, threads=threads)
        runs.append(time.perf_counter() - start)
    metrics = [rp.metrics() for rp in replays]
    worst = {key: max(m[key] for m in metrics)
             for key in ("phi_error", "max_phi_deviation", "ee_error", "max_ee_deviation",
                         "angular_momentum_drift", "linear_momentum_drift")}
    return {"seconds": stats(runs), "replays": len(jobs), "horizon": float(problem.T),
            "timestep": options.timestep, "integrator": options.integrator, "worst": worst,
            "replay_objects": replays}


def _command(args: list[str], env: dict | None = None) -> float:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "gljmpa", *args], env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(f"`gljmpa {' '.join(args)}` exited {done.returncode}: {tail}")
    return wall


def time_command(args: list[str], *, repeats: int = 3) -> dict:
    """Wall time of the whole process ``gljmpa ARGS --out TMP --quiet``, a new folder each run."""
    runs = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="gljmpa-bench-") as tmp:
            runs.append(_command([*args, "--out", tmp, "--quiet"]))
    return {"command": "gljmpa " + " ".join(args), "seconds": stats(runs)}


def time_render(problem, replay, *, repeats: int = 3, fps: float = 30.0,
                size: str = "1280x720", speed: float = 2.0) -> dict:
    """Wall time per second of video of ``gljmpa render --replay FILE`` (one replay: its MP4
    and GIF preview), the whole process."""
    from gljmpa.validation.replay_file import save_replay

    video_seconds = float(replay.t[-1]) / speed
    with tempfile.TemporaryDirectory(prefix="gljmpa-bench-") as tmp:
        path = save_replay(Path(tmp) / f"replay_{replay.inverse}.npz", replay, problem)
        row = time_command(["render", "--replay", str(path), "--fps", str(fps), "--size", size,
                            "--speed", str(speed)], repeats=repeats)
    total = row["seconds"]
    row["process_seconds"] = total
    row["seconds"] = {**total, **{k: total[k] / video_seconds for k in ("median", "min", "max")}}
    row["video_seconds"] = video_seconds
    return row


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
    return {"seconds": stats([wall]), "python_seconds": float(done.stdout.split()[-1]),
            "empty_kernel_cache": empty_cache}


def time_generic(problem, options: PlanOptions, *, repeats: int = 3) -> dict:
    """The SRC through the generic path (its MJCF, models/floating_kinematics) against the
    hand-written model (17): one sweep and one GLJI(AB) plan of ``problem`` with each."""
    from dataclasses import replace

    from gljmpa.models.mjcf_example import model_path
    from gljmpa.models.mjcf_robot import MJCFRobot

    src = problem.system.model
    robot = MJCFRobot.from_file(model_path("src"), ee_site="end_effector",
                                momentum=src.angular_momentum)
    generic = replace(problem, system=robot.system)
    out: dict = {}
    for label, prob in (("generic", generic), ("hand_written", problem)):
        sweep = time_sweep(prob, repeats=repeats, calls=20)
        plan(prob, "GLJI_AB", options)  # compile
        runs = []
        for _ in range(repeats):
            start = time.perf_counter()
            plan(prob, "GLJI_AB", options)
            runs.append(time.perf_counter() - start)
        out[label] = {"sweep_seconds": sweep["seconds"]["median"], "plan": stats(runs)}
    out["seconds"] = out["generic"]["plan"]
    out["plan_ratio"] = out["generic"]["plan"]["median"] / out["hand_written"]["plan"]["median"]
    out["sweep_ratio"] = out["generic"]["sweep_seconds"] / out["hand_written"]["sweep_seconds"]
    return out


def time_descent(problem, options: PlanOptions, *, repeats: int = 3) -> dict:
    """The null-space descent of the length against the optimizer, per Table I inverse (one
    thread): the plain plan and the plan with descent, timed; the local minimum SLSQP reaches
    from the plain solution (the reference); ``--end-branch auto`` and ``--end-branch BRANCH``
    (that branch's windings) timed against the optimizer's search as ``gljmpa optimal`` runs it
    (the plans' solutions, the branch and winding warm starts, 4 random starts), and compared
    with its best overall and in each branch."""
    from dataclasses import replace

    from gljmpa.models.end_branch import end_branch_starts, search_target
    from gljmpa.planner.multistart import plan_best
    from gljmpa.planner.optimal import optimize

    descent_options = replace(options, objective="length")
    model = problem.system.model
    per_inverse, plains = {}, {}
    for inverse in TABLE_I:
        timed: dict[str, list[float]] = {"plain": [], "descent": []}
        for _ in range(repeats):
            for label, opts in (("plain", options), ("descent", descent_options)):
                start = time.perf_counter()
                result = plan(problem, inverse, opts)
                timed[label].append(time.perf_counter() - start)
                if label == "plain":
                    plains[inverse] = result
                else:
                    descended = result
        reference = optimize(problem, "length", starts={inverse: plains[inverse].lam})
        local = next(s for s in reference.starts if s.label == inverse)
        per_inverse[inverse] = {
            "plain_length": plains[inverse].length, "length": descended.length,
            "status": descended.status.value, "error": descended.error_norm,
            "projected_gradient": descended.projected_gradient,
            "optimizer_local_length": local.length,
            "relative_difference": descended.length / local.length - 1.0,
            "plain_seconds": stats(timed["plain"]), "descent_seconds": stats(timed["descent"]),
            "time_ratio": (statistics.median(timed["descent"])
                           / statistics.median(timed["plain"]))}
    tools = model.branch_tools(problem, 1)
    starts = {name: r.lam for name, r in plains.items() if r.converged}
    starts.update(tools.lift_starts)
    optimizer_runs, searched = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        searched = optimize(problem, "length", starts=starts, branch_starts=tools.branch_starts,
                            random_starts=4, branch_of=tools.branch_of,
                            lower_bound=tools.lower_bound)
        optimizer_runs.append(time.perf_counter() - start)
    best = searched.best
    optimizer_seconds = statistics.median(optimizer_runs)

    def search(choice: str, reference: float) -> dict:
        """``--end-branch choice`` with the descent, per inverse, against ``reference``."""
        candidates = end_branch_starts(problem, choice, "length")
        rows = {}
        for inverse in TABLE_I:
            runs = []
            for _ in range(repeats):
                start = time.perf_counter()
                found, tried = plan_best(plan, problem, inverse, descent_options, candidates,
                                         branch_of=model.branch_of,
                                         target=search_target(choice))
                runs.append(time.perf_counter() - start)
            rows[inverse] = {"length": found.length, "status": found.status.value,
                             "branch": found.branch, "start": found.start,
                             "planned": sum(t.status != "pruned" for t in tried),
                             "over_optimizer": found.length / reference,
                             "seconds": stats(runs),
                             "time_over_optimizer": statistics.median(runs) / optimizer_seconds}
        return rows

    branches = {b.branch: {"optimizer_length": b.length, "per_inverse": search(b.branch, b.length)}
                for b in searched.branches}
    worst = max(per_inverse.values(), key=lambda row: row["time_ratio"])
    return {"seconds": worst["descent_seconds"], "per_inverse": per_inverse,
            "optimizer_best": best.length, "optimizer_seconds": stats(optimizer_runs),
            "auto": search("auto", best.length), "branches": branches}

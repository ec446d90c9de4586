"""The ``constraints`` row of `gljmpa bench`: issue 25's figures to reach, measured.

1. **SSRMS** (``--model ssrms --constraints auto``: its example's clearance 5 cm, the MJCF's
   ±270°), each inverse Table I defines for it: status, ‖e‖, the constrained plan's time over
   the unconstrained one's (medians of ``repeats``), and, apart from the planner's constraint
   code, the smallest distance of the collision pairs by ``mujoco.mj_geomDistance`` at the
   2001 instants of a 2000-step sweep (:func:`trajectory_clearance`), the largest |θ| against
   the joint range, and the contacts of a MuJoCo replay with its contacts on (the audit of
   ``gljmpa simulate``).
2. **Sweep cost**: one constrained evaluation (a sweep recording x and Z at its steps, then
   (P)'s rows with the collision pairs) against one plain sweep, SSRMS at N = 256 and 64.
3. **SPOT** (``--model spot --constraints auto``: ±π/2, 30°/s, 1 cm): its example and two
   sets of seeded random targets: how many GLJI_AB and JP plans (from the example's own λ0)
   converge with every constraint held on the fine check, and how many of the unconstrained
   plans leave a limit.

   - *reachable* (issue 25's figure, :func:`reachable_targets`): y(T) of random motions in the
     plan's basis that keep every constraint with its margin δ, so an admissible motion to
     each target is known to exist;
   - *box* (:func:`spot_targets`): k(x) of end states x with θ drawn inside the joint box and φ
     the example's. Such a configuration is inside the limits, but a motion that reaches it
     with that φ within them need not exist (φ(T) is the path's, not the end state's), so
     these are reported beside, not counted against the figure.
4. **SRC**: the paper's problem with ``--joint-range theta2=-170:170`` for the six Table I
   inverses, and with ``--end-branch auto --objective length`` (the CLI's own code): status,
   max |θ2| (≤ 170° to pass), and whether the wound elbow-down plan (θ2(T) ≈ 8.40 rad) is
   returned.

Every problem is built by the command line's own parser (``gljmpa plan ...``), so the row
plans what the command plans. A constrained plan that runs longer than ``timeout`` seconds is
stopped and reported as ``timeout`` (it counts as missing its figure). Every figure that misses
its target is named, in words, in ``misses``.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time

import numpy as np

from gljmpa.planner.constraints import CHECK_SAMPLES, evaluate_constraints
from gljmpa.planner.iteration import plan
from gljmpa.planner.names import TABLE_I
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import get_tableau
from gljmpa.planner.weights import named_weights

from .bench_rows import stats

#: Timed repeats of the row's plans and sweeps by default.
REPEATS = 3
#: A constrained plan stopped after this long [s] (SSRMS JP's descent may run minutes; a
#: SPOT plan that holds its constraints takes under a second, one that does not may descend
#: for minutes): the row's time stays near 10 min.
PLAN_TIMEOUT = 30.0
SPOT_TIMEOUT = 10.0
#: Random SPOT targets, the seed of their draw and the margin inside ±π/2 [rad].
SPOT_TARGETS = 20
SPOT_SEED = 0
SPOT_MARGIN = 0.1
#: The targets: the SPOT plans converged with every constraint held, of each inverse.
SPOT_INVERSES = ("GLJI_AB", "JP")
#: The SRC's joint range of issue 25 (degrees), and the wound plan it must no longer return.
SRC_RANGE = ("theta2", -170.0, 170.0)
WOUND_THETA2_END = 8.40  # θ2(T) [rad] of the wound elbow-down plan of today
WOUND_TOLERANCE = 0.05  # [rad]: a plan ending within this of it is that plan
#: Steps of the sweeps timed against each other (issue 25: N = 256 and 64).
SWEEP_STEPS = (256, 64)
#: Targets of issue 25: the constrained plan's and sweep's time over the unconstrained's.
TIME_RATIO = 3.0
SPOT_NEEDED = 19  # of 20 random targets
CONVERGED_TOL = 1e-6  # ‖e‖ of a converged plan


class PlanTimeout(Exception):
    """A plan ran past the row's timeout (raised from its progress callback)."""


def cli_problem(argv: list[str]):
    """(problem, options, args) of ``gljmpa plan ARGV``, as the command builds them."""
    import argparse

    from . import plan_command
    from .arguments import options_from_args, problem_from_args

    parser = argparse.ArgumentParser(prog="gljmpa")  # the plan command's own parser (not
    plan_command.add_parser(parser.add_subparsers())  # gljmpa.app.cli's: it imports bench)
    args = parser.parse_args(["plan", *argv])
    args.inverse = args.inverse or list(TABLE_I)  # as gljmpa.app.cli.main does
    return problem_from_args(args), options_from_args(args), args


def timed_plan(problem, inverse: str, options, *, timeout: float | None = None,
               lambda0=None):
    """(result or None when stopped, seconds)."""
    started = time.perf_counter()

    def progress(*_):
        if timeout is not None and time.perf_counter() - started > timeout:
            raise PlanTimeout

    try:
        result = plan(problem, inverse, options, lambda0=lambda0, progress=progress)
    except PlanTimeout:
        return None, time.perf_counter() - started
    return result, time.perf_counter() - started


def fine_states(problem, lam, options, steps: int = CHECK_SAMPLES) -> np.ndarray:
    """x at the steps + 1 instants of a ``steps``-step sweep at λ (the planner's check grid)."""
    return run_sweep(problem, None, lam, steps=steps, tableau=get_tableau(options.integrator),
                     sensitivities=False, record=True).xs


def trajectory_clearance(problem, xs: np.ndarray) -> dict:
    """The smallest signed distance of the robot's collision pairs (MuJoCo's filter,
    :func:`~gljmpa.models.limits.collision_pairs`) over the reduced states ``xs``, by
    ``mujoco.mj_geomDistance``; the robot posed by
    :func:`~gljmpa.validation.base_state.qpos_of_states`, its base translated so that the
    centre of mass stays where it is at xs[0] with the base at the MJCF's position (zero
    linear momentum; docs/conventions.md §16)."""
    import mujoco

    from gljmpa.models.limits import collision_pairs
    from gljmpa.validation.base_state import joint_qpos, qpos_of_states

    robot = problem.system.model
    m = robot.mujoco_model(target=problem.y_d)
    d = mujoco.MjData(m)
    pairs = collision_pairs(m)
    if not pairs:
        return {"min_clearance": None, "pair": None, "time": None, "instants": len(xs),
                "pairs": 0}
    base = list(robot.base_joints)
    lin = joint_qpos(m, base)[:3] if robot.spatial else joint_qpos(m, base[:2])
    rows = slice(0, 3 if robot.spatial else 2)
    root = int(m.body(robot.base_body).id)
    qpos = qpos_of_states(m, robot, xs)
    base0 = m.qpos0[lin].copy()
    c0 = None
    t = np.linspace(0.0, problem.T, len(xs))
    best = (math.inf, None, None)
    for k, q in enumerate(qpos):
        d.qpos[:] = q
        d.qpos[lin] = base0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        c = d.subtree_com[root, rows].copy()
        if c0 is None:
            c0 = c
        else:  # a translation of the base moves the centre of mass by as much
            d.qpos[lin] = base0 + (c0 - c)
            mujoco.mj_kinematics(m, d)
        for g1, g2 in pairs:
            value = mujoco.mj_geomDistance(m, d, g1, g2, 1.0e6, None)
            if value < best[0]:
                best = (float(value), (g1, g2), float(t[k]))

    def body(g: int) -> str:
        b = int(m.geom_bodyid[g])
        return m.body(b).name or f"#{b}"

    g1, g2 = best[1]
    return {"min_clearance": best[0], "pair": f"{body(g1)}/{body(g2)}", "time": best[2],
            "instants": len(xs), "pairs": len(pairs)}


def joint_extent(problem, xs: np.ndarray) -> dict:
    """max |x_i| over ``xs`` of each arm joint coordinate [rad], by state label."""
    labels = problem.system.state_labels
    arm = range(4 if problem.system.model.spatial else 1, problem.system.n)
    return {str(labels[i]): float(np.max(np.abs(xs[:, i]))) for i in arm}


def _median_time(runs: list[float]) -> float:
    return statistics.median(runs)


def _summary(result) -> dict:
    c = result.constraints or {}
    return {"status": result.status.value, "error": float(result.error_norm),
            "iterations": int(result.iterations),
            "planner_min_clearance": c.get("min_clearance"),
            "planner_joint_margin": c.get("joint_margin"),
            "planner_max_rate_ratio": c.get("max_rate_ratio"),
            "admissible": c.get("admissible"), "violations": list(c.get("violations", [])),
            "constraint_status": c.get("status"), "detail": c.get("detail")}


def ssrms_figures(*, repeats: int = REPEATS, timeout: float = PLAN_TIMEOUT,
                  inverses=None, say=None) -> dict:
    """Part 1 of the module docstring."""
    from gljmpa.app.arguments import example_value
    from gljmpa.models.limits import limits_of, with_overrides
    from gljmpa.validation.constraint_audit import audit_constraints
    from gljmpa.validation.replay import replay
    from gljmpa.validation.replay_options import ReplayOptions

    say = say or (lambda text: None)
    problem, options, args = cli_problem(["--model", "ssrms", "--constraints", "auto"])
    plain_problem = dataclasses.replace(problem, constraints=None)
    robot = problem.system.model
    inverses = list(inverses or args.inverse)
    replay_options = ReplayOptions(timestep=example_value(args, "timestep") or 0.001,
                                   constraints="auto")
    mj_model = robot.mujoco_model(target=problem.y_d, timestep=replay_options.timestep,
                                  integrator=replay_options.integrator)
    limits = with_overrides(limits_of(robot, mj_model), robot, mj_model,
                            **(example_value(args, "limits") or {}))
    ranges = {str(k): [math.degrees(lo), math.degrees(hi)]
              for k, (lo, hi) in limits.joint_range.items()}
    run_sweep(problem, None, problem.lambda0, steps=1, tableau=get_tableau("rk4"))  # compile
    out: dict = {"clearance": limits.clearance, "joint_range_degrees": ranges,
                 "gamma": options.gamma, "per_inverse": {}, "timeout": timeout}
    for inverse in inverses:
        say(f"bench: constraints: SSRMS {inverse}")
        plan(plain_problem, inverse, options)  # compile or load the kernels
        plain_runs, runs, result = [], [], None
        for _ in range(repeats):
            start = time.perf_counter()
            plain = plan(plain_problem, inverse, options)
            plain_runs.append(time.perf_counter() - start)
            result, seconds = timed_plan(problem, inverse, options, timeout=timeout)
            runs.append(seconds)
            if result is None:
                break  # a plan past the timeout is not repeated
        row = {"plain_status": plain.status.value, "plain_seconds": stats(plain_runs),
               "seconds": stats(runs)}
        row["time_ratio"] = _median_time(runs) / _median_time(plain_runs)
        if result is None:
            row.update(status="timeout", detail=f"stopped after {runs[-1]:.1f} s (the "
                       f"row's timeout, {timeout:g} s)")
            out["per_inverse"][inverse] = row
            continue
        row.update(_summary(result))
        row["lam"] = result.lam
        xs = fine_states(problem, result.lam, options)
        row["mujoco_clearance"] = trajectory_clearance(problem, xs)
        extent = joint_extent(problem, xs)
        row["max_abs_joint_degrees"] = max(math.degrees(v) for v in extent.values())
        rp = replay(problem, result.lam, replay_options, inverse=inverse)
        audit = audit_constraints(mj_model, robot, rp, limits)
        row["replay"] = {"contacts": audit["contacts"], "min_clearance": audit["min_clearance"],
                         "joint_margin": audit["joint_margin"],
                         "violations": audit["violations"]}
        out["per_inverse"][inverse] = row
    out["problem"], out["options"] = problem, options
    return out


def sweep_cost(problem, lam, *, repeats: int = REPEATS, steps=SWEEP_STEPS,
               inverse: str = "GLJI_AB", integrator: str = "dop853") -> dict:
    """Part 2: seconds of one plain sweep (with Z, as the iteration's) and of one constrained
    evaluation (x and Z recorded at the steps, then (P)'s rows), at λ, per N."""
    weights = named_weights(inverse, problem.system.n, problem.system.m)
    tableau = get_tableau(integrator)
    c = problem.constraints
    out = {}
    for N in steps:
        run_sweep(problem, weights, lam, steps=N, tableau=tableau)  # compile
        plain, constrained = [], []
        rows = 0
        for _ in range(repeats):
            start = time.perf_counter()
            run_sweep(problem, weights, lam, steps=N, tableau=tableau)
            plain.append(time.perf_counter() - start)
            start = time.perf_counter()
            sw = run_sweep(problem, weights, lam, steps=N, tableau=tableau, record=True,
                           record_sensitivities=True)
            values = evaluate_constraints(c, problem, lam, sw.xs, sw.Zs, rows=True)
            constrained.append(time.perf_counter() - start)
            rows = int(values.residual.size)
        out[str(N)] = {"plain": stats(plain), "constrained": stats(constrained),
                       "ratio": _median_time(constrained) / _median_time(plain),
                       "active_rows": rows}
    return {"inverse": inverse, "integrator": integrator, "per_steps": out}


def spot_targets(problem, count: int, seed: int = SPOT_SEED, margin: float = SPOT_MARGIN,
                 clearance: float = 0.0) -> tuple[list[np.ndarray], int]:
    """``count`` targets k(x) of end states x with θ uniform in ±(π/2 − margin) and φ the
    example target's, drawn by ``numpy.random.default_rng(seed)``; a state whose geoms are
    closer than twice ``clearance`` (by :func:`trajectory_clearance`) is drawn again. Returns
    (targets, redraws)."""
    rng = np.random.default_rng(seed)
    n_arm = problem.system.n - 1
    phi = float(problem.y_d[0])
    bound = math.pi / 2 - margin
    targets, redraws = [], 0
    while len(targets) < count:
        x = np.concatenate([[phi], rng.uniform(-bound, bound, n_arm)])
        if clearance > 0.0:
            near = trajectory_clearance(problem, x[None, :])["min_clearance"]
            if near is not None and near < 2.0 * clearance:
                redraws += 1
                continue
        targets.append(np.asarray(problem.system.k(x), dtype=float))
    return targets, redraws


def reachable_targets(problem, options, count: int, seed: int = SPOT_SEED
                      ) -> tuple[list[np.ndarray], int]:
    """``count`` targets y(T) of motions that keep every constraint with its margin δ on the
    fine grid (:meth:`ConstraintValues.tight`): λ = c λ̂, λ̂ ~ N(0, I) by
    ``numpy.random.default_rng(seed)``, scaled so that max |u| is a uniform fraction in
    [0.2, 0.9] of the smallest rate limit; a motion that breaks a margin is drawn again.
    Returns (targets, redraws)."""
    rng = np.random.default_rng(seed)
    c = problem.constraints
    m, size = problem.system.m, problem.basis.size
    basis = problem.basis.evaluate(np.linspace(0.0, problem.T, CHECK_SAMPLES + 1))
    rate = float(np.min(c.input_limit))
    targets, redraws = [], 0
    while len(targets) < count:
        direction = rng.normal(size=m * size)
        peak = float(np.abs(basis @ direction.reshape(m, size).T).max())
        lam = direction * rng.uniform(0.2, 0.9) * rate / peak
        xs = fine_states(problem, lam, options)
        if not evaluate_constraints(c, problem, lam, xs, None).tight():
            redraws += 1
            continue
        targets.append(np.asarray(problem.system.k(xs[-1]), dtype=float))
    return targets, redraws


def spot_figures(*, targets: int = SPOT_TARGETS, seed: int = SPOT_SEED,
                 inverses=SPOT_INVERSES, timeout: float = SPOT_TIMEOUT, say=None) -> dict:
    """Part 3 of the module docstring (each plan once: the counts are what is measured)."""
    say = say or (lambda text: None)
    problem, options, _ = cli_problem(["--model", "spot", "--constraints", "auto"])
    clearance = problem.constraints.clearance
    drawn, redraws = reachable_targets(problem, options, targets, seed)
    box, box_redraws = spot_targets(problem, targets, seed, clearance=clearance)
    cases = ([("example", problem.y_d)] + [(f"random {k}", y) for k, y in enumerate(drawn)]
             + [(f"box {k}", y) for k, y in enumerate(box)])
    out: dict = {"targets": len(drawn), "seed": seed, "redraws": redraws,
                 "box_targets": len(box), "box_redraws": box_redraws,
                 "margin": SPOT_MARGIN, "timeout": timeout, "per_inverse": {}}
    check = problem.constraints
    for inverse in inverses:
        rows = []
        say(f"bench: constraints: SPOT {inverse}, {len(cases)} targets")
        for label, y in cases:
            prob = dataclasses.replace(problem, y_d=np.asarray(y, dtype=float))
            plain_prob = dataclasses.replace(prob, constraints=None)
            result, seconds = timed_plan(prob, inverse, options, timeout=timeout)
            plain = plan(plain_prob, inverse, options)
            fine = evaluate_constraints(check, prob, plain.lam,
                                        fine_states(prob, plain.lam, options), None)
            plain_violations = fine.violations()
            ok = (result is not None and result.converged and result.error_norm <= CONVERGED_TOL
                  and bool(result.constraints and result.constraints["admissible"]))
            row = {"target": label, "y_d": [float(v) for v in y], "seconds": seconds,
                   "held": ok, "plain_status": plain.status.value,
                   "plain_violations": plain_violations}
            row.update({"status": "timeout"} if result is None else _summary(result))
            rows.append(row)
        example = rows[0]
        entry = {"seconds": stats([r["seconds"] for r in rows]),
                 "example_held": example["held"], "example_status": example["status"],
                 "example_plain_violations": example["plain_violations"], "cases": rows}
        for key, prefix in (("random", "random "), ("box", "box ")):
            part = [r for r in rows if r["target"].startswith(prefix)]
            ends: dict[str, int] = {}
            for row in part:
                end = "held" if row["held"] else row["status"]
                ends[end] = ends.get(end, 0) + 1
            entry.update({f"{key}_ends": ends, f"{key}_held": sum(r["held"] for r in part),
                          f"{key}_plain_violating": sum(bool(r["plain_violations"])
                                                        for r in part)})
        out["per_inverse"][inverse] = entry
    return out


def _theta2(problem, result, options) -> tuple[float, float]:
    """(max |θ2| over the 2001 instants of the plan, θ2(T)) [rad]."""
    xs = fine_states(problem, result.lam, options)
    i = list(problem.system.state_labels).index(SRC_RANGE[0])
    return float(np.max(np.abs(xs[:, i]))), float(xs[-1, i])


def src_figures(*, timeout: float = PLAN_TIMEOUT, say=None) -> dict:
    """Part 4 of the module docstring."""
    from .plan_command import run_plans

    say = say or (lambda text: None)
    name, lo, hi = SRC_RANGE
    limit = [f"--joint-range={name}={lo:g}:{hi:g}"]
    problem, options, args = cli_problem(["--constraints", "auto", *limit])
    bound = math.radians(max(abs(lo), abs(hi)))
    out: dict = {"joint_range_degrees": [lo, hi], "table": {}, "end_branch": {}}
    for inverse in args.inverse:
        say(f"bench: constraints: SRC {inverse} with {name} in [{lo:g}, {hi:g}] deg")
        result, seconds = timed_plan(problem, inverse, options, timeout=timeout)
        if result is None:
            out["table"][inverse] = {"status": "timeout", "seconds": seconds, "held": False}
            continue
        extent, end = _theta2(problem, result, options)
        out["table"][inverse] = {**_summary(result), "seconds": seconds,
                                 "max_abs_theta2_degrees": math.degrees(extent),
                                 "theta2_end": end,
                                 "held": result.converged and extent <= bound}
    say("bench: constraints: SRC --end-branch auto --objective length")
    problem, options, args = cli_problem(["--constraints", "auto", *limit,
                                          "--end-branch", "auto", "--objective", "length"])
    start = time.perf_counter()
    results = run_plans(args, problem, options, show_progress=False)
    out["end_branch_seconds"] = time.perf_counter() - start
    for result in results:
        extent, end = _theta2(problem, result, options)
        out["end_branch"][result.inverse] = {
            **_summary(result), "branch": result.branch, "start": result.start,
            "length": float(result.length), "max_abs_theta2_degrees": math.degrees(extent),
            "theta2_end": end, "wound": abs(end - WOUND_THETA2_END) <= WOUND_TOLERANCE,
            "held": result.converged and extent <= bound}
    return out


def _misses(out: dict) -> list[str]:
    """Every figure off its target, in words."""
    misses = []
    s = out["ssrms"]
    for inverse, row in s["per_inverse"].items():
        if row["status"] == "timeout":
            misses.append(f"SSRMS {inverse}: {row['detail']}")
            continue
        if row["status"] != "converged" or row["error"] > CONVERGED_TOL:
            misses.append(f"SSRMS {inverse}: {row['status']} (‖e‖ = {row['error']:.2g}): "
                          f"{row['detail']}")
        mc = row["mujoco_clearance"]["min_clearance"]
        if mc is not None and mc < s["clearance"]:
            misses.append(f"SSRMS {inverse}: clearance {mc:.4g} m < {s['clearance']:g} m "
                          f"({row['mujoco_clearance']['pair']} at t = "
                          f"{row['mujoco_clearance']['time']:.4g} s)")
        top = max((hi for _, hi in s["joint_range_degrees"].values()), default=None)
        if top is not None and row["max_abs_joint_degrees"] > top:
            misses.append(f"SSRMS {inverse}: max |θ| {row['max_abs_joint_degrees']:.2f}° > "
                          f"{top:g}°")
        contacts = row["replay"]["contacts"]
        if contacts is None or contacts["steps"]:
            misses.append(f"SSRMS {inverse}: the replay has contacts ({contacts})")
        if row["time_ratio"] > TIME_RATIO:
            misses.append(f"SSRMS {inverse}: constrained plan {row['time_ratio']:.2f}x the "
                          f"unconstrained (target ≤ {TIME_RATIO:g}x)")
    for N, row in out["sweep_cost"]["per_steps"].items():
        if row["ratio"] > TIME_RATIO:
            misses.append(f"sweep cost at N = {N}: {row['ratio']:.2f}x the plain sweep "
                          f"(target ≤ {TIME_RATIO:g}x)")
    spot = out["spot"]
    needed = math.ceil(SPOT_NEEDED * spot["targets"] / SPOT_TARGETS)
    for inverse, row in spot["per_inverse"].items():
        if not row["example_held"]:
            misses.append(f"SPOT {inverse}: the example ends {row['example_status']}, not "
                          "converged with every constraint held")
        if row["random_held"] < needed:
            misses.append(f"SPOT {inverse}: {row['random_held']}/{spot['targets']} reachable "
                          f"random targets held (target ≥ {needed})")
    src = out["src"]
    for part, rows in (("", src["table"]), (" --end-branch auto", src["end_branch"])):
        for inverse, row in rows.items():
            if not row["held"]:
                extent = row.get("max_abs_theta2_degrees")
                misses.append(f"SRC{part} {inverse}: {row['status']}"
                              + ("" if extent is None else f", max |θ2| {extent:.2f}°"))
            if row.get("wound"):
                misses.append(f"SRC{part} {inverse}: the wound plan (θ2(T) = "
                              f"{row['theta2_end']:.3f} rad) is returned")
    return misses


def time_constraints(*, repeats: int = REPEATS, spot_targets_count: int = SPOT_TARGETS,
                     timeout: float = PLAN_TIMEOUT, ssrms_inverses=None, progress=None) -> dict:
    """The row (module docstring). ``seconds``: the slowest constrained SSRMS plan."""
    say = progress or (lambda text: None)
    started = time.perf_counter()
    ssrms = ssrms_figures(repeats=repeats, timeout=timeout, inverses=ssrms_inverses, say=say)
    problem = ssrms.pop("problem")
    ssrms.pop("options")
    held = [r for r in ssrms["per_inverse"].values() if "lam" in r]
    lam = (ssrms["per_inverse"].get("GLJI_AB") or (held[0] if held else {})).get(
        "lam", problem.lambda0)
    for row in ssrms["per_inverse"].values():
        row.pop("lam", None)
    say("bench: constraints: the sweep's cost with the collision pairs")
    cost = sweep_cost(problem, lam, repeats=max(repeats, 3))
    spot = spot_figures(targets=spot_targets_count, timeout=min(timeout, SPOT_TIMEOUT), say=say)
    src = src_figures(timeout=timeout, say=say)
    slowest = max(ssrms["per_inverse"].values(), key=lambda r: r["seconds"]["median"])
    out = {"seconds": slowest["seconds"], "ssrms": ssrms, "sweep_cost": cost, "spot": spot,
           "src": src, "wall_seconds": None}
    out["misses"] = _misses(out)
    out["wall_seconds"] = time.perf_counter() - started
    return out


def format_constraints(c: dict) -> list[str]:
    """The row's lines under the bench table."""
    s = c["ssrms"]
    ranges = {tuple(v) for v in s["joint_range_degrees"].values()}
    joints = (f"every joint [{min(ranges)[0]:g}, {min(ranges)[1]:g}]°" if len(ranges) == 1
              else ", ".join(f"{k} [{lo:g}, {hi:g}]°" for k, (lo, hi) in
                             s["joint_range_degrees"].items()) or "unlimited")
    lines = [f"constraints: SSRMS (clearance {s['clearance']:g} m, joints {joints}, γ "
             f"{s['gamma']:g}):",
             "  | inverse | status | ‖e‖ | time c/u (s) | ratio | clearance (MuJoCo, 2001) | "
             "max |θ| (°) | replay contacts |", "  |---|---|---|---|---|---|---|---|"]
    for inverse, r in s["per_inverse"].items():
        if r["status"] == "timeout":
            lines.append(f"  | {inverse} | timeout | - | {r['seconds']['median']:.2f}/"
                         f"{r['plain_seconds']['median']:.2f} | {r['time_ratio']:.2f} | - | - |"
                         " - |")
            continue
        mc = r["mujoco_clearance"]
        contacts = r["replay"]["contacts"]
        lines.append(f"  | {inverse} | {r['status']} | {r['error']:.1e} | "
                     f"{r['seconds']['median']:.2f}/{r['plain_seconds']['median']:.2f} | "
                     f"{r['time_ratio']:.2f} | {mc['min_clearance']:.4f} m ({mc['pair']}) | "
                     f"{r['max_abs_joint_degrees']:.1f} | "
                     f"{'-' if contacts is None else contacts['steps']} |")
    lines.append("  sweep cost (" + c["sweep_cost"]["inverse"] + "): " + "; ".join(
        f"N = {N}: {r['constrained']['median'] * 1e3:.2f} ms constrained vs "
        f"{r['plain']['median'] * 1e3:.2f} ms plain = {r['ratio']:.2f}x"
        for N, r in c["sweep_cost"]["per_steps"].items()))
    sp = c["spot"]
    for inverse, r in sp["per_inverse"].items():
        plain = "; ".join(r["example_plain_violations"]) or "none"
        lines.append(f"  SPOT {inverse}: example {'held' if r['example_held'] else 'NOT held'} "
                     f"({r['example_status']}; unconstrained plan's violations: {plain}); "
                     f"{r['random_held']}/{sp['targets']} reachable random targets held (seed "
                     f"{sp['seed']}, {sp['redraws']} redrawn; "
                     + ", ".join(f"{k} {v}" for k, v in r["random_ends"].items())
                     + f"), unconstrained plans leaving a limit: "
                     f"{r['random_plain_violating']}/{sp['targets']}; box end states with "
                     f"the example's φ (not counted: reachability unknown): "
                     f"{r['box_held']}/{sp['box_targets']} held ("
                     + ", ".join(f"{k} {v}" for k, v in r["box_ends"].items())
                     + f"), unconstrained leaving a limit {r['box_plain_violating']}/"
                     f"{sp['box_targets']}; constrained plan time "
                     f"median {r['seconds']['median']:.2f} s, max {r['seconds']['max']:.1f} s "
                     f"(timeout {sp['timeout']:g} s)")
    src = c["src"]
    lo, hi = src["joint_range_degrees"]
    for part, rows in (("table", src["table"]), ("--end-branch auto --objective length",
                                                  src["end_branch"])):
        cells = ", ".join(
            f"{inv} {r['status']}" + (f" {r['max_abs_theta2_degrees']:.1f}°"
                                      if "max_abs_theta2_degrees" in r else "")
            + (" WOUND" if r.get("wound") else "") for inv, r in rows.items())
        lines.append(f"  SRC θ2 in [{lo:g}, {hi:g}]°, {part}: {cells}")
    lines.append(f"  the row took {c['wall_seconds']:.0f} s (constrained plans stopped after "
                 f"{s['timeout']:g} s, SPOT's after {sp['timeout']:g} s)")
    if c["misses"]:
        lines.append("  MISSED: " + "; ".join(c["misses"]))
    else:
        lines.append("  every figure meets its target")
    return lines

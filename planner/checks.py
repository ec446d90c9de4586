"""Input checks shared by the public API: one message style for bad vectors."""

from __future__ import annotations

import numpy as np


def finite_vector(value, size: int, what: str) -> np.ndarray:
    """``value`` as a new float array of shape (size,), or a ValueError naming ``what``."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a vector of {size} numbers: {exc}") from None
    if arr.shape != (size,):
        raise ValueError(f"{what} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {arr.tolist()}")
    return arr


# ---- What a problem costs, from its sizes (docs/conventions.md, "Sizes: time and memory") ----
#
# The kernels are compiled per system with n, m and nb as constants, so numba and LLVM unroll
# the loops over the state: the compile grows with n, hardly with s. A sweep's time grows as
# N · stages · (n + m) s² (W's update at every RK stage), its memory as N · stages · nb (the
# basis tables of the compiled iteration, at N, 2N and N/2 steps) plus a few s × s matrices.
# Fitted to measurements (CPU seconds of a cold run, numba 0.68, on a 2-core AMD EPYC shared
# with other jobs, where the SRC's first compile takes 34 s; about 3 times what an idle core
# takes): planar chains of k hinges (n = k + 1 = 3, 5, 9, 13, 21: 62, 72, 91, 111, 280 s;
# within 8 s of the fit) and the SRC at s = 10, 122, 242, 602 (34, 44, 45, 56 s):
#   compile  ≈ 60 s + 0.024 s · n³ + 0.035 s · s     (MJCF; the SRC's hand-derived model (17)
#              has no generated code: 29 s less)
#   its peak memory (the process's) ≈ 0.45 GB + 47 kB · n³
#   sweep    ≈ N · stages · (0.19 µs + 0.10 ns · (n + m) s² / 2)
#   its memory ≈ 8 B · (3.5 N · stages · nb + 8 s² + 3 stages · n · s), per plan in parallel
COMPILE_FIXED_S, COMPILE_PER_N3_S, COMPILE_PER_S_S = 60.0, 0.024, 0.035
COMPILE_FIXED_BYTES, COMPILE_PER_N3_BYTES = 0.45e9, 47e3
STEP_STAGE_S, STEP_STAGE_PER_UNIT_S = 0.19e-6, 0.10e-9
#: The limits: estimated compile time (in the units above; about a minute on an idle core),
#: one sweep's estimated time, and the share of the machine's memory a run may plan to use.
MAX_COMPILE_SECONDS = 180.0
MAX_SWEEP_SECONDS = 60.0
MEMORY_SHARE = 0.5


def machine_memory() -> float:
    """Bytes this process may use: the physical memory, or less under a cgroup or rlimit."""
    import os
    import resource

    limits = [float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))]
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as fh:
            text = fh.read().strip()
        if text.isdigit():
            limits.append(float(text))
    except OSError:
        pass
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft != resource.RLIM_INFINITY:
        limits.append(float(soft))
    return min(limits)


def _gb(nbytes: float) -> str:
    return f"{nbytes / 1e9:.3g} GB"


def compile_estimate(n: int, s: int) -> tuple[float, float]:
    """(seconds, bytes) of the first compile of the kernels of a system with n states and s
    coefficients (the fit above)."""
    seconds = COMPILE_FIXED_S + COMPILE_PER_N3_S * n**3 + COMPILE_PER_S_S * s
    return seconds, COMPILE_FIXED_BYTES + COMPILE_PER_N3_BYTES * n**3


def check_compile(n: int, s: int, what: str) -> None:
    """ValueError, before anything is compiled, when the kernels for ``what`` (n states, s
    coefficients) would take longer than MAX_COMPILE_SECONDS or too much memory."""
    seconds, nbytes = compile_estimate(n, s)
    memory = MEMORY_SHARE * machine_memory()
    if seconds > MAX_COMPILE_SECONDS or nbytes > memory:
        raise ValueError(
            f"{what} is too large to compile in reasonable time: n = {n} states"
            f"{f' (s = {s} coefficients)' if s else ''} need about {seconds:.0f} s and "
            f"{_gb(nbytes)} to compile, "
            f"the limits being {MAX_COMPILE_SECONDS:.0f} s and {_gb(memory)} (compile time "
            "and memory grow as n³; docs/conventions.md)")


def sweep_estimate(n: int, m: int, nb: int, steps: int, stages: int) -> tuple[float, float]:
    """(seconds, bytes) of one sweep with ``steps`` steps of a ``stages``-stage scheme, and
    of the compiled iteration's workspace (the fit above)."""
    s = m * nb
    seconds = steps * stages * (STEP_STAGE_S + STEP_STAGE_PER_UNIT_S * (n + m) * s * s / 2)
    nbytes = 8.0 * (3.5 * steps * stages * nb + 8.0 * s * s + 3.0 * stages * n * s)
    return seconds, nbytes


def check_sweep(n: int, m: int, nb: int, steps: int, stages: int, parallel: int,
                what: str) -> None:
    """ValueError, before any sweep, when sweeps of up to ``steps`` steps would take longer
    than MAX_SWEEP_SECONDS each, or ``parallel`` plans' workspaces more than MEMORY_SHARE of
    the machine's memory."""
    seconds, nbytes = sweep_estimate(n, m, nb, steps, stages)
    nbytes *= parallel
    memory = MEMORY_SHARE * machine_memory()
    s = m * nb
    sizes = f"N = {steps} steps, s = {s} coefficients, {stages} RK stages"
    if nbytes > memory:
        plans = f", {parallel} plans in parallel" if parallel > 1 else ""
        raise ValueError(
            f"{what} needs about {_gb(nbytes)} for its sweeps ({sizes}{plans}; memory grows "
            f"as N·s), more than {MEMORY_SHARE:.0%} of this machine's {_gb(memory / MEMORY_SHARE)}"
            "; lower --steps / --max-steps or --harmonics")
    if seconds > MAX_SWEEP_SECONDS:
        raise ValueError(
            f"{what} is too large to plan in reasonable time: one sweep of up to {sizes} "
            f"takes about {seconds:.0f} s (time grows as N·s²), the limit being "
            f"{MAX_SWEEP_SECONDS:.0f} s; lower --steps / --max-steps or --harmonics")

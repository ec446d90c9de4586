"""Control-affine systems with output, eq. (1): x' = f(x) + g(x) u, y = k(x).

A system is a plain description: dimensions, the drift ``f``, the input matrix ``g``, the output
map ``k`` and their Jacobians ``A = ∂(f + g u)/∂x`` and ``C = ∂k/∂x`` (eq. (3)). The functions
are compiled with numba so that the sweep kernel can call them without Python in the loop; write
them in plain numpy (arrays in, arrays out).

Every function receives the state and, last, a parameter vector ``p`` (``params``): one
compiled kernel then serves every parameter value. Functions written without ``p`` (``f(x)``)
are accepted and wrapped.

When a Jacobian is not given it is computed by central differences with step
``h_j = ε^{1/3} max(1, |x_j|)`` (ε the float64 machine epsilon): the truncation error is
``h²/6 |∂³f|`` and the round-off ``ε |f| / h``, so the entries are accurate to about
``ε^{2/3} ≈ 4e-11`` relative to the scale of the function and its third derivative. Analytic
Jacobians are exact and about 2n times cheaper; give them when you can.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

#: Relative step of the central differences used for Jacobians not given analytically.
FD_STEP = float(np.finfo(float).eps ** (1.0 / 3.0))


def _n_positional(fn: Callable) -> int | None:
    target = getattr(fn, "py_func", fn)
    try:
        parameters = inspect.signature(target).parameters.values()
    except (TypeError, ValueError):
        return None
    return sum(
        p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty
        for p in parameters
    )


def _jit(fn: Callable, what: str) -> Callable:
    """Return ``fn`` as a numba dispatcher (compiled lazily, on first call)."""
    if isinstance(fn, numba.core.registry.CPUDispatcher):
        return fn
    if not callable(fn):
        raise TypeError(f"{what} must be callable, got {type(fn).__name__}")
    return numba.njit(fn)


def _with_params(fn: Callable, n_args_without_p: int, what: str) -> Callable:
    """Compile ``fn`` and give it the trailing parameter argument ``p`` if it lacks one."""
    n_args = _n_positional(fn)
    jitted = _jit(fn, what)
    if n_args == n_args_without_p:
        if n_args_without_p == 1:
            return numba.njit(lambda x, p: jitted(x))
        return numba.njit(lambda x, u, p: jitted(x, u))
    if n_args not in (None, n_args_without_p + 1):
        raise TypeError(
            f"{what} must take {n_args_without_p} or {n_args_without_p + 1} positional arguments "
            f"(the last being the parameter vector p), it takes {n_args}"
        )
    return jitted


def _zero_drift_factory(n: int) -> Callable:
    @numba.njit
    def zero_drift(x, p):
        return np.zeros(n)

    return zero_drift


def numeric_state_jacobian(f: Callable, g: Callable) -> Callable:
    """A(x, u, p) = ∂(f + g u)/∂x by central differences (accuracy: see module docstring)."""

    @numba.njit
    def state_jacobian(x, u, p):
        n = x.size
        out = np.empty((n, n))
        xp = x.copy()
        xm = x.copy()
        for j in range(n):
            h = FD_STEP * max(1.0, abs(x[j]))
            xp[j] = x[j] + h
            xm[j] = x[j] - h
            fp = f(xp, p) + g(xp, p) @ u
            fm = f(xm, p) + g(xm, p) @ u
            for i in range(n):
                out[i, j] = (fp[i] - fm[i]) / (xp[j] - xm[j])
            xp[j] = x[j]
            xm[j] = x[j]
        return out

    return state_jacobian


def numeric_output_jacobian(k: Callable) -> Callable:
    """C(x, p) = ∂k/∂x by central differences (accuracy: see module docstring)."""

    @numba.njit
    def output_jacobian(x, p):
        n = x.size
        r = k(x, p).size
        out = np.empty((r, n))
        xp = x.copy()
        xm = x.copy()
        for j in range(n):
            h = FD_STEP * max(1.0, abs(x[j]))
            xp[j] = x[j] + h
            xm[j] = x[j] - h
            kp = k(xp, p)
            km = k(xm, p)
            for i in range(r):
                out[i, j] = (kp[i] - km[i]) / (xp[j] - xm[j])
            xp[j] = x[j]
            xm[j] = x[j]
        return out

    return output_jacobian


def _labels(given: Sequence[str] | None, count: int, stem: str, what: str) -> tuple[str, ...]:
    if given is None:
        return tuple(f"{stem}{i + 1}" for i in range(count))
    labels = tuple(str(label) for label in given)
    if len(labels) != count:
        raise ValueError(f"{what}: expected {count} labels, got {len(labels)}")
    return labels


@dataclass(frozen=True, eq=False)
class ControlAffineSystem:
    """A control-affine system with output (eq. (1)).

    Parameters
    ----------
    n, m, r : int
        Dimensions of the state x, the control u and the output y.
    drift : callable ``f(x, p) -> (n,) array``, or None
        The drift f. ``None`` means a driftless system, f = 0.
    input_matrix : callable ``g(x, p) -> (n, m) array``
        The input matrix g, whose columns are the control vector fields g_1 … g_m.
    output : callable ``k(x, p) -> (r,) array``
        The output map k.
    state_jacobian : callable ``A(x, u, p) -> (n, n) array``, optional
        ``∂(f(x) + g(x) u)/∂x`` (eq. (3)). Central differences when omitted.
    output_jacobian : callable ``C(x, p) -> (r, n) array``, optional
        ``∂k/∂x`` (eq. (3)). Central differences when omitted.
    params : (q,) array_like, optional
        The parameter vector ``p`` passed to every function (default: empty).
    state_labels, input_labels, output_labels : sequence of str, optional
        Names for plots and tables (default ``x1…``, ``u1…``, ``y1…``).
    name : str
        A short name for reports.
    target_check : callable ``(y_d) -> None``, optional
        Raises ``ValueError`` for targets the system cannot reach (e.g. outside an arm's
        workspace); called before any iteration.
    stage : callable ``stage(x, u, p, f_out, g_out, A_out) -> None``, optional
        f(x), g(x) and A(x, u) written into the given buffers in one call: a faster fusion of
        ``drift``, ``input_matrix`` and ``state_jacobian`` that the sweep uses when given. It
        must compute the same numbers (the SRC model's does, to the bit).
    stage_workspace : callable ``stage_workspace(p) -> tuple of arrays``, optional
        Buffers the stage works in, made once per sweep; the stage is then called as
        ``stage(x, u, p, f_out, g_out, A_out, ws)`` (the generic robot models' stages do, so
        that they allocate nothing).
    lean_stage : bool
        ``stage`` creates no array (it only reads and writes its arguments), so the sweep's loop
        can run without numba's reference counting, about a third faster for the SRC
        (:mod:`gljmpa.planner.kernel_template`). Default False; a stage that allocates and
        claims this fails to compile.
    model : object, optional
        The robot model this system was derived from (a :class:`gljmpa.models.RobotModel`), or
        None. A saved plan stores ``model.to_dict()`` so that it can be rebuilt, and validation
        asks the model for its physics; the planner itself never looks at it.
    """

    n: int
    m: int
    r: int
    drift: Callable | None
    input_matrix: Callable
    output: Callable
    state_jacobian: Callable | None = None
    output_jacobian: Callable | None = None
    params: np.ndarray = field(default_factory=lambda: np.zeros(0))
    state_labels: Sequence[str] | None = None
    input_labels: Sequence[str] | None = None
    output_labels: Sequence[str] | None = None
    name: str = "system"
    target_check: Callable[[np.ndarray], None] | None = None
    model: object | None = None
    stage: Callable | None = None
    stage_workspace: Callable | None = None
    lean_stage: bool = False
    jacobians_analytic: tuple[bool, bool] = field(init=False)

    def __post_init__(self) -> None:
        for dim in ("n", "m", "r"):
            value = getattr(self, dim)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(
                    f"ControlAffineSystem: {dim} must be a positive integer, got {value!r}")
        set_ = object.__setattr__
        set_(self, "n", int(self.n))
        set_(self, "m", int(self.m))
        set_(self, "r", int(self.r))
        params = np.ascontiguousarray(np.asarray(self.params, dtype=float).reshape(-1))
        if not np.all(np.isfinite(params)):
            raise ValueError("ControlAffineSystem: params must be finite")
        set_(self, "params", params)
        if self.drift is None:
            set_(self, "drift", _zero_drift_factory(self.n))
        else:
            set_(self, "drift", _with_params(self.drift, 1, "drift f"))
        set_(self, "input_matrix", _with_params(self.input_matrix, 1, "input matrix g"))
        set_(self, "output", _with_params(self.output, 1, "output k"))
        analytic = (self.state_jacobian is not None, self.output_jacobian is not None)
        set_(self, "jacobians_analytic", analytic)
        if self.state_jacobian is None:
            set_(self, "state_jacobian", numeric_state_jacobian(self.drift, self.input_matrix))
        else:
            set_(self, "state_jacobian", _with_params(self.state_jacobian, 2, "state Jacobian A"))
        if self.output_jacobian is None:
            set_(self, "output_jacobian", numeric_output_jacobian(self.output))
        else:
            set_(self, "output_jacobian",
                 _with_params(self.output_jacobian, 1, "output Jacobian C"))
        if self.stage is not None:
            if not analytic[0]:
                raise ValueError("ControlAffineSystem: a fused stage function needs the "
                                 "analytic state Jacobian it fuses (state_jacobian=)")
            set_(self, "stage", _jit(self.stage, "stage"))
        elif self.lean_stage or self.stage_workspace is not None:
            raise ValueError("ControlAffineSystem: lean_stage and stage_workspace need a stage "
                             "function")
        if self.stage_workspace is not None:
            set_(self, "stage_workspace", _jit(self.stage_workspace, "stage_workspace"))
        set_(self, "lean_stage", bool(self.lean_stage))
        set_(self, "state_labels", _labels(self.state_labels, self.n, "x", "state_labels"))
        set_(self, "input_labels", _labels(self.input_labels, self.m, "u", "input_labels"))
        set_(self, "output_labels", _labels(self.output_labels, self.r, "y", "output_labels"))

    # -- evaluation from Python (the sweep calls the compiled functions directly) -------------

    def f(self, x: np.ndarray) -> np.ndarray:
        """Drift f(x), (n,)."""
        return self.drift(np.asarray(x, dtype=float), self.params)

    def g(self, x: np.ndarray) -> np.ndarray:
        """Input matrix g(x), (n, m)."""
        return self.input_matrix(np.asarray(x, dtype=float), self.params)

    def k(self, x: np.ndarray) -> np.ndarray:
        """Output y = k(x), (r,)."""
        return self.output(np.asarray(x, dtype=float), self.params)

    def A(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """A = ∂(f + g u)/∂x at (x, u), (n, n) — eq. (3)."""
        return self.state_jacobian(
            np.asarray(x, dtype=float), np.asarray(u, dtype=float), self.params
        )

    def C(self, x: np.ndarray) -> np.ndarray:
        """C = ∂k/∂x at x, (r, n) — eq. (3)."""
        return self.output_jacobian(np.asarray(x, dtype=float), self.params)

    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x' = f(x) + g(x) u, (n,) — eq. (1)."""
        return self.f(x) + self.g(x) @ np.asarray(u, dtype=float)

    def check_functions(self, x: np.ndarray) -> None:
        """Call every function once at ``x`` and check shapes and finiteness.

        Raises
        ------
        TypeError
            A function cannot be compiled by numba.
        ValueError
            A function returns the wrong shape or a non-finite value at ``x``.
        """
        x = np.asarray(x, dtype=float)
        u = np.zeros(self.m)
        checks = (
            ("drift f(x)", lambda: self.f(x), (self.n,)),
            ("input matrix g(x)", lambda: self.g(x), (self.n, self.m)),
            ("output k(x)", lambda: self.k(x), (self.r,)),
            ("state Jacobian A(x, u)", lambda: self.A(x, u), (self.n, self.n)),
            ("output Jacobian C(x)", lambda: self.C(x), (self.r, self.n)),
        )
        for what, call, shape in checks:
            try:
                value = call()
            except numba.core.errors.TypingError as exc:
                first = str(exc).strip().splitlines()[0]
                raise TypeError(
                    f"{self.name}: {what} could not be compiled by numba ({first}); write it with "
                    "numpy arrays and scalars only"
                ) from exc
            value = np.asarray(value)
            if value.shape != shape:
                raise ValueError(f"{self.name}: {what} has shape {value.shape}, expected {shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{self.name}: {what} is not finite at x = {x.tolist()}")

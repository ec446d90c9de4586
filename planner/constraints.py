"""Inequality constraints along a plan, and the penalty GLJMPA descends to meet them.

A plan is admissible when, at every sample t_k = k T / N of its sweep (docs/conventions.md §16),

    lo_i ≤ x_i(t_k) ≤ hi_i        state bounds (a robot's joint ranges)
    |u_j(t_k)| ≤ r_j              input bounds (a robot's joint-rate limits)
    d_p(x(t_k)) ≥ D               distances (a robot's clearance between geom pairs)
    lo_j ≤ τ_j(t_k) ≤ hi_j        torques (a robot's joint torques along the plan)

Every row has a margin μ, admissible when μ ≥ 0, in its unit ν: a state bound
μ = min(x_i − lo_i, hi_i − x_i) (ν = 1 in x's unit, rad for a joint); an input bound
μ = 1 − |u_j|/r_j (ν = 1); a distance μ = d_p − D (ν = max(D, 1 cm)); a torque μ = 1 − ρ_j,
ρ_j = τ_j/hi_j (τ_j ≥ 0) or τ_j/lo_j (τ_j < 0), lo_j < 0 < hi_j (ν = 1). The plan aims at the
margin 2δ (δ per kind: :data:`SAFETY`) and is accepted once every μ ≥ δ, so the samples between
those of the sweep, checked later on a fine grid, keep μ ≥ 0. The penalty of λ is

    V(λ) = (1/T) Σ_k w_k Σ_rows (max(0, 2δ − μ_k)/ν)²                                     (P)
    ∂V/∂λ = −(2/T) Σ_k w_k Σ_rows max(0, 2δ − μ_k) ∂μ_k/∂λ / ν²

with trapezoid weights w_k, and the margins' gradients exact from the sweep: a state bound's
±Z(t_k)[i] (Z = ∂x/∂λ, recorded by the sweep), an input bound's ∓ sign(u_j) P_b(t_k)/r_j in
block j, a distance's (∂d/∂x) Z(t_k) from the robot's geometry (the witness points' kinematic
Jacobians), a torque's −(∂τ_j/∂λ)/hi_j (or /lo_j) from the robot's dynamics through Z(t_k),
P(t_k) and Ṗ(t_k). V is zero exactly on the tightened admissible set and C¹, so its descent on the
solution set {λ : e(λ) = 0} (:mod:`gljmpa.planner.descent`: the constraints as a task in the
null space of the main task, Ratajczak & Tchoń's prioritarian scheme) reaches V = 0 when the
solution set meets that set, and stalls with V > 0, naming the row it cannot meet, when it
does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

#: δ of each kind: the margin a plan keeps beyond the limit at the sweep's samples (it aims
#: at 2δ). State bounds [x's unit], input bounds [fraction of the limit], distances [m].
SAFETY = {"state": 0.01, "input": 0.02, "torque": 0.02, "distance_fraction": 0.1,
          "distance_min": 0.002}
#: Fewest steps of a constrained sweep on [0, T] (the samples of the constraints).
MIN_SAMPLES = 256
#: Instants of the final check of a plan (x(t) recorded by a sweep with this many steps).
CHECK_SAMPLES = 2000
#: Distances are computed (and their gradients) only for pairs closer than D + this × ν.
DISTANCE_BAND = 4.0
#: The band of a check without gradients [m]: every distance computed.
FAR = 1e6


class DistanceFunction(Protocol):
    """A robot's geometry: the distances between its geom pairs along sampled states."""

    names: tuple[str, ...]  # one per pair

    def distances(self, xs: np.ndarray, Zs: np.ndarray | None, band: float,
                  active: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """(d (K, P), ∂d/∂λ (K, P, s) or None without Zs, computed (K, P) bool) for states
        xs (K, n) and sensitivities Zs (K, n, s); a pair farther than ``band`` may be given
        d = band, and a zero gradient where d ≥ ``active``."""


class TorqueFunction(Protocol):
    """A robot's dynamics: its joint torques along sampled states and controls."""

    def torques(self, xs: np.ndarray, Zs: np.ndarray | None, u: np.ndarray,
                du: np.ndarray | None, udot: np.ndarray, dudot: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray | None]:
        """(τ (K, a), ∂τ/∂λ (K, a, s) or None without ``Zs``) of every torque row for states
        xs (K, n), Zs (K, n, s), controls u (K, m), their rates u' (K, m) and the two's
        ∂/∂λ (K, m, s)."""


@dataclass(frozen=True)
class Constraints:
    """The inequality constraints of a plan (module docstring); names are for the verdicts.

    state_index, state_lo, state_hi : (a,) arrays   lo ≤ x[index] ≤ hi
    input_index, input_limit : (b,) arrays          |u[index]| ≤ limit
    distance : DistanceFunction or None             d_p(x) ≥ clearance, every pair
    clearance : float                               D [m], ≥ 0
    torque : TorqueFunction or None, torque_lo, torque_hi : (c,) arrays
                                                    lo < 0 < hi, lo ≤ τ ≤ hi per torque row
    """

    state_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    state_lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    state_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    state_names: tuple[str, ...] = ()
    input_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    input_limit: np.ndarray = field(default_factory=lambda: np.zeros(0))
    input_names: tuple[str, ...] = ()
    distance: DistanceFunction | None = None
    clearance: float = 0.0
    torque: TorqueFunction | None = None
    torque_lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_names: tuple[str, ...] = ()
    source: dict | None = field(default=None, compare=False)  # what a plan file stores

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.state_lo, float), np.asarray(self.state_hi, float)
        if lo.shape != hi.shape or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
                                        and np.all(lo < hi)):
            raise ValueError("state bounds must be finite with lo < hi")
        limit = np.asarray(self.input_limit, float)
        if not (np.all(np.isfinite(limit)) and np.all(limit > 0)):
            raise ValueError("input limits must be finite and > 0")
        if not (math.isfinite(self.clearance) and self.clearance >= 0):
            raise ValueError(f"the clearance must be finite and >= 0, got {self.clearance!r}")
        lo, hi = np.asarray(self.torque_lo, float), np.asarray(self.torque_hi, float)
        if lo.shape != hi.shape or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
                                        and np.all(lo < 0) and np.all(hi > 0)):
            raise ValueError("torque bounds must be finite with lo < 0 < hi")

    @property
    def empty(self) -> bool:
        return not (len(self.state_index) or len(self.input_index) or self.distance
                    or self.torque)

    @property
    def distance_unit(self) -> float:
        """ν of a distance row [m]."""
        return max(self.clearance, 0.01)

    def safety(self, kind: str) -> float:
        """δ of ``kind`` ("state", "input", "distance", "torque") in the margin's unit."""
        if kind == "distance":
            return max(SAFETY["distance_fraction"] * self.clearance, SAFETY["distance_min"])
        return SAFETY[kind]


@dataclass(frozen=True)
class ConstraintValues:
    """The constraints at the samples of one sweep.

    t : (K,) array             the sample times
    state, inputs, distance, torque : (K, rows) arrays   the margins μ (module docstring)
    penalty : float            V of (P)
    gradient : (s,) array or None   ∂V/∂λ
    """

    t: np.ndarray
    state: np.ndarray
    inputs: np.ndarray
    distance: np.ndarray
    penalty: float
    gradient: np.ndarray | None
    constraints: Constraints
    residual: np.ndarray | None = None  # r of V = Σ r² over the rows short of 2δ
    residual_jacobian: np.ndarray | None = None  # ∂r/∂λ (rows, s)
    torque: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def tight(self) -> bool:
        """Every margin ≥ its δ (the plan keeps its safety margin at every sample)."""
        c = self.constraints
        return all(float(values.min()) >= c.safety(kind) for kind, values, _ in self.kinds())

    def admissible(self) -> bool:
        """Every margin ≥ 0."""
        return all(float(values.min()) >= 0.0 for _, values, _ in self.kinds())

    def kinds(self):
        """(kind, margins (K, rows), row names) of each kind that has rows."""
        c = self.constraints
        every = (("state", self.state, c.state_names), ("input", self.inputs, c.input_names),
                 ("distance", self.distance, c.distance.names if c.distance else ()),
                 ("torque", self.torque, c.torque_names))
        return [entry for entry in every if entry[1].size]

    def _lowest(self, values: np.ndarray) -> tuple[int, int, float]:
        """(sample, row, margin) of the smallest margin of one kind."""
        k, row = np.unravel_index(int(np.argmin(values)), values.shape)
        return int(k), int(row), float(values[k, row])

    def worst(self) -> tuple[str, str, float, float] | None:
        """(kind, row name, margin, time) of the row whose margin falls furthest below its δ,
        relative to ν; None without rows."""
        c = self.constraints
        best = None
        for kind, values, names in self.kinds():
            unit = c.distance_unit if kind == "distance" else 1.0
            k, row, margin = self._lowest(values)
            score = (margin - c.safety(kind)) / unit
            if best is None or score < best[0]:
                best = (score, kind, names[row], margin, float(self.t[k]))
        return None if best is None else best[1:]

    def summary(self) -> dict:
        """The figures a plan reports: the smallest state margin [x's unit], the largest
        |u|/limit, the smallest distance [m] (None where there are no such rows)."""
        c = self.constraints
        return {
            "joint_margin": float(self.state.min()) if self.state.size else None,
            "max_rate_ratio": float(1.0 - self.inputs.min()) if self.inputs.size else None,
            "min_clearance": (float(self.distance.min()) + c.clearance
                              if self.distance.size else None),
            **({"max_torque_ratio": float(1.0 - self.torque.min())} if self.torque.size
               else {}),
        }

    def violations(self) -> list[str]:
        """One line per kind whose margin is negative somewhere, naming the worst row."""
        out = []
        for kind, values, names in self.kinds():
            k, row, margin = self._lowest(values)
            if margin >= 0.0:
                continue
            amount = shortfall(kind, margin, self.constraints, "the limit")
            out.append(f"{KIND_NAMES[kind]} {names[row]}: {amount} at t = {self.t[k]:.4g} s")
        return out


#: What each kind of row limits, in the verdicts.
KIND_NAMES = {"state": "joint range", "input": "rate limit", "distance": "clearance",
              "torque": "torque limit"}


def shortfall(kind: str, margin: float, c: Constraints, limit: str) -> str:
    """How a row of ``kind`` with ``margin`` stands against its limit (called ``limit``, e.g.
    "the limit" or "it"), in a verdict's words."""
    if kind == "state":
        return (f"{-margin:.3g} beyond {limit}" if margin < 0 else
                f"{margin:.3g} inside {limit}, short of the {c.safety(kind):g} margin")
    if kind in ("input", "torque"):
        return f"{1.0 - margin:.3g} × the limit"
    return f"{margin + c.clearance:.3g} m against {c.clearance:g} m"


def trapezoid_weights(K: int, T: float) -> np.ndarray:
    """w_k of (P): the trapezoid rule on K uniform samples of [0, T]."""
    w = np.full(K, T / (K - 1))
    w[[0, -1]] *= 0.5
    return w


def margins(constraints: Constraints, problem, lam: np.ndarray, xs: np.ndarray,
            Zs: np.ndarray | None, *, active: float | None = None, sparse: bool = False
            ) -> list[tuple[str, np.ndarray, np.ndarray | None]]:
    """(kind, μ (K, rows), ∂μ/∂λ (K, rows, s) or None without ``Zs``) of each kind of row at
    the K samples xs (K, n) of a sweep at λ on [0, T] (uniform, both ends included). A
    distance's gradient is computed below ``active`` only (zero above; default: every pair
    within the band D + DISTANCE_BAND ν, and every pair without ``Zs``); with ``sparse``, a
    torque's only at the samples where some torque row is short of its aim 2δ."""
    c = constraints
    K, T, s = xs.shape[0], problem.T, lam.size
    out = []
    # state bounds: μ = min(x − lo, hi − x), ∂μ/∂λ = ±Z[i]
    if len(c.state_index):
        x = xs[:, c.state_index]
        below, above = x - c.state_lo, c.state_hi - x
        dmu = None
        if Zs is not None:
            sign = np.where(below <= above, 1.0, -1.0)  # ∂μ/∂x_i
            dmu = sign[:, :, None] * Zs[:, c.state_index, :]
        out.append(("state", np.minimum(below, above), dmu))
    basis, m = problem.basis, problem.system.m
    t = np.linspace(0.0, T, K)
    if len(c.input_index) or c.torque is not None:
        phi = basis.evaluate(t)  # (K, nb)
        controls = phi @ np.asarray(lam, float).reshape(m, basis.size).T  # u = P λ (K, m)
    # input bounds: μ = 1 − |u_j|/r_j, u = P λ, ∂μ/∂λ = −sign(u_j) P_b(t)/r_j in block j
    if len(c.input_index):
        u = controls[:, c.input_index]
        dmu = None
        if Zs is not None:
            dmu = -(np.sign(u) / c.input_limit)[:, :, None] * _blocks(phi, m)[:, c.input_index]
        out.append(("input", 1.0 - np.abs(u) / c.input_limit, dmu))
    # distances: μ = d − D, ∂μ/∂λ = (∂d/∂x) Z from the robot's geometry (D)
    if c.distance is not None:
        # with gradients only the pairs near the clearance matter; without (a check), every
        # distance is computed, so the smallest reported is the true one
        band = c.clearance + DISTANCE_BAND * c.distance_unit if Zs is not None else FAR
        d, dd, _ = c.distance.distances(xs, Zs, band, active)
        out.append(("distance", d - c.clearance, dd))
    # torques: μ = 1 − τ/hi (τ ≥ 0) or 1 − τ/lo (τ < 0), ∂μ/∂λ = −(∂τ/∂λ)/bound
    if c.torque is not None:
        dphi = basis.derivative(t)
        rates = dphi @ np.asarray(lam, float).reshape(m, basis.size).T  # u' = Ṗ λ
        every = Zs is not None and not sparse  # the gradient at every sample, in one pass
        tau, dtau = c.torque.torques(xs, Zs if every else None, controls,
                                     _blocks(phi, m) if every else None, rates,
                                     _blocks(dphi, m) if every else None)
        bound = np.where(tau >= 0.0, c.torque_hi, c.torque_lo)
        mu = 1.0 - tau / bound
        dmu = None if dtau is None else -dtau / bound[:, :, None]
        if Zs is not None and sparse:  # at the samples where some row is short of 2δ
            at = np.flatnonzero(np.any(mu < 2.0 * c.safety("torque"), axis=1))
            dmu = np.zeros(mu.shape + (s,))
            if at.size:
                _, dtau = c.torque.torques(xs[at], Zs[at], controls[at], _blocks(phi[at], m),
                                           rates[at], _blocks(dphi[at], m))
                dmu[at] = -dtau / bound[at][:, :, None]
        out.append(("torque", mu, dmu))
    return out


def _blocks(phi: np.ndarray, m: int) -> np.ndarray:
    """∂u/∂λ (K, m, s) of u = P λ with the basis values phi (K, nb): phi in block j of row j."""
    K, nb = phi.shape
    out = np.zeros((K, m, m, nb))
    for j in range(m):
        out[:, j, j, :] = phi
    return out.reshape(K, m, m * nb)


def evaluate_constraints(constraints: Constraints, problem, lam: np.ndarray, xs: np.ndarray,
                         Zs: np.ndarray | None, *, rows: bool = False) -> ConstraintValues:
    """The margins, V and (with ``Zs``) ∂V/∂λ of (P) at the K samples xs (K, n) of a sweep at
    λ on [0, T] (uniform, both ends included). With ``rows`` (and ``Zs``) also V's residuals
    r = √w_k max(0, 2δ − μ)/ν, V = Σ r², and their Jacobian ∂r/∂λ (for a Gauss–Newton step)."""
    c = constraints
    K, T = xs.shape[0], problem.T
    w = trapezoid_weights(K, T) / T
    s = lam.size
    gradient = np.zeros(s) if Zs is not None else None
    penalty = 0.0
    res, jac = [], []  # V's residual rows and their Jacobians (``rows``)
    found = {kind: np.zeros((K, 0)) for kind in KIND_NAMES}
    # gradients only where a row is short of its aim (the rest add nothing to ∂V/∂λ)
    active = c.clearance + 2.0 * c.safety("distance")
    for kind, mu, dmu in margins(c, problem, lam, xs, Zs, active=active, sparse=True):
        found[kind] = mu
        unit = c.distance_unit if kind == "distance" else 1.0
        short = np.maximum(0.0, 2.0 * c.safety(kind) - mu) / unit
        penalty += float(w @ np.sum(short**2, axis=1))
        if dmu is None or not np.any(short > 0):
            continue
        gradient += np.einsum("kp,kps->s", -2.0 * w[:, None] * short / unit, dmu)
        if rows:
            k, q = np.nonzero(short > 0)
            res.append(np.sqrt(w[k]) * short[k, q])
            jac.append(-(np.sqrt(w[k]) / unit)[:, None] * dmu[k, q, :])
    residual = residual_jacobian = None
    if rows and gradient is not None:
        residual = np.concatenate(res) if res else np.zeros(0)
        residual_jacobian = np.concatenate(jac) if jac else np.zeros((0, s))
    return ConstraintValues(t=np.linspace(0.0, T, K), state=found["state"],
                            inputs=found["input"], distance=found["distance"],
                            penalty=penalty, gradient=gradient, constraints=c,
                            residual=residual, residual_jacobian=residual_jacobian,
                            torque=found["torque"])


def margin_rows(constraints: Constraints, problem, lam: np.ndarray, xs: np.ndarray,
                Zs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every row at every sample as an inequality g(λ) ≥ 0 for an optimizer: g = (μ − δ)/ν,
    each row's margin kept at its δ (as an accepted plan keeps it), and ∂g/∂λ (rows, s).
    A pair beyond the distance band gives the band's constant value and a zero gradient."""
    c = constraints
    values, grads = [], []
    for kind, mu, dmu in margins(c, problem, lam, xs, Zs):
        unit = c.distance_unit if kind == "distance" else 1.0
        values.append(((mu - c.safety(kind)) / unit).ravel())
        grads.append((dmu / unit).reshape(-1, lam.size))
    return np.concatenate(values), np.concatenate(grads)

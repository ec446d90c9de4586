"""Physical parameters of the SRC free-floating space robot and the constants derived from them.

The robot (Tchoń & Ratajczak, Sec. IV, Fig. 2) is a planar satellite base of mass ``M`` and
moment of inertia ``I`` carrying a 2-link arm. Link *i* has mass ``m_i``, length ``l_i`` and its
centre of mass at distance ``d_i`` from its proximal joint. Joint θ1 sits at the base's centre of
mass, as in Lagrangian (14).

The paper models each link as a point mass (docs/conventions.md §4); link inertias ``I1``, ``I2``
about the links' centres of mass generalise the model exactly by ``B → B + I1``, ``C → C + I2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True, kw_only=True)
class SRCParameters:
    """Masses [kg], lengths [m], inertias [kg m²] of the SRC robot (the paper's by default)."""

    m1: float = 4.5  # mass of link 1
    m2: float = 1.5  # mass of link 2
    l1: float = 0.619  # length of link 1
    l2: float = 0.6  # length of link 2
    d1: float = 0.313  # joint θ1 → centre of mass of link 1, in [0, l1]
    d2: float = 0.287  # joint θ2 → centre of mass of link 2, in [0, l2]
    M: float = 12.9  # mass of the base
    I: float = 0.208  # moment of inertia of the base about its centre of mass
    I1: float = 0.0  # inertia of link 1 about its centre of mass (0: point mass, the paper)
    I2: float = 0.0  # inertia of link 2 about its centre of mass (0: point mass, the paper)

    # Barycentric constants of Lagrangian (15), derived once on construction.
    A: float = field(init=False, repr=False)
    B: float = field(init=False, repr=False)
    C: float = field(init=False, repr=False)
    D: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2", "M", "I"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"SRCParameters: {name} must be a positive finite number, got {value!r}")
        for name in ("I1", "I2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(
                    f"SRCParameters: {name} must be a finite number >= 0, got {value!r}")
        for d, l in (("d1", "l1"), ("d2", "l2")):
            dv, lv = getattr(self, d), getattr(self, l)
            if not (math.isfinite(dv) and 0 <= dv <= lv):
                raise ValueError(
                    f"SRCParameters: {d} must lie in [0, {l}] = [0, {lv}], got {dv!r}")
        m1, m2, l1, d1, d2, M = self.m1, self.m2, self.l1, self.d1, self.d2, self.M
        total = M + m1 + m2
        # (15): A = M + m12, B, C, D as in the paper; link inertias per docs/conventions.md §4.
        object.__setattr__(self, "A", total)
        object.__setattr__(
            self, "B", (m1 * m2 * (l1 - d1) ** 2 + M * (m1 * d1**2 + m2 * l1**2)) / total + self.I1
        )
        object.__setattr__(self, "C", (M + m1) * m2 * d2**2 / total + self.I2)
        object.__setattr__(self, "D", (m1 * m2 * (l1 - d1) * d2 + M * m2 * l1 * d2) / total)

    @property
    def reach(self) -> tuple[float, float]:
        """Radii (inner, outer) of the annulus the end effector can reach in the base frame."""
        return abs(self.l1 - self.l2), self.l1 + self.l2

    def to_dict(self) -> dict[str, float]:
        return {
            name: getattr(self, name)
            for name in ("m1", "m2", "l1", "l2", "d1", "d2", "M", "I", "I1", "I2")
        }

"""GLJMPA: the General Lagrangian Jacobian Motion Planning Algorithm (Tchoń & Ratajczak).

The core of gljmpa, for any control-affine system x' = f(x) + g(x) u, y = k(x): pure numerics
(numpy, scipy, numba), no plotting, physics engine or cluster. A system and a planning problem
are plain descriptions; :func:`plan` (the iteration (13)) and :func:`plan_flow` (the limit of
the flow (12)) solve them and return a :class:`PlanResult`; :mod:`gljmpa.planner.optimal` finds
the shortest trajectory in the same control space.

Notation (shapes; the paper's symbols ↔ names in code)::

    n, m, r    dimensions of the state x, the control u, the output y
    nb         basis functions per input (p + 1);  s = m · nb coefficients
    λ : (s,)   input-major: λ[i·nb + k] multiplies basis function k in control u_i
    P(t)       blockdiag(P_b(t), …) : (m, s), u = P(t) λ, eq. (11)
    Z : (n, s) sensitivity ∂x/∂λ;  W : (s, s) the weight matrix W_λ;  J = C(T) Z(T) : (r, s)
    e : (r,)   e = k(x(T)) − y_d;  Q : (n, n), S : (n, m), R : (m, m) the weights of (8)
    sampled trajectories are time-major: x : (N, n), u : (N, m), y : (N, r)
"""

import lazy_loader

# imports on first use (the names are in __init__.pyi): importing one module of the package
# does not load the others
__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)

"""The optimal trajectory in GLJMPA's control space: direct optimisation over λ.

GLJMPA (13) returns *a* solution of k(x_λ(T)) = y_d, and which one depends on the Jacobian
inverse. To compare, this module finds the best solution an optimiser can find in the same
control space u = P(t) λ: for a :class:`~gljmpa.planner.problem.PlanningProblem` it solves

    minimise  J(λ)   over λ ∈ R^s   subject to   e(λ) = k(x_λ(T)) − y_d = 0

with one of the objectives

    "length"   ℓ_ε(λ) = ∫ √(‖x'‖² + ε²) dt     the trajectory length ∫‖x'‖ dt, smoothed
    "energy"   E(λ)   = ∫ ‖u‖² dt = λᵀ G λ     the control energy
    "kinetic"  K(λ)   = ∫ ‖x'‖² dt             the state's 'kinetic energy'

by SLSQP (default) or trust-constr, with exact gradients: ∂ℓ_ε/∂λ and ∂K/∂λ come from the
sweep (:func:`~gljmpa.planner.sweep.run_sweep`, derivatives of the discrete sweep), ∂E/∂λ = 2 G λ,
and the constraint Jacobian is ∂e/∂λ = C(x(T)) Z(T) (eq. (5)). One sweep per point serves the
objective, the constraint and both gradients. With the problem's inequality constraints
(``problem.constraints``: joint ranges, rates, clearance) every row's margin at every sample of
that sweep is also kept at its δ, g(λ) ≥ 0 (:mod:`gljmpa.planner.optimal.objective`), and a
converged start is checked on the planner's fine grid: the shortest *admissible* plan, the same
set GLJMPA's constrained plans are accepted on.

Notation (shapes)::

    n, m, r     state, control, output dimensions;  nb basis functions per input
    s = m · nb  number of coefficients, λ : (s,), input-major as in planner.basis
    e : (r,)    end-point error k(x(T)) − y_d;  ∂e/∂λ = C(x(T)) Z(T) : (r, s)
    G : (s, s)  Gram matrix blockdiag(∫ P_bᵀ P_b dt, …) (m blocks) — ∫‖u‖² dt = λᵀ G λ
    ε ≥ 0       smoothing of the length

**Smoothing.** ‖x'‖ is not differentiable where x' = 0, so the optimiser minimises
ℓ_ε = ∫ √(‖x'‖² + ε²) dt, and the *true* length ∫‖x'‖ dt is reported. Since
‖x'‖ ≤ √(‖x'‖² + ε²) ≤ ‖x'‖ + ε, the true length at a minimiser of ℓ_ε exceeds the smallest
true length (near it) by at most ε T, and by at most ε² T / (2 v) when the speed stays above v
(√(v² + ε²) − v ≤ ε²/(2v)): ~1e-8 relative with the default. The default is
ε = 1e-4 · v̄, v̄ = ℓ(λ0)/T the mean speed at the problem's λ0 (v̄ = 1 if ℓ(λ0) = 0).

**Starts.** Each start is optimised independently: the problem's λ0, every λ in ``starts``
(e.g. GLJMPA solutions), every λ in ``branch_starts`` (warm starts aimed at a branch), then
``random_starts`` random λ from ``np.random.default_rng(seed)``: λ = √(E/s) L⁻ᵀ ξ with
ξ ~ N(0, I_s) and G = L Lᵀ, so that the expected control energy E[∫‖u‖² dt] is E, spread
equally over the basis functions (independent of the basis' scaling). E is drawn per start
log-uniformly between the smallest and the largest non-zero control energy λᵀ G λ among the
given starts (λ0, ``starts``, ``branch_starts``): random starts span the scales of the given
ones. ``random_scale``, an RMS control σ_u, fixes E = σ_u² m T instead; E = m T (unit RMS
control) when every given start is zero.

A start *fails* — it is counted, not used as a minimum — when the optimiser does not report
success, when ‖e‖₂ at its end exceeds ``constraint_tol``, when a sweep is not finite, or when the
sweep's step count cannot be verified accurate at its end.

**Step count.** N is chosen per start by step doubling (:func:`gljmpa.planner.steps.choose_steps`,
target ``sweep_tol``) and re-verified at the optimum (N against 2N: the end values of
:func:`gljmpa.planner.steps.richardson_error` and the objective, relative, with the length's slack);
when the estimate exceeds 10 × ``sweep_tol``, N is refined and the optimisation resumed from
there. Reported values come from the 2N-step sweep.

**Branches.** Which inverse-kinematics branch x(T) lies in decides much of the length. The
converged minima are grouped by ``branch_of(x(T))`` (one branch ``"all"`` without it): the
branch a start *ended* in, not the one it aimed at (``branch_starts``, ``aims``), which every
start records beside it; a start aimed at B that ends elsewhere is never B's best, and a branch
aimed at that no converged start ended in is ``unreached``. Within
a branch, two minima are the same local minimum when their values agree to ``same_value_rtol``
(1e-6) relative and their λ to ``same_lambda_rtol`` (1e-4) relative, ‖λ_a − λ_b‖₂ ≤
1e-4 · max(‖λ_a‖₂, ‖λ_b‖₂); minima are compared with the representatives of the clusters found
so far, in order of increasing value. Note that the true length does not change under a
re-timing of the same path, so for driftless systems λ along such directions is determined
only through ε, and "distinct" minima may be the same path.
"""

import lazy_loader

# imports on first use (the names are in __init__.pyi): importing one module of the package
# does not load the others
__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)

"""The small problem protocol the continuation sees (pacopy-like; no matrices).

A continuation problem is a residual f(z, lam; A) = 0 in the state z (size n) and the
parameter lam, for a given active set A of linear inequality constraints
g_i(z, lam) >= 0 with multipliers pi_i >= 0 (complementarity g_i pi_i = 0).

The state has a FIXED size whatever the active set: the multipliers of all inequality
constraints are part of z, and the problem writes, for constraint i,

    g_i(z, lam) = 0   if i is active,      pi_i = 0   if i is inactive,

so the pseudo-arclength tangent is defined on both sides of an active-set change (the
"corner" of SI sec. C), and each activation changes the sign of det Df (which is why
the continuation orients tangents across corners by the chord, not by the determinant).

Methods
-------
residual(z, lam, active) -> (n,)
    f(z, lam; A).  ``active`` is a boolean array of length m (or None if m = 0).
jacobian_solve(z, lam, active, rhs) -> (n,) or (n, k)
    Solve Df(z, lam; A) x = rhs for one or several right-hand sides. Raise
    :class:`StepFailure` (or return non-finite values) when it cannot.
dres_dparam(z, lam, active) -> (n,)
    df/dlam at fixed z.
inner(a, b) -> float
    Inner product on the state space used for arclength and norms.
norm2_r(f) -> float   [optional]
    Squared norm of a residual for the convergence test (default inner(f, f)); give
    it when ``inner`` weighs only part of the state.
solve_recent(z, lam, active, rhs) -> (n,) or (n, k) or None   [optional]
    Solve with the last factorized Jacobian, made at another state, if there is one
    for ``active``; None otherwise. Lets the corrector take chord (modified Newton)
    steps (:class:`solver.continuation.Corrector`, ``chord=True``), which it keeps only
    while they contract the residual.
constraint_values(z, lam) -> (gap (m,), multiplier (m,))   [optional]
    The inequality gaps g_i and multipliers pi_i, both to be >= 0. Both are affine in
    (z, lam) (linear inequality constraints, SI sec. C). Omit for problems without
    inequalities.
constraint_value(z, lam, i) -> (gap, multiplier)   [optional]
    Row i of ``constraint_values`` alone (a corner's switch equation evaluates one).
stability_index(z, lam, active) -> int   [optional]
    The constrained stability index of the state (-1: undecided); the fold search
    requires it to change by one across a fold, and the continuation asks for a
    point's index while the point's factorization is current.
index_upper_bound(z, lam, active, index) -> (int, int)   [optional]
    The index with the weakly active rows released and their number; asked for
    with ``stability_index`` (a problem may keep both answers for its record).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


class StepFailure(RuntimeError):
    """A problem cannot evaluate or solve at the requested (z, lam): the continuation
    shrinks the step and retries (pacopy's convention)."""


@runtime_checkable
class ContinuationProblem(Protocol):
    """See the module docstring for the meaning of each method."""

    def residual(
        self, z: np.ndarray, lam: float, active: np.ndarray | None
    ) -> np.ndarray: ...

    def jacobian_solve(
        self,
        z: np.ndarray,
        lam: float,
        active: np.ndarray | None,
        rhs: np.ndarray,
    ) -> np.ndarray: ...

    def dres_dparam(
        self, z: np.ndarray, lam: float, active: np.ndarray | None
    ) -> np.ndarray: ...

    def inner(self, a: np.ndarray, b: np.ndarray) -> float: ...


def has_constraints(problem: object) -> bool:
    """Whether ``problem`` declares inequality constraints (``constraint_values``)."""
    return callable(getattr(problem, "constraint_values", None))

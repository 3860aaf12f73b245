"""Damped Newton on the KKT system of an equality- and inequality-constrained
stationarity problem, with an active set for the inequalities.

We seek z and multipliers λ (equalities, free sign) and μ ≥ 0 (inequalities) with

    ∇E(z) + Cₑᵀ λ + C_Aᵀ μ_A = 0,   Cₑ z = dₑ,   C_A z = d_A,
    C_I z ≤ d_I,   μ_A ≥ 0,        (A = active set, I = the rest),

where E is the problem's Lagrangian in the state z (for the mixed FE problem z holds
the pressure too, so the stationary point is a saddle, not a minimum). For a fixed
working set A, each Newton step solves the symmetric indefinite KKT system

    [ H   Cᵀ ] [ δz   ]   [ −∇E(z)  ]
    [ C   0  ] [ ν⁺   ] = [ d − C z ],      C = [Cₑ; C_A],

by a sparse symmetric-indefinite factorization (:mod:`solver.linsolve`), with ν⁺
the new multipliers. Merit function: φ = ½‖r‖² of the KKT
residual r(z, ν) = [∇E + Cᵀν; C z − d]. The Newton direction of (z, ν) satisfies
dφ/dα = −2φ < 0 at α = 0 whatever the inertia of H, so unlike the energy it is a
valid merit function for the saddle-point (pressure) problem. The step is backtracked
(Armijo, halving) until φ decreases enough.

When the working-set problem has converged, the active set is updated: inequality
rows violated by more than ``feas_tol`` are added, active rows whose multiplier is
below ``−mu_tol`` are dropped (all of them, or the ``max_changes`` largest). A KKT
point of the full problem is reached when nothing changes. If a working set recurs
(the iterates are KKT points of the subproblems, so they stay bounded) the method is
cycling: it stops with status "cycling" and reports the recurring sets, rather than
looping or returning a state that looks converged.

Statuses: "converged", "maxit", "line_search_failed", "diverged", "singular",
"cycling". Only "converged" has ``success`` True.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from solver.contact import LinearEqualities, LinearInequalities
from solver.errors import SolverInputError
from solver.linsolve import (
    FactorizationError,
    SymmetricFactorization,
    make_factorization,
)

__all__ = ["KKTProblem", "NewtonResult", "solve_kkt"]


class KKTProblem(Protocol):
    """What solve_kkt needs: the Lagrangian's gradient and symmetric Hessian."""

    def gradient(self, z: np.ndarray) -> np.ndarray: ...

    def hessian(self, z: np.ndarray) -> sp.spmatrix: ...


@dataclass
class NewtonResult:
    """Outcome of solve_kkt.

    Attributes
    ----------
    z : last iterate (the solution only if ``success``).
    multipliers : (m_ineq,) inequality multipliers μ (zero off the active set).
    eq_multipliers : (m_eq,) equality multipliers λ.
    active : sorted indices of the active inequality rows.
    status, message : see the module docstring.
    iterations : total Newton steps.
    residual_history : ‖r‖_∞ of the KKT residual before every step and at the end.
    step_history : accepted step lengths α.
    active_history : the working sets visited, in order (tuples of row indices).
    """

    z: np.ndarray
    multipliers: np.ndarray
    eq_multipliers: np.ndarray
    active: np.ndarray
    status: str
    message: str
    iterations: int
    residual_history: list[float] = field(default_factory=list)
    step_history: list[float] = field(default_factory=list)
    active_history: list[tuple[int, ...]] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status == "converged"

    @property
    def residual(self) -> float:
        return self.residual_history[-1] if self.residual_history else np.inf


def _kkt_matrix(H: sp.spmatrix, C: sp.csr_matrix) -> sp.csc_matrix:
    m = C.shape[0]
    return sp.bmat([[H, C.T], [C, sp.csr_matrix((m, m))]], format="csc")


def _multiplier_estimate(g: np.ndarray, C: sp.csr_matrix) -> np.ndarray:
    """Least-squares ν minimizing ‖g + Cᵀν‖ (the start of a working-set solve)."""
    if C.shape[0] == 0:
        return np.zeros(0)
    n = C.shape[1]
    K = _kkt_matrix(sp.identity(n, format="csr"), C)
    try:
        sol = spla.splu(K).solve(np.r_[-g, np.zeros(C.shape[0])])
    except RuntimeError:
        sol = spla.lsqr(K, np.r_[-g, np.zeros(C.shape[0])])[0]
    return sol[n:]


def _perturbed(fact) -> bool:
    """Whether the last factorization had to perturb a pivot."""
    inn = fact.inertia()
    return not inn.decided and "perturbed" in inn.reason


def _kkt_solve(fact, K: sp.csc_matrix, rhs: np.ndarray, key: tuple) -> np.ndarray:
    """K x = rhs by ``fact`` (analysis reused per ``key``). A symmetric-indefinite
    factorization that had to perturb pivots (a singular or nearly singular KKT
    matrix, e.g. dependent constraints) or whose solution fails the residual check
    is replaced by SuperLU with partial pivoting, which reports exact singularity."""
    Kr = K.tocsr()
    Kr.sort_indices()
    key = (key, Kr.shape, hash(Kr.indptr.tobytes()), hash(Kr.indices.tobytes()))
    fact.factor(Kr, pattern_key=key)
    if _perturbed(fact):
        # a stale analysis (matching from other values) or a singular matrix: a
        # fresh analysis decides which
        fact.factor(Kr, pattern_key=None)
        if _perturbed(fact):
            return spla.splu(K).solve(rhs)  # raises for an exactly singular matrix
    x = fact.solve(rhs)
    res = np.abs(Kr @ x - rhs).max()
    scale = abs(Kr).max() * np.abs(x).max() + np.abs(rhs).max()
    if np.isfinite(res) and res <= 1e-10 * scale:
        return x
    return spla.splu(K).solve(rhs)


def _violated(
    ineq: LinearInequalities, z: np.ndarray, param: float, W: list, feas_tol: float
) -> np.ndarray:
    """Inactive rows violated by more than feas_tol."""
    if ineq.m == 0:
        return np.zeros(0, dtype=np.int64)
    v = ineq.residual(z, param)
    v[W] = -np.inf
    return np.flatnonzero(v > feas_tol)


def solve_kkt(
    problem: KKTProblem,
    z0: np.ndarray,
    *,
    eq: LinearEqualities | None = None,
    ineq: LinearInequalities | None = None,
    param: float = 0.0,
    active0: Sequence[int] | None = None,
    tol: float = 1e-10,
    maxit: int = 50,
    line_search: bool = True,
    max_changes: int | None = None,
    feas_tol: float | None = None,
    mu_tol: float | None = None,
    alpha_min: float = 2.0**-30,
    alpha_stall: float = 1e-2,
    max_step: float | None = None,
    step_dofs: np.ndarray | slice | None = None,
    callback: Callable[[int, float, float], None] | None = None,
    linear_solver: str | SymmetricFactorization | None = None,
) -> NewtonResult:
    """Solve the constrained stationarity problem by damped active-set Newton.

    Parameters
    ----------
    problem : object with ``gradient(z) -> (n,)`` and ``hessian(z) -> sparse (n, n)``
        (symmetric) of the Lagrangian E(z).
    z0 : (n,) starting state.
    eq : equality rows (Dirichlet, symmetry, imposed folds), enforced with
        multipliers; their right-hand side is evaluated at ``param``.
    ineq : inequality rows ``rows @ z <= rhs(param)``.
    param : load parameter of the right-hand sides (e.g. the plate gap Δ).
    active0 : initial working set (indices of ``ineq`` rows).
    tol : convergence threshold on ‖r‖_∞ of the KKT residual (absolute).
    maxit : maximum total number of Newton steps.
    line_search : backtrack on ½‖r‖² (False: full Newton steps, for comparison).
    max_changes : at most this many active-set changes per update (drops first,
        most negative multiplier first; then adds, most violated first); None = all.
    feas_tol : violation above which an inactive row is added (default 100·tol,
        at least 1e-12).
    mu_tol : a multiplier below −mu_tol is dropped (default 100·tol).
    alpha_min : smallest step length tried before reporting "line_search_failed".
    alpha_stall : an accepted step shorter than this, while inactive rows are
        violated, triggers an active-set update before the working-set problem has
        converged (also done when the line search fails); the KKT point is still
        only accepted once the working-set problem converges with nothing to change.
    max_step : if given, Newton steps with ‖δz‖_∞ > max_step are scaled down to it
        before the line search (a trust-region-like cap: far from the solution the
        residual norm alone can be a poor guide, and in FE problems a large step
        inverts elements).
    step_dofs : the entries of δz that ``max_step`` measures (e.g. the displacement
        dofs ``slice(0, n_u)``: a pressure step is not a length); default all.
    callback : called as ``callback(iteration, residual, alpha)`` after each step.
    linear_solver : backend name of :mod:`solver.linsolve` for the symmetric KKT
        systems (default :func:`solver.linsolve.default_backend`), or a
        factorization object to keep across calls on the same problem; the symbolic
        analysis is reused while the working set is unchanged.

    Returns
    -------
    NewtonResult ; check ``result.success`` — a failed solve says why in
    ``status``/``message`` and is never labelled converged.
    """
    z = np.array(z0, dtype=float).reshape(-1)
    n = z.size
    fact = (
        make_factorization(linear_solver)
        if linear_solver is None or isinstance(linear_solver, str)
        else linear_solver
    )
    if not np.all(np.isfinite(z)):
        raise SolverInputError("solve_kkt: z0 contains non-finite values.")
    eq = LinearEqualities.empty(n) if eq is None else eq
    ineq = LinearInequalities.empty(n) if ineq is None else ineq
    for name, c in (("eq", eq), ("ineq", ineq)):
        if c.n != n:
            raise SolverInputError(
                f"solve_kkt: {name} constraints act on {c.n} unknowns, z0 has {n}."
            )
    if tol <= 0 or maxit < 1:
        raise SolverInputError(
            f"solve_kkt: need tol > 0 and maxit >= 1, got tol={tol}, maxit={maxit}."
        )
    feas_tol = max(100 * tol, 1e-12) if feas_tol is None else feas_tol
    mu_tol = 100 * tol if mu_tol is None else mu_tol
    W = sorted({int(i) for i in (active0 if active0 is not None else [])})
    if W and (W[0] < 0 or W[-1] >= ineq.m):
        raise SolverInputError(
            f"solve_kkt: active0 indices must lie in [0, {ineq.m}), got "
            f"{W[0]}..{W[-1]}."
        )
    d_eq = eq.rhs_at(param)
    d_in = ineq.rhs_at(param)
    m_eq = eq.m

    z_scale = float(np.abs(z).max()) if n else 0.0
    history: list[float] = []
    steps: list[float] = []
    sets: list[tuple[int, ...]] = [tuple(W)]
    it = 0

    def finish(status: str, message: str, nu: np.ndarray) -> NewtonResult:
        mu = np.zeros(ineq.m)
        mu[W] = nu[m_eq:]
        return NewtonResult(
            z=z,
            multipliers=mu,
            eq_multipliers=nu[:m_eq].copy(),
            active=np.asarray(W, dtype=np.int64),
            status=status,
            message=message,
            iterations=it,
            residual_history=history,
            step_history=steps,
            active_history=sets,
        )

    while True:
        C = sp.vstack([eq.rows, ineq.rows[W]]).tocsr()
        d = np.r_[d_eq, d_in[W]]
        g = np.asarray(problem.gradient(z), dtype=float)
        if g.shape != (n,):
            raise SolverInputError(
                f"solve_kkt: problem.gradient returned shape {g.shape}, "
                f"expected ({n},)."
            )
        nu = _multiplier_estimate(g, C)

        def resid(zz, nn, gg, C=C, d=d):
            return np.r_[gg + C.T @ nn, C @ zz - d]

        r = resid(z, nu, g)
        phi = 0.5 * float(np.einsum("i,i->", r, r))  # not BLAS: see strip.inner
        res_inf = float(np.abs(r).max()) if r.size else 0.0
        r0 = res_inf
        history.append(res_inf)
        # Newton on the current working set.
        while res_inf > tol:
            if it >= maxit:
                return finish(
                    "maxit",
                    f"no convergence in {maxit} Newton steps: KKT residual "
                    f"{res_inf:.3e} > tol {tol:.1e} (active set of {len(W)} rows).",
                    nu,
                )
            H = problem.hessian(z)
            if H.shape != (n, n):
                raise SolverInputError(
                    f"solve_kkt: problem.hessian returned shape {H.shape}, "
                    f"expected ({n}, {n})."
                )
            K = _kkt_matrix(sp.csr_matrix(H), C)
            try:
                sol = _kkt_solve(fact, K, np.r_[-g, d - C @ z], tuple(W))
            except (RuntimeError, FactorizationError) as exc:
                return finish(
                    "singular",
                    f"KKT matrix singular at Newton step {it} ({exc}); the "
                    f"constraints may be dependent or the Hessian degenerate on "
                    f"their null space.",
                    nu,
                )
            if not np.all(np.isfinite(sol)):
                return finish("singular", f"non-finite Newton step at step {it}.", nu)
            dz, dnu = sol[:n], sol[n:] - nu
            alpha = 1.0
            stalled = False
            if max_step is not None:
                sel = dz if step_dofs is None else dz[step_dofs]
                big = float(np.abs(sel).max()) if sel.size else 0.0
                if big > max_step:
                    alpha = max_step / big
            while True:
                z_t = z + alpha * dz
                nu_t = nu + alpha * dnu
                g_t = np.asarray(problem.gradient(z_t), dtype=float)
                r_t = resid(z_t, nu_t, g_t)
                phi_t = 0.5 * float(np.einsum("i,i->", r_t, r_t))
                ok = np.isfinite(phi_t) and phi_t <= (1 - 2e-4 * alpha) * phi
                if not line_search and not np.isfinite(phi_t):
                    ok = False
                if ok or not line_search:
                    break
                alpha *= 0.5
                if alpha < alpha_min and _violated(ineq, z, param, W, feas_tol).size:
                    stalled = True
                    break
                if alpha < alpha_min:
                    return finish(
                        "line_search_failed",
                        f"line search failed at Newton step {it}: no step length "
                        f">= {alpha_min:.1e} decreases the KKT residual "
                        f"{res_inf:.3e} (a stationary point of the residual norm "
                        f"that is not a solution, or an inconsistent Hessian).",
                        nu,
                    )
            if stalled:
                break
            it += 1
            z, nu, g, r, phi = z_t, nu_t, g_t, r_t, phi_t
            res_inf = float(np.abs(r).max()) if r.size else 0.0
            history.append(res_inf)
            steps.append(alpha)
            if callback is not None:
                callback(it, res_inf, alpha)
            z_big = float(np.abs(z).max()) > 1e10 * max(1.0, z_scale)
            if not np.isfinite(res_inf) or res_inf > 1e12 * max(r0, 1.0) or z_big:
                if (
                    np.all(np.isfinite(z))
                    and _violated(ineq, z, param, W, feas_tol).size
                ):
                    break  # running off through inactive constraints: add them
                return finish(
                    "diverged",
                    f"Newton diverged at step {it}: KKT residual {res_inf:.3e} from "
                    f"{r0:.3e}, max |z| {np.abs(z).max():.3e} from {z_scale:.3e}"
                    + ("" if line_search else " (no line search)")
                    + ".",
                    nu,
                )
            # Tiny accepted steps while inactive rows are violated: the working
            # set is wrong (e.g. a contact zone that should zip further), so
            # update it now instead of grinding the line search down.
            if alpha < alpha_stall and _violated(ineq, z, param, W, feas_tol).size:
                break
        # Working-set problem solved (or stalled on a wrong working set): update
        # the active set.
        mu_W = nu[m_eq:]
        # Multipliers of an unconverged (stalled) iterate are not trusted: add only.
        drop = [
            (mu_W[j], W[j])
            for j in range(len(W))
            if mu_W[j] < -mu_tol and res_inf <= tol
        ]
        viol = ineq.residual(z, param)
        inactive = np.setdiff1d(np.arange(ineq.m), W)
        add = [(-viol[i], int(i)) for i in inactive if viol[i] > feas_tol]
        drop.sort()
        add.sort()
        changes = [("drop", i) for _, i in drop] + [("add", i) for _, i in add]
        if max_changes is not None:
            changes = changes[:max_changes]
        if not changes and res_inf > tol:
            return finish(
                "line_search_failed",
                f"Newton stalled at step {it} (KKT residual {res_inf:.3e}) and the "
                f"active set has nothing to change.",
                nu,
            )
        if not changes:
            return finish(
                "converged",
                f"converged in {it} Newton steps, KKT residual {res_inf:.3e}, "
                f"{len(W)} active inequality rows.",
                nu,
            )
        Wset = set(W)
        for kind, i in changes:
            if kind == "drop":
                Wset.discard(i)
            else:
                Wset.add(i)
        W_new = tuple(sorted(Wset))
        if W_new in sets:
            first = sets.index(W_new)
            loop = sets[first:]
            W_prev = W
            W = list(W_new)
            mu = np.zeros(ineq.m)
            mu[W_prev] = mu_W
            res = NewtonResult(
                z=z,
                multipliers=mu,
                eq_multipliers=nu[:m_eq].copy(),
                active=np.asarray(W_prev, dtype=np.int64),
                status="cycling",
                message=(
                    f"active set cycling after {it} Newton steps: the working sets "
                    f"{[list(s) for s in loop]} recur (iterates stay bounded: each "
                    f"is a KKT point of its working set); nudge the state or the "
                    f"load, or limit max_changes."
                ),
                iterations=it,
                residual_history=history,
                step_history=steps,
                active_history=sets + [W_new],
            )
            return res
        W = list(W_new)
        sets.append(W_new)

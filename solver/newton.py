"""The one fixed-parameter Newton solver of the project (:func:`newton`, one result
type :class:`NewtonResult`), and its method for constrained stationarity problems
(:class:`KKT`): damped Newton on the KKT system with an active set for the
inequalities. The other methods: :class:`solver.dirichlet.Dirichlet` (prescribed
dofs only: the exact-solution checks) and :class:`solver.continuation.FixedParameter`
(the continuation protocol: strip, beam, skinned half-space, the gradient flows).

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

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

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

__all__ = ["KKT", "KKTProblem", "NewtonMethod", "NewtonResult", "newton"]


@dataclass
class NewtonResult:
    """Outcome of a fixed-parameter Newton solve (:func:`newton`, whatever its
    method) and of one continuation corrector.

    Attributes
    ----------
    z : last iterate (the solution only if ``success``).
    status, message : "converged" or why not (the method's statuses: see its
        docstring); only "converged" has ``success`` True.
    iterations : Newton steps taken.
    residual_history : the method's residual norm before every step and at the end.
    lam : the parameter of the solution (the load of the right-hand sides, or the
        continuation parameter, which the corrector moves).
    active : the active inequality constraints as one flag per constraint (None:
        the problem has none).
    multipliers, eq_multipliers : inequality multipliers (zero off the active set)
        and equality multipliers, where the method carries them (KKT), else None.
    step_history : accepted step lengths (line-search methods).
    active_history : the working sets visited, in order (tuples of row indices; KKT).
    contraction : |dw_2|/|dw_1| of the corrector's first two steps (0 when fewer),
        NaN when not converged or not measured.
    nudged, active_changes, cycle_sets : the corrector's nudge, number of active-set
        changes, and the cycling sets met (a failed corrector).
    tangent : the curve's tangent at z, set by continuation when it accepts a step.
    """

    z: np.ndarray
    status: str
    message: str
    iterations: int
    residual_history: list[float] = field(default_factory=list)
    lam: float = 0.0
    active: np.ndarray | None = None
    multipliers: np.ndarray | None = None
    eq_multipliers: np.ndarray | None = None
    step_history: list[float] = field(default_factory=list)
    active_history: list[tuple[int, ...]] = field(default_factory=list)
    contraction: float = math.nan
    nudged: bool = False
    active_changes: int = 0
    cycle_sets: list[np.ndarray] = field(default_factory=list)
    tangent: tuple[np.ndarray, float] | None = None

    @property
    def success(self) -> bool:
        return self.status == "converged"

    @property
    def residual(self) -> float:
        return self.residual_history[-1] if self.residual_history else np.inf


class NewtonMethod(Protocol):
    """The problem-specific part of a fixed-parameter Newton solve: how the residual,
    the step and the constraints are formed (:class:`KKT`,
    :class:`solver.dirichlet.Dirichlet`,
    :class:`solver.continuation.FixedParameter`)."""

    #: the iteration cap when :func:`newton` is given none
    default_max_iter: int

    def run(
        self, problem: Any, z0: np.ndarray, tol: float, max_iter: int
    ) -> NewtonResult: ...


def newton(
    problem: Any,
    z0: np.ndarray,
    method: NewtonMethod,
    *,
    tol: float = 1e-10,
    max_iter: int | None = None,
) -> NewtonResult:
    """Solve the problem's equations at a fixed parameter by Newton's method from z0.

    ``method`` holds what is specific to the problem (its constraints, its linear
    algebra, its line search): :class:`KKT` (gradient and Hessian of a Lagrangian,
    linear equality and inequality rows with multipliers), :class:`Dirichlet
    <solver.dirichlet.Dirichlet>` (prescribed dofs only) or :class:`FixedParameter
    <solver.continuation.FixedParameter>` (the continuation protocol of
    :mod:`solver.protocol`, its active set updated every step). ``tol`` is the
    method's absolute residual tolerance, ``max_iter`` its cap on Newton steps
    (default: the method's ``default_max_iter``). Never raises for a solve that
    fails (``success`` False, ``message`` says why); raises SolverInputError for
    inputs that do not fit.
    """
    if not (tol > 0):
        raise SolverInputError(f"newton: need tol > 0, got tol={tol!r}")
    n = method.default_max_iter if max_iter is None else int(max_iter)
    if n < 1:
        raise SolverInputError(f"newton: need max_iter >= 1, got {max_iter!r}")
    return method.run(problem, z0, tol, n)


class KKTProblem(Protocol):
    """What :class:`KKT` needs: the Lagrangian's gradient and symmetric Hessian."""

    def gradient(self, z: np.ndarray) -> np.ndarray: ...

    def hessian(self, z: np.ndarray) -> sp.spmatrix: ...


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


@dataclass(frozen=True)
class KKT:
    """The method of :func:`newton` for a constrained stationarity problem: damped
    active-set Newton on the KKT system (module docstring), for a ``problem`` with
    ``gradient(z) -> (n,)`` and ``hessian(z) -> sparse (n, n)`` (symmetric) of the
    Lagrangian E(z). ``tol`` of :func:`newton` is the threshold on ‖r‖_∞ of the KKT
    residual (absolute); statuses "converged", "maxit", "line_search_failed",
    "diverged", "singular", "cycling".

    Attributes
    ----------
    eq : equality rows (Dirichlet, symmetry, imposed folds), enforced with
        multipliers; their right-hand side is evaluated at ``param``.
    ineq : inequality rows ``rows @ z <= rhs(param)``.
    param : load parameter of the right-hand sides (e.g. the plate gap Δ).
    active0 : initial working set (indices of ``ineq`` rows).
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
    """

    default_max_iter: ClassVar[int] = 50

    eq: LinearEqualities | None = None
    ineq: LinearInequalities | None = None
    param: float = 0.0
    active0: Sequence[int] | None = None
    line_search: bool = True
    max_changes: int | None = None
    feas_tol: float | None = None
    mu_tol: float | None = None
    alpha_min: float = 2.0**-30
    alpha_stall: float = 1e-2
    max_step: float | None = None
    step_dofs: np.ndarray | slice | None = None
    callback: Callable[[int, float, float], None] | None = None
    linear_solver: str | SymmetricFactorization | None = None

    def run(
        self, problem: KKTProblem, z0: np.ndarray, tol: float, max_iter: int
    ) -> NewtonResult:
        """The damped active-set Newton solve from z0 (see :func:`newton`)."""
        z = np.array(z0, dtype=float).reshape(-1)
        ls = self.linear_solver
        fact = make_factorization(ls) if ls is None or isinstance(ls, str) else ls
        eq, ineq, W = _checked_inputs(z, self.eq, self.ineq, self.active0)
        opts = _Options(
            tol=tol,
            maxit=max_iter,
            line_search=self.line_search,
            max_changes=self.max_changes,
            feas_tol=max(100 * tol, 1e-12) if self.feas_tol is None else self.feas_tol,
            mu_tol=100 * tol if self.mu_tol is None else self.mu_tol,
            alpha_min=self.alpha_min,
            alpha_stall=self.alpha_stall,
            max_step=self.max_step,
            step_dofs=self.step_dofs,
            callback=self.callback,
        )
        return _ActiveSetNewton(problem, z, eq, ineq, self.param, W, fact, opts).run()


def _checked_inputs(
    z: np.ndarray,
    eq: LinearEqualities | None,
    ineq: LinearInequalities | None,
    active0: Sequence[int] | None,
) -> tuple[LinearEqualities, LinearInequalities, list[int]]:
    """The constraints (empty if None) and the sorted initial working set, after
    checking that they fit z."""
    n = z.size
    if not np.all(np.isfinite(z)):
        raise SolverInputError("newton (KKT): z0 contains non-finite values.")
    eq = LinearEqualities.empty(n) if eq is None else eq
    ineq = LinearInequalities.empty(n) if ineq is None else ineq
    for name, c in (("eq", eq), ("ineq", ineq)):
        if c.n != n:
            raise SolverInputError(
                f"newton (KKT): {name} constraints act on {c.n} unknowns, z0 has {n}."
            )
    W = sorted({int(i) for i in (active0 if active0 is not None else [])})
    if W and (W[0] < 0 or W[-1] >= ineq.m):
        raise SolverInputError(
            f"newton (KKT): active0 indices must lie in [0, {ineq.m}), got "
            f"{W[0]}..{W[-1]}."
        )
    return eq, ineq, W


@dataclass(frozen=True)
class _Options:
    """The iteration controls of one :class:`KKT` solve (defaults resolved)."""

    tol: float
    maxit: int
    line_search: bool
    max_changes: int | None
    feas_tol: float
    mu_tol: float
    alpha_min: float
    alpha_stall: float
    max_step: float | None
    step_dofs: np.ndarray | slice | None
    callback: Callable[[int, float, float], None] | None


@dataclass
class _Iterate:
    """A primal-dual point (z, ν) of the current working set with its gradient g,
    KKT residual r, merit φ = ½‖r‖² and ‖r‖_∞."""

    z: np.ndarray
    nu: np.ndarray
    g: np.ndarray
    r: np.ndarray
    phi: float
    res_inf: float


class _Done(Exception):
    """The solve has its result (raised from any step)."""

    def __init__(self, result: NewtonResult) -> None:
        super().__init__(result.status)
        self.result = result


def _merit(r: np.ndarray) -> float:
    return 0.5 * float(np.einsum("i,i->", r, r))  # not BLAS: see StripProblem.inner


class _ActiveSetNewton:
    """One :class:`KKT` solve: Newton on each working set (assemble, factor,
    step, line search), then the active-set update, until a KKT point, a failure
    or a recurring working set (see the module docstring)."""

    def __init__(
        self,
        problem: KKTProblem,
        z: np.ndarray,
        eq: LinearEqualities,
        ineq: LinearInequalities,
        param: float,
        W: list[int],
        fact: SymmetricFactorization,
        opts: _Options,
    ) -> None:
        self.problem, self.eq, self.ineq, self.param = problem, eq, ineq, param
        self.fact, self.opts = fact, opts
        self.n = z.size
        self.z0 = z
        self.W = W
        self.d_eq = eq.rhs_at(param)
        self.d_in = ineq.rhs_at(param)
        self.m_eq = eq.m
        self.z_scale = float(np.abs(z).max()) if self.n else 0.0
        self.history: list[float] = []
        self.steps: list[float] = []
        self.sets: list[tuple[int, ...]] = [tuple(W)]
        self.it = 0

    def run(self) -> NewtonResult:
        z = self.z0
        try:
            while True:
                x = self._start_working_set(z)
                x = self._newton_on_working_set(x)
                self._update_active_set(x)
                z = x.z
        except _Done as done:
            return done.result

    # ------------------------------------------------------------ outcomes
    def _result(
        self,
        x: _Iterate,
        status: str,
        message: str,
        active_history: list[tuple[int, ...]] | None = None,
    ) -> NewtonResult:
        mu = np.zeros(self.ineq.m)
        mu[self.W] = x.nu[self.m_eq :]
        active = np.zeros(self.ineq.m, dtype=bool)
        active[self.W] = True
        return NewtonResult(
            z=x.z,
            lam=float(self.param),
            multipliers=mu,
            eq_multipliers=x.nu[: self.m_eq].copy(),
            active=active,
            status=status,
            message=message,
            iterations=self.it,
            residual_history=self.history,
            step_history=self.steps,
            active_history=self.sets if active_history is None else active_history,
        )

    def _stop(self, x: _Iterate, status: str, message: str) -> _Done:
        return _Done(self._result(x, status, message))

    # ------------------------------------------------------------ one working set
    def _start_working_set(self, z: np.ndarray) -> _Iterate:
        """The working set's constraint rows C = [C_e; C_W] and right-hand side d,
        the least-squares multipliers at z, and the residual there."""
        self.C = sp.vstack([self.eq.rows, self.ineq.rows[self.W]]).tocsr()
        self.d = np.r_[self.d_eq, self.d_in[self.W]]
        g = self._gradient(z)
        nu = _multiplier_estimate(g, self.C)
        x = self._iterate(z, nu, g)
        self.r0 = x.res_inf
        self.history.append(x.res_inf)
        return x

    def _gradient(self, z: np.ndarray) -> np.ndarray:
        g = np.asarray(self.problem.gradient(z), dtype=float)
        if g.shape != (self.n,):
            raise SolverInputError(
                f"newton (KKT): problem.gradient returned shape {g.shape}, "
                f"expected ({self.n},)."
            )
        return g

    def _iterate(self, z: np.ndarray, nu: np.ndarray, g: np.ndarray) -> _Iterate:
        r = np.r_[g + self.C.T @ nu, self.C @ z - self.d]
        res_inf = float(np.abs(r).max()) if r.size else 0.0
        return _Iterate(z, nu, g, r, _merit(r), res_inf)

    def _newton_on_working_set(self, x: _Iterate) -> _Iterate:
        """Damped Newton steps until the working-set problem has converged, or it
        stalls on a wrong working set (the active set is updated next)."""
        o = self.opts
        while x.res_inf > o.tol:
            if self.it >= o.maxit:
                raise self._stop(
                    x,
                    "maxit",
                    f"no convergence in {o.maxit} Newton steps: KKT residual "
                    f"{x.res_inf:.3e} > tol {o.tol:.1e} (active set of "
                    f"{len(self.W)} rows).",
                )
            dz, dnu = self._newton_direction(x)
            accepted = self._line_search(x, dz, dnu)
            if accepted is None:
                break  # stalled with inactive rows violated: update the set
            alpha, x = accepted
            self._record_step(x, alpha)
            if self._running_off(x) or self._stalled(x, alpha):
                break
        return x

    def _newton_direction(self, x: _Iterate) -> tuple[np.ndarray, np.ndarray]:
        """(δz, δν) from the KKT system of the working set at x (assembled and
        factorized here)."""
        H = self.problem.hessian(x.z)
        if H.shape != (self.n, self.n):
            raise SolverInputError(
                f"newton (KKT): problem.hessian returned shape {H.shape}, "
                f"expected ({self.n}, {self.n})."
            )
        K = _kkt_matrix(sp.csr_matrix(H), self.C)
        rhs = np.r_[-x.g, self.d - self.C @ x.z]
        try:
            sol = _kkt_solve(self.fact, K, rhs, tuple(self.W))
        except (RuntimeError, FactorizationError) as exc:
            raise self._stop(
                x,
                "singular",
                f"KKT matrix singular at Newton step {self.it} ({exc}); the "
                f"constraints may be dependent or the Hessian degenerate on "
                f"their null space.",
            ) from exc
        if not np.all(np.isfinite(sol)):
            raise self._stop(
                x, "singular", f"non-finite Newton step at step {self.it}."
            )
        return sol[: self.n], sol[self.n :] - x.nu

    def _first_step_length(self, dz: np.ndarray) -> float:
        """1, or less so that the step on ``step_dofs`` is at most ``max_step``."""
        o = self.opts
        if o.max_step is None:
            return 1.0
        sel = dz if o.step_dofs is None else dz[o.step_dofs]
        big = float(np.abs(sel).max()) if sel.size else 0.0
        return o.max_step / big if big > o.max_step else 1.0

    def _line_search(
        self, x: _Iterate, dz: np.ndarray, dnu: np.ndarray
    ) -> tuple[float, _Iterate] | None:
        """Backtracking (halving) on φ with the Armijo condition
        φ(α) <= (1 - 2e-4 α) φ(0): (α, the accepted iterate), or None when α fell
        below ``alpha_min`` while inactive rows are violated (a wrong working set)."""
        o = self.opts
        alpha = self._first_step_length(dz)
        while True:
            z_t = x.z + alpha * dz
            trial = self._iterate(
                z_t, x.nu + alpha * dnu, self._gradient_unchecked(z_t)
            )
            ok = np.isfinite(trial.phi) and trial.phi <= (1 - 2e-4 * alpha) * x.phi
            if not o.line_search and not np.isfinite(trial.phi):
                ok = False
            if ok or not o.line_search:
                return alpha, trial
            alpha *= 0.5
            if alpha < o.alpha_min and self._violated(x.z).size:
                return None
            if alpha < o.alpha_min:
                raise self._stop(
                    x,
                    "line_search_failed",
                    f"line search failed at Newton step {self.it}: no step length "
                    f">= {o.alpha_min:.1e} decreases the KKT residual "
                    f"{x.res_inf:.3e} (a stationary point of the residual norm "
                    f"that is not a solution, or an inconsistent Hessian).",
                )

    def _gradient_unchecked(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(self.problem.gradient(z), dtype=float)

    def _record_step(self, x: _Iterate, alpha: float) -> None:
        self.it += 1
        self.history.append(x.res_inf)
        self.steps.append(alpha)
        if self.opts.callback is not None:
            self.opts.callback(self.it, x.res_inf, alpha)

    def _running_off(self, x: _Iterate) -> bool:
        """True if the iterate runs off through inactive constraints (add them);
        raises "diverged" if it runs off otherwise."""
        z_big = float(np.abs(x.z).max()) > 1e10 * max(1.0, self.z_scale)
        blown = x.res_inf > 1e12 * max(self.r0, 1.0)
        if np.isfinite(x.res_inf) and not blown and not z_big:
            return False
        if np.all(np.isfinite(x.z)) and self._violated(x.z).size:
            return True
        raise self._stop(
            x,
            "diverged",
            f"Newton diverged at step {self.it}: KKT residual {x.res_inf:.3e} from "
            f"{self.r0:.3e}, max |z| {np.abs(x.z).max():.3e} from {self.z_scale:.3e}"
            + ("" if self.opts.line_search else " (no line search)")
            + ".",
        )

    def _stalled(self, x: _Iterate, alpha: float) -> bool:
        """Tiny accepted steps while inactive rows are violated: the working set is
        wrong (e.g. a contact zone that should zip further), so update it now
        instead of grinding the line search down."""
        return alpha < self.opts.alpha_stall and self._violated(x.z).size > 0

    def _violated(self, z: np.ndarray) -> np.ndarray:
        return _violated(self.ineq, z, self.param, self.W, self.opts.feas_tol)

    # ------------------------------------------------------------ active set
    def _changes(self, x: _Iterate) -> list[tuple[str, int]]:
        """Rows to drop (negative multipliers, only from a converged working-set
        problem: those of a stalled iterate are not trusted) and to add (violated
        inactive rows), most negative / most violated first, at most
        ``max_changes``."""
        o = self.opts
        mu_W = x.nu[self.m_eq :]
        drop = [
            (mu_W[j], self.W[j])
            for j in range(len(self.W))
            if mu_W[j] < -o.mu_tol and x.res_inf <= o.tol
        ]
        viol = self.ineq.residual(x.z, self.param)
        inactive = np.setdiff1d(np.arange(self.ineq.m), self.W)
        add = [(-viol[i], int(i)) for i in inactive if viol[i] > o.feas_tol]
        drop.sort()
        add.sort()
        changes = [("drop", i) for _, i in drop] + [("add", i) for _, i in add]
        return changes if o.max_changes is None else changes[: o.max_changes]

    def _update_active_set(self, x: _Iterate) -> None:
        """Apply the changes; raise the result when there are none (converged, or
        stalled with nothing to change) or when the new working set recurs."""
        changes = self._changes(x)
        if not changes and x.res_inf > self.opts.tol:
            raise self._stop(
                x,
                "line_search_failed",
                f"Newton stalled at step {self.it} (KKT residual {x.res_inf:.3e}) and "
                f"the active set has nothing to change.",
            )
        if not changes:
            raise self._stop(
                x,
                "converged",
                f"converged in {self.it} Newton steps, KKT residual "
                f"{x.res_inf:.3e}, {len(self.W)} active inequality rows.",
            )
        Wset = set(self.W)
        for kind, i in changes:
            if kind == "drop":
                Wset.discard(i)
            else:
                Wset.add(i)
        W_new = tuple(sorted(Wset))
        if W_new in self.sets:
            loop = self.sets[self.sets.index(W_new) :]
            raise _Done(
                self._result(
                    x,
                    "cycling",
                    f"active set cycling after {self.it} Newton steps: the working "
                    f"sets {[list(s) for s in loop]} recur (iterates stay bounded: "
                    f"each is a KKT point of its working set); nudge the state or "
                    f"the load, or limit max_changes.",
                    active_history=self.sets + [W_new],
                )
            )
        self.W = list(W_new)
        self.sets.append(W_new)

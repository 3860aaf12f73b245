"""Over-damped sulcus dynamics: the L² gradient flow of the strip's energy (SI sec. E).

Law. The SI writes the gradient-descent dynamics as ∂x/∂t = −∇·∂W/∂A (up to the
sign convention of the divergence: the flow DEcreases the energy). With the skin term,
J = 1 and the contact inequalities this is the L² gradient flow

    ⟨∂x/∂t, v⟩_{L²(Ω)} = −δE(x)[v]   for all admissible v,
    E = ½∫Ω(|F|² − 2) dA + (B/2)∫Γ |x''|² dS,   J = 1,   contact,

of the energy on the constraint set, in the reference area Ω. Units: lengths in L_s,
energies in μ0 L_s², and time in η L_s²/μ0 with η the drag coefficient of the law
η ∂x/∂t = ∇·S (Pa·s/m²; written as a viscosity η_v over L_s², η = η_v/L_s², the time
unit is η_v/μ0, a viscosity over the shear modulus) — so a growth law l = √(λ t) has
λ in L_s² per time unit, and the experiment fits the one dimensional time scale.

Discrete metric. The displacement field is P2; the metric is its CONSISTENT L² mass
matrix M (``MixedProblem.mass_u`` on the free displacement dofs). Pressures and contact
multipliers get no metric: they stay Lagrange multipliers, so every state of the flow
satisfies the discrete incompressibility and the contact complementarity exactly.

Time stepping. Backward Euler on the constrained problem is one minimisation per step,

    x_{n+1} = argmin  E(x) + (1/2Δt) ‖x − x_n‖²_M   s.t.  J = 1 (weakly), contact,

at fixed plate gap Δ: the existing Newton/active-set KKT solve
(:class:`solver.continuation.FixedParameter`) with M/Δt added to the Hessian and
M(x − x_n)/Δt to the gradient (:class:`StripFlowProblem`). Comparing the minimiser
with the admissible x_n gives the discrete energy inequality

    E(x_{n+1}) + ‖x_{n+1} − x_n‖²_M / (2Δt) ≤ E(x_n),

which :func:`gradient_flow` evaluates at every step (``defect`` ≤ 0 up to round-off)
and never enforces (it is a check, not a step-acceptance rule). The Lyapunov function
is the discrete Lagrangian L(u, p) + skin: on the constraint set the pressure term
vanishes and L = stored energy + the augmentation (κ/2)∫(J − 1)² (zero on exactly
incompressible fields; ``energy_stored`` reports the plain neo-Hookean + skin part).

Adaptive Δt: after an accepted step, Δt grows by ``grow`` when Newton converged in at
most ``fast_iter`` iterations and the relative velocity change of the step
‖v_{n+1} − v_n‖_M / ‖v_{n+1}‖_M (BE's local error per unit step is Δt/2 times the
velocity change, so this ratio is the relative local error) is below ``rate_tol``
or the step's energy drop is below ``de_rel`` times the energy dissipated since the
start (the final exponential approach to an equilibrium, where accuracy in time no
longer matters and BE with a large Δt is Newton's method on E); it shrinks by
``shrink`` when the ratio exceeds 2 ``rate_tol`` or Newton was slow; a failed
Newton solve is retried with Δt × ``fail_factor``. The run stops when the velocity
‖v‖_M is below ``v_stop`` (an equilibrium: at a BE step M v_{n+1} = −∇E(x_{n+1}) on
the constraints) or at ``t_end``.

A reference problem with an exact flow, :class:`QuadraticFlow` (E = ½ xᵀKx, metric M:
x(t) = exp(−M⁻¹K t) x0), runs through the same integrator.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from solver.continuation import FixedParameter
from solver.errors import SolverInputError
from solver.newton import newton
from solver.protocol import StepFailure

__all__ = [
    "FlowProblem",
    "FlowResult",
    "FlowStep",
    "QuadraticFlow",
    "flow_tolerance",
    "metric_floor",
    "gradient_flow",
    "project_admissible",
    "step_tolerance",
    "values_on_pattern",
]


class FlowProblem(Protocol):
    """What :func:`gradient_flow` needs beyond the continuation protocol
    (:mod:`solver.protocol`): the residual/Jacobian include the metric term
    ``shift · M (w − anchor)`` set by :meth:`set_flow` (shift = 1/Δt, 0 = off)."""

    def set_flow(self, shift: float, anchor: np.ndarray | None) -> None: ...

    def lyapunov(self, w: np.ndarray) -> float: ...

    def metric_norm2(self, dw: np.ndarray) -> float: ...

    def residual(self, w, lam, active) -> np.ndarray: ...

    def jacobian_solve(self, w, lam, active, rhs) -> np.ndarray: ...

    def dres_dparam(self, w, lam, active) -> np.ndarray: ...

    def inner(self, a, b) -> float: ...


def values_on_pattern(
    indptr: np.ndarray, indices: np.ndarray, A: sp.spmatrix
) -> np.ndarray:
    """Entries of the sparse matrix ``A`` on the CSR pattern (indptr, indices) of
    the same shape; raises ValueError if ``A`` has a nonzero outside the pattern."""
    n = indptr.size - 1
    nnz = indices.size
    slots = sp.csr_matrix(
        (np.arange(1, nnz + 1, dtype=float), indices, indptr), shape=(n, A.shape[1])
    )
    Ac = sp.coo_matrix(A)
    keep = Ac.data != 0.0
    r, c, v = Ac.row[keep], Ac.col[keep], Ac.data[keep]
    s = np.asarray(slots[r, c]).ravel().astype(np.int64) - 1
    if np.any(s < 0):
        raise ValueError("matrix has entries outside the given sparsity pattern")
    return np.bincount(s, weights=v, minlength=nnz)


# ---------------------------------------------------------------- exact reference


class QuadraticFlow:
    """E(x) = ½ xᵀ K x with metric M (both SPD, dense or sparse, size n): the flow
    M ẋ = −K x has x(t) = exp(−M⁻¹K t) x0 exactly (:meth:`exact`); no constraints.
    The continuation parameter is unused."""

    def __init__(self, K, M):
        self.K = sp.csr_matrix(K)
        self.M = sp.csr_matrix(M)
        self.shift = 0.0
        self.anchor: np.ndarray | None = None

    def set_flow(self, shift: float, anchor: np.ndarray | None) -> None:
        self.shift = float(shift)
        self.anchor = None if anchor is None else np.array(anchor, copy=True)

    def residual(self, w, lam, active):
        r = self.K @ w
        if self.shift and self.anchor is not None:
            r = r + self.shift * (self.M @ (w - self.anchor))
        return r

    def jacobian_solve(self, w, lam, active, rhs):
        A = sp.csc_matrix(self.K + self.shift * self.M)
        return spla.spsolve(A, rhs)

    def dres_dparam(self, w, lam, active):
        return np.zeros_like(w)

    def inner(self, a, b) -> float:
        return float(np.dot(a, b))

    def lyapunov(self, w: np.ndarray) -> float:
        return 0.5 * float(w @ (self.K @ w))

    def metric_norm2(self, dw: np.ndarray) -> float:
        return float(dw @ (self.M @ dw))

    def exact(self, x0: np.ndarray, t: float) -> np.ndarray:
        """exp(−M⁻¹K t) x0."""
        A = np.linalg.solve(self.M.toarray(), self.K.toarray())
        return sla.expm(-t * A) @ x0


# ---------------------------------------------------------------- the integrator


def flow_tolerance(problem: object, default: float = 1e-10) -> float:
    """The problem's own Newton tolerance (``newton_tol()``: for the strip the larger
    of 1e-9 and twice the skin force's round-off floor, which grows as
    (l_r/h_min)³), or ``default`` for a problem without one."""
    f = getattr(problem, "newton_tol", None)
    return float(f()) if callable(f) else float(default)


def step_tolerance(
    problem: FlowProblem,
    w: np.ndarray,
    lam: float,
    active: np.ndarray | None,
    tol_abs: float,
    tol_rel: float,
) -> float:
    """max(``tol_abs``, ``tol_rel`` ‖r(x_n)‖) with the metric off: a step's Newton
    tolerance relative to the force that drives it (the residual at the step's
    start is ∇E(x_n) plus the constraint terms, the flow's right-hand side)."""
    if tol_rel <= 0.0:
        return tol_abs
    problem.set_flow(0.0, None)
    r = np.asarray(problem.residual(w, lam, active), float)
    norm2 = getattr(problem, "norm2_r", None)
    r0 = math.sqrt(max(norm2(r), 0.0)) if callable(norm2) else float(np.linalg.norm(r))
    return max(tol_abs, tol_rel * r0) if math.isfinite(r0) else tol_abs


def metric_floor(problem: object, w: np.ndarray, factor: float = 4.0) -> float:
    """``factor`` times the round-off floor of the metric term M (x − x_n)/Δt at
    the problem's present shift (``problem.metric_round_off(w)``, 0 without one):
    with 1/Δt = 1e7 and P2 masses up to 1e-2 it is ~1e-9, above the strip's
    Newton tolerance (measured: a projection stalled at 9e-9 against 2e-9)."""
    f = getattr(problem, "metric_round_off", None)
    return factor * float(f(w)) if callable(f) else 0.0


def project_admissible(
    problem: FlowProblem,
    w: np.ndarray,
    lam: float,
    active: np.ndarray | None,
    *,
    dt: float = 1e-9,
    gap_tol: float = 1e-12,
    tol: float | None = None,
    max_iter: int = 25,
) -> tuple[np.ndarray, np.ndarray | None, float]:
    """The admissible state nearest to ``w`` in the metric, at parameter ``lam``:
    one backward-Euler step with a tiny ``dt`` (the metric term dominates the
    energy, so this is the M-projection onto the constraints up to O(dt)).

    A flow started from a state that violates the constraints at ``lam`` (e.g. the
    plate moved by dΔ) would fail the energy inequality at its first step, which
    holds only between admissible states; the flow starts from the projection
    instead; a state whose gaps are all >= -``gap_tol`` is returned unchanged.
    Returns (w, active, ‖w − w_in‖_M).
    """
    values = getattr(problem, "constraint_values", None)
    if values is None or float(np.min(values(w, lam)[0], initial=0.0)) >= -gap_tol:
        return np.array(w, float), active, 0.0
    tol = flow_tolerance(problem) if tol is None else tol
    problem.set_flow(1.0 / dt, w)
    tol = max(tol, metric_floor(problem, w))
    try:
        c = newton(problem, w, FixedParameter(lam, active), tol=tol, max_iter=max_iter)
    finally:
        problem.set_flow(0.0, None)
    if not c.success:
        raise StepFailure(f"projection onto the constraints failed: {c.message}")
    wp = np.asarray(c.z, float)
    return wp, c.active, math.sqrt(max(problem.metric_norm2(wp - w), 0.0))


@dataclass
class FlowStep:
    """One accepted backward-Euler step (energies whole-slab for the strip)."""

    t: float
    dt: float
    energy: float
    dissipation: float  # ‖x_{n+1} − x_n‖²_M / Δt: the work dissipated in the step
    defect: float  # E_{n+1} + ‖Δx‖²_M/(2Δt) − E_n: ≤ 0 up to round-off
    velocity: float  # ‖v_{n+1}‖_M, v = Δx/Δt
    rate: float  # ‖v_{n+1} − v_n‖_M / ‖v_{n+1}‖_M (nan at the first step)
    iterations: int
    n_retries: int


@dataclass
class FlowResult:
    """A trajectory: the initial state and one :class:`FlowStep` per accepted step.

    ``states`` holds w at every recorded step (``keep`` of :func:`gradient_flow`),
    index-aligned with ``state_steps`` (0 = the initial state, k = after step k);
    ``actives`` the active sets there. ``status``: "equilibrium" (velocity below
    ``v_stop``), "t_end", "max_steps" or "failed" (``message`` says why; every
    accepted step is kept). ``energy_ok``: every step's defect within ``defect_tol``.
    """

    lam: float
    t0_energy: float
    steps: list[FlowStep] = field(default_factory=list)
    states: list[np.ndarray] = field(default_factory=list)
    actives: list[np.ndarray | None] = field(default_factory=list)
    state_steps: list[int] = field(default_factory=list)
    status: str = "running"
    message: str = ""
    n_rejected: int = 0
    n_newton: int = 0
    wall_time_s: float = 0.0
    defect_tol: float = 0.0

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(s, name) for s in self.steps], dtype=float)

    @property
    def times(self) -> np.ndarray:
        """t at the initial state and after every step."""
        return np.concatenate([[0.0], self.column("t")])

    @property
    def energies(self) -> np.ndarray:
        return np.concatenate([[self.t0_energy], self.column("energy")])

    @property
    def energy_ok(self) -> bool:
        d = self.column("defect")
        return bool(np.all(d <= self.defect_tol))

    @property
    def final_state(self) -> np.ndarray:
        return self.states[-1]

    @property
    def final_active(self) -> np.ndarray | None:
        return self.actives[-1]


@dataclass
class _StepControl:
    """The time step's bounds and rules (:func:`gradient_flow`'s options): a failed
    Newton solve's retry and the adaptive Δt after an accepted step."""

    dt_min: float
    dt_max: float
    grow: float
    shrink: float
    fail_factor: float
    fast_iter: int
    slow_iter: int
    rate_tol: float
    de_rel: float
    max_iter: int

    def solve(self, problem, w, lam, act, h, tol_n, res, t):
        """The backward-Euler step from ``w`` with Δt = ``h``, retried with Δt ×
        ``fail_factor`` while Newton fails (counted in ``res``); StepFailure below
        ``dt_min``. Returns (Newton's converged result, the Δt taken, retries)."""
        retries = 0
        while True:
            problem.set_flow(1.0 / h, w)
            tol_h = max(tol_n, metric_floor(problem, w))
            c = newton(problem, w, FixedParameter(lam, act), tol=tol_h,
                       max_iter=self.max_iter)  # fmt: skip
            res.n_newton += c.iterations
            if c.success:
                return c, h, retries
            res.n_rejected += 1
            retries += 1
            h *= self.fail_factor
            if h < self.dt_min:
                raise StepFailure(
                    f"time step below dt_min={self.dt_min:g} at t={t:.6g}: {c.message}"
                )

    def next_dt(self, step: FlowStep, E_old: float, E0: float) -> float:
        """Δt after the accepted ``step`` (module docstring: grow when Newton was fast
        and the step's rate or its energy drop, against E0 − E, is small; shrink when
        Newton was slow or the rate above 2 ``rate_tol``; else keep)."""
        h, rate, E = step.dt, step.rate, step.energy
        drop = E_old - E
        small = (math.isnan(rate) or rate < self.rate_tol) or (
            drop < self.de_rel * (E0 - E)
        )
        if step.n_retries == 0 and step.iterations <= self.fast_iter and small:
            return min(h * self.grow, self.dt_max)
        if step.iterations >= self.slow_iter or (
            not math.isnan(rate) and rate > 2.0 * self.rate_tol
        ):
            return max(h * self.shrink, self.dt_min)
        return h


class _FlowRun:
    """One run's state (time, w, active set, energy, last velocity, step count) and
    its :class:`FlowResult`: the accepted steps, the stored states and the stop."""

    def __init__(self, problem, w0, lam, active0, tol, defect_rtol) -> None:
        self.t_start = time.perf_counter()
        self.problem, self.lam = problem, lam
        self.w = np.array(w0, dtype=float)
        self.act = None if active0 is None else np.array(active0, dtype=bool)
        problem.set_flow(0.0, None)
        self.tol_abs = flow_tolerance(problem) if tol is None else float(tol)
        self.E = problem.lyapunov(self.w)
        self.res = FlowResult(lam=float(lam), t0_energy=self.E)
        self.res.defect_tol = defect_rtol * max(abs(self.E), 1.0)
        self.t, self.n = 0.0, 0
        self.v_prev: np.ndarray | None = None
        self.record()

    def record(self) -> None:
        """Store the present state as that after step ``n``."""
        self.res.states.append(self.w.copy())
        act = self.act
        self.res.actives.append(None if act is None else np.array(act, bool))
        self.res.state_steps.append(self.n)

    def stop(self, status: str, message: str) -> None:
        self.res.status, self.res.message = status, message

    def limit_reached(self, t_end: float, max_steps: int, max_wall_s: float) -> bool:
        """Stop ("t_end"/"max_steps") at ``t_end``, ``max_steps`` or the wall time."""
        if self.t >= t_end * (1.0 - 1e-14):
            self.stop("t_end", f"reached t_end={t_end:g}")
        elif self.n >= max_steps:
            self.stop("max_steps", f"max_steps={max_steps} reached")
        elif time.perf_counter() - self.t_start > max_wall_s:
            self.stop(
                "max_steps", f"max_wall_s={max_wall_s:g} reached at t={self.t:.6g}"
            )
        else:
            return False
        return True

    def advance(self, h: float, ctl: _StepControl, tol_rel: float) -> FlowStep:
        """Take one accepted step of Δt ``h`` (shorter after failures), measure it
        (energy, dissipation, the energy inequality's defect, velocity and its
        relative change) and move the state to its end."""
        problem, w, E, v_prev = self.problem, self.w, self.E, self.v_prev
        tol_n = step_tolerance(problem, w, self.lam, self.act, self.tol_abs, tol_rel)
        c, h, retries = ctl.solve(problem, w, self.lam, self.act, h, tol_n, self.res,
                                  self.t)  # fmt: skip
        w_new, act_new = np.asarray(c.z, float), c.active
        problem.set_flow(0.0, None)
        E_new = problem.lyapunov(w_new)
        dw = w_new - w
        d2 = problem.metric_norm2(dw)
        v = dw / h
        vn = math.sqrt(max(d2, 0.0)) / h
        rate = math.nan
        if v_prev is not None and vn > 0:
            rate = math.sqrt(max(problem.metric_norm2(v - v_prev), 0.0)) / vn
        step = FlowStep(
            t=self.t + h,
            dt=h,
            energy=E_new,
            dissipation=d2 / h,
            defect=E_new + 0.5 * d2 / h - E,
            velocity=vn,
            rate=rate,
            iterations=c.iterations,
            n_retries=retries,
        )
        self.n += 1
        self.res.steps.append(step)
        self.t, self.w, self.act, self.E, self.v_prev = (
            self.t + h,
            w_new,
            act_new,
            E_new,
            v,
        )
        return step

    def finish(self) -> FlowResult:
        """The result, with the final state stored and the wall time."""
        if self.res.state_steps[-1] != self.n:
            self.record()
        self.res.wall_time_s = time.perf_counter() - self.t_start
        return self.res


def gradient_flow(
    problem: FlowProblem,
    w0: np.ndarray,
    lam: float,
    active0: np.ndarray | None = None,
    *,
    dt0: float = 1e-6,
    t_end: float = math.inf,
    adaptive: bool = True,
    dt_min: float = 1e-12,
    dt_max: float = 1e3,
    grow: float = 1.5,
    shrink: float = 0.5,
    fail_factor: float = 0.25,
    fast_iter: int = 4,
    slow_iter: int = 8,
    rate_tol: float = 0.1,
    de_rel: float = 1e-4,
    v_stop: float = 1e-7,
    max_steps: int = 2000,
    tol: float | None = None,
    tol_rel: float = 1e-6,
    max_iter: int = 25,
    defect_rtol: float = 1e-11,
    keep: Callable[[int, float], bool] | None = None,
    callback: Callable[[int, FlowStep, np.ndarray, np.ndarray | None], str | None]
    | None = None,
    max_wall_s: float = math.inf,
) -> FlowResult:
    """Backward-Euler L² gradient flow at fixed parameter ``lam`` (module docstring).

    ``adaptive=False``: constant Δt = ``dt0`` (the last step is shortened to hit
    ``t_end`` exactly, in both modes). ``keep(step, t)`` says which states to store
    (default: all; the initial and the final state are always stored).
    ``callback(step, FlowStep, w, active)`` may return a message to stop ("stopped").
    ``defect_rtol``: the energy inequality's round-off allowance relative to
    max(|E|, 1) (the defect of every step is recorded either way).
    ``tol``: Newton's residual tolerance; None takes the problem's own
    (:func:`flow_tolerance`: ``problem.newton_tol()``, its round-off floor on refined
    meshes, or 1e-10), raised per step to ``tol_rel`` times the norm of the residual
    at the step's start (the driving force −∇E(x_n); a fixed absolute tolerance
    stalls on fine meshes, where the residual's round-off exceeds it).
    """
    if not (dt0 > 0 and math.isfinite(dt0)):
        raise SolverInputError(f"dt0: expected a positive time step, got {dt0!r}")
    if not t_end > 0:
        raise SolverInputError(f"t_end: expected a positive end time, got {t_end!r}")
    ctl = _StepControl(dt_min, dt_max, grow, shrink, fail_factor, fast_iter,
                       slow_iter, rate_tol, de_rel, max_iter)  # fmt: skip
    run = _FlowRun(problem, w0, lam, active0, tol, defect_rtol)
    dt = float(dt0)
    try:
        while not run.limit_reached(t_end, max_steps, max_wall_s):
            E_old = run.E
            step = run.advance(min(dt, t_end - run.t), ctl, tol_rel)
            n, t, w, act = run.n, run.t, run.w, run.act
            stop_msg = callback(n, step, w, act) if callback is not None else None
            done = step.velocity < v_stop
            if keep is None or keep(n, t) or done or stop_msg:
                run.record()
            if done:
                run.stop(
                    "equilibrium",
                    f"velocity {step.velocity:.3e} < v_stop={v_stop:g} at t={t:.6g}",
                )
                break
            if stop_msg:
                run.stop("stopped", str(stop_msg))
                break
            if adaptive:
                dt = ctl.next_dt(step, E_old, run.res.t0_energy)
    except StepFailure as exc:
        run.stop("failed", str(exc))
    finally:
        problem.set_flow(0.0, None)
    return run.finish()

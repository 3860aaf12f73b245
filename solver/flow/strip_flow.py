"""The strip's gradient flow: problem, starting states past the loading fold and the
unloading corner, the sulcus size along the flow, and the endpoint check.

Starts (SI sec. E; ``Delta`` fixed during a flow):

- loading: the continuation's located loading fold (Δ*, x_s(Δ*)); the flow starts at
  Δ = Δ* − ``d_delta`` (past the fold: no smooth equilibrium there) from
  x_s(Δ*) + ε t, with t the continuation tangent at the fold (its critical mode:
  dΔ/ds = 0 there, so t is the Jacobian's null vector; unit in the continuation's
  arclength norm, Euclidean on the free displacements, L_s) oriented as the branch
  runs (towards the pendant branch, i.e. the sulcus side). It should end on the
  self-contacting (bottom) branch at that Δ.
- unloading: the reversing corner of the sulcus branch (Δ_U, the T point of the
  discrete diagram); the flow starts at Δ = Δ_U + ``d_delta`` (past the end of the
  sulcus branch) from the corner state (plus ε along its tangent, which points along
  the sulcus branch, so ε > 0 pushes towards the vanishing side when given). The
  sulcus shrinks to a point and the flow ends on the smooth (top) branch.

The reference endpoint is the continuation's state on the target branch, the stored
point nearest in Δ solved at exactly Δ by the same Newton/active-set solve with the
metric off (:func:`reference_state`).

Sulcus size (lengths in L_s):

- ``depth`` = h_s − h(t): how far the lowest point of the upper surface (the sulcus
  tip at X1 = 0) has sunk below its height h_s on the fold state x_s(Δ*) — continuous
  in time, the l(t) of the √t law;
- ``l`` = h(0) − h(t): the same measured from the flow's (projected) start state,
  the size used by the growth analysis (:mod:`solver.flow.growth`);
- ``contact_length``: the largest reference X1 of an active self-contact node (the
  self-contact region's half-length along Γ in the reference state; piecewise constant
  in time, a node at a time);
- ``contact_depth``: x2 of that node's deformed position minus h (depth of the
  self-contact region).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from solver.continuation import FixedParameter
from solver.errors import SolverInputError
from solver.flow.integrator import (
    FlowResult,
    gradient_flow,
    project_admissible,
    values_on_pattern,
)
from solver.flow.surface_overlap import deepest_abscissa, polyline_crossings
from solver.kkt import FixedKKT
from solver.newton import newton
from solver.protocol import StepFailure
from solver.scenes.strip import StripProblem, StripRestart

__all__ = [
    "FlowStart",
    "StripFlowProblem",
    "flow_problem_from_restart",
    "loading_start",
    "reference_state",
    "run_strip_flow",
    "sulcus_size",
    "unloading_start",
]


class StripFlowProblem(StripProblem):
    """:class:`solver.scenes.strip.StripProblem` plus the backward-Euler metric term.

    With ``shift`` = 1/Δt and ``anchor`` = w_n (:meth:`set_flow`), the residual's
    displacement rows gain M (z_f − z_{n,f})/Δt and the KKT matrix M/Δt (M: the
    consistent P2 mass matrix on the free displacement dofs; nothing on pressures or
    multipliers). ``shift = 0`` is the plain strip problem (equilibria, index).
    Energies are per half slab internally; :meth:`lyapunov` and :meth:`metric_norm2`
    return whole-slab values (× 2, as :meth:`StripProblem.measures`).
    """

    def __init__(self, mesh, B: float, **kwargs: Any):
        super().__init__(mesh, B, **kwargs)
        mp = self.mp
        Mu = sp.csr_matrix(mp.mass_u())
        M_full = sp.block_diag([Mu, sp.csr_matrix((mp.n_p, mp.n_p))], format="csr")
        self._m_data = values_on_pattern(*mp.hessian_pattern, M_full)
        fu = self.free[self.free < mp.n_u]
        self.M_free = sp.csr_matrix(Mu[fu][:, fu])  # (n_free_u, n_free_u)
        self.shift = 0.0
        self._anchor_u: np.ndarray | None = None
        self._M_full = M_full
        self._scaled: _ScaledFlowKKT | None = None  # built at the first flow solve

    def set_flow(self, shift: float, anchor: np.ndarray | None) -> None:
        """Metric term on: shift = 1/Δt (≥ 0), anchor = the previous state w_n."""
        if not (shift >= 0.0 and math.isfinite(shift)):
            raise SolverInputError(f"shift: expected 1/dt >= 0, got {shift!r}")
        self.shift = float(shift)
        self._anchor_u = (
            None if anchor is None else np.array(anchor[: self.n_free_u], copy=True)
        )

    def metric_round_off(self, w: np.ndarray) -> float:
        """eps ‖ |M| |x_u| ‖₂ / Δt: the floating-point floor of the metric term's
        residual rows at the present shift (x_u the free displacements; the
        difference x − x_n is rounded relative to |x|), μ0 L_s per L_s."""
        if not self.shift:
            return 0.0
        if getattr(self, "_absM", None) is None:
            self._absM = abs(self.M_free)
        u = np.abs(w[: self.n_free_u])
        return float(np.finfo(float).eps * self.shift * np.linalg.norm(self._absM @ u))

    def residual(self, w, lam, active):
        r = super().residual(w, lam, active)
        if self.shift and self._anchor_u is not None:
            nu = self.n_free_u
            r[:nu] += self.shift * (self.M_free @ (w[:nu] - self._anchor_u))
        return r

    def _reuse_extra(self) -> object:
        return (self.spring_k, self.shift)

    def _kkt_values(self, w, active) -> np.ndarray:
        """As :meth:`StripProblem._kkt_values`, with shift · M in the Hessian."""
        h = self.mp.hessian_data(self.full_z(w))
        if self.shift:
            h = h + self.shift * self._m_data
        return self.kkt.data(h, active, self.spring_k)

    def _kkt_upper(self, w, active) -> np.ndarray:
        return self.kkt.upper(self._kkt_values(w, active))

    # the metric's Jacobian, solved in the time step's own units (_ScaledFlowKKT)
    def _flow_kkt(self) -> _ScaledFlowKKT:
        if self._scaled is None:
            self._scaled = _ScaledFlowKKT(self)
        return self._scaled

    def factorize_at(self, w, lam, active) -> None:
        if not self.shift:
            return super().factorize_at(w, lam, active)
        self._flow_kkt().factorize_at(w, lam, active)
        return None

    def jacobian_solve(self, w, lam, active, rhs):
        """As :meth:`StripProblem.jacobian_solve`; with the metric on, through the
        time-step-scaled system of :class:`_ScaledFlowKKT` (the same solution)."""
        if not self.shift:
            return super().jacobian_solve(w, lam, active, rhs)
        return self._flow_kkt().solve(w, lam, active, rhs)

    def solve_recent(self, w, lam, active, rhs) -> np.ndarray | None:
        if not self.shift:
            return super().solve_recent(w, lam, active, rhs)
        return self._flow_kkt().solve_recent(active, rhs)

    def lyapunov(self, w: np.ndarray) -> float:
        """Whole-slab L(u, p) + skin (μ0 L_s²): the energy the flow decreases."""
        z = self.full_z(w)
        return 2.0 * (self.mp.energy(z) + self.skin.energy(z))

    def metric_norm2(self, dw: np.ndarray) -> float:
        """Whole-slab ‖dx‖²_M = 2 dzᵀ M dz on the free displacements (L_s⁴)."""
        du = dw[: self.n_free_u]
        return 2.0 * float(du @ (self.M_free @ du))


class _ScaledFlowKKT:
    """The flow step's Jacobian J = [[H_f + M/Δt, Cᵀ], [−C_A; I_I]], factorized in
    the time step's units.

    Unscaled, the displacement block carries M/Δt while the pressure coupling G
    and the contact rows stay O(h_e) and O(1): on the graded block (P2 masses
    ~1e-10 at h_min = 1e-5 up to ~1e-2) at Δt ~ 1e-12 the entries span 3e-24 …
    1.6e9 and the pressures' Schur complement is O(Δt). The B = 1e-12 control
    (seed 15 l_r, ε = 0.42) failed so in its first steps ("jacobian_solve returned
    non-finite values"): at the start of its fourth step (Δt = 1.7e-12) PARDISO
    reported one perturbed pivot and returned NaN in every entry (reproduced on
    the stored state, ``tests/solver/data/block_flow_step_B1e-12.npz``; SuperLU
    on the same J: relative residual 2e-12). The scaled system below: no
    perturbed pivot, inertia n_p + |A| (index 0), residual 1.5e-12.

    The same system, J x = r, is solved as (L J R) y = L r, x = R y with
    R = diag(D, I_π/Δt), L = diag(Δt D, I_A, Δt I_I), D = 1 on displacements and
    1/Δt on pressures (the contact rows act on displacements only): L J R is the
    Jacobian of the same form with the Hessian Δt D (H + M/Δt) D, i.e. the blocks
    Δt K + M, G and 0 — O(1) whatever Δt — and C unchanged. It is factorized on
    its own :class:`solver.kkt.FixedKKT` (pattern: the mixed Hessian's and the
    skin's; the skin enters the uu block as Δt · K_skin), so its analysis and
    pivoting see the scaled values."""

    def __init__(self, prob: StripFlowProblem):
        mp = prob.mp
        n, nu = mp.n, mp.n_u
        ip, ix = mp.hessian_pattern
        nh = ix.size
        Hp = sp.csr_matrix((np.ones(nh), ix, ip), shape=(n, n))
        skin = sp.csr_matrix(prob._H_skin)
        U = (Hp + abs(skin) + abs(prob._M_full)).tocsr()
        U.sum_duplicates()
        U.sort_indices()
        self.indptr, self.indices = U.indptr, U.indices
        ids = sp.csr_matrix((np.arange(1.0, nh + 1.0), ix, ip), shape=(n, n))
        hid = np.rint(values_on_pattern(self.indptr, self.indices, ids)).astype(
            np.int64
        )
        self._h_slot = np.flatnonzero(hid > 0)
        self._h_src = hid[self._h_slot] - 1
        self._skin = values_on_pattern(self.indptr, self.indices, skin)
        self._mass = values_on_pattern(self.indptr, self.indices, prob._M_full)
        rows = np.repeat(np.arange(n), np.diff(self.indptr))
        self._n_p = (rows >= nu).astype(np.int8) + (self.indices >= nu)
        self.kkt = FixedKKT(
            self.indptr,
            self.indices,
            prob.free,
            sp.csr_matrix(prob.ineq.rows),
            diag_dofs=prob.end_dofs,
            n_pressure=mp.n_p,
            solver=prob.kkt.solver,
        )
        self.prob = prob
        self.nnz = self.indices.size
        self._is_p = prob.free >= nu  # pressure rows among the free dofs
        self._dt_of_factor: float | None = None

    def values(self, w: np.ndarray, active: np.ndarray, dt: float) -> np.ndarray:
        """Entries of the scaled S (class docstring) at w for the step dt."""
        p = self.prob
        h = np.zeros(self.nnz)
        h[self._h_slot] = p.mp.hessian_data(p.full_z(w))[self._h_src]
        v = np.where(
            self._n_p == 0,
            dt * (h + self._skin) + self._mass,
            np.where(self._n_p == 1, h, h / dt),
        )
        return self.kkt.data(v, active, dt * p.spring_k)

    def factorize_at(self, w, lam, active) -> None:
        p = self.prob
        act = np.asarray(active, dtype=bool)
        dt = 1.0 / p.shift
        key = (act.tobytes(), p._reuse_extra(), w, float(lam))
        if not self.kkt.serves(key):
            self.kkt.factor_for(key, lambda: self.values(w, act, dt))
            self._dt_of_factor = dt

    def _solve(self, act: np.ndarray, rhs: np.ndarray, dt: float) -> np.ndarray:
        r = np.array(rhs, dtype=float, copy=True)
        nf = self.kkt.n_free
        r2 = r.reshape(r.shape[0], -1)
        r2[:nf][~self._is_p] *= dt  # L: dt on the displacement rows
        r2[nf:][~act] *= dt  # and on the inactive multipliers
        y = np.asarray(self.kkt.solve(act, r2), float).reshape(r2.shape)
        y[:nf][self._is_p] /= dt  # R: pressures and multipliers / dt
        y[nf:] /= dt
        return y.reshape(r.shape)

    def solve(self, w, lam, active, rhs) -> np.ndarray:
        self.factorize_at(w, lam, active)
        return self._solve(np.asarray(active, dtype=bool), rhs, self._dt_of_factor)

    def solve_recent(self, active, rhs) -> np.ndarray | None:
        act = np.asarray(active, dtype=bool)
        if self._dt_of_factor is None or not self.kkt.serves_stale(act):
            return None
        return self._solve(act, rhs, self._dt_of_factor)


# ---------------------------------------------------------------- set-up


def flow_problem_from_restart(restart: StripRestart) -> StripFlowProblem:
    """The flow problem on the mesh and element of a stored strip branch
    (``StripBranch.restart``, :mod:`solver.scenes.strip`)."""
    par = restart.params
    prob = StripFlowProblem(par.mesh(), par.B, element=par.element, kappa=par.kappa)
    if prob.size != restart.n_unknowns:
        raise SolverInputError(
            f"restart: {restart.n_unknowns} unknowns stored, the rebuilt mesh has "
            f"{prob.size}"
        )
    return prob


@dataclass
class FlowStart:
    """Where a flow starts and where the continuation says it should end.

    ``kind``: "loading" or "unloading"; ``delta``: the fixed plate gap of the flow;
    ``delta_event``: Δ of the fold / corner passed; ``w0, active0``: the initial
    state; ``w_s``: the fold state x_s(Δ*) (reference of the sulcus size; for
    unloading the smooth state at the corner's Δ is not stored, so the fold state is
    used as well); ``target_points``: indices of the branch points on the branch the
    flow should reach (top for unloading, bottom for loading).
    """

    kind: str
    delta: float
    delta_event: float
    w0: np.ndarray
    active0: np.ndarray
    w_s: np.ndarray
    target_points: np.ndarray
    eps: float
    d_delta: float


def _events(
    events: list[dict[str, Any]], need_unloading: bool = True
) -> tuple[int, int | None]:
    """(loading fold, unloading event) point indices; the second None when the
    branch stops before it and ``need_unloading`` is False."""
    folds = [e for e in events if e["kind"] == "fold"]
    if not folds:
        raise SolverInputError("branch: no loading fold among its events")
    iL = int(folds[0]["point_index"])
    later = [
        e
        for e in events
        if e["point_index"] > iL and (e["kind"] == "fold" or e.get("reverses"))
    ]
    if not later:
        if not need_unloading:
            return iL, None
        raise SolverInputError("branch: no unloading event after the loading fold")
    return iL, int(later[0]["point_index"])


def loading_start(
    restart: StripRestart,
    events: list[dict[str, Any]],
    *,
    d_delta: float = 2e-3,
    eps: float = 1e-3,
) -> FlowStart:
    """Start just past the loading fold (module docstring). A branch stopped at the
    fold (``follow_strip(stop_at_fold=True)``) has no bottom branch: ``target_points``
    is then empty and the flow's end is checked only for stability."""
    iL, iU = _events(events, need_unloading=False)
    w_f = np.asarray(restart.w[iL], float)
    t = np.asarray(restart.tangent_w[iL], float)
    d_f = float(restart.delta[iL])
    return FlowStart(
        kind="loading",
        delta=d_f - d_delta,
        delta_event=d_f,
        w0=w_f + eps * t,
        active0=np.asarray(restart.active[iL], bool),
        w_s=w_f,
        target_points=(
            np.zeros(0, dtype=int) if iU is None else np.arange(iU, len(restart.delta))
        ),
        eps=eps,
        d_delta=d_delta,
    )


def unloading_start(
    restart: StripRestart,
    events: list[dict[str, Any]],
    *,
    d_delta: float = 2e-3,
    eps: float = 0.0,
) -> FlowStart:
    """Start just past the unloading corner (module docstring)."""
    iL, iU = _events(events)
    w_u = np.asarray(restart.w[iU], float)
    t = np.asarray(restart.tangent_w[iU], float)
    d_u = float(restart.delta[iU])
    return FlowStart(
        kind="unloading",
        delta=d_u + d_delta,
        delta_event=d_u,
        w0=w_u - eps * t,
        active0=np.asarray(restart.active[iU], bool),
        w_s=np.asarray(restart.w[iL], float),
        target_points=np.arange(0, iL),
        eps=eps,
        d_delta=d_delta,
    )


def reference_state(
    prob: StripFlowProblem, restart: StripRestart, start: FlowStart
) -> tuple[np.ndarray, np.ndarray]:
    """The continuation's state on the target branch at ``start.delta``: Newton at
    that Δ (metric off) from the stored target-branch point nearest in Δ."""
    if start.target_points.size == 0:
        raise SolverInputError("start: the branch has no target-branch points")
    d = np.asarray(restart.delta, float)[start.target_points]
    j = int(start.target_points[int(np.argmin(np.abs(d - start.delta)))])
    prob.set_flow(0.0, None)
    c = newton(
        prob,
        np.asarray(restart.w[j], float),
        FixedParameter(start.delta, np.asarray(restart.active[j], bool)),
        tol=prob.newton_tol(),
        max_iter=30,
    )
    if not c.success:
        raise StepFailure(f"reference state at Delta={start.delta:.6g}: {c.message}")
    return np.asarray(c.z, float), np.asarray(c.active, bool)


# ---------------------------------------------------------------- observables


def sulcus_size(
    prob: StripProblem, w: np.ndarray, active: np.ndarray, h_s: float
) -> dict[str, float]:
    """depth, contact_length, contact_depth and h (module docstring; L_s)."""
    z = prob.full_z(w)
    xu = prob.mp.positions(z, "upper")
    h = float(np.min(xu[:, 1]))
    act = np.asarray(active, bool)
    self_act = act[prob.is_self]
    c_len, c_depth = 0.0, 0.0
    if np.any(self_act):
        X1 = prob.self_X1[self_act]
        c_len = float(np.max(X1))
        k = int(np.argmin(np.abs(prob.upper_X1 - c_len)))
        c_depth = float(xu[k, 1] - h)
    return {
        "h": h,
        "depth": h_s - h,
        "contact_length": c_len,
        "contact_depth": c_depth,
    }


def upper_profile(prob: StripProblem, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(X1, x) of the upper surface Γ sorted by X1: reference abscissa and deformed
    positions (n, 2) (L_s)."""
    z = prob.full_z(w)
    xu = prob.mp.positions(z, "upper")
    o = np.argsort(prob.upper_X1)
    return prob.upper_X1[o], xu[o]


# ---------------------------------------------------------------- a trajectory


@dataclass
class StripFlow:
    """A strip trajectory and its observables at every step (index 0: the start).

    ``size[name]``: arrays over steps of :func:`sulcus_size`; ``measures``: plate
    force, whole-slab stored energy and the number of active self-contact rows per
    step; ``profiles``: upper-surface positions (n_steps+1, n_Γ, 2) with
    ``profile_X1`` their reference abscissae; ``reference``: the target-branch
    equilibrium's observables; ``endpoint``: differences of the final state from it;
    ``overlap``: the steps at which Γ crossed itself and whether that stopped the
    flow (:class:`_OverlapWatch`, :mod:`solver.flow.surface_overlap`: the flow left
    the model there); ``deepest_X1``: the reference abscissa of Γ's lowest node at
    every step (0: the sulcus at the symmetry line).
    """

    start: FlowStart
    flow: FlowResult
    times: np.ndarray
    size: dict[str, np.ndarray]
    measures: dict[str, np.ndarray]
    profile_X1: np.ndarray
    profiles: np.ndarray
    profile_s: np.ndarray
    reference: dict[str, float]
    endpoint: dict[str, Any]
    B: float
    l_r: float
    n_unknowns: int
    overlap: dict[str, Any] = field(default_factory=dict)
    deepest_X1: np.ndarray = field(default_factory=lambda: np.zeros(0))


def overlap_message(n: int, X1: np.ndarray, x: np.ndarray) -> str | None:
    """The stop message of a flow whose upper surface ``x`` (positions sorted by the
    reference abscissae ``X1``) crosses itself at step ``n``, else None."""
    i, j = polyline_crossings(x)
    return _crossing_message(n, X1[i[0]], X1[j[0]]) if i.size else None


def _crossing_message(n: int, X1_a: float, X1_b: float) -> str:
    return (
        f"left the model at step {n}: the upper surface crosses itself (segments at "
        f"X1 = {X1_a:.4g} and {X1_b:.4g} L_s), a fold off the symmetry line "
        "whose faces the mirror-only self-contact does not keep apart"
    )


class _OverlapWatch:
    """The steps at which Γ crosses itself (:mod:`solver.flow.surface_overlap`).

    A crossing while the sulcus is small is recorded and the flow goes on: an
    off-axis fold of the start that the growing sulcus at the axis absorbs leaves a
    state of the model again, from which the flow is the model's (Λ = d(l²)/dt and
    β_Λ need no time origin). A crossing at l ≥ ``l_factor`` l_r (the growth
    window's bottom, l_r = B^(1/3)) stops the flow: its window would be of another
    model. ``record``: "crossed" (ever), the first and last crossing step with their
    time and l, "n_steps" crossing, the first crossing's segments and, when it
    stopped the flow, "stopped" and the message.
    """

    def __init__(self, prob: StripProblem, X1: np.ndarray, l_factor: float | None):
        self.X1 = X1
        self.l_stop = (
            math.inf if l_factor is None else float(l_factor) * prob.B ** (1.0 / 3.0)
        )
        self.record: dict[str, Any] = {"crossed": False, "stopped": False}

    def check(self, n: int, t: float, rows: list, x: np.ndarray) -> str | None:
        """Record step ``n`` (time ``t``, observed ``rows``, Γ's positions ``x``);
        the stop message when it crosses at l ≥ the stop size, else None."""
        i, j = polyline_crossings(x)
        if i.size == 0:
            return None
        X1_a, X1_b = float(self.X1[i[0]]), float(self.X1[j[0]])
        rec = self.record
        l_now = float(rows[0]["h"] - rows[-1]["h"])
        if not rec["crossed"]:
            rec.update(crossed=True, first_step=n, first_t=t, first_l=l_now,
                       X1_segments=[X1_a, X1_b], n_steps=0)  # fmt: skip
        rec.update(last_step=n, last_t=t, last_l=l_now, n_steps=rec["n_steps"] + 1)
        if l_now < self.l_stop:
            return None
        msg = _crossing_message(n, X1_a, X1_b)
        rec.update(stopped=True, message=msg)
        return msg


def _observe(prob, w, act, lam, h_s):
    s = sulcus_size(prob, w, act, h_s)
    m = prob.measures(w, lam, act)
    s.update(
        plate_force=m["plate_force"],
        energy_stored=m["energy"],
        n_active_self=float(m["n_active_self"]),
    )
    return s


def _project_ramped(prob: StripFlowProblem, start: FlowStart):
    """The start made admissible at ``start.delta`` (:func:`project_admissible`);
    when one projection fails (a plate moved far), the plate gap is ramped from
    the event's Δ in 4, 16, 64 projections. Returns (w, active, M-distance)."""
    last: StepFailure | None = None
    for n in (1, 4, 16, 64):
        w, act = start.w0, start.active0
        try:
            for lam in np.linspace(start.delta_event, start.delta, n + 1)[1:]:
                w, act, _ = project_admissible(prob, w, float(lam), act)
        except StepFailure as exc:
            last = exc
            continue
        return w, act, math.sqrt(max(prob.metric_norm2(w - start.w0), 0.0))
    raise StepFailure(f"start not made admissible at Delta={start.delta:.6g}: {last}")


def _flow_tables(
    rows: list[dict[str, float]],
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The observed rows as columns: the sulcus size (h, depth, contact, and l from
    the flow's start) and the measures (plate force, stored energy, self contacts)."""
    keys = rows[0].keys()
    table = {k: np.array([r[k] for r in rows]) for k in keys}
    size = {k: table[k] for k in ("h", "depth", "contact_length", "contact_depth")}
    # l from the flow's own start: the depth below x_s(Delta*) carries the offset of
    # the projected start (a few 1e-5 L_s), comparable to l_r below B = 1e-15
    size["l"] = table["h"][0] - table["h"]
    meas = {k: table[k] for k in ("plate_force", "energy_stored", "n_active_self")}
    return size, meas


def _reference_end(
    prob: StripFlowProblem, restart: StripRestart, start: FlowStart, res: FlowResult
) -> tuple[np.ndarray, np.ndarray, str, bool]:
    """The state the flow's end is compared with: the continuation's target-branch
    state, else the flow's end Newton-polished, else (polishing failed) the end
    itself, unchecked. Returns (w, active, its source, whether it is checked)."""
    wf = res.final_state
    if start.target_points.size:
        ref_w, ref_act = reference_state(prob, restart, start)
        return ref_w, ref_act, "continuation", True
    # no stored target branch: the equilibrium the flow ends at, polished
    prob.set_flow(0.0, None)
    c = newton(prob, wf, FixedParameter(start.delta, res.final_active),
               tol=prob.newton_tol(), max_iter=30)  # fmt: skip
    if c.success:
        ref_w, ref_act = np.asarray(c.z, float), np.asarray(c.active, bool)
        return (
            ref_w,
            ref_act,
            "flow end, Newton-polished (no stored target branch)",
            True,
        )
    # a flow stopped before its equilibrium (a wall-time cap mid-growth)
    # keeps its trajectory; the endpoint is then the last state, unchecked
    ref_w, ref_act = wf, np.asarray(res.final_active, bool)
    return ref_w, ref_act, f"none: polishing the flow's end failed ({c.message})", False


def _endpoint(
    prob: StripFlowProblem,
    res: FlowResult,
    last: dict[str, float],
    ref: dict[str, float],
    ref_w: np.ndarray,
    ref_act: np.ndarray,
    ref_source: str,
    proj: float,
) -> dict[str, Any]:
    """The flow's end (last observed row ``last``) against the reference: |Δh|, |ΔE|
    relative, |Δ plate force| relative, the max-norm difference on the free
    displacements and whether the active sets agree."""
    wf = res.final_state
    nu = prob.n_free_u
    return {
        "reference": ref_source,
        "projection_distance": proj,
        "h": abs(last["h"] - ref["h"]),
        "energy_rel": abs(res.energies[-1] - ref["energy"]) / abs(ref["energy"]),
        "plate_force_rel": abs(last["plate_force"] - ref["plate_force"])
        / max(abs(ref["plate_force"]), 1e-300),
        "u_max": float(np.max(np.abs(wf[:nu] - ref_w[:nu]))),
        "same_active_set": float(np.array_equal(res.final_active, ref_act)),
    }


def run_strip_flow(
    prob: StripFlowProblem,
    restart: StripRestart,
    start: FlowStart,
    **flow_options: Any,
) -> StripFlow:
    """Flow from ``start`` at fixed Δ with :func:`gradient_flow` (``flow_options``
    pass through), observe every step, and compare the end with the continuation's
    target-branch state (``endpoint``: |Δh|, |ΔE| relative, |Δ plate force| and the
    max-norm state difference on the free displacements). ``overlap_l_factor``
    (default 15; None: never): the flow stops where Γ crosses itself at
    l ≥ ``overlap_l_factor`` l_r (:class:`_OverlapWatch`; earlier crossings are
    recorded in ``overlap``)."""
    h_s = sulcus_size(prob, start.w_s, start.active0, 0.0)["h"]
    X1, _ = upper_profile(prob, start.w_s)
    _, x_s = upper_profile(prob, start.w_s)
    rows: list[dict[str, float]] = []
    profs: list[np.ndarray] = []
    overlap = _OverlapWatch(prob, X1, flow_options.pop("overlap_l_factor", 15.0))

    def observe(w, act):
        rows.append(_observe(prob, w, act, start.delta, h_s))
        profs.append(upper_profile(prob, w)[1])

    w0, act0, proj = _project_ramped(prob, start)
    observe(w0, act0)
    user_cb = flow_options.pop("callback", None)

    def cb(n, step, w, act):
        observe(w, act)
        msg = overlap.check(n, float(step.t), rows, profs[-1])
        if msg is not None:
            return msg
        return user_cb(n, step, w, act) if user_cb is not None else None

    res = gradient_flow(prob, w0, start.delta, act0, callback=cb, **flow_options)
    size, meas = _flow_tables(rows)
    ref_w, ref_act, ref_source, ref_index = _reference_end(prob, restart, start, res)
    ref = _observe(prob, ref_w, ref_act, start.delta, h_s)
    ref["energy"] = prob.lyapunov(ref_w)
    ref["index"] = (
        float(prob.stability_index(ref_w, start.delta, ref_act))
        if ref_index
        else math.nan
    )
    endpoint = _endpoint(prob, res, rows[-1], ref, ref_w, ref_act, ref_source, proj)
    return StripFlow(
        start=start,
        flow=res,
        times=res.times,
        size=size,
        measures=meas,
        profile_X1=X1,
        profiles=np.array(profs),
        profile_s=x_s,
        reference=ref,
        endpoint=endpoint,
        B=prob.B,
        l_r=prob.B ** (1.0 / 3.0),
        n_unknowns=prob.size,
        overlap=overlap.record,
        deepest_X1=np.array([deepest_abscissa(X1, x) for x in profs]),
    )

"""The bent strip between frictionless plates: Fig. 2 of the paper.

Right half of the slab, X1 in [0, 1/2], X2 in [0, W], W = 1/9 (lengths in L_s,
energies in mu0 L_s^2, forces in mu0 L_s, per unit depth). Energy of the half

    E = 1/2 int (|F|^2 - 2) dA + (B/2) int_Gamma |d^2x/dS^2|^2 dS   under J = 1

(S the REFERENCE arclength of the upper surface Gamma, so the skin is a constant
quadratic form in the nodal positions, :mod:`solver.skin`), with the pressure p the
multiplier of J - 1 (:class:`solver.mixed.MixedProblem`).

Constraints: symmetry u1 = 0 on X1 = 0 and u2 = 0 at X = (0, 0) (removes the vertical
rigid motion only: one dof), both eliminated; self-contact x1 >= 0 on Gamma (X1 > 0)
and plate contact x1 <= Delta/2 on the outer surface (X1 > 0), each with a multiplier
pi >= 0 and complementarity (:mod:`solver.contact`).

Continuation state w = [z_free, pi] (pi for EVERY inequality row, see
:mod:`solver.protocol`); residual

    r_z  = dL/dz + C^T pi (+ spring force),
    r_i  = rhs_i(Delta) - C_i z  (active),   pi_i  (inactive),

Jacobian [[H, C^T], [-C_A; I_I]] factorized by SuperLU.

Loading path into the horseshoe (documented, SI of this project):
1. Rivlin's exact pure bending of the strip to a half angle theta_end (neo-Hookean:
   the traction-free surfaces need lambda_i lambda_o = 1), centred so that X = (0, 0)
   stays at x = (0, 0); plates at Delta_0/2 = the largest x1 of the outer surface
   (touching the leg tips).
2. The end face X1 = 1/2 is tied to its bent position by springs of stiffness k
   (energy k/2 sum |x - x_Rivlin|^2 over its nodes), released geometrically to k = 0
   by Newton with the active set at each k (a dead-load end couple would over-bend).
3. Rough continuation in Delta (decreasing first) through the loading fold, the
   pendant branch and the unloading corner to the self-contacting branch.

Energies and plate force reported for the WHOLE (mirror-symmetric) slab, E = 2 E_half,
so that plate_force = sum of plate multipliers = -dE/dDelta.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from solver.branch import Branch, StatePoint
from solver.contact import plate_contact, self_contact
from solver.continuation import (
    ContinuationPoint,
    ContinuationResult,
    pseudo_arclength,
    solve_at,
)
from solver.errors import SolverInputError
from solver.kkt import FactorizationError, FixedKKT
from solver.linsolve import Inertia
from solver.mesh import graded_rect
from solver.mixed import MixedProblem
from solver.protocol import StepFailure
from solver.skin import SkinEnergy
from solver.stability import constrained_index

W_DEFAULT = 1.0 / 9.0
BIOT_STRAIN = 1.0 - 0.5436890127  # 0.456311
T_POINT_STRAIN = 0.354
FIT_B_MAX = 1e-9  # the B <= FIT_B_MAX values enter the B -> 0 extrapolations


# ---------------------------------------------------------------- Rivlin bending


def rivlin_radii(alpha: float, W: float) -> tuple[float, float]:
    """Outer and inner radii of Rivlin's pure bending of a neo-Hookean strip of
    thickness W to curvature angle alpha per unit reference length.

    Incompressibility: r^2 = r_o^2 - 2 X2/alpha; traction-free curved surfaces:
    lambda_o lambda_i = 1 with lambda = alpha r (hoop stretch).
    """
    a = W / alpha + math.sqrt((W / alpha) ** 2 + 1.0 / alpha**4)
    r_o = math.sqrt(a)
    r_i = math.sqrt(a - 2.0 * W / alpha)
    return r_o, r_i


def rivlin_fields(alpha: float, W: float):
    """(u_fun, p_fun) of Rivlin's state: x1 = r sin(alpha X1), x2 = r_o - r cos(alpha
    X1), r(X2) = sqrt(r_o^2 - 2 X2/alpha); p from the radial equilibrium
    d sigma_rr/dr = (sigma_tt - sigma_rr)/r, sigma = F F^T - p I, sigma_rr(r_o) = 0."""
    r_o, _ = rivlin_radii(alpha, W)

    def radius(X2):
        return np.sqrt(r_o**2 - 2.0 * X2 / alpha)

    def u_fun(X):
        r = radius(X[1])
        th = alpha * X[0]
        return np.array([r * np.sin(th) - X[0], r_o - r * np.cos(th) - X[1]])

    def p_fun(X):
        lam = alpha * radius(X[1])
        lam_o = alpha * r_o
        srr = 0.5 * (lam**2 + lam**-2) - 0.5 * (lam_o**2 + lam_o**-2)
        return lam**-2 - srr

    return u_fun, p_fun


# ---------------------------------------------------------------- the FE problem


class StripProblem:
    """The strip as a continuation problem in Delta (see the module docstring).

    Parameters
    ----------
    mesh : strip mesh with boundaries "symmetry", "upper", "outer", "end".
    B : skin stiffness (mu0 L_s^3).
    element, kappa : mixed pair and augmentation (:class:`MixedProblem`).
    """

    def __init__(
        self,
        mesh,
        B: float,
        element: str = "p2p1-aug",
        kappa: float = 10.0,
        linear_solver: str | None = None,
    ):
        self.mp = mp = MixedProblem(mesh, element=element, kappa=kappa)
        self.B = float(B)
        n = mp.n
        d1u = mp.boundary_dofs("upper", 0)
        d2u = mp.boundary_dofs("upper", 1)
        Xu = mp.node_X(d1u)
        self.upper_X1 = Xu[:, 0]
        self.skin = SkinEnergy(Xu[:, 0], B, symmetric_at_zero=True).on_state(
            d1u, d2u, Xu, n
        )
        self._H_skin = self.skin.hessian()
        sym = mp.boundary_dofs("symmetry", 0)
        d2s = mp.boundary_dofs("symmetry", 1)
        anchor = d2s[np.argmin(mp.node_X(d2s)[:, 1])]
        fixed = np.union1d(sym, [anchor])
        self.free = np.setdiff1d(np.arange(n), fixed)
        self.n_free = self.free.size
        keep_u = Xu[:, 0] > 1e-14
        sc = self_contact(d1u[keep_u], Xu[keep_u, 0], n)
        d1o = mp.boundary_dofs("outer", 0)
        Xo = mp.node_X(d1o)
        keep_o = Xo[:, 0] > 1e-14
        pc = plate_contact(d1o[keep_o], Xo[keep_o, 0], n)
        self.ineq = sc.stack(pc)
        self.C = sp.csr_matrix(self.ineq.rows[:, self.free])
        self.m = self.ineq.m
        self.is_plate = np.asarray(self.ineq.kinds) == "plate"
        self.is_self = ~self.is_plate
        self.self_X1 = Xu[keep_u, 0]
        # end-face springs (loading path)
        self.end_dofs = np.concatenate(
            [mp.boundary_dofs("end", 0), mp.boundary_dofs("end", 1)]
        )
        self.spring_k = 0.0
        self.spring_target = np.zeros(self.end_dofs.size)  # target u values
        self.kkt = FixedKKT(
            *mp.hessian_pattern,
            self.free,
            sp.csr_matrix(self.ineq.rows),
            const=self._H_skin,
            diag_dofs=self.end_dofs,
            n_pressure=mp.n_p,
            solver=linear_solver,
        )
        self._n_free_u = int(np.count_nonzero(self.free < mp.n_u))
        self.last_stability: dict[str, Any] | None = None
        self.index_counts = {"inertia": 0, "penalty": 0, "undecided": 0}

    # --------------------------------------------------------------- state maps
    @property
    def size(self) -> int:
        return self.n_free + self.m

    def full_z(self, w: np.ndarray) -> np.ndarray:
        z = np.zeros(self.mp.n)
        z[self.free] = w[: self.n_free]
        return z

    def state_from_z(self, z: np.ndarray, pi: np.ndarray | None = None) -> np.ndarray:
        pi = np.zeros(self.m) if pi is None else pi
        return np.concatenate([z[self.free], pi])

    # --------------------------------------------------------------- protocol
    def _grad_full(self, z: np.ndarray) -> np.ndarray:
        g = self.mp.gradient(z) + self.skin.gradient(z)
        if self.spring_k:
            g[self.end_dofs] += self.spring_k * (z[self.end_dofs] - self.spring_target)
        return g

    def constraint_values(self, w, lam):
        zf, pi = w[: self.n_free], w[self.n_free :]
        gap = self.ineq.rhs_at(lam) - self.C @ zf
        return gap, pi

    def residual(self, w, lam, active):
        z = self.full_z(w)
        pi = w[self.n_free :]
        ru = self._grad_full(z)[self.free] + self.C.T @ pi
        gap = self.ineq.rhs_at(lam) - self.C @ w[: self.n_free]
        rc = np.where(active, gap, pi)
        return np.concatenate([ru, rc])

    def dres_dparam(self, w, lam, active):
        out = np.zeros(self.size)
        out[self.n_free :] = np.where(active, self.ineq.drhs_dparam, 0.0)
        return out

    def hessian_free(self, z: np.ndarray) -> sp.csr_matrix:
        H = self.mp.hessian(z) + self._H_skin
        if self.spring_k:
            d = np.zeros(self.mp.n)
            d[self.end_dofs] = self.spring_k
            H = H + sp.diags(d)
        H = sp.csr_matrix(H)
        return H[self.free][:, self.free]

    @property
    def n_factorizations(self) -> int:
        return self.kkt.fact.n_factorizations

    @property
    def linear_solver(self) -> str:
        return self.kkt.solver

    def _kkt_values(self, w, active) -> np.ndarray:
        z = self.full_z(w)
        return self.kkt.data(self.mp.hessian_data(z), active, self.spring_k)

    def jacobian(self, w, lam, active) -> sp.csc_matrix:
        """The continuation Jacobian [[H_f, C^T], [-C_A; I_I]] (assembled for tests
        and diagnostics; the solver factorizes its symmetric form,
        :mod:`solver.kkt`)."""
        z = self.full_z(w)
        Hf = self.hessian_free(z)
        act = np.asarray(active, dtype=bool)
        Ca = sp.diags(np.where(act, -1.0, 0.0)) @ self.C
        Ii = sp.diags(np.where(act, 0.0, 1.0))
        return sp.bmat([[Hf, self.C.T], [Ca, Ii]], format="csc")

    def factorize_at(self, w, lam, active) -> None:
        """Factorize the symmetric KKT matrix at (w, lam, active) unless the stored
        factorization is of the same active set and spring, with a state within
        ``kkt.reuse_tol`` (max-norm, relative): the tangent at a converged point then
        reuses the factorization made there for the stability index, and vice versa."""
        act = np.asarray(active, dtype=bool)
        key = (act.tobytes(), self.spring_k, w, float(lam))
        if self.kkt.is_current(key):
            return
        try:
            self.kkt.factor(self._kkt_values(w, act))
        except FactorizationError as exc:  # exactly singular
            raise StepFailure(f"singular Jacobian: {exc}") from exc
        self.kkt.remember(key)

    def jacobian_solve(self, w, lam, active, rhs):
        """Solve with the Jacobian at (w, lam, active) through the symmetric KKT
        factorization (:class:`solver.kkt.FixedKKT`)."""
        self.factorize_at(w, lam, active)
        return self.kkt.solve(np.asarray(active, dtype=bool), rhs)

    def inner(self, a, b):
        # arclength on the displacements only (Euclidean on the free u dofs): the
        # step control acts on the state, so the near-vertical h-Delta curve at the
        # Biot point is resolved; pressures and multipliers carry no length.
        nu = self._n_free_u
        # einsum, not np.dot: a BLAS ddot of 10^4 entries may start threads, which
        # took 8 ms a call instead of 7 us on the shared 2-core machine (measured;
        # 26 % of a diagram's time)
        return float(np.einsum("i,i->", a[:nu], b[:nu]))

    def norm2_r(self, f):
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.einsum("i,i->", f, f))  # inf if diverged: rejected

    @property
    def n_free_u(self) -> int:
        return self._n_free_u

    # --------------------------------------------------------------- outputs
    def measures(self, w, lam, active) -> dict[str, Any]:
        """Per-point observables (whole-slab energies; see the module docstring)."""
        z = self.full_z(w)
        pi = w[self.n_free :]
        mp = self.mp
        xu = mp.positions(z, "upper")
        X1, lx = mp.surface_stretch(z, "upper")
        strain = 1.0 - lx
        act = np.asarray(active, dtype=bool)
        self_act = act & self.is_self
        in_contact = np.zeros(X1.size, dtype=bool)
        if np.any(self_act):
            x1_contact = self.self_X1[self_act[self.is_self]]
            in_contact = X1 <= x1_contact.max() + 1e-14
        free_strain = strain[~in_contact] if np.any(~in_contact) else strain
        e_bulk = 2.0 * mp.stored_energy(z)
        e_skin = 2.0 * self.skin.energy(z)
        return {
            "delta": float(lam),
            "h": float(np.min(xu[:, 1])),
            "energy": e_bulk + e_skin,
            "energy_bulk": e_bulk,
            "energy_skin": e_skin,
            "plate_force": float(np.sum(pi[self.is_plate])),
            "n_active_self": int(np.count_nonzero(self_act)),
            "n_active_plate": int(np.count_nonzero(act & self.is_plate)),
            "strain_x0": float(strain[0]),
            "max_strain_free": float(np.max(free_strain)),
            "surface_X1": X1,
            "surface_strain": strain,
            "outline": mp.outline(z),
        }

    def stability_index(self, w, lam, active) -> int:
        """Constrained index of the state from the inertia of the same symmetric KKT
        factorization that solves the Newton and tangent systems (Sylvester:
        n_negative - n_p - |A|, :mod:`solver.kkt`); when that inertia is undecided
        (a perturbed or off-diagonal pivot) the penalty count
        (:meth:`stability_index_penalty`); -1 if neither decides (e.g. exactly at a
        fold, where an eigenvalue vanishes). ``last_stability`` records which."""
        try:
            self.factorize_at(w, lam, active)
        except StepFailure as exc:
            idx, inn = -1, Inertia(0, 0, 0, False, str(exc))
        else:
            idx, inn = self.kkt.index(np.asarray(active, dtype=bool))
        if idx >= 0:
            self.index_counts["inertia"] += 1
            self.last_stability = {"method": "inertia", "index": idx, "inertia": inn}
            return idx
        pen = self.stability_index_penalty(w, lam, active)
        self.index_counts["penalty" if pen >= 0 else "undecided"] += 1
        self.last_stability = {"method": "penalty", "index": pen, "inertia": inn}
        return pen

    def plate_force_slope(self, tz: np.ndarray, tlam: float) -> float:
        """dF/dDelta of the plate force F = sum of the plate multipliers along the
        branch, from the unit tangent (t_w, t_Delta): sum of t_pi over the plate rows
        / t_Delta (mu0 L_s per L_s); inf at a fold (t_Delta = 0)."""
        t_pi = np.asarray(tz[self.n_free :])
        num = float(np.sum(t_pi[self.is_plate]))
        if tlam == 0.0:
            return math.copysign(math.inf, num) if num else math.nan
        return num / float(tlam)

    def index_upper_bound(
        self, w, lam, active, index: int, mu_tol: float = 1e-8
    ) -> tuple[int, int]:
        """(upper bound of the index, number of weakly active rows).

        The index counts every active contact row as an equality; that is exact
        only under strict complementarity. Rows whose multiplier is below
        ``mu_tol`` times the largest (at least ``mu_tol``) are weakly active (a
        corner, the sulcus mouth): releasing them enlarges the constraint null
        space, so the index with them released (one more factorization, only at
        such points) is an upper bound and ``index`` the lower one. Returns
        (index, 0) when no row is weak, (-1, n_weak) when the bound is undecided.
        """
        act = np.asarray(active, dtype=bool)
        pi = np.asarray(w[self.n_free :])
        scale = max(float(np.max(np.abs(pi[act]), initial=0.0)), 1.0)
        weak = act & (pi <= mu_tol * scale)
        n_weak = int(np.count_nonzero(weak))
        if n_weak == 0 or index < 0:
            return index, n_weak
        released = act & ~weak
        try:
            self.factorize_at(w, lam, released)
        except StepFailure:
            return -1, n_weak
        upper, _ = self.kkt.index(released)
        return upper, n_weak

    def stability_index_penalty(self, w, lam, active, rho: float = 1e4) -> int:
        """Negative directions of the Hessian of the Lagrangian (bulk + skin) in u on
        the null space of the linearized incompressibility, the eliminated
        symmetry/anchor dofs and the active contact rows; -1 if undecided.

        Method (penalty + Sylvester, fast enough for every point): the count of
        negative pivots of a diagonal-pivoting (symmetric-mode SuperLU, so
        P A P^T = L D L^T) factorization of A = K + rho s (B^T D^-1 B + C_A^T C_A),
        K the u-u block, B the u-p coupling, D the lumped pressure mass scaled to
        unit mean (any SPD weight has the same null space), s = max|diag K|. For rho
        large the negative eigenvalues of A are those of K on the null space. A
        factorization that pivoted off the diagonal or has a pivot below 1e-13 of the
        largest is reported as -1. :func:`solver.stability.constrained_index` (exact
        KKT inertia) is the reference; see the tests.
        """
        z = self.full_z(w)
        nu = self.mp.n_u
        H = sp.csr_matrix(self.mp.hessian(z) + self._H_skin)
        fu = self.free[self.free < nu]
        K = H[fu][:, fu]
        Bc = H[nu:, :][:, fu]
        dl = np.asarray(self.mp.mass_p().sum(axis=1)).ravel()
        act = np.asarray(active, dtype=bool)
        Ca = self.C[np.flatnonzero(act)][:, : fu.size]
        s = abs(K.diagonal()).max()
        A = K + (rho * s) * (Bc.T @ sp.diags(dl.mean() / dl) @ Bc + Ca.T @ Ca)
        try:
            lu = spla.splu(
                sp.csc_matrix(A),
                permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.0,
                options={"SymmetricMode": True},
            )
        except RuntimeError:
            return -1
        if not np.array_equal(lu.perm_r, lu.perm_c):
            return -1
        d = lu.U.diagonal()
        if np.min(np.abs(d)) < 1e-13 * np.max(np.abs(d)):
            return -1
        return int(np.count_nonzero(d < 0))

    def stability_index_kkt(self, w, lam, active):
        """The same index from CORE's exact KKT inertia
        (:func:`solver.stability.constrained_index`), a StabilityResult."""
        z = self.full_z(w)
        H = sp.csr_matrix(self.mp.hessian(z) + self._H_skin)
        n = self.mp.n
        fixed = np.setdiff1d(np.arange(self.mp.n_u), self.free)
        rows = [
            sp.csr_matrix(
                (np.ones(fixed.size), (np.arange(fixed.size), fixed)),
                shape=(fixed.size, n),
            )
        ]
        act = np.asarray(active, dtype=bool)
        if np.any(act):
            rows.append(sp.csr_matrix(self.ineq.rows[np.flatnonzero(act)]))
        return constrained_index(H, sp.vstack(rows).tocsr(), n_pressure=self.mp.n_p)


# ---------------------------------------------------------------- loading path


@dataclass
class StripBranch(Branch):
    """A strip branch plus what is needed to resume it: ``restart`` holds the
    continuation states w, Delta, tangents and active sets of every point and the
    scene parameters (written by :mod:`sulcus_lab.branch_io`)."""

    restart: dict[str, Any] | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    samples: dict[str, Any] | None = None
    stats: dict[str, Any] = field(default_factory=dict)


QUICK_MESH = {"h_min_factor": 1.5, "alpha": 0.3, "h_max_W": 0.5}


def quick_mesh(W: float = W_DEFAULT) -> dict[str, float]:
    """The documented coarse mesh of ``--quick``: h_min = l_r/1.5, element size
    0.3 r away from the corner (r the distance to X = (0, W)) as on the full mesh,
    but at most W/2 — 4.3k unknowns at B = 1e-7 (full mesh, h_min = l_r/10: 7.3k).
    A coarser far field (0.4 r) loses the loading fold at B = 1e-7 (measured). Its
    error against the full mesh is charted by ``benchmarks/solver_speed.py``."""
    return {
        "h_min_factor": QUICK_MESH["h_min_factor"],
        "alpha": QUICK_MESH["alpha"],
        "h_max": QUICK_MESH["h_max_W"] * W,
    }


def strip_mesh(
    B: float,
    *,
    W: float = W_DEFAULT,
    h_min_factor: float = 10.0,
    alpha: float = 0.3,
    h_max: float | None = None,
):
    """Mesh of the right half-slab graded toward X = (0, W) with h_min = l_r /
    h_min_factor, l_r = B^(1/3)."""
    l_r = B ** (1.0 / 3.0)
    h_max = max(W / 3.0, l_r / h_min_factor) if h_max is None else h_max
    return graded_rect(
        0.5, W, focus=(0.0, W), h_min=l_r / h_min_factor, alpha=alpha, h_max=h_max
    )


def bend_into_horseshoe(
    prob: StripProblem,
    *,
    theta_end: float = 0.45 * math.pi,
    k0: float = 100.0,
    decades: float = 10.0,
    tol: float = 1e-9,
) -> tuple[np.ndarray, float, np.ndarray, list[dict[str, Any]]]:
    """Steps 1-2 of the loading path (module docstring): Rivlin's bent state with
    half angle ``theta_end``, plates touching the outer surface's largest x1, end
    springs released from k0 over ``decades`` decades (two steps per decade) to 0.

    Returns (w, Delta_0, active, log) with log one dict per spring step.
    """
    W = float(np.ptp(prob.mp.mesh.p[1]))
    alpha = 2.0 * theta_end
    u_fun, p_fun = rivlin_fields(alpha, W)
    z = prob.mp.state(u_fun, p_fun)
    delta0 = 2.0 * float(prob.mp.positions(z, "outer")[:, 0].max())
    prob.spring_target = z[prob.end_dofs].copy()
    w = prob.state_from_z(z)
    act = np.zeros(prob.m, dtype=bool)
    ks = [k0 * 10.0 ** (-j / 2.0) for j in range(int(2 * decades) + 1)] + [0.0]
    log = []
    for k in ks:
        prob.spring_k = k
        c = solve_at(prob, w, delta0, act, tol=tol, max_iter=30)
        log.append(
            {
                "k": k,
                "converged": c.converged,
                "iterations": c.iterations,
                "message": c.message,
            }
        )
        if not c.converged:
            prob.spring_k = 0.0
            raise StepFailure(f"spring release failed at k={k:g}: {c.message}")
        w, act = c.z, c.active
    prob.spring_k = 0.0
    return w, delta0, act, log


# ---------------------------------------------------------------- diagram analysis


def _interp(x: np.ndarray, y: np.ndarray, xq: np.ndarray) -> np.ndarray:
    o = np.argsort(x)
    return np.interp(xq, x[o], y[o], left=np.nan, right=np.nan)


def _fold_and_unloading(branch: Branch) -> tuple[int | None, int | None, list]:
    """Point indices of the loading fold (the first fold) and of the unloading
    event (largest Delta after it, once the branch has turned back), and the turning
    events after the fold; None where absent."""
    ev = getattr(branch, "events", [])
    folds = [e for e in ev if e["kind"] == "fold"]
    if not folds:
        return None, None, []
    iL = folds[0]["point_index"]
    later = [
        e
        for e in ev
        if e["point_index"] > iL and (e["kind"] == "fold" or e.get("reverses"))
    ]
    if not later:
        return iL, None, []
    d = branch.column("delta")
    return iL, iL + int(np.argmax(d[iL:])), later


def analyse_branch(branch: Branch, n_barrier: int = 5) -> dict[str, Any]:
    """Fold/corner bookkeeping of one S-curve (see :class:`StripResult`).

    The loading fold is the first fold met while Delta decreases from the start. The
    unloading event (the T point) is the point of largest Delta on the branch after
    it: the end of the self-contacting branch traced upward in Delta. Corners are
    located one contact node at a time, so near it the discrete branch can be a
    sawtooth of reversing corners and folds; ``first_reversal_Delta`` and
    ``n_reversals`` (events where dDelta/ds turns from + to - after the loading fold)
    describe it. Top branch: points before the loading fold; middle: between it and
    the unloading event.
    """
    ev = getattr(branch, "events", [])
    pts = branch.points
    d = branch.column("delta")
    out: dict[str, Any] = {
        "B": branch.B,
        "loading_fold": None,
        "unloading": None,
        "energy_barrier": None,
    }
    iL, iU, later = _fold_and_unloading(branch)
    if iL is None:
        return out
    pL = pts[iL]
    out["loading_fold"] = {"Delta": pL.delta, "h": pL.h, "strain_X0": pL.strain_x0}
    if iU is None:
        return out
    pU = pts[iU]
    at_U = [e for e in ev if e["point_index"] == iU]
    kind_U = at_U[0]["kind"] if at_U else pU.label
    top = slice(0, iL + 1)
    mid = slice(iL, iU + 1)
    dt, et = d[top], branch.column("energy")[top]
    samples = getattr(branch, "samples", None) or {}
    if samples.get("strain_X0_top_at_unloading") is not None:
        s_top = samples["strain_X0_top_at_unloading"]
    else:
        s_top = _interp(dt, branch.column("strain_x0")[top], np.array([pU.delta]))[0]
    out["unloading"] = {
        "kind": kind_U,
        "Delta": pU.delta,
        "first_reversal_Delta": float(d[later[0]["point_index"]]),
        "n_reversals": len(later),
        "h": pU.h,
        "strain_X0": pU.strain_x0,
        "strain_X0_smooth": float(s_top),
        "max_strain_free": pU.max_strain_free,
    }
    if samples.get("dE") is not None:
        out["energy_barrier"] = {
            "fractions": list(samples["fractions"]),
            "Delta": list(samples["Delta"]),
            "dE": list(samples["dE"]),
            "method": "fixed-Delta Newton on both branches",
        }
        return out
    fr = np.linspace(0.0, 1.0, n_barrier)
    dq = pL.delta + fr * (pU.delta - pL.delta)
    e_top = _interp(dt, et, dq)
    e_mid = _interp(d[mid], branch.column("energy")[mid], dq)
    out["energy_barrier"] = {
        "fractions": fr.tolist(),
        "Delta": dq.tolist(),
        "dE": (e_mid - e_top).tolist(),
        "method": "linear interpolation along the branches",
    }
    return out


def sample_branches(
    prob: StripProblem, branch: Branch, states: list[tuple], n_barrier: int = 5
) -> dict[str, Any] | None:
    """Energies of the top (smooth, stable) and middle (pendant) branches at Delta
    evenly between the loading fold and the unloading event, each by Newton at fixed
    Delta from the branch's nearest stored state (so no interpolation error), and
    the strain at X = 0 on the top branch at the unloading Delta. The barrier is
    E_mid - E_top (0 at the fold by definition)."""
    an = analyse_branch(branch)
    if an["unloading"] is None:
        return None
    iL, iU, _ = _fold_and_unloading(branch)
    d = branch.column("delta")
    dL, dU = d[iL], d[iU]
    fr = np.linspace(0.0, 1.0, n_barrier)
    dq = dL + fr * (dU - dL)

    def at(delta: float, lo: int, hi: int, stable: bool):
        """Newton at fixed Delta from the nearest state of points lo..hi; None if it
        fails or lands on the other branch (index 0 wanted on the top branch, > 0
        on the middle one: for small B the two are close and Newton can slide)."""
        j = lo + int(np.argmin(np.abs(d[lo : hi + 1] - delta)))
        w, _, _, _, act = states[j]
        c = solve_at(prob, w, delta, act, tol=1e-9, max_iter=25)
        if not c.converged:
            return None
        idx = prob.stability_index(c.z, c.lam, c.active)
        if (idx == 0) != stable:
            return None
        return prob.measures(c.z, c.lam, c.active)

    e_mid_branch = branch.column("energy")[iL : iU + 1]
    d_mid_branch = d[iL : iU + 1]
    e_top, e_mid, dE, how = [], [], [], []
    s_top_U = None
    for f, dv in zip(fr, dq, strict=True):
        if f == 0.0:
            e = branch.points[iL].energy
            e_top.append(e)
            e_mid.append(e)
            dE.append(0.0)
            how.append("fold")
            continue
        mt = at(dv, 0, iL - 1, stable=True)
        if f == 1.0:
            em, h = branch.points[iU].energy, "corner point"
        else:
            r = at(dv, iL + 1, iU, stable=False)
            em, h = (None, "") if r is None else (r["energy"], "newton")
            if em is None:  # the middle branch is densely sampled: interpolate
                em = float(_interp(d_mid_branch, e_mid_branch, np.array([dv]))[0])
                h = "interpolated"
        et = None if mt is None else mt["energy"]
        e_top.append(et)
        e_mid.append(em)
        dE.append(None if et is None or em is None or em != em else em - et)
        how.append(h)
        if f == 1.0 and mt is not None:
            s_top_U = mt["strain_x0"]
    return {
        "fractions": fr.tolist(),
        "Delta": dq.tolist(),
        "E_top": e_top,
        "E_mid": e_mid,
        "dE": dE,
        "E_mid_method": how,
        "strain_X0_top_at_unloading": s_top_U,
    }


def extrapolate_B(
    B: Sequence[float], values: Sequence[float], B_max: float = math.inf
) -> dict[str, Any]:
    """Limit B -> 0 of a strain, with the order of convergence estimated from the
    data (no assumed exponent), over the values with B <= ``B_max`` (the asymptotic
    range; all of them if fewer than two qualify).

    Model s(B) = s0 + c l^q with l = B^(1/3) the regularization length (L_s units),
    fitted by least squares with q free (``scipy.optimize.curve_fit``; standard
    errors from its covariance, scaled by the residual variance) when at least four
    values qualify; with three the model is solved exactly (no error known); with
    two only a plateau is reported. The fit is used (``method`` "power law") when
    the data are monotone in B, it converges with 0.1 <= q <= 10 and its limit lies
    within 3 last changes of the smallest-B value; else ``method`` is "plateau"
    (e.g. data that level off and turn up): the limit is the value at the
    smallest B and its error the last change between the two smallest B (the data
    have not shown a convergence order). ``residuals`` (data - model) are returned
    for the charts.
    """
    from scipy.optimize import curve_fit

    Ba = np.asarray(B, float)
    y_all = np.asarray(values, float)
    ok = np.isfinite(y_all)
    if np.count_nonzero(ok & (Ba <= B_max)) >= 2:
        ok &= Ba <= B_max
    order = np.argsort(Ba[ok])[::-1]
    Bu, y = Ba[ok][order], y_all[ok][order]
    out: dict[str, Any] = {
        "fit": "s0 + c l_r^q, q estimated",
        "n": int(Bu.size),
        "B_used": Bu.tolist(),
        "limit": None,
        "stderr": None,
    }
    if Bu.size < 2:
        out["note"] = "needs at least two B values"
        return out
    l = Bu ** (1.0 / 3.0)
    plateau, last_change = float(y[-1]), float(abs(y[-1] - y[-2]))
    out.update(plateau=plateau, last_change=last_change)
    fit = None
    if Bu.size >= 3:

        def model(x, s0, c, q):
            return s0 + c * x**q

        try:
            p, cov = curve_fit(
                model, l, y, p0=(plateau, (y[0] - plateau) / l[0], 1.0),
                maxfev=20000,
            )  # fmt: skip
            resid = y - model(l, *p)
            err = None
            if Bu.size >= 4 and np.all(np.isfinite(cov)):
                err = np.sqrt(np.diag(cov))
            fit = (p, err, resid)
        except (RuntimeError, ValueError):
            fit = None
    if fit is not None:
        (s0, c, q), err, resid = fit
        out.update(
            power_law={
                "limit": float(s0), "slope": float(c), "exponent_in_l_r": float(q),
                "limit_stderr": None if err is None else float(err[0]),
                "exponent_stderr": None if err is None else float(err[2]),
            },
            residuals=resid.tolist(),
        )  # fmt: skip
        steps = np.diff(y)
        monotone = bool(np.all(steps > 0) or np.all(steps < 0))
        good = (
            monotone
            and 0.1 <= q <= 10.0
            and abs(s0 - plateau) <= 3.0 * max(last_change, 1e-12)
        )
        if good:
            out.update(
                method="power law", limit=float(s0), slope=float(c),
                exponent_in_l_r=float(q),
                stderr=None if err is None else float(err[0]),
            )  # fmt: skip
            return out
    out.update(method="plateau", limit=plateau, stderr=last_change)
    return out


@dataclass
class StripResult:
    """Branches for each B and their analysis.

    ``summary()``: per B the folds and corners (Delta, h, strain at X = 0), the
    loading fold and unloading corner strains, the energy barrier at Delta evenly
    between them; over B the extrapolated limits of the loading-fold strain
    (``biot_limit``, target 0.456) and of the largest free-surface strain at the
    unloading corner (``t_point_limit``, target 0.354).
    """

    branches: list[StripBranch]
    parameters: dict[str, Any]
    wall_time_s: float = 0.0

    def analyses(self) -> list[dict[str, Any]]:
        return [analyse_branch(b) for b in self.branches]

    def summary(self) -> dict[str, Any]:
        an = self.analyses()
        folds, corners, barrier = [], [], []
        for b, a in zip(self.branches, an, strict=True):
            for e in b.events:
                p = b.points[e["point_index"]]
                rec = {
                    "B": b.B,
                    "kind": e["kind"],
                    "Delta": p.delta,
                    "h": p.h,
                    "strain_X0": p.strain_x0,
                    "index": p.index,
                }
                if e["kind"] == "fold":
                    # the index on each side (at the fold itself the Hessian is
                    # singular: the count there is not the branch's)
                    i = e["point_index"]
                    rec["index_sides"] = [
                        b.points[j].index if 0 <= j < len(b.points) else None
                        for j in (i - 1, i + 1)
                    ]
                    folds.append(rec)
                else:
                    rec.update(
                        reverses=bool(e.get("reverses")),
                        max_strain_free=p.max_strain_free,
                        detail=e.get("detail", ""),
                    )
                    corners.append(rec)
            if a["energy_barrier"] is not None:
                barrier.append({"B": b.B, **a["energy_barrier"]})
        Bs = [a["B"] for a in an]
        lf = [
            a["loading_fold"]["strain_X0"] if a["loading_fold"] else math.nan
            for a in an
        ]
        uf = [
            a["unloading"]["max_strain_free"] if a["unloading"] else math.nan
            for a in an
        ]
        us = [
            a["unloading"]["strain_X0_smooth"] if a["unloading"] else math.nan
            for a in an
        ]
        dT = [a["unloading"]["Delta"] if a["unloading"] else math.nan for a in an]
        # fit the asymptotic range only: for B >= 1e-8 the unloading corner starts
        # on several nodes at once and the strains are far from the trend
        biot = extrapolate_B(Bs, lf, B_max=FIT_B_MAX)
        tpt = extrapolate_B(Bs, uf, B_max=FIT_B_MAX)
        # the T point read as the paper's middle curve: the smooth branch's strain
        # at X = 0 at Delta_T, and Delta_T itself (largest Delta after the turn)
        t_smooth = extrapolate_B(Bs, us, B_max=FIT_B_MAX)
        t_delta = extrapolate_B(Bs, dT, B_max=FIT_B_MAX)
        for rec, target in (
            (biot, BIOT_STRAIN),
            (tpt, T_POINT_STRAIN),
            (t_smooth, T_POINT_STRAIN),
        ):
            rec["target"] = target
            rec["error"] = None if rec["limit"] is None else rec["limit"] - target
        return {
            "B": Bs,
            "folds": folds,
            "corners": [c for c in corners if c["reverses"]],
            "n_corners": len(corners),
            "energy_barrier": barrier,
            "loading_fold_strain": lf,
            "unloading_max_strain_free": uf,
            "unloading_strain_X0_smooth": us,
            "biot_limit": biot,
            "t_point_limit": tpt,
            "t_point": [
                {
                    "B": a["B"],
                    "Delta_T": a["unloading"]["Delta"],
                    "kind": a["unloading"]["kind"],
                    "first_reversal_Delta": a["unloading"]["first_reversal_Delta"],
                    "n_reversals": a["unloading"]["n_reversals"],
                    "strain_X0_smooth": a["unloading"]["strain_X0_smooth"],
                }
                for a in an
                if a["unloading"]
            ],
            "t_point_smooth_strain_limit": t_smooth,
            "t_point_Delta_limit": t_delta,
            "status": [b.status for b in self.branches],
            "messages": [b.message for b in self.branches],
            "wall_time_s": self.wall_time_s,
            "wall_time_per_B_s": [b.wall_time_s for b in self.branches],
            "unknowns": [b.n_unknowns for b in self.branches],
            "parameters": self.parameters,
        }

    def arrays(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for i, b in enumerate(self.branches):
            out[f"B_{i}"] = {
                "B": (np.float64(b.B), "mu0 L_s^3"),
                "delta": (b.column("delta"), "L_s"),
                "h": (b.column("h"), "L_s"),
                "energy": (b.column("energy"), "mu0 L_s^2"),
                "plate_force": (b.column("plate_force"), "mu0 L_s"),
                "index": (b.column("index"), "1"),
                "strain_x0": (b.column("strain_x0"), "1"),
                "max_strain_free": (b.column("max_strain_free"), "1"),
            }
        return out


# ---------------------------------------------------------------- driver


def _label(p: ContinuationPoint) -> str:
    return p.label if p.label in ("fold", "corner") else "regular"


def trace_strip(
    B: float,
    *,
    W: float = W_DEFAULT,
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    h_min_factor: float = 10.0,
    alpha: float = 0.3,
    h_max: float | None = None,
    theta_end: float = 0.45 * math.pi,
    ds: float = 0.05,
    ds_max: float = 1.0,
    max_steps: int = 600,
    max_wall_s: float = 1800.0,
    overshoot: float = 0.5,
    keep_restart: bool = True,
    progress: Callable[[int, int | None, str], None] | None = None,
    start: tuple[np.ndarray, float, np.ndarray, tuple[np.ndarray, float]] | None = None,
    seen_before: dict[str, float | None] | None = None,
    linear_solver: str | None = None,
    stop_at_fold: bool = False,
    stop_past_unloading: float | None = None,
    corners: str = "locate",
) -> StripBranch:
    """One S-curve for skin stiffness B (loading path of the module docstring).

    ``start = (w, Delta, active, (t_w, t_Delta))`` resumes from a stored point
    instead of bending the flat strip (see :func:`resume_strip`); ``seen_before``
    the loading fold / unloading Delta already passed (for the stop rule).

    The run stops (status "complete") once, after the unloading (reversing) event,
    Delta has decreased below the loading fold's Delta by ``overshoot`` times the
    width of the hysteresis interval; "stopped" on ``max_steps``/``max_wall_s``;
    "failed" with the reason otherwise. Every computed point is kept.
    ``stop_at_fold``: stop at the located loading fold (status "stopped", message
    "loading fold reached"; for convergence studies of the fold alone).
    ``stop_past_unloading``: stop (status "stopped", "past the unloading event") once
    Delta has fallen this far below the largest Delta met after the turn (for studies
    of the T point alone). ``corners``: see :func:`pseudo_arclength` ("locate": one
    contact node at a time).
    """
    if not (np.isfinite(B) and 0 < B < 1e-2):
        raise SolverInputError(f"B: expected a skin stiffness in (0, 1e-2), got {B!r}")
    t0 = time.perf_counter()
    prob = StripProblem(
        strip_mesh(B, W=W, h_min_factor=h_min_factor, alpha=alpha, h_max=h_max),
        B,
        element=element,
        kappa=kappa,
        linear_solver=linear_solver,
    )
    branch = StripBranch(B=B, aspect_ratio=1.0 / W, n_unknowns=prob.size)
    states: list[tuple] = []
    direction: float | tuple[np.ndarray, float] = -1.0
    if start is not None:
        w, delta0, act, direction = start
        w = np.asarray(w, dtype=float)
        if w.shape != (prob.size,):
            raise SolverInputError(
                f"start: state of shape {w.shape} does not fit this mesh "
                f"({prob.size} unknowns); resume with the stored scene parameters"
            )
        act = np.asarray(act, dtype=bool)
        direction = (np.asarray(direction[0], float), float(direction[1]))
    else:
        try:
            w, delta0, act, _ = bend_into_horseshoe(prob, theta_end=theta_end)
        except StepFailure as exc:
            branch.status, branch.message = "failed", str(exc)
            branch.wall_time_s = time.perf_counter() - t0
            return branch
    seen = {"fold": None, "unload": None, "prev_tl": None, "top": -math.inf}
    if seen_before:
        seen.update(seen_before)

    def on_point(p: ContinuationPoint) -> str | None:
        m = prob.measures(p.z, p.lam, p.active)
        idx = prob.stability_index(p.z, p.lam, p.active)
        upper, n_weak = prob.index_upper_bound(p.z, p.lam, p.active, idx)
        branch.points.append(
            StatePoint(
                index=idx,
                index_upper=upper,
                n_weak=n_weak,
                plate_force_slope=prob.plate_force_slope(p.tz, p.tlam),
                label=_label(p),
                **m,
            )
        )
        states.append((p.z, p.lam, p.tz, p.tlam, p.active))
        if progress is not None:
            progress(
                len(branch.points),
                None,
                f"B={B:.0e} Delta={p.lam:.5f} strain0={m['strain_x0']:.3f}",
            )
        if time.perf_counter() - t0 > max_wall_s:
            return f"max_wall_s={max_wall_s:g} reached at Delta={p.lam:.6g}"
        if seen["fold"] is None and p.label == "fold":
            seen["fold"] = p.lam
            if stop_at_fold:
                return "loading fold reached"
        if (
            seen["fold"] is not None
            and seen["unload"] is None
            and seen["prev_tl"] is not None
            and seen["prev_tl"] > 0 > p.tlam
        ):
            seen["unload"] = p.lam
        seen["prev_tl"] = p.tlam
        if seen["unload"] is not None:
            seen["top"] = max(seen["top"], p.lam)
            if (
                stop_past_unloading is not None
                and p.lam < seen["top"] - stop_past_unloading
            ):
                return "past the unloading event"
            width = seen["unload"] - seen["fold"]
            if p.lam < seen["fold"] - overshoot * abs(width):
                return "done"
        return None

    res = pseudo_arclength(
        prob,
        w,
        delta0,
        active0=act,
        direction=direction,
        ds=ds,
        ds_min=1e-7,
        ds_max=ds_max,
        lam_min=0.02,
        max_steps=max_steps,
        tol=1e-9,
        max_iter=15,
        callback=on_point,
        corners=corners,
    )
    branch.samples = None
    _finish(
        branch,
        res,
        states,
        prob,
        B,
        W,
        element,
        kappa,
        h_min_factor,
        alpha,
        h_max,
        theta_end,
        keep_restart,
    )
    try:
        branch.samples = sample_branches(prob, branch, states)
    except (StepFailure, IndexError, ValueError) as exc:
        branch.message += f"; barrier sampling failed: {exc}"
    branch.wall_time_s = time.perf_counter() - t0
    branch.stats = {
        "linear_solver": prob.linear_solver,
        "n_factorizations": prob.n_factorizations,
        "n_analyses": prob.kkt.fact.n_analyses,
        "n_points": len(branch.points),
        "n_steps": len(res.steps),
        "n_rejected": res.n_rejected,
        "index_from": dict(prob.index_counts),
    }
    return branch


def _finish(
    branch,
    res: ContinuationResult,
    states,
    prob,
    B,
    W,
    element,
    kappa,
    h_min_factor,
    alpha,
    h_max,
    theta_end,
    keep_restart,
) -> None:
    if res.status == "stopped" and res.message == "done":
        branch.status, branch.message = (
            "complete",
            (
                "traversed the S-curve: loading fold, unloading event, back below the "
                "loading fold"
            ),
        )
    else:
        branch.status = "failed" if res.status == "failed" else "stopped"
        branch.message = res.message
    branch.events = [
        {
            "kind": e.kind,
            "Delta": e.lam,
            "point_index": e.point_index,
            "detail": e.detail,
            "reverses": e.reverses,
        }
        for e in res.events
    ]
    if keep_restart and states:
        branch.restart = {
            "w": np.array([s[0] for s in states]),
            "delta": np.array([s[1] for s in states]),
            "tangent_w": np.array([s[2] for s in states], dtype=np.float32),
            "tangent_delta": np.array([s[3] for s in states]),
            "active": np.array([s[4] for s in states]),
            "scene": "strip",
            "B": B,
            "W": W,
            "element": element,
            "kappa": kappa,
            "h_min_factor": h_min_factor,
            "alpha": alpha,
            "h_max": math.nan if h_max is None else float(h_max),
            "theta_end": theta_end,
            "n_unknowns": prob.size,
        }


def _stored_h_max(restart: dict[str, Any]) -> float | None:
    """The restart record's h_max (NaN or absent: the default rule)."""
    h = float(restart.get("h_max", math.nan))
    return h if math.isfinite(h) else None


def _seen(branch: Branch) -> dict[str, float | None]:
    """Loading fold / unloading Delta already passed on ``branch`` (stop rule)."""
    an = analyse_branch(branch)
    out: dict[str, float | None] = {"fold": None, "unload": None, "prev_tl": None}
    if an["loading_fold"]:
        out["fold"] = an["loading_fold"]["Delta"]
    if an["unloading"]:
        out["unload"] = an["unloading"]["Delta"]
    r = getattr(branch, "restart", None)
    if r is not None and len(r["tangent_delta"]):
        out["prev_tl"] = float(r["tangent_delta"][-1])
    return out


def resume_strip(
    restart: dict[str, Any],
    index: int,
    *,
    reverse: bool = False,
    prior: Branch | None = None,
    **options: Any,
) -> StripBranch:
    """Continue a stored branch from its point ``index`` (``branch.restart`` as
    written by :mod:`sulcus_lab.branch_io`), along the stored tangent (or against
    it with ``reverse``), with the stored scene parameters.

    With ``prior`` (the stored branch itself, resumed from its last point) the
    result is the whole branch: prior points, then the new ones (events, restart
    arrays and wall time joined), and the stop rule knows the folds already passed.
    """
    n = len(restart["delta"])
    if not -n <= index < n:
        raise SolverInputError(
            f"index: expected a point index in [0, {n}), got {index}"
        )
    sign = -1.0 if reverse else 1.0
    start = (
        restart["w"][index],
        float(restart["delta"][index]),
        restart["active"][index],
        (
            sign * np.asarray(restart["tangent_w"][index], float),
            sign * float(restart["tangent_delta"][index]),
        ),
    )
    params = {
        k: restart[k]
        for k in ("W", "element", "kappa", "h_min_factor", "alpha", "theta_end")
        if k in restart
    }
    if _stored_h_max(restart) is not None:
        params["h_max"] = _stored_h_max(restart)
    params.update(options)
    if prior is not None:
        params.setdefault("seen_before", _seen(prior))
    more = trace_strip(float(restart["B"]), start=start, **params)
    if prior is None:
        return more
    return join_branches(prior, more, index)


def join_branches(first: Branch, more: StripBranch, index: int) -> StripBranch:
    """``first`` up to its point ``index`` followed by ``more`` (which starts at that
    point, so its first point is dropped)."""
    k = (index % len(first.points)) + 1
    out = StripBranch(
        B=first.B,
        aspect_ratio=first.aspect_ratio,
        points=list(first.points[:k]) + list(more.points[1:]),
        status=more.status,
        message=more.message + " (resumed)",
        wall_time_s=first.wall_time_s + more.wall_time_s,
        n_unknowns=more.n_unknowns,
    )
    ev = [e for e in getattr(first, "events", []) if e["point_index"] < k]
    for e in more.events:
        if e["point_index"] >= 1:
            ev.append({**e, "point_index": e["point_index"] - 1 + k})
    out.events = ev
    r1, r2 = getattr(first, "restart", None), more.restart
    if r1 is not None and r2 is not None:
        out.restart = dict(r2)
        for key in ("w", "delta", "tangent_w", "tangent_delta", "active"):
            out.restart[key] = np.concatenate(
                [np.asarray(r1[key])[:k], np.asarray(r2[key])[1:]]
            )
    out.samples = more.samples
    if out.samples is None and r1 is not None and out.restart is not None:
        prob = StripProblem(
            strip_mesh(
                out.B,
                W=float(out.restart.get("W", W_DEFAULT)),
                h_min_factor=float(out.restart["h_min_factor"]),
                alpha=float(out.restart["alpha"]),
                h_max=_stored_h_max(out.restart),
            ),
            out.B,
            element=str(out.restart["element"]),
            kappa=float(out.restart["kappa"]),
        )
        states = list(
            zip(
                out.restart["w"],
                out.restart["delta"],
                out.restart["tangent_w"],
                out.restart["tangent_delta"],
                out.restart["active"],
                strict=True,
            )
        )
        try:
            out.samples = sample_branches(prob, out, states)
        except (StepFailure, IndexError, ValueError):
            out.samples = None
    return out


def solve(
    B: float | Sequence[float] = 1e-7,
    *,
    quick: bool = False,
    element: str = "p2p1-aug",
    progress: Callable[[int, int | None, str], None] | None = None,
    **options: Any,
) -> StripResult:
    """Bifurcation diagrams of the bent strip for each skin stiffness B.

    Parameters
    ----------
    B : one value or a sequence (mu0 L_s^3), each in (0, 1e-2).
    quick : the coarse mesh of :func:`quick_mesh` (h_min = l_r/1.5) for a fast look.
    element : mixed pair (:mod:`solver.elements`).
    options : passed to :func:`trace_strip` (h_min_factor, alpha, theta_end, ...).
    progress : ``(done, total, message)`` callback.
    """
    Bs = [float(B)] if np.isscalar(B) else [float(b) for b in B]
    if not Bs:
        raise SolverInputError("B: give at least one skin stiffness, e.g. 1e-7")
    for b in Bs:
        if not (np.isfinite(b) and 0 < b < 1e-2):
            raise SolverInputError(f"B: expected values in (0, 1e-2), got {b!r}")
    opts = dict(options)
    if quick:
        for k, v in quick_mesh(float(opts.get("W", W_DEFAULT))).items():
            opts.setdefault(k, v)
    t0 = time.perf_counter()
    branches = [
        trace_strip(b, element=element, progress=progress, **opts)
        for b in sorted(Bs, reverse=True)
    ]
    params = {
        "B": Bs,
        "element": element,
        "quick": quick,
        **{k: v for k, v in opts.items() if np.isscalar(v)},
    }
    return StripResult(branches, params, time.perf_counter() - t0)

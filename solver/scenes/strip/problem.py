"""The strip as a continuation problem in Delta: :class:`StripProblem`.

See :mod:`solver.scenes.strip` for the energy, the constraints, the continuation
state w = [z_free, pi] and the residual; lengths in L_s, energies in mu0 L_s^2. The
wiring (mixed problem, skin, contact rows, KKT) is the contact-scene base's
(:mod:`solver.scenes.contact_scene`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse as sp

from solver.contact import LinearInequalities
from solver.scenes.contact_scene import ContactScene
from solver.stability import (
    StabilityResult,
    constrained_index,
    counted,
    index_or_fallback,
    penalty_index,
    weak_rows,
    with_upper_bound,
)


class _KeptAnswers:
    """The last ``size`` answers of a function of a state (w, lam, active) and a
    key (what else it depends on), compared exactly; the states are copied."""

    def __init__(self, size: int = 4):
        self.size, self.rows = size, []

    def get(self, w, lam, active, key) -> Any:
        for w0, lam0, act0, key0, value in self.rows:
            if (lam0 == lam and key0 == key and np.array_equal(act0, active)
                    and np.array_equal(w0, w)):  # fmt: skip
                return value
        return None

    def put(self, w, lam, active, key, value) -> None:
        row = (np.array(w, copy=True), float(lam), np.array(active, copy=True), key,
               value)  # fmt: skip
        self.rows = [row, *self.rows[: self.size - 1]]


class StripProblem(ContactScene):
    """The strip as a continuation problem in Delta (see :mod:`solver.scenes.strip`):
    a :class:`~solver.scenes.contact_scene.ContactScene` with the skin on "upper"
    (mirrored at X1 = 0), u1 = 0 on "symmetry" and u2 = 0 at its lowest node (the
    anchor) eliminated, self-contact on "upper" and the plates on "outer", and
    springs on the "end" face (the loading path).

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
        self._tol: float | None = None
        super().__init__(mesh, B, element, kappa, linear_solver)
        self.index_counts = {"inertia": 0, "penalty": 0, "undecided": 0}
        # the last answers of stability_index and index_upper_bound: the
        # continuation asks for a point's index while its factorization is the
        # current one (before a fold search), its record asks again later
        self._index_memo = _KeptAnswers()
        self._upper_memo = _KeptAnswers()

    # --------------------------------------------------------------- scene hooks
    def build_skin(self) -> sp.spmatrix:
        self.skin = self.mirrored_skin("upper")
        return self.skin.hessian()

    def fixed_dofs(self) -> np.ndarray:
        """u1 on the symmetry line and u2 at its lowest node (the anchor)."""
        mp = self.mp
        sym = mp.boundary_dofs("symmetry", 0)
        d2s = mp.boundary_dofs("symmetry", 1)
        anchor = d2s[np.argmin(mp.node_X(d2s)[:, 1])]
        return np.union1d(sym, [anchor])

    def build_contact(self) -> LinearInequalities:
        return self.surface_contact("upper", "outer")

    def spring_dofs(self) -> np.ndarray:
        """The end face's u dofs: springs of the loading path."""
        mp = self.mp
        return np.concatenate([mp.boundary_dofs("end", 0), mp.boundary_dofs("end", 1)])

    # --------------------------------------------------------------- protocol
    def _grad_full(self, z: np.ndarray, lam: float = 0.0) -> np.ndarray:
        g = self.mp.gradient(z) + self.skin.gradient(z)
        if self.spring_k:
            g[self.end_dofs] += self.spring_k * (z[self.end_dofs] - self.spring_target)
        return g

    def hessian_free(self, z: np.ndarray) -> sp.csr_matrix:
        H = self.mp.hessian(z) + self._H_skin
        if self.spring_k:
            d = np.zeros(self.mp.n)
            d[self.end_dofs] = self.spring_k
            H = H + sp.diags(d)
        H = sp.csr_matrix(H)
        return H[self.free][:, self.free]

    NEWTON_TOL = 1e-9  # residual norm (mu0 L_s per L_s) accepted by the correctors

    def newton_tol(self) -> float:
        """The correctors' residual tolerance: ``NEWTON_TOL``, or twice the
        residual's round-off floor where that is larger.

        The skin force is evaluated from the first differences of u
        (:mod:`solver.skin`), so its floor is that of the differences (and of the
        displacements' own rounding), not eps ‖|K_s| |X|‖₂ of the former product
        K_s x, which grew as (l_r/h)³ (entries ~ B/h³). Measured at B = 1e-12,
        h_min = l_r/40 (the converged horseshoe): Newton reaches 5e-12 (the K_s x
        product gave 2.1e-9 at the same state, where the correctors had stalled at
        1.5-2.5e-9); the floor estimate :meth:`SkinOnState.force_round_off` at the
        reference state is far below NEWTON_TOL, so the tolerance is NEWTON_TOL.
        """
        if self._tol is None:
            self._tol = max(self.NEWTON_TOL, 2.0 * self.skin.force_round_off())
        return self._tol

    def _kkt_values(self, w, active) -> np.ndarray:
        """The KKT entries at (w, active): the hook :mod:`solver.flow.strip_flow`
        overrides (its metric term); the strip's parameter is not in them."""
        z = self.full_z(w)
        return self.kkt.data_parts(*self.mp.hessian_parts(z), active, self.spring_k)

    def kkt_values(self, w, lam, active) -> np.ndarray:
        return self._kkt_values(w, active)

    def _kkt_upper(self, w, active) -> np.ndarray:
        """The upper triangle of :meth:`_kkt_values` from the Hessian's halves
        (:meth:`solver.mixed.MixedProblem.hessian_half_parts`; gathered from the
        full entries where the mesh's kernels are not the affine ones): the hook
        :mod:`solver.flow.strip_flow` overrides with :meth:`_kkt_values`'s."""
        z = self.full_z(w)
        half = self.mp.hessian_half_parts(z)
        if half is None:
            return self.kkt.upper(self._kkt_values(w, active))
        return self.kkt.data_parts_upper(*half, active, self.spring_k)

    def kkt_upper_values(self, w, lam, active) -> np.ndarray:
        return self._kkt_upper(w, active)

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

    def solve_recent(self, w, lam, active, rhs) -> np.ndarray | None:
        """Solve with the last factorized Jacobian, made at another state (or
        spring), when it is of ``active`` or a low-rank update away: a chord step
        (:class:`solver.continuation.Corrector`); None when there is none."""
        act = np.asarray(active, dtype=bool)
        if not self.kkt.serves_stale(act):
            return None
        return self.kkt.solve(act, rhs)

    # --------------------------------------------------------------- outputs
    def measures(self, w, lam, active) -> dict[str, Any]:
        """Per-point observables (whole-slab energies, :mod:`solver.scenes.strip`)."""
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
        fold, where an eigenvalue vanishes). ``last_stability`` records which (a
        :class:`solver.stability.StabilityResult`); :mod:`solver.stability`
        decides."""
        act = np.asarray(active, dtype=bool)
        extra = self._reuse_extra()  # what else the Jacobian depends on
        res = self._index_memo.get(w, lam, act, extra)
        if res is not None:  # asked for before
            self.last_stability = res
            return res.index

        def factorized() -> StabilityResult:
            self.factorize_at(w, lam, act)
            return self.kkt.stability(act)

        def penalty() -> StabilityResult:
            return counted(self.stability_index_penalty(w, lam, act), "penalty")

        res = index_or_fallback(factorized, penalty)
        used = res.method == "penalty"
        key = "undecided" if not res.decided else "penalty" if used else "inertia"
        self.index_counts[key] += 1
        self.last_stability = res
        self._index_memo.put(w, lam, act, extra, res)
        return res.index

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
        space, so the index with them released (a low-rank update of this
        state's factorization, :mod:`solver.kkt`, or for many weak rows one more
        factorization) is an upper bound and ``index`` the lower one
        (:func:`solver.stability.with_upper_bound`). Returns (index, 0) when no
        row is weak, (-1, n_weak) when the bound is undecided. Computed also where
        ``index`` is undecided (-1): there a bound of 0 decides stability
        (:func:`solver.stability.is_stable`).
        """
        act = np.asarray(active, dtype=bool)
        key = (index, mu_tol, self._reuse_extra())
        out = self._upper_memo.get(w, lam, act, key)
        if out is not None:  # asked for before
            return out
        weak = weak_rows(w[self.n_free :], act, mu_tol)
        released = act & ~weak

        def upper() -> StabilityResult:
            self.factorize_at(w, lam, released)
            return self.kkt.stability(released)

        res = with_upper_bound(counted(index, "inertia"), weak,
                               lambda: index_or_fallback(upper))  # fmt: skip
        out = (res.index_upper, res.n_weak)
        self._upper_memo.put(w, lam, act, key, out)
        return out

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
        P = Bc.T @ sp.diags(dl.mean() / dl) @ Bc + Ca.T @ Ca
        return penalty_index(K, P, rho).index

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

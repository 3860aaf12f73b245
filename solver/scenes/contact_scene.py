"""The contact-scene base: a mixed incompressible body with a skin and contact rows
as a continuation problem in one load parameter (:class:`ContactScene`).

A scene is the energy

    E(z) = L(u, p) + E_skin(u),    L = 1/2 int (|F|^2 - 2) dA - int p (J - 1) dA

(:class:`solver.mixed.MixedProblem`, energies in mu0 per unit depth in the scene's
length unit; E_skin a constant quadratic form, (B/2) int |d^2x/dS^2|^2 dS) under
eliminated dofs and contact inequalities ``rows @ z <= rhs + lam drhs``
(:class:`solver.contact.LinearInequalities`), each with a multiplier pi >= 0.
Continuation state w = [z_free, pi] (pi for EVERY row, :mod:`solver.protocol`); the
full state is z = E w_z + lam g (g = 0 unless the parameter also moves eliminated
dofs, as the beam's plate does); residual

    r_z = (dE/dz)_free + C^T pi,    r_i = rhs_i(lam) - C_i z (active), pi_i (inactive),

and its Jacobian factorized in the symmetric KKT form of fixed pattern
(:class:`solver.kkt.FixedKKT`).

A scene supplies four hooks, called once by the constructor in this order:
:meth:`build_skin` (the skin's constant Hessian), :meth:`fixed_dofs`,
:meth:`build_contact` and :meth:`spring_dofs` (dofs that may carry a diagonal
spring term, default none), and the energy gradient :meth:`_grad_full` when it has
more than the bulk. Everything else of the protocol (state maps, residual,
parameter derivative, factorization reuse, solves, inner product) is here.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from solver.contact import LinearInequalities, plate_contact, self_contact
from solver.kkt import FixedKKT
from solver.mixed import MixedProblem
from solver.skin import SkinEnergy, SkinOnState
from solver.stability import StabilityResult

__all__ = ["ContactScene"]

#: reference X1 below which a surface node counts as on the mirror X1 = 0
ON_MIRROR = 1e-14


class ContactScene:
    """Mixed problem + skin + contact rows + fixed-pattern KKT (module docstring).

    Parameters
    ----------
    mesh : the scene's mesh with its named boundaries.
    B : skin stiffness (mu0 in the scene's units of length^3), >= 0.
    element, kappa : mixed pair and augmentation (:class:`MixedProblem`).
    linear_solver : backend of :mod:`solver.linsolve` (None: the default).

    Attributes set by the constructor: ``mp``, ``B``, ``_H_skin`` (n, n), ``free``,
    ``n_free``, ``ineq``, ``C`` (rows on the free dofs), ``m``, ``is_plate``,
    ``is_self`` (row kinds), ``end_dofs`` (spring dofs), ``spring_k``,
    ``spring_target``, ``g`` (parameter direction of z, None: none), ``kkt``.
    """

    #: set by a scene whose parameter moves eliminated dofs (z = E w + lam g)
    g: np.ndarray | None = None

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
        self._H_skin = self.build_skin()
        self.free = np.setdiff1d(np.arange(mp.n), self.fixed_dofs())
        self.n_free = self.free.size
        self.ineq = self.build_contact()
        self.C = sp.csr_matrix(self.ineq.rows[:, self.free])
        self._CT = sp.csr_matrix(self.C.T)  # Cᵀ once (C.T is a new matrix per call)
        self._C_rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.m = self.ineq.m
        self.is_plate = np.asarray(self.ineq.kinds) == "plate"
        self.is_self = ~self.is_plate
        springs = self.spring_dofs()
        self.end_dofs = np.zeros(0, dtype=np.int64) if springs is None else springs
        self.spring_k = 0.0
        self.spring_target = np.zeros(self.end_dofs.size)  # target u values
        self.kkt = FixedKKT(
            *mp.hessian_pattern,
            self.free,
            sp.csr_matrix(self.ineq.rows),
            const=self._H_skin,
            diag_dofs=springs,
            n_pressure=mp.n_p,
            solver=linear_solver,
        )
        self._n_free_u = int(np.count_nonzero(self.free < mp.n_u))
        self.last_stability: StabilityResult | None = None

    # --------------------------------------------------------------- hooks
    def build_skin(self) -> sp.spmatrix:
        """Set up the skin; return its constant Hessian (n, n) in the full numbering."""
        raise NotImplementedError

    def fixed_dofs(self) -> np.ndarray:
        """The eliminated dofs (symmetry, supports, anchors, prescribed ends)."""
        raise NotImplementedError

    def build_contact(self) -> LinearInequalities:
        """The contact inequalities on the full state (kinds "self", "plate")."""
        raise NotImplementedError

    def spring_dofs(self) -> np.ndarray | None:
        """Dofs that may carry the diagonal spring term ``spring_k`` (None: none)."""
        return None

    # --------------------------------------------------------------- helpers
    def mirrored_skin(self, face: str) -> SkinOnState:
        """The skin (B/2) int |x''|^2 dX1 on ``face`` with the mirror ghost at X1 = 0
        (:class:`solver.skin.SkinEnergy`, ``symmetric_at_zero``) as a function of
        the full state; sets ``upper_X1`` to the face's reference X1."""
        mp = self.mp
        d1, d2 = mp.boundary_dofs(face, 0), mp.boundary_dofs(face, 1)
        X = mp.node_X(d1)
        self.upper_X1 = X[:, 0]
        return SkinEnergy(X[:, 0], self.B, symmetric_at_zero=True).on_state(
            d1, d2, X, mp.n
        )

    def surface_contact(
        self, self_face: str, plate_face: str, plate_off_mirror: bool = True
    ) -> LinearInequalities:
        """Self-contact x1 >= 0 on ``self_face`` (nodes off the mirror X1 = 0) stacked
        with the plate x1 <= lam/2 on ``plate_face`` (its nodes off the mirror, or
        all of them); sets ``self_X1``, the reference X1 of the self-contact rows."""
        mp, n = self.mp, self.mp.n
        d1u = mp.boundary_dofs(self_face, 0)
        Xu = mp.node_X(d1u)
        keep_u = Xu[:, 0] > ON_MIRROR
        sc = self_contact(d1u[keep_u], Xu[keep_u, 0], n)
        self.self_X1 = Xu[keep_u, 0]
        d1o = mp.boundary_dofs(plate_face, 0)
        Xo = mp.node_X(d1o)
        if plate_off_mirror:
            keep_o = Xo[:, 0] > ON_MIRROR
            return sc.stack(plate_contact(d1o[keep_o], Xo[keep_o, 0], n))
        return sc.stack(plate_contact(d1o, Xo[:, 0], n))

    # --------------------------------------------------------------- state maps
    @property
    def size(self) -> int:
        return self.n_free + self.m

    @property
    def n_free_u(self) -> int:
        return self._n_free_u

    def full_z(self, w: np.ndarray, lam: float = 0.0) -> np.ndarray:
        """The full state z (u with the eliminated dofs, p) of continuation state w
        (lam enters only where the scene has a parameter direction ``g``)."""
        if self.g is None:
            z = np.zeros(self.mp.n)
            z[self.free] = w[: self.n_free]
            return z
        z = lam * self.g
        z[self.free] += w[: self.n_free]
        return z

    def state_from_z(self, z: np.ndarray, pi: np.ndarray | None = None) -> np.ndarray:
        pi = np.zeros(self.m) if pi is None else pi
        return np.concatenate([z[self.free], pi])

    # --------------------------------------------------------------- protocol
    def _grad_full(self, z: np.ndarray, lam: float) -> np.ndarray:
        """dE/dz on the full state (the bulk; scenes add their skin, springs)."""
        return self.mp.gradient(z)

    def constraint_values(self, w, lam):
        gap = self.ineq.rhs_at(lam) - self.C @ w[: self.n_free]
        return gap, w[self.n_free :]

    def constraint_value(self, w, lam, i: int) -> tuple[float, float]:
        """Row i of :meth:`constraint_values` (gap, multiplier), from that row of
        C alone: a corner's switch equation evaluates one constraint."""
        row = self._C_rows.get(i)
        if row is None:
            lo, hi = self.C.indptr[i], self.C.indptr[i + 1]
            row = (self.C.indices[lo:hi].copy(), self.C.data[lo:hi].copy())
            self._C_rows[i] = row
        idx, val = row
        ineq = self.ineq
        gap = ineq.rhs[i] + float(lam) * ineq.drhs_dparam[i] - float(val @ w[idx])
        return float(gap), float(w[self.n_free + i])

    def residual(self, w, lam, active):
        z = self.full_z(w, lam)
        pi = w[self.n_free :]
        ru = self._grad_full(z, lam)[self.free] + self._CT @ pi
        gap = self.ineq.rhs_at(lam) - self.C @ w[: self.n_free]
        rc = np.where(active, gap, pi)
        return np.concatenate([ru, rc])

    def dres_dparam(self, w, lam, active):
        """dr/dlam where lam enters only the contact right-hand sides."""
        out = np.zeros(self.size)
        out[self.n_free :] = np.where(active, self.ineq.drhs_dparam, 0.0)
        return out

    @property
    def n_factorizations(self) -> int:
        return self.kkt.fact.n_factorizations

    @property
    def linear_solver(self) -> str:
        return self.kkt.solver

    def kkt_values(self, w, lam, active) -> np.ndarray:
        """Entries of the symmetric KKT matrix at (w, lam, active)."""
        z = self.full_z(w, lam)
        return self.kkt.data(self.mp.hessian_data(z), active, self.spring_k)

    def _reuse_extra(self) -> object:
        """What besides the state and the active set the Jacobian depends on."""
        return self.spring_k

    def factorize_at(self, w, lam, active) -> None:
        """Factorize the symmetric KKT matrix at (w, lam, active) unless the stored
        factorization serves it (:meth:`solver.kkt.FixedKKT.serves`: the same
        spring, a state within ``kkt.reuse_tol`` and the same active set or one a
        low-rank update reaches): the tangent at a converged point then reuses the
        factorization made there for the stability index, and a corner's two
        pieces share one."""
        act = np.asarray(active, dtype=bool)
        key = (act.tobytes(), self._reuse_extra(), w, float(lam))
        if self.kkt.takes_upper:
            up = self.kkt_upper_values
            self.kkt.factor_for(key, lambda: up(w, lam, act), upper=True)
        else:
            self.kkt.factor_for(key, lambda: self.kkt_values(w, lam, act))

    def kkt_upper_values(self, w, lam, active) -> np.ndarray:
        """The upper triangle's entries of :meth:`kkt_values` (what PARDISO is
        given): gathered here; a problem whose Hessian comes in halves
        (:meth:`solver.mixed.MixedProblem.hessian_half_parts`) assembles them
        directly."""
        return self.kkt.upper(self.kkt_values(w, lam, active))

    def jacobian_solve(self, w, lam, active, rhs):
        """Solve with the Jacobian at (w, lam, active) through the symmetric KKT
        factorization (:class:`solver.kkt.FixedKKT`)."""
        self.factorize_at(w, lam, active)
        return self.kkt.solve(np.asarray(active, dtype=bool), rhs)

    def inner(self, a, b):
        """Arclength inner product: Euclidean on the free u dofs (pressures and
        multipliers carry no length)."""
        nu = self._n_free_u
        # einsum, not np.dot: a BLAS ddot of 10^4 entries may start threads, which
        # took 8 ms a call instead of 7 us on the shared 2-core machine (measured;
        # 26 % of a strip diagram's time)
        return float(np.einsum("i,i->", a[:nu], b[:nu]))

    def norm2_r(self, f):
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.einsum("i,i->", f, f))  # inf if diverged: rejected

"""The active-set KKT matrix on a fixed sparsity pattern, factorized once per state.

A contact problem's continuation state is w = [z_f, π] (free dofs of the mixed
state, one multiplier per inequality row, see :mod:`solver.protocol`); its Jacobian
for active set A is

    J = [[H_f, Cᵀ], [−C_A; I_I]]      (H_f: Hessian on the free dofs, C: all rows).

J is not symmetric, but J x = r is equivalent to the symmetric system

    S [x_z; y] = [r_z − C_Iᵀ r_I; −r_A; r_I],    S = [[H_f, C_Aᵀ, 0], [C_A, 0, 0],
                                                     [0, 0, I_I]],

with x_π = y: the inactive multipliers decouple as an identity block. S keeps the
same sparsity pattern for every active set (the entries of inactive rows are stored
zeros), so its symbolic analysis is done once per problem and every Newton step is
one numeric refactorization on a precomputed pattern: the entries of H (given on the
mixed problem's own fixed pattern), of a constant matrix (the skin) and of a diagonal
(springs) are scattered into S by index maps computed here, with one ``np.bincount``.

Inertia (Sylvester): S has n_neg(S) = index + n_p + |A| negative eigenvalues, where
index is the number of negative directions of the Hessian of the Lagrangian on the
null space of the linearized incompressibility (n_p pressure rows) and the active
contact rows — the stability index of the state.

Another active set from the same factorization (low-rank update). Switching contact
row j (multiplier row r = n_f + j, constraint row c_j = [C_j, 0]) changes S by

    S' − S = ±U_j E U_jᵀ,   U_j = [e_r, c_j],   E = [[−1, 1], [1, 0]]

(+ for an activation: the unit diagonal replaced by the row c_j). For k switched
rows, S' = S + U D Uᵀ (U: N × 2k, D block diagonal), and with W = S⁻¹U and the
2k × 2k capacitance matrix Q = D⁻¹ + UᵀW,

    S'⁻¹ b = y − W Q⁻¹ Uᵀ y,   y = S⁻¹ b          (Sherman–Morrison–Woodbury),
    In(S') = In(S) + In(−Q) − In(−D⁻¹),  In(−D⁻¹) = (k, k, 0)   (Haynsworth),

since M = [[S, U], [Uᵀ, −D⁻¹]] has the Schur complements −Q (of S) and S' (of
−D⁻¹), and each 2 × 2 block of −D⁻¹ = ∓[[0, 1], [1, 1]] has one eigenvalue of each
sign. A corner's two pieces at one state, a weakly active row released for the
index bound, and a chord (modified Newton) step with the last factorization on an
active set one corner away then cost 2k solves instead of a factorization. The
inertia is undecided when an eigenvalue of Q is below ``LOW_RANK_ZERO`` of the
largest (the caller then factorizes S' itself).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from solver.linsolve import (
    FactorizationError,
    Inertia,
    PardisoLDLT,
    SymmetricFactorization,
    make_factorization,
)
from solver.protocol import StepFailure
from solver.stability import StabilityResult, index_from_inertia

__all__ = ["FactorizationError", "FixedKKT"]


def _unique_slots(rows: np.ndarray, cols: np.ndarray, N: int):
    key = rows.astype(np.int64) * N + cols.astype(np.int64)
    ukey, inv = np.unique(key, return_inverse=True)
    return ukey, inv


def _every_row_active(values, mdiag_slot, c_row, c_val, c_slot) -> np.ndarray:
    """``values`` (S's entries, or its upper triangle's, where an inactive row is
    exactly the unit diagonal) with every contact row active: the multiplier
    diagonal zero and the inactive rows' C entries (at ``c_slot``) stored."""
    out = np.array(values, dtype=float, copy=True)
    inactive = out[mdiag_slot] != 0.0
    out[mdiag_slot] = 0.0
    cw = np.where(inactive[c_row], c_val, 0.0)
    out += np.bincount(c_slot, weights=cw, minlength=out.size)
    return out


class FixedKKT:
    """The symmetric matrix S of the module docstring on a fixed pattern.

    Parameters
    ----------
    h_indptr, h_indices : CSR pattern of the full Hessian H (n, n).
    free : (n_f,) free dofs (sorted), the first block of S.
    C : (m, n) csr inequality rows (any number of entries per row).
    const : (n, n) sparse constant matrix added to H (e.g. the skin Hessian).
    diag_dofs : dofs that may carry an extra diagonal term (springs).
    n_pressure : number of pressure dofs among the free dofs (for the index).
    solver : backend name of :mod:`solver.linsolve`.
    """

    MAX_LOW_RANK = 8  # switched rows served by a low-rank update (else refactorize)
    KEEP_SOLVES = 4  # the last base solves' columns kept (see _solve_S)
    LOW_RANK_ZERO = 1e-12  # |eig Q| below this of the largest: inertia undecided

    def __init__(
        self,
        h_indptr: np.ndarray,
        h_indices: np.ndarray,
        free: np.ndarray,
        C: sp.csr_matrix,
        *,
        const: sp.spmatrix | None = None,
        diag_dofs: np.ndarray | None = None,
        n_pressure: int = 0,
        solver: str | None = None,
    ):
        n = h_indptr.size - 1
        free = np.asarray(free, dtype=np.int64)
        nf, m = free.size, C.shape[0]
        N = nf + m
        self.n, self.n_free, self.m, self.N = n, nf, m, N
        self.n_pressure = int(n_pressure)
        pos = np.full(n, -1, dtype=np.int64)
        pos[free] = np.arange(nf)
        # H entries (on its own pattern) restricted to free x free
        hr = np.repeat(np.arange(n), np.diff(h_indptr))
        hc = np.asarray(h_indices, dtype=np.int64)
        h_keep = (pos[hr] >= 0) & (pos[hc] >= 0)
        # constant matrix
        K0 = sp.coo_matrix(const) if const is not None else sp.coo_matrix((n, n))
        k_keep = (pos[K0.row] >= 0) & (pos[K0.col] >= 0)
        # diagonal dofs
        dd = np.asarray(diag_dofs if diag_dofs is not None else [], dtype=np.int64)
        dd_keep = pos[dd] >= 0
        Cc = sp.coo_matrix(C)
        c_keep = pos[Cc.col] >= 0
        cr = nf + Cc.row[c_keep]
        cc = pos[Cc.col[c_keep]]
        diag = np.arange(N)
        parts_r = [pos[hr[h_keep]], pos[K0.row[k_keep]], pos[dd[dd_keep]], cr, cc, diag]
        parts_c = [pos[hc[h_keep]], pos[K0.col[k_keep]], pos[dd[dd_keep]], cc, cr, diag]
        sizes = [p.size for p in parts_r]
        ukey, inv = _unique_slots(np.concatenate(parts_r), np.concatenate(parts_c), N)
        offs = np.cumsum([0] + sizes)
        sl = [inv[offs[i] : offs[i + 1]] for i in range(len(sizes))]
        self.nnz = ukey.size
        r = ukey // N
        self.indices = (ukey % N).astype(np.int32)
        self.indptr = np.searchsorted(r, np.arange(N + 1)).astype(np.int32)
        self._h_keep = np.flatnonzero(h_keep)
        self._h_slot = sl[0]
        self._const = np.bincount(sl[1], weights=K0.data[k_keep], minlength=self.nnz)
        self._diag_slot = sl[2]
        self._diag_keep = np.flatnonzero(dd_keep)
        row_of_c = Cc.row[c_keep]
        self._c_row = np.concatenate([row_of_c, row_of_c])
        self._c_slot = np.concatenate([sl[3], sl[4]])
        self._c_val = np.concatenate([Cc.data[c_keep], Cc.data[c_keep]])
        self._c_unique = np.unique(self._c_slot).size == self._c_slot.size
        self._mdiag_slot = sl[5][nf:]
        upper = r <= (ukey % N)
        self._upper = np.flatnonzero(upper)
        ur = r[upper]
        self.u_indices = self.indices[upper]
        self.u_indptr = np.searchsorted(ur, np.arange(N + 1)).astype(np.int32)
        self._build_upper_maps(ukey, upper)
        self.C = sp.csr_matrix(C)[:, free] if C.shape[0] else sp.csr_matrix((0, nf))
        self._CT: sp.csr_matrix | None = None  # Cᵀ for the solves (first solve)
        self._parts_key: tuple | None = None  # data_parts' maps (first use)
        self._parts: tuple = ()
        self.fact: SymmetricFactorization = make_factorization(solver)
        self._key: tuple | None = None
        self._base_act: np.ndarray | None = None  # active set of the factorization
        self._lr: _LowRank | None = None  # update to another active set, or None
        self._lr_cache: dict[bytes, _LowRank | None] = {}  # this factorization's
        # (hash, b, S^-1 b) of the last base solves' columns, newest first
        self._last: list[tuple[int, np.ndarray, np.ndarray]] = []
        # a factorization serves only its own state (to round-off): with the former
        # 1e-7 a tangent or an index could come from a Jacobian up to 1e-7 away
        # (the last Newton iterate's); reuse at other states is the chord steps',
        # which the corrector accepts by the residual's contraction
        self.reuse_tol = 1e-14
        self.n_reanalyses = 0
        self.n_low_rank = 0

    def _build_upper_maps(self, ukey: np.ndarray, upper: np.ndarray) -> None:
        """The slot maps of :meth:`data_parts_upper`: every slot of S to the
        position of its upper-triangle counterpart (itself, or its mirror) in the
        upper triangle's entries (``_upper``), with the spare slot nnz to a spare
        position; the diagonal, C and multiplier-diagonal slots there."""
        N, nnz = self.N, self.nnz
        nu = self._upper.size
        r, c = ukey // N, ukey % N
        pos_u = np.full(nnz, -1, dtype=np.int64)
        pos_u[self._upper] = np.arange(nu)
        mirror = np.searchsorted(ukey, c * N + r)  # the pattern is symmetric
        to_u = np.where(upper, pos_u, pos_u[mirror])
        self._to_upper = np.append(to_u, nu)  # spare slot nnz -> spare nu
        self.nnz_upper = nu
        nc = self._c_slot.size // 2  # (cr, cc) lower entries, then (cc, cr) upper
        self._cu_slot = to_u[self._c_slot[nc:]]
        self._cu_row = self._c_row[nc:]
        self._cu_val = self._c_val[nc:]
        self._du_slot = to_u[self._diag_slot]
        self._mdu_slot = to_u[self._mdiag_slot]
        self._parts_up_key: tuple | None = None
        self._parts_up: tuple = ()

    @property
    def solver(self) -> str:
        return self.fact.name

    def data(
        self,
        h_data: np.ndarray,
        active: np.ndarray,
        diag_values: np.ndarray | float = 0.0,
    ) -> np.ndarray:
        """Entries of S on its pattern for the Hessian values ``h_data`` (on the H
        pattern), active set ``active`` (m,) and the diagonal term ``diag_values``
        on ``diag_dofs``."""
        act = np.asarray(active, dtype=bool)
        v = self._const.astype(float)  # a copy (an empty const counts as int)
        # each kept H entry has its own slot of S (the free-dof map is injective),
        # so a buffered indexed add is the scatter (no np.bincount over S)
        v[self._h_slot] += h_data[self._h_keep]
        return self._rest(v, act, diag_values)

    def _rest(
        self, v: np.ndarray, act: np.ndarray, diag_values: np.ndarray | float
    ) -> np.ndarray:
        """Add the diagonal term, the active rows' C entries and the inactive
        rows' unit diagonal to the H and constant entries ``v`` (in place)."""
        if np.any(diag_values):
            dv = np.broadcast_to(
                np.asarray(diag_values, float), (self._diag_keep.size,)
            )
            v += np.bincount(self._diag_slot, weights=dv, minlength=self.nnz)
        cw = np.where(act[self._c_row], self._c_val, 0.0)
        if self._c_unique:  # one slot per C entry: an indexed add
            v[self._c_slot] += cw
        else:
            v += np.bincount(self._c_slot, weights=cw, minlength=self.nnz)
        v[self._mdiag_slot] += np.where(act, 0.0, 1.0)
        return v

    def _h_maps(self, h_const: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(H slot -> S slot, the dropped (fixed-dof) entries to the spare slot
        nnz; S's constant entries with H's constant part ``h_const`` added)."""
        to_s = np.full(h_const.size, self.nnz, dtype=np.int64)
        to_s[self._h_keep] = self._h_slot
        const = self._const.astype(float)
        const[self._h_slot] += h_const[self._h_keep]
        return to_s, const

    def data_parts(
        self,
        h_const: np.ndarray,
        h_slots: np.ndarray,
        h_values: np.ndarray,
        active: np.ndarray,
        diag_values: np.ndarray | float = 0.0,
    ) -> np.ndarray:
        """:meth:`data` for H given as parts (``MixedProblem.hessian_parts``):
        H's data = h_const + bincount(h_slots, h_values). The element entries are
        scattered straight into S (one ``np.bincount`` instead of one into H and
        one from H into S); the maps of a ``(h_const, h_slots)`` pair (the same
        arrays at every call) are made at its first use. Equal to :meth:`data`
        of the assembled H to round-off (the sums are taken in another order)."""
        key = (id(h_const), id(h_slots))
        if self._parts_key != key:
            to_s, const = self._h_maps(h_const)
            self._parts = (h_const, h_slots, to_s[h_slots], const)
            self._parts_key = key
        comp, const = self._parts[2], self._parts[3]
        act = np.asarray(active, dtype=bool)
        v = np.bincount(comp, weights=h_values, minlength=self.nnz + 1)[: self.nnz]
        v += const
        return self._rest(v, act, diag_values)

    def data_parts_upper(
        self,
        h_const: np.ndarray,
        h_slots_half: np.ndarray,
        h_values_half: np.ndarray,
        active: np.ndarray,
        diag_values: np.ndarray | float = 0.0,
    ) -> np.ndarray:
        """The upper triangle of :meth:`data_parts` (the entries ``_upper``, in
        the order PARDISO is given them) from the element entries of one of each
        symmetric pair (``MixedProblem.hessian_half_parts``): half the element
        entries scattered, into half the slots, and no gather of the upper
        triangle before the factorization. Equal to ``data_parts(...)[_upper]``
        to round-off."""
        key = (id(h_const), id(h_slots_half))
        if self._parts_up_key != key:
            to_s, const = self._h_maps(h_const)
            comp = self._to_upper[to_s[h_slots_half]]
            self._parts_up = (h_const, h_slots_half, comp, const[self._upper])
            self._parts_up_key = key
        comp, const = self._parts_up[2], self._parts_up[3]
        nu = self.nnz_upper
        v = np.bincount(comp, weights=h_values_half, minlength=nu + 1)[:nu]
        v += const
        act = np.asarray(active, dtype=bool)
        if np.any(diag_values):
            dv = np.broadcast_to(
                np.asarray(diag_values, float), (self._diag_keep.size,)
            )
            v += np.bincount(self._du_slot, weights=dv, minlength=nu)
        cw = np.where(act[self._cu_row], self._cu_val, 0.0)
        if self._c_unique:
            v[self._cu_slot] += cw
        else:
            v += np.bincount(self._cu_slot, weights=cw, minlength=nu)
        v[self._mdu_slot] += np.where(act, 0.0, 1.0)
        return v

    def upper(self, values: np.ndarray) -> np.ndarray:
        """The upper triangle's entries (``_upper``) of :meth:`data`'s values."""
        return np.ascontiguousarray(values[self._upper])

    def all_active(self, values: np.ndarray) -> np.ndarray:
        """The entries of S with every contact row active (its C entries stored, its
        diagonal zero), the rest as in ``values`` (from :meth:`data`, where an
        inactive row is exactly the unit diagonal).

        PARDISO computes its weighted matching and scaling in the symbolic analysis,
        from the values of that matrix; analysed with every row active, each
        multiplier is matched with a displacement it constrains, so the zero
        diagonal of an active row gets a 2x2 pivot whatever the active set of the
        later factorizations. Measured on a full-mesh B = 1e-9 strip diagram: no
        perturbed pivot in 2,109 factorizations and one analysis, against 1,204
        perturbed factorizations and 311 analyses when the analysis was of the
        first active set and redone where the inertia was needed.
        """
        return _every_row_active(values, self._mdiag_slot, self._c_row,
                                 self._c_val, self._c_slot)  # fmt: skip

    def matrix(self, values: np.ndarray) -> sp.csr_matrix:
        """S as a full symmetric csr matrix from :meth:`data`'s values."""
        return sp.csr_matrix(
            (values, self.indices.copy(), self.indptr.copy()), shape=(self.N, self.N)
        )

    def _all_active_upper(self, vu: np.ndarray) -> np.ndarray:
        """:meth:`all_active` on the upper triangle's entries."""
        return _every_row_active(vu, self._mdu_slot, self._cu_row, self._cu_val,
                                 self._cu_slot)  # fmt: skip

    def factor(self, values: np.ndarray, upper: bool = False) -> None:
        """Numeric factorization of S (symbolic analysis reused: fixed pattern)
        from its entries (:meth:`data`), or from those of its upper triangle
        (``upper``, :meth:`data_parts_upper`; PARDISO only, which is given no
        more). Call :meth:`remember` with its key after it."""
        self._key, self._lr, self._base_act = None, None, None
        self._lr_cache = {}
        self._last = []
        if isinstance(self.fact, PardisoLDLT):
            up = values if upper else self.upper(values)
            up = np.ascontiguousarray(up, dtype=np.float64)
            if not self.fact.analysed("S", self.N):
                every = self._all_active_upper(up)
                self.fact.analyse_upper(every, self.u_indptr, self.u_indices, "S")
            self.fact.factor_upper(up, self.u_indptr, self.u_indices, pattern_key="S")
        else:
            if upper:
                raise FactorizationError(
                    f"{self.fact.name}: factor from the upper triangle is PARDISO's"
                )
            self.fact.factor(self.matrix(values), pattern_key="S")

    @property
    def takes_upper(self) -> bool:
        """Whether :meth:`factor` takes the upper triangle alone (PARDISO)."""
        return isinstance(self.fact, PardisoLDLT)

    def factor_for(
        self, key: tuple, values: Callable[[], np.ndarray], upper: bool = False
    ) -> None:
        """Make the stored factorization serve ``key = (active bytes, extra, w,
        lam)`` (:meth:`serves`), else factorize ``values()`` (S's entries at that
        key, :meth:`data`, or with ``upper`` its upper triangle's,
        :meth:`data_parts_upper`) and remember the key. Raises StepFailure when S
        is exactly singular."""
        if self.serves(key):
            return
        try:
            self.factor(values(), upper=upper)
        except FactorizationError as exc:
            raise StepFailure(f"singular Jacobian: {exc}") from exc
        self.remember(key)

    def remember(self, key: tuple) -> None:
        """Record ``key = (active bytes, extra, w, lam)`` as the factorization's."""
        self._key = (key[0], key[1], np.array(key[2], copy=True), float(key[3]))
        self._base_act = np.frombuffer(key[0], dtype=bool).copy()

    def _same_state(self, key: tuple) -> bool:
        k = self._key
        if k is None or k[1] != key[1]:
            return False
        tol = self.reuse_tol
        w, lam = key[2], key[3]
        return abs(lam - k[3]) <= tol * (1.0 + abs(lam)) and np.max(
            np.abs(w - k[2])
        ) <= tol * (1.0 + np.max(np.abs(w)))

    def serves(self, key: tuple) -> bool:
        """Whether the stored factorization serves ``key = (active bytes, extra, w,
        lam)``: same extra, w and lam within ``reuse_tol`` (max-norm, relative),
        and the same active set or one at most ``MAX_LOW_RANK`` rows away (then
        solves and inertia go through the low-rank update of the module
        docstring, set up here). False when it does not (factorize)."""
        return self._same_state(key) and self._serve_active(key[0])

    def serves_stale(self, active: np.ndarray) -> bool:
        """As :meth:`serves`, whatever state (and extra) the factorization was made
        at: for a chord (modified Newton) step, whose acceptance the caller decides
        by the residual's contraction."""
        if self._key is None:
            return False
        return self._serve_active(np.asarray(active, dtype=bool).tobytes())

    def _serve_active(self, act_bytes: bytes) -> bool:
        if act_bytes == self._key[0]:
            self._lr = None
            return True
        if act_bytes in self._lr_cache:  # a corner's pieces are served in turns
            lr = self._lr_cache[act_bytes]
            if lr is None:
                return False
            self._lr = lr
            return True
        act = np.frombuffer(act_bytes, dtype=bool)
        rows = np.flatnonzero(act != self._base_act)
        if rows.size > self.MAX_LOW_RANK:
            return False
        lr = _LowRank.build(self, act, rows)
        self._lr_cache[act_bytes] = lr  # a declined update is not tried again
        if lr is None:
            return False
        self._lr = lr
        self.n_low_rank += 1
        return True

    def solve(self, active: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """Solve J x = rhs (the nonsymmetric Jacobian of the module docstring) with
        the current factorization of S (and its low-rank update, when
        :meth:`serves` set one up for ``active``); rhs of shape (N,) or (N, k)."""
        act = np.asarray(active, dtype=bool)
        r = np.asarray(rhs, dtype=float)
        one = r.ndim == 1
        R = r.reshape(self.N, -1)
        nf = self.n_free
        rz, rc = R[:nf], R[nf:]
        inact = (~act).astype(float)[:, None]
        if self._CT is None:  # Cᵀ as its own csr, once (C.T is a new csc per call)
            self._CT = sp.csr_matrix(self.C.T)
        b = np.vstack([rz - self._CT @ (rc * inact), np.where(act[:, None], -rc, rc)])
        x = self._solve_S(act, b)
        return x.ravel() if one else x

    def _solve_S(self, act: np.ndarray, b: np.ndarray) -> np.ndarray:
        """S_A x = b for the active set of the factorization or of its update.

        The last solves' columns on the factorization itself are kept, (b0, y0 =
        S⁻¹b0), ``KEEP_SOLVES`` of them: a column of b equal to a kept b0 is not
        solved again, and one that differs from it only in the multiplier rows
        e_r of the update's switched rows (a tangent's df/dlam on the other piece
        of a corner: it changes only there) is y = y0 + W_e (b − b0)_r, W_e =
        S⁻¹[e_r] the update's first columns; only the other columns are solved (a
        chord step's [−f, df/dlam] after the tangent's df/dlam: one column)."""
        lr = self._lr
        if lr is None:
            if self._base_act is not None and not np.array_equal(act, self._base_act):
                raise FactorizationError("KKT solve for an active set not factorized")
        elif not np.array_equal(act, lr.act):
            raise FactorizationError("KKT solve for an active set not factorized")
        b = b.reshape(self.N, -1)
        y = np.empty_like(b)
        todo = []
        keys = [hash(b[: self.n_free, j].tobytes()) for j in range(b.shape[1])]
        for j in range(b.shape[1]):
            yj = self._known_solution(b[:, j], keys[j], lr)
            if yj is None:
                todo.append(j)
            else:
                y[:, j] = yj
        if todo:
            bt = b[:, todo]
            yt = np.asarray(self.fact.solve(bt), dtype=float).reshape(self.N, -1)
            y[:, todo] = yt
            new = [(keys[j], bt[:, i].copy(), yt[:, i].copy())
                   for i, j in enumerate(todo)]  # fmt: skip
            self._last = (new[::-1] + self._last)[: self.KEEP_SOLVES]
        if lr is None:
            return y
        return y - lr.W @ lr.Q_solve(lr.Ut @ y)

    def _known_solution(
        self, bj: np.ndarray, key: int, lr: _LowRank | None
    ) -> np.ndarray | None:
        """S⁻¹bj for one column from the kept solves (see :meth:`_solve_S`), or
        None. ``key``: the hash of bj's displacement-pressure rows, which a kept
        column must share (only multiplier rows may differ)."""
        er = None if lr is None else self.n_free + lr.rows
        for k0, b0, y0 in self._last:
            if k0 != key:
                continue
            d = bj - b0
            rows = np.flatnonzero(d)
            if rows.size == 0:
                return y0.copy()
            if er is not None and np.all(np.isin(rows, er)):
                return y0 + lr.W[:, : lr.k] @ d[er]
        return None

    def inertia(self) -> Inertia:
        """Inertia of S for the current active set (with the low-rank update's)."""
        inn = self.fact.inertia()
        return inn if self._lr is None else self._lr.inertia(inn)

    def stability(self, active: np.ndarray) -> StabilityResult:
        """The constrained index n_negative - n_p - |A| of the current
        factorization's inertia (:func:`solver.stability.index_from_inertia`);
        index -1 when the inertia is undecided (see
        :class:`solver.linsolve.Inertia`)."""
        inn = self.inertia()
        if (
            not inn.decided
            and isinstance(self.fact, PardisoLDLT)
            and self.fact.iparm[13]
        ):
            # a pivot was perturbed (rare since the analysis is of the all-active
            # matrix, :meth:`all_active`): harmless for the Newton solve (iterative
            # refinement) but it leaves the inertia undecided, so redo the analysis
            # with the current values and refactorize (the next factor() analyses
            # the all-active matrix again)
            self.fact.reanalyse()
            self.n_reanalyses += 1
            self._lr_cache = {}
            self._last = []
            if self._lr is not None:
                self._lr = _LowRank.build(self, self._lr.act, self._lr.rows)
                if self._lr is not None:
                    self._lr_cache[self._lr.act_bytes] = self._lr
            inn = self.inertia()
        n_mult = self.n_pressure + int(np.count_nonzero(active))
        method = self.fact.name + ("" if self._lr is None else "+low-rank")
        return index_from_inertia(inn, n_mult, method=method,
                                  n_fixed=self.n - self.n_free)  # fmt: skip


class _LowRank:
    """The low-rank update of a factorized S to another active set (see the module
    docstring): U (as Uᵀ, 2k × N sparse), W = S⁻¹U, the capacitance matrix Q."""

    def __init__(self, act, rows, Ut, W, Q, zero_tol):
        self.act = act
        self.act_bytes = act.tobytes()
        self.rows = rows
        self.Ut, self.W, self.Q = Ut, W, Q
        eig = np.linalg.eigvalsh(-0.5 * (Q + Q.T)) if Q.size else np.zeros(0)
        big = float(np.max(np.abs(eig), initial=0.0))
        self.n_pos = int(np.count_nonzero(eig > zero_tol * big))
        self.n_neg = int(np.count_nonzero(eig < -zero_tol * big))
        self.n_zero = eig.size - self.n_pos - self.n_neg
        self.k = rows.size

    @classmethod
    def build(cls, kkt: FixedKKT, act: np.ndarray, rows: np.ndarray) -> _LowRank | None:
        """The update of ``kkt``'s factorization to active set ``act`` (``rows`` the
        switched ones), or None when Q is singular (S' singular: factorize it)."""
        nf, N, k = kkt.n_free, kkt.N, rows.size
        base = kkt._base_act
        if isinstance(kkt.fact, PardisoLDLT) and kkt.fact.iparm[13]:
            return None  # perturbed pivots: its solves are not S's to round-off
        # Uᵀ: rows e_r (r = n_f + j) for the switched rows j, then their c_j
        E = sp.csr_matrix((np.ones(k), (np.arange(k), nf + rows)), shape=(k, N))
        Cz = sp.hstack([kkt.C[rows], sp.csr_matrix((k, N - nf))])
        Ut = sp.vstack([E, Cz], format="csr")
        try:
            W = np.asarray(kkt.fact.solve(Ut.T.toarray()), dtype=float).reshape(N, -1)
        except FactorizationError:
            return None
        # D^-1: per row, +-[[0, 1], [1, 1]] on (e_r, c_j) (+ for an activation)
        sgn = np.diag(np.where(act[rows] & ~base[rows], 1.0, -1.0))
        Dinv = np.block([[np.zeros((k, k)), sgn], [sgn, sgn]])
        Q = Dinv + np.asarray(Ut @ W)
        if not np.all(np.isfinite(Q)):
            return None
        lr = cls(act.copy(), rows, Ut, W, Q, kkt.LOW_RANK_ZERO)
        if lr.n_zero:
            return None
        return lr

    def Q_solve(self, y: np.ndarray) -> np.ndarray:
        return np.linalg.solve(self.Q, y)

    def inertia(self, base: Inertia) -> Inertia:
        """In(S') = In(S) + In(−Q) − (k, k, 0)."""
        if not base.decided:
            return base
        return Inertia(
            base.n_positive + self.n_pos - self.k,
            base.n_negative + self.n_neg - self.k,
            0,
            True,
        )

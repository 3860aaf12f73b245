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
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from solver.linsolve import (
    FactorizationError,
    Inertia,
    PardisoLDLT,
    SymmetricFactorization,
    make_factorization,
)

__all__ = ["FactorizationError", "FixedKKT"]


def _unique_slots(rows: np.ndarray, cols: np.ndarray, N: int):
    key = rows.astype(np.int64) * N + cols.astype(np.int64)
    ukey, inv = np.unique(key, return_inverse=True)
    return ukey, inv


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

    INERTIA_MEMO = 4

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
        self._mdiag_slot = sl[5][nf:]
        upper = r <= (ukey % N)
        self._upper = np.flatnonzero(upper)
        ur = r[upper]
        self.u_indices = self.indices[upper]
        self.u_indptr = np.searchsorted(ur, np.arange(N + 1)).astype(np.int32)
        self.C = sp.csr_matrix(C)[:, free] if C.shape[0] else sp.csr_matrix((0, nf))
        self.fact: SymmetricFactorization = make_factorization(solver)
        self._key: tuple | None = None
        self.reuse_tol = 1e-7
        self.n_reanalyses = 0
        self._inertia_memo: list[tuple[tuple, Inertia]] = []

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
        v = self._const + np.bincount(
            self._h_slot, weights=h_data[self._h_keep], minlength=self.nnz
        )
        if np.any(diag_values):
            dv = np.broadcast_to(
                np.asarray(diag_values, float), (self._diag_keep.size,)
            )
            v += np.bincount(self._diag_slot, weights=dv, minlength=self.nnz)
        cw = np.where(act[self._c_row], self._c_val, 0.0)
        v += np.bincount(self._c_slot, weights=cw, minlength=self.nnz)
        v[self._mdiag_slot] += np.where(act, 0.0, 1.0)
        return v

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
        out = np.array(values, dtype=float, copy=True)
        inactive = out[self._mdiag_slot] != 0.0
        out[self._mdiag_slot] = 0.0
        cw = np.where(inactive[self._c_row], self._c_val, 0.0)
        out += np.bincount(self._c_slot, weights=cw, minlength=self.nnz)
        return out

    def matrix(self, values: np.ndarray) -> sp.csr_matrix:
        """S as a full symmetric csr matrix from :meth:`data`'s values."""
        return sp.csr_matrix(
            (values, self.indices.copy(), self.indptr.copy()), shape=(self.N, self.N)
        )

    def factor(self, values: np.ndarray) -> None:
        """Numeric factorization of S (symbolic analysis reused: fixed pattern)."""
        if isinstance(self.fact, PardisoLDLT):
            if not self.fact.analysed("S", self.N):
                every = np.ascontiguousarray(self.all_active(values)[self._upper])
                self.fact.analyse_upper(every, self.u_indptr, self.u_indices, "S")
            up = np.ascontiguousarray(values[self._upper])
            self.fact.factor_upper(up, self.u_indptr, self.u_indices, pattern_key="S")
        else:
            self.fact.factor(self.matrix(values), pattern_key="S")

    def _same(self, k: tuple | None, key: tuple) -> bool:
        if k is None or k[0] != key[0] or k[1] != key[1]:
            return False
        tol = self.reuse_tol
        w, lam = key[2], key[3]
        return abs(lam - k[3]) <= tol * (1.0 + abs(lam)) and np.max(
            np.abs(w - k[2])
        ) <= tol * (1.0 + np.max(np.abs(w)))

    def is_current(self, key: tuple) -> bool:
        """Whether the stored factorization is that of ``key = (active bytes, extra,
        w, lam)``: same active set and extra, w and lam within ``reuse_tol``."""
        return self._same(self._key, key)

    def remember(self, key: tuple) -> None:
        """Record ``key`` as the current factorization's, with its inertia where the
        backend reads it for free (kept for the last ``INERTIA_MEMO``
        factorizations, :meth:`recall_inertia`)."""
        self._key = (key[0], key[1], np.array(key[2], copy=True), float(key[3]))
        if getattr(self.fact, "cheap_inertia", False):
            # only where reading it costs nothing (PARDISO's iparm): SuperLU's
            # would build U at every factorization
            self._inertia_memo.append((self._key, self.fact.inertia()))
            del self._inertia_memo[: -self.INERTIA_MEMO]

    def recall_inertia(self, key: tuple) -> Inertia | None:
        """The inertia of a recent factorization of ``key`` (as :meth:`is_current`
        compares keys), or None: a corner's two pieces are factorized at the same
        state (the tangents on both), so the index with a weakly active row released
        is often known without another factorization."""
        for k, inn in reversed(self._inertia_memo):
            if self._same(k, key):
                return inn
        return None

    def solve(self, active: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """Solve J x = rhs (the nonsymmetric Jacobian of the module docstring) with
        the current factorization of S; rhs of shape (N,) or (N, k)."""
        act = np.asarray(active, dtype=bool)
        r = np.asarray(rhs, dtype=float)
        one = r.ndim == 1
        R = r.reshape(self.N, -1)
        nf = self.n_free
        rz, rc = R[:nf], R[nf:]
        inact = (~act).astype(float)[:, None]
        b = np.vstack([rz - self.C.T @ (rc * inact), np.where(act[:, None], -rc, rc)])
        x = np.asarray(self.fact.solve(b), dtype=float).reshape(self.N, -1)
        return x.ravel() if one else x

    def inertia(self) -> Inertia:
        return self.fact.inertia()

    def index_of(self, inn: Inertia, active: np.ndarray) -> int:
        """Constrained index n_negative - n_p - |A| of a decided inertia, else -1."""
        if not inn.decided:
            return -1
        idx = inn.n_negative - self.n_pressure - int(np.count_nonzero(active))
        return idx if idx >= 0 else -1

    def index(self, active: np.ndarray) -> tuple[int, Inertia]:
        """Constrained index from the current factorization's inertia, or -1 when
        the inertia is undecided (see :class:`solver.linsolve.Inertia`)."""
        inn = self.fact.inertia()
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
            inn = self.fact.inertia()
            if self._inertia_memo and self._same(self._inertia_memo[-1][0], self._key):
                self._inertia_memo[-1] = (self._key, inn)
        return self.index_of(inn, active), inn

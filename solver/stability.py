"""Stability of equilibria from the constrained Hessian (index = number of negative
directions of the Hessian on the constraint null space).

For a state z = [u, p] of a mixed problem, the Hessian of the Lagrangian is
H = [[K, B^T], [B, 0]]: the pressure dofs p are multipliers of the incompressibility
constraint B du = 0. Together with equality rows C (Dirichlet/symmetry, active contacts)
the KKT matrix is

    A = [[H_ff, C_f^T], [C_f, 0]],

where rows of C with a single entry (a fixed dof) are eliminated by restriction to the
free dofs f and the others are kept as multiplier rows. By Sylvester's law of inertia,
if all constraint rows (pressure and C) are independent,

    index = n_negative(A) - n_multipliers,

the number of negative eigenvalues of K on {B du = 0, C du = 0}. Pressure rows are
recognised as the rows of H with an exactly zero diagonal whose mutual block is zero
(this is how :class:`solver.mixed.MixedProblem` builds H), or given as
``n_pressure`` trailing rows.

Inertia is computed without guessing from one eigenvalue near a shift:

* ``dense`` (small systems): Bunch-Kaufman LDL^T (``scipy.linalg.ldl``) and the signs
  of the eigenvalues of its 1x1 and 2x2 pivot blocks;
* ``sparse``: the congruence A -> T A T^T with T = [[I, (rho/2) B^T W], [0, I]] turns
  K into K + rho B^T W B (W diagonal, positive), which does not change the inertia and
  makes the displacement block positive definite on stable states (Finsler), so a
  sparse LU with the displacement dofs in reverse Cuthill-McKee order, each
  multiplier placed right after the last displacement dof it couples to, and
  *diagonal* pivoting only is an LDL^T factorization; its pivots U_ii give the
  inertia. If SuperLU had to pivot off the diagonal (the factor
  would not be symmetric) the method falls back to ``dense`` or reports failure.

``lowest_eigs`` solves the constrained generalized eigenproblem K v = mu M v on the
same null space by shift-invert Lanczos on the KKT pencil, and checks with the
inertia of A - s [[M, 0], [0, 0]] that no eigenvalue below the largest one returned
was missed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .errors import SolverInputError
from .linsolve import FactorizationError, default_backend, make_factorization


@dataclass(frozen=True)
class StabilityResult:
    """Inertia-based stability of a constrained Hessian.

    Attributes
    ----------
    index : negative directions on the constraint null space (0 = stable); -1 if
        status is not "ok".
    n_negative, n_zero, n_positive : inertia of the KKT matrix.
    n_multipliers : pressure + constraint rows counted as multipliers.
    n_fixed : dofs eliminated by single-entry constraint rows.
    status : "ok", "singular" (a near-zero pivot: a zero eigenvalue, e.g. exactly at
        a bifurcation, or dependent constraints) or "failed".
    method : "dense" or "sparse".
    min_abs_pivot : smallest |pivot| / largest |pivot|.
    """

    index: int
    n_negative: int
    n_zero: int
    n_positive: int
    n_multipliers: int
    n_fixed: int
    status: str
    message: str
    method: str
    min_abs_pivot: float

    @property
    def stable(self) -> bool:
        return self.status == "ok" and self.index == 0


@dataclass(frozen=True)
class EigResult:
    """Lowest eigenvalues of the constrained pencil (K, M) on the null space.

    ``eigenvalues`` ascending (k,); ``vectors`` (n, k) in the full state numbering
    (zero on fixed dofs; multiplier parts dropped); ``complete`` is True when the
    inertia check confirmed that no eigenvalue below ``eigenvalues[-1]`` is missing.
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    complete: bool
    n_below_check: int
    sigma: float
    message: str


@dataclass
class _KKT:
    A: sp.csr_matrix
    free: np.ndarray  # free state dofs, in the order of A's first block
    n_prim: int  # number of primal (non-multiplier) rows in A
    n_mult: int
    n_fixed: int


def _split_constraints(C_eq, n: int) -> tuple[np.ndarray, sp.csr_matrix]:
    if C_eq is None:
        return np.zeros(0, dtype=int), sp.csr_matrix((0, n))
    C = sp.csr_matrix(C_eq)
    if C.shape[1] != n:
        raise SolverInputError(
            f"C_eq: expected {n} columns (the state size), got {C.shape[1]}"
        )
    C.eliminate_zeros()
    nnz = np.diff(C.indptr)
    if np.any(nnz == 0):
        raise SolverInputError("C_eq: a constraint row is empty")
    single = nnz == 1
    fixed = np.unique(C.indices[C.indptr[:-1][single]])
    return fixed, C[~single]


def _build_kkt(H, C_eq, n_pressure: int | None) -> _KKT:
    H = sp.csr_matrix(H)
    n = H.shape[0]
    if H.shape != (n, n):
        raise SolverInputError(f"H: expected a square matrix, got shape {H.shape}")
    asym = abs(H - H.T).max() if H.nnz else 0.0
    if asym > 1e-8 * max(abs(H).max(), 1e-300):
        raise SolverInputError(
            f"H: expected a symmetric matrix, |H - H^T| = {asym:.3g}"
        )
    fixed, Cg = _split_constraints(C_eq, n)
    d = H.diagonal()
    if n_pressure is None:
        mult = np.flatnonzero(d == 0.0)
        if mult.size and abs(H[mult][:, mult]).max() != 0.0:
            raise SolverInputError(
                "H: rows with zero diagonal do not form a zero block; pass n_pressure"
            )
    else:
        mult = np.arange(n - int(n_pressure), n)
    mult = np.setdiff1d(mult, fixed)
    prim = np.setdiff1d(np.setdiff1d(np.arange(n), fixed), mult)
    free = np.concatenate([prim, mult])
    Hf = H[free][:, free]
    Cf = Cg[:, free]
    if Cf.shape[0] and np.any(np.diff(Cf.indptr) == 0):
        raise SolverInputError("C_eq: a constraint row acts only on fixed dofs")
    A = sp.bmat([[Hf, Cf.T], [Cf, None]], format="csr")
    return _KKT(A, free, prim.size, mult.size + Cf.shape[0], fixed.size)


def _inertia_dense(A: np.ndarray) -> tuple[np.ndarray, float]:
    """Eigenvalues of the pivot blocks of a Bunch-Kaufman factorization."""
    _, D, _ = la.ldl(A, lower=True)
    n = D.shape[0]
    off = np.abs(np.diag(D, -1)) > 0
    vals = []
    i = 0
    while i < n:
        if i + 1 < n and off[i]:
            vals.extend(np.linalg.eigvalsh(D[i : i + 2, i : i + 2]))
            i += 2
        else:
            vals.append(D[i, i])
            i += 1
    return np.array(vals), 0.0


def _inertia_sparse(kkt: _KKT, rho: float) -> np.ndarray | None:
    """Pivots of a diagonal-pivoting LU of the congruence-augmented KKT matrix, or
    None if SuperLU pivoted off the diagonal."""
    A = kkt.A.tocsr()
    npr = kkt.n_prim
    K = A[:npr][:, :npr]
    Bt = A[:npr][:, npr:]  # (n_prim, n_mult)
    Bn2 = np.asarray(Bt.multiply(Bt).sum(axis=0)).ravel()
    dK = np.abs(K.diagonal())
    scale = np.median(dK[dK > 0]) if np.any(dK > 0) else 1.0
    w = np.where(Bn2 > 0, scale / np.where(Bn2 > 0, Bn2, 1.0), 0.0)
    Kr = K + rho * (Bt @ sp.diags(w) @ Bt.T)
    # displacement dofs in reverse Cuthill-McKee order; each multiplier right after
    # the last displacement dof it couples to, so that its pivot is a (local) Schur
    # complement, never a structural zero (measured: 25 ms instead of 80-700 ms with
    # all multipliers last on 2-3k-row Biot systems)
    order_u = reverse_cuthill_mckee(sp.csr_matrix(abs(Kr) + abs(Kr.T)), True)
    rank = np.empty(npr)
    rank[order_u] = np.arange(npr)
    Bc = sp.csc_matrix(Bt)
    nm = Bc.shape[1]
    last = np.full(nm, float(npr))
    nonempty = np.diff(Bc.indptr) > 0
    if Bc.nnz:
        red = np.maximum.reduceat(rank[Bc.indices], Bc.indptr[:-1][nonempty])
        last[nonempty] = red
    perm = np.argsort(np.concatenate([rank, last + 0.5]), kind="stable")
    Ar = sp.bmat([[Kr, Bt], [Bt.T, None]], format="csr")[perm][:, perm].tocsc()
    try:
        lu = sla.splu(
            Ar,
            permc_spec="NATURAL",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError:
        return None
    if not np.array_equal(lu.perm_r, np.arange(Ar.shape[0])):
        return None
    return lu.U.diagonal()


def _inertia_ldlt(kkt: _KKT) -> StabilityResult | None:
    """Inertia from PARDISO's symmetric-indefinite LDL^T (weighted matching and
    scaling: the pivots are decided on graded meshes where the unscaled relative
    pivot test of the ``sparse`` method is not); None if undecided."""
    fact = make_factorization("pardiso")
    try:
        fact.factor(kkt.A.tocsr())
    except FactorizationError:
        return None
    inn = fact.inertia()
    if not inn.decided:
        return None
    index = inn.n_negative - kkt.n_mult
    if index < 0:
        return None
    return StabilityResult(
        index, inn.n_negative, 0, inn.n_positive, kkt.n_mult, kkt.n_fixed, "ok",
        f"index {index} from the LDL^T inertia of a {kkt.A.shape[0]}-row KKT matrix",
        "ldlt", 1.0,
    )  # fmt: skip


def kkt_inertia(
    H,
    C_eq=None,
    *,
    n_pressure: int | None = None,
    method: str = "auto",
    dense_max: int = 400,
    rho: float = 10.0,
    zero_tol: float = 1e-14,
) -> StabilityResult:
    """Inertia of the KKT matrix and the constrained index (see the module docstring).

    Parameters
    ----------
    H : (n, n) symmetric sparse Hessian of the Lagrangian in the state z.
    C_eq : (m, n) equality constraint rows (Dirichlet/symmetry, active contacts), or
        None. Single-entry rows fix a dof and are eliminated.
    n_pressure : number of trailing rows of H that are multipliers (pressure); default
        None detects the zero-diagonal zero block.
    method : "auto" (dense up to ``dense_max`` KKT rows, else the LDL^T of
        :mod:`solver.linsolve` where PARDISO is installed, else sparse, with dense
        fallback), "ldlt", "dense" or "sparse".
    rho : congruence augmentation weight for the sparse method (any rho > 0 gives the
        same inertia in exact arithmetic; larger is more stable, worse conditioned).
    zero_tol : relative pivot size counted as zero.
    """
    if method not in ("auto", "ldlt", "dense", "sparse"):
        raise SolverInputError(
            f"method: expected 'auto', 'ldlt', 'dense' or 'sparse', got {method!r}"
        )
    kkt = _build_kkt(H, C_eq, n_pressure)
    N = kkt.A.shape[0]
    if method == "ldlt" or (
        method == "auto" and N > dense_max and default_backend() == "pardiso"
    ):
        res = _inertia_ldlt(kkt)
        if res is not None or method == "ldlt":
            return res or StabilityResult(
                -1, 0, 0, 0, kkt.n_mult, kkt.n_fixed, "failed",
                "the LDL^T inertia is undecided (perturbed pivots)", "ldlt", 0.0,
            )  # fmt: skip
    piv, used = None, method
    if method == "sparse" or (method == "auto" and N > dense_max):
        piv = _inertia_sparse(kkt, rho)
        used = "sparse"
        if piv is None and method == "sparse":
            return StabilityResult(
                -1, 0, 0, 0, kkt.n_mult, kkt.n_fixed, "failed",
                "sparse LDL^T needed off-diagonal pivoting; use method='dense'",
                "sparse", 0.0,
            )  # fmt: skip
    if piv is None:
        if N > 4 * dense_max and method == "auto":
            return StabilityResult(
                -1, 0, 0, 0, kkt.n_mult, kkt.n_fixed, "failed",
                f"sparse LDL^T failed and the system ({N} rows) is too large for the "
                "dense fallback",
                "sparse", 0.0,
            )  # fmt: skip
        piv, _ = _inertia_dense(kkt.A.toarray())
        used = "dense"
    amax = np.max(np.abs(piv)) if piv.size else 1.0
    rel = np.abs(piv) / amax
    n_zero = int(np.sum(rel <= zero_tol))
    n_neg = int(np.sum((piv < 0) & (rel > zero_tol)))
    n_pos = int(piv.size - n_neg - n_zero)
    min_piv = float(rel.min()) if piv.size else 1.0
    if n_zero:
        return StabilityResult(
            -1, n_neg, n_zero, n_pos, kkt.n_mult, kkt.n_fixed, "singular",
            f"{n_zero} near-zero pivots (relative {min_piv:.2g}): a zero eigenvalue "
            "or dependent constraints",
            used, min_piv,
        )  # fmt: skip
    index = n_neg - kkt.n_mult
    if index < 0:
        return StabilityResult(
            -1, n_neg, n_zero, n_pos, kkt.n_mult, kkt.n_fixed, "failed",
            f"fewer negative pivots ({n_neg}) than multipliers ({kkt.n_mult}): "
            "the constraints are dependent",
            used, min_piv,
        )  # fmt: skip
    return StabilityResult(
        index, n_neg, n_zero, n_pos, kkt.n_mult, kkt.n_fixed, "ok",
        f"index {index} from the inertia of a {N}-row KKT matrix",
        used, min_piv,
    )  # fmt: skip


def constrained_index(
    H,
    C_eq=None,
    n_neg_max: int | None = None,
    *,
    n_pressure: int | None = None,
    method: str = "auto",
    dense_max: int = 400,
) -> StabilityResult:
    """Index of the Hessian H on the null space of the constraints (pressure rows of
    H and the rows C_eq), from the KKT inertia (see :func:`kkt_inertia`).

    ``n_neg_max`` is accepted for API compatibility: the inertia counts every negative
    direction, so no cap is needed (if given, a larger index is still reported
    exactly).
    """
    del n_neg_max
    return kkt_inertia(
        H, C_eq, n_pressure=n_pressure, method=method, dense_max=dense_max
    )


def lowest_eigs(
    H,
    M,
    C_eq=None,
    *,
    k: int = 6,
    sigma: float | None = None,
    n_pressure: int | None = None,
    k_max: int = 64,
) -> EigResult:
    """The k lowest eigenvalues mu of K v = mu M v on the constraint null space.

    Parameters
    ----------
    H : (n, n) Hessian as in :func:`constrained_index`.
    M : (n_u, n_u) or (n, n) mass matrix of the primal dofs (e.g.
        ``MixedProblem.mass_u()``), positive definite on them.
    k : number of eigenvalues wanted.
    sigma : shift (default: slightly below 0, -1e-6 median(diag K / diag M));
        eigenvalues nearest sigma are computed, then the inertia of
        A - s Mhat, s just above the largest one found, confirms that none below it
        is missing; k is doubled (up to k_max) until it does.
    """
    kkt = _build_kkt(H, C_eq, n_pressure)
    n = sp.csr_matrix(H).shape[0]
    M = sp.csr_matrix(M)
    if M.shape[0] > n or M.shape[0] != M.shape[1]:
        raise SolverInputError(f"M: expected a square matrix of size <= {n}")
    Mfull = sp.block_diag([M, sp.csr_matrix((n - M.shape[0], n - M.shape[0]))])
    prim = kkt.free[: kkt.n_prim]
    Mp = Mfull.tocsr()[prim][:, prim]
    N = kkt.A.shape[0]
    Mh = sp.block_diag([Mp, sp.csr_matrix((N - kkt.n_prim, N - kkt.n_prim))]).tocsc()
    A = kkt.A.tocsc()
    if sigma is None:
        dK = A.diagonal()[: kkt.n_prim]
        dM = Mp.diagonal()
        # just below zero, where stability is decided; lowered if eigenvalues are missed
        sigma = -1e-6 * float(np.median(dK / dM))
    msg = ""
    kk = min(k, kkt.n_prim - 2)
    for _attempt in range(12):
        lu = sla.splu((A - sigma * Mh).tocsc())
        op = sla.LinearOperator(A.shape, matvec=lu.solve, dtype=float)
        # a generous Krylov space: with the default 2k+1 ARPACK needs hundreds of
        # restarts on these pencils (measured)
        ncv = min(N, max(4 * kk, 24))
        vals, vecs = sla.eigsh(
            A, k=kk, M=Mh, sigma=sigma, OPinv=op, which="LM", mode="normal", ncv=ncv
        )
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
        top = vals[-1]
        # a check point just above the top eigenvalue (at it the pencil is singular:
        # move further if the inertia reports a zero pivot)
        delta = 1e-5 * max(abs(top), 1e-3 * abs(top - vals[0]), 1e-12)
        for _ in range(4):
            s = top + delta
            check = kkt_inertia(A - s * Mh, None, n_pressure=N - kkt.n_prim)
            if check.status != "singular":
                break
            delta *= 100.0
        below = check.index if check.status == "ok" else -1
        complete = below == vals.size
        if complete:
            msg = f"{vals.size} eigenvalues, none missing below {s:.4g} (inertia)"
            break
        # eigenvalues were missed (far below the shift): find, by inertia, a shift
        # below the whole constrained spectrum, so the nearest are the lowest
        step = max(abs(sigma), abs(top - vals[0]), 1.0)
        s_low = min(sigma, float(vals[0])) - step
        for _ in range(60):
            c = kkt_inertia(A - s_low * Mh, None, n_pressure=N - kkt.n_prim)
            if c.status == "ok" and c.index == 0:
                break
            step *= 4.0
            s_low = min(sigma, float(vals[0])) - step
        sigma = s_low
        kk = min(max(kk, k), k_max, kkt.n_prim - 2)
        msg = (
            f"inertia finds {below} eigenvalues below {s:.4g} but only "
            f"{vals.size} were computed"
        )
    full = np.zeros((n, vals.size))
    full[prim] = vecs[: kkt.n_prim]
    return EigResult(vals[:k], full[:, :k], complete, below, float(sigma), msg)

"""Stability of equilibria: the index of a constrained Hessian, its bounds, and the
one rule that calls a state stable (:func:`is_stable`).

For a state z = [u, p] of a mixed problem, the Hessian of the Lagrangian is
H = [[K, B^T], [B, 0]]: the pressure dofs p are multipliers of the incompressibility
constraint B du = 0. Together with equality rows C (Dirichlet/symmetry, active
contacts) the KKT matrix is

    A = [[H_ff, C_f^T], [C_f, 0]],

where rows of C with a single entry (a fixed dof) are eliminated by restriction to
the free dofs f and the others are kept as multiplier rows. By Sylvester's law of
inertia, if all constraint rows (pressure and C) are independent,

    index = n_negative(A) - n_multipliers,

the number of negative eigenvalues of K on {B du = 0, C du = 0} (dimensionless: a
count). :func:`index_from_inertia` is the only place that applies this formula;
every factorization reaches it through an inertia (:class:`solver.linsolve.Inertia`):

* a scene's own KKT factorization (:meth:`solver.kkt.FixedKKT.stability`: PARDISO's
  LDL^T inertia from iparm, SuperLU's pivots, or a low-rank update of either);
* :func:`constrained_index` from H and C: ``ldlt`` (PARDISO), ``sparse`` (SuperLU
  pivots of a congruence-augmented KKT matrix, below), ``dense`` (Bunch-Kaufman);
* :func:`penalty_index`, the fallback count of a penalized u-u block (below).

An inertia with a pivot counted as zero (a zero eigenvalue, e.g. exactly at a
bifurcation, or dependent constraints), a perturbed or off-diagonal pivot, or fewer
negative pivots than multipliers leaves the index undecided: ``index = -1``.

Bounds. Every active contact row is counted as an equality; that is exact under
strict complementarity. Where some rows are weakly active (multiplier ~ 0, e.g. at a
corner), releasing them enlarges the null space, so by Cauchy interlacing the index
with them released, ``index_upper``, bounds the index from above:
0 <= index <= index_upper (:func:`weak_rows`, :func:`with_upper_bound`).

The rule (:func:`is_stable`): a state is stable when its index is 0; where the index
is undecided, an upper bound of 0 decides it (index <= index_upper = 0). Anything
else (index > 0, or undecided without a zero upper bound) is not stable.

``sparse`` method: the congruence A -> T A T^T with T = [[I, (rho/2) B^T W], [0, I]]
turns K into K + rho B^T W B (W diagonal, positive), which does not change the
inertia and makes the displacement block positive definite on stable states
(Finsler), so a sparse LU with the displacement dofs in reverse Cuthill-McKee order,
each multiplier placed right after the last displacement dof it couples to, and
*diagonal* pivoting only is an LDL^T factorization; its pivots U_ii give the inertia
(:mod:`solver.inertia`). If SuperLU had to pivot off the diagonal the method falls
back to ``dense`` or reports failure.

Penalty count (:func:`penalty_index`): the negative pivots of K + rho s P, P >= 0
with null space the constraint null space, s = max|diag K|. For rho -> infinity these
are K's negative directions on the null space; for finite rho a direction with
v^T K v < -rho s v^T P v (a strongly negative K across a weakly weighted constraint
row) is counted too: the count is then too large. The KKT inertia has no such
parameter (scaling a constraint row is a congruence); the penalty is only a fallback.

``lowest_eigs`` solves the constrained generalized eigenproblem K v = mu M v on the
same null space by shift-invert Lanczos on the KKT pencil, and checks with the
inertia of A - s [[M, 0], [0, 0]] that no eigenvalue below the largest one returned
was missed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .errors import SolverInputError
from .inertia import bunch_kaufman_pivots, pivot_counts, superlu_ldlt
from .linsolve import FactorizationError, Inertia, default_backend, make_factorization
from .protocol import StepFailure

__all__ = [
    "EigResult",
    "StabilityResult",
    "constrained_index",
    "counted",
    "index_from_inertia",
    "index_or_fallback",
    "is_stable",
    "lowest_eigs",
    "penalty_index",
    "undecided",
    "weak_rows",
    "with_upper_bound",
]


def is_stable(index, index_upper=None):
    """The stability rule, the only one (see the module docstring): True where the
    index is 0, or where it is undecided (< 0) and the upper bound ``index_upper``
    is 0. Scalars give a bool, arrays a boolean array (elementwise)."""
    idx = np.asarray(index)
    stable = idx == 0
    if index_upper is not None:
        stable = stable | ((idx < 0) & (np.asarray(index_upper) == 0))
    return bool(stable) if stable.ndim == 0 else stable


@dataclass(frozen=True)
class StabilityResult:
    """Inertia-based stability of a constrained Hessian.

    Attributes
    ----------
    index : negative directions on the null space of every constraint row (each
        active contact row an equality; 0 = stable); -1 if status is not "ok".
    n_negative, n_zero, n_positive : inertia of the KKT matrix.
    n_multipliers : pressure + constraint rows counted as multipliers.
    n_fixed : dofs eliminated by single-entry constraint rows.
    status : "ok", "singular" (a near-zero pivot: a zero eigenvalue, e.g. exactly at
        a bifurcation, or dependent constraints) or "failed".
    method : what decided it: "dense", "sparse", "ldlt" (:func:`constrained_index`),
        a :mod:`solver.linsolve` backend name ("pardiso", "superlu", with
        "+low-rank" for an update of its factorization), "penalty", or
        "factorization" when the matrix could not be factorized.
    min_abs_pivot : smallest |pivot| / largest |pivot|.
    index_upper : the index with the weakly active rows released (an upper bound,
        :func:`with_upper_bound`); equal to ``index`` when no row is weak; -1 if
        undecided.
    n_weak : number of weakly active rows released for ``index_upper``.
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
    index_upper: int | None = None
    n_weak: int = 0

    def __post_init__(self) -> None:
        if self.index_upper is None:
            object.__setattr__(self, "index_upper", self.index)

    @property
    def decided(self) -> bool:
        return self.status == "ok"

    @property
    def stable(self) -> bool:
        return is_stable(self.index, self.index_upper)


def undecided(message: str, method: str, *, n_multipliers: int = 0,
              n_fixed: int = 0) -> StabilityResult:  # fmt: skip
    """A result with no inertia (the matrix was not factorized, or the backend
    gives none): index -1, status "failed"."""
    return StabilityResult(-1, 0, 0, 0, n_multipliers, n_fixed, "failed", message,
                           method, 0.0)  # fmt: skip


def counted(index: int, method: str) -> StabilityResult:
    """A result known only by its count (an index method that returns an int, e.g.
    :meth:`solver.scenes.strip.StripProblem.stability_index_penalty`): status "ok"
    for index >= 0, else "failed"."""
    ok = index >= 0
    return StabilityResult(index if ok else -1, 0, 0, 0, 0, 0,
                           "ok" if ok else "failed",
                           f"index {index} counted by {method}" if ok
                           else f"{method}: undecided", method, 0.0)  # fmt: skip


def index_from_inertia(
    inertia: Inertia,
    n_multipliers: int,
    *,
    method: str,
    n_fixed: int = 0,
    min_abs_pivot: float = 1.0,
) -> StabilityResult:
    """The constrained index n_negative - n_multipliers of a KKT matrix's inertia
    (Sylvester, see the module docstring), or -1 when the inertia is undecided or
    has fewer negative eigenvalues than multipliers (dependent constraints)."""
    inn = inertia
    counts = (inn.n_negative, inn.n_zero, inn.n_positive, n_multipliers, n_fixed)
    if not inn.decided:
        status = "singular" if inn.n_zero else "failed"
        return StabilityResult(-1, *counts, status, inn.reason, method,
                               min_abs_pivot)  # fmt: skip
    index = inn.n_negative - n_multipliers
    if index < 0:
        return StabilityResult(
            -1, *counts, "failed",
            f"fewer negative pivots ({inn.n_negative}) than multipliers "
            f"({n_multipliers}): the constraints are dependent",
            method, min_abs_pivot,
        )  # fmt: skip
    N = inn.n_negative + inn.n_zero + inn.n_positive
    return StabilityResult(
        index, *counts, "ok",
        f"index {index} from the {method} inertia of a {N}-row KKT matrix",
        method, min_abs_pivot,
    )  # fmt: skip


def _pivot_inertia(pivots: np.ndarray, zero_tol: float) -> tuple[Inertia, float]:
    """The inertia of a matrix from its LDL^T pivots (undecided if one is zero)."""
    c = pivot_counts(pivots, zero_tol)
    if c.n_zero:
        reason = (
            f"{c.n_zero} near-zero pivots (relative {c.min_rel:.2g}): a zero "
            "eigenvalue or dependent constraints"
        )
        return Inertia(c.n_positive, c.n_negative, c.n_zero, False, reason), c.min_rel
    return Inertia(c.n_positive, c.n_negative, 0, True), c.min_rel


def index_or_fallback(
    factorized: Callable[[], StabilityResult],
    fallback: Callable[[], StabilityResult] | None = None,
) -> StabilityResult:
    """The index from a scene's own factorization (``factorized()``, which
    factorizes and returns :meth:`solver.kkt.FixedKKT.stability`; a
    :class:`StepFailure` there is an undecided index); where that is undecided,
    ``fallback()`` (e.g. :func:`penalty_index`) if given."""
    try:
        res = factorized()
    except StepFailure as exc:
        res = undecided(str(exc), "factorization")
    if res.decided or fallback is None:
        return res
    return fallback()


def penalty_index(K: sp.spmatrix, P: sp.spmatrix, rho: float = 1e4,
                  zero_tol: float = 1e-13) -> StabilityResult:  # fmt: skip
    """Negative directions of K on the null space of the positive semidefinite P,
    counted as the negative pivots of a diagonal-pivoting symmetric SuperLU
    factorization of K + rho s P, s = max|diag K| (see the module docstring for
    when this count is too large); -1 if SuperLU pivoted off the diagonal or a
    pivot is at most ``zero_tol`` of the largest."""
    s = abs(K.diagonal()).max()
    piv = superlu_ldlt(K + (rho * s) * P, "MMD_AT_PLUS_A")
    if piv is None:
        return undecided("penalty: SuperLU pivoted off the diagonal", "penalty")
    inn, min_rel = _pivot_inertia(piv, zero_tol)
    return index_from_inertia(inn, 0, method="penalty", min_abs_pivot=min_rel)


def weak_rows(pi: np.ndarray, active: np.ndarray, mu_tol: float = 1e-8) -> np.ndarray:
    """Mask of the weakly active rows: active, with multiplier at most ``mu_tol``
    times the largest active multiplier (and at most ``mu_tol`` when all are
    below 1)."""
    act = np.asarray(active, dtype=bool)
    pi = np.asarray(pi)
    scale = max(float(np.max(np.abs(pi[act]), initial=0.0)), 1.0)
    return act & (pi <= mu_tol * scale)


def with_upper_bound(
    res: StabilityResult,
    weak: np.ndarray,
    released: Callable[[], StabilityResult],
) -> StabilityResult:
    """``res`` with ``index_upper``: ``released()``'s index (the same state with
    the ``weak`` rows released), or ``res.index`` when no row is weak. Computed
    also where ``res`` is undecided: there a bound of 0 decides stability
    (:func:`is_stable`)."""
    n_weak = int(np.count_nonzero(weak))
    if n_weak == 0:
        return replace(res, index_upper=res.index, n_weak=0)
    return replace(res, index_upper=released().index, n_weak=n_weak)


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
    return superlu_ldlt(Ar, "NATURAL")


def _index_ldlt(kkt: _KKT) -> StabilityResult | None:
    """The index from PARDISO's symmetric-indefinite LDL^T inertia (weighted
    matching and scaling: the pivots are decided on graded meshes where the
    unscaled relative pivot test of the ``sparse`` method is not); None if
    undecided."""
    fact = make_factorization("pardiso")
    try:
        fact.factor(kkt.A.tocsr())
    except FactorizationError:
        return None
    res = index_from_inertia(fact.inertia(), kkt.n_mult, method="ldlt",
                             n_fixed=kkt.n_fixed)  # fmt: skip
    return res if res.decided else None


_METHODS = ("auto", "ldlt", "dense", "sparse")


def constrained_index(
    H,
    C_eq=None,
    *,
    n_pressure: int | None = None,
    method: str = "auto",
    dense_max: int = 400,
    rho: float = 10.0,
    zero_tol: float = 1e-14,
) -> StabilityResult:
    """Index of the Hessian H on the null space of the constraints (pressure rows of
    H and the rows C_eq) from the inertia of the KKT matrix (module docstring).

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
    if method not in _METHODS:
        raise SolverInputError(
            f"method: expected 'auto', 'ldlt', 'dense' or 'sparse', got {method!r}"
        )
    kkt = _build_kkt(H, C_eq, n_pressure)
    N = kkt.A.shape[0]
    counts = {"n_multipliers": kkt.n_mult, "n_fixed": kkt.n_fixed}
    if method == "ldlt" or (
        method == "auto" and N > dense_max and default_backend() == "pardiso"
    ):
        res = _index_ldlt(kkt)
        if res is not None or method == "ldlt":
            return res or undecided(
                "the LDL^T inertia is undecided (perturbed pivots)", "ldlt", **counts
            )
    piv, used = None, method
    if method == "sparse" or (method == "auto" and N > dense_max):
        piv = _inertia_sparse(kkt, rho)
        used = "sparse"
        if piv is None and method == "sparse":
            return undecided(
                "sparse LDL^T needed off-diagonal pivoting; use method='dense'",
                "sparse", **counts,
            )  # fmt: skip
    if piv is None:
        if N > 4 * dense_max and method == "auto":
            return undecided(
                f"sparse LDL^T failed and the system ({N} rows) is too large for the "
                "dense fallback", "sparse", **counts,
            )  # fmt: skip
        piv = bunch_kaufman_pivots(kkt.A.toarray())
        used = "dense"
    inn, min_rel = _pivot_inertia(piv, zero_tol)
    return index_from_inertia(inn, kkt.n_mult, method=used, n_fixed=kkt.n_fixed,
                              min_abs_pivot=min_rel)  # fmt: skip


def _count_below(A, Mh, n_mult: int, vals: np.ndarray) -> tuple[int, float]:
    """(number of eigenvalues of the pencil below s, s) for a check point s just
    above the top eigenvalue found (at it the pencil is singular: moved further
    while the inertia reports a zero pivot); -1 if undecided."""
    top = vals[-1]
    delta = 1e-5 * max(abs(top), 1e-3 * abs(top - vals[0]), 1e-12)
    for _ in range(4):
        s = top + delta
        check = constrained_index(A - s * Mh, None, n_pressure=n_mult)
        if check.status != "singular":
            break
        delta *= 100.0
    return (check.index if check.status == "ok" else -1), s


def _shift_below_spectrum(A, Mh, n_mult: int, sigma: float, vals: np.ndarray) -> float:
    """A shift below the whole constrained spectrum, found by inertia (eigenvalues
    were missed far below ``sigma``: from there the nearest are the lowest)."""
    step = max(abs(sigma), abs(vals[-1] - vals[0]), 1.0)
    s_low = min(sigma, float(vals[0])) - step
    for _ in range(60):
        c = constrained_index(A - s_low * Mh, None, n_pressure=n_mult)
        if c.index == 0:  # no eigenvalue below s_low (a count, not a stability)
            break
        step *= 4.0
        s_low = min(sigma, float(vals[0])) - step
    return s_low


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
    # ARPACK's start vector drawn as SciPy does (uniform in [-1, 1]) but seeded:
    # unseeded (SciPy >= 1.15 draws it from an unseeded generator) the eigenvector's
    # sign changed from run to run, and with it the beam's buckled branch (measured
    # on the starting commit of issue 26: two `solve beam` runs, 85 and 63 points,
    # nucleation strain 0.400 and 0.344)
    v0 = np.random.default_rng(0).uniform(-1.0, 1.0, N)
    for _attempt in range(12):
        lu = sla.splu((A - sigma * Mh).tocsc())
        op = sla.LinearOperator(A.shape, matvec=lu.solve, dtype=float)
        # a generous Krylov space: with the default 2k+1 ARPACK needs hundreds of
        # restarts on these pencils (measured)
        ncv = min(N, max(4 * kk, 24))
        vals, vecs = sla.eigsh(
            A,
            k=kk,
            M=Mh,
            sigma=sigma,
            OPinv=op,
            which="LM",
            mode="normal",
            ncv=ncv,
            v0=v0,
        )
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
        below, s = _count_below(A, Mh, N - kkt.n_prim, vals)
        complete = below == vals.size
        if complete:
            msg = f"{vals.size} eigenvalues, none missing below {s:.4g} (inertia)"
            break
        sigma = _shift_below_spectrum(A, Mh, N - kkt.n_prim, sigma, vals)
        kk = min(max(kk, k), k_max, kkt.n_prim - 2)
        msg = (
            f"inertia finds {below} eigenvalues below {s:.4g} but only "
            f"{vals.size} were computed"
        )
    full = np.zeros((n, vals.size))
    full[prim] = vecs[: kkt.n_prim]
    return EigResult(vals[:k], full[:, :k], complete, below, float(sigma), msg)

"""Inertia (numbers of positive, negative and zero eigenvalues) of a symmetric matrix
from the pivots of a symmetric factorization P A Pᵀ = L D Lᵀ.

By Sylvester's law of inertia, A and D have the same inertia; D is block diagonal
with 1×1 and 2×2 pivot blocks, so the signs of the pivot blocks' eigenvalues are the
inertia of A. A pivot whose magnitude is at most ``zero_tol`` times the largest is
counted as zero: its sign is not the matrix's (a zero eigenvalue, or dependent rows).

Sources of pivots here (pure functions, no solver state; :mod:`solver.stability`
turns the counts into a constrained index):

* :func:`bunch_kaufman_pivots` — dense Bunch–Kaufman ``scipy.linalg.ldl``;
* :func:`superlu_ldlt_pivots` — a SciPy SuperLU factorization made with diagonal
  pivoting in symmetric mode: when no off-diagonal pivot was taken
  (``perm_r == perm_c``) U = D Lᵀ and diag(U) are the pivots; otherwise the factor
  is not symmetric and there are none.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

__all__ = [
    "PivotCounts",
    "bunch_kaufman_pivots",
    "pivot_counts",
    "superlu_ldlt",
    "superlu_ldlt_pivots",
]


class PivotCounts(NamedTuple):
    """Sign counts of pivots; ``min_rel`` = smallest |pivot| / largest |pivot|."""

    n_positive: int
    n_negative: int
    n_zero: int
    min_rel: float


def pivot_counts(pivots: np.ndarray, zero_tol: float) -> PivotCounts:
    """Signs of ``pivots`` (eigenvalues of the pivot blocks), a pivot with
    |d| <= zero_tol max|d| counted as zero."""
    piv = np.asarray(pivots, dtype=float)
    amax = float(np.max(np.abs(piv))) if piv.size else 1.0
    rel = np.abs(piv) / amax if amax > 0 else np.zeros_like(piv)
    zero = rel <= zero_tol
    n_zero = int(np.count_nonzero(zero))
    n_neg = int(np.count_nonzero((piv < 0) & ~zero))
    min_rel = float(rel.min()) if piv.size else 1.0
    return PivotCounts(int(piv.size - n_neg - n_zero), n_neg, n_zero, min_rel)


def bunch_kaufman_pivots(A: np.ndarray) -> np.ndarray:
    """Eigenvalues of the 1×1 and 2×2 pivot blocks of ``scipy.linalg.ldl(A)``."""
    _, D, _ = la.ldl(A, lower=True)
    n = D.shape[0]
    off = np.abs(np.diag(D, -1)) > 0
    vals: list[float] = []
    i = 0
    while i < n:
        if i + 1 < n and off[i]:
            vals.extend(np.linalg.eigvalsh(D[i : i + 2, i : i + 2]))
            i += 2
        else:
            vals.append(D[i, i])
            i += 1
    return np.array(vals)


def superlu_ldlt_pivots(lu) -> np.ndarray | None:
    """diag(U) of a SuperLU factorization when it is an LDLᵀ (no off-diagonal
    pivot: ``perm_r == perm_c``), else None."""
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return None
    return lu.U.diagonal()


def superlu_ldlt(A: sp.spmatrix, permc_spec: str) -> np.ndarray | None:
    """Pivots of SuperLU in symmetric mode with diagonal pivoting only
    (``diag_pivot_thresh = 0``) and column order ``permc_spec``; None when SuperLU
    fails (exactly singular) or had to pivot off the diagonal."""
    try:
        lu = sla.splu(
            sp.csc_matrix(A),
            permc_spec=permc_spec,
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError:
        return None
    return superlu_ldlt_pivots(lu)

"""Constrained index from the KKT inertia, checked against null-space eigenvalues."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp

from solver.errors import SolverInputError
from solver.stability import constrained_index, lowest_eigs


def random_kkt(n_u: int, n_p: int, n_fix: int, n_gen: int, shift: float, seed: int):
    """H = [[K, B^T], [B, 0]] with K = Q diag Q^T shifted so that some eigenvalues on
    the null space are negative; Dirichlet rows on n_fix dofs, n_gen general rows."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n_u, n_u))
    K = A @ A.T / n_u - shift * np.eye(n_u)
    B = rng.standard_normal((n_p, n_u))
    H = np.block([[K, B.T], [B, np.zeros((n_p, n_p))]])
    fixed = rng.choice(n_u, n_fix, replace=False)
    rows = [np.eye(n_u + n_p)[f] for f in fixed]
    G = np.hstack([rng.standard_normal((n_gen, n_u)), np.zeros((n_gen, n_p))])
    C = np.vstack(rows + [G]) if (n_fix + n_gen) else np.zeros((0, n_u + n_p))
    # exact: eigenvalues of K on the null space of [B; C_u]
    Z = la.null_space(np.vstack([B, C[:, :n_u]]))
    exact = int(np.sum(np.linalg.eigvalsh(Z.T @ K @ Z) < 0))
    return sp.csr_matrix(H), sp.csr_matrix(C), exact


@pytest.mark.parametrize("method", ["dense", "sparse"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3], ids=lambda s: f"seed{s}")
def test_index_matches_null_space_eigenvalues(method, seed):
    H, C, exact = random_kkt(40, 8, 5, 3, shift=1.0 + 0.3 * seed, seed=seed)
    r = constrained_index(H, C, method=method)
    assert r.status == "ok", r.message
    assert exact > 0
    assert r.index == exact, f"{method}: index {r.index}, exact {exact}"
    assert r.n_multipliers == 8 + 3 and r.n_fixed == 5


def test_explicit_pressure_count_equals_detection():
    H, C, exact = random_kkt(30, 6, 3, 0, shift=0.8, seed=5)
    assert constrained_index(H, C, n_pressure=6).index == exact
    assert constrained_index(H, C).index == exact


def test_negative_eigenvalues_far_from_a_shift_are_counted():
    """A single eigenvalue near a shift at 0 would be the positive 0.01 one; the
    inertia still finds the two far negative directions, and lowest_eigs (started
    near 0) moves its shift down until the inertia confirms none is missing."""
    n = 60
    d = np.linspace(1.0, 50.0, n)
    d[:3] = [-500.0, -300.0, 0.01]
    H = sp.diags(d).tocsr()
    M = sp.eye(n).tocsr()
    r = constrained_index(H, None)
    assert r.index == 2
    e = lowest_eigs(H, M, None, k=3, sigma=0.0)
    assert e.complete, e.message
    np.testing.assert_allclose(e.eigenvalues, [-500.0, -300.0, 0.01], rtol=1e-8)


def test_zero_eigenvalue_is_reported_singular():
    H = sp.diags([1.0, 2.0, 0.0, 3.0]).tocsr()
    H = H + sp.csr_matrix(([1e-300], ([0], [0])), shape=(4, 4))
    r = constrained_index(H, None, n_pressure=0)
    assert r.status == "singular" and r.index == -1


def test_lowest_eigs_match_dense_generalized_problem():
    H, C, _ = random_kkt(30, 5, 4, 0, shift=0.5, seed=7)
    rng = np.random.default_rng(7)
    A = rng.standard_normal((30, 30))
    M = A @ A.T / 30 + np.eye(30)
    e = lowest_eigs(H, sp.csr_matrix(M), C, k=3)
    Hd = H.toarray()
    fixed = C.indices
    free = np.setdiff1d(np.arange(30), fixed)
    Z = la.null_space(Hd[30:, :30][:, free])
    K = Hd[:30, :30][np.ix_(free, free)]
    Mf = M[np.ix_(free, free)]
    exact = la.eigh(Z.T @ K @ Z, Z.T @ Mf @ Z, eigvals_only=True)[:3]
    np.testing.assert_allclose(e.eigenvalues, exact, rtol=1e-8, atol=1e-10)
    assert e.complete


def test_bad_inputs_are_named():
    with pytest.raises(SolverInputError, match="method"):
        constrained_index(sp.eye(3).tocsr(), None, method="qr")
    with pytest.raises(SolverInputError, match="C_eq"):
        constrained_index(sp.eye(3).tocsr(), sp.eye(2, 4).tocsr())
    with pytest.raises(SolverInputError, match="symmetric"):
        constrained_index(sp.csr_matrix(np.triu(np.ones((3, 3)))), None)

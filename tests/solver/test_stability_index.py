"""The one stability index (solver.stability) on matrices of known inertia: every
backend (dense, sparse, PARDISO LDLᵀ, the scenes' fixed-pattern KKT with PARDISO or
SuperLU, its low-rank update) against the count of negative eigenvalues on the
constraint null space; zero eigenvalues and dependent constraints; the upper bound
with weakly active rows; the penalty fallback and its known failure; the rule."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp

from solver.kkt import FixedKKT
from solver.linsolve import available_backends
from solver.stability import (
    constrained_index,
    index_or_fallback,
    is_stable,
    penalty_index,
    weak_rows,
    with_upper_bound,
)

N_U, N_P, N_C, N_FIX = 36, 6, 3, 4
N_NULL = N_U - N_FIX - N_P - N_C
KKT_BACKENDS = [b for b in available_backends() if b != "superlu-colamd"]
METHODS = ["dense", "sparse"] + (["ldlt"] if "pardiso" in KKT_BACKENDS else [])
# the scene path on dense random blocks: SuperLU pivots off the diagonal there (no
# inertia, see test_every_backend_gives_the_null_space_count), PARDISO decides
DECIDING_KKT = [b for b in KKT_BACKENDS if b == "pardiso"]


def chosen_problem(null_eigs, seed: int, coupling: float = 1.0):
    """H = [[K, Bᵀ], [B, 0]] and rows C (N_FIX single-entry rows fixing dofs, N_C
    general rows) whose Hessian on the null space of [B; C] has exactly the
    eigenvalues ``null_eigs`` (K = Q M Qᵀ on the free dofs, Q orthonormal, the
    constraint rows spanning Q's first N_P + N_C columns, M's null-space block
    diagonal); entries on the fixed dofs are random (they are eliminated)."""
    rng = np.random.default_rng(seed)
    free = np.sort(rng.choice(N_U, N_U - N_FIX, replace=False))
    fixed = np.setdiff1d(np.arange(N_U), free)
    nf, m = free.size, N_P + N_C
    Q, _ = np.linalg.qr(rng.standard_normal((nf, nf)))
    M = np.zeros((nf, nf))
    A = rng.standard_normal((m, m))
    M[:m, :m] = A + A.T
    G = coupling * rng.standard_normal((m, nf - m))
    M[:m, m:], M[m:, :m] = G, G.T
    M[m:, m:] = np.diag(null_eigs)
    K = rng.standard_normal((N_U, N_U))
    K = K + K.T
    K[np.ix_(free, free)] = Q @ M @ Q.T
    R = rng.standard_normal((m, m)) + 3.0 * np.eye(m)  # invertible mixing
    rows = np.zeros((m, N_U))
    rows[:, free] = R @ Q[:, :m].T
    rows[:, fixed] = rng.standard_normal((m, N_FIX))
    B, Cg = rows[:N_P], rows[N_P:]
    n = N_U + N_P
    H = np.zeros((n, n))
    H[:N_U, :N_U], H[:N_U, N_U:], H[N_U:, :N_U] = K, B.T, B
    fix_rows = np.eye(n)[fixed]
    C = np.vstack([fix_rows, np.hstack([Cg, np.zeros((N_C, N_P))])])
    return sp.csr_matrix(H), sp.csr_matrix(C), free


def dense_index(H, C, n_u: int = N_U) -> int:
    """Negative eigenvalues of K on the null space of [B; C_u], computed densely."""
    Hd, Cd = H.toarray(), C.toarray()
    Z = la.null_space(np.vstack([Hd[n_u:, :n_u], Cd[:, :n_u]]))
    return int(np.sum(np.linalg.eigvalsh(Z.T @ Hd[:n_u, :n_u] @ Z) < 0))


def null_eigs(n_neg: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(100 + seed)
    mag = np.exp(rng.uniform(np.log(0.05), np.log(20.0), N_NULL))
    return np.where(np.arange(N_NULL) < n_neg, -mag, mag)


def fixed_kkt_index(H, C, free, backend: str, n_active: int | None = None):
    """The scenes' path: FixedKKT with the general rows of C as contact rows (all
    active unless ``n_active``), the fixed dofs eliminated."""
    n = H.shape[0]
    rows = sp.csr_matrix(C.toarray()[N_FIX:])
    f = np.concatenate([free, np.arange(N_U, n)])
    kkt = FixedKKT(H.indptr, H.indices, f, rows, n_pressure=N_P, solver=backend)
    act = np.arange(rows.shape[0]) < (rows.shape[0] if n_active is None else n_active)
    kkt.factor(kkt.data(H.data, act))
    return kkt, act, kkt.stability(act)


@pytest.mark.parametrize("n_neg", [0, 1, 4])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_backend_gives_the_null_space_count(n_neg, seed):
    H, C, free = chosen_problem(null_eigs(n_neg, seed), seed)
    assert dense_index(H, C) == n_neg  # the construction itself
    got = {m: constrained_index(H, C, method=m) for m in METHODS}
    for b in KKT_BACKENDS:
        got[f"fixed-{b}"] = fixed_kkt_index(H, C, free, b)[2]
    for name, r in got.items():
        if name == "fixed-superlu" and not r.decided:
            # SuperLU in symmetric mode had to pivot off the diagonal on these dense
            # blocks (measured: 24-26 of 41 pivots): no inertia, never a wrong one;
            # its decided inertia is checked in tests/solver/test_kkt.py
            assert r.index == -1 and "off-diagonal" in r.message, r.message
            continue
        assert r.status == "ok", f"{name}: {r.message}"
        assert r.index == r.index_upper == n_neg, f"{name}: {r.index} != {n_neg}"
        assert r.stable == (n_neg == 0)
    assert {"dense", "sparse"} <= {k for k, r in got.items() if r.decided}
    assert got["dense"].n_multipliers == N_P + N_C and got["dense"].n_fixed == N_FIX


@pytest.mark.parametrize("backend", DECIDING_KKT)
def test_low_rank_update_gives_the_index_of_the_other_active_set(backend):
    H, C, free = chosen_problem(null_eigs(2, 4), 4)
    kkt, act, _ = fixed_kkt_index(H, C, free, backend, n_active=1)
    key = (act.tobytes(), None, np.zeros(1), 0.0)
    kkt.remember(key)
    for k in (0, 2, 3):
        other = np.arange(N_C) < k
        assert kkt.serves((other.tobytes(), None, np.zeros(1), 0.0))
        r = kkt.stability(other)
        keep = np.concatenate([np.arange(N_FIX), N_FIX + np.flatnonzero(other)])
        exact = dense_index(H, sp.csr_matrix(C.toarray()[keep]))
        assert r.method == f"{backend}+low-rank"
        assert r.status == "ok" and r.index == exact, (k, r.index, exact, r.message)


@pytest.mark.parametrize("method", ["dense", "sparse"])
def test_a_zero_eigenvalue_at_a_bifurcation_is_undecided(method):
    """Exactly at a bifurcation (one null-space eigenvalue 0) no index is claimed;
    on the two sides (+-1e-6) the index is decided and differs by one."""
    eigs = null_eigs(2, 5)
    H0, C, _ = chosen_problem(np.concatenate([eigs[:-1], [0.0]]), 5)
    r = constrained_index(H0, C, method=method)
    assert r.status == "singular" and r.index == -1, r.message
    assert not r.stable and not is_stable(r.index, r.index_upper)
    sides = [
        constrained_index(
            chosen_problem(np.concatenate([eigs[:-1], [s]]), 5)[0], C, method=method
        ).index
        for s in (1e-6, -1e-6)
    ]
    assert sides == [2, 3]


@pytest.mark.parametrize("backend", KKT_BACKENDS)
def test_a_zero_eigenvalue_leaves_the_scene_kkt_undecided(backend):
    """PARDISO perturbs the zero pivot (iparm(14) > 0: undecided, also after the
    reanalysis); SuperLU reports its off-diagonal or tiny pivot."""
    eigs = null_eigs(1, 6)
    H, C, free = chosen_problem(np.concatenate([eigs[:-1], [0.0]]), 6)
    r = fixed_kkt_index(H, C, free, backend)[2]
    assert r.index == -1 and not r.decided and not r.stable, r.message


def dependent_problem(seed: int):
    """chosen_problem with one more general row equal to the sum of the last two."""
    H, C, free = chosen_problem(null_eigs(0, seed), seed)
    Cd = C.toarray()
    dep = Cd[-1] + Cd[-2]
    return H, sp.csr_matrix(np.vstack([Cd, dep])), free


@pytest.mark.parametrize("method", METHODS)
def test_dependent_constraints_are_undecided(method):
    H, C, _ = dependent_problem(7)
    r = constrained_index(H, C, method=method)
    assert r.index == -1 and r.status in ("singular", "failed"), r.message
    assert not r.stable


@pytest.mark.parametrize("backend", DECIDING_KKT)
def test_the_upper_bound_decides_an_undecided_index(backend):
    """Dependent contact rows, the dependent one weakly active: the index with every
    row active is undecided; releasing the weak row decides it (upper bound 0), so
    the state is stable by the rule (index <= index_upper = 0)."""
    H, C, free = dependent_problem(8)
    n = H.shape[0]
    rows = sp.csr_matrix(C.toarray()[N_FIX:])
    f = np.concatenate([free, np.arange(N_U, n)])
    kkt = FixedKKT(H.indptr, H.indices, f, rows, n_pressure=N_P, solver=backend)
    act = np.ones(rows.shape[0], dtype=bool)
    pi = np.array([1.0, 2.0, 0.5, 1e-12])  # the dependent row carries no force

    def at(a):
        def factorized():
            kkt.factor(kkt.data(H.data, a))
            return kkt.stability(a)

        return index_or_fallback(factorized)

    lower = at(act)
    assert lower.index == -1, lower.message
    weak = weak_rows(pi, act)
    assert weak.tolist() == [False, False, False, True]
    res = with_upper_bound(lower, weak, lambda: at(act & ~weak))
    assert (res.index, res.index_upper, res.n_weak) == (-1, 0, 1)
    assert res.stable and is_stable(res.index, res.index_upper)


@pytest.mark.parametrize("method", METHODS)
def test_the_upper_bound_decides_an_undecided_index_from_h_and_c(method):
    H, C, _ = dependent_problem(8)
    lower = constrained_index(H, C, method=method)
    released = constrained_index(H, sp.csr_matrix(C.toarray()[:-1]), method=method)
    res = with_upper_bound(lower, np.array([True]), lambda: released)
    assert (res.index, res.index_upper) == (-1, 0) and res.stable


def test_the_upper_bound_bounds_the_index_from_above():
    """Releasing a row enlarges the null space: index <= index_upper, both exact."""
    uppers = []
    for seed in range(6):
        H, C, free = chosen_problem(null_eigs(1, seed), seed, coupling=4.0)
        with_row = constrained_index(H, C, method="dense")
        released = constrained_index(H, sp.csr_matrix(C.toarray()[:-1]),
                                     method="dense")  # fmt: skip
        res = with_upper_bound(with_row, np.array([True]), lambda r=released: r)
        exact_upper = dense_index(H, sp.csr_matrix(C.toarray()[:-1]))
        assert res.index == 1 and res.index_upper == exact_upper >= 1
        uppers.append(res.index_upper)
    assert max(uppers) > 1, uppers  # the bound is not always the index itself


def penalty_parts(H, C, free):
    """K on the free u dofs and P = Bᵀ B + C_uᵀ C_u (null space: the constraints')."""
    Hd, Cd = H.toarray(), C.toarray()
    K = Hd[np.ix_(free, free)]
    R = np.vstack([Hd[N_U:, free], Cd[N_FIX:, free]])
    return sp.csr_matrix(K), sp.csr_matrix(R.T @ R)


@pytest.mark.parametrize("n_neg", [0, 2])
def test_penalty_count_agrees_on_well_scaled_rows(n_neg):
    H, C, free = chosen_problem(null_eigs(n_neg, 9), 9)
    r = penalty_index(*penalty_parts(H, C, free))
    assert r.status == "ok" and r.index == n_neg and r.method == "penalty"


def test_penalty_overcounts_across_a_weakly_weighted_row():
    """The penalty's known failure: K strongly negative (-5) in a direction held
    only by a constraint row of norm 1e-3: rho s |c|^2 = 1e4 s 1e-6 <= 0.2 < 5
    (s = max|diag K| <= 20) leaves that direction negative, so the count is one too
    large. The KKT inertia does not see the row's scale (a congruence) and stays
    exact."""
    rng = np.random.default_rng(11)
    n = 12
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    M = np.diag(np.concatenate([[-5.0], [2.0, 3.0], null_eigs(1, 11)[: n - 3]]))
    K = Q @ M @ Q.T
    rows = Q[:, :3].T.copy()
    for eps, want_penalty in ((1.0, 1), (1e-3, 2)):
        rows[0] = eps * Q[:, 0]
        H = sp.csr_matrix(K)
        C = sp.csr_matrix(rows)
        exact = constrained_index(H, C, n_pressure=0, method="dense")
        assert exact.index == 1 == dense_index(H, C, n_u=n)
        pen = penalty_index(H, sp.csr_matrix(rows.T @ rows))
        assert pen.index == want_penalty, (eps, pen.index)


def test_the_rule_on_scalars_and_arrays():
    assert is_stable(0) is True and is_stable(1) is False and is_stable(-1) is False
    assert is_stable(-1, 0) is True and is_stable(-1, 2) is False
    assert is_stable(0, 3) is True  # the index with every row active decides
    idx = np.array([0, 1, -1, -1, 2])
    up = np.array([0, 1, 0, -1, 3])
    np.testing.assert_array_equal(is_stable(idx), [True, False, False, False, False])
    np.testing.assert_array_equal(is_stable(idx, up), [True, False, True, False, False])

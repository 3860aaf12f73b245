"""The fixed-pattern KKT matrix (solver.kkt): solves of the nonsymmetric Jacobian and
the inertia of its symmetric form against dense linear algebra, for many active sets
on one symbolic analysis."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from solver.kkt import FixedKKT
from solver.linsolve import available_backends

N_U, N_P, M = 40, 12, 10


def _saddle(seed: int):
    """A mixed problem's Hessian H = [[K, Bᵀ], [B, 0]] (K symmetric, indefinite, u
    dofs 0..N_U-1; pressures after) and M contact rows on single u dofs."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((N_U, N_U))
    K = A + A.T + np.diag(np.linspace(-2.0, 12.0, N_U))
    K[np.abs(K) < 1.0] = 0.0  # sparse-ish
    Bc = np.zeros((N_P, N_U))
    for i in range(N_P):
        cols = rng.choice(N_U, 4, replace=False)
        Bc[i, cols] = rng.standard_normal(4)
    H = np.zeros((N_U + N_P, N_U + N_P))
    H[:N_U, :N_U] = K
    H[:N_U, N_U:] = Bc.T
    H[N_U:, :N_U] = Bc
    rows = rng.choice(N_U, M, replace=False)
    C = sp.csr_matrix((rng.choice([-1.0, 1.0], M), (np.arange(M), rows)),
                      shape=(M, N_U + N_P))  # fmt: skip
    return sp.csr_matrix(H), C


def _dense_S(H: np.ndarray, C: np.ndarray, act: np.ndarray) -> np.ndarray:
    n, m = H.shape[0], C.shape[0]
    S = np.zeros((n + m, n + m))
    S[:n, :n] = H
    Ca = C * act[:, None]
    S[:n, n:] = Ca.T
    S[n:, :n] = Ca
    S[n:, n:] = np.diag(np.where(act, 0.0, 1.0))
    return S


@pytest.mark.parametrize("solver", [s for s in available_backends()
                                    if s != "superlu-colamd"])  # fmt: skip
def test_inertia_and_solves_for_every_active_set_on_one_analysis(solver):
    H, C = _saddle(3)
    n = H.shape[0]
    kkt = FixedKKT(H.indptr, H.indices, np.arange(n), C, n_pressure=N_P,
                   solver=solver)  # fmt: skip
    rng = np.random.default_rng(7)
    Hd, Cd = H.toarray(), C.toarray()
    decided = 0
    for trial in range(25):
        act = rng.random(M) < (trial % 5) / 4.0
        kkt.factor(kkt.data(H.data, act))
        S = _dense_S(Hd, Cd, act)
        # the nonsymmetric Jacobian J = [[H, Cᵀ], [-C_A; I_I]] solved through S
        J = np.zeros_like(S)
        J[:n, :n], J[:n, n:] = Hd, Cd.T
        J[n:, :n] = -Cd * act[:, None]
        J[n:, n:] = np.diag(np.where(act, 0.0, 1.0))
        r = rng.standard_normal(n + M)
        x = kkt.solve(act, r)
        assert np.linalg.norm(J @ x - r) <= 1e-9 * np.linalg.norm(r)
        inn = kkt.inertia()
        if inn.decided:
            decided += 1
            ev = np.linalg.eigvalsh(S)
            assert inn.n_negative == int(np.sum(ev < 0))
            assert inn.n_positive == int(np.sum(ev > 0))
    if solver == "pardiso":
        # one symbolic analysis (of the all-active matrix) serves every active set,
        # and the inertia is decided for all of them
        assert kkt.fact.n_analyses == 1
        assert decided == 25


def test_all_active_values_store_every_row_and_no_unit_diagonal():
    H, C = _saddle(5)
    n = H.shape[0]
    kkt = FixedKKT(H.indptr, H.indices, np.arange(n), C, n_pressure=N_P,
                   solver="superlu")  # fmt: skip
    act = np.zeros(M, dtype=bool)
    act[::3] = True
    every = kkt.matrix(kkt.all_active(kkt.data(H.data, act))).toarray()
    ref = _dense_S(H.toarray(), C.toarray(), np.ones(M, dtype=bool))
    assert np.array_equal(every, ref)


@pytest.mark.parametrize("solver", [s for s in available_backends()
                                    if s != "superlu-colamd"])  # fmt: skip
def test_low_rank_update_solves_and_counts_like_a_factorization_of_the_new_set(solver):
    """Another active set from the same factorization (Woodbury solves, Haynsworth
    inertia): against dense solves and eigenvalues for 1..6 switched rows, on and
    off; beyond MAX_LOW_RANK rows it declines (the caller factorizes)."""
    H, C = _saddle(11)
    n = H.shape[0]
    kkt = FixedKKT(H.indptr, H.indices, np.arange(n), C, n_pressure=N_P,
                   solver=solver)  # fmt: skip
    Hd, Cd = H.toarray(), C.toarray()
    rng = np.random.default_rng(2)
    w, lam = rng.standard_normal(5), 0.3
    checked = served = 0
    for trial in range(20):
        base = rng.random(M) < 0.5
        kkt.factor(kkt.data(H.data, base))
        kkt.remember((base.tobytes(), 0.0, w, lam))
        k = 1 + trial % 6
        act = base.copy()
        flip = rng.choice(M, k, replace=False)
        act[flip] = ~act[flip]
        n_before = kkt.n_low_rank
        if not kkt.serves((act.tobytes(), 0.0, w, lam)):
            # declined only where PARDISO perturbed a pivot of the base (its solves
            # are then not S's to round-off): the caller factorizes
            assert solver == "pardiso" and kkt.fact.iparm[13] > 0
            continue
        assert kkt.n_low_rank == n_before + 1
        served += 1
        S = _dense_S(Hd, Cd, act)
        J = np.zeros_like(S)  # the nonsymmetric Jacobian, as above
        J[:n, :n], J[:n, n:] = Hd, Cd.T
        J[n:, :n] = -Cd * act[:, None]
        J[n:, n:] = np.diag(np.where(act, 0.0, 1.0))
        r = rng.standard_normal((n + M, 2))
        x = kkt.solve(act, r)
        assert np.linalg.norm(J @ x - r) <= 1e-9 * np.linalg.norm(r)
        inn = kkt.inertia()
        base_inn = kkt.fact.inertia()
        if base_inn.decided:
            ev = np.linalg.eigvalsh(S)
            assert inn.decided
            assert inn.n_negative == int(np.sum(ev < 0))
            assert inn.n_positive == int(np.sum(ev > 0))
            checked += 1
        # the update does not serve the factorized set's solves, nor another state
        with pytest.raises(Exception, match="not factorized"):
            kkt.solve(base, r)
        assert not kkt.serves((act.tobytes(), 0.0, w + 1.0, lam))
        assert kkt.serves_stale(act)
    assert served >= 12
    if solver == "pardiso":
        assert checked == served  # decided wherever served
    base = np.zeros(M, dtype=bool)
    kkt.factor(kkt.data(H.data, base))
    kkt.remember((base.tobytes(), 0.0, w, lam))
    many = np.zeros(M, dtype=bool)
    many[: FixedKKT.MAX_LOW_RANK + 1] = True
    assert not kkt.serves((many.tobytes(), 0.0, w, lam))


def test_the_allocator_setting_is_applied_once_and_can_be_refused(monkeypatch):
    import sys

    from solver import allocator

    monkeypatch.setattr(allocator, "_done", None)
    monkeypatch.setenv("SULCUS_KEEP_MALLOC", "0")
    assert allocator.keep_freed_memory() is False
    monkeypatch.setattr(allocator, "_done", None)
    monkeypatch.delenv("SULCUS_KEEP_MALLOC")
    expect = sys.platform.startswith("linux")
    assert allocator.keep_freed_memory() is expect  # glibc's mallopt accepted both
    assert allocator.keep_freed_memory() is expect  # once: the answer is kept


def _mixed_kkt(element: str, kappa: float, seed: int, k_seed: int):
    """A small mixed problem and its FixedKKT with a constant matrix, springs,
    6 fixed dofs and 5 contact rows: (mp, kkt, rng)."""
    import skfem

    from solver.mixed import MixedProblem

    m = skfem.MeshTri.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 0.5, 4))
    mp = MixedProblem(m.with_boundaries({}), element, kappa=kappa)
    rng = np.random.default_rng(seed)
    n = mp.n
    free = np.sort(rng.choice(n, n - 6, replace=False))
    rows = rng.choice(mp.n_u, 5, replace=False)
    C = sp.csr_matrix((rng.standard_normal(5), (np.arange(5), rows)), shape=(5, n))
    K0 = sp.random(n, n, density=0.01, random_state=k_seed)
    kkt = FixedKKT(*mp.hessian_pattern, free, C, const=K0 + K0.T,
                   diag_dofs=np.arange(0, mp.n_u, 7), n_pressure=mp.n_p)  # fmt: skip
    return mp, kkt, rng


@pytest.mark.parametrize("element", ["p2p1-aug", "p2p1", "p1p0"])
def test_values_from_hessian_parts_equal_those_of_the_assembled_hessian(element):
    """S's entries from the element entries scattered straight into S
    (:meth:`FixedKKT.data_parts`) equal those through the assembled H, with a
    constant matrix, springs, fixed dofs and contact rows, to round-off; both
    element paths (matrix products on affine triangles, per-element products)."""
    mp, kkt, rng = _mixed_kkt(element, 5.0, seed=11, k_seed=3)
    n = mp.n
    for general in (False, True):
        if general:
            mp._affine = None
        for _ in range(2):
            z = mp.homogeneous(0.8) + 0.05 * rng.standard_normal(n)
            act = rng.random(5) < 0.5
            a = kkt.data(mp.hessian_data(z), act, 0.3)
            b = kkt.data_parts(*mp.hessian_parts(z), act, 0.3)
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-14 * np.abs(a).max())


@pytest.mark.parametrize("element,kappa", [("p2p1-aug", 5.0), ("p2p1", 0.0),
                                           ("p2b-p1dg-aug", 5.0)])  # fmt: skip
def test_upper_triangle_from_the_hessians_halves_equals_the_full_entries(
    element, kappa
):
    """The upper triangle of S from one entry of each symmetric pair of the
    element matrices (:meth:`FixedKKT.data_parts_upper` of
    ``MixedProblem.hessian_half_parts``) equals the upper triangle of the full
    entries (:meth:`FixedKKT.data`), with a constant matrix, springs, fixed dofs
    and contact rows, to round-off; a PARDISO factorization from either gives the
    same solution and inertia. The half element entries sit on the upper
    triangle of H: scattered alone they leave its strictly lower part zero."""
    mp, kkt, rng = _mixed_kkt(element, kappa, seed=12, k_seed=4)
    n = mp.n
    indptr, indices = mp.hessian_pattern
    r = np.repeat(np.arange(n), np.diff(indptr))
    for _ in range(2):
        z = mp.homogeneous(0.8) + 0.05 * rng.standard_normal(n)
        act = rng.random(5) < 0.5
        full = kkt.data(mp.hessian_data(z), act, 0.3)
        half = mp.hessian_half_parts(z)
        up = kkt.data_parts_upper(*half, act, 0.3)
        np.testing.assert_allclose(up, kkt.upper(full), rtol=0,
                                   atol=1e-14 * np.abs(full).max())  # fmt: skip
        h_half = np.bincount(half[1], weights=half[2], minlength=indices.size)
        assert np.all(h_half[r > indices] == 0.0)
        h_var = mp.hessian_data(z) - half[0]  # the state-dependent entries
        on_upper = r <= indices
        np.testing.assert_allclose(h_half[on_upper], h_var[on_upper], rtol=0,
                                   atol=1e-14 * np.abs(h_var).max())  # fmt: skip
        if "pardiso" in available_backends():
            b = rng.standard_normal(kkt.N)
            kkt.factor(full)
            x_full, in_full = kkt.fact.solve(b), kkt.fact.inertia()
            kkt.factor(up, upper=True)
            np.testing.assert_allclose(kkt.fact.solve(b), x_full, rtol=1e-10,
                                       atol=1e-12 * np.abs(x_full).max())  # fmt: skip
            assert kkt.fact.inertia() == in_full
    mp._affine = None  # per-element kernels: no halves
    assert mp.hessian_half_parts(z) is None


@pytest.mark.parametrize("solver", [s for s in available_backends()
                                    if s != "superlu-colamd"])  # fmt: skip
def test_a_solve_is_reused_for_the_same_rhs_and_for_the_other_piece(solver):
    """The last solve on a factorization is kept: the same right-hand side again
    is not solved, and on a low-rank update one that differs only in the switched
    rows' multiplier entries (a tangent's df/dlam on a corner's other piece) comes
    from it and the update's columns, not from a new solve: both equal dense
    solves of the Jacobian. A new factorization forgets it."""
    H, C = _saddle(13)
    n = H.shape[0]
    kkt = FixedKKT(H.indptr, H.indices, np.arange(n), C, n_pressure=N_P,
                   solver=solver)  # fmt: skip
    Hd, Cd = H.toarray(), C.toarray()
    calls = {"n": 0}
    solve = kkt.fact.solve

    def counted(b):
        calls["n"] += 1
        return solve(b)

    kkt.fact.solve = counted
    rng = np.random.default_rng(4)
    w, lam = rng.standard_normal(3), 0.1
    for on in (True, False):  # a row switched on, then one switched off
        base = np.zeros(M, dtype=bool)
        base[1:4] = True
        kkt.factor(kkt.data(H.data, base))
        kkt.remember((base.tobytes(), 0.0, w, lam))
        act = base.copy()
        j = 6 if on else 2
        act[j] = not act[j]
        # df/dlam of the contact problems: the rhs rate on the active rows only
        rate = rng.standard_normal(M)
        f_base = np.r_[np.zeros(n), np.where(base, rate, 0.0)]
        f_act = np.r_[np.zeros(n), np.where(act, rate, 0.0)]
        x0 = kkt.solve(base, f_base)
        n0 = calls["n"]
        np.testing.assert_array_equal(kkt.solve(base, f_base), x0)
        assert calls["n"] == n0  # the same rhs: no solve
        assert kkt.serves((act.tobytes(), 0.0, w, lam))
        n1 = calls["n"]  # the update's own columns solved
        x1 = kkt.solve(act, f_act)
        assert calls["n"] == n1  # the other piece's rhs: from the kept solve
        J = np.zeros((n + M, n + M))
        J[:n, :n], J[:n, n:] = Hd, Cd.T
        J[n:, :n] = -Cd * act[:, None]
        J[n:, n:] = np.diag(np.where(act, 0.0, 1.0))
        np.testing.assert_allclose(J @ x1, f_act, atol=1e-9 * np.linalg.norm(f_act))
        # another rhs on the update (a displacement entry changed) is solved
        g = f_act.copy()
        g[0] += 1.0
        x2 = kkt.solve(act, g)
        assert calls["n"] == n1 + 1
        np.testing.assert_allclose(J @ x2, g, atol=1e-9 * np.linalg.norm(g))
        # a chord step's [-f, df/dlam]: the kept column comes from the kept solve,
        # only the new one is solved (one column)
        cols = []

        def by_columns(b, cols=cols):
            cols.append(b.reshape(n + M, -1).shape[1])
            return solve(b)

        kkt.fact.solve = by_columns
        h = rng.standard_normal(n + M)
        X = kkt.solve(act, np.column_stack([h, f_act]))
        kkt.fact.solve = counted
        assert cols == [1]
        np.testing.assert_allclose(J @ X, np.column_stack([h, f_act]),
                                   atol=1e-9 * np.linalg.norm(h))  # fmt: skip
    kkt.factor(kkt.data(H.data, base))  # a new factorization: nothing kept
    n2 = calls["n"]
    kkt.solve(base, f_base)
    assert calls["n"] == n2 + 1

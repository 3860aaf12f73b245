"""Damped active-set Newton on KKT systems: exact QP solutions, complementarity,
saddle-point (pressure-like) problems, damping, cycling and honest failures."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from solver.contact import LinearEqualities, LinearInequalities, dirichlet
from solver.errors import SolverInputError
from solver.newton import KKT, newton


class QP:
    """E(z) = ½ zᵀ H z + cᵀ z."""

    def __init__(self, H, c) -> None:
        self.H = np.asarray(H, dtype=float)
        self.c = np.asarray(c, dtype=float)

    def energy(self, z):
        return 0.5 * z @ self.H @ z + self.c @ z

    def gradient(self, z):
        return self.H @ z + self.c

    def hessian(self, z):
        return sp.csr_matrix(self.H)


class SqrtBowl:
    """E = Σ sqrt(1 + z_i²): undamped Newton diverges from |z_i| > 1."""

    def energy(self, z):
        return float(np.sum(np.sqrt(1 + z**2)))

    def gradient(self, z):
        return z / np.sqrt(1 + z**2)

    def hessian(self, z):
        return sp.diags((1 + z**2) ** -1.5).tocsr()


class SpringChain:
    """Nonlinear spring chain in 2D under gravity: nodes 0..N, rest length l0.

    E = Σ (k/2)(|x_{i+1} − x_i| − l0)² + g Σ x2_i; z = [x1_0, x2_0, x1_1, ...].
    """

    def __init__(self, N: int, k: float = 50.0, l0: float = 0.8, g: float = 1.0):
        self.N, self.k, self.l0, self.g = N, k, l0, g

    def _seg(self, z):
        x = z.reshape(-1, 2)
        d = x[1:] - x[:-1]
        return x, d, np.linalg.norm(d, axis=1)

    def energy(self, z):
        x, d, ell = self._seg(z)
        return 0.5 * self.k * np.sum((ell - self.l0) ** 2) + self.g * np.sum(x[:, 1])

    def gradient(self, z):
        x, d, ell = self._seg(z)
        f = (self.k * (ell - self.l0) / ell)[:, None] * d
        g = np.zeros_like(x)
        g[1:] += f
        g[:-1] -= f
        g[:, 1] += self.g
        return g.ravel()

    def hessian(self, z):
        x, d, ell = self._seg(z)
        n = z.size
        H = np.zeros((n, n))
        for i in range(self.N):
            e = d[i] / ell[i]
            blk = self.k * (
                np.outer(e, e)
                + (ell[i] - self.l0) / ell[i] * (np.eye(2) - np.outer(e, e))
            )
            a, b = 2 * i, 2 * i + 2
            H[a : a + 2, a : a + 2] += blk
            H[b : b + 2, b : b + 2] += blk
            H[a : a + 2, b : b + 2] -= blk
            H[b : b + 2, a : a + 2] -= blk
        return sp.csr_matrix(H)


def _kkt_errors(problem, res, eq, ineq, param=0.0):
    """Independent check of stationarity, feasibility and complementarity."""
    z = res.z
    st = problem.gradient(z) + ineq.rows.T @ res.multipliers
    if eq is not None:
        st = st + eq.rows.T @ res.eq_multipliers
    slack = ineq.residual(z, param)
    return (
        np.abs(st).max(),
        max(slack.max(), 0.0),
        res.multipliers.min(),
        np.abs(res.multipliers * slack).max(),
    )


# min ½|z − a|² + ½ z3² − 0.3 ... written with H = I: z* = (1, 0, 0.3),
# μ = (1, 0, 0.5) on rows z1 + z2 ≤ 1, −z1 ≤ 0, −z2 ≤ 0; z3 = 0.3 has λ = −0.3.
A_PT = np.array([2.0, 0.5, 0.0])
ROWS = sp.csr_matrix(np.array([[1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]))


@pytest.mark.parametrize(
    "active0",
    [None, [0, 1], [1]],
    ids=["start-empty", "start-two-wrong", "start-wrong"],
)
def test_projection_qp_exact_solution_and_multipliers(active0) -> None:
    prob = QP(np.eye(3), -A_PT)
    ineq = LinearInequalities(ROWS, np.array([1.0, 0.0, 0.0]))
    eq = dirichlet([2], 0.3, 3)
    res = newton(prob, np.zeros(3), KKT(eq=eq, ineq=ineq, active0=active0))
    assert res.success, res.message
    np.testing.assert_allclose(res.z, [1.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(res.multipliers, [1.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(res.eq_multipliers, [-0.3], atol=1e-12)
    np.testing.assert_array_equal(np.flatnonzero(res.active), [0, 2])
    stat, feas, mu_min, comp = _kkt_errors(prob, res, eq, ineq)
    assert stat < 1e-10 and feas < 1e-12 and mu_min >= 0 and comp < 1e-12


def test_chain_on_a_floor_satisfies_kkt_and_parameter_sensitivity() -> None:
    """A hanging chain pressed down onto a floor x2 ≥ param − 1: complementarity,
    and dE*/dparam = −μᵀ drhs/dparam (the plate-force identity) by finite
    differences of the solved energy."""
    N = 8
    chain = SpringChain(N)
    n = 2 * (N + 1)
    X = np.column_stack([np.linspace(0.0, 6.0, N + 1), np.zeros(N + 1)])
    eq = dirichlet([0, 1, n - 2, n - 1], [0.0, 0.0, 6.0, 0.0], n)
    # −x2_i ≤ 1 − param (floor at x2 = param − 1) on interior nodes.
    idx = 2 * np.arange(1, N) + 1
    rows = sp.csr_matrix(
        (-np.ones(idx.size), (np.arange(idx.size), idx)), shape=(idx.size, n)
    )
    ineq = LinearInequalities(rows, np.ones(idx.size), -np.ones(idx.size))
    # Start sagging: the straight compressed chain is a saddle of E.
    z0 = X.copy()
    z0[:, 1] = -1.0 * np.sin(np.pi * X[:, 0] / 6.0)
    z0 = z0.ravel()

    def solve(param):
        r = newton(chain, z0, KKT(eq=eq, ineq=ineq, param=param), tol=1e-11)
        assert r.success, r.message
        return r

    res = solve(0.0)
    stat, feas, mu_min, comp = _kkt_errors(chain, res, eq, ineq)
    assert stat < 1e-10 and feas < 1e-10 and mu_min >= -1e-12 and comp < 1e-10
    assert 0 < res.active.sum() < idx.size, "the test wants a partial contact set"
    eps = 1e-5
    dE = (chain.energy(solve(eps).z) - chain.energy(solve(-eps).z)) / (2 * eps)
    np.testing.assert_allclose(dE, -res.multipliers @ ineq.drhs_dparam, rtol=1e-6)


def test_saddle_point_pressure_problem_matches_eliminated_constraint() -> None:
    """The multiplier of an incompressibility-like row B u = 0 carried as a state
    variable p (Lagrangian ½uᵀAu − fᵀu − p B u, indefinite Hessian) gives the same
    u as enforcing B u = 0 as an equality row, with p = −λ."""
    rng = np.random.default_rng(5)
    nu_, npr = 6, 2
    M = rng.normal(size=(nu_, nu_))
    A = M @ M.T + np.eye(nu_)
    f = rng.normal(size=nu_)
    Bm = rng.normal(size=(npr, nu_))
    H = np.block([[A, -Bm.T], [-Bm, np.zeros((npr, npr))]])
    lag = QP(H, np.r_[-f, np.zeros(npr)])
    n = nu_ + npr
    lower = -0.05 * np.ones(nu_)
    rows_u = sp.hstack([-sp.identity(nu_), sp.csr_matrix((nu_, npr))]).tocsr()
    ineq = LinearInequalities(rows_u, -lower)
    res = newton(lag, np.zeros(n), KKT(ineq=ineq))
    assert res.success, res.message
    ref_eq = LinearEqualities(sp.csr_matrix(Bm), np.zeros(npr))
    ref = newton(
        QP(A, -f),
        np.zeros(nu_),
        KKT(eq=ref_eq, ineq=LinearInequalities(-sp.identity(nu_), -lower)),
    )
    assert ref.success, ref.message
    np.testing.assert_allclose(res.z[:nu_], ref.z, atol=1e-12)
    np.testing.assert_allclose(res.z[nu_:], -ref.eq_multipliers, atol=1e-10)
    np.testing.assert_array_equal(res.active, ref.active)


@pytest.mark.parametrize(
    "z0,max_step",
    [([2.0], None), ([2.0, -3.0], 1.0)],
    ids=["1d-backtracking", "2d-backtracking-step-cap"],
)
def test_far_start_damped_converges_where_undamped_diverges(z0, max_step) -> None:
    z0 = np.array(z0)
    plain = newton(SqrtBowl(), z0, KKT(line_search=False), max_iter=30)
    assert plain.status == "diverged" and not plain.success, plain.message
    damped = newton(SqrtBowl(), z0, KKT(max_step=max_step), max_iter=30)
    assert damped.success, damped.message
    np.testing.assert_allclose(damped.z, 0.0, atol=1e-10)
    assert min(damped.step_history) < 1.0, "the far start must need damping"
    # Quadratic convergence at the end: r_{k+1} ≲ C r_k².
    r = np.array(damped.residual_history)
    assert r[-1] <= 10 * r[-2] ** 2 + 1e-15, f"residuals {r}"


@pytest.mark.xfail(
    strict=True,
    reason="known limitation: the KKT-residual merit (needed for the saddle-point "
    "pressure problem) is a poor guide where the gradient saturates; backtracking "
    "alone accepts a huge step in one coordinate that lowers the summed residual, "
    "then stalls. The max_step cap fixes it (test above).",
)
def test_far_start_2d_backtracking_without_step_cap() -> None:
    damped = newton(SqrtBowl(), np.array([2.0, -3.0]), KKT(), max_iter=30)
    assert damped.success, damped.message


def test_far_start_spring_chain_needs_the_line_search() -> None:
    N = 6
    chain = SpringChain(N, k=200.0, l0=1.0, g=0.0)
    n = 2 * (N + 1)
    eq = dirichlet([0, 1, n - 2, n - 1], [0.0, 0.0, 3.0, 0.0], n)
    rng = np.random.default_rng(7)
    z0 = rng.normal(scale=1.5, size=n)
    damped = newton(chain, z0, KKT(eq=eq), max_iter=200)
    assert damped.success, damped.message
    x = damped.z.reshape(-1, 2)
    stat = np.abs(chain.gradient(damped.z) + eq.rows.T @ damped.eq_multipliers).max()
    assert stat < 1e-9
    np.testing.assert_allclose(x[[0, -1]], [[0.0, 0.0], [3.0, 0.0]], atol=1e-12)


# A strictly convex QP on which "add every violated row, drop every negative
# multiplier" cycles through the working sets (), (1, 2), (0, 2).
H_CYC = np.array([[0.1, 0.1], [0.1, 2.8]])
C_CYC = np.array([-0.3, 0.9])
R_CYC = np.array([[-1.3, 0.2], [1.2, -0.5], [0.3, -0.1]])
B_CYC = np.array([2.7, 1.0, -0.3])


def _brute_force(H, c, R, b):
    """The KKT point by enumerating working sets (exact for tiny QPs)."""
    n = H.shape[0]
    for k in range(R.shape[0] + 1):
        for S in itertools.combinations(range(R.shape[0]), k):
            S = list(S)
            K = np.block([[H, R[S].T], [R[S], np.zeros((k, k))]])
            sol = np.linalg.solve(K, np.r_[-c, b[S]])
            z, mu = sol[:n], sol[n:]
            if np.all(R @ z <= b + 1e-12) and np.all(mu >= -1e-12):
                return z, S, mu
    raise AssertionError("no KKT point")


def test_plain_active_set_cycling_is_detected_and_reported() -> None:
    prob = QP(H_CYC, C_CYC)
    ineq = LinearInequalities(sp.csr_matrix(R_CYC), B_CYC)
    res = newton(prob, np.zeros(2), KKT(ineq=ineq))
    assert res.status == "cycling" and not res.success
    assert res.active_history[-1] in res.active_history[:-1]
    assert "[[], [1, 2], [0, 2]]" in res.message, res.message
    # The QP has a KKT point, so cycling is the method's failure; one change per
    # update finds it.
    z_ref, S_ref, mu_ref = _brute_force(H_CYC, C_CYC, R_CYC, B_CYC)
    one = newton(prob, np.zeros(2), KKT(ineq=ineq, max_changes=1))
    assert one.success, one.message
    np.testing.assert_allclose(one.z, z_ref, atol=1e-12)
    np.testing.assert_array_equal(np.flatnonzero(one.active), S_ref)
    np.testing.assert_allclose(one.multipliers[S_ref], mu_ref, atol=1e-12)


def test_failures_are_never_labelled_converged() -> None:
    short = newton(SqrtBowl(), np.array([2.0, -3.0]), KKT(), max_iter=2)
    assert short.status == "maxit" and not short.success
    assert short.residual > 1e-10
    # g(z) = z² + 1 has no root: ½g² has a minimum at 0 that is not a solution.
    no_root = QPNoRoot()
    r = newton(no_root, np.array([0.5]), KKT(), max_iter=100)
    assert not r.success and r.status in ("line_search_failed", "singular"), r.message
    # Dependent equality rows make the KKT matrix singular.
    eq = LinearEqualities(sp.csr_matrix(np.array([[1.0, 0.0], [2.0, 0.0]])), [1.0, 2.0])
    r = newton(QP(np.eye(2), np.zeros(2)), np.zeros(2), KKT(eq=eq))
    assert r.status == "singular" and not r.success, r.message


class Runaway:
    """E = sqrt(1 + z²) − 2z has no stationary point: Newton runs off to z → ∞."""

    def gradient(self, z):
        return z / np.sqrt(1 + z**2) - 2.0

    def hessian(self, z):
        return sp.diags((1 + z**2) ** -1.5).tocsr()


def test_inactive_constraint_is_added_when_the_working_set_problem_runs_off() -> None:
    """The working-set problem without z ≤ 1 has no solution; the method must add
    the violated row mid-way rather than report divergence: z* = 1 with
    μ = −E'(1) = 2 − 1/√2."""
    ineq = LinearInequalities(sp.csr_matrix(np.array([[1.0]])), np.array([1.0]))
    res = newton(Runaway(), np.array([0.0]), KKT(ineq=ineq))
    assert res.success, res.message
    np.testing.assert_allclose(res.z, [1.0], atol=1e-12)
    np.testing.assert_allclose(res.multipliers, [2 - 2**-0.5], rtol=1e-12)
    unconstrained = newton(Runaway(), np.array([0.0]), KKT())
    assert not unconstrained.success
    assert unconstrained.status in ("diverged", "line_search_failed")


class QPNoRoot:
    def gradient(self, z):
        return z**2 + 1.0

    def hessian(self, z):
        return sp.diags(2.0 * z).tocsr()


def test_misuse_raises() -> None:
    with pytest.raises(SolverInputError, match="act on 3 unknowns"):
        newton(QP(np.eye(2), np.zeros(2)), np.zeros(2), KKT(eq=dirichlet([0], 0.0, 3)))
    with pytest.raises(SolverInputError, match="active0"):
        newton(
            QP(np.eye(2), np.zeros(2)),
            np.zeros(2),
            KKT(ineq=LinearInequalities(sp.identity(2), np.zeros(2)), active0=[5]),
        )

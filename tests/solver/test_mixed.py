"""MixedProblem: derivative checks, patch test, manufactured-solution convergence."""

from __future__ import annotations

import numpy as np
import pytest
import skfem

from solver.dirichlet import Dirichlet
from solver.errors import SolverInputError
from solver.mixed import MixedProblem
from solver.newton import newton

PAIRS = ["p2p1", "p2p1-aug", "p2b-p1dg", "p2b-p1dg-aug", "p1p0"]


def block(nx: int, ny: int, w: float = 1.0, d: float = 1.0) -> skfem.MeshTri:
    m = skfem.MeshTri.init_tensor(np.linspace(0, w, nx + 1), np.linspace(0, d, ny + 1))
    eps = 1e-9 * max(w, d)
    return m.with_boundaries(
        {
            "symmetry": lambda x: x[0] < eps,
            "side": lambda x: x[0] > w - eps,
            "bottom": lambda x: x[1] < eps,
            "upper": lambda x: x[1] > d - eps,
        }
    )


@pytest.mark.parametrize("element", PAIRS)
def test_gradient_and_hessian_match_finite_differences(element):
    P = MixedProblem(block(3, 4, 1.0, 1.5), element, kappa=4.0)
    rng = np.random.default_rng(2)
    z = P.homogeneous(0.7) + 0.05 * rng.standard_normal(P.n)
    d = rng.standard_normal(P.n)
    e = 1e-6
    fd = (P.energy(z + e * d) - P.energy(z - e * d)) / (2 * e)
    np.testing.assert_allclose(P.gradient(z) @ d, fd, rtol=1e-7)
    H = P.hessian(z)
    fdH = (P.gradient(z + e * d) - P.gradient(z - e * d)) / (2 * e)
    np.testing.assert_allclose(H @ d, fdH, rtol=1e-6, atol=1e-7 * np.abs(fdH).max())
    np.testing.assert_allclose((H - H.T).toarray(), 0.0, atol=1e-12)
    assert H.shape == (P.n, P.n)
    np.testing.assert_allclose(H[P.n_u :, P.n_u :].toarray(), 0.0)


@pytest.mark.parametrize("element", PAIRS)
@pytest.mark.parametrize("lam", [0.6, 1.3], ids=["compressed", "stretched"])
def test_homogeneous_state_is_exact_equilibrium(element, lam):
    """Patch test: homogeneous compression with p = 1/lam^2 is traction-free on the
    upper surface and in equilibrium in the interior, in every pair."""
    w, d = 1.0, 1.5
    P = MixedProblem(block(3, 4, w, d), element)
    z = P.homogeneous(lam)
    g = P.gradient(z)
    X = P.node_X(np.arange(0, P.n_u, 2))
    corner_free = (X[:, 0] > 1e-9) & (X[:, 0] < w - 1e-9)
    not_on_bottom = X[:, 1] > 1e-9
    # x1-equations vanish except on the sides, x2-equations except on the bottom
    np.testing.assert_allclose(g[0 : P.n_u : 2][corner_free], 0.0, atol=1e-12)
    np.testing.assert_allclose(g[1 : P.n_u : 2][not_on_bottom], 0.0, atol=1e-12)
    np.testing.assert_allclose(g[P.n_u :], 0.0, atol=1e-13)
    # energy = area * 1/2 (lam^2 + lam^-2 - 2)
    np.testing.assert_allclose(
        P.stored_energy(z), w * d * 0.5 * (lam**2 + lam**-2 - 2), rtol=1e-12
    )
    # the side reaction is the exact normal stress times the height
    s11 = lam - lam**-2 / lam  # P11 = F11 - p cof11 = lam - p / lam
    side = P.boundary_dofs("side", 0)
    np.testing.assert_allclose(g[side].sum(), s11 * d, rtol=1e-12)


# manufactured incompressible deformation: two shears, J = 1 exactly
A_SHEAR, B_SHEAR = 0.2, 0.15


def exact_x(X):
    y1 = X[0] + A_SHEAR * np.sin(X[1])
    return np.array([y1, X[1] + B_SHEAR * np.sin(y1)])


def exact_p(X):
    return 0.5 * np.cos(X[0]) + X[1]


def exact_P(X):
    y1 = X[0] + A_SHEAR * np.sin(X[1])
    Fy = np.array([[np.ones_like(y1), A_SHEAR * np.cos(X[1])], [0 * y1, 1 + 0 * y1]])
    Fx = np.array([[1 + 0 * y1, 0 * y1], [B_SHEAR * np.cos(y1), 1 + 0 * y1]])
    F = np.einsum("ij...,jk...->ik...", Fx, Fy)
    cof = np.array([[F[1, 1], -F[1, 0]], [-F[0, 1], F[0, 0]]])
    return F - exact_p(X) * cof


def body_force(X):
    h = 1e-4
    e1, e2 = np.zeros_like(X), np.zeros_like(X)
    e1[0], e2[1] = h, h
    div = (exact_P(X + e1)[:, 0] - exact_P(X - e1)[:, 0]) / (2 * h) + (
        exact_P(X + e2)[:, 1] - exact_P(X - e2)[:, 1]
    ) / (2 * h)
    return -div


def manufactured_errors(element: str, n: int) -> tuple[float, float]:
    P = MixedProblem(block(n, n), element, kappa=10.0)
    z0 = P.state(lambda X: exact_x(X) - X, exact_p)
    bnd = np.concatenate(
        [P.boundary_dofs(b, c) for b in P.mesh.boundaries for c in (0, 1)]
    )
    fixed = np.concatenate([bnd, [P.n_u]])  # one pressure dof pins the constant
    res = newton(P, z0, Dirichlet(fixed, load=P.load_vector(body_force)), tol=1e-10)
    assert res.success, res.message
    q = P.quadrature_fields(res.z)
    X = q["X"]
    eu = np.sqrt(np.sum(q["dx"] * np.sum((q["u"] - (exact_x(X) - X)) ** 2, axis=0)))
    ep = np.sqrt(np.sum(q["dx"] * (q["p"] - exact_p(X)) ** 2))
    return eu, ep


@pytest.mark.parametrize(
    ("element", "rate_u", "rate_p"),
    [("p2p1", 3.0, 2.0), ("p2p1-aug", 3.0, 2.0), ("p2b-p1dg", 3.0, 2.0)],
)
def test_manufactured_solution_converges_at_expected_rates(element, rate_u, rate_p):
    ns = [4, 8, 16]
    errs = np.array([manufactured_errors(element, n) for n in ns])
    h = 1.0 / np.array(ns)
    ru = np.polyfit(np.log(h), np.log(errs[:, 0]), 1)[0]
    rp = np.polyfit(np.log(h), np.log(errs[:, 1]), 1)[0]
    assert ru > rate_u - 0.25, f"u L2 rate {ru:.2f}, expected {rate_u}; errors {errs}"
    assert rp > rate_p - 0.25, f"p L2 rate {rp:.2f}, expected {rate_p}; errors {errs}"


def sheared_block_top_shift(element: str, n: int) -> float:
    """Mean x1 displacement of the upper surface of a unit block clamped at the bottom
    under the uniform body force b = (0.05, 0) (other sides traction-free)."""
    P = MixedProblem(block(n, n), element, kappa=10.0)
    fixed = np.concatenate([P.boundary_dofs("bottom", 0), P.boundary_dofs("bottom", 1)])
    f = P.load_vector(lambda X: np.array([0.05 + 0 * X[0], 0 * X[0]]))
    res = newton(P, np.zeros(P.n), Dirichlet(fixed, load=f), tol=1e-11)
    assert res.success, res.message
    d = P.boundary_dofs("upper", 0)
    return float(np.mean(res.z[d]))


def test_p1p0_locks_under_incompressibility():
    """P1/P0 is not inf-sup stable: with about as many J = 1 constraints (two per
    square) as displacement dofs it locks. It converges under refinement to a
    displacement about 40 % too small (measured 0.0269 against 0.0438 for P2/P1+kappa
    on the same meshes), so refining does not cure it."""
    p1 = [sheared_block_top_shift("p1p0", n) for n in (4, 8, 16)]
    ref = sheared_block_top_shift("p2p1-aug", 16)
    rel = abs(p1[-1] - ref) / ref
    change = abs(p1[-1] - p1[0]) / ref
    assert rel > 0.3, f"P1/P0 top shift {p1[-1]:.4g} vs P2/P1 {ref:.4g}: no locking?"
    assert change < 0.01, f"P1/P0 changed by {change:.3g} under refinement: {p1}"


def test_p1p0_is_singular_with_clamped_boundary():
    """With the whole boundary clamped, P1/P0 on a structured mesh has spurious
    (checkerboard) pressure modes: the KKT matrix is singular and the Newton solve
    reports failure instead of returning a state."""
    P = MixedProblem(block(4, 4), "p1p0")
    bnd = np.concatenate(
        [P.boundary_dofs(b, c) for b in P.mesh.boundaries for c in (0, 1)]
    )
    z0 = P.state(lambda X: exact_x(X) - X, exact_p)
    fixed = np.concatenate([bnd, [P.n_u]])
    res = newton(P, z0, Dirichlet(fixed, load=P.load_vector(body_force)))
    assert not res.success
    assert "singular" in res.message


def test_outline_is_closed_counter_clockwise_from_top_left():
    P = MixedProblem(block(3, 4, 1.0, 2.0), "p2p1-aug")
    z = P.homogeneous(0.8)
    out = P.outline(z)
    np.testing.assert_allclose(out[0], [0.0, 2.0 / 0.8])
    area = 0.5 * np.sum(
        out[:, 0] * np.roll(out[:, 1], -1) - np.roll(out[:, 0], -1) * out[:, 1]
    )
    np.testing.assert_allclose(area, 2.0)  # incompressible: deformed area = reference
    assert out.shape[0] == 2 * (2 * 3 + 2 * 4)  # vertices + midside nodes


def test_boundary_dofs_are_ordered_and_positions_match():
    P = MixedProblem(block(3, 4, 1.0, 2.0), "p2p1")
    d = P.boundary_dofs("upper", 1)
    X = P.node_X(d)
    assert np.all(np.diff(X[:, 0]) > 0)
    np.testing.assert_allclose(X[:, 1], 2.0)
    z = P.homogeneous(0.5)
    np.testing.assert_allclose(P.positions(z, "upper"), X * [0.5, 2.0])
    X1, lam = P.surface_stretch(z, "upper")
    np.testing.assert_allclose(lam, 0.5)
    np.testing.assert_allclose(X1, X[:, 0])


def test_bad_inputs_name_the_parameter():
    m = block(2, 2)
    with pytest.raises(SolverInputError, match="element"):
        MixedProblem(m, "q9")
    with pytest.raises(SolverInputError, match="kappa"):
        MixedProblem(m, "p2p1-aug", kappa=-1.0)
    P = MixedProblem(m, "p2p1")
    with pytest.raises(SolverInputError, match="boundary"):
        P.boundary_dofs("top", 0)
    with pytest.raises(SolverInputError, match="z"):
        P.gradient(np.zeros(3))
    with pytest.raises(SolverInputError, match="lam"):
        P.homogeneous(-1.0)


def test_inverted_elements_are_rejected():
    m = block(2, 2)
    p = m.p.copy()
    centre = np.argmin(np.sum((p.T - 0.5) ** 2, axis=1))
    p[:, centre] = [1.2, 0.5]  # drag the centre node past the right edge
    bad = skfem.MeshTri(p, m.t)
    with pytest.raises(SolverInputError, match="inverted"):
        MixedProblem(bad, "p2p1")
    P = MixedProblem(m, "p2p1")
    z = P.homogeneous(1.0)
    z[0 : P.n_u : 2] = -2.0 * P.node_X(np.arange(0, P.n_u, 2))[:, 0]  # mirror x1
    with pytest.raises(SolverInputError, match="inverts"):
        P.check_state(z)


def distorted_block() -> skfem.MeshTri:
    """A 4 x 3 block with its interior vertices moved (elements of different
    shapes and orientations, still valid)."""
    m = block(4, 3, 1.0, 0.8)
    rng = np.random.default_rng(7)
    p = m.p.copy()
    inner = (p[0] > 1e-9) & (p[0] < 1 - 1e-9) & (p[1] > 1e-9) & (p[1] < 0.8 - 1e-9)
    p[:, inner] += 0.06 * rng.uniform(-1, 1, (2, int(inner.sum())))
    return skfem.MeshTri(p, m.t).with_boundaries({})


@pytest.mark.parametrize("element", PAIRS)
def test_affine_kernels_equal_the_per_element_kernels(element):
    """The matrix-product kernels on affine triangles (used whenever they apply)
    give the per-element products' gradient, Hessian and fields to round-off."""
    P = MixedProblem(distorted_block(), element, kappa=4.0)
    assert P._affine is not None
    rng = np.random.default_rng(3)
    for _ in range(3):
        z = P.homogeneous(0.75) + 0.05 * rng.standard_normal(P.n)
        g, g0 = P.gradient(z), P._gradient_general(z)
        np.testing.assert_allclose(g, g0, rtol=0, atol=1e-13 * np.abs(g0).max())
        h, h0 = P.hessian_data(z), P._hessian_data_general(z)
        np.testing.assert_allclose(h, h0, rtol=0, atol=1e-13 * np.abs(h0).max())
        F, p = P._fields(z)
        F0, p0 = P._fields_general(z)
        np.testing.assert_allclose(F, F0, rtol=0, atol=1e-14 * np.abs(F0).max())
        np.testing.assert_allclose(p, p0, rtol=0, atol=1e-14 * np.abs(p0).max())


def test_fields_are_recomputed_when_the_state_changes():
    """The fields shared by gradient and Hessian belong to one state: a state
    changed in place, or another state between two calls, gets its own."""
    P = MixedProblem(distorted_block(), "p2p1-aug", kappa=10.0)
    rng = np.random.default_rng(5)
    z1 = P.homogeneous(0.8) + 0.03 * rng.standard_normal(P.n)
    z2 = P.homogeneous(0.9) + 0.03 * rng.standard_normal(P.n)
    g1 = P.gradient(z1)
    np.testing.assert_array_equal(P.hessian_data(z1), P.hessian_data(z1.copy()))
    h2 = P.hessian_data(z2)
    np.testing.assert_array_equal(P.gradient(z1), g1)
    z1[3] += 1e-3  # in place
    np.testing.assert_allclose(
        P.gradient(z1), P._gradient_general(z1), rtol=0, atol=1e-13
    )
    assert np.max(np.abs(P.gradient(z1) - g1)) > 1e-6
    np.testing.assert_array_equal(P.hessian_data(z2), h2)


def test_curved_elements_use_the_per_element_kernels():
    """Quadratic (curved) triangles are not affine: the general kernels are
    used, and their derivatives still match finite differences."""
    m = skfem.MeshTri2.init_circle(1)
    P = MixedProblem(m, "p2p1-aug", kappa=4.0)
    assert P._affine is None
    rng = np.random.default_rng(2)
    z = P.homogeneous(0.8) + 0.02 * rng.standard_normal(P.n)
    d = rng.standard_normal(P.n)
    e = 1e-6
    fd = (P.energy(z + e * d) - P.energy(z - e * d)) / (2 * e)
    np.testing.assert_allclose(P.gradient(z) @ d, fd, rtol=1e-7)
    fdH = (P.gradient(z + e * d) - P.gradient(z - e * d)) / (2 * e)
    np.testing.assert_allclose(
        P.hessian(z) @ d, fdH, rtol=1e-6, atol=1e-7 * np.abs(fdH).max()
    )

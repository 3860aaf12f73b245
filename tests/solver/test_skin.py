"""Skin energy (B/2)∫|∂²x/∂S²|² dS: convergence on curves with exact energies."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from solver.errors import SolverInputError
from solver.skin import SkinEnergy

R, L, B = 0.7, 1.3, 2.0
A_SPEED, C_SPEED = 1.0 / R, 0.3  # theta(S) = a S + c S^3 (odd: keeps the symmetry)


def _nodes(kind: str, n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n + 1)
    if kind == "graded":
        return L * (t + 0.8 * t**2) / 1.8
    if kind == "p2-graded":
        # P2 trace: geometrically graded vertices plus their midside nodes.
        v = L * np.expm1(2.0 * t) / np.expm1(2.0)
        return np.sort(np.r_[v, 0.5 * (v[1:] + v[:-1])])
    return L * t


def _curve(kind: str, S: np.ndarray) -> tuple[np.ndarray, float]:
    """Circular arc x = R(sin θ, 1 − cos θ) and its exact (B/2)∫|x''|² dS."""
    if kind == "non-unit-speed":
        th = A_SPEED * S + C_SPEED * S**3

        def integrand(s: float) -> float:
            d1 = A_SPEED + 3 * C_SPEED * s**2
            return R**2 * ((6 * C_SPEED * s) ** 2 + d1**4)

        exact = 0.5 * B * quad(integrand, 0.0, L, epsabs=1e-14, epsrel=1e-13)[0]
    else:
        th = S / R
        exact = B * L / (2 * R**2)
    return np.column_stack([R * np.sin(th), R * (1 - np.cos(th))]), exact


@pytest.mark.parametrize(
    "curve,nodes",
    [
        ("unit-speed", "uniform"),
        ("non-unit-speed", "uniform"),
        ("unit-speed", "graded"),
        ("non-unit-speed", "p2-graded"),
    ],
    ids=["arc-uniform", "arc-non-unit-speed", "arc-graded", "arc-speed-p2-graded"],
)
def test_arc_energy_converges_second_order(curve: str, nodes: str) -> None:
    hs, errs = [], []
    for n in (10, 20, 40, 80):
        S = _nodes(nodes, n)
        x, exact = _curve(curve, S)
        e = SkinEnergy(S, B, symmetric_at_zero=True).energy(x)
        hs.append(np.max(np.diff(S)))
        errs.append(abs(e - exact) / exact)
    rate = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert rate > 1.8, f"observed rate {rate:.2f}, errors {errs}"
    assert errs[-1] < 2e-3, f"relative error {errs[-1]:.2e} on the finest nodes"


def test_symmetric_half_equals_half_of_mirrored_curve() -> None:
    S = _nodes("graded", 30)
    x, _ = _curve("non-unit-speed", S)
    half = SkinEnergy(S, B, symmetric_at_zero=True).energy(x)
    Sf = np.r_[-S[:0:-1], S]
    xf = np.vstack([x[:0:-1] * [-1.0, 1.0], x])
    full = SkinEnergy(Sf, B, symmetric_at_zero=False).energy(xf)
    # The full curve has free ends at both sides, the half one at one side only:
    # both treat the end cells the same way, and the centre node identically.
    np.testing.assert_allclose(half, 0.5 * full, rtol=1e-12)


def test_straight_lines_and_rigid_motions_cost_nothing() -> None:
    S = _nodes("p2-graded", 12)
    sk = SkinEnergy(S, B, symmetric_at_zero=False)
    rng = np.random.default_rng(1)
    x = np.column_stack([S * 0.8 + 0.1, 0.3 * S - 2.0])
    y = rng.normal(size=x.shape)
    scale = sk.energy(y)  # a generic curve's energy sets the round-off scale
    np.testing.assert_allclose(sk.energy(x), 0.0, atol=1e-12 * scale)
    th = 0.7
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    np.testing.assert_allclose(sk.energy(y @ rot.T + [3.0, -1.0]), sk.energy(y))
    # Symmetric version: x2-translations and vertical stretching x1 = a X1 are free.
    sym = SkinEnergy(S, B, symmetric_at_zero=True)
    np.testing.assert_allclose(
        sym.energy(np.column_stack([0.6 * S, 0 * S + 4.0])), 0.0, atol=1e-12 * scale
    )


@pytest.mark.parametrize("symmetric", [True, False], ids=["symmetric", "free-ends"])
def test_gradient_and_hessian_match_finite_differences(symmetric: bool) -> None:
    S = _nodes("p2-graded", 8)
    sk = SkinEnergy(S, B, symmetric_at_zero=symmetric)
    rng = np.random.default_rng(2)
    x = rng.normal(size=(S.size, 2))
    g = sk.gradient(x).ravel()
    H = sk.hessian().toarray()
    eps = 1e-6
    g_fd = np.empty_like(g)
    for j in range(g.size):
        d = np.zeros(g.size)
        d[j] = eps
        g_fd[j] = (
            sk.energy(x + d.reshape(x.shape)) - sk.energy(x - d.reshape(x.shape))
        ) / (2 * eps)
        np.testing.assert_allclose(
            (
                sk.gradient(x + d.reshape(x.shape))
                - sk.gradient(x - d.reshape(x.shape))
            ).ravel()
            / (2 * eps),
            H[:, j],
            rtol=1e-6,
            atol=1e-6 * np.abs(H).max(),
        )
    np.testing.assert_allclose(g_fd, g, rtol=1e-6, atol=1e-6 * np.abs(g).max())
    np.testing.assert_allclose(H, H.T, atol=1e-12 * np.abs(H).max())
    assert np.linalg.eigvalsh(H).min() > -1e-9 * np.abs(H).max()


def test_on_state_scatters_into_the_full_state() -> None:
    S = _nodes("uniform", 6)
    k, n = S.size, 3 * S.size + 4
    rng = np.random.default_rng(3)
    perm = rng.permutation(n)
    d1, d2 = perm[:k], perm[k : 2 * k]
    X = np.column_stack([S, np.full(k, 0.25)])
    sk = SkinEnergy(S, B)
    st = sk.on_state(d1, d2, X, n)
    z = rng.normal(size=n)
    x = X + np.column_stack([z[d1], z[d2]])
    np.testing.assert_allclose(st.energy(z), sk.energy(x))
    g = np.zeros(n)
    g[d1] = sk.gradient(x)[:, 0]
    g[d2] = sk.gradient(x)[:, 1]
    np.testing.assert_allclose(st.gradient(z), g)
    dz = rng.normal(size=n)
    np.testing.assert_allclose(
        st.hessian(z) @ dz, st.gradient(z + dz) - st.gradient(z), atol=1e-10
    )


@pytest.mark.parametrize(
    "S,Bv,match",
    [
        (np.array([0.0, 0.5, 0.4, 1.0]), 1.0, "strictly increasing"),
        (np.array([0.0, 0.5, 1.0]), -1e-9, "B must be"),
        (np.array([0.1, 0.5, 1.0]), 1.0, "first node at X1 = 0"),
        (np.array([0.0, 1.0]), 1.0, "at least 3"),
    ],
    ids=["unordered", "negative-B", "symmetry-without-zero", "too-few"],
)
def test_bad_input_is_named(S: np.ndarray, Bv: float, match: str) -> None:
    with pytest.raises(SolverInputError, match=match):
        SkinEnergy(S, Bv)


def _graded_line(h_min: float, n: int = 40) -> np.ndarray:
    """Nodes on [0, 1/2] graded geometrically from h_min at S = 0 (a strip's Γ)."""
    v = np.r_[0.0, h_min * np.cumsum(np.geomspace(1.0, 0.5 / (h_min * n), n))]
    return v * (0.5 / v[-1])


def _exact_force(S: np.ndarray, X: np.ndarray, u: np.ndarray, Bv: float) -> np.ndarray:
    """K (X + u) in exact rational arithmetic of the stored floats (S, X, u, B): the
    symmetric skin's energy (B/2) Σ w_i |D_i x|² differentiated by hand."""
    from fractions import Fraction as Fr

    k = S.size
    s = [Fr(v) for v in S]
    h = [s[i + 1] - s[i] for i in range(k - 1)]
    x = [[Fr(X[i, c]) + Fr(u[i, c]) for c in (0, 1)] for i in range(k)]
    rows = [(0, {0: -2 / h[0] ** 2}, {0: -2 / h[0] ** 2, 1: 2 / h[0] ** 2}, h[0] / 2)]
    for i in range(1, k - 1):
        c = 2 / (h[i - 1] + h[i])
        st = {i - 1: c / h[i - 1], i: -c * (1 / h[i - 1] + 1 / h[i]), i + 1: c / h[i]}
        w = h[i - 1] / 2 + (h[i] if i == k - 2 else h[i] / 2)
        rows.append((i, st, st, w))
    g = [[Fr(0), Fr(0)] for _ in range(k)]
    for _, odd, even, w in rows:
        for comp, st in ((0, odd), (1, even)):
            D = sum(a * x[j][comp] for j, a in st.items())
            for j, a in st.items():
                g[j][comp] += Fr(Bv) * w * D * a
    return np.array([[float(v) for v in r] for r in g])


def test_the_force_on_a_state_does_not_cancel_the_positions_digits() -> None:
    """A strip-like Γ (h_min = 1e-6 at S = 0, |x| ~ 0.5, B = 1e-12 so B/h³ ~ 1e6):
    the force from the first differences of u matches the exact rational K(X + u)
    of the same floats to within its stated floor (force_round_off at the state),
    while the matrix product K x (the former evaluation) is off by orders of
    magnitude more."""
    Bv = 1e-12
    S = _graded_line(1e-6)
    k = S.size
    X = np.column_stack([S, np.full(k, 1.0 / 9.0)])
    # a bent, stretched skin: x1 = -0.45 S + ..., x2 = W - 0.3 S^2 ... (odd x1)
    u = np.column_stack([-0.45 * S + 0.2 * S**3, 0.04 - 0.3 * S**2 + 0.1 * S**4])
    u[0, 0] = 0.0  # the symmetry plane
    n = 2 * k + 3
    d1, d2 = np.arange(k) + 3, np.arange(k) + 3 + k
    st = SkinEnergy(S, Bv).on_state(d1, d2, X, n)
    z = np.zeros(n)
    z[d1], z[d2] = u[:, 0], u[:, 1]
    exact = _exact_force(S, X, u, Bv)
    new = np.column_stack([st.gradient(z)[d1], st.gradient(z)[d2]])
    x = X + u
    old = (st.skin._K @ x.ravel()).reshape(-1, 2)
    err_new = float(np.linalg.norm(new - exact))
    err_old = float(np.linalg.norm(old - exact))
    assert err_new <= st.force_round_off(z)
    assert err_old > 1e3 * err_new, (err_old, err_new)


def test_the_force_on_a_state_and_its_hessian_match_finite_differences() -> None:
    S = _nodes("p2-graded", 8)
    k = S.size
    rng = np.random.default_rng(5)
    X = np.column_stack([S, np.full(k, 0.2)])
    n = 2 * k + 2
    perm = rng.permutation(n)
    d1, d2 = perm[:k], perm[k : 2 * k]
    st = SkinEnergy(S, B).on_state(d1, d2, X, n)
    z = 0.3 * rng.normal(size=n)
    g, H = st.gradient(z), st.hessian(z).toarray()
    eps = 1e-6
    for j in range(n):
        d = np.zeros(n)
        d[j] = eps
        fd = (st.energy(z + d) - st.energy(z - d)) / (2 * eps)
        np.testing.assert_allclose(fd, g[j], rtol=1e-6, atol=1e-6 * np.abs(g).max())
        col = (st.gradient(z + d) - st.gradient(z - d)) / (2 * eps)
        np.testing.assert_allclose(col, H[:, j], rtol=1e-6, atol=1e-6 * np.abs(H).max())
    # the energy is quadratic: the force is exactly linear, H its constant slope
    dz = rng.normal(size=n)
    np.testing.assert_allclose(st.gradient(z + dz) - st.gradient(z), H @ dz,
                               atol=1e-9 * np.abs(H).max())  # fmt: skip

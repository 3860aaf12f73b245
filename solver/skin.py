"""Skin bending energy of the upper surface, a constant quadratic form in its nodes.

The skin energy of the paper (SI sec. A) is

    E_skin = (B/2) ∫_Γ |∂²x/∂S²|² dS,

with S the REFERENCE arclength of the upper surface Γ (Γ is the straight line
X2 = W, so S = X1) and x(S) the deformed position. Because S is the reference
arclength, the energy is a constant quadratic form in the nodal positions of Γ
(the SI's boundary condition S_i2 = B ∂⁴x_i/∂X1⁴ is linear in x). Units: B in
mu0 L_s³, lengths in L_s, energy in mu0 L_s² per unit depth.

Discretization: the ordered nodes S_0 < S_1 < ... < S_{k-1} of Γ (P2 midside nodes
included) carry positions x_i. At node i the non-uniform three-point second
difference

    D_i = 2/(h_{i-1} + h_i) · [(x_{i+1} − x_i)/h_i − (x_i − x_{i-1})/h_{i-1}],
    h_i = S_{i+1} − S_i,

approximates x''(S_i), and E_skin ≈ (B/2) Σ_i w_i |D_i|² with w_i the length of the
dual cell of node i. This is exactly the energy ∫|s''|² of the cubic-spline
interpolant of the nodes with a lumped (diagonal) P1 mass matrix for s'': the
spline's continuity of s' reads G M = R x (G the P1 mass matrix, R the slope jumps),
so ∫|s''|² = Mᵀ G M = xᵀ Rᵀ G⁻¹ R x, and lumping G → diag(w) gives the sum above
while keeping the form sparse (pentadiagonal). It converges at second order on
smoothly graded node sets.

Evaluation without cancellation: the force dE/dx = K x (K = B Dᵀ W D, entries
~ B/h³) is never formed as a matrix-vector product of the positions. With x of
size |x| ~ 1 the rows of K x sum terms ~ B|x|/h³ that cancel to the force, so
their round-off, eps B|x|/h³ (about 16 eps B |x|/h³ a row), grows as (l_r/h)³ and
stalled the strip's correctors at 1.5-2.5e-9 on h_min = l_r/40. Instead D x is
evaluated from the first differences: slopes s_i = (x_{i+1} − x_i)/h_i and
D_i = c_i (s_i − s_{i-1}), and the force as Dᵀ(B w D) applied by the adjoint
differences (a moment per node, its slope jumps, their differences), so every
subtraction is of nearby O(1) slopes or of small moments. On a state
(:class:`SkinOnState`) the positions X + u are not formed either: D x = D X + D u
with D X of the reference line (exactly 0 for the straight Γ: slopes h/h = 1) and
D u from the differences of u, whose floats subtract exactly. The round-off is
then ~ eps B |x'|/h² per row instead of eps B |x|/h³. The Hessian is K (exact:
the energy is quadratic); in exact arithmetic the force is K x to the last term.

Ends: with ``symmetric_at_zero`` the node at S = 0 sees its mirror node S_{-1} =
−S_1 with x1 odd and x2 even (symmetry about X1 = 0), weight h_0/2. The far end is
free: it carries no second difference of its own (its natural conditions are
x'' = x''' = 0) and the dual cell of its neighbour extends to the end, i.e. the
curvature is held constant over the last half cell (second-order accurate energy
for smooth curves, no spurious end stiffness). Without symmetry the first end is
free in the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from solver.errors import SolverInputError

__all__ = ["SkinEnergy", "SkinOnState", "second_difference_stencil"]


def second_difference_stencil(hl: float, hr: float) -> tuple[float, float, float]:
    """Weights (a_-, a_0, a_+) (1/L²) of the non-uniform three-point second
    difference x''(S_i) ≈ a_- x_{i-1} + a_0 x_i + a_+ x_{i+1}, with the spacings
    hl = S_i − S_{i-1} and hr = S_{i+1} − S_i (L):

        a_- = c / hl,   a_0 = −c (1/hl + 1/hr),   a_+ = c / hr,   c = 2 / (hl + hr).

    The stencil of :class:`SkinEnergy` and of the beam's mirrored skin
    (:class:`solver.scenes.beam.problem.BeamSkin`).
    """
    c = 2.0 / (hl + hr)
    return c / hl, -c * (1.0 / hl + 1.0 / hr), c / hr


def _second_difference(S: np.ndarray, symmetric_at_zero: bool) -> tuple:
    """Scalar second-difference operator and dual-cell weights on nodes S.

    Returns (D_even, D_odd, w): csr (q, k) operators giving x''(S_i) for an even and
    an odd extension at S = 0 (they differ only in the first row when the node
    S = 0 is used) and weights w (q,), so that Σ w_i (D x)_i² ≈ ∫ x''² dS.
    """
    k = S.size
    h = np.diff(S)
    rows, cols, vals_even, vals_odd, w = [], [], [], [], []
    q = 0
    if symmetric_at_zero:
        # Mirror node at -S_1: x(-S_1) = +x(S_1) (even) or -x(S_1) (odd).
        h0 = h[0]
        rows += [q, q]
        cols += [0, 1]
        vals_even += [-2.0 / h0**2, 2.0 / h0**2]
        vals_odd += [-2.0 / h0**2, 0.0]
        w.append(h0 / 2.0)
        q += 1
    for i in range(1, k - 1):
        hl, hr = h[i - 1], h[i]
        coef = list(second_difference_stencil(hl, hr))
        rows += [q, q, q]
        cols += [i - 1, i, i + 1]
        vals_even += coef
        vals_odd += coef
        left = 0.5 * hl
        right = 0.5 * hr
        # Free ends: the neighbour's dual cell reaches the end node.
        if i == 1 and not symmetric_at_zero:
            left = hl
        if i == k - 2:
            right = hr
        w.append(left + right)
        q += 1
    D_even = sp.csr_matrix((vals_even, (rows, cols)), shape=(q, k))
    D_odd = sp.csr_matrix((vals_odd, (rows, cols)), shape=(q, k))
    return D_even, D_odd, np.asarray(w)


class SkinEnergy:
    """Quadratic skin energy (B/2)∫|∂²x/∂S²|² dS on the ordered nodes of Γ.

    Parameters
    ----------
    X1_nodes : (k,) reference arclength S = X1 of the nodes of Γ (L_s), strictly
        increasing; P2 midside nodes are nodes too. With ``symmetric_at_zero`` the
        first node must be at S = 0.
    B : bending stiffness (mu0 L_s³), B ≥ 0.
    symmetric_at_zero : mirror symmetry about X1 = 0 (x1 odd, x2 even).

    Notes
    -----
    Positions are (k, 2) arrays; the Hessian acts on ``x.ravel()`` =
    [x1_0, x2_0, x1_1, x2_1, ...]. E = ½ xᵀ K x exactly (no linear term). Without
    symmetry K is invariant under rigid motions (D(Rx + c) = R D x); with symmetry
    only x2-translations and the mirror are kept, as the odd/even ghost demands.
    """

    def __init__(
        self, X1_nodes: np.ndarray, B: float, symmetric_at_zero: bool = True
    ) -> None:
        S = np.asarray(X1_nodes, dtype=float)
        if S.ndim != 1 or S.size < 3:
            raise SolverInputError(
                f"SkinEnergy: X1_nodes must be a 1-D array of at least 3 reference "
                f"positions, got shape {S.shape}."
            )
        if not np.all(np.isfinite(S)) or np.any(np.diff(S) <= 0):
            raise SolverInputError(
                "SkinEnergy: X1_nodes must be finite and strictly increasing (order "
                "the nodes of Γ by X1 and drop duplicates)."
            )
        if not (np.isfinite(B) and B >= 0):
            raise SolverInputError(
                f"SkinEnergy: bending stiffness B must be finite and >= 0, got {B}."
            )
        if symmetric_at_zero and abs(S[0]) > 1e-12 * max(1.0, abs(S[-1])):
            raise SolverInputError(
                f"SkinEnergy: symmetric_at_zero=True needs the first node at X1 = 0, "
                f"got X1[0] = {S[0]!r}."
            )
        self.S = S
        self.B = float(B)
        self.symmetric_at_zero = bool(symmetric_at_zero)
        D_even, D_odd, w = _second_difference(S, self.symmetric_at_zero)
        W = sp.diags(w)
        k = S.size
        # x1 is odd about X1 = 0, x2 even.
        K1 = (
            (D_odd.T @ W @ D_odd) if self.symmetric_at_zero else (D_even.T @ W @ D_even)
        )
        K2 = D_even.T @ W @ D_even
        # Interleave the two components: dof 2i = x1_i, 2i+1 = x2_i.
        P1 = sp.csr_matrix((np.ones(k), (np.arange(k), 2 * np.arange(k))), (k, 2 * k))
        P2 = sp.csr_matrix(
            (np.ones(k), (np.arange(k), 2 * np.arange(k) + 1)), (k, 2 * k)
        )
        K = self.B * (P1.T @ K1 @ P1 + P2.T @ K2 @ P2)
        self._K = sp.csr_matrix(K)
        self._D1 = D_odd if self.symmetric_at_zero else D_even
        self._D2 = D_even
        self._w = w
        self._h = np.diff(S)
        self._c = 2.0 / (self._h[:-1] + self._h[1:])  # interior rows 1..k-2

    # ------------------------------------------- second differences, no cancellation
    def second_differences(self, dv: np.ndarray, v0: float, odd: bool) -> np.ndarray:
        """D v (q,) of one component from its first differences dv (k-1,) (and
        v_0, used by the odd mirror row only): interior rows c_i (s_i − s_{i−1}),
        s_i = dv_i / h_i; the symmetric end's row 2 s_0/h_0 (even) or −2 v_0/h_0²
        (odd)."""
        s = dv / self._h
        inner = self._c * (s[1:] - s[:-1])
        if not self.symmetric_at_zero:
            return inner
        h0 = self._h[0]
        first = (-2.0 * float(v0) / h0**2) if odd else (2.0 * s[0] / h0)
        return np.concatenate([[first], inner])

    def adjoint(self, y: np.ndarray, odd: bool) -> np.ndarray:
        """Dᵀ y (k,) for y (q,), by the adjoint differences: slope moments
        sigma_j (the rows' weights c_i y_i on s_i and −c_i y_i on s_{i−1}), then
        g_{j+1} += sigma_j/h_j, g_j −= sigma_j/h_j (and the odd mirror row's
        −2 y_0/h_0² on v_0)."""
        k = self.n_nodes
        sigma = np.zeros(k - 1)
        g = np.zeros(k)
        yi = y[1:] if self.symmetric_at_zero else y
        cy = self._c * yi
        sigma[1:] += cy
        sigma[:-1] -= cy
        if self.symmetric_at_zero:
            h0 = self._h[0]
            if odd:
                g[0] -= 2.0 * y[0] / h0**2
            else:
                sigma[0] += 2.0 * y[0] / h0
        t = sigma / self._h
        g[1:] += t
        g[:-1] -= t
        return g

    def _curv_parts(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (
            self.second_differences(np.diff(x[:, 0]), x[0, 0], self.symmetric_at_zero),
            self.second_differences(np.diff(x[:, 1]), x[0, 1], False),
        )

    def energy_of_curvature(self, D1: np.ndarray, D2: np.ndarray) -> float:
        """(B/2) Σ w_i |D_i|² for the components' second differences D1, D2."""
        return 0.5 * self.B * float(self._w @ (D1 * D1 + D2 * D2))

    def force_of_curvature(self, D1: np.ndarray, D2: np.ndarray) -> np.ndarray:
        """dE/dx (k, 2) = Dᵀ (B w D) for the second differences D1, D2."""
        return np.column_stack([
            self.adjoint(self.B * self._w * D1, self.symmetric_at_zero),
            self.adjoint(self.B * self._w * D2, False),
        ])  # fmt: skip

    @property
    def n_nodes(self) -> int:
        return self.S.size

    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_nodes, 2):
            raise SolverInputError(
                f"SkinEnergy: positions must have shape {(self.n_nodes, 2)}, got "
                f"{x.shape}."
            )
        return x

    def curvature_vector(self, x: np.ndarray) -> np.ndarray:
        """Discrete ∂²x/∂S² at the nodes carrying a second difference, (q, 2), from
        the first differences of x."""
        return np.column_stack(self._curv_parts(self._check(x)))

    def energy(self, x: np.ndarray) -> float:
        """E_skin = ½ xᵀ K x (mu0 L_s²) for positions x (k, 2), evaluated as
        (B/2) Σ w |D x|² from the first differences."""
        return self.energy_of_curvature(*self._curv_parts(self._check(x)))

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """dE_skin/dx = K x, shape (k, 2), from the first differences (module
        docstring: no B|x|/h³ cancellation)."""
        return self.force_of_curvature(*self._curv_parts(self._check(x)))

    def hessian(self) -> sp.csr_matrix:
        """Constant Hessian K (2k, 2k) on ``x.ravel()``, symmetric semidefinite."""
        return self._K.copy()

    def on_state(
        self, dofs_x1: np.ndarray, dofs_x2: np.ndarray, X_nodes: np.ndarray, n: int
    ) -> SkinOnState:
        """The same energy as a function of the full state z (x = X + u).

        Parameters
        ----------
        dofs_x1, dofs_x2 : (k,) indices into z of u1 and u2 at the nodes of Γ, in the
            order of ``X1_nodes`` (e.g. CORE's ``boundary_dofs("upper", 0/1)``).
        X_nodes : (k, 2) reference positions of those nodes.
        n : length of the state vector z.
        """
        return SkinOnState(self, dofs_x1, dofs_x2, X_nodes, n)


@dataclass
class SkinOnState:
    """E_skin(z) = ½ (X + P z)ᵀ K (X + P z) with P the scatter of Γ's u dofs in z.

    ``energy(z)``, ``gradient(z)`` (n,), ``hessian(z)`` (n, n) csr, so that the skin can
    be added to a bulk problem term by term.
    """

    skin: SkinEnergy
    dofs_x1: np.ndarray
    dofs_x2: np.ndarray
    X_nodes: np.ndarray
    n: int

    def __post_init__(self) -> None:
        k = self.skin.n_nodes
        d1 = np.asarray(self.dofs_x1, dtype=np.int64)
        d2 = np.asarray(self.dofs_x2, dtype=np.int64)
        X = np.asarray(self.X_nodes, dtype=float)
        if d1.shape != (k,) or d2.shape != (k,) or X.shape != (k, 2):
            raise SolverInputError(
                f"SkinEnergy.on_state: expected dofs of shape ({k},) and X_nodes of "
                f"shape ({k}, 2), got {d1.shape}, {d2.shape}, {X.shape}."
            )
        if np.any(d1 < 0) or np.any(d2 < 0) or max(d1.max(), d2.max()) >= self.n:
            raise SolverInputError(
                f"SkinEnergy.on_state: dof indices must lie in [0, {self.n}), got "
                f"range [{min(d1.min(), d2.min())}, {max(d1.max(), d2.max())}]."
            )
        if not np.allclose(X[:, 0], self.skin.S, rtol=0, atol=1e-12):
            raise SolverInputError(
                "SkinEnergy.on_state: X_nodes[:, 0] must equal the X1_nodes the skin "
                "was built on (same nodes, same order)."
            )
        cols = np.empty(2 * k, dtype=np.int64)
        cols[0::2] = d1
        cols[1::2] = d2
        self._P = sp.csr_matrix(
            (np.ones(2 * k), (np.arange(2 * k), cols)), shape=(2 * k, self.n)
        )
        self._X = X.ravel()
        self._H = sp.csr_matrix(self._P.T @ self.skin._K @ self._P)
        if np.unique(np.concatenate([d1, d2])).size != 2 * k:
            raise SolverInputError(
                "SkinEnergy.on_state: the dofs of Γ's nodes must be distinct (one x1 "
                "and one x2 dof per node)."
            )
        self._d1, self._d2 = d1, d2
        # D X of the reference line, once (exactly 0 for a straight Γ whose X1
        # are the skin's S: its slopes are h/h = 1)
        sk = self.skin
        self._DX = (
            sk.second_differences(np.diff(X[:, 0]), X[0, 0], sk.symmetric_at_zero),
            sk.second_differences(np.diff(X[:, 1]), X[0, 1], False),
        )

    def force_round_off(self, z: np.ndarray | None = None) -> float:
        """The floating-point floor of the skin force in the 2-norm (mu0 L_s per
        L_s) at the state z (None: the reference state): the force of the
        rounding of the displacements themselves, eps ‖|K| |u|‖₂ with u = P z
        (no evaluation can beat it: each u is stored to eps |u|), plus the
        evaluation's own ~ eps ‖|K| |h s|‖₂ (s the slopes of x; the first
        differences make it that of the differences, not of |x|)."""
        eps = np.finfo(float).eps
        u = np.zeros(self._X.size) if z is None else self._P @ z
        xs = self.positions(np.zeros(self.n) if z is None else z)
        dxs = np.abs(np.diff(xs, axis=0))
        scale = np.zeros_like(xs)
        scale[1:] += dxs
        scale[:-1] += dxs
        v = np.abs(u) + scale.ravel()
        return eps * float(np.linalg.norm(abs(self.skin._K) @ v))

    def positions(self, z: np.ndarray) -> np.ndarray:
        """Deformed positions x = X + u of Γ's nodes, (k, 2)."""
        return (self._X + self._P @ z).reshape(-1, 2)

    def _curvature(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """D x = D X + D u, D u from the first differences of u (x not formed)."""
        sk = self.skin
        u1, u2 = z[self._d1], z[self._d2]
        D1 = self._DX[0] + sk.second_differences(np.diff(u1), u1[0],
                                                 sk.symmetric_at_zero)  # fmt: skip
        D2 = self._DX[1] + sk.second_differences(np.diff(u2), u2[0], False)
        return D1, D2

    def curvature_vector(self, z: np.ndarray) -> np.ndarray:
        """Discrete ∂²x/∂S² of Γ at the state z, (q, 2)."""
        return np.column_stack(self._curvature(z))

    def energy(self, z: np.ndarray) -> float:
        return self.skin.energy_of_curvature(*self._curvature(z))

    def gradient(self, z: np.ndarray) -> np.ndarray:
        f = self.skin.force_of_curvature(*self._curvature(z))
        g = np.zeros(self.n)
        g[self._d1] += f[:, 0]  # Γ's nodes are distinct dofs: a plain scatter
        g[self._d2] += f[:, 1]
        return g

    def hessian(self, z: np.ndarray | None = None) -> sp.csr_matrix:
        return self._H.copy()

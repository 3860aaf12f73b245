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
        """Discrete ∂²x/∂S² at the nodes carrying a second difference, (q, 2)."""
        x = self._check(x)
        return np.column_stack([self._D1 @ x[:, 0], self._D2 @ x[:, 1]])

    def energy(self, x: np.ndarray) -> float:
        """E_skin = ½ xᵀ K x (mu0 L_s²) for positions x (k, 2)."""
        v = self._check(x).ravel()
        return 0.5 * float(v @ (self._K @ v))

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """dE_skin/dx, shape (k, 2)."""
        v = self._check(x).ravel()
        return (self._K @ v).reshape(-1, 2)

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

    def force_round_off(self) -> float:
        """The floating-point floor of the skin force K x in the 2-norm (mu0 L_s per
        L_s): eps ‖|K| |X|‖₂ with X the reference positions (a fixed scale of x).
        K's entries grow as B/h³ on elements of size h, so the floor does too."""
        xref = np.abs(self._P.T @ self._X)
        return np.finfo(float).eps * float(np.linalg.norm(abs(self._H) @ xref))

    def positions(self, z: np.ndarray) -> np.ndarray:
        """Deformed positions x = X + u of Γ's nodes, (k, 2)."""
        return (self._X + self._P @ z).reshape(-1, 2)

    def energy(self, z: np.ndarray) -> float:
        return self.skin.energy(self.positions(z))

    def gradient(self, z: np.ndarray) -> np.ndarray:
        return self._P.T @ self.skin.gradient(self.positions(z)).ravel()

    def hessian(self, z: np.ndarray | None = None) -> sp.csr_matrix:
        return self._H.copy()

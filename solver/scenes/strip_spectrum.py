"""Linearized vibration spectrum of a strip state and its surface waves at X = 0.

Small motions x = x_s + phi exp(i omega t) about an equilibrium x_s of the strip
(:mod:`solver.scenes.strip`; lengths in L_s, mu0 = 1, density rho = 1, so omega in
sqrt(mu0/rho)/L_s and speeds in the shear speed sqrt(mu0/rho)) solve the generalized
eigenproblem

    K(x_s) phi = omega^2 M phi   on  { B_p phi = 0 (linearized J = 1),
                                       phi = 0 on the eliminated symmetry dofs,
                                       C_A phi = 0 (the active contact rows) },

K the Hessian of the Lagrangian (bulk with the pressure's second-order term, plus the
skin), M the consistent displacement mass int phi . psi dA, the pressure a Lagrange
multiplier (no mass), contacts as they are at x_s (an active row is a bilateral
constraint of the linearization). Only the half strip is modelled: the modes are the
mirror-symmetric ones (u1 odd, u2 even about X1 = 0).

The lowest modes (:func:`state_spectrum`) are global ones (the horseshoe's own
vibrations, kinetic-energy radius ~ L_s/3) except near the loading fold, where one
eigenvalue goes to zero (the fold). Surface waves of a given wavenumber k are not
trapped at X = 0 (omega = v(X) |k| has no turning point: a wave only slows down where
the strain is largest), so an eigenmode at that frequency is a standing wave over the
whole surface mixed with bulk waves. The *surface-localized mode at X = 0* of
wavenumber ~k_X is therefore built (:func:`surface_packet`) from the n eigenpairs
nearest sigma = (v k_X / lam)^2: the combination c of their (M-orthonormal) vectors V
that puts the largest share of its kinetic energy into a box at the surface on the
axis, X1 <= a 2 pi / k_X, W - X2 <= b 2 pi / k_X,

    max_c  c^T V^T M_box V c  /  c^T c,      omega^2 = sum_j c_j^2 omega_j^2,

and its wavenumber k_X is measured on its surface normal displacement u2(X1) in the
box (the least-squares fit of A cos(k_X X1); the first zero, at pi / (2 k_X), gives a
second estimate and their difference the error). Its phase speed in the current
configuration (k = k_X / lam_x(0)) is v = omega lam_x(0) / k_X, to compare with the
Rayleigh speed of the homogeneously strained half-space at the local stretch
lam_x(0) (:mod:`solver.rayleigh`). The shift only picks the frequency: a speed other
than the guessed one shows as a measured k_X away from the asked one. The comparison
is meaningful where the wave is short against the strain's variation along and into
the surface (k W >> 1 / s_*, s_* = 0.2956 the slow partial wave's decay) and long
against the skin (k l_r << 1; the skin's share of the energy ~ (k l_r)^3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla_dense
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from solver.mixed import MixedProblem

# the house's KKT assembly of a Hessian on equality rows (also behind lowest_eigs)
from solver.stability import _build_kkt, lowest_eigs

from .strip.problem import StripProblem


@dataclass(frozen=True)
class Mode:
    """One low eigenpair's description (no vector).

    Attributes
    ----------
    omega2 : eigenvalue omega^2 (negative: an unstable direction).
    r_rms : kinetic-energy-weighted rms distance of the mode from X = (0, W) (L_s).
    surface_share : share of the kinetic energy within ``r_box`` of (0, W).
    """

    omega2: float
    r_rms: float
    surface_share: float


@dataclass
class StateSpectrum:
    """The lowest modes of one state (ascending omega^2) and the state's
    stretch along the upper surface at X = 0."""

    stretch_x0: float
    modes: list[Mode]
    complete: bool
    message: str
    vectors: np.ndarray | None = field(default=None, repr=False)


def constraint_rows(prob: StripProblem, active: np.ndarray) -> sp.csr_matrix:
    """The eliminated dofs (one row each) and the active contact rows, full
    numbering (as :meth:`StripProblem.stability_index_kkt`)."""
    n = prob.mp.n
    fixed = np.setdiff1d(np.arange(prob.mp.n_u), prob.free)
    rows = [
        sp.csr_matrix(
            (np.ones(fixed.size), (np.arange(fixed.size), fixed)), shape=(fixed.size, n)
        )
    ]
    act = np.asarray(active, dtype=bool)
    if np.any(act):
        rows.append(sp.csr_matrix(prob.ineq.rows[np.flatnonzero(act)]))
    return sp.vstack(rows).tocsr()


def describe_mode(
    mp: MixedProblem, omega2: float, v: np.ndarray, M: sp.csr_matrix, r_box: float
) -> Mode:
    """:class:`Mode` of the eigenvector ``v`` (full numbering) of eigenvalue
    ``omega2``: where its kinetic energy lies relative to X = (0, W)."""
    nu = mp.n_u
    vu = v[:nu]
    e = vu * (M @ vu)  # per-dof kinetic-energy density (sums to v^T M v)
    X = mp.node_X(np.arange(nu))
    W = float(X[:, 1].max())
    r = np.hypot(X[:, 0], X[:, 1] - W)
    tot = float(np.sum(e))
    r_rms = float(np.sqrt(max(np.sum(e * r**2) / tot, 0.0)))
    return Mode(float(omega2), r_rms, float(np.sum(e[r <= r_box]) / tot))


def state_spectrum(
    prob: StripProblem,
    w: np.ndarray,
    active: np.ndarray,
    *,
    k: int = 16,
    r_box: float | None = None,
    keep_vectors: bool = False,
) -> StateSpectrum:
    """The ``k`` lowest constrained modes of the state ``w`` (active set ``active``)
    of ``prob`` (module docstring); ``r_box`` (default W/4) the radius around
    (0, W) in which :attr:`Mode.surface_share` is counted."""
    mp = prob.mp
    z = prob.full_z(w)
    H = sp.csr_matrix(mp.hessian(z) + prob.skin.hessian())
    M = mp.mass_u()
    C = constraint_rows(prob, active)
    eig = lowest_eigs(H, M, C, k=k, n_pressure=mp.n_p)
    W = float(mp.node_X(np.arange(mp.n_u))[:, 1].max())
    box = W / 4.0 if r_box is None else float(r_box)
    modes = [
        describe_mode(mp, float(om2), eig.vectors[:, j], M, box)
        for j, om2 in enumerate(eig.eigenvalues)
    ]
    _, lx = mp.surface_stretch(z, "upper")
    return StateSpectrum(
        stretch_x0=float(lx[0]),
        modes=modes,
        complete=bool(eig.complete),
        message=eig.message,
        vectors=eig.vectors if keep_vectors else None,
    )


@dataclass(frozen=True)
class SurfacePacket:
    """The surface-localized combination of the modes near one frequency.

    Attributes
    ----------
    k_asked : the wavenumber the shift was set for (1/L_s, reference).
    omega2 : its squared frequency (the c-weighted mean of the modes').
    k_X, k_X_zero : wavenumber along the reference surface: cosine fit, first zero.
    share : its kinetic-energy share in the box.
    stretch : lam_x(0) of the state.
    band : (lowest, highest) omega^2 of the modes combined.
    """

    k_asked: float
    omega2: float
    k_X: float
    k_X_zero: float
    share: float
    stretch: float
    band: tuple[float, float]

    @property
    def phase_speed(self) -> float:
        """omega lam / k_X (sqrt(mu0/rho)); nan if omega^2 < 0."""
        if self.omega2 < 0:
            return float("nan")
        return float(np.sqrt(self.omega2) * self.stretch / self.k_X)

    @property
    def phase_speed_error(self) -> float:
        """|v(k_X) - v(k_X_zero)|: the two wavenumber estimates' spread in speed."""
        if self.omega2 < 0 or not np.isfinite(self.k_X_zero):
            return float("nan")
        v0 = np.sqrt(self.omega2) * self.stretch / self.k_X_zero
        return float(abs(self.phase_speed - v0))


@dataclass
class Pencil:
    """The constrained pencil (A, M_hat) of a state: A the KKT matrix of the
    Hessian on the constraints (:func:`solver.stability._build_kkt`), M_hat the
    mass on its primal rows (zero on multipliers); ``prim`` the primal dofs."""

    A: sp.csc_matrix
    Mh: sp.csc_matrix
    Mp: sp.csr_matrix
    prim: np.ndarray
    n_prim: int


def pencil(
    H: sp.spmatrix, M: sp.spmatrix, C_eq: sp.spmatrix, n_pressure: int
) -> Pencil:
    """The constrained pencil of the Hessian ``H`` (full numbering, pressure last)
    with mass ``M`` (displacement dofs) on the rows ``C_eq``."""
    kkt = _build_kkt(H, C_eq, n_pressure)
    prim = kkt.free[: kkt.n_prim]
    Mp = sp.csr_matrix(M)[prim][:, prim]
    N = kkt.A.shape[0]
    Mh = sp.block_diag([Mp, sp.csr_matrix((N - kkt.n_prim, N - kkt.n_prim))])
    return Pencil(kkt.A.tocsc(), Mh.tocsc(), Mp, prim, kkt.n_prim)


def modes_near(P: Pencil, sigma: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The n eigenpairs of the pencil nearest ``sigma`` (shift-invert Lanczos):
    omega^2 ascending and the primal parts of the M-orthonormal vectors."""
    lu = sla.splu((P.A - sigma * P.Mh).tocsc())
    op = sla.LinearOperator(P.A.shape, matvec=lu.solve, dtype=float)
    vals, vecs = sla.eigsh(
        P.A,
        k=n,
        M=P.Mh,
        sigma=sigma,
        OPinv=op,
        which="LM",
        ncv=min(P.A.shape[0], 3 * n),
    )
    o = np.argsort(vals)
    return vals[o], vecs[: P.n_prim, o]


def surface_packet(
    P: Pencil,
    mp: MixedProblem,
    k_X: float,
    speed: float,
    stretch: float,
    *,
    surface: str = "upper",
    n_modes: int = 40,
    box: tuple[float, float] = (2.0, 0.5),
) -> SurfacePacket:
    """The surface-localized combination of the ``n_modes`` modes nearest
    (speed k_X / stretch)^2 at the point X1 = 0 of the boundary ``surface`` (the top
    X2 = max, module docstring); ``box`` = (a, b) in wavelengths 2 pi / k_X."""
    sigma = (speed * k_X / stretch) ** 2
    vals, V = modes_near(P, sigma, n_modes)
    nu = mp.n_u
    pu = P.prim < nu
    X = mp.node_X(P.prim[pu])
    top = float(X[:, 1].max())
    wavelength = 2.0 * np.pi / k_X
    inbox = np.zeros(P.prim.size)
    inbox[pu] = (X[:, 0] <= box[0] * wavelength) & (
        top - X[:, 1] <= box[1] * wavelength
    )
    D = sp.diags(inbox)
    G = V.T @ (D @ P.Mp @ D @ V)
    Gm = V.T @ (P.Mp @ V)
    ev, Cm = sla_dense.eigh(G, Gm)
    c = Cm[:, -1] / np.sqrt(Cm[:, -1] @ Gm @ Cm[:, -1])
    omega2 = float(np.sum(c**2 * vals))  # V^T M V = I up to round-off
    full = np.zeros(mp.n)
    full[P.prim] = V @ c
    d2 = mp.boundary_dofs(surface, 1)
    Xs = mp.node_X(d2)[:, 0]
    o = np.argsort(Xs)
    Xs, u2 = Xs[o], full[d2][o]
    sel = Xs <= box[0] * wavelength
    ks = np.linspace(0.2 * k_X, 3.0 * k_X, 4000)
    w = np.gradient(Xs)[sel]
    cos = np.cos(np.outer(ks, Xs[sel]))
    # least squares u2 ~ A cos(k X1) on the box: maximize (u, cos)^2 / (cos, cos)
    F = (cos @ (u2[sel] * w)) ** 2 / np.maximum(cos**2 @ w, 1e-300)
    k_peak = float(ks[int(np.argmax(F))])
    sgn = np.sign(u2)
    cross = np.flatnonzero(sgn[1:] != sgn[:-1])
    if cross.size:
        a = int(cross[0])
        X0 = Xs[a] - u2[a] * (Xs[a + 1] - Xs[a]) / (u2[a + 1] - u2[a])
        k_zero = float(np.pi / (2.0 * X0)) if X0 > 0 else float("nan")
    else:
        k_zero = float("nan")
    return SurfacePacket(
        k_asked=float(k_X),
        omega2=omega2,
        k_X=k_peak,
        k_X_zero=k_zero,
        share=float(ev[-1]),
        stretch=float(stretch),
        band=(float(vals[0]), float(vals[-1])),
    )


def strip_pencil(prob: StripProblem, w: np.ndarray, active: np.ndarray) -> Pencil:
    """The constrained pencil of a strip state (module docstring)."""
    mp = prob.mp
    H = sp.csr_matrix(mp.hessian(prob.full_z(w)) + prob.skin.hessian())
    return pencil(H, mp.mass_u(), constraint_rows(prob, active), mp.n_p)


def stretch_at_x0(prob: StripProblem, w: np.ndarray) -> float:
    """lam_x at X = 0 on the upper surface of the state ``w``."""
    _, lx = prob.mp.surface_stretch(prob.full_z(w), "upper")
    return float(lx[0])
